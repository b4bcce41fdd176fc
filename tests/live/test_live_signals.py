"""``netpen live`` stopped by a signal: SIGTERM (a service manager, ``kill``) as Ctrl-C.

``netpen sil`` and ``netpen live`` each in their own process, in lock-step; once the brain
has flown a few ticks the test signals the live process (only it): the run must stop as on
Ctrl-C (neutral, disarm, every file closed), write ``summary.json`` and a readable log, say
where the log is, and exit with the shell's code for the signal.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pyarrow.parquet as pq
import pytest

from netpen.sil.process import start_sil, stop_sil

RATE = 8.0  # the lock-step world's fastest pace
FLOWN_TICKS = 20
START_LIMIT_S = 120.0  # real: the brain's start-up (its kernels), then the ticks


def _lines(path) -> int:
    try:
        with open(path, "rb") as f:
            return f.read().count(b"\n")
    except OSError:
        return 0


@pytest.mark.parametrize(("sig", "code"), [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_a_signal_stops_the_run_with_its_summary(tmp_path, sig, code):
    clock, out = tmp_path / "clock", tmp_path / "live"
    proc, ports = start_sil(RATE, tmp_path / "truth.parquet", lockstep=clock)
    try:
        assert set(ports) == {"A50 JSON", "MAVLink"}, f"no ready lines from netpen sil: {ports}"
        cmd = [sys.executable, "-m", "netpen.cli", "live", "--lockstep", str(clock), "--duration-s", "600",
               "--dvl", f"waterlinked+tcp://127.0.0.1:{ports['A50 JSON']}",
               "--vehicle", f"mavlink+udpout://127.0.0.1:{ports['MAVLink']}", "--out", str(out)]  # fmt: skip
        live = subprocess.Popen(
            cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True
        )
        try:
            deadline = time.monotonic() + START_LIMIT_S
            while time.monotonic() < deadline and live.poll() is None:
                if _lines(out / "ticks.jsonl") >= FLOWN_TICKS:
                    break
                time.sleep(0.05)
            assert live.poll() is None, "netpen live ended before the signal"
            assert _lines(out / "ticks.jsonl") >= FLOWN_TICKS, "netpen live never flew"
            live.send_signal(sig)  # the live process only, not its session
            output, _ = live.communicate(timeout=60.0)
        finally:
            if live.poll() is None:
                os.killpg(live.pid, signal.SIGKILL)
                live.wait(5.0)
    finally:
        stop_sil(proc)
    assert live.returncode == code, output
    summary = json.loads((out / "summary.json").read_text())
    assert summary["interrupted"] and summary["armed_by_us"] and summary["disarm_accepted"]
    assert summary["ticks"] >= FLOWN_TICKS
    assert pq.read_table(out / "log.parquet").num_rows == summary["ticks"]  # closed and readable
    assert [line for line in output.splitlines() if line.startswith("log: ")] == [
        f"log: {out / 'log.parquet'}"
    ]
