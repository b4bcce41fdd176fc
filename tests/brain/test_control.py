"""PID laws (8.1)-(8.3) and anti-windup."""

import pytest

from netpen.brain.control import THESIS_PID_GAINS, PidController, PidGains


def test_gains_are_table_10_3_1a():
    g = THESIS_PID_GAINS
    assert (g["heading"].kp, g["heading"].ki, g["heading"].kd) == (15.0, 0.5, 0.1)
    assert (g["depth"].kp, g["depth"].ki) == (50.0, 0.2)
    assert (g["surge"].kp, g["surge"].ki) == (500.0, 120.0)
    assert (g["sway"].kp, g["sway"].ki) == (500.0, 120.0)


def test_pid_law_without_saturation():
    c = PidController(PidGains(kp=2.0, ki=0.5, kd=0.3), inertia=10.0)
    tau = c.step(error=1.0, error_rate=-0.2, dt_s=0.1, feedforward_accel=0.05)
    # -kp e - ki * (e dt) - kd e_dot + M a_d
    assert tau == pytest.approx(-2.0 - 0.5 * 0.1 + 0.06 + 0.5)


def test_integral_removes_constant_disturbance():
    """A PI loop on a first-order plant m x_dot = -d x + tau + w reaches x = 0."""
    m, d, w, dt = 144.0, 250.0, 60.0, 0.1
    c = PidController(PidGains(kp=500.0, ki=120.0), inertia=m)
    x = 0.0
    for _ in range(600):
        tau = c.step(x, 0.0, dt)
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
        wound.step(-2.0, 0.0, 0.1)
        guarded.step(-2.0, 0.0, 0.1, applied=min(20.0, guarded.last_command))
    assert wound.last_command > 200.0
    # equilibrium of the back-calculation: tau - limit = ki * e * T_t = 0.4 N
    assert guarded.last_command == pytest.approx(20.4, abs=1e-6)
    assert guarded.step(0.5, 0.0, 0.1, applied=min(20.0, guarded.last_command)) < 0.0
    assert wound.step(0.5, 0.0, 0.1) > 0.0
