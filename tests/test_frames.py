import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from netpen.frames import (
    eta_dot_from_nu,
    euler_rates_from_body_rates,
    rotation_from_euler,
    skew,
    wrap_angle,
)

angle = st.floats(-math.pi, math.pi)
tilt = st.floats(-1.2, 1.2)  # away from the pitch singularity
rate = st.floats(-2.0, 2.0)


@settings(deadline=None)
@given(angle, tilt, angle)
def test_rotation_matches_scipy_zyx(phi, theta, psi):
    expected = Rotation.from_euler("ZYX", [psi, theta, phi]).as_matrix()
    np.testing.assert_allclose(rotation_from_euler(phi, theta, psi), expected, atol=1e-12)


@settings(deadline=None)
@given(angle, tilt, angle, rate, rate, rate)
def test_euler_rates_integrate_body_rotation(phi, theta, psi, p, q, r):
    """Theta + T(Theta) omega dt must reproduce R(Theta) exp(S(omega) dt) (2.8)."""
    dt = 1e-6
    omega = np.array([p, q, r])
    theta_next = np.array([phi, theta, psi]) + euler_rates_from_body_rates(phi, theta) @ omega * dt
    R_expected = Rotation.from_euler("ZYX", [psi, theta, phi]) * Rotation.from_rotvec(omega * dt)
    R_got = rotation_from_euler(*theta_next)
    np.testing.assert_allclose(R_got, R_expected.as_matrix(), atol=1e-9)


def test_eta_dot_linear_part_is_rotated_body_velocity():
    eta = np.array([1.0, 2.0, 3.0, 0.1, -0.2, 2.5])
    nu = np.array([0.3, -0.1, 0.05, 0.01, 0.02, 0.03])
    R = Rotation.from_euler("ZYX", eta[[5, 4, 3]]).as_matrix()
    np.testing.assert_allclose(eta_dot_from_nu(eta, nu)[:3], R @ nu[:3], atol=1e-12)


@settings(deadline=None)
@given(st.floats(-100, 100))
def test_wrap_angle_range_and_equivalence(a):
    w = wrap_angle(a)
    assert -math.pi < w <= math.pi
    assert math.isclose(math.cos(w), math.cos(a), abs_tol=1e-9)
    assert math.isclose(math.sin(w), math.sin(a), abs_tol=1e-9)


def test_skew_is_cross_product():
    a, b = np.array([1.0, -2.0, 0.5]), np.array([0.3, 0.7, -1.1])
    np.testing.assert_allclose(skew(a) @ b, np.cross(a, b))
