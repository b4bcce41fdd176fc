"""The safety floor's filter (brain/safety.py): its analytic properties."""

import math

import numpy as np
import pytest

from netpen.brain.actuation import ControlStage
from netpen.brain.control import DOFS
from netpen.brain.guidance import SpeedGovernorParams
from netpen.brain.safety import (
    AUTHORITY_DIRECTIONS,
    SAFETY_BREACH_M,
    SafetyParams,
    damping_n,
    failure_row,
    holdable_speed_mps,
    nearest_return_m,
    safety_apply,
    safety_bound,
    safety_heading_rad,
    safety_push,
    stopping_distance_m,
)
from netpen.scenario import default_scenario
from netpen.sim.build import brain_vehicle


@pytest.fixture(scope="module")
def params() -> SafetyParams:
    """The floor with the default brain's own model (mass, damping, allocator authority)."""
    vehicle = brain_vehicle(default_scenario())
    stage = ControlStage(vehicle, {d: ("pid", {}) for d in DOFS}, SpeedGovernorParams())
    return stage.safety


def test_model_is_the_brains_own(params):
    # M_11 = 90 + 54, M_22 = 90 + 72 (SPEC 2); reverse thrust is weaker than forward
    assert params.mass_kg == (144.0, 162.0)
    ahead, astern = params.authority_n[0, 0], params.authority_n[0, AUTHORITY_DIRECTIONS // 2]
    assert astern < ahead
    assert astern == pytest.approx(4 * 75.0 * math.cos(math.pi / 4), rel=1e-6)  # 212 N


def test_stopping_distance_formula():
    assert stopping_distance_m(0.3, 0.5) == pytest.approx(0.09)
    assert stopping_distance_m(-0.3, 0.5) == 0.0


def test_holdable_speed_solves_the_damping():
    c = holdable_speed_mps(250.0, 350.0, 212.13)
    assert damping_n(250.0, 350.0, c) == pytest.approx(212.13)
    assert c == pytest.approx(0.5, abs=0.01)  # the vehicle's limit facing the net


def test_no_op_far_from_the_net(params):
    b = safety_bound(params, 6.0, 0.0, 0.3, 0.2, 0.0)
    tau = np.array([180.0, -40.0, 12.0, 3.0])
    before = tau.copy()
    assert safety_apply(b, tau) == 0.0
    assert np.array_equal(tau, before)  # bit for bit


def test_at_the_floor_closing_the_toward_force_is_bounded(params):
    # at d = d_min, closing at 0.2 m/s: the barrier is negative; no force toward the net is let
    # through, and the push away is at least the braking share of the away authority
    b = safety_bound(params, params.min_distance_m, 0.0, 0.2, 0.0, 0.0)
    assert b.margin_m < 0.0
    full = b.away_n / params.authority_fraction
    assert -full <= b.bound_n <= -b.away_n
    tau = np.array([150.0, 60.0, 5.0, -2.0])
    force = safety_apply(b, tau)
    assert tau[0] == pytest.approx(b.bound_n)  # the normal is ahead: X is the toward component
    assert tau[1] == pytest.approx(0.0)  # the tangential force yields to the away push
    assert (
        tau[3] == -2.0 and tau[2] == 5.0
    )  # yaw and depth are untouched (the allocator serves the push first)
    assert force == pytest.approx(150.0 - b.bound_n)


def test_inside_the_barrier_the_push_grows_to_the_whole_away_thrust(params):
    # (S.5): a current near the limit leaves (S.2) almost no deceleration, so deep in the barrier
    # (S.3)-(S.4) ask for only about m gamma v_c / 2 plus the current's drag; the floor pushes whole
    d, v, c = 1.5, 0.3, 0.49
    b = safety_bound(params, d, 0.0, v, c, 0.0)
    full = b.away_n / params.authority_fraction
    m, dl, dq = params.mass_kg[0], params.damping_linear[0], params.damping_quadratic[0]
    a = max((b.away_n - damping_n(dl, dq, c)) / m, 0.01)
    barrier_only = m * a * (params.gamma_per_s * b.margin_m - v) / v + min(damping_n(dl, dq, v - c), 0.0)
    assert b.margin_m < -SAFETY_BREACH_M
    assert barrier_only > -full / 2  # what (S.4) alone would push with
    assert b.bound_n == pytest.approx(-full)
    # and at rest just inside the barrier (S.4) is already the stronger
    near = safety_bound(params, params.min_distance_m - 0.01, 0.0, 0.0, 0.0, 0.0)
    assert near.bound_n < -full * 0.01 / SAFETY_BREACH_M


def test_a_task_that_backs_off_harder_passes_bit_for_bit(params):
    b = safety_bound(params, params.min_distance_m + 0.1, 0.0, 0.1, 0.0, 0.0)
    assert -b.away_n < b.bound_n < 0.0
    tau = np.array([-200.0, 10.0, 0.0, 80.0])
    before = tau.copy()
    assert safety_apply(b, tau) == 0.0
    assert np.array_equal(tau, before)


def test_the_required_push_is_what_the_allocator_serves_first(params):
    b = safety_bound(params, params.min_distance_m + 0.1, 0.3, 0.1, 0.0, 0.0)
    px, py = safety_push(b)
    assert (px, py) == pytest.approx((b.bound_n * math.cos(0.3), b.bound_n * math.sin(0.3)))  # within F_away
    assert safety_push(b, True) == (0.0, 0.0)  # beyond the vehicle the turn comes first
    far = safety_bound(params, 6.0, 0.0, 0.0, 0.0, 0.0)
    assert far.bound_n > 0.0 and safety_push(far) == (0.0, 0.0)


def test_the_floor_squares_the_bow_up_in_proportion_to_its_push(params):
    normal, task = math.radians(100.0), math.radians(90.0)  # the task's 10 deg bow offset
    far = safety_bound(params, 6.0, math.radians(10.0), 0.0, 0.0, 0.0)
    assert safety_heading_rad(far, normal, task) == task  # no push: the task's heading
    deep = safety_bound(params, 0.5, math.radians(10.0), 0.0, 0.0, 0.0)
    assert safety_heading_rad(deep, normal, task) == pytest.approx(normal)  # the whole push: squared up
    part = safety_bound(params, params.min_distance_m + 0.1, math.radians(10.0), 0.1, 0.0, 0.0)
    share = -part.bound_n / part.away_n
    assert 0.0 < share < 1.0
    assert safety_heading_rad(part, normal, task) == pytest.approx(task + share * (normal - task))
    side = safety_bound(params, 0.5, math.radians(90.0), 0.0, 0.0, 0.0)  # the net abeam: no turn
    assert safety_heading_rad(side, normal, task) == task


def test_the_limit_is_the_squared_up_one_near_the_bow(params):
    ahead = safety_bound(params, 3.0, 0.0, 0.0, 0.0, 0.0).limit_mps
    offset = safety_bound(params, 3.0, math.radians(20.0), 0.0, 0.0, 0.0).limit_mps
    abeam = safety_bound(params, 3.0, math.pi / 2, 0.0, 0.0, 0.0)
    assert offset == ahead == pytest.approx(0.5, abs=0.01)
    dl, dq = params.damping_linear[1], params.damping_quadratic[1]
    sway = holdable_speed_mps(dl, dq, abeam.away_n / params.authority_fraction)
    assert abeam.limit_mps == pytest.approx(sway)


def test_a_partial_away_push_leaves_the_tangent_in_proportion(params):
    # a bound between 0 and -F_away: the tangential force keeps 1 + bound / F_away, the yaw all of it
    b = safety_bound(params, params.min_distance_m + 0.1, 0.0, 0.1, 0.0, 0.0)  # closing at 0.1 m/s
    assert -b.away_n < b.bound_n < 0.0
    tau = np.array([100.0, 60.0, 5.0, -20.0])
    safety_apply(b, tau)
    share = 1.0 + b.bound_n / b.away_n
    assert tau[0] == pytest.approx(b.bound_n)
    assert tau[1] == pytest.approx(60.0 * share) and tau[3] == -20.0
    assert tau[2] == 5.0


def test_bound_is_the_barrier_condition(params):
    # (S.3)-(S.4) at a normal to starboard: dh_s/dt = -gamma h_s exactly at the bound
    d, v, c, alpha = 2.0, 0.15, 0.1, math.pi / 2
    b = safety_bound(params, d, alpha, v, c, 0.0)
    m, dl, dq = params.mass_kg[1], params.damping_linear[1], params.damping_quadratic[1]
    a = (b.away_n - damping_n(dl, dq, c)) / m
    h = d - params.min_distance_m - v * v / (2 * a)
    assert b.margin_m == pytest.approx(h)
    accel = (b.bound_n - min(damping_n(dl, dq, v - c), 0.0)) / m
    h_dot = -v - (v / a) * accel
    assert h_dot == pytest.approx(-params.gamma_per_s * h)


def test_bound_tightens_as_the_net_closes(params):
    bounds = [safety_bound(params, d, 0.0, 0.2, 0.0, 0.0).bound_n for d in (3.0, 2.0, 1.5, 1.2)]
    assert all(x > y for x, y in zip(bounds, bounds[1:], strict=False))


def test_wave_margin_moves_the_floor_out(params):
    calm = safety_bound(params, 2.0, 0.0, 0.1, 0.0, 0.0)
    sea = safety_bound(params, 2.0, 0.0, 0.1, 0.0, 0.2)
    assert calm.margin_m - sea.margin_m == pytest.approx(params.wave_sigmas * 0.2)


def test_current_onto_the_net_lowers_what_the_vehicle_holds(params):
    calm = safety_bound(params, 2.0, 0.0, 0.1, 0.0, 0.0)
    current = safety_bound(params, 2.0, 0.0, 0.1, 0.3, 0.0)
    assert current.margin_m < calm.margin_m  # less deceleration left: a longer stopping distance
    assert current.limit_mps == calm.limit_mps  # the limit is the vehicle's, not the sea's


def test_raw_returns_take_two_beams():
    # one fish echo at 0.5 m does not count; the second-nearest hit does
    x = np.array([0.5, 2.0, 2.1, np.nan])
    y = np.array([0.3, -0.3, 0.3, -0.3])
    assert nearest_return_m(x, y, 0.0) == pytest.approx(2.0)
    assert nearest_return_m(np.array([0.5, np.nan, np.nan, np.nan]), y, 0.0) == math.inf


def test_disabled_is_no_bound():
    from netpen.brain.actuation import C_SAFE_ACTIVE, control_state, safety_enforce, safety_store
    from netpen.brain.safety import NO_BOUND

    C = control_state()
    safety_store(C, NO_BOUND)
    tau = np.array([500.0, 0.0, 0.0, 0.0])
    safety_enforce(C, tau)
    assert tau[0] == 500.0 and math.isnan(C[C_SAFE_ACTIVE])


def test_manual_sticks_pass_through_the_floor(params):
    # the operator's full-forward stick at the floor: the bound the brain kept this tick holds
    from netpen.brain.actuation import C_SAFE_ACTIVE, safety_store

    vehicle = brain_vehicle(default_scenario())
    stage = ControlStage(vehicle, {d: ("pid", {}) for d in DOFS}, SpeedGovernorParams())
    b = safety_bound(stage.safety, stage.safety.min_distance_m + 0.1, 0.0, 0.1, 0.0, 0.0)
    safety_store(stage.C, b)
    tau, alloc = stage.direct(np.array([1.0, 0.0, 0.0, 0.0]))
    assert tau[0] == pytest.approx(b.bound_n)
    assert alloc.tau_achieved[0] <= b.bound_n + 1e-9
    assert stage.C[C_SAFE_ACTIVE] == 1.0


def test_a_failed_thruster_lowers_the_away_authority_the_floor_counts_on(params):
    # the front-starboard thruster (0) lost: the astern force is the three others' (the allocation
    # the brain switches to), so the floor brakes with less and says the vehicle holds less
    assert params.authority_n.shape == (1 << 6, AUTHORITY_DIRECTIONS)  # a row per failure mask
    assert failure_row(params, 0.0) == 0 and failure_row(params, 1.0) == 1 and failure_row(params, 4.0) == 4
    healthy = safety_bound(params, 3.0, 0.0, 0.2, 0.2, 0.0)
    failed = safety_bound(params, 3.0, 0.0, 0.2, 0.2, 0.0, failure_row(params, 1.0))
    assert failed.away_n < healthy.away_n
    assert failed.limit_mps < healthy.limit_mps
    assert failed.margin_m < healthy.margin_m  # less deceleration: a longer stopping distance
    vertical = safety_bound(params, 3.0, 0.0, 0.2, 0.2, 0.0, failure_row(params, 16.0))  # a vertical one
    assert vertical.away_n == pytest.approx(healthy.away_n)


def test_two_failed_thrusters_leave_the_authority_of_the_two_left(params):
    # front-port (1) and rear-starboard (2) lost: the two left both push along (1, -1)/sqrt(2) in
    # {b}, so toward 45 deg starboard-ahead, square to that line, nothing is left (either
    # failure alone still gives 100 N there); ahead, only their 75 N each at 45 deg
    starboard_ahead, ahead = AUTHORITY_DIRECTIONS // 8, 0
    both = params.authority_n[failure_row(params, 6.0)]
    assert both[starboard_ahead] == pytest.approx(0.0, abs=1e-9)
    for alone in (2.0, 4.0):
        assert params.authority_n[failure_row(params, alone), starboard_ahead] == pytest.approx(100.0)
    assert both[ahead] == pytest.approx(2 * 100.0 * math.cos(math.pi / 4), rel=1e-6)  # forward 100 N each
    assert params.authority_n[failure_row(params, 63.0)].max() == 0.0  # every thruster lost
