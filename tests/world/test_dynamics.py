"""Physics invariants and the analytic steady states of SPEC §2."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from netpen.frames import rotation_from_euler
from netpen.vehicle_config import load_vehicle_config
from netpen.world.dynamics import (
    EnvParams,
    coriolis_forces,
    coriolis_matrix,
    new_wave_anchor,
    rk4_advance,
    thrust_from_spin,
)
from netpen.world.vehicle import plant_params_from_config

velocity = st.lists(st.floats(-2.0, 2.0), min_size=6, max_size=6)


def _quadratic_root(linear, quadratic, force):
    """Positive root of linear * x + quadratic * x^2 = force."""
    return (-linear + math.sqrt(linear**2 + 4 * quadratic * force)) / (2 * quadratic)


def test_steady_surge_under_50_newton(argus):
    """250 u + 350 u^2 = 50  ->  u = 0.163 m/s (SPEC §2); depth and attitude held by
    putting back the restoring force so only surge is exercised."""
    eta0 = np.zeros(6)
    g_z = argus.config.weight_n - argus.config.buoyancy_n  # cancel the net buoyancy
    _, nu = argus.simulate_forced(eta0, np.zeros(6), [50.0, 0, -g_z, 0, 0, 0], duration_s=60.0)
    expected = _quadratic_root(250.0, 350.0, 50.0)
    assert expected == pytest.approx(0.163, abs=5e-4)
    assert nu[0] == pytest.approx(expected, rel=0.01)
    assert nu[0] == pytest.approx(0.163, rel=0.01)


def test_free_ascent_speed(argus):
    """No thrust: B - W = 8.92 N lifts the ROV at 175 w + 400 w^2 = 8.92 -> 0.046 m/s."""
    W, B = argus.config.weight_n, argus.config.buoyancy_n
    assert pytest.approx(8.92, abs=0.01) == B - W
    _, nu = argus.simulate_forced([0, 0, 10.0, 0, 0, 0], np.zeros(6), np.zeros(6), duration_s=60.0)
    assert -nu[2] == pytest.approx(_quadratic_root(175.0, 400.0, B - W), rel=1e-3)
    assert -nu[2] == pytest.approx(0.046, rel=0.01)


def test_restoring_moment_matches_spec(argus):
    """B * BG_z = 160.5 N m (SPEC §2): the roll moment at a small roll angle."""
    cfg = argus.config
    assert cfg.buoyancy_n * 0.18 == pytest.approx(160.5, abs=0.1)
    phi = 1e-3
    _, nu_dot = argus.derivative([0, 0, 5, phi, 0, 0], np.zeros(6), np.zeros(6))
    M44 = cfg.M[3, 3]
    assert -nu_dot[3] * M44 / math.sin(phi) == pytest.approx(160.5, rel=1e-3)


@settings(max_examples=50, deadline=None)
@given(velocity)
def test_coriolis_is_skew_symmetric(nu):
    cfg = load_vehicle_config("argus-mini")
    for M in (np.array(cfg.M_RB), np.array(cfg.M_A)):
        C = coriolis_matrix(M, np.array(nu))
        np.testing.assert_allclose(C, -C.T, atol=1e-12)


@settings(max_examples=50, deadline=None)
@given(velocity)
def test_coriolis_forces_equal_matrix_product(nu):
    cfg = load_vehicle_config("argus-mini")
    nu = np.array(nu)
    for M in (np.array(cfg.M_RB), np.array(cfg.M_A)):
        np.testing.assert_allclose(coriolis_forces(M, nu), coriolis_matrix(M, nu) @ nu, atol=1e-10)


def test_coriolis_erratum_58_5_q():
    """SPEC erratum: (2.15) gives 58.5 q in C_A where the printed (9.3) has 66.5 q."""
    cfg = load_vehicle_config("argus-mini")
    q = 1.0
    C = coriolis_matrix(np.array(cfg.M_RB + cfg.M_A), np.array([0, 0, 0, 0, q, 0.0]))
    # -S(M22 nu2) with M22 nu2 = [0, (15 + 43.5) q, 0] puts -+58.5 q at (K, N) and (N, K)
    assert C[3, 5] == pytest.approx(-58.5 * q)
    assert C[5, 3] == pytest.approx(58.5 * q)


def test_kinetic_energy_conserved_without_damping_and_restoring(argus):
    """With C skew-symmetric and nothing else acting, 1/2 nu^T M nu is constant; RK4 at
    100 Hz must hold it to 1e-6 (relative) over 100 s of tumbling motion."""
    free = argus.without(damping=True, restoring=True)
    M = free.config.M
    nu0 = np.array([0.5, -0.3, 0.2, 0.3, -0.2, 0.4])
    _, nu = free.simulate_forced(np.zeros(6), nu0, np.zeros(6), duration_s=100.0, dt_s=0.01)
    E0, E1 = 0.5 * nu0 @ M @ nu0, 0.5 * nu @ M @ nu
    assert abs(E1 - E0) / E0 < 1e-6
    assert not np.allclose(nu, nu0)  # it really did tumble


def test_thrust_is_quadratic_with_asymmetric_limits():
    n = np.array([1.0, -1.0, 0.5, -0.5, 0.0])
    np.testing.assert_allclose(thrust_from_spin(n, 100.0, 75.0), [100.0, -75.0, 25.0, -18.75, 0.0])


def test_thruster_first_order_lag():
    """A step command reaches 1 - 1/e of its thrust state after one time constant."""
    cfg = load_vehicle_config("argus-mini")
    P = plant_params_from_config(cfg)
    x = np.zeros(18)
    x[2] = 5.0
    n_cmd = np.array([0.8, 0, 0, 0, 0, 0.0])
    T = cfg.thrusters.time_constant_s
    calm = EnvParams(np.zeros(3), *(np.zeros(0),) * 4, np.array([1.0, 0.0]), *new_wave_anchor(0))
    x1 = rk4_advance(x, 0.0, n_cmd, calm, 0.001, int(round(T / 0.001)), P)
    assert x1[12] == pytest.approx(0.8 * (1 - math.exp(-1)), rel=1e-6)


def test_current_drift_reaches_water_velocity(argus):
    """With no thrust and no restoring, the ROV drifts with a constant current."""
    free = argus.without(restoring=True)
    v_c = np.array([0.2, -0.1, 0.0])
    eta, nu = free.simulate_forced(np.zeros(6), np.zeros(6), np.zeros(6), 120.0, current_ned=v_c)
    velocity_ned = rotation_from_euler(*eta[3:]) @ nu[:3]  # the Munk moment turns the hull
    np.testing.assert_allclose(velocity_ned, v_c, atol=1e-4)
