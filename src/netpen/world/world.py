"""The world as one object: plant state, environment, net and sensors.

The world owns and integrates its state; the runner asks it to advance and to
sample sensors. Truth (the state, the thrust, the net's closest point) is read
by the runner for the log and the metrics only; the brain gets sensor messages.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from netpen.messages import (
    AttitudeMessage,
    DepthMessage,
    DvlMessage,
    PositionMessage,
    ThrusterStatusMessage,
    VelocityMessage,
)
from netpen.vehicle_config import VehicleConfig
from netpen.world.current import ConstantCurrent
from netpen.world.dynamics import EnvParams, rk4_advance, thrust_from_spin, water_motion
from netpen.world.nets import Net
from netpen.world.sensors import AttitudeSensor, DepthSensor, DvlSensor, NavigationDvl, PositionSensor
from netpen.world.vehicle import plant_params_from_config
from netpen.world.waves import WaveComponents


@dataclass(frozen=True)
class WorldFaults:
    """Faults of the vehicle and its environment (the DVL's are the sensor's own)."""

    thruster_failed: int | None = None  # 0-based thruster that stops producing thrust
    thruster_failed_from_s: float = 0.0
    current_step_at_s: float | None = None  # the current switches at once to current_step
    current_step: ConstantCurrent | None = None


@dataclass
class World:
    vehicle: VehicleConfig
    net: Net
    current: ConstantCurrent
    dvl: DvlSensor
    depth_sensor: DepthSensor
    attitude_sensor: AttitudeSensor
    eta0: np.ndarray
    nu0: np.ndarray = field(default_factory=lambda: np.zeros(6))
    waves: WaveComponents = field(default_factory=WaveComponents.calm)
    nav_dvl: NavigationDvl | None = None
    positioning: PositionSensor | None = None
    faults: WorldFaults = field(default_factory=WorldFaults)

    def __post_init__(self):
        self.params = plant_params_from_config(self.vehicle)
        n_thr = self.vehicle.thrusters.count
        self.x = np.concatenate([np.asarray(self.eta0, float), np.asarray(self.nu0, float), np.zeros(n_thr)])
        self._n_cmd = np.zeros(n_thr)
        w = self.waves
        self.env = EnvParams(
            self.current.velocity_ned(),
            w.omega_radps,
            w.amplitude_m,
            w.wavenumber_radpm,
            w.phase_rad,
            w.direction_ne,
        )
        self.t_s = 0.0

    # -- actuation and time --------------------------------------------------------------
    def command(self, normalized: np.ndarray) -> None:
        """Apply thruster commands; like an ESC, the world clips them to [-1, 1]."""
        self._n_cmd = np.clip(np.asarray(normalized, float), -1.0, 1.0)
        f = self.faults
        if f.thruster_failed is not None and self.t_s >= f.thruster_failed_from_s:
            self._n_cmd[f.thruster_failed] = 0.0
        if f.current_step_at_s is not None and self.t_s >= f.current_step_at_s and f.current_step is not None:
            self.env = self.env._replace(current_n=f.current_step.velocity_ned())

    def warm_up(self) -> None:
        """Load (or compile) the plant kernels without touching the state."""
        rk4_advance(self.x, self.t_s, self._n_cmd, self.env, 1e-3, 1, self.params)

    def advance(self, dt_s: float, steps: int) -> None:
        if steps > 0:
            self.x = rk4_advance(self.x, self.t_s, self._n_cmd, self.env, dt_s, steps, self.params)
            self.t_s += steps * dt_s

    def water_velocity_ned(self) -> np.ndarray:
        """Current plus wave orbital velocity at the vehicle, {n} (truth)."""
        return water_motion(self.x[0:3], self.t_s, self.env)[0]

    # -- sensing ------------------------------------------------------------------------
    def sample_dvl(self, t_s: float) -> DvlMessage:
        return self.dvl.measure(t_s, self.eta, self.nu, self.net, self.water_velocity_ned())

    def sample_thruster_status(self, t_s: float) -> ThrusterStatusMessage:
        ok = np.ones(self.vehicle.thrusters.count, bool)
        f = self.faults
        if f.thruster_failed is not None and t_s >= f.thruster_failed_from_s:
            ok[f.thruster_failed] = False
        return ThrusterStatusMessage(t_s, ok)

    def sample_nav_dvl(self, t_s: float) -> VelocityMessage:
        return self.nav_dvl.measure(t_s, self.nu)

    def sample_position(self, t_s: float) -> PositionMessage:
        return self.positioning.measure(t_s, self.eta)

    def sample_depth(self, t_s: float) -> DepthMessage:
        return self.depth_sensor.measure(t_s, self.eta)

    def sample_attitude(self, t_s: float) -> AttitudeMessage:
        return self.attitude_sensor.measure(t_s, self.eta, self.nu)

    # -- truth (for logs and metrics only) -------------------------------------------------
    @property
    def eta(self) -> np.ndarray:
        return self.x[0:6].copy()

    @property
    def nu(self) -> np.ndarray:
        return self.x[6:12].copy()

    def thrust_n(self) -> np.ndarray:
        p = self.params
        return thrust_from_spin(self.x[12:], p.thrust_forward_n, p.thrust_reverse_n)
