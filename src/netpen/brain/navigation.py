"""Net-plane estimate from one DVL ping (chapter 6).

The plane f = -x + b y + c z + d = 0 in {d} is fitted by least squares to the
valid beam hits (6.2)-(6.3); three beams give the exact plane, fewer give no
new estimate and the estimator holds its last one (and says so).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from netpen.dvl_geometry import DvlGeometry
from netpen.frames import rotation_from_euler
from netpen.messages import DvlMessage


@dataclass(frozen=True)
class PlaneFit:
    """x = b y + c z + d in {d} (6.2)."""

    b: float
    c: float
    d: float

    @property
    def normal_d(self) -> np.ndarray:
        """n^d = [-1, b, c] (6.4): points from the net back toward the DVL."""
        return np.array([-1.0, self.b, self.c])


def fit_plane(points_d: np.ndarray) -> PlaneFit:
    """Least-squares plane through >= 3 points (k, 3) in {d}: solves A x = b of (6.3)."""
    pts = np.asarray(points_d, float)
    if pts.shape[0] < 3:
        raise ValueError("a plane needs at least 3 points")
    A = np.column_stack([pts[:, 1], pts[:, 2], np.ones(pts.shape[0])])
    sol, *_ = np.linalg.lstsq(A, pts[:, 0], rcond=None)
    return PlaneFit(float(sol[0]), float(sol[1]), float(sol[2]))


def distance_from_plane(fit: PlaneFit, p_dvl_b_d: np.ndarray) -> float:
    """Distance from the CO to the plane (6.11); p_dvl_b_d is the DVL position in {d}."""
    x, y, z = p_dvl_b_d
    return abs(x - fit.b * y - fit.c * z + fit.d) / math.sqrt(1.0 + fit.b**2 + fit.c**2)


def net_heading_from_plane(fit: PlaneFit, R_nd: np.ndarray) -> float:
    """psi_d (6.5)-(6.6): yaw of the horizontal projection of -n^n (ROV toward the net)."""
    toward_net_n = R_nd @ (-fit.normal_d)
    return math.atan2(toward_net_n[1], toward_net_n[0])


@dataclass(frozen=True)
class NetEstimate:
    """The brain's view of the net. ``age_s`` is the time since the fit was made."""

    t_fit_s: float
    distance_m: float
    net_heading_rad: float
    beams_used: int
    fresh: bool  # True when this ping produced a new fit


class NetPlaneEstimator:
    """Turns DVL pings into a held net estimate (distance, net-normal heading)."""

    def __init__(self, geometry: DvlGeometry):
        self.geometry = geometry
        self.reset()

    def reset(self) -> None:
        self.estimate: NetEstimate | None = None
        self.pings_without_fit = 0

    def update(self, msg: DvlMessage, roll_rad: float, pitch_rad: float, yaw_rad: float):
        """Fit the ping; returns the new estimate, or the held one (``fresh=False``)."""
        valid = np.asarray(msg.beam_valid, bool)
        if valid.sum() < 3:
            self.pings_without_fit += 1
            if self.estimate is not None:
                self.estimate = NetEstimate(
                    self.estimate.t_fit_s,
                    self.estimate.distance_m,
                    self.estimate.net_heading_rad,
                    int(valid.sum()),
                    fresh=False,
                )
            return self.estimate
        points_d = self.geometry.points_from_slant_ranges(np.asarray(msg.slant_range_m))[valid]
        fit = fit_plane(points_d)
        R_nd = rotation_from_euler(roll_rad, pitch_rad, yaw_rad)  # {d} aligned with {b}
        self.pings_without_fit = 0
        self.estimate = NetEstimate(
            t_fit_s=msg.t_s,
            distance_m=distance_from_plane(fit, self.geometry.p_dvl_b_m),
            net_heading_rad=net_heading_from_plane(fit, R_nd),
            beams_used=int(valid.sum()),
            fresh=True,
        )
        return self.estimate
