"""The vehicle model as a user sees it: a VehicleConfig plus the compiled plant, and the
world's truth as a vehicle file scaled by a model error (:func:`vehicle_with_error`)."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from netpen.vehicle_config import (
    GRAVITY_MPS2,
    SEA_WATER_DENSITY_KGPM3,
    VehicleConfig,
    default_hull_size_m,
    load_vehicle_config,
)
from netpen.world.dynamics import (
    PlantParams,
    eta_dot_from_nu,
    nu_dot_from_forces,
    rk4_advance_forced,
)


def _frozen(a: np.ndarray) -> np.ndarray:
    arr = np.array(a, dtype=float)
    arr.flags.writeable = False
    return arr


def vehicle_with_error(
    cfg: VehicleConfig,
    *,
    mass: float = 1.0,
    added_mass: float = 1.0,
    damping: float = 1.0,
    linear_damping: float = 1.0,
    quadratic_damping: float = 1.0,
    weight_over_buoyancy: float = 1.0,
    thrust: float = 1.0,
) -> VehicleConfig:
    """The vehicle ``cfg`` describes, scaled away from its description: the world's truth
    under a model error (``[world.vehicle_error]``, :class:`netpen.scenario.VehicleErrorSpec`).

    The one place a vehicle is scaled; the brain's model is never passed through it.
    Every factor is dimensionless, 1 = as described; with all 1 the result equals ``cfg``
    bit for bit (a new object, so the world never shares the brain's).

    Parameters
    ----------
    cfg : VehicleConfig
        The vehicle as its file describes it.
    mass : float
        Factor on the rigid-body mass and inertia (M_RB, mass_kg); weight and buoyancy are
        scaled with it so that W/B is kept.
    added_mass : float
        Factor on the added mass matrix M_A.
    damping : float
        Factor on the linear and the quadratic damping (every DOF).
    linear_damping, quadratic_damping : float
        Further factors on the linear damping D and the quadratic damping D_n alone.
    weight_over_buoyancy : float
        Factor on W/B: the buoyancy force is divided by it (1.01 = 1 % heavier in water
        than described); weight, mass and inertia unchanged.
    thrust : float
        Factor on every thruster's maximum forward and reverse thrust.

    Returns
    -------
    VehicleConfig
        A new, frozen configuration; thruster layout, CG/CB and DVL position unchanged.
    """
    weight_n = cfg.weight_n * mass
    buoyancy_n = cfg.buoyancy_n * mass / weight_over_buoyancy
    thr = cfg.thrusters
    return replace(
        cfg,
        mass_kg=cfg.mass_kg * mass,
        M_RB=_frozen(np.asarray(cfg.M_RB) * mass),
        M_A=_frozen(np.asarray(cfg.M_A) * added_mass),
        D_linear=_frozen(np.asarray(cfg.D_linear) * (damping * linear_damping)),
        D_quadratic=_frozen(np.asarray(cfg.D_quadratic) * (damping * quadratic_damping)),
        weight_n=weight_n,
        buoyancy_n=buoyancy_n,
        thrusters=replace(
            thr, max_forward_n=thr.max_forward_n * thrust, max_reverse_n=thr.max_reverse_n * thrust
        ),
    )


def plant_params_from_config(cfg: VehicleConfig) -> PlantParams:
    """The flat arrays the compiled plant needs (:class:`PlantParams`) from a vehicle configuration.

    Parameters
    ----------
    cfg : VehicleConfig
        The vehicle (the world's truth, possibly scaled by :func:`vehicle_with_error`).

    Returns
    -------
    PlantParams
        Contiguous float64 copies, M_inv = (M_RB + M_A)^-1, displaced mass B / g (kg), the hull
        box's half extents and the displaced-volume sphere's radius
        r_B = (3 B / (4 pi rho g))^(1/3) (m).
    """
    thr = cfg.thrusters
    size = cfg.hull_size_m if cfg.hull_size_m is not None else default_hull_size_m(cfg.buoyancy_n)
    volume_m3 = cfg.buoyancy_n / (SEA_WATER_DENSITY_KGPM3 * GRAVITY_MPS2)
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
        hull_half_m=0.5 * np.array(size, dtype=float),
        buoyancy_radius_m=float((3.0 * volume_m3 / (4.0 * np.pi)) ** (1.0 / 3.0)),
    )


class VehicleModel:
    """The 6-DOF plant of one vehicle, usable on its own.

    Parameters
    ----------
    config : VehicleConfig
        The vehicle to simulate; its :class:`PlantParams` are built once.

    Examples
    --------
    >>> model = vehicle_model("argus-mini")
    >>> eta_dot, nu_dot = model.derivative(np.zeros(6), np.zeros(6), np.zeros(6), np.zeros(3))
    """

    def __init__(self, config: VehicleConfig):
        self.config = config
        self.params = plant_params_from_config(config)

    def derivative(self, eta, nu, tau, current_ned=(0.0, 0.0, 0.0)) -> tuple[np.ndarray, np.ndarray]:
        """Pose and velocity derivatives under a generalized force: kinematics (2.6), kinetics (2.24).

        Parameters
        ----------
        eta : array_like, shape (6,)
            Pose [x, y, z, phi, theta, psi]: position in {n} (m), zyx Euler angles (rad).
        nu : array_like, shape (6,)
            Body velocity [u, v, w, p, q, r] in {b}, m/s and rad/s.
        tau : array_like, shape (6,)
            Generalized force in {b}, N and N m (bypasses the thrusters).
        current_ned : array_like, shape (3,)
            Water velocity in {n}, m/s (constant: no water acceleration).

        Returns
        -------
        eta_dot : numpy.ndarray, shape (6,)
            NED velocity in {n} (m/s) and Euler rates (rad/s).
        nu_dot : numpy.ndarray, shape (6,)
            Body acceleration in {b}, m/s^2 and rad/s^2.
        """
        eta = np.asarray(eta, dtype=float)
        nu = np.asarray(nu, dtype=float)
        tau = np.asarray(tau, dtype=float)
        v_c = np.asarray(current_ned, dtype=float)
        return eta_dot_from_nu(eta, nu), nu_dot_from_forces(eta, nu, tau, v_c, np.zeros(3), self.params)

    def simulate_forced(
        self, eta0, nu0, tau, duration_s: float, dt_s: float = 0.01, current_ned=(0.0, 0.0, 0.0)
    ) -> tuple[np.ndarray, np.ndarray]:
        """Integrate under a constant generalized force with fixed-step RK4 (no thrusters, no waves).

        Parameters
        ----------
        eta0 : array_like, shape (6,)
            Initial pose in {n}, m and rad.
        nu0 : array_like, shape (6,)
            Initial body velocity in {b}, m/s and rad/s.
        tau : array_like, shape (6,)
            Generalized force held constant, in {b}, N and N m.
        duration_s : float
            Time to integrate, s (rounded to a whole number of steps).
        dt_s : float
            RK4 step, s.
        current_ned : array_like, shape (3,)
            Constant current in {n}, m/s.

        Returns
        -------
        eta : numpy.ndarray, shape (6,)
            Final pose in {n}, m and rad.
        nu : numpy.ndarray, shape (6,)
            Final body velocity in {b}, m/s and rad/s.
        """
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
        """A copy with damping and/or restoring forces removed (for invariant checks).

        Parameters
        ----------
        damping : bool
            Zero the linear and quadratic damping.
        restoring : bool
            Make the vehicle neutral (B = W) with CG and CB at the origin, so g(eta) = 0.

        Returns
        -------
        VehicleModel
            The modified model; this one is unchanged.
        """
        cfg = self.config
        if damping:
            cfg = replace(cfg, D_linear=np.zeros(6), D_quadratic=np.zeros(6))
        if restoring:
            cfg = replace(cfg, buoyancy_n=cfg.weight_n, r_b_m=np.zeros(3), r_g_m=np.zeros(3))
        return VehicleModel(cfg)


def vehicle_model(name_or_path: str | Path = "argus-mini") -> VehicleModel:
    """The plant of a vehicle preset (or a vehicle TOML file).

    Parameters
    ----------
    name_or_path : str or pathlib.Path
        Preset name or path of a vehicle file.

    Returns
    -------
    VehicleModel
        The vehicle's plant, unscaled.
    """
    return VehicleModel(load_vehicle_config(name_or_path))
