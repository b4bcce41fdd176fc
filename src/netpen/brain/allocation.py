"""Thrust allocation with saturation (2.29, SPEC §2).

Roll and pitch are passive: the controlled generalized force is
tau = [X, Y, Z, N]. The unconstrained solution is the weighted pseudo-inverse
f = W^-1 B^T (B W^-1 B^T)^-1 tau. Saturation is handled by priority: the
vertical demand [0, 0, Z, 0] is served first, then the horizontal demand
[X, Y, 0, N] is scaled by the largest common factor s in [0, 1] that keeps every
thruster inside its limits, so the *direction* of the demanded horizontal force
and moment is never changed, only its size. With ``yaw_first`` (an escape,
where turning matters more than pushing) the yaw moment is served after the
vertical demand and the horizontal force gets what is left.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from netpen.vehicle_config import ThrusterConfig

CONTROLLED_DOFS = (0, 1, 2, 5)  # X, Y, Z, N in SNAME order


@dataclass(frozen=True)
class Allocation:
    forces_n: np.ndarray  # (n_thr,) thrust each thruster should produce
    commands: np.ndarray  # (n_thr,) normalised commands in [-1, 1]
    tau_achieved: np.ndarray  # (4,) [X, Y, Z, N] the forces deliver
    horizontal_scale: float  # s in [0, 1]; < 1 means the horizontal demand saturated
    vertical_scale: float


def _max_scale(base: np.ndarray, direction: np.ndarray, lo: float, hi: float) -> float:
    """Largest s in [0, 1] with lo <= base + s * direction <= hi elementwise."""
    s = 1.0
    for b, d in zip(base, direction, strict=True):
        if d > 1e-12:
            s = min(s, (hi - b) / d)
        elif d < -1e-12:
            s = min(s, (lo - b) / d)
    return max(0.0, s)


class ThrustAllocator:
    def __init__(self, thrusters: ThrusterConfig, weights: np.ndarray | None = None, failed=()):
        self.thrusters = thrusters
        self.failed = tuple(sorted(failed))
        self.B = thrusters.configuration_matrix[list(CONTROLLED_DOFS), :]  # (4, n)
        w = np.ones(thrusters.count) if weights is None else np.asarray(weights, float)
        healthy = np.ones(thrusters.count, bool)
        healthy[list(self.failed)] = False
        B_h = self.B * healthy  # a failed thruster's column is gone
        W_inv = np.diag(np.where(healthy, 1.0 / w, 0.0))
        # pinv copes with the rank a lost thruster may take away (that DOF gets what is left)
        self.B_pinv = W_inv @ B_h.T @ np.linalg.pinv(B_h @ W_inv @ B_h.T)
        self.lo = -thrusters.max_reverse_n
        self.hi = thrusters.max_forward_n

    def allocate(self, tau_xyzn: np.ndarray, yaw_first: bool = False) -> Allocation:
        tau = np.asarray(tau_xyzn, float)
        vertical = self.B_pinv @ np.array([0.0, 0.0, tau[2], 0.0])
        s_v = _max_scale(np.zeros_like(vertical), vertical, self.lo, self.hi)
        base = s_v * vertical
        if yaw_first:
            yaw = self.B_pinv @ np.array([0.0, 0.0, 0.0, tau[3]])
            base = base + _max_scale(base, yaw, self.lo, self.hi) * yaw
            horizontal = self.B_pinv @ np.array([tau[0], tau[1], 0.0, 0.0])
        else:
            horizontal = self.B_pinv @ np.array([tau[0], tau[1], 0.0, tau[3]])
        s_h = _max_scale(base, horizontal, self.lo, self.hi)
        forces = np.clip(base + s_h * horizontal, self.lo, self.hi)
        return Allocation(
            forces_n=forces,
            commands=self.commands_from_forces(forces),
            tau_achieved=self.B @ forces,
            horizontal_scale=s_h,
            vertical_scale=s_v,
        )

    def commands_from_forces(self, forces_n: np.ndarray) -> np.ndarray:
        """Invert f = k |n| n (k = forward or reverse maximum by the sign)."""
        f = np.asarray(forces_n, float)
        k = np.where(f >= 0.0, self.hi, -self.lo)
        return np.clip(np.sign(f) * np.sqrt(np.abs(f) / k), -1.0, 1.0)
