"""The net's shape from the DVL hits of an inspection, and its deformation.

Inputs (all the vehicle's own): every DVL ping the payload kept -- the four slant ranges,
the measured attitude and depth, and the dead-reckoned horizontal position (the DVL's
velocity over the net, rotated by the measured heading, integrated) -- plus the farm's
**design** outline of the cage (its drawing: circumference, moorings, kink), as a radius
function of azimuth about the design centre.

1. Every valid beam gives a hit point: p = p_dr + R_nb(roll, pitch, yaw) (p_dvl + r_j u_j).
2. The cage centre in the dead-reckoning frame is where the design outline fits the net
   where it is not deformed: a trimmed least-squares fit of the design radius to the hits
   (iteratively, keeping the hits within a shrinking band about the design; a current pushes
   the net in on one side only, the other side stays on the design). The centre may move
   at a constant velocity during each lap (the dead reckoning's drift, fitted with the centre
   from the second half of the iterations, or given).
3. The radius from that centre is binned by azimuth and depth (median per bin): the net's
   surface r(azimuth, depth) over the inspected area.
4. Deformation: the volume inside the measured surface over the inspected depths against the
   design's, ``1 - V_measured / V_design`` (the volume loss of the inspected slab), and where
   the net is pushed in most (azimuth, depth, how far).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from netpen.frames import rotation_from_euler


@dataclass
class NetShape:
    """The measured net surface on an azimuth x depth grid.

    Attributes
    ----------
    azimuth_rad : numpy.ndarray, shape (na,)
        Bin centres, compass azimuth from the cage centre, rad.
    depth_m : numpy.ndarray, shape (nz,)
        Bin centres, m.
    radius_m : numpy.ndarray, shape (nz, na)
        Median hit radius per bin, m (NaN: no hits).
    design_m : numpy.ndarray, shape (nz, na)
        The design radius at the bin centres, m.
    hits : int
        Beam hits used.
    centers : numpy.ndarray, shape (k, 5)
        Per fitted segment (a lap): mid time (s), the cage centre in the dead-reckoning frame
        (north, east; m) and its drift (north, east; m/s) -- the dead reckoning's error.
    at_azimuth_rad, at_depth_m : numpy.ndarray, shape (nz, na)
        Median azimuth and depth of each bin's hits: where its radius was measured (the radius
        changes fast across a bin where the net is pushed in).
    samples : numpy.ndarray, shape (m, 4)
        A subsample of the hits: azimuth (rad), depth (m), radius (m) and flat bin index
        (depth row * na + azimuth column), for comparisons hit by hit.
    """

    azimuth_rad: np.ndarray
    depth_m: np.ndarray
    radius_m: np.ndarray
    design_m: np.ndarray
    hits: int
    centers: np.ndarray
    at_azimuth_rad: np.ndarray | None = None
    at_depth_m: np.ndarray | None = None
    samples: np.ndarray | None = None

    def slab_volume_loss(self) -> float:
        """Volume loss of the inspected slab: 1 - V_measured / V_design over the filled bins' rows.

        Missing azimuth bins of a depth row are filled by periodic linear interpolation; rows with
        fewer than half their bins filled are left out (of both volumes).

        Returns
        -------
        float
            Lost fraction of the design volume of the slab (NaN without data).
        """
        filled = fill_azimuth(self.radius_m)
        rows = np.all(np.isfinite(filled), axis=1)
        if not rows.any():
            return math.nan
        v_meas = np.sum(filled[rows] ** 2)
        v_design = np.sum(self.design_m[rows] ** 2)
        return float(1.0 - v_meas / v_design)

    def pushed_in(self) -> dict:
        """Where the net is pushed in most, from the azimuth-filled surface.

        Returns
        -------
        dict
            ``azimuth_deg`` and ``depth_m`` of the largest inward displacement, ``displacement_m``
            (positive inward), and ``sector_deg``: the azimuth span where the mean displacement
            over depth exceeds a third of its maximum.
        """
        filled = fill_azimuth(self.radius_m)
        disp = self.design_m - filled
        if not np.isfinite(disp).any():
            return {
                "azimuth_deg": math.nan,
                "depth_m": math.nan,
                "displacement_m": math.nan,
                "sector_deg": [],
            }
        iz, ia = np.unravel_index(np.nanargmax(disp), disp.shape)
        col = np.nanmean(disp, axis=0)
        sel = col > np.nanmax(col) / 3
        az = np.degrees(self.azimuth_rad[sel]) % 360
        return {
            "azimuth_deg": float(np.degrees(self.azimuth_rad[ia]) % 360),
            "depth_m": float(self.depth_m[iz]),
            "displacement_m": float(disp[iz, ia]),
            "sector_deg": [float(az.min()), float(az.max())] if len(az) else [],
        }


def fill_azimuth(radius: np.ndarray) -> np.ndarray:
    """Missing azimuth bins of each depth row filled by periodic linear interpolation.

    Parameters
    ----------
    radius : numpy.ndarray, shape (nz, na)
        Radii with NaN where missing.

    Returns
    -------
    numpy.ndarray, shape (nz, na)
        Rows with at least half their bins filled are completed, the others stay NaN.
    """
    out = np.full_like(radius, np.nan)
    na = radius.shape[1]
    idx = np.arange(na)
    for i, row in enumerate(radius):
        ok = np.isfinite(row)
        if ok.sum() < na / 2:
            continue
        out[i] = np.interp(idx, idx[ok], row[ok], period=na)
    return out


def hit_points(
    hits: np.ndarray, beams_b: np.ndarray, p_dvl_b_m, with_times: bool = False, gate_m: float = 0.4
):
    """Beam hit points in the dead-reckoning frame (north, east from the start; depth).

    Parameters
    ----------
    hits : numpy.ndarray, shape (k, 11)
        Rows (t, north_dr, east_dr, depth, roll, pitch, yaw, r1, r2, r3, r4) as the payload keeps
        them (m, rad; NaN ranges for invalid beams).
    beams_b : numpy.ndarray, shape (4, 3)
        Unit beam directions in {b}.
    p_dvl_b_m : array_like, shape (3,)
        DVL position in {b}, m.
    with_times : bool
        Also return the time of each hit.
    gate_m : float
        A beam whose range differs from the median of its ping's valid beams by more than this is
        dropped (a fish or a range jump), and so is a ping with fewer than three valid beams, m.

    Returns
    -------
    points : numpy.ndarray, shape (n, 3)
        Valid hit points, m.
    t_s : numpy.ndarray, shape (n,)
        Their times, s (with ``with_times``).
    """
    hits = np.asarray(hits, float).reshape(-1, 11)
    p_dvl = np.asarray(p_dvl_b_m, float)
    beams = np.asarray(beams_b, float)
    # R_nb for every ping at once (zyx Euler), then every beam's hit
    phi, theta, psi = hits[:, 4], hits[:, 5], hits[:, 6]
    R = np.stack([rotation_from_euler(a, b, c) for a, b, c in zip(phi, theta, psi, strict=True)]).reshape(
        -1, 3, 3
    )
    ranges = hits[:, 7:11]
    local = p_dvl[None, None, :] + ranges[:, :, None] * beams[None, :, :]  # (k, 4, 3) in {b}
    pts = hits[:, None, 1:4] + np.einsum("kij,kbj->kbi", R, local)
    ok = np.isfinite(ranges)
    enough = ok.sum(axis=1) >= 3
    med = np.full(len(ranges), np.nan)
    if enough.any():
        med[enough] = np.nanmedian(np.where(ok[enough], ranges[enough], np.nan), axis=1)
    with np.errstate(invalid="ignore"):
        ok &= (np.abs(ranges - med[:, None]) <= gate_m) & enough[:, None]
    points = pts[ok]
    if with_times:
        return points, np.repeat(hits[:, 0:1], 4, axis=1)[ok]
    return points


def fit_center(
    points: np.ndarray,
    t_s: np.ndarray,
    design_radius: Callable,
    start_ne,
    iterations: int = 14,
    drift_mps=None,
) -> tuple[np.ndarray, np.ndarray, float]:
    """The design outline's centre in the points' frame, fitted to the least deformed hits.

    The dead-reckoned frame drifts slowly (a small bias of the velocity over the net), so the
    centre moves at a constant velocity over the fitted hits (one lap): c(t) = c0 + v (t - t_mid).
    Gauss-Newton on the radial residual |p_i - c(t_i)| - R_design(az_i) over the hits within a
    band about the design that shrinks from 3 m to 0.3 m: a pushed-in side falls out of the band.

    Parameters
    ----------
    points : numpy.ndarray, shape (n, 3)
        Hit points (north, east, depth), m.
    t_s : numpy.ndarray, shape (n,)
        Time of each hit, s.
    design_radius : callable
        ``design_radius(azimuth_rad_array) -> radius_m_array`` of the design outline about its centre.
    start_ne : array_like, shape (2,)
        Starting guess of the centre, m.
    iterations : int
        Gauss-Newton steps.
    drift_mps : array_like, shape (2,), optional
        The drift, when known (e.g. from a position fix); then only the centre is fitted. Within
        one lap a drift and a broad push-in can look alike: the fit needs the undeformed side.

    Returns
    -------
    c0 : numpy.ndarray, shape (2,)
        Centre at ``t_mid`` (north, east), m.
    v : numpy.ndarray, shape (2,)
        The dead reckoning's drift, m/s.
    t_mid : float
        The reference time, s.
    """
    c0 = np.asarray(start_ne, float).copy()
    v = np.zeros(2) if drift_mps is None else np.asarray(drift_mps, float)
    t = np.asarray(t_s, float)
    t_mid = float(0.5 * (t.min() + t.max())) if len(t) else 0.0
    dt = t - t_mid
    xy = points[:, :2]
    for k, band in enumerate(np.geomspace(3.0, 0.3, iterations)):
        d = xy - (c0 + dt[:, None] * v)
        r = np.hypot(d[:, 0], d[:, 1])
        az = np.arctan2(d[:, 1], d[:, 0])
        res = r - design_radius(az)
        keep = (res > -band) & (res < 2.0)  # one-sided: a current pushes a net in, never out
        if keep.sum() < 20:
            break
        u = d[keep] / r[keep, None]  # d r / d c = -u (the design radius varies slowly with az)
        drift = drift_mps is None and k >= iterations // 2  # the centre first, then its drift
        J = -np.hstack([u, u * dt[keep, None]]) if drift else -u
        step, *_ = np.linalg.lstsq(J, -res[keep], rcond=None)
        c0 = c0 + step[:2]
        if drift:
            v = v + step[2:]
    return c0, v, t_mid


def reconstruct(
    hits: np.ndarray,
    beams_b: np.ndarray,
    p_dvl_b_m,
    design_radius: Callable,
    start_ne=None,
    segments_s: list | None = None,
    drifts_mps: list | None = None,
    azimuth_bin_deg: float = 5.0,
    depth_bin_m: float = 1.0,
    min_hits: int = 10,
) -> NetShape:
    """The net surface r(azimuth, depth) from an inspection's DVL hits.

    Parameters
    ----------
    hits : numpy.ndarray, shape (k, 11)
        The payload's pings (:func:`hit_points`).
    beams_b : numpy.ndarray, shape (4, 3)
        Unit beam directions in {b}.
    p_dvl_b_m : array_like, shape (3,)
        DVL position in {b}, m.
    design_radius : callable
        Radius of the design outline about its centre vs azimuth (rad, array in, array out).
    start_ne : array_like, shape (2,), optional
        First guess of the centre in the dead-reckoning frame, m; default the hits' centroid.
    segments_s : list of tuple, optional
        (start, end) times of the laps, s: the centre and its drift are fitted per lap; default
        one segment.
    drifts_mps : list, optional
        Per segment the dead reckoning's drift (shape (2,), m/s) when known, else None: fitted.
    azimuth_bin_deg : float
        Azimuth bin width, deg.
    depth_bin_m : float
        Depth bin height, m.
    min_hits : int
        A bin with fewer hits stays empty (NaN).

    Returns
    -------
    NetShape
        The binned surface and the fitted centre.
    """
    hits = np.asarray(hits, float).reshape(-1, 11)
    pts, t = hit_points(hits, beams_b, p_dvl_b_m, with_times=True)
    guess = pts[:, :2].mean(axis=0) if start_ne is None else np.asarray(start_ne, float)
    spans = segments_s or [(-math.inf, math.inf)]
    d = np.full((len(pts), 2), np.nan)
    centers = []
    drifts = drifts_mps or [None] * len(spans)
    for (t0, t1), drift in zip(spans, drifts, strict=True):
        sel = (t >= t0) & (t < t1)
        if sel.sum() < 50:
            continue
        c0, v, t_mid = fit_center(pts[sel], t[sel], design_radius, guess, drift_mps=drift)
        d[sel] = pts[sel, :2] - (c0 + (t[sel] - t_mid)[:, None] * v)
        centers.append((t_mid, *c0, *v))
        guess = c0 + (t1 - t_mid) * v if math.isfinite(t1) else c0
    ok = np.isfinite(d[:, 0])
    pts, d = pts[ok], d[ok]
    r = np.hypot(d[:, 0], d[:, 1])
    az = np.arctan2(d[:, 1], d[:, 0]) % (2 * math.pi)
    na = int(round(360.0 / azimuth_bin_deg))
    z0 = math.floor(np.min(pts[:, 2]) / depth_bin_m) * depth_bin_m if len(pts) else 0.0
    z1 = math.ceil(np.max(pts[:, 2]) / depth_bin_m) * depth_bin_m if len(pts) else depth_bin_m
    nz = max(1, int(round((z1 - z0) / depth_bin_m)))
    ia = np.minimum((az / (2 * math.pi) * na).astype(int), na - 1)
    iz = np.clip(((pts[:, 2] - z0) / depth_bin_m).astype(int), 0, nz - 1)
    radius = np.full((nz, na), np.nan)
    at_az, at_z = np.full((nz, na), np.nan), np.full((nz, na), np.nan)
    order = np.lexsort((ia, iz))
    key = iz[order] * na + ia[order]
    bounds = np.flatnonzero(np.diff(key)) + 1
    for group in np.split(order, bounds):
        if len(group) >= min_hits:
            k = (iz[group[0]], ia[group[0]])
            radius[k] = float(np.median(r[group]))
            at_az[k] = float(np.median(az[group]))
            at_z[k] = float(np.median(pts[group, 2]))
    az_c = (np.arange(na) + 0.5) * 2 * math.pi / na
    z_c = z0 + (np.arange(nz) + 0.5) * depth_bin_m
    design = np.tile(design_radius(az_c), (nz, 1))
    stride = max(1, len(pts) // 20000)
    samples = np.column_stack([az, pts[:, 2], r, iz * na + ia])[::stride]
    return NetShape(
        az_c, z_c, radius, design, len(pts), np.array(centers).reshape(-1, 5), at_az, at_z, samples
    )
