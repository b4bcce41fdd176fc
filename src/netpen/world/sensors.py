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


@dataclass(frozen=True)
class DvlImperfections:
    """What a DVL does on a real net (SPEC §5, thesis 11.2-12.2). All zero = ideal.

    Range noise grows with range: sigma(r) = range_noise_std_m + range_noise_per_m * r.
    Per beam and ping: a loss (no return) with ``ping_loss_probability``, a range jump
    (a spurious return, Gaussian offset of ``jump_std_m``) with ``jump_probability``, and
    an early echo from fish with probability 1 - exp(-fish_density (r / 5 m)^4): reliable
    under 3 m, rarely clear beyond 7 m at fish_density 1 (a dense farm).
    """

    range_noise_per_m: float = 0.0
    ping_loss_probability: float = 0.0
    jump_probability: float = 0.0
    jump_std_m: float = 1.0
    fish_density: float = 0.0


@dataclass(frozen=True)
class DvlFaults:
    """Injected device faults (fault tests). Times in seconds; None = no fault."""

    frozen_from_s: float | None = None  # repeats its last message from then on
    blackout_s: tuple[float, float] | None = None  # no returns on any beam
    stuck_beam: int | None = None  # 0-based beam that reports a constant range ...
    stuck_range_m: float = 2.0  # ... this one, flagged valid
    stuck_from_s: float = 0.0
    nan_s: tuple[float, float] | None = None  # ranges and velocity NaN, flags still valid


def _in(window: tuple[float, float] | None, t: float) -> bool:
    return window is not None and window[0] <= t < window[1]


@dataclass
class DvlSensor:
    geometry: DvlGeometry
    max_range_m: float
    blanking_m: float
    range_noise_std_m: float
    velocity_noise_std_mps: float
    rng: np.random.Generator
    water_track: bool = True
    imperfections: DvlImperfections = DvlImperfections()
    faults: DvlFaults = DvlFaults()

    def __post_init__(self):
        self._unit_beams_b = self.geometry.unit_beams_d()  # {d} is aligned with {b}
        self._last: DvlMessage | None = None

    def measure(
        self,
        t_s: float,
        eta: np.ndarray,
        nu: np.ndarray,
        net: Net,
        water_velocity_n: np.ndarray | None = None,
    ) -> DvlMessage:
        f = self.faults
        if f.frozen_from_s is not None and t_s >= f.frozen_from_s and self._last is not None:
            return self._last  # a hung device: the same message, timestamp and all
        msg = self._measure(t_s, eta, nu, net, water_velocity_n)
        self._last = msg
        return msg

    def _measure(self, t_s, eta, nu, net, water_velocity_n) -> DvlMessage:
        imp, f, rng = self.imperfections, self.faults, self.rng
        R_nb = rotation_from_euler(eta[3], eta[4], eta[5])
        origin_n = eta[:3] + R_nb @ self.geometry.p_dvl_b_m
        ranges = np.array([net.ray_cast(origin_n, R_nb @ u) for u in self._unit_beams_b])
        # the random draws happen every ping whatever the settings, so changing one
        # imperfection never shifts the others' streams
        noise, lost_u, jump_u, jump_n = (
            rng.standard_normal(4),
            rng.random(4),
            rng.random(4),
            rng.standard_normal(4),
        )
        fish_u, fish_frac = rng.random(4), rng.random(4)
        sigma = self.range_noise_std_m + imp.range_noise_per_m * np.where(np.isfinite(ranges), ranges, 0.0)
        measured = ranges + noise * sigma
        jumped = jump_u < imp.jump_probability
        measured = np.where(jumped, measured + imp.jump_std_m * jump_n, measured)
        with np.errstate(invalid="ignore"):
            p_fish = 1.0 - np.exp(-imp.fish_density * (np.where(np.isfinite(ranges), ranges, 0.0) / 5.0) ** 4)
        fish = fish_u < p_fish
        measured = np.where(fish, self.blanking_m + fish_frac * (measured - self.blanking_m), measured)
        lost = lost_u < imp.ping_loss_probability
        if _in(f.blackout_s, t_s):
            lost[:] = True
        valid = np.isfinite(ranges) & ~lost & (measured >= self.blanking_m) & (measured <= self.max_range_m)
        if f.stuck_beam is not None and t_s >= f.stuck_from_s:
            measured[f.stuck_beam] = f.stuck_range_m
            valid[f.stuck_beam] = True
        slant = np.where(valid, measured, np.nan)
        # Velocity of the transducer over the (static) net, solved by the device from
        # the beam Doppler shifts; needs three good beams.
        v_dvl_b = nu[:3] + cross3(nu[3:], self.geometry.p_dvl_b_m)
        n_valid = int(valid.sum())
        v_sigma = self.velocity_noise_std_mps * (1.0 + 0.5 * (4 - n_valid))  # fewer beams: worse solution
        v_noise = rng.standard_normal(3) * v_sigma
        vel_valid = n_valid >= 3
        velocity = v_dvl_b + v_noise if vel_valid else np.full(3, np.nan)
        fom = v_sigma if vel_valid else 10.0  # figure of merit: the expected velocity error, m/s
        water = None
        if self.water_track and water_velocity_n is not None:
            # water track: the transducer's velocity relative to the water it looks through
            w_noise = rng.standard_normal(3) * self.velocity_noise_std_mps
            water = v_dvl_b - R_nb.T @ water_velocity_n + w_noise
        if _in(f.nan_s, t_s):
            slant = np.full(4, np.nan)
            velocity = np.full(3, np.nan)
            valid = np.ones(4, bool)
            vel_valid = True
        return DvlMessage(t_s, slant, valid, velocity, vel_valid, water, fom)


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
