"""Mission timing: the prediction's physics, the choices, and the opt-out."""

import math

import numpy as np

from netpen.brain.mission_records import MissionParams
from netpen.brain.mission_timing import (
    VehicleTiming,
    along_net_speed_mps,
    choose_band_order,
    choose_direction,
    lap_time_s,
)
from netpen.brain.sea import SeaParams

ARGUS = VehicleTiming(250.0, 200.0, 175.0, 350.0, 350.0, 400.0, 282.8, 212.1, 212.1, 150.0, 0.35, 1.0)
SEA = SeaParams(current_speedup=True, max_speedup=1.0, surge_priority=True)
R = 157.0 / (2 * math.pi) - 3.0


def test_calm_lap_is_length_over_speed():
    lap, mean = lap_time_s(ARGUS, SEA, R, 1.0, 0.0, 0.0, 15.0)
    assert math.isclose(lap, 2 * math.pi * R * (1 + 15 / 360) / 0.35, rel_tol=1e-9)
    assert math.isclose(mean, 0.35, rel_tol=1e-9)


def test_current_slows_where_it_pushes_onto_the_net_against_travel():
    # facing east (net normal 90 deg), current toward east: onto the net; travel south (starboard)
    onto = along_net_speed_mps(ARGUS, SEA, math.radians(135.0), 1.0, 0.0, 0.35)[0]
    with_current = along_net_speed_mps(ARGUS, SEA, math.radians(0.0), 1.0, 0.0, 0.35)[0]
    assert onto < 0.35 < with_current <= 0.7 + 1e-12


def test_uniform_current_round_a_circle_is_a_tie_the_planned_direction_is_kept():
    for sign in (1.0, -1.0):
        chosen, _, saving = choose_direction(ARGUS, SEA, R, sign, 0.1, 0.3, 15.0)
        assert chosen == sign and saving == 0.0


def test_choice_picks_the_faster_direction_when_one_exists():
    weak_port = ARGUS._replace(authority_port_y_n=0.5 * ARGUS.authority_y_n)  # a weak thruster
    chosen, lap, saving = choose_direction(weak_port, SEA, R, -1.0, 0.0, 0.35, 15.0)
    port, _ = lap_time_s(weak_port, SEA, R, -1.0, 0.0, 0.35, 15.0)
    starboard, _ = lap_time_s(weak_port, SEA, R, 1.0, 0.0, 0.35, 15.0)
    assert starboard < port and chosen == 1.0 and math.isclose(saving, port - starboard)


def test_band_order_from_the_current_depth():
    m = MissionParams()
    bands = [3.0, 6.0, 9.0, 12.0]
    assert choose_band_order(ARGUS, m, bands, 0.5)[0] == bands  # from the surface: top-down
    order, saving = choose_band_order(ARGUS, m, bands, 12.0)  # already deep: bottom-up
    assert order == bands[::-1] and saving > 0.0


def _short(plan: str, speed: float, duration: float):
    from netpen.scenario import scenario_from_dict
    from netpen.sim.runner import simulate

    s = scenario_from_dict(
        {
            "name": "timing", "seed": 1, "duration_s": duration, "task": "inspection",
            "vehicle": {"position_ned_m": [3.0, 0.0, 2.5], "euler_deg": [0.0, 0.0, 0.0]},
            "net": {"kind": "cage", "circumference_m": 60.0},
            "current": {"speed_mps": speed, "toward_deg": 90.0},
            "mission": {"depths_m": [3.0], "plan": plan},
            "metrics": {"settle_s": 0.0},
        }
    )  # fmt: skip
    return simulate(s)


def test_prediction_within_25_percent_calm_and_current_and_opt_out_is_today():
    for speed in (0.0, 0.25):
        r = _short("predict", speed, 900.0)
        m = r.metrics
        assert m["mission_outcome"] == "completed"
        assert abs(m["predicted_mission_time_s"] / m["mission_time_s"] - 1.0) < 0.25, (speed, m)
    fixed, predict = _short("fixed", 0.25, 120.0), _short("predict", 0.25, 120.0)
    for k in ("north_m", "east_m", "down_m", "yaw_rad"):
        np.testing.assert_array_equal(fixed.log[k], predict.log[k])


def test_band_order_with_steps_along_net_from_the_surface_is_top_down():
    # the steps fly along the net in either order: only the dive (at the depth ramp's rate at most)
    # and the ascent differ, and from the surface top-down dives less
    m = MissionParams(steps_along_net=True)
    bands = [3.0, 5.25, 7.5, 9.75, 12.0]
    order, saving = choose_band_order(ARGUS, m, bands, 0.5)
    assert order == bands and saving == 0.0
    assert choose_band_order(ARGUS, m, bands, 12.0)[0] == bands[::-1]


def test_fastest_on_the_default_inspection_flies_the_fixed_mission():
    """The default inspection's choices are the planned ones (from the surface top-down; a uniform
    current round a circular cage is a tie), so "fixed" (the compiled engine's) is the same mission."""
    from netpen.scenario import default_inspection_scenario
    from netpen.sim.runner import simulate

    s = default_inspection_scenario().with_changes(duration_s=90.0)
    assert s.mission.plan == "fastest" and s.mission.steps_along_net
    fastest, fixed = simulate(s), simulate(s.with_changes(**{"mission.plan": "fixed"}))
    for k in ("north_m", "east_m", "down_m", "yaw_rad"):
        np.testing.assert_array_equal(fastest.log[k], fixed.log[k])
    assert "predicted_mission_time_s" in fastest.metrics and fastest.metrics["depth_bands_m"][0] == 3.0


def test_depth_bands_metric_lists_the_bands_in_the_order_flown():
    from netpen.brain.mission_events import EventCode, MissionEvent
    from netpen.sim.metrics import mission_metrics

    cols = {"t_s": np.array([0.0, 10.0, 20.0, 30.0]), "mission_band": np.array([1, 1, 2, 2])}
    planned = [3.0, 7.5, 12.0]
    reversed_ = MissionEvent(0.0, "dive", "dive", "", EventCode.BANDS_ORDERED, (12.0, 3.0, 40.0))
    kept = MissionEvent(0.0, "dive", "dive", "", EventCode.BANDS_ORDERED, (3.0, 12.0, 0.0))
    assert mission_metrics([reversed_], planned, cols)["depth_bands_m"] == [12.0, 7.5, 3.0]
    assert mission_metrics([kept], planned, cols)["depth_bands_m"] == planned
    assert mission_metrics([], planned, cols)["depth_bands_m"] == planned
