"""report.html opens in headless Chromium without script errors and with a 3-D scene."""

import json
import os
import re
import shutil
import subprocess
import tempfile

import pytest

import netpen

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser") or shutil.which("google-chrome")
IN_CI = os.environ.get("CI", "").lower() in ("1", "true", "yes")


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    s = netpen.default_scenario().with_changes(duration_s=40.0, **{"metrics.settle_s": 0.0})
    netpen.simulate(s, out, figures=True)
    return out / "report.html"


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
    with tempfile.TemporaryDirectory() as profile:
        dom = subprocess.run(
            [
                CHROMIUM,
                "--headless",
                "--no-sandbox",
                "--disable-gpu",
                "--use-angle=swiftshader",
                "--enable-unsafe-swiftshader",
                "--disable-quic",
                "--no-first-run",
                "--disable-background-networking",
                "--disable-component-update",
                "--disable-sync",
                f"--user-data-dir={profile}",
                "--virtual-time-budget=20000",
                "--dump-dom",
                report.as_uri(),
            ],
            capture_output=True,
            text=True,
            timeout=180,
        ).stdout
    body = re.search(r"<body([^>]*)>", dom)
    assert body, dom[:500]
    attrs = dict(re.findall(r'([\w-]+)="([^"]*)"', body.group(1).replace("&quot;", '"')))
    assert attrs.get("data-rendered") == "1", attrs
    assert json.loads(attrs["data-errors"]) == []
    assert int(attrs["data-scene-points"]) > 100  # net, trajectory and hits are there
    assert int(attrs["data-scene-canvases"]) >= 1  # WebGL drew the scene
