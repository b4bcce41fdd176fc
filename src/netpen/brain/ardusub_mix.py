"""ArduSub's MANUAL-mode mixer as compiled kernels, and the thrust allocation inside it.

One definition of the mixer's math, shared by :class:`netpen.sil.mixer.ArduSubMixer` (the
simulated ArduSub and the live runner's exact inverse) and the brain's ``"ardusub"``
allocation (:func:`allocate_ardusub_into`), which the brain's tick and the compiled engine
call. The path (``ArduSub/joystick.cpp``, ``mode_manual.cpp``,
``libraries/AP_Motors/AP_Motors6DOF.cpp``; :mod:`netpen.sil.mixer` has the full account):

1. per-axis commands ``c = [forward, lateral, Z, yaw]``, each at most the joystick gain
   ``g = [JS_GAIN, JS_GAIN, JS_GAIN JS_THR_GAIN, JS_GAIN]`` in size (a full stick);
2. motor commands ``m = F c`` (``F`` the frame's motor factors), with the frame's saturation
   handling (:func:`mix_motor_commands`);
3. thrust ``f_i = k_i |m_i| m_i`` (``k_i`` the forward or reverse full thrust), and the wrench
   ``tau = T_r f`` (``T_r`` the rows X, Y, Z, N of the configuration matrix, (2.29)).

The brain's allocation keeps to ArduSub's *linear range* (no motor beyond full command, no
axis beyond its gain, on the ``vectored`` frame the forward command within the
forward/vertical decoupling ``1 - MOT_FV_CPLNG_K |c_Z|``), where step 2 is the plain product
``F c`` and the wrench a smooth function of ``c``. Inside it the commands for a wrench are
unique: with ``T_r = M F^T`` the wrench is ``M grad Psi(c)`` of the convex potential
``Psi(c) = sum_i k_i |m_i|^3 / 3`` (:func:`mix_solve_exact`, Newton's method with a line
search). The wrench is homogeneous of degree 2 in ``c``, so commands ``c / rho`` deliver
``tau / rho^2``: a demand whose commands use ``rho > 1`` of the limits
(:func:`mix_use`) is delivered at the share ``1 / rho^2``, direction kept.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from netpen._jit import njit

FRAME_GENERIC = 0  # ArduSub's generic branch (a custom frame, derived factors): every motor clipped
FRAME_VECTORED = 1  # output_armed_stabilizing_vectored (BlueROV2)
FRAME_VECTORED_6DOF = 2  # output_armed_stabilizing_vectored_6dof (BlueROV2 Heavy)

X_AXIS, Y_AXIS, Z_AXIS, N_AXIS = 0, 1, 2, 3  # demand axis indices [X, Y, Z, N]
VERTICAL_MASK = (False, False, True, False)  # ArduSub's roll/pitch/throttle group (only Z demanded)
HORIZONTAL_MASK = (True, True, False, True)  # its yaw/forward/lateral group
ALL_MASK = (True, True, True, True)
# AP_Motors6DOF's forward_coupling_direction for motors 1..4 of the vectored frame: the pair whose
# forward command is limited going astern (-1) or ahead (+1).
FORWARD_COUPLING_DIRECTION = (-1.0, -1.0, 1.0, 1.0)

SOLVE_TOLERANCE = 1e-12  # wrench residual, as a share of the authority, at which the solve stops
SOLVE_MAX_ITERATIONS = 60
ARMIJO = 1e-4  # sufficient decrease of the line search
SHARE_BISECTIONS = 14  # a priority share that needs a search, to 2^-14 (6e-5) of its demand
USE_ROUND_OFF = 1e-9  # limits exceeded by less than this share are the solve's round-off
COMMAND_ROUND_OFF = 1e-12  # an axis command this small is the solve's round-off of zero


class MixParams(NamedTuple):
    """ArduSub's mixer on one vehicle, as the kernels read it.

    ``mode`` 0 marks a record that is not used (the brain's default thruster allocation); its
    arrays then only keep the record's type.
    """

    mode: int  # 1: the brain allocates inside ArduSub's mixer; 0: not used
    frame: int  # FRAME_* : the saturation handling of motor_commands
    factors: np.ndarray  # F, (n_thr, 4): motor command per unit axis command, columns [X, Y, Z, N]
    wrench_rows: np.ndarray  # T_r, (4, n_thr): rows X, Y, Z, N of the configuration matrix, m
    M: np.ndarray  # (4, 4): T_r = M F^T
    M_inv: np.ndarray  # (4, 4)
    forward_n: float  # full forward thrust of a thruster, N
    reverse_n: float  # full reverse thrust, N (positive)
    authority_positive_n: np.ndarray  # (4,) |wrench| of a full command on one axis, + way
    authority_negative_n: np.ndarray  # (4,) the same, - way
    authority_n: np.ndarray  # (4,) the weaker of the two
    fv_coupling_k: float  # MOT_FV_CPLNG_K (vectored frame)
    separable: bool  # vertical and horizontal motors distinct and M block diagonal between them
    js_gain: float  # JS_GAIN, (0, 1]
    js_throttle_gain: float  # JS_THR_GAIN, (0, 1]


def unused_mix_params(n_thrusters: int) -> MixParams:
    """The record of a brain that allocates to its thrusters (mode 0), of the right types.

    Parameters
    ----------
    n_thrusters : int
        The vehicle's thruster count.

    Returns
    -------
    MixParams
        Mode 0; zeros.
    """
    z4 = np.zeros(4)
    return MixParams(0, FRAME_GENERIC, np.zeros((n_thrusters, 4)), np.zeros((4, n_thrusters)), np.eye(4),
                     np.eye(4), 1.0, 1.0, z4, z4.copy(), z4.copy(), 0.0, True, 1.0, 1.0)  # fmt: skip


@njit
def axis_gains(p: MixParams, gains) -> None:
    """The largest |command| per axis, [JS_GAIN, JS_GAIN, JS_GAIN JS_THR_GAIN, JS_GAIN] (joystick.cpp).

    Parameters
    ----------
    p : MixParams
        The mixer.
    gains : numpy.ndarray, shape (4,)
        Written.
    """
    gains[0] = gains[1] = gains[3] = p.js_gain
    gains[2] = p.js_gain * p.js_throttle_gain


@njit
def thrust_n(p: MixParams, m) -> float:
    """Steady thrust of one motor command, ``k |m| m`` (netpen's thruster model, in steady state).

    Parameters
    ----------
    p : MixParams
        The mixer (forward and reverse thrust).
    m : float
        Motor command in [-1, 1].

    Returns
    -------
    float
        N.
    """
    return (p.forward_n if m >= 0.0 else p.reverse_n) * abs(m) * m


@njit
def mix_motor_commands(p: MixParams, c, out) -> None:
    """ArduSub's motor outputs for per-axis commands, with its frame's saturation handling.

    ``vectored_6dof``: the vertical and horizontal groups each divided by their largest motor
    command above 1, then summed and clipped; ``vectored``: the rear pair's forward command
    limited to ``1 - MOT_FV_CPLNG_K |throttle|``, then every motor clipped; otherwise every
    motor clipped (AP_Motors6DOF.cpp).

    Parameters
    ----------
    p : MixParams
        The mixer.
    c : numpy.ndarray, shape (4,)
        Axis commands [X, Y, Z, N]; non-finite entries count as 0, the rest clipped to [-1, 1].
    out : numpy.ndarray, shape (n_thr,)
        Written: motor commands in [-1, 1].
    """
    cc = np.empty(4)
    for j in range(4):
        v = c[j] if math.isfinite(c[j]) else 0.0
        cc[j] = min(max(v, -1.0), 1.0)
    F = p.factors
    n = F.shape[0]
    if p.frame == FRAME_VECTORED_6DOF:
        vert = np.empty(n)
        horz = np.empty(n)
        pv, ph = 1.0, 1.0
        for i in range(n):
            vert[i] = F[i, Z_AXIS] * cc[Z_AXIS]
            horz[i] = F[i, X_AXIS] * cc[X_AXIS] + F[i, Y_AXIS] * cc[Y_AXIS] + F[i, N_AXIS] * cc[N_AXIS]
            pv, ph = max(pv, abs(vert[i])), max(ph, abs(horz[i]))
        for i in range(n):
            out[i] = min(max(vert[i] / pv + horz[i] / ph, -1.0), 1.0)
        return
    limit = max(0.0, 1.0 - p.fv_coupling_k * abs(cc[Z_AXIS]))
    for i in range(n):
        forward = cc[X_AXIS]
        coupled = p.frame == FRAME_VECTORED and i < 4 and forward != 0.0
        if coupled and (forward < 0.0) == (FORWARD_COUPLING_DIRECTION[i] < 0.0):
            forward = min(max(forward, -limit), limit)
        m = F[i, X_AXIS] * forward + F[i, Y_AXIS] * cc[Y_AXIS] + F[i, Z_AXIS] * cc[Z_AXIS]
        m += F[i, N_AXIS] * cc[N_AXIS]
        out[i] = min(max(m, -1.0), 1.0)


@njit
def mix_wrench(p: MixParams, m, out) -> None:
    """Steady [X, Y, Z, N] of motor commands: ``T_r f``, ``f_i = k_i |m_i| m_i`` (2.29).

    Parameters
    ----------
    p : MixParams
        The mixer.
    m : numpy.ndarray, shape (n_thr,)
        Motor commands in [-1, 1].
    out : numpy.ndarray, shape (4,)
        Written: N, N, N, N m in {b}.
    """
    T = p.wrench_rows
    for j in range(4):
        out[j] = 0.0
    for i in range(m.shape[0]):
        f = thrust_n(p, m[i])
        for j in range(4):
            out[j] += T[j, i] * f


@njit
def _potential(p: MixParams, c, b) -> float:
    """Psi(c) - b . c, Psi = sum_i k_i |m_i|^3 / 3 with m = F c."""
    F = p.factors
    s = 0.0
    for i in range(F.shape[0]):
        m = F[i, 0] * c[0] + F[i, 1] * c[1] + F[i, 2] * c[2] + F[i, 3] * c[3]
        s += (p.forward_n if m >= 0.0 else p.reverse_n) * abs(m) ** 3 / 3.0
    return s - (b[0] * c[0] + b[1] * c[1] + b[2] * c[2] + b[3] * c[3])


@njit
def _gradient(p: MixParams, c, b, g) -> None:
    """g = F^T f(F c) - b, the gradient of the potential (its wrench error is M g)."""
    F = p.factors
    for j in range(4):
        g[j] = -b[j]
    for i in range(F.shape[0]):
        f = thrust_n(p, F[i, 0] * c[0] + F[i, 1] * c[1] + F[i, 2] * c[2] + F[i, 3] * c[3])
        for j in range(4):
            g[j] += F[i, j] * f


@njit
def _residual(p: MixParams, g) -> float:
    """The wrench error of a gradient, max_j |(M g)_j| / authority_j."""
    r = 0.0
    for j in range(4):
        e = p.M[j, 0] * g[0] + p.M[j, 1] * g[1] + p.M[j, 2] * g[2] + p.M[j, 3] * g[3]
        r = max(r, abs(e) / p.authority_n[j])
    return r


@njit
def mix_solve_exact(p: MixParams, tau, guess, out) -> None:
    """Axis commands whose unsaturated mix ``F c`` delivers ``tau`` (no limits here).

    Minimises ``Psi(c) - (M^-1 tau) . c`` (module docstring) by Newton's method with an Armijo
    line search, on ``tau / size`` (``size`` its largest share of an axis's authority; the
    wrench is homogeneous of degree 2, so the commands scale by ``sqrt(size)``).

    Parameters
    ----------
    p : MixParams
        The mixer (its factors span the wrench rows).
    tau : numpy.ndarray, shape (4,)
        [X, Y, Z, N], N and N m, {b}.
    guess : numpy.ndarray, shape (4,)
        Commands of a nearby wrench to start from (all zero: each axis on its own).
    out : numpy.ndarray, shape (4,)
        Written: the commands.
    """
    size = 0.0
    for j in range(4):
        size = max(size, abs(tau[j]) / p.authority_n[j])
    if size == 0.0:
        for j in range(4):
            out[j] = 0.0
        return
    root = math.sqrt(size)
    t = np.empty(4)
    for j in range(4):
        t[j] = tau[j] / size
    b = p.M_inv @ t
    c = np.empty(4)
    warm = False
    for j in range(4):
        warm = warm or guess[j] != 0.0
    for j in range(4):
        if warm:
            c[j] = guess[j] / root
        else:  # each axis on its own: exact one axis at a time
            auth = p.authority_positive_n[j] if t[j] >= 0.0 else p.authority_negative_n[j]
            c[j] = math.copysign(math.sqrt(abs(t[j]) / auth), t[j]) if t[j] != 0.0 else 0.0
    F = p.factors
    n = F.shape[0]
    grad, g_trial, trial = np.empty(4), np.empty(4), np.empty(4)
    phi = _potential(p, c, b)
    _gradient(p, c, b, grad)
    H = np.empty((4, 4))
    for _ in range(SOLVE_MAX_ITERATIONS):
        err = _residual(p, grad)
        if err < SOLVE_TOLERANCE:
            break
        for r in range(4):
            for q in range(4):
                H[r, q] = 0.0
        for i in range(n):
            m = F[i, 0] * c[0] + F[i, 1] * c[1] + F[i, 2] * c[2] + F[i, 3] * c[3]
            w = 2.0 * (p.forward_n if m >= 0.0 else p.reverse_n) * abs(m)
            for r in range(4):
                for q in range(4):
                    H[r, q] += F[i, r] * w * F[i, q]
        # A motor at rest has no curvature; a little damping keeps the step defined there (the
        # line search on the convex potential makes progress from any point).
        trace = H[0, 0] + H[1, 1] + H[2, 2] + H[3, 3]
        for r in range(4):
            H[r, r] += 1e-12 * trace + 1e-15
        step = -np.linalg.solve(H, grad)
        slope = grad[0] * step[0] + grad[1] * step[1] + grad[2] * step[2] + grad[3] * step[3]
        a = 1.0
        phi_trial = phi
        while True:
            for j in range(4):
                trial[j] = c[j] + a * step[j]
            phi_trial = _potential(p, trial, b)
            _gradient(p, trial, b, g_trial)
            # Armijo on the potential; near the solution its change drowns in round-off, so a
            # step that shrinks the wrench error is taken too.
            if phi_trial <= phi + ARMIJO * a * slope or _residual(p, g_trial) < err or a < 1e-12:
                break
            a *= 0.5
        for j in range(4):
            c[j], grad[j] = trial[j], g_trial[j]
        phi = phi_trial
    for j in range(4):
        out[j] = c[j] * root


@njit
def mix_use(p: MixParams, c, mask, gains) -> float:
    """How much of ArduSub's linear range a group's commands use (1: a limit reached).

    The largest of |m_i| over the group's motors (``m = F c`` over the group's axes), |c_j| / g_j
    over its axes and, on the ``vectored`` frame with X in the group, |c_X| over the
    forward/vertical decoupling limit ``1 - MOT_FV_CPLNG_K |c_Z|`` (Z's command as given: the
    vertical group is served first). Homogeneous of degree 1 in the group's commands.

    Parameters
    ----------
    p : MixParams
        The mixer.
    c : numpy.ndarray, shape (4,)
        Axis commands [X, Y, Z, N].
    mask : tuple of 4 bool
        The group's axes.
    gains : numpy.ndarray, shape (4,)
        Largest |command| per axis (:func:`axis_gains`).

    Returns
    -------
    float
        rho >= 0 (inf: a forward command where the decoupling allows none).
    """
    F = p.factors
    rho = 0.0
    for i in range(F.shape[0]):
        m = 0.0
        touched = False
        for j in range(4):
            if mask[j]:
                m += F[i, j] * c[j]
                touched = touched or F[i, j] != 0.0
        if touched:
            rho = max(rho, abs(m))
    for j in range(4):
        if mask[j]:
            rho = max(rho, abs(c[j]) / gains[j])
    # a forward command of round-off size is none: with Z at full command the decoupling allows
    # no forward command at all, and a solve leaves ~1e-17 there
    if p.frame == FRAME_VECTORED and mask[X_AXIS] and abs(c[X_AXIS]) > COMMAND_ROUND_OFF:
        limit = max(0.0, 1.0 - p.fv_coupling_k * abs(c[Z_AXIS]))
        rho = max(rho, abs(c[X_AXIS]) / limit if limit > 0.0 else math.inf)
    return rho


@njit
def _scale_group(p: MixParams, c, mask, gains) -> float:
    """Scale a group's commands into the linear range (direction kept); the share of its wrench
    left, 1 / rho^2 (degree-2 homogeneity), or 1."""
    rho = mix_use(p, c, mask, gains)
    if rho <= 1.0:
        return 1.0
    for j in range(4):
        if mask[j]:
            c[j] = c[j] / rho if math.isfinite(rho) else 0.0
    return 1.0 / (rho * rho) if rho > 1.0 + USE_ROUND_OFF else 1.0


@njit
def _largest_share(p: MixParams, base, extra, c, mask, gains) -> float:
    """The largest s in [0, 1] with the commands of ``base + s extra`` inside the linear range
    (``mask``'s group; ``c`` holds base's commands in, the chosen commands out): s = 1 when it
    fits, else by bisection. Each solve starts afresh (each axis on its own): a start with a
    group at rest has no curvature there, and Newton's damped first step would stall."""
    trial_tau, trial, cold = np.empty(4), np.empty(4), np.zeros(4)
    for j in range(4):
        trial_tau[j] = base[j] + extra[j]
    mix_solve_exact(p, trial_tau, cold, trial)
    if mix_use(p, trial, mask, gains) <= 1.0 + USE_ROUND_OFF:
        for j in range(4):
            c[j] = trial[j]
        return 1.0
    lo, hi = 0.0, 1.0
    for _ in range(SHARE_BISECTIONS):
        mid = 0.5 * (lo + hi)
        for j in range(4):
            trial_tau[j] = base[j] + mid * extra[j]
        mix_solve_exact(p, trial_tau, cold, trial)
        # the round-off allowance too: a group that holds the vertical demand at its limit (Z served
        # first) re-solves it to 1 within round-off at every trial
        if mix_use(p, trial, mask, gains) <= 1.0 + USE_ROUND_OFF:
            lo = mid
            for j in range(4):
                c[j] = trial[j]
        else:
            hi = mid
    return lo


@njit
def mix_axis_commands(p: MixParams, tau, yaw_first, sway_share, push_x, push_y,
                      c) -> tuple[float, float, float]:  # fmt: skip
    """The axis commands of the ``"ardusub"`` allocation: the brain's priorities inside ArduSub's
    linear range (see :func:`allocate_ardusub_into`).

    Parameters
    ----------
    p : MixParams
        The mixer and its gains.
    tau : numpy.ndarray, shape (4,)
        Demanded [X, Y, Z, N], N and N m, {b}; non-finite entries count as 0.
    yaw_first : bool
        Serve the yaw moment before the horizontal force (escape).
    sway_share : float
        Below 1 (without ``yaw_first``): surge, yaw and this share of sway first.
    push_x, push_y : float
        The part of [X, Y] served right after the vertical demand (the safety floor's push), N.
    c : numpy.ndarray, shape (4,)
        Written: the axis commands [X, Y, Z, N].

    Returns
    -------
    horizontal_scale, vertical_scale, surge_scale : float
        As :func:`~netpen.brain.allocation.allocate_into`.
    """
    gains = np.empty(4)
    axis_gains(p, gains)
    t = np.empty(4)
    for j in range(4):
        t[j] = tau[j] if math.isfinite(tau[j]) else 0.0
    zero = np.zeros(4)
    vertical = np.zeros(4)
    vertical[Z_AXIS] = t[Z_AXIS]
    horizontal = t.copy()
    horizontal[Z_AXIS] = 0.0
    # vertical first: Z alone, scaled into the range (over every axis when the groups share motors)
    v_mask = VERTICAL_MASK if p.separable else ALL_MASK
    mix_solve_exact(p, vertical, zero, c)
    s_v = _scale_group(p, c, v_mask, gains)
    base = vertical * s_v
    h_mask = HORIZONTAL_MASK if p.separable else ALL_MASK
    pushed = push_x != 0.0 or push_y != 0.0
    if pushed:  # the floor's push before everything it yields to
        push = np.zeros(4)
        push[X_AXIS], push[Y_AXIS] = push_x, push_y
        base = base + _largest_share(p, base, push, c, h_mask, gains) * push
        horizontal[X_AXIS] -= push_x
        horizontal[Y_AXIS] -= push_y
    if yaw_first or sway_share < 1.0:
        first, rest = horizontal.copy(), np.zeros(4)
        if yaw_first:  # the yaw moment, then the horizontal force with what is left
            first[X_AXIS] = first[Y_AXIS] = 0.0
            rest[X_AXIS], rest[Y_AXIS] = horizontal[X_AXIS], horizontal[Y_AXIS]
        else:  # [X, kappa Y, N], then [0, (1 - kappa) Y, 0]
            kappa = max(sway_share, 0.0)
            first[Y_AXIS] = kappa * horizontal[Y_AXIS]
            rest[Y_AXIS] = (1.0 - kappa) * horizontal[Y_AXIS]
        s_first = _largest_share(p, base, first, c, h_mask, gains)
        base = base + s_first * first
        s_rest = _largest_share(p, base, rest, c, h_mask, gains)
        if yaw_first:
            return s_rest, s_v, s_rest
        return min(s_first, s_rest), s_v, s_first
    if p.separable and not pushed:  # the horizontal group on its own: its share in closed form
        h = np.empty(4)
        mix_solve_exact(p, horizontal, zero, h)
        c[X_AXIS], c[Y_AXIS], c[N_AXIS] = h[X_AXIS], h[Y_AXIS], h[N_AXIS]
        s_h = _scale_group(p, c, h_mask, gains)
        return s_h, s_v, s_h
    s_h = _largest_share(p, base, horizontal, c, h_mask, gains)
    return s_h, s_v, s_h


@njit
def allocate_ardusub_into(p: MixParams, tau, yaw_first, sway_share, push_x, push_y, forces, commands,
                          achieved):  # fmt: skip
    """The saturating allocation (2.29) inside ArduSub's mixer, into ``forces``, ``commands``, ``achieved``.

    The same priorities as :func:`~netpen.brain.allocation.allocate_into`: the vertical demand
    first, then the safety floor's push, then the horizontal demand [X, Y, N] at the largest
    share whose commands stay in ArduSub's linear range (direction kept; :func:`mix_use`), or
    with ``yaw_first`` the yaw moment before the horizontal force, or with ``sway_share`` < 1
    surge, yaw and that share of sway before the rest of sway. The feasible set is ArduSub's at
    the record's gains: what the live runner's sticks
    (:meth:`netpen.sil.mixer.ArduSubMixer.sticks_for`) deliver whole.
    The thruster commands are ArduSub's motor commands for those axis commands, so the wrench
    the brain reports is the one ArduSub's mixer delivers. Thruster failures are not seen
    (ArduSub mixes over every motor).

    Parameters
    ----------
    p : MixParams
        The mixer and its gains (``mode`` 1).
    tau : numpy.ndarray, shape (4,)
        Demanded [X, Y, Z, N], N and N m, body frame.
    yaw_first : bool
        Serve the yaw moment before the horizontal force (escape).
    sway_share : float
        Below 1: surge, yaw and this share of sway before the rest of sway; >= 1 one common scale.
    push_x, push_y : float
        The part of [X, Y] served right after the vertical demand (the floor's push), N.
    forces : numpy.ndarray, shape (n_thr,)
        Output: steady thrust of each thruster, N.
    commands : numpy.ndarray, shape (n_thr,)
        Output: ArduSub's motor commands in [-1, 1].
    achieved : numpy.ndarray, shape (4,)
        Output: the delivered [X, Y, Z, N], N and N m.

    Returns
    -------
    horizontal_scale, vertical_scale, surge_scale : float
        The shares of the horizontal, vertical and surge-first demands delivered, in [0, 1].
    """
    c = np.empty(4)
    s_h, s_v, s_x = mix_axis_commands(p, tau, yaw_first, sway_share, push_x, push_y, c)
    mix_motor_commands(p, c, commands)
    for i in range(commands.shape[0]):
        forces[i] = thrust_n(p, commands[i])
    mix_wrench(p, commands, achieved)
    return s_h, s_v, s_x
