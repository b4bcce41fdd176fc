"""Real-time factor of the default scenario on one core (a benchmark, not a test).

    .venv/bin/python benchmarks/bench_realtime.py [--repeat 3]

Reports wall time and the real-time factor of the full closed loop (physics
100 Hz RK4, GNC 10 Hz, DVL 5 Hz) for the built-in default scenario, after a
warm-up run that loads or compiles the numba kernels.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

os.environ.setdefault("NUMBA_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import netpen  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    s = netpen.default_scenario()
    t0 = time.perf_counter()
    netpen.simulate(s.with_changes(duration_s=1.0))
    warmup = time.perf_counter() - t0
    walls = []
    for _ in range(args.repeat):
        r = netpen.simulate(s)
        walls.append(r.metrics["wall_time_s"])
    best, median = min(walls), statistics.median(walls)
    print(f"warm-up (kernel load/compile): {warmup:.2f} s")
    print(f"default scenario, {s.duration_s:g} s simulated, {args.repeat} runs")
    print(f"wall time: best {best:.2f} s, median {median:.2f} s")
    print(f"real-time factor: best {s.duration_s / best:.0f}x, median {s.duration_s / median:.0f}x")


if __name__ == "__main__":
    main()
