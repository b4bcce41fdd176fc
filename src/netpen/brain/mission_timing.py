"""Mission timing: predict how long the inspection takes, and choose the
travel direction and band order that finish soonest.

Everything here is the brain's own knowledge: its current estimate
(:mod:`netpen.brain.current_estimate`, never the simulator's current), its vehicle file's
damping (2.24) and its allocation's thrust authority per axis
(:class:`~netpen.brain.actuation.ControlStage`), the mission's parameters, and the nominal
collar circumference of the cage (the farm's specification, as an operator knows it; not the
scalloped or deformed outline the world simulates).

The along-net speed model (:func:`along_net_speed_mps`)
-------------------------------------------------------
Following a circular cage of radius R at the distance d_d, facing the net (bow along the
outward normal psi_n), travelling along the tangent t (psi_n + 90 deg to starboard, - 90 deg to
port). The averaged current V_c splits into c_n = V_c . n (onto the net, the vehicle holds its
distance against it) and c_a = V_c . t (along the travel direction). Through the water the
vehicle moves at u_r = -c_n (surge) and v_r = v - c_a (sway); the thrust this takes is the
damping of (2.24), X = (D_l,u + D_q,u |u_r|) u_r and Y = (D_l,v + D_q,v |v_r|) v_r. With
``surge_priority`` (brain/allocation.py) the distance (surge) is served first; a vectored
four-thruster layout shares its thrusters between surge and sway, so what is left for sway is
the diamond |X| / X_max + |Y| / Y_max <= 1, with ``reserve`` of each axis's authority in the
direction demanded (the rest is the waves'). The along-net speed is then the desired one,
U_d times the current speed-up of :func:`netpen.brain.sea.speed_factor`, or the speed whose
sway damping is the sway force left (:func:`netpen.brain.safety.holdable_speed_mps`) when that is
less.

The lap, the steps and the rest (:func:`predict_mission`)
---------------------------------------------------------
A lap is (360 + ``lap_margin_deg``) deg of net normal on the circle of radius R - d_d, its
time the integral of ds / v over it. A depth step is the depth ramp's time |dz| /
``depth_rate_mps`` (nothing when ``steps_along_net``: the step flies along the net, counted in
the next lap); the dive a step at the heave speed the vertical authority holds against the
damping; the ascent at ``ascend_rate_mps`` or slower. Waves are not in the model: the
prediction is of a calm sea with the estimated current, and is re-predicted after each lap
with the ratio of the laps flown to the laps predicted (:func:`repredict_s`).

What the choice decides (:func:`choose_direction`, :func:`choose_band_order`)
-----------------------------------------------------------------------------
The travel direction changes the lap time only when the cage and the current are not mirror
symmetric about the current's axis: reversing the travel flips c_a at every point and keeps
c_n, so for a uniform current round a circular cage (the model above) both directions take the
same time and the scenario's direction is kept (a tie within ``tie_fraction``). It matters
where the along-net speed differs between the two ways round, e.g. a current that differs with
the side (a sheltered side) or a cage whose outline is not symmetric. The band order matters
from the current depth: going down first and coming up last, or down to the deepest band at
once and stepping up, cover the same vertical distance, but the dive is thrust-limited while
the ascent is held to ``ascend_rate_mps`` (a safety rule): from the surface, bottom-up spends
the long vertical leg at the faster rate. With a depth-uniform current estimate (the brain
knows the current where it has been only) the laps cost the same in either order.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from netpen.brain.mission_events import EventCode
from netpen.brain.safety import holdable_speed_mps
from netpen.brain.sea import speed_factor


class VehicleTiming(NamedTuple):
    """What the prediction reads of the brain's vehicle and laws.

    Damping per DOF (2.24) of the brain's vehicle file, the allocation's authority per axis
    both ways (N), the desired speed and the sea laws that change the along-net speed.
    """

    damping_linear_u: float  # N s/m
    damping_linear_v: float
    damping_linear_w: float
    damping_quadratic_u: float  # N s^2/m^2
    damping_quadratic_v: float
    damping_quadratic_w: float
    forward_authority_x_n: float  # surge, forward (toward the net), N
    reverse_authority_x_n: float  # surge, backward, N
    authority_y_n: float  # sway to starboard, N
    authority_z_n: float  # heave, the weaker way, N
    speed_mps: float  # U_d, m/s
    reserve: float = 0.8  # share of the authority the current may take (the rest is the waves')
    authority_port_y_n: float = math.nan  # sway to port, N (NaN: as to starboard)


class MissionPrediction(NamedTuple):
    """A predicted mission time and its parts (all s)."""

    total_s: float  # predicted end of the mission, s from its start
    lap_s: float  # one band's lap (with the lap margin)
    laps_s: float  # every remaining lap
    steps_s: float  # the remaining depth steps
    ascend_s: float  # the ascent from the last band
    mean_speed_mps: float  # mean along-net speed over ground of a lap
    sign: float  # +1 starboard, -1 port: the direction predicted


def along_net_speed_mps(v: VehicleTiming, sea, net_heading_rad, sign: float, current_n: float,
                        current_e: float) -> np.ndarray:  # fmt: skip
    """The along-net speed over ground the vehicle makes facing the net along ``net_heading_rad``.

    Parameters
    ----------
    v : VehicleTiming
        The brain's vehicle, authority and U_d.
    sea : SeaParams
        The sea laws (``current_speedup``, ``max_speedup``, ``surge_priority``); its ``starboard``
        is replaced by ``sign``.
    net_heading_rad : numpy.ndarray or float
        Heading facing the net along its normal, rad, NED.
    sign : float
        +1 travel to starboard, -1 to port.
    current_n, current_e : float
        The brain's averaged current estimate, m/s, {n}.

    Returns
    -------
    numpy.ndarray
        Along-net speed over ground, m/s (>= 0), one per heading.
    """
    psi = np.atleast_1d(np.asarray(net_heading_rad, float))
    sea = sea._replace(starboard=sign > 0, speed_mps=v.speed_mps)
    out = np.empty(psi.shape)
    for i, h in enumerate(psi):
        onto = current_n * math.cos(h) + current_e * math.sin(h)  # c_n
        travel = h + sign * 0.5 * math.pi
        along = current_n * math.cos(travel) + current_e * math.sin(travel)  # c_a
        wanted = v.speed_mps * (
            speed_factor(sea, True, h, current_n, current_e) if sea.current_speedup else 1.0
        )
        u_r = -onto  # holding the distance: the water moves through the vehicle at -c_n
        x = (v.damping_linear_u + v.damping_quadratic_u * abs(u_r)) * u_r  # (2.24), + toward the net
        x_max = v.reserve * (v.forward_authority_x_n if x >= 0.0 else v.reverse_authority_x_n)
        share = max(0.0, 1.0 - abs(x) / x_max) if x_max > 0.0 else 0.0
        y_port = v.authority_y_n if math.isnan(v.authority_port_y_n) else v.authority_port_y_n
        y_left = v.reserve * (v.authority_y_n if sign > 0 else y_port) * share  # a vectored layout's diamond
        fastest = along + holdable_speed_mps(v.damping_linear_v, v.damping_quadratic_v, y_left)
        if along > wanted:  # the current alone carries it faster: the sway holds it back
            fastest = max(fastest, wanted)
        out[i] = max(0.0, min(wanted, fastest))
    return out


def lap_time_s(v: VehicleTiming, sea, radius_m: float, sign: float, current_n: float, current_e: float,
               lap_margin_deg: float = 0.0, n_points: int = 360) -> tuple[float, float]:  # fmt: skip
    """Time of one lap of (360 + ``lap_margin_deg``) deg round a circle of ``radius_m``.

    The integral of ds / v round the circle (midpoint rule, ``n_points``), the margin at the
    lap's mean rate.

    Parameters
    ----------
    v : VehicleTiming
        The brain's vehicle.
    sea : SeaParams
        The sea laws.
    radius_m : float
        Radius of the followed circle (the net's minus d_d), m.
    sign : float
        +1 starboard, -1 port.
    current_n, current_e : float
        The current estimate, m/s, {n}.
    lap_margin_deg : float
        Net normal swept beyond 360 deg, degrees.
    n_points : int
        Points of the integral.

    Returns
    -------
    lap_s : float
        Lap time, s (inf where the vehicle cannot move along the net).
    mean_speed_mps : float
        Mean along-net speed of the lap (its length over its time), m/s.
    """
    theta = (np.arange(n_points) + 0.5) * 2.0 * math.pi / n_points
    speed = along_net_speed_mps(v, sea, theta, sign, current_n, current_e)
    if np.any(speed <= 1e-6):
        return math.inf, 0.0
    ds = 2.0 * math.pi * radius_m / n_points
    lap = float(np.sum(ds / speed)) * (1.0 + lap_margin_deg / 360.0)
    return lap, 2.0 * math.pi * radius_m * (1.0 + lap_margin_deg / 360.0) / lap


def heave_speed_mps(v: VehicleTiming) -> float:
    """The vertical speed the heave authority holds against the damping (2.24), m/s."""
    return holdable_speed_mps(v.damping_linear_w, v.damping_quadratic_w, v.authority_z_n)


def vertical_time_s(v: VehicleTiming, mission, bands_m, depth_now_m: float) -> tuple[float, float, float]:
    """The vertical legs of flying ``bands_m`` in order from ``depth_now_m``.

    Parameters
    ----------
    v : VehicleTiming
        The brain's vehicle (the dive's heave speed).
    mission : MissionParams
        ``depth_rate_mps``, ``ascend_rate_mps``, ``steps_along_net``.
    bands_m : sequence of float
        The bands in the order flown, m.
    depth_now_m : float
        The depth now, m.

    Returns
    -------
    dive_s, steps_s, ascend_s : float
        The dive to the first band, the depth steps (0 with ``steps_along_net``), the ascent.
    """
    b = [float(x) for x in bands_m]
    # the dive at the depth ramp's rate at most: a big depth step is slower than the heave authority
    # says (the default inspection's 11.5 m dive took 615 s against the current)
    dive = abs(b[0] - depth_now_m) / min(heave_speed_mps(v), mission.depth_rate_mps)
    steps = (
        0.0
        if mission.steps_along_net
        else sum(abs(y - x) for x, y in zip(b[:-1], b[1:], strict=False)) / mission.depth_rate_mps
    )
    ascend = b[-1] / min(mission.ascend_rate_mps, heave_speed_mps(v))
    return dive, steps, ascend


def predict_mission(v: VehicleTiming, sea, mission, radius_m: float, bands_m, band: int, t_s: float,
                    depth_now_m: float, sign: float, current_n: float,
                    current_e: float) -> MissionPrediction:  # fmt: skip
    """The mission's predicted end, from band ``band`` (0-based, its lap not begun) at ``t_s``.

    Parameters
    ----------
    v : VehicleTiming
        The brain's vehicle.
    sea : SeaParams
        The sea laws.
    mission : MissionParams
        The mission (lap margin, rates).
    radius_m : float
        Radius of the followed circle, m.
    bands_m : sequence of float
        The bands in the order flown, m.
    band : int
        The band whose lap begins now.
    t_s : float
        Now, s from the mission's start.
    depth_now_m : float
        The depth now, m.
    sign : float
        +1 starboard, -1 port.
    current_n, current_e : float
        The current estimate, m/s, {n}.

    Returns
    -------
    MissionPrediction
    """
    lap, mean = lap_time_s(v, sea, radius_m, sign, current_n, current_e, mission.lap_margin_deg)
    rest = list(bands_m)[band:]
    dive, steps, ascend = vertical_time_s(v, mission, rest, depth_now_m)
    laps = lap * len(rest)
    return MissionPrediction(t_s + dive + laps + steps + ascend, lap, laps, steps, ascend, mean, sign)


def repredict_s(prediction: MissionPrediction, laps_flown_s: float, laps_predicted_s: float,
                t_s: float, bands_left: int, steps_left_s: float) -> float:  # fmt: skip
    """The mission's end re-predicted at ``t_s`` with what the laps flown so far took.

    The remaining laps are the predicted lap times the ratio of the laps flown to the laps
    predicted: the model's error so far (waves, the outline) is assumed to persist.

    Parameters
    ----------
    prediction : MissionPrediction
        The prediction made when the first lap began.
    laps_flown_s, laps_predicted_s : float
        Time the laps flown took, and the time predicted for them, s.
    t_s : float
        Now, s.
    bands_left : int
        Laps still to fly.
    steps_left_s : float
        The remaining depth steps, s.

    Returns
    -------
    float
        Predicted end of the mission, s.
    """
    ratio = laps_flown_s / laps_predicted_s if laps_predicted_s > 0.0 else 1.0
    return t_s + bands_left * prediction.lap_s * ratio + steps_left_s + prediction.ascend_s


def choose_direction(v: VehicleTiming, sea, radius_m: float, sign_now: float, current_n: float,
                     current_e: float, lap_margin_deg: float = 0.0,
                     tie_fraction: float = 0.01) -> tuple[float, float, float]:  # fmt: skip
    """The travel direction with the shorter predicted lap; ``sign_now`` on a tie.

    Parameters
    ----------
    v : VehicleTiming
        The brain's vehicle.
    sea : SeaParams
        The sea laws.
    radius_m : float
        Radius of the followed circle, m.
    sign_now : float
        The planned direction, +1 starboard, -1 port.
    current_n, current_e : float
        The current estimate, m/s, {n}.
    lap_margin_deg : float
        The lap margin, degrees.
    tie_fraction : float
        Laps closer than this fraction of each other are a tie.

    Returns
    -------
    sign : float
        The chosen direction.
    lap_s : float
        Its lap time, s.
    saving_s : float
        Per lap, what the other direction would take longer, s (0 on a tie).
    """
    now, _ = lap_time_s(v, sea, radius_m, sign_now, current_n, current_e, lap_margin_deg)
    other, _ = lap_time_s(v, sea, radius_m, -sign_now, current_n, current_e, lap_margin_deg)
    if other < now * (1.0 - tie_fraction):
        return -sign_now, other, now - other
    return sign_now, now, 0.0


def choose_band_order(v: VehicleTiming, mission, bands_m, depth_now_m: float) -> tuple[list[float], float]:
    """The band order (as planned, or reversed) whose vertical legs take less time from ``depth_now_m``.

    Parameters
    ----------
    v : VehicleTiming
        The brain's vehicle.
    mission : MissionParams
        Rates of the steps and the ascent.
    bands_m : sequence of float
        The planned bands, m.
    depth_now_m : float
        The depth now, m.

    Returns
    -------
    bands : list of float
        The bands in the order to fly.
    saving_s : float
        What the other order would take longer, s (0: the planned order is kept).
    """
    planned = [float(b) for b in bands_m]
    reverse = planned[::-1]
    t_planned = sum(vertical_time_s(v, mission, planned, depth_now_m))
    t_reverse = sum(vertical_time_s(v, mission, reverse, depth_now_m))
    if len(planned) > 1 and t_reverse < t_planned - 1.0:
        return reverse, t_planned - t_reverse
    return planned, 0.0


def vehicle_timing(
    vehicle, authority_n, reverse_authority_n, speed_mps: float, reserve: float
) -> VehicleTiming:
    """The :class:`VehicleTiming` of the brain's vehicle file and its allocation's authority.

    Parameters
    ----------
    vehicle : VehicleConfig
        The brain's vehicle (``D_linear``, ``D_quadratic``, (2.24)).
    authority_n, reverse_authority_n : numpy.ndarray, shape (4,)
        |[X, Y, Z, N]| the allocation delivers on each axis alone, positive and negative demand.
    speed_mps : float
        U_d, m/s.
    reserve : float
        Share of the authority the current may take.

    Returns
    -------
    VehicleTiming
    """
    D_l, D_q = vehicle.D_linear, vehicle.D_quadratic
    return VehicleTiming(
        float(D_l[0]), float(D_l[1]), float(D_l[2]), float(D_q[0]), float(D_q[1]), float(D_q[2]),
        float(authority_n[0]), float(reverse_authority_n[0]),
        float(authority_n[1]),
        float(min(authority_n[2], reverse_authority_n[2])),
        float(speed_mps), float(reserve), float(reverse_authority_n[1]),
    )  # fmt: skip


class MissionTimer:
    """The brain's mission timing: orders the bands before the dive, predicts (and with
    ``fastest`` chooses the direction) when the first lap begins, re-predicts after each lap;
    every step a typed event in the mission log.

    Parameters
    ----------
    brain : Brain
        The owner: its mission supervisor, current estimate, vehicle, allocation and sea laws
        (read), its :meth:`~netpen.brain.brain.Brain.set_direction` (called on a choice).
    """

    def __init__(self, brain):
        cfg = brain.config
        self.brain = brain
        self.fastest = cfg.mission_plan == "fastest"
        ctl = brain.control
        self.vehicle = vehicle_timing(
            cfg.vehicle, ctl.authority_n, ctl.reverse_authority_n, cfg.guidance.speed_mps, 1.0
        )
        c = cfg.net_circumference_m
        self.radius_m = None if c is None else c / (2.0 * math.pi) - cfg.guidance.distance_m
        self.ordered = False
        self.prediction: MissionPrediction | None = None
        self.lap_start_s = math.nan
        self.laps_flown_s = 0.0
        self.laps_predicted_s = 0.0

    def before(self, t_s: float, depth_m: float) -> None:
        """Before the supervisor's tick: on the first, the band order (``fastest``).

        Parameters
        ----------
        t_s : float
            Time, s.
        depth_m : float
            Depth, m.
        """
        if self.ordered:
            return
        self.ordered = True
        mission = self.brain.mission
        if not self.fastest:
            return
        bands, saving = choose_band_order(self.vehicle, mission.params, mission.bands, depth_m)
        if saving > 0.0:
            mission.bands = bands
            mission.plan = mission.plan._replace(bands_m=np.asarray(bands, np.float64))
        mission.note(t_s, EventCode.BANDS_ORDERED, bands[0], bands[-1], saving)

    def after(self, t_s: float, depth_m: float, events) -> None:
        """After the supervisor's tick: predict when the first lap begins, re-predict per lap.

        Parameters
        ----------
        t_s : float
            Time, s.
        depth_m : float
            Depth, m.
        events : sequence of MissionEvent
            The events of this tick.
        """
        mission, brain = self.brain.mission, self.brain
        for e in events:
            if e.code == EventCode.ACQUIRED and self.prediction is None:
                cur = brain.current.current_n_mps
                if cur is None or self.radius_m is None:
                    continue
                sea, sign = brain.sea.params, mission.sign
                if self.fastest:
                    sign, _, saving = choose_direction(
                        self.vehicle, sea, self.radius_m, sign, float(cur[0]), float(cur[1]),
                        mission.params.lap_margin_deg,
                    )  # fmt: skip
                    if sign != mission.sign:
                        brain.set_direction("starboard" if sign > 0 else "port")
                    mission.note(t_s, EventCode.DIRECTION_CHOSEN, sign, saving)
                self.prediction = predict_mission(
                    self.vehicle, brain.sea.params, mission.params, self.radius_m, mission.bands, 0, t_s,
                    depth_m, sign, float(cur[0]), float(cur[1]),
                )  # fmt: skip
                p = self.prediction
                mission.note(t_s, EventCode.MISSION_PREDICTED, p.total_s, p.lap_s, p.mean_speed_mps)
                self.lap_start_s = t_s
            elif e.code in (EventCode.LAP_DONE, EventCode.LAST_LAP_DONE) and self.prediction is not None:
                self.laps_flown_s += t_s - self.lap_start_s
                self.laps_predicted_s += self.prediction.lap_s
                self.lap_start_s = t_s
                band = mission.state.band if e.code == EventCode.LAP_DONE else len(mission.bands)
                rest = list(mission.bands)[max(band - 1, 0) :]
                _, steps, _ = vertical_time_s(self.vehicle, mission.params, rest, depth_m)
                total = repredict_s(
                    self.prediction, self.laps_flown_s, self.laps_predicted_s, t_s, len(mission.bands) - band,
                    steps if band < len(mission.bands) else 0.0,
                )  # fmt: skip
                mission.note(
                    t_s, EventCode.MISSION_REPREDICTED, total, self.laps_flown_s / self.laps_predicted_s
                )
            elif e.code == EventCode.AT_BAND and not mission.params.steps_along_net:
                self.lap_start_s = t_s
