"""The water current from bottom track minus water track, and its log line."""

import math

import numpy as np

from netpen.brain.current_estimate import REPORT_CHANGED, REPORT_FIRST, WaterCurrentEstimate
from netpen.brain.mission_events import EventCode, describe


def _feed(est, t0, t1, current_n, yaw, rng):
    c, s = math.cos(yaw), math.sin(yaw)
    R_bn = np.array([[c, s], [-s, c]])  # {n} -> {b}
    reports = []
    for t in np.arange(t0, t1, 0.2):
        v_ground_b = np.array([0.1, -0.05]) + rng.normal(0, 0.01, 2)
        v_water_b = v_ground_b - R_bn @ current_n + rng.normal(0, 0.01, 2)
        est.update(t, v_ground_b, v_water_b, yaw)
        kind, speed, toward, was = est.report()
        if kind == REPORT_FIRST:
            reports.append((t, describe(EventCode.CURRENT, (speed, toward))))
        elif kind == REPORT_CHANGED:
            reports.append((t, describe(EventCode.CURRENT_CHANGED, (speed, toward, was))))
    return reports


def test_steady_current_is_recovered_in_ned_at_any_heading():
    rng = np.random.default_rng(0)
    for yaw in (0.0, 1.0, -2.5):
        est = WaterCurrentEstimate()
        _feed(est, 0.0, 120.0, np.array([0.0, 0.35]), yaw, rng)  # 0.35 m/s toward east
        np.testing.assert_allclose(est.current_n_mps, [0.0, 0.35], atol=0.01)


def test_a_step_is_reported_once_with_its_new_value():
    rng = np.random.default_rng(1)
    est = WaterCurrentEstimate()
    before = _feed(est, 0.0, 100.0, np.array([0.0, 0.0]), 0.3, rng)
    after = _feed(est, 100.0, 300.0, np.array([0.0, 0.5]), 0.3, rng)
    assert len(before) == 1 and "0.00 m/s" in before[0][1]
    assert len(after) == 1
    t, line = after[0]
    assert 100.0 < t < 200.0
    assert "toward 090 deg" in line and "(was 0.00 m/s)" in line
    speed = float(line.split()[2])
    assert 0.45 <= speed <= 0.5
