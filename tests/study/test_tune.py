"""Tuning: the study runs, its best snippet reproduces its best objective, and bad input is named."""

import tomllib

import pytest

from netpen.scenario import ScenarioError
from netpen.study.tune import evaluate_params, load_tune, run_tuning

TUNE = """scenarios = ["default"]
trials = 6
seed = 3
[set]
duration_s = 60.0
"sim.engine" = "compiled"
"metrics.settle_s" = 20.0
[params]
"control.gains.sway.kp" = { low = 20.0, high = 400.0, log = true }
"guidance.lookahead_m" = { low = 0.5, high = 3.0 }
[objective]
crosstrack_true_rms_m = 1.0
mean_abs_thrust_n = 0.001
"""


def _flatten(tree, prefix=""):
    for k, v in tree.items():
        if isinstance(v, dict):
            yield from _flatten(v, f"{prefix}{k}.")
        else:
            yield f"{prefix}{k}", v


def test_best_snippet_reproduces_the_best_objective(tmp_path):
    path = tmp_path / "tune.toml"
    path.write_text(TUNE)
    job = load_tune(path)
    best = run_tuning(job, tmp_path / "out", workers=2)
    lines = (tmp_path / "out" / "history.csv").read_text().strip().splitlines()
    assert len(lines) == 1 + 6
    snippet = dict(_flatten(tomllib.loads((tmp_path / "out" / "best.toml").read_text())))
    assert snippet == pytest.approx(best["best_params"])
    value, _ = evaluate_params([s.to_toml() for s in job.scenarios], snippet, job.spec.objective, 1e3)
    assert value == best["best_value"]  # deterministic: the snippet gives exactly that score
    objectives = [float(line.split(",")[1]) for line in lines[1:]]
    assert best["best_value"] == min(objectives)


@pytest.mark.parametrize(
    "old, new",
    [
        ('"guidance.lookahead_m" = { low = 0.5', '"guidance.lookahed_m" = { low = 0.5'),
        ("trials = 6", "trials = 0"),
        ("low = 20.0, high = 400.0", "low = 400.0, high = 20.0"),
    ],
)
def test_bad_tuning_files_name_the_field(tmp_path, old, new):
    path = tmp_path / "tune.toml"
    assert old in TUNE
    path.write_text(TUNE.replace(old, new))
    with pytest.raises(ScenarioError, match="lookahed|trials|sway.kp"):
        load_tune(path)
