"""The ArduSub path of a rehearsal, end to end in one process: the live runner's stick mapping
(:meth:`ArduSubMixer.sticks_for`), the simulated ArduSub's stick handling
(:func:`stick_to_force_fraction`, what :meth:`SimArduSub.current_demand` applies), the sil
server's mixer (:meth:`ArduSubMixer.thruster_commands`) and the world's thrusters in steady
state. No sockets: the wire is covered by tests/devices and tests/live.

Vehicles: the default Argus Mini (derived factors, ArduSub's generic saturation), the
BlueROV2 Heavy vehicle file (ArduSub's ``vectored_6dof`` factors and group normalisation),
and a six-thruster BlueROV2 built from the Heavy's horizontal thrusters (ArduSub's
``vectored`` frame, with its forward/vertical decoupling).
"""

from __future__ import annotations

import numpy as np
import pytest

from netpen.devices.ardusub import (
    STICK_MAX,
    THROTTLE_NEUTRAL,
    force_fraction_to_stick,
    stick_to_force_fraction,
)
from netpen.scenario import default_scenario
from netpen.sil.mixer import AXIS_WRENCH_ROWS, FV_COUPLING_K_DEFAULT, ArduSubMixer
from netpen.sim.build import build_world
from netpen.vehicle_config import read_vehicle_file

# half a stick count per axis [x, y, z, r], of full stick: the sticks' integer rounding (the
# throttle has 500 counts each way of neutral, the others 1000)
STICK_HALF_COUNT = 0.5 / np.array([STICK_MAX, STICK_MAX, THROTTLE_NEUTRAL, STICK_MAX])
SETTLE_TIME_CONSTANTS = 25.0  # the thrusters' first-order lag decays to e^-25 of a step


def _bluerov2_standard() -> dict:
    """A standard (six-thruster) BlueROV2: the Heavy's horizontal thrusters, two vertical ones
    on the beam as ArduSub's ``vectored`` frame has them (motor 5 starboard, 6 port)."""
    raw = read_vehicle_file("bluerov2")
    units = raw["thrusters"]["unit"][:4] + [
        {"name": "vertical-starboard", "position_m": [0.0, 0.11, 0.0], "direction": [0.0, 0.0, 1.0]},
        {"name": "vertical-port", "position_m": [0.0, -0.11, 0.0], "direction": [0.0, 0.0, 1.0]},
    ]
    return {**raw, "name": "bluerov2-standard", "thrusters": {**raw["thrusters"], "unit": units}}


SCENARIOS = {
    "argus-mini": default_scenario(),
    "bluerov2-heavy": default_scenario().with_changes(**{"vehicle.preset": "bluerov2"}),
    "bluerov2-standard": default_scenario().with_changes(**{"vehicle.definition": _bluerov2_standard()}),
}
SOURCES = {
    "argus-mini": "derived",
    "bluerov2-heavy": "ardusub:vectored_6dof",
    "bluerov2-standard": "ardusub:vectored",
}


@pytest.fixture(scope="module", params=sorted(SCENARIOS))
def rig(request):
    """The runner's mixer (the brain's vehicle file), the world and the sil server's mixer (the world's)."""
    scenario = SCENARIOS[request.param]
    world = build_world(scenario)
    vehicle = scenario.vehicle.config()
    # the rehearsal's world is the vehicle file exactly: otherwise no mapping could be exact
    assert world.params.thrust_forward_n == vehicle.thrusters.max_forward_n
    assert world.params.thrust_reverse_n == vehicle.thrusters.max_reverse_n
    runner_mixer = ArduSubMixer(vehicle)
    assert runner_mixer.source == SOURCES[request.param]
    return request.param, runner_mixer, ArduSubMixer(world.vehicle), world


def _world_wrench(world, server_mixer, sticks, js_gain) -> np.ndarray:
    """Steady [X, Y, Z, N] the world's thrusters deliver for sticks, through the simulated ArduSub."""
    demand = stick_to_force_fraction(sticks.x, sticks.y, sticks.z, sticks.r, js_gain, 1.0, "quadratic")
    world.command(server_mixer.thruster_commands(demand))
    tau_s = world.vehicle.thrusters.time_constant_s
    dt_s = 1e-2
    world.advance(dt_s, int(np.ceil(SETTLE_TIME_CONSTANTS * tau_s / dt_s)))
    return (world.params.thruster_matrix @ world.thrust_n())[list(AXIS_WRENCH_ROWS)]


def _quantisation_bound(mixer: ArduSubMixer, js_gain: float) -> np.ndarray:
    """Largest change of [X, Y, Z, N] when every axis command moves by half a stick count.

    d(k |m| m)/dm = 2 k |m| <= 2 k_max inside the linear range (|m| <= 1), so row r moves by at
    most sum_i |T_ri| 2 k_max sum_j |F_ij| delta_j, delta_j = half a count of axis j times the gain.
    """
    T = np.asarray(mixer._T)[list(AXIS_WRENCH_ROWS)]
    k_max = max(mixer._forward_n, mixer._reverse_n)
    per_motor = 2.0 * k_max * (np.abs(mixer.factors) @ (STICK_HALF_COUNT * js_gain))
    return np.abs(T) @ per_motor


def _demands(mixer: ArduSubMixer) -> list[np.ndarray]:
    """Each axis and sign at 0.3, 1 and 1.5 of that direction's authority; combined ones."""
    out = []
    for j in range(4):
        for sign, authority in ((1.0, mixer.authority_positive_n), (-1.0, mixer.authority_negative_n)):
            for share in (0.3, 1.0, 1.5):
                tau = np.zeros(4)
                tau[j] = sign * share * authority[j]
                out.append(tau)
    a = mixer.authority_n
    # the live inspection's saturated tick: full reverse surge, some sway and depth
    out.append(np.array([-1.0, 0.053, 0.107, -0.002]) * a)
    out.append(np.array([0.5, 0.3, 0.0, 0.1]) * a)
    out.append(np.array([-0.6, -0.2, 0.1, 0.05]) * a)
    rng = np.random.default_rng(11)
    for _ in range(12):
        out.append(rng.uniform(-1.2, 1.2, 4) * a)
    return out


@pytest.mark.parametrize("js_gain", [1.0, 0.5])
def test_the_world_delivers_what_the_runner_predicts(rig, js_gain):
    """For constant demands on each axis and sign and for combined ones, the world's steady force
    through the simulated ArduSub equals the runner's prediction for the sticks it sends, and that
    is the demand (or the shares of it that fit), up to the sticks' rounding.

    Tolerances: world vs prediction, 1e-6 of the authority (the thrusters' lag after
    SETTLE_TIME_CONSTANTS, and float round-off: both far below it); prediction vs demand, the
    bound of a half-count stick rounding (:func:`_quantisation_bound`)."""
    name, mixer, server_mixer, world = rig
    bound = _quantisation_bound(mixer, js_gain)
    for tau in _demands(mixer):
        sol = mixer.sticks_for(tau, js_gain, 1.0)
        world_n = _world_wrench(world, server_mixer, sol.sticks, js_gain)
        np.testing.assert_allclose(
            world_n, sol.delivered_n, rtol=0, atol=1e-6 * float(np.min(mixer.authority_n))
        )
        wanted = tau * sol.share
        assert np.all(np.abs(sol.delivered_n - wanted) <= bound), (name, tau, sol.delivered_n, wanted)


def test_single_axis_authority_per_direction(rig):
    """One axis alone, each way: what the solve delivers is pure (nothing on the other axes) and at
    most the full-stick authority of that direction; it is all of it where full stick on that axis
    is pure already, less where full stick couples into another axis (the Argus Mini's sway and
    yaw run two motors astern, weaker, so full stick also surges); every smaller share is whole."""
    _, mixer, _, _ = rig
    for j in range(4):
        for sign, authority in ((1.0, mixer.authority_positive_n), (-1.0, mixer.authority_negative_n)):
            tau = np.zeros(4)
            tau[j] = sign * 2.0 * authority[j]
            c, _ = mixer.solve(tau)
            pure = mixer.wrench(c)
            assert np.max(np.abs(np.delete(pure, j))) <= 1e-9 * authority[j]
            capacity = abs(pure[j])
            assert capacity <= authority[j] * (1 + 1e-9)
            full_stick = mixer.wrench(sign * np.eye(4)[j])
            coupled = np.max(np.abs(np.delete(full_stick, j)) / np.delete(mixer.authority_n, j)) > 1e-9
            if not coupled:
                assert capacity == pytest.approx(authority[j], rel=1e-9)
            else:
                assert capacity < authority[j] * (1 - 1e-6)
            for share in (0.25, 0.999):
                tau[j] = sign * share * capacity
                c, share = mixer.solve(tau)
                assert np.all(share == 1.0)
                assert mixer.wrench(c)[j] == pytest.approx(tau[j], rel=1e-9)


def _use(mixer: ArduSubMixer, c: np.ndarray, axes: list[int], gains: np.ndarray) -> float:
    """The largest of a group's motor commands, its axis commands over their gains and (vectored
    frame) the forward command over its decoupling limit: 1 when a limit is reached."""
    motors = np.any(mixer.factors[:, axes] != 0.0, axis=1)
    use = max(
        np.max(np.abs(mixer.factors[np.ix_(motors, axes)] @ c[axes])), np.max(np.abs(c[axes]) / gains[axes])
    )
    if mixer.source == "ardusub:vectored" and c[0] != 0.0 and 0 in axes:
        use = max(use, abs(c[0]) / (1.0 - FV_COUPLING_K_DEFAULT * abs(c[2])))
    return use


def test_the_solve_stays_in_the_linear_range_and_gives_up_by_priority(rig):
    """Commands keep every motor and axis inside its limit (no frame's saturation acts). What does
    not fit is given up in order: Z is cut only at its own limit; surge and yaw together (equal
    shares) only at the horizontal limit with no sway left; sway only to the largest share that
    fits, to the bisection's resolution (a little more does not fit)."""
    _, mixer, _, _ = rig
    rng = np.random.default_rng(3)
    gains = np.array([0.7, 0.7, 0.7, 0.7])
    resolution = 2.0**-13  # two bisection steps of the sway share (2^-14 each)
    cut = {"z": 0, "xn": 0, "y": 0}
    for _ in range(200):
        tau = rng.uniform(-2.0, 2.0, 4) * mixer.authority_n
        c, share = mixer.solve(tau, gains)
        m = mixer.factors @ c
        assert np.max(np.abs(m)) <= 1.0 + 1e-12 and np.all(np.abs(c) <= gains + 1e-12)
        np.testing.assert_allclose(mixer.motor_commands(c), m, atol=1e-12)  # no saturation handling
        np.testing.assert_allclose(mixer.wrench(c), share * tau, atol=1e-9 * float(np.max(mixer.authority_n)))
        assert share[0] == share[3]
        if share[2] < 1.0:
            cut["z"] += 1
            assert _use(mixer, c, [2], gains) == pytest.approx(1.0, rel=1e-9)
        if share[0] < 1.0:
            cut["xn"] += 1
            assert share[1] == 0.0 and _use(mixer, c, [0, 1, 3], gains) == pytest.approx(1.0, rel=1e-9)
        elif share[1] < 1.0:
            cut["y"] += 1
            more = share * tau
            more[1] = min(share[1] + resolution, 1.0) * tau[1]
            _, again = mixer.solve(more, gains)
            assert again[1] < 1.0  # a little more sway does not fit
    assert min(cut.values()) > 0  # each case occurred


def test_the_per_axis_mapping_is_exact_one_axis_at_a_time_only():
    """Why the delivered force fell short: ArduSub mixes the axis commands before the
    thrusters' quadratic curve, so mapping each axis by ``sqrt(phi)`` on its own couples the
    axes. The inspection's saturated tick (full reverse surge, 5 % sway, 11 % heave) gets 80 % of
    the reverse surge and 3.3 times the sway through the Argus Mini with ArduSub's clipping mixer
    (65 % and 4.6 times with the uniform normalisation the simulated ArduSub had before); the
    exact inverse delivers the reverse surge and the yaw (99.8 %: full reverse surge leaves no
    motor room for anything else, every one already runs full astern) and gives up the sway,
    the along-net motion, first."""
    scenario = SCENARIOS["argus-mini"]
    mixer = ArduSubMixer(scenario.vehicle.config())
    phi = np.array([-1.0, 0.053, 0.107, -0.002])
    s = force_fraction_to_stick(phi, 1.0, 1.0, "quadratic")
    old = mixer.delivered_wrench(mixer.thruster_commands(stick_to_force_fraction(s.x, s.y, s.z, s.r, 1.0)))
    old = old[list(AXIS_WRENCH_ROWS)] / mixer.authority_n
    assert old[0] / phi[0] < 0.85 and old[1] / phi[1] > 3.0
    sol = mixer.sticks_for(phi * mixer.authority_n, 1.0, 1.0)
    assert sol.share[2] == 1.0 and sol.share[0] == sol.share[3] > 0.99 and sol.share[1] < 1.0
    wanted = sol.share * phi * mixer.authority_n
    assert np.all(np.abs(sol.delivered_n - wanted) <= _quantisation_bound(mixer, 1.0))


def test_each_frame_saturates_as_ardusub_does():
    """AP_Motors6DOF: vectored_6dof normalises the vertical and the horizontal group each on its
    own; vectored clips each motor and limits the rear pair's forward command to
    1 - MOT_FV_CPLNG_K |throttle|; any other frame (derived factors) clips each motor."""
    heavy = ArduSubMixer(SCENARIOS["bluerov2-heavy"].vehicle.config())
    c = np.array([1.0, 1.0, 0.5, 0.0])  # surge and sway together: two horizontal motors at 2
    m = heavy.motor_commands(c)
    F = heavy.factors
    np.testing.assert_allclose(m[:4], (F[:4, [0, 1, 3]] @ c[[0, 1, 3]]) / 2.0)
    np.testing.assert_allclose(m[4:], 0.5 * F[4:, 2])  # the vertical group is not scaled with it
    argus = ArduSubMixer(SCENARIOS["argus-mini"].vehicle.config())
    m = argus.motor_commands(c)
    np.testing.assert_allclose(m, np.clip(argus.factors @ c, -1.0, 1.0))
    standard = ArduSubMixer(SCENARIOS["bluerov2-standard"].vehicle.config())
    c = np.array([-0.8, 0.0, 0.5, 0.0])  # astern while throttling: motors 1-2 are the "rear" pair
    m = standard.motor_commands(c)
    limit = 1.0 - FV_COUPLING_K_DEFAULT * 0.5
    np.testing.assert_allclose(m[:2], standard.factors[:2, 0] * -limit)
    np.testing.assert_allclose(m[2:4], standard.factors[2:4, 0] * -0.8)
    c = np.array([0.8, 0.0, -0.5, 0.0])  # ahead: motors 3-4
    m = standard.motor_commands(c)
    np.testing.assert_allclose(m[:2], standard.factors[:2, 0] * 0.8)
    np.testing.assert_allclose(m[2:4], standard.factors[2:4, 0] * limit)
    off = ArduSubMixer(SCENARIOS["bluerov2-standard"].vehicle.config(), fv_coupling_k=0.0)
    np.testing.assert_allclose(off.motor_commands(c), np.clip(off.factors @ c, -1.0, 1.0))
