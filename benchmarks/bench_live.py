"""Real-time health of ``netpen live`` against ``netpen sil`` in another process: tick
overruns, skipped slots and the worst lateness, with the crosstrack the vehicle held.

python benchmarks/bench_live.py [simulated seconds] [rate]

Run it on an otherwise idle machine: the numbers are the runner's timing, which a loaded
CPU changes (that is why the tests do not assert them).
"""

import sys
import tempfile
import threading
from pathlib import Path

import numpy as np

from netpen.live import run_live
from netpen.scenario import default_scenario
from netpen.sil import read_truth_log
from netpen.sil.process import start_sil, stop_sil


def main(duration_s: float = 120.0, rate: float = 4.0) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        truth = Path(tmp) / "truth.parquet"
        proc, ports = start_sil(rate, truth)
        try:
            stop = threading.Event()
            summary = run_live(
                default_scenario(),
                f"waterlinked+tcp://127.0.0.1:{ports['A50 JSON']}",
                f"mavlink+udpout://127.0.0.1:{ports['MAVLink']}",
                Path(tmp) / "run",
                rate=rate,
                duration_s=duration_s,
                stop=stop,
            )
        finally:
            stop_sil(proc)
        t = read_truth_log(truth)
        d = np.asarray(t.column("d_true_m"))
        armed = np.asarray(t.column("armed")) > 0
        ts = np.asarray(t.column("t_s"))
        window = armed & (ts >= ts[armed][0] + 60.0)
    print(f"ticks {summary['ticks']}, overruns {summary['overruns']}, skipped {summary['skipped']}")
    late_ms = 1e3 * summary["max_tick_late_s"]
    print(f"overrun fraction {summary['overrun_fraction']:.4f}, max lateness {late_ms:.1f} ms")
    if window.any():
        worst_m = np.max(np.abs(d[window] - 3.0))
        print(f"crosstrack max after 60 s {worst_m:.3f} m, closest {d[armed].min():.2f} m")


if __name__ == "__main__":
    args = [float(a) for a in sys.argv[1:3]]
    main(*args)
