"""The safety floor under every task: the commanded wrench never drives the vehicle into the net.

A control-barrier-function filter on the horizontal force [X, Y], from the brain's own
measurements and its own vehicle model. Along the net normal n (body frame, toward the net) it
keeps the stopping-distance barrier

    h_s = d - d_min - k_w sigma_w - max(v_c, 0)^2 / (2 a)                      (S.1)

non-negative, where d is the nearer of the net estimate's distance and the raw beam returns
projected on n that the last three pings agree on (a bad estimate cannot hide a near net, and a
fish's echo in one ping does not push the vehicle off it), v_c the closing speed along n
(the DVL's velocity over ground, else the distance's rate), sigma_w the sea laws' measured wave
excursion (:func:`~netpen.brain.sea.wave_excursion_m`; 0 without them) and

    a = (F_away - D_n(c_n)) / m_n                                              (S.2)

the deceleration the thrusters can hold away from the net: F_away the allocation's force along
-n (its share ``authority_fraction`` left for heading and depth), c_n the estimated current onto
the net, m_n and D_n the brain's mass (rigid body + added) and damping (2.24) along n. The
filter requires dh_s/dt >= -gamma h_s, which for the closing acceleration reads

    dv_c/dt <= a (gamma h_s - v_c) / max(v_c, v_min)                          (S.3)

(v_min keeps the bound finite at rest: at v_c <= 0 the stopping term is zero and (S.3) turns
into a spring on h_s that pushes back once the floor is crossed). With m_n dv_c/dt = F_n -
D_n(v_c - c_n), the force toward the net is bounded by

    F_n <= m_n a (gamma h_s - v_c) / max(v_c, v_min) + min(D_n(v_c - c_n), 0)  (S.4)

The damping counts only where it pushes toward the net (the current's push): the braking drag
of the brain's model is not relied on, so a model that overestimates damping cannot make the
floor unsafe. Where (S.4) binds, the excess toward-net force is removed (and an away force added
down to -F_away); when an away force is needed, the tangential force yields in proportion
(none at the full away force). The allocator serves the away force the bound requires
(:func:`safety_push`, whether the filter or the task asked for it) before the rest of the
horizontal demand, so its saturation, which scales the horizontal demand to keep its
direction, cannot starve the push: a heading law whose yaw demand chatters at the thrusters'
limit (the super-twisting law's adaptive gain wound up) would otherwise leave a few per cent
of it. The yaw moment is never cut (it gets what the push leaves): the floor turns the bow
onto the net while it pushes (below), and where the sea is beyond the vehicle the way out is
the turn that puts the ahead thrust into the current. Far from the net (S.4) does not bind and
the wrench passes bit for bit.

The filter's margin ``authority_fraction`` of the away thrust is what it brakes with. Inside
the barrier (h_s < 0: a wave, the thrusters' lag or a model error took the vehicle past what
(S.3) planned) the required push grows to the whole away thrust F_full = F_away /
``authority_fraction`` over :data:`SAFETY_BREACH_M`,

    F_n <= -F_full min(1, -h_s / h_breach)                                      (S.5)

where that is stronger than (S.4) (deep in the barrier (S.4) asks for only about m gamma v_c / 2
where the current leaves little deceleration): the heading and the depth can wait, the net
cannot.

Which axis acts: the filter pushes along -n. With the net within :data:`FACE_NET_MAX_RAD` of
the bow it also turns the bow onto the normal while it requires an away push
(:func:`safety_heading_rad`, in proportion to the push): a task's bow offset (the inspection's
10 deg) turns part of the reverse thrust along the net, and squared up the vehicle holds the
most current it can with the net in the forward DVL's view. That squared-up holding speed is
``limit_mps``, the sea beyond the vehicle. Turning the stern to the net would give the
stronger forward thrust, but the forward-looking DVL would lose the net while turning and
after, and a turn near the net sweeps the stern toward it. The floor keeps its eyes on the net;
where the reverse thrust cannot hold the current, the mission's escape turns the bow upstream
and leaves with forward thrust (:data:`~netpen.brain.mission_events.EventCode.ESCAPE_CURRENT`).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from netpen._jit import njit
from netpen.frames import wrap_angle

# the allocator's horizontal authority (the thrusters' own, or ArduSub's mixer's at its gains)
# sampled every 5 degrees of body angle
AUTHORITY_DIRECTIONS = 72
SAFETY_MIN_SPEED_MPS = 0.05  # v_min of (S.3)
SAFETY_MIN_DECEL_MPS2 = 0.01  # a floor on a of (S.2): beyond the vehicle the stopping term still grows
SAFETY_RATE_TIME_S = 0.5  # the distance rate's low-pass (the closing speed without a velocity)
SAFETY_MAX_RATE_MPS = 1.0  # a faster distance rate is a jump between sources, not motion
SAFETY_BREACH_M = 0.25  # how far into the barrier (h_s < 0) the push reaches the whole away thrust (S.5)
# the net this near the bow: the floor squares the bow up to it while it pushes (the DVL's beams
# are 25 deg off the boresight, so the net is still in view at this angle)
FACE_NET_MAX_RAD = math.radians(45.0)
# The raw returns count when the net was that near in this many pings in a row: an early echo
# from fish comes and goes from ping to ping (a school moves, and the beams' echoes are drawn
# independently each ping in netpen.world.sensors), the net stays.
SAFETY_RAW_PINGS = 3
SAFETY_RAW_SPAN_S = 2.0  # ... all of them this young (three pings at 5 Hz take 0.4 s, at 2 Hz 1 s)


class SafetyParams(NamedTuple):
    """The safety floor's parameters: the scenario's ``[safety]`` keys, then the brain's own model
    (filled by :class:`~netpen.brain.actuation.ControlStage` from its vehicle and allocator)."""

    enabled: bool = True
    min_distance_m: float = 1.0  # d_min of (S.1)
    gamma_per_s: float = 0.5  # gamma of (S.3): how fast h_s may shrink
    authority_fraction: float = 0.9  # share of the horizontal authority the floor counts on
    wave_sigmas: float = 2.0  # k_w of (S.1)
    beyond_s: float = 5.0  # the current beyond the vehicle this long: the mission leaves
    mass_kg: tuple[float, float] = (144.0, 162.0)  # M_11, M_22 = M_RB + M_A of surge, sway
    damping_linear: tuple[float, float] = (250.0, 200.0)  # D_l of surge, sway (2.24)
    damping_quadratic: tuple[float, float] = (350.0, 350.0)  # D_q of surge, sway
    # [m, k]: max force along body angle 2 pi k / K, N (K = AUTHORITY_DIRECTIONS), of the allocation
    # without the thrusters of failure mask m (the one the brain switches to; row 0 healthy)
    authority_n: np.ndarray = np.ones((1, AUTHORITY_DIRECTIONS))
    # how long a task that leaves the net blind pushes away before it holds station (leave_push_s)
    leave_push_s: float = 12.0


class SafetyBound(NamedTuple):
    """What :func:`safety_bound` found this tick."""

    alpha_rad: float  # body angle of the net normal toward the net (NaN: no net, no bound)
    bound_n: float  # max force toward the net (S.4), N
    away_n: float  # F_away of (S.2), N
    margin_m: float  # h_s of (S.1), m
    closing_mps: float  # v_c, m/s
    onto_mps: float  # c_n: the estimated current onto the net, m/s (0: no estimate)
    limit_mps: float  # the current onto the net the whole away thrust holds, m/s


NO_BOUND = SafetyBound(math.nan, math.inf, math.nan, math.nan, math.nan, math.nan, math.nan)


@njit
def authority_along_n(p: SafetyParams, angle_rad, row: int = 0) -> float:
    """The allocator's horizontal force along a body direction, linear between samples.

    Parameters
    ----------
    p : SafetyParams
        The floor's parameters (``authority_n``).
    angle_rad : float
        Body angle of the direction (0: ahead, pi/2: starboard), rad.
    row : int, optional
        Which allocation: 0 healthy, 1 + i thruster i failed (:func:`failure_row`).

    Returns
    -------
    float
        The force, N.
    """
    k = AUTHORITY_DIRECTIONS
    x = (angle_rad % (2.0 * math.pi)) / (2.0 * math.pi) * k
    i = int(x) % k
    f = x - math.floor(x)
    return (1.0 - f) * p.authority_n[row, i] + f * p.authority_n[row, (i + 1) % k]


@njit
def failure_row(p: SafetyParams, failed_mask) -> int:
    """The row of ``authority_n`` for the thrusters the ESC telemetry reports failed.

    Parameters
    ----------
    p : SafetyParams
        The floor's parameters.
    failed_mask : float
        Bit i set: thruster i failed.

    Returns
    -------
    int
        The mask itself, the row of the allocation the brain switches to; 0 (healthy) with none,
        or where the table has that row only (ArduSub's mixer mixes over every motor).
    """
    mask = int(failed_mask)
    return mask if 0 < mask < p.authority_n.shape[0] else 0


@njit
def damping_n(dl, dq, v_mps) -> float:
    """D_n(v) = D_l v + D_q v |v|, the damping force along a direction (2.24).

    Parameters
    ----------
    dl, dq : float
        Linear (N s/m) and quadratic (N s^2/m^2) damping along it.
    v_mps : float
        Velocity through the water along it, m/s.

    Returns
    -------
    float
        The force, N.
    """
    return dl * v_mps + dq * v_mps * abs(v_mps)


# how far a task that leaves the net blind pushes away from it before it holds station, m: well
# past the floor and the stopping distance, well short of the far side of a pen (20 m and more)
LEAVE_CLEAR_M = 5.0


def leave_push_s(mass_kg: float, dl: float, dq: float, escape_force_n: float) -> float:
    """How long the escape push takes a vehicle :data:`LEAVE_CLEAR_M` from the net, by the brain's
    own model: the distance at the steady speed the push holds through the water (2.24), plus the
    time constant M / D_l of reaching it.

    Parameters
    ----------
    mass_kg : float
        M_11 = M_RB + M_A of surge, kg.
    dl, dq : float
        Linear and quadratic damping of surge, N s/m and N s^2/m^2.
    escape_force_n : float
        The escape push, N.

    Returns
    -------
    float
        The time, s (infinite without a push).
    """
    speed = holdable_speed_mps(dl, dq, escape_force_n)
    return LEAVE_CLEAR_M / speed + mass_kg / dl if speed > 0.0 else math.inf


@njit
def holdable_speed_mps(dl, dq, force_n) -> float:
    """The current a force holds a vehicle at rest against: D_n(c) = F.

    Parameters
    ----------
    dl, dq : float
        Linear and quadratic damping, N s/m and N s^2/m^2.
    force_n : float
        The force, N.

    Returns
    -------
    float
        c, m/s.
    """
    if force_n <= 0.0:
        return 0.0
    if dq <= 0.0:
        return force_n / dl
    return (-dl + math.sqrt(dl * dl + 4.0 * dq * force_n)) / (2.0 * dq)


@njit
def stopping_distance_m(closing_mps, decel_mps2) -> float:
    """The distance to stop a closing speed at a constant deceleration: v^2 / (2 a), (S.1).

    Parameters
    ----------
    closing_mps : float
        v_c, m/s (not closing: 0).
    decel_mps2 : float
        a, m/s^2.

    Returns
    -------
    float
        The distance, m.
    """
    v = max(closing_mps, 0.0)
    return v * v / (2.0 * decel_mps2)


@njit
def safety_bound(p: SafetyParams, d_m, alpha_rad, closing_mps, onto_mps, wave_m, row: int = 0) -> SafetyBound:
    """The bound (S.4) on the force toward the net.

    Parameters
    ----------
    p : SafetyParams
        The floor's parameters.
    d_m : float
        Distance CO -> net along the normal, m.
    alpha_rad : float
        Body angle of the normal toward the net, rad.
    closing_mps : float
        v_c, m/s (positive: closing).
    onto_mps : float
        c_n, the current onto the net, m/s.
    wave_m : float
        sigma_w, the measured wave excursion, m.
    row : int, optional
        The allocation's authority row (:func:`failure_row`; 0: healthy).

    Returns
    -------
    SafetyBound
        The bound and what it was made of.
    """
    m, dl, dq = _along(p, alpha_rad)
    full_away = authority_along_n(p, alpha_rad + math.pi, row)
    away = p.authority_fraction * full_away
    hold = damping_n(dl, dq, onto_mps) if onto_mps > 0.0 else 0.0
    a = max((away - hold) / m, SAFETY_MIN_DECEL_MPS2)  # (S.2)
    h = d_m - p.min_distance_m - p.wave_sigmas * wave_m - stopping_distance_m(closing_mps, a)  # (S.1)
    accel = a * (p.gamma_per_s * h - closing_mps) / max(closing_mps, SAFETY_MIN_SPEED_MPS)  # (S.3)
    bound = m * accel + min(damping_n(dl, dq, closing_mps - onto_mps), 0.0)  # (S.4)
    if h < 0.0:  # (S.5): breached, the whole away thrust over SAFETY_BREACH_M
        bound = min(bound, -full_away * min(1.0, -h / SAFETY_BREACH_M))
    # beyond the vehicle is where even the whole away thrust cannot hold the current, at the
    # heading the floor turns to (squared up to a net near the bow, safety_heading_rad)
    alpha_hold = 0.0 if abs(wrap_angle(alpha_rad)) <= FACE_NET_MAX_RAD else alpha_rad
    _, dl_h, dq_h = _along(p, alpha_hold)
    limit = holdable_speed_mps(dl_h, dq_h, authority_along_n(p, alpha_hold + math.pi, row))
    return SafetyBound(alpha_rad, max(bound, -full_away), away, h, closing_mps, onto_mps, limit)


@njit
def _along(p: SafetyParams, alpha_rad) -> tuple[float, float, float]:
    """The brain's mass, linear and quadratic damping along a body direction (surge and sway)."""
    ca, sa = math.cos(alpha_rad), math.sin(alpha_rad)
    c2, s2 = ca * ca, sa * sa
    return (p.mass_kg[0] * c2 + p.mass_kg[1] * s2, p.damping_linear[0] * c2 + p.damping_linear[1] * s2,
            p.damping_quadratic[0] * c2 + p.damping_quadratic[1] * s2)  # fmt: skip


@njit
def safety_apply(b: SafetyBound, tau) -> float:
    """Enforce the bound on the demanded [X, Y, Z, N] in place (the module docstring).

    Parameters
    ----------
    b : SafetyBound
        This tick's bound.
    tau : numpy.ndarray, shape (4,)
        The demand, N and N m, {b}; X and Y changed where the bound binds (Z and N never).

    Returns
    -------
    float
        The force the filter moved away from the net along the normal, N (0: inactive).
    """
    if math.isnan(b.alpha_rad):
        return 0.0
    ca, sa = math.cos(b.alpha_rad), math.sin(b.alpha_rad)
    toward = tau[0] * ca + tau[1] * sa
    if toward <= b.bound_n:
        return 0.0
    tangential = -tau[0] * sa + tau[1] * ca
    if b.bound_n < 0.0:  # the away push first: the tangential force yields in proportion
        tangential *= max(0.0, 1.0 + b.bound_n / b.away_n)
    tau[0] = b.bound_n * ca - tangential * sa
    tau[1] = b.bound_n * sa + tangential * ca
    return toward - b.bound_n


@njit
def safety_heading_rad(b: SafetyBound, normal_rad, psi_d_rad) -> float:
    """The heading reference under the floor: the task's, turned toward the net normal in
    proportion to the away push the bound requires (the module docstring).

    Parameters
    ----------
    b : SafetyBound
        This tick's bound.
    normal_rad : float
        The net normal's heading toward the net, rad, NED.
    psi_d_rad : float
        The task's heading reference, rad, NED.

    Returns
    -------
    float
        psi_d, rad: the task's where the bound requires no push or the net is not near the bow
        (beyond :data:`FACE_NET_MAX_RAD` of it), the normal at the full push.
    """
    if not b.bound_n < 0.0 or abs(wrap_angle(b.alpha_rad)) > FACE_NET_MAX_RAD:
        return psi_d_rad
    share = min(1.0, -b.bound_n / b.away_n)
    return wrap_angle(psi_d_rad + share * wrap_angle(normal_rad - psi_d_rad))


@njit
def safety_push(b: SafetyBound, turning: bool = False) -> tuple[float, float]:
    """The away push the bound requires, in {b}: the part of the filtered [X, Y] that the
    allocator serves before the rest of the horizontal demand (the module docstring).

    A negative bound requires an away force of at least -bound along the normal; after
    :func:`safety_apply` the demand holds it whether the filter changed the demand or the task
    already asked for more, and saturation must not take it back: that share comes first, up
    to the braking share F_away (beyond it, inside the barrier, the rest of the push shares
    the allocator's scale with the yaw moment, which must still square the bow up).

    Parameters
    ----------
    b : SafetyBound
        This tick's bound.
    turning : bool
        The sea is beyond the vehicle: no push first, the turn into the current comes first.

    Returns
    -------
    tuple of float
        (X, Y) of the push, N, {b}; (0, 0) without a bound, with a bound that only caps the
        force toward the net (>= 0), or where the sea is beyond the vehicle.
    """
    if turning or not b.bound_n < 0.0:  # NaN alpha comes with an infinite bound
        return 0.0, 0.0
    # at most the braking share first: the rest of the authority is the heading's, to square up
    push = max(b.bound_n, -b.away_n)
    return push * math.cos(b.alpha_rad), push * math.sin(b.alpha_rad)


@njit
def nearest_return_m(hits_x_m, hits_y_m, alpha_rad) -> float:
    """The second-nearest beam hit projected on the normal: the distance from the CO to the plane
    through it (inf: fewer than two valid hits). Two beams must agree that the net is that near,
    as for the mission's back-off, so one fish echo does not push the vehicle off the net.

    Parameters
    ----------
    hits_x_m, hits_y_m : array of float, shape (4,)
        The last ping's hit points, m, {b} (NaN: invalid beam).
    alpha_rad : float
        Body angle of the normal toward the net, rad.

    Returns
    -------
    float
        The distance, m.
    """
    ca, sa = math.cos(alpha_rad), math.sin(alpha_rad)
    nearest, second = math.inf, math.inf
    for j in range(4):
        if math.isfinite(hits_x_m[j]) and math.isfinite(hits_y_m[j]):
            d = hits_x_m[j] * ca + hits_y_m[j] * sa
            if d < nearest:
                nearest, second = d, nearest
            elif d < second:
                second = d
    return second


@njit
def confirmed_return_m(pings_m, ping_ts, t_s, closing_mps) -> float:
    """The distance the last :data:`SAFETY_RAW_PINGS` pings agree the net is at least that near:
    the farthest of their nearest returns, each moved by what the vehicle closed since its ping.

    Parameters
    ----------
    pings_m : array of float, shape (SAFETY_RAW_PINGS,)
        Each ping's :func:`nearest_return_m`, m, newest first (NaN: no ping yet).
    ping_ts : array of float, shape (SAFETY_RAW_PINGS,)
        Their times, s.
    t_s : float
        Now, s.
    closing_mps : float
        v_c, m/s (only closing moves the returns nearer).

    Returns
    -------
    float
        The distance, m (inf: fewer pings within :data:`SAFETY_RAW_SPAN_S`, or one saw no net).
    """
    far = -math.inf
    for i in range(SAFETY_RAW_PINGS):
        if not (t_s - ping_ts[i] <= SAFETY_RAW_SPAN_S):  # also NaN: no such ping yet
            return math.inf
        far = max(far, pings_m[i] - max(closing_mps, 0.0) * (t_s - ping_ts[i]))
    return far


@njit
def normal_angle_rad(have_estimate, net_heading_rad, psi_rad) -> float:
    """Body angle of the normal toward the net: the estimate's, else the boresight.

    Parameters
    ----------
    have_estimate : bool
        Whether there is a net estimate.
    net_heading_rad : float
        Its normal's heading toward the net, rad, NED.
    psi_rad : float
        The vehicle's heading, rad, NED.

    Returns
    -------
    float
        The angle, rad.
    """
    return wrap_angle(net_heading_rad - psi_rad) if have_estimate else 0.0
