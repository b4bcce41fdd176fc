"""Gain tuning with Optuna over a set of scenarios against a weighted objective.

A tuning file (TOML)::

    scenarios = ["default"]            # "default", "inspection" or scenario files
    trials = 40
    seed = 1                           # the sampler's seed: the same file, the same study
    workers = 0                        # parallel trials (0: every core)
    [set]                              # fixed changes to every scenario
    duration_s = 300.0
    "sim.engine" = "compiled"
    [params]                           # the search space, by dotted path
    "control.gains.heading.kp" = { low = 10.0, high = 200.0, log = true }
    "guidance.lookahead_m" = { low = 0.5, high = 3.0 }
    [objective]                        # minimise the sum of weight x metric (averaged over scenarios)
    crosstrack_true_rms_m = 1.0
    mean_abs_thrust_n = 0.001

A run that collides, or whose metric is not finite, scores ``failure_penalty``.
Trials run in parallel in batches of ``workers`` (ask, evaluate in processes, tell).
Writes ``best.toml`` (the best parameters as a scenario snippet), ``history.csv`` (every
trial: parameters, objective, metrics) and ``history.png``.
"""

from __future__ import annotations

import math
import os
import tomllib
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import tomli_w
from pydantic import ConfigDict, Field, ValidationError

from netpen.scenario import Scenario, ScenarioError, _Model, scenario_from_dict


class ParamSpec(_Model):
    model_config = ConfigDict(extra="forbid", strict=False, frozen=True)
    low: float
    high: float
    log: bool = False


class TuneSpec(_Model):
    model_config = ConfigDict(extra="forbid", strict=False, frozen=True)
    scenarios: list[str] = Field(default_factory=lambda: ["default"], min_length=1)
    trials: int = Field(30, ge=1)
    seed: int = 1
    workers: int = Field(0, ge=0)
    set: dict[str, Any] = {}
    params: dict[str, ParamSpec] = Field(min_length=1)
    objective: dict[str, float] = Field(min_length=1)
    failure_penalty: float = 1.0e3


@dataclass(frozen=True)
class TuneJob:
    spec: TuneSpec
    scenarios: list[Scenario]  # with ``set`` applied


def load_tune(path: str | Path) -> TuneJob:
    from netpen.study.campaign import base_scenario

    p = Path(path)
    if not p.is_file():
        raise ScenarioError(f"{p}: file not found")
    try:
        spec = TuneSpec.model_validate(tomllib.loads(p.read_text()))
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{p}: invalid TOML: {exc}") from None
    except ValidationError as exc:
        err = exc.errors()[0]
        raise ScenarioError(f"{p.name}: {'.'.join(str(x) for x in err['loc'])}: {err['msg']}") from None
    for name, ps in spec.params.items():
        if not ps.low < ps.high or (ps.log and ps.low <= 0):
            raise ScenarioError(f"{p.name}: params.{name}: needs low < high (and low > 0 with log)")
    scenarios = [base_scenario(name, p.parent).with_changes(**spec.set) for name in spec.scenarios]
    for s in scenarios:  # a bad path or value is reported before any trial runs
        try:
            s.with_changes(**{k: ps.low for k, ps in spec.params.items()})
        except ScenarioError as exc:
            raise ScenarioError(f"{p.name}: params: {exc}") from None
    return TuneJob(spec, scenarios)


def score(metrics: dict, objective: dict[str, float], penalty: float) -> float:
    if metrics.get("collided"):
        return penalty
    total = 0.0
    for name, weight in objective.items():
        value = metrics.get(name, math.nan)
        if not isinstance(value, int | float) or not math.isfinite(value):
            return penalty
        total += weight * float(value)
    return total


def evaluate_params(scenario_tomls: list[str], params: dict[str, float], objective: dict[str, float],
                    penalty: float) -> tuple[float, list[dict]]:  # fmt: skip
    """The objective of one parameter set (mean over scenarios) and each run's metrics."""
    os.environ.setdefault("NUMBA_NUM_THREADS", "1")
    from netpen.sim.runner import simulate

    scores, metrics = [], []
    for text in scenario_tomls:
        s = scenario_from_dict(tomllib.loads(text)).with_changes(**params)
        m = simulate(s).metrics
        scores.append(score(m, objective, penalty))
        metrics.append({k: m[k] for k in objective if k in m} | {"collided": m["collided"]})
    return sum(scores) / len(scores), metrics


def best_snippet(params: dict[str, float]) -> str:
    """The parameters as nested TOML tables (paste into a scenario)."""
    tree: dict = {}
    for path, value in params.items():
        node = tree
        *parents, leaf = path.split(".")
        for part in parents:
            node = node.setdefault(part, {})
        node[leaf] = value
    return tomli_w.dumps(tree)


def run_tuning(job: TuneJob, out_dir: str | Path, workers: int | None = None, progress=None) -> dict:
    """Run the study; returns {"best_value", "best_params", "trials"}."""
    import multiprocessing as mp

    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    spec = job.spec
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    tomls = [s.to_toml() for s in job.scenarios]
    sampler = optuna.samplers.TPESampler(seed=spec.seed, n_startup_trials=min(10, spec.trials))
    study = optuna.create_study(direction="minimize", sampler=sampler)
    dists = {
        k: optuna.distributions.FloatDistribution(p.low, p.high, log=p.log) for k, p in spec.params.items()
    }
    n_workers = workers if workers is not None else spec.workers
    n_workers = n_workers or os.cpu_count() or 1
    history: list[dict] = []
    with ProcessPoolExecutor(max_workers=n_workers, mp_context=mp.get_context("spawn")) as pool:
        done = 0
        while done < spec.trials:
            batch = [study.ask(dists) for _ in range(min(n_workers, spec.trials - done))]
            futures = [
                pool.submit(evaluate_params, tomls, t.params, spec.objective, spec.failure_penalty)
                for t in batch
            ]
            for trial, fut in zip(batch, futures, strict=True):
                value, metrics = fut.result()
                study.tell(trial, value)
                row = {"trial": trial.number, "objective": value, **trial.params}
                for i, m in enumerate(metrics):
                    row.update({f"s{i}.{k}": v for k, v in m.items()})
                history.append(row)
            done += len(batch)
            if progress is not None:
                progress(done, spec.trials)
    best = {"best_value": study.best_value, "best_params": study.best_params, "trials": len(history)}
    header = (
        f"# netpen tune: best of {len(history)} trials, objective {study.best_value:.6g}\n"
        f"# objective = {' + '.join(f'{w:g} x {k}' for k, w in spec.objective.items())}\n"
    )
    (out / "best.toml").write_text(header + best_snippet(study.best_params))
    _write_history(history, out)
    return best


def _write_history(history: list[dict], out: Path) -> None:
    import csv

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    keys = list(dict.fromkeys(k for row in history for k in row))
    with open(out / "history.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=keys)
        w.writeheader()
        w.writerows(history)
    values = [r["objective"] for r in history]
    best = [min(values[: i + 1]) for i in range(len(values))]
    fig, ax = plt.subplots(figsize=(7, 3.5))
    ax.plot(range(len(values)), values, "o", ms=4, alpha=0.6, label="trial")
    ax.plot(range(len(values)), best, "-", lw=2, label="best so far")
    ax.set_xlabel("trial")
    ax.set_ylabel("objective (lower is better)")
    ax.set_yscale("log" if min(values) > 0 and max(values) / max(min(values), 1e-12) > 50 else "linear")
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / "history.png", dpi=110)
    plt.close(fig)
