"""Thrust allocation (2.29) with saturation that keeps the horizontal direction."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from netpen.brain.allocation import ThrustAllocator, allocate_into
from netpen.vehicle_config import load_vehicle_config

VEHICLE = load_vehicle_config("argus-mini")
ALLOC = ThrustAllocator(VEHICLE.thrusters)


def test_feasible_demand_is_met_exactly():
    tau = np.array([40.0, -25.0, 10.0, 5.0])
    a = ALLOC.allocate(tau)
    np.testing.assert_allclose(a.tau_achieved, tau, atol=1e-9)
    assert a.horizontal_scale == 1.0


def test_commands_reproduce_forces():
    a = ALLOC.allocate(np.array([60.0, 30.0, -20.0, -8.0]))
    k = np.where(a.commands >= 0, 100.0, 75.0)
    np.testing.assert_allclose(k * np.abs(a.commands) * a.commands, a.forces_n, atol=1e-9)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(-800, 800), min_size=4, max_size=4))
def test_saturation_respects_limits_and_keeps_horizontal_direction(tau):
    tau = np.array(tau)
    a = ALLOC.allocate(tau)
    assert np.all(a.forces_n <= 100.0 + 1e-9) and np.all(a.forces_n >= -75.0 - 1e-9)
    horiz, got = tau[[0, 1, 3]], a.tau_achieved[[0, 1, 3]]
    if np.linalg.norm(horiz) > 1e-6 and a.horizontal_scale > 0:
        np.testing.assert_allclose(got, a.horizontal_scale * horiz, rtol=1e-9, atol=1e-7)
    # vertical served first: it is only cut when it alone does not fit
    if abs(tau[2]) <= 150.0:
        assert a.tau_achieved[2] == pytest.approx(tau[2])


def test_pure_sway_limit_is_set_by_reverse_thrust():
    """Pure sway uses two thrusters in reverse: 4 * 75 N * cos(45 deg) = 212 N."""
    a = ALLOC.allocate(np.array([0.0, 1000.0, 0.0, 0.0]))
    assert a.tau_achieved[1] == pytest.approx(4 * 75.0 * np.cos(np.pi / 4))


def test_yaw_first_serves_the_turn_before_the_push():
    """An escape: a push far beyond the thrusters plus a moderate turn. Yaw-first delivers
    the whole yaw moment and scales only the force; the default scales both together."""
    tau = np.array([-600.0, 300.0, 0.0, 30.0])
    shared = ALLOC.allocate(tau)
    first = ALLOC.allocate(tau, yaw_first=True)
    assert shared.tau_achieved[3] < 0.5 * tau[3]
    assert first.tau_achieved[3] == pytest.approx(tau[3], abs=1e-9)
    push = first.tau_achieved[:2]
    assert np.all(first.forces_n <= 100.0 + 1e-9) and np.all(first.forces_n >= -75.0 - 1e-9)
    assert push[0] * tau[1] - push[1] * tau[0] == pytest.approx(0.0, abs=1e-6)  # keeps its direction
    assert np.hypot(*push) > 100.0


def test_surge_priority_holds_the_distance_axis_when_saturated():
    """Facing the net, surge keeps the distance. With surge priority a demand beyond the
    thrusters keeps all the surge force it can have, and sway gets what is left; shared scaling
    shrinks both alike and loses surge force."""
    tau = np.array([-250.0, 80.0, 0.0, -2.0])
    shared = ALLOC.allocate(tau)
    first = ALLOC.allocate(tau, sway_share=0.0)
    assert shared.horizontal_scale < 1.0
    reverse_limit = 4 * 75.0 * np.cos(np.pi / 4)
    assert abs(first.tau_achieved[0]) > abs(shared.tau_achieved[0]) + 10.0
    assert abs(first.tau_achieved[0]) <= reverse_limit + 1e-9
    assert first.tau_achieved[3] == pytest.approx(tau[3] * first.surge_scale, abs=1e-9)
    assert abs(first.tau_achieved[1]) < abs(shared.tau_achieved[1])  # the along-net force yields
    assert np.all(first.forces_n <= 100.0 + 1e-9) and np.all(first.forces_n >= -75.0 - 1e-9)
    assert first.horizontal_scale <= first.surge_scale


def test_a_sway_share_keeps_some_along_net_force():
    """kappa of the sway demand is served with surge: more sway than pure priority, less surge."""
    tau = np.array([-250.0, 80.0, 0.0, 0.0])
    pure, kept = ALLOC.allocate(tau, sway_share=0.0), ALLOC.allocate(tau, sway_share=0.3)
    assert kept.tau_achieved[1] > pure.tau_achieved[1] + 5.0
    assert abs(kept.tau_achieved[0]) < abs(pure.tau_achieved[0])
    # the primary part keeps its direction: X : kappa Y as demanded
    assert kept.tau_achieved[1] / kept.tau_achieved[0] == pytest.approx(0.3 * tau[1] / tau[0], rel=1e-6)


@settings(max_examples=100, deadline=None)
@given(st.lists(st.floats(-150, 150), min_size=4, max_size=4), st.floats(0.0, 0.9))
def test_surge_priority_meets_a_feasible_demand_exactly(tau, share):
    tau = np.array(tau) * np.array([0.5, 0.5, 0.5, 0.05])  # well inside the thrusters
    a = ALLOC.allocate(tau, sway_share=share)
    np.testing.assert_allclose(a.tau_achieved, tau, atol=1e-7)
    assert a.horizontal_scale == pytest.approx(1.0)


def test_the_floors_push_is_served_before_a_saturating_yaw_demand():
    # a heading law at the thrusters' limit: with one common scale the away force shrinks with
    # it; served first, the push is delivered whole and the yaw gets what is left
    tau = np.array([-150.0, 0.0, 0.0, 300.0])
    shared = ALLOC.allocate(tau)
    first = ALLOC.allocate(tau, push_xy=(-150.0, 0.0))
    assert shared.tau_achieved[0] > -100.0  # the common scale starved the push
    assert first.tau_achieved[0] == pytest.approx(-150.0, rel=1e-9)
    assert 0.0 < first.tau_achieved[3] < 300.0
    assert np.all(first.forces_n >= ALLOC.lo - 1e-9) and np.all(first.forces_n <= ALLOC.hi + 1e-9)


def test_no_push_is_the_allocation_bit_for_bit():
    tau = np.array([120.0, -80.0, 30.0, 150.0])
    for kw in ({}, {"yaw_first": True}, {"sway_share": 0.3}):
        a, b = ALLOC.allocate(tau, **kw), ALLOC.allocate(tau, push_xy=(0.0, 0.0), **kw)
        assert np.array_equal(a.forces_n, b.forces_n)


# -- (2.29) against the equations, through the compiled allocation the brain runs ------------------
COS45 = np.cos(np.pi / 4)
YAW_ARM_M = (0.30 + 0.22) * COS45  # a thruster at (+-0.30, +-0.22) m pushing at 45 deg


def _allocate(tau, allocator=ALLOC, yaw_first=False, sway_share=1.0, push=(0.0, 0.0)):
    """:func:`allocate_into` as the brain calls it: (forces, commands, achieved, s_h, s_v, s_x)."""
    n = allocator.B_pinv.shape[0]
    forces, commands, achieved = np.empty(n), np.empty(n), np.empty(4)
    s_h, s_v, s_x = allocate_into(
        np.asarray(tau, float), allocator.B_pinv, allocator.B, allocator.lo, allocator.hi, yaw_first,
        sway_share, push[0], push[1], forces, commands, achieved,
    )  # fmt: skip
    return forces, commands, achieved, s_h, s_v, s_x


def test_yaw_arm_of_the_vectored_layout():
    """The N row of B: a thruster at (0.30, 0.22) m pushing at 45 deg has the arm
    0.30 sin 45 + 0.22 cos 45 = 0.3677 m (the assumed Argus Mini layout, SPEC §2)."""
    assert pytest.approx((0.30 + 0.22) * COS45) == YAW_ARM_M
    np.testing.assert_allclose(np.abs(ALLOC.B[3, :4]), YAW_ARM_M, atol=1e-4)


def test_pseudo_inverse_splits_each_dof_evenly_by_hand():
    """(2.29) unweighted: pure surge X gives every horizontal thruster X / (4 cos 45), pure yaw N
    gives them +-N / (4 arm), pure heave Z gives each vertical thruster Z / 2."""
    forces, *_ = _allocate([100.0, 0.0, 0.0, 0.0])
    np.testing.assert_allclose(forces, [100.0 / (4 * COS45)] * 4 + [0.0, 0.0], atol=1e-9)
    forces, *_ = _allocate([0.0, 0.0, 0.0, 10.0])
    np.testing.assert_allclose(np.abs(forces[:4]), 10.0 / (4 * YAW_ARM_M), atol=1e-9)
    forces, *_ = _allocate([0.0, 0.0, 30.0, 0.0])
    np.testing.assert_allclose(forces, [0.0] * 4 + [15.0, 15.0], atol=1e-9)


def test_weighted_pseudo_inverse_minimises_the_weighted_thrust():
    """(2.29) with weights W: f = W^-1 B^T (B W^-1 B^T)^-1 tau meets tau exactly and minimises
    f^T W f, so (Lagrange) W f lies in the row space of B; the unweighted solution does not."""
    weights = np.array([1.0, 2.0, 3.0, 4.0, 1.0, 2.5])
    weighted = ThrustAllocator(VEHICLE.thrusters, weights=weights)
    tau = np.array([40.0, -25.0, 10.0, 5.0])
    forces, _, achieved, *_ = _allocate(tau, weighted)
    np.testing.assert_allclose(achieved, tau, atol=1e-9)
    multipliers = np.linalg.lstsq(weighted.B.T, weights * forces, rcond=None)[0]
    np.testing.assert_allclose(weighted.B.T @ multipliers, weights * forces, atol=1e-9)
    plain, *_ = _allocate(tau)
    assert weights @ forces**2 < weights @ plain**2 - 1.0


def test_a_failed_thruster_gets_no_thrust():
    """(2.29) without thruster 2: its column leaves B, and the rest still meet a feasible tau."""
    degraded = ThrustAllocator(VEHICLE.thrusters, failed=(1,))
    tau = np.array([30.0, 10.0, -20.0, 2.0])
    forces, _, achieved, *_ = _allocate(tau, degraded)
    assert forces[1] == 0.0
    np.testing.assert_allclose(achieved, tau, atol=1e-9)


@pytest.mark.parametrize("surge, limit", [(1000.0, 100.0), (-1000.0, -75.0)])
def test_saturation_scale_by_hand(surge, limit):
    """Saturation: pure surge X beyond the thrusters is scaled by s = limit (4 cos 45) / X, so the
    delivered surge is 4 cos 45 times the forward (100 N) or reverse (75 N) limit."""
    forces, _, achieved, s_h, s_v, s_x = _allocate([surge, 0.0, 0.0, 0.0])
    assert s_h == pytest.approx(limit * 4 * COS45 / surge, abs=1e-12) and s_x == s_h
    assert achieved[0] == pytest.approx(4 * COS45 * limit, abs=1e-9)
    np.testing.assert_allclose(forces[:4], limit, atol=1e-9)
    assert s_v == 1.0


def test_vertical_scale_by_hand():
    """The vertical demand alone: Z = 500 N down on two 100 N thrusters is scaled by 0.4, and a
    rising 500 N on their 75 N reverse by 0.3."""
    assert _allocate([0.0, 0.0, 500.0, 0.0])[4] == pytest.approx(0.4, abs=1e-12)
    assert _allocate([0.0, 0.0, -500.0, 0.0])[4] == pytest.approx(0.3, abs=1e-12)


def test_what_the_push_leaves_sets_the_horizontal_scale():
    """The push first, then the common scale of the rest: push 50 N of a 1000 N surge puts
    50 / (4 cos 45) N on each thruster; the rest (950 N) fits into 100 N less that, s = (100 - 50 /
    (4 cos 45)) / (950 / (4 cos 45)) = (400 cos 45 - 50) / 950 of it."""
    _, _, achieved, s_h, *_ = _allocate([1000.0, 0.0, 0.0, 0.0], push=(50.0, 0.0))
    assert s_h == pytest.approx((400.0 * COS45 - 50.0) / 950.0, abs=1e-12)
    assert achieved[0] == pytest.approx(400.0 * COS45, abs=1e-9)


def test_yaw_first_delivers_at_most_the_yaw_authority():
    """Yaw first beyond the thrusters: N = 300 N m is scaled to the reverse limit on the
    thrusters pushing backwards, N_max = 4 * 75 N * arm, and no force is added on top."""
    forces, _, achieved, *_ = _allocate([0.0, 0.0, 0.0, 300.0], yaw_first=True)
    assert achieved[3] == pytest.approx(4 * 75.0 * YAW_ARM_M, abs=1e-9)
    np.testing.assert_allclose(np.abs(forces[:4]), 75.0, atol=1e-9)


def test_surge_priority_scales_by_hand():
    """Surge priority (kappa = 0): X = -250 N alone is scaled by s_x = 75 * 4 cos 45 / 250; with
    no sway left to serve the reported horizontal scale is s_x too."""
    *_, s_h, _, s_x = _allocate([-250.0, 0.0, 0.0, 0.0], sway_share=0.0)
    assert s_x == pytest.approx(300.0 * COS45 / 250.0, abs=1e-12)
    assert s_h == s_x


def test_commands_invert_the_quadratic_thrust_curve_by_hand():
    """f = k |n| n (SPEC §2): 25 N forward is n = sqrt(25 / 100) = 0.5; a rising 18.75 N on a
    vertical thruster's 75 N reverse is n = -0.5."""
    forces, commands, *_ = _allocate([0.0, 0.0, -37.5, 0.0])
    np.testing.assert_allclose(forces[4:], -18.75, atol=1e-12)
    np.testing.assert_allclose(commands[4:], -0.5, atol=1e-12)
    _, commands, *_ = _allocate([100.0 * COS45, 0.0, 0.0, 0.0])
    np.testing.assert_allclose(commands[:4], 0.5, atol=1e-12)
