"""JONSWAP spectrum and Airy kinematics (SPEC §3)."""

import math

import numpy as np
import pytest

import netpen
from netpen.world.waves import WaveComponents, wave_kinematics


@pytest.mark.parametrize(
    "hs, tp, gamma", [(1.0, 16.0, 3.3), (1.0, 8.0, 3.3), (3.5, 10.0, 1.0), (2.0, 12.0, 7.0)]
)
def test_jonswap_m0_and_peak(hs, tp, gamma):
    w = np.linspace(1e-3, 12.0, 400_001)
    S = netpen.jonswap(w, hs, tp, gamma)
    m0 = np.trapezoid(S, w)
    assert m0 == pytest.approx(hs**2 / 16.0, rel=0.01)
    assert w[np.argmax(S)] == pytest.approx(2 * math.pi / tp, rel=1e-3)


def test_three_hour_record_has_the_spectrum_variance():
    sea = WaveComponents.jonswap_sea(1.0, 16.0, 3.3, 90.0, 200, np.random.default_rng(7))
    t = np.arange(0.0, 3 * 3600.0, 0.5)
    assert sea.elevation_m(t).var() == pytest.approx(1.0 / 16.0, rel=0.05)


def test_airy_kinematics_decay_and_consistency():
    """Orbital velocity amplitude a w e^{-kz} for one component; the acceleration is the
    time derivative of the velocity."""
    a, w = 0.5, 0.6
    k = w**2 / 9.81
    args = (np.array([w]), np.array([a]), np.array([k]), np.array([0.3]), np.array([0.0, 1.0]))
    z = 6.0
    speeds = []
    for t in np.linspace(0, 2 * math.pi / w, 200):
        v, _ = wave_kinematics(np.array([0.0, 0.0, z]), t, *args)
        speeds.append(np.linalg.norm(v))
    assert np.allclose(speeds, a * w * math.exp(-k * z), rtol=1e-9)  # circular orbits in deep water
    p, t, h = np.array([3.0, 4.0, z]), 2.0, 1e-5
    v_plus, _ = wave_kinematics(p, t + h, *args)
    v_minus, _ = wave_kinematics(p, t - h, *args)
    _, acc = wave_kinematics(p, t, *args)
    np.testing.assert_allclose(acc, (v_plus - v_minus) / (2 * h), atol=1e-7)
    v, _ = wave_kinematics(p, t, *args)
    assert abs(v[0]) < 1e-12  # waves travel east: no northward orbital velocity


def test_waves_make_the_thrusters_work_at_the_wave_frequency(wall_scenario):
    """Hs 1 m, Tp 16 s: the surge/sway thrust oscillates with the wave period (Fig. 10.21d)."""
    s = wall_scenario.with_changes(**{"duration_s": 200.0, "waves.hs_m": 1.0, "waves.tp_s": 16.0})
    calm = netpen.simulate(wall_scenario.with_changes(duration_s=200.0))
    wavy = netpen.simulate(s)
    t = wavy.column("t_s") > 60
    assert np.std(wavy.column("tau_x_n")[t]) > 5 * np.std(calm.column("tau_x_n")[t]) + 1.0


def test_sums_near_an_anchor_are_the_direct_sums():
    """The RK4 stages' anchored evaluation (angle addition + series) equals the direct sums to
    rounding, for steps of one physics tick and, past the series' range, for far points too."""
    from netpen.world.waves import NEAR_RAD, wave_sums, wave_sums_anchor, wave_sums_near

    rng = np.random.default_rng(3)
    sea = WaveComponents.jonswap_sea(1.5, 6.0, 3.3, 90.0, 100, rng)
    comps = (sea.omega_radps, sea.amplitude_m, sea.wavenumber_radpm, sea.phase_rad)
    anchor = np.empty((3, sea.omega_radps.size))
    far = 0
    for _ in range(500):
        x_b, z, t = rng.uniform(-50.0, 50.0), rng.uniform(0.0, 15.0), rng.uniform(0.0, 600.0)
        wave_sums_anchor(anchor, x_b, z, t, *comps)
        scale = rng.choice([0.01, 1.0])  # a physics step, or far beyond the series
        dx, dz, dt = (
            scale * rng.uniform(-2.0, 2.0),
            scale * rng.uniform(-1.0, 1.0),
            scale * rng.uniform(0.0, 1.0),
        )
        z1 = max(z + dz, 0.0)
        near = wave_sums_near(
            anchor, np.empty_like(anchor), dx, z1 - z, dt, sea.omega_radps, sea.wavenumber_radpm
        )
        direct = wave_sums(x_b + dx, z1, t + dt, *comps)
        far += scale == 1.0 and np.max(sea.omega_radps) * dt > NEAR_RAD
        np.testing.assert_allclose(near, direct, rtol=0, atol=1e-11)
    assert far > 100  # the fallback was exercised
