"""Every run ends with a verdict, and NaN never passes for a result."""

import json
import math
import re

import pytest
from typer.testing import CliRunner

import netpen
from netpen.cli import app
from netpen.metric_info import METRICS, format_value

runner = CliRunner()


def test_a_good_run_is_ok():
    m = netpen.simulate(netpen.default_scenario().with_changes(duration_s=120.0)).metrics
    assert m["verdict_status"] == "ok" and m["verdict_reasons"] == []
    assert m["verdict"].startswith("OK: followed the net for")


def test_too_short_to_score():
    m = netpen.simulate(netpen.default_scenario().with_changes(duration_s=30.0)).metrics
    assert math.isnan(m["crosstrack_true_max_abs_m"])  # nothing after settle_s ...
    assert m["verdict_status"] == "not scored"  # ... and the verdict says why
    assert "too short to score: ran 30 s, scoring starts at metrics.settle_s = 60 s" in m["verdict"]


def test_a_blind_dvl_is_named_as_the_reason_the_net_was_lost():
    # the search brings the vehicle close enough to see the net; at the 3 m standoff it cannot
    s = netpen.default_scenario().with_changes(**{"duration_s": 90.0, "dvl.max_range_m": 2.0})
    m = netpen.simulate(s).metrics
    assert m["verdict_status"] == "failed"
    assert m["following_fraction"] < 0.9
    assert "the net was lost: followed" in m["verdict"]
    assert "dvl.max_range_m: 2 m is shorter than the beams' slant range at the 3 m standoff" in m["verdict"]


def test_a_dvl_dead_from_the_start_never_sees_the_net():
    s = netpen.default_scenario().with_changes(**{"duration_s": 90.0, "faults.dvl_blackout_s": [0.0, 90.0]})
    m = netpen.simulate(s).metrics
    assert m["verdict_status"] == "failed"
    assert "the net was never seen: no DVL ping had three valid beams" in m["verdict"]
    # the heading error that would look perfect (no reference, no error) is not a result
    assert format_value("distance_error_rms_m", m["distance_error_rms_m"]) == "n/a"


def test_sustained_saturation_is_a_warning():
    # a current across the wall toward it, near the vehicle's reverse-thrust limit
    s = netpen.default_scenario().with_changes(
        duration_s=240.0,
        **{"current.speed_mps": 0.45, "current.toward_deg": 180.0, "metrics.settle_s": 30.0},
    )
    m = netpen.simulate(s).metrics
    assert m["thrust_saturation_fraction"] > 0.5
    assert f"thrusters saturated {m['thrust_saturation_fraction']:.0%} of the time" in m["verdict"]


def test_the_summary_prints_no_nan_and_ends_with_the_verdict(tmp_path):
    out = tmp_path / "o"
    result = runner.invoke(app, ["run", "--duration-s", "30", "--no-figures", "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert not re.search(r"\bnan\b", result.output.lower())
    saved = json.loads((out / "metrics.json").read_text())
    assert saved["verdict"] in " ".join(result.output.split())


def test_every_metric_described_is_computed():
    m = netpen.simulate(netpen.default_scenario().with_changes(duration_s=70.0)).metrics
    inspection_only = {
        "mission_outcome",
        "abort_reason",
        "bands_completed",
        "mission_time_s",
        "coverage_fraction",
        "mission_time_ratio",
    }
    # [mission] plan = "predict" or "fastest" only (tests/brain/test_mission_timing.py)
    inspection_only |= {"predicted_mission_time_s", "repredicted_mission_time_s"}
    # findings_* need camera images and shape_* the payload's net shape (an inspection with
    # [net.damage] / [payload]): tests/sim/test_inspection_findings.py computes those
    payload_only = {info.key for info in METRICS if info.key.startswith(("findings_", "shape_"))}
    assert len(payload_only) == 11  # with the reaction's three findings_looks* keys
    missing = {info.key for info in METRICS} - set(m) - inspection_only - payload_only
    assert not missing


@pytest.mark.parametrize("value", [float("nan"), float("inf"), None, ""])
def test_format_value_never_prints_a_non_number(value):
    assert format_value("crosstrack_true_rms_m", value) == "n/a"
