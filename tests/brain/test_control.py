"""PID laws (8.1)-(8.3) and anti-windup."""

import math

import numpy as np
import pytest

from netpen.brain.control import (
    THESIS_PID_GAINS,
    THESIS_SMC_GAINS,
    THESIS_STA_GAINS,
    DofError,
    PidController,
    PidGains,
    SmcController,
    StaController,
    make_controller,
    restoring_heave_estimate,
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
