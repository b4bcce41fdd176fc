"""The thesis's full method in closed loop."""

import math

import numpy as np
import pytest

import netpen
from netpen.study.reproduce import CORNER_ANTICIPATION, DISTURBED, THESIS_NET_CONTROL, _open_water


@pytest.fixture(scope="module")
def cage():
    return netpen.default_scenario()


def test_net_following_thesis_controllers_calm(cage):
    m = netpen.simulate(cage.with_changes(**THESIS_NET_CONTROL)).metrics
    assert m["laps"] >= 1.0
    assert m["crosstrack_true_max_abs_m"] <= 0.2


def test_net_following_in_current_and_waves(cage):
    # the default 600 s (0.86 laps after settling): within the thesis's 0.43 m there; over
    # the whole first lap it is 0.50 m (netpen reproduce scores the lap, docs/reproduce.md)
    m = netpen.simulate(cage.with_changes(**THESIS_NET_CONTROL, **DISTURBED)).metrics
    assert m["laps"] < 1.0
    assert m["crosstrack_true_max_abs_m"] <= 0.43
    assert m["min_true_distance_m"] >= 2.0


def test_first_lap_is_one_turn_about_the_centre(cage):
    from netpen.sim.build import build_net
    from netpen.sim.metrics import first_lap, laps_completed

    r = netpen.simulate(cage.with_changes(duration_s=600.0))
    s, cols = r.scenario, r.columns
    start, end = first_lap(cols, build_net(s), s.guidance.direction, s.metrics.settle_s)
    window = (cols["t_s"] >= start) & (cols["t_s"] <= end)
    assert laps_completed(cols, build_net(s), s.guidance.direction, window) == pytest.approx(1.0, abs=2e-3)
    assert first_lap(cols, build_net(s), s.guidance.direction, end) is None  # no second lap in 600 s


def test_corner_anticipation_halves_the_corner_error(cage, wall_scenario):
    flat = cage.with_changes(**{"net.kink_deg": 45.0})
    plain = netpen.simulate(flat).metrics["crosstrack_true_max_abs_m"]
    anticip = netpen.simulate(flat.with_changes(**CORNER_ANTICIPATION)).metrics["crosstrack_true_max_abs_m"]
    assert anticip <= 0.5 * plain
    for s in (cage, wall_scenario):  # and does no harm where there is no sharp corner
        a = netpen.simulate(s).metrics["crosstrack_true_max_abs_m"]
        b = netpen.simulate(s.with_changes(**CORNER_ANTICIPATION)).metrics["crosstrack_true_max_abs_m"]
        assert b <= a + 0.01


def test_ilos_reaches_the_theorem_2_equilibrium(wall_scenario):
    """(7.10) with sigma 0.05, Delta 1, a 0.3 m/s current toward the wall: y_int -> (A.12)."""
    U, V, sigma = 0.5, 0.3, 0.05
    s = wall_scenario.with_changes(
        **{
            "duration_s": 800.0,
            "current.speed_mps": V,
            "current.toward_deg": 90.0,
            "guidance.sigma": sigma,
            "guidance.relative_velocity": True,
            "guidance.speed_mps": U,
        }
    )
    r = netpen.simulate(s)
    u_cd = V  # cos(psi_d) V_x + sin(psi_d) V_y with psi_d = east, the current toward east (A.10)
    y_int_eq = -(1.0 / sigma) * u_cd / math.sqrt(U**2 - u_cd**2)  # (A.12)
    assert r.column("y_int_m")[-1] == pytest.approx(y_int_eq, rel=0.02)
    assert abs(r.column("ye_true_m")[-1]) < 0.01


def test_sta_pulse_train_thesis_gain_diverges_decreasing_gain_stays_bounded():
    ch = {
        "task": "reference_tracking",
        "duration_s": 900.0,
        "references.heading.kind": "pulse",
        "references.heading.amplitude_deg": 90.0,
        "references.heading.period_s": 60.0,
        "references.heading.t0_s": 10.0,
    }
    thesis = netpen.simulate(_open_water(**ch, **{"control.heading": "sta"}))
    paper = netpen.simulate(_open_water(**ch, **{"control.heading": "sta-shtessel"}))
    t = thesis.column("t_s")
    a_th, a_p = thesis.column("alpha_heading"), paper.column("alpha_heading")
    i300, i600 = np.searchsorted(t, 300.0), np.searchsorted(t, 600.0)
    assert a_th[-1] > 1.5 * a_th[i600] > 1.5**2 * a_th[i300]  # grows without bound
    assert np.max(a_p[i300:]) < 2 * np.max(a_p[:i300]) + 1.0  # bounded
    # tracking stays stable: 20 s after every edge the heading is on its reference
    late = np.array([(x - 10.0) % 30.0 > 20.0 for x in t]) & (t > 300)
    err = np.degrees(np.abs(np.angle(np.exp(1j * (paper.column("yaw_rad") - paper.column("psi_d_rad"))))))
    assert np.max(err[late]) < 3.0


def test_reproduce_writes_summary(tmp_path):
    from typer.testing import CliRunner

    from netpen.cli import app

    result = CliRunner().invoke(app, ["reproduce", "--out", str(tmp_path), "--only", "smc_depth_gz"])
    assert result.exit_code == 0, result.output
    text = (tmp_path / "summary.md").read_text()
    assert "smc_depth_gz" in text and (tmp_path / "summary.csv").is_file()
    assert (tmp_path / "fig10_14_smc_depth_gz.png").is_file()
    bad = CliRunner().invoke(app, ["reproduce", "--out", str(tmp_path), "--only", "nope"])
    assert bad.exit_code == 2
