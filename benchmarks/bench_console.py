"""What the operator's console costs the brain's tick (a benchmark, not a test; the budget is <= 5 %).

    .venv/bin/python benchmarks/bench_console.py [--sim-s 30] [--blocks 3] [--viewers 2]

1. Records a live run: ``netpen sil --rate 4`` in its own process and ``run_live`` against it
   for ``--sim-s`` simulated seconds (no console).
2. Re-flies that recording's ticks through the live runner's tick pipeline (the brain and
   the watchdogs, as :func:`netpen.live.replay` does), paced at the live tick period
   (25 ms real at rate 4), publishing each row to an
   :class:`~netpen.live.operator_link.OperatorLink` as the runner does, in blocks that
   alternate between **bare** (the link alone) and **console** (a
   :class:`~netpen.console.Console` attached, with ``--viewers`` telemetry websockets and a
   command websocket connected from another process, receiving every frame).
3. Reports per block the median and mean wall time of one tick (take + tick + publish), and
   the console's extra tick time: ratio of the console blocks' means to the bare ones'.

The pacing matters: the console's thread runs between the ticks, as it does live, so what it
can cost the tick is GIL contention and cache effects, which this measures.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

os.environ.setdefault("NUMBA_NUM_THREADS", "1")

from netpen.console import Console  # noqa: E402
from netpen.devices.framing import RejectCounter  # noqa: E402
from netpen.devices.links import read_recording  # noqa: E402
from netpen.live import run_live  # noqa: E402
from netpen.live.operator_link import OperatorLink  # noqa: E402
from netpen.live.runner import FILES, LiveOptions, _log_row, _Pipeline  # noqa: E402
from netpen.scenario import default_scenario  # noqa: E402
from netpen.sil.process import start_sil, stop_sil  # noqa: E402

RATE = 4.0
CLIENT = r"""
import sys, threading, websockets.sync.client as wsc
port, n = int(sys.argv[1]), int(sys.argv[2])
frames = [0] * n
def viewer(i):
    with wsc.connect(f"ws://127.0.0.1:{port}/ws/telemetry", max_size=None) as ws:
        for _ in ws:
            frames[i] += 1
for i in range(n):
    threading.Thread(target=viewer, args=(i,), daemon=True).start()
cmd = wsc.connect(f"ws://127.0.0.1:{port}/ws/command")
print("ready", flush=True)
sys.stdin.readline()
print(sum(frames), flush=True)
"""


def record(sim_s: float, out: Path) -> None:
    proc, ports = start_sil(RATE, out.parent / "truth.parquet")
    try:
        if set(ports) != {"A50 JSON", "MAVLink"}:
            raise SystemExit(f"netpen sil did not start: {ports}")
        run_live(
            default_scenario(),
            f"waterlinked+tcp://127.0.0.1:{ports['A50 JSON']}",
            f"mavlink+udpout://127.0.0.1:{ports['MAVLink']}",
            out,
            rate=RATE,
            duration_s=sim_s,
        )
    finally:
        stop_sil(proc)


def fly(rec: Path, console: bool, viewers: int) -> tuple[list[float], int]:
    """One block: the recording's ticks, paced; per-tick wall times (s) and frames the viewers got."""
    meta = json.loads((rec / FILES["meta"]).read_text())
    ticks = [json.loads(line) for line in (rec / FILES["ticks"]).read_text().splitlines()]
    bad = RejectCounter()
    dvl = list(read_recording(rec / FILES["dvl"], bad))
    mav = list(read_recording(rec / FILES["mavlink"], bad))
    s = default_scenario()
    opts = dict(meta["options"])
    opts["authority_n"] = tuple(opts["authority_n"]) if opts.get("authority_n") else None
    pipe = _Pipeline(s, meta["dvl_kind"], float(meta["t0_monotonic_s"]), RATE, LiveOptions(**opts))
    period_s = 1.0 / (s.sim.control_hz * RATE)
    t_brain = [float(tk["t_s"]) for tk in ticks]
    link = OperatorLink(s, clock=lambda: t_brain[0])
    link.info = {"name": s.name, "task": s.task, "rate": RATE, "n_thrusters": pipe.n_thrusters}
    pipe.on_event = lambda ev: link.event(**ev)
    con, client = None, None
    if console:
        con = Console(port=0, say=lambda _: None)
        con.attach(link)
        client = subprocess.Popen(
            [sys.executable, "-c", CLIENT, str(con.port), str(viewers)],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
        )  # fmt: skip
        client.stdout.readline()
    walls = []
    di = mi = 0
    deadline = time.monotonic()
    try:
        for tk in ticks:
            while time.monotonic() < deadline:
                time.sleep(max(0.0, deadline - time.monotonic()))
            t0 = time.perf_counter()
            commands = tuple(sub.command for sub in link.take())
            dn, mn = int(tk["dvl_n"]), int(tk["mav_n"])
            row = pipe.tick(float(tk["t_s"]), dvl[di:dn], mav[mi:mn], commands)
            di, mi = dn, mn
            row.update({"wall_s": float(tk["wall_s"]), "tick_late_s": 0.0, "overrun": 0.0})
            link.publish(_log_row(row))
            walls.append(time.perf_counter() - t0)
            deadline += period_s
    finally:
        frames = 0
        if client is not None:
            out, _ = client.communicate("\n", timeout=10.0)
            frames = int(out.split()[-1])
        if con is not None:
            con.close()
    return walls, frames


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sim-s", type=float, default=30.0, help="simulated seconds recorded")
    ap.add_argument("--blocks", type=int, default=3, help="blocks of each kind (alternating)")
    ap.add_argument("--viewers", type=int, default=2, help="telemetry websockets in the console blocks")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        rec = Path(tmp) / "rec"
        print(f"recording {args.sim_s:g} s of netpen live against netpen sil --rate {RATE:g} ...", flush=True)
        record(args.sim_s, rec)
        fly(rec, False, 0)  # warm-up: kernels, caches
        res: dict[str, list[list[float]]] = {"bare": [], "console": []}
        for b in range(args.blocks):
            for kind in ("bare", "console") if b % 2 == 0 else ("console", "bare"):
                walls, frames = fly(rec, kind == "console", args.viewers)
                res[kind].append(walls)
                extra = f", viewers got {frames} frames" if kind == "console" else ""
                med, avg = 1e3 * statistics.median(walls), 1e3 * statistics.fmean(walls)
                print(
                    f"block {b + 1} {kind:<8} {len(walls)} ticks: median {med:.3f} ms, "
                    f"mean {avg:.3f} ms{extra}",
                    flush=True,
                )
    mean = {k: statistics.fmean(statistics.fmean(w) for w in v) for k, v in res.items()}
    median = {k: statistics.median(x for w in v for x in w) for k, v in res.items()}
    print(f"tick time bare    : mean {1e3 * mean['bare']:.3f} ms, median {1e3 * median['bare']:.3f} ms")
    print(f"tick time console : mean {1e3 * mean['console']:.3f} ms, median {1e3 * median['console']:.3f} ms")
    print(
        f"console extra tick time: {100 * (mean['console'] / mean['bare'] - 1):+.1f} % (mean), "
        f"{100 * (median['console'] / median['bare'] - 1):+.1f} % (median); the budget is +5 %"
    )


if __name__ == "__main__":
    threading.current_thread().name = "bench"
    main()
