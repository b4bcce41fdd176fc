"""Guidance (7.1)-(7.14) against the equations, SPEC §7's sign clarification, Theorems 1 and 2.

The laws are driven through the functions the brain's compiled tick runs:
:func:`~netpen.brain.tasks.net_following_step` (crosstrack (7.11)-(7.12), psi_d (7.1)) over
the LOS record of :class:`~netpen.brain.tasks.NetFollowingReferences`, and
:func:`~netpen.brain.guidance.los_step` ((7.2), (7.10), (7.14)).
"""

import math

import numpy as np
import pytest

from netpen.brain.guidance import (
    CrabbingLos,
    GovernorParams,
    GuidanceParams,
    LosState,
    SpeedGovernorParams,
    SupervisorParams,
    ThrustLimitedSpeed,
    feedforward_term_m,
    governor_step,
    los_params,
    los_step,
    path_crosstrack_m,
    side_angle,
    side_angle_rad,
    speed_reduction,
)
from netpen.brain.references import REF_PSI_D, REF_SIZE, REF_U_D, REF_V_D, REF_Y_E
from netpen.brain.tasks import FOLLOW, NetFollowingReferences, NetModelInputs, net_following_step

STARBOARD, PORT = -math.pi / 2, math.pi / 2  # alpha of (7.1)


def _net_following(params: GuidanceParams, dt_s: float = 0.1) -> NetFollowingReferences:
    """Net following with the plane model, as the brain builds it."""
    return NetFollowingReferences(
        params, "plane", along_track_gain_m=1.0, map_memory_s=10.0, compare_net_models=False,
        net_timeout_s=5.0, dt_s=dt_s,
    )  # fmt: skip


def _follow(nf, state, distance_m, net_heading_rad, psi_rad, future_heading_rad=math.nan):
    """One tick of :func:`net_following_step` with a fresh fit: (refs, new LOS state)."""
    refs = np.zeros(REF_SIZE)
    phase, _, state = net_following_step(
        nf.record, nf.guidance.los.record, state, 0.0, psi_rad, True, 0.0, True, net_heading_rad,
        distance_m, NetModelInputs(future_heading_rad=future_heading_rad), 0.0, 0.0, 1.0, 0.0, 0.0, refs,
    )  # fmt: skip
    assert phase == FOLLOW
    return refs, state


def _los(speed=0.4, lookahead=1.0, alpha=STARBOARD, **kw):
    """The compiled LOS record for these parameters."""
    return los_params(GuidanceParams(speed_mps=speed, lookahead_m=lookahead, **kw), alpha)


def _equation_7_2(speed, psi, psi_d, alpha, y, delta):
    """(u_d, v_d) of (7.2), written out as the thesis prints it."""
    angle = -math.remainder(psi - psi_d, 2 * math.pi) - alpha - math.atan(y / delta)
    return speed * math.cos(angle), speed * math.sin(angle)


# -- (7.1): the heading relative to the path tangent ------------------------------------------


def test_side_angle_is_minus_half_pi_to_starboard_and_half_pi_to_port():
    """(7.1), SPEC §7: alpha = -pi/2 travelling to starboard, +pi/2 to port."""
    assert side_angle_rad(True) == -math.pi / 2
    assert side_angle_rad(False) == math.pi / 2
    assert side_angle("starboard") == -math.pi / 2 and side_angle("port") == math.pi / 2


@pytest.mark.parametrize("direction, sign", [("starboard", 1.0), ("port", -1.0)])
def test_look_ahead_yaw_turns_psi_d_and_alpha_toward_the_travel_direction(direction, sign):
    """(7.1) with the look-ahead yaw b: psi_d = net normal + sign b and alpha = side angle + sign b
    (sign +1 to starboard), so the LOS law's path tangent stays on the net."""
    yaw_bias = 0.2
    nf = _net_following(GuidanceParams(direction=direction, look_ahead_yaw_rad=yaw_bias))
    refs, _ = _follow(nf, LosState(), distance_m=3.0, net_heading_rad=0.5, psi_rad=0.5)
    assert refs[REF_PSI_D] == pytest.approx(0.5 + sign * yaw_bias, abs=1e-12)
    side = side_angle_rad(direction == "starboard")
    assert nf.guidance.los.record.alpha_rad == pytest.approx(side + sign * yaw_bias, abs=1e-12)


# -- (7.11), (7.12): the crosstrack the LOS law reads ------------------------------------------


def test_crosstrack_sign_convention():
    """(7.11) with SPEC §7's sign: y_e = d - d_d to starboard, d_d - d to port."""
    assert path_crosstrack_m(3.5, 3.0, True) == pytest.approx(0.5)
    assert path_crosstrack_m(3.5, 3.0, False) == pytest.approx(-0.5)


@pytest.mark.parametrize("direction, sign", [("starboard", 1.0), ("port", -1.0)])
def test_feedforward_crosstrack_7_12(direction, sign):
    """(7.12): y_e = (d - d_d) + rho sin(psi_d - psi_f) to starboard; the whole path-frame
    crosstrack flips sign to port. rho = 0.8, psi_d = 0.5, psi_f = 0.2, d - d_d = 0.4."""
    assert feedforward_term_m(0.5, 0.2, 0.8, True) == pytest.approx(0.8 * math.sin(0.3))
    assert feedforward_term_m(0.5, 0.2, 0.8, False) == pytest.approx(-0.8 * math.sin(0.3))
    nf = _net_following(GuidanceParams(distance_m=3.0, direction=direction, feedforward_rho_m=0.8))
    refs, _ = _follow(nf, LosState(), 3.4, net_heading_rad=0.5, psi_rad=0.5, future_heading_rad=0.2)
    assert refs[REF_Y_E] == pytest.approx(sign * (0.4 + 0.8 * math.sin(0.3)), abs=1e-12)


# -- (7.2): the crabbing LOS law ----------------------------------------------------------------


def test_los_on_the_lookahead_diagonal_splits_the_speed_evenly():
    """(7.2) by hand: psi = psi_d, alpha = -pi/2 and y_e = Delta = 2 m give the angle
    pi/2 - atan(1) = pi/4, so u_d = v_d = U_d / sqrt(2)."""
    u_d, v_d, _ = los_step(_los(0.4, 2.0), LosState(), 0.1, 0.1, 2.0, 0.1, 1.0, 0.0, 0.0)
    assert u_d == pytest.approx(0.4 / math.sqrt(2), abs=1e-12)
    assert v_d == pytest.approx(0.4 / math.sqrt(2), abs=1e-12)


def test_los_heading_error_rotates_the_references():
    """(7.2) by hand: on the line (y_e = 0) with psi~ = 0.3 rad, alpha = -pi/2, the angle is
    pi/2 - 0.3: u_d = U_d sin(0.3), v_d = U_d cos(0.3)."""
    u_d, v_d, _ = los_step(_los(0.4, 1.5), LosState(), 0.5, 0.2, 0.0, 0.1, 1.0, 0.0, 0.0)
    assert u_d == pytest.approx(0.4 * math.sin(0.3), abs=1e-12)
    assert v_d == pytest.approx(0.4 * math.cos(0.3), abs=1e-12)


@pytest.mark.parametrize("alpha", [STARBOARD, PORT, STARBOARD + 0.2])
@pytest.mark.parametrize("psi, psi_d", [(0.0, 0.0), (0.35, -0.1), (3.0, -3.0)])
@pytest.mark.parametrize("y_e", [-2.5, 0.0, 0.7])
def test_los_references_are_equation_7_2(alpha, psi, psi_d, y_e):
    """(7.2): u_d = U_d cos(-psi~ - alpha - atan(y_e / Delta)), v_d = U_d sin(...), psi~ wrapped,
    with Delta = 1.7 m and U_d = 0.45 m/s."""
    u_d, v_d, _ = los_step(_los(0.45, 1.7, alpha), LosState(), psi, psi_d, y_e, 0.1, 1.0, 0.0, 0.0)
    expected = _equation_7_2(0.45, psi, psi_d, alpha, y_e, 1.7)
    assert (u_d, v_d) == pytest.approx(expected, abs=1e-12)


def test_los_velocity_references_keep_speed():
    """(7.2) defines U_d = sqrt(u_d^2 + v_d^2): whatever the heading error and crosstrack."""
    los = CrabbingLos(GuidanceParams(speed_mps=0.3, lookahead_m=1.0), side_angle("starboard"))
    for psi_t in np.linspace(-1, 1, 5):
        for ye in (-3, 0, 2):
            u, v = los.step(psi_t, 0.0, ye, 0.1)
            assert math.hypot(u, v) == pytest.approx(0.3)


def test_speed_scale_slows_only_the_along_path_part():
    """The thrust governor's scale multiplies the along-path velocity of (7.2), not the
    crosstrack correction: psi = psi_d, alpha = -pi/2, y_e = Delta gives u_d = U sin(pi/4)
    and v_d = 0.3 U cos(pi/4) at scale 0.3."""
    u_d, v_d, _ = los_step(_los(0.4, 2.0), LosState(), 0.0, 0.0, 2.0, 0.1, 0.3, 0.0, 0.0)
    assert u_d == pytest.approx(0.4 / math.sqrt(2), abs=1e-12)
    assert v_d == pytest.approx(0.3 * 0.4 / math.sqrt(2), abs=1e-12)


@pytest.mark.parametrize("direction, sway_sign", [("starboard", 1.0), ("port", -1.0)])
def test_on_the_line_the_rov_crabs_sideways(direction, sway_sign):
    """(7.2) on the line facing the net: u_d = 0 and v_d = +-U_d toward the travel direction."""
    nf = _net_following(GuidanceParams(direction=direction, speed_mps=0.35))
    refs, _ = _follow(nf, LosState(), distance_m=3.0, net_heading_rad=0.4, psi_rad=0.4)
    assert refs[REF_U_D] == pytest.approx(0.0, abs=1e-12)
    assert refs[REF_V_D] == pytest.approx(sway_sign * 0.35)
    assert refs[REF_PSI_D] == 0.4


@pytest.mark.parametrize("direction", ["starboard", "port"])
@pytest.mark.parametrize("distance, toward", [(4.0, 1.0), (2.0, -1.0)])
def test_too_far_closes_in_and_too_near_backs_off_both_directions(direction, distance, toward):
    """SPEC §7: with y_e = d - d_d for both directions a port-going ROV would flee the net."""
    refs, _ = _follow(_net_following(GuidanceParams(direction=direction)), LosState(), distance, 0.0, 0.0)
    assert math.copysign(1.0, refs[REF_U_D]) == toward
    assert math.hypot(refs[REF_U_D], refs[REF_V_D]) == pytest.approx(0.35)


@pytest.mark.parametrize("direction", ["starboard", "port"])
@pytest.mark.parametrize("y0", [-2.0, 0.7, 5.0])
def test_theorem_1_perfect_tracking_converges(direction, y0):
    """Theorem 1: with u = u_d, v = v_d and psi = psi_d (xi = 0), y_e -> 0 on a straight net.

    The brain's chain (crosstrack (7.11), psi_d (7.1), LOS (7.2)) drives the kinematics (7.3)
    in the net frame: facing the net (heading 0 = its normal), surge shortens the distance."""
    dt = 0.05
    nf = _net_following(GuidanceParams(distance_m=3.0, speed_mps=0.35, direction=direction), dt)
    state = LosState()
    d = 3.0 + (y0 if direction == "starboard" else -y0)
    psi = 0.0  # facing the net: heading 0 is its normal
    for _ in range(int(120 / dt)):
        refs, state = _follow(nf, state, d, 0.0, psi)
        psi = refs[REF_PSI_D]  # perfect heading tracking
        d -= refs[REF_U_D] * dt
    assert abs(d - 3.0) < 1e-3


# -- (7.10): relative velocities with integral action -------------------------------------------


def test_integral_state_integrates_the_crosstrack_7_10():
    """(7.10) one Euler step by hand: sigma = 0.5, Delta = 2 m, y_int = 0.8, y_e = 0.6, dt = 0.1:
    y_los = 0.6 + 0.5 * 0.8 = 1.0, y_int <- 0.8 + 0.1 * 2 * 0.6 / (4 + 1) = 0.824, and the
    references are (7.2) with y_los for the crosstrack."""
    los = _los(0.4, 2.0, sigma=0.5, relative_velocity=True)
    u_d, v_d, state = los_step(los, LosState(y_int=0.8), 0.25, 0.1, 0.6, 0.1, 1.0, 0.0, 0.0)
    assert state.y_int == pytest.approx(0.824, abs=1e-12)
    assert (u_d, v_d) == pytest.approx(_equation_7_2(0.4, 0.25, 0.1, STARBOARD, 1.0, 2.0), abs=1e-12)


@pytest.mark.parametrize("sigma, relative", [(0.5, False), (0.0, True)])
def test_no_integral_without_relative_velocities_and_a_positive_sigma(sigma, relative):
    """(7.10) is the law only with relative velocities and sigma > 0; otherwise (7.2) acts on
    y_e alone and y_int stays where it is."""
    los = _los(0.4, 2.0, sigma=sigma, relative_velocity=relative)
    u_d, v_d, state = los_step(los, LosState(y_int=0.8), 0.0, 0.0, 0.6, 0.1, 1.0, 0.0, 0.0)
    assert state.y_int == 0.8
    assert (u_d, v_d) == pytest.approx(_equation_7_2(0.4, 0.0, 0.0, STARBOARD, 0.6, 2.0), abs=1e-12)


@pytest.mark.parametrize("direction, sign", [("starboard", 1.0), ("port", -1.0)])
def test_theorem_2_integral_cancels_a_constant_current(direction, sign):
    """Theorem 2 / (A.12): a current u_cd = 0.1 m/s toward the net, U_rd = 0.35 m/s, Delta = 1 m,
    sigma = 0.2: y_e -> 0 and y_int -> -(Delta / sigma) u_cd / sqrt(U_rd^2 - u_cd^2) = -1.4907
    (its sign flips with the path frame to port). Kinematics: d_dot = -(u_r + u_cd), psi = psi_d."""
    dt, u_cd = 0.05, 0.1
    params = GuidanceParams(
        distance_m=3.0,
        speed_mps=0.35,
        lookahead_m=1.0,
        sigma=0.2,
        relative_velocity=True,
        direction=direction,
    )
    nf = _net_following(params, dt)
    state, d = LosState(), 4.0
    for _ in range(int(250 / dt)):
        refs, state = _follow(nf, state, d, 0.0, 0.0)
        d -= (refs[REF_U_D] + u_cd) * dt
    y_int_eq = -(1.0 / 0.2) * u_cd / math.sqrt(0.35**2 - u_cd**2)
    assert d == pytest.approx(3.0, abs=1e-9)
    assert state.y_int == pytest.approx(sign * y_int_eq, abs=1e-6)
    assert y_int_eq == pytest.approx(-1.4907, abs=1e-4)


# -- (7.14): the speed supervisor --------------------------------------------------------------


def test_speed_reduction_7_14_by_hand():
    """(7.14): Q = diag(2, 0.5, 3), e = [0.3, 0.2, -0.1]: e = sqrt(0.18 + 0.02 + 0.03) = sqrt(0.23);
    with e_tol = 0.1, e_max = 0.9, Gamma = (0.9 - e) / (0.9 - 0.1)."""
    gamma = speed_reduction(0.3, 0.2, -0.1, 0.1, 0.9, 2.0, 0.5, 3.0)
    assert gamma == pytest.approx((0.9 - math.sqrt(0.23)) / 0.8, abs=1e-12)


def test_speed_reduction_is_one_below_tolerance_and_zero_beyond_the_maximum():
    """(7.14): Gamma = 1 for e < e_tol, 0 for e > e_max, continuous at both ends."""
    assert speed_reduction(0.05, 0.0, 0.0, 0.1, 0.9, 1.0, 1.0, 1.0) == 1.0
    assert speed_reduction(0.0, 0.0, 0.95, 0.1, 0.9, 1.0, 1.0, 1.0) == 0.0
    assert speed_reduction(0.1, 0.0, 0.0, 0.1, 0.9, 1.0, 1.0, 1.0) == pytest.approx(1.0)
    assert speed_reduction(0.0, 0.9, 0.0, 0.1, 0.9, 1.0, 1.0, 1.0) == pytest.approx(0.0)


@pytest.mark.parametrize("mode", ["thesis", "safe"])
def test_supervisor_scales_the_los_references(mode):
    """(7.14) in the LOS law: the thesis scales the whole of (7.2) by Gamma; "safe" only its
    along-path part. psi = psi_d, alpha = -pi/2, y_e = Delta = 0.3: u_d = U sin(pi/4) (toward
    the net), v_d = U cos(pi/4) (along it); Gamma from e = [0.3, 0.2, -0.1], Q = I."""
    sup = SupervisorParams(enabled=True, mode=mode, e_tol=0.1, e_max=0.9, q=(1.0, 1.0, 1.0))
    los = _los(0.4, 0.3, supervisor=sup)
    u_d, v_d, state = los_step(los, LosState(), 0.0, 0.0, 0.3, 0.1, 1.0, 0.2, -0.1)
    gamma = (0.9 - math.sqrt(0.14)) / 0.8
    assert state.gamma == pytest.approx(gamma, abs=1e-12)
    toward = gamma if mode == "thesis" else 1.0
    assert u_d == pytest.approx(toward * 0.4 / math.sqrt(2), abs=1e-12)
    assert v_d == pytest.approx(gamma * 0.4 / math.sqrt(2), abs=1e-12)


# -- the thrust-limited speed governor ------------------------------------------------------------


def test_speed_governor_step_by_hand():
    """The governor: saturated at s = 0.6 the scale falls by dt (1 - s) / T_slow (0.9 -> 0.88
    with dt = 0.1 s, T_slow = 2 s); unsaturated it rises by dt / T_rec (0.5 -> 0.505, T_rec = 20 s)."""
    p = GovernorParams(True, 2.0, 20.0)
    assert governor_step(p, 0.9, 0.6, 0.1) == pytest.approx(0.88, abs=1e-12)
    assert governor_step(p, 0.5, 1.0, 0.1) == pytest.approx(0.505, abs=1e-12)
    assert governor_step(p, 0.01, 0.0, 0.1) == 0.0
    assert governor_step(GovernorParams(False, 2.0, 20.0), 0.4, 0.1, 0.1) == 0.4


def test_speed_governor_slows_when_saturated_and_recovers():
    """The governor halves the scale in 1 s at s = 0.5, T_slow = 1 s, and recovers in T_rec."""
    gov = ThrustLimitedSpeed(SpeedGovernorParams(slowdown_time_s=1.0, recovery_time_s=10.0))
    for _ in range(10):
        gov.update(horizontal_scale=0.5, dt_s=0.1)
    assert gov.scale == pytest.approx(0.5)
    for _ in range(100):
        gov.update(horizontal_scale=1.0, dt_s=0.1)
    assert gov.scale == 1.0
    off = ThrustLimitedSpeed(SpeedGovernorParams(enabled=False))
    assert off.update(0.1, 0.1) == 1.0
