"""The live runner's operator side, tick by tick (no sockets; the pipeline live and replay share):
manual input keeps the distance and depth floor unless the operator overrides (logged), an abort
latches until a re-arm and ``resume`` is refused meanwhile, the header's state word, and the DVL
watchdog's hysteresis and its flapping count."""

from __future__ import annotations

import numpy as np

from netpen.brain.operator import OperatorCommand
from netpen.devices import waterlinked as wl
from netpen.live.operator_link import OperatorLink
from netpen.live.runner import RESUME_AFTER_REPORTS, LiveOptions, _Pipeline
from netpen.operator_limits import operator_limits
from netpen.scenario import default_scenario
from tests.live.test_watchdogs import CONTROL_PERIOD_S, _dvl_report, _Vehicle


def _near_report(k: int) -> bytes:
    """An A50 report with the net 0.5 m along the beams (0.9 m from the centre): closer than the 1 m floor."""
    ranges = 0.5 + 0.005 * np.sin(0.7 * k + np.arange(4))
    beams = tuple(wl.Transducer(i, 0.0, float(r), -40.0, -95.0, True) for i, r in enumerate(ranges))
    report = wl.VelocityReport(
        0.01, 0.0, 0.0, 0.002, ((1e-6, 0, 0), (0, 1e-6, 0), (0, 0, 1e-6)), 0.5, True, 0,
        1_700_000_000_000_000 + k * 200_000, 1_700_000_000_000_000 + k * 200_000, 200.0, beams,
    )  # fmt: skip
    return wl.encode_velocity_report(report)


class _DisarmedVehicle(_Vehicle):
    def telemetry(self, t_s: float, heartbeat: bool) -> bytes:
        a = self.autopilot
        out = a.heartbeat_encode(mavlink_type(), 3, 1, 19, 4).pack(a) if heartbeat else b""  # not armed
        return out + super().telemetry(t_s, False)


def mavlink_type() -> int:
    from pymavlink.dialects.v20 import ardupilotmega as mavlink2

    return mavlink2.MAV_TYPE_SUBMARINE


class _Flight:
    """Ticks a pipeline at 10 Hz with a 5 Hz DVL; ``step`` takes this tick's commands."""

    def __init__(self, options: LiveOptions | None = None, report=_dvl_report, vehicle=None):
        self.pipe = _Pipeline(default_scenario(), "waterlinked", 0.0, 1.0, options or LiveOptions())
        self.vehicle = vehicle or _Vehicle()
        self.report = report
        self.k = self.k_dvl = 0
        self.rows = []

    def step(self, commands=(), overrides=(), dvl_on=True):
        t = self.k * CONTROL_PERIOD_S
        mav = [(t - 0.01, self.vehicle.telemetry(t, True))]
        dvl = []
        if self.k % 2 == 0 and dvl_on:
            dvl.append((t - 0.02, self.report(self.k_dvl)))
            self.k_dvl += 1
        row = self.pipe.tick(t, dvl, mav, tuple(commands), (), tuple(overrides))
        self.rows.append(row)
        self.k += 1
        return row

    def run(self, seconds: float, **kw):
        for _ in range(int(round(seconds / CONTROL_PERIOD_S))):
            row = self.step(**kw)
        return row

    def events(self, kind: str):
        return [e for e in self.pipe.events if e["event"] == kind]


def _applied_sticks(flight: _Flight) -> list[str]:
    return [e["detail"] for e in flight.pipe.events if e["event"] == "operator" and e["kind"] == "manual"]


def test_manual_toward_the_net_closer_than_the_floor_is_cut_unless_overridden():
    f = _Flight(report=_near_report)
    f.run(3.0)
    distance_m = f.pipe._nav[0]
    assert distance_m < operator_limits(default_scenario()).distance_min_m, distance_m
    push = OperatorCommand("manual", (0.5, 0.2, 0.0, 0.0), "test")
    for _ in range(3):
        f.step([push])
    assert all(d.startswith("manual +0.00 +0.20") for d in _applied_sticks(f)), _applied_sticks(f)
    (cut,) = f.events("manual_limited")  # once, not at the sticks' 10 Hz
    assert "surge toward the net" in cut["detail"] and "safety.min_distance_m = 1 m" in cut["detail"]
    # backing off is never cut
    f.step([OperatorCommand("manual", (-0.5, 0.0, 0.0, 0.0), "test")])
    assert _applied_sticks(f)[-1].startswith("manual -0.50")
    # the operator's override passes the push, and says so in the log
    for _ in range(3):
        f.step([push], overrides=[True])
    assert _applied_sticks(f)[-1].startswith("manual +0.50 +0.20")
    (override,) = f.events("manual_override")
    assert "the floor is off" in override["detail"]
    assert f.rows[-1]["runner_state"] == "manual"


def test_manual_far_from_the_net_passes():
    f = _Flight()
    f.run(3.0)
    assert f.pipe._nav[0] > 2.0
    f.step([OperatorCommand("manual", (0.5, 0.0, 0.3, 0.0), "test")])
    assert _applied_sticks(f)[-1].startswith("manual +0.50 +0.00 +0.30")
    assert not f.events("manual_limited") and not f.events("manual_override")


def test_an_abort_latches_resume_is_refused_until_a_re_arm():
    f = _Flight()
    link = OperatorLink(default_scenario(), clock=lambda: 0.0)
    row = f.run(3.0)
    assert row["runner_state"] in ("following", "search", "acquire", "dive"), row["runner_state"]
    row = f.step([OperatorCommand("abort", None, "test")])
    link.runner_state(row["runner_state"], f.pipe.abort_latched)
    assert row["runner_state"] == "surfacing" and row["abort_latched"] == 1.0  # 6 m deep
    refused = link.submit("resume")
    assert not refused["ok"] and refused["error"] == "resume: aborted: re-arm first"
    # a resume that reached the brain anyway would do nothing: the latch stays
    row = f.step([OperatorCommand("resume", None, "test")])
    assert row["runner_state"] == "surfacing"
    assert link.submit("arm")["ok"]
    (sub,) = [s for s in link.take() if s.command.kind == "arm"]
    row = f.step([sub.command])
    link.runner_state(row["runner_state"], f.pipe.abort_latched)
    assert row["_vehicle_commands"] == ["arm"] and row["abort_latched"] == 0.0
    assert f.events("rearmed")
    row = f.run(0.5)
    assert row["runner_state"] == "holding" and row["phase"] == "operator_hold"
    assert link.submit("resume")["ok"]
    f.step([OperatorCommand("resume", None, "test")])
    row = f.run(1.0)
    assert row["runner_state"] not in ("holding", "surfacing", "aborted") and not row["phase"].startswith(
        "operator"
    )


def test_the_watchdogs_abort_latches_until_a_re_arm_too():
    f = _Flight()
    f.run(2.0)
    row = f.run(5.5, dvl_on=False)
    assert row["live_state"] == "abort" and row["runner_state"] == "surfacing"
    row = f.run(2.0)  # the DVL is back: still aborted (latched)
    assert row["live_state"] == "abort"
    f.step([OperatorCommand("arm", None, "test")])
    row = f.run(2.0)
    assert row["live_state"] == "run" and row["abort_latched"] == 0.0 and row["runner_state"] == "holding"


def test_the_header_says_disarmed():
    f = _Flight(vehicle=_DisarmedVehicle())
    row = f.run(1.0)
    assert row["runner_state"] == "disarmed"


def _flapping_dvl(t_s: float) -> bool:
    """A loaded machine: the DVL's reports come in bursts, 0.6 s of them after 1.4 s without."""
    return t_s < 2.0 or (t_s - 2.0) % 2.0 >= 1.4


def _flaps(resume_after_reports: int) -> tuple[int, int, _Flight]:
    f = _Flight(LiveOptions(resume_after_reports=resume_after_reports))
    for _ in range(200):  # 20 s
        f.step(dvl_on=_flapping_dvl(f.k * CONTROL_PERIOD_S))
    return f.pipe.counts["hold"], f.pipe.flaps, f


def test_hysteresis_holds_through_bursts_and_counts_the_flapping():
    holds_1, flaps_1, _ = _flaps(1)
    assert holds_1 >= 8 and flaps_1 >= 8  # hold -> resume about every 2 s
    holds_5, flaps_5, f = _flaps(RESUME_AFTER_REPORTS)
    assert RESUME_AFTER_REPORTS == LiveOptions().resume_after_reports == 5
    assert holds_5 == 1 and flaps_5 == 0  # three reports per burst never make five in a row
    assert f.rows[-1]["runner_state"] == "holding" and f.rows[-1]["watchdog_flaps"] == 0.0
    assert _summary_flaps(f) == 0


def _summary_flaps(f: _Flight) -> int:
    from netpen.live.runner import _summary

    return _summary(f.pipe, len(f.rows), 0, 0, 0.0)["watchdog_flaps"]
