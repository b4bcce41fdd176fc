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
Trials run in parallel in batches of ``workers`` (ask, evaluate on the executor of
:mod:`netpen.study.executor`, tell in the order asked): the process pool by default, or
Dask or Ray (``engine``/``address``, ``netpen tune --engine``), the same study on each.
Writes ``best.toml`` (the best parameters as a scenario snippet), ``history.csv`` (every
trial: parameters, objective, metrics) and ``history.png``.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import tomli_w
from pydantic import ConfigDict, Field, ValidationError

from netpen.scenario import Scenario, ScenarioError, _Model, scenario_from_dict
from netpen.study.executor import make_executor


class ParamSpec(_Model):
    """The search range of one parameter (``[params]``), in that field's own unit.

    Parameters
    ----------
    low, high : float
        The range (``low < high``).
    log : bool
        Search on a log scale (then ``low > 0``).
    """

    model_config = ConfigDict(extra="forbid", strict=False, frozen=True)
    low: float
    high: float
    log: bool = False


class TuneSpec(_Model):
    """A tuning file, validated (the module docstring shows the format).

    Parameters
    ----------
    scenarios : list of str
        ``"default"``, ``"inspection"`` or scenario files (relative to the tuning file).
    trials : int
        Trials in the study (>= 1).
    seed : int
        The TPE sampler's seed.
    workers : int
        Parallel trials per batch (``0``: every core).
    set : dict of str to object
        Fixed changes to every scenario, dotted path to value.
    params : dict of str to ParamSpec
        The search space, dotted path to range.
    objective : dict of str to float
        Metric name to weight; the objective is the weighted sum (lower is better),
        averaged over the scenarios.
    failure_penalty : float
        The score of a run that collides or has a non-finite metric.
    """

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
    """A tuning study, loaded.

    Parameters
    ----------
    spec : TuneSpec
        The file, validated.
    scenarios : list of Scenario
        The scenarios each trial runs, with ``set`` applied.
    """

    spec: TuneSpec
    scenarios: list[Scenario]  # with ``set`` applied


def load_tune(path: str | Path) -> TuneJob:
    """Read and validate a tuning file.

    Parameters
    ----------
    path : str or Path
        The tuning TOML.

    Returns
    -------
    TuneJob
        The study; every scenario accepts every parameter before any trial runs.

    Raises
    ------
    ScenarioError
        A missing file, invalid TOML, a bad field or range, or a parameter path the
        scenarios reject (named in one line).
    """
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
    """The objective of one run.

    Parameters
    ----------
    metrics : dict
        The run's metrics (docs/outputs.md).
    objective : dict of str to float
        Metric name to weight.
    penalty : float
        The score of a run that collided or has a missing or non-finite metric.

    Returns
    -------
    float
        ``sum(weight * metric)``, or ``penalty``.
    """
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
    """Evaluate one parameter set on every scenario (in a worker).

    Parameters
    ----------
    scenario_tomls : list of str
        The scenarios as TOML text (:meth:`Scenario.to_toml`).
    params : dict of str to float
        Dotted path to value, applied to each scenario.
    objective : dict of str to float
        Metric name to weight.
    penalty : float
        The score of a failed run (:func:`score`).

    Returns
    -------
    value : float
        The objective, the mean of :func:`score` over the scenarios.
    metrics : list of dict
        Per scenario, the objective's metrics and ``collided``.
    """
    from netpen.sim.runner import simulate

    scores, metrics = [], []
    for text in scenario_tomls:
        s = scenario_from_dict(tomllib.loads(text)).with_changes(**params)
        m = simulate(s).metrics
        scores.append(score(m, objective, penalty))
        metrics.append({k: m[k] for k in objective if k in m} | {"collided": m["collided"]})
    return sum(scores) / len(scores), metrics


def best_snippet(params: dict[str, float]) -> str:
    """The parameters as nested TOML tables, to paste into a scenario.

    Parameters
    ----------
    params : dict of str to float
        Dotted path to value.

    Returns
    -------
    str
        TOML text (floats written exactly).
    """
    tree: dict = {}
    for path, value in params.items():
        node = tree
        *parents, leaf = path.split(".")
        for part in parents:
            node = node.setdefault(part, {})
        node[leaf] = value
    return tomli_w.dumps(tree)


def run_tuning(
    job: TuneJob,
    out_dir: str | Path,
    workers: int | None = None,
    progress: Callable[[int, int], None] | None = None,
    engine: str = "process",
    address: str = "",
) -> dict:
    """Run the study and write its results.

    Parameters
    ----------
    job : TuneJob
        The study (:func:`load_tune`).
    out_dir : str or Path
        Output folder (created).
    workers : int or None, optional
        Parallel trials per batch (``0``: every core; with a joined cluster, its
        cores); ``None``: the file's ``workers``.
    progress : callable, optional
        ``progress(done, total)`` after each batch of trials.
    engine : {"process", "dask", "ray"}, optional
        Where the trials run (:func:`netpen.study.executor.make_executor`). The same
        file and batch size give the same study on every engine.
    address : str, optional
        A Dask scheduler or Ray cluster to join; empty: a local one.

    Returns
    -------
    dict
        ``best_value`` (float, the lowest objective), ``best_params`` (dotted path to
        value) and ``trials`` (int).

    Raises
    ------
    EngineError
        An unknown engine, or its package is not installed.

    Notes
    -----
    Writes ``best.toml`` (the best parameters as a scenario snippet), ``history.csv``
    (every trial: parameters, objective, metrics) and ``history.png``.
    """
    from netpen._extras import require

    optuna = require("optuna", "gain tuning (netpen tune)", "tune")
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
    history: list[dict] = []
    with make_executor(engine, n_workers, address) as executor:
        batch_size = executor.slots
        done = 0
        while done < spec.trials:
            batch = [study.ask(dists) for _ in range(min(batch_size, spec.trials - done))]
            jobs = [(tomls, t.params, spec.objective, spec.failure_penalty) for t in batch]
            # told in the order asked, whichever finishes first: the same file, the same study
            for trial, (value, metrics) in zip(batch, executor.map(evaluate_params, jobs), strict=True):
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
