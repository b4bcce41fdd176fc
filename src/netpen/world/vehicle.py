"""The vehicle model as a user sees it: a VehicleConfig plus the compiled plant."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from netpen.vehicle_config import GRAVITY_MPS2, VehicleConfig, load_vehicle_config
from netpen.world.dynamics import (
    PlantParams,
    eta_dot_from_nu,
    nu_dot_from_forces,
    rk4_advance_forced,
)


def plant_params_from_config(cfg: VehicleConfig) -> PlantParams:
    thr = cfg.thrusters
    return PlantParams(
        M_RB=np.ascontiguousarray(cfg.M_RB, dtype=float),
        M_A=np.ascontiguousarray(cfg.M_A, dtype=float),
        M_inv=np.linalg.inv(cfg.M_RB + cfg.M_A),
        D_linear=np.array(cfg.D_linear, dtype=float),
        D_quadratic=np.array(cfg.D_quadratic, dtype=float),
        weight_n=float(cfg.weight_n),
        buoyancy_n=float(cfg.buoyancy_n),
        r_g_m=np.array(cfg.r_g_m, dtype=float),
        r_b_m=np.array(cfg.r_b_m, dtype=float),
        thruster_matrix=np.ascontiguousarray(thr.configuration_matrix, dtype=float),
        thrust_forward_n=float(thr.max_forward_n),
        thrust_reverse_n=float(thr.max_reverse_n),
        thruster_time_constant_s=float(thr.time_constant_s),
        displaced_mass_kg=float(cfg.buoyancy_n / GRAVITY_MPS2),
    )


class VehicleModel:
    """The 6-DOF plant of one vehicle, usable on its own.

    >>> model = vehicle_model("argus-mini")
    >>> eta_dot, nu_dot = model.derivative(np.zeros(6), np.zeros(6), np.zeros(6), np.zeros(3))
    """

    def __init__(self, config: VehicleConfig):
        self.config = config
        self.params = plant_params_from_config(config)

    def derivative(self, eta, nu, tau, current_ned=(0.0, 0.0, 0.0)) -> tuple[np.ndarray, np.ndarray]:
        """(eta_dot, nu_dot) for pose eta (6, {n}), velocity nu (6, {b}), generalized
        force tau (6, {b}, N and N m; bypasses the thrusters) and water velocity
        current_ned (3, {n}, m/s). Kinematics (2.6), kinetics (2.24)."""
        eta = np.asarray(eta, dtype=float)
        nu = np.asarray(nu, dtype=float)
        tau = np.asarray(tau, dtype=float)
        v_c = np.asarray(current_ned, dtype=float)
        return eta_dot_from_nu(eta, nu), nu_dot_from_forces(eta, nu, tau, v_c, np.zeros(3), self.params)

    def simulate_forced(
        self, eta0, nu0, tau, duration_s: float, dt_s: float = 0.01, current_ned=(0.0, 0.0, 0.0)
    ) -> tuple[np.ndarray, np.ndarray]:
        """Integrate under a constant generalized force with fixed-step RK4; returns (eta, nu)."""
        steps = int(round(duration_s / dt_s))
        y = rk4_advance_forced(
            np.asarray(eta0, dtype=float),
            np.asarray(nu0, dtype=float),
            np.asarray(tau, dtype=float),
            np.asarray(current_ned, dtype=float),
            dt_s,
            steps,
            self.params,
        )
        return y[:6], y[6:]

    def without(self, *, damping: bool = False, restoring: bool = False) -> VehicleModel:
        """A copy with damping and/or restoring forces removed (for invariant checks)."""
        cfg = self.config
        if damping:
            cfg = replace(cfg, D_linear=np.zeros(6), D_quadratic=np.zeros(6))
        if restoring:
            cfg = replace(cfg, buoyancy_n=cfg.weight_n, r_b_m=np.zeros(3), r_g_m=np.zeros(3))
        return VehicleModel(cfg)


def vehicle_model(name_or_path: str | Path = "argus-mini") -> VehicleModel:
    """The plant of a vehicle preset (or a vehicle TOML file)."""
    return VehicleModel(load_vehicle_config(name_or_path))
