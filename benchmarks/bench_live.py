"""Real-time health of ``netpen live`` against ``netpen sil`` in another process: tick
overruns, skipped slots and the worst lateness on the wall clock, with the crosstrack the
vehicle held; the pace sil keeps (the A50's report spacing against its ``--rate``); how long
``netpen replay`` takes; and how fast the same flight goes in lock-step.

python benchmarks/bench_live.py [simulated seconds] [rate]

Run it on an otherwise idle machine: the numbers are timings, which a loaded CPU changes
(that is why the tests, which run in lock-step, do not assert them).
"""

import json
import socket
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

from netpen.live import replay, run_live
from netpen.scenario import default_scenario
from netpen.sil import read_truth_log
from netpen.sil.process import start_sil, stop_sil

A50_SAMPLE_S = 3.0  # real seconds of A50 reports to time sil's pace


def _a50_spacing_s(port: int) -> np.ndarray:
    """Real seconds between the A50 velocity reports received for A50_SAMPLE_S."""
    arrivals = []
    buf = b""
    with socket.create_connection(("127.0.0.1", port), timeout=2.0) as sock:
        sock.settimeout(0.05)
        deadline = time.monotonic() + A50_SAMPLE_S
        while time.monotonic() < deadline:
            try:
                chunk = sock.recv(65536)
            except TimeoutError:
                continue
            now = time.monotonic()
            *lines, buf = (buf + chunk).split(b"\n")
            arrivals += [now for line in lines if b'"type":"velocity"' in line]
    return np.diff(arrivals)


def _fly(tmp: Path, name: str, duration_s: float, rate: float, lockstep: bool) -> tuple[dict, Path, float]:
    truth = tmp / f"{name}-truth.parquet"
    clock = tmp / f"{name}-clock" if lockstep else None
    proc, ports = start_sil(rate, truth, lockstep=clock)
    try:
        if not lockstep:
            spacing = _a50_spacing_s(ports["A50 JSON"])
            expect_ms = 1e3 / (default_scenario().dvl.rate_hz * rate)
            mean_ms, std_ms = 1e3 * spacing.mean(), 1e3 * spacing.std()
            print(f"sil x{rate:g}: A50 reports every {mean_ms:.1f} ms (expect {expect_ms:.1f})")
            print(f"  spacing std {std_ms:.2f} ms")
        t0 = time.monotonic()
        summary = run_live(
            default_scenario(),
            f"waterlinked+tcp://127.0.0.1:{ports['A50 JSON']}",
            f"mavlink+udpout://127.0.0.1:{ports['MAVLink']}",
            tmp / name,
            rate=rate,
            duration_s=duration_s,
            stop=threading.Event(),
            lockstep=clock,
        )
        wall_s = time.monotonic() - t0
    finally:
        stop_sil(proc)
    return summary, truth, wall_s


def _crosstrack(truth: Path) -> str:
    t = read_truth_log(truth)
    d = np.asarray(t.column("d_true_m"))
    armed = np.asarray(t.column("armed")) > 0
    ts = np.asarray(t.column("t_s"))
    window = armed & (ts >= ts[armed][0] + 60.0)
    if not window.any():
        return "no window after 60 s"
    return (
        f"crosstrack max after 60 s {np.max(np.abs(d[window] - 3.0)):.3f} m, closest {d[armed].min():.2f} m"
    )


def main(duration_s: float = 120.0, rate: float = 4.0) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        summary, truth, _ = _fly(tmp, "wall", duration_s, rate, lockstep=False)
        n, over, skip = summary["ticks"], summary["overruns"], summary["skipped"]
        print(f"wall clock: ticks {n}, overruns {over}, skipped {skip}")
        late_ms = 1e3 * summary["max_tick_late_s"]
        print(f"overrun fraction {summary['overrun_fraction']:.4f}, max lateness {late_ms:.1f} ms")
        print(_crosstrack(truth))
        t0 = time.monotonic()
        replay(tmp / "wall", out_dir=tmp / "replay")
        print(f"replay of {summary['ticks']} ticks: {time.monotonic() - t0:.1f} s")
        fast = 50.0
        summary, truth, wall_s = _fly(tmp, "lockstep", duration_s, fast, lockstep=True)
        ticks = (tmp / "lockstep" / "ticks.jsonl").read_text().splitlines()
        flight_s = json.loads(ticks[-1])["wall_s"] - json.loads(ticks[0])["wall_s"]
        print(f"lock-step (at most x{fast:g}): {summary['ticks']} ticks in {flight_s:.1f} s "
              f"({duration_s / flight_s:.1f}x real time; {wall_s:.1f} s with the start-up)")  # fmt: skip
        print(_crosstrack(truth))


if __name__ == "__main__":
    args = [float(a) for a in sys.argv[1:3]]
    main(*args)
