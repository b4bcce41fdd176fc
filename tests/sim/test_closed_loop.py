"""Closed loop: wall following and the default cage."""

import numpy as np
import pytest

import netpen


def _after(result, t_s):
    return result.column("t_s") >= t_s


@pytest.mark.parametrize("direction", ["starboard", "port"])
def test_wall_following_no_current(wall_scenario, direction):
    r = netpen.simulate(wall_scenario.with_changes(**{"guidance.direction": direction}))
    ye = r.column("ye_true_m")[_after(r, 60.0)]
    assert np.max(np.abs(ye)) < 0.02
    assert r.metrics["along_net_distance_m"] > 0.9 * 0.35 * (wall_scenario.duration_s - 60.0)


@pytest.mark.parametrize("direction", ["starboard", "port"])
@pytest.mark.parametrize("toward_deg", [0.0, 45.0, 90.0, 135.0, 180.0, 225.0, 270.0, 315.0])
def test_wall_following_in_current(wall_scenario, direction, toward_deg):
    s = wall_scenario.with_changes(
        **{"guidance.direction": direction, "current.speed_mps": 0.35, "current.toward_deg": toward_deg}
    )
    r = netpen.simulate(s)
    ye = r.column("ye_true_m")[_after(r, 60.0)]
    assert np.max(np.abs(ye)) < 0.05
    assert r.metrics["along_net_distance_m"] > 5.0  # it still makes headway
    assert not r.metrics["collided"]


def test_default_cage():
    r = netpen.simulate(netpen.default_scenario())
    m = r.metrics
    assert m["laps"] >= 1.0
    assert m["crosstrack_true_max_abs_m"] <= 0.3
    assert m["min_true_distance_m"] >= 2.0
    assert not m["collided"]
    # the brain's estimate agrees with the truth (the thesis: < 7 cm at d_d = 3 m, 10.1)
    assert m["distance_error_max_abs_m"] < 0.07
