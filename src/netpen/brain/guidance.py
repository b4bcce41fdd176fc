"""Guidance for a fully actuated ROV (chapter 7).

The ROV holds its heading at a chosen angle alpha to the path (on the net
normal for net following, (7.1)) and crabs: the crosstrack error turns into
surge and sway references, (7.2) with absolute or (7.10) with relative
velocities and integral action. A speed supervisor (7.14) and a thrust-limited
speed governor can slow the along-path motion.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal, NamedTuple

from netpen._jit import njit
from netpen.brain.references import References
from netpen.frames import wrap_angle

Direction = Literal["starboard", "port"]


def side_angle(direction: Direction) -> float:
    """Angle alpha of (7.1): the ROV's heading relative to the path tangent.

    Parameters
    ----------
    direction : {"starboard", "port"}
        Direction of travel along the net, seen from the ROV facing it.

    Returns
    -------
    float
        alpha, rad: -pi/2 travelling to starboard, +pi/2 to port.
    """
    return side_angle_rad(direction == "starboard")


@njit
def side_angle_rad(starboard: bool) -> float:
    """:func:`side_angle` for a travel direction given as a flag.

    Parameters
    ----------
    starboard : bool
        Travelling to starboard.

    Returns
    -------
    float
        alpha, rad: -pi/2 travelling to starboard, +pi/2 to port.
    """
    return -math.pi / 2 if starboard else math.pi / 2


@njit
def path_crosstrack_m(distance_m: float, desired_m: float, starboard: bool) -> float:
    """Path-frame crosstrack y_e, positive right of travel ((7.11) with SPEC §7's sign).

    d - d_d travelling to starboard, d_d - d travelling to port.

    Parameters
    ----------
    distance_m : float
        Estimated distance d from the ROV to the net plane, m.
    desired_m : float
        Desired distance d_d, m.
    starboard : bool
        True when travelling to starboard.

    Returns
    -------
    float
        y_e, m, path frame (positive to the right of the direction of travel).
    """
    return distance_m - desired_m if starboard else desired_m - distance_m


@njit
def feedforward_term_m(psi_d_rad: float, psi_f_rad: float, rho_m: float, starboard: bool) -> float:
    """The term (7.12) adds to the path-frame crosstrack.

    rho sin(psi_d - psi_f) travelling to starboard; its sign flips with the path frame for
    port travel (SPEC §7).

    Parameters
    ----------
    psi_d_rad : float
        Desired heading on the current net plane's normal, rad, NED.
    psi_f_rad : float
        Heading of the normal of the future (look-ahead) plane, rad, NED.
    rho_m : float
        Feedforward distance rho of (7.12), m.
    starboard : bool
        True when travelling to starboard.

    Returns
    -------
    float
        The crosstrack term, m, path frame.
    """
    term = rho_m * math.sin(wrap_angle(psi_d_rad - psi_f_rad))
    return term if starboard else -term


@njit
def path_velocity(
    psi_rad: float, psi_d_rad: float, alpha_rad: float, along_mps: float, cross_mps: float
) -> tuple[float, float]:
    """Body-frame (u, v) of a velocity given in the path frame.

    The path tangent lies at -psi~ - alpha in {b}, psi~ = psi - psi_d (wrapped).

    Parameters
    ----------
    psi_rad : float
        Heading psi, rad, NED.
    psi_d_rad : float
        Desired heading psi_d, rad, NED.
    alpha_rad : float
        Heading relative to the path tangent, rad (7.1).
    along_mps : float
        Velocity along the direction of travel, m/s, path frame.
    cross_mps : float
        Velocity to the right of the direction of travel, m/s, path frame.

    Returns
    -------
    u, v : float
        Surge and sway velocity, m/s, body frame {b}.
    """
    a = -wrap_angle(psi_rad - psi_d_rad) - alpha_rad
    return (
        along_mps * math.cos(a) - cross_mps * math.sin(a),
        along_mps * math.sin(a) + cross_mps * math.cos(a),
    )


# -- speed supervision -----------------------------------------------------------------------


@dataclass(frozen=True)
class SupervisorParams:
    """Speed reduction (7.14).

    ``mode="thesis"`` scales the whole velocity reference by Gamma, so Gamma = 0 also stops
    the crosstrack correction; ``mode="safe"`` (netpen's default) scales only the along-path
    part and keeps correcting toward d_d.

    Attributes
    ----------
    enabled : bool
        Whether the supervisor acts.
    mode : {"thesis", "safe"}
        What Gamma scales.
    e_tol, e_max : float
        Gamma = 1 below e_tol, 0 above e_max, of the weighted error norm e = sqrt(e^T Q e).
    q : tuple of float
        diag(Q) for e = [y_e (m), u~ (m/s), v~ (m/s)].
    """

    enabled: bool = False
    mode: Literal["thesis", "safe"] = "safe"
    e_tol: float = 0.05
    e_max: float = 1.0
    q: tuple[float, float, float] = (1.0, 1.0, 1.0)  # diag(Q) for [y_e, u~, v~]


@njit
def speed_reduction(
    y_e: float, u_err: float, v_err: float, e_tol: float, e_max: float, q_ye: float, q_u: float, q_v: float
) -> float:
    """Speed-reduction factor Gamma of (7.14).

    e = sqrt(e^T Q e), e = [y_e, u~, v~], Q = diag(q_ye, q_u, q_v); Gamma = 1 below e_tol,
    0 above e_max, linear in between.

    Parameters
    ----------
    y_e : float
        Crosstrack, m, path frame.
    u_err, v_err : float
        Surge and sway velocity errors u - u_d, v - v_d, m/s, body frame.
    e_tol, e_max : float
        Thresholds on the weighted error norm e (mixed units, as weighted by Q).
    q_ye, q_u, q_v : float
        Diagonal of Q.

    Returns
    -------
    float
        Gamma in [0, 1].
    """
    e = math.sqrt(q_ye * y_e**2 + q_u * u_err**2 + q_v * v_err**2)
    if e < e_tol:
        return 1.0
    if e > e_max:
        return 0.0
    return (e_max - e) / (e_max - e_tol)


@dataclass(frozen=True)
class SpeedGovernorParams:
    """Parameters of the thrust-limited speed governor (:class:`ThrustLimitedSpeed`).

    Attributes
    ----------
    enabled : bool
        Whether the governor acts.
    slowdown_time_s : float
        While saturated at horizontal scale s, the speed scale falls at (1 - s) / T per s; T in s.
    recovery_time_s : float
        Time to recover from scale 0 to 1 once not saturated, s.
    """

    enabled: bool = True
    slowdown_time_s: float = 1.0  # U_d falls at (1 - s) / T per second while saturated
    recovery_time_s: float = 20.0  # and recovers from 0 to full in this time once not


class GovernorParams(NamedTuple):
    """:class:`SpeedGovernorParams` as the compiled law reads them."""

    enabled: bool
    slowdown_time_s: float
    recovery_time_s: float


@njit
def governor_step(p: GovernorParams, scale: float, horizontal_scale: float, dt_s: float) -> float:
    """The thrust-limited speed scale after one tick (see :class:`ThrustLimitedSpeed`).

    Parameters
    ----------
    p : GovernorParams
        The governor's parameters.
    scale : float
        Speed scale of the previous tick, in [0, 1].
    horizontal_scale : float
        Factor s in (0, 1] by which the allocation shrank the horizontal force demand.
    dt_s : float
        Time step, s.

    Returns
    -------
    float
        New speed scale in [0, 1] (unchanged when disabled).
    """
    if not p.enabled:
        return scale
    if horizontal_scale < 1.0 - 1e-9:
        scale -= dt_s * (1.0 - horizontal_scale) / p.slowdown_time_s
    else:
        scale += dt_s / p.recovery_time_s
    return min(1.0, max(0.0, scale))


def governor_params(p: SpeedGovernorParams) -> GovernorParams:
    """The compiled governor's record for ``p``.

    Parameters
    ----------
    p : SpeedGovernorParams
        The governor's parameters.

    Returns
    -------
    GovernorParams
        The record :func:`governor_step` reads.
    """
    return GovernorParams(bool(p.enabled), float(p.slowdown_time_s), float(p.recovery_time_s))


class ThrustLimitedSpeed:
    """Yields along-path speed to distance keeping when the thrusters run out.

    The allocation keeps the direction of the demanded horizontal force and
    shrinks it by s < 1 when a thruster saturates. Shrinking it evenly also
    takes force from the distance-keeping demand, so in a strong current the
    ROV would drift toward (or away from) the net to buy along-net speed. This
    governor lowers the speed scale (U_d,eff = scale U_d) while the horizontal
    demand saturates and lets it recover slowly once it does not. It composes
    with the thesis's speed supervisor (7.14), which reacts to tracking errors.

    Parameters
    ----------
    params : SpeedGovernorParams
        Rates of slowdown and recovery.
    """

    def __init__(self, params: SpeedGovernorParams):
        self.params = params
        self.record = governor_params(params)
        self.reset()

    def reset(self) -> None:
        """Restore the full speed scale (1)."""
        self.scale = 1.0

    def update(self, horizontal_scale: float, dt_s: float) -> float:
        """Advance the speed scale by one tick (:func:`governor_step`).

        Parameters
        ----------
        horizontal_scale : float
            Factor in (0, 1] by which the allocation shrank the horizontal force demand.
        dt_s : float
            Time step, s.

        Returns
        -------
        float
            The new speed scale in [0, 1].
        """
        self.scale = governor_step(self.record, self.scale, horizontal_scale, dt_s)
        return self.scale


# -- the LOS law with supervisors and integral action ------------------------------------------


@dataclass(frozen=True)
class GuidanceParams:
    """Parameters of net-following guidance (chapter 7).

    Attributes
    ----------
    distance_m : float
        Desired distance d_d to the net, m.
    speed_mps : float
        Desired along-path speed U_d (U_rd with relative velocities), m/s.
    depth_m : float
        Desired depth z_d, m (NED, down positive).
    direction : {"starboard", "port"}
        Direction of travel along the net.
    lookahead_m : float
        Lookahead distance Delta of the LOS law (7.2), m.
    feedforward_rho_m : float
        rho of (7.12), m; 0 switches the feedforward off.
    sigma : float
        Integral gain of (7.10).
    relative_velocity : bool
        Track water-relative velocities with integral action (7.10).
    supervisor : SupervisorParams
        The speed supervisor (7.14).
    look_ahead_yaw_rad : float
        Heading turned this far from the net normal toward the direction of travel, rad
        (corner anticipation); 0 is the thesis.
    """

    distance_m: float = 3.0  # d_d
    speed_mps: float = 0.35  # U_d (U_rd with relative velocities)
    depth_m: float = 6.0  # z_d
    direction: Direction = "starboard"
    lookahead_m: float = 1.0  # Delta
    feedforward_rho_m: float = 0.0  # rho of (7.12); 0 switches the feedforward off
    sigma: float = 0.0  # integral gain of (7.10)
    relative_velocity: bool = False  # track water-relative velocities (7.10)
    supervisor: SupervisorParams = SupervisorParams()
    # Heading turned this far from the net normal toward the direction of travel, so
    # the leading beams reach further ahead (corner anticipation); 0 = the thesis.
    look_ahead_yaw_rad: float = 0.0


class LosParams(NamedTuple):
    """The crabbing LOS law's parameters as the compiled law reads them."""

    speed_mps: float  # U_d
    lookahead_m: float  # Delta
    alpha_rad: float  # heading relative to the path tangent (7.1)
    sigma: float  # integral gain of (7.10)
    integral: bool  # (7.10) with integral action: relative velocities and sigma > 0
    supervisor: bool  # (7.14) on
    supervisor_thesis: bool  # Gamma scales the whole reference (the thesis) or the along part
    e_tol: float
    e_max: float
    q_ye: float
    q_u: float
    q_v: float


class LosState(NamedTuple):
    """State of the crabbing LOS law between ticks.

    Attributes
    ----------
    y_int : float
        Integral state of (7.10), m s.
    gamma : float
        The supervisor's Gamma (7.14) of the last tick.
    """

    y_int: float = 0.0  # the integral state of (7.10)
    gamma: float = 1.0  # the supervisor's Gamma of the last tick


def los_params(p: GuidanceParams, alpha_rad: float) -> LosParams:
    """The compiled LOS law's parameter record for ``p``.

    Parameters
    ----------
    p : GuidanceParams
        Guidance parameters.
    alpha_rad : float
        Heading relative to the path tangent, rad (7.1), including any look-ahead yaw.

    Returns
    -------
    LosParams
        The record :func:`los_step` reads; integral action is on only with relative
        velocities and sigma > 0.
    """
    sup = p.supervisor
    return LosParams(
        p.speed_mps, p.lookahead_m, alpha_rad, p.sigma, p.relative_velocity and p.sigma > 0,
        sup.enabled, sup.mode == "thesis", sup.e_tol, sup.e_max, *sup.q,
    )  # fmt: skip


@njit
def los_step(
    p: LosParams,
    state: LosState,
    psi_rad: float,
    psi_d_rad: float,
    y_e_m: float,
    dt_s: float,
    speed_scale: float,
    u_err: float,
    v_err: float,
) -> tuple[float, float, LosState]:
    """(7.2) / (7.10) with the supervisor (7.14): (u_d, v_d, new state) in {b}.

    The path frame's velocity is U [cos, -sin](atan(y / Delta)) along and across the
    travel direction, y the crosstrack (plus sigma y_int with integral action); the
    thrust governor and the "safe" supervisor slow only its along-path part.

    Parameters
    ----------
    p : LosParams
        The law's parameters.
    state : LosState
        State of the previous tick.
    psi_rad : float
        Heading psi, rad, NED.
    psi_d_rad : float
        Desired heading psi_d, rad, NED.
    y_e_m : float
        Crosstrack y_e, m, path frame (positive right of travel).
    dt_s : float
        Time step, s.
    speed_scale : float
        Thrust-governor scale in [0, 1] on the along-path speed.
    u_err, v_err : float
        Velocity errors u - u_d, v - v_d for the supervisor, m/s, body frame.

    Returns
    -------
    u_d, v_d : float
        Surge and sway references, m/s, body frame.
    state : LosState
        The updated state.
    """
    delta = p.lookahead_m
    y_int = state.y_int
    y_los = y_e_m
    if p.integral:
        y_los = y_e_m + p.sigma * y_int
        y_int += dt_s * delta * y_e_m / (delta**2 + y_los**2)  # (7.10)
    gamma = (
        speed_reduction(y_e_m, u_err, v_err, p.e_tol, p.e_max, p.q_ye, p.q_u, p.q_v) if p.supervisor else 1.0
    )
    los = math.atan(y_los / delta)
    along, cross = p.speed_mps * math.cos(los), -p.speed_mps * math.sin(los)
    along *= speed_scale
    if p.supervisor and p.supervisor_thesis:
        along, cross = gamma * along, gamma * cross
    else:
        along = gamma * along
    u_d, v_d = path_velocity(psi_rad, psi_d_rad, p.alpha_rad, along, cross)
    return u_d, v_d, LosState(y_int, gamma)


class CrabbingLos:
    """(7.2) / (7.10): path-frame crosstrack -> body velocity references.

    With ``relative_velocity`` the references are relative to the water and the
    crosstrack carries integral action: y_int_dot = Delta y_e / (Delta^2 + (y_e +
    sigma y_int)^2), which cancels a constant current (Theorem 2, (A.12)).
    The law is :func:`los_step`; this object owns its state.

    Parameters
    ----------
    params : GuidanceParams
        Guidance parameters.
    alpha_rad : float
        Heading relative to the path tangent, rad (7.1).
    """

    def __init__(self, params: GuidanceParams, alpha_rad: float):
        self.params = params
        self.alpha_rad = alpha_rad
        self.record = los_params(params, alpha_rad)
        self.reset()

    def reset(self) -> None:
        """Clear the integral state and reset Gamma to 1."""
        self.state = LosState()

    @property
    def y_int(self) -> float:
        """Integral state of (7.10), m s."""
        return self.state.y_int

    @property
    def gamma(self) -> float:
        """The supervisor's Gamma (7.14) of the last tick."""
        return self.state.gamma

    def step(
        self,
        psi_rad: float,
        psi_d_rad: float,
        y_e_m: float,
        dt_s: float,
        speed_scale: float = 1.0,
        velocity_error=(0.0, 0.0),
    ) -> tuple[float, float]:
        """Velocity references for one tick (:func:`los_step`).

        Parameters
        ----------
        psi_rad : float
            Heading psi, rad, NED.
        psi_d_rad : float
            Desired heading psi_d, rad, NED.
        y_e_m : float
            Crosstrack y_e, m, path frame (positive right of travel).
        dt_s : float
            Time step, s.
        speed_scale : float, optional
            Scale in [0, 1] on the along-path speed (thrust governor).
        velocity_error : tuple of float, optional
            (u - u_d, v - v_d), m/s, body frame, for the supervisor (7.14).

        Returns
        -------
        u_d, v_d : float
            Surge and sway references, m/s, body frame.
        """
        u_d, v_d, self.state = los_step(
            self.record, self.state, psi_rad, psi_d_rad, y_e_m, dt_s, speed_scale, *velocity_error
        )
        return u_d, v_d


class NetFollowingGuidance:
    """Net following's LOS law and its heading relative to the path tangent alpha (7.1).

    Owns the :class:`CrabbingLos` whose record and state
    :func:`netpen.brain.tasks.net_following_step` runs, with alpha = side angle plus the
    look-ahead yaw toward the direction of travel.

    Parameters
    ----------
    params : GuidanceParams
        Guidance parameters (distance, speed, depth, direction, LOS and supervisor).
    """

    def __init__(self, params: GuidanceParams):
        self.los = CrabbingLos(params, 0.0)
        self.retarget(params)

    def retarget(self, params: GuidanceParams) -> None:
        """Take new parameters (an operator's d_d, U_d, z_d or direction) without a reset.

        The LOS state is kept, except that a change of direction clears its integral, whose
        crosstrack changes sign with the direction.

        Parameters
        ----------
        params : GuidanceParams
            The new guidance parameters.
        """
        turned = params.direction != self.los.params.direction
        self.params = params
        self.yaw_bias_rad = params.look_ahead_yaw_rad * (1.0 if params.direction == "starboard" else -1.0)
        self.alpha_rad = side_angle(params.direction) + self.yaw_bias_rad
        self.los.params, self.los.alpha_rad = params, self.alpha_rad
        self.los.record = los_params(params, self.alpha_rad)
        if turned:
            self.los.reset()

    def reset(self) -> None:
        """Reset the LOS law's state."""
        self.los.reset()

    def hover(self, psi_d_rad: float) -> References:
        """References with no net in sight: hold heading and depth, no horizontal motion.

        Parameters
        ----------
        psi_d_rad : float
            Heading to hold, rad, NED.

        Returns
        -------
        References
            psi_d, u_d = v_d = 0, z_d from the parameters and y_e = NaN.
        """
        return References(psi_d_rad, 0.0, 0.0, self.params.depth_m, math.nan)
