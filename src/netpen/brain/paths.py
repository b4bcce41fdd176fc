"""Paths for path following and the curved-path net model (6.6).

A path is a polyline or a cubic spline through waypoints (6.17), parameterised
by theta with theta = j at waypoint j. The crosstrack error (6.20) is measured
at the closest path point theta* (6.21), positive to the right of the
direction of travel; the path-tangential angle is gamma_p (6.18).

The geometry is written once, as compiled functions over the record :class:`PathRecord`
(:func:`path_position`, :func:`path_point`, :func:`path_closest_theta`): :class:`Path` calls
them, and so does path following's step (:func:`netpen.brain.tasks.path_step`) in both engines.
The spline is scipy's natural cubic spline (:func:`natural_spline_coefficients`: its
coefficients as ``scipy.interpolate.CubicSpline`` computes them, evaluated as scipy's piecewise
polynomials are), and theta* is found as ``scipy.optimize.minimize_scalar(method="bounded")``
finds it (Brent's bounded minimisation, the same steps).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from netpen._jit import njit

GRID_POINTS = 41  # theta*'s coarse search
THETA_XATOL = 1e-9  # and its refinement's absolute tolerance in theta
_SQRT_EPS = math.sqrt(2.2e-16)  # minimize_scalar's bounded method's constants
_GOLDEN_MEAN = 0.5 * (3.0 - math.sqrt(5.0))


class PathRecord(NamedTuple):
    """A path as the compiled functions read it (:attr:`Path.record`).

    Attributes
    ----------
    spline : bool
        A natural cubic spline (else straight segments).
    waypoints_ne_m : numpy.ndarray, shape (k, 2)
        [north, east] of each waypoint, m; theta = j at waypoint j.
    coefficients : numpy.ndarray, shape (4, k - 1, 2)
        The spline's local cubic coefficients per interval, highest power first (scipy's
        ``CubicSpline.c``); zeros for straight segments.
    theta_max : float
        The last waypoint's theta, k - 1.
    """

    spline: bool
    waypoints_ne_m: np.ndarray
    coefficients: np.ndarray
    theta_max: float


@njit
def natural_spline_coefficients(waypoints_ne_m):
    """The natural cubic spline through waypoints at theta = 0, 1, ..., k - 1 (6.17), as
    ``scipy.interpolate.CubicSpline(theta, waypoints, bc_type="natural").c`` computes it.

    The slopes at the waypoints solve scipy's tridiagonal system as LAPACK's ``dgtsv`` does
    (the system is diagonally dominant: no row interchanges), then the Hermite coefficients.

    Parameters
    ----------
    waypoints_ne_m : numpy.ndarray, shape (k, 2)
        [north, east] of each waypoint, m; k >= 2.

    Returns
    -------
    numpy.ndarray, shape (4, k - 1, 2)
        Each interval's local cubic coefficients, highest power first.
    """
    w = waypoints_ne_m
    n, m = w.shape[0], w.shape[1]
    slope = np.empty((n - 1, m))
    for i in range(n - 1):
        for j in range(m):
            slope[i, j] = w[i + 1, j] - w[i, j]
    # the system: diagonal d, upper du, lower dl, right-hand side s (the slopes, solved in place)
    d, du, dl, s = np.full(n, 4.0), np.ones(n - 1), np.ones(n - 1), np.empty((n, m))
    d[0] = d[n - 1] = 2.0
    for j in range(m):
        s[0, j] = -0.5 * 0.0 + 3.0 * (w[1, j] - w[0, j])  # zero second derivative at the ends
        s[n - 1, j] = 0.5 * 0.0 + 3.0 * (w[n - 1, j] - w[n - 2, j])
        for i in range(1, n - 1):
            s[i, j] = 3.0 * (slope[i - 1, j] + slope[i, j])
    for i in range(n - 1):  # dgtsv's elimination
        fact = dl[i] / d[i]
        d[i + 1] = d[i + 1] - fact * du[i]
        for j in range(m):
            s[i + 1, j] = s[i + 1, j] - fact * s[i, j]
    for j in range(m):  # and its back substitution
        s[n - 1, j] = s[n - 1, j] / d[n - 1]
        s[n - 2, j] = (s[n - 2, j] - du[n - 2] * s[n - 1, j]) / d[n - 2]
        for i in range(n - 3, -1, -1):
            s[i, j] = (s[i, j] - du[i] * s[i + 1, j] - 0.0 * s[i + 2, j]) / d[i]
    c = np.empty((4, n - 1, m))
    for i in range(n - 1):  # CubicHermiteSpline's coefficients
        for j in range(m):
            t = s[i, j] + s[i + 1, j] - 2.0 * slope[i, j]
            c[0, i, j], c[1, i, j], c[2, i, j], c[3, i, j] = t, (slope[i, j] - s[i, j]) - t, s[i, j], w[i, j]
    return c


@njit
def _poly(c, i, j, s, dx) -> float:
    """scipy's evaluate_poly1: the dx-th derivative of interval i's cubic, component j, at local s."""
    k = c.shape[0]
    res, z = 0.0, 1.0
    for kp in range(k):
        if kp < dx:
            continue
        prefactor = 1.0
        for m in range(kp, kp - dx, -1):
            prefactor *= m
        res = res + c[k - kp - 1, i, j] * z * prefactor
        if kp < k - 1 and kp >= dx:
            z *= s
    return res


@njit
def _interval(P: PathRecord, theta) -> int:
    """The segment or spline interval theta is in (closed on the right at the last waypoint)."""
    last = P.waypoints_ne_m.shape[0] - 2
    if theta >= P.theta_max:
        return last
    return min(max(int(math.floor(theta)), 0), last)


@njit
def path_position(P: PathRecord, theta) -> tuple[float, float]:
    """The path point at parameter ``theta``.

    Parameters
    ----------
    P : PathRecord
        The path.
    theta : float
        Path parameter in [0, k - 1].

    Returns
    -------
    tuple of float
        [north, east], m.
    """
    w = P.waypoints_ne_m
    if P.spline:
        i = _interval(P, theta)
        s = theta - i
        return _poly(P.coefficients, i, 0, s, 0), _poly(P.coefficients, i, 1, s, 0)
    j = min(int(theta), w.shape[0] - 2)
    return w[j, 0] + (theta - j) * (w[j + 1, 0] - w[j, 0]), w[j, 1] + (theta - j) * (w[j + 1, 1] - w[j, 1])


@njit
def _derivatives(P: PathRecord, theta):
    """(d p / d theta, d^2 p / d theta^2) at theta, each (north, east)."""
    w = P.waypoints_ne_m
    if P.spline:
        i = _interval(P, theta)
        s, c = theta - i, P.coefficients
        return (_poly(c, i, 0, s, 1), _poly(c, i, 1, s, 1)), (_poly(c, i, 0, s, 2), _poly(c, i, 1, s, 2))
    j = min(int(theta), w.shape[0] - 2)
    return (w[j + 1, 0] - w[j, 0], w[j + 1, 1] - w[j, 1]), (0.0, 0.0)


@njit
def path_point(P: PathRecord, theta, north_m, east_m):
    """The path point at ``theta`` and the crosstrack (6.20) of a position from it.

    Parameters
    ----------
    P : PathRecord
        The path.
    theta : float
        Path parameter.
    north_m, east_m : float
        Position, m, NED.

    Returns
    -------
    point_n_m, point_e_m : float
        The path point, m.
    gamma_p_rad : float
        Path-tangential angle (6.18), rad.
    crosstrack_m : float
        Crosstrack (6.20), m, positive right of travel.
    curvature_1pm : float
        d gamma_p / d arclength, 1/m.
    """
    p0, p1 = path_position(P, theta)
    (a0, a1), (b0, b1) = _derivatives(P, theta)
    gamma = math.atan2(a1, a0)  # (6.18)
    r0, r1 = north_m - p0, east_m - p1
    y_e = -r0 * math.sin(gamma) + r1 * math.cos(gamma)  # (6.20)
    speed = math.hypot(a0, a1)
    return p0, p1, gamma, y_e, (a0 * b1 - a1 * b0) / speed**3


@njit
def _distance2(P: PathRecord, theta, north_m, east_m) -> float:
    p0, p1 = path_position(P, theta)
    return (p0 - north_m) ** 2 + (p1 - east_m) ** 2


@njit
def path_closest_theta(P: PathRecord, north_m, east_m, theta_guess, window) -> float:
    """theta* (6.21): the parameter of the path point nearest to a position.

    A 41-point grid search, refined by Brent's bounded minimisation to 1e-9 in theta
    (``minimize_scalar(method="bounded")``, step for step).

    Parameters
    ----------
    P : PathRecord
        The path.
    north_m, east_m : float
        Position, m, NED.
    theta_guess : float
        Search only within ``window`` of this parameter (the same branch of a curved path);
        NaN: the whole path.
    window : float
        Half-width of the search interval around ``theta_guess``, in theta.

    Returns
    -------
    float
        theta*.
    """
    lo, hi = 0.0, P.theta_max
    if not math.isnan(theta_guess):
        lo, hi = max(0.0, theta_guess - window), min(P.theta_max, theta_guess + window)
    step = (hi - lo) / (GRID_POINTS - 1)
    best_k, best = 0, math.inf
    for k in range(GRID_POINTS):
        t = hi if k == GRID_POINTS - 1 else k * step + lo
        d2 = _distance2(P, t, north_m, east_m)
        if d2 < best:
            best_k, best = k, d2
    ka, kb = max(best_k - 1, 0), min(best_k + 1, GRID_POINTS - 1)
    a = hi if ka == GRID_POINTS - 1 else ka * step + lo
    b = hi if kb == GRID_POINTS - 1 else kb * step + lo
    # scipy.optimize._optimize._minimize_scalar_bounded, maxiter 500
    fulc = a + _GOLDEN_MEAN * (b - a)
    nfc, xf = fulc, fulc
    rat = e = 0.0
    x = xf
    fx = _distance2(P, x, north_m, east_m)
    num = 1
    ffulc = fnfc = fx
    xm = 0.5 * (a + b)
    tol1 = _SQRT_EPS * abs(xf) + THETA_XATOL / 3.0
    tol2 = 2.0 * tol1
    while abs(xf - xm) > (tol2 - 0.5 * (b - a)):
        golden = True
        if abs(e) > tol1:  # a parabolic fit
            golden = False
            r = (xf - nfc) * (fx - ffulc)
            q = (xf - fulc) * (fx - fnfc)
            p = (xf - fulc) * q - (xf - nfc) * r
            q = 2.0 * (q - r)
            if q > 0.0:
                p = -p
            q = abs(q)
            r = e
            e = rat
            if abs(p) < abs(0.5 * q * r) and p > q * (a - xf) and p < q * (b - xf):
                rat = (p + 0.0) / q
                x = xf + rat
                if (x - a) < tol2 or (b - x) < tol2:
                    rat = tol1 * (_sign(xm - xf) + (1.0 if xm - xf == 0 else 0.0))
            else:
                golden = True
        if golden:
            e = a - xf if xf >= xm else b - xf
            rat = _GOLDEN_MEAN * e
        si = _sign(rat) + (1.0 if rat == 0 else 0.0)
        x = xf + si * max(abs(rat), tol1)
        fu = _distance2(P, x, north_m, east_m)
        num += 1
        if fu <= fx:
            if x >= xf:
                a = xf
            else:
                b = xf
            fulc, ffulc = nfc, fnfc
            nfc, fnfc = xf, fx
            xf, fx = x, fu
        else:
            if x < xf:
                a = x
            else:
                b = x
            if fu <= fnfc or nfc == xf:
                fulc, ffulc = nfc, fnfc
                nfc, fnfc = x, fu
            elif fu <= ffulc or fulc == xf or fulc == nfc:  # noqa: SIM109 (compiled)
                fulc, ffulc = x, fu
        xm = 0.5 * (a + b)
        tol1 = _SQRT_EPS * abs(xf) + THETA_XATOL / 3.0
        tol2 = 2.0 * tol1
        if num >= 500:
            break
    return xf


@njit
def _sign(v) -> float:
    return 1.0 if v > 0 else (-1.0 if v < 0 else 0.0)


@dataclass(frozen=True)
class PathPoint:
    """A point of a path and the crosstrack of a position relative to it.

    Attributes
    ----------
    theta : float
        Path parameter (theta = j at waypoint j).
    point_ne : numpy.ndarray, shape (2,)
        The path point, [north, east] m (NED, or the waypoint frame of the curved-path model).
    gamma_p_rad : float
        Path-tangential angle (6.18), rad.
    crosstrack_m : float
        Crosstrack error (6.20), m, positive to the right of travel.
    curvature_1pm : float
        d gamma_p / d arclength, 1/m.
    """

    theta: float
    point_ne: np.ndarray
    gamma_p_rad: float  # path-tangential angle (6.18)
    crosstrack_m: float  # (6.20), positive right of travel
    curvature_1pm: float  # d gamma_p / d arclength


class Path:
    """A polyline or a natural cubic spline through waypoints (6.17), theta = j at waypoint j.

    Parameters
    ----------
    waypoints_ne : array_like, shape (k, 2)
        [north, east] of each waypoint, m; k >= 2.
    kind : {"line", "spline"}, optional
        Straight segments, or a C^2 natural cubic spline.

    Raises
    ------
    ValueError
        For fewer than two waypoints, a wrong shape or an unknown kind.
    """

    def __init__(self, waypoints_ne, kind: str = "line"):
        w = np.asarray(waypoints_ne, float)
        if w.ndim != 2 or w.shape[1] != 2 or len(w) < 2:
            raise ValueError("a path needs at least two [north, east] waypoints")
        if kind not in ("line", "spline"):
            raise ValueError(f"unknown path kind {kind!r}")
        self.waypoints = w
        self.kind = kind
        self.theta_max = float(len(w) - 1)
        coefficients = np.zeros((4, len(w) - 1, 2))
        if kind == "spline":
            coefficients = natural_spline_coefficients(np.ascontiguousarray(w))  # C^2 (6.17)
        self.record = PathRecord(kind == "spline", np.ascontiguousarray(w), coefficients, self.theta_max)

    def position(self, theta: float) -> np.ndarray:
        """The path point at parameter ``theta``.

        Parameters
        ----------
        theta : float
            Path parameter in [0, k - 1].

        Returns
        -------
        numpy.ndarray, shape (2,)
            [north, east], m.
        """
        return np.array(path_position(self.record, float(theta)))

    def closest(self, p_ne, theta_guess: float | None = None, window: float = 0.5) -> PathPoint:
        """theta* (6.21): the path point nearest to ``p_ne``.

        A 41-point grid search refined by a bounded scalar minimisation.

        Parameters
        ----------
        p_ne : array_like, shape (2,)
            Position [north, east], m.
        theta_guess : float or None, optional
            Search only within ``window`` of this parameter, so the solution stays on the same
            branch of a curved path; None: the whole path.
        window : float, optional
            Half-width of the search interval around ``theta_guess``, in theta.

        Returns
        -------
        PathPoint
            The closest point with its tangent angle, crosstrack and curvature.
        """
        p = np.asarray(p_ne, float)
        guess = math.nan if theta_guess is None else float(theta_guess)
        theta = path_closest_theta(self.record, float(p[0]), float(p[1]), guess, float(window))
        return self.at(theta, p)

    def at(self, theta: float, p_ne) -> PathPoint:
        """The path point at ``theta`` and the crosstrack (6.20) of ``p_ne`` from it.

        Parameters
        ----------
        theta : float
            Path parameter.
        p_ne : array_like, shape (2,)
            Position [north, east], m.

        Returns
        -------
        PathPoint
            Point, gamma_p (6.18) in rad, crosstrack in m (positive right of travel) and
            curvature in 1/m.
        """
        p = np.asarray(p_ne, float)
        p0, p1, gamma, y_e, curvature = path_point(self.record, float(theta), float(p[0]), float(p[1]))
        return PathPoint(float(theta), np.array([p0, p1]), gamma, y_e, curvature)


@njit
def curved_waypoints(headings_rad, crosstracks_m, along_track_gain_m, starboard):
    """Waypoints (6.16) from the past, present and future planes, relative to the CO.

    p0 = y_e,p n_p - Lambda t_p, p1 = y_e n, p2 = y_e,f n_f + Lambda t_f, with n the unit
    horizontal normal toward the net and t = Z x n (starboard; negated for port travel).

    Parameters
    ----------
    headings_rad : tuple of float
        Net-normal headings toward the net of the past, present and future planes, rad, NED.
    crosstracks_m : tuple of float
        Each plane's distance minus the desired distance, m.
    along_track_gain_m : float
        Lambda of (6.16), m.
    starboard : bool
        Travelling to starboard.

    Returns
    -------
    numpy.ndarray, shape (3, 2)
        The waypoints [north, east], m, in a north-east frame centred on the CO.
    """
    sign = 1.0 if starboard else -1.0
    pts = np.empty((3, 2))
    for i in range(3):
        n0, n1 = math.cos(headings_rad[i]), math.sin(headings_rad[i])
        t0, t1 = sign * -n1, sign * n0
        y_e, along = crosstracks_m[i], (i - 1) * along_track_gain_m
        pts[i, 0], pts[i, 1] = y_e * n0 + along * t0, y_e * n1 + along * t1
    return pts


@njit
def curved_path_record(headings_rad, crosstracks_m, along_track_gain_m, starboard) -> PathRecord:
    """The curved path of (6.16): the spline through :func:`curved_waypoints`.

    Parameters
    ----------
    headings_rad : tuple of float
        Net-normal headings toward the net of the past, present and future planes, rad, NED.
    crosstracks_m : tuple of float
        Each plane's distance minus the desired distance, m.
    along_track_gain_m : float
        Lambda of (6.16), m.
    starboard : bool
        Travelling to starboard.

    Returns
    -------
    PathRecord
        The spline, m, north-east, centred on the CO.
    """
    w = curved_waypoints(headings_rad, crosstracks_m, along_track_gain_m, starboard)
    return PathRecord(True, w, natural_spline_coefficients(w), 2.0)


def curved_path_from_planes(
    normals_ne: list[np.ndarray], crosstracks_m: list[float], along_track_gain_m: float, direction: str
) -> Path:
    """The curved path (6.16) from the past, present and future planes, relative to the CO
    (:func:`curved_waypoints`).

    Parameters
    ----------
    normals_ne : list of numpy.ndarray, shape (2,)
        Unit horizontal normals toward the net of the past, present and future planes,
        [north, east].
    crosstracks_m : list of float
        Each plane's distance minus the desired distance, m.
    along_track_gain_m : float
        Lambda of (6.16), m.
    direction : {"starboard", "port"}
        Travel direction.

    Returns
    -------
    Path
        A spline through the three waypoints, m, in a north-east frame centred on the CO.
    """
    headings = tuple(math.atan2(float(n[1]), float(n[0])) for n in normals_ne)
    w = curved_waypoints(
        headings, tuple(float(y) for y in crosstracks_m), float(along_track_gain_m), direction == "starboard"
    )
    return Path(w, "spline")
