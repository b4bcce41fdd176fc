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
from netpen.report.chromium import HEADLESS_FLAGS, chromium_executable
from netpen.report.html import events_html, load_events, metrics_table_html, verdict_html
from netpen.sim.metric_info import METRICS, format_value, limit_text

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


def _chromium_dom(report) -> str:
    with tempfile.TemporaryDirectory() as profile:
        return subprocess.run(
            [
                CHROMIUM,
                *HEADLESS_FLAGS,
                f"--user-data-dir={profile}",
                "--virtual-time-budget=20000",
                "--dump-dom",
                report.as_uri(),
            ],
            capture_output=True,
            text=True,
            timeout=180,
        ).stdout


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
    body = re.search(r"<body([^>]*)>", dom)
    assert body, dom[:500]
    attrs = dict(re.findall(r'([\w-]+)="([^"]*)"', body.group(1).replace("&quot;", '"')))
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
    names = [tr.name for tr in timeline_figure(cols, [3.0, 12.0], (), metrics).data]
    assert {"predicted end (first lap): 2900 s", "re-predicted end (after lap 1): 3050 s",
            "actual end: 3100 s"} <= set(names)  # fmt: skip
    # without mission timing: neither the lines nor the rows
    plain = {k: metrics[k] for k in ("mission_time_s", "depth_bands_m", "band_time_s")}
    assert "predicted" not in mission_time_html(plain)
    assert not any("end" in (tr.name or "") for tr in timeline_figure(cols, [3.0, 12.0], (), plain).data)
