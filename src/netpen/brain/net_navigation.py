"""The brain's view of the net: one estimate interface for the raw fit and the Kalman filter.

Every ping goes through the thesis's single-ping plane fit (its future and past
planes feed the curved-path model and the feedforward of (7.12)) and, with
``[navigation] estimator = "kalman"``, through the filter of
:mod:`netpen.brain.estimator` (which then answers alone; the raw fit runs only
where a net model needs it). Guidance asks for the estimate and the status and
does not care which one answers. Beams whose range is not finite are invalid
whatever their flag says (the data, not the flag, decides).

The interface is written once, as compiled functions over the raw fit's record
(:mod:`netpen.brain.navigation`'s ``FIT_*`` slots), the filter's state
(``N_*``) and the parameter record :class:`NavParams`; the compiled engine calls
the same functions, and :class:`NetNavigation` owns one of each.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from netpen._jit import njit
from netpen.brain.estimator import (
    FRESH_FIT_S,
    N_BEAMS,
    N_D,
    N_FROZEN,
    N_PSI,
    N_RAW_D,
    N_TFIT,
    N_VX,
    N_VY,
    N_VZ,
    NAV_LOST,
    NAV_OK,
    NAV_SEARCHING,
    NAV_STATUS,
    EstimatorParams,
    NetStateEstimator,
    nav_predict,
    nav_status,
    nav_update,
)
from netpen.brain.navigation import (
    FIT_BEAMS,
    FIT_D,
    FIT_FRESH,
    FIT_HAVE,
    FIT_PSI,
    FIT_T,
    NetEstimate,
    NetPlaneEstimator,
    future_and_past_planes,
    plane_fit_update,
)
from netpen.dvl_geometry import DvlGeometry


class NavParams(NamedTuple):
    """What the compiled navigation functions read: which estimator answers, the brain's DVL
    geometry and the filter's tuning."""

    kalman: bool  # the Kalman filter answers; else the thesis's raw fit
    raw_fit: bool  # fit every ping with the raw fit too (a net model reads it)
    future_and_past: bool  # the raw fit's future and past planes too (6.12)-(6.13) ...
    starboard: bool  # ... for this travel direction (the leading beams of the future plane)
    net_timeout_s: float  # raw fit: no fit for this long, s, is "lost"
    estimator: EstimatorParams
    unit_beams_d: np.ndarray  # (4, 3) unit beam directions, {d}
    beam_vectors_d: np.ndarray  # (4, 3) beam directions with unit boresight component, {d}
    cos_beam_angle: float
    p_dvl_b_m: tuple[float, float, float]  # the transducer relative to the CO, m, {b}


@njit
def sanitise(ranges_m, valid) -> bool:
    """Make beams with a non-finite range invalid, whatever their flag says (in place).

    Parameters
    ----------
    ranges_m : numpy.ndarray, shape (4,)
        Slant ranges, m.
    valid : numpy.ndarray of bool, shape (4,)
        Beam validity, corrected in place.

    Returns
    -------
    bool
        Whether any NaN was flagged valid (a device that flags NaN valid).
    """
    had_nan = False
    for j in range(4):
        if valid[j] and not math.isfinite(ranges_m[j]):
            valid[j], had_nan = False, True
    return had_nan


@njit
def navigation_update(R, N, nav: NavParams, t_s, ranges_m, valid, velocity_d_mps, velocity_valid, fom_mps,
                      roll_rad, pitch_rad, yaw_rad) -> bool:  # fmt: skip
    """One (sanitised) ping into the raw fit and the filter.

    Parameters
    ----------
    R : numpy.ndarray, shape (FIT_SIZE,)
        The raw fit's held estimate (:func:`~netpen.brain.navigation.plane_fit_update`).
    N : numpy.ndarray, shape (N_SIZE,)
        The filter's state (:func:`~netpen.brain.estimator.nav_update`).
    nav : NavParams
        The parameters.
    t_s : float
        Time of the ping, s.
    ranges_m : numpy.ndarray, shape (4,)
        Slant ranges, m.
    valid : numpy.ndarray of bool, shape (4,)
        Beam validity (sanitised).
    velocity_d_mps : numpy.ndarray, shape (3,)
        Bottom-track velocity, m/s, {d}.
    velocity_valid : bool
        Whether the device flags it valid (and it is finite).
    fom_mps : float
        The device's figure of merit, m/s.
    roll_rad, pitch_rad, yaw_rad : float
        Vehicle attitude at the ping, rad.

    Returns
    -------
    bool
        Whether the raw fit made a new fit of this ping.
    """
    fitted = False
    if nav.raw_fit:
        fitted = plane_fit_update(R, t_s, ranges_m, valid, roll_rad, pitch_rad, yaw_rad, nav.beam_vectors_d,
                                  nav.cos_beam_angle, nav.p_dvl_b_m)  # fmt: skip
        if nav.future_and_past:
            future_and_past_planes(R, fitted, ranges_m, valid, roll_rad, pitch_rad, yaw_rad,
                                   nav.beam_vectors_d, nav.cos_beam_angle, nav.p_dvl_b_m,
                                   nav.starboard)  # fmt: skip
    if nav.kalman:
        nav_update(N, t_s, ranges_m, valid, velocity_valid, velocity_d_mps, fom_mps, roll_rad, pitch_rad,
                   yaw_rad, nav.estimator, nav.unit_beams_d, nav.beam_vectors_d, nav.cos_beam_angle,
                   nav.p_dvl_b_m)  # fmt: skip
    return fitted


@njit
def navigation_velocity(
    N, nav: NavParams, velocity_d_mps, velocity_valid
) -> tuple[bool, float, float, float]:
    """The velocity at the transducer to trust from this ping: the filter's (the device's without
    a filter), {d} aligned with {b}, m/s.

    Parameters
    ----------
    N : numpy.ndarray, shape (N_SIZE,)
        The filter's state, after the ping's update.
    nav : NavParams
        The parameters.
    velocity_d_mps : numpy.ndarray, shape (3,)
        The ping's bottom-track velocity, m/s, {d}.
    velocity_valid : bool
        Whether the device flags it valid.

    Returns
    -------
    fresh : bool
        False when not valid, not finite, or the device is frozen.
    vx, vy, vz : float
        The velocity, m/s, {d}.
    """
    v0, v1, v2 = velocity_d_mps[0], velocity_d_mps[1], velocity_d_mps[2]
    fresh = velocity_valid and math.isfinite(v0) and math.isfinite(v1) and math.isfinite(v2)
    if nav.kalman:
        fresh = fresh and N[N_FROZEN] == 0
        v0, v1, v2 = N[N_VX], N[N_VY], N[N_VZ]
    return fresh, v0, v1, v2


@njit
def navigation_predict(N, nav: NavParams, t_s, yaw_rad) -> None:
    """Propagate the filter to ``t_s`` (nothing without a filter).

    Parameters
    ----------
    N : numpy.ndarray, shape (N_SIZE,)
        The filter's state.
    nav : NavParams
        The parameters.
    t_s : float
        Time, s.
    yaw_rad : float
        Heading, rad, NED.
    """
    if nav.kalman:
        nav_predict(N, t_s, yaw_rad, nav.estimator)


@njit
def net_estimate(R, N, nav: NavParams, t_s) -> tuple[bool, float, float, float, float, bool]:
    """The estimate guidance uses: the filter's, or the thesis's last raw fit.

    Parameters
    ----------
    R : numpy.ndarray, shape (FIT_SIZE,)
        The raw fit's held estimate.
    N : numpy.ndarray, shape (N_SIZE,)
        The filter's state.
    nav : NavParams
        The parameters.
    t_s : float
        Time, s.

    Returns
    -------
    have : bool
        Whether there is an estimate.
    t_fit_s : float
        Time of its last accepted fit, s.
    distance_m : float
        Distance CO -> net, m.
    net_heading_rad : float
        Net-normal heading toward the net, rad, NED.
    beams : float
        Beams used.
    fresh : bool
        The filter: a fit younger than ``FRESH_FIT_S``; the raw fit: this ping made the fit.
    """
    if nav.kalman:
        t_fit = N[N_TFIT]
        return math.isfinite(N[N_D]), t_fit, N[N_D], N[N_PSI], N[N_BEAMS], t_s - t_fit < FRESH_FIT_S
    return R[FIT_HAVE] > 0, R[FIT_T], R[FIT_D], R[FIT_PSI], R[FIT_BEAMS], R[FIT_FRESH] > 0


@njit
def navigation_status(R, N, nav: NavParams, t_s) -> int:
    """Navigation health, a ``NAV_*`` code of :mod:`netpen.brain.estimator`.

    Without a filter: searching before the first fit, lost when the last fit is
    ``net_timeout_s`` old, else ok.

    Parameters
    ----------
    R : numpy.ndarray, shape (FIT_SIZE,)
        The raw fit's held estimate.
    N : numpy.ndarray, shape (N_SIZE,)
        The filter's state.
    nav : NavParams
        The parameters.
    t_s : float
        Time, s.

    Returns
    -------
    int
        The status code (names in :data:`~netpen.brain.estimator.NAV_STATUS`).
    """
    if nav.kalman:
        return nav_status(N, t_s, nav.estimator)
    if R[FIT_HAVE] == 0:
        return NAV_SEARCHING
    return NAV_OK if t_s - R[FIT_T] < nav.net_timeout_s else NAV_LOST


@njit
def fit_distance_m(R, N, nav: NavParams) -> float:
    """The thesis's plain fit over every valid beam (for comparison with the estimate), m.

    Parameters
    ----------
    R : numpy.ndarray, shape (FIT_SIZE,)
        The raw fit's held estimate.
    N : numpy.ndarray, shape (N_SIZE,)
        The filter's state.
    nav : NavParams
        The parameters.

    Returns
    -------
    float
        The distance, m (NaN before the first fit).
    """
    if nav.kalman:
        return N[N_RAW_D]
    return R[FIT_D] if R[FIT_HAVE] > 0 else math.nan


class NetNavigation:
    """The net estimate from DVL pings (``estimator`` None: the thesis's raw fit): the owner of the
    raw fit, the filter and their parameter record ``params``.

    Parameters
    ----------
    geometry : DvlGeometry
        Beam geometry and mounting of the DVL.
    direction : {"starboard", "port"}
        Direction of travel (the leading beams of the future plane).
    future_and_past : bool
        Also fit the future and past planes of (6.12)-(6.13).
    net_timeout_s : float
        Raw fit only: with no fit for this long, s, the status is "lost".
    estimator : EstimatorParams or None
        Tuning of the Kalman filter of :mod:`netpen.brain.estimator`; None: no filter.
    raw_fit : bool, optional
        With a filter: fit every ping with the raw fit too (the hit map reads its hits).
    """

    def __init__(
        self,
        geometry: DvlGeometry,
        direction: str,
        future_and_past: bool,
        net_timeout_s: float,
        estimator: EstimatorParams | None,
        raw_fit: bool = False,
    ):
        self.geometry = geometry
        self.net_timeout_s = net_timeout_s
        self.plane = NetPlaneEstimator(geometry, direction, future_and_past=future_and_past)
        self.kalman = NetStateEstimator(geometry, estimator) if estimator is not None else None
        self.params = NavParams(
            estimator is not None, estimator is None or raw_fit, bool(future_and_past),
            direction == "starboard", float(net_timeout_s),
            estimator if estimator is not None else EstimatorParams(), geometry.unit_beams_d(),
            geometry.beam_vectors_d(), math.cos(geometry.beam_angle_rad),
            tuple(float(c) for c in geometry.p_dvl_b_m),
        )  # fmt: skip
        self._spare_N = NetStateEstimator(geometry).N  # the filter's slot when there is none
        self.reset()

    @property
    def R(self) -> np.ndarray:
        """The raw fit's held estimate (the ``FIT_*`` slots)."""
        return self.plane.R

    @property
    def N(self) -> np.ndarray:
        """The filter's state (the ``N_*`` slots; an unused one without a filter)."""
        return self.kalman.N if self.kalman is not None else self._spare_N

    def set_direction(self, direction: str) -> None:
        """A new travel direction (the leading beams of the future plane).

        Parameters
        ----------
        direction : {"starboard", "port"}
            The travel direction.
        """
        self.plane.direction = direction
        self.params = self.params._replace(starboard=direction == "starboard")

    def reset(self) -> None:
        """Reset the plane fit and the filter."""
        self.plane.reset()
        if self.kalman is not None:
            self.kalman.reset()

    def estimate(self, t_s: float) -> NetEstimate | None:
        """The estimate guidance uses (:func:`net_estimate`); the raw fit's carries its future and
        past planes.

        Parameters
        ----------
        t_s : float
            Time, s.

        Returns
        -------
        NetEstimate or None
            Distance (m), net-normal heading (rad, NED) and beam count; None before the first.
        """
        if self.kalman is None:
            return self.plane.estimate
        return self.kalman.estimate(t_s)

    def status(self, t_s: float) -> str:
        """Navigation health (:func:`navigation_status`): "searching", "ok", "coasting", "lost" or
        "dvl_frozen".

        Parameters
        ----------
        t_s : float
            Time, s.

        Returns
        -------
        str
            The status name.
        """
        return NAV_STATUS[navigation_status(self.R, self.N, self.params, float(t_s))]

    @property
    def fit_distance_m(self) -> float:
        """The thesis's plain fit over every valid beam (for comparison with the estimate)."""
        return float(fit_distance_m(self.R, self.N, self.params))

    def failed_beams(self) -> list[int]:
        """1-based beams the filter reports failed (rejected for long or stuck); [] without a filter.

        Returns
        -------
        list of int
            Failed beam numbers.
        """
        return self.kalman.failed_beams if self.kalman is not None else []
