"""Sensor models: each samples the true state and speaks like a device.

Each has its own rate (scheduled by the runner) and seeded Gaussian noise from
its own generator, so adding a sensor never changes another's noise stream.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import NamedTuple

import numpy as np

from netpen._jit import njit
from netpen.dvl_geometry import DvlGeometry
from netpen.frames import cross3, rotation_from_euler, wrap_angle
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

    Parameters
    ----------
    range_noise_per_m : float
        Growth of the range noise's standard deviation with range, m per m.
    ping_loss_probability : float
        Probability that a beam returns nothing, per beam and ping.
    jump_probability : float
        Probability of a spurious range jump, per beam and ping.
    jump_std_m : float
        Standard deviation of a jump, m.
    fish_density : float
        Fish density factor of the early-echo probability, dimensionless (1 = a dense farm).
    """

    range_noise_per_m: float = 0.0
    ping_loss_probability: float = 0.0
    jump_probability: float = 0.0
    jump_std_m: float = 1.0
    fish_density: float = 0.0


@dataclass(frozen=True)
class DvlFaults:
    """Injected device faults (fault tests). Times in seconds on the simulation clock; None = no fault.

    Parameters
    ----------
    frozen_from_s : float, optional
        From then on the device repeats its last message, timestamp and all.
    blackout_s : tuple of float, optional
        [start, end) window with no returns on any beam, s.
    stuck_beam : int, optional
        0-based beam that reports a constant range, flagged valid.
    stuck_range_m : float
        The stuck beam's range, m.
    stuck_from_s : float
        When the beam sticks, s.
    nan_s : tuple of float, optional
        [start, end) window in which ranges and velocity are NaN while flags still say valid, s.
    """

    frozen_from_s: float | None = None  # repeats its last message from then on
    blackout_s: tuple[float, float] | None = None  # no returns on any beam
    stuck_beam: int | None = None  # 0-based beam that reports a constant range ...
    stuck_range_m: float = 2.0  # ... this one, flagged valid
    stuck_from_s: float = 0.0
    nan_s: tuple[float, float] | None = None  # ranges and velocity NaN, flags still valid

    @cached_property
    def kernel(self) -> DvlFaultTimes:
        """The faults as :func:`dvl_fault_state` reads them (built once: read at every ping)."""
        blackout = self.blackout_s if self.blackout_s is not None else (math.nan, math.nan)
        return DvlFaultTimes(
            float(blackout[0]), float(blackout[1]), -1 if self.stuck_beam is None else int(self.stuck_beam),
            float(self.stuck_range_m), float(self.stuck_from_s),
            math.nan if self.frozen_from_s is None else float(self.frozen_from_s),
            *((math.nan, math.nan) if self.nan_s is None else (float(self.nan_s[0]), float(self.nan_s[1]))),
        )  # fmt: skip


class DvlFaultTimes(NamedTuple):
    """The faults that change a ping's returns (:class:`DvlFaults`), for compiled code.

    Attributes
    ----------
    blackout_from_s, blackout_to_s : float
        [from, to) window with no returns on any beam, s; NaN for none.
    stuck_beam : int
        0-based beam stuck at ``stuck_range_m`` from ``stuck_from_s``; -1 for none.
    stuck_range_m, stuck_from_s : float
        The stuck beam's range, m, and when it sticks, s.
    frozen_from_s : float
        From then on the device repeats its last message, timestamp and all, s; NaN for never.
    nan_from_s, nan_to_s : float
        [from, to) window in which ranges and velocity are NaN while the flags say valid, s;
        NaN for none.
    """

    blackout_from_s: float
    blackout_to_s: float
    stuck_beam: int
    stuck_range_m: float
    stuck_from_s: float
    frozen_from_s: float
    nan_from_s: float
    nan_to_s: float


@njit
def dvl_fault_state(t_s: float, f: DvlFaultTimes) -> tuple[bool, int, bool]:
    """Which faults are active in a ping at ``t_s``.

    The one definition of the fault times both engines read.

    Parameters
    ----------
    t_s : float
        Ping time, s.
    f : DvlFaultTimes
        The faults (:attr:`DvlFaults.kernel`).

    Returns
    -------
    blackout : bool
        No returns on any beam (an argument of :func:`dvl_returns`).
    stuck_beam : int
        0-based beam stuck at ``f.stuck_range_m``, -1 for none (an argument of :func:`dvl_returns`).
    nan_fields : bool
        Ranges and velocity NaN, flagged valid (:func:`dvl_nan_fields`).
    """
    blackout = f.blackout_from_s <= t_s < f.blackout_to_s  # False for NaN: no blackout
    stuck = f.stuck_beam if f.stuck_beam >= 0 and t_s >= f.stuck_from_s else -1
    return blackout, stuck, f.nan_from_s <= t_s < f.nan_to_s


@njit
def dvl_nan_fields(slant_range_m, valid, velocity_d_mps) -> None:
    """A device that sends NaN ranges and velocity and still flags them valid.

    Parameters
    ----------
    slant_range_m : numpy.ndarray, shape (4,)
        Slant ranges, m; set to NaN in place.
    valid : numpy.ndarray of bool, shape (4,)
        Beam validity; set to True in place.
    velocity_d_mps : numpy.ndarray, shape (3,)
        Bottom-track velocity in {d}, m/s; set to NaN in place.
    """
    for j in range(4):
        slant_range_m[j], valid[j] = math.nan, True
    for i in range(3):
        velocity_d_mps[i] = math.nan


@dataclass
class DvlSensor:
    """The forward-looking DVL on the net: beam ranges by ray casting, bottom and water track.

    Parameters
    ----------
    geometry : DvlGeometry
        Beam geometry and mounting ({d} is aligned with {b}).
    max_range_m : float
        Longest valid slant range, m.
    blanking_m : float
        Shortest valid slant range, m.
    range_noise_std_m : float
        Standard deviation of the range noise at zero range, m.
    velocity_noise_std_mps : float
        Standard deviation of the velocity noise with four good beams, m/s.
    rng : numpy.random.Generator
        This sensor's own noise stream.
    water_track : bool
        Whether the device outputs water-track velocity.
    imperfections : DvlImperfections
        What the net and fish do to the beams.
    faults : DvlFaults
        Injected faults.
    """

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
        """One ping at time ``t_s`` from the true state.

        Parameters
        ----------
        t_s : float
            Ping time, s.
        eta : numpy.ndarray, shape (6,)
            True pose [x, y, z, phi, theta, psi] in {n}, m and rad.
        nu : numpy.ndarray, shape (6,)
            True body velocity [u, v, w, p, q, r] in {b}, m/s and rad/s.
        net : Net or MeshNet
            The net the beams are cast on.
        water_velocity_n : numpy.ndarray, shape (3,), optional
            Water velocity at the vehicle in {n}, m/s; needed for water track.

        Returns
        -------
        DvlMessage
            Slant ranges, validity, bottom-track velocity in {d} (and water track when enabled); the
            previous message unchanged once a freeze fault is active.
        """
        if t_s >= self.faults.kernel.frozen_from_s and self._last is not None:  # False for NaN
            return self._last  # a hung device: the same message, timestamp and all
        msg = self._measure(t_s, eta, nu, net, water_velocity_n)
        self._last = msg
        return msg

    def _measure(self, t_s, eta, nu, net, water_velocity_n) -> DvlMessage:
        f = self.faults
        R_nb = rotation_from_euler(eta[3], eta[4], eta[5])
        origin_n = eta[:3] + R_nb @ self.geometry.p_dvl_b_m
        ranges = np.array([net.ray_cast(origin_n, R_nb @ u) for u in self._unit_beams_b])
        blackout, stuck, nan_fields = dvl_fault_state(t_s, f.kernel)
        slant, valid = dvl_returns(ranges, self.rng, self.model, blackout, stuck, f.stuck_range_m)
        # Velocity of the transducer over the (static) net, solved by the device from
        # the beam Doppler shifts; needs three good beams.
        v_dvl_b = nu[:3] + cross3(nu[3:], self.geometry.p_dvl_b_m)
        velocity, vel_valid, fom = dvl_bottom_track(v_dvl_b, int(valid.sum()), self.rng, self.model)
        water = None
        if self.water_track and water_velocity_n is not None:
            water = dvl_water_track(v_dvl_b, R_nb, np.asarray(water_velocity_n, float), self.rng, self.model)
        if nan_fields:
            dvl_nan_fields(slant, valid, velocity)
            vel_valid = True
        return DvlMessage(t_s, slant, valid, velocity, vel_valid, water, fom)

    @property
    def model(self) -> DvlModel:
        """The device model's parameters as the compiled functions read them (:class:`DvlModel`)."""
        i = self.imperfections
        return DvlModel(
            self.max_range_m, self.blanking_m, self.range_noise_std_m, i.range_noise_per_m,
            i.ping_loss_probability, i.jump_probability, i.jump_std_m, i.fish_density,
            self.velocity_noise_std_mps,
        )  # fmt: skip


class DvlModel(NamedTuple):
    """What turns true beam ranges and velocities into a ping (SPEC §5).

    Attributes
    ----------
    max_range_m, blanking_m : float
        Longest and shortest valid slant range, m.
    range_noise_std_m : float
        Range noise standard deviation at zero range, m.
    range_noise_per_m : float
        Its growth with range, m per m.
    ping_loss_probability, jump_probability : float
        Per-beam probabilities of a lost return and of a spurious jump.
    jump_std_m : float
        Standard deviation of a jump, m.
    fish_density : float
        Fish density factor of the early-echo probability.
    velocity_noise_std_mps : float
        Velocity noise standard deviation with four beams, m/s.
    """

    max_range_m: float
    blanking_m: float
    range_noise_std_m: float
    range_noise_per_m: float
    ping_loss_probability: float
    jump_probability: float
    jump_std_m: float
    fish_density: float
    velocity_noise_std_mps: float


@njit
def dvl_returns(true_range_m, rng, m: DvlModel, blackout: bool, stuck_beam: int, stuck_range_m: float):
    """Slant ranges and validity of one ping from the true ranges.

    The random draws happen every ping whatever the settings, in one order, so changing one
    imperfection never shifts the others' streams.

    Parameters
    ----------
    true_range_m : numpy.ndarray, shape (4,)
        True slant range of each beam, m; inf for no target.
    rng : numpy.random.Generator
        The sensor's noise stream.
    m : DvlModel
        The device model's parameters (:attr:`DvlSensor.model`).
    blackout : bool
        No returns on any beam (a blackout fault).
    stuck_beam : int
        0-based beam stuck at ``stuck_range_m``, -1 for none.
    stuck_range_m : float
        Range the stuck beam reports, m.

    Returns
    -------
    slant_range_m : numpy.ndarray, shape (4,)
        Measured ranges, m; NaN where invalid.
    valid : numpy.ndarray of bool, shape (4,)
        Beam validity (finite target, not lost, inside [blanking, max range]).
    """
    noise, lost_u, jump_u = rng.standard_normal(4), rng.random(4), rng.random(4)
    jump_n, fish_u, fish_frac = rng.standard_normal(4), rng.random(4), rng.random(4)
    slant = np.empty(4)
    valid = np.zeros(4, np.bool_)
    for j in range(4):
        r = true_range_m[j]
        r_or_0 = r if math.isfinite(r) else 0.0
        measured = r + noise[j] * (m.range_noise_std_m + m.range_noise_per_m * r_or_0)  # grows with range
        if jump_u[j] < m.jump_probability:  # a spurious return
            measured = measured + m.jump_std_m * jump_n[j]
        if fish_u[j] < 1.0 - math.exp(-m.fish_density * (r_or_0 / 5.0) ** 4):  # an early echo from fish
            measured = m.blanking_m + fish_frac[j] * (measured - m.blanking_m)
        lost = blackout or lost_u[j] < m.ping_loss_probability
        valid[j] = math.isfinite(r) and not lost and m.blanking_m <= measured <= m.max_range_m
        if j == stuck_beam:  # a stuck beam reports its constant range, flagged valid
            measured, valid[j] = stuck_range_m, True
        slant[j] = measured if valid[j] else math.nan
    return slant, valid


@njit
def dvl_bottom_track(v_dvl_b_mps, n_valid: int, rng, m: DvlModel):
    """Bottom-track velocity of the transducer over the net.

    The device needs three valid beams, and its solution is worse with fewer: the noise is
    velocity_noise_std_mps (1 + 0.5 (4 - n_valid)).

    Parameters
    ----------
    v_dvl_b_mps : numpy.ndarray, shape (3,)
        True velocity of the transducer over the (static) net, in {b} (= {d}), m/s.
    n_valid : int
        Number of valid beams in this ping.
    rng : numpy.random.Generator
        The sensor's noise stream.
    m : DvlModel
        The device model's parameters (:attr:`DvlSensor.model`).

    Returns
    -------
    velocity_d_mps : numpy.ndarray, shape (3,)
        Measured velocity in {d}, m/s; NaN when invalid.
    valid : bool
        Whether at least three beams were valid.
    figure_of_merit_mps : float
        Expected velocity error, m/s (10 when invalid).
    """
    v_sigma = m.velocity_noise_std_mps * (1.0 + 0.5 * (4 - n_valid))
    noise = rng.standard_normal(3)
    valid = n_valid >= 3
    velocity = np.full(3, np.nan)
    if valid:
        for i in range(3):
            velocity[i] = v_dvl_b_mps[i] + noise[i] * v_sigma
    return velocity, valid, v_sigma if valid else 10.0  # FOM: the expected velocity error, m/s


@njit
def dvl_water_track(v_dvl_b_mps, R_nb, water_n_mps, rng, m: DvlModel):
    """Water track: the transducer's velocity relative to the water it looks through.

    Parameters
    ----------
    v_dvl_b_mps : numpy.ndarray, shape (3,)
        True velocity of the transducer over ground, in {b}, m/s.
    R_nb : numpy.ndarray, shape (3, 3)
        Rotation from {b} to {n} (2.7).
    water_n_mps : numpy.ndarray, shape (3,)
        Water velocity in {n}, m/s.
    rng : numpy.random.Generator
        The sensor's noise stream.
    m : DvlModel
        The device model's parameters (:attr:`DvlSensor.model`).

    Returns
    -------
    numpy.ndarray, shape (3,)
        Velocity relative to the water in {d}, m/s, with noise.
    """
    noise = rng.standard_normal(3)
    out = np.empty(3)
    for i in range(3):
        rel = R_nb[0, i] * water_n_mps[0] + R_nb[1, i] * water_n_mps[1] + R_nb[2, i] * water_n_mps[2]
        out[i] = v_dvl_b_mps[i] - rel + noise[i] * m.velocity_noise_std_mps
    return out


@dataclass
class DepthSensor:
    """Pressure depth sensor.

    Parameters
    ----------
    noise_std_m : float
        Standard deviation of the depth noise, m.
    rng : numpy.random.Generator
        This sensor's own noise stream.
    """

    noise_std_m: float
    rng: np.random.Generator

    def measure(self, t_s: float, eta: np.ndarray) -> DepthMessage:
        """One depth reading.

        Parameters
        ----------
        t_s : float
            Sample time, s.
        eta : numpy.ndarray, shape (6,)
            True pose [x, y, z, phi, theta, psi] in {n}, m and rad.

        Returns
        -------
        DepthMessage
            True depth (z in {n}) plus Gaussian noise, m.
        """
        return DepthMessage(t_s, depth_reading(float(eta[2]), self.rng, self.noise_std_m))


@dataclass
class AttitudeSensor:
    """AHRS: Euler angles and body rates with Gaussian noise.

    Parameters
    ----------
    angle_noise_std_rad : float
        Standard deviation of the angle noise, rad.
    rate_noise_std_radps : float
        Standard deviation of the rate noise, rad/s.
    rng : numpy.random.Generator
        This sensor's own noise stream.
    """

    angle_noise_std_rad: float
    rate_noise_std_radps: float
    rng: np.random.Generator

    def measure(self, t_s: float, eta: np.ndarray, nu: np.ndarray) -> AttitudeMessage:
        """One attitude reading.

        Parameters
        ----------
        t_s : float
            Sample time, s.
        eta : numpy.ndarray, shape (6,)
            True pose [x, y, z, phi, theta, psi] in {n}, m and rad.
        nu : numpy.ndarray, shape (6,)
            True body velocity [u, v, w, p, q, r] in {b}, m/s and rad/s.

        Returns
        -------
        AttitudeMessage
            Noisy roll, pitch, wrapped yaw (rad) and body rates (rad/s).
        """
        reading = attitude_reading(eta, nu, self.rng, self.angle_noise_std_rad, self.rate_noise_std_radps)
        return AttitudeMessage(t_s, *reading)


@njit
def depth_reading(depth_m: float, rng, noise_std_m: float) -> float:
    """A pressure depth: the true depth plus Gaussian noise.

    Parameters
    ----------
    depth_m : float
        True depth, m (z in {n}).
    rng : numpy.random.Generator
        The sensor's noise stream.
    noise_std_m : float
        Noise standard deviation, m.

    Returns
    -------
    float
        Measured depth, m.
    """
    return depth_m + rng.standard_normal() * noise_std_m


@njit
def attitude_reading(eta, nu, rng, angle_noise_std_rad: float, rate_noise_std_radps: float):
    """An AHRS reading: Euler angles and body rates with Gaussian noise; the heading is wrapped.

    Parameters
    ----------
    eta : numpy.ndarray, shape (6,)
        True pose [x, y, z, phi, theta, psi] in {n}, m and rad.
    nu : numpy.ndarray, shape (6,)
        True body velocity [u, v, w, p, q, r] in {b}, m/s and rad/s.
    rng : numpy.random.Generator
        The sensor's noise stream.
    angle_noise_std_rad : float
        Angle noise standard deviation, rad.
    rate_noise_std_radps : float
        Rate noise standard deviation, rad/s.

    Returns
    -------
    tuple of float
        (roll, pitch, yaw) in rad, yaw wrapped to (-pi, pi], then (p, q, r) in rad/s.
    """
    na = rng.standard_normal(3)
    nw = rng.standard_normal(3)
    return (
        eta[3] + na[0] * angle_noise_std_rad,
        eta[4] + na[1] * angle_noise_std_rad,
        wrap_angle(eta[5] + na[2] * angle_noise_std_rad),
        nu[3] + nw[0] * rate_noise_std_radps,
        nu[4] + nw[1] * rate_noise_std_radps,
        nu[5] + nw[2] * rate_noise_std_radps,
    )


@dataclass
class NavigationDvl:
    """A down-looking DVL locked on the seabed: body velocity over ground.

    Parameters
    ----------
    velocity_noise_std_mps : float
        Standard deviation of the velocity noise, m/s.
    rng : numpy.random.Generator
        This sensor's own noise stream.
    """

    velocity_noise_std_mps: float
    rng: np.random.Generator

    def measure(self, t_s: float, nu: np.ndarray) -> VelocityMessage:
        """One velocity reading.

        Parameters
        ----------
        t_s : float
            Sample time, s.
        nu : numpy.ndarray, shape (6,)
            True body velocity [u, v, w, p, q, r] in {b}, m/s and rad/s.

        Returns
        -------
        VelocityMessage
            [u, v, w] in {b} plus Gaussian noise, m/s.
        """
        u, v, w = navigation_velocity_reading(
            np.ascontiguousarray(nu, float), self.rng, self.velocity_noise_std_mps
        )
        return VelocityMessage(t_s, np.array([u, v, w]))


@dataclass
class PositionSensor:
    """Acoustic positioning (USBL): horizontal position with Gaussian noise.

    Parameters
    ----------
    noise_std_m : float
        Standard deviation of the position noise per axis, m.
    rng : numpy.random.Generator
        This sensor's own noise stream.
    """

    noise_std_m: float
    rng: np.random.Generator

    def measure(self, t_s: float, eta: np.ndarray) -> PositionMessage:
        """One position fix.

        Parameters
        ----------
        t_s : float
            Fix time, s.
        eta : numpy.ndarray, shape (6,)
            True pose [x, y, z, phi, theta, psi] in {n}, m and rad.

        Returns
        -------
        PositionMessage
            North and east in {n} plus Gaussian noise, m.
        """
        north_m, east_m = position_reading(np.ascontiguousarray(eta, float), self.rng, self.noise_std_m)
        return PositionMessage(t_s, north_m, east_m)


@njit
def navigation_velocity_reading(nu, rng, noise_std_mps: float):
    """A navigation DVL's reading: the body velocity over ground with Gaussian noise.

    Parameters
    ----------
    nu : numpy.ndarray, shape (6,)
        True body velocity [u, v, w, p, q, r] in {b}, m/s and rad/s.
    rng : numpy.random.Generator
        The sensor's noise stream.
    noise_std_mps : float
        Noise standard deviation per axis, m/s.

    Returns
    -------
    tuple of float
        (u, v, w) in {b}, m/s.
    """
    n = rng.standard_normal(3)
    return nu[0] + n[0] * noise_std_mps, nu[1] + n[1] * noise_std_mps, nu[2] + n[2] * noise_std_mps


@njit
def position_reading(eta, rng, noise_std_m: float):
    """An acoustic position fix: the horizontal position with Gaussian noise.

    Parameters
    ----------
    eta : numpy.ndarray, shape (6,)
        True pose [x, y, z, phi, theta, psi] in {n}, m and rad.
    rng : numpy.random.Generator
        The sensor's noise stream.
    noise_std_m : float
        Noise standard deviation per axis, m.

    Returns
    -------
    tuple of float
        (north, east) in {n}, m.
    """
    n = rng.standard_normal(2)
    return eta[0] + n[0] * noise_std_m, eta[1] + n[1] * noise_std_m
