"""The compiled engine: the closed loop of net following, path following, reference tracking
and the inspection mission in one numba kernel.

``sim.engine = "compiled"`` is scheduling, the world's side and log packing around the same
compiled functions the readable engine calls (``tests/test_single_definition.py`` checks it).
The world's side: the plant (``world/dynamics.py``), the sensors' device models and faults
(``world/sensors.py``), the ray casts and ground truth on the net, analytic or meshed
(``world/net_kernels.py``, the record ``NetKernel``), what ``World.command`` does with a
command, over the records ``Schedule`` and ``SensorSetup`` and the world's carried state ``W``.
The brain's side is the brain's own: what a message does and the whole control tick are
:mod:`netpen.brain.tick`'s functions (``on_dvl``, ``on_thruster_status``, ``brain_tick``) and
the front end's (``front_attitude``, ``front_depth``, ``front_navigation_velocity``,
``front_position``), over the brain's records (``Brain.setup`` and ``Brain.records``): nothing of
the GNC is written here. ``tests/sim/test_compiled_engine.py`` runs both engines on the same
scenarios, missions included, and compares every logged column to 1e-9 and every metric and
mission event.

The kernel runs in chunks of simulated time; between chunks the log rows and the
mission's events go to the streamed run log and events.jsonl (a kill loses at most the
last chunk) and the progress bar moves; a mission that ends stops the run.

Not here (the scenario is refused at load, naming the field,
``scenario.compiled_engine_unsupported``): the operator, the camera and the payload's reaction
and mission timing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from netpen._jit import njit
from netpen.brain.estimator import NAV_STATUS
from netpen.brain.frontend import front_attitude, front_depth, front_navigation_velocity, front_position
from netpen.brain.mission_events import EVENT_DTYPE, events_from_rows
from netpen.brain.references import REF_SIZE
from netpen.brain.telemetry import TELEMETRY_KEYS
from netpen.brain.tick import PHASE_ABORTED, PHASE_DONE, PHASE_NAMES, brain_tick, on_dvl, on_thruster_status
from netpen.frames import rotation_from_euler, wrap_angle
from netpen.sim.log import RANGE_COLUMNS, STATE_COLUMNS, WATER_COLUMNS, thrust_columns
from netpen.world.dynamics import rk4_advance, thrust_from_spin, water_motion
from netpen.world.net_kernels import net_closest, net_range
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
    navigation_velocity_reading,
    position_reading,
)

EVENTS_PER_CHUNK = 4096


class Schedule(NamedTuple):
    """Physics steps per event of each periodic process (the runner's schedules)."""

    attitude: float
    depth: float
    dvl: float
    esc: float
    nav_dvl: float  # 0: no navigation DVL
    positioning: float  # 0: no positioning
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
    nav_velocity_noise_std_mps: float  # the navigation DVL's (NavigationDvl)
    position_noise_std_m: float  # the acoustic positioning's (PositionSensor)


# -- the world's and the log's carried state W --------------------------------------------------
W_RANGES = 0  # the last DVL slant ranges [4], for the log
# the device's last message, repeated by a frozen DVL (DvlSensor.measure): its time (NaN before
# the first), valid flags [4], bottom-track velocity [3] and its flag, water track [3], figure of merit
W_PING_T, W_PING_VALID, W_PING_VELOCITY, W_PING_VELOCITY_VALID, W_PING_WATER, W_PING_FOM = 4, 5, 9, 12, 13, 16
W_SIZE = 17  # then the held thruster commands [n_thr]


@njit
def _next_step(count, steps_per_event) -> int:
    return math.ceil(count * steps_per_event - 1e-9)


@njit
def _dvl_ping(x, t, E, sensors, net, unit_beams, rng):
    """DvlSensor._measure with the net's ray cast (an analytic or a meshed net): (slant ranges,
    valid, bottom-track velocity, its flag, water-track velocity (NaN without), figure of merit) in {d}."""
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
        true_r[j] = net_range(o, dj, net)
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
    velocity, velocity_valid, fom = dvl_bottom_track(v_dvl, n_valid, rng, sensors.dvl)
    water = np.full(3, np.nan)
    if sensors.water_track:
        w_n, _ = water_motion(x[0:3], t, E)
        water = dvl_water_track(v_dvl, R, w_n, rng, sensors.dvl)
    if nan_fields:
        dvl_nan_fields(ranges, valid, velocity)
        velocity_valid = True
    return ranges, valid, velocity, velocity_valid, water, fom


@njit
def _keep_ping(W, t, ranges, valid, velocity, velocity_valid, water, fom) -> None:
    """The device's message, kept in W (its ranges also for the log)."""
    W[W_PING_T], W[W_PING_FOM], W[W_PING_VELOCITY_VALID] = t, fom, 1.0 if velocity_valid else 0.0
    for j in range(4):
        W[W_RANGES + j], W[W_PING_VALID + j] = ranges[j], 1.0 if valid[j] else 0.0
    for i in range(3):
        W[W_PING_VELOCITY + i], W[W_PING_WATER + i] = velocity[i], water[i]


@njit
def _last_ping(W):
    """The message :func:`_keep_ping` kept: (t, ranges, valid, velocity, its flag, water, fom)."""
    return (
        W[W_PING_T], W[W_RANGES : W_RANGES + 4].copy(), W[W_PING_VALID : W_PING_VALID + 4] > 0.5,
        W[W_PING_VELOCITY : W_PING_VELOCITY + 3].copy(), W[W_PING_VELOCITY_VALID] > 0.5,
        W[W_PING_WATER : W_PING_WATER + 3].copy(), W[W_PING_FOM],
    )  # fmt: skip


@njit
def _log_truth(t, x, W, P, E, d_d_m, net, row, thrust_row, ranges_row, water_row) -> None:
    """The truth half of the runner's log row (_log_row): state, d* and psi* (the net's
    closest point), forces."""
    row[0] = t
    for i in range(6):
        row[1 + i] = x[i]
    row[6] = wrap_angle(x[5])
    for i in range(6):
        row[7 + i] = x[6 + i]
    c0, c1, c2 = net_closest(x[0], x[1], x[2], net)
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
def run_chunk(x, records, counts, states, events, k_start, k_stop, total_steps, W, dt, P, E, schedule,
              sensors, setup, d_d_m, world_beams, net, rngs, logs):  # fmt: skip
    """Advance the closed loop from physics step k_start until k_stop (or the end), logging
    one row per control tick, and the mission's events into ``events``; stops early when the
    mission is over. Returns (k, rows written, the brain's NamedTuple states, events written,
    done). The order of events per step is the runner's: attitude, depth, DVL, ESC telemetry,
    the navigation DVL and positioning (when fitted), then the control tick and World.command,
    then RK4. The world's sensors use ``sensors`` and the world's beams; the brain's functions
    only the brain's records ``setup`` and ``records``."""
    F, R, N, B, C, M = records
    laws_state, los_state, mission, current, sea = states
    log, log_thrust, log_ranges, log_water, log_tel, log_phase, log_nav = logs
    rng_att, rng_depth, rng_dvl, rng_nav, rng_pos = rngs
    spe = (schedule.attitude, schedule.depth, schedule.dvl, schedule.esc, schedule.nav_dvl,
           schedule.positioning, schedule.control)  # fmt: skip
    n_thr = x.shape[0] - 12
    n_cmd = W[W_SIZE : W_SIZE + n_thr].copy()
    refs, tau, achieved = np.empty(REF_SIZE), np.empty(4), np.empty(4)
    forces, commands = np.empty(n_thr), np.empty(n_thr)
    rows, n_events, done = 0, 0, False
    k = k_start
    while k <= total_steps and k < k_stop:
        t = k * dt
        if k >= _next_step(counts[0], spe[0]):  # AttitudeSensor.measure, then Brain.handle
            counts[0] += 1
            roll, pitch, yaw, p, q, r = attitude_reading(
                x[0:6], x[6:12], rng_att, sensors.angle_noise_std_rad, sensors.rate_noise_std_radps
            )
            front_attitude(F, t, roll, pitch, yaw, p, q, r)
        if k >= _next_step(counts[1], spe[1]):  # DepthSensor.measure, then Brain.handle
            counts[1] += 1
            front_depth(F, t, depth_reading(x[2], rng_depth, sensors.depth_noise_std_m))
        if k >= _next_step(counts[2], spe[2]):  # DvlSensor.measure, then Brain.handle
            counts[2] += 1
            if t >= sensors.dvl_faults.frozen_from_s and not math.isnan(W[W_PING_T]):
                t_ping, ranges, valid, velocity, velocity_valid, water, fom = _last_ping(W)  # a hung device
            else:
                t_ping = t
                ranges, valid, velocity, velocity_valid, water, fom = _dvl_ping(
                    x, t, E, sensors, net, world_beams, rng_dvl
                )
                _keep_ping(W, t, ranges, valid, velocity, velocity_valid, water, fom)
            _, current, sea = on_dvl(
                B, F, R, N, M, setup.nav, setup.net_map, setup.current, setup.sea, t_ping, ranges, valid,
                velocity, velocity_valid, water, fom, current, sea, setup.inspection,
            )  # fmt: skip
        if k >= _next_step(counts[3], spe[3]):  # ThrusterSensor.measure, then Brain.handle
            counts[3] += 1
            failed = sensors.thruster_failed if t >= sensors.thruster_failed_from_s else -1
            on_thruster_status(B, C, t, float(1 << failed) if failed >= 0 else 0.0, setup.inspection)
        if spe[4] > 0 and k >= _next_step(counts[4], spe[4]):  # NavigationDvl.measure, Brain.handle
            counts[4] += 1
            front_navigation_velocity(
                F, t, *navigation_velocity_reading(x[6:12], rng_nav, sensors.nav_velocity_noise_std_mps)
            )
        if spe[5] > 0 and k >= _next_step(counts[5], spe[5]):  # PositionSensor.measure, Brain.handle
            counts[5] += 1
            front_position(F, *position_reading(x[0:6], rng_pos, sensors.position_noise_std_m))
        if k >= _next_step(counts[6], spe[6]):
            counts[6] += 1
            phase, nav, laws_state, los_state, mission, current, sea, n_events = brain_tick(
                setup, t, F, R, N, B, C, M, laws_state, los_state, mission, current, sea, events, n_events,
                refs, tau, forces, commands, achieved, log_tel[rows],
            )  # fmt: skip
            for i in range(n_thr):  # World.command: the ESC clips; a failed thruster stops
                n_cmd[i] = min(max(commands[i], -1.0), 1.0)
            if sensors.thruster_failed >= 0 and t >= sensors.thruster_failed_from_s:
                n_cmd[sensors.thruster_failed] = 0.0
            if t >= sensors.current_step_at_s:  # the step acts from this tick on
                E.current_n[:] = sensors.current_step_n
            _log_truth(
                t, x, W, P, E, d_d_m, net, log[rows], log_thrust[rows], log_ranges[rows], log_water[rows]
            )
            log_phase[rows], log_nav[rows] = phase, nav
            rows += 1
            if setup.inspection and phase in (PHASE_DONE, PHASE_ABORTED):
                done = True
                break
        # physics to the next event
        next_k = total_steps + 1
        for i in range(7):
            if spe[i] > 0:
                next_k = min(next_k, _next_step(counts[i], spe[i]))
        next_k = max(next_k, k + 1)
        x[:] = rk4_advance(x, t, n_cmd, E, dt, next_k - k, P)
        k = next_k
        if rows >= log.shape[0]:
            break
    W[W_SIZE : W_SIZE + n_thr] = n_cmd
    return k, rows, (laws_state, los_state, mission, current, sea), n_events, done


# -- the Python side: the kernel's arguments from the world and brain objects, the chunked run ----
def _sensor_setup(world) -> SensorSetup:
    """The world's sensors as the kernel reads them."""
    a, d, v = world.attitude_sensor, world.depth_sensor, world.dvl
    return SensorSetup(
        tuple(float(c) for c in v.geometry.p_dvl_b_m), v.model, bool(v.water_track),
        a.angle_noise_std_rad, a.rate_noise_std_radps, d.noise_std_m, v.faults.kernel,
        *world.faults.current_step_kernel,
        -1 if world.faults.thruster_failed is None else int(world.faults.thruster_failed),
        float(world.faults.thruster_failed_from_s),
        world.nav_dvl.velocity_noise_std_mps if world.nav_dvl is not None else 0.0,
        world.positioning.noise_std_m if world.positioning is not None else 0.0,
    )  # fmt: skip


@dataclass
class _Prepared:
    x: np.ndarray
    records: tuple  # the brain's state arrays (F, R, N, B, C, M: netpen.brain.tick.TickRecords)
    W: np.ndarray  # the world's and the log's carried state
    counts: np.ndarray
    states: tuple  # the brain's NamedTuple states (laws, LOS, mission, current, sea)
    events: np.ndarray  # the mission's events of one chunk (EVENT_DTYPE)
    args: tuple
    bufs: tuple
    total_steps: int
    steps_per_chunk: int
    dt: float
    n_thr: int


def _prepare(s, world, brain, chunk_s: float) -> _Prepared:
    """The kernel's arguments, read from the world and brain the reference engine would run."""
    physics_hz = s.sim.physics_hz
    schedule = Schedule(
        physics_hz / s.attitude_sensor.rate_hz, physics_hz / s.depth_sensor.rate_hz,
        physics_hz / s.dvl.rate_hz, physics_hz / 2.0,
        physics_hz / s.nav_dvl.rate_hz if s.nav_dvl.enabled else 0.0,
        physics_hz / s.positioning.rate_hz if s.positioning.enabled else 0.0, physics_hz / s.sim.control_hz,
    )  # fmt: skip
    n_thr = world.vehicle.thrusters.count
    W = np.zeros(W_SIZE + n_thr)
    W[W_RANGES : W_RANGES + 4] = W[W_PING_T] = np.nan
    rows = int(math.ceil(chunk_s * s.sim.control_hz)) + 2
    bufs = (
        np.empty((rows, len(STATE_COLUMNS))), np.empty((rows, n_thr)), np.empty((rows, 4)),
        np.empty((rows, 3)), np.empty((rows, len(TELEMETRY_KEYS))),
        np.empty(rows, np.int64), np.empty(rows, np.int64),
    )  # fmt: skip
    dt = 1.0 / physics_hz
    env = world.env._replace(current_n=world.env.current_n.copy())  # a current step writes into it
    args = (
        dt, world.params, env, schedule, _sensor_setup(world), brain.setup(), s.guidance.distance_m,
        world.dvl.geometry.unit_beams_d(), world.net.kernel,
        (world.attitude_sensor.rng, world.depth_sensor.rng, world.dvl.rng, *(
            sensor.rng if sensor is not None else np.random.default_rng(0)  # never drawn from
            for sensor in (world.nav_dvl, world.positioning))),
    )  # fmt: skip
    r = brain.records()
    return _Prepared(
        world.x.copy(), (r.F, r.R, r.N, r.B, r.C, r.M), W, np.zeros(7, np.int64),
        (r.laws_state, r.los_state, r.mission, r.current, r.sea), np.zeros(EVENTS_PER_CHUNK, EVENT_DTYPE),
        args, bufs, int(round(s.duration_s * physics_hz)), int(round(chunk_s * physics_hz)), dt, n_thr,
    )  # fmt: skip


def _chunk(p: _Prepared, k: int, k_stop: int) -> tuple[int, int, int, bool]:
    """Run the kernel from step k to k_stop: (next step, rows, events written, done)."""
    k, rows, p.states, n_events, done = run_chunk(
        p.x, p.records, p.counts, p.states, p.events, k, k_stop, p.total_steps, p.W, *p.args, p.bufs
    )
    return k, rows, n_events, done


def warm_up(s, world, brain) -> None:
    """Load (or compile) the kernel: a call that runs no step."""
    p = _prepare(s, world, brain, chunk_s=1.0)
    _chunk(p, 0, 0)


def run_compiled(
    s, world, brain, log, progress=None, chunk_s: float = 600.0, on_events=None, stop=None
) -> tuple[int, list]:
    """Run scenario ``s`` on the compiled engine; rows go to ``log`` (a RunLog) chunk by
    chunk, the mission's events to ``on_events(events)`` as each chunk ends. Returns the
    mission's events. ``stop`` (a :class:`netpen.sim.stop.StopRequest`): when set, no further
    chunk starts (a signal waits for the chunk in flight: the kernel is never unwound)."""
    p = _prepare(s, world, brain, chunk_s)
    noted: set[str] = set()
    all_events: list = []
    k, done = 0, False
    while k <= p.total_steps and not done and not (stop is not None and stop.signum is not None):
        k, rows, n_events, done = _chunk(p, k, k + p.steps_per_chunk)
        log_f, log_thr, log_rng, log_wat, log_tel, log_ph, log_nav = (b[:rows] for b in p.bufs)
        cols: dict[str, object] = {name: log_f[:, i].copy() for i, name in enumerate(STATE_COLUMNS)}
        blocks = (
            (log_thr, thrust_columns(p.n_thr)), (log_rng, RANGE_COLUMNS), (log_wat, WATER_COLUMNS),
            (log_tel, TELEMETRY_KEYS),
        )  # fmt: skip
        for block, names in blocks:
            cols.update({name: block[:, i].copy() for i, name in enumerate(names)})
        cols["phase"] = [PHASE_NAMES[c] for c in log_ph]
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
