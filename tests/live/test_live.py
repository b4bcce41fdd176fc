"""``netpen live`` against ``netpen sil --rate 4`` in another process, and ``netpen replay``.

One live run (module fixture) serves the tests: the SIL world as a subprocess (its own
session, killed at the end), the live runner in this process for 140 s of simulated time
(35 s real), A50 JSON + MAVLink on loopback ports the OS picked. The A50 is silenced
(``set_config acoustic_enabled false``, as an operator could) from 125 s to 128 s of the
brain's clock, after the crosstrack window.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import socket
import threading
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from netpen.devices import waterlinked as wl
from netpen.live import LiveOptions, parse_dvl_url, parse_vehicle_url, replay, run_live
from netpen.scenario import default_scenario
from netpen.sil import read_truth_log
from netpen.sil.process import start_sil
from netpen.sil.process import stop_sil as _stop_sil

RATE = 4.0
DURATION_S = 140.0
SETTLE_S = 60.0
WINDOW_END_S = 120.0
SILENT_FROM_S, SILENT_TO_S = 125.0, 128.0
REAL_LIMIT_S = 100.0  # hard bound on the live run (35 s expected)


def _last_tick_s(path: Path) -> float | None:
    try:
        with open(path, "rb") as f:
            f.seek(0, os.SEEK_END)
            size = f.tell()
            f.seek(max(0, size - 400))
            lines = f.read().decode("ascii", "replace").splitlines()
    except OSError:
        return None
    for line in reversed(lines):
        with contextlib.suppress(ValueError, KeyError, TypeError):
            return float(json.loads(line)["t_s"])
    return None


def _first_tick_s(path: Path) -> float | None:
    try:
        with open(path, encoding="ascii") as f:
            return float(json.loads(f.readline())["t_s"])
    except (OSError, ValueError, KeyError, TypeError):
        return None


def _silencer(a50_port: int, ticks: Path, stop: threading.Event, record: dict) -> None:
    """Switch the A50's acoustics off from SILENT_FROM_S to SILENT_TO_S (brain clock, from the first tick)."""
    deadline = time.monotonic() + REAL_LIMIT_S
    t_first = None
    with socket.create_connection(("127.0.0.1", a50_port), timeout=2.0) as sock:
        for t_on, enabled in ((SILENT_FROM_S, False), (SILENT_TO_S, True)):
            while not stop.is_set() and time.monotonic() < deadline:
                t_first = t_first if t_first is not None else _first_tick_s(ticks)
                now = _last_tick_s(ticks)
                if t_first is not None and now is not None and now - t_first >= t_on:
                    break
                time.sleep(0.01)
            else:
                return
            sock.sendall(wl.set_config(acoustic_enabled=enabled))
            record["off_s" if not enabled else "on_s"] = _last_tick_s(ticks)


OPERATOR_SCRIPT = (  # (brain time from the first tick, command, value): after the DVL silence
    (130.0, "set_distance", -1.0),  # refused: the schema's message
    (131.0, "hold", None),
    (135.0, "resume", None),
)


class _ScriptedOperator:
    """A viewer that submits OPERATOR_SCRIPT through the run's OperatorLink, as the console does."""

    def __init__(self):
        self.answers: list[tuple[float, dict]] = []
        self._stop = threading.Event()

    def attach(self, link) -> None:
        self._thread = threading.Thread(target=self._run, args=(link,), daemon=True)
        self._thread.start()

    def _run(self, link) -> None:
        t_first = None
        for t_at, kind, value in OPERATOR_SCRIPT:
            while not self._stop.wait(0.005):
                _, row = link.latest()
                if row is not None:
                    t_first = row["t_s"] if t_first is None else t_first
                    if row["t_s"] - t_first >= t_at:
                        break
            else:
                return
            self.answers.append((t_at, link.submit(kind, value, source="test script")))

    def close(self) -> None:
        self._stop.set()
        self._thread.join(5.0)


def _start_sil(truth: Path, *extra: str):
    return start_sil(RATE, truth, *extra)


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
        silenced: dict = {}
        silencer = threading.Thread(
            target=_silencer, args=(ports["A50 JSON"], out / "ticks.jsonl", stop, silenced), daemon=True
        )
        silencer.start()
        s = default_scenario()
        operator = _ScriptedOperator()
        summary = run_live(
            s,
            f"waterlinked+tcp://127.0.0.1:{ports['A50 JSON']}",
            f"mavlink+udpout://127.0.0.1:{ports['MAVLink']}",
            out,
            rate=RATE,
            duration_s=DURATION_S,
            stop=stop,
            viewers=[operator],
        )
        stop.set()
        timer.cancel()
        silencer.join(5.0)
    finally:
        _stop_sil(proc)
    return {
        "scenario": s,
        "summary": summary,
        "out": out,
        "truth": truth,
        "silenced": silenced,
        "operator": operator.answers,
    }


def _columns(table) -> dict[str, np.ndarray]:
    return {n: np.asarray(table.column(n).to_pylist()) for n in table.column_names}


def test_live_follows_the_net_against_sil(live_run):
    summary = live_run["summary"]
    assert not summary["interrupted"] and summary["armed_by_us"] and not summary["aborted"]
    assert summary["vehicle_lost"] == 0 and summary["operator_yields"] == 0
    assert summary["rejections"]["dvl"] == {} and summary["rejections"]["mavlink_malformed"] == 0
    # every tick slot is accounted for: run or counted as skipped (how many overrun on a loaded
    # machine is a timing, measured by benchmarks/bench_live.py, not asserted here)
    assert summary["ticks"] + summary["skipped"] >= DURATION_S * 10 * 0.99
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
    assert age[first] <= 1.0 + 0.25, "hold within 1 s of the last DVL report"
    assert t[first] - off <= 1.0 + 0.5
    held = state == "hold"
    assert np.all(c["cmd_x_n"][held] == 0.0) and np.all(c["cmd_y_n"][held] == 0.0)
    resumed = np.flatnonzero((state == "run") & (t > t[first]))
    assert resumed.size > 0 and t[resumed[0]] - on <= 1.0, "commanding again once the DVL is back"
    assert not np.any(state == "abort")
    assert live_run["summary"]["holds"] == 1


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
        assert 0.0 <= c["t_s"][i] - answer["t_s"] <= period_s + 1e-9  # the next tick after arrival
    held = c["phase"] == "operator_hold"
    assert 30 <= held.sum() <= 45  # 131 s to 135 s of brain time at 10 Hz
    brain = [e for e in events if e["event"] == "brain"]
    assert [e["code"] for e in brain][-2:] == ["OPERATOR_HOLD", "OPERATOR_RESUME"]
    assert brain[-2]["from_phase"] == "follow" and brain[-2]["to_phase"] == "operator_hold"


def test_replay_reproduces_the_live_commands(live_run, tmp_path):
    out = live_run["out"]
    t0 = time.monotonic()
    summary = replay(out, out_dir=tmp_path / "replay")
    replay_wall_s = time.monotonic() - t0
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
    assert replay_wall_s < 60.0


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
