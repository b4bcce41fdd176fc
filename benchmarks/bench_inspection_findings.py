"""An inspection with images and hole detection: wall time and what it found (a benchmark, not a test).

    .venv/bin/python benchmarks/bench_inspection_findings.py [--case default|seeds|fish|turbid|all]
        [--scenario examples/inspection-holes.toml] [--out DIR [--pr-frames N]]

Runs the damaged-net inspection (examples/inspection-holes.toml: 10 random holes of 0.1-0.5 m,
ropes, fouling, broken bars, fish) on the python engine and prints, per case, the wall time
and the issue-14 acceptance numbers from metrics.json: recall and precision of the merged
findings for holes >= 0.1 m, the largest location errors along the net and in depth of the
true findings, mission outcome, coverage and closest approach. Cases: ``default`` (seed 1),
``seeds`` (the damage drawn with seeds 2, 3, 4), ``fish`` (1 fish per cubic metre), ``turbid``
(attenuation 0.4 /m, backscatter 0.02).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import netpen

CASES = {
    "default": [{}],
    "seeds": [{"net.damage.seed": k} for k in (2, 3, 4)],
    "fish": [{"net.damage.fish_density_per_m3": 1.0}],
    "turbid": [{"camera.attenuation_per_m": 0.4, "camera.backscatter": 0.02}],
}
KEYS = ("findings_recall", "findings_precision", "findings_found", "findings_holes", "findings_false",
        "findings_arc_error_max_m", "findings_depth_error_max_m", "findings_frames", "mission_outcome",
        "coverage_fraction", "min_true_distance_m", "min_clearance_m")  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--case", default="default", choices=[*CASES, "all"])
    ap.add_argument(
        "--scenario", default=str(Path(__file__).resolve().parents[1] / "examples/inspection-holes.toml")
    )
    ap.add_argument(
        "--out", default=None, help="write each run (metrics, findings, report) under this folder"
    )
    ap.add_argument(
        "--pr-frames",
        type=int,
        default=0,
        help="with --out: also the detector's PR curve over this many rendered frames, into the first run",
    )
    args = ap.parse_args()
    base = netpen.load_scenario(args.scenario)
    names = list(CASES) if args.case == "all" else [args.case]
    for name in names:
        for i, changes in enumerate(CASES[name]):
            s = base.with_changes(**changes)
            out = Path(args.out) / f"{name}-{i}" if args.out else None
            t0 = time.perf_counter()
            res = netpen.simulate(s, out_dir=out, figures=out is not None)
            wall = time.perf_counter() - t0
            m = res.metrics
            row = {k: m.get(k) for k in KEYS}
            print(f"{name} {changes or ''}: wall {wall:.0f} s", json.dumps(row), flush=True)
            if out is not None and args.pr_frames > 0:
                _add_pr_curve(res, out, args.pr_frames)
                args.pr_frames = 0


def _add_pr_curve(res, out: Path, frames: int) -> None:
    """The detector's PR curve into the run folder, and the report written again to show it."""
    from netpen.report.html import write_report
    from netpen.sim.build import build_world
    from netpen.study.detector_evaluation import evaluate

    pr = evaluate(frames, out)
    print(f"detector alone, {frames} frames: AP {pr['ap']:.3f}, recall {pr['recall']:.2f}, "
          f"precision {pr['precision']:.2f} at its threshold", flush=True)  # fmt: skip
    s = res.scenario
    world = build_world(s)
    g = world.dvl.geometry
    write_report(out, res.columns, world.net, res.metrics, g.unit_beams_d(), g.p_dvl_b_m, s.name, scenario=s)


if __name__ == "__main__":
    main()
