"""The reaction: on a finding the mission stops, closes in for a confirming look,
backs out and resumes where it stopped.

One band (3 m) of the default inspection (fish, seakeeping laws) with three planted holes and the
reaction on, small images, in a moderate sea (0.2 m/s current, Hs 0.5 m): in the default's
0.35 m/s and Hs 1 m the sea sets the vehicle about 1 m inside its distance at 3 m depth, and the
gate rightly refuses every look there (the gate's own test below). The lap is completed, so the
band is finished after the looks.
"""

import json
import math

import numpy as np
import pytest

import netpen
from netpen.brain.mission import mission_step
from netpen.brain.mission_events import EVENT_DTYPE, EventCode
from netpen.brain.mission_plan import MissionPlan
from netpen.brain.mission_reaction import mission_alert
from netpen.brain.mission_records import (
    FOLLOW,
    NAV_OK,
    REACT_BACK,
    REACT_CLOSE,
    REACT_STOP,
    MissionInputs,
    MissionParams,
    MissionState,
    compiled_params,
)
from netpen.scenario import ScenarioError, default_inspection_scenario

HOLES = [(26.5, 3.0, 0.35, 0.3), (28.5, 3.4, 0.3, 0.4), (70.0, 3.2, 0.4, 0.3)]  # arc, depth, width, height
INSPECTION_M = 2.0
REACT_PHASES = ("react_stop", "react_close", "react_look", "react_back")


def _scenario(**reaction):
    base = default_inspection_scenario().model_dump(exclude_none=True)
    base["net"]["damage"] = {
        "holes": [{"arc_m": a, "depth_m": z, "width_m": w, "height_m": h, "seed": k}
                  for k, (a, z, w, h) in enumerate(HOLES)],
        "fish_density_per_m3": 0.3,
    }  # fmt: skip
    base["camera"].update({"width_px": 480, "frame_spacing_m": 1.0})
    base["mission"].update({"depths_m": [3.0], "reaction": {"enabled": True, **reaction}})
    base["duration_s"] = 1200.0
    base["current"]["speed_mps"], base["waves"]["hs_m"] = 0.2, 0.5  # a sea that leaves room to look
    return netpen.scenario.scenario_from_dict(base, source="test")


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    return netpen.simulate(
        _scenario(inspection_distance_m=INSPECTION_M), out_dir=tmp_path_factory.mktemp("react")
    )


def _segments(phase: np.ndarray, name: str) -> list[tuple[int, int]]:
    """(first, last) row of each contiguous run of ``name``."""
    on = np.flatnonzero(phase == name)
    if not len(on):
        return []
    breaks = np.flatnonzero(np.diff(on) > 1)
    starts = np.r_[on[0], on[breaks + 1]]
    ends = np.r_[on[breaks], on[-1]]
    return list(zip(starts.tolist(), ends.tolist(), strict=True))


def test_the_mission_reacts_and_still_finishes_its_band(run):
    m = run.metrics
    assert m["mission_outcome"] == "completed", m["mission_events"]
    assert m["bands_completed"] == 1
    assert m["findings_looks"] >= 1 and m["findings_looks_confirmed"] >= 1
    assert m["min_true_distance_m"] >= 1.5  # back-off and closest-approach protections still hold
    phase = np.asarray(run.columns["phase"])
    assert set(REACT_PHASES) <= set(phase.tolist())  # the phase column shows the reaction


def test_closest_approach_during_each_look_is_kept(run):
    phase, d_true = np.asarray(run.columns["phase"]), np.asarray(run.columns["d_true_m"])
    looks = _segments(phase, "react_look")
    assert len(looks) == run.metrics["findings_looks"]
    # how each look began: at its distance, or on the close step's timeout (the vehicle could not
    # close in against the current and waves there in time: the mission notes it and looks anyway)
    began = [ev["code"] for ev in _events(run.out_dir)
             if ev["code"] in (EventCode.REACT_AT_DISTANCE, EventCode.REACT_NOT_AT_DISTANCE)]  # fmt: skip
    assert len(began) == len(looks)
    for (a, b), code in zip(looks, began, strict=True):
        assert d_true[a : b + 1].min() >= INSPECTION_M - 0.3, (a, b)
        if code == EventCode.REACT_AT_DISTANCE:
            assert d_true[a : b + 1].mean() < 3.0 - 0.5  # it did close in
    assert EventCode.REACT_AT_DISTANCE in began  # and at least one look did


def test_each_reaction_resumes_in_the_band_where_it_stopped(run):
    c = run.columns
    phase = np.asarray(c["phase"])
    north, east = np.asarray(c["north_m"]), np.asarray(c["east_m"])
    radius = 157.0 / (2 * math.pi)
    arc = np.unwrap(np.arctan2(east, north)) * radius  # along the net, about the cage centre (truth)
    for _, b in _segments(phase, "react_stop"):
        stopped = arc[b]  # the stop settled
        resume = b + 1 + int(np.argmax(phase[b + 1 :] == "follow"))
        assert phase[resume] == "follow" and set(phase[b + 1 : resume].tolist()) <= set(REACT_PHASES) | {
            "back_off"
        }
        assert abs(arc[resume] - stopped) < 1.5, (arc[resume], stopped)
        # and moving on along the net in the travel direction (starboard: clockwise, growing arc)
        later = min(resume + 200, len(arc) - 1)
        if phase[later] == "follow":
            assert arc[later] > arc[resume] + 2.0


def test_every_step_is_logged_in_order_with_its_reason(run):
    reacting = {int(c) for c in EventCode if EventCode.FINDING_ALERT <= c <= EventCode.FINDING_REJECTED}
    codes = [ev for ev in _events(run.out_dir) if ev["code"] in reacting]
    stops = [k for k, ev in enumerate(codes) if ev["code"] == EventCode.REACT_STOP]
    assert stops
    ends = (EventCode.REACT_RESUME, EventCode.REACT_NOT_BACK)
    for k in stops:
        finding = codes[k]["args"][0]
        end = next(j for j in range(k, len(codes)) if codes[j]["code"] in ends)
        steps = codes[k - 1 : end + 1]
        names = [EventCode(ev["code"]).name for ev in steps]
        assert names[:2] == ["FINDING_ALERT", "REACT_STOP"], names
        if set(names) & {"REACT_SATURATED", "REACT_TOO_CLOSE"}:  # the gate backed out early
            early = next(j for j, nm in enumerate(names) if nm in ("REACT_SATURATED", "REACT_TOO_CLOSE"))
            assert steps[early]["to_phase"] == "react_back" and steps[-1]["to_phase"] == "follow"
            continue
        assert names[2] in ("REACT_STOPPED", "REACT_NOT_STOPPED")
        assert names[3] in ("REACT_AT_DISTANCE", "REACT_NOT_AT_DISTANCE")
        assert names[4] == "REACT_LOOKED"
        assert names[5] in ("FINDING_CONFIRMED", "FINDING_REJECTED") and len(names) == 7, names
        assert [ev["to_phase"] for ev in steps[1:5]] == [
            "react_stop",
            "react_close",
            "react_look",
            "react_back",
        ]
        assert steps[-1]["to_phase"] == "follow"
        # the reason names the finding at every step but the stop's settling
        assert all(finding in ev["args"] for ev in steps if ev["code"] not in _STEPS_WITHOUT_ID)
        assert all(ev["reason"] for ev in steps)
    stop = codes[stops[0]]
    assert "finding" in stop["reason"] and "net heading" in stop["reason"] and "depth" in stop["reason"]


_STEPS_WITHOUT_ID = {int(EventCode.REACT_STOPPED), int(EventCode.REACT_NOT_STOPPED)}


def _events(out_dir) -> list[dict]:
    return [json.loads(line) for line in (out_dir / "events.jsonl").read_text().splitlines()]


def test_findings_output_marks_the_confirmed_ones(run):
    rows = json.loads((run.out_dir / "findings.json").read_text())
    looked = [r for r in rows if r["confirmed"] is not None]
    confirmed = [r for r in looked if r["confirmed"]]
    assert confirmed and all(r["look_frame"] >= 0 and r["true_hole"] >= 0 for r in confirmed)
    looks = json.loads((run.out_dir / "looks.json").read_text())
    assert {r["look_frame"] for r in confirmed} <= {lk["best_frame"] for lk in looks if lk["confirmed"]}
    assert "confirmed" in (run.out_dir / "findings.csv").read_text().splitlines()[0]


def test_inspection_distance_is_validated():
    with pytest.raises(ScenarioError, match="mission.reaction.inspection_distance_m"):
        _scenario(inspection_distance_m=1.2)  # closer than mission.min_distance_m
    with pytest.raises(ScenarioError, match="mission.reaction.inspection_distance_m"):
        _scenario(inspection_distance_m=5.0)  # beyond the camera's useful range
    with pytest.raises(ScenarioError, match="cannot run"):  # the payload runs on the python engine only
        _scenario().with_changes(**{"sim.engine": "compiled"})


def test_alerts_outside_following_or_beyond_the_band_limit_are_noted_not_followed():
    p = compiled_params(MissionParams(react=True, max_reactions_per_band=1))
    buf = np.zeros(8, EVENT_DTYPE)
    st, n = mission_alert(p, MissionState(phase=FOLLOW), 10.0, 1.0, 0.9, 0.5, 3.0, buf, 0)
    assert st.phase == REACT_STOP and st.reactions == 1 and st.finding == 1.0
    assert [int(c) for c in buf["code"][:n]] == [EventCode.FINDING_ALERT, EventCode.REACT_STOP]
    again = st._replace(phase=FOLLOW)
    st2, n = mission_alert(p, again, 20.0, 2.0, 0.9, 0.5, 3.0, buf, 0)
    assert st2.phase == FOLLOW and int(buf["code"][n - 1]) == EventCode.REACT_SKIPPED_BAND
    st3, n = mission_alert(p, MissionState(), 5.0, 3.0, 0.9, 0.5, 3.0, buf, 0)  # diving
    assert st3.phase == MissionState().phase and int(buf["code"][n - 1]) == EventCode.REACT_SKIPPED_PHASE
    off, n = mission_alert(
        compiled_params(MissionParams()), MissionState(phase=FOLLOW), 1.0, 1.0, 1.0, 0, 3, buf, 0
    )
    assert off.phase == FOLLOW and n == 0  # the reaction off: alerts are ignored


def test_the_gate_refuses_an_alert_the_thrusters_cannot_afford():
    """Saturated on average (the supervisor's own average) or a raised sea margin: noted, not followed."""
    p = compiled_params(MissionParams(react=True))
    buf = np.zeros(8, EVENT_DTYPE)
    saturated = MissionState(phase=FOLLOW, scale_avg=0.8)
    st, n = mission_alert(p, saturated, 10.0, 1.0, 0.9, 0.5, 3.0, buf, 0)
    assert st.phase == FOLLOW and st.reactions == 0
    assert [int(c) for c in buf["code"][:n]] == [EventCode.FINDING_ALERT, EventCode.REACT_REFUSED_SATURATED]
    assert tuple(buf["args"][1]) == pytest.approx((1.0, 0.8, MissionParams().overpowered_scale))
    # a margin that leaves the look no room (2 m + 1 m reaches d_d = 3 m): refused
    st, n = mission_alert(p, MissionState(phase=FOLLOW), 10.0, 2.0, 0.9, 0.5, 3.0, buf, 0, 1.0, 3.0)
    assert st.phase == FOLLOW and int(buf["code"][n - 1]) == EventCode.REACT_REFUSED_MARGIN
    # a smaller one stays in force on top of the look's distance: the look goes ahead
    st, n = mission_alert(p, MissionState(phase=FOLLOW), 10.0, 3.0, 0.9, 0.5, 3.0, buf, 0, 0.3, 3.0)
    assert st.phase == REACT_STOP


def test_the_hold_brings_the_camera_back_to_the_finding_the_stop_carried_it_past():
    p = compiled_params(MissionParams(react=True, inspection_distance_m=2.0))
    plan = MissionPlan(np.array([3.0]), 3.0, 1.0)
    buf = np.zeros(64, EVENT_DTYPE)
    st = MissionState(phase=FOLLOW, since_s=0.0, last_t_s=0.0)
    st, _ = mission_alert(p, st, 0.0, 1.0, 0.9, 0.0, 3.0, buf, 0, 0.0, 3.0, 0.5)  # 0.5 m ahead
    assert st.phase == REACT_STOP and st.finding_ahead_m == 0.5
    speed_scales = []
    for k in range(1, 400):  # decelerating from 0.3 m/s over 5 s: 0.75 m along, then standing
        along = max(0.0, 0.3 * (1.0 - 0.1 * k / 5.0))
        inp = MissionInputs(0.1 * k, 3.0, 0.0, NAV_OK, 3.0, 0.0, 1.0, math.nan, along, 0.0, 0.0)
        st, cmd, _ = mission_step(p, plan, st, inp, buf, 0)
        speed_scales.append(cmd.speed_scale)
    assert st.phase != REACT_STOP and st.drift_m == pytest.approx(0.75, abs=0.02)
    assert speed_scales[-1] < 0.0  # 0.25 m past the finding: back toward it


def test_the_sea_set_measured_while_following_moves_the_look_out_or_refuses_it():
    """The supervisor measures how far the sea sets the vehicle inside the distance it holds
    (reference plus the sea laws' margin) and keeps that outside the inspection distance."""
    p = compiled_params(MissionParams(react=True, inspection_distance_m=2.0))
    plan = MissionPlan(np.array([3.0]), 3.0, 1.0)
    buf = np.zeros(64, EVENT_DTYPE)

    def follow(distances_m, margin_m):
        st = MissionState(phase=FOLLOW, since_s=0.0, last_t_s=0.0)
        for k, d in enumerate(distances_m, start=1):
            inp = MissionInputs(0.1 * k, 3.0, 0.0, NAV_OK, d, 0.0, 1.0, math.nan, 0.0, 0.0, margin_m)
            st, _, _ = mission_step(p, plan, st, inp, buf, 0)
        return st

    # a wave train about 3.2 m (d_d 3 m + a 0.2 m margin) dipping to 2.9 m: set 0.3 m
    waves = 3.2 - 0.3 * np.abs(np.sin(np.linspace(0.0, 6 * math.pi, 400)))
    st = follow(waves, 0.2)
    assert st.dip_m == pytest.approx(0.3, abs=1e-3)
    st, n = mission_alert(p, st, 50.0, 1.0, 0.9, 0.5, 3.0, buf, 0, 0.2, 3.0)
    assert st.phase == REACT_STOP  # 2 m + 0.3 m leaves room inside 3 m
    # a look held at 2.3 m: the close step ramps to inspection distance + set, not to 2 m
    inp = MissionInputs(60.0, 3.0, 0.0, NAV_OK, 3.2, 0.0, 1.0, math.nan, 0.0, 0.0, 0.2)
    st = st._replace(phase=REACT_CLOSE, since_s=50.0, last_t_s=59.9, distance_ref_m=2.302)
    st, cmd, _ = mission_step(p, plan, st, inp, buf, 0)
    assert cmd.distance_d_m == pytest.approx(2.3, abs=1e-3)
    # the sea that set it 1 m in: no look (2 m + 1 m cannot come closer than 3 m - 0.2 m)
    rough = follow(3.2 - 1.0 * np.abs(np.sin(np.linspace(0.0, 6 * math.pi, 400))), 0.2)
    st, n = mission_alert(p, rough, 50.0, 2.0, 0.9, 0.5, 3.0, buf, 0, 0.2, 3.0)
    assert st.phase == FOLLOW and int(buf["code"][n - 1]) == EventCode.REACT_REFUSED_SEA
    assert tuple(buf["args"][n - 1]) == pytest.approx((2.0, 1.0, 2.0), abs=1e-3)
    # a new band measures its own set, keeping the last band's for the lap ahead
    stepped = rough._replace(band=1)
    inp = MissionInputs(99.0, 3.0, 0.0, NAV_OK, 3.2, 0.0, 1.0, math.nan, 0.0, 0.0, 0.2)
    stepped, _, _ = mission_step(p, MissionPlan(np.array([3.0, 6.0]), 3.0, 1.0), stepped, inp, buf, 0)
    assert stepped.dip_band == 1 and stepped.dip_m == 0.0
    assert stepped.dip_prev_m == pytest.approx(1.0, abs=1e-3)


@pytest.mark.parametrize("case", ["too_close", "saturated"])
def test_a_reaction_backs_out_early_when_too_close_or_saturated(case):
    p = compiled_params(MissionParams(react=True, inspection_distance_m=2.0))
    plan = MissionPlan(np.array([3.0]), 3.0, 1.0)
    st = MissionState(phase=REACT_CLOSE, since_s=0.0, last_t_s=0.0, finding=4.0)
    buf = np.zeros(16, EVENT_DTYPE)
    d, scale = (1.7, 1.0) if case == "too_close" else (2.5, 0.0)  # 1.7 m: inside 2 m - 0.2 m
    for k in range(1, 200):
        inp = MissionInputs(0.1 * k, 3.0, 0.0, NAV_OK, d, 0.0, scale, math.nan, 0.0, 0.0, 0.0)
        st, _, n = mission_step(p, plan, st, inp, buf, 0)
        codes = [int(c) for c in buf["code"][:n]]
        if EventCode.REACT_TOO_CLOSE in codes or EventCode.REACT_SATURATED in codes:
            break
    code = EventCode.REACT_TOO_CLOSE if case == "too_close" else EventCode.REACT_SATURATED
    assert code in codes and st.phase == REACT_BACK
