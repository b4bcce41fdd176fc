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

from netpen.brain.mission import CameraConfig
from netpen.frames import rotation_from_euler
from netpen.world.nets import Net


@dataclass
class CoverageMap:
    seen: np.ndarray  # (n_depth, n_azimuth) bool
    azimuth_edges_deg: np.ndarray
    depth_edges_m: np.ndarray
    cell_area_m2: np.ndarray  # (n_depth, n_azimuth)

    @property
    def fraction(self) -> float:
        return float(np.sum(self.cell_area_m2[self.seen]) / np.sum(self.cell_area_m2))

    def unseen_patches(self, limit: int = 20) -> list[dict]:
        """Connected unseen regions (azimuth wraps around), largest first."""
        unseen = ~self.seen
        labels, n = ndimage.label(unseen)
        if n == 0:
            return []
        # join labels that touch across azimuth 0/360
        parent = list(range(n + 1))

        def find(i):
            while parent[i] != i:
                parent[i] = parent[parent[i]]
                i = parent[i]
            return i

        for a, b in zip(labels[:, 0], labels[:, -1], strict=True):
            if a and b:
                parent[find(a)] = find(b)
        roots = np.vectorize(find)(labels)
        patches = []
        for r in np.unique(roots[roots > 0]):
            mask = roots == r
            rows, cols = np.nonzero(mask)
            patches.append(
                {
                    "area_m2": round(float(self.cell_area_m2[mask].sum()), 3),
                    "depth_m": [
                        round(float(self.depth_edges_m[rows.min()]), 2),
                        round(float(self.depth_edges_m[rows.max() + 1]), 2),
                    ],
                    "azimuth_deg": [
                        round(float(self.azimuth_edges_deg[cols.min()]), 1),
                        round(float(self.azimuth_edges_deg[cols.max() + 1]), 1),
                    ],
                }
            )
        return sorted(patches, key=lambda p: -p["area_m2"])[:limit]


def camera_rays_b(camera: CameraConfig, n_h: int = 9, n_v: int = 7) -> np.ndarray:
    """(n, 3) unit ray directions in {b} across the field of view."""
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


def write_coverage_figure(cov: CoverageMap, path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(11, 4))
    ax.imshow(
        cov.seen,
        aspect="auto",
        cmap="RdYlGn",
        vmin=0,
        vmax=1,
        interpolation="nearest",
        extent=[
            cov.azimuth_edges_deg[0],
            cov.azimuth_edges_deg[-1],
            cov.depth_edges_m[-1],
            cov.depth_edges_m[0],
        ],
    )
    ax.set(
        xlabel="azimuth about the cage centre [deg, from north, clockwise]",
        ylabel="depth [m]",
        title=f"Net coverage (green: seen at a useful range) - {100 * cov.fraction:.1f} %",
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
