"""Corner anticipation from many pings: a short-memory map of the net's hits.

One ping of an X-configured DVL on a vertical net hits the net on two
vertical lines, so every plane fit is the chord between them: at a corner the
chord cuts across the vertex, the plane distance overestimates the true one
and the ROV is drawn toward the vertex (SPEC §6). This module keeps the
horizontal positions of the recent hits in a local odometry frame (DVL
velocity integrated with the compass heading) and measures the distance to
the net as the distance to the nearest stretch of that point cloud, and the
net heading as the direction to it. Before a corner the leading beams put hits
on the next panel; those become the nearest points as the ROV approaches, so
the distance and heading turn *before* the plane fit would.

Assumes a near-vertical net (side walls); the memory is short (``memory_s``)
so odometry drift stays small.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from netpen.frames import rotation_from_euler


class NetPointMap:
    def __init__(self, memory_s: float = 20.0, neighbourhood_m: float = 0.4):
        self.memory_s = memory_s
        self.neighbourhood_m = neighbourhood_m
        self.reset()

    def reset(self) -> None:
        self.p_ne = np.zeros(2)  # ROV CO in the odometry frame
        self._hits: deque[tuple[float, np.ndarray]] = deque()

    def propagate(self, velocity_b: np.ndarray, yaw_rad: float, dt_s: float) -> None:
        """Dead-reckon the CO with the body velocity over ground (DVL) and the heading."""
        c, s = math.cos(yaw_rad), math.sin(yaw_rad)
        u, v = velocity_b[0], velocity_b[1]
        self.p_ne = self.p_ne + dt_s * np.array([c * u - s * v, s * u + c * v])

    def add_ping(self, t_s: float, points_d: np.ndarray, p_dvl_b: np.ndarray, roll, pitch, yaw) -> None:
        R = rotation_from_euler(roll, pitch, yaw)
        hits_n = (np.asarray(points_d) + p_dvl_b) @ R.T
        self._hits.append((t_s, self.p_ne + hits_n[:, :2]))
        while self._hits and self._hits[0][0] < t_s - self.memory_s:
            self._hits.popleft()

    def nearest(self) -> tuple[float, float] | None:
        """(horizontal distance, bearing) from the CO to the nearest stretch of the net."""
        if not self._hits:
            return None
        pts = np.vstack([h for _, h in self._hits])
        rel = pts - self.p_ne
        dist = np.hypot(rel[:, 0], rel[:, 1])
        k = int(np.argmin(dist))
        # a line through the hits near the nearest one: robust to range noise, still local
        local = pts[np.hypot(*(pts - pts[k]).T) <= self.neighbourhood_m]
        if len(local) < 3:
            return float(dist[k]), math.atan2(rel[k, 1], rel[k, 0])
        centre = local.mean(axis=0)
        _, _, vt = np.linalg.svd(local - centre)
        normal = vt[1]  # direction of least spread
        offset = float((centre - self.p_ne) @ normal)
        if offset < 0:
            normal, offset = -normal, -offset
        return offset, math.atan2(normal[1], normal[0])
