"""``netpen live`` against ``netpen sil`` in another process, in lock-step, and ``netpen replay``.

One live run (module fixture) serves the tests: the SIL world as a subprocess (its own
session, killed at the end) and the live runner in this process sharing a lock-step clock
(``--lockstep``: simulated time, at most RATE times real time), for 140 s of simulated time,
A50 JSON + MAVLink on loopback ports the OS picked. A script (:class:`_Director`) acts at
exact simulated times by holding the world there: it silences the A50 (``set_config
acoustic_enabled false``, as an operator could) from 125 s to 128 s of the brain's clock,
after the crosstrack window, then sends the operator's commands. Nothing asserted depends on
the machine's load (the run only takes longer); the real-time numbers are bench_live.py's.
"""

from __future__ import annotations

import contextlib
import json
import math
import socket
import threading
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from netpen.devices import waterlinked as wl
from netpen.devices.clock import LockstepClock
from netpen.live import LiveOptions, parse_dvl_url, parse_vehicle_url, replay, run_live
from netpen.scenario import default_scenario
from netpen.sil import read_truth_log
from netpen.sil.process import start_sil
from netpen.sil.process import stop_sil as _stop_sil

RATE = 8.0  # the fastest pace of the lock-step world
DURATION_S = 140.0
SETTLE_S = 60.0
WINDOW_END_S = 120.0
SILENT_FROM_S, SILENT_TO_S = 125.0, 128.0
REAL_LIMIT_S = 400.0  # hard bound on the live run (about 35 s on an idle machine, more when loaded)


OPERATOR_SCRIPT = (  # (brain time from the first tick, command, value): after the DVL silence
    (130.0, "set_distance", -1.0),  # refused: the schema's message
    (131.0, "hold", None),
    (135.0, "resume", None),
)


def _a50_ask(sock: socket.socket, line: bytes, name: str, deadline: float) -> wl.Response:
    """Send an A50 command and read (past the velocity reports) until its response."""
    sock.sendall(line)
    buf = bytearray()
    while time.monotonic() < deadline:
        with contextlib.suppress(TimeoutError):
            buf += sock.recv(65536)
        *lines, rest = bytes(buf).split(b"\n")
        buf = bytearray(rest)
        for raw in lines:
            r = wl.parse_json_line(raw)
            if isinstance(r, wl.Response) and r.response_to == name:
                return r
    raise AssertionError(f"no response to {name}")


class _Director:
    """A viewer that acts at exact simulated times: it holds the lock-step world at each time
    of the script (the brain stops there too), waits until the brain has served that tick,
    acts (the A50's acoustics off and on; the operator's commands through the run's
    OperatorLink, as the console submits them), and lets the world go on."""

    def __init__(self, clock_file: Path, a50_port: int):
        self.clock_file, self.a50_port = clock_file, a50_port
        self.silenced: dict[str, float] = {}
        self.answers: list[tuple[float, dict]] = []
        self.error: BaseException | None = None
        self._stop = threading.Event()

    def attach(self, link) -> None:
        self._thread = threading.Thread(target=self._guarded, args=(link,), daemon=True)
        self._thread.start()

    def _guarded(self, link) -> None:
        try:
            self._run(link)
        except BaseException as exc:  # reported by the tests
            self.error = exc

    def _run(self, link) -> None:
        deadline = time.monotonic() + REAL_LIMIT_S
        clock = LockstepClock.open(self.clock_file)
        script = [(SILENT_FROM_S, "a50", False), (SILENT_TO_S, "a50", True)]
        script += [(t, kind, value) for t, kind, value in OPERATOR_SCRIPT]
        with socket.create_connection(("127.0.0.1", self.a50_port), timeout=2.0) as sock:
            sock.settimeout(0.05)
            while math.isnan(first := clock.first_tick_s):  # the brain attaches after arming
                if self._stop.wait(0.01) or time.monotonic() > deadline:
                    return
            for t_rel, kind, value in script:
                t = first + t_rel
                clock.hold_world_at(t)
                while clock.world_next_s <= t or clock.served_s < t - 1e-9:
                    if self._stop.wait(0.002) or time.monotonic() > deadline:
                        return
                if kind == "a50":
                    assert _a50_ask(
                        sock, wl.set_config(acoustic_enabled=value), "set_config", deadline
                    ).success
                    self.silenced["on_s" if value else "off_s"] = t
                else:
                    self.answers.append((t_rel, link.submit(kind, value, source="test script")))
            clock.hold_world_at(math.inf)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(5.0)


def _start_sil(truth: Path, *extra: str):
    return start_sil(RATE, truth, *extra, lockstep=truth.with_name("clock"))


@pytest.fixture(scope="module")
def live_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("live")
    truth = tmp / "truth.parquet"
    out = tmp / "run"
    proc, ports = _start_sil(truth)
    try:
        assert set(ports) == {"A50 JSON", "MAVLink"}, f"no ready lines from netpen sil: {ports}"
        stop = threading.Event()
        timer = threading.Timer(REAL_LIMIT_S, stop.set)
        timer.start()
        s = default_scenario()
        director = _Director(tmp / "clock", ports["A50 JSON"])
        summary = run_live(
            s,
            f"waterlinked+tcp://127.0.0.1:{ports['A50 JSON']}",
            f"mavlink+udpout://127.0.0.1:{ports['MAVLink']}",
            out,
            rate=RATE,
            duration_s=DURATION_S,
            stop=stop,
            viewers=[director],
            lockstep=tmp / "clock",
        )
        stop.set()
        timer.cancel()
    finally:
        _stop_sil(proc)
    assert director.error is None, director.error
    return {
        "scenario": s,
        "summary": summary,
        "out": out,
        "truth": truth,
        "silenced": director.silenced,
        "operator": director.answers,
    }


def _columns(table) -> dict[str, np.ndarray]:
    return {n: np.asarray(table.column(n).to_pylist()) for n in table.column_names}


def test_live_follows_the_net_against_sil(live_run):
    summary = live_run["summary"]
    assert not summary["interrupted"] and summary["armed_by_us"] and not summary["aborted"]
    assert summary["vehicle_lost"] == 0 and summary["operator_yields"] == 0
    assert summary["rejections"]["dvl"] == {} and summary["rejections"]["mavlink_malformed"] == 0
    # lock-step: every tick of the duration, none late or skipped, the reader never behind
    assert summary["clock"] == "lockstep" and summary["ticks"] == DURATION_S * 10 + 1
    assert summary["skipped"] == 0 and summary["overruns"] == 0 and summary["lockstep_fence_timeouts"] == 0
    c = _columns(read_truth_log(live_run["truth"]))
    armed = c["armed"] > 0
    t_arm = c["t_s"][armed][0]
    window = armed & (c["t_s"] >= t_arm + SETTLE_S) & (c["t_s"] <= t_arm + WINDOW_END_S)
    assert window.sum() >= 500
    d_d = live_run["scenario"].guidance.distance_m
    crosstrack_max_m = float(np.max(np.abs(c["d_true_m"][window] - d_d)))
    closest_m = float(np.min(c["d_true_m"][armed]))
    fraction = summary["overrun_fraction"]
    print(f"crosstrack max {crosstrack_max_m:.3f} m, closest {closest_m:.2f} m, overruns {fraction:.4f}")
    assert crosstrack_max_m <= 0.25
    assert closest_m >= 2.0
    log = pq.read_table(live_run["out"] / "log.parquet")
    assert log.num_rows == summary["ticks"]
    assert c["armed"][-1] == 0, "the runner disarms at the end"


def test_dvl_silence_holds_then_resumes(live_run):
    assert "off_s" in live_run["silenced"] and "on_s" in live_run["silenced"], live_run["silenced"]
    c = _columns(pq.read_table(live_run["out"] / "log.parquet"))
    state, t, age = c["live_state"], c["t_s"], c["dvl_age_s"]
    off, on = live_run["silenced"]["off_s"], live_run["silenced"]["on_s"]
    hold = np.flatnonzero((state == "hold") & (t >= off))
    assert hold.size > 0, "no hold after the DVL went silent"
    first = hold[0]
    period_s = 1.0 / live_run["scenario"].sim.control_hz
    # the last report came at or just before the silencing (5 Hz pings): hold at the first
    # tick more than 1 s after it
    assert 1.0 < age[first] <= 1.0 + period_s + 1e-9, "hold within 1 s of the last DVL report"
    assert t[first] - off <= age[first] + 1e-9
    held = state == "hold"
    assert np.all(c["cmd_x_n"][held] == 0.0) and np.all(c["cmd_y_n"][held] == 0.0)
    resumed = np.flatnonzero((state == "run") & (t > t[first]))
    # the fifth fresh ping after the acoustics are back (5 Hz: about 1 s) ends the hold
    n = LiveOptions().resume_after_reports
    assert resumed.size > 0 and (n - 1) * 0.2 < t[resumed[0]] - on <= n * 0.2 + period_s + 1e-9, (
        "commanding again once the DVL is back for a second"
    )
    assert not np.any(state == "abort")
    assert live_run["summary"]["holds"] == 1
    assert live_run["summary"]["watchdog_flaps"] == 1 and c["watchdog_flaps"][-1] == 1


def test_operator_commands_apply_at_the_next_tick_and_are_logged(live_run):
    answers = live_run["operator"]
    assert [a["ok"] for _, a in answers] == [False, True, True]
    assert answers[0][1]["error"] == "guidance.distance_m: Input should be greater than 0 (got -1.0)"
    assert live_run["summary"]["operator_rejected"] == 1
    events = [json.loads(line) for line in (live_run["out"] / "events.jsonl").read_text().splitlines()]
    (rejected,) = [e for e in events if e["event"] == "rejected"]
    assert "guidance.distance_m" in rejected["detail"] and "test script" in rejected["detail"]
    c = _columns(pq.read_table(live_run["out"] / "log.parquet"))
    period_s = 1.0 / live_run["scenario"].sim.control_hz
    for (_, answer), kind, phase in zip(
        answers[1:], ("hold", "resume"), ("operator_hold", "follow"), strict=True
    ):
        (i,) = np.flatnonzero(c["operator_command"] == kind)
        assert c["phase"][i] == phase  # applied at this tick, the brain's phase says so
        assert c["t_s"][i] - answer["t_s"] == pytest.approx(period_s)  # the next tick after arrival
    held = c["phase"] == "operator_hold"
    assert held.sum() == 40  # 131 s to 135 s of brain time at 10 Hz
    brain = [e for e in events if e["event"] == "brain"]
    assert [e["code"] for e in brain][-2:] == ["OPERATOR_HOLD", "OPERATOR_RESUME"]
    assert brain[-2]["from_phase"] == "follow" and brain[-2]["to_phase"] == "operator_hold"


def test_replay_reproduces_the_live_commands(live_run, tmp_path):
    out = live_run["out"]
    summary = replay(out, out_dir=tmp_path / "replay")
    a = pq.read_table(out / "log.parquet")
    b = pq.read_table(tmp_path / "replay" / "log.parquet")
    assert a.schema.equals(b.schema) and a.num_rows == b.num_rows
    for name in a.column_names:
        x, y = a.column(name).to_pylist(), b.column(name).to_pylist()
        same = [
            p == q or (isinstance(p, float) and math.isnan(p) and math.isnan(q))
            for p, q in zip(x, y, strict=True)
        ]
        assert all(same), f"{name} differs at row {same.index(False)}"
    for name in ("stick_x", "stick_y", "stick_z", "stick_r", "cmd_x_n", "cmd_z_n", "tau_cmd_x_n"):
        assert np.array_equal(np.asarray(a.column(name)), np.asarray(b.column(name)), equal_nan=True)
    assert summary["ticks"] == live_run["summary"]["ticks"]
    assert summary["commands_sent"] == live_run["summary"]["commands_sent"]


def test_urls():
    assert parse_dvl_url("waterlinked+tcp://127.0.0.1").port == 16171
    u = parse_dvl_url("nortek+tcp://[::1]:9010")
    assert (u.kind, u.host, u.port) == ("nortek", "::1", 9010)
    assert parse_vehicle_url("mavlink+udpout://127.0.0.1:14550").pymavlink() == "udpout:127.0.0.1:14550"
    for bad in ("tcp://127.0.0.1:1", "sonar+tcp://h:1", "waterlinked+udp://h:1", "waterlinked+tcp://h:x"):
        with pytest.raises(ValueError):
            parse_dvl_url(bad)
    with pytest.raises(ValueError):
        parse_vehicle_url("mavlink+serial://h:1")
    u = parse_dvl_url("waterlinked+serial:///dev/ttyUSB0?baud=230400")
    assert (u.kind, u.transport, u.host, u.baud) == ("waterlinked", "serial", "/dev/ttyUSB0", 230400)
    assert parse_dvl_url("nortek+serial:socket://127.0.0.1:9002").host == "socket://127.0.0.1:9002"
    for bad in ("nortek+serial:", "sonar+serial:/dev/ttyS0", "nortek+serial:/dev/ttyS0?parity=E"):
        with pytest.raises(ValueError):
            parse_dvl_url(bad)


def test_options_are_checked():
    with pytest.raises(ValueError):
        LiveOptions(js_gain=0.0)
    with pytest.raises(ValueError):
        LiveOptions(hold_after_s=2.0, abort_after_s=1.0)
    with pytest.raises(ValueError):
        LiveOptions(authority_n=(1.0, 2.0, 3.0))


def test_commands_through_typer(live_run, tmp_path):
    import typer
    from typer.testing import CliRunner

    from netpen.live.command import live, replay

    app = typer.Typer()
    app.command()(live)
    app.command()(replay)
    cli = CliRunner()
    res = cli.invoke(app, ["replay", str(live_run["out"]), "--out", str(tmp_path / "r")])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "r" / "log.parquet").is_file() and "overrun_fraction" in res.output
    res = cli.invoke(app, ["live", "--dvl", "sonar+tcp://127.0.0.1:1", "--out", str(tmp_path / "x")])
    assert res.exit_code == 2 and "--dvl" in res.output
    res = cli.invoke(app, ["live", "--authority", "1,2,3", "--out", str(tmp_path / "x")])
    assert res.exit_code == 2


def test_no_vehicle_is_an_error_and_closes_everything(tmp_path):
    from netpen.live.runner import LiveError

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:  # a port nobody answers on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
        with pytest.raises(LiveError):
            run_live(
                default_scenario(),
                "waterlinked+tcp://127.0.0.1:1",
                f"mavlink+udpout://127.0.0.1:{port}",
                tmp_path,
                duration_s=1.0,
                vehicle_timeout_s=0.5,
                warm_up=False,
            )
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["ticks"] == 0 and not summary["armed_by_us"]


def test_live_follows_the_net_over_the_dvl1000_df21_path(tmp_path):
    """The same acceptance over the Nortek DVL1000's binary DF21 records (the thesis's DVL):
    ``netpen sil --dvl nortek`` in its own process, the brain reading it as a serial DVL
    (``nortek+serial:``; pyserial's ``socket://`` URL puts the records' TCP stream behind the
    serial link, byte for byte what an RS-232/422 DVL1000 sends)."""
    s = default_scenario()
    truth = tmp_path / "truth.parquet"
    proc, ports = _start_sil(truth, "--dvl", "nortek")
    try:
        assert set(ports) == {"DVL1000", "MAVLink"}, f"no ready lines from netpen sil: {ports}"
        stop = threading.Event()
        timer = threading.Timer(REAL_LIMIT_S, stop.set)
        timer.start()
        try:
            summary = run_live(
                s,
                f"nortek+serial:socket://127.0.0.1:{ports['DVL1000']}",
                f"mavlink+udpout://127.0.0.1:{ports['MAVLink']}",
                tmp_path / "run",
                rate=RATE,
                duration_s=WINDOW_END_S,
                stop=stop,
                lockstep=tmp_path / "clock",
            )
        finally:
            timer.cancel()
    finally:
        _stop_sil(proc)
    assert not summary["interrupted"] and summary["armed_by_us"] and not summary["aborted"]
    assert summary["rejections"]["dvl"] == {}, summary["rejections"]
    c = _columns(read_truth_log(truth))
    armed = c["armed"] > 0
    t_arm = c["t_s"][armed][0]
    window = armed & (c["t_s"] >= t_arm + SETTLE_S) & (c["t_s"] <= t_arm + WINDOW_END_S)
    assert window.sum() >= 400
    crosstrack_max_m = float(np.max(np.abs(c["d_true_m"][window] - s.guidance.distance_m)))
    closest_m = float(np.min(c["d_true_m"][armed]))
    print(f"DF21: crosstrack max {crosstrack_max_m:.3f} m, closest {closest_m:.2f} m")
    assert crosstrack_max_m <= 0.25
    assert closest_m >= 2.0


def test_the_default_wall_clock_runner_flies_against_sil(tmp_path):
    """The default, without lock-step: sil paces its world at RATE times real time and the
    runner ticks on the same scaled wall clock. How late its ticks are depends on the machine
    (benchmarks/bench_live.py); asserted is what holds at any load: it flies, every tick slot
    of the duration is run or counted as skipped, the log has a row per tick."""
    wall_rate, duration_s = 4.0, 20.0
    proc, ports = start_sil(wall_rate, tmp_path / "truth.parquet")
    try:
        assert set(ports) == {"A50 JSON", "MAVLink"}, f"no ready lines from netpen sil: {ports}"
        stop = threading.Event()
        timer = threading.Timer(REAL_LIMIT_S, stop.set)
        timer.start()
        try:
            summary = run_live(
                default_scenario(),
                f"waterlinked+tcp://127.0.0.1:{ports['A50 JSON']}",
                f"mavlink+udpout://127.0.0.1:{ports['MAVLink']}",
                tmp_path / "run",
                rate=wall_rate,
                duration_s=duration_s,
                stop=stop,
            )
        finally:
            timer.cancel()
    finally:
        _stop_sil(proc)
    assert summary["clock"] == "wall" and not summary["interrupted"] and summary["armed_by_us"]
    assert summary["ticks"] + summary["skipped"] >= duration_s * 10 * 0.99
    assert pq.read_table(tmp_path / "run" / "log.parquet").num_rows == summary["ticks"]
    assert json.loads((tmp_path / "run" / "meta.json").read_text())["clock"] == "wall"
