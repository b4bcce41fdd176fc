"""The brain's ``"ardusub"`` allocation: the wrench it reports is the one ArduSub's mixer delivers
for the live runner's sticks, and its authority is ArduSub's at the joystick gain."""

import math

import numpy as np
import pytest

from netpen.brain.actuation import ControlStage
from netpen.brain.allocation import ArduSubAllocation
from netpen.brain.control import DOFS
from netpen.brain.guidance import SpeedGovernorParams
from netpen.brain.safety import authority_along_n, safety_bound
from netpen.devices.ardusub import STICK_MAX, THROTTLE_NEUTRAL
from netpen.live.runner import pilot_capability
from netpen.sil.mixer import AXIS_WRENCH_ROWS, ArduSubMixer
from tests.sil.test_ardusub_path import SCENARIOS

GAINS = (0.5, 1.0)
DEMANDS = 60  # random demands per vehicle, gain and priority
EXACT = 1e-6  # the allocation's wrench against the mixer's, as a share of the axis's authority
# half a stick count per axis [x, y, z, r], of full stick: the sticks' integer rounding
STICK_HALF_COUNT = 0.5 / np.array([STICK_MAX, STICK_MAX, THROTTLE_NEUTRAL, STICK_MAX])
PRIORITIES = {  # (yaw_first, sway_share): the brain's three saturation priorities
    "common scale": (False, 1.0),
    "surge priority": (False, 0.3),
    "yaw first (escape)": (True, 1.0),
}


@pytest.fixture(scope="module", params=sorted(SCENARIOS))
def vehicle(request):
    """A brain's vehicle: ArduSub's own factors fit it (BlueROV2 Heavy, standard) or are derived
    (the Argus Mini)."""
    return SCENARIOS[request.param].brain_vehicle_config()


@pytest.fixture(scope="module")
def mixer(vehicle):
    """ArduSub's mixer on that vehicle (the live runner's)."""
    return ArduSubMixer(vehicle)


def _rounding_bound(mixer: ArduSubMixer, axis_command: np.ndarray, gains: np.ndarray) -> np.ndarray:
    """|[X, Y, Z, N]| the sticks' integer rounding can move the wrench: each axis command off by at
    most half a count (dc_j = g_j / count), through f_i = k |m_i| m_i, m = F c: first order
    2 k |m_i| |F dc| and second order k (|F| dc)^2, summed through |T_r|."""
    F = np.asarray(mixer.factors)
    T_r = np.asarray(mixer._kernel.wrench_rows)
    dc = gains * STICK_HALF_COUNT
    m = F @ axis_command
    dm = np.abs(F) @ dc
    k = max(mixer._kernel.forward_n, mixer._kernel.reverse_n)
    return np.abs(T_r) @ (2.0 * k * np.abs(m) * dm + k * dm**2)


@pytest.mark.parametrize("js_gain", GAINS)
@pytest.mark.parametrize("priority", sorted(PRIORITIES))
def test_the_delivered_wrench_is_what_ardusub_delivers_for_the_runners_sticks(mixer, js_gain, priority):
    """For random demands (up to twice the authority per axis) the allocation's reported wrench is
    ArduSub's for the runner's sticks (``sticks_for``): exactly (1e-6 of the authority) for the
    axis commands the sticks encode, within the sticks' integer rounding for the sticks
    themselves; the runner's inverse finds all of it inside ArduSub's range (share 1); and the
    brain's thruster commands are ArduSub's motor commands (what the runner reads back)."""
    yaw_first, sway_share = PRIORITIES[priority]
    alloc = ArduSubAllocation(mixer.kernel_params(js_gain, 1.0))
    gains = np.full(4, js_gain)
    rng = np.random.default_rng(7)
    a = mixer.authority_n
    for _ in range(DEMANDS):
        tau = rng.uniform(-2.0, 2.0, 4) * a
        got = alloc.allocate(tau, yaw_first, sway_share)
        sol = mixer.sticks_for(got.tau_achieved, js_gain, 1.0)
        np.testing.assert_array_less(1.0 - 1e-9, sol.share)  # all of it fits ArduSub's range
        c, _ = mixer.solve(got.tau_achieved, gains)  # the commands the sticks encode
        np.testing.assert_allclose(mixer.wrench(c), got.tau_achieved, rtol=0, atol=EXACT * float(np.min(a)))
        bound = _rounding_bound(mixer, c, gains)
        assert np.all(np.abs(sol.delivered_n - got.tau_achieved) <= bound + EXACT * a)
        # the runner's _allocated_wrench: the brain's commands through the thrusters' curve
        back = mixer.delivered_wrench(got.commands)[list(AXIS_WRENCH_ROWS)]
        np.testing.assert_allclose(back, got.tau_achieved, rtol=0, atol=EXACT * float(np.min(a)))
        assert 0.0 <= got.horizontal_scale <= 1.0 and 0.0 <= got.vertical_scale <= 1.0


@pytest.mark.parametrize("js_gain", GAINS)
def test_a_demand_inside_arduSubs_range_is_delivered_whole(mixer, js_gain):
    """A demand ArduSub can deliver (just inside a saturated allocation's wrench) is delivered
    whole, scales 1; a larger one keeps its horizontal direction (vertical first)."""
    alloc = ArduSubAllocation(mixer.kernel_params(js_gain, 1.0))
    rng = np.random.default_rng(3)
    a = mixer.authority_n
    for _ in range(DEMANDS):
        tau = rng.uniform(-2.0, 2.0, 4) * a
        edge = alloc.allocate(tau).tau_achieved
        inside = alloc.allocate(0.999 * edge)
        assert inside.horizontal_scale == 1.0 and inside.vertical_scale == 1.0
        np.testing.assert_allclose(inside.tau_achieved, 0.999 * edge, rtol=0, atol=1e-9 * float(np.max(a)))
        got = alloc.allocate(tau)
        s_h, h = got.horizontal_scale, np.array([0, 1, 3])
        np.testing.assert_allclose(got.tau_achieved[h], s_h * tau[h], rtol=0, atol=1e-9 * float(np.max(a)))
        np.testing.assert_allclose(got.tau_achieved[2], got.vertical_scale * tau[2], atol=1e-9 * a[2])


def _stage(vehicle, js_gain):
    mix = ArduSubMixer(vehicle).kernel_params(js_gain, 1.0)
    return ControlStage(vehicle, {d: ("pid", {}) for d in DOFS}, SpeedGovernorParams(), mix=mix)


def test_the_safety_floors_away_authority_at_half_gain_is_a_quarter(vehicle):
    """Quadratic thrust: at ``JS_GAIN`` 0.5 the floor's away force (astern, facing the net) is a
    quarter of the full-gain one, and it is what ``netpen live``'s pilot capability says ArduSub's
    pilot path delivers astern at that gain (full astern stick, 53 N on the Argus Mini), and so is
    the current it holds (``limit_mps``: 0.17 m/s)."""
    half, full = _stage(vehicle, 0.5), _stage(vehicle, 1.0)
    away_half = authority_along_n(half.safety, math.pi)
    away_full = authority_along_n(full.safety, math.pi)
    assert away_half == pytest.approx(0.25 * away_full, rel=1e-9)
    pilot = pilot_capability(vehicle, 0.5)
    assert away_half == pytest.approx(pilot.astern_n, rel=1e-9)
    facing = safety_bound(half.safety, 5.0, 0.0, 0.0, 0.0, 0.0)  # the net ahead, 5 m off, at rest
    assert facing.limit_mps == pytest.approx(pilot.onto_net_mps, rel=1e-9)
    assert facing.away_n == pytest.approx(half.safety.authority_fraction * away_half, rel=1e-9)
    # and the thrusters' own allocation has far more than ArduSub at half gain
    box = ControlStage(vehicle, {d: ("pid", {}) for d in DOFS}, SpeedGovernorParams())
    assert authority_along_n(box.safety, math.pi) > 3.0 * away_half


def test_the_pilot_gain_changes_in_flight():
    """``set_js_gain`` moves the allocation, the authorities and the floor's table to the new gain
    (a stage built at that gain has the same), and keeps the rest of the state."""
    vehicle = SCENARIOS["argus-mini"].brain_vehicle_config()
    stage = _stage(vehicle, 1.0)
    stage.C[0] = 12.5  # C_HELD_X: state that a gain change keeps
    assert stage.set_js_gain(0.5)
    assert not stage.set_js_gain(0.5)
    fresh = _stage(vehicle, 0.5)
    np.testing.assert_array_equal(stage.authority_n, fresh.authority_n)
    np.testing.assert_array_equal(stage.safety.authority_n, fresh.safety.authority_n)
    assert stage.params.mix.js_gain == 0.5 and stage.escape_force_n == fresh.escape_force_n
    assert stage.C[0] == 12.5
    with pytest.raises(ValueError, match="js_gain"):
        stage.set_js_gain(0.0)
    # a runner that flies through ArduSub's sticks can switch a thrusters' brain over, and back
    box = ControlStage(vehicle, {d: ("pid", {}) for d in DOFS}, SpeedGovernorParams())
    thrusters_authority = box.safety.authority_n
    box.use_mixer(ArduSubMixer(vehicle).kernel_params(0.5, 1.0))
    np.testing.assert_array_equal(box.safety.authority_n, fresh.safety.authority_n)
    box.use_mixer(None)
    assert box.params.mix.mode == 0
    np.testing.assert_array_equal(box.safety.authority_n, thrusters_authority)


def test_the_searched_share_agrees_with_the_closed_form(mixer):
    """Where the vertical and horizontal motors are shared (no vehicle in netpen's files) the
    horizontal share is searched (bisection) instead of taken in closed form (1 / rho^2); on a
    separable vehicle told it is not, both give the same share to the search's 2^-14, inside
    ArduSub's range."""
    mix = mixer.kernel_params(0.5, 1.0)
    closed, searched = ArduSubAllocation(mix), ArduSubAllocation(mix._replace(separable=False))
    rng = np.random.default_rng(5)
    for _ in range(20):
        tau = rng.uniform(-2.0, 2.0, 4) * mixer.authority_n
        a, b = closed.allocate(tau), searched.allocate(tau)
        assert b.horizontal_scale == pytest.approx(a.horizontal_scale, abs=2.0**-13)
        assert b.vertical_scale == a.vertical_scale
        assert np.min(mixer.sticks_for(b.tau_achieved, 0.5, 1.0).share) > 1.0 - 1e-9
