"""The brain's glue, written once: what a DVL message and an ESC report do, the order of a
control tick, the notes the mission hears, which references each mission mode asks for, and
the telemetry row.

Every piece is a compiled function over named records: the front end's readings ``F``
(:mod:`netpen.brain.frontend`), the raw fit ``R`` (:mod:`netpen.brain.navigation`), the
filter ``N`` (:mod:`netpen.brain.estimator`), the control stage ``C``
(:mod:`netpen.brain.actuation`) and this module's tick state ``B`` (the hover heading, the
last references, the escape heading, the queued notes), each an array whose every slot has a
name (arrays: a call from python costs no boxing), and the laws' NamedTuple states and
parameters. :class:`~netpen.brain.brain.Brain` calls them one by one, with what only the python
brain has in between (the operator, the
payload's findings, mission timing); :func:`brain_tick` is the same tick, call for call, for
the tasks the compiled engine runs (net following, path following, reference tracking and the
inspection, ``sim/compiled.py``), with the parameters :class:`BrainSetup` the brain builds
(:meth:`~netpen.brain.brain.Brain.setup`).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from netpen._jit import njit
from netpen.brain.actuation import (
    BACK_OFF_SPEED_MPS,
    C_FAILED,
    C_FF_X,
    C_FF_Y,
    C_HSCALE,
    C_SAFE_ACTIVE,
    C_SAFE_ALPHA,
    C_SAFE_BEYOND_T,
    C_SAFE_CLOSING,
    C_SAFE_CURRENT_RAD,
    C_SAFE_D_LAST,
    C_SAFE_FORCE,
    C_SAFE_LIMIT,
    C_SAFE_MARGIN,
    C_SAFE_NORMAL,
    C_SAFE_ONTO,
    C_SAFE_PING_TS,
    C_SAFE_PINGS,
    C_SAFE_PINNED_T,
    C_SAFE_RATE,
    C_SAFE_T_LAST,
    C_SPEED_SCALE,
    ControlParams,
    control_tick,
    safety_heading,
    safety_store,
    sliding_telemetry,
)
from netpen.brain.actuation import ORDER as CONTROL_ORDER
from netpen.brain.current_estimate import (
    REPORT_CHANGED,
    REPORT_FIRST,
    CurrentParams,
    current_report,
    current_update,
)
from netpen.brain.estimator import (
    N_CAND_PSI,
    N_CAND_T,
    N_FROZEN,
    N_HAVE_CAND,
    N_REJECT_RUN,
    N_REJECTED,
    N_REPEATS,
    N_TFIT,
    NAV_COASTING,
    NAV_OK,
)
from netpen.brain.frontend import (
    F_CLOSEST,
    F_DEPTH,
    F_EAST,
    F_HAVE_ATT,
    F_HAVE_DEPTH,
    F_HAVE_POS,
    F_HAVE_WATER,
    F_HIT_X,
    F_HIT_Y,
    F_HITS_T,
    F_NORTH,
    F_PITCH,
    F_R,
    F_ROLL,
    F_VX,
    F_VY,
    F_WX,
    F_WY,
    F_YAW,
    front_closest_return,
    front_depth_rate,
    front_feedback_velocity,
    front_hits,
    front_net_track,
    front_velocity_fresh,
    front_velocity_stale,
    front_water_track,
)
from netpen.brain.guidance import LosParams, feedforward_term_m, path_crosstrack_m
from netpen.brain.mission import mission_abort, mission_escape, mission_note, mission_step
from netpen.brain.mission_events import EventCode
from netpen.brain.mission_plan import MissionPlan
from netpen.brain.mission_records import (
    FOLLOW,
    MODE_BACK_OFF,
    MODE_ESCAPE,
    MODE_FOLLOW,
    MODE_SEARCH,
    PHASES,
    STEP_DEPTH,
    MissionInputs,
    MissionParams,
)
from netpen.brain.mission_records import NAV_COASTING as MISSION_NAV_COASTING
from netpen.brain.mission_records import NAV_DVL_FROZEN as MISSION_NAV_DVL_FROZEN
from netpen.brain.mission_records import NAV_LOST as MISSION_NAV_LOST
from netpen.brain.mission_records import NAV_OK as MISSION_NAV_OK
from netpen.brain.mission_records import NAV_SEARCHING as MISSION_NAV_SEARCHING
from netpen.brain.navigation import FIT_D_FUTURE, FIT_D_PAST, FIT_PSI_FUTURE, FIT_PSI_PAST
from netpen.brain.net_map import MapParams, map_add_ping, map_nearest, map_propagate
from netpen.brain.net_navigation import (
    NavParams,
    fit_distance_m,
    navigation_predict,
    navigation_status,
    navigation_update,
    navigation_velocity,
    net_estimate,
    sanitise,
)
from netpen.brain.references import (
    REF_DEPTH_D,
    REF_PSI_D,
    REF_RELATIVE,
    REF_SIZE,
    REF_U_D,
    REF_V_D,
    hold_references,
    schedule_references,
)
from netpen.brain.safety import (
    NO_BOUND,
    SAFETY_MAX_RATE_MPS,
    SAFETY_RATE_TIME_S,
    SAFETY_RAW_PINGS,
    SafetyParams,
    confirmed_return_m,
    failure_row,
    nearest_return_m,
    normal_angle_rad,
    safety_bound,
)
from netpen.brain.sea import SeaParams, sea_on, sea_sample, sea_tick, wave_excursion_m, wave_frequency_radps
from netpen.brain.tasks import ABORT as NET_ABORT
from netpen.brain.tasks import ABORTED as NET_ABORTED
from netpen.brain.tasks import (
    NET_PHASES,
    PATH_PHASES,
    PLANE,
    NetFollowingParams,
    NetModelInputs,
    PathParams,
    curved_crosstrack,
    net_following_step,
    path_step,
    search_references,
)
from netpen.brain.telemetry import TELEMETRY_KEYS
from netpen.dvl_geometry import beam_points_d
from netpen.frames import wrap_angle

# a candidate plane this young (the filter's first clean fit, waiting for a second to confirm
# it) stops the search's turn: the bow holds on it until the filter trusts it
SEARCH_LOOK_S = 2.0

# -- the phases a tick reports, by code: net following's, then the mission's (its own codes map
# onto these), then reference tracking's (path following's are among them); the operator's are the
# python brain's
# one code per name: net following and the inspection share search, follow, abort and aborted
PHASE_NAMES = NET_PHASES + tuple(p for p in PHASES if p not in NET_PHASES) + ("track",)
MISSION_TO_PHASE = np.array([PHASE_NAMES.index(p) for p in PHASES], np.int64)
PATH_TO_PHASE = np.array([PHASE_NAMES.index(p) for p in PATH_PHASES], np.int64)
PHASE_SEARCH = PHASE_NAMES.index("search")
PHASE_DONE, PHASE_ABORTED = PHASE_NAMES.index("done"), PHASE_NAMES.index("aborted")
PHASE_TRACK = PHASE_NAMES.index("track")  # reference tracking
# the estimator's status codes (netpen.brain.estimator.NAV_STATUS) as the supervisor numbers them
NAV_TO_MISSION = np.array([MISSION_NAV_SEARCHING, MISSION_NAV_SEARCHING, MISSION_NAV_OK, MISSION_NAV_LOST,
                           MISSION_NAV_COASTING, MISSION_NAV_DVL_FROZEN], np.int64)  # fmt: skip
DVL_BEAM_REJECTED, CURRENT, CURRENT_CHANGED, VELOCITY_LOST, DVL_NAN_RANGES = (
    int(EventCode.DVL_BEAM_REJECTED), int(EventCode.CURRENT), int(EventCode.CURRENT_CHANGED),
    int(EventCode.VELOCITY_LOST), int(EventCode.DVL_NAN_RANGES),
)  # fmt: skip
THRUSTERS_REPORT_FAILURE, THRUSTERS_HEALTHY, ESCAPE_THRUSTERS_FAILED, THRUSTERS_FAILED, ESCAPE_CURRENT = (
    int(EventCode.THRUSTERS_REPORT_FAILURE), int(EventCode.THRUSTERS_HEALTHY),
    int(EventCode.ESCAPE_THRUSTERS_FAILED), int(EventCode.THRUSTERS_FAILED), int(EventCode.ESCAPE_CURRENT),
)  # fmt: skip
# net following leaves the net as the inspection's escape does: its ascent lead and surface
LEAVE_LEAD_M, LEAVE_SURFACE_M = MissionParams().ascend_lead_m, MissionParams().surface_depth_m
# net following leaves a net it has lost for this long (the inspection's lost-net timeout)
LEAVE_LOST_S = MissionParams().lost_net_timeout_s
HIT_MAX_AGE_S = 1.0  # the safety floor trusts beam hits this young (five pings at 5 Hz)

# -- the tick state: one float array, a name for every slot ---------------------------------------
(
    B_HOVER, B_HAVE_HOVER,  # the heading of the first tick, held while there is no net yet (rad)
    B_ESCAPE,  # the NED direction an escape pushes in, rad (NaN: not escaping)
    B_BEAMS_NOTED,  # bit j set: beam j's failure was noted for the mission
    B_D_GUIDE,  # the distance guidance reads with the sea laws (wave-filtered, minus the margin), m
    B_HAVE_REFS,  # whether B_LAST_REFS holds a tick's references
    B_N_NOTES,  # notes queued for the mission's next tick
    B_PATH_THETA,  # path following's theta* of the last tick (NaN: none yet)
    # the curved path's answer, computed once per fit: the fit's time (NaN: none), y_e (m), psi_d (rad)
    B_CURVED_T, B_CURVED_YE, B_CURVED_PSI,
) = range(11)  # fmt: skip
B_LAST_REFS = 11  # the last tick's references [REF_SIZE] (the REF_* slots)
B_NOTES = B_LAST_REFS + REF_SIZE  # the queued notes, NOTES_MAX rows of (t_s, code, argument)
NOTES_MAX = 8  # (identical notes are queued once: a tick sees at most a few)
(
    B_UNSEEN_T, B_UNSEEN_PSI,  # since when net following has no estimate (s; NaN: it has), the heading then
    # when net following left the net (s; NaN: not), the heading it left on (rad, NED), until when
    # it pushes away (s; infinite: to the surface), and whether it has reached the surface (0/1)
    B_LEFT_T, B_LEFT_HEADING, B_PUSH_UNTIL, B_SURFACED,
) = range(B_NOTES + 3 * NOTES_MAX, B_NOTES + 3 * NOTES_MAX + 6)  # fmt: skip
B_SIZE = B_NOTES + 3 * NOTES_MAX + 6

# -- the slots of a telemetry row (TELEMETRY_KEYS) this module fills ------------------------------
(
    T_D_EST, T_YE_EST, T_PSI_D, T_PSI_N_EST, T_U_D, T_V_D, T_DEPTH_D, T_U_EST, T_V_EST, T_UR_EST, T_VR_EST,
    T_BEAMS, T_AGE, T_TAU_X, T_TAU_Y, T_TAU_Z, T_TAU_N, T_HSCALE, T_SPEED_SCALE, T_GAMMA, T_Y_INT, T_STALE,
    T_D_FIT, T_NAV_AGE, T_NAV_REJECTED, T_BAND, T_FF_X, T_FF_Y, T_MARGIN, T_WAVE_PERIOD,
) = (TELEMETRY_KEYS.index(k) for k in (
    "d_est_m", "ye_est_m", "psi_d_rad", "psi_n_est_rad", "u_d_mps", "v_d_mps", "depth_d_m", "u_est_mps",
    "v_est_mps", "ur_est_mps", "vr_est_mps", "beams_used", "estimate_age_s", "tau_cmd_x_n", "tau_cmd_y_n",
    "tau_cmd_z_n", "tau_cmd_n_nm", "horizontal_scale", "speed_scale", "supervisor_gamma", "y_int_m",
    "velocity_stale", "d_fit_m", "nav_time_since_fit_s", "nav_rejected_beams", "mission_band", "tau_ff_x_n",
    "tau_ff_y_n", "d_margin_m", "wave_period_s",
))  # fmt: skip
T_NORTH_EST, T_EAST_EST, T_YE_PATH = (
    TELEMETRY_KEYS.index(k) for k in ("north_est_m", "east_est_m", "ye_path_m")
)
T_PSI_F, T_YE_FF, T_YE_CURVED = (TELEMETRY_KEYS.index(k) for k in ("psi_f_rad", "ye_ff_m", "ye_curved_m"))
T_SAFE_ACTIVE, T_SAFE_MARGIN, T_SAFE_FORCE, T_SAFE_CLOSING, T_SAFE_ONTO, T_SAFE_LIMIT, T_SAFE_NORMAL = (
    TELEMETRY_KEYS.index(k) for k in (
        "safety_active", "safety_margin_m", "safety_force_n", "safety_closing_mps", "safety_onto_net_mps",
        "safety_limit_mps", "safety_normal_rad",
    )
)  # fmt: skip
T_SAFE_PINNED = TELEMETRY_KEYS.index("safety_pinned_s")
T_S = tuple(TELEMETRY_KEYS.index(f"s_{d}") for d in CONTROL_ORDER)  # by control_tick's DOF order
T_ALPHA = tuple(TELEMETRY_KEYS.index(f"alpha_{d}") for d in CONTROL_ORDER)


def tick_state() -> np.ndarray:
    """The tick state of a brain that has not ticked: no hover heading, references or notes, not
    escaping.

    Returns
    -------
    numpy.ndarray, shape (B_SIZE,)
        The state; slots named by the ``B_*`` constants.
    """
    B = np.zeros(B_SIZE)
    B[B_ESCAPE] = B[B_D_GUIDE] = B[B_PATH_THETA] = B[B_CURVED_T] = math.nan
    B[B_UNSEEN_T] = B[B_LEFT_T] = math.nan
    return B


class BrainSetup(NamedTuple):
    """Everything :func:`brain_tick` reads of the brain (built by
    :meth:`~netpen.brain.brain.Brain.setup`, from the brain's own objects)."""

    nav: NavParams  # the estimators and the brain's DVL geometry
    following: NetFollowingParams  # net following's guidance parameters
    net_map: MapParams  # the map net model's hit map (netpen.brain.net_map)
    los: LosParams  # its LOS law
    control: ControlParams  # the four laws, the governor, the overrides
    sea: SeaParams  # the wave filter, current feedforward and adaptive margin (brain/sea.py)
    current: CurrentParams  # the water-current estimate
    inspection: bool  # the task is the inspection mission
    tracking: bool  # the task is reference tracking ...
    schedule: np.ndarray  # ... of these signals (ReferenceSchedule.record)
    path_following: bool  # the task is path following (``los`` is then its LOS law's) ...
    path: PathParams  # ... of this path (a placeholder for the other tasks)
    mission: MissionParams  # the supervisor's parameters (compiled_params; defaults without a mission)
    plan: MissionPlan
    dt_s: float  # the control period
    allocation: tuple  # the healthy allocation (B_pinv, B, lo, hi)
    # [m]: the allocation's B_pinv without the thrusters of failure mask m
    # (allocation.allocators_by_failure): what the brain switches to when its ESC telemetry
    # reports those thrusters failed ([0]: healthy)
    failure_pinv: np.ndarray


class TickRecords(NamedTuple):
    """The brain's state records (:meth:`~netpen.brain.brain.Brain.records`), what
    :func:`brain_tick` carries from tick to tick."""

    F: np.ndarray  # the front end's readings (netpen.brain.frontend)
    R: np.ndarray  # the raw fit's held estimate (netpen.brain.navigation)
    N: np.ndarray  # the Kalman filter's state (netpen.brain.estimator)
    B: np.ndarray  # this module's tick state
    C: np.ndarray  # the control stage's state (netpen.brain.actuation)
    M: np.ndarray  # the map net model's hit map (netpen.brain.net_map)
    laws_state: tuple  # the four laws' ControlState, in the control stage's order
    los_state: object  # net following's LosState
    mission: object  # the supervisor's MissionState
    current: object  # the CurrentState
    sea: object  # the SeaState


# -- messages in ------------------------------------------------------------------------------------
@njit
def queue_note(B, t_s, code, argument) -> None:
    """Queue a note for the mission's next tick, in the order the messages came (a note already
    queued with the same code and argument is not queued again: the mission logs each text once).

    Parameters
    ----------
    B : numpy.ndarray, shape (B_SIZE,)
        The tick state.
    t_s : float
        The message's time, s.
    code : int
        An :class:`~netpen.brain.mission_events.EventCode`.
    argument : float
        Its first template field (NaN: none).
    """
    n = int(B[B_N_NOTES])
    for i in range(n):
        row = B_NOTES + 3 * i
        same = B[row + 2] == argument or (math.isnan(B[row + 2]) and math.isnan(argument))
        if B[row + 1] == code and same:
            return
    if n < NOTES_MAX:
        row = B_NOTES + 3 * n
        B[row], B[row + 1], B[row + 2], B[B_N_NOTES] = t_s, code, argument, n + 1.0


@njit
def on_dvl(B, F, R, N, M, nav: NavParams, map_p: MapParams, current_p, sea_p, t_s, ranges_m, valid,
           velocity_d_mps, velocity_valid, water_d_mps, fom_mps, current, sea, notes):  # fmt: skip
    """A DVL message (Brain.handle): the nearest returns, the raw fit and the filter, the hits of a
    ping that made a raw fit into the hit map (the map net model), the velocities moved from the
    transducer to the CO, the water current and the sea's spectrum.

    Nothing without an attitude (the hits cannot be placed in {n}). NaN ranges flagged valid
    are not valid, and noted for the mission.

    Parameters
    ----------
    B, F, R, N : numpy.ndarray
        The tick state, the readings, the raw fit and the filter (updated in place).
    M : numpy.ndarray
        The hit map (:mod:`netpen.brain.net_map`; updated in place when ``map_p.on``).
    nav : NavParams
        The navigation's parameters.
    map_p : MapParams
        The hit map's parameters.
    current_p : CurrentParams
        The current estimate's parameters.
    sea_p : SeaParams
        The sea laws' parameters.
    t_s : float
        The message's time, s.
    ranges_m : numpy.ndarray, shape (4,)
        Slant ranges, m.
    valid : numpy.ndarray of bool, shape (4,)
        Beam validity; sanitised in place.
    velocity_d_mps : numpy.ndarray, shape (3,)
        Bottom-track velocity, m/s, {d}.
    velocity_valid : bool
        The device's flag on it.
    water_d_mps : numpy.ndarray, shape (3,)
        Water-track velocity, m/s, {d} (NaN: none).
    fom_mps : float
        The device's figure of merit, m/s.
    current : CurrentState
        The current estimate.
    sea : SeaState
        The sea laws' state.
    notes : bool
        Queue notes (the brain has a mission).

    Returns
    -------
    fitted : bool
        Whether the raw fit made a new fit of this ping.
    current : CurrentState
        The new current estimate.
    sea : SeaState
        The sea laws' new state.
    """
    if F[F_HAVE_ATT] == 0:
        return False, current, sea
    if sanitise(ranges_m, valid) and notes:
        queue_note(B, t_s, DVL_NAN_RANGES, math.nan)
    v0, v1, v2 = velocity_d_mps[0], velocity_d_mps[1], velocity_d_mps[2]
    velocity_valid = velocity_valid and math.isfinite(v0) and math.isfinite(v1) and math.isfinite(v2)
    p_dvl = nav.p_dvl_b_m
    front_closest_return(F, ranges_m, valid, nav.cos_beam_angle, p_dvl[0])
    front_hits(F, t_s, ranges_m, valid, nav.beam_vectors_d, nav.cos_beam_angle, p_dvl)
    fitted = navigation_update(R, N, nav, t_s, ranges_m, valid, velocity_d_mps, velocity_valid, fom_mps,
                               F[F_ROLL], F[F_PITCH], F[F_YAW])  # fmt: skip
    if map_p.on and fitted:
        map_add_ping(M, map_p, t_s, beam_points_d(ranges_m, nav.beam_vectors_d, nav.cos_beam_angle), valid,
                     p_dvl, F[F_ROLL], F[F_PITCH], F[F_YAW])  # fmt: skip
    fresh, vx, vy, vz = navigation_velocity(N, nav, velocity_d_mps, velocity_valid)
    if fresh:
        front_net_track(F, t_s, vx, vy, vz, p_dvl)
    if front_water_track(F, water_d_mps, p_dvl) and fresh:
        current = current_update(current_p, current, t_s, F[F_VX], F[F_VY], F[F_WX], F[F_WY], F[F_YAW])
        if sea_on(sea_p):
            sea = sea_sample(sea_p, sea, t_s, F[F_VX], F[F_VY], F[F_WX], F[F_WY], F[F_YAW], current.north_mps,
                             current.east_mps)  # fmt: skip
    return fitted, current, sea


@njit
def on_thruster_status(B, C, t_s, failed_mask, notes) -> bool:
    """An ESC report (Brain.handle): the failed thrusters, noted for the mission when they change.

    Parameters
    ----------
    B : numpy.ndarray, shape (B_SIZE,)
        The tick state (the notes).
    C : numpy.ndarray, shape (C_SIZE,)
        The control stage's state (``C_FAILED``).
    t_s : float
        The report's time, s.
    failed_mask : float
        Bit i set: thruster i reports failed.
    notes : bool
        Queue notes (the brain has a mission).

    Returns
    -------
    bool
        Whether the failed set changed (the allocation changes with it).
    """
    if failed_mask == C[C_FAILED]:
        return False
    C[C_FAILED] = failed_mask
    if notes:
        if failed_mask > 0:
            queue_note(B, t_s, THRUSTERS_REPORT_FAILURE, failed_mask)
        else:
            queue_note(B, t_s, THRUSTERS_HEALTHY, math.nan)
    return True


# -- the tick -------------------------------------------------------------------------------------
@njit
def tick_start(B, F, R, N, M, nav: NavParams, map_p: MapParams, sea_p, dt_s, t_s, current, sea):
    """The start of a tick: the hit map dead-reckoned on a fresh velocity over ground (the map
    net model), the hover heading (the first tick's), the filter predicted to now, and the sea
    laws' guidance side (the distance guidance reads, the margin).

    Parameters
    ----------
    B, F, R, N, M : numpy.ndarray
        The tick state, the readings, the raw fit, the filter and the hit map.
    nav : NavParams
        The navigation's parameters.
    map_p : MapParams
        The hit map's parameters.
    sea_p : SeaParams
        The sea laws' parameters.
    dt_s : float
        The control period, s.
    t_s : float
        Time, s.
    current : CurrentState
        The current estimate.
    sea : SeaState
        The sea laws' state.

    Returns
    -------
    SeaState
        The sea laws' new state.
    """
    psi = F[F_YAW]
    if map_p.on and front_velocity_fresh(F, t_s):
        map_propagate(M, F[F_VX], F[F_VY], psi, dt_s)
    if B[B_HAVE_HOVER] == 0:
        B[B_HOVER], B[B_HAVE_HOVER] = psi, 1.0
    navigation_predict(N, nav, t_s, psi)
    if sea_on(sea_p):
        have, _, d, heading, _, _ = net_estimate(R, N, nav, t_s)
        have_current = not math.isnan(current.north_mps)
        cn, ce = (current.north_mps, current.east_mps) if have_current else (0.0, 0.0)
        B[B_D_GUIDE], sea = sea_tick(sea_p, sea, dt_s, have, d if have else math.nan,
                                     heading if have else math.nan, have_current, cn, ce)  # fmt: skip
    return sea


@njit
def guidance_distance(B, sea, distance_m, offset_m) -> float:
    """The distance net following reads: the estimate's, or with the sea laws the wave-filtered
    one less the margin; plus a reaction's offset (the crosstrack d - d_ref = (d + offset) - d_d,
    so guidance keeps its d_d, and its state, while the vehicle closes in).

    Parameters
    ----------
    B : numpy.ndarray, shape (B_SIZE,)
        The tick state (``B_D_GUIDE``).
    sea : bool
        The sea laws are on.
    distance_m : float
        The estimate's distance, m.
    offset_m : float
        d_d - the reaction's distance reference, m (0: none).

    Returns
    -------
    float
        The distance, m.
    """
    return (B[B_D_GUIDE] if sea else distance_m) + offset_m


@njit
def velocity_error(B, F) -> tuple[float, float]:
    """(u - u_d, v - v_d) against the last references, m/s, {b} (the speed supervisor's input).

    Parameters
    ----------
    B : numpy.ndarray, shape (B_SIZE,)
        The tick state (the last references).
    F : numpy.ndarray, shape (F_SIZE,)
        The readings.

    Returns
    -------
    tuple of float
        The errors; zero before the first references.
    """
    if B[B_HAVE_REFS] == 0:
        return 0.0, 0.0
    u, v = front_feedback_velocity(F, B[B_LAST_REFS + REF_RELATIVE] > 0.5)
    return u - B[B_LAST_REFS + REF_U_D], v - B[B_LAST_REFS + REF_V_D]


@njit
def net_references(B, F, R, N, nav: NavParams, following, los_p, los_state, sea, speed_factor, speed_scale,
                   t_s, along_scale, distance_offset_m, model, refs, search_after_s=math.inf):  # fmt: skip
    """Net following's references for this tick (:func:`~netpen.brain.tasks.net_following_step`)
    from the estimate, the sea laws' distance and the speed scales.

    Parameters
    ----------
    B, F, R, N : numpy.ndarray
        The tick state, the readings, the raw fit and the filter.
    nav : NavParams
        The navigation's parameters.
    following : NetFollowingParams
        Net following's parameters.
    los_p : LosParams
        Its LOS law's parameters.
    los_state : LosState
        Its LOS law's state.
    sea : bool
        The sea laws are on.
    speed_factor : float
        Their current speed-up's factor on the along-net speed.
    speed_scale : float
        The thrust-limited speed governor's scale.
    t_s : float
        Time, s.
    along_scale : float
        The mission's scale on the along-net speed (1: none).
    distance_offset_m : float
        A reaction's distance offset, m (:func:`guidance_distance`; 0: none).
    model : NetModelInputs
        The python brain's other net models (:data:`~netpen.brain.tasks.PLANE`: the plane).
    refs : numpy.ndarray, shape (REF_SIZE,)
        Written: the references.
    search_after_s : float, optional
        With no fit for longer than this, s, the estimate counts as none: the task searches
        (infinite: it hovers facing the last net, "lost").

    Returns
    -------
    phase : int
        Net following's phase (into :data:`PHASE_NAMES`).
    distance_m : float
        The distance the crosstrack was made from, m (NaN while waiting or lost).
    los_state : LosState
        The LOS law's new state.
    """
    have, t_fit, d, heading, _, fresh = net_estimate(R, N, nav, t_s)
    have = have and t_s - t_fit <= search_after_s
    if have:
        B[B_UNSEEN_T] = math.nan
    elif math.isnan(B[B_UNSEEN_T]):  # the net out of view from now: wait, then search from this heading
        B[B_UNSEEN_T], B[B_UNSEEN_PSI] = t_s, F[F_YAW]
    distance = guidance_distance(B, sea, d, distance_offset_m)
    u_err, v_err = velocity_error(B, F)
    scale = speed_scale * along_scale * (speed_factor if sea else 1.0)  # the current speed-up
    return net_following_step(following, los_p, los_state, t_s, F[F_YAW], have, t_fit, fresh, heading,
                              distance, model, B[B_UNSEEN_PSI], t_s - B[B_UNSEEN_T], scale, u_err, v_err,
                              refs)  # fmt: skip


@njit
def current_beyond(C, t_s, for_s) -> bool:
    """Whether the estimated current onto the net has been beyond what the whole away thrust
    holds for ``for_s`` (:func:`safety_tick`'s measure).

    Parameters
    ----------
    C : numpy.ndarray
        The control stage (the floor's memory).
    t_s : float
        Time, s.
    for_s : float
        How long, s.

    Returns
    -------
    bool
        True when it has.
    """
    return math.isfinite(C[C_SAFE_BEYOND_T]) and t_s - C[C_SAFE_BEYOND_T] >= for_s


@njit
def sea_beyond(C, t_s, for_s) -> bool:
    """Whether the sea has been beyond the vehicle for ``for_s``: the estimated current beyond its
    away thrust (:func:`current_beyond`), or the vehicle pinned inside the floor's barrier at full
    thrust, not opening it (:func:`safety_tick`), whatever its model says it holds.

    Parameters
    ----------
    C : numpy.ndarray
        The control stage (the floor's memory).
    t_s : float
        Time, s.
    for_s : float
        How long, s.

    Returns
    -------
    bool
        True when it has.
    """
    pinned = math.isfinite(C[C_SAFE_PINNED_T]) and t_s - C[C_SAFE_PINNED_T] >= for_s
    return pinned or current_beyond(C, t_s, for_s)


@njit
def downstream_rad(C, toward_net_rad) -> float:
    """Where the sea beyond the vehicle leaves from: the estimated current's direction, so the
    escape (its opposite) heads upstream, bow into the current, where the vehicle's strongest
    (ahead) thrust holds it off every wall the current carries it to, down to the surface and
    there; without an estimate, the net's normal (the escape heads straight away from it).

    Parameters
    ----------
    C : numpy.ndarray
        The control stage (:func:`safety_tick` keeps the current's direction there).
    toward_net_rad : float
        The net normal's heading toward the net, rad, NED.

    Returns
    -------
    float
        The heading the escape turns away from, rad, NED.
    """
    return toward_net_rad if math.isnan(C[C_SAFE_CURRENT_RAD]) else C[C_SAFE_CURRENT_RAD]


@njit
def net_task_references(B, C, F, R, N, nav: NavParams, safety_p: SafetyParams, following, los_p, los_state,
                        sea, speed_factor, speed_scale, t_s, model, refs):  # fmt: skip
    """The net-following task's references: :func:`net_references`, unless it must leave the net,
    which it does as the inspection's escape does (upstream, :func:`downstream_rad`).

    It leaves when the sea is beyond the vehicle for ``safety_p.beyond_s`` by the safety floor's
    measure (:func:`safety_tick`: the estimated current onto the net beyond what the whole away
    thrust holds, or the vehicle pinned inside the barrier at full thrust), and when it is blind
    near the net: the DVL frozen, or dark (not one ping) with the net lost (no fit) for
    :data:`LEAVE_LOST_S` after its ``net_timeout_s`` (the inspection leaves on both too). A net
    lost that long while the DVL pings (out of its range) is searched for from where the vehicle
    is, the bow turning, as when there never was one. From then
    on the escape pushes away from the net along its normal while the bow turns away
    (``B[B_ESCAPE]``, the control stage's escape force) and the depth reference leads the depth
    up by the inspection's ``ascend_lead_m`` (phase "abort"); at the surface (shallower than
    ``surface_depth_m``) the phase is "aborted". Net following has no event log: the phase in
    the log and the floor's columns are what the verdict reads
    (:func:`netpen.sim.verdict.beyond_the_vehicle`).

    Parameters
    ----------
    B, C, F, R, N : numpy.ndarray
        The tick state, the control stage (the floor's memory), the readings, the raw fit and the
        filter.
    nav : NavParams
        The navigation's parameters.
    safety_p : SafetyParams
        The safety floor's parameters.
    following, los_p, los_state, sea, speed_factor, speed_scale, t_s, model, refs
        As for :func:`net_references`.

    Returns
    -------
    phase : int
        Net following's phase (into :data:`PHASE_NAMES`).
    distance_m : float
        The distance the crosstrack was made from, m (NaN: not following).
    los_state : LosState
        The LOS law's new state.
    """
    lost_s = following.net_timeout_s + LEAVE_LOST_S  # a net lost this long: search, or leave blind
    if math.isnan(B[B_LEFT_T]):
        have, t_fit, _, heading, _, _ = net_estimate(R, N, nav, t_s)
        dark = not t_s - F[F_HITS_T] <= LEAVE_LOST_S  # not one ping for as long (NaN: never one)
        blind = have and (N[N_FROZEN] > 0.0 or (t_s - t_fit > lost_s and dark))
        beyond = safety_p.enabled and sea_beyond(C, t_s, safety_p.beyond_s)
        if not (blind or beyond):
            return net_references(B, F, R, N, nav, following, los_p, los_state, sea, speed_factor,
                                  speed_scale, t_s, 1.0, 0.0, model, refs, lost_s)  # fmt: skip
        B[B_LEFT_T], B[B_SURFACED] = t_s, 0.0
        toward_net = heading if math.isnan(C[C_SAFE_NORMAL]) else C[C_SAFE_NORMAL]
        # beyond the vehicle: upstream, bow into the current. Blind in a sea it holds: straight away
        # from the net it was at (upstream may run along that net), backing off with the bow (the
        # DVL) on the net, so the floor sees it again the moment the DVL does
        if beyond:
            B[B_LEFT_HEADING] = B[B_ESCAPE] = wrap_angle(downstream_rad(C, toward_net) + math.pi)
        else:
            B[B_LEFT_HEADING], B[B_ESCAPE] = toward_net, wrap_angle(toward_net + math.pi)
        # beyond the vehicle the push upstream is what holds it off the downstream wall, at the
        # surface too (the floor, bow upstream, bounds it off the far wall); blind, it lasts until
        # the vehicle is clear of the net or at the surface (it would carry it across the pen)
        B[B_PUSH_UNTIL] = math.inf if beyond else t_s + safety_p.leave_push_s
    if B[B_SURFACED] == 0.0 and F[F_DEPTH] < LEAVE_SURFACE_M:
        B[B_SURFACED] = 1.0
        if math.isfinite(B[B_PUSH_UNTIL]):
            B[B_PUSH_UNTIL] = t_s
    if t_s >= B[B_PUSH_UNTIL]:  # hold station, bow on the heading it left on
        B[B_ESCAPE] = math.nan
    surfaced = B[B_SURFACED] > 0.0
    hold_references(refs, B[B_LEFT_HEADING], 0.0, 0.0 if surfaced else max(0.0, F[F_DEPTH] - LEAVE_LEAD_M))
    return (NET_ABORTED if surfaced else NET_ABORT), math.nan, los_state


@njit
def net_model_inputs(B, R, N, M, nav: NavParams, following, map_p: MapParams, sea, t_s,
                     distance_offset_m):  # fmt: skip
    """What the net models other than the plane answer this tick
    (:class:`~netpen.brain.tasks.NetModelInputs`), and the alternatives the thesis compares in
    Fig. 10.1 for the telemetry.

    The raw fit's future and past planes (6.12)-(6.13) of a fresh fit with four beams (the filter
    has none) give psi_f for the feedforward (7.12) and the curved path's crosstrack
    (:func:`~netpen.brain.tasks.curved_crosstrack`, once per fit, kept in ``B``); the hit map
    answers with its nearer line (:func:`~netpen.brain.net_map.map_nearest`).

    Parameters
    ----------
    B, R, N, M : numpy.ndarray
        The tick state (the curved path's answer of this fit), the raw fit, the filter and the
        hit map.
    nav : NavParams
        The navigation's parameters.
    following : NetFollowingParams
        Net following's parameters (the model, d_d, the direction, Lambda).
    map_p : MapParams
        The hit map's parameters (``on``: the map model answers).
    sea : bool
        The sea laws are on.
    t_s : float
        Time, s.
    distance_offset_m : float
        A reaction's distance offset, m (:func:`guidance_distance`; 0: none).

    Returns
    -------
    model : NetModelInputs
        The models' answers (:data:`~netpen.brain.tasks.PLANE` without an estimate).
    psi_f_rad : float
        The future plane's heading, rad, NED (NaN: none).
    ye_ff_m : float
        The plane's crosstrack with the feedforward (7.12) at rho = 1 m, m (NaN: no future plane).
    ye_curved_m : float
        The curved path's crosstrack, m (NaN: not computed).
    """
    nan = math.nan
    have, t_fit, d, heading, _, _ = net_estimate(R, N, nav, t_s)
    if not have:
        return PLANE, nan, nan, nan
    distance = guidance_distance(B, sea, d, distance_offset_m)
    # the planes of the raw fit's last ping (NaN unless it made a fit with four beams)
    future = past = nan
    if not nav.kalman:
        future, past = R[FIT_PSI_FUTURE], R[FIT_PSI_PAST]
    ye_ff = curved_y = curved_psi = ye_curved = nan
    if not math.isnan(future):
        y_plane = path_crosstrack_m(distance, following.distance_m, following.starboard)  # (7.11)
        ye_ff = y_plane + feedforward_term_m(heading, future, 1.0, following.starboard)
        if following.curved or following.compare_net_models:
            if B[B_CURVED_T] != t_fit:
                B[B_CURVED_T] = t_fit
                B[B_CURVED_YE], B[B_CURVED_PSI] = curved_crosstrack(
                    following, past, heading, future, R[FIT_D_PAST], distance, R[FIT_D_FUTURE]
                )
            ye_curved = B[B_CURVED_YE]
            if following.curved:
                curved_y, curved_psi = ye_curved, B[B_CURVED_PSI]
    map_d = map_psi = nan
    if map_p.on:
        map_d, map_psi = map_nearest(M, map_p)
    model = NetModelInputs(map_d, map_psi, future, curved_y, curved_psi)
    return model, future, ye_ff, ye_curved


@njit
def model_telemetry(tel, psi_f_rad, ye_ff_m, ye_curved_m) -> None:
    """The net models' comparison (Fig. 10.1), into the tick's row (a tick that follows the net).

    Parameters
    ----------
    tel : numpy.ndarray, shape (len(TELEMETRY_KEYS),)
        The row, written in place.
    psi_f_rad, ye_ff_m, ye_curved_m : float
        :func:`net_model_inputs`' answers.
    """
    tel[T_PSI_F], tel[T_YE_FF], tel[T_YE_CURVED] = psi_f_rad, ye_ff_m, ye_curved_m


@njit
def inspection_notes(B, F, R, N, C, nav: NavParams, current_p, safety_p, abort_on_thruster_failure, t_s,
                     mission, current, events, n):  # fmt: skip
    """What the mission hears before its step: failed beams (once each), the queued notes, the
    current's reports, a thruster failure (escape, or abort without a net), a current onto the
    net beyond what the vehicle holds (escape: :func:`safety_tick` timed it last tick) and a lost
    velocity.

    Parameters
    ----------
    B, F, R, N, C : numpy.ndarray
        The tick state, the readings, the raw fit, the filter and the control stage (the failed
        thrusters, the safety floor's measure of the current).
    nav : NavParams
        The navigation's parameters.
    current_p : CurrentParams
        The current estimate's parameters.
    safety_p : SafetyParams
        The safety floor's parameters (``beyond_s``).
    abort_on_thruster_failure : bool
        The mission leaves the net on a thruster failure.
    t_s : float
        Time, s.
    mission : MissionState
        The supervisor's state.
    current : CurrentState
        The current estimate.
    events : numpy.ndarray of EVENT_DTYPE
        The event buffer, written from row ``n``.
    n : int
        Its first free row.

    Returns
    -------
    mission : MissionState
        The supervisor's new state.
    current : CurrentState
        The current estimate (its report marked).
    n : int
        The next free row.
    """
    have, _, _, heading, _, _ = net_estimate(R, N, nav, t_s)
    if nav.kalman:  # a beam gated out too long, or stuck: said once per beam
        prm = nav.estimator
        for j in range(4):
            failed = N[N_REJECT_RUN + j] >= prm.failed_beam_pings or N[N_REPEATS + j] >= prm.stuck_pings
            bit = 1 << j
            if failed and not (int(B[B_BEAMS_NOTED]) & bit):
                B[B_BEAMS_NOTED] = float(int(B[B_BEAMS_NOTED]) | bit)
                mission, n = mission_note(
                    mission, t_s, DVL_BEAM_REJECTED, j + 1.0, math.nan, math.nan, events, n
                )
    for i in range(int(B[B_N_NOTES])):  # in the order the messages came, each at its message's time
        row = B_NOTES + 3 * i
        mission, n = mission_note(mission, B[row], int(B[row + 1]), B[row + 2], math.nan, math.nan, events, n)
    B[B_N_NOTES] = 0.0
    current, kind, speed, toward, was = current_report(current_p, current)
    if kind == REPORT_FIRST:
        mission, n = mission_note(mission, t_s, CURRENT, speed, toward, math.nan, events, n)
    elif kind == REPORT_CHANGED:
        mission, n = mission_note(mission, t_s, CURRENT_CHANGED, speed, toward, was, events, n)
    failed_mask = C[C_FAILED]
    if have and safety_p.enabled and current_beyond(C, t_s, safety_p.beyond_s):
        toward_deg = float(round(math.degrees(C[C_SAFE_NORMAL])) % 360)
        mission, n = mission_escape(mission, t_s, downstream_rad(C, heading), ESCAPE_CURRENT, C[C_SAFE_ONTO],
                                    toward_deg, C[C_SAFE_LIMIT], events, n)  # fmt: skip
    if failed_mask > 0 and abort_on_thruster_failure:  # leave the net, surface
        if have:
            mission, n = mission_escape(mission, t_s, heading, ESCAPE_THRUSTERS_FAILED, failed_mask, math.nan,
                                        math.nan, events, n)  # fmt: skip
        else:
            mission, n = mission_abort(
                mission, t_s, THRUSTERS_FAILED, failed_mask, math.nan, math.nan, events, n
            )
    if not front_velocity_fresh(F, t_s) and (mission.phase == FOLLOW or mission.phase == STEP_DEPTH):
        mission, n = mission_note(mission, t_s, VELOCITY_LOST, math.nan, math.nan, math.nan, events, n)
    return mission, current, n


@njit
def inspection_step(mission_p, plan, F, R, N, nav: NavParams, sea_p, sea, horizontal_scale, t_s, mission,
                    events, n):  # fmt: skip
    """The supervisor's step (:func:`~netpen.brain.mission.mission_step`) on what the brain knows:
    the net only while navigation trusts it, else the nearest raw return for safety; the
    along-net speed, the wave excursion and the sea laws' margin for a reaction.

    Parameters
    ----------
    mission_p : MissionParams
        The supervisor's parameters (compiled_params).
    plan : MissionPlan
        The bands, the distance and the direction.
    F, R, N : numpy.ndarray
        The readings, the raw fit and the filter.
    nav : NavParams
        The navigation's parameters.
    sea_p : SeaParams
        The sea laws' parameters.
    sea : SeaState
        Their state.
    horizontal_scale : float
        The last allocation's scale of the horizontal demand.
    t_s : float
        Time, s.
    mission : MissionState
        The supervisor's state.
    events : numpy.ndarray of EVENT_DTYPE
        The event buffer, written from row ``n``.
    n : int
        Its first free row.

    Returns
    -------
    mission : MissionState
        The supervisor's new state.
    cmd : MissionCommandRecord
        What it wants this tick.
    n : int
        The next free row.
    """
    have, _, d, heading, _, _ = net_estimate(R, N, nav, t_s)
    status = navigation_status(R, N, nav, t_s)
    seen = have and status in (NAV_OK, NAV_COASTING)
    along = math.nan
    if seen and front_velocity_fresh(F, t_s):
        # velocity over ground along the net's tangent (the normal turned 90 deg to starboard)
        rel = heading - F[F_YAW]
        along = -math.sin(rel) * F[F_VX] + math.cos(rel) * F[F_VY]
    inputs = MissionInputs(
        t_s, F[F_DEPTH], F[F_YAW], NAV_TO_MISSION[status], d if seen else math.nan,
        heading if seen else math.nan, horizontal_scale, math.nan if seen else F[F_CLOSEST], along,
        wave_excursion_m(sea_p, sea), sea.margin_m if sea_on(sea_p) else 0.0,
    )  # fmt: skip
    return mission_step(mission_p, plan, mission, inputs, events, n)


@njit
def reaction_offset_m(cmd, following) -> float:
    """The crosstrack offset of a reaction's distance reference: d_d - d_ref, m (0: none).

    Parameters
    ----------
    cmd : MissionCommandRecord
        The supervisor's command.
    following : NetFollowingParams
        Net following's parameters (d_d).

    Returns
    -------
    float
        The offset, m.
    """
    return 0.0 if math.isnan(cmd.distance_d_m) else following.distance_m - cmd.distance_d_m


@njit
def search_look(N, F, nav: NavParams, refs, leg_heading_rad, speed_mps, depth_m, t_s) -> None:
    """The search's references (:func:`~netpen.brain.tasks.search_references`), except that a
    candidate plane of the filter (a clean fit waiting for a second to confirm it) stops the turn:
    the bow holds on the candidate's normal, without moving on, for :data:`SEARCH_LOOK_S`, so the
    confirming ping comes from a net the turn would otherwise only sweep past.

    Parameters
    ----------
    N, F : numpy.ndarray
        The filter's state and the readings.
    nav : NavParams
        The navigation's parameters (without the filter: no candidates, the turn goes on).
    refs : numpy.ndarray, shape (REF_SIZE,)
        Written: the references.
    leg_heading_rad, speed_mps, depth_m : float
        The leg's heading (rad, NED), the speed through the water (m/s) and the depth (m).
    t_s : float
        Time, s.
    """
    if nav.kalman and N[N_HAVE_CAND] > 0 and t_s - N[N_CAND_T] < SEARCH_LOOK_S:
        hold_references(refs, N[N_CAND_PSI], 0.0, depth_m)
    else:
        search_references(refs, leg_heading_rad, speed_mps, depth_m, F[F_YAW], t_s)


@njit
def mission_references(cmd, B, F, R, N, nav: NavParams, following, los_p, los_state, sea, speed_factor,
                       speed_scale, t_s, model, refs):  # fmt: skip
    """The references of the mission's mode: net following (at the mission's depth, speed scale
    and a reaction's distance), the search's heading and speed, the escape's heading (and push),
    backing off from the net, or hovering facing it.

    Parameters
    ----------
    cmd : MissionCommandRecord
        The supervisor's command of this tick.
    B, F, R, N : numpy.ndarray
        The tick state, the readings, the raw fit and the filter.
    nav : NavParams
        The navigation's parameters.
    following : NetFollowingParams
        Net following's parameters.
    los_p : LosParams
        Its LOS law's parameters.
    los_state : LosState
        Its LOS law's state.
    sea : bool
        The sea laws are on.
    speed_factor : float
        Their current speed-up's factor on the along-net speed.
    speed_scale : float
        The thrust-limited speed governor's scale.
    t_s : float
        Time, s.
    model : NetModelInputs
        The python brain's other net models (:data:`~netpen.brain.tasks.PLANE`: the plane).
    refs : numpy.ndarray, shape (REF_SIZE,)
        Written: the references.

    Returns
    -------
    phase : int
        The mission's phase (into :data:`PHASE_NAMES`).
    distance_m : float
        The distance net following's crosstrack was made from, m (NaN: not following).
    los_state : LosState
        The LOS law's new state.
    """
    have, _, _, heading, _, _ = net_estimate(R, N, nav, t_s)
    status = navigation_status(R, N, nav, t_s)
    seen = have and status in (NAV_OK, NAV_COASTING)
    phase = MISSION_TO_PHASE[cmd.phase]
    if cmd.mode == MODE_FOLLOW and seen:
        # a reaction's distance (on top of the sea laws' margin, which stays in force)
        offset = reaction_offset_m(cmd, following)
        _, distance, los_state = net_references(
            B, F, R, N, nav, following, los_p, los_state, sea, speed_factor, speed_scale, t_s,
            cmd.speed_scale, offset, model, refs,
        )  # fmt: skip
        refs[REF_DEPTH_D] = cmd.depth_d_m
        return phase, distance, los_state
    if cmd.mode == MODE_SEARCH:  # the leg's heading, the bow turning round
        search_look(N, F, nav, refs, cmd.heading_d_rad, cmd.surge_d_mps, cmd.depth_d_m, t_s)
    elif cmd.mode == MODE_ESCAPE:
        B[B_ESCAPE] = cmd.heading_d_rad
        hold_references(refs, cmd.heading_d_rad, 0.0, cmd.depth_d_m)
    elif cmd.mode == MODE_BACK_OFF and have:
        hold_references(refs, heading, BACK_OFF_SPEED_MPS, cmd.depth_d_m)
    else:
        hold_references(refs, heading if have else B[B_HOVER], 0.0, cmd.depth_d_m)
    return phase, math.nan, los_state


@njit
def path_references(B, F, path_p, los_p, los_state, speed_scale, refs):
    """Path following's references for this tick (:func:`~netpen.brain.tasks.path_step`) from the
    front end's last position fix; theta* is kept in ``B``.

    Parameters
    ----------
    B, F : numpy.ndarray
        The tick state and the readings.
    path_p : PathParams
        The path and its guidance parameters.
    los_p : LosParams
        Its LOS law's parameters.
    los_state : LosState
        Its LOS law's state.
    speed_scale : float
        The governor's scale on the along-path speed.
    refs : numpy.ndarray, shape (REF_SIZE,)
        The references, written in place.

    Returns
    -------
    phase : int
        Path following's phase (into :data:`PHASE_NAMES`).
    crosstrack_m : float
        The crosstrack to the path, m (NaN without a position).
    los_state : LosState
        The LOS law's new state.
    """
    u_err, v_err = velocity_error(B, F)
    phase, B[B_PATH_THETA], y_e, los_state = path_step(
        path_p, los_p, los_state, B[B_PATH_THETA], F[F_YAW], F[F_HAVE_POS] > 0, F[F_NORTH], F[F_EAST],
        B[B_HOVER], speed_scale, u_err, v_err, refs,
    )  # fmt: skip
    return PATH_TO_PHASE[phase], y_e, los_state


@njit
def path_telemetry(tel, F, crosstrack_m) -> None:
    """Path following's telemetry, into the tick's row once a position fix has come: the fix and
    the crosstrack to the path.

    Parameters
    ----------
    tel : numpy.ndarray, shape (len(TELEMETRY_KEYS),)
        The row, written in place.
    F : numpy.ndarray, shape (F_SIZE,)
        The readings.
    crosstrack_m : float
        The crosstrack to the path, m.
    """
    if F[F_HAVE_POS] > 0:
        tel[T_NORTH_EST], tel[T_EAST_EST], tel[T_YE_PATH] = F[F_NORTH], F[F_EAST], crosstrack_m


@njit
def remember_references(B, refs) -> None:
    """Keep this tick's references for the next (the speed supervisor's velocity error).

    Parameters
    ----------
    B : numpy.ndarray, shape (B_SIZE,)
        The tick state.
    refs : numpy.ndarray, shape (REF_SIZE,)
        The references.
    """
    for i in range(REF_SIZE):
        B[B_LAST_REFS + i] = refs[i]
    B[B_HAVE_REFS] = 1.0


@njit
def telemetry_row(tel, t_s, F, R, N, C, nav: NavParams, d_d_m, yaw_bias_rad, refs, d_guided_m, tau, gamma,
                  y_int, stale, band, laws, laws_state, sea_p, sea) -> None:  # fmt: skip
    """What the brain reports of this tick, into ``tel`` (slots in TELEMETRY_KEYS order; NaN what
    does not apply, and the python brain's own keys).

    Parameters
    ----------
    tel : numpy.ndarray, shape (len(TELEMETRY_KEYS),)
        The row, written in place.
    t_s : float
        Time, s.
    F, R, N, C : numpy.ndarray
        The readings, the raw fit, the filter and the control stage.
    nav : NavParams
        The navigation's parameters.
    d_d_m : float
        The desired distance d_d, m.
    yaw_bias_rad : float
        Net following's heading offset toward the travel direction, rad.
    refs : numpy.ndarray, shape (REF_SIZE,)
        The references of this tick.
    d_guided_m : float
        The distance net following's crosstrack was made from, m (NaN: not following).
    tau : numpy.ndarray, shape (4,)
        The demanded [X, Y, Z, N].
    gamma, y_int : float
        The LOS law's Gamma (7.14) and integral state (7.10).
    stale : bool
        The surge and sway loops had no velocity to act on.
    band : float
        The inspection's 1-based depth band (NaN: no mission).
    laws : tuple of ControlLaw
        The four laws, in the control stage's order.
    laws_state : tuple of ControlState
        Their states.
    sea_p : SeaParams
        The sea laws' parameters.
    sea : SeaState
        Their state.
    """
    for j in range(tel.shape[0]):
        tel[j] = math.nan
    have, t_fit, d, _, beams, _ = net_estimate(R, N, nav, t_s)
    # the estimate, or (the sea laws off) the distance net following made its crosstrack from
    d_est = d_guided_m if not math.isnan(d_guided_m) and not sea_on(sea_p) else (d if have else math.nan)
    tel[T_D_EST], tel[T_YE_EST] = d_est, d_est - d_d_m
    tel[T_PSI_D], tel[T_PSI_N_EST] = refs[REF_PSI_D], wrap_angle(refs[REF_PSI_D] - yaw_bias_rad)
    tel[T_U_D], tel[T_V_D], tel[T_DEPTH_D] = refs[REF_U_D], refs[REF_V_D], refs[REF_DEPTH_D]
    tel[T_U_EST], tel[T_V_EST] = F[F_VX], F[F_VY]
    if F[F_HAVE_WATER] > 0:
        tel[T_UR_EST], tel[T_VR_EST] = F[F_WX], F[F_WY]
    tel[T_BEAMS], tel[T_AGE] = (beams, t_s - t_fit) if have else (0.0, math.nan)
    tel[T_TAU_X], tel[T_TAU_Y], tel[T_TAU_Z], tel[T_TAU_N] = tau[0], tau[1], tau[2], tau[3]
    tel[T_HSCALE], tel[T_SPEED_SCALE], tel[T_GAMMA], tel[T_Y_INT] = (
        C[C_HSCALE],
        C[C_SPEED_SCALE],
        gamma,
        y_int,
    )
    tel[T_BAND] = band
    if sea_p.current_feedforward:
        tel[T_FF_X], tel[T_FF_Y] = C[C_FF_X], C[C_FF_Y]
    if sea_p.adaptive_distance:
        tel[T_MARGIN] = sea.margin_m
    if sea_p.wave_filter:
        w0 = wave_frequency_radps(sea_p, sea)
        tel[T_WAVE_PERIOD] = 2.0 * math.pi / w0 if not math.isnan(w0) else math.nan
    sliding_telemetry(laws, laws_state, tel, T_S, T_ALPHA)
    tel[T_STALE] = 1.0 if stale else 0.0
    tel[T_SAFE_ACTIVE], tel[T_SAFE_MARGIN], tel[T_SAFE_FORCE] = (
        C[C_SAFE_ACTIVE], C[C_SAFE_MARGIN], C[C_SAFE_FORCE]
    )  # fmt: skip
    tel[T_SAFE_CLOSING], tel[T_SAFE_ONTO] = C[C_SAFE_CLOSING], C[C_SAFE_ONTO]
    tel[T_SAFE_LIMIT], tel[T_SAFE_NORMAL] = C[C_SAFE_LIMIT], C[C_SAFE_NORMAL]
    if math.isnan(C[C_SAFE_ALPHA]):
        tel[T_SAFE_PINNED] = math.nan
    else:
        tel[T_SAFE_PINNED] = 0.0 if math.isnan(C[C_SAFE_PINNED_T]) else t_s - C[C_SAFE_PINNED_T]
    tel[T_D_FIT] = fit_distance_m(R, N, nav)
    if nav.kalman:
        tel[T_NAV_AGE] = t_s - N[N_TFIT] if math.isfinite(N[N_TFIT]) else math.nan
        tel[T_NAV_REJECTED] = N[N_REJECTED]


@njit
def safety_tick(p: SafetyParams, C, F, R, N, nav: NavParams, sea_p, sea, t_s, have_current, current_n_mps,
                current_e_mps) -> None:  # fmt: skip
    """The safety floor's bound for this tick (:func:`~netpen.brain.safety.safety_bound`), from what
    the brain measures, kept in ``C`` for control (:func:`~netpen.brain.actuation.safety_enforce`).

    The distance is the nearer of the trusted net estimate's and the raw returns on its normal
    that the last pings agree on (:func:`~netpen.brain.safety.confirmed_return_m`; the newest at
    most ``HIT_MAX_AGE_S`` old, each less what the vehicle closed since); the
    closing speed the DVL's velocity over ground along the normal, else the distance's rate; the
    current onto the net the water-current estimate's component along the normal. The time since
    the current onto the net has been beyond what the vehicle holds is kept for the mission. No
    net in sight: no bound.

    Parameters
    ----------
    p : SafetyParams
        The floor's parameters.
    C, F, R, N : numpy.ndarray
        The control stage (written), the readings, the raw fit and the filter.
    nav : NavParams
        The navigation's parameters.
    sea_p : SeaParams
        The sea laws' parameters.
    sea : SeaState
        Their state (the measured wave excursion).
    t_s : float
        Time, s.
    have_current : bool
        Whether the water current estimate has a value.
    current_n_mps, current_e_mps : float
        The averaged water current, m/s, {n}.
    """
    if not p.enabled:
        safety_store(C, NO_BOUND)
        return
    have, _, d_est, heading, _, _ = net_estimate(R, N, nav, t_s)
    status = navigation_status(R, N, nav, t_s)
    trusted = have and status in (NAV_OK, NAV_COASTING)
    psi = F[F_YAW]
    alpha = normal_angle_rad(trusted, heading, psi)
    d = d_est if trusted else math.inf
    age = t_s - F[F_HITS_T]
    fresh = front_velocity_fresh(F, t_s)
    closing = F[F_VX] * math.cos(alpha) + F[F_VY] * math.sin(alpha) if fresh else C[C_SAFE_RATE]
    if F[F_HITS_T] > C[C_SAFE_PING_TS] or math.isnan(C[C_SAFE_PING_TS]):  # a new ping: keep its return
        n_pings = SAFETY_RAW_PINGS
        C[C_SAFE_PINGS + 1 : C_SAFE_PINGS + n_pings] = C[C_SAFE_PINGS : C_SAFE_PINGS + n_pings - 1].copy()
        C[C_SAFE_PING_TS + 1 : C_SAFE_PING_TS + n_pings] = C[
            C_SAFE_PING_TS : C_SAFE_PING_TS + n_pings - 1
        ].copy()
        C[C_SAFE_PINGS] = nearest_return_m(F[F_HIT_X : F_HIT_X + 4], F[F_HIT_Y : F_HIT_Y + 4], alpha)
        C[C_SAFE_PING_TS] = F[F_HITS_T]
    if age <= HIT_MAX_AGE_S:  # the returns the last pings agree on, moved by what the vehicle closed since
        raw = confirmed_return_m(C[C_SAFE_PINGS : C_SAFE_PINGS + SAFETY_RAW_PINGS],
                                 C[C_SAFE_PING_TS : C_SAFE_PING_TS + SAFETY_RAW_PINGS], t_s,
                                 0.0 if math.isnan(closing) else closing)  # fmt: skip
        d = min(d, raw)
    if not math.isfinite(d):
        safety_store(C, NO_BOUND)
        C[C_SAFE_BEYOND_T] = C[C_SAFE_PINNED_T] = C[C_SAFE_D_LAST] = C[C_SAFE_RATE] = math.nan
        return
    if math.isfinite(C[C_SAFE_D_LAST]) and t_s > C[C_SAFE_T_LAST]:  # the distance's rate, low-passed
        dt = t_s - C[C_SAFE_T_LAST]
        rate = -(d - C[C_SAFE_D_LAST]) / dt
        if abs(rate) > SAFETY_MAX_RATE_MPS:  # a jump (another source, a new fit): no rate from it
            rate = 0.0 if math.isnan(C[C_SAFE_RATE]) else C[C_SAFE_RATE]
        k = min(1.0, dt / SAFETY_RATE_TIME_S)
        C[C_SAFE_RATE] = rate if math.isnan(C[C_SAFE_RATE]) else C[C_SAFE_RATE] + k * (rate - C[C_SAFE_RATE])
    C[C_SAFE_D_LAST], C[C_SAFE_T_LAST] = d, t_s
    if math.isnan(closing):
        closing = 0.0 if math.isnan(C[C_SAFE_RATE]) else C[C_SAFE_RATE]
    closing = min(max(closing, -SAFETY_MAX_RATE_MPS), SAFETY_MAX_RATE_MPS)
    normal = wrap_angle(psi + alpha)
    onto = current_n_mps * math.cos(normal) + current_e_mps * math.sin(normal) if have_current else 0.0
    C[C_SAFE_CURRENT_RAD] = math.atan2(current_e_mps, current_n_mps) if have_current else math.nan
    b = safety_bound(p, d, alpha, closing, onto, wave_excursion_m(sea_p, sea), failure_row(p, C[C_FAILED]))
    safety_store(C, b)
    C[C_SAFE_NORMAL] = normal
    if onto > b.limit_mps:
        if math.isnan(C[C_SAFE_BEYOND_T]):
            C[C_SAFE_BEYOND_T] = t_s
    else:
        C[C_SAFE_BEYOND_T] = math.nan
    # pinned: inside the barrier, the last allocation saturated, and the distance not opening (the
    # low-passed rate): whatever the model says the vehicle holds, this sea it does not
    if b.margin_m < 0.0 and C[C_HSCALE] < 1.0 and not C[C_SAFE_RATE] < 0.0:
        if math.isnan(C[C_SAFE_PINNED_T]):
            C[C_SAFE_PINNED_T] = t_s
    else:
        C[C_SAFE_PINNED_T] = math.nan


@njit
def tick_end(ctrl, nav: NavParams, sea_p, C, F, R, N, B, laws_state, sea, refs, search, t_s, dt_s, escape_rad,
             apply_sea, have_current, current_n_mps, current_e_mps, B_pinv, B_alloc, lo, hi, tau, forces,
             commands, achieved, tel, d_d_m, yaw_bias_rad, d_guided_m, gamma, y_int, band):  # fmt: skip
    """The end of a tick, whatever made its references: they are remembered, the surge and sway
    feedback is chosen (through the water for relative references), control and allocation run
    (:func:`~netpen.brain.actuation.control_tick`) and the telemetry row is written.

    Parameters
    ----------
    ctrl : ControlParams
        The control stage's parameters.
    nav : NavParams
        The navigation's parameters.
    sea_p : SeaParams
        The sea laws' parameters.
    C, F, R, N, B : numpy.ndarray
        The control stage, the readings, the raw fit, the filter and the tick state.
    laws_state : tuple of ControlState
        The four laws' states, in the control stage's order.
    sea : SeaState
        The sea laws' state.
    refs : numpy.ndarray, shape (REF_SIZE,)
        This tick's references.
    search : bool
        The mission searches open water.
    t_s, dt_s : float
        Time and the control period, s.
    escape_rad : float
        Escaping: the NED direction to push in, rad; NaN otherwise.
    apply_sea : bool
        Apply the sea laws to control.
    have_current : bool
        Whether the water current estimate has a value.
    current_n_mps, current_e_mps : float
        The averaged water current, m/s, {n}.
    B_pinv, B_alloc, lo, hi : numpy.ndarray
        The allocation in use (:func:`~netpen.brain.allocation.allocate_into`).
    tau : numpy.ndarray, shape (4,)
        Written: the demanded [X, Y, Z, N].
    forces, commands : numpy.ndarray, shape (n_thr,)
        Written: the thruster forces and commands.
    achieved : numpy.ndarray, shape (4,)
        Written: what the allocation delivers.
    tel : numpy.ndarray, shape (len(TELEMETRY_KEYS),)
        Written: the telemetry row.
    d_d_m, yaw_bias_rad : float
        d_d, m, and net following's heading offset, rad (for the telemetry).
    d_guided_m : float
        The distance net following's crosstrack was made from, m (NaN: not following).
    gamma, y_int : float
        The LOS law's Gamma (7.14) and integral state (7.10) after this tick.
    band : float
        The inspection's 1-based depth band (NaN: no mission).

    Returns
    -------
    laws_state : tuple of ControlState
        The laws' new states.
    sea : SeaState
        The sea laws' new state.
    nav_status : int
        The navigation status code (:data:`~netpen.brain.estimator.NAV_STATUS`).
    """
    remember_references(B, refs)
    safety_tick(ctrl.safety, C, F, R, N, nav, sea_p, sea, t_s, have_current, current_n_mps, current_e_mps)
    if math.isnan(escape_rad):  # the heading the floor lets through (logged as psi_d)
        refs[REF_PSI_D] = safety_heading(C, refs[REF_PSI_D])
    relative = refs[REF_RELATIVE] > 0.5
    u, v = front_feedback_velocity(F, relative)
    stale = front_velocity_stale(F, t_s, relative)
    laws_state, sea = control_tick(
        ctrl, C, laws_state, refs, search, dt_s, F[F_YAW], F[F_R], F[F_DEPTH], front_depth_rate(F, t_s), u, v,
        stale, escape_rad, apply_sea, sea_p, sea, have_current, current_n_mps, current_e_mps, B_pinv, B_alloc,
        lo, hi, tau, forces, commands, achieved,
    )  # fmt: skip
    telemetry_row(tel, t_s, F, R, N, C, nav, d_d_m, yaw_bias_rad, refs, d_guided_m, tau, gamma, y_int, stale,
                  band, ctrl.laws, laws_state, sea_p, sea)  # fmt: skip
    return laws_state, sea, navigation_status(R, N, nav, t_s)


@njit
def brain_tick(setup: BrainSetup, t_s, F, R, N, B, C, M, laws_state, los_state, mission, current, sea, events,
               n, refs, tau, forces, commands, achieved, tel):  # fmt: skip
    """Brain.step for net following, path following, the inspection and reference tracking: the
    same functions in the same order (the python brain adds what only it has between them).

    Parameters
    ----------
    setup : BrainSetup
        The brain's parameters.
    t_s : float
        Time, s.
    F, R, N, B, C : numpy.ndarray
        The readings, the raw fit, the filter, the tick state and the control stage.
    M : numpy.ndarray
        The hit map (the map net model).
    laws_state : tuple of ControlState
        The four laws' states, in the control stage's order.
    los_state : LosState
        Net following's LOS state.
    mission : MissionState
        The supervisor's state.
    current : CurrentState
        The current estimate.
    sea : SeaState
        The sea laws' state.
    events : numpy.ndarray of EVENT_DTYPE
        The mission's event buffer, written from row ``n``.
    n : int
        Its first free row.
    refs : numpy.ndarray, shape (REF_SIZE,)
        Scratch for the references.
    tau : numpy.ndarray, shape (4,)
        Written: the demanded [X, Y, Z, N].
    forces, commands : numpy.ndarray, shape (n_thr,)
        Written: the thruster forces and commands (zero before attitude and depth).
    achieved : numpy.ndarray, shape (4,)
        Written: what the allocation delivers.
    tel : numpy.ndarray, shape (len(TELEMETRY_KEYS),)
        Written: the telemetry row.

    Returns
    -------
    tuple
        (phase code, navigation status code, laws' states, LOS state, mission state, current
        estimate, sea state, next free event row).
    """
    if F[F_HAVE_ATT] == 0 or F[F_HAVE_DEPTH] == 0:
        for j in range(tel.shape[0]):
            tel[j] = math.nan
        commands[:] = 0.0
        return 0, 0, laws_state, los_state, mission, current, sea, n  # "init"
    nav, sea_p, speed_scale, f = setup.nav, setup.sea, C[C_SPEED_SCALE], setup.following
    on = sea_on(sea_p)
    sea = tick_start(B, F, R, N, M, nav, setup.net_map, sea_p, setup.dt_s, t_s, current, sea)
    band = y_path = psi_f = ye_ff = ye_curved = math.nan
    model = PLANE
    if setup.inspection:
        mission, current, n = inspection_notes(
            B, F, R, N, C, nav, setup.current, setup.control.safety, setup.mission.abort_on_thruster_failure,
            t_s, mission, current, events, n,
        )  # fmt: skip
        mission, cmd, n = inspection_step(
            setup.mission, setup.plan, F, R, N, nav, sea_p, sea, C[C_HSCALE], t_s, mission, events, n
        )
        if cmd.mode == MODE_FOLLOW:
            model, psi_f, ye_ff, ye_curved = net_model_inputs(
                B, R, N, M, nav, f, setup.net_map, on, t_s, reaction_offset_m(cmd, f)
            )
        phase, distance, los_state = mission_references(
            cmd, B, F, R, N, nav, f, setup.los, los_state, on, sea.speed_factor, speed_scale, t_s, model, refs
        )
        band = mission.band + 1.0
    elif setup.tracking:
        phase, distance = PHASE_TRACK, math.nan
        schedule_references(setup.schedule, t_s, refs)
    elif setup.path_following:
        phase, y_path, los_state = path_references(B, F, setup.path, setup.los, los_state, speed_scale, refs)
        distance = math.nan
    else:
        model, psi_f, ye_ff, ye_curved = net_model_inputs(B, R, N, M, nav, f, setup.net_map, on, t_s, 0.0)
        phase, distance, los_state = net_task_references(
            B, C, F, R, N, nav, setup.control.safety, f, setup.los, los_state, on, sea.speed_factor,
            speed_scale, t_s, model, refs,
        )  # fmt: skip
    B_pinv, B_alloc, lo, hi = setup.allocation
    if C[C_FAILED] > 0:  # the allocation without the thrusters the ESC telemetry reports failed
        B_pinv = setup.failure_pinv[int(C[C_FAILED])]
    have_current = not math.isnan(current.north_mps)
    cn, ce = (current.north_mps, current.east_mps) if have_current else (0.0, 0.0)
    laws_state, sea, nav_status = tick_end(
        setup.control, nav, sea_p, C, F, R, N, B, laws_state, sea, refs, phase == PHASE_SEARCH, t_s,
        setup.dt_s, B[B_ESCAPE], on, have_current, cn, ce, B_pinv, B_alloc, lo, hi, tau, forces, commands,
        achieved, tel, f.distance_m, f.yaw_bias_rad, distance, los_state.gamma, los_state.y_int, band,
    )  # fmt: skip
    if setup.path_following:
        path_telemetry(tel, F, y_path)
    if not math.isnan(distance):  # the net models' comparison, on a tick that follows the net
        model_telemetry(tel, psi_f, ye_ff, ye_curved)
    return phase, nav_status, laws_state, los_state, mission, current, sea, n
