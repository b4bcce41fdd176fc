"""The sea laws: the wave filter's notch and spectrum, current feedforward and the
adaptive margin, each checked for the property it is there for."""

import math

import numpy as np
import pytest

from netpen.brain.control import PidController, PidGains
from netpen.brain.safety import holdable_speed_mps
from netpen.brain.sea import (
    NotchState,
    SeaParams,
    SeaState,
    feedforward_n,
    margin_target_m,
    notch_coefficients,
    notch_step,
    sea_sample,
    sea_tick,
    speed_factor,
    wave_frequency_radps,
)

DT = 0.1
ARGUS = {  # the Argus Mini's surge and sway damping (SPEC §2) and its reverse surge authority
    "damping_linear_u": 250.0,
    "damping_linear_v": 200.0,
    "damping_quadratic_u": 350.0,
    "damping_quadratic_v": 350.0,
    "reverse_authority_n": 212.1,
}


def _filtered_amplitude(w_signal, w0, depth=0.15, zeta_p=0.7, seconds=400.0, offset=0.0):
    coef = notch_coefficients(w0, depth * zeta_p, zeta_p, DT)
    st, ys = NotchState(), []
    t = np.arange(0.0, seconds, DT)
    for tk in t:
        y, st = notch_step(coef, offset + math.sin(w_signal * tk), st)
        ys.append(y)
    tail = np.array(ys)[t > seconds / 2] - offset
    return 0.5 * (tail.max() - tail.min())


def test_the_notch_attenuates_the_wave_frequency_to_its_depth():
    w0 = 2 * math.pi / 8.0
    assert _filtered_amplitude(w0, w0, depth=0.15) == pytest.approx(0.15, rel=0.05)


def test_the_notch_passes_slow_motion_and_dc_with_unity_gain():
    w0 = 2 * math.pi / 8.0
    assert _filtered_amplitude(w0 / 20, w0) == pytest.approx(1.0, abs=0.02)
    coef = notch_coefficients(w0, 0.1, 0.7, DT)
    st = NotchState()
    for _ in range(50):  # a constant from the first sample on: no transient at all
        y, st = notch_step(coef, 3.0, st)
        assert y == pytest.approx(3.0, abs=1e-12)


def _sea_with_waves(period_s, amplitude_mps, seconds=120.0, current=(0.0, 0.3), max_period_s=14.0):
    """Samples at 5 Hz of a water velocity that is the current plus a wave along east."""
    p = SeaParams(wave_filter=True, max_period_s=max_period_s)
    st = SeaState()
    w = 2 * math.pi / period_s
    for tk in np.arange(0.0, seconds, 0.2):
        east = current[1] + amplitude_mps * math.sin(w * tk)
        # heading 0: over ground (north, east) = water track + water velocity
        st = sea_sample(p, st, tk, 0.1 + current[0], 0.05 + east, 0.1, 0.05, 0.0, *current)
    return p, st


@pytest.mark.parametrize("period_s", [6.0, 8.0, 12.0])
def test_the_measured_spectrum_finds_the_wave_frequency(period_s):
    p, st = _sea_with_waves(period_s, 0.2)
    assert 2 * math.pi / wave_frequency_radps(p, st) == pytest.approx(period_s, rel=0.05)
    assert math.sqrt(st.spectrum.m0) == pytest.approx(0.2 / math.sqrt(2), rel=0.1)  # sigma of a sine


def test_no_filter_in_a_calm_sea_before_settling_or_in_a_swell():
    p, calm = _sea_with_waves(8.0, 0.01)
    assert math.isnan(wave_frequency_radps(p, calm))
    p, early = _sea_with_waves(8.0, 0.2, seconds=30.0)
    assert math.isnan(wave_frequency_radps(p, early))
    p, swell = _sea_with_waves(12.0, 0.2, seconds=200.0, max_period_s=8.5)
    assert math.isnan(wave_frequency_radps(p, swell))


def test_feedforward_is_zero_in_calm_water_and_opposes_the_current():
    p = SeaParams(current_feedforward=True, **ARGUS)
    assert feedforward_n(p, SeaState(), 0.0, 0.35, 0.0, True, 0.0, 0.0) == (0.0, 0.0)
    # heading north, current toward north at 0.3 m/s, holding still: push back by D(0.3)
    x, y = feedforward_n(p, SeaState(), 0.0, 0.0, 0.0, True, 0.3, 0.0)
    assert x == pytest.approx(-(250 * 0.3 + 350 * 0.09)) and y == pytest.approx(0.0, abs=1e-12)
    assert feedforward_n(SeaParams(**ARGUS), SeaState(), 0.0, 0.0, 0.0, True, 0.3, 0.0) == (0.0, 0.0)


def _surge_integral(current_mps, feedforward):
    """A PID surge loop on the damped surge DOF holding u_d over ground in a current: its
    integral (force units) at the steady state."""
    p = SeaParams(current_feedforward=feedforward, **ARGUS)
    law = PidController(PidGains(kp=500.0, ki=120.0), inertia=144.0)
    u, u_d = 0.0, 0.2
    for _ in range(3000):
        ff, _ = feedforward_n(p, SeaState(), u_d, 0.0, 0.0, True, current_mps, 0.0)
        from netpen.brain.control import DofError

        tau = ff + law.step(DofError(u - u_d), DT)
        ur = u - current_mps
        u += DT * (tau - 250 * ur - 350 * abs(ur) * ur) / 144.0
    assert u == pytest.approx(u_d, abs=1e-6)
    return law.integral


def test_feedforward_removes_the_currents_steady_state_integral_load():
    calm = _surge_integral(0.0, feedforward=False)
    without = _surge_integral(-0.3, feedforward=False)  # against the current
    with_ff = _surge_integral(-0.3, feedforward=True)
    assert abs(without - calm) > 100.0  # the integrator carries the current's force ...
    assert with_ff == pytest.approx(calm, abs=1e-3)  # ... which the feedforward takes off it


def test_the_margin_follows_what_the_thrust_can_hold():
    p = SeaParams(adaptive_distance=True, max_margin_m=1.0, **ARGUS)
    u_hold = holdable_speed_mps(250.0, 350.0, 0.8 * 212.1)
    assert 250 * u_hold + 350 * u_hold**2 == pytest.approx(0.8 * 212.1)
    calm = SeaState()
    assert margin_target_m(p, calm, 0.0, 0.0, 0.0, 8.0) == 0.0
    assert margin_target_m(p, calm, 0.9 * u_hold, 0.0, 0.0, 8.0) == 0.0  # holdable
    assert margin_target_m(p, calm, 1.1 * u_hold, 0.0, 0.0, 8.0) == 1.0  # never: all of it
    assert margin_target_m(p, calm, 0.0, 0.0, math.pi, 8.0) == 0.0  # the current pulls away
    _, wavy = _sea_with_waves(8.0, 0.1, current=(0.0, 0.0))
    drift = margin_target_m(p, wavy, 0.8 * u_hold, 0.0, 0.0, 8.0)
    assert 0.0 < drift < 1.0
    # ahead of time: the net normal ahead in the travel direction (starboard: clockwise)
    assert margin_target_m(p, calm, 0.0, 1.1 * u_hold, math.radians(70), 8.0) == 1.0


def test_the_margin_rises_and_falls_smoothly_within_its_bound():
    p = SeaParams(adaptive_distance=True, max_margin_m=1.0, raise_mps=0.05, lower_mps=0.01, **ARGUS)
    st, margins = SeaState(), []
    for k in range(600):
        current = 0.6 if k < 300 else 0.0  # a push no thrust holds, then none
        d, st = sea_tick(p, st, DT, True, 3.0, 0.0, True, current, 0.0)
        assert d == pytest.approx(3.0 - st.margin_m)  # guidance keeps d_d + margin
        margins.append(st.margin_m)
    m = np.array(margins)
    assert m.max() == pytest.approx(1.0) and m[299] == pytest.approx(1.0)
    assert np.all(np.diff(m[:300]) <= 0.05 * DT + 1e-12)
    assert np.all(np.diff(m[300:]) >= -0.01 * DT - 1e-12) and m[-1] < m[299]


def test_all_laws_off_leave_the_distance_alone():
    d, st = sea_tick(SeaParams(), SeaState(), DT, True, 3.3, 0.2, True, 0.5, 0.0)
    assert d == 3.3 and st.margin_m == 0.0


def test_the_speed_up_adds_the_current_along_the_travel_direction_only():
    """Current speed-up: facing north (the net ahead), starboard travel is east; a current toward
    east adds its speed (bounded), one toward west or across adds nothing."""
    p = SeaParams(current_speedup=True, speed_mps=0.35, max_speedup=0.5, starboard=True)
    assert speed_factor(p, True, 0.0, 0.0, 0.1) == pytest.approx(1.0 + 0.1 / 0.35)
    assert speed_factor(p, True, 0.0, 0.0, 0.35) == pytest.approx(1.5)  # the bound
    assert speed_factor(p, True, 0.0, 0.0, -0.3) == pytest.approx(1.0)
    assert speed_factor(p, True, 0.0, 0.3, 0.0) == pytest.approx(1.0, abs=1e-12)  # onto the net
    assert speed_factor(p._replace(starboard=False), True, 0.0, 0.0, -0.1) == pytest.approx(1.0 + 0.1 / 0.35)
    assert speed_factor(p, False, 0.0, 0.0, 0.1) == 1.0  # no estimate: U_d
    # the speed through the water is then that of U_d in still water: U_d + V_a - V_a
    v_a = 0.1
    assert speed_factor(p, True, 0.0, 0.0, v_a) * p.speed_mps - v_a == pytest.approx(p.speed_mps)


def test_the_speed_up_reaches_guidance_only_when_switched_on():
    off = SeaParams(surge_priority=True, speed_mps=0.35)
    on = off._replace(current_speedup=True)
    args = (DT, True, 3.0, 0.0, True, 0.0, 0.2)  # facing north, current toward east
    assert sea_tick(off, SeaState(), *args)[1].speed_factor == 1.0
    assert sea_tick(on, SeaState(), *args)[1].speed_factor > 1.5 - 1e-9
