"""report.html opens in headless Chromium without script errors and with a 3-D scene,
and an operator reads the verdict, the metrics with their limits and the events in it."""

import html
import json
import math
import os
import re
import subprocess
import tempfile

import numpy as np
import pytest

import netpen
import netpen.sim.build
import netpen.sim.log
from netpen.metric_info import METRICS, format_value, limit_text
from netpen.report.chromium import HEADLESS_FLAGS, chromium_executable
from netpen.report.html import events_html, load_events, metrics_table_html, verdict_html

CHROMIUM = chromium_executable()
IN_CI = os.environ.get("CI", "").lower() in ("1", "true", "yes")


SCENARIO = netpen.default_scenario().with_changes(duration_s=40.0, **{"metrics.settle_s": 0.0})


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    netpen.simulate(SCENARIO, out, figures=True)
    return out / "report.html"


def _visible_text(page: str) -> str:
    """The page's text as a reader sees it: no scripts, styles or tags."""
    page = re.sub(r"<(script|style)\b.*?</\1>", " ", page, flags=re.S | re.I)
    return html.unescape(re.sub(r"<[^>]+>", " ", page))


def _chromium_dom(report, width: int = 800) -> str:
    with tempfile.TemporaryDirectory() as profile:
        return subprocess.run(
            [
                CHROMIUM,
                *HEADLESS_FLAGS,
                f"--user-data-dir={profile}",
                f"--window-size={width},1000",
                "--virtual-time-budget=20000",
                "--dump-dom",
                report.as_uri(),
            ],
            capture_output=True,
            text=True,
            timeout=180,
        ).stdout


def _body_attrs(dom: str) -> dict:
    """The attributes the page's finishing script set on ``<body>``."""
    body = re.search(r"<body([^>]*)>", dom)
    assert body, dom[:500]
    return {k: html.unescape(v) for k, v in re.findall(r'([\w-]+)="([^"]*)"', body.group(1))}


def test_report_is_self_contained(report):
    text = report.read_text()
    assert not re.search(r"<script[^>]*\ssrc=", text)  # every script is inline (plotly.js included)
    assert not re.search(r"<link[^>]*href=", text)
    assert not re.search(r'<img[^>]*src="(?!data:)', text)
    assert "data:image/png;base64," in text  # the figures are inlined
    assert 'id="scene3d"' in text


@pytest.mark.skipif(CHROMIUM is None and not IN_CI, reason="no Chromium here (.ci/run installs it)")
def test_report_renders_in_headless_chromium(report):
    assert CHROMIUM is not None, "CI must have Chromium (.ci/run installs it)"
    dom = _chromium_dom(report)
    attrs = _body_attrs(dom)
    assert attrs.get("data-rendered") == "1", attrs
    assert json.loads(attrs["data-errors"]) == []
    assert int(attrs["data-scene-points"]) > 100  # net, trajectory and hits are there
    assert int(attrs["data-scene-canvases"]) >= 1  # WebGL drew the scene


def test_report_shows_the_verdict_first(report):
    metrics = json.loads((report.parent / "metrics.json").read_text())
    text = report.read_text()
    verdict = re.search(r'<section id="verdict"[^>]*data-status="([^"]+)"', text)
    assert verdict and verdict.group(1) == metrics["verdict_status"]
    body = _visible_text(text)
    assert metrics["verdict_status"].upper() in body  # the status in words, not colour alone
    line = metrics["verdict"].split(": ", 1)[-1]
    assert html.escape(line) in text or line in body
    assert text.index('id="verdict"') < text.index('id="metrics"') < text.index('id="scene3d"')


def test_report_lists_metric_labels_values_and_limits(report):
    metrics = json.loads((report.parent / "metrics.json").read_text())
    body = _visible_text(report.read_text())
    for m in METRICS:
        if m.key in metrics and metrics[m.key] != "":
            assert m.label in body, m.label
            assert format_value(m.key, metrics[m.key]) in body, m.key
    limit = limit_text("min_clearance_m", SCENARIO)
    assert limit and limit in body  # the collision distance it is judged against
    assert "pass" in body or "fail" in body


def test_report_has_no_nan_text(report):
    assert not re.search(r"\bnan\b", _visible_text(report.read_text()), re.I)


def test_tables_never_print_nan_and_mark_failures():
    metrics = {
        "crosstrack_true_rms_m": math.nan,
        "min_clearance_m": 0.2,
        "coverage_fraction": math.nan,
        "verdict_status": "failed",
        "verdict": "FAILED: collision with the side wall at 12.3 s (clearance 0.20 m)",
        "verdict_reasons": ["collision with the side wall at 12.3 s (clearance 0.20 m)"],
    }
    table = metrics_table_html(metrics, SCENARIO)
    assert not re.search(r"\bnan\b", _visible_text(table), re.I)
    assert "n/a" in table and "fail" in table
    banner = _visible_text(verdict_html(metrics))
    assert "FAILED" in banner and "collision with the side wall" in banner


def test_events_keep_transitions_and_notes_apart(tmp_path):
    metrics = {
        "mission_events": [
            "10.5 s dive -> search: at the first depth 3.0 m",
            "36.4 s (search) water current 0.39 m/s toward 090 deg",
            "40.8 s search -> acquire: net seen at 4.0 m",
        ]
    }
    events = load_events(tmp_path, metrics)  # no events.jsonl: parsed from metrics
    assert [e["from_phase"] == e["to_phase"] for e in events] == [False, True, False]
    (tmp_path / "events.jsonl").write_text(
        "\n".join(
            json.dumps(e)
            for e in (
                {"t_s": 10.500000001, "from_phase": "dive", "to_phase": "search", "reason": "a"},
                {"t_s": 36.4, "from_phase": "search", "to_phase": "search", "reason": "b"},
                {"t_s": 40.800000000000004, "from_phase": "search", "to_phase": "acquire", "reason": "c"},
            )
        )
    )
    events = load_events(tmp_path, metrics)
    cols = {"t_s": [0.0, 100.0], "down_m": [0.0, 10.0]}
    page = events_html(events, {k: np.asarray(v) for k, v in cols.items()})
    assert page.count('class="transition"') == 2 and page.count('class="note"') == 1
    text = _visible_text(page)
    assert "2 phase transitions and 1 note." in text
    assert "40.8 s" in text and "4.1 m" in text  # 0.1 s and 0.1 m
    assert "40.800000000000004" not in text and "10.500000001" not in text


def test_mission_time_shows_predicted_against_actual():
    from netpen.report.html import mission_time_html, timeline_figure

    metrics = {
        "mission_time_s": 3100.0,
        "predicted_mission_time_s": 2900.0,
        "repredicted_mission_time_s": 3050.0,
        "mission_time_ratio": 1.52,
        "depth_bands_m": [3.0, 12.0],
        "band_time_s": [1500.0, 1400.0],
    }
    text = _visible_text(mission_time_html(metrics))
    assert "predicted when the first lap began 2900 s actual / predicted 1.07" in " ".join(text.split())
    assert "re-predicted after the first lap 3050 s actual / predicted 1.02" in " ".join(text.split())
    assert "mission time / (along-net distance / U_d) 1.52" in " ".join(text.split())
    cols = {"t_s": np.linspace(0.0, 3100.0, 50), "down_m": np.full(50, 3.0), "phase": ["follow"] * 50}
    # without the events, the two predictions the metrics keep
    names = [tr.name for tr in timeline_figure(cols, [3.0, 12.0], (), metrics).data]
    assert {"predicted end, when the first lap began", "re-predicted end, after each lap",
            "actual end: 3100 s"} <= set(names)  # fmt: skip
    # without mission timing: neither the marks nor the rows
    plain = {k: metrics[k] for k in ("mission_time_s", "depth_bands_m", "band_time_s")}
    assert "predicted" not in mission_time_html(plain)
    assert not any("end" in (tr.name or "") for tr in timeline_figure(cols, [3.0, 12.0], (), plain).data)


# an inspection's prediction events, as the mission supervisor words them (brain/mission_events.py)
PREDICTION_TEXTS = [
    "53.9 s (follow continues): mission predicted: 2959 s (571 s a lap, 0.25 m/s)",
    "668.0 s follow -> step_depth: lap done; to band 2 at 5.2 m",
    "668.0 s (step_depth continues): mission time re-predicted 3172 s (laps 1.07 x the prediction)",
    "1182.0 s (step_depth continues): mission time re-predicted 2922 s (laps 0.99 x the prediction)",
    "1704.2 s (step_depth continues): mission time re-predicted 2852 s (laps 0.96 x the prediction)",
    "2274.6 s (step_depth continues): mission time re-predicted 2878 s (laps 0.97 x the prediction)",
    "2756.4 s (ascend continues): mission time re-predicted 2804 s (laps 0.95 x the prediction)",
]


@pytest.mark.parametrize("source", ["events.jsonl", "metrics"])
def test_timeline_marks_every_reprediction(tmp_path, source):
    from netpen.brain.mission_events import EventCode
    from netpen.report.html import PREDICTION_STYLE, mission_predictions, timeline_figure

    metrics = {"mission_events": PREDICTION_TEXTS, "mission_time_s": 2828.0}
    if source == "events.jsonl":  # the typed events the runner writes, with their codes and values
        events = load_events(tmp_path, metrics)
        for e in events:
            if "predicted" in e["reason"]:
                repredicted = "re-predicted" in e["reason"]
                e["code"] = int(EventCode.MISSION_REPREDICTED if repredicted else EventCode.MISSION_PREDICTED)
                e["args"] = [float(e["reason"].split("predicted")[1].strip(": ").split(" s")[0]) + 0.4]
        (tmp_path / "events.jsonl").write_text("\n".join(json.dumps(e) for e in events))
    events = load_events(tmp_path, metrics)
    predictions = mission_predictions(events, metrics)
    assert [p["kind"] for p in predictions] == ["predicted"] + ["repredicted"] * 5
    assert [p["lap"] for p in predictions if p["kind"] == "repredicted"] == [1, 2, 3, 4, 5]
    shift = 0.4 if source == "events.jsonl" else 0.0
    assert [p["end_s"] for p in predictions] == pytest.approx(
        np.array([2959, 3172, 2922, 2852, 2878, 2804]) + shift
    )
    cols = {"t_s": np.linspace(0.0, 2828.0, 200), "down_m": np.full(200, 3.0), "phase": ["follow"] * 200}
    fig = timeline_figure(cols, [3.0], (), metrics, predictions)
    by_name = {tr.name: tr for tr in fig.data}
    marks = by_name[PREDICTION_STYLE["repredicted"][0]]
    assert len(marks.x) == 5  # every re-prediction, at the time it was made
    assert list(marks.x) == pytest.approx([668.0, 1182.0, 1704.2, 2274.6, 2756.4])
    assert len(by_name[PREDICTION_STYLE["predicted"][0]].x) == 1
    assert "actual end: 2828 s" in by_name


def test_predictions_are_not_also_notes_on_the_depth(tmp_path):
    from netpen.report.html import timeline_notes

    events = load_events(tmp_path, {"mission_events": PREDICTION_TEXTS})
    assert len(events) == 7
    assert timeline_notes(events) == []  # the one transition is no note; the rest are predictions
    note = {"t_s": 36.4, "from_phase": "search", "to_phase": "search", "reason": "water current"}
    assert timeline_notes([*events, note]) == [note]


@pytest.mark.skipif(CHROMIUM is None and not IN_CI, reason="no Chromium here (.ci/run installs it)")
@pytest.mark.parametrize("width", [1200, 1400])
def test_no_plot_label_is_cut_off(report, width):
    attrs = _body_attrs(_chromium_dom(report, width))
    assert attrs.get("data-rendered") == "1", attrs
    assert json.loads(attrs["data-clipped-text"]) == []


@pytest.mark.skipif(CHROMIUM is None and not IN_CI, reason="no Chromium here (.ci/run installs it)")
def test_the_cut_off_check_sees_a_label_past_the_edge(tmp_path):
    import plotly.graph_objects as go

    from netpen.report.html import FINISH_SCRIPT, STATUS_SCRIPT

    fig = go.Figure(go.Scatter(x=[0, 1], y=[0, 1]))
    fig.add_annotation(x=1.0, xref="paper", xanchor="left", xshift=400, y=0.5, text="past the edge",
                       showarrow=False)  # fmt: skip
    fig.update_layout(width=500, height=300)
    plot = fig.to_html(full_html=False, include_plotlyjs=True, div_id="p")
    page = tmp_path / "page.html"
    page.write_text(f"<html><head>{STATUS_SCRIPT}</head><body>{plot}{FINISH_SCRIPT}</body></html>")
    attrs = _body_attrs(_chromium_dom(page, 1000))
    assert json.loads(attrs["data-clipped-text"]) == ["p: past the edge"]


def test_scene_axes_have_titles_and_depth_reads_down(report):
    from netpen.report.html import scene_figure
    from netpen.sim.build import build_world

    world = build_world(SCENARIO)
    cols = netpen.sim.log.columns_of(netpen.sim.log.read_log(report.parent))
    g = world.dvl.geometry
    scene = scene_figure(cols, world.net, g.unit_beams_d(), g.p_dvl_b_m).layout.scene
    assert scene.xaxis.title.text == "east [m]" and scene.yaxis.title.text == "north [m]"
    assert scene.zaxis.title.text == "depth [m, down]"
    # z is up in the scene (the surface on top); its ticks read as depth, 0 at the surface
    assert list(scene.zaxis.tickvals) == [-float(x) for x in scene.zaxis.ticktext]
    assert scene.zaxis.ticktext[0] == "0" and all(float(x) >= 0 for x in scene.zaxis.ticktext)
    # the camera stands back far enough that the axis titles stay on the canvas, the colour bar
    # lies under the scene (beside it, it took the width the titles need) and the page keeps the
    # scene's box square (the scene fills a plot by its height; a fixed height in a narrow column
    # pushed the titles off the sides)
    eye = scene.camera.eye
    assert math.hypot(eye.x, eye.y, eye.z) > 2.4
    fig = scene_figure(cols, world.net, g.unit_beams_d(), g.p_dvl_b_m)
    trajectory = next(tr for tr in fig.data if (tr.name or "").startswith("trajectory"))
    assert trajectory.line.colorbar.orientation == "h" and fig.layout.height is None
    assert re.search(r"#scene3d \{ aspect-ratio: 1 / 1;", report.read_text())
