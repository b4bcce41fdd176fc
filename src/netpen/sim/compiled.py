"""The compiled engine: the closed loop of net following and of the inspection mission in one
numba kernel.

``sim.engine = "compiled"`` is scheduling and log packing around the same compiled
functions the readable engine calls (``tests/test_single_definition.py`` checks it):
the plant (``world/dynamics.py``), the sensors' device models (``world/sensors.py``),
the plane fit and the Kalman estimator (``brain/navigation.py``, ``brain/estimator.py``),
the LOS law with its supervisor and the speed governor (``brain/guidance.py``), the
control laws (``brain/control.py``), the allocation (``brain/allocation.py``), the
mission supervisor and the water-current estimate (``brain/mission.py``,
``brain/current_estimate.py``). What it writes here is the brain's glue between them
(the order of a tick, the overrides of control, which reference a mission mode asks for)
over named records: ``Schedule`` and ``SensorSetup`` (the world's side), ``BrainSetup``
(the brain's side), the brain's carried state ``S`` and the log's ``W`` apart.
``tests/sim/test_compiled_engine.py`` runs both engines on the same scenarios, missions
included, and compares every logged column to 1e-9 and every metric and mission event.

The kernel runs in chunks of simulated time; between chunks the log rows and the
mission's events go to the streamed run log and events.jsonl (a kill loses at most the
last chunk) and the progress bar moves; a mission that ends stops the run.

Not here (the scenario is refused at load, naming the field): faults, path following and
reference tracking, the curved and map net models, deformed or meshed nets.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from netpen._jit import njit
from netpen.brain.actuation import BACK_OFF_PUSH_N, BACK_OFF_SPEED_MPS, HELD_AVERAGE_S
from netpen.brain.allocation import ThrustAllocator, allocate_into
from netpen.brain.control import PID, STA_THESIS, ControlLaw, ControlState, control_step
from netpen.brain.current_estimate import (
    REPORT_CHANGED,
    REPORT_FIRST,
    CurrentParams,
    CurrentState,
    current_report,
    current_update,
)
from netpen.brain.estimator import (
    FRESH_FIT_S,
    N_BEAMS,
    N_D,
    N_FROZEN,
    N_PSI,
    N_RAW_D,
    N_REJECT_RUN,
    N_REJECTED,
    N_REPEATS,
    N_TFIT,
    N_VX,
    NAV_STATUS,
    initial_state,
    nav_predict,
    nav_status,
    nav_update,
)
from netpen.brain.frontend import depth_rate_update
from netpen.brain.guidance import (
    GovernorParams,
    LosParams,
    LosState,
    governor_step,
    los_step,
    path_crosstrack_m,
)
from netpen.brain.mission import (
    EVENT_DTYPE,
    MODE_BACK_OFF,
    MODE_ESCAPE,
    MODE_FOLLOW,
    MODE_SEARCH,
    STEP_DEPTH,
    EventCode,
    MissionInputs,
    MissionParams,
    MissionPlan,
    MissionState,
    events_from_rows,
    mission_abort,
    mission_escape,
    mission_note,
    mission_step,
)
from netpen.brain.mission import FOLLOW as MISSION_FOLLOW
from netpen.brain.mission import NAV_COASTING as MISSION_NAV_COASTING
from netpen.brain.mission import NAV_DVL_FROZEN as MISSION_NAV_DVL_FROZEN
from netpen.brain.mission import NAV_LOST as MISSION_NAV_LOST
from netpen.brain.mission import NAV_OK as MISSION_NAV_OK
from netpen.brain.mission import NAV_SEARCHING as MISSION_NAV_SEARCHING
from netpen.brain.mission import PHASES as MISSION_PHASES
from netpen.brain.navigation import fit_plane_coefficients, plane_distance_m, plane_net_heading_rad
from netpen.brain.sea import (
    SeaParams,
    SeaState,
    sea_control,
    sea_on,
    sea_sample,
    sea_tick,
    wave_frequency_radps,
)
from netpen.dvl_geometry import beam_points_d
from netpen.frames import rotation_from_euler, wrap_angle
from netpen.sim.log import RANGE_COLUMNS, STATE_COLUMNS, WATER_COLUMNS, thrust_columns
from netpen.world.dynamics import rk4_advance, thrust_from_spin, water_motion
from netpen.world.net_kernels import net_ray, outline_closest
from netpen.world.sensors import (
    DvlFaultTimes,
    DvlModel,
    attitude_reading,
    depth_reading,
    dvl_bottom_track,
    dvl_fault_state,
    dvl_nan_fields,
    dvl_returns,
    dvl_water_track,
)

# the brain's telemetry the kernel fills, in the order of _control_tick's row (the rest NaN)
TELEMETRY_FILLED = (
    "d_est_m", "ye_est_m", "psi_d_rad", "u_d_mps", "v_d_mps", "depth_d_m", "u_est_mps", "v_est_mps",
    "ur_est_mps", "vr_est_mps", "beams_used", "estimate_age_s", "tau_cmd_x_n", "tau_cmd_y_n",
    "tau_cmd_z_n", "tau_cmd_n_nm", "horizontal_scale", "speed_scale", "supervisor_gamma", "y_int_m",
    "velocity_stale", "d_fit_m", "nav_time_since_fit_s", "nav_rejected_beams", "mission_band",
    "s_surge", "s_sway", "s_depth", "s_heading", "alpha_surge", "alpha_sway", "alpha_depth", "alpha_heading",
    "tau_ff_x_n", "tau_ff_y_n", "d_margin_m", "wave_period_s", "psi_n_est_rad",
)  # fmt: skip


class Schedule(NamedTuple):
    """Physics steps per event of each periodic process (the runner's schedules)."""

    attitude: float
    depth: float
    dvl: float
    esc: float
    control: float


class SensorSetup(NamedTuple):
    """The world's sensors: their mounting, device model, noise and faults, and the world's
    current step (the world's side)."""

    p_dvl_b_m: tuple[float, float, float]  # where the DVL sits on the world's vehicle
    dvl: DvlModel
    water_track: bool  # the device outputs water-track velocity
    angle_noise_std_rad: float
    rate_noise_std_radps: float
    depth_noise_std_m: float
    dvl_faults: DvlFaultTimes  # blackout and stuck beam (DvlFaults.kernel)
    current_step_at_s: float  # WorldFaults.current_step_kernel: NaN for none
    current_step_n: np.ndarray  # the current after the step, {n}, m/s
    thruster_failed: int  # WorldFaults.thruster_failed, 0-based; -1 for none
    thruster_failed_from_s: float


class BrainSetup(NamedTuple):
    """What the brain's net-following tick knows (the brain's side): its own DVL geometry,
    its guidance and governor records and its four control laws (surge, sway, depth, heading)."""

    p_dvl_b_m: tuple[float, float, float]
    cos_beam_angle: float
    distance_m: float  # d_d
    depth_m: float
    starboard: bool
    yaw_bias_rad: float
    relative_velocity: bool
    net_timeout_s: float
    dt_s: float
    kalman: bool
    los: LosParams
    governor: GovernorParams
    laws: tuple[ControlLaw, ControlLaw, ControlLaw, ControlLaw]
    inspection: bool  # the task is the inspection mission
    mission: MissionParams  # compiled_params of the supervisor's parameters
    plan: MissionPlan
    current: CurrentParams
    escape_force_n: float  # the escape push (actuation.ControlStage.escape_force_n)
    damping_linear: tuple[float, float]  # the brain's vehicle: D for surge, sway (search thrust)
    damping_quadratic: tuple[float, float]
    sea: SeaParams  # the wave filter, current feedforward and adaptive margin (brain/sea.py)
    # the allocation without thruster i, [i] (ThrustAllocator(failed=(i,)).B_pinv): what the
    # brain switches to when its ESC telemetry reports that thruster failed
    single_failure_pinv: np.ndarray


# the log's phase names: net following's, then the mission's (its own codes map onto these)
LOG_PHASES = ("init", "wait", "lost", "follow", "hold") + tuple(
    p for p in MISSION_PHASES if p not in ("follow",)
)
MISSION_TO_LOG = np.array([LOG_PHASES.index(p) for p in MISSION_PHASES], np.int64)
# the estimator's status codes as the supervisor numbers them
NAV_TO_MISSION = np.array([MISSION_NAV_SEARCHING, MISSION_NAV_SEARCHING, MISSION_NAV_OK, MISSION_NAV_LOST,
                           MISSION_NAV_COASTING, MISSION_NAV_DVL_FROZEN], np.int64)  # fmt: skip
EVENTS_PER_CHUNK = 4096
LOG_SEARCH = LOG_PHASES.index("search")
DVL_BEAM_REJECTED, CURRENT, CURRENT_CHANGED, VELOCITY_LOST, DVL_NAN_RANGES = (
    int(EventCode.DVL_BEAM_REJECTED), int(EventCode.CURRENT), int(EventCode.CURRENT_CHANGED),
    int(EventCode.VELOCITY_LOST), int(EventCode.DVL_NAN_RANGES),
)  # fmt: skip
THRUSTERS_REPORT_FAILURE, ESCAPE_THRUSTERS_FAILED, THRUSTERS_FAILED = (
    int(EventCode.THRUSTERS_REPORT_FAILURE), int(EventCode.ESCAPE_THRUSTERS_FAILED),
    int(EventCode.THRUSTERS_FAILED),
)  # fmt: skip
DONE_PHASES = (LOG_PHASES.index("done"), LOG_PHASES.index("aborted"))


# -- the brain's carried state S (named slots of one float array; the kernel mutates it) ------
(
    S_ATT_T, S_ROLL, S_PITCH, S_YAW, S_P, S_Q, S_R, S_HAVE_ATT,
    S_DEPTH_T, S_DEPTH, S_HAVE_DEPTH, S_DEPTH_RATE,
    S_VX, S_VY, S_VZ, S_VEL_T, S_WX, S_WY, S_WZ, S_HAVE_WATER,
    S_HAVE_EST, S_FIT_T, S_EST_D, S_EST_PSI, S_EST_BEAMS, S_EST_FRESH,
    S_HOVER, S_HAVE_HOVER, S_HAVE_APPLIED, S_HAVE_REFS, S_REF_U, S_REF_V, S_REF_REL,
    S_GOV, S_HELD_X, S_HELD_Y,
    S_ESCAPE, S_CLOSEST, S_BEAMS_NOTED, S_HSCALE,
) = range(40)  # fmt: skip
S_APPLIED = 40  # achieved [X, Y, Z, N] of the last allocation [4]
S_D_GUIDE = 44  # the distance guidance reads (the sea laws': wave-filtered, minus the margin)
S_FF_X, S_FF_Y = 45, 46  # the feedforward in last tick's surge and sway command
S_SPEEDUP = 47  # the sea laws' current speed-up factor on the along-net speed
S_NAN_NOTE_T = 48  # the first DVL message with NaN ranges flagged valid since the last tick (NaN: none)
S_FAILED_THRUSTER = 49  # the thruster the ESC telemetry reports failed (-1: all healthy)
S_FAIL_NOTE_T = 50  # when that report changed the allocation, not yet noted (NaN: nothing to note)
S_SIZE = 51
# -- the world's and the log's carried state W --------------------------------------------------
W_RANGES = 0  # the last DVL slant ranges [4], for the log
# the device's last message, repeated by a frozen DVL (DvlSensor.measure): its time (NaN before
# the first), valid flags [4], bottom-track velocity [3], water track [3], figure of merit
W_PING_T, W_PING_VALID, W_PING_VELOCITY, W_PING_WATER, W_PING_FOM = 4, 5, 9, 12, 15
W_SIZE = 16  # then the held thruster commands [n_thr]


@njit
def _next_step(count, steps_per_event) -> int:
    return math.ceil(count * steps_per_event - 1e-9)


@njit
def _sample_attitude(x, t, S, rng, sensors) -> None:
    """AttitudeSensor.measure, then Brain.handle: the latest attitude message in S."""
    reading = attitude_reading(
        x[0:6], x[6:12], rng, sensors.angle_noise_std_rad, sensors.rate_noise_std_radps
    )
    S[S_ATT_T] = t
    S[S_ROLL], S[S_PITCH], S[S_YAW], S[S_P], S[S_Q], S[S_R] = reading
    S[S_HAVE_ATT] = 1.0


@njit
def _sample_depth(x, t, S, rng, sensors) -> None:
    """DepthSensor.measure, then Brain.handle: depth, and its low-passed rate."""
    depth_m = depth_reading(x[2], rng, sensors.depth_noise_std_m)
    if S[S_HAVE_DEPTH] > 0:
        S[S_DEPTH_RATE] = depth_rate_update(S[S_DEPTH_RATE], S[S_DEPTH], S[S_DEPTH_T], depth_m, t)
    S[S_DEPTH_T], S[S_DEPTH], S[S_HAVE_DEPTH] = t, depth_m, 1.0


@njit
def _dvl_ping(x, t, E, sensors, net_f, outline, unit_beams, rng):
    """DvlSensor._measure with the net's ray cast: (slant ranges, valid, beams valid,
    bottom-track velocity, water-track velocity (NaN without), figure of merit) in {d}."""
    p_dvl = sensors.p_dvl_b_m
    R = rotation_from_euler(x[3], x[4], x[5])
    o = np.empty(3)
    for i in range(3):
        o[i] = x[i] + R[i, 0] * p_dvl[0] + R[i, 1] * p_dvl[1] + R[i, 2] * p_dvl[2]
    true_r = np.empty(4)
    dj = np.empty(3)
    for j in range(4):
        for i in range(3):
            dj[i] = R[i, 0] * unit_beams[j, 0] + R[i, 1] * unit_beams[j, 1] + R[i, 2] * unit_beams[j, 2]
        true_r[j] = net_ray(o, dj, net_f, *outline)
    blackout, stuck, nan_fields = dvl_fault_state(t, sensors.dvl_faults)
    ranges, valid = dvl_returns(true_r, rng, sensors.dvl, blackout, stuck, sensors.dvl_faults.stuck_range_m)
    n_valid = 0
    for j in range(4):
        n_valid += valid[j]
    v_dvl = np.array([
        x[6] + (x[10] * p_dvl[2] - x[11] * p_dvl[1]),
        x[7] + (x[11] * p_dvl[0] - x[9] * p_dvl[2]),
        x[8] + (x[9] * p_dvl[1] - x[10] * p_dvl[0]),
    ])  # fmt: skip
    velocity, _, fom = dvl_bottom_track(v_dvl, n_valid, rng, sensors.dvl)
    water = np.full(3, np.nan)
    if sensors.water_track:
        w_n, _ = water_motion(x[0:3], t, E)
        water = dvl_water_track(v_dvl, R, w_n, rng, sensors.dvl)
    if nan_fields:
        dvl_nan_fields(ranges, valid, velocity)
        n_valid = 4
    return ranges, valid, n_valid, velocity, water, fom


@njit
def _keep_ping(W, t, ranges, valid, velocity, water, fom) -> None:
    """The device's message, kept in W (its ranges also for the log)."""
    W[W_PING_T], W[W_PING_FOM] = t, fom
    for j in range(4):
        W[W_RANGES + j], W[W_PING_VALID + j] = ranges[j], 1.0 if valid[j] else 0.0
    for i in range(3):
        W[W_PING_VELOCITY + i], W[W_PING_WATER + i] = velocity[i], water[i]


@njit
def _last_ping(W):
    """The message :func:`_keep_ping` kept: (t, ranges, valid, n_valid, velocity, water, fom)."""
    valid = W[W_PING_VALID : W_PING_VALID + 4] > 0.5
    n_valid = 0
    for j in range(4):
        n_valid += valid[j]
    return (
        W[W_PING_T], W[W_RANGES : W_RANGES + 4].copy(), valid, n_valid,
        W[W_PING_VELOCITY : W_PING_VELOCITY + 3].copy(), W[W_PING_WATER : W_PING_WATER + 3].copy(),
        W[W_PING_FOM],
    )  # fmt: skip


@njit
def _brain_on_dvl(t, S, N, brain, nav_prm, beams, ranges, valid, n_valid, velocity, water, fom, current, sea):
    """Brain._on_dvl: the plane fit (or hold) of the raw estimator, or the Kalman
    estimator's update; the nearest returns; then the velocities moved from the transducer
    to the CO, the water current and the sea's spectrum. Returns the current estimate's
    state and the sea laws' state."""
    if S[S_HAVE_ATT] == 0:
        return current, sea  # cannot place the hits in {n} without attitude
    # NetNavigation.sanitised: NaN ranges flagged valid are not valid; noted at the next tick
    if np.any(valid & ~np.isfinite(ranges)):
        valid = valid & np.isfinite(ranges)
        n_valid = 0
        for j in range(4):
            n_valid += valid[j]
        if math.isnan(S[S_NAN_NOTE_T]):
            S[S_NAN_NOTE_T] = t
    # the second-nearest return along the boresight, from the CO (NetNavigation.update)
    nearest, second = math.inf, math.inf
    for j in range(4):
        if valid[j] and math.isfinite(ranges[j]):
            if ranges[j] < nearest:
                nearest, second = ranges[j], nearest
            elif ranges[j] < second:
                second = ranges[j]
    S[S_CLOSEST] = second * brain.cos_beam_angle + brain.p_dvl_b_m[0] if math.isfinite(second) else math.nan
    unit_beams, beam_vectors = beams
    p_dvl = np.array(brain.p_dvl_b_m)
    if brain.kalman:
        nav_update(N, t, ranges, valid, n_valid >= 3, velocity, fom, S[S_ROLL], S[S_PITCH], S[S_YAW], nav_prm,
                   unit_beams, beam_vectors, brain.cos_beam_angle, brain.p_dvl_b_m)  # fmt: skip
    elif n_valid < 3:
        if S[S_HAVE_EST] > 0:
            S[S_EST_BEAMS], S[S_EST_FRESH] = n_valid, 0.0
    else:
        b, c, dd = fit_plane_coefficients(beam_points_d(ranges, beam_vectors, brain.cos_beam_angle), valid)
        Ra = rotation_from_euler(S[S_ROLL], S[S_PITCH], S[S_YAW])
        S[S_HAVE_EST], S[S_FIT_T], S[S_EST_D] = 1.0, t, plane_distance_m(b, c, dd, p_dvl)
        S[S_EST_PSI], S[S_EST_BEAMS], S[S_EST_FRESH] = plane_net_heading_rad(b, c, Ra), n_valid, 1.0
    l0 = S[S_Q] * p_dvl[2] - S[S_R] * p_dvl[1]
    l1 = S[S_R] * p_dvl[0] - S[S_P] * p_dvl[2]
    l2 = S[S_P] * p_dvl[1] - S[S_Q] * p_dvl[0]
    # NetNavigation.velocity_dvl_b: a valid, finite velocity, and not from a frozen device
    fresh = n_valid >= 3 and math.isfinite(velocity[0] + velocity[1] + velocity[2])
    if brain.kalman and N[N_FROZEN] > 0:
        fresh = False
    if fresh:  # the filter's velocity with the Kalman estimator, the device's without
        source = N[N_VX : N_VX + 3] if brain.kalman else velocity
        v0, v1, v2 = source[0], source[1], source[2]
        S[S_VX], S[S_VY], S[S_VZ], S[S_VEL_T] = v0 - l0, v1 - l1, v2 - l2, t
    if math.isfinite(water[0]) and math.isfinite(water[1]) and math.isfinite(water[2]):  # a water track
        S[S_WX], S[S_WY], S[S_WZ] = water[0] - l0, water[1] - l1, water[2] - l2
        S[S_HAVE_WATER] = 1.0
        if fresh:
            current = current_update(brain.current, current, t, S[S_VX], S[S_VY], S[S_WX], S[S_WY], S[S_YAW])
            if sea_on(brain.sea):
                sea = sea_sample(brain.sea, sea, t, S[S_VX], S[S_VY], S[S_WX], S[S_WY], S[S_YAW],
                                 current.north_mps, current.east_mps)  # fmt: skip
    return current, sea


@njit
def _estimate_from_filter(t, S, N, yaw, nav_prm) -> None:
    """Brain.step with the Kalman estimator: predict to now, and use its estimate."""
    nav_predict(N, t, yaw, nav_prm)
    S[S_HAVE_EST] = 1.0 if math.isfinite(N[N_D]) else 0.0
    S[S_FIT_T], S[S_EST_D], S[S_EST_PSI], S[S_EST_BEAMS] = N[N_TFIT], N[N_D], N[N_PSI], N[N_BEAMS]
    S[S_EST_FRESH] = 1.0 if t - N[N_TFIT] < FRESH_FIT_S else 0.0


@njit
def _references(t, S, brain, los_state, along_scale=1.0):
    """Brain._net_references with NetFollowingGuidance: (phase, psi_d, u_d, v_d, LOS state)."""
    if S[S_HAVE_EST] == 0:
        return 1, S[S_HOVER], 0.0, 0.0, los_state  # "wait": hover on the first heading
    if t - S[S_FIT_T] > brain.net_timeout_s:
        return 2, S[S_EST_PSI], 0.0, 0.0, los_state  # "lost": hover facing the last net
    phase = 3 if S[S_EST_FRESH] > 0 else 4
    ue, ve = 0.0, 0.0  # velocity error against the last references (the supervisor's)
    if S[S_HAVE_REFS] > 0:
        use_w = S[S_REF_REL] > 0 and S[S_HAVE_WATER] > 0
        ue = (S[S_WX] if use_w else S[S_VX]) - S[S_REF_U]
        ve = (S[S_WY] if use_w else S[S_VY]) - S[S_REF_V]
    distance = S[S_D_GUIDE] if sea_on(brain.sea) else S[S_EST_D]
    y_e = path_crosstrack_m(distance, brain.distance_m, brain.starboard)  # (7.11)
    psi_d = wrap_angle(S[S_EST_PSI] + brain.yaw_bias_rad)  # (7.1)
    scale = S[S_GOV] * along_scale * (S[S_SPEEDUP] if sea_on(brain.sea) else 1.0)  # the current speed-up
    u_d, v_d, los_state = los_step(brain.los, los_state, S[S_YAW], psi_d, y_e, brain.dt_s, scale, ue, ve)
    return phase, psi_d, u_d, v_d, los_state


@njit
def _inspection_references(t, S, N, brain, nav_prm, velocity_timeout_s, los_state, mission, current, events,
                           n_events):  # fmt: skip
    """Brain._inspection_references: the notes, the supervisor's step and the references of
    its mode. Returns (log phase, psi_d, u_d, v_d, depth_d, relative, band, LOS state,
    mission state, current state, events written)."""
    has = S[S_HAVE_EST] > 0
    if brain.kalman:
        status = NAV_TO_MISSION[nav_status(N, t, nav_prm)]
    else:
        status = (
            MISSION_NAV_SEARCHING
            if not has
            else (MISSION_NAV_OK if t - S[S_FIT_T] < brain.net_timeout_s else MISSION_NAV_LOST)
        )
    seen = has and status in (MISSION_NAV_OK, MISSION_NAV_COASTING)
    if brain.kalman:  # a beam gated out too long, or stuck: said once per beam
        for j in range(4):
            failed = (N[N_REJECT_RUN + j] >= nav_prm.failed_beam_pings) or (
                N[N_REPEATS + j] >= nav_prm.stuck_pings
            )
            bit = 1 << j
            if failed and not (int(S[S_BEAMS_NOTED]) & bit):
                S[S_BEAMS_NOTED] = float(int(S[S_BEAMS_NOTED]) | bit)
                mission, n_events = mission_note(mission, t, DVL_BEAM_REJECTED, j + 1.0, math.nan, math.nan,
                                                 events, n_events)  # fmt: skip
    # Brain._notes in the order the messages came, each stamped with its message's time
    fail_first = S[S_FAIL_NOTE_T] < S[S_NAN_NOTE_T] or math.isnan(S[S_NAN_NOTE_T])
    for turn in range(2):
        if (turn == 0) == fail_first and not math.isnan(S[S_FAIL_NOTE_T]):
            mask = float(1 << int(S[S_FAILED_THRUSTER]))
            mission, n_events = mission_note(mission, S[S_FAIL_NOTE_T], THRUSTERS_REPORT_FAILURE, mask,
                                             math.nan, math.nan, events, n_events)  # fmt: skip
            S[S_FAIL_NOTE_T] = math.nan
        if (turn == 0) != fail_first and not math.isnan(S[S_NAN_NOTE_T]):
            mission, n_events = mission_note(mission, S[S_NAN_NOTE_T], DVL_NAN_RANGES, math.nan, math.nan,
                                             math.nan, events, n_events)  # fmt: skip
            S[S_NAN_NOTE_T] = math.nan
    current, kind, speed, toward, was = current_report(brain.current, current)
    if kind == REPORT_FIRST:
        mission, n_events = mission_note(mission, t, CURRENT, speed, toward, math.nan, events, n_events)
    elif kind == REPORT_CHANGED:
        mission, n_events = mission_note(mission, t, CURRENT_CHANGED, speed, toward, was, events, n_events)
    if S[S_FAILED_THRUSTER] >= 0 and brain.mission.abort_on_thruster_failure:  # leave the net, surface
        mask = float(1 << int(S[S_FAILED_THRUSTER]))
        if has:
            mission, n_events = mission_escape(mission, t, S[S_EST_PSI], ESCAPE_THRUSTERS_FAILED, mask,
                                               math.nan, math.nan, events, n_events)  # fmt: skip
        else:
            mission, n_events = mission_abort(mission, t, THRUSTERS_FAILED, mask, math.nan, math.nan, events,
                                              n_events)  # fmt: skip
    if t - S[S_VEL_T] > velocity_timeout_s and (
        mission.phase == MISSION_FOLLOW or mission.phase == STEP_DEPTH
    ):
        mission, n_events = mission_note(
            mission, t, VELOCITY_LOST, math.nan, math.nan, math.nan, events, n_events
        )
    inputs = MissionInputs(
        t, S[S_DEPTH], S[S_YAW], status, S[S_EST_D] if seen else math.nan, S[S_EST_PSI] if seen else math.nan,
        S[S_HSCALE], math.nan if seen else S[S_CLOSEST],
        math.nan, 0.0,  # along-net speed, wave excursion: the reaction's, and no payload here reacts
    )  # fmt: skip
    mission, cmd, n_events = mission_step(brain.mission, brain.plan, mission, inputs, events, n_events)
    phase = MISSION_TO_LOG[cmd.phase]
    depth_d, band = cmd.depth_d_m, mission.band + 1.0
    if cmd.mode == MODE_FOLLOW and seen:
        net_phase, psi_d, u_d, v_d, los_state = _references(t, S, brain, los_state, cmd.speed_scale)
        relative = net_phase >= 3 and brain.relative_velocity
        return phase, psi_d, u_d, v_d, depth_d, relative, band, los_state, mission, current, n_events
    if cmd.mode == MODE_SEARCH:
        return (
            phase,
            cmd.heading_d_rad,
            cmd.surge_d_mps,
            0.0,
            depth_d,
            False,
            band,
            los_state,
            mission,
            current,
            n_events,
        )
    if cmd.mode == MODE_ESCAPE:
        S[S_ESCAPE] = cmd.heading_d_rad
        return phase, cmd.heading_d_rad, 0.0, 0.0, depth_d, False, band, los_state, mission, current, n_events
    if cmd.mode == MODE_BACK_OFF and has:
        return (
            phase,
            S[S_EST_PSI],
            BACK_OFF_SPEED_MPS,
            0.0,
            depth_d,
            False,
            band,
            los_state,
            mission,
            current,
            n_events,
        )
    heading = S[S_EST_PSI] if has else S[S_HOVER]
    return phase, heading, 0.0, 0.0, depth_d, False, band, los_state, mission, current, n_events


@njit
def _control_tick(t, S, N, brain, nav_prm, velocity_timeout_s, laws_state, los_state, mission, current, sea,
                  events, n_events, alloc, n_cmd, tau, commands, achieved, tel):  # fmt: skip
    """Brain.step for net following and the inspection: references, the four control laws
    with their overrides, allocation, the governor and the telemetry row ``tel``. Returns
    (phase, nav_status, control states, LOS state, mission state, current state, sea state,
    events)."""
    B_pinv, B, lo, hi = alloc
    if S[S_FAILED_THRUSTER] >= 0:  # the brain's allocation without it (ThrustAllocator(failed=...))
        B_pinv = brain.single_failure_pinv[int(S[S_FAILED_THRUSTER])]
    for j in range(tel.shape[0]):
        tel[j] = math.nan
    if S[S_HAVE_ATT] == 0 or S[S_HAVE_DEPTH] == 0:
        n_cmd[:] = 0.0
        return 0, 0, laws_state, los_state, mission, current, sea, n_events  # "init"
    psi = S[S_YAW]
    if S[S_HAVE_HOVER] == 0:
        S[S_HOVER], S[S_HAVE_HOVER] = psi, 1.0
    if brain.kalman:
        _estimate_from_filter(t, S, N, psi, nav_prm)
    on = sea_on(brain.sea)
    have_current = not math.isnan(current.north_mps)
    cn, ce = (current.north_mps, current.east_mps) if have_current else (0.0, 0.0)
    if on:  # Brain._sea_tick: the distance guidance reads, and the margin
        S[S_D_GUIDE], sea = sea_tick(brain.sea, sea, brain.dt_s, S[S_HAVE_EST] > 0, S[S_EST_D], S[S_EST_PSI],
                                     have_current, cn, ce)  # fmt: skip
        S[S_SPEEDUP] = sea.speed_factor
    band = math.nan
    if brain.inspection:
        phase, psi_d, u_d, v_d, depth_d, refs_relative, band, los_state, mission, current, n_events = (
            _inspection_references(t, S, N, brain, nav_prm, velocity_timeout_s, los_state, mission, current,
                                   events, n_events)
        )  # fmt: skip
    else:
        phase, psi_d, u_d, v_d, los_state = _references(t, S, brain, los_state)
        depth_d, refs_relative = brain.depth_m, phase >= 3 and brain.relative_velocity
    S[S_REF_U], S[S_REF_V], S[S_REF_REL], S[S_HAVE_REFS] = u_d, v_d, 1.0 if refs_relative else 0.0, 1.0
    use_w = refs_relative and S[S_HAVE_WATER] > 0
    u = S[S_WX] if use_w else S[S_VX]
    v = S[S_WY] if use_w else S[S_VY]
    ff_x, ff_y = 0.0, 0.0
    if on:  # ControlStage.step: the wave-filtered feedback and the feedforward
        u, v, ff_x, ff_y, sea = sea_control(brain.sea, sea, brain.dt_s, u, v, u_d, v_d, refs_relative, psi,
                                            have_current, cn, ce)  # fmt: skip
    if t - S[S_VEL_T] <= velocity_timeout_s:
        Ra = rotation_from_euler(S[S_ROLL], S[S_PITCH], S[S_YAW])
        depth_rate = Ra[2, 0] * S[S_VX] + Ra[2, 1] * S[S_VY] + Ra[2, 2] * S[S_VZ]
    else:
        depth_rate = S[S_DEPTH_RATE]
    err = (u - u_d, v - v_d, S[S_DEPTH] - depth_d, wrap_angle(psi - psi_d))
    rate = (0.0, 0.0, depth_rate, S[S_R])
    stale = t - S[S_VEL_T] > velocity_timeout_s and not use_w
    have_applied = S[S_HAVE_APPLIED] > 0
    laws, dt = brain.laws, brain.dt_s
    s0, s1, s2, s3 = laws_state
    escaping = math.isfinite(S[S_ESCAPE])
    if escaping:  # the whole horizontal force away from the net, in {n}, while the bow turns
        away_b = S[S_ESCAPE] - psi
        tau[0], tau[1] = brain.escape_force_n * math.cos(away_b), brain.escape_force_n * math.sin(away_b)
    elif stale and phase == LOG_SEARCH:  # open water: the thrust the damping model says
        tau[0] = brain.damping_linear[0] * u_d + brain.damping_quadratic[0] * u_d * abs(u_d)
        tau[1] = brain.damping_linear[1] * v_d + brain.damping_quadratic[1] * v_d * abs(v_d)
    elif stale:  # no velocity: hold the slow average thrust; backing off adds a push away
        tau[0] = S[S_HELD_X] + (-BACK_OFF_PUSH_N if u_d < 0 else 0.0)
        tau[1] = S[S_HELD_Y]
    else:  # the laws' anti-windup sees their own share of what was delivered
        tau[0], s0 = control_step(
            laws[0], s0, err[0], rate[0], 0.0, dt, S[S_APPLIED] - S[S_FF_X], have_applied
        )
        tau[1], s1 = control_step(laws[1], s1, err[1], rate[1], 0.0, dt, S[S_APPLIED + 1] - S[S_FF_Y],
                                  have_applied)  # fmt: skip
        tau[0] += ff_x
        tau[1] += ff_y
    law_branch = not escaping and not stale
    S[S_FF_X], S[S_FF_Y] = (ff_x, ff_y) if law_branch else (0.0, 0.0)
    if not stale:  # the held average: what balanced the current, not the wave-frequency part
        S[S_HELD_X] += (dt / HELD_AVERAGE_S) * (tau[0] - S[S_HELD_X])
        S[S_HELD_Y] += (dt / HELD_AVERAGE_S) * (tau[1] - S[S_HELD_Y])
    tau[2], s2 = control_step(laws[2], s2, err[2], rate[2], 0.0, dt, S[S_APPLIED + 2], have_applied)
    tau[3], s3 = control_step(laws[3], s3, err[3], rate[3], 0.0, dt, S[S_APPLIED + 3], have_applied)
    forces = np.empty(commands.shape[0])
    share = brain.sea.sway_share if brain.sea.surge_priority else 1.0  # distance keeping first (issue 13)
    h_scale, _, s_x = allocate_into(tau, B_pinv, B, lo, hi, escaping, share, forces, commands, achieved)
    S[S_HSCALE] = h_scale
    for i in range(4):
        S[S_APPLIED + i] = achieved[i]
    S[S_HAVE_APPLIED] = 1.0
    surge_only = brain.sea.surge_priority and brain.sea.governor_surge_only  # ControlStage.step
    S[S_GOV] = governor_step(brain.governor, S[S_GOV], s_x if surge_only else h_scale, brain.dt_s)
    for i in range(n_cmd.shape[0]):
        n_cmd[i] = min(max(commands[i], -1.0), 1.0)  # the ESC clips
    has = S[S_HAVE_EST] > 0
    d_est = S[S_EST_D] if has else math.nan
    row = (
        d_est, d_est - brain.distance_m, psi_d, u_d, v_d, depth_d, S[S_VX], S[S_VY],
        S[S_WX] if S[S_HAVE_WATER] > 0 else math.nan, S[S_WY] if S[S_HAVE_WATER] > 0 else math.nan,
        S[S_EST_BEAMS] if has else 0.0, t - S[S_FIT_T] if has else math.nan,
        tau[0], tau[1], tau[2], tau[3], h_scale, S[S_GOV], los_state.gamma, los_state.y_int,
        1.0 if stale else 0.0, N[N_RAW_D] if brain.kalman else d_est,
        (t - N[N_TFIT] if math.isfinite(N[N_TFIT]) else math.nan) if brain.kalman else math.nan,
        N[N_REJECTED] if brain.kalman else math.nan, band,
    )  # fmt: skip
    for j in range(len(row)):
        tel[j] = row[j]
    states = (s0, s1, s2, s3)
    for i in range(4):  # s of the sliding laws, alpha of the super-twisting ones
        if laws[i].law != PID:
            tel[len(row) + i] = states[i].s
        if laws[i].law >= STA_THESIS:
            tel[len(row) + 4 + i] = states[i].alpha
    if brain.sea.current_feedforward:  # Brain._sea_telemetry
        tel[len(row) + 8], tel[len(row) + 9] = ff_x, ff_y
    if brain.sea.adaptive_distance:
        tel[len(row) + 10] = sea.margin_m
    if brain.sea.wave_filter:
        w0 = wave_frequency_radps(brain.sea, sea)
        tel[len(row) + 11] = 2.0 * math.pi / w0 if not math.isnan(w0) else math.nan
    tel[len(row) + 12] = wrap_angle(psi_d - brain.yaw_bias_rad)  # Brain._telemetry
    if brain.kalman:
        nav = nav_status(N, t, nav_prm)
    else:
        nav = 1 if not has else (2 if t - S[S_FIT_T] < brain.net_timeout_s else 3)
    return phase, nav, states, los_state, mission, current, sea, n_events


@njit
def _log_truth(t, x, W, P, E, d_d_m, net_f, truth, row, thrust_row, ranges_row, water_row) -> None:
    """The truth half of the runner's log row (_log_row): state, d* and psi*, forces."""
    wall_depth = net_f[0]
    row[0] = t
    for i in range(6):
        row[1 + i] = x[i]
    row[6] = wrap_angle(x[5])
    for i in range(6):
        row[7 + i] = x[6 + i]
    c0, c1 = outline_closest(x[0], x[1], *truth)
    c2 = min(max(x[2], 0.0), wall_depth)
    w0, w1, w2 = c0 - x[0], c1 - x[1], c2 - x[2]
    d_true = math.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
    row[13], row[14], row[15] = d_true, d_true - d_d_m, math.atan2(w1, w0)
    thrust = thrust_from_spin(x[12:], P.thrust_forward_n, P.thrust_reverse_n)
    thrust_row[:] = thrust
    for jj, dof in enumerate((0, 1, 2, 5)):
        acc = 0.0
        for i in range(thrust.shape[0]):
            acc += P.thruster_matrix[dof, i] * thrust[i]
        row[16 + jj] = acc
    for j in range(4):
        ranges_row[j] = W[W_RANGES + j]
    w_now, _ = water_motion(x[0:3], t, E)
    water_row[:] = w_now


@njit
def run_chunk(x, S, N, W, counts, laws_state, los_state, mission, current, sea, events, k_start, k_stop,
              total_steps, dt, P, E, schedule, sensors, brain, nav_prm, velocity_timeout_s, d_d_m, alloc,
              beams, net_f, outline, truth, rngs, logs):  # fmt: skip
    """Advance the closed loop from physics step k_start until k_stop (or the end), logging
    one row per control tick, and the mission's events into ``events``; stops early when the
    mission is over. Returns (k, rows written, control states, LOS state, mission state,
    current state, sea state, events written, done). The
    order of events per step is the runner's: attitude, depth, DVL, ESC telemetry, then the
    control tick, then RK4. The world's sensors use ``sensors`` and the world's beams; the
    brain's tick only ``brain`` and the brain's beams."""
    log, log_thrust, log_ranges, log_water, log_tel, log_phase, log_nav = logs
    world_beams, brain_beams = beams
    rng_att, rng_depth, rng_dvl = rngs
    spe = (schedule.attitude, schedule.depth, schedule.dvl, schedule.esc, schedule.control)
    n_thr = x.shape[0] - 12
    n_cmd = W[W_SIZE : W_SIZE + n_thr].copy()
    commands, achieved, tau = np.empty(n_thr), np.empty(4), np.zeros(4)
    rows = 0
    n_events = 0
    done = False
    k = k_start
    while k <= total_steps and k < k_stop:
        t = k * dt
        if k >= _next_step(counts[0], spe[0]):
            counts[0] += 1
            _sample_attitude(x, t, S, rng_att, sensors)
        if k >= _next_step(counts[1], spe[1]):
            counts[1] += 1
            _sample_depth(x, t, S, rng_depth, sensors)
        if k >= _next_step(counts[2], spe[2]):
            counts[2] += 1
            if t >= sensors.dvl_faults.frozen_from_s and not math.isnan(W[W_PING_T]):
                t_ping, ranges, valid, n_valid, velocity, water, fom = _last_ping(W)  # a hung device
            else:
                t_ping = t
                ranges, valid, n_valid, velocity, water, fom = _dvl_ping(
                    x, t, E, sensors, net_f, outline, world_beams, rng_dvl
                )
                _keep_ping(W, t, ranges, valid, velocity, water, fom)
            current, sea = _brain_on_dvl(
                t_ping,
                S,
                N,
                brain,
                nav_prm,
                brain_beams,
                ranges,
                valid,
                n_valid,
                velocity,
                water,
                fom,
                current,
                sea,
            )
        if k >= _next_step(counts[3], spe[3]):
            counts[3] += 1  # ESC telemetry -> ControlStage.set_failed_thrusters
            failed = sensors.thruster_failed if t >= sensors.thruster_failed_from_s else -1
            if failed != int(S[S_FAILED_THRUSTER]):
                S[S_FAILED_THRUSTER] = failed
                if failed >= 0:  # (the world's failures do not heal: no THRUSTERS_HEALTHY)
                    S[S_FAIL_NOTE_T] = t
        if k >= _next_step(counts[4], spe[4]):
            counts[4] += 1
            phase, nav, laws_state, los_state, mission, current, sea, n_events = _control_tick(
                t, S, N, brain, nav_prm, velocity_timeout_s, laws_state, los_state, mission, current, sea,
                events, n_events, alloc, n_cmd, tau, commands, achieved, log_tel[rows],
            )  # fmt: skip
            if sensors.thruster_failed >= 0 and t >= sensors.thruster_failed_from_s:  # World.command
                n_cmd[sensors.thruster_failed] = 0.0
            if t >= sensors.current_step_at_s:  # World.command: the step acts from this tick on
                E.current_n[:] = sensors.current_step_n
            _log_truth(t, x, W, P, E, d_d_m, net_f, truth, log[rows], log_thrust[rows], log_ranges[rows],
                       log_water[rows])  # fmt: skip
            log_phase[rows], log_nav[rows] = phase, nav
            rows += 1
            if brain.inspection and (phase == DONE_PHASES[0] or phase == DONE_PHASES[1]):
                done = True
                break
        # physics to the next event
        next_k = total_steps + 1
        for i in range(5):
            next_k = min(next_k, _next_step(counts[i], spe[i]))
        next_k = max(next_k, k + 1)
        x[:] = rk4_advance(x, t, n_cmd, E, dt, next_k - k, P)
        k = next_k
        if rows >= log.shape[0]:
            break
    W[W_SIZE : W_SIZE + n_thr] = n_cmd
    return k, rows, laws_state, los_state, mission, current, sea, n_events, done


# -- the Python side: parameters from the world and brain objects, and the chunked run ---------
def _sensor_setup(world) -> SensorSetup:
    """The world's sensors as the kernel reads them."""
    a, d, v = world.attitude_sensor, world.depth_sensor, world.dvl
    return SensorSetup(
        tuple(float(c) for c in v.geometry.p_dvl_b_m), v.model, bool(v.water_track),
        a.angle_noise_std_rad, a.rate_noise_std_radps, d.noise_std_m, v.faults.kernel,
        *world.faults.current_step_kernel,
        -1 if world.faults.thruster_failed is None else int(world.faults.thruster_failed),
        float(world.faults.thruster_failed_from_s),
    )  # fmt: skip


def _brain_setup(brain) -> BrainSetup:
    """The brain's constants and laws, read from its own objects."""
    from netpen.brain.mission import CameraConfig, compiled_params, mission_plan

    cfg = brain.config
    g = cfg.guidance
    laws = tuple(brain.controllers[d].law for d in ("surge", "sway", "depth", "heading"))
    sup = brain.mission
    mission = sup.kernel_params if sup is not None else compiled_params(MissionParams())
    plan = (
        sup.plan
        if sup is not None
        else mission_plan(MissionParams(), CameraConfig(), g.distance_m, g.direction)
    )
    vehicle = cfg.vehicle
    n_thrusters = vehicle.thrusters.count
    return BrainSetup(
        tuple(float(c) for c in cfg.dvl.p_dvl_b_m), math.cos(cfg.dvl.beam_angle_rad), g.distance_m,
        g.depth_m, g.direction == "starboard", brain.guidance.yaw_bias_rad, g.relative_velocity,
        cfg.net_timeout_s, brain.dt_s, brain.nav is not None, brain.guidance.los.record,
        brain.governor.record, laws, sup is not None, mission, plan, brain.current.params,
        brain.control.escape_force_n, (float(vehicle.D_linear[0]), float(vehicle.D_linear[1])),
        (float(vehicle.D_quadratic[0]), float(vehicle.D_quadratic[1])), brain.sea.params,
        np.stack([ThrustAllocator(vehicle.thrusters, failed=(i,)).B_pinv for i in range(n_thrusters)]),
    )  # fmt: skip


@dataclass
class _Prepared:
    x: np.ndarray
    S: np.ndarray  # the brain's carried state
    N: np.ndarray  # the Kalman estimator's state (unused with the raw fit)
    W: np.ndarray  # the world's and the log's carried state
    counts: np.ndarray
    laws_state: tuple[ControlState, ControlState, ControlState, ControlState]
    los_state: LosState
    mission: MissionState
    current: CurrentState
    sea: SeaState
    events: np.ndarray  # the mission's events of one chunk (EVENT_DTYPE)
    args: tuple
    bufs: tuple
    total_steps: int
    steps_per_chunk: int
    dt: float
    n_thr: int


def _prepare(s, world, brain, chunk_s: float) -> _Prepared:
    """The kernel's arguments, read from the world and brain the reference engine would run."""
    from netpen.brain.frontend import VELOCITY_TIMEOUT_S

    physics_hz = s.sim.physics_hz
    schedule = Schedule(
        physics_hz / s.attitude_sensor.rate_hz, physics_hz / s.depth_sensor.rate_hz,
        physics_hz / s.dvl.rate_hz, physics_hz / 2.0, physics_hz / s.sim.control_hz,
    )  # fmt: skip
    alloc = brain.allocator
    net = world.net
    n_thr = world.vehicle.thrusters.count
    S = np.zeros(S_SIZE)
    S[S_GOV] = S[S_HSCALE] = S[S_SPEEDUP] = 1.0
    S[S_VEL_T] = -math.inf
    S[S_ESCAPE] = S[S_CLOSEST] = S[S_NAN_NOTE_T] = S[S_FAIL_NOTE_T] = math.nan
    S[S_FAILED_THRUSTER] = -1.0
    W = np.zeros(W_SIZE + n_thr)
    W[W_RANGES : W_RANGES + 4] = W[W_PING_T] = np.nan
    rows = int(math.ceil(chunk_s * s.sim.control_hz)) + 2
    bufs = (
        np.empty((rows, len(STATE_COLUMNS))), np.empty((rows, n_thr)), np.empty((rows, 4)),
        np.empty((rows, 3)), np.empty((rows, len(TELEMETRY_FILLED))),
        np.empty(rows, np.int64), np.empty(rows, np.int64),
    )  # fmt: skip
    dt = 1.0 / physics_hz
    from netpen.brain.estimator import EstimatorParams

    nav_prm = brain.nav.params if brain.nav is not None else EstimatorParams()
    brain_dvl = brain.config.dvl
    env = world.env._replace(current_n=world.env.current_n.copy())  # a current step writes into it
    args = (
        dt, world.params, env, schedule, _sensor_setup(world), _brain_setup(brain), nav_prm,
        VELOCITY_TIMEOUT_S, s.guidance.distance_m, (alloc.B_pinv, alloc.B, alloc.lo, alloc.hi),
        (world.dvl.geometry.unit_beams_d(), (brain_dvl.unit_beams_d(), brain_dvl.beam_vectors_d())),
        net.kernel_params,
        net.outline.kernel_arrays[:6], (net.truth_outline or net.outline).kernel_arrays,
        (world.attitude_sensor.rng, world.depth_sensor.rng, world.dvl.rng),
    )  # fmt: skip
    laws_state = tuple(brain.controllers[d].state for d in ("surge", "sway", "depth", "heading"))
    return _Prepared(
        world.x.copy(), S, initial_state(), W, np.zeros(5, np.int64), laws_state, brain.guidance.los.state,
        MissionState(), CurrentState(), SeaState(), np.zeros(EVENTS_PER_CHUNK, EVENT_DTYPE), args, bufs,
        int(round(s.duration_s * physics_hz)), int(round(chunk_s * physics_hz)), dt, n_thr,
    )  # fmt: skip


def _chunk(p: _Prepared, k: int, k_stop: int) -> tuple[int, int, int, bool]:
    """Run the kernel from step k to k_stop: (next step, rows, events written, done)."""
    k, rows, p.laws_state, p.los_state, p.mission, p.current, p.sea, n_events, done = run_chunk(
        p.x, p.S, p.N, p.W, p.counts, p.laws_state, p.los_state, p.mission, p.current, p.sea, p.events, k,
        k_stop,
        p.total_steps, *p.args, p.bufs,
    )  # fmt: skip
    return k, rows, n_events, done


def warm_up(s, world, brain) -> None:
    """Load (or compile) the kernel: a call that runs no step."""
    p = _prepare(s, world, brain, chunk_s=1.0)
    _chunk(p, 0, 0)


def run_compiled(
    s, world, brain, log, progress=None, chunk_s: float = 600.0, on_events=None
) -> tuple[int, list]:
    """Run scenario ``s`` on the compiled engine; rows go to ``log`` (a RunLog) chunk by
    chunk, the mission's events to ``on_events(events)`` as each chunk ends. Returns the
    mission's events."""
    from netpen.brain.telemetry import TELEMETRY_KEYS

    p = _prepare(s, world, brain, chunk_s)
    noted: set[str] = set()
    all_events: list = []
    k, done = 0, False
    while k <= p.total_steps and not done:
        k, rows, n_events, done = _chunk(p, k, k + p.steps_per_chunk)
        log_f, log_thr, log_rng, log_wat, log_tel, log_ph, log_nav = (b[:rows] for b in p.bufs)
        cols: dict[str, object] = {name: log_f[:, i].copy() for i, name in enumerate(STATE_COLUMNS)}
        blocks = ((log_thr, thrust_columns(p.n_thr)), (log_rng, RANGE_COLUMNS), (log_wat, WATER_COLUMNS))
        for block, names in blocks:
            cols.update({name: block[:, i].copy() for i, name in enumerate(names)})
        for name in TELEMETRY_KEYS:
            cols[name] = (
                log_tel[:, TELEMETRY_FILLED.index(name)].copy()
                if name in TELEMETRY_FILLED
                else np.full(rows, np.nan)
            )
        _cone_truth(cols, world.net, s.guidance.distance_m)
        cols["phase"] = [LOG_PHASES[c] for c in log_ph]
        cols["nav_status"] = [NAV_STATUS[c] for c in log_nav]
        log.append_columns(cols)
        events = events_from_rows(p.events[:n_events], noted)
        all_events.extend(events)
        if on_events is not None and events:
            on_events(events)
        world.x[:] = p.x
        world.t_s = min(k, p.total_steps) * p.dt
        if progress is not None:
            progress(min(k, p.total_steps) * p.dt, s.duration_s)
    return all_events


def _cone_truth(cols: dict, net, d_d_m: float) -> None:
    """The kernel's d* is to the side wall; where a cone bottom could be nearer (closer to the
    wall's foot than to the wall) take the net's own ground truth, so the log is the
    reference engine's."""
    if getattr(net, "bottom", None) != "cone":
        return
    near_foot = np.flatnonzero(net.wall_depth_m - cols["down_m"] < cols["d_true_m"])
    for i in near_foot:
        d, psi = net.distance_and_bearing(
            np.array([cols["north_m"][i], cols["east_m"][i], cols["down_m"][i]])
        )
        cols["d_true_m"][i], cols["ye_true_m"][i], cols["psi_true_rad"][i] = d, d - d_d_m, psi
