"""Net-plane estimate from one DVL ping (chapter 6).

The plane f = -x + b y + c z + d = 0 in {d} is fitted by least squares to the
valid beam hits (6.2)-(6.3); three beams give the exact plane, fewer give no
new estimate and the estimator holds its last one (and says so).

The held estimate is one float array whose every slot has a name (``R[FIT_D]`` is
the distance), updated by the compiled :func:`plane_fit_update` (the compiled
engine calls it too), and so are the future and past planes of (6.12)-(6.13)
(:func:`future_and_past_planes`, into the same array); :class:`NetPlaneEstimator` owns one
such array.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from netpen._jit import njit
from netpen.dvl_geometry import DvlGeometry, beam_points_d
from netpen.frames import rotation_from_euler
from netpen.messages import DvlMessage


@dataclass(frozen=True)
class PlaneFit:
    """x = b y + c z + d in {d} (6.2)."""

    b: float
    c: float
    d: float


@njit
def fit_plane_coefficients(points_d: np.ndarray, use: np.ndarray) -> tuple[float, float, float]:
    """(b, c, d) of the plane x = b y + c z + d (6.2), by least squares (A x = b of (6.3)).

    Exact through three points.

    Parameters
    ----------
    points_d : numpy.ndarray, shape (k, 3)
        Beam hit points, m, DVL frame {d}.
    use : numpy.ndarray of bool, shape (k,)
        Which points enter the fit (at least three).

    Returns
    -------
    b, c : float
        Slopes of x in y and z (dimensionless).
    d : float
        Intercept, m.
    """
    k = 0
    for j in range(points_d.shape[0]):
        k += use[j]
    A = np.empty((k, 3))
    x = np.empty(k)
    row = 0
    for j in range(points_d.shape[0]):
        if use[j]:
            x[row], A[row, 0], A[row, 1], A[row, 2] = points_d[j, 0], points_d[j, 1], points_d[j, 2], 1.0
            row += 1
    sol = np.linalg.lstsq(A, x, rcond=-1.0)[0]
    return sol[0], sol[1], sol[2]


@njit
def plane_distance_m(b: float, c: float, d: float, p_dvl_b_d: np.ndarray) -> float:
    """Distance from the CO to the plane x = b y + c z + d (6.11).

    Parameters
    ----------
    b, c : float
        Plane slopes of (6.2).
    d : float
        Plane intercept, m, {d}.
    p_dvl_b_d : numpy.ndarray, shape (3,)
        Position of the DVL relative to the CO, m, expressed in {d} (aligned with {b}).

    Returns
    -------
    float
        Perpendicular distance from the CO to the plane, m.
    """
    x, y, z = p_dvl_b_d[0], p_dvl_b_d[1], p_dvl_b_d[2]
    return abs(x - b * y - c * z + d) / math.sqrt(1.0 + b**2 + c**2)


@njit
def plane_net_heading_rad(b: float, c: float, R_nd: np.ndarray) -> float:
    """Net heading psi_d (6.5)-(6.6): yaw of the horizontal projection of -n^n = R_nd [1, -b, -c].

    Points from the ROV toward the net.

    Parameters
    ----------
    b, c : float
        Plane slopes of (6.2), {d}.
    R_nd : numpy.ndarray, shape (3, 3)
        Rotation from {d} to NED {n}.

    Returns
    -------
    float
        Heading of the net normal toward the net, rad, NED (atan2(east, north)).
    """
    north = R_nd[0, 0] - R_nd[0, 1] * b - R_nd[0, 2] * c
    east = R_nd[1, 0] - R_nd[1, 1] * b - R_nd[1, 2] * c
    return math.atan2(east, north)


def fit_plane(points_d: np.ndarray) -> PlaneFit:
    """Least-squares plane through >= 3 points in {d} (:func:`fit_plane_coefficients`).

    Parameters
    ----------
    points_d : numpy.ndarray, shape (k, 3)
        Beam hit points, m, DVL frame {d}; k >= 3.

    Returns
    -------
    PlaneFit
        The plane x = b y + c z + d (6.2).

    Raises
    ------
    ValueError
        With fewer than three points.
    """
    pts = np.ascontiguousarray(points_d, dtype=float)
    if pts.shape[0] < 3:
        raise ValueError("a plane needs at least 3 points")
    return PlaneFit(*fit_plane_coefficients(pts, np.ones(pts.shape[0], np.bool_)))


def distance_from_plane(fit: PlaneFit, p_dvl_b_d: np.ndarray) -> float:
    """Distance from the CO to the plane (6.11) (:func:`plane_distance_m`).

    Parameters
    ----------
    fit : PlaneFit
        The plane, {d}.
    p_dvl_b_d : numpy.ndarray, shape (3,)
        Position of the DVL relative to the CO, m, in {d} (aligned with {b}).

    Returns
    -------
    float
        Distance from the CO to the plane, m.
    """
    return plane_distance_m(fit.b, fit.c, fit.d, np.asarray(p_dvl_b_d, float))


def net_heading_from_plane(fit: PlaneFit, R_nd: np.ndarray) -> float:
    """Net heading psi_d (6.5)-(6.6) (:func:`plane_net_heading_rad`).

    Parameters
    ----------
    fit : PlaneFit
        The plane, {d}.
    R_nd : numpy.ndarray, shape (3, 3)
        Rotation from {d} to NED {n}.

    Returns
    -------
    float
        Heading of the net normal toward the net, rad, NED.
    """
    return plane_net_heading_rad(fit.b, fit.c, np.asarray(R_nd, float))


def leading_beams(direction: str) -> tuple[int, int]:
    """Zero-based indices of the two beams on the side the ROV travels toward (6.5).

    Beams 1, 4 to starboard, 2, 3 to port.

    Parameters
    ----------
    direction : {"starboard", "port"}
        Direction of travel.

    Returns
    -------
    tuple of int
        (0, 3) for starboard, (1, 2) for port.
    """
    return (0, 3) if direction == "starboard" else (1, 2)


@dataclass(frozen=True)
class NetEstimate:
    """The brain's view of the net from the latest ping with a fit."""

    t_fit_s: float
    distance_m: float
    net_heading_rad: float
    beams_used: int
    fresh: bool  # True when this ping produced a new fit
    future_heading_rad: float | None = None  # psi_f from the future plane (6.13)
    past_heading_rad: float | None = None
    future_distance_m: float | None = None
    past_distance_m: float | None = None


# -- the held estimate: one float array, a name for every slot ------------------------------------
# whether there is one, the time of its fit (s), the distance CO -> net (m), the net-normal
# heading toward the net (rad, NED), the beams of the last ping, whether that ping made the fit
FIT_HAVE, FIT_T, FIT_D, FIT_PSI, FIT_BEAMS, FIT_FRESH = range(6)
# the future and past planes of the last fit (6.12)-(6.13): their net-normal headings (rad, NED)
# and distances CO -> plane (m); NaN unless that ping had all four beams (or the planes are off)
FIT_PSI_FUTURE, FIT_D_FUTURE, FIT_PSI_PAST, FIT_D_PAST = range(6, 10)
FIT_SIZE = 10


def fit_state() -> np.ndarray:
    """A held estimate of a fit that has seen no ping.

    Returns
    -------
    numpy.ndarray, shape (FIT_SIZE,)
        The record; slots named by the ``FIT_*`` constants.
    """
    R = np.zeros(FIT_SIZE)
    R[FIT_T] = R[FIT_D] = R[FIT_PSI] = math.nan
    R[FIT_PSI_FUTURE:FIT_SIZE] = math.nan
    return R


@njit
def plane_fit_update(R, t_s, ranges_m, valid, roll_rad, pitch_rad, yaw_rad, beam_vectors_d, cos_beam_angle,
                     p_dvl_b_m) -> bool:  # fmt: skip
    """Fit one ping (6.1)-(6.6), (6.11), or hold the last fit: the thesis's single-ping estimate.

    Fewer than three valid beams give no new fit: the held estimate keeps its fit and takes the
    beam count of this ping, not fresh.

    Parameters
    ----------
    R : numpy.ndarray, shape (FIT_SIZE,)
        The held estimate, written in place.
    t_s : float
        Time of the ping, s.
    ranges_m : numpy.ndarray, shape (4,)
        Slant ranges, m.
    valid : numpy.ndarray of bool, shape (4,)
        Beam validity.
    roll_rad, pitch_rad, yaw_rad : float
        Vehicle attitude at the ping, rad ({d} is aligned with {b}).
    beam_vectors_d : numpy.ndarray, shape (4, 3)
        Beam directions with unit boresight component, {d}.
    cos_beam_angle : float
        cos of the beam tilt from the boresight.
    p_dvl_b_m : tuple of float
        Position of the DVL relative to the CO, m, {b}.

    Returns
    -------
    bool
        Whether this ping made a new fit.
    """
    n_valid = 0
    for j in range(4):
        n_valid += valid[j]
    if n_valid < 3:
        if R[FIT_HAVE] > 0:
            R[FIT_BEAMS], R[FIT_FRESH] = n_valid, 0.0
        return False
    b, c, d = fit_plane_coefficients(beam_points_d(ranges_m, beam_vectors_d, cos_beam_angle), valid)
    R_nd = rotation_from_euler(roll_rad, pitch_rad, yaw_rad)  # {d} aligned with {b}
    R[FIT_HAVE], R[FIT_T], R[FIT_D] = 1.0, t_s, plane_distance_m(b, c, d, p_dvl_b_m)
    R[FIT_PSI], R[FIT_BEAMS], R[FIT_FRESH] = plane_net_heading_rad(b, c, R_nd), n_valid, 1.0
    return True


@njit
def averaged_plane(points_d, keep_a, keep_b) -> tuple[float, float, float]:
    """(6.12)-(6.13): the average of the exact fits through the two kept beams and each of the
    other two.

    The future plane keeps the leading beams, the past plane the trailing ones (6.6.1).

    Parameters
    ----------
    points_d : numpy.ndarray, shape (4, 3)
        Hit points of all four beams, m, {d} (all valid).
    keep_a, keep_b : int
        Zero-based indices of the two beams every fit passes through.

    Returns
    -------
    b, c : float
        The averaged slopes of (6.2).
    d : float
        The averaged intercept, m, {d}.
    """
    three, use = np.empty((3, 3)), np.ones(3, np.bool_)
    b = c = d = 0.0
    for j in range(4):
        if j == keep_a or j == keep_b:  # noqa: SIM109 (compiled)
            continue
        for i in range(3):
            three[0, i], three[1, i], three[2, i] = points_d[keep_a, i], points_d[keep_b, i], points_d[j, i]
        bj, cj, dj = fit_plane_coefficients(three, use)
        b, c, d = b + bj, c + cj, d + dj
    return b / 2.0, c / 2.0, d / 2.0


@njit
def future_and_past_planes(R, fitted, ranges_m, valid, roll_rad, pitch_rad, yaw_rad, beam_vectors_d,
                           cos_beam_angle, p_dvl_b_m, starboard) -> None:  # fmt: skip
    """After :func:`plane_fit_update`: the future and past planes (6.12)-(6.13) of a ping that
    made a fit with all four beams, into ``R`` (NaN otherwise).

    Parameters
    ----------
    R : numpy.ndarray, shape (FIT_SIZE,)
        The held estimate (``FIT_PSI_FUTURE`` ... ``FIT_D_PAST`` written).
    fitted : bool
        Whether this ping made a fit.
    ranges_m : numpy.ndarray, shape (4,)
        Slant ranges, m.
    valid : numpy.ndarray of bool, shape (4,)
        Beam validity.
    roll_rad, pitch_rad, yaw_rad : float
        Vehicle attitude at the ping, rad ({d} is aligned with {b}).
    beam_vectors_d : numpy.ndarray, shape (4, 3)
        Beam directions with unit boresight component, {d}.
    cos_beam_angle : float
        cos of the beam tilt from the boresight.
    p_dvl_b_m : tuple of float
        Position of the DVL relative to the CO, m, {b}.
    starboard : bool
        Travelling to starboard: the leading beams are 1 and 4 (else 2 and 3), (6.5).
    """
    R[FIT_PSI_FUTURE:FIT_SIZE] = math.nan
    if not (fitted and valid[0] and valid[1] and valid[2] and valid[3]):
        return
    points = beam_points_d(ranges_m, beam_vectors_d, cos_beam_angle)
    R_nd = rotation_from_euler(roll_rad, pitch_rad, yaw_rad)
    lead_a, lead_b, trail_a, trail_b = (0, 3, 1, 2) if starboard else (1, 2, 0, 3)
    b, c, d = averaged_plane(points, lead_a, lead_b)
    R[FIT_PSI_FUTURE] = plane_net_heading_rad(b, c, R_nd)
    R[FIT_D_FUTURE] = plane_distance_m(b, c, d, p_dvl_b_m)
    b, c, d = averaged_plane(points, trail_a, trail_b)
    R[FIT_PSI_PAST], R[FIT_D_PAST] = plane_net_heading_rad(b, c, R_nd), plane_distance_m(b, c, d, p_dvl_b_m)


class NetPlaneEstimator:
    """Turns DVL pings into a held net estimate (distance, net-normal heading), chapter 6: the owner
    of one held estimate (``R``, the ``FIT_*`` slots of :func:`plane_fit_update`).

    Parameters
    ----------
    geometry : DvlGeometry
        Beam geometry and mounting of the DVL.
    direction : {"starboard", "port"}, optional
        Direction of travel: picks the leading beams of the future plane.
    future_and_past : bool, optional
        Also fit the future and past planes of (6.12)-(6.13).
    """

    def __init__(self, geometry: DvlGeometry, direction: str = "starboard", future_and_past: bool = True):
        self.geometry = geometry
        self.direction = direction
        self.future_and_past = future_and_past  # the extra fits of (6.12)-(6.13)
        self.beam_vectors_d = geometry.beam_vectors_d()
        self.cos_beam_angle = math.cos(geometry.beam_angle_rad)
        self.p_dvl_b_m = tuple(float(c) for c in geometry.p_dvl_b_m)
        self.reset()

    def reset(self) -> None:
        """Forget the held estimate and the count of pings without a fit."""
        self.R = fit_state()
        self.pings_without_fit = 0

    def update(self, msg: DvlMessage, roll_rad: float, pitch_rad: float, yaw_rad: float):
        """Fit the ping; returns the new estimate, or the held one (``fresh=False``).

        Fewer than three valid beams give no new fit: the held estimate is returned with the beam
        count of this ping.

        Parameters
        ----------
        msg : DvlMessage
            The ping: slant ranges (m) and beam-valid flags.
        roll_rad, pitch_rad, yaw_rad : float
            Vehicle attitude, rad (zyx Euler, {b} relative to NED; {d} is aligned with {b}).

        Returns
        -------
        NetEstimate or None
            Distance (m), net-normal heading (rad, NED), beams used and the optional future/past
            plane headings and distances; None before the first fit.
        """
        ranges = np.asarray(msg.slant_range_m, float)
        valid = np.asarray(msg.beam_valid, np.bool_)
        roll, pitch, yaw = float(roll_rad), float(pitch_rad), float(yaw_rad)
        fitted = plane_fit_update(
            self.R, float(msg.t_s), ranges, valid, roll, pitch, yaw, self.beam_vectors_d,
            self.cos_beam_angle, self.p_dvl_b_m,
        )  # fmt: skip
        if self.future_and_past:
            future_and_past_planes(
                self.R, fitted, ranges, valid, roll, pitch, yaw, self.beam_vectors_d, self.cos_beam_angle,
                self.p_dvl_b_m, self.direction == "starboard",
            )  # fmt: skip
        self.pings_without_fit = 0 if fitted else self.pings_without_fit + 1
        return self.estimate

    @property
    def estimate(self) -> NetEstimate | None:
        """The held estimate (with the future and past planes of a fresh fit); None before the
        first fit."""
        R = self.R
        if R[FIT_HAVE] == 0:
            return None
        fresh = bool(R[FIT_FRESH] > 0)
        if not fresh:
            return NetEstimate(float(R[FIT_T]), float(R[FIT_D]), float(R[FIT_PSI]), int(R[FIT_BEAMS]), fresh)
        future, past = (None, None) if math.isnan(R[FIT_PSI_FUTURE]) else (R[FIT_PSI_FUTURE], R[FIT_PSI_PAST])
        future_d, past_d = (None, None) if future is None else (R[FIT_D_FUTURE], R[FIT_D_PAST])
        return NetEstimate(
            float(R[FIT_T]), float(R[FIT_D]), float(R[FIT_PSI]), int(R[FIT_BEAMS]), fresh,
            *(None if v is None else float(v) for v in (future, past, future_d, past_d)),
        )  # fmt: skip
