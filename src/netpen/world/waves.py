"""Long-crested Airy waves from a JONSWAP spectrum (SPEC §3, thesis 9.2).

The sea is a sum of N components with seeded random phases (and frequencies
jittered inside their bins, so the record does not repeat). Deep-water
dispersion k = w^2 / g; water-particle velocity and acceleration decay as
exp(-k z) with depth z (9.10). Directions are compass degrees *toward* which
the waves travel.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy.integrate import quad

from netpen._jit import njit
from netpen.vehicle_config import GRAVITY_MPS2


def _jonswap_shape(omega: np.ndarray, omega_p: float, gamma: float) -> np.ndarray:
    omega = np.asarray(omega, float)
    with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
        sigma = np.where(omega <= omega_p, 0.07, 0.09)
        r = np.exp(-((omega - omega_p) ** 2) / (2 * sigma**2 * omega_p**2))
        pm = omega**-5.0 * np.exp(-1.25 * (omega_p / omega) ** 4)
        s = pm * gamma**r
    return np.where(omega > 0, s, 0.0)


@lru_cache(maxsize=64)
def _shape_area(omega_p: float, gamma: float) -> float:
    f = lambda w: float(_jonswap_shape(np.array([w]), omega_p, gamma)[0])  # noqa: E731
    lo, hi = 0.2 * omega_p, 20 * omega_p
    area = quad(f, lo, omega_p, limit=200)[0] + quad(f, omega_p, hi, limit=200)[0]
    return area + omega_p**-4 * (hi / omega_p) ** -4 / 4  # analytic omega^-5 tail beyond hi


def jonswap(omega_radps, hs_m: float, tp_s: float, gamma: float = 3.3) -> np.ndarray:
    """JONSWAP spectrum S(omega), normalised so that m0 = Hs^2 / 16.

    Shape: omega^-5 exp(-5/4 (omega_p / omega)^4) gamma^r, r = exp(-(omega - omega_p)^2 /
    (2 sigma^2 omega_p^2)), sigma = 0.07 below and 0.09 above the peak omega_p = 2 pi / Tp.

    Parameters
    ----------
    omega_radps : array_like
        Angular frequencies, rad/s.
    hs_m : float
        Significant wave height, m.
    tp_s : float
        Peak period, s.
    gamma : float
        Peak enhancement factor, dimensionless.

    Returns
    -------
    numpy.ndarray
        S(omega), m^2 s / rad, shaped like ``omega_radps`` (0 where omega <= 0).
    """
    omega_p = 2 * math.pi / tp_s
    shape = _jonswap_shape(np.asarray(omega_radps, float), omega_p, gamma)
    return (hs_m**2 / 16.0) * shape / _shape_area(omega_p, gamma)


@dataclass(frozen=True)
class WaveComponents:
    """The components of one long-crested sea state; N = 0 means calm water.

    Parameters
    ----------
    omega_radps : numpy.ndarray, shape (N,)
        Angular frequency of each component, rad/s.
    amplitude_m : numpy.ndarray, shape (N,)
        Amplitude of each component, m.
    wavenumber_radpm : numpy.ndarray, shape (N,)
        Deep-water wavenumber k = omega^2 / g, rad/m.
    phase_rad : numpy.ndarray, shape (N,)
        Phase of each component, rad.
    direction_ne : numpy.ndarray, shape (2,)
        Horizontal unit vector (north, east) toward which the waves travel.
    """

    omega_radps: np.ndarray
    amplitude_m: np.ndarray
    wavenumber_radpm: np.ndarray
    phase_rad: np.ndarray
    direction_ne: np.ndarray  # (2,) unit vector toward which the waves travel

    @classmethod
    def calm(cls) -> WaveComponents:
        """Calm water: no components.

        Returns
        -------
        WaveComponents
            N = 0, travelling north.
        """
        z = np.zeros(0)
        return cls(z, z, z, z, np.array([1.0, 0.0]))

    @classmethod
    def jonswap_sea(
        cls,
        hs_m: float,
        tp_s: float,
        gamma: float,
        toward_deg: float,
        components: int,
        rng: np.random.Generator,
        band: tuple[float, float] = (0.5, 5.0),
    ) -> WaveComponents:
        """A seeded random sea from the JONSWAP spectrum (thesis 9.2).

        The band is cut into ``components`` equal bins; each component's frequency is jittered
        uniformly inside its bin (so the record does not repeat) and its amplitude is
        sqrt(2 S(omega) d_omega), its phase uniform in [0, 2 pi).

        Parameters
        ----------
        hs_m : float
            Significant wave height, m (<= 0 gives calm water).
        tp_s : float
            Peak period, s.
        gamma : float
            JONSWAP peak enhancement factor.
        toward_deg : float
            Compass direction the waves travel toward, degrees.
        components : int
            Number of components N (0 gives calm water).
        rng : numpy.random.Generator
            Source of the frequency jitter and phases.
        band : tuple of float
            Frequency band as multiples of the peak frequency omega_p = 2 pi / Tp.

        Returns
        -------
        WaveComponents
            The sea state.
        """
        if hs_m <= 0 or components == 0:
            return cls.calm()
        omega_p = 2 * math.pi / tp_s
        edges = np.linspace(band[0] * omega_p, band[1] * omega_p, components + 1)
        d_omega = np.diff(edges)
        omega = edges[:-1] + rng.uniform(0.0, 1.0, components) * d_omega
        amplitude = np.sqrt(2.0 * jonswap(omega, hs_m, tp_s, gamma) * d_omega)
        phase = rng.uniform(0.0, 2 * math.pi, components)
        b = math.radians(toward_deg)
        return cls(omega, amplitude, omega**2 / GRAVITY_MPS2, phase, np.array([math.cos(b), math.sin(b)]))

    def elevation_m(self, t_s: np.ndarray, p_ne=(0.0, 0.0)) -> np.ndarray:
        """Surface elevation zeta(t) at a horizontal position.

        Parameters
        ----------
        t_s : array_like
            Times, s.
        p_ne : array_like, shape (2,)
            Horizontal position (north, east) in {n}, m.

        Returns
        -------
        numpy.ndarray, shape (len(t_s),)
            Elevation above the mean surface (positive up), m.
        """
        x = self.direction_ne @ np.asarray(p_ne, float)
        t = np.atleast_1d(np.asarray(t_s, float))
        theta = self.wavenumber_radpm * x - np.outer(t, self.omega_radps) + self.phase_rad
        return (self.amplitude_m * np.cos(theta)).sum(axis=1)


NEAR_RAD = 0.1  # anchored evaluation: phase and decay changes below this use the series
# Taylor coefficients of sin, cos (odd / even powers) and exp(-a), as reciprocal products
_S3, _S5, _S7, _S9 = (-1.0 / 6.0, 1.0 / 120.0, -1.0 / 5040.0, 1.0 / 362880.0)
_C2, _C4, _C6, _C8, _C10 = (-1.0 / 2.0, 1.0 / 24.0, -1.0 / 720.0, 1.0 / 40320.0, -1.0 / 3628800.0)
_E1, _E2, _E3, _E4, _E5, _E6, _E7 = (-1.0, 1 / 2.0, -1 / 6.0, 1 / 24.0, -1 / 120.0, 1 / 720.0, -1 / 5040.0)


@njit(reassociate=True)
def _sum_terms(terms: np.ndarray, omega: np.ndarray) -> tuple[float, float, float, float]:
    """The sums of (9.10) from each component's cos theta, sin theta and a w e^{-kz} (``terms``)."""
    u_h = w = a_h = a_z = 0.0
    for i in range(omega.shape[0]):
        c, s, decay = terms[0, i], terms[1, i], terms[2, i]
        u_h += decay * c
        w -= decay * s
        a_h += decay * omega[i] * s
        a_z += decay * omega[i] * c
    return u_h, w, a_h, a_z


@njit
def wave_sums_anchor(
    anchor: np.ndarray,
    x_b: float,
    z: float,
    t_s: float,
    omega: np.ndarray,
    amp: np.ndarray,
    k: np.ndarray,
    phase: np.ndarray,
) -> tuple[float, float, float, float]:
    """The Airy sums of (9.10) at a point, keeping each component's terms in ``anchor`` for
    :func:`wave_sums_near` (an RK4 step's first stage; the other three are close to it).

    Phase theta = k x_b - omega t + phase; horizontal u = sum a w e^{-kz} cos theta,
    downward w = -sum a w e^{-kz} sin theta, and their time derivatives.

    Parameters
    ----------
    anchor : numpy.ndarray, shape (3, N)
        Receives cos theta, sin theta and a w e^{-kz} per component.
    x_b : float
        Position along the waves' travel direction, m.
    z : float
        Depth, m, clamped at 0 by the caller (above the mean surface: surface kinematics).
    t_s : float
        Time, s.
    omega, amp, k, phase : numpy.ndarray, shape (N,)
        Components' angular frequencies (rad/s), amplitudes (m), wavenumbers (rad/m), phases (rad).

    Returns
    -------
    u_h, w, a_h, a_z : float
        Horizontal (along the travel direction) and downward velocity, m/s, and acceleration, m/s^2.
    """
    for i in range(omega.shape[0]):
        theta = k[i] * x_b - omega[i] * t_s + phase[i]
        anchor[0, i], anchor[1, i] = math.cos(theta), math.sin(theta)
        anchor[2, i] = amp[i] * omega[i] * math.exp(-k[i] * z)
    return _sum_terms(anchor, omega)


@njit
def elevation_from_terms(terms: np.ndarray, amp: np.ndarray) -> float:
    """Surface elevation zeta = sum a cos theta (positive up, m) from each component's cos theta
    (``terms[0]``, as :func:`wave_sums_anchor` and :func:`wave_sums_near` leave them).

    Parameters
    ----------
    terms : numpy.ndarray, shape (3, N)
        cos theta, sin theta and a w e^{-kz} per component.
    amp : numpy.ndarray, shape (N,)
        Amplitudes, m.

    Returns
    -------
    float
        zeta, m (the same law as :meth:`WaveComponents.elevation_m`).
    """
    zeta = 0.0
    for i in range(amp.shape[0]):
        zeta += amp[i] * terms[0, i]
    return zeta


@njit
def wave_sums(
    x_b: float, z: float, t_s: float, omega: np.ndarray, amp: np.ndarray, k: np.ndarray, phase: np.ndarray
) -> tuple[float, float, float, float]:
    """The Airy sums of (9.10) at a point (:func:`wave_sums_anchor` without keeping the terms).

    Parameters
    ----------
    x_b, z, t_s : float
        Position along the travel direction (m), depth clamped at 0 (m), time (s).
    omega, amp, k, phase : numpy.ndarray, shape (N,)
        The components.

    Returns
    -------
    u_h, w, a_h, a_z : float
        As :func:`wave_sums_anchor`.
    """
    return wave_sums_anchor(np.empty((3, omega.shape[0])), x_b, z, t_s, omega, amp, k, phase)


@njit
def wave_sums_near(
    anchor: np.ndarray,
    out: np.ndarray,
    dx_b: float,
    dz: float,
    dt_s: float,
    omega: np.ndarray,
    k: np.ndarray,
) -> tuple[float, float, float, float]:
    """:func:`wave_sums` at a point near an anchor, by the angle-addition and exponential
    identities with series for the small changes (the same sums to ~1e-15 relative).

    theta = theta_0 + delta with delta = k dx_b - omega dt, and e^{-kz} = e^{-k z_0} e^{-k dz}:
    cos(theta_0 + delta) = cos theta_0 cos delta - sin theta_0 sin delta. When every
    component's |delta| and |k dz| are below ``NEAR_RAD`` the series of cos, sin (to delta^10)
    and exp (to (k dz)^7) are exact to rounding (:func:`_rotate_series`, a loop without branches
    or calls, so it runs in SIMD); otherwise each component is rotated by the direct sin and
    cos of its delta.

    Parameters
    ----------
    anchor : numpy.ndarray, shape (3, N)
        cos theta_0, sin theta_0 and a w e^{-k z_0} from :func:`wave_sums_anchor`.
    out : numpy.ndarray, shape (3, N)
        Receives the terms at the point; ``anchor`` itself moves the anchor there (the next RK4
        step's first stage from the last one's).
    dx_b, dz, dt_s : float
        The point and time minus the anchor's, m, m (both depths clamped at 0), s.
    omega, k : numpy.ndarray, shape (N,)
        The components' angular frequencies (rad/s) and wavenumbers (rad/m).

    Returns
    -------
    u_h, w, a_h, a_z : float
        As :func:`wave_sums_anchor`.
    """
    n = omega.shape[0]
    if n == 0:
        return 0.0, 0.0, 0.0, 0.0
    k_max, om_max = np.max(k), np.max(omega)
    if k_max * abs(dx_b) + om_max * abs(dt_s) < NEAR_RAD and k_max * abs(dz) < NEAR_RAD:
        _rotate_series(anchor, out, dx_b, dz, dt_s, omega, k)
    else:
        for i in range(n):
            delta = k[i] * dx_b - omega[i] * dt_s
            sd, cd, ea = math.sin(delta), math.cos(delta), math.exp(-k[i] * dz)
            c0, s0, d0 = anchor[0, i], anchor[1, i], anchor[2, i]
            out[0, i], out[1, i], out[2, i] = c0 * cd - s0 * sd, s0 * cd + c0 * sd, d0 * ea
    return _sum_terms(out, omega)


@njit(reassociate=True)
def _rotate_series(anchor, out, dx_b, dz, dt_s, omega, k) -> None:
    """:func:`wave_sums_near`'s terms when every change is small: Horner series, no branches."""
    for i in range(omega.shape[0]):
        delta = k[i] * dx_b - omega[i] * dt_s
        a = k[i] * dz
        d2 = delta * delta
        sd = delta * (1.0 + d2 * (_S3 + d2 * (_S5 + d2 * (_S7 + d2 * _S9))))
        cd = 1.0 + d2 * (_C2 + d2 * (_C4 + d2 * (_C6 + d2 * (_C8 + d2 * _C10))))
        ea = 1.0 + a * (_E1 + a * (_E2 + a * (_E3 + a * (_E4 + a * (_E5 + a * (_E6 + a * _E7))))))
        c0, s0, d0 = anchor[0, i], anchor[1, i], anchor[2, i]
        out[0, i], out[1, i], out[2, i] = c0 * cd - s0 * sd, s0 * cd + c0 * sd, d0 * ea


@njit
def wave_kinematics(
    p_n: np.ndarray,
    t_s: float,
    omega: np.ndarray,
    amp: np.ndarray,
    k: np.ndarray,
    phase: np.ndarray,
    direction_ne: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Water-particle velocity and acceleration of Airy waves at a point, (9.10).

    Phase theta = k x_b - omega t + phase with x_b the position along the travel
    direction; horizontal u = a w e^{-kz} cos theta, downward w = -a w e^{-kz} sin theta.
    Above the mean surface (z < 0) the surface kinematics are used.

    Parameters
    ----------
    p_n : numpy.ndarray, shape (3,)
        Point in {n}, m (z down).
    t_s : float
        Time, s.
    omega, amp, k, phase : numpy.ndarray, shape (N,)
        Components' angular frequencies (rad/s), amplitudes (m), wavenumbers (rad/m) and
        phases (rad), as in :class:`WaveComponents`.
    direction_ne : numpy.ndarray, shape (2,)
        Horizontal unit vector the waves travel toward.

    Returns
    -------
    vel : numpy.ndarray, shape (3,)
        Water velocity in {n}, m/s.
    acc : numpy.ndarray, shape (3,)
        Water acceleration in {n}, m/s^2.
    """
    vel = np.zeros(3)
    acc = np.zeros(3)
    x_b = direction_ne[0] * p_n[0] + direction_ne[1] * p_n[1]
    z = max(p_n[2], 0.0)  # above the mean surface, use surface kinematics
    u_h, vel[2], a_h, acc[2] = wave_sums(x_b, z, t_s, omega, amp, k, phase)
    vel[0] = u_h * direction_ne[0]
    vel[1] = u_h * direction_ne[1]
    acc[0] = a_h * direction_ne[0]
    acc[1] = a_h * direction_ne[1]
    return vel, acc
