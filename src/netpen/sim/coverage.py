"""Inspection coverage: which part of the net's side wall the camera saw at a useful range.

Ground truth (the world's net and the logged true poses); it never feeds the
brain. The camera looks along the body x axis with a rectangular field of
view; every ``every``-th log row casts a grid of rays through it, keeps hits
within the camera's useful range, and marks the footprint they span on a map
of the side wall unrolled as (azimuth about the cage centre) x (depth).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from netpen.brain.mission_camera import CameraConfig
from netpen.frames import rotation_from_euler
from netpen.world.nets import Net


@dataclass
class CoverageMap:
    """Which cells of the side wall, unrolled as depth x azimuth about the centre, the camera saw.

    Parameters
    ----------
    seen : numpy.ndarray of bool, shape (n_depth, n_azimuth)
        True where the cell was seen at a useful range.
    azimuth_edges_deg : numpy.ndarray, shape (n_azimuth + 1,)
        Cell edges in azimuth about the net centre, compass degrees from north, clockwise.
    depth_edges_m : numpy.ndarray, shape (n_depth + 1,)
        Cell edges in depth, m (down).
    cell_area_m2 : numpy.ndarray, shape (n_depth, n_azimuth)
        Area of each cell on the wall, m^2.
    """

    seen: np.ndarray  # (n_depth, n_azimuth) bool
    azimuth_edges_deg: np.ndarray
    depth_edges_m: np.ndarray
    cell_area_m2: np.ndarray  # (n_depth, n_azimuth)

    @property
    def fraction(self) -> float:
        """Seen share of the mapped wall, by area (0 to 1)."""
        return float(np.sum(self.cell_area_m2[self.seen]) / np.sum(self.cell_area_m2))

    def unseen_patches(self, limit: int = 20, max_parts: int = 8) -> list[dict]:
        """The connected unseen regions of the wall, largest first.

        Cells are connected through their sides; the azimuth axis is a ring, so a region
        that crosses north (0/360 deg) is one region. Each region is reported by the cells
        that are unseen, not by a box round them: its area is the sum of its unseen cells,
        its azimuth extent is the shortest arc that holds its columns (a region across north
        reads e.g. 350..10 deg) and ``unseen_share`` says how much of its depth x azimuth
        extent is unseen (1.0: the extent is all unseen).

        Parameters
        ----------
        limit : int
            Report at most this many regions.
        max_parts : int
            List at most this many of a region's parts.

        Returns
        -------
        list of dict
            ``area_m2``; ``depth_m`` as [top, bottom]; ``azimuth_deg`` as [start, end],
            clockwise from start to end, with ``start > end`` when the region crosses north
            and [0, 360] for a ring all round the net; ``azimuth_span_deg``; ``crosses_north``;
            ``unseen_share``; ``parts``, the region as rectangles of unseen cells only (each
            with ``area_m2``, ``depth_m``, ``azimuth_deg``), largest first.
        """
        labels = self._ring_labels(~self.seen)
        patches = []
        for r in np.unique(labels[labels > 0]):
            mask = labels == r
            rows = np.flatnonzero(mask.any(axis=1))
            first, n_cols = _shortest_arc(mask.any(axis=0))
            box_cols = (first + np.arange(n_cols)) % mask.shape[1]
            box = np.ix_(np.arange(rows.min(), rows.max() + 1), box_cols)
            area = float(self.cell_area_m2[mask].sum())
            az = self.azimuth_edges_deg
            full = n_cols == mask.shape[1]
            start = float(az[first]) if not full else float(az[0])
            end = first + n_cols  # an edge index; past the last column it wraps round north
            stop = float(az[end if end <= mask.shape[1] else end - mask.shape[1]])
            patches.append(
                {
                    "area_m2": round(area, 3),
                    "depth_m": [
                        round(float(self.depth_edges_m[rows.min()]), 2),
                        round(float(self.depth_edges_m[rows.max() + 1]), 2),
                    ],
                    "azimuth_deg": [round(start, 1), round(stop, 1)],
                    "azimuth_span_deg": round(float(np.sum(np.diff(az)[box_cols])), 1),
                    "crosses_north": bool(not full and end > mask.shape[1]),
                    "unseen_share": round(area / float(self.cell_area_m2[box].sum()), 3),
                    "parts": self._parts(mask)[:max_parts],
                }
            )
        return sorted(patches, key=lambda p: -p["area_m2"])[:limit]

    def _parts(self, mask: np.ndarray) -> list[dict]:
        """A region's unseen cells as rectangles of unseen cells only, largest first.

        Each depth row's unseen columns split into arcs; an arc that runs on unchanged in
        the next rows grows into one rectangle. Together the parts are exactly the region.
        """
        n = mask.shape[1]
        az, z = self.azimuth_edges_deg, self.depth_edges_m
        open_: dict[tuple[int, int], int] = {}  # (first column, n columns) -> first row
        done: list[tuple[int, int, int, int]] = []
        for r in range(mask.shape[0] + 1):
            arcs = set(_row_arcs(mask[r])) if r < mask.shape[0] else set()
            for key in [k for k in open_ if k not in arcs]:
                done.append((open_.pop(key), r, *key))
            for key in arcs:
                open_.setdefault(key, r)
        parts = []
        for r0, r1, c0, nc in done:
            cols = (c0 + np.arange(nc)) % n
            end = c0 + nc
            parts.append(
                {
                    "area_m2": round(float(self.cell_area_m2[r0:r1][:, cols].sum()), 3),
                    "depth_m": [round(float(z[r0]), 2), round(float(z[r1]), 2)],
                    "azimuth_deg": [
                        round(float(az[c0]), 1) if nc < n else float(az[0]),
                        round(float(az[end if end <= n else end - n]), 1) if nc < n else float(az[-1]),
                    ],
                }
            )
        return sorted(parts, key=lambda p: -p["area_m2"])

    @staticmethod
    def _ring_labels(unseen: np.ndarray) -> np.ndarray:
        """Labels of the 4-connected regions of ``unseen``, joined across azimuth 0/360."""
        labels, n = ndimage.label(unseen)
        if n == 0 or unseen.shape[1] < 2:
            return labels
        parent = np.arange(n + 1)

        def find(i: int) -> int:
            while parent[i] != i:
                parent[i] = parent[parent[i]]
                i = parent[i]
            return int(i)

        for a, b in zip(labels[:, 0], labels[:, -1], strict=True):
            if a and b:
                parent[find(a)] = find(b)
        roots = np.array([find(i) for i in range(n + 1)])
        return roots[labels]


def _row_arcs(occupied: np.ndarray) -> list[tuple[int, int]]:
    """(first column, number of columns) of each run of occupied columns on the ring."""
    n = len(occupied)
    if not occupied.any():
        return []
    if occupied.all():
        return [(0, n)]
    shift = int(np.flatnonzero(~occupied)[0])  # start the scan on a free column: no run is cut
    rolled = np.roll(occupied, -shift)
    edges = np.diff(np.r_[0, rolled.astype(int), 0])
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    return [((int(a) + shift) % n, int(b - a)) for a, b in zip(starts, stops, strict=True)]


def _shortest_arc(occupied: np.ndarray) -> tuple[int, int]:
    """(first column, number of columns) of the shortest circular arc holding every occupied
    column: the complement of the longest circular run of unoccupied columns."""
    n = len(occupied)
    if occupied.all():
        return 0, n
    # the longest run of free columns on the ring; the arc starts right after it
    free = np.r_[~occupied, ~occupied]
    best_len, best_end, run = 0, 0, 0
    for i, f in enumerate(free):
        run = run + 1 if f else 0
        if run > best_len:
            best_len, best_end = min(run, n), i
    first = (best_end + 1) % n
    return first, n - best_len


def camera_rays_b(camera: CameraConfig, n_h: int = 9, n_v: int = 7) -> np.ndarray:
    """Unit ray directions across the camera's field of view, for coverage ray casting.

    Parameters
    ----------
    camera : CameraConfig
        The mission's camera (``hfov_deg``, ``vfov_deg``); it looks along x_b.
    n_h, n_v : int
        Rays across the horizontal and the vertical field of view.

    Returns
    -------
    numpy.ndarray, shape (n_h * n_v, 3)
        Unit directions in {b}.
    """
    h = np.radians(np.linspace(-camera.hfov_deg / 2, camera.hfov_deg / 2, n_h))
    v = np.radians(np.linspace(-camera.vfov_deg / 2, camera.vfov_deg / 2, n_v))
    hh, vv = np.meshgrid(h, v)
    d = np.stack([np.ones_like(hh), np.tan(hh), np.tan(vv)], axis=-1).reshape(-1, 3)
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def coverage_map(
    cols: dict,
    net: Net,
    camera: CameraConfig,
    depth_range_m: tuple[float, float],
    every: int = 5,
    azimuth_bin_deg: float = 1.0,
    depth_bin_m: float = 0.25,
    camera_position_b_m=(0.4, 0.0, 0.0),
) -> CoverageMap | None:
    """The coverage of the net's side wall over a run, from the logged true poses (truth).

    Every ``every``-th log row casts :func:`camera_rays_b` from the camera; hits between the
    camera's ``min_range_m`` and ``max_range_m`` mark the depth x azimuth footprint they span.

    Parameters
    ----------
    cols : dict of numpy.ndarray
        The log's columns (poses: ``north_m`` ... ``yaw_rad``, and ``t_s``).
    net : Net or MeshNet
        The world's net; it needs a centre and a closed outline.
    camera : CameraConfig
        The mission's camera: field of view and useful range.
    depth_range_m : tuple of float
        Top and bottom of the mapped band of the wall, m.
    every : int
        Use every this-many-th log row.
    azimuth_bin_deg : float
        Cell width in azimuth, degrees.
    depth_bin_m : float
        Cell height, m.
    camera_position_b_m : array_like, shape (3,)
        Camera position in {b}, m.

    Returns
    -------
    CoverageMap or None
        The map; None for an open wall (there is no whole net to cover).
    """
    if net.center_ne is None or not net.outline.closed:
        return None  # an open wall has no "whole net" to cover
    z0, z1 = depth_range_m
    az_edges = np.arange(0.0, 360.0 + 1e-9, azimuth_bin_deg)
    z_edges = (
        np.arange(z0, z1 + depth_bin_m - 1e-9, depth_bin_m) if z1 > z0 else np.array([z0, z0 + depth_bin_m])
    )
    seen = np.zeros((len(z_edges) - 1, len(az_edges) - 1), bool)
    c = net.center_ne
    # cell area: azimuth width times the outline radius there (the wall is vertical)
    mid_az = np.radians(0.5 * (az_edges[:-1] + az_edges[1:]))
    radius = np.array([net._radius_at(a) for a in mid_az])
    cell_area = np.outer(np.diff(z_edges), radius * math.radians(azimuth_bin_deg))
    rays = camera_rays_b(camera)
    cam_b = np.asarray(camera_position_b_m, float)
    for i in range(0, len(cols["t_s"]), every):
        eta = [cols[k][i] for k in ("north_m", "east_m", "down_m", "roll_rad", "pitch_rad", "yaw_rad")]
        R = rotation_from_euler(*eta[3:])
        origin = np.array(eta[:3]) + R @ cam_b
        hits = []
        for ray in rays:
            d = R @ ray
            r = net.ray_cast(origin, d)
            if camera.min_range_m <= r <= camera.max_range_m:
                hits.append(origin + r * d)
        if len(hits) < 2:
            continue
        hits = np.array(hits)
        az = np.degrees(np.arctan2(hits[:, 1] - c[1], hits[:, 0] - c[0]))
        ref = az[len(az) // 2]
        rel = (az - ref + 180.0) % 360.0 - 180.0
        a_lo, a_hi = ref + rel.min(), ref + rel.max()
        z_lo, z_hi = hits[:, 2].min(), hits[:, 2].max()
        rows = (z_edges[:-1] + depth_bin_m / 2 >= z_lo) & (z_edges[:-1] + depth_bin_m / 2 <= z_hi)
        centres = az_edges[:-1] + azimuth_bin_deg / 2
        rel_c = (centres - a_lo) % 360.0
        cols_in = rel_c <= (a_hi - a_lo)
        seen[np.ix_(rows, cols_in)] = True
    return CoverageMap(seen, az_edges, z_edges, cell_area)


# seen / unseen in Okabe-Ito blue and orange: colour-blind readers tell them apart, and an
# unseen patch is something to look at again, not an alarm in red
SEEN_COLOUR, UNSEEN_COLOUR = "#56B4E9", "#E69F00"


def write_coverage_figure(cov: CoverageMap, path, n_labels: int = 9) -> None:
    """Draw the coverage map (azimuth x depth, depth down) with the largest unseen patches numbered.

    Parameters
    ----------
    cov : CoverageMap
        The map.
    path : str or Path
        The PNG to write.
    n_labels : int
        Number the largest this many unseen patches (as listed in the report).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch, Rectangle

    fig, ax = plt.subplots(figsize=(11, 4), layout="constrained")
    az, z = cov.azimuth_edges_deg, cov.depth_edges_m
    ax.imshow(
        cov.seen,
        aspect="auto",
        cmap=ListedColormap([UNSEEN_COLOUR, SEEN_COLOUR]),
        vmin=0,
        vmax=1,
        interpolation="nearest",
        extent=[az[0], az[-1], z[-1], z[0]],
    )
    for k, patch in enumerate(cov.unseen_patches(limit=n_labels), start=1):
        label_at, widest = None, -1.0
        for part in patch["parts"]:
            (a0, a1), (z0, z1) = part["azimuth_deg"], part["depth_m"]
            # a part across north is drawn as its two pieces, one at each edge of the map
            spans = [(a0, a1)] if a0 < a1 else [(a0, float(az[-1])), (float(az[0]), a1)]
            for b0, b1 in spans:
                ax.add_patch(Rectangle((b0, z0), b1 - b0, z1 - z0, fill=False, ec="black", lw=0.7))
                if b1 - b0 > widest:
                    label_at, widest = (0.5 * (b0 + b1), 0.5 * (z0 + z1)), b1 - b0
        ax.annotate(
            str(k),
            label_at,
            ha="center",
            va="center",
            fontsize=9,
            fontweight="bold",
            bbox={"boxstyle": "circle,pad=0.15", "fc": "white", "ec": "black", "lw": 0.6},
        )
    ax.set_xticks(np.arange(0, 361, 45))
    ax.set(
        xlabel="azimuth about the cage centre [deg, from north, clockwise]",
        ylabel="depth [m, down]",
        title=f"Net coverage: {100 * cov.fraction:.1f} % seen at a useful range (numbers: unseen patches)",
    )
    fig.legend(
        handles=[Patch(color=SEEN_COLOUR, label="seen"), Patch(color=UNSEEN_COLOUR, label="unseen")],
        loc="outside right upper",
        frameon=False,
    )
    fig.savefig(path, dpi=100)
    plt.close(fig)
