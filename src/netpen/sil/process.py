"""``netpen sil`` as a child process on ports the OS picks (loopback), for tests, benchmarks
and the console's screenshots: started in its own session, ready when it prints ``ready:``,
stopped with SIGINT (then SIGKILL)."""

from __future__ import annotations

import os
import queue
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

SIL_READY_S = 60.0  # real seconds to wait for netpen sil's ready line


def start_sil(
    rate: float, truth: Path, *extra: str, lockstep: Path | None = None
) -> tuple[subprocess.Popen, dict[str, int]]:
    """``netpen sil`` in its own process and session, on ports the OS picks (loopback).

    Parameters
    ----------
    rate : float
        Simulated seconds per real second.
    truth : pathlib.Path
        Where sil writes its truth log (Parquet).
    *extra : str
        More ``netpen sil`` arguments.
    lockstep : pathlib.Path, optional
        The lock-step clock file sil creates (``--lockstep``; give the same file to
        :func:`netpen.live.run_live`); None: the wall clock.

    Returns
    -------
    proc : subprocess.Popen
        The server (stop it with :func:`stop_sil`).
    ports : dict
        Port by device label (``"A50 JSON"``, ``"MAVLink"``) from its ready lines.
    """
    cmd = [sys.executable, "-m", "netpen.cli", "sil", "--rate", str(rate), "--a50-port", "0"]
    cmd += ["--nortek-port", "0", "--mavlink-port", "0", "--out", str(truth), *extra]
    if lockstep is not None:
        cmd += ["--lockstep", str(lockstep)]
    proc = subprocess.Popen(
        cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True
    )
    lines: queue.Queue = queue.Queue()

    def drain():
        for line in proc.stdout:
            lines.put(line)

    threading.Thread(target=drain, daemon=True).start()
    ports: dict[str, int] = {}
    deadline = time.monotonic() + SIL_READY_S
    while time.monotonic() < deadline:
        try:
            line = lines.get(timeout=0.5)
        except queue.Empty:
            if proc.poll() is not None:
                break
            continue
        m = re.match(r"(A50 JSON|DVL1000|MAVLink)\s+\w+://127\.0\.0\.1:(\d+)", line)
        if m:
            ports[m.group(1)] = int(m.group(2))
        if line.startswith("ready:"):
            break
    return proc, ports


def stop_sil(proc: subprocess.Popen) -> None:
    """Stop a :func:`start_sil` server (SIGINT to its session, then SIGKILL).

    Parameters
    ----------
    proc : subprocess.Popen
        The server.
    """
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGINT)
        try:
            proc.wait(20.0)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(5.0)


__all__ = ["SIL_READY_S", "start_sil", "stop_sil"]
