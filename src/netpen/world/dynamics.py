"""6-DOF rigid-body + hydrodynamics of an ROV in a current (the plant's hot path).

Plain functions over float64 arrays, compiled by numba (see :mod:`netpen._jit`).
State vector of the plant, x (18,): [eta (6), nu (6), n_thr (6)], where
eta = [x, y, z, phi, theta, psi] in {n}, nu = [u, v, w, p, q, r] in {b}, and
n_thr are the thrusters' normalised spin states in [-1, 1] (first-order lag
toward the commanded n). Equations of motion (2.24):

    M_RB nu_dot + C_RB(nu) nu + M_A nu_r_dot + C_A(nu_r) nu_r + D(nu_r) nu_r + g(eta) = tau

with nu_r = nu - nu_c. The water velocity v_c (current plus wave orbital
velocity, {n}) and its acceleration a_c give nu_c = R^T v_c and
nu_c_dot = R^T a_c - omega x nu_c in {b}. The added-mass part of the wave
inertia force, M_A a_c, comes with M_A nu_r_dot; the Froude-Krylov part,
rho Vol a_c = (B / g) a_c, is added on the translational DOFs (SPEC §3).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from netpen._jit import njit
from netpen.frames import eta_dot_from_nu, rotation_from_euler
from netpen.world.waves import wave_kinematics


class PlantParams(NamedTuple):
    """Flat arrays the compiled plant needs; built once from a VehicleConfig."""

    M_RB: np.ndarray  # (6, 6)
    M_A: np.ndarray  # (6, 6)
    M_inv: np.ndarray  # (6, 6), inverse of M_RB + M_A
    D_linear: np.ndarray  # (6,)
    D_quadratic: np.ndarray  # (6,)
    weight_n: float
    buoyancy_n: float
    r_g_m: np.ndarray  # (3,)
    r_b_m: np.ndarray  # (3,)
    thruster_matrix: np.ndarray  # (6, n_thr): tau = T f
    thrust_forward_n: float  # k for n > 0
    thrust_reverse_n: float  # k for n < 0
    thruster_time_constant_s: float
    displaced_mass_kg: float  # rho * volume = B / g, for the Froude-Krylov force


class EnvParams(NamedTuple):
    """The water around the vehicle: a constant current plus wave components (N may be 0)."""

    current_n: np.ndarray  # (3,) m/s in {n}
    wave_omega: np.ndarray  # (N,) rad/s
    wave_amp: np.ndarray  # (N,) m
    wave_k: np.ndarray  # (N,) rad/m
    wave_phase: np.ndarray  # (N,) rad
    wave_direction_ne: np.ndarray  # (2,) unit vector the waves travel toward


@njit
def water_motion(p_n: np.ndarray, t_s: float, E: EnvParams) -> tuple[np.ndarray, np.ndarray]:
    """Water velocity and acceleration (each (3,), {n}) at p_n and time t."""
    vel, acc = wave_kinematics(
        p_n, t_s, E.wave_omega, E.wave_amp, E.wave_k, E.wave_phase, E.wave_direction_ne
    )
    return vel + E.current_n, acc


@njit
def _momenta(M: np.ndarray, nu: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """a = M11 nu1 + M12 nu2 and b = M21 nu1 + M22 nu2, the blocks of M nu used by (2.15)."""
    a = np.zeros(3)
    b = np.zeros(3)
    for i in range(3):
        for j in range(6):
            a[i] += M[i, j] * nu[j]
            b[i] += M[3 + i, j] * nu[j]
    return a, b


@njit
def coriolis_matrix(M: np.ndarray, nu: np.ndarray) -> np.ndarray:
    """C(nu) from a mass matrix M by the parameterisation (2.15); skew-symmetric."""
    a, b = _momenta(M, nu)
    C = np.zeros((6, 6))
    # -S(a) and -S(b) written out: -S(v) has entries [0, v3, -v2; -v3, 0, v1; v2, -v1, 0]
    for row_off, col_off, v in ((0, 3, a), (3, 0, a), (3, 3, b)):
        C[row_off + 0, col_off + 1] = v[2]
        C[row_off + 0, col_off + 2] = -v[1]
        C[row_off + 1, col_off + 0] = -v[2]
        C[row_off + 1, col_off + 2] = v[0]
        C[row_off + 2, col_off + 0] = v[1]
        C[row_off + 2, col_off + 1] = -v[0]
    return C


@njit
def restoring_forces(
    eta: np.ndarray, weight_n: float, buoyancy_n: float, r_g: np.ndarray, r_b: np.ndarray
) -> np.ndarray:
    """g(eta) of (2.23), on the left-hand side of (2.24)."""
    phi, theta = eta[3], eta[4]
    sphi, cphi = math.sin(phi), math.cos(phi)
    sth, cth = math.sin(theta), math.cos(theta)
    W, B = weight_n, buoyancy_n
    xg, yg, zg = r_g[0], r_g[1], r_g[2]
    xb, yb, zb = r_b[0], r_b[1], r_b[2]
    g = np.empty(6)
    g[0] = (W - B) * sth
    g[1] = -(W - B) * cth * sphi
    g[2] = -(W - B) * cth * cphi
    g[3] = -(yg * W - yb * B) * cth * cphi + (zg * W - zb * B) * cth * sphi
    g[4] = (zg * W - zb * B) * sth + (xg * W - xb * B) * cth * cphi
    g[5] = -(xg * W - xb * B) * cth * sphi - (yg * W - yb * B) * sth
    return g


@njit
def damping_forces(nu_r: np.ndarray, D_linear: np.ndarray, D_quadratic: np.ndarray) -> np.ndarray:
    """D(nu_r) nu_r with D = diag(D_linear) + diag(D_quadratic * |nu_r|) (SPEC §2)."""
    return (D_linear + D_quadratic * np.abs(nu_r)) * nu_r


@njit
def coriolis_forces(M: np.ndarray, nu: np.ndarray) -> np.ndarray:
    """C(nu) nu without forming C: with a = M11 nu1 + M12 nu2, b = M21 nu1 + M22 nu2,
    (2.15) gives C(nu) nu = [nu2 x a; nu1 x a + nu2 x b]. Equal to coriolis_matrix(M, nu) @ nu."""
    a, b = _momenta(M, nu)
    out = np.empty(6)
    out[0] = nu[4] * a[2] - nu[5] * a[1]
    out[1] = nu[5] * a[0] - nu[3] * a[2]
    out[2] = nu[3] * a[1] - nu[4] * a[0]
    out[3] = nu[1] * a[2] - nu[2] * a[1] + nu[4] * b[2] - nu[5] * b[1]
    out[4] = nu[2] * a[0] - nu[0] * a[2] + nu[5] * b[0] - nu[3] * b[2]
    out[5] = nu[0] * a[1] - nu[1] * a[0] + nu[3] * b[1] - nu[4] * b[0]
    return out


@njit
def nu_dot_from_forces(
    eta: np.ndarray, nu: np.ndarray, tau: np.ndarray, v_c_n: np.ndarray, a_c_n: np.ndarray, P: PlantParams
) -> np.ndarray:
    """Body accelerations nu_dot from (2.24) for generalized force tau in {b}, with the
    water moving at v_c_n and accelerating at a_c_n ({n})."""
    R_nb = rotation_from_euler(eta[3], eta[4], eta[5])
    nu_c = np.zeros(6)
    for i in range(3):
        nu_c[i] = R_nb[0, i] * v_c_n[0] + R_nb[1, i] * v_c_n[1] + R_nb[2, i] * v_c_n[2]
    nu_r = nu - nu_c
    # M_A nu_r_dot = M_A (nu_dot - nu_c_dot) with nu_c_dot = R^T a_c - omega x nu_c,
    # so the term M_A nu_c_dot moves to the right-hand side.
    a_c_b = np.zeros(3)
    for i in range(3):
        a_c_b[i] = R_nb[0, i] * a_c_n[0] + R_nb[1, i] * a_c_n[1] + R_nb[2, i] * a_c_n[2]
    nu_c_dot = np.zeros(6)
    nu_c_dot[0] = a_c_b[0] - (nu[4] * nu_c[2] - nu[5] * nu_c[1])
    nu_c_dot[1] = a_c_b[1] - (nu[5] * nu_c[0] - nu[3] * nu_c[2])
    nu_c_dot[2] = a_c_b[2] - (nu[3] * nu_c[1] - nu[4] * nu_c[0])
    rhs = (
        tau
        - coriolis_forces(P.M_RB, nu)
        - coriolis_forces(P.M_A, nu_r)
        - damping_forces(nu_r, P.D_linear, P.D_quadratic)
        - restoring_forces(eta, P.weight_n, P.buoyancy_n, P.r_g_m, P.r_b_m)
    )
    nu_dot = np.zeros(6)
    for i in range(6):
        acc = rhs[i]
        for j in range(6):
            acc += P.M_A[i, j] * nu_c_dot[j]
        rhs[i] = acc
    for i in range(3):  # Froude-Krylov: the pressure gradient that accelerates the water
        rhs[i] += P.displaced_mass_kg * a_c_b[i]
    for i in range(6):
        for j in range(6):
            nu_dot[i] += P.M_inv[i, j] * rhs[j]
    return nu_dot


@njit
def thrust_from_spin(n: np.ndarray, forward_n: float, reverse_n: float) -> np.ndarray:
    """Quadratic thrust f = k |n| n (Fig. 9.3) with k by the sign of n."""
    f = np.empty(n.shape[0])
    for i in range(n.shape[0]):
        k = forward_n if n[i] >= 0.0 else reverse_n
        f[i] = k * abs(n[i]) * n[i]
    return f


@njit
def plant_derivative(
    x: np.ndarray, t_s: float, n_cmd: np.ndarray, E: EnvParams, P: PlantParams
) -> np.ndarray:
    """x_dot for the 18-state plant: kinematics (2.6), kinetics (2.24), thruster lag."""
    eta = x[0:6]
    nu = x[6:12]
    n_thr = x[12:]
    f = thrust_from_spin(n_thr, P.thrust_forward_n, P.thrust_reverse_n)
    tau = np.zeros(6)
    for i in range(6):
        for j in range(f.shape[0]):
            tau[i] += P.thruster_matrix[i, j] * f[j]
    x_dot = np.empty(x.shape[0])
    x_dot[0:6] = eta_dot_from_nu(eta, nu)
    v_c_n, a_c_n = water_motion(eta[0:3], t_s, E)
    x_dot[6:12] = nu_dot_from_forces(eta, nu, tau, v_c_n, a_c_n, P)
    x_dot[12:] = (n_cmd - n_thr) / P.thruster_time_constant_s
    return x_dot


@njit
def rk4_advance(
    x: np.ndarray, t0_s: float, n_cmd: np.ndarray, E: EnvParams, dt_s: float, steps: int, P: PlantParams
) -> np.ndarray:
    """Advance the plant from time t0 by ``steps`` fixed RK4 steps of ``dt_s`` with the
    command held. Returns a new state; the input is not modified."""
    x = x.copy()
    for i in range(steps):
        t = t0_s + i * dt_s
        k1 = plant_derivative(x, t, n_cmd, E, P)
        k2 = plant_derivative(x + 0.5 * dt_s * k1, t + 0.5 * dt_s, n_cmd, E, P)
        k3 = plant_derivative(x + 0.5 * dt_s * k2, t + 0.5 * dt_s, n_cmd, E, P)
        k4 = plant_derivative(x + dt_s * k3, t + dt_s, n_cmd, E, P)
        x = x + (dt_s / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return x


@njit
def rk4_advance_forced(
    eta: np.ndarray,
    nu: np.ndarray,
    tau: np.ndarray,
    v_c_n: np.ndarray,
    dt_s: float,
    steps: int,
    P: PlantParams,
) -> np.ndarray:
    """RK4 of the 12-state rigid body under a constant generalized force (no thrusters)."""
    y = np.empty(12)
    y[0:6] = eta
    y[6:12] = nu
    for _ in range(steps):
        k1 = _forced_derivative(y, tau, v_c_n, P)
        k2 = _forced_derivative(y + 0.5 * dt_s * k1, tau, v_c_n, P)
        k3 = _forced_derivative(y + 0.5 * dt_s * k2, tau, v_c_n, P)
        k4 = _forced_derivative(y + dt_s * k3, tau, v_c_n, P)
        y = y + (dt_s / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return y


@njit
def _forced_derivative(y: np.ndarray, tau: np.ndarray, v_c_n: np.ndarray, P: PlantParams):
    out = np.empty(12)
    out[0:6] = eta_dot_from_nu(y[0:6], y[6:12])
    out[6:12] = nu_dot_from_forces(y[0:6], y[6:12], tau, v_c_n, np.zeros(3), P)
    return out
