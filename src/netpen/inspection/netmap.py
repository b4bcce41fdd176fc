"""The net-fixed chart and the findings on it, from what the vehicle knows.

Chart
-----
Net coordinates are (arc_m, depth_m): arc length along the net's horizontal outline and
depth. The vehicle measures arc length by **odometry along the net**: the DVL's velocity
over the net, projected on the net's tangent (perpendicular to the estimated net normal
heading psi_n), integrated; the vehicle follows at the distance d inside the net, where its
own path is shorter than the net by d per radian of turn, so the net's arc grows by

    ds_net = ds_path + d dpsi_n

(exact for an offset curve; at a mooring kink the vehicle turns on the spot while the net's
arc does not grow). **Lap closure** fixes the datum and the scale: on a closed convex net
the normal heading winds once per perimeter P, psi_n = theta_b + 2 pi s_net / P on average
over a lap (the scallops between moorings average out), so a least-squares fit of the
unwrapped heading against s_net over every lap gives P and, per depth band b, the offset
theta_b. The arc of a point at odometry s is then theta_b P / (2 pi) + s (mod P): measured
from the point whose net normal points north, clockwise seen from above -- for a cage with
its first mooring due north, the world's own convention. No position fix is needed.

Findings
--------
Every detection of every frame is placed on the chart (the frame's odometry plus the
detection's offset on the net through the camera model), then detections of the same hole in
several frames are merged: a detection joins a cluster when their centres agree (half the
smaller size plus a gate), and a cluster is a finding when it was seen in enough of the frames
that had its place in view -- three, or two that agree (confident, the same size, compact). Fish
move: what one fakes is rarely faked again at the same place, with the same size, in the next
frame. A finding's place and size are those of its frames' views (per frame the union of its
pieces: a rope across a hole splits it), the size the median over frames.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class Chart:
    """The net-fixed chart: odometry to arc, per depth band, through anchors.

    Between a band's anchors the arc is interpolated linearly in odometry; beyond the first and
    last it is extrapolated with ``scale`` (net arc per metre of odometry).

    Attributes
    ----------
    perimeter_m : float
        Perimeter P of the net, m (inf for an open net: no closure).
    anchors : dict
        Band (1-based) to a pair of arrays (odometry s_net_m, unwrapped arc m), s increasing.
    scale : float
        Net arc per metre of odometry (the lap closure's P over the odometry's).
    """

    perimeter_m: float
    anchors: dict
    scale: float = 1.0

    def arc_m(self, s_net_m: float, band: int, wrap: bool = True) -> float:
        """Net arc coordinate of odometry ``s_net_m`` in ``band``.

        Parameters
        ----------
        s_net_m : float
            Odometry along the net, m.
        band : int
            1-based depth band (a band without anchors uses the nearest band's).
        wrap : bool
            Wrap into [0, perimeter) on a closed net; False: unwrapped (a lap later is P more).

        Returns
        -------
        float
            Arc coordinate, m.
        """
        if not self.anchors:
            return float(s_net_m)
        if band not in self.anchors:
            band = min(self.anchors, key=lambda b: abs(b - band))
        s_a, a_a = self.anchors[band]
        if s_net_m <= s_a[0]:
            a = a_a[0] + (s_net_m - s_a[0]) * self.scale
        elif s_net_m >= s_a[-1]:
            a = a_a[-1] + (s_net_m - s_a[-1]) * self.scale
        else:
            a = float(np.interp(s_net_m, s_a, a_a))
        return float(a % self.perimeter_m) if wrap and math.isfinite(self.perimeter_m) else float(a)


def _crossings(s: np.ndarray, psi: np.ndarray, level: float) -> np.ndarray:
    """Odometry where the heading crosses ``level`` (linear interpolation between samples)."""
    above = psi >= level
    k = np.flatnonzero(above[1:] != above[:-1])
    if not len(k):
        return k.astype(float)
    f = (level - psi[k]) / (psi[k + 1] - psi[k])
    return s[k] + f * (s[k + 1] - s[k])


def fit_chart(
    s_net_m: np.ndarray,
    psi_unwrapped_rad: np.ndarray,
    band: np.ndarray,
    perimeter_m: float | None = None,
    landmarks: tuple[np.ndarray, np.ndarray] | None = None,
) -> Chart:
    """Lap closure: the chart from the winding of the net normal against the odometry.

    1. Least squares of psi = theta_b + (2 pi / P_odo) s over all samples, one offset per band:
       the perimeter in odometry units and each band's datum. With a known (design)
       ``perimeter_m`` the odometry is scaled by perimeter_m / P_odo.
    2. With ``landmarks`` -- net normal headings at known arcs, e.g. the mooring points, where
       the outline kinks and the heading sweeps fast -- every crossing of a landmark heading (any
       lap) is an anchor (odometry, arc); a band with two or more anchors is interpolated
       between them, which also takes out the odometry's drift within the lap; a band with one
       takes its datum from it (on a polygonal cage the heading alone puts the datum up to half
       a side's worth of heading off, measured 0.5 m over a 15 m start).

    Parameters
    ----------
    s_net_m : numpy.ndarray, shape (k,)
        Odometry along the net, m.
    psi_unwrapped_rad : numpy.ndarray, shape (k,)
        Net normal heading, unwrapped (continuous), rad.
    band : numpy.ndarray of int, shape (k,)
        1-based depth band of each sample.
    perimeter_m : float, optional
        The net's known perimeter, m; None: the lap closure's estimate.
    landmarks : tuple of numpy.ndarray, optional
        (headings rad, arcs m) of the landmarks, one each per landmark.

    Less than a lap of heading: no closure, so the odometry is taken at face value (scale 1),
    the datum from the heading and the known perimeter if there is one, else the odometry alone.

    Returns
    -------
    Chart
        The chart; for an open net (or less than a lap without a known perimeter) the odometry
        itself.
    """
    s = np.asarray(s_net_m, float)
    psi = np.asarray(psi_unwrapped_rad, float)
    band = np.asarray(band, int)
    ok = np.isfinite(s) & np.isfinite(psi)
    s, psi, band = s[ok], psi[ok], band[ok]
    bands = sorted(set(band.tolist()))
    if len(s) < 3 or not bands:
        return Chart(math.inf, {})
    A = np.zeros((len(s), len(bands) + 1))
    for i, b in enumerate(bands):
        A[band == b, i] = 1.0
    A[:, -1] = s
    coef, *_ = np.linalg.lstsq(A, psi, rcond=None)
    slope = float(coef[-1])
    closed = float(np.ptp(psi)) >= 2 * math.pi  # at least one lap: the winding gives the scale
    if not closed and perimeter_m:
        # less than a lap: the odometry at face value, the datum from the heading
        slope = math.copysign(2 * math.pi / perimeter_m, slope if slope else 1.0)
        coef = np.array([float(np.mean(psi[band == b] - slope * s[band == b])) for b in bands] + [slope])
    elif not closed or abs(slope) < 2 * math.pi / 1e4:  # an open net, or no lap and no perimeter
        return Chart(
            math.inf, {b: (np.array([s[band == b].min()]), np.array([s[band == b].min()])) for b in bands}
        )
    p_odo = 2 * math.pi / abs(slope)
    P = float(perimeter_m) if perimeter_m else p_odo
    scale = P / p_odo
    anchors = {}
    for i, b in enumerate(bands):
        sb, pb = s[band == b], psi[band == b]
        lo, hi = float(sb.min()), float(sb.max())
        # the regression's datum: arc = P (theta_b + slope s) / (2 pi)
        line = np.array([lo, hi]), P * (coef[i] + slope * np.array([lo, hi])) / (2 * math.pi)
        anchors[b] = line
        if landmarks is None:
            continue
        pts = []
        for h, a in zip(*landmarks, strict=True):
            m_lo = math.ceil((pb.min() - h) / (2 * math.pi))
            m_hi = math.floor((pb.max() - h) / (2 * math.pi))
            for m in range(m_lo, m_hi + 1):
                cross = _crossings(sb, pb, h + 2 * math.pi * m)
                if len(cross):
                    s_c = float(np.median(cross))
                    # which lap: the regression's arc at that odometry, rounded to the landmark
                    a_line = P * (coef[i] + slope * s_c) / (2 * math.pi)
                    pts.append((s_c, a + P * round((a_line - a) / P)))
        if len(pts) >= 2:
            pts.sort()
            anchors[b] = (np.array([q[0] for q in pts]), np.array([q[1] for q in pts]))
        elif len(pts) == 1:  # one landmark crossed: it sets the datum, the line keeps its scale
            s_c, a_c = pts[0]
            shift = a_c - (line[1][0] + (s_c - lo) * (line[1][1] - line[1][0]) / max(hi - lo, 1e-9))
            anchors[b] = (line[0], line[1] + shift)
    return Chart(P, anchors, scale)


@dataclass(frozen=True)
class Sighting:
    """One detection in one frame, in the frame's odometry.

    Attributes
    ----------
    frame : int
        Frame number.
    band : int
        Depth band of the frame (1-based).
    s_net_m : float
        Odometry along the net at the frame, m.
    along_m : float
        Offset on the net from the frame's odometry point, along the net (toward growing arc), m.
    depth_m : float
        Depth of the detection's centre, m.
    width_m, height_m : float
        Extent along the net and in depth, m.
    confidence : float
        The detector's confidence in [0, 1].
    elongation : float
        The detection's elongation (longer over shorter axis on the net).
    """

    frame: int
    band: int
    s_net_m: float
    along_m: float
    depth_m: float
    width_m: float
    height_m: float
    confidence: float
    elongation: float = math.nan


@dataclass(frozen=True)
class Footprint:
    """The part of the net a frame saw (usable for detection), in odometry terms.

    Attributes
    ----------
    frame, band : int
        Frame number and depth band.
    s_net_m : float
        Odometry along the net at the frame, m.
    along_lo_m, along_hi_m : float
        Extent along the net relative to ``s_net_m``, m.
    depth_lo_m, depth_hi_m : float
        Extent in depth, m.
    """

    frame: int
    band: int
    s_net_m: float
    along_lo_m: float
    along_hi_m: float
    depth_lo_m: float
    depth_hi_m: float


@dataclass(frozen=True)
class MergeParams:
    """How detections of several frames become one finding.

    Attributes
    ----------
    gate_along_m, gate_depth_m : float
        Added to half the larger size when deciding that two detections are the same hole, m.
    min_sightings : int
        A finding needs at least this many frames that detected it.
    min_seen_fraction : float
        ... and at least this fraction of the frames that had its place in view.
    min_confidence : float
        Detections below this confidence are not used.
    min_mean_confidence : float
        A finding needs at least this mean confidence over its detections.
    pair_confidence, pair_size_ratio, pair_max_elongation : float
        Fewer than ``min_sightings`` (but two or more) frames suffice when they agree: every
        detection at least ``pair_confidence``, widths and heights within ``pair_size_ratio`` of
        each other and no elongation above ``pair_max_elongation`` -- a hole looks the same from
        neighbouring frames, two fish rarely do.
    edge_m : float
        A frame counts as having seen a place only this far inside its footprint, m.
    """

    gate_along_m: float = 0.3
    gate_depth_m: float = 0.2
    min_sightings: int = 3
    min_seen_fraction: float = 0.25
    min_confidence: float = 0.3
    min_mean_confidence: float = 0.5
    pair_confidence: float = 0.6
    pair_size_ratio: float = 1.25
    pair_max_elongation: float = 2.0
    edge_m: float = 0.0


@dataclass
class NetFinding:
    """A finding on the net-fixed chart, merged over frames.

    Attributes
    ----------
    arc_m, depth_m : float
        Net coordinates of the centre, m.
    width_m, height_m : float
        Extent along the net and in depth (median over the sightings), m.
    confidence : float
        Mean detector confidence times the fraction of views that saw it, in [0, 1].
    sightings : int
        Frames that detected it.
    views : int
        Frames that had its place in view.
    best_frame : int
        The frame of the most confident detection.
    t_s : float
        Time of the best frame, s.
    thumbnail : numpy.ndarray or None
        A crop of the best frame around the detection (uint8), for the report; after a confirming
        look, of the look's best frame.
    confirmed : bool or None
        The verdict of a reaction's confirming look at it; None: not looked at.
    look : int
        The payload's id of the finding looked at (-1: none).
    look_frame : int
        The look's best frame (-1: none), ...
    look_t_s : float
        ... taken at this time, s.
    """

    arc_m: float
    depth_m: float
    width_m: float
    height_m: float
    confidence: float
    sightings: int
    views: int
    best_frame: int
    t_s: float = math.nan
    thumbnail: np.ndarray | None = field(default=None, repr=False)
    confirmed: bool | None = None
    look: int = -1
    look_frame: int = -1
    look_t_s: float = math.nan

    def as_dict(self) -> dict:
        """The finding as plain numbers (findings.json/CSV; no thumbnail).

        Returns
        -------
        dict
            Every attribute but the thumbnail, floats rounded to mm.
        """
        return {
            "arc_m": round(self.arc_m, 3),
            "depth_m": round(self.depth_m, 3),
            "width_m": round(self.width_m, 3),
            "height_m": round(self.height_m, 3),
            "confidence": round(self.confidence, 3),
            "sightings": self.sightings,
            "views": self.views,
            "best_frame": self.best_frame,
            "t_s": round(self.t_s, 2),
            "confirmed": self.confirmed,
            "look_frame": self.look_frame,
            "look_t_s": round(self.look_t_s, 2),
        }


def _arc_diff(a: float, b: float, period: float) -> float:
    d = a - b
    if math.isfinite(period):
        d = (d + 0.5 * period) % period - 0.5 * period
    return d


def _agree(members: list[Sighting], p: MergeParams) -> bool:
    """Whether two detections of a cluster, in different frames, look like one hole: both
    confident, the same size, compact (a fish passing by may have joined the cluster too)."""

    def looks_alike(a: Sighting, b: Sighting) -> bool:
        return (
            a.frame != b.frame
            and min(a.confidence, b.confidence) >= p.pair_confidence
            and max(a.width_m, b.width_m) <= p.pair_size_ratio * min(a.width_m, b.width_m)
            and max(a.height_m, b.height_m) <= p.pair_size_ratio * min(a.height_m, b.height_m)
            and not (a.elongation > p.pair_max_elongation or b.elongation > p.pair_max_elongation)
        )

    return any(looks_alike(a, b) for i, a in enumerate(members) for b in members[i + 1 :])


def _extent(members: list[Sighting], arc0: float, chart: Chart) -> tuple[float, float, float, float]:
    """A cluster's centre and size from its frames: per frame, the union of its detections (a
    rope across a hole, or a fish in front of it, splits one opening into pieces); the centre is
    the confidence-weighted mean of the frames' union centres, the size their median (a frame whose
    view was widened or cut short is one of several)."""
    P = chart.perimeter_m
    frames: dict[int, list] = {}
    for m in members:
        da = _arc_diff(chart.arc_m(m.s_net_m + m.along_m, m.band), arc0, P)
        frames.setdefault(m.frame, []).append((da, m))
    boxes = []  # (weight, along lo, along hi, depth lo, depth hi), along relative to arc0
    for ms in frames.values():
        boxes.append(
            (
                max(m.confidence for _, m in ms),
                min(da - 0.5 * m.width_m for da, m in ms),
                max(da + 0.5 * m.width_m for da, m in ms),
                min(m.depth_m - 0.5 * m.height_m for _, m in ms),
                max(m.depth_m + 0.5 * m.height_m for _, m in ms),
            )
        )
    b = np.array(boxes)
    w = b[:, 0] / b[:, 0].sum()
    arc = arc0 + float(w @ (0.5 * (b[:, 1] + b[:, 2])))
    if math.isfinite(P):
        arc %= P
    depth = float(w @ (0.5 * (b[:, 3] + b[:, 4])))
    return arc, depth, float(np.median(b[:, 2] - b[:, 1])), float(np.median(b[:, 4] - b[:, 3]))


def merge_sightings(
    sightings: list[Sighting],
    footprints: list[Footprint],
    chart: Chart,
    params: MergeParams | None = None,
    frame_times_s: dict | None = None,
    thumbnails: dict | None = None,
) -> list[NetFinding]:
    """Place every detection on the chart and merge the detections of one hole.

    Greedy clustering, most confident detection first: a detection joins the nearest cluster
    whose centre is within half the smaller of its and the cluster's first detection's size plus
    the gate (along and in depth), else it starts one; while clustering the centre is the
    confidence-weighted mean of the detections. A finding's centre and size come from its frames:
    per frame the union of its detections, then the frames' weighted mean centre and median size.

    Parameters
    ----------
    sightings : list of Sighting
        Every detection.
    footprints : list of Footprint
        What each frame saw.
    chart : Chart
        The net-fixed chart (:func:`fit_chart`).
    params : MergeParams, optional
        Merging rules; default ``MergeParams()``.
    frame_times_s : dict, optional
        Frame number to time, s.
    thumbnails : dict, optional
        Index in ``sightings`` to a crop of its frame (uint8), kept for the best detection.

    Returns
    -------
    list of NetFinding
        The findings, most confident first.
    """
    p = params or MergeParams()
    P = chart.perimeter_m
    used = [(i, s) for i, s in enumerate(sightings) if s.confidence >= p.min_confidence]
    used.sort(key=lambda x: -x[1].confidence)
    clusters: list[dict] = []
    for i, s in used:
        a = chart.arc_m(s.s_net_m + s.along_m, s.band)
        best, best_d = None, math.inf
        for c in clusters:
            da = abs(_arc_diff(a, c["arc"], P))
            dz = abs(s.depth_m - c["depth"])
            # half the smaller size: a detection widened by a fish beside a hole, or a large
            # spurious one, must not take in everything around it
            if da <= 0.5 * min(s.width_m, c["w"]) + p.gate_along_m and dz <= (
                0.5 * min(s.height_m, c["h"]) + p.gate_depth_m
            ):
                dist = math.hypot(da, dz)
                if dist < best_d:
                    best, best_d = c, dist
        if best is None:
            clusters.append({"arc": a, "depth": s.depth_m, "w": s.width_m, "h": s.height_m, "members": [i],
                             "wsum": s.confidence, "best": i})  # fmt: skip
        else:
            wsum = best["wsum"] + s.confidence
            best["arc"] = best["arc"] + _arc_diff(a, best["arc"], P) * s.confidence / wsum
            if math.isfinite(P):
                best["arc"] %= P
            best["depth"] += (s.depth_m - best["depth"]) * s.confidence / wsum
            best["wsum"] = wsum
            best["members"].append(i)
    # where each frame looked, on the chart
    views = [
        (
            chart.arc_m(f.s_net_m, f.band),
            f.along_lo_m + p.edge_m,
            f.along_hi_m - p.edge_m,
            f.depth_lo_m + p.edge_m,
            f.depth_hi_m - p.edge_m,
        )
        for f in footprints
    ]
    findings = []
    for c in clusters:
        members = [sightings[i] for i in c["members"]]
        frames = {m.frame for m in members}
        n_views = sum(
            1
            for a0, lo, hi, zlo, zhi in views
            if lo <= _arc_diff(c["arc"], a0, P) <= hi and zlo <= c["depth"] <= zhi
        )
        if len(frames) < 2 or n_views < 2:
            continue  # seen once, or at the edge of every frame that saw it
        if len(frames) < p.min_sightings and not _agree(members, p):
            continue  # few sightings that do not look like one hole
        seen = min(1.0, len(frames) / n_views)
        if seen < p.min_seen_fraction:
            continue
        best = sightings[c["best"]]
        mean_conf = float(np.mean([m.confidence for m in members]))
        if mean_conf < p.min_mean_confidence:
            continue
        conf = mean_conf * seen
        arc, depth, width, height = _extent(members, c["arc"], chart)
        findings.append(
            NetFinding(
                arc,
                depth,
                width,
                height,
                conf,
                len(frames),
                n_views,
                best.frame,
                (frame_times_s or {}).get(best.frame, math.nan),
                (thumbnails or {}).get(c["best"]),
            )
        )
    findings.sort(key=lambda f: -f.confidence)
    return findings
