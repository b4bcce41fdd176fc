"""A verdict on every run, and the problems a scenario shows before it runs.

A run's numbers can look fine while the run went wrong: a vehicle that left the
basin, a DVL that never saw the net (every error metric NaN), a run shorter than
the settling time. :func:`run_verdict` says so in one line with its reasons;
:func:`foreseeable_problems` lets ``netpen check`` warn before anything runs.
"""

from __future__ import annotations

import math

import numpy as np

from netpen.metric_info import COVERAGE_TARGET, FOLLOWING_TARGET, SATURATION_WARNING
from netpen.operator_limits import standoff_slant_range_m

OK, WARNING, FAILED, NOT_SCORED = "ok", "warning", "failed", "not scored"
_RANK = {OK: 0, WARNING: 1, NOT_SCORED: 2, FAILED: 3}


def foreseeable_problems(s) -> list[str]:
    """Warnings about a valid scenario that cannot give a meaningful result as it stands.

    Checks that the DVL's range reaches the net at the standoff and that the run is longer
    than the settling time (``netpen check`` prints them).

    Parameters
    ----------
    s : Scenario
        The scenario.

    Returns
    -------
    list of str
        One message per problem, each starting with the key at fault; empty when none.
    """
    problems = []
    uses_net = s.task in ("net_following", "inspection")
    if uses_net:
        needed = standoff_slant_range_m(s)
        if s.dvl.max_range_m < needed:
            problems.append(
                f"dvl.max_range_m: {s.dvl.max_range_m:g} m is shorter than the beams' slant range at the "
                f"{s.guidance.distance_m:g} m standoff ({needed:.2f} m): the DVL will not see the net there"
            )
    if s.task != "inspection" and s.duration_s <= s.metrics.settle_s:
        problems.append(
            f"duration_s: {s.duration_s:g} s is not longer than metrics.settle_s = {s.metrics.settle_s:g} s: "
            "nothing will be scored"
        )
    return problems


def run_verdict(metrics: dict, s, cols: dict) -> tuple[str, str, list[str]]:
    """(status, one-line verdict, reasons) of a finished run.

    Parameters
    ----------
    metrics : dict
        The run's metrics (``compute_metrics`` plus the mission's).
    s : Scenario
        The scenario that ran.
    cols : dict of numpy.ndarray
        The log's columns.

    Returns
    -------
    tuple
        ``status`` (``"ok"``, ``"warning"``, ``"failed"`` or ``"not scored"``), the one-line
        verdict and the list of reasons behind it (empty when all is well).
    """
    reasons: list[tuple[str, str]] = []
    for c in metrics.get("contacts", []):
        reasons.append((FAILED, contact_text(c)))
    if metrics.get("mission_outcome") == "aborted":
        reasons.append((FAILED, f"mission aborted: {metrics.get('abort_reason', '')}"))
    elif metrics.get("mission_outcome") == "incomplete":
        reasons.append((WARNING, "mission incomplete when duration_s ran out"))
    seen = np.asarray(cols.get("beams_used", np.zeros(0)), float)
    if s.task in ("net_following", "inspection") and not (np.nan_to_num(seen) >= 3).any():
        reasons.append((FAILED, "the net was never seen: " + _why_unseen(s)))
    elif s.task != "inspection" and metrics.get("sim_time_s", 0.0) <= s.metrics.settle_s:
        reasons.append(
            (
                NOT_SCORED,
                f"too short to score: ran {metrics.get('sim_time_s', 0.0):.0f} s, scoring starts at "
                f"metrics.settle_s = {s.metrics.settle_s:g} s",
            )
        )
    following = metrics.get("following_fraction", math.nan)
    if s.task == "net_following" and seen.size and (np.nan_to_num(seen) >= 3).any():
        if math.isnan(following) and metrics.get("sim_time_s", 0.0) > s.metrics.settle_s:
            late = f"metrics.settle_s = {s.metrics.settle_s:g} s before the end"
            reasons.append((NOT_SCORED, f"nothing scored: the search found the net less than {late}"))
        elif following < FOLLOWING_TARGET:
            why = [p for p in foreseeable_problems(s) if p.startswith("dvl.max_range_m")]
            lost = f"the net was lost: followed {following:.0%} of the scored time"
            reasons.append((FAILED, lost + (f" ({why[0]})" if why else "")))
    beyond = beyond_the_vehicle(cols, s.safety.beyond_s)
    if beyond is not None:
        reasons.append((WARNING, beyond))
    elif s.task == "net_following" and (blind := left_blind(cols)) is not None:
        reasons.append((WARNING, blind))
    saturated = metrics.get("thrust_saturation_fraction", 0.0)
    if saturated > SATURATION_WARNING:
        reasons.append((WARNING, f"thrusters saturated {saturated:.0%} of the time"))
    coverage = metrics.get("coverage_fraction")
    if s.task == "inspection" and isinstance(coverage, float) and coverage < COVERAGE_TARGET:
        reasons.append((WARNING, f"coverage {coverage:.0%} is below {COVERAGE_TARGET:.0%}"))
    if not reasons:
        return OK, "OK: " + _good_summary(metrics, s), []
    status = max((r[0] for r in reasons), key=_RANK.__getitem__)
    texts = [r[1] for r in reasons]
    return status, f"{status.upper()}: " + "; ".join(texts), texts


def beyond_the_vehicle(cols: dict, beyond_s: float) -> str | None:
    """The sea beyond the vehicle, from the brain's safety floor columns
    (:func:`netpen.sim.metrics.sea_beyond_rows`): the estimated current onto the net against the
    current its away thrust holds (brain/safety.py), or the vehicle pinned inside the floor's
    barrier at full thrust, and when the task left the net (its first leaving tick after that).

    Parameters
    ----------
    cols : dict of numpy.ndarray
        The log's columns (``safety_onto_net_mps``, ``safety_limit_mps``, ``safety_pinned_s``,
        ``safety_normal_rad``, ``t_s``, ``phase``).
    beyond_s : float
        The floor's ``beyond_s`` (the scenario's ``[safety]``), s.

    Returns
    -------
    str or None
        E.g. "current 0.70 m/s toward 000 deg beyond the vehicle's 0.43 m/s: left the net at
        52.3 s", or "current 0.46 m/s toward 150 deg onto the net beyond the vehicle: held inside the
        floor at full thrust for 5 s (its model holds 0.50 m/s): left the net at 270.4 s"; None when the sea
        never was beyond it (or the floor is off).
    """
    from netpen.sim.metrics import LEAVING_PHASES, sea_beyond_rows

    if "safety_onto_net_mps" not in cols or "safety_limit_mps" not in cols:
        return None
    current, pinned = sea_beyond_rows(cols, beyond_s)
    if not (current.any() or pinned.any()):
        return None
    onto = np.asarray(cols["safety_onto_net_mps"], float)
    limit = np.asarray(cols["safety_limit_mps"], float)
    normal = np.asarray(cols["safety_normal_rad"], float)
    t = np.asarray(cols["t_s"], float)
    if current.any():
        worst = int(np.argmax(np.where(current, onto - limit, -np.inf)))
        text = f"current {onto[worst]:.2f} m/s toward {round(math.degrees(normal[worst])) % 360:03.0f} deg"
        text += f" beyond the vehicle's {limit[worst]:.2f} m/s"
        first = int(np.argmax(current))
    else:
        first = int(np.argmax(pinned))
        pinned_s = float(np.asarray(cols["safety_pinned_s"], float)[first])
        toward_deg = round(math.degrees(normal[first])) % 360
        text = f"current {onto[first]:.2f} m/s toward {toward_deg:03.0f} deg onto the net beyond the"
        text += f" vehicle: held inside the floor at full thrust for {pinned_s:.0f} s (its model holds"
        text += f" {limit[first]:.2f} m/s)"
    phase = np.asarray(cols.get("phase", []), dtype=object)
    left = [i for i in range(first, len(phase)) if phase[i] in LEAVING_PHASES]
    if left:
        return text + f": left the net at {t[left[0]]:.1f} s"
    return text + f" from {t[first]:.1f} s: nothing to leave the net with (no mission)"


def left_blind(cols: dict) -> str | None:
    """Net following's leave when it went blind near the net: the DVL frozen, or the net lost.

    Parameters
    ----------
    cols : dict of numpy.ndarray
        The log's columns (``phase``, ``nav_status``, ``t_s``).

    Returns
    -------
    str or None
        E.g. "the DVL froze: left the net at 300.4 s"; None when the task did not leave blind.
    """
    from netpen.sim.metrics import LEAVING_PHASES

    if "nav_status" not in cols or "phase" not in cols:
        return None
    phase, status = np.asarray(cols["phase"], dtype=object), np.asarray(cols["nav_status"], dtype=object)
    left = np.flatnonzero(np.isin(phase, LEAVING_PHASES))
    if not left.size:
        return None
    why = {"dvl_frozen": "the DVL froze", "lost": "the net lost (no fit)"}.get(str(status[left[0]]))
    if why is None:
        return None
    return f"{why}: left the net at {float(np.asarray(cols['t_s'], float)[left[0]]):.1f} s"


def contact_text(c: dict) -> str:
    """One line on one contact (an entry of the ``contacts`` metric): where, when, how hard.

    Parameters
    ----------
    c : dict
        A contact event (:func:`netpen.world.clearance.contact_events`).

    Returns
    -------
    str
        "passed through the ..." when it crossed the surface; "contact with the ..." with the
        peak force, penetration, place and duration when the net pushed back; else "collision
        with the ..." and the clearance.
    """
    if c["passed_through_s"] is not None:
        return f"passed through the {c['surface']} at {c['passed_through_s']:.1f} s"
    if c.get("peak_force_n", 0.0) > 0.0:
        n, e, d = c["place_ned_m"]
        return (
            f"contact with the {c['surface']} at {c['t_s']:.1f} s for {c['duration_s']:.1f} s: peak "
            f"{c['peak_force_n']:.0f} N, {100 * c['max_penetration_m']:.0f} cm into it at "
            f"N {n:.1f} E {e:.1f} D {d:.1f} m"
        )
    return f"collision with the {c['surface']} at {c['t_s']:.1f} s (clearance {c['clearance_m']:.2f} m)"


def _why_unseen(s) -> str:
    needed = standoff_slant_range_m(s)
    if s.dvl.max_range_m < needed:
        return (
            f"dvl.max_range_m = {s.dvl.max_range_m:g} m is shorter than the slant range at the "
            f"{s.guidance.distance_m:g} m standoff ({needed:.2f} m)"
        )
    return "no DVL ping had three valid beams (check the start position, the depth and the net)"


def _good_summary(m: dict, s) -> str:
    if s.task == "inspection":
        return (
            f"mission completed, {m.get('bands_completed', 0)} bands, coverage "
            f"{m.get('coverage_fraction', math.nan):.0%}, "
            f"closest approach {m.get('min_clearance_m', math.nan):.2f} m"
        )
    if s.task == "net_following":
        return (
            f"followed the net for {m.get('along_net_distance_m', 0.0):.0f} m, max |crosstrack| "
            f"{m.get('crosstrack_true_max_abs_m', math.nan):.2f} m, closest approach "
            f"{m.get('min_clearance_m', math.nan):.2f} m"
        )
    return f"no collision, closest approach {m.get('min_clearance_m', math.nan):.2f} m"
