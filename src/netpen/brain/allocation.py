"""Thrust allocation with saturation (2.29, SPEC §2).

Roll and pitch are passive: the controlled generalized force is
tau = [X, Y, Z, N]. The unconstrained solution is the weighted pseudo-inverse
f = W^-1 B^T (B W^-1 B^T)^-1 tau. Saturation is handled by priority: the
vertical demand [0, 0, Z, 0] is served first, then the horizontal demand
[X, Y, 0, N] is scaled by the largest common factor s in [0, 1] that keeps every
thruster inside its limits, so the *direction* of the demanded horizontal force
and moment is never changed, only its size. With ``yaw_first`` (an escape,
where turning matters more than pushing) the yaw moment is served after the
vertical demand and the horizontal force gets what is left. With ``sway_share``
kappa < 1 (netpen's: ``seakeeping.surge_priority``) the horizontal demand is
split by priority instead: the surge force and yaw moment with kappa of the sway force
[X, kappa Y, 0, N] (facing the net, surge is the distance-keeping axis) get the largest
common scale s_x first, then the rest of the sway force [0, (1 - kappa) Y, 0, 0] (the
along-net speed) the largest s_y of what is left (kappa > 0 keeps the vehicle moving
along the net where the sea takes all the surge thrust). Saturation then takes
force from the along-net motion, never from the distance to the net; the reported
horizontal scale min(s_x, s_y) tells the speed governor to slow the along-net speed.
The safety floor's away push (:func:`netpen.brain.safety.safety_push`) comes before all of
the horizontal demand, right after the vertical: whatever the heading law asks for, the push
away from the net is delivered first, and the rest shares what is left.

Where the thrusters are driven through ArduSub's MANUAL sticks (``netpen live``), the
feasible set is not a box of thrusts but ArduSub's: per-axis commands within the joystick
gain, mixed linearly into motor commands within [-1, 1], thrust quadratic in the motor
command. :class:`ArduSubAllocation` (the scenario's ``allocation.mode = "ardusub"``) allocates
with the same priorities inside that set (:func:`netpen.brain.ardusub_mix.allocate_ardusub_into`),
so the delivered wrench the laws' anti-windup, the governor and the safety floor see is the one
ArduSub delivers for the runner's sticks.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from netpen._jit import njit
from netpen.brain.ardusub_mix import MixParams, allocate_ardusub_into
from netpen.vehicle_config import ThrusterConfig

CONTROLLED_DOFS = (0, 1, 2, 5)  # X, Y, Z, N in SNAME order


@dataclass(frozen=True)
class Allocation:
    """One allocation: what each thruster should do and what that delivers.

    Attributes
    ----------
    forces_n : numpy.ndarray, shape (n_thr,)
        Thrust each thruster should produce, N.
    commands : numpy.ndarray, shape (n_thr,)
        Normalised commands in [-1, 1] (f = k |n| n inverted).
    tau_achieved : numpy.ndarray, shape (4,)
        [X, Y, Z, N] the forces deliver, N and N m, body frame.
    horizontal_scale : float
        s in [0, 1] applied to the horizontal demand; < 1 means it saturated.
    vertical_scale : float
        The same for the vertical demand.
    surge_scale : float
        With surge priority, the scale of the surge-first part (else ``horizontal_scale``).
    """

    forces_n: np.ndarray  # (n_thr,) thrust each thruster should produce
    commands: np.ndarray  # (n_thr,) normalised commands in [-1, 1]
    tau_achieved: np.ndarray  # (4,) [X, Y, Z, N] the forces deliver
    horizontal_scale: float  # s in [0, 1]; < 1 means the horizontal demand saturated
    vertical_scale: float
    surge_scale: float


@njit
def _max_scale(base: np.ndarray, direction: np.ndarray, lo: float, hi: float) -> float:
    """Largest s in [0, 1] with lo <= base + s * direction <= hi elementwise."""
    s = 1.0
    for i in range(base.shape[0]):
        b, d = base[i], direction[i]
        if d > 1e-12:
            s = min(s, (hi - b) / d)
        elif d < -1e-12:
            s = min(s, (lo - b) / d)
    return max(0.0, s)


@njit
def allocate_into(tau, B_pinv, B, lo, hi, yaw_first, sway_share, push_x, push_y, forces, commands,
                  achieved):  # fmt: skip
    """The saturating allocation (2.29) into ``forces``, ``commands`` and ``achieved``.

    The vertical demand is served first, then the safety floor's away push (part of ``tau``),
    then (with ``yaw_first``) the yaw moment, then the rest of the horizontal demand scaled by
    the largest common factor that keeps every thruster within [lo, hi], or with ``sway_share``
    < 1 surge and yaw before sway (see the module docstring). Compiled: the brain and the
    compiled engine share it.

    Parameters
    ----------
    tau : numpy.ndarray, shape (4,)
        Demanded [X, Y, Z, N], N and N m, body frame.
    B_pinv : numpy.ndarray, shape (n_thr, 4)
        Weighted pseudo-inverse W^-1 B^T (B W^-1 B^T)^-1 (failed thrusters' rows zero).
    B : numpy.ndarray, shape (4, n_thr)
        Rows X, Y, Z, N of the thruster configuration matrix, m (moment arms for N).
    lo, hi : float
        Thrust limits of every thruster, N (lo negative: reverse).
    yaw_first : bool
        Serve the yaw moment before the horizontal force (escape).
    sway_share : float
        Without ``yaw_first`` and below 1: serve surge, yaw and this share of sway [X, kappa Y, N]
        before the rest of sway (distance keeping before the along-net speed); >= 1: one common
        scale (the thesis).
    push_x, push_y : float
        The part of [X, Y] served right after the vertical demand, N (the safety floor's away
        push; 0: none, and the allocation is the one above bit for bit).
    forces : numpy.ndarray, shape (n_thr,)
        Output: thrust of each thruster, N.
    commands : numpy.ndarray, shape (n_thr,)
        Output: normalised commands in [-1, 1].
    achieved : numpy.ndarray, shape (4,)
        Output: the delivered [X, Y, Z, N], N and N m.

    Returns
    -------
    horizontal_scale, vertical_scale : float
        The scales s_h, s_v in [0, 1] applied to the horizontal demand less the push and to
        the vertical demand (``sway_share`` < 1: s_h = min(s_x, s_y)).
    surge_scale : float
        s_x, the scale of the surge-first demand (s_h with one common scale).
    """
    n = B_pinv.shape[0]
    vertical = np.empty(n)
    horizontal = np.empty(n)
    for i in range(n):
        vertical[i] = B_pinv[i, 2] * tau[2]
    s_v = _max_scale(np.zeros(n), vertical, lo, hi)
    base = s_v * vertical
    x, y = tau[0] - push_x, tau[1] - push_y  # the horizontal force less the push
    if push_x != 0.0 or push_y != 0.0:  # the floor's push before everything it yields to
        push = np.empty(n)
        for i in range(n):
            push[i] = B_pinv[i, 0] * push_x + B_pinv[i, 1] * push_y
        base = base + _max_scale(base, push, lo, hi) * push
    if yaw_first:
        yaw = np.empty(n)
        for i in range(n):
            yaw[i] = B_pinv[i, 3] * tau[3]
        base = base + _max_scale(base, yaw, lo, hi) * yaw
        for i in range(n):
            horizontal[i] = B_pinv[i, 0] * x + B_pinv[i, 1] * y
    elif sway_share < 1.0:  # [X, kappa Y, 0, N] first, then [0, (1 - kappa) Y, 0, 0] with what is left
        primary = np.empty(n)
        kappa = max(sway_share, 0.0)
        for i in range(n):
            primary[i] = B_pinv[i, 0] * x + kappa * B_pinv[i, 1] * y + B_pinv[i, 3] * tau[3]
            horizontal[i] = (1.0 - kappa) * B_pinv[i, 1] * y
        s_x = _max_scale(base, primary, lo, hi)
        base = base + s_x * primary
        s_y = _max_scale(base, horizontal, lo, hi)
        _finish(base, horizontal, s_y, B, lo, hi, forces, commands, achieved)
        return min(s_x, s_y), s_v, s_x
    else:
        for i in range(n):
            horizontal[i] = B_pinv[i, 0] * x + B_pinv[i, 1] * y + B_pinv[i, 3] * tau[3]
    s_h = _max_scale(base, horizontal, lo, hi)
    _finish(base, horizontal, s_h, B, lo, hi, forces, commands, achieved)
    return s_h, s_v, s_h


@njit
def _finish(base, horizontal, s_h, B, lo, hi, forces, commands, achieved) -> None:
    """forces = base + s_h horizontal (clipped), their commands and the delivered [X, Y, Z, N]."""
    n = base.shape[0]
    for i in range(n):
        f = min(max(base[i] + s_h * horizontal[i], lo), hi)
        forces[i] = f
        k = hi if f >= 0.0 else -lo
        sign = 1.0 if f > 0 else (-1.0 if f < 0 else 0.0)
        commands[i] = min(max(sign * math.sqrt(abs(f) / k), -1.0), 1.0)  # f = k |n| n inverted
    for j in range(B.shape[0]):
        acc = 0.0
        for i in range(n):
            acc += B[j, i] * forces[i]
        achieved[j] = acc


class ThrustAllocator:
    """Saturating thrust allocation for [X, Y, Z, N] (2.29), with failed thrusters removed.

    Parameters
    ----------
    thrusters : ThrusterConfig
        Thruster geometry (configuration matrix) and thrust limits (N).
    weights : numpy.ndarray, shape (n_thr,), optional
        Weights W of the pseudo-inverse (default: all 1).
    failed : sequence of int, optional
        0-based indices of failed thrusters, which get no thrust.
    """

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

    def allocate(
        self,
        tau_xyzn: np.ndarray,
        yaw_first: bool = False,
        sway_share: float = 1.0,
        push_xy: tuple[float, float] = (0.0, 0.0),
    ) -> Allocation:
        """Allocate a generalized force demand to the thrusters.

        Parameters
        ----------
        tau_xyzn : numpy.ndarray, shape (4,)
            Demanded [X, Y, Z, N], N and N m, body frame.
        yaw_first : bool, optional
            Serve the yaw moment before the horizontal force (escape).
        sway_share : float, optional
            Below 1: serve surge, yaw and this share of sway before the rest of sway (distance
            keeping first); 1: one common scale (the thesis).
        push_xy : tuple of float, optional
            The part of [X, Y] served right after the vertical demand (the floor's push), N.

        Returns
        -------
        Allocation
            Thruster forces and commands, the delivered force and the scales.
        """
        tau = np.ascontiguousarray(tau_xyzn, dtype=float)
        n = self.B_pinv.shape[0]
        forces, commands, achieved = np.empty(n), np.empty(n), np.empty(4)
        s_h, s_v, s_x = allocate_into(
            tau,
            self.B_pinv,
            self.B,
            self.lo,
            self.hi,
            yaw_first,
            sway_share,
            float(push_xy[0]),
            float(push_xy[1]),
            forces,
            commands,
            achieved,
        )
        return Allocation(forces, commands, achieved, s_h, s_v, s_x)


class ArduSubAllocation:
    """The saturating allocation inside ArduSub's mixer at its joystick gains (module docstring).

    Parameters
    ----------
    mix : MixParams
        The mixer (``mode`` 1; :meth:`netpen.sil.mixer.ArduSubMixer.kernel_params`), with
        ``JS_GAIN`` and ``JS_THR_GAIN``.
    """

    def __init__(self, mix: MixParams):
        if mix.mode != 1:
            raise ValueError("ArduSubAllocation needs a mixer record of mode 1")
        self.mix = mix

    def allocate(
        self,
        tau_xyzn: np.ndarray,
        yaw_first: bool = False,
        sway_share: float = 1.0,
        push_xy: tuple[float, float] = (0.0, 0.0),
    ) -> Allocation:
        """Allocate a generalized force demand inside ArduSub's linear range.

        Parameters
        ----------
        tau_xyzn : numpy.ndarray, shape (4,)
            Demanded [X, Y, Z, N], N and N m, body frame.
        yaw_first : bool, optional
            Serve the yaw moment before the horizontal force (escape).
        sway_share : float, optional
            Below 1: surge, yaw and this share of sway before the rest of sway.
        push_xy : tuple of float, optional
            The part of [X, Y] served right after the vertical demand (the floor's push), N.

        Returns
        -------
        Allocation
            ArduSub's motor commands, their steady thrusts, the wrench they deliver and the scales.
        """
        tau = np.ascontiguousarray(tau_xyzn, dtype=float)
        n = self.mix.factors.shape[0]
        forces, commands, achieved = np.empty(n), np.empty(n), np.empty(4)
        s_h, s_v, s_x = allocate_ardusub_into(
            self.mix,
            tau,
            yaw_first,
            float(sway_share),
            float(push_xy[0]),
            float(push_xy[1]),
            forces,
            commands,
            achieved,
        )
        return Allocation(forces, commands, achieved, s_h, s_v, s_x)


def failed_thrusters(failed_mask: int) -> tuple[int, ...]:
    """The 0-based thruster indices in an ESC failure mask (bit i set: thruster i failed).

    Parameters
    ----------
    failed_mask : int
        The mask.

    Returns
    -------
    tuple of int
        The failed thrusters, ascending.
    """
    return tuple(i for i in range(int(failed_mask).bit_length()) if (int(failed_mask) >> i) & 1)


def allocators_by_failure(thrusters: ThrusterConfig) -> tuple[ThrustAllocator, ...]:
    """One allocator per set of failed thrusters, indexed by its failure mask.

    Entry 0 is the healthy allocation; entry m has the thrusters of mask m removed. What the brain
    switches to when its ESC telemetry reports a failure, whatever the number of failed thrusters
    (2^n allocators: 64 for six thrusters, 256 for eight, ~0.3 ms each).

    Parameters
    ----------
    thrusters : ThrusterConfig
        Thruster geometry and limits.

    Returns
    -------
    tuple of ThrustAllocator
        ``[m]``: the allocator without the thrusters of mask ``m``.
    """
    return tuple(ThrustAllocator(thrusters, failed=failed_thrusters(m)) for m in range(1 << thrusters.count))
