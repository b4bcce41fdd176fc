"""The inspection's plan: its depth bands, the following distance, the travel direction.

Depth bands come from a list, or are spaced so that the camera's vertical footprint at the
following distance overlaps between bands (:func:`depth_bands`); :func:`mission_plan` gives
the :class:`MissionPlan` the compiled supervisor flies, and :func:`depth_ramp` the depth
reference from one band to the next.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from netpen._jit import njit
from netpen.brain.mission_camera import CameraConfig
from netpen.brain.mission_records import MissionParams


class MissionPlan(NamedTuple):
    """What the compiled step needs beyond :class:`MissionParams`, fixed for a run."""

    bands_m: np.ndarray  # (n_bands,) float64, depth of each band, m
    distance_m: float  # the following distance, m
    sign: float  # +1 (starboard) or -1 (port): travel sweeps the net normal this way


def depth_bands(p: MissionParams, camera: CameraConfig, distance_m: float) -> list[float]:
    """The depth bands of the inspection.

    The given list, or evenly spaced from first to last with the camera's vertical footprint
    2 d tan(vfov / 2) at ``distance_m`` overlapping by ``footprint_overlap``.

    Parameters
    ----------
    p : MissionParams
        ``depths_m``, or ``first_depth_m``, ``last_depth_m`` and ``footprint_overlap``.
    camera : CameraConfig
        Its vertical field of view sets the footprint.
    distance_m : float
        The following distance to the net, m.

    Returns
    -------
    list of float
        Depth of each band, m (NED, down positive), in the order flown.
    """
    if p.depths_m:
        return list(p.depths_m)
    footprint = 2.0 * distance_m * math.tan(math.radians(camera.vfov_deg) / 2.0)
    spacing = footprint * (1.0 - p.footprint_overlap)
    span = p.last_depth_m - p.first_depth_m
    n = max(1, math.ceil(span / spacing - 1e-9)) + 1 if span > 0 else 1
    return [p.first_depth_m + i * span / max(n - 1, 1) for i in range(n)]


def mission_plan(p: MissionParams, camera: CameraConfig, distance_m: float, direction: str) -> MissionPlan:
    """The run's :class:`MissionPlan`.

    Parameters
    ----------
    p : MissionParams
        The parameters.
    camera : CameraConfig
        Spaces the bands when ``p.depths_m`` is empty.
    distance_m : float
        The following distance, m.
    direction : {"starboard", "port"}
        Travel direction along the net.

    Returns
    -------
    MissionPlan
        The bands of :func:`depth_bands` (m), the distance (m) and the travel sign (+1
        starboard, -1 port).
    """
    bands = np.asarray(depth_bands(p, camera, distance_m), np.float64)
    return MissionPlan(bands, float(distance_m), 1.0 if direction == "starboard" else -1.0)


@njit
def depth_ramp(start_m: float, target_m: float, rate_mps: float, elapsed_s: float) -> float:
    """Depth reference moving from ``start_m`` toward ``target_m`` at ``rate_mps``.

    Parameters
    ----------
    start_m : float
        Depth at the start of the ramp, m (NED, down positive).
    target_m : float
        Target depth, m.
    rate_mps : float
        Ramp rate, m/s (positive).
    elapsed_s : float
        Time since the start of the ramp, s.

    Returns
    -------
    float
        The depth reference, m; ``target_m`` once reached.
    """
    dz = rate_mps * elapsed_s
    return target_m if abs(target_m - start_m) <= dz else start_m + math.copysign(dz, target_m - start_m)
