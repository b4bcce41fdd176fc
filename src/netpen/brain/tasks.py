"""Reference generators, one per task: what the vehicle should do this tick.

- :class:`NetFollowingReferences`: the thesis's method; the net model is the
  single-ping plane fit (``plane``), the curved path through the past/present/future
  planes of (6.16) (``curved``), or the multi-ping hit map that anticipates corners
  (``map``, :mod:`netpen.brain.net_map`);
- :class:`PathReferences`: a waypoint path (straight lines or a cubic spline) with
  the heading at a chosen angle to it (10.2), on acoustic positioning;
- reference tracking needs no generator: a :class:`~netpen.brain.references.ReferenceSchedule`.

Net following passes no reference accelerations: its psi_d changes in steps at
each ping, and differentiating it would kick the yaw thrusters. Fewer than three
valid beams: hold the last net estimate (phase "hold"). No fit for
``net_timeout_s``: stop along-net motion and hover (phase "lost"). No net estimate: hover
for :data:`SEARCH_AFTER_S` (phase "wait": the DVL's first pings), then search open water as
the inspection's search does, an expanding square at :data:`SEARCH_SPEED_MPS` from the heading
the vehicle had, its bow turning round as it goes so that the forward DVL looks every way
(:func:`search_references`; phase "search"), under the safety floor like everything else. Where the sea is
beyond the vehicle, :func:`netpen.brain.tick.net_task_references` leaves the net (phases
"abort", then "aborted" at the surface).

Net following's step is written once, as the compiled :func:`net_following_step` over
the record :class:`NetFollowingParams` (the compiled engine calls it too);
:class:`NetFollowingReferences` owns its parameters, the LOS state and the hit map; the net
models answer through :class:`NetModelInputs` (the curved path's crosstrack is the compiled
:func:`curved_crosstrack`, gathered with the feedforward's future plane and the hit map's
nearer line, :func:`netpen.brain.net_map.map_nearest`, by
:func:`netpen.brain.tick.net_model_inputs`). Path
following's step likewise: the compiled :func:`path_step` over :class:`PathParams` and the
path's record (:class:`~netpen.brain.paths.PathRecord`), owned by :class:`PathReferences`.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from netpen._jit import njit
from netpen.brain.guidance import (
    CrabbingLos,
    GuidanceParams,
    NetFollowingGuidance,
    feedforward_term_m,
    los_step,
    path_crosstrack_m,
    side_angle_rad,
)
from netpen.brain.navigation import leading_beams
from netpen.brain.net_map import DEVIATION_M, NEIGHBOURHOOD_M, MapParams, NetPointMap
from netpen.brain.paths import Path, PathRecord, curved_path_record, path_closest_theta, path_point
from netpen.brain.references import (
    REF_DEPTH_D,
    REF_PSI_D,
    REF_PSI_RATE_D,
    REF_RELATIVE,
    REF_SIZE,
    REF_U_D,
    REF_V_D,
    REF_Y_E,
    References,
    hold_references,
)
from netpen.frames import wrap_angle
from netpen.messages import PositionMessage

# net following's phases, by code (0: "init", before attitude and depth arrive)
NET_PHASES = ("init", "wait", "lost", "follow", "hold", "search", "abort", "aborted")
WAIT, LOST, FOLLOW, HOLD, SEARCH, ABORT, ABORTED = range(1, 8)
SEARCH_AFTER_S = 5.0  # no net estimate this long (25 pings at 5 Hz): the net is not in view, search
SEARCH_SPEED_MPS = 0.2  # the open-water search's speed through the water (the inspection's default)
SEARCH_LEG_S = 60.0  # the search's unit leg (the inspection's default)
# The search turns the bow round as it goes: blind, the forward DVL sees only ahead, and a current
# the brain cannot sense yet carries the vehicle onto a wall behind it. One turn in 9 s: drifting at
# the Argus Mini's 0.5 m/s holding capability the vehicle closes 4.5 m a turn, less than the DVL's
# 6 m range less the 1 m floor, so the bow passes a wall before the vehicle reaches it.
SEARCH_YAW_RATE_RADPS = math.radians(40.0)
# path following's phases, by code
PATH_PHASES = ("wait", "track", "done")
PATH_WAIT, PATH_TRACK, PATH_DONE = range(3)
PATH_WINDOW = 0.5  # theta* is searched within this of the last tick's (in theta)
PATH_END_TOLERANCE = 1e-6  # theta* this close to the last waypoint's: the path is done


class NetFollowingParams(NamedTuple):
    """What :func:`net_following_step` reads of the guidance parameters (:class:`GuidanceParams`)."""

    distance_m: float  # d_d
    depth_m: float  # z_d
    starboard: bool  # the travel direction
    yaw_bias_rad: float  # the heading offset toward the travel direction (look_ahead_yaw)
    relative_velocity: bool  # references through the water (7.10)
    feedforward_rho_m: float  # rho of (7.12); 0: off
    net_timeout_s: float  # no fit for longer: "lost"
    dt_s: float  # the brain's tick
    curved: bool  # the net model is the curved path (6.16)-(6.22) ...
    compare_net_models: bool  # ... or its crosstrack is computed for the telemetry only
    along_track_gain_m: float  # Lambda of (6.16)


class NetModelInputs(NamedTuple):
    """What a net model other than the plane answers (NaN: nothing, the plane's answer stands)."""

    map_distance_m: float = math.nan  # the hit map's distance and normal heading (the "map" model)
    map_heading_rad: float = math.nan
    future_heading_rad: float = math.nan  # psi_f of the future plane, for the feedforward (7.12)
    curved_y_e_m: float = math.nan  # the curved path's crosstrack and normal heading (6.16)-(6.22)
    curved_heading_rad: float = math.nan


PLANE = NetModelInputs()  # the plane model: nothing else to say


@njit
def curved_crosstrack(p: NetFollowingParams, past_heading_rad, heading_rad, future_heading_rad,
                      past_distance_m, distance_m, future_distance_m) -> tuple[float, float]:  # fmt: skip
    """The curved-path method (6.16)-(6.22): the spline through the past, present and future
    planes' points, its closest point to the CO, the crosstrack there and psi_d on its tangent.

    Parameters
    ----------
    p : NetFollowingParams
        The guidance parameters (d_d, the direction, Lambda).
    past_heading_rad, heading_rad, future_heading_rad : float
        The three planes' net-normal headings toward the net, rad, NED.
    past_distance_m, distance_m, future_distance_m : float
        Their distances from the CO, m.

    Returns
    -------
    crosstrack_m : float
        y_e (6.20) at the closest point, m, positive right of travel.
    psi_d_rad : float
        The heading at alpha to the path's tangent (6.22), rad, NED.
    """
    path = curved_path_record(
        (past_heading_rad, heading_rad, future_heading_rad),
        (past_distance_m - p.distance_m, distance_m - p.distance_m, future_distance_m - p.distance_m),
        p.along_track_gain_m, p.starboard,
    )  # fmt: skip
    # the path runs in the travel direction; the CO is the origin of the waypoint frame
    theta = path_closest_theta(path, 0.0, 0.0, 1.0, 1.0)
    _, _, gamma_p, y_e, _ = path_point(path, theta, 0.0, 0.0)
    return y_e, wrap_angle(gamma_p + side_angle_rad(p.starboard))  # (6.22)


@njit
def expanding_square_leg(elapsed_legs: float) -> int:
    """Index of the leg flown after ``elapsed_legs`` unit legs of an expanding-square search
    (the search-and-rescue pattern): legs of 1, 1, 2, 2, 3, 3, ... units, each turning 90 deg,
    so the vehicle spirals outward instead of retracing one square.

    Parameters
    ----------
    elapsed_legs : float
        Time searched, in unit legs.

    Returns
    -------
    int
        The leg (its heading is the start's plus 90 deg per leg).
    """
    leg, start = 0, 0.0
    while start + (leg // 2 + 1) <= elapsed_legs:
        start += leg // 2 + 1
        leg += 1
    return leg


@njit
def search_references(refs, leg_heading_rad, speed_mps, depth_m, psi_rad, t_s) -> None:
    """Write the open-water search's references: through the water at ``speed_mps`` toward the
    leg's heading while the bow turns round at :data:`SEARCH_YAW_RATE_RADPS` (the constant's
    comment says why); compiled.

    Parameters
    ----------
    refs : numpy.ndarray, shape (REF_SIZE,)
        The references array, written in place.
    leg_heading_rad : float
        The direction the leg goes, rad, NED.
    speed_mps : float
        The speed through the water, m/s.
    depth_m : float
        Depth, m.
    psi_rad : float
        The present heading, rad, NED (the leg's velocity in the body frame).
    t_s : float
        Time, s (the bow's heading turns with it).
    """
    psi_d = wrap_angle(leg_heading_rad + SEARCH_YAW_RATE_RADPS * t_s)
    hold_references(refs, psi_d, speed_mps * math.cos(leg_heading_rad - psi_rad), depth_m)
    refs[REF_V_D] = speed_mps * math.sin(leg_heading_rad - psi_rad)
    refs[REF_PSI_RATE_D] = SEARCH_YAW_RATE_RADPS


@njit
def net_following_step(p: NetFollowingParams, los_p, los_state, t_s, psi_rad, have_estimate, t_fit_s, fresh,
                       net_heading_rad, distance_m, model: NetModelInputs, search_heading_rad, unseen_s,
                       speed_scale, u_err, v_err, refs):  # fmt: skip
    """Net following's references from the net estimate: the phase, and ``refs`` written.

    No estimate: hover on ``search_heading_rad`` ("wait") for :data:`SEARCH_AFTER_S`, then the
    expanding-square search from it ("search"); no fit for ``net_timeout_s``: hover
    facing the last net ("lost"); else "follow" (a fresh fit) or "hold" (the held one): psi_d on
    the net normal (7.1), the crosstrack from the distance (7.11) (with the feedforward (7.12),
    or the curved path's), u_d and v_d from the LOS law (7.2)/(7.10) with the supervisor (7.14).

    Parameters
    ----------
    p : NetFollowingParams
        The guidance parameters.
    los_p : LosParams
        The LOS law's parameters.
    los_state : LosState
        The LOS law's state.
    t_s : float
        Time, s.
    psi_rad : float
        Heading, rad, NED.
    have_estimate : bool
        Whether there is a net estimate.
    t_fit_s : float
        Time of its fit, s.
    fresh : bool
        Whether the estimate's fit is fresh.
    net_heading_rad : float
        The estimate's net-normal heading toward the net, rad, NED.
    distance_m : float
        The distance guidance reads, m.
    model : NetModelInputs
        The map's or the curved path's answer (:data:`PLANE`: none).
    search_heading_rad : float
        The heading when the net went out of view (or of the first tick), rad, NED.
    unseen_s : float
        How long there has been no estimate, s.
    speed_scale : float
        Scale in [0, 1] on the along-path speed.
    u_err, v_err : float
        (u - u_d, v - v_d) against the last references, m/s, body frame, for the supervisor (7.14).
    refs : numpy.ndarray, shape (REF_SIZE,)
        The references, written in place (depth z_d).

    Returns
    -------
    phase : int
        WAIT, SEARCH, LOST, FOLLOW or HOLD.
    distance_m : float
        The distance the crosstrack was made from, m (NaN while waiting or lost).
    los_state : LosState
        The LOS law's new state.
    """
    if not have_estimate:
        if unseen_s < SEARCH_AFTER_S:
            hold_references(refs, search_heading_rad, 0.0, p.depth_m)
            return WAIT, math.nan, los_state
        leg = expanding_square_leg((unseen_s - SEARCH_AFTER_S) / SEARCH_LEG_S)
        leg_heading = wrap_angle(search_heading_rad + leg * math.pi / 2)
        search_references(refs, leg_heading, SEARCH_SPEED_MPS, p.depth_m, psi_rad, t_s)
        return SEARCH, math.nan, los_state
    if t_s - t_fit_s > p.net_timeout_s:
        hold_references(refs, net_heading_rad, 0.0, p.depth_m)
        return LOST, math.nan, los_state
    phase = FOLLOW if fresh else HOLD
    heading = net_heading_rad
    if not math.isnan(model.map_distance_m):
        distance_m, heading = model.map_distance_m, model.map_heading_rad
    if not math.isnan(model.curved_y_e_m):
        y_e, normal = model.curved_y_e_m, model.curved_heading_rad
    else:
        normal = heading
        y_e = path_crosstrack_m(distance_m, p.distance_m, p.starboard)  # (7.11)
        if p.feedforward_rho_m > 0 and not math.isnan(model.future_heading_rad):  # (7.12)
            y_e = y_e + feedforward_term_m(
                heading, model.future_heading_rad, p.feedforward_rho_m, p.starboard
            )
    psi_d = wrap_angle(normal + p.yaw_bias_rad)  # (7.1)
    u_d, v_d, los_state = los_step(los_p, los_state, psi_rad, psi_d, y_e, p.dt_s, speed_scale, u_err, v_err)
    for i in range(REF_SIZE):
        refs[i] = 0.0
    refs[REF_PSI_D], refs[REF_U_D], refs[REF_V_D], refs[REF_DEPTH_D], refs[REF_Y_E] = (
        psi_d,
        u_d,
        v_d,
        p.depth_m,
        y_e,
    )
    refs[REF_RELATIVE] = 1.0 if p.relative_velocity else 0.0
    return phase, distance_m, los_state


class NetFollowingReferences:
    """Net-following references from the net estimate, with the net model chosen: the owner of
    :func:`net_following_step`'s parameters (``record``) and of the LOS law, the hit map and the
    curved path.

    Parameters
    ----------
    params : GuidanceParams
        Guidance parameters (distance, speed, depth, direction, LOS, supervisor).
    net_model : {"plane", "curved", "map"}
        The single-ping plane fit, the curved path through the past/present/future planes
        (6.16)-(6.22), or the multi-ping hit map (:class:`~netpen.brain.net_map.NetPointMap`).
    along_track_gain_m : float
        Along-track scale of the curved path's control points, m (see
        :func:`~netpen.brain.paths.curved_path_from_planes`).
    map_memory_s : float
        How long the map model keeps a ping's hits, s.
    compare_net_models : bool
        Also compute the curved-path crosstrack for telemetry when it does not steer.
    net_timeout_s : float
        With no fit for longer than this, s, the phase is "lost" and the vehicle hovers.
    dt_s : float
        Brain tick, s.
    """

    def __init__(
        self,
        params: GuidanceParams,
        net_model: str,
        along_track_gain_m: float,
        map_memory_s: float,
        compare_net_models: bool,
        net_timeout_s: float,
        dt_s: float,
    ):
        self.params = params
        self.net_model = net_model
        self.along_track_gain_m = along_track_gain_m
        self.compare_net_models = compare_net_models
        self.net_timeout_s = net_timeout_s
        self.dt_s = dt_s
        self.guidance = NetFollowingGuidance(params)
        self.map_memory_s = map_memory_s
        self._set_record()
        self.net_map = NetPointMap(self.map_record)
        self.reset()

    def _set_record(self) -> None:
        g = self.params
        self.record = NetFollowingParams(
            float(g.distance_m), float(g.depth_m), g.direction == "starboard",
            float(self.guidance.yaw_bias_rad), bool(g.relative_velocity), float(g.feedforward_rho_m),
            float(self.net_timeout_s), float(self.dt_s), self.net_model == "curved",
            bool(self.compare_net_models), float(self.along_track_gain_m),
        )  # fmt: skip
        lead_a, lead_b = leading_beams(g.direction)
        self.map_record = MapParams(
            self.net_model == "map", float(self.map_memory_s), NEIGHBOURHOOD_M, DEVIATION_M, lead_a, lead_b
        )

    def retarget(self, params: GuidanceParams) -> None:
        """New guidance parameters from the operator (:meth:`NetFollowingGuidance.retarget`).

        Parameters
        ----------
        params : GuidanceParams
            The new guidance parameters.
        """
        self.params = params
        self.guidance.retarget(params)
        self._set_record()
        self.net_map.params = self.map_record  # the leading beams of the new direction

    def reset(self) -> None:
        """Reset the guidance and empty the map."""
        self.guidance.reset()
        self.net_map.reset()

    def hover(self, heading_rad: float | None) -> References:
        """References that hold heading and depth with no horizontal motion.

        Parameters
        ----------
        heading_rad : float or None
            Heading to hold, rad, NED.

        Returns
        -------
        References
            psi_d, u_d = v_d = 0, z_d from the parameters.
        """
        return self.guidance.hover(heading_rad)


class PathParams(NamedTuple):
    """What :func:`path_step` reads: the path and the guidance parameters path following uses."""

    path: PathRecord  # the waypoint path, m, north-east
    heading_offset_rad: float  # alpha of (7.1): the heading relative to the path tangent
    depth_m: float  # z_d
    speed_mps: float  # U_d along the path
    relative_velocity: bool  # references through the water (7.10)
    dt_s: float  # the brain's tick


@njit
def path_step(p: PathParams, los_p, los_state, theta_prev, psi_rad, have_position, north_m, east_m,
              hover_heading_rad, speed_scale, u_err, v_err, refs):  # fmt: skip
    """Path following's references (10.2) from the acoustic position: the phase, and ``refs`` written.

    No position yet: hover on ``hover_heading_rad`` ("wait"). Else the closest path point theta*
    (6.21) near the last one, psi_d at alpha to its tangent (7.1), the crabbing LOS (7.2)/(7.10)
    on its crosstrack (6.20) with the supervisor (7.14) and the path's curvature times the speed
    fed forward as the yaw rate ("track"); at the path's end zero velocity ("done").

    Parameters
    ----------
    p : PathParams
        The path and the guidance parameters.
    los_p : LosParams
        The LOS law's parameters (alpha = ``p.heading_offset_rad``).
    los_state : LosState
        The LOS law's state.
    theta_prev : float
        theta* of the last tick (NaN: none yet, the whole path is searched).
    psi_rad : float
        Heading, rad, NED.
    have_position : bool
        Whether a position fix has come.
    north_m, east_m : float
        The latest position fix, m, NED.
    hover_heading_rad : float
        Heading to hold while waiting for a position, rad, NED.
    speed_scale : float
        Scale in [0, 1] on the along-path speed.
    u_err, v_err : float
        (u - u_d, v - v_d) against the last references, m/s, body frame, for the supervisor (7.14).
    refs : numpy.ndarray, shape (REF_SIZE,)
        The references, written in place.

    Returns
    -------
    phase : int
        PATH_WAIT, PATH_TRACK or PATH_DONE.
    theta : float
        theta* of this tick (``theta_prev`` while waiting).
    crosstrack_m : float
        The crosstrack (6.20), m, positive right of travel (NaN while waiting).
    los_state : LosState
        The LOS law's new state.
    """
    if not have_position:
        hold_references(refs, hover_heading_rad, 0.0, p.depth_m)
        return PATH_WAIT, theta_prev, math.nan, los_state
    theta = path_closest_theta(p.path, north_m, east_m, theta_prev, PATH_WINDOW)
    _, _, gamma_p, y_e, curvature = path_point(p.path, theta, north_m, east_m)
    psi_d = wrap_angle(gamma_p + p.heading_offset_rad)  # (7.1)
    for i in range(REF_SIZE):
        refs[i] = 0.0
    refs[REF_PSI_D], refs[REF_DEPTH_D], refs[REF_Y_E] = psi_d, p.depth_m, y_e
    if theta >= p.path.theta_max - PATH_END_TOLERANCE:
        return PATH_DONE, theta, y_e, los_state
    u_d, v_d, los_state = los_step(los_p, los_state, psi_rad, psi_d, y_e, p.dt_s, speed_scale, u_err, v_err)
    refs[REF_U_D], refs[REF_V_D] = u_d, v_d
    refs[REF_PSI_RATE_D] = curvature * (p.speed_mps * speed_scale)
    refs[REF_RELATIVE] = 1.0 if p.relative_velocity else 0.0
    return PATH_TRACK, theta, y_e, los_state


class PathReferences:
    """Path following (10.2): the owner of :func:`path_step`'s parameters (``record``), of its
    LOS law and of the last closest point.

    Parameters
    ----------
    params : GuidanceParams
        Guidance parameters (speed, depth, LOS, supervisor).
    path : Path
        The waypoint path, m, north-east.
    heading_offset_rad : float
        Heading relative to the path tangent, rad (alpha of (7.1)).
    dt_s : float
        Brain tick, s.
    """

    def __init__(self, params: GuidanceParams, path: Path, heading_offset_rad: float, dt_s: float):
        self.params = params
        self.path = path
        self.heading_offset_rad = heading_offset_rad
        self.dt_s = dt_s
        self.los = CrabbingLos(params, heading_offset_rad)
        self.record = PathParams(
            path.record, float(heading_offset_rad), float(params.depth_m), float(params.speed_mps),
            bool(params.relative_velocity), float(dt_s),
        )  # fmt: skip
        self.reset()

    def reset(self) -> None:
        """Reset the LOS law and forget the path parameter of the last closest point."""
        self.los.reset()
        self.theta = math.nan

    def step(
        self,
        psi: float,
        position: PositionMessage | None,
        hover_heading_rad: float,
        speed_scale: float,
        velocity_error: tuple[float, float],
        refs: np.ndarray,
        extra: dict,
    ) -> str:
        """The phase, with the references written (:func:`path_step`): "wait" (no position yet),
        "track" or "done".

        Writes ``north_est_m``, ``east_est_m`` and ``ye_path_m`` into ``extra`` once there is a
        position.

        Parameters
        ----------
        psi : float
            Heading, rad, NED.
        position : PositionMessage or None
            Latest acoustic position (north, east in m, NED); None: none yet.
        hover_heading_rad : float
            Heading to hold while waiting for a position, rad, NED.
        speed_scale : float
            Scale in [0, 1] on the along-path speed.
        velocity_error : tuple of float
            (u - u_d, v - v_d), m/s, body frame, for the supervisor (7.14).
        refs : numpy.ndarray, shape (REF_SIZE,)
            The references, written in place: heading (with the feedforward rate curvature
            times speed), velocity and depth; zero velocity once the path is done.
        extra : dict
            Telemetry dictionary, filled in place.

        Returns
        -------
        str
            "wait", "track" or "done" (the end of the path reached).
        """
        have = position is not None
        north, east = (float(position.north_m), float(position.east_m)) if have else (math.nan, math.nan)
        phase, self.theta, y_e, self.los.state = path_step(
            self.record, self.los.record, self.los.state, self.theta, float(psi), have, north, east,
            float(hover_heading_rad), float(speed_scale), float(velocity_error[0]), float(velocity_error[1]),
            refs,
        )  # fmt: skip
        if have:
            extra["north_est_m"], extra["east_est_m"], extra["ye_path_m"] = north, east, y_e
        return PATH_PHASES[phase]
