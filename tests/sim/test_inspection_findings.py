"""Camera frames during an inspection: the payload finds planted holes and places them on the net.

A short run (the first minutes of net following at the first band, small images): two holes
planted ahead of the vehicle, fish in front of the camera; the run passes one mooring point, whose
known arc sets the chart's datum (less than a lap: no closure). Full inspections with ten random
holes are a benchmark (benchmarks/bench_inspection_findings.py), not a test.
"""

import json

import pytest

import netpen
from netpen.metric_info import METRICS
from netpen.scenario import default_inspection_scenario

HOLES = [
    (30.5, 3.0, 0.35, 0.3),
    (32.5, 3.4, 0.3, 0.4),
]  # arc, depth, width, height (ahead of the acquisition)


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    base = default_inspection_scenario().model_dump(exclude_none=True)
    base["net"]["damage"] = {
        "holes": [{"arc_m": a, "depth_m": z, "width_m": w, "height_m": h, "seed": k}
                  for k, (a, z, w, h) in enumerate(HOLES)],
        "fish_density_per_m3": 0.3,
    }  # fmt: skip
    base["camera"].update({"width_px": 640, "frame_spacing_m": 0.4})
    base["duration_s"] = 100.0  # past the mooring point at 38.6 m
    s = netpen.scenario.scenario_from_dict(base, source="test")
    return netpen.simulate(s, out_dir=tmp_path_factory.mktemp("findings"), figures=True)


def test_each_planted_hole_is_found_once_and_nothing_else(run):
    found = sorted(run.payload.findings(), key=lambda f: f.arc_m)
    assert run.metrics["findings_frames"] >= 10
    described = {info.key for info in METRICS if info.key.startswith("findings_")}
    assert described <= set(run.metrics)  # every findings metric the docs describe is computed
    assert run.metrics["findings_recall"] == 1.0 and run.metrics["findings_precision"] == 1.0
    assert len(found) == 2, found  # no finding from the fish, none twice
    for f, (a, z, w, h) in zip(found, HOLES, strict=True):
        assert abs(f.arc_m - a) < 0.3  # the datum from the one landmark (the heading alone: ~0.5 m off)
        assert abs(f.depth_m - z) < 0.1
        assert abs(f.width_m - w) < 0.15 and abs(f.height_m - h) < 0.15
        assert f.sightings >= 3 and f.views >= f.sightings


def test_findings_keep_the_holes_spacing_along_the_net(run):
    found = sorted(run.payload.findings(), key=lambda f: f.arc_m)
    # the odometry keeps the spacing
    assert abs((found[1].arc_m - found[0].arc_m) - (HOLES[1][0] - HOLES[0][0])) < 0.3


def test_no_images_without_damage():
    clean = netpen.simulate(default_inspection_scenario().with_changes(duration_s=55.0))
    assert "findings_frames" not in clean.metrics
    assert clean.payload is not None and clean.payload.frames == 0 and clean.payload.started


def test_findings_go_to_json_csv_and_the_report(run):
    out = run.out_dir
    rows = json.loads((out / "findings.json").read_text())
    assert len(rows) == len(run.payload.findings()) == 2
    assert all(set(r) >= {"arc_m", "depth_m", "width_m", "height_m", "confidence", "true_hole"} for r in rows)
    csv_lines = (out / "findings.csv").read_text().strip().splitlines()
    assert csv_lines[0].startswith("arc_m,depth_m,width_m,height_m,confidence") and len(csv_lines) == 3
    assert (out / "findings_map.png").is_file() and len(list((out / "findings").glob("finding_*.png"))) == 2
    html = (out / "report.html").read_text()
    assert 'id="findings"' in html and 'href="#findings"' in html
    assert "<td>F1</td>" in html and "<td>F2</td>" in html and "<td>F3</td>" not in html
