"""SIGINT or SIGTERM at any moment of a run: a readable log, metrics marked interrupted, 130/143.

The moments are chosen by watching the run (its stdout, its folder), not by sleeping: while it
starts (the header is out, the world and the kernels are loading), as soon as the log streams,
in the middle of the run, and while the figures and report are written.
"""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest

import netpen
from netpen.sim.log import PARQUET_NAME, STREAM_NAME
from netpen.sim.runner import simulate
from netpen.sim.stop import RunInterrupted, active_request, stop_on_signals

NETPEN = Path(sys.executable).with_name("netpen")
EXIT = {signal.SIGINT: 130, signal.SIGTERM: 143}


def _wait(cond, proc, what: str, timeout: float = 240.0) -> None:
    deadline = time.monotonic() + timeout
    while not cond():
        if proc.poll() is not None:
            pytest.fail(f"the run ended before {what}: {proc.communicate()}")
        if time.monotonic() > deadline:
            proc.kill()
            pytest.fail(f"no {what} within {timeout:g} s")
        time.sleep(0.01)


def _size(path: Path) -> int:
    try:
        return path.stat().st_size
    except FileNotFoundError:
        return 0


# (command, engine, moment, signal, duration_s): the compiled engine streams a 600 s chunk at a time
CASES = [
    ("inspect", "python", "starting", signal.SIGINT, 600.0),
    ("run", "python", "streaming", signal.SIGTERM, 600.0),
    ("inspect", "python", "mid-run", signal.SIGINT, 600.0),
    ("inspect", "python", "reporting", signal.SIGTERM, 60.0),
    ("inspect", "compiled", "starting", signal.SIGTERM, 7200.0),
    ("inspect", "compiled", "streaming", signal.SIGINT, 7200.0),
    ("run", "compiled", "mid-run", signal.SIGTERM, 7200.0),
    ("inspect", "compiled", "reporting", signal.SIGINT, 600.0),
]


@pytest.mark.parametrize(
    ("command", "engine", "moment", "signum", "duration_s"),
    CASES,
    ids=[f"{c[0]}-{c[1]}-{c[2]}" for c in CASES],
)
def test_a_signal_stops_the_run_cleanly(tmp_path, command, engine, moment, signum, duration_s):
    out = tmp_path / "run"
    proc = subprocess.Popen(
        [str(NETPEN), command, "--engine", engine, "--duration-s", str(duration_s), "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        if moment == "starting":  # the header is printed before the world is built
            header = proc.stdout.readline()
            assert header.startswith("netpen "), header
        elif moment == "streaming":
            _wait(lambda: _size(out / STREAM_NAME) > 0, proc, "streamed log")
        elif moment == "mid-run":
            first = 0

            def grown() -> bool:  # a second batch (python) or chunk (compiled) after the first
                nonlocal first
                size = _size(out / STREAM_NAME)
                first = first or size
                return first > 0 and size > first

            _wait(grown, proc, "growing log")
        else:
            _wait(lambda: (out / "metrics.json").exists(), proc, "metrics.json")
        proc.send_signal(signum)
        stdout, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == EXIT[signum], stdout + stderr
    assert "Traceback" not in stderr and "Error" not in stderr, stderr
    lines = [line for line in stderr.splitlines() if line.startswith("interrupted")]
    assert len(lines) == 1 and signal.Signals(signum).name in lines[0], stderr
    assert not (out / STREAM_NAME).exists()  # the stream became log.parquet, or never began
    if "before the run started" in lines[0]:  # the signal came before a row was simulated
        assert moment == "starting" and str(out) in lines[0]
        return
    assert f"{out}/log.parquet" in lines[0]
    log = pq.read_table(out / PARQUET_NAME)
    assert log.num_rows > 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert "interrupted" in metrics
    assert metrics["sim_time_s"] == pytest.approx(log.column("t_s")[-1].as_py(), abs=0.2)
    if "while writing the report" in lines[0]:
        assert not (out / "report.html").exists()
        assert metrics["verdict_status"] != "interrupted"  # the run was complete: its verdict stands
    else:
        assert metrics["verdict_status"] == "interrupted"
        assert metrics["sim_time_s"] < duration_s


@pytest.mark.parametrize("engine", ["python", "compiled"])
def test_the_library_stops_raises_and_gives_back_the_handlers(tmp_path, engine):
    before = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    scenario = netpen.default_scenario().with_changes(duration_s=1800.0, **{"sim.engine": engine})

    def progress(done_s: float, total_s: float) -> None:  # a Ctrl-C about 60 s into the run
        if done_s >= 60.0:
            os.kill(os.getpid(), signal.SIGINT)

    with pytest.raises(RunInterrupted) as stopped:
        simulate(scenario, tmp_path, progress=progress)
    exc = stopped.value
    assert isinstance(exc, KeyboardInterrupt) and exc.exit_code == 130 and exc.stage == "running"
    assert exc.result.metrics["verdict_status"] == "interrupted"
    assert pq.read_table(tmp_path / PARQUET_NAME).num_rows == exc.result.log.num_rows > 0
    assert exc.result.metrics["sim_time_s"] < 1800.0
    assert {s: signal.getsignal(s) for s in before} == before and active_request() is None
    simulate(scenario.with_changes(duration_s=5.0))  # no stop left over for the next run


def test_handlers_are_left_alone_where_someone_else_owns_them():
    previous = signal.signal(signal.SIGTERM, signal.SIG_IGN)  # a worker whose parent ends it
    try:
        with stop_on_signals() as stop:
            assert signal.getsignal(signal.SIGTERM) is signal.SIG_IGN
            assert signal.getsignal(signal.SIGINT) == stop.note
            with stop_on_signals() as inner:  # nested: the outer block's request
                assert inner is stop
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    finally:
        signal.signal(signal.SIGTERM, previous)


def test_the_command_line_starts_without_the_device_commands_or_the_simulator():
    # the run's handlers go in when its command starts: what is imported before is the window in
    # which a signal still acts the default way (nothing is written yet)
    code = (
        "import sys, netpen.cli\n"
        "heavy = ('netpen.live', 'netpen.sil', 'netpen.sim.runner')\n"
        "print(sorted(m for m in sys.modules if m.startswith(heavy)))"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and r.stdout.strip() == "[]", r.stdout + r.stderr
