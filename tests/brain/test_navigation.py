"""Net-plane estimate (6.2)-(6.11) against a known wall."""

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from netpen.brain.navigation import NetPlaneEstimator, distance_from_plane, fit_plane
from netpen.dvl_geometry import DvlGeometry
from netpen.messages import DvlMessage
from netpen.vehicle_config import load_vehicle_config
from netpen.world.nets import wall_net
from netpen.world.sensors import DvlSensor

VEHICLE = load_vehicle_config("argus-mini")
GEOMETRY = DvlGeometry(math.radians(25.0), np.array(VEHICLE.p_dvl_b_m))
WALL = wall_net([0.0, 0.0], bearing_deg=0.0)  # runs north; its normal toward it from the west is east


def _ping(distance_m, yaw_offset_rad, roll=0.0, pitch=0.0, noise=0.0, seed=0):
    eta = np.array([0.0, -distance_m, 6.0, roll, pitch, math.pi / 2 + yaw_offset_rad])
    sensor = DvlSensor(GEOMETRY, 6.0, 0.1, noise, 0.0, np.random.default_rng(seed))
    return eta, sensor.measure(0.0, eta, np.zeros(6), WALL)


@settings(max_examples=200, deadline=None)
@given(st.floats(1.0, 5.5), st.floats(-30.0, 30.0), st.floats(-5.0, 5.0), st.floats(-5.0, 5.0))
def test_wall_estimate_is_accurate(distance_m, yaw_offset_deg, roll_deg, pitch_deg):
    """Noise-free, |yaw - normal| <= 30 deg, ranges 1-6 m: distance error < 1 cm and
    net-heading error < 0.5 deg."""
    eta, msg = _ping(
        distance_m, math.radians(yaw_offset_deg), math.radians(roll_deg), math.radians(pitch_deg)
    )
    ranges = msg.slant_range_m[msg.beam_valid]
    # the stated envelope: at least three beams within 6 m, none closer than 1 m
    assume(msg.beam_valid.sum() >= 3 and ranges.min() >= 1.0)
    est = NetPlaneEstimator(GEOMETRY).update(msg, *eta[3:])
    assert est.fresh
    assert abs(est.distance_m - distance_m) < 0.01
    assert abs(math.degrees(math.remainder(est.net_heading_rad - math.pi / 2, 2 * math.pi))) < 0.5


def test_three_beams_give_the_exact_plane():
    pts = np.array([[2.0, 0.5, 0.3], [2.4, -0.6, 0.2], [2.1, 0.1, -0.7]])
    fit = fit_plane(pts)
    np.testing.assert_allclose(fit.b * pts[:, 1] + fit.c * pts[:, 2] + fit.d, pts[:, 0], atol=1e-12)


def test_distance_formula_6_11_matches_geometry():
    """The plane x = 2 (b = c = 0, d = 2) is 2 + 0.45 m from the CO behind the DVL."""
    fit = fit_plane(np.array([[2.0, 1, 0], [2.0, -1, 0], [2.0, 0, 1.0]]))
    assert distance_from_plane(fit, np.array([0.45, 0.0, 0.0])) == pytest.approx(2.45)


def test_fewer_than_three_beams_hold_the_last_estimate():
    eta, msg = _ping(3.0, 0.0)
    est = NetPlaneEstimator(GEOMETRY)
    first = est.update(msg, *eta[3:])
    two_beams = DvlMessage(
        1.0,
        np.array([msg.slant_range_m[0], np.nan, np.nan, msg.slant_range_m[3]]),
        np.array([True, False, False, True]),
        np.full(3, np.nan),
        False,
    )
    held = est.update(two_beams, *eta[3:])
    assert not held.fresh and held.beams_used == 2
    assert held.distance_m == first.distance_m and held.t_fit_s == first.t_fit_s
    assert est.pings_without_fit == 1


def test_range_noise_averages_out_in_four_beam_fit():
    errs = []
    for seed in range(200):
        eta, msg = _ping(3.0, 0.0, noise=0.02, seed=seed)
        errs.append(NetPlaneEstimator(GEOMETRY).update(msg, *eta[3:]).distance_m - 3.0)
    errs = np.array(errs)
    assert abs(errs.mean()) < 0.005  # unbiased
    assert 0.005 < errs.std() < 0.03  # of the order of the range noise
