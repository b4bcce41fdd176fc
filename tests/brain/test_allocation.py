"""Thrust allocation (2.29) with saturation that keeps the horizontal direction."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from netpen.brain.allocation import ThrustAllocator
from netpen.vehicle_config import load_vehicle_config

ALLOC = ThrustAllocator(load_vehicle_config("argus-mini").thrusters)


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
