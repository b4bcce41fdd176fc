"""The safety study's analysis on a tiny synthetic campaign table."""

import csv
import json
import math

import numpy as np
import pytest

from netpen.operator_limits import holding_capability
from netpen.scenario import default_inspection_scenario
from netpen.study.campaign import run_id_of, write_row
from netpen.study.safety import (
    BEGIN,
    END,
    capability_mps,
    controller_label,
    fault_label,
    load_cost,
    load_study,
    main,
    markdown,
    worst_within,
    write_docs,
)

PID = {"heading": "pid", "depth": "pid", "surge": "pid", "sway": "pid"}
CONTACT = {"t_s": 80.0, "surface": "side wall", "clearance_m": 0.31, "passed_through_s": None,
           "approach_speed_mps": 0.3, "duration_s": 2.0, "peak_force_n": 400.0, "max_penetration_m": 0.02,
           "place_ned_m": [0.0, -24.9, 3.6], "phase": "search"}  # fmt: skip


def _row(changes: dict, closest: float, contacts: list, verdict: str = "OK", left: float = math.nan) -> dict:
    row = {
        "run_id": run_id_of(changes),
        **{f"param.{k}": (v if v != {} else None) for k, v in changes.items()},
    }
    return row | {
        "min_clearance_m": closest,
        "collided": bool(contacts),
        "contacts": json.dumps(contacts),
        "safety_active_fraction": 0.1,
        "current_beyond_s": math.nan,
        "left_net_s": left,
        "along_net_distance_m": 50.0,
        "verdict": verdict,
        "verdict_status": "ok",
        "status": "ok",
        "error": "",
        "run_wall_time_s": 1.0,
    }


@pytest.fixture
def sweep(tmp_path):
    """Four runs: within and calm; within with a contact; beyond by a current step that named the
    current and left before its contact; and beyond only for the true vehicle (30 % more damping)."""
    base = default_inspection_scenario().with_changes(**{"mission.plan": "fixed"})
    (tmp_path / "base_scenario.toml").write_text(base.to_toml())
    named = "FAILED: current 0.70 m/s toward 090 deg beyond the vehicle's 0.45 m/s: left the net at 310.0 s"
    step = {"current_step_at_s": 300.0}
    runs = [
        ({"control": PID, "faults": {}, "current.speed_mps": 0.2, "seed": 1}, 2.5, []),
        ({"control": PID, "faults": {"dvl_frozen_from_s": 300.0}, "current.speed_mps": 0.3, "seed": 1}, 0.31,
         [CONTACT]),
        ({"control": PID, "faults": step, "current.speed_mps": 0.1, "faults.current_step_speed_mps": 0.7,
          "seed": 1}, 0.31, [CONTACT | {"t_s": 320.0}], named, 310.0),
        ({"control": PID, "faults": {}, "current.speed_mps": 0.46, "world.vehicle_error.damping": 1.3,
          "seed": 1}, 1.9, []),
    ]  # fmt: skip
    for changes, closest, contacts, *rest in runs:
        write_row(tmp_path, _row(changes, closest, contacts, *rest))
    return tmp_path


def test_the_capability_at_the_bow_is_the_stated_one():
    v = default_inspection_scenario().brain_vehicle_config()
    force, held = capability_mps(v)
    cap = holding_capability(v)
    assert held == pytest.approx(cap.onto_net_mps) and force == pytest.approx(cap.astern_n)
    assert capability_mps(v, 10.0)[1] < held  # off the normal the astern thrust holds less


def test_labels():
    assert controller_label({"heading": "smc", "depth": "sta", "surge": "sta", "sway": "sta"}) == (
        "heading SMC, depth/surge/sway STA"
    )
    assert controller_label(PID) == "all PID"
    assert fault_label({}) == "none" and fault_label({"thruster_failed": 1}) == "thruster loss"


def test_runs_are_classed_by_both_capabilities(sweep):
    s = load_study(sweep)
    assert s.capability.nominal_mps == pytest.approx(0.4994, abs=1e-3)
    by_current = {round(r.current_mps, 2): r for r in s.runs}
    assert sorted(by_current) == [0.2, 0.3, 0.46, 0.7]  # the step's speed counts
    assert by_current[0.7].fault == "current step" and not by_current[0.7].within_nominal
    assert by_current[0.7].named_current and by_current[0.7].left_before_contact
    damped = by_current[0.46]
    assert damped.within_nominal and not damped.within_true and damped.true_mps < 0.46
    assert by_current[0.3].fault == "frozen DVL" and by_current[0.3].contacts
    assert [r.run_id for r in worst_within(s)][0] == by_current[0.3].run_id


def test_the_scenario_of_a_run_is_the_one_it_flew(sweep):
    s = load_study(sweep)
    run = next(r for r in s.runs if r.fault == "current step")
    scenario = s.scenario_of(run)
    assert scenario.faults.current_step_at_s == 300.0 and scenario.faults.current_step_speed_mps == 0.7
    assert scenario.current.speed_mps == 0.1 and scenario.mission.plan == "fixed"


def test_the_report_the_csv_the_scenarios_and_the_docs(sweep, tmp_path):
    text = markdown(load_study(sweep))
    assert "Within by the nominal capability: **3** runs, beyond: **1**" in text
    assert "by the true vehicle: within **2**, beyond **2**" in text
    page = tmp_path / "page.md"
    page.write_text(f"# Study\n\nhand-written\n\n{BEGIN}\nold\n{END}\n\nmore\n")
    assert main([str(sweep), "--docs", str(page)]) == 0
    written = page.read_text()
    assert "hand-written" in written and "more" in written and "\nold\n" not in written
    assert "Within by the nominal capability" in written
    with (sweep / "safety.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 4 and {r["within_nominal"] for r in rows} == {"True", "False"}
    scenarios = sorted((sweep / "scenarios").glob("*.toml"))
    assert scenarios and "changes read back differ" not in scenarios[0].read_text()
    write_docs("new\n", page)
    assert page.read_text().count(BEGIN) == 1


def test_the_cost_pairs_the_floor_on_and_off(tmp_path):
    for on, along in ((True, 40.0), (False, 50.0)):
        changes = {"task": "net_following", "safety.enabled": on, "current.speed_mps": 0.2, "seed": 1}
        write_row(tmp_path, _row(changes, 2.0, []) | {"along_net_distance_m": along})
    cost = load_cost(tmp_path)
    assert cost.pairs == 1 and cost.rows[0][3] == "0.800"


def test_a_folder_without_results_is_exit_2(tmp_path):
    assert main([str(tmp_path)]) == 2


def test_the_floor_metrics_and_the_approach_speed():
    from netpen.sim.metrics import safety_metrics
    from netpen.world.clearance import Clearance, contact_events

    t = np.arange(0.0, 10.0, 0.1)
    nan = np.full(t.size, np.nan)
    cols = {
        "t_s": t,
        "safety_active": np.where(t >= 8.0, 1.0, np.where(t >= 4.0, 0.0, nan)),
        "safety_onto_net_mps": np.where(t >= 5.0, 0.6, 0.2),
        "safety_limit_mps": np.full(t.size, 0.45),
        "phase": np.where(t >= 6.0, "abort", "follow").astype(object),
    }
    m = safety_metrics(cols, 5.0)
    assert m["safety_active_fraction"] == pytest.approx(0.2)
    assert m["current_beyond_s"] == pytest.approx(5.0) and m["left_net_s"] == pytest.approx(6.0)
    closing = Clearance(np.maximum(2.0 - 0.25 * t, 0.3), np.zeros(t.size, int), ("side wall",))
    (c,) = contact_events(t, closing, 0.45)
    assert c["approach_speed_mps"] == pytest.approx(0.25, abs=1e-6)
