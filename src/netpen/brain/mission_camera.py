"""The inspection camera, as the mission spaces its depth bands with it."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class CameraConfig:
    """The inspection camera, as the mission spaces its depth bands with it.

    Attributes
    ----------
    hfov_deg, vfov_deg : float
        Horizontal and vertical field of view, degrees.
    min_range_m : float
        Nearest useful range, m.
    max_range_m : float
        Farthest useful range, m: beyond it the image of the mesh is not usable.
    """

    hfov_deg: float = 80.0
    vfov_deg: float = 60.0
    min_range_m: float = 0.3
    max_range_m: float = 4.0  # useful range: beyond it the image of the mesh is not usable
