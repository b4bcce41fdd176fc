"""The control laws (8.1)-(8.28) against their equations, Table 10.3.1, and anti-windup."""

import math

import numpy as np
import pytest

from netpen.brain.control import (
    PID,
    SMC,
    STA_SHTESSEL,
    STA_THESIS,
    THESIS_PID_GAINS,
    THESIS_SMC_GAINS,
    THESIS_STA_GAINS,
    ControlLaw,
    ControlState,
    DofError,
    PidController,
    PidGains,
    SmcController,
    StaController,
    control_step,
    make_controller,
    restoring_heave_estimate,
    sta_beta,
)
from netpen.vehicle_config import load_vehicle_config


def test_gains_are_table_10_3_1a():
    g = THESIS_PID_GAINS
    assert (g["heading"].kp, g["heading"].ki, g["heading"].kd) == (15.0, 0.5, 0.1)
    assert (g["depth"].kp, g["depth"].ki) == (50.0, 0.2)
    assert (g["surge"].kp, g["surge"].ki) == (500.0, 120.0)
    assert (g["sway"].kp, g["sway"].ki) == (500.0, 120.0)


def test_pid_law_without_saturation():
    c = PidController(PidGains(kp=2.0, ki=0.5, kd=0.3), inertia=10.0)
    tau = c.step(DofError(1.0, -0.2, 0.05), dt_s=0.1)
    # -kp e - ki * (e dt) - kd e_dot + M a_d
    assert tau == pytest.approx(-2.0 - 0.5 * 0.1 + 0.06 + 0.5)


def test_integral_removes_constant_disturbance():
    """A PI loop on a first-order plant m x_dot = -d x + tau + w reaches x = 0."""
    m, d, w, dt = 144.0, 250.0, 60.0, 0.1
    c = PidController(PidGains(kp=500.0, ki=120.0), inertia=m)
    x = 0.0
    for _ in range(600):
        tau = c.step(DofError(x), dt)
        for _ in range(10):
            x += dt / 10 * (-d * x + tau + w) / m
    assert abs(x) < 1e-4


def test_back_calculation_prevents_windup():
    """The thrusters deliver at most 20 N. Without anti-windup the command winds up far
    beyond that and keeps pushing the wrong way after the error changes sign; with
    back-calculation it settles just above the limit and reverses at once."""
    gains = PidGains(kp=50.0, ki=0.2, antiwindup_time_s=1.0)
    wound, guarded = PidController(gains, 1.0), PidController(gains, 1.0)
    for _ in range(3000):
        wound.step(DofError(-2.0), 0.1)
        guarded.step(DofError(-2.0), 0.1, applied=min(20.0, guarded.last_command))
    assert wound.last_command > 200.0
    # equilibrium of the back-calculation: tau - limit = ki * e * T_t = 0.4 N
    assert guarded.last_command == pytest.approx(20.4, abs=1e-6)
    assert guarded.step(DofError(0.5), 0.1, applied=min(20.0, guarded.last_command)) < 0.0
    assert wound.step(DofError(0.5), 0.1) > 0.0


VEHICLE = load_vehicle_config("argus-mini")


def test_smc_and_sta_gains_are_table_10_3_1():
    h = THESIS_SMC_GAINS["heading"]
    assert (h.lam, h.k_s, h.k_d, h.phi) == (1.0, 50.0, 10.0, 0.5)
    assert (THESIS_SMC_GAINS["sway"].k_s, THESIS_SMC_GAINS["sway"].k_d) == (400.0, 3.0)
    s = THESIS_STA_GAINS["surge"]
    assert (s.lam, s.epsilon, s.gamma, s.omega, s.alpha_m) == (10.0, 1e-4, 1.0, 8.0, 0.15)


def test_smc_pd_law_8_4_8_5():
    c = SmcController(THESIS_SMC_GAINS["heading"], integral_surface=False)
    tau = c.step(DofError(0.1, 0.05), 0.1)
    s = -1.0 * 0.1 - 0.05  # (8.4)
    assert tau == pytest.approx(10.0 * s + 50.0 * s / 0.5)  # inside the boundary layer
    tau_far = c.step(DofError(2.0, 0.0), 0.1)
    assert tau_far == pytest.approx(10.0 * -2.0 - 50.0)  # saturated switching term


def test_smc_depth_bias_matches_analytic_steady_state():
    """(8.6)-(8.7) with g^_z from an 85 kg mass: in steady state k_d s + k_s sat(s/phi) =
    g_z - g^_z and z~ = -s / lambda. Closed loop on the heave dynamics reaches it."""
    g = THESIS_SMC_GAINS["depth"].with_overrides(mass_estimate_kg=85.0)
    g_hat = restoring_heave_estimate(g, VEHICLE.weight_n, VEHICLE.buoyancy_n, 9.81)
    g_true = VEHICLE.buoyancy_n - VEHICLE.weight_n
    c = SmcController(g, integral_surface=False, bias=g_hat)
    # heave: (m + m_a) w_dot = tau - 175 w - 400 |w| w - (W - B) * -1 ... z down positive
    m, z, w, dt = VEHICLE.M[2, 2], 0.0, 0.0, 0.01
    for k in range(int(200 / dt)):
        if k % 10 == 0:
            tau = c.step(DofError(z - 0.0, w), 0.1)
        w += dt * (tau - 175 * w - 400 * abs(w) * w - g_true) / m
        z += dt * w
    residual = g_true - g_hat  # what the sliding terms must supply
    s = residual / (g.k_d + g.k_s / g.phi)
    if abs(s) > g.phi:
        s = (residual - math.copysign(g.k_s, residual)) / g.k_d
    assert z == pytest.approx(-s / g.lam, rel=1e-3)
    assert abs(z) > 0.1  # a real bias: the 5 kg error matters


def test_sta_thesis_gain_only_grows_shtessel_gain_comes_back():
    g = THESIS_STA_GAINS["heading"].with_overrides(alpha0=0.1)
    grow = StaController(g, use_rate=True, law="thesis")
    back = StaController(g, use_rate=True, law="shtessel")
    for c in (grow, back):
        for _ in range(50):
            c.step(DofError(0.5, 0.0), 0.1)
    a_grow, a_back = grow.alpha, back.alpha
    assert a_grow == pytest.approx(0.1 + 5 * 8 * math.sqrt(0.5))
    for c in (grow, back):
        for _ in range(50):
            c.step(DofError(0.0, 0.0), 0.1)  # inside the band |s| < mu
    assert grow.alpha == a_grow
    assert back.alpha < a_back


def test_sta_beta_laws():
    g = THESIS_STA_GAINS["surge"]
    thesis = StaController(g, use_rate=False, law="thesis")
    assert thesis.beta == pytest.approx(2 * g.epsilon * thesis.alpha + g.lam + 4 * g.epsilon**2)  # (8.27)
    paper = StaController(g, use_rate=False, law="shtessel")
    assert paper.beta == pytest.approx(2 * g.epsilon * paper.alpha)


@pytest.mark.parametrize("kind", ["pid", "smc", "sta", "sta-shtessel"])
@pytest.mark.parametrize("dof", ["heading", "depth", "surge", "sway"])
def test_every_controller_for_every_dof_opposes_the_error(kind, dof):
    c = make_controller(kind, dof, {}, VEHICLE)
    forces = [c.step(DofError(0.5, 0.0), 0.1) for _ in range(5)]
    bias = c.bias if isinstance(c, SmcController) else 0.0
    assert np.all(np.array(forces) - bias < 0)


def test_sta_default_initial_gain_is_half_the_authority():
    c = make_controller("sta", "surge", {}, VEHICLE)
    assert c.alpha == pytest.approx(0.5 * 4 * 75.0 * math.cos(math.pi / 4))


@pytest.mark.parametrize("kind", ["pid", "smc", "sta"])
def test_antiwindup_under_a_force_limit_keeps_velocity_on_target(kind):
    """A surge loop whose thrust is capped at 80 N while 60 N suffices in steady state must
    still settle on the reference: the anti-windup pulls the integrator the right way."""
    c = make_controller(kind, "surge", {}, VEHICLE)
    m, u, dt, u_d = VEHICLE.M[0, 0], 0.0, 0.01, 0.15
    applied = None
    for k in range(int(120 / dt)):
        if k % 10 == 0:
            cmd = c.step(DofError(u - u_d), 0.1, applied=applied)
            force = max(-80.0, min(80.0, cmd))
            applied = force
        u += dt * (force - 250 * u - 350 * abs(u) * u) / m
    assert u == pytest.approx(u_d, abs=0.01)


# -- the laws against their equations, through the compiled step the brain runs ----------------


def _step(law, state, error, error_rate=0.0, ref_accel=0.0, dt_s=0.1):
    """One unsaturated tick of :func:`control_step` (no delivered force reported)."""
    return control_step(law, state, error, error_rate, ref_accel, dt_s, 0.0, False)


PID_LAW = ControlLaw(PID, 1.0, kp=2.0, ki=0.5, kd=0.3, inertia=10.0)


def test_pid_step_is_8_1_by_hand():
    """(8.1): tau = -kp e - ki int(e) - kd e_dot + M_ii psi_dd_d. kp = 2, ki = 0.5, kd = 0.3,
    M_ii = 10; ki int(e) = 0.7 before the tick, e = 1.2, e_dot = -0.4, psi_dd_d = 0.05, dt = 0.1:
    ki int(e) <- 0.7 + 0.1 * 0.5 * 1.2 = 0.76 and tau = -2.4 - 0.76 + 0.12 + 0.5 = -2.54."""
    tau, state = _step(PID_LAW, ControlState(integral=0.7), 1.2, -0.4, 0.05)
    assert state.integral == pytest.approx(0.76, abs=1e-12)
    assert tau == pytest.approx(-2.54, abs=1e-12)
    assert state.last_command == tau


def test_pid_integral_accumulates_the_error_8_2():
    """(8.2)-(8.3), the PI laws: after n ticks of a constant error e the integral term is
    ki n dt e and tau = -kp e - ki n dt e (kp = 2, ki = 0.5, e = -0.4, 5 ticks of 0.2 s)."""
    law, state = ControlLaw(PID, 1.0, kp=2.0, ki=0.5), ControlState()
    for _ in range(5):
        tau, state = _step(law, state, -0.4, dt_s=0.2)
    assert state.integral == pytest.approx(0.5 * 5 * 0.2 * -0.4, abs=1e-12)
    assert tau == pytest.approx(0.8 + 0.2, abs=1e-12)


def test_pid_back_calculation_by_hand():
    """Anti-windup of (8.1)-(8.3): delivered 3 N of a 5 N command, T_t = 0.5 s: the integral
    takes dt (ki e - (3 - 5) / T_t) = 0.1 (0.6 + 4) on top of 0.7."""
    law = PID_LAW._replace(antiwindup_time_s=0.5)
    _, state = control_step(law, ControlState(integral=0.7, last_command=5.0), 1.2, 0.0, 0.0, 0.1, 3.0, True)
    assert state.integral == pytest.approx(0.7 + 0.1 * (0.6 + 4.0), abs=1e-12)


SMC_PD = ControlLaw(SMC, 1.0, lam=1.5, k_s=20.0, k_d=4.0, phi=0.5, bias_n=3.0)


def test_smc_pd_step_is_8_6_8_7_by_hand():
    """(8.6)-(8.7): s = -lambda e - e_dot, tau = k_d s + k_s sat(s / phi) + g^_z. lambda = 1.5,
    k_d = 4, k_s = 20, phi = 0.5, g^_z = 3 N; e = 0.1, e_dot = 0.05: s = -0.2 and
    tau = -0.8 - 8 + 3 = -5.8 (inside the boundary layer)."""
    tau, state = _step(SMC_PD, ControlState(), 0.1, 0.05)
    assert state.s == pytest.approx(-0.2, abs=1e-12)
    assert tau == pytest.approx(-5.8, abs=1e-12)


def test_smc_switching_term_saturates_at_k_s():
    """(8.5)/(8.7) beyond the boundary layer: e = -1, e_dot = 0.2: s = 1.3 > phi, sat = 1 and
    tau = 4 * 1.3 + 20 + 3 = 28.2."""
    tau, state = _step(SMC_PD, ControlState(), -1.0, 0.2)
    assert state.s == pytest.approx(1.3, abs=1e-12)
    assert tau == pytest.approx(28.2, abs=1e-12)


def test_smc_pi_surface_8_8_8_9_by_hand():
    """(8.8)-(8.9): s = -lambda int(e) - e, tau = k_d s + k_s sat(s / phi). lambda = 0.5, k_d = 5,
    k_s = 500, phi = 2; int(e) = 0.4, e = 0.3, dt = 0.1: int(e) <- 0.43, s = -0.515 and
    tau = 5 s + 250 s = -131.325."""
    law = ControlLaw(SMC, 1.0, lam=0.5, k_s=500.0, k_d=5.0, phi=2.0, integral_surface=True)
    tau, state = _step(law, ControlState(integral=0.4), 0.3, error_rate=7.0)  # e_dot is not in (8.8)
    assert state.integral == pytest.approx(0.43, abs=1e-12)
    assert state.s == pytest.approx(-0.515, abs=1e-12)
    assert tau == pytest.approx(-131.325, abs=1e-9)


def test_smc_pd_and_pi_forms_by_dof():
    """(8.4)-(8.9): heading and depth slide on the PD surface, surge and sway on the PI surface;
    only depth carries g^_z (8.7)."""
    forms = {dof: make_controller("smc", dof, {}, VEHICLE) for dof in ("heading", "depth", "surge", "sway")}
    assert {dof: c.law.integral_surface for dof, c in forms.items()} == {
        "heading": False, "depth": False, "surge": True, "sway": True,
    }  # fmt: skip
    assert forms["heading"].law.bias_n == 0.0 and forms["surge"].law.bias_n == 0.0
    assert forms["depth"].law.bias_n == pytest.approx(VEHICLE.buoyancy_n - VEHICLE.weight_n)


def test_restoring_heave_estimate_is_buoyancy_less_weight():
    """(8.7)'s g^_z = B - W (g_z = -(W - B) in (2.24)): W from the estimated mass when given,
    an explicit g_z wins."""
    g = THESIS_SMC_GAINS["depth"]
    assert restoring_heave_estimate(g, 882.0, 891.0, 9.81) == pytest.approx(9.0)
    assert restoring_heave_estimate(g.with_overrides(mass_estimate_kg=85.0), 882.0, 891.0, 9.81) == (
        pytest.approx(891.0 - 85.0 * 9.81)
    )
    assert restoring_heave_estimate(g.with_overrides(g_z_n=-4.0), 882.0, 891.0, 9.81) == -4.0


STA_LAW = ControlLaw(STA_THESIS, 1.0, lam=0.7, epsilon=0.3, gamma=0.5, omega=2.0, alpha_m=0.1, use_rate=True)


def test_sta_step_is_8_25_to_8_28_by_hand():
    """(8.25)-(8.28) one tick: lambda = 0.7, epsilon = 0.3, gamma = 0.5, omega = 2, alpha_m = 0.1;
    alpha = 1.5, v = 0.2; e = 0.3, e_dot = 0.06, dt = 0.1. s = e + e_dot = 0.36 (8.28) > alpha_m, so
    alpha_dot = omega sqrt(gamma / 2) = 1 (8.26) and alpha <- 1.6; beta = 2 * 0.3 * 1.6 + 0.7 +
    4 * 0.09 = 2.02 (8.27); v <- 0.2 - 0.1 * 2.02 = -0.002; tau = -1.6 sqrt(0.36) + v = -0.962."""
    tau, state = _step(STA_LAW, ControlState(alpha=1.5, v=0.2), 0.3, 0.06)
    assert state.s == pytest.approx(0.36, abs=1e-12)
    assert state.alpha == pytest.approx(1.6, abs=1e-12)
    assert sta_beta(STA_LAW, state.alpha) == pytest.approx(2.02, abs=1e-12)
    assert state.v == pytest.approx(-0.002, abs=1e-12)
    assert tau == pytest.approx(-0.962, abs=1e-12)


def test_sta_is_odd_in_the_sliding_variable():
    """(8.25)-(8.26) with s = -0.36: the gain grows on |s| > alpha_m whatever the sign of s, v
    rises by dt beta and tau = +1.6 * 0.6 + 0.402 = 1.362."""
    tau, state = _step(STA_LAW, ControlState(alpha=1.5, v=0.2), -0.3, -0.06)
    assert state.alpha == pytest.approx(1.6, abs=1e-12)
    assert state.v == pytest.approx(0.402, abs=1e-12)
    assert tau == pytest.approx(1.362, abs=1e-12)


def test_sta_gain_holds_inside_the_band():
    """(8.26): |s| = 0.09 <= alpha_m = 0.1 gives alpha_dot = 0; tau = -1.5 sqrt(0.09) + v with
    v = 0.2 - 0.1 (2 * 0.3 * 1.5 + 0.7 + 0.36) = 0.004."""
    tau, state = _step(STA_LAW, ControlState(alpha=1.5, v=0.2), 0.05, 0.04)
    assert state.alpha == 1.5
    assert state.v == pytest.approx(0.004, abs=1e-12)
    assert tau == pytest.approx(-0.45 + 0.004, abs=1e-12)


def test_sta_velocity_sliding_variable_is_the_error():
    """(8.28): s_u = u~ (no rate term for surge and sway): e = 0.25 with e_dot = 5 gives s = 0.25,
    and tau = -alpha sqrt(0.25) + v."""
    law = STA_LAW._replace(use_rate=False)
    tau, state = _step(law, ControlState(alpha=1.5, v=0.2), 0.25, 5.0)
    assert state.s == 0.25
    v = 0.2 - 0.1 * (2 * 0.3 * 1.6 + 0.7 + 4 * 0.3**2)
    assert tau == pytest.approx(-1.6 * 0.5 + v, abs=1e-12)


def test_sta_sliding_variables_by_dof():
    """(8.28): s = x~ + x~_dot for heading and depth, s = x~ for surge and sway."""
    uses = {
        dof: make_controller("sta", dof, {}, VEHICLE).law.use_rate
        for dof in ("heading", "depth", "surge", "sway")
    }
    assert uses == {"heading": True, "depth": True, "surge": False, "sway": False}


def test_sta_integral_term_v_is_constant_on_the_surface():
    """(8.25): v_dot = -beta sgn(s) vanishes at s = 0, so the law delivers exactly v there: the
    steady state of a constant disturbance."""
    tau, state = _step(STA_LAW, ControlState(alpha=1.5, v=-7.5), 0.4, -0.4)
    assert state.s == 0.0
    assert (tau, state.v) == (-7.5, -7.5)


def test_sta_beta_8_27_by_hand():
    """(8.27) with distinct numbers: epsilon = 0.3, lambda = 0.7, alpha = 2: beta = 1.2 + 0.7 + 0.36;
    Shtessel's beta = 2 epsilon alpha = 1.2."""
    assert sta_beta(STA_LAW, 2.0) == pytest.approx(2.26, abs=1e-12)
    assert sta_beta(STA_LAW._replace(law=STA_SHTESSEL), 2.0) == pytest.approx(1.2, abs=1e-12)


def test_shtessel_gain_shrinks_inside_the_band_and_grows_at_its_floor():
    """Shtessel, Taleb & Plestan: alpha_dot = omega sqrt(gamma / 2) sgn(|s| - mu) above alpha_min,
    eta at it. mu = 0.1, omega sqrt(gamma / 2) = 1, dt = 0.1: |s| = 0.05 takes alpha 1.5 -> 1.4;
    |s| = 0.5 takes it to 1.6; at the floor alpha = alpha_min = 1 it grows by dt eta = 0.03."""
    law = STA_LAW._replace(law=STA_SHTESSEL, alpha_min=1.0, eta=0.3)
    assert _step(law, ControlState(alpha=1.5), 0.05, 0.0)[1].alpha == pytest.approx(1.4, abs=1e-12)
    assert _step(law, ControlState(alpha=1.5), 0.5, 0.0)[1].alpha == pytest.approx(1.6, abs=1e-12)
    assert _step(law, ControlState(alpha=1.0), 0.05, 0.0)[1].alpha == pytest.approx(1.03, abs=1e-12)
