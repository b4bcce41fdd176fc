"""The same plant and RK4 step written the way Fossen's Python Vehicle Simulator is:
NumPy matrices built per call (Smtrx, m2c, Rzyx, Tzyx, gvect) and matrix products.

A baseline for ``bench_realtime.py`` only: it is what a straightforward NumPy
implementation costs, so the compiled plant's speed-up is measured, not claimed.
The equations are the plant's (2.24) with a constant current, the thrusters'
quadratic thrust and first-order lag; ``bench_realtime.py`` checks that both
implementations give the same trajectory before timing them.
"""

from __future__ import annotations

import math

import numpy as np


def Smtrx(a):
    return np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])


def m2c(M, nu):
    M = 0.5 * (M + M.T)
    nu1, nu2 = nu[0:3], nu[3:6]
    dt_dnu1 = M[0:3, 0:3] @ nu1 + M[0:3, 3:6] @ nu2
    dt_dnu2 = M[3:6, 0:3] @ nu1 + M[3:6, 3:6] @ nu2
    C = np.zeros((6, 6))
    C[0:3, 3:6] = -Smtrx(dt_dnu1)
    C[3:6, 0:3] = -Smtrx(dt_dnu1)
    C[3:6, 3:6] = -Smtrx(dt_dnu2)
    return C


def Rzyx(phi, theta, psi):
    cphi, sphi = math.cos(phi), math.sin(phi)
    cth, sth = math.cos(theta), math.sin(theta)
    cpsi, spsi = math.cos(psi), math.sin(psi)
    return np.array(
        [
            [cpsi * cth, -spsi * cphi + cpsi * sth * sphi, spsi * sphi + cpsi * cphi * sth],
            [spsi * cth, cpsi * cphi + sphi * sth * spsi, -cpsi * sphi + sth * spsi * cphi],
            [-sth, cth * sphi, cth * cphi],
        ]
    )


def Tzyx(phi, theta):
    sphi, cphi = math.sin(phi), math.cos(phi)
    cth, tth = math.cos(theta), math.tan(theta)
    return np.array([[1, sphi * tth, cphi * tth], [0, cphi, -sphi], [0, sphi / cth, cphi / cth]])


def gvect(W, B, theta, phi, r_bg, r_bb):
    sth, cth = math.sin(theta), math.cos(theta)
    sphi, cphi = math.sin(phi), math.cos(phi)
    return np.array(
        [
            (W - B) * sth,
            -(W - B) * cth * sphi,
            -(W - B) * cth * cphi,
            -(r_bg[1] * W - r_bb[1] * B) * cth * cphi + (r_bg[2] * W - r_bb[2] * B) * cth * sphi,
            (r_bg[2] * W - r_bb[2] * B) * sth + (r_bg[0] * W - r_bb[0] * B) * cth * cphi,
            -(r_bg[0] * W - r_bb[0] * B) * cth * sphi - (r_bg[1] * W - r_bb[1] * B) * sth,
        ]
    )


class NumpyRov:
    """State x = [eta, nu, n] (18,), like the compiled plant's."""

    def __init__(self, vehicle, current_n_mps):
        self.M_RB = np.array(vehicle.M_RB)
        self.M_A = np.array(vehicle.M_A)
        self.Minv = np.linalg.inv(self.M_RB + self.M_A)
        self.D_lin = np.diag(vehicle.D_linear)
        self.D_quad = np.array(vehicle.D_quadratic)
        self.W, self.B = vehicle.weight_n, vehicle.buoyancy_n
        self.r_g, self.r_b = np.array(vehicle.r_g_m), np.array(vehicle.r_b_m)
        self.T = np.array(vehicle.thrusters.configuration_matrix)
        self.k_fwd, self.k_rev = vehicle.thrusters.max_forward_n, vehicle.thrusters.max_reverse_n
        self.T_thr = vehicle.thrusters.time_constant_s
        self.v_c = np.asarray(current_n_mps, float)

    def dynamics(self, x, n_cmd):
        eta, nu, n = x[0:6], x[6:12], x[12:]
        phi, theta, psi = eta[3], eta[4], eta[5]
        R = Rzyx(phi, theta, psi)
        J = np.zeros((6, 6))
        J[0:3, 0:3] = R
        J[3:6, 3:6] = Tzyx(phi, theta)
        nu_c = np.concatenate([R.T @ self.v_c, np.zeros(3)])
        nu_r = nu - nu_c
        # constant current: nu_c_dot = -omega x nu_c in {b}
        nu_c_dot = np.concatenate([-np.cross(nu[3:6], nu_c[0:3]), np.zeros(3)])
        k = np.where(n >= 0, self.k_fwd, self.k_rev)
        tau = self.T @ (k * np.abs(n) * n)
        D = self.D_lin + np.diag(self.D_quad * np.abs(nu_r))
        rhs = (
            tau
            - m2c(self.M_RB, nu) @ nu
            - m2c(self.M_A, nu_r) @ nu_r
            - D @ nu_r
            - gvect(self.W, self.B, theta, phi, self.r_g, self.r_b)
            + self.M_A @ nu_c_dot
        )
        return np.concatenate([J @ nu, self.Minv @ rhs, (n_cmd - n) / self.T_thr])

    def rk4(self, x, n_cmd, h):
        k1 = self.dynamics(x, n_cmd)
        k2 = self.dynamics(x + 0.5 * h * k1, n_cmd)
        k3 = self.dynamics(x + 0.5 * h * k2, n_cmd)
        k4 = self.dynamics(x + h * k3, n_cmd)
        return x + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
