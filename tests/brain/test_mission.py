"""Mission supervisor: the compiled law, its typed events, search, bands, back-off and escape."""

import json
import math
import os
import subprocess
import sys
from dataclasses import asdict
from pathlib import Path

import numpy as np
import pytest

from netpen._jit import JIT_ENABLED, numba
from netpen.brain.mission import mission_note, mission_step
from netpen.brain.mission_camera import CameraConfig
from netpen.brain.mission_events import (
    ESCAPING,
    EVENT_DTYPE,
    MAX_EVENTS_PER_TICK,
    EventCode,
    MissionEvent,
    describe,
)
from netpen.brain.mission_plan import depth_bands, depth_ramp, mission_plan
from netpen.brain.mission_records import (
    MODES,
    NAV_OK,
    NAV_STATUSES,
    PHASE_CODES,
    PHASES,
    MissionInputs,
    MissionParams,
    MissionState,
    compiled_params,
)
from netpen.brain.mission_supervisor import MissionSupervisor
from netpen.brain.references import REF_PSI_D, REF_PSI_RATE_D, REF_SIZE, REF_U_D, REF_V_D
from netpen.brain.tasks import SEARCH_YAW_RATE_RADPS, expanding_square_leg, search_references
from netpen.frames import wrap_angle
from netpen.scenario import MissionSpec, default_inspection_scenario
from netpen.sim.build import _mission

ROOT = Path(__file__).resolve().parents[2]


def _same(a: tuple, b: tuple) -> bool:
    """Records equal field by field, NaN equal to NaN ("none" in both)."""
    return all(x == y or (math.isnan(x) and math.isnan(y)) for x, y in zip(a, b, strict=True))


def _in_phase(sup: MissionSupervisor, phase: str, **fields) -> MissionSupervisor:
    sup.record = sup.record._replace(phase=PHASE_CODES[phase], **fields)
    return sup


def _following_supervisor(depths=(3.0,)) -> MissionSupervisor:
    sup = MissionSupervisor(MissionParams(depths_m=depths), CameraConfig(), 3.0, "starboard")
    return _in_phase(sup, "follow", last_net_heading_rad=0.0)


def _tick(sup, t, d, scale=1.0, heading=0.4, closest=None):
    seen = d is not None
    return sup.step(t, 3.0, heading, "ok", d, heading if seen else None, scale, closest)


# -- tables and records ----------------------------------------------------------------------------


def test_name_tables_and_the_scenario_keys():
    assert PHASES[PHASE_CODES["step_depth"]] == "step_depth" and len(set(PHASES)) == len(PHASES)
    assert len(set(MODES)) == len(MODES) and NAV_STATUSES[NAV_OK] == "ok"
    # [mission.reaction]: build.py maps its keys; plan: the brain's (BrainConfig.mission_plan)
    keys = set(MissionSpec.model_fields) - {"reaction", "plan"}
    assert keys <= set(MissionParams._fields)  # every [mission] key is a parameter
    p = _mission(default_inspection_scenario())  # build.py's one-line conversion still works
    assert isinstance(p, MissionParams) and p.depths_m == () and isinstance(hash(p), int)
    k = compiled_params(MissionParams(depths_m=(3.0, 4), lost_net_timeout_s=20, close_ticks=5.0))
    assert k.depths_m.dtype == np.float64 and k.depths_m.tolist() == [3.0, 4.0]
    assert type(k.lost_net_timeout_s) is float and type(k.close_ticks) is int


def test_the_state_view_names_the_codes_and_is_read_only():
    sup = _following_supervisor()
    assert sup.state.phase == "follow" and sup.state.band == 0 and sup.state.resume_phase == "acquire"
    assert sup.state.scale_avg == 1.0 and math.isnan(sup.state.escape_heading_rad)
    with pytest.raises(AttributeError):
        sup.state.phase = "done"


# -- event texts -----------------------------------------------------------------------------------

# every code's text against the f-string the supervisor and the brain wrote before the codes
TEXTS = {
    EventCode.AT_FIRST_DEPTH: ((3.0,), f"at the first depth {3.0:.1f} m"),
    EventCode.NET_SEEN: ((4.04,), f"net seen at {4.04:.1f} m"),
    EventCode.ACQUIRED: ((3.0, 3.0), f"holding {3.0:g} m from the net; band 1 at {3.0:.1f} m"),
    EventCode.LAP_DONE: ((2.0, 5.25), f"lap done; to band {2} at {5.25:.1f} m"),
    EventCode.LAST_LAP_DONE: ((12.0,), f"lap done at the last band ({12.0:.1f} m)"),
    EventCode.AT_BAND: ((3.0, 7.5), f"at band {3} ({7.5:.1f} m)"),
    EventCode.AT_SURFACE: ((), "at the surface"),
    EventCode.TOO_CLOSE: ((1.4449, 1.5), f"{1.4449:.2f} m from the net, closer than {1.5:g} m"),
    EventCode.CLEAR: ((), "clear of the net again"),
    EventCode.BACKED_OFF_HOLDING: ((8.0,), f"backed off for {8.0:g} s: holding"),
    EventCode.DEPTH_LIMIT: ((20.04, 20.0), f"depth {20.04:.1f} m beyond the limit {20.0:.1f} m"),
    EventCode.DVL_FROZEN: ((), "DVL frozen: its messages repeat"),
    EventCode.NET_LOST: ((20.0,), f"net lost: no good fit for {20.0:g} s after coasting"),
    EventCode.SATURATED_TOO_LONG: ((60.0,), f"thrusters saturated for more than {60.0:g} s"),
    EventCode.NO_NET_FOUND: ((300.0,), f"no net found in {300.0:g} s of search"),
    EventCode.THRUSTERS_FAILED: (
        (0b101,),
        f"thruster(s) {'1, 3'} failed: too little thrust left to work near the net",
    ),
    EventCode.ESCAPE_OVERPOWERED: (
        (29.4, 0.504),
        f"thrusters saturated for {29.4:.0f} s and {0.504:.2f} m lost to the net"
        ": escaping away from the net to the surface",
    ),
    EventCode.ESCAPE_NET_CLOSING: (
        (1.234,),
        f"net closing to {1.234:.2f} m at full reverse thrust: escaping away from the net to the surface",
    ),
    EventCode.ESCAPE_STILL_CLOSE: (
        (1.45,),
        f"still {1.45:.2f} m from the net after backing off: escaping away from the net to the surface",
    ),
    EventCode.ESCAPE_THRUSTERS_FAILED: (
        (0b10,),
        "thruster(s) 2 failed: too little thrust left to work near the net"
        ": escaping away from the net to the surface",
    ),
    EventCode.ESCAPE_CURRENT: (
        (0.7, 0.0, 0.44),
        "current 0.70 m/s onto the net toward 000 deg beyond the vehicle's 0.44 m/s"
        ": escaping away from the net to the surface",
    ),
    EventCode.NET_LOST_COASTING: ((), "net lost: coasting on the last estimate"),
    EventCode.SATURATED: ((5.0,), "thrusters saturated for 5 s: along-net speed yields to distance keeping"),
    EventCode.VELOCITY_LOST: ((), "no DVL velocity: holding the last horizontal thrust while coasting"),
    EventCode.DVL_BEAM_REJECTED: (
        (3.0,),
        f"DVL beam {3} rejected (stuck or inconsistent): navigating on the others",
    ),
    EventCode.DVL_NAN_RANGES: ((), "DVL message with NaN ranges flagged valid: those beams are ignored"),
    EventCode.THRUSTERS_REPORT_FAILURE: (
        (0b11,),
        "thruster(s) "
        + ", ".join(str(i + 1) for i in (0, 1))
        + " report failure: allocation uses the others",
    ),
    EventCode.THRUSTERS_HEALTHY: ((), "all thrusters report healthy again"),
    EventCode.CURRENT: ((0.404, 89.6), f"water current {0.404:.2f} m/s toward {89.6:03.0f} deg"),
    EventCode.CURRENT_CHANGED: (
        (0.4, 7.2, 0.012),
        f"water current {0.4:.2f} m/s toward {7.2:03.0f} deg (was {0.012:.2f} m/s)",
    ),
    EventCode.OPERATOR_HOLD: ((), "operator: hold"),
    EventCode.OPERATOR_RESUME: ((), "operator: autonomy resumed"),
    EventCode.OPERATOR_MANUAL: ((), "operator: manual control"),
    EventCode.OPERATOR_RELEASED: ((), "operator: manual input released: holding"),
    EventCode.OPERATOR_ABORT: ((), "operator: abort to the surface"),
    EventCode.OPERATOR_DISTANCE: ((2.5, 3.0), "operator: desired distance 2.5 m (was 3 m)"),
    EventCode.OPERATOR_SPEED: ((0.2, 0.35), "operator: desired speed 0.2 m/s (was 0.35 m/s)"),
    EventCode.OPERATOR_DEPTH: ((8.0, 6.0), "operator: desired depth 8 m (was 6 m)"),
    EventCode.OPERATOR_DIRECTION: ((-1.0, 1.0), "operator: travel to port (was starboard)"),
    EventCode.FINDING_ALERT: ((3.0, 0.712), "payload: finding 3 worth a look (confidence 0.71)"),
    EventCode.REACT_STOP: (
        (3.0, 89.6, 7.45),
        "finding 3 at net heading 090 deg, depth 7.5 m: stopping along-net motion",
    ),
    EventCode.REACT_STOPPED: ((0.031, 2.3), "stopped (0.03 m/s along the net): closing to 2.30 m"),
    EventCode.REACT_NOT_STOPPED: (
        (0.12, 40.0, 2.3),
        "still 0.12 m/s along the net after 40 s: closing to 2.30 m anyway",
    ),
    EventCode.REACT_AT_DISTANCE: ((2.31, 3.0, 8.0), "at 2.31 m: confirming look at finding 3 for 8 s"),
    EventCode.REACT_NOT_AT_DISTANCE: (
        (2.62, 40.0, 3.0),
        "2.62 m from the net after 40 s: confirming look at finding 3 from there",
    ),
    EventCode.REACT_LOOKED: ((3.0, 3.0), "look at finding 3 done: backing out to 3 m"),
    EventCode.REACT_RESUME: ((2.95, 3.0), "back at 2.95 m: resuming along-net motion after finding 3"),
    EventCode.REACT_NOT_BACK: (
        (2.4, 40.0, 3.0),
        "2.40 m from the net after 40 s: resuming along-net motion after finding 3",
    ),
    EventCode.REACT_SKIPPED_BAND: ((3.0, 3.0), "finding 3 not looked at: 3 looks in this band already"),
    EventCode.REACT_SKIPPED_PHASE: ((3.0,), "finding 3 not looked at: not following the net"),
    EventCode.FINDING_CONFIRMED: (
        (3.0, 1234.0, 0.81),
        "payload: finding 3 confirmed by the close look (best frame 1234, confidence 0.81)",
    ),
    EventCode.FINDING_REJECTED: (
        (3.0, 2.0, 80.0),
        "payload: finding 3 not confirmed by the close look (seen in 2 of 80 frames)",
    ),
    EventCode.REACT_REFUSED_SATURATED: (
        (3.0, 0.8123, 0.9),
        "finding 3 not looked at: thrusters saturated (0.81 of the demand met on average, below 0.90): "
        "no thrust to spare for closing in",
    ),
    EventCode.REACT_REFUSED_MARGIN: (
        (3.0, 0.347),
        "finding 3 not looked at: the sea raised the distance margin by 0.35 m: no closing in",
    ),
    EventCode.REACT_REFUSED_SEA: (
        (3.0, 1.394, 2.0),
        "finding 3 not looked at: the sea has set the vehicle 1.39 m inside the distance held in this band: "
        "a look at 2.00 m cannot come closer than the following distance",
    ),
    EventCode.REACT_SATURATED: (
        (5.0, 3.0),
        "thrusters saturated for 5 s during the reaction to finding 3: backing out early",
    ),
    EventCode.REACT_TOO_CLOSE: (
        (1.764, 1.8, 3.0),
        "1.76 m from the net, closer than 1.80 m, during the reaction to finding 3: backing out early",
    ),
    EventCode.MISSION_PREDICTED: (
        (3100.4, 610.0, 0.2549),
        "mission predicted: 3100 s (610 s a lap, 0.25 m/s)",
    ),
    EventCode.MISSION_REPREDICTED: (
        (3250.0, 1.048),
        "mission time re-predicted 3250 s (laps 1.05 x the prediction)",
    ),
    EventCode.DIRECTION_CHOSEN: ((-1.0, 12.4), "plan: travel to port, 12 s a lap sooner than the other way"),
    EventCode.BANDS_ORDERED: ((12.0, 3.0, 40.2), "plan: bands from 12.0 m to 3.0 m, 40 s sooner"),
}


def test_every_event_code_has_todays_text():
    assert set(TEXTS) == set(EventCode) - {EventCode.TEXT}
    for code, (args, text) in TEXTS.items():
        assert describe(code, args) == text, code.name
        assert describe(MissionEvent(0.0, "follow", "follow", text, code, args)) == text
        assert code.template.endswith(ESCAPING) == code.name.startswith("ESCAPE_")
    assert describe(MissionEvent(1.0, "follow", "abort", "free words")) == "free words"
    with pytest.raises(ValueError, match="takes 2 arguments"):
        describe(EventCode.LAP_DONE, (2.0,))
    with pytest.raises(ValueError, match="no template"):
        describe(EventCode.TEXT)
    codes = [int(c) for c in EventCode]
    assert len(set(codes)) == len(codes) and max(codes) < 63


def test_events_serialise_as_the_runner_writes_them():
    sup = _following_supervisor()
    sup.note(1.0, EventCode.CURRENT, 0.4, 90.0)
    row = json.loads(json.dumps(asdict(sup.events[-1])))
    assert row == {
        "t_s": 1.0,
        "from_phase": "follow",
        "to_phase": "follow",
        "reason": "water current 0.40 m/s toward 090 deg",
        "code": int(EventCode.CURRENT),
        "args": [0.4, 90.0],
    }


# -- pure functions --------------------------------------------------------------------------------


def test_expanding_square_legs_grow_one_unit_every_second_leg():
    # legs of 1, 1, 2, 2, 3, 3 units start at 0, 1, 2, 4, 6, 9
    starts = [0.0, 1.0, 2.0, 4.0, 6.0, 9.0, 12.0]
    for leg, (start, end) in enumerate(zip(starts, starts[1:], strict=False)):
        assert expanding_square_leg(start) == leg
        assert expanding_square_leg(end - 1e-6) == leg


def test_the_search_goes_along_its_leg_while_the_bow_turns_round():
    refs = np.zeros(REF_SIZE)
    leg, speed, psi = math.radians(30.0), 0.2, math.radians(150.0)
    for t in (0.0, 4.5, 9.0):
        search_references(refs, leg, speed, 5.0, psi, t)
        assert refs[REF_PSI_D] == pytest.approx(wrap_angle(leg + SEARCH_YAW_RATE_RADPS * t))
        assert refs[REF_PSI_RATE_D] == SEARCH_YAW_RATE_RADPS
        # the body-frame velocity is the leg's, whatever the heading: rotated back into {n}
        north = refs[REF_U_D] * math.cos(psi) - refs[REF_V_D] * math.sin(psi)
        east = refs[REF_U_D] * math.sin(psi) + refs[REF_V_D] * math.cos(psi)
        assert (north, east) == pytest.approx((speed * math.cos(leg), speed * math.sin(leg)))
    # one turn is quick enough that a drift at the holding capability (0.5 m/s) closes less than the
    # DVL's 6 m range less the 1 m floor between two looks at the same wall
    assert 0.5 * 2 * math.pi / SEARCH_YAW_RATE_RADPS < 6.0 - 1.0


def test_the_search_flies_an_expanding_square_from_the_first_heading():
    sup = MissionSupervisor(MissionParams(depths_m=(3.0,)), CameraConfig(), 3.0, "starboard")
    sup.step(0.0, 3.0, 1.0, "searching", None, None, 1.0)  # at the first depth, no net: search
    assert sup.state.phase == "search" and sup.events[-1].code == EventCode.AT_FIRST_DEPTH
    # (t, leg): unit legs of 60 s, of 1, 1, 2, 2 units; the heading of the first search tick
    # (0.3 rad) is the square's first leg, whatever the yaw later
    for t, leg in ((30.0, 0), (90.0, 1), (150.0, 2), (230.0, 2), (250.0, 3)):
        cmd = sup.step(t, 3.0, 0.3 if t == 30.0 else -1.0, "searching", None, None, 1.0)
        assert (cmd.phase, cmd.mode, cmd.surge_d_mps) == ("search", "search", 0.2)
        assert cmd.heading_d_rad == pytest.approx(wrap_angle(0.3 + leg * math.pi / 2), abs=1e-12)
    sup.step(300.1, 3.0, -1.0, "searching", None, None, 1.0)
    assert sup.state.phase == "abort"
    assert sup.events[-1].reason == "no net found in 300 s of search"


def test_bands_are_spaced_so_the_camera_footprints_overlap():
    p, cam = MissionParams(), CameraConfig()
    bands = depth_bands(p, cam, 3.0)
    footprint = 2 * 3.0 * math.tan(math.radians(cam.vfov_deg) / 2)
    spacing = np.diff(bands)
    assert bands[0] == p.first_depth_m and bands[-1] == p.last_depth_m
    assert np.allclose(spacing, spacing[0])  # evenly spaced ...
    assert spacing[0] <= footprint * (1 - p.footprint_overlap)  # ... overlapping by at least 15 % ...
    assert 9.0 / (len(bands) - 2) > footprint * (1 - p.footprint_overlap)  # ... with no band to spare
    assert bands == pytest.approx([3.0, 5.25, 7.5, 9.75, 12.0])
    assert depth_bands(p._replace(last_depth_m=3.0), cam, 3.0) == [3.0]
    assert depth_bands(p._replace(depths_m=(4.0, 2.0)), cam, 3.0) == [4.0, 2.0]  # a list is kept as given
    plan = mission_plan(p, cam, 3.0, "port")
    assert plan.bands_m.tolist() == bands and plan.sign == -1.0


def test_the_depth_ramp_moves_at_the_rate_and_stops_at_the_band():
    assert depth_ramp(3.0, 5.0, 0.2, 2.5) == pytest.approx(3.5)
    assert depth_ramp(5.0, 3.0, 0.2, 2.5) == pytest.approx(4.5)
    assert depth_ramp(3.0, 5.0, 0.2, 11.0) == 5.0


# -- the phases ------------------------------------------------------------------------------------


def _lap(sup, t0, depth, step_rad=0.05, n=400):
    """Sweep the net normal at step_rad a tick until the phase changes; (t, cmd) then."""
    h = sup.state.last_net_heading_rad
    for k in range(1, n):
        t = t0 + 0.1 * k
        h = wrap_angle(h + step_rad)
        cmd = sup.step(t, depth, h, "ok", 3.0, h, 1.0)
        if sup.state.phase != "follow":
            return k, t, cmd
    raise AssertionError("no lap")


def test_a_lap_per_band_then_up_to_the_surface():
    sup = _following_supervisor(depths=(3.0, 4.0))
    k, t, cmd = _lap(sup, 0.0, 3.0)
    # 360 + 15 deg of net normal: the first tick at 0.05 rad/tick beyond 6.545 rad
    assert k == math.ceil((2 * math.pi + math.radians(15.0)) / 0.05)
    assert sup.events[-1].reason == "lap done; to band 2 at 4.0 m" and sup.state.band == 1
    assert (cmd.phase, cmd.mode, cmd.speed_scale, cmd.depth_d_m) == ("step_depth", "follow", 0.0, 3.0)
    cmd = sup.step(t + 2.5, 3.2, 0.0, "ok", 3.0, 0.0, 1.0)  # the reference moves down at 0.2 m/s
    assert cmd.depth_d_m == pytest.approx(3.5) and cmd.phase == "step_depth"
    cmd = sup.step(t + 5.0, 3.85, 0.0, "ok", 3.0, 0.0, 1.0)  # within 0.2 m of the band
    assert sup.events[-1].reason == "at band 2 (4.0 m)" and (cmd.phase, cmd.depth_d_m) == ("follow", 4.0)
    k, t, cmd = _lap(sup, t + 5.0, 4.0)
    assert sup.events[-1].reason == "lap done at the last band (4.0 m)"
    assert (cmd.phase, cmd.mode, cmd.depth_d_m) == ("ascend", "ascend", 3.0)  # leading the depth by 1 m
    cmd = sup.step(t + 1.0, 0.4, 0.0, "ok", 3.0, 0.0, 1.0)
    assert (sup.events[-1].from_phase, sup.events[-1].to_phase) == ("ascend", "done")
    assert (cmd.phase, cmd.depth_d_m) == ("done", 0.0)
    assert [e.code for e in sup.events] == [
        EventCode.LAP_DONE,
        EventCode.AT_BAND,
        EventCode.LAST_LAP_DONE,
        EventCode.AT_SURFACE,
    ]


def test_a_lap_counts_only_the_sweep_in_the_travel_direction():
    sup = MissionSupervisor(MissionParams(depths_m=(3.0,)), CameraConfig(), 3.0, "port")
    _in_phase(sup, "follow", last_net_heading_rad=0.0)
    for k in range(1, 300):  # the normal turns the starboard way: no progress on a port lap
        h = wrap_angle(0.05 * k)
        sup.step(0.1 * k, 3.0, h, "ok", 3.0, h, 1.0)
    assert sup.state.phase == "follow" and sup.state.swept_rad < -10.0
    _in_phase(sup, "follow", swept_rad=0.0)
    k, _, _ = _lap(sup, 30.0, 3.0, step_rad=-0.05)
    assert sup.events[-1].code == EventCode.LAST_LAP_DONE and k == 131


# -- back-off and escape ---------------------------------------------------------------------------


def test_a_fish_for_four_ticks_is_no_reason_to_back_off_five_are():
    sup = _following_supervisor()
    for k in range(4):  # a raw return (a fish?) four ticks in a row, no estimate
        sup.step(0.1 * k, 3.0, 0.4, "ok", None, None, 1.0, 1.2)
    assert sup.state.close_count == 4
    _tick(sup, 0.4, 3.0)
    assert sup.state.phase == "follow" and sup.state.close_count == 0 and sup.events == []
    for k in range(5):
        cmd = _tick(sup, 1.0 + 0.1 * k, 1.45)
        assert sup.state.phase == ("back_off" if k == 4 else "follow")
    assert sup.events[-1].code == EventCode.TOO_CLOSE and sup.events[-1].args == (1.45, 1.5)
    assert sup.events[-1].reason == "1.45 m from the net, closer than 1.5 m"
    assert (cmd.phase, cmd.mode, cmd.depth_d_m) == ("back_off", "back_off", 3.0)


def test_backing_off_that_works_resumes_following():
    sup = _following_supervisor()
    d = 1.45
    for k in range(60):  # too close, then the back-off opens the distance
        cmd = _tick(sup, 0.1 * k, d)
        if sup.state.phase == "back_off":
            d += 0.02
        elif k > 4:
            break
    # clear once beyond min_distance_m + 0.5 m: the first tick with d > 2.0
    assert sup.events[-1].reason == "clear of the net again" and sup.events[-1].args == ()
    assert (sup.events[-1].from_phase, sup.events[-1].to_phase) == ("back_off", "follow")
    assert 2.0 < d < 2.0 + 0.02 + 1e-9
    assert sup.state.phase == "follow" and cmd.mode == "follow"


def test_net_closing_while_backing_off_escapes_away_from_the_net():
    sup = _following_supervisor()
    for k in range(60):  # too close, and the current pushes on at 0.13 m/s
        d = 1.45 - 0.013 * k
        cmd = _tick(sup, 0.1 * k, d)
        if sup.state.phase == "abort":
            break
    entry = 1.45 - 0.013 * 4  # the first trusted distance in back_off (its 5th close tick)
    # the first tick more than 1 s into back_off that is 0.2 m closer than that
    expected = next(j for j in range(5, 60) if 0.1 * j - 0.1 * 4 > 1.0 and 1.45 - 0.013 * j < entry - 0.2)
    assert k == expected
    ev = sup.events[-1]
    assert (ev.code, ev.from_phase, ev.to_phase) == (EventCode.ESCAPE_NET_CLOSING, "back_off", "abort")
    assert ev.reason == f"net closing to {d:.2f} m at full reverse thrust{ESCAPING}"
    assert cmd.mode == "escape"
    assert cmd.heading_d_rad == pytest.approx(0.4 - math.pi)  # the bow turned from the net normal
    assert cmd.depth_d_m == pytest.approx(2.0)  # and climbing


def test_still_too_close_after_the_back_off_limit_escapes():
    sup = _following_supervisor()
    for k in range(200):  # held at 1.45 m: backing off neither gains nor loses
        cmd = _tick(sup, 0.1 * k, 1.45)
        if sup.state.phase == "abort":
            break
    assert k == next(j for j in range(5, 200) if 0.1 * j - 0.1 * 4 > 8.0)
    assert sup.events[-1].code == EventCode.ESCAPE_STILL_CLOSE
    assert sup.events[-1].reason == "still 1.45 m from the net after backing off" + ESCAPING
    assert cmd.mode == "escape" and sup.state.escape_heading_rad == pytest.approx(0.4 - math.pi)


def test_a_raw_return_alone_backs_off_but_never_aborts():
    sup = _following_supervisor()
    for k in range(120):  # no trusted estimate, a return closing in: a fish, or a net not yet fitted
        sup.step(0.1 * k, 3.0, 0.4, "ok", None, None, 1.0, 1.4 - 0.002 * k)
        if sup.events and sup.events[-1].code == EventCode.BACKED_OFF_HOLDING:
            break
    codes = [e.code for e in sup.events]
    assert codes == [EventCode.TOO_CLOSE, EventCode.BACKED_OFF_HOLDING]
    assert k == next(j for j in range(5, 120) if 0.1 * j - 0.1 * 4 > 8.0)
    assert sup.events[-1].reason == "backed off for 8 s: holding" and sup.state.phase == "follow"


def test_sustained_saturation_losing_ground_escapes_before_the_safety_distance():
    sup = _following_supervisor()
    t, d = 0.0, 3.0
    while sup.state.phase == "follow" and t < 60.0:
        _tick(sup, t, d, scale=0.6)
        t, d = t + 0.1, d - 0.004  # 4 cm/s toward the net at full thrust
    ev = sup.events[-1]
    assert sup.state.phase == "abort", "should have escaped"
    assert ev.code == EventCode.ESCAPE_OVERPOWERED
    saturated_for_s, lost_m = ev.args
    assert saturated_for_s >= 10.0 and lost_m >= 0.5 and ev.reason == describe(ev.code, ev.args)
    assert d > 1.5  # before the back-off distance
    cmd = _tick(sup, t, d)
    assert cmd.mode == "escape" and cmd.heading_d_rad == pytest.approx(0.4 - math.pi)


def test_wave_like_saturation_without_losing_ground_does_not_escape():
    sup = _following_supervisor()
    t = 0.0
    while t < 300.0:  # saturated at every wave crest, distance swinging +-0.6 m about 3 m
        phase = 2 * math.pi * t / 8.0
        _tick(sup, t, 3.0 + 0.6 * math.sin(phase), scale=0.5 if math.sin(phase) < 0 else 1.0)
        t += 0.1
    assert sup.state.phase == "follow"


# -- notes, aborts and escapes from the brain ------------------------------------------------------


def test_notes_once_only_by_code_or_by_text():
    sup = _following_supervisor()
    for k in range(30):  # lost for 3 s: one note, then (at 20 s) it would abort
        sup.step(0.1 * k, 3.0, 0.4, "lost", 3.0, 0.4, 1.0)
    assert [e.reason for e in sup.events] == ["net lost: coasting on the last estimate"]
    assert sup.state.noted == 1 << EventCode.NET_LOST_COASTING  # remembered in the record
    for beam in (3, 3, 2):
        sup.note(4.0, EventCode.DVL_BEAM_REJECTED, beam)
    sup.note(5.0, "free text")
    sup.note(6.0, "free text")
    sup.note(7.0, EventCode.CURRENT, 0.4, 90.0)
    sup.note(8.0, EventCode.CURRENT_CHANGED, 0.1, 270.0, 0.4)
    notes = [(e.t_s, e.code, e.args) for e in sup.events[1:]]
    assert notes == [
        (4.0, EventCode.DVL_BEAM_REJECTED, (3.0,)),
        (4.0, EventCode.DVL_BEAM_REJECTED, (2.0,)),
        (5.0, EventCode.TEXT, ()),
        (7.0, EventCode.CURRENT, (0.4, 90.0)),
        (8.0, EventCode.CURRENT_CHANGED, (0.1, 270.0, 0.4)),
    ]
    assert all(e.from_phase == e.to_phase == "follow" for e in sup.events)


def test_abort_and_escape_from_the_brain_by_code_or_text():
    sup = _following_supervisor()
    sup.escape(1.0, 0.5, EventCode.ESCAPE_THRUSTERS_FAILED, 0b10)
    sup.escape(1.1, 0.5, "again")  # already aborting: nothing new
    sup.abort(1.2, EventCode.DVL_FROZEN)
    assert [e.reason for e in sup.events] == [
        "thruster(s) 2 failed: too little thrust left to work near the net" + ESCAPING
    ]
    assert sup.state.phase == "abort" and sup.state.escape_heading_rad == pytest.approx(0.5 - math.pi)
    sup = _following_supervisor()
    sup.escape(1.0, 0.5, "thruster(s) 1 failed: too little thrust left to work near the net")
    assert sup.events[-1].reason.endswith(ESCAPING) and sup.events[-1].code == EventCode.TEXT
    sup = _following_supervisor()
    sup.abort(2.0, "operator said so")
    assert (sup.events[-1].to_phase, sup.events[-1].reason) == ("abort", "operator said so")
    assert math.isnan(sup.state.escape_heading_rad)
    sup = _in_phase(_following_supervisor(), "done")
    sup.escape(3.0, 0.5, "too late")
    assert sup.events == [] and sup.state.phase == "done"


def test_a_full_event_buffer_raises_instead_of_writing_past_it():
    with pytest.raises(ValueError, match="buffer full"):
        mission_note(
            MissionState(),
            0.0,
            int(EventCode.CLEAR),
            math.nan,
            math.nan,
            math.nan,
            np.zeros(1, EVENT_DTYPE),
            1,
        )


# -- one law: callable from a compiled caller, equal to itself in plain Python ----------------------


# compiled, but not cached on disk: numba's cache would not notice an edit of mission.py
_compile = numba.njit if JIT_ENABLED else (lambda f: f)


@_compile
def _follow_in_a_kernel(p, plan, st, t0_s, depth_m, headings_rad, distance_m, events):
    """A fast engine's loop in miniature: the supervisor inside a compiled loop."""
    n = 0
    phases = np.empty(headings_rad.shape[0], np.int64)
    for k in range(headings_rad.shape[0]):
        inp = MissionInputs(
            t_s=t0_s + 0.1 * k,
            depth_m=depth_m,
            yaw_rad=headings_rad[k],
            nav_status=NAV_OK,
            distance_m=distance_m,
            net_heading_rad=headings_rad[k],
            horizontal_scale=1.0,
            closest_return_m=math.nan,
            along_speed_mps=math.nan,
            wave_excursion_m=0.0,
            margin_m=0.0,
        )
        st, cmd, n = mission_step(p, plan, st, inp, events, n)
        phases[k] = cmd.phase
    return st, phases, n


def test_the_compiled_step_runs_inside_another_compiled_function():
    sup = _following_supervisor(depths=(3.0, 4.0))
    headings = np.array([wrap_angle(0.05 * k) for k in range(1, 200)])
    events = np.zeros(16, EVENT_DTYPE)  # the whole run's log, not only one tick's
    st, phases, n = _follow_in_a_kernel(
        sup.kernel_params, sup.plan, sup.record, 0.0, 3.0, headings, 3.0, events
    )
    for k, h in enumerate(headings):  # the Python owner, tick by tick
        cmd = sup.step(0.1 * k, 3.0, h, "ok", 3.0, h, 1.0)
        assert PHASES[phases[k]] == cmd.phase
    assert _same(st, sup.record)
    assert [int(c) for c in events["code"][:n]] == [int(e.code) for e in sup.events] == [EventCode.LAP_DONE]
    if JIT_ENABLED:
        assert hasattr(_follow_in_a_kernel, "signatures") and _follow_in_a_kernel.signatures


def _drive_record() -> str:
    """A whole synthetic mission through the Python owner, closed loop: dive, search, acquire,
    two bands with a back-off and a saturation on the first, ascend, done. Its commands and
    events, as exact reprs."""
    sup = MissionSupervisor(MissionParams(depths_m=(3.0, 4.0)), CameraConfig(), 3.0, "starboard")
    depth, d, psi, out = 0.0, None, 0.3, []
    for k in range(9000):
        t = 0.1 * k
        if d is None and t > 70.0:
            d = 4.0  # the net comes into view during the search's second leg
        seen = d is not None
        cmd = sup.step(t, depth, psi - 0.2, "ok" if seen else "searching", d, psi if seen else None,
                       0.45 if 200.0 < t < 207.0 else 1.0)  # fmt: skip
        out.append((cmd.phase, cmd.depth_d_m, cmd.mode, cmd.speed_scale, cmd.heading_d_rad, cmd.surge_d_mps))
        depth += max(-0.03, min(0.03, cmd.depth_d_m - depth))
        if seen:
            d = d + 0.03 if cmd.mode == "back_off" else d + 0.05 * (3.0 - d)
            if 150.0 < t < 151.0:
                d = 1.4  # a gust toward the net
            if cmd.mode == "follow" and cmd.speed_scale > 0:
                psi = wrap_angle(psi + 0.005)  # a lap in about 130 s
        if k == 1000:
            sup.note(t, EventCode.CURRENT, 0.25, 45.0)
        if sup.state.phase == "done":
            break
    events = [(e.t_s, e.from_phase, e.to_phase, int(e.code), e.args, e.reason) for e in sup.events]
    return repr((out, events))


def test_compiled_and_plain_python_supervisors_agree_exactly():
    here = _drive_record()
    env = dict(os.environ, NETPEN_NO_JIT="0" if not JIT_ENABLED else "1", PYTHONPATH=str(ROOT))
    code = "from tests.brain.test_mission import _drive_record; print(_drive_record())"
    there = subprocess.run(
        [sys.executable, "-c", code], env=env, cwd=ROOT, capture_output=True, text=True, check=True
    ).stdout.strip()
    assert there == here
    _, events = eval(here, {"nan": math.nan})  # noqa: S307 - our own repr
    to = [e[2] for e in events if e[1] != e[2]]
    assert to == [
        "search",
        "acquire",
        "follow",
        "back_off",
        "follow",
        "step_depth",
        "follow",
        "ascend",
        "done",
    ]
    assert {e[3] for e in events if e[1] == e[2]} == {EventCode.SATURATED, EventCode.CURRENT}
    assert MAX_EVENTS_PER_TICK >= 5
