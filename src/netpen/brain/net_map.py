"""Corner anticipation from many pings: a short-memory map of the net's hits.

One ping of an X-configured DVL on a vertical net hits the net on two vertical
lines, so every plane fit is the chord between them: at a corner the chord
cuts across the vertex, the plane distance overestimates the true one and the
ROV is drawn toward the vertex (SPEC §6). This module keeps the horizontal
positions of the recent hits in a local odometry frame (DVL velocity
integrated with the compass heading) and models the net locally as up to two
lines:

- the *current* line through the hits nearest the ROV;
- the *ahead* line through the recent hits of the leading beams once they
  leave the current line toward the ROV: the next panel of a corner that turns
  in. Two pings of the leading beams give its direction (in effect the range
  rate of the leading beams over the distance travelled).

Inside a convex net the distance to the net is the smaller of the distances to
the two lines, and the heading reference turns to the ahead line's normal as
that becomes the nearer one, so guidance backs off before the vertex instead
of after it. Assumes a near-vertical net (side walls); the memory is short
(``memory_s``) so odometry drift stays small.

The map's law is written once, as compiled functions over the record ``M`` (a float array whose
slots are named by the ``M_*`` and ``PING_*`` constants: the CO in the odometry frame and a ring
of pings) and the parameters :class:`MapParams`: :func:`map_add_ping` (a ping's hits, from
:func:`~netpen.brain.tick.on_dvl`), :func:`map_propagate` (the dead reckoning, each tick) and
:func:`map_nearest` (the two-line model's answer, :func:`~netpen.brain.tick.net_model_inputs`).
The python brain and the compiled engine call the same functions; :class:`NetPointMap` owns one
record.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from netpen._jit import njit
from netpen.frames import rotation_from_euler

# the record: the CO in the odometry frame (north, east, m), the ring's oldest ping and the
# pings kept, then the ring of pings, PING_SIZE slots each
M_NORTH, M_EAST, M_FIRST, M_COUNT = range(4)
M_PINGS = 4
# a ping: its time (s), its hits, and per hit (north, east in the odometry frame, m; 1.0 if a
# leading beam's)
PING_T, PING_HITS = range(2)
PING_HIT = 2  # the first hit's slots; hit j at PING_HIT + 3 j
PING_SIZE = PING_HIT + 3 * 4
MAX_PING_HZ = 50.0  # the ring holds memory_s of pings at this rate; beyond it the oldest ping goes
NEIGHBOURHOOD_M = 0.4  # hits within this of the hit nearest the ROV form the current line, m
DEVIATION_M = 0.03  # leading-beam hits this far inside the current line start an ahead line, m


class MapParams(NamedTuple):
    """What the map's functions read.

    Attributes
    ----------
    on : bool
        The net model is the map (else the functions are not called).
    memory_s : float
        How long a ping's hits are kept, s.
    neighbourhood_m : float
        Hits within this of the hit nearest the ROV form the current line, m.
    deviation_m : float
        Leading-beam hits this far inside the current line start an ahead line, m.
    lead_a, lead_b : int
        The leading beams (:func:`~netpen.brain.navigation.leading_beams`), zero-based.
    """

    on: bool
    memory_s: float
    neighbourhood_m: float
    deviation_m: float
    lead_a: int
    lead_b: int


def map_state(p: MapParams) -> np.ndarray:
    """An empty map: the CO at the origin of a new odometry frame, no hits.

    Parameters
    ----------
    p : MapParams
        The map's parameters (the ring holds ``memory_s`` of pings at ``MAX_PING_HZ``; one ping
        when the map is off).

    Returns
    -------
    numpy.ndarray, shape (M_PINGS + PING_SIZE * capacity,)
        The record; slots named by the ``M_*`` and ``PING_*`` constants.
    """
    capacity = int(math.ceil(p.memory_s * MAX_PING_HZ)) + 1 if p.on else 1
    return np.zeros(M_PINGS + PING_SIZE * capacity)


@njit
def map_propagate(M, u_mps, v_mps, yaw_rad, dt_s) -> None:
    """Dead-reckon the CO with the body velocity over ground (DVL) and the heading.

    Parameters
    ----------
    M : numpy.ndarray
        The map, written in place.
    u_mps, v_mps : float
        Velocity over ground at the CO, m/s, body frame {b}.
    yaw_rad : float
        Heading, rad, NED.
    dt_s : float
        Time step, s.
    """
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    M[M_NORTH] = M[M_NORTH] + dt_s * (c * u_mps - s * v_mps)
    M[M_EAST] = M[M_EAST] + dt_s * (s * u_mps + c * v_mps)


@njit
def _row(M, i) -> int:
    """The first slot of the ``i``-th ping kept (0: the oldest)."""
    capacity = (M.shape[0] - M_PINGS) // PING_SIZE
    return M_PINGS + PING_SIZE * ((int(M[M_FIRST]) + i) % capacity)


@njit
def map_add_ping(M, p: MapParams, t_s, points_d, valid, p_dvl_b_m, roll_rad, pitch_rad, yaw_rad) -> None:
    """Keep one ping's valid hits, placed horizontally in the odometry frame; drop the pings older
    than ``memory_s`` (and the oldest when the ring is full).

    Parameters
    ----------
    M : numpy.ndarray
        The map, written in place.
    p : MapParams
        The map's parameters.
    t_s : float
        Time of the ping, s.
    points_d : numpy.ndarray, shape (4, 3)
        The beams' hits, m, {d} (aligned with {b}), relative to the DVL.
    valid : numpy.ndarray of bool, shape (4,)
        Beam validity.
    p_dvl_b_m : tuple of float
        DVL position relative to the CO, m, {b}.
    roll_rad, pitch_rad, yaw_rad : float
        Attitude at the ping, rad ({b} relative to NED).
    """
    R = rotation_from_euler(roll_rad, pitch_rad, yaw_rad)
    capacity = (M.shape[0] - M_PINGS) // PING_SIZE
    if M[M_COUNT] == capacity:
        M[M_FIRST], M[M_COUNT] = (M[M_FIRST] + 1) % capacity, M[M_COUNT] - 1
    row = _row(M, int(M[M_COUNT]))
    k = 0
    for j in range(4):
        if not valid[j]:
            continue
        x, y, z = points_d[j, 0] + p_dvl_b_m[0], points_d[j, 1] + p_dvl_b_m[1], points_d[j, 2] + p_dvl_b_m[2]
        h = row + PING_HIT + 3 * k
        M[h] = M[M_NORTH] + (x * R[0, 0] + y * R[0, 1] + z * R[0, 2])
        M[h + 1] = M[M_EAST] + (x * R[1, 0] + y * R[1, 1] + z * R[1, 2])
        M[h + 2] = 1.0 if j == p.lead_a or j == p.lead_b else 0.0
        k += 1
    M[row + PING_T], M[row + PING_HITS] = t_s, k
    M[M_COUNT] += 1
    while M[M_COUNT] > 0 and M[_row(M, 0) + PING_T] < t_s - p.memory_s:
        M[M_FIRST], M[M_COUNT] = (M[M_FIRST] + 1) % capacity, M[M_COUNT] - 1


@njit
def fit_line(points, n, toward_n, toward_e) -> tuple[bool, float, float, float, float]:
    """The line through the first ``n`` points (their centre, the direction of least spread as
    its normal), the normal turned from ``toward`` to the line.

    Parameters
    ----------
    points : numpy.ndarray, shape (>= n, 2)
        [north, east] of the points, m, odometry frame.
    n : int
        How many to fit.
    toward_n, toward_e : float
        The point the normal points away from (the ROV's CO), m.

    Returns
    -------
    ok : bool
        Whether there were two points at least spread over 1 mm.
    north_m, east_m : float
        A point on the line (the centre), m.
    normal_n, normal_e : float
        The unit normal pointing from ``toward`` to the line.
    """
    if n < 2:
        return False, 0.0, 0.0, 0.0, 0.0
    lo_n = hi_n = points[0, 0]
    lo_e = hi_e = points[0, 1]
    sum_n = sum_e = 0.0
    for i in range(n):
        lo_n, hi_n = min(lo_n, points[i, 0]), max(hi_n, points[i, 0])
        lo_e, hi_e = min(lo_e, points[i, 1]), max(hi_e, points[i, 1])
        sum_n += points[i, 0]
        sum_e += points[i, 1]
    if max(hi_n - lo_n, hi_e - lo_e) < 1e-3:
        return False, 0.0, 0.0, 0.0, 0.0
    c_n, c_e = sum_n / n, sum_e / n
    centred = np.empty((n, 2))
    for i in range(n):
        centred[i, 0], centred[i, 1] = points[i, 0] - c_n, points[i, 1] - c_e
    _, _, vt = np.linalg.svd(centred, full_matrices=False)
    normal_n, normal_e = vt[1, 0], vt[1, 1]
    if (c_n - toward_n) * normal_n + (c_e - toward_e) * normal_e < 0:
        normal_n, normal_e = -normal_n, -normal_e
    return True, c_n, c_e, normal_n, normal_e


@njit
def map_current_line(M, p: MapParams) -> tuple[bool, float, float, float, float]:
    """The line through the hits within ``neighbourhood_m`` of the hit nearest the ROV.

    Parameters
    ----------
    M : numpy.ndarray
        The map.
    p : MapParams
        The map's parameters.

    Returns
    -------
    tuple
        :func:`fit_line`'s answer (``ok`` False without enough spread-out hits).
    """
    total = 0
    for i in range(int(M[M_COUNT])):
        total += int(M[_row(M, i) + PING_HITS])
    pts = np.empty((total, 2))
    k = 0
    for i in range(int(M[M_COUNT])):
        row = _row(M, i)
        for j in range(int(M[row + PING_HITS])):
            pts[k, 0], pts[k, 1] = M[row + PING_HIT + 3 * j], M[row + PING_HIT + 3 * j + 1]
            k += 1
    if total == 0:
        return False, 0.0, 0.0, 0.0, 0.0
    pn, pe = M[M_NORTH], M[M_EAST]
    nearest, best = 0, math.inf
    for i in range(total):
        r = math.hypot(pts[i, 0] - pn, pts[i, 1] - pe)
        if r < best:
            nearest, best = i, r
    qn, qe = pts[nearest, 0], pts[nearest, 1]
    n = 0
    for i in range(total):
        if math.hypot(pts[i, 0] - qn, pts[i, 1] - qe) <= p.neighbourhood_m:
            pts[n, 0], pts[n, 1] = pts[i, 0], pts[i, 1]
            n += 1
    return fit_line(pts, n, pn, pe)


@njit
def map_ahead_line(
    M, p: MapParams, point_n, point_e, normal_n, normal_e
) -> tuple[bool, float, float, float, float]:
    """The line through the newest leading-beam hits that lie inside the current line.

    Parameters
    ----------
    M : numpy.ndarray
        The map.
    p : MapParams
        The map's parameters.
    point_n, point_e, normal_n, normal_e : float
        The current line (:func:`map_current_line`): a point on it, m, and its unit normal.

    Returns
    -------
    tuple
        :func:`fit_line`'s answer: the ahead line (the next panel of a corner that turns in);
        ``ok`` False unless at least two consecutive newest pings put all their leading hits
        more than ``deviation_m`` inside the current line.
    """
    count = int(M[M_COUNT])
    pts = np.empty((2 * count, 2))
    n = pings = 0
    for i in range(count - 1, -1, -1):  # newest first
        row = _row(M, i)
        start, inside, leads = n, True, 0
        for j in range(int(M[row + PING_HITS])):
            h = row + PING_HIT + 3 * j
            if M[h + 2] == 0:
                continue
            leads += 1
            dev = (point_n - M[h]) * normal_n + (point_e - M[h + 1]) * normal_e  # > 0: nearer the ROV
            inside = inside and dev > p.deviation_m
            pts[n, 0], pts[n, 1] = M[h], M[h + 1]
            n += 1
        if leads == 0 or not inside:
            n = start
            break
        pings += 1
    if pings < 2:
        return False, 0.0, 0.0, 0.0, 0.0
    return fit_line(pts, n, M[M_NORTH], M[M_EAST])


@njit
def map_nearest(M, p: MapParams) -> tuple[float, float]:
    """The two-line net model's answer: the nearer line's distance and its normal's heading.

    Parameters
    ----------
    M : numpy.ndarray
        The map.
    p : MapParams
        The map's parameters.

    Returns
    -------
    distance_m : float
        Horizontal distance from the CO to the nearer line along its normal, m (NaN without a
        current line).
    heading_rad : float
        The heading of its normal toward the net, rad (odometry frame, aligned with NED; NaN
        without a current line).
    """
    ok, cn, ce, nn, ne = map_current_line(M, p)
    if not ok:
        return math.nan, math.nan
    pn, pe = M[M_NORTH], M[M_EAST]
    d_cur = (cn - pn) * nn + (ce - pe) * ne
    ahead, an, ae, a_nn, a_ne = map_ahead_line(M, p, cn, ce, nn, ne)
    if ahead:
        d_ahead = (an - pn) * a_nn + (ae - pe) * a_ne
        if d_ahead < d_cur:
            return d_ahead, math.atan2(a_ne, a_nn)
    return d_cur, math.atan2(ne, nn)


class NetPointMap:
    """A short-memory map of the net's hits and its one- or two-line net model: the owner of one
    record ``M`` for the compiled functions.

    Parameters
    ----------
    params : MapParams
        The map's parameters.
    """

    def __init__(self, params: MapParams):
        self.params = params
        self.reset()

    def reset(self) -> None:
        """Put the CO at the origin of a new odometry frame and forget every hit."""
        self.M = map_state(self.params)

    def nearest(self) -> tuple[float, float]:
        """:func:`map_nearest` of this map.

        Returns
        -------
        tuple of float
            The nearer line's distance, m, and its normal's heading, rad; NaN without a line.
        """
        d, psi = map_nearest(self.M, self.params)
        return float(d), float(psi)
