"""Kalman net-state estimator: acquisition that fish cannot fool, re-initialisation, and the
plane fit it runs, (6.1)-(6.11), against the equations."""

import math

import numpy as np
import pytest

from netpen.brain.estimator import NetStateEstimator
from netpen.brain.navigation import (
    FIT_D,
    FIT_PSI,
    fit_plane_coefficients,
    fit_state,
    plane_distance_m,
    plane_fit_update,
    plane_net_heading_rad,
)
from netpen.dvl_geometry import DvlGeometry, beam_points_d
from netpen.frames import rotation_from_euler
from netpen.messages import DvlMessage
from netpen.vehicle_config import load_vehicle_config
from netpen.world.nets import wall_net
from netpen.world.sensors import DvlSensor

GEOMETRY = DvlGeometry(math.radians(25.0), np.array(load_vehicle_config("argus-mini").p_dvl_b_m))


def _pings(distance_m: float, t0: float, n: int, seed: int = 0):
    """n noisy pings at 5 Hz facing a wall ``distance_m`` ahead (heading east)."""
    wall = wall_net([0.0, 0.0], bearing_deg=0.0)
    sensor = DvlSensor(GEOMETRY, 10.0, 0.1, 0.01, 0.0, np.random.default_rng(seed))
    eta = np.array([0.0, -distance_m, 3.0, 0.0, 0.0, math.pi / 2])
    return [sensor.measure(t0 + 0.2 * k, eta, np.zeros(6), wall) for k in range(n)]


def _feed(est, msgs):
    for m in msgs:
        est.predict(m.t_s, math.pi / 2)
        est.update(m, 0.0, 0.0, math.pi / 2)


def test_one_clean_looking_false_plane_does_not_initialise():
    est = NetStateEstimator(GEOMETRY)
    school = _pings(1.2, 0.0, 1)  # a fish school echoing like a plane, once
    _feed(est, school)
    assert not est.initialised
    _feed(est, _pings(4.0, 0.4, 10, seed=1))  # then the net, ping after ping
    assert est.initialised and abs(est.d - 4.0) < 0.05


def test_a_filter_locked_on_a_wrong_plane_reinitialises_on_agreeing_clean_pings():
    est = NetStateEstimator(GEOMETRY)
    _feed(est, _pings(1.5, 0.0, 10))  # a consistent wrong plane (say, a school) ...
    assert abs(est.d - 1.5) < 0.05
    _feed(est, _pings(4.0, 2.0, 40, seed=2))  # ... then only the net: its returns fail the gate
    assert abs(est.d - 4.0) < 0.05
    assert est.reinitialisations == 1


# -- the plane fit (6.1)-(6.11) the estimator runs, against the equations -------------------------
# A DVL off the centre line in y and z, so that every term of (6.11) counts.
OFFSET_GEOMETRY = DvlGeometry(math.radians(25.0), np.array([0.45, 0.12, -0.08]))
TILTED = (0.2, -0.15, 2.5)  # b, c, d of the plane x = b y + c z + d in {d}


def _ranges_to_plane(geometry: DvlGeometry, b: float, c: float, d: float) -> np.ndarray:
    """Slant ranges of the four beams to the plane x = b y + c z + d (6.2) in {d}: beam j meets it
    at a_j v_j with a_j (1 - b v_j,y - c v_j,z) = d (6.1), a_j = range cos(gamma)."""
    v = geometry.beam_vectors_d()
    return d / (1.0 - b * v[:, 1] - c * v[:, 2]) / math.cos(geometry.beam_angle_rad)


def test_plane_distance_6_11_by_hand():
    """(6.11): d = |x - b y - c z + d| / sqrt(1 + b^2 + c^2). b = 0.5, c = -0.25, d = 2, p_dvl =
    [0.4, 0.2, 0.4]: |0.4 - 0.1 + 0.1 + 2| / sqrt(1.3125) = 2.4 / sqrt(1.3125)."""
    distance = plane_distance_m(0.5, -0.25, 2.0, np.array([0.4, 0.2, 0.4]))
    assert distance == pytest.approx(2.4 / math.sqrt(1.3125), abs=1e-12)


def test_plane_distance_is_unsigned():
    """(6.11) takes the absolute value: the plane x = -1 m in {d} lies behind the CO (the DVL
    sits 0.45 m ahead of it), 0.55 m away."""
    assert plane_distance_m(0.0, 0.0, -1.0, np.array([0.45, 0.0, 0.0])) == pytest.approx(0.55, abs=1e-12)


@pytest.mark.parametrize("b, c, d", [TILTED, (-0.6, 0.3, 1.2), (0.05, 0.4, 4.0)])
def test_plane_distance_is_the_perpendicular_distance_of_the_co(b, c, d):
    """(6.11) is the perpendicular distance of the CO, at -p_dvl in {d}, to the plane
    -x + b y + c z + d = 0 with normal [-1, b, c] (6.4)."""
    p = OFFSET_GEOMETRY.p_dvl_b_m
    normal = np.array([-1.0, b, c]) / math.sqrt(1.0 + b * b + c * c)
    on_plane = np.array([d, 0.0, 0.0])
    expected = abs(normal @ (-p - on_plane))
    assert plane_distance_m(b, c, d, p) == pytest.approx(expected, abs=1e-12)


def test_net_heading_of_a_level_vehicle_6_5_6_6():
    """(6.5)-(6.6) level: -n^n = R_z(psi) [1, -b, -c] has heading psi - atan(b) (b = 0.3,
    psi = 1.1); c is vertical and does not turn it."""
    R = rotation_from_euler(0.0, 0.0, 1.1)
    assert plane_net_heading_rad(0.3, -0.4, R) == pytest.approx(1.1 - math.atan(0.3), abs=1e-12)


@pytest.mark.parametrize("roll, pitch, yaw", [(0.3, -0.25, 1.1), (-0.2, 0.35, -2.8)])
def test_net_heading_is_the_horizontal_projection_of_the_normal(roll, pitch, yaw):
    """(6.5)-(6.6): psi_d = atan2 of the east and north components of -n^n = R_nd [1, -b, -c]."""
    R = rotation_from_euler(roll, pitch, yaw)
    toward = R @ np.array([1.0, -0.2, 0.15])
    expected = math.atan2(toward[1], toward[0])
    assert plane_net_heading_rad(0.2, -0.15, R) == pytest.approx(expected, abs=1e-12)


def test_plane_fit_is_least_squares_6_3():
    """(6.2)-(6.3): the fit of x = b y + c z + d solves A [b, c, d] = x with rows [y, z, 1]:
    exact through points on a plane, the least-squares solution through four that are not,
    and only the points flagged for use enter."""
    yz = np.array([[0.8, 0.5], [-0.7, 0.4], [-0.6, -0.5], [0.9, -0.3]])
    on_plane = np.column_stack([0.2 * yz[:, 0] - 0.15 * yz[:, 1] + 2.5, yz])
    assert fit_plane_coefficients(on_plane, np.ones(4, np.bool_)) == pytest.approx(TILTED, abs=1e-12)
    off = on_plane + np.array([[0.03, 0, 0], [-0.02, 0, 0], [0.05, 0, 0], [-0.01, 0, 0]])
    A = np.column_stack([yz, np.ones(4)])
    expected = np.linalg.lstsq(A, off[:, 0], rcond=None)[0]
    assert fit_plane_coefficients(off, np.ones(4, np.bool_)) == pytest.approx(tuple(expected), abs=1e-12)
    use = np.array([True, True, False, True])
    exact = np.linalg.solve(A[use], off[use, 0])
    assert fit_plane_coefficients(off, use) == pytest.approx(tuple(exact), abs=1e-12)


def test_beam_points_lie_along_the_beams_at_their_slant_range():
    """(6.1): r_j = a_j [1, tan g cos b_j, tan g sin b_j] with a_j = range cos(gamma): each point
    is its slant range from the DVL along its beam."""
    ranges = np.array([2.0, 3.1, 4.2, 5.3])
    points = beam_points_d(ranges, OFFSET_GEOMETRY.beam_vectors_d(), math.cos(math.radians(25.0)))
    np.testing.assert_allclose(points, ranges[:, None] * OFFSET_GEOMETRY.unit_beams_d(), atol=1e-12)
    np.testing.assert_allclose(points[:, 0], ranges * math.cos(math.radians(25.0)), atol=1e-12)


def _tilted_plane_truth(roll, pitch, yaw):
    """(6.11) and (6.5)-(6.6) by hand for :data:`TILTED` seen from :data:`OFFSET_GEOMETRY`."""
    b, c, d = TILTED
    distance = (0.45 - b * 0.12 - c * -0.08 + d) / math.sqrt(1.0 + b * b + c * c)
    toward = rotation_from_euler(roll, pitch, yaw) @ np.array([1.0, -b, -c])
    return distance, math.atan2(toward[1], toward[0])


def test_single_ping_fit_of_a_tilted_plane():
    """(6.1)-(6.11) end to end in the brain's single-ping fit: four beams on the plane
    x = 0.2 y - 0.15 z + 2.5 give its (6.11) distance 2.914 / sqrt(1.0625) m and its heading."""
    attitude = (0.05, -0.04, 1.1)
    R = fit_state()
    fitted = plane_fit_update(
        R, 0.0, _ranges_to_plane(OFFSET_GEOMETRY, *TILTED), np.ones(4, np.bool_), *attitude,
        OFFSET_GEOMETRY.beam_vectors_d(), math.cos(OFFSET_GEOMETRY.beam_angle_rad),
        tuple(OFFSET_GEOMETRY.p_dvl_b_m),
    )  # fmt: skip
    distance, heading = _tilted_plane_truth(*attitude)
    assert fitted
    assert distance == pytest.approx(2.914 / math.sqrt(1.0625), abs=1e-12)
    assert R[FIT_D] == pytest.approx(distance, abs=1e-12)
    assert R[FIT_PSI] == pytest.approx(heading, abs=1e-12)


def test_filter_initialises_on_the_plane_fits_distance_and_heading():
    """The Kalman estimator's acquisition: two agreeing clean pings of the tilted plane
    initialise d and psi_n at the plane fit's (6.11) distance and (6.5)-(6.6) heading."""
    attitude = (0.05, -0.04, 1.1)
    est = NetStateEstimator(OFFSET_GEOMETRY)
    ranges = _ranges_to_plane(OFFSET_GEOMETRY, *TILTED)
    # a real device's ranges never repeat exactly: the first ping is off by 0.1 mm, and the
    # second, exact one confirms it and initialises the filter
    for t_s, wobble in ((0.0, 1e-4), (0.2, 0.0)):
        est.update(DvlMessage(t_s, ranges + wobble, np.ones(4, bool), np.zeros(3), False), *attitude)
    distance, heading = _tilted_plane_truth(*attitude)
    assert est.initialised
    assert est.d == pytest.approx(distance, abs=1e-12)
    assert est.psi_n == pytest.approx(heading, abs=1e-12)
