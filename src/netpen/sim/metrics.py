"""Figures of merit of a run, from its log (truth and the brain's values).

Everything except the safety metrics is computed over t >= settle_s; the
safety metrics cover the whole run. Safety is measured against every surface
(``world/clearance.py``: each wall, the floor, the cone, a mesh), not only the
net being followed: ``min_clearance_m``, ``closest_surface``, ``contacts`` (each
span closer than the collision distance or touching the net, with the surface,
whether it passed through, and the net's peak contact force, penetration and
place) and ``collided``. The safety floor's own record (from the brain's telemetry columns):
``safety_active_fraction``, ``current_beyond_s`` and ``left_net_s``. What each metric means:
:mod:`netpen.metric_info`.

The contact force is not a log column (the log's columns are a fixed schema): it is
a function of the state, so :func:`net_contact` recomputes it from the logged truth
state with the very function the plant integrates (``world/contact.py``), at the log's
rate. An impact's first instants between two logged ticks can be harder than the
logged peak.
"""

from __future__ import annotations

import math

import numpy as np

from netpen.scenario import Scenario
from netpen.world.clearance import contact_events, surface_clearance
from netpen.world.contact import contact_params, hull_contacts
from netpen.world.nets import Net
from netpen.world.vehicle import plant_params_from_config


def _rms(x: np.ndarray) -> float:
    x = x[np.isfinite(x)]
    return float(np.sqrt(np.mean(x**2))) if x.size else math.nan


def _max_abs(x: np.ndarray) -> float:
    x = x[np.isfinite(x)]
    return float(np.max(np.abs(x))) if x.size else math.nan


def _wrap(a: np.ndarray) -> np.ndarray:
    return np.arctan2(np.sin(a), np.cos(a))


def along_net_distance_m(cols: dict, direction: str, mask: np.ndarray) -> float:
    """Distance made good along the net in the commanded direction.

    The track's steps projected on the net tangent: psi* + 90 deg for starboard travel,
    psi* - 90 deg for port, taken midway between samples.

    Parameters
    ----------
    cols : dict of numpy.ndarray
        The log's columns (docs/outputs.md); this reads ``north_m``, ``east_m`` and ``psi_true_rad``.
    direction : {"starboard", "port"} or numpy.ndarray
        The side the net is on, i.e. the travel direction along it; or +1/-1 per log row
        (:func:`commanded`).
    mask : numpy.ndarray of bool
        Which log rows count (after settle_s, following phases).

    Returns
    -------
    float
        Distance, m (negative when the vehicle went the wrong way); 0 for fewer than 2 rows.
    """
    n, e = cols["north_m"][mask], cols["east_m"][mask]
    if n.size < 2:
        return 0.0
    side = _side(direction, mask)
    tangent = _wrap(cols["psi_true_rad"][mask] + side * math.pi / 2)
    mid = tangent[:-1] + 0.5 * _wrap(tangent[1:] - tangent[:-1])
    return float(np.sum(np.diff(n) * np.cos(mid) + np.diff(e) * np.sin(mid)))


def laps_completed(cols: dict, net: Net, direction: str, mask: np.ndarray) -> float:
    """Full turns about the cage (or basin) centre in the commanded direction.

    Clockwise from above for starboard travel facing out; turns the other way count as 0.

    Parameters
    ----------
    cols : dict of numpy.ndarray
        The log's columns (this reads ``north_m`` and ``east_m``).
    net : Net or MeshNet
        The world's net; an open wall or a net without a centre gives 0.
    direction : {"starboard", "port"} or numpy.ndarray
        The travel direction along the net, or +1/-1 per log row.
    mask : numpy.ndarray of bool
        Which log rows count.

    Returns
    -------
    float
        Laps, dimensionless (fractional).
    """
    swept = _swept_rad(cols, net, direction, mask)
    return float(max(swept[-1], 0.0) / (2 * math.pi)) if swept.size else 0.0


def _swept_rad(cols: dict, net: Net, direction: str, mask: np.ndarray) -> np.ndarray:
    """Azimuth swept about the centre in the travel direction, from the first masked row (rad)."""
    if net.center_ne is None or not net.outline.closed or mask.sum() < 2:
        return np.zeros(0)
    az = np.unwrap(
        np.arctan2(cols["east_m"][mask] - net.center_ne[1], cols["north_m"][mask] - net.center_ne[0])
    )
    side = _side(direction, mask)
    return np.concatenate([[0.0], np.cumsum(np.diff(az) * side[1:])])


def _side(direction, mask: np.ndarray) -> np.ndarray:
    """+1 (starboard) or -1 (port) per masked row, from one direction or one per log row."""
    if isinstance(direction, str):
        return np.full(int(mask.sum()), 1.0 if direction == "starboard" else -1.0)
    return np.asarray(direction, float)[mask]


def commanded(s, t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The desired speed and travel side in effect at each log time: the scenario's, changed
    by its ``[[operator]]`` commands from the tick that applies them.

    Parameters
    ----------
    s : Scenario
        The scenario.
    t_s : numpy.ndarray
        Log times, s.

    Returns
    -------
    speed_mps : numpy.ndarray
        U_d per row, m/s.
    side : numpy.ndarray
        +1 (starboard) or -1 (port) per row.
    """
    speed = np.full(t_s.shape, float(s.guidance.speed_mps))
    side = np.full(t_s.shape, 1.0 if s.guidance.direction == "starboard" else -1.0)
    for action in sorted(s.operator, key=lambda a: a.t_s):
        later = t_s >= action.t_s
        if action.command == "set_speed":
            speed[later] = float(action.value)
        elif action.command == "set_direction":
            side[later] = 1.0 if action.value == "starboard" else -1.0
    return speed, side


def first_lap(cols: dict, net: Net, direction: str, start_s: float) -> tuple[float, float] | None:
    """The first full lap about the centre from ``start_s``: (start, end) times in s, or None
    when the log holds no full lap from there (an open wall, or too short a run).

    Parameters
    ----------
    cols : dict of numpy.ndarray
        The log's columns (``t_s``, ``north_m``, ``east_m``).
    net : Net or MeshNet
        The world's net.
    direction : {"starboard", "port"}
        The travel direction along the net.
    start_s : float
        Where the lap starts (e.g. ``metrics.settle_s``), s.

    Returns
    -------
    tuple of float or None
        (start_s, end_s) of the lap.
    """
    mask = cols["t_s"] >= start_s
    swept = _swept_rad(cols, net, direction, mask)
    done = np.flatnonzero(swept >= 2 * math.pi)
    if done.size == 0:
        return None
    t = cols["t_s"][mask]
    return float(t[0]), float(t[done[0]])


def commanded_heading_metrics(cols: dict, mask: np.ndarray) -> dict:
    """The heading error against the commanded heading, and the commanded bow offset.

    A deliberate heading offset from the net normal (``guidance.look_ahead_yaw_deg``) is
    part of psi - psi* but no tracking error: these two numbers keep it apart. The
    commanded heading is the brain's reference psi_d; the offset is psi_d less the net
    normal the brain follows (``psi_n_est_rad``).

    Parameters
    ----------
    cols : dict of numpy.ndarray
        The log's columns (this reads ``yaw_rad``, ``psi_d_rad`` and ``psi_n_est_rad``).
    mask : numpy.ndarray of bool
        Which log rows count.

    Returns
    -------
    dict
        ``heading_error_commanded_rms_deg``: RMS of psi - psi_d, deg; and
        ``heading_offset_commanded_deg``: mean |psi_d - psi_n_est| (the offset's size whichever
        way the vehicle travels), deg; NaN where no row counts.
    """
    psi_d = np.asarray(cols["psi_d_rad"], float)
    error = _wrap(np.asarray(cols["yaw_rad"], float) - psi_d)[mask]
    normal = np.asarray(cols.get("psi_n_est_rad", psi_d), float)
    offset = np.abs(_wrap(psi_d - normal))[mask]
    offset = offset[np.isfinite(offset)]
    return {
        "heading_error_commanded_rms_deg": math.degrees(_rms(error)),
        "heading_offset_commanded_deg": math.degrees(float(np.mean(offset))) if offset.size else math.nan,
    }


def net_contact(cols: dict, s: Scenario, net: Net) -> dict:
    """The net's contact force on the hull at each logged tick, from the logged truth state.

    Parameters
    ----------
    cols : dict of numpy.ndarray
        The log's columns (the pose ``north_m`` ... ``yaw_rad`` and velocity ``u_mps`` ... ``r_radps``).
    s : Scenario
        The scenario that ran (its world's vehicle: the hull and the contact law).
    net : Net or MeshNet
        The world's net (truth).

    Returns
    -------
    dict of numpy.ndarray
        As :func:`netpen.world.contact.hull_contacts`: ``force_n``, ``penetration_m``, ``point_ned_m``.
    """
    from netpen.sim.build import world_vehicle

    vehicle = world_vehicle(s)
    pose = ("north_m", "east_m", "down_m", "roll_rad", "pitch_rad", "yaw_rad")
    velocity = ("u_mps", "v_mps", "w_mps", "p_radps", "q_radps", "r_radps")
    eta = np.column_stack([cols[c] for c in pose]) if len(cols["t_s"]) else np.zeros((0, 6))
    nu = np.column_stack([cols[c] for c in velocity]) if len(cols["t_s"]) else np.zeros((0, 6))
    half_m = plant_params_from_config(vehicle).hull_half_m
    return hull_contacts(eta, nu, half_m, net.kernel, contact_params(float(vehicle.M[0, 0])))


FOLLOWING_PHASES = ("follow", "hold")  # the mission's and net following's tracking phases
LEAVING_PHASES = ("abort", "aborted")  # leaving the net (the sea beyond the vehicle), and left it


def sea_beyond_rows(cols: dict, beyond_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Where the log shows the sea beyond the vehicle by the brain's safety floor
    (:func:`netpen.brain.tick.sea_beyond`): the estimated current onto the net beyond what its away
    thrust holds, or the vehicle pinned inside the floor's barrier at full thrust for the floor's
    ``beyond_s``.

    Parameters
    ----------
    cols : dict of numpy.ndarray
        The log's columns (``safety_onto_net_mps``, ``safety_limit_mps``, ``safety_pinned_s``).
    beyond_s : float
        The floor's ``beyond_s`` (the scenario's ``[safety]``), s.

    Returns
    -------
    current, pinned : numpy.ndarray of bool
        Per row: the current beyond the vehicle; pinned at least ``beyond_s`` (all False where the
        log has no such columns).
    """
    n = len(cols["t_s"])
    onto = np.asarray(cols.get("safety_onto_net_mps", np.full(n, np.nan)), float)
    limit = np.asarray(cols.get("safety_limit_mps", np.full(n, np.nan)), float)
    pinned_s = np.asarray(cols.get("safety_pinned_s", np.full(n, np.nan)), float)
    current = np.nan_to_num(onto - limit, nan=-1.0) > 0
    return current, np.nan_to_num(pinned_s) >= beyond_s


def mission_metrics(events: list, bands: list[float], cols: dict) -> dict:
    """The supervisor's outcome (from its typed events), and the mission's time in all and per depth band.

    Parameters
    ----------
    events : list
        The mission supervisor's typed events (``netpen.brain.mission_events``), in order; each has
        ``t_s``, ``from_phase``, ``to_phase``, ``reason`` and ``code``.
    bands : list of float
        Depths of the mission's bands as planned, m (listed in ``depth_bands_m`` in the order
        flown: reversed when ``mission.plan = "fastest"`` chose bottom-up, a ``BANDS_ORDERED``
        event).
    cols : dict of numpy.ndarray
        The log's columns (this reads ``t_s`` and ``mission_band``).

    Returns
    -------
    dict
        ``mission_outcome`` ("completed", "aborted" or "incomplete"), ``abort_reason``,
        ``mission_time_s`` (s), ``depth_bands_m`` (m), ``band_time_s`` (s per band),
        ``bands_completed`` and ``mission_events`` (one line of text per event); with mission
        timing (``mission.plan`` "predict" or "fastest") also ``predicted_mission_time_s`` (the
        prediction when the first lap began) and ``repredicted_mission_time_s`` (after the first
        lap), s.
    """
    from netpen.brain.mission_events import EventCode

    final = events[-1].to_phase if events else ""
    abort = next((e for e in events if e.to_phase == "abort"), None)
    ordered = next((e for e in events if e.code == EventCode.BANDS_ORDERED), None)
    if ordered is not None and len(bands) > 1 and abs(float(ordered.args[0]) - float(bands[0])) > 1e-6:
        bands = list(bands)[::-1]  # "fastest" flies them bottom-up; mission_band counts in that order
    t, band = cols["t_s"], cols["mission_band"]
    band_time = [
        round(float(np.ptp(t[band == b + 1])), 1) if np.any(band == b + 1) else 0.0 for b in range(len(bands))
    ]
    predicted = [e.args[0] for e in events if e.code == EventCode.MISSION_PREDICTED]
    repredicted = [e.args[0] for e in events if e.code == EventCode.MISSION_REPREDICTED]
    timing = {"predicted_mission_time_s": float(predicted[0])} if predicted else {}
    if repredicted:
        timing["repredicted_mission_time_s"] = float(repredicted[0])
    return timing | {
        "mission_outcome": "completed" if final == "done" else ("aborted" if abort else "incomplete"),
        "abort_reason": abort.reason if abort else "",
        "mission_time_s": float(t[-1]) if t.size else 0.0,
        "depth_bands_m": [round(b, 2) for b in bands],
        "band_time_s": band_time,
        "bands_completed": sum(1 for e in events if e.code in (EventCode.LAP_DONE, EventCode.LAST_LAP_DONE)),
        "mission_events": [
            f"{e.t_s:.1f} s {e.from_phase} -> {e.to_phase}: {e.reason}"
            if e.from_phase != e.to_phase
            else f"{e.t_s:.1f} s ({e.from_phase} continues): {e.reason}"
            for e in events
        ],
    }


def first_time_s(t_s: np.ndarray, mask: np.ndarray) -> float:
    """The first log time where ``mask`` holds.

    Parameters
    ----------
    t_s : numpy.ndarray, shape (k,)
        Log times, s.
    mask : numpy.ndarray of bool, shape (k,)
        The condition per row.

    Returns
    -------
    float
        The time, s; NaN when it never holds.
    """
    hits = np.flatnonzero(mask)
    return float(t_s[hits[0]]) if hits.size else math.nan


def safety_metrics(cols: dict, beyond_s: float) -> dict:
    """What the brain's safety floor did over the whole run, from its telemetry columns.

    Parameters
    ----------
    cols : dict of numpy.ndarray
        The log's columns (``safety_active``, ``safety_onto_net_mps``, ``safety_limit_mps``,
        ``safety_pinned_s``, ``phase``, ``t_s``).
    beyond_s : float
        The floor's ``beyond_s`` (the scenario's ``[safety]``), s.

    Returns
    -------
    dict
        ``safety_active_fraction`` (share of the logged ticks where the floor changed the demand or
        required an away push),
        ``current_beyond_s`` (first time the brain's estimated current onto the net was beyond
        what its whole away thrust holds, or the vehicle had been pinned inside the floor's
        barrier at full thrust for ``beyond_s``, :func:`sea_beyond_rows`, s; NaN: never) and
        ``left_net_s`` (first tick of a leaving phase, ``abort`` or ``aborted``, s; NaN: never);
        all NaN where the log has no safety columns.
    """
    t = np.asarray(cols["t_s"], float)
    if "safety_active" not in cols or not t.size:
        return {"safety_active_fraction": math.nan, "current_beyond_s": math.nan, "left_net_s": math.nan}
    active = np.nan_to_num(np.asarray(cols["safety_active"], float)) >= 0.5
    current, pinned = sea_beyond_rows(cols, beyond_s)
    return {
        "safety_active_fraction": float(np.mean(active)),
        "current_beyond_s": first_time_s(t, current | pinned),
        "left_net_s": first_time_s(t, np.isin(cols["phase"], LEAVING_PHASES)),
    }


def compute_metrics(cols: dict, s: Scenario, net: Net, wall_time_s: float) -> dict:
    """The figures of merit of a run from its log (meanings and units: :mod:`netpen.metric_info`).

    Tracking metrics cover t >= ``metrics.settle_s`` (for an inspection, only while the mission
    follows the net); safety metrics cover the whole run, against every surface of the net.

    Parameters
    ----------
    cols : dict of numpy.ndarray
        The log's columns (docs/outputs.md).
    s : Scenario
        The scenario that ran.
    net : Net or MeshNet
        The world's net (truth).
    wall_time_s : float
        Wall-clock duration of the run, s.

    Returns
    -------
    dict
        Metric key to value (float, bool, str, or for ``contacts`` a list of dict as
        :func:`netpen.world.clearance.contact_events` gives); NaN where nothing was scored.
    """
    t = cols["t_s"]
    settled = t >= s.metrics.settle_s
    if s.task == "inspection":  # score the tracking only while the mission follows the net
        settled &= np.isin(cols["phase"], FOLLOWING_PHASES)
    elif s.task == "net_following":
        # the settle time counts from when the first search found the net (a later search, for a
        # net lost on the way, is time not following it); leaving it is not tracking
        searching = cols["phase"] == "search"
        if searching.any():
            first = int(np.argmax(searching))
            after = np.flatnonzero(~searching[first:])
            end = first + (int(after[0]) if after.size else int(searching.size - first))
            settled &= t >= t[end - 1] + s.metrics.settle_s
        settled &= ~np.isin(cols["phase"], LEAVING_PHASES)
    d_true = cols["d_true_m"]
    speed = np.hypot(cols["u_mps"], cols["v_mps"])
    speed_d, side = commanded(s, t)
    thrust = np.column_stack([cols[k] for k in cols if k.startswith("thrust_")])
    sim_time = float(t[-1]) if t.size else 0.0
    min_d = float(np.min(d_true)) if d_true.size else math.nan
    scale = cols["horizontal_scale"][settled]
    clearance = surface_clearance(net, cols["north_m"], cols["east_m"], cols["down_m"])
    limit = s.metrics.collision_distance_m
    nearest = int(np.argmin(clearance.distance_m)) if t.size else None
    contacts = contact_events(t, clearance, limit, net_contact(cols, s, net))
    if "phase" in cols:  # the brain's phase when each contact began (what it was doing)
        for c in contacts:
            c["phase"] = str(cols["phase"][min(int(np.searchsorted(t, c["t_s"] - 1e-6)), t.size - 1)])
    along = along_net_distance_m(cols, side, settled)
    ratio = {}
    if s.task == "net_following":  # how much of the scored time it had the net (not lost, not searching)
        ratio["following_fraction"] = (
            float(np.mean(np.isin(cols["phase"][settled], FOLLOWING_PHASES))) if settled.any() else math.nan
        )
    if s.task == "inspection" and along > 0.0:  # the mission's time over the distance's at U_d
        ratio["mission_time_ratio"] = sim_time * float(np.mean(speed_d[settled])) / along
    return ratio | {
        "crosstrack_true_max_abs_m": _max_abs(cols["ye_true_m"][settled]),
        "crosstrack_true_rms_m": _rms(cols["ye_true_m"][settled]),
        "crosstrack_est_max_abs_m": _max_abs(cols["ye_est_m"][settled]),
        "distance_error_max_abs_m": _max_abs((cols["d_est_m"] - d_true)[settled]),
        "distance_error_rms_m": _rms((cols["d_est_m"] - d_true)[settled]),
        "raw_fit_distance_error_rms_m": _rms((cols["d_fit_m"] - d_true)[settled]),
        "heading_error_rms_deg": math.degrees(_rms(_wrap(cols["yaw_rad"] - cols["psi_true_rad"])[settled])),
        **commanded_heading_metrics(cols, settled),
        "speed_error_rms_mps": _rms((speed - speed_d)[settled]),
        "min_clearance_m": float(clearance.distance_m[nearest]) if nearest is not None else math.nan,
        "closest_surface": clearance.names[int(clearance.surface[nearest])] if nearest is not None else "",
        "min_true_distance_m": min_d,
        "collided": bool(contacts),  # closer than the limit, or touching the net, at some time
        "contacts": contacts,
        **safety_metrics(cols, s.safety.beyond_s),
        "along_net_distance_m": along,
        "laps": laps_completed(cols, net, side, settled),
        "mean_abs_thrust_n": float(np.mean(np.abs(thrust[settled]))) if settled.any() else math.nan,
        "thrust_saturation_fraction": float(np.mean(scale[np.isfinite(scale)] < 1.0 - 1e-9))
        if np.isfinite(scale).any()
        else 0.0,
        "sim_time_s": sim_time,
        "wall_time_s": float(wall_time_s),
        "realtime_factor": float(sim_time / wall_time_s) if wall_time_s > 0 else math.inf,
    }
