"""Mission supervisor: search pattern, back-off, and escape when backing off fails."""

import math

import pytest

from netpen.brain.mission import CameraConfig, MissionParams, MissionSupervisor, _expanding_square_leg


def test_expanding_square_legs_grow_one_unit_every_second_leg():
    # legs of 1, 1, 2, 2, 3, 3 units start at 0, 1, 2, 4, 6, 9
    starts = [0.0, 1.0, 2.0, 4.0, 6.0, 9.0, 12.0]
    for leg, (start, end) in enumerate(zip(starts, starts[1:], strict=False)):
        assert _expanding_square_leg(start) == leg
        assert _expanding_square_leg(end - 1e-6) == leg


def _following_supervisor() -> MissionSupervisor:
    sup = MissionSupervisor(MissionParams(depths_m=(3.0,)), CameraConfig(), 3.0, "starboard")
    sup.state.phase = "follow"
    sup.state.last_net_heading = 0.0
    return sup


def _tick(sup, t, d, scale=1.0, heading=0.4):
    return sup.step(t, 3.0, heading, "ok", d, heading, scale)


def test_backing_off_that_works_resumes_following():
    sup = _following_supervisor()
    t, d = 0.0, 1.45
    for _ in range(60):  # too close, then the back-off opens the distance
        cmd = _tick(sup, t, d)
        t += 0.1
        if sup.state.phase == "back_off":
            d += 0.02
    assert sup.state.phase == "follow" and cmd.mode == "follow"
    assert "clear of the net" in sup.events[-1].reason


def test_net_closing_while_backing_off_escapes_away_from_the_net():
    sup = _following_supervisor()
    t, d = 0.0, 1.45
    for _ in range(60):  # too close, and the current pushes on at 0.1 m/s
        cmd = _tick(sup, t, d, scale=0.5)
        t, d = t + 0.1, d - 0.01
    assert sup.state.phase == "abort"
    assert "escaping away from the net" in sup.events[-1].reason
    assert cmd.mode == "escape"
    assert cmd.heading_d_rad == pytest.approx(0.4 - math.pi)  # the bow turned from the net normal
    assert cmd.depth_d_m < 3.0  # and climbing


def test_sustained_saturation_losing_ground_escapes_before_the_safety_distance():
    sup = _following_supervisor()
    t, d = 0.0, 3.0
    while sup.state.phase == "follow" and t < 60.0:
        _tick(sup, t, d, scale=0.6)
        t, d = t + 0.1, d - 0.004  # 4 cm/s toward the net at full thrust
    assert sup.state.phase == "abort", "should have escaped"
    assert "saturated" in sup.events[-1].reason
    assert d > 1.5  # before the back-off distance


def test_wave_like_saturation_without_losing_ground_does_not_escape():
    sup = _following_supervisor()
    t = 0.0
    while t < 300.0:  # saturated at every wave crest, distance swinging +-0.6 m about 3 m
        phase = 2 * math.pi * t / 8.0
        _tick(sup, t, 3.0 + 0.6 * math.sin(phase), scale=0.5 if math.sin(phase) < 0 else 1.0)
        t += 0.1
    assert sup.state.phase == "follow"
