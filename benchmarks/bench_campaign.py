"""Campaign throughput with 1 and 2 worker processes (a benchmark, not a test).

    .venv/bin/python benchmarks/bench_campaign.py [--runs 200] [--engine python|compiled]

Runs the same ``--runs``-run campaign (the default cage, a grid of current speeds and
directions, seeds) twice into fresh folders, with one and with two workers, and reports
runs per minute and the speed-up. Pool start-up is included: it is what a user waits for.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

from netpen.study.campaign import CampaignSpec, expand_campaign, run_campaign


def campaign(runs: int, engine: str, duration_s: float):
    seeds = list(range(1, runs // 20 + 1))
    spec = CampaignSpec.model_validate(
        {
            "seeds": seeds,
            "set": {"duration_s": duration_s, "sim.engine": engine, "metrics.settle_s": 10.0},
            "grid": {
                "current.speed_mps": [0.0, 0.1, 0.2, 0.3, 0.4],
                "current.toward_deg": [0.0, 90.0, 180.0, 270.0],
            },
        }
    )
    c = expand_campaign(spec)
    assert len(c.runs) == runs, f"--runs must be a multiple of 20 (got {len(c.runs)})"
    return c


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=200)
    ap.add_argument("--engine", default="python")
    ap.add_argument("--duration", type=float, default=120.0, help="simulated seconds per run")
    args = ap.parse_args()
    c = campaign(args.runs, args.engine, args.duration)
    rates = {}
    for workers in (1, 2):
        with tempfile.TemporaryDirectory() as d:
            summary = run_campaign(c, Path(d), workers=workers)
            assert summary.ok == args.runs, summary
            rates[workers] = summary.runs_per_minute
            print(f"{workers} worker(s): {args.runs} runs in {summary.wall_time_s:6.1f} s = "
                  f"{summary.runs_per_minute:7.1f} runs/min")  # fmt: skip
    speedup = rates[2] / rates[1]
    print(f"speed-up with 2 workers: {speedup:.2f}x  ({args.engine} engine, {args.duration:g} s runs)")


if __name__ == "__main__":
    main()
