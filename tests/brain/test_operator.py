"""Operator commands (netpen.brain.operator) through a whole simulated run: each changes
what the vehicle does, at the next tick, and says so in the events."""

import json

import numpy as np
import pytest

import netpen
from netpen.brain.mission_events import EventCode
from netpen.brain.operator import MANUAL_TIMEOUT_S, SURFACE_DEPTH_M
from netpen.operator_input import OperatorCommandError, validate
from netpen.scenario import ScenarioError, default_inspection_scenario

TICK_S = 0.1  # the default control period


def _run(tmp_path, duration_s, actions, **changes):
    s = netpen.default_scenario().with_changes(duration_s=duration_s, operator=actions, **changes)
    result = netpen.simulate(s, out_dir=tmp_path)
    events = [json.loads(line) for line in (tmp_path / "events.jsonl").read_text().splitlines()]
    return result.columns, events


def _between(c, a, b):
    return (c["t_s"] >= a) & (c["t_s"] <= b)


def _first_phase_time(c, phase, after_s):
    i = np.flatnonzero((c["phase"] == phase) & (c["t_s"] >= after_s))
    return float(c["t_s"][i[0]]) if i.size else None


def test_hold_stops_along_net_motion_and_resume_starts_it_again(tmp_path):
    c, events = _run(tmp_path, 170.0, [{"t_s": 80.0, "command": "hold"}, {"t_s": 120.0, "command": "resume"}])
    assert _first_phase_time(c, "operator_hold", 80.0) <= 80.0 + TICK_S + 1e-9
    speed = np.hypot(c["u_mps"], c["v_mps"])
    held = _between(c, 95.0, 120.0 - TICK_S / 2)
    assert np.all(c["phase"][held] == "operator_hold")
    assert speed[held].max() < 0.05  # the 0.35 m/s crab has stopped
    assert np.abs(c["d_true_m"][held] - 3.0).max() < 0.3  # still facing the net where it stopped
    assert c["phase"][_between(c, 120.0, 170.0)][0] == "follow"  # the tick at 120 s applies it
    assert speed[_between(c, 150.0, 170.0)].mean() == pytest.approx(0.35, abs=0.05)
    codes = [e["code"] for e in events]
    assert codes == [EventCode.OPERATOR_HOLD, EventCode.OPERATOR_RESUME]
    assert events[0]["to_phase"] == "operator_hold" and events[0]["from_phase"] == "follow"


def test_a_new_distance_is_reached_within_a_minute(tmp_path):
    c, events = _run(tmp_path, 150.0, [{"t_s": 80.0, "command": "set_distance", "value": 2.5}])
    settled = _between(c, 90.0, 150.0)  # 10-70 s after the change
    error_m = np.abs(c["d_true_m"][settled] - 2.5)
    assert np.mean(error_m <= 0.1) >= 0.95
    # the cage's corners dip the distance: no more than they do when 2.5 m is the scenario's own
    own = netpen.simulate(
        netpen.default_scenario().with_changes(duration_s=150.0, **{"guidance.distance_m": 2.5})
    )
    own_error_m = np.abs(own.columns["d_true_m"][_between(own.columns, 60.0, 150.0)] - 2.5)
    assert error_m.max() <= own_error_m.max() + 0.02
    assert np.median(np.abs(c["d_true_m"][_between(c, 60.0, 80.0)] - 3.0)) <= 0.02  # before: the scenario's
    assert np.all(c["phase"][_between(c, 60.0, 150.0)] == "follow")  # no hold on the way
    (ev,) = events
    assert ev["code"] == EventCode.OPERATOR_DISTANCE and ev["args"] == [2.5, 3.0]
    assert ev["reason"] == "operator: desired distance 2.5 m (was 3 m)"


def test_a_new_direction_reverses_the_crab(tmp_path):
    c, events = _run(tmp_path, 170.0, [{"t_s": 90.0, "command": "set_direction", "value": "port"}])
    before, after = c["v_mps"][_between(c, 60.0, 85.0)].mean(), c["v_mps"][_between(c, 140.0, 170.0)].mean()
    assert before == pytest.approx(0.35, abs=0.03) and after == pytest.approx(-0.35, abs=0.03)
    assert np.median(np.abs(c["d_true_m"][_between(c, 140.0, 170.0)] - 3.0)) <= 0.02  # still at d_d
    assert events[0]["reason"] == "operator: travel to port (was starboard)"


def test_manual_input_drives_and_letting_go_holds(tmp_path):
    sticks = [0.4, 0.0, 0.0, 0.0]  # surge toward the net
    pulses = [{"t_s": 80.0 + 0.2 * i, "command": "manual", "value": sticks} for i in range(15)]
    c, events = _run(tmp_path, 100.0, pulses)
    last_input_s = pulses[-1]["t_s"]
    manual = c["phase"] == "operator_manual"
    assert c["t_s"][manual][0] <= 80.0 + TICK_S + 1e-9
    closing = _between(c, 80.0, last_input_s)
    assert c["d_true_m"][closing][-1] < c["d_true_m"][closing][0] - 0.2  # it went where the stick said
    released = _first_phase_time(c, "operator_hold", 80.0)
    assert last_input_s + MANUAL_TIMEOUT_S < released <= last_input_s + MANUAL_TIMEOUT_S + 2 * TICK_S
    assert np.all(c["phase"][c["t_s"] >= released] == "operator_hold")  # never back to autonomy
    assert [e["code"] for e in events] == [EventCode.OPERATOR_MANUAL, EventCode.OPERATOR_RELEASED]


def test_centred_sticks_release_at_once(tmp_path):
    actions = [
        {"t_s": 80.0, "command": "manual", "value": [0.0, 0.3, 0.0, 0.0]},
        {"t_s": 80.2, "command": "manual", "value": [0.0, 0.0, 0.0, 0.0]},
    ]
    c, _ = _run(tmp_path, 82.0, actions)
    assert _first_phase_time(c, "operator_hold", 80.0) <= 80.2 + TICK_S + 1e-9


def test_abort_surfaces_and_ends_the_run(tmp_path):
    c, events = _run(tmp_path, 400.0, [{"t_s": 80.0, "command": "abort"}, {"t_s": 90.0, "command": "resume"}])
    assert c["t_s"][-1] < 400.0  # done at the surface
    assert c["down_m"][-1] <= SURFACE_DEPTH_M + 0.05
    assert np.all(np.isin(c["phase"][c["t_s"] > 80.0 + TICK_S], ["operator_abort", "operator_abort_done"]))
    assert [e["code"] for e in events] == [EventCode.OPERATOR_ABORT, EventCode.AT_SURFACE]  # resume ignored


@pytest.mark.parametrize(
    ("kind", "value", "message"),
    [
        ("set_distance", -1.0, "guidance.distance_m: Input should be greater than 0 (got -1.0)"),
        ("set_distance", 9.0, "guidance.distance_m: 9 m needs a 9.43 m slant range, beyond dvl.max_range_m"),
        ("set_speed", "fast", "guidance.speed_mps: must be a number (got 'fast')"),
        ("set_direction", "up", "guidance.direction: Input should be 'starboard' or 'port' (got 'up')"),
        ("manual", [0.0, 0.0, 2.0, 0.0], "manual: needs four numbers in [-1, 1]"),
        ("hold", 1.0, "hold: takes no value"),
        ("jump", None, "unknown command 'jump'"),
    ],
)
def test_bad_commands_get_one_line_naming_the_field(kind, value, message):
    with pytest.raises(OperatorCommandError) as err:
        validate(kind, value, netpen.default_scenario())
    assert str(err.value).startswith(message) and "\n" not in str(err.value)


def test_the_mission_owns_depth_and_direction():
    inspection = default_inspection_scenario()
    for kind, value in (("set_depth", 8.0), ("set_direction", "port")):
        with pytest.raises(OperatorCommandError, match="the inspection mission sets it"):
            validate(kind, value, inspection)
    assert validate("set_speed", 0.2, inspection).value == 0.2


def test_a_bad_scheduled_command_names_its_entry():
    with pytest.raises(
        ScenarioError, match=r"operator\.1\.guidance\.distance_m: Input should be greater than 0"
    ):
        netpen.default_scenario().with_changes(
            operator=[{"t_s": 1.0, "command": "hold"}, {"t_s": 2.0, "command": "set_distance", "value": 0.0}]
        )


def test_metrics_score_against_what_the_operator_asked(tmp_path):
    actions = [
        {"t_s": 70.0, "command": "set_speed", "value": 0.2},
        {"t_s": 70.0, "command": "set_distance", "value": 2.5},
    ]
    s = netpen.default_scenario().with_changes(
        duration_s=160.0, operator=actions, **{"metrics.settle_s": 100.0}
    )
    result = netpen.simulate(s)
    c, m = result.columns, result.metrics
    late = c["t_s"] >= 100.0
    assert np.hypot(c["u_mps"], c["v_mps"])[late].mean() == pytest.approx(0.2, abs=0.02)
    assert m["speed_error_rms_mps"] < 0.03  # against 0.2 m/s, not the scenario's 0.35
    assert np.allclose(c["ye_true_m"][late], c["d_true_m"][late] - 2.5)  # the truth crosstrack too
    assert m["crosstrack_true_rms_m"] < 0.05
