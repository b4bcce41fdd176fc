"""Sensor models: each samples the true state and speaks like a device.

Each has its own rate (scheduled by the runner) and seeded Gaussian noise from
its own generator, so adding a sensor never changes another's noise stream.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from netpen.dvl_geometry import DvlGeometry
from netpen.frames import cross3, rotation_from_euler
from netpen.messages import AttitudeMessage, DepthMessage, DvlMessage, PositionMessage, VelocityMessage
from netpen.world.nets import Net


@dataclass
class DvlSensor:
    geometry: DvlGeometry
    max_range_m: float
    blanking_m: float
    range_noise_std_m: float
    velocity_noise_std_mps: float
    rng: np.random.Generator
    water_track: bool = True

    def __post_init__(self):
        self._unit_beams_b = self.geometry.unit_beams_d()  # {d} is aligned with {b}

    def measure(
        self,
        t_s: float,
        eta: np.ndarray,
        nu: np.ndarray,
        net: Net,
        water_velocity_n: np.ndarray | None = None,
    ) -> DvlMessage:
        R_nb = rotation_from_euler(eta[3], eta[4], eta[5])
        origin_n = eta[:3] + R_nb @ self.geometry.p_dvl_b_m
        ranges = np.array([net.ray_cast(origin_n, R_nb @ u) for u in self._unit_beams_b])
        noise = self.rng.standard_normal(4) * self.range_noise_std_m
        measured = ranges + noise
        valid = np.isfinite(ranges) & (measured >= self.blanking_m) & (measured <= self.max_range_m)
        slant = np.where(valid, measured, np.nan)
        # Velocity of the transducer over the (static) net, solved by the device from
        # the beam Doppler shifts; needs three good beams.
        v_dvl_b = nu[:3] + cross3(nu[3:], self.geometry.p_dvl_b_m)
        v_noise = self.rng.standard_normal(3) * self.velocity_noise_std_mps
        vel_valid = int(valid.sum()) >= 3
        velocity = v_dvl_b + v_noise if vel_valid else np.full(3, np.nan)
        water = None
        if self.water_track and water_velocity_n is not None:
            # water track: the transducer's velocity relative to the water it looks through
            w_noise = self.rng.standard_normal(3) * self.velocity_noise_std_mps
            water = v_dvl_b - R_nb.T @ water_velocity_n + w_noise
        return DvlMessage(t_s, slant, valid, velocity, vel_valid, water)


@dataclass
class DepthSensor:
    noise_std_m: float
    rng: np.random.Generator

    def measure(self, t_s: float, eta: np.ndarray) -> DepthMessage:
        return DepthMessage(t_s, float(eta[2] + self.rng.standard_normal() * self.noise_std_m))


@dataclass
class AttitudeSensor:
    angle_noise_std_rad: float
    rate_noise_std_radps: float
    rng: np.random.Generator

    def measure(self, t_s: float, eta: np.ndarray, nu: np.ndarray) -> AttitudeMessage:
        a = eta[3:6] + self.rng.standard_normal(3) * self.angle_noise_std_rad
        w = nu[3:6] + self.rng.standard_normal(3) * self.rate_noise_std_radps
        yaw = math.atan2(math.sin(a[2]), math.cos(a[2]))  # a compass reports a wrapped heading
        return AttitudeMessage(t_s, float(a[0]), float(a[1]), yaw, float(w[0]), float(w[1]), float(w[2]))


@dataclass
class NavigationDvl:
    """A down-looking DVL locked on the seabed: body velocity over ground."""

    velocity_noise_std_mps: float
    rng: np.random.Generator

    def measure(self, t_s: float, nu: np.ndarray) -> VelocityMessage:
        return VelocityMessage(t_s, nu[:3] + self.rng.standard_normal(3) * self.velocity_noise_std_mps)


@dataclass
class PositionSensor:
    """Acoustic positioning (USBL): horizontal position with Gaussian noise."""

    noise_std_m: float
    rng: np.random.Generator

    def measure(self, t_s: float, eta: np.ndarray) -> PositionMessage:
        n = self.rng.standard_normal(2) * self.noise_std_m
        return PositionMessage(t_s, float(eta[0] + n[0]), float(eta[1] + n[1]))
