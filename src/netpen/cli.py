"""The ``netpen`` command line.

    netpen run [SCENARIO.toml] --out DIR     run a scenario (built-in default without a file)
    netpen inspect [SCENARIO.toml] --out DIR an unattended inspection mission (built-in default)
    netpen reproduce --out DIR               the thesis's chapter 10
    netpen check SCENARIO.toml [--force]     validate a scenario without running it
    netpen sweep CAMPAIGN.toml --out DIR     a campaign over a grid/random draws/seeds
    netpen tune TUNE.toml --out DIR          search gains with Optuna
    netpen envelope [SCENARIO.toml] --out DIR  the operability envelope (polar plot)
    netpen sil [SCENARIO.toml] --rate 4        the world served as an A50/DVL1000 and an ArduSub vehicle
    netpen live [SCENARIO.toml] --dvl URL --vehicle URL   the brain against real (or sil) devices
    netpen replay RECORDING                    re-fly a live recording through the brain
    netpen detect IMAGES... --out DIR          holes in net images (annotated images, findings.csv)
    netpen export RUN --format mcap            a run as MCAP for Foxglove

Bad input gets one line on stderr naming the field, and exit code 2; so does a command (or a
scenario) that needs an optional extra which is not installed, naming the extra, and a current
beyond the vehicle's holding capability for ``check`` (and ``live``) without ``--force``
(:func:`netpen.operator_limits.current_check`; ``run`` and ``inspect`` warn: studies beyond
the vehicle are meant to run). ``netpen sweep``
exits 1 when a run of the campaign failed. SIGINT/SIGTERM during ``run``/``inspect`` stop the run
cleanly (a readable log.parquet, metrics.json marked interrupted) and exit 130/143.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn
from rich.table import Table
from typer.core import TyperGroup

from netpen._extras import MissingExtraError, missing_extra_message, require
from netpen.scenario import Scenario, ScenarioError, default_scenario, load_scenario
from netpen.sim.stop import RunInterrupted, StopRequest, stop_on_signals

console = Console()
err_console = Console(stderr=True, highlight=False, soft_wrap=True)

EXIT_BAD_INPUT = 2
EXIT_RUNS_FAILED = 1  # netpen sweep: the campaign ran, and some of its runs failed


def _fail(message: str) -> None:
    err_console.print(f"error: {message}", markup=False)
    raise typer.Exit(EXIT_BAD_INPUT)


class _Commands(TyperGroup):
    """The command group: an optional extra missing anywhere below a command becomes its one line
    and exit 2 (one place for every command, the ones registered from other modules too); the
    device commands load when asked for (:data:`_DEVICE_COMMANDS`)."""

    def list_commands(self, ctx):
        names = [n for n in super().list_commands(ctx) if n not in _DEVICE_COMMANDS]
        at = names.index("export") if "export" in names else len(names)
        return names[:at] + list(_DEVICE_COMMANDS) + names[at:]

    def get_command(self, ctx, name):
        if name in _DEVICE_COMMANDS and name not in self.commands:
            self.commands[name] = _device_command(name)
        return super().get_command(ctx, name)

    def invoke(self, ctx):
        try:
            return super().invoke(ctx)
        except MissingExtraError as exc:
            _fail(str(exc))


app = typer.Typer(
    cls=_Commands,
    add_completion=False,
    no_args_is_help=True,
    help="netpen: autonomous DVL net-pen following for ROVs, and its simulator.",
)


def _load(path: Path | None) -> Scenario:
    try:
        return load_scenario(path) if path is not None else default_scenario()
    except ScenarioError as exc:
        _fail(str(exc))


def _mesh_warnings(s: Scenario) -> list[str]:
    """A mesh net's file read and checked now (one line and exit 2 for a file that cannot be a
    net, before anything runs); its warnings (a closed mesh, gaps, upside down) returned."""
    if s.net.kind != "mesh":
        return []
    from netpen.world.mesh_net import MeshFileError, read_mesh_file

    try:
        return list(read_mesh_file(s.net.path, s.net.scale, s.net.z_up, s.net.offset_ned_m).warnings)
    except MeshFileError as exc:
        _fail(f"net.path: {exc}")


# what the end-of-run table shows (labels, units and limits: netpen/metric_info.py)
SUMMARY_KEYS = (
    "crosstrack_true_max_abs_m",
    "crosstrack_true_rms_m",
    "distance_error_rms_m",
    "heading_error_commanded_rms_deg",
    "heading_offset_commanded_deg",
    "heading_error_rms_deg",
    "speed_error_rms_mps",
    "min_clearance_m",
    "closest_surface",
    "min_true_distance_m",
    "collided",
    "along_net_distance_m",
    "laps",
    "mean_abs_thrust_n",
    "thrust_saturation_fraction",
    "realtime_factor",
)
INSPECTION_KEYS = (
    "mission_outcome",
    "abort_reason",
    "mission_time_s",
    "predicted_mission_time_s",
    "repredicted_mission_time_s",
    "mission_time_ratio",
    "bands_completed",
    "coverage_fraction",
    "raw_fit_distance_error_rms_m",
)


OutOption = Annotated[Path | None, typer.Option("--out", "-o", help="Output folder [runs/<name>].")]
SeedOption = Annotated[int | None, typer.Option(help="Override the scenario's seed.")]
DurationOption = Annotated[float | None, typer.Option("--duration-s", help="Override duration_s.")]
FiguresOption = Annotated[bool, typer.Option("--figures/--no-figures", help="Write figures and report.html.")]


@app.command()
def run(
    scenario: Annotated[
        Path | None, typer.Argument(help="Scenario TOML; the built-in default if omitted.")
    ] = None,
    out: OutOption = None,
    seed: SeedOption = None,
    duration_s: DurationOption = None,
    figures: FiguresOption = True,
    engine: Annotated[
        str | None,
        typer.Option(help="python (every feature) or compiled (following, missions; same result, faster)."),
    ] = None,
) -> None:
    """Run a scenario; writes log.parquet, metrics.json, scenario.toml, figures and report.html."""
    with stop_on_signals() as stop:  # from the start: a signal while loading is noted too
        s = _load(scenario)
        if engine is not None and engine not in ("python", "compiled"):
            _fail(f"--engine: {engine!r} is not python or compiled")
        _run(s, out, seed, duration_s, figures, SUMMARY_KEYS, engine, stop)


@app.command()
def inspect(
    scenario: Annotated[
        Path | None, typer.Argument(help="Inspection TOML; the built-in default if omitted.")
    ] = None,
    out: OutOption = None,
    seed: SeedOption = None,
    duration_s: DurationOption = None,
    figures: FiguresOption = True,
    engine: Annotated[
        str | None, typer.Option(help="python (every feature) or compiled (same result, faster).")
    ] = None,
) -> None:
    """Inspect a whole net pen unattended: every depth band, all the way round; report.html at the end."""
    from netpen.scenario import default_inspection_scenario

    with stop_on_signals() as stop:  # from the start: a signal while loading is noted too
        s = _load(scenario) if scenario is not None else default_inspection_scenario()
        if s.task != "inspection":
            _fail(
                f'{scenario}: task: netpen inspect needs task = "inspection" (got {s.task!r}); use netpen run'
            )
        if engine is not None and engine not in ("python", "compiled"):
            _fail(f"--engine: {engine!r} is not python or compiled")
        _run(s, out, seed, duration_s, figures, INSPECTION_KEYS + SUMMARY_KEYS, engine, stop)


def _interrupted(exc: RunInterrupted, out_dir: Path) -> None:
    """One line for a run stopped by a signal (where its log is), and the signal's exit code."""
    why = f"interrupted ({exc.signal_name})"
    if exc.stage == "starting":
        err_console.print(f"{why} before the run started: nothing simulated ({out_dir})", markup=False)
    elif exc.stage == "running":
        t_end = exc.result.metrics.get("sim_time_s", math.nan) if exc.result is not None else math.nan
        err_console.print(
            f"{why} at t = {t_end:.1f} s: the log so far is in {out_dir}/log.parquet, its metrics in "
            f"{out_dir}/metrics.json",
            markup=False,
        )
    else:
        err_console.print(
            f"{why} while writing the report: the run was complete, its log is in {out_dir}/log.parquet",
            markup=False,
        )
    raise typer.Exit(exc.exit_code)


def _run(
    s: Scenario,
    out: Path | None,
    seed,
    duration_s,
    figures: bool,
    keys,
    engine=None,
    stop: StopRequest | None = None,
) -> None:
    stop = stop if stop is not None else StopRequest()
    given = (("seed", seed), ("duration_s", duration_s), ("sim.engine", engine))
    changes = {k: v for k, v in given if v is not None}
    if engine == "compiled" and s.mission.plan != "fixed":
        # mission timing is python-only; "predict" is an observer (the same trajectory as "fixed"),
        # "fastest" may choose another band order or direction than the planned ones "fixed" flies
        changes["mission.plan"] = "fixed"
        same = (
            "the same mission"
            if s.mission.plan == "predict"
            else "the planned band order and direction (what 'fastest' keeps from the surface in a uniform "
            "current)"
        )
        err_console.print(
            f'note: mission.plan "{s.mission.plan}" needs the python engine: the compiled engine flies '
            f'{same} with "fixed", without the predicted mission time',
            markup=False,
        )
    if changes:
        try:
            s = s.with_changes(**changes)
        except ScenarioError as exc:
            _fail(str(exc).replace("<with_changes>", "command line"))
    out_dir = out if out is not None else Path("runs") / s.name
    from netpen.metric_info import BY_KEY, format_value, limit_text
    from netpen.sim.runner import previous_run_files, require_extras, simulate  # heavy: only to run
    from netpen.sim.verdict import foreseeable_problems

    require_extras(s)  # before the header: a missing extra is the one line
    problems = _mesh_warnings(s) + foreseeable_problems(s) + list(_current_check(s).beyond)
    console.print(
        f"[bold]netpen[/] {s.task.replace('_', ' ')}: {s.name} "
        f"(seed {s.seed}, up to {s.duration_s:g} s) -> {out_dir}"
    )
    for problem in problems:
        err_console.print(f"warning: {problem}", markup=False)
    replaced = previous_run_files(out_dir)
    if replaced:
        console.print(f"replacing the previous run in {out_dir} ({len(replaced)} files)")
    with Progress(
        TextColumn("[progress.description]{task.description}"),
        BarColumn(),
        TextColumn("{task.completed:>6.0f}/{task.total:.0f} s sim"),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
        console=console,
        transient=False,
    ) as bar:
        task = bar.add_task("simulating", total=s.duration_s)
        try:
            result = simulate(
                s,
                out_dir,
                progress=lambda done, total: bar.update(task, completed=done),
                figures=figures,
                status=lambda text: bar.update(task, description=text),
            )
        except ScenarioError as exc:
            _fail(str(exc))
        except RunInterrupted as exc:
            bar.stop()
            _interrupted(exc, out_dir)
        except KeyboardInterrupt:  # handlers not ours (a host that keeps its own): the log is streamed
            err_console.print(f"interrupted: the log so far is in {out_dir}/log.parquet or log.arrows")
            raise typer.Exit(130) from None
        end_s = result.metrics["sim_time_s"]
        if s.task == "inspection" and end_s < s.duration_s:  # the mission ended: so does the bar
            bar.update(task, total=end_s, completed=end_s, description="mission ended")
    table = Table(title=f"{s.name}: key metrics")
    table.add_column("metric")
    table.add_column("value", justify="right")
    table.add_column("limit", justify="right")
    m = result.metrics
    for key in keys:
        if key in m and m[key] != "":
            table.add_row(BY_KEY[key].label, format_value(key, m[key]), limit_text(key, s))
    console.print(table)
    colour = {"ok": "green", "warning": "yellow", "failed": "red"}.get(m["verdict_status"], "magenta")
    console.print(f"[bold {colour}]{m['verdict']}[/]", soft_wrap=True)
    written = sorted(p.name for p in out_dir.iterdir())
    console.print(f"wrote {out_dir}/: {', '.join(written)}")
    if stop:  # after the run had ended: everything is written
        err_console.print(f"interrupted ({stop.name}) after the run had ended: its outputs are in {out_dir}/")
        raise typer.Exit(stop.exit_code)


def _current_check(s: Scenario):
    from netpen.operator_limits import current_check

    return current_check(s)


@app.command()
def check(
    scenario: Annotated[Path, typer.Argument(help="Scenario TOML to validate.")],
    force: Annotated[
        bool,
        typer.Option("--force", help="Accept a current beyond the vehicle's holding capability (a warning)."),
    ] = False,
) -> None:
    """Validate a scenario file without running it; warn about what would make its result meaningless."""
    from netpen.sim.runner import require_extras
    from netpen.sim.verdict import foreseeable_problems

    s = _load(scenario)
    problems = _mesh_warnings(s) + foreseeable_problems(s)
    currents = _current_check(s)
    if currents.beyond and not force:
        _fail(f"{scenario}: {'; '.join(currents.beyond)}; --force accepts it")
    problems += currents.beyond
    try:
        require_extras(s)
    except MissingExtraError as exc:  # a valid scenario that this install cannot run
        problems.append(str(exc))
    for problem in problems:
        err_console.print(f"warning: {scenario}: {problem}", markup=False)
    state = f"ok with {len(problems)} warning(s)" if problems else "ok"
    console.print(
        f"{scenario}: {state} ({s.name}, net {s.net.kind}, {s.duration_s:g} s, seed {s.seed})", soft_wrap=True
    )
    console.print(f"{scenario}: {currents.summary()}", soft_wrap=True, highlight=False)


@app.command()
def reproduce(
    out: Annotated[Path, typer.Option("--out", "-o", help="Output folder.")] = Path("runs/reproduce"),
    only: Annotated[list[str] | None, typer.Option("--only", help="Run only these experiments.")] = None,
) -> None:
    """Re-run every simulation experiment of the thesis's chapter 10; writes figures, summary.md/.csv."""
    from netpen.study.reproduce import EXPERIMENTS
    from netpen.study.reproduce import reproduce as run_all

    names = only or list(EXPERIMENTS)
    unknown = [n for n in names if n not in EXPERIMENTS]
    if unknown:
        _fail(f"--only: unknown experiment {', '.join(unknown)} (have: {', '.join(EXPERIMENTS)})")
    with Progress(
        TextColumn("[progress.description]{task.description}"),
        BarColumn(),
        TextColumn("{task.completed}/{task.total}"),
        TimeElapsedColumn(),
        console=console,
    ) as bar:
        task = bar.add_task("reproducing", total=len(names))
        done = []

        def progress(name: str) -> None:
            if done:
                bar.advance(task)
            done.append(name)
            bar.update(task, description=name)

        rows = run_all(out, names, progress)
        bar.advance(task)
    table = Table(title="Reproduction of the thesis's chapter 10")
    for col in ("experiment", "figure of merit", "this run", "thesis", "verdict"):
        table.add_column(col)
    for r in rows:
        colour = {"meets": "green", "misses": "red"}.get(r.verdict, "")
        verdict = f"[{colour}]{r.verdict}[/]" if colour else r.verdict
        table.add_row(r.experiment, r.figure_of_merit, f"{r.value:.4g} {r.unit}", r.thesis, verdict)
    console.print(table)
    console.print(f"wrote {out}/summary.md, {out}/summary.csv and the figures")


def _bar(description: str, unit: str = "runs") -> Progress:
    return Progress(
        TextColumn("[progress.description]{task.description}"),
        BarColumn(),
        TextColumn("{task.completed}/{task.total} " + unit),
        TimeElapsedColumn(),
        TextColumn("ETA"),
        TimeRemainingColumn(),
        console=console,
    )


@app.command()
def sweep(
    campaign: Annotated[Path, typer.Argument(help="Campaign TOML (base, seeds, set, grid, random, engine).")],
    out: Annotated[Path, typer.Option("--out", "-o", help="Output folder (re-use it to resume).")] = Path(
        "runs/sweep"
    ),
    engine: Annotated[str | None, typer.Option(help="process (default), dask or ray.")] = None,
    workers: Annotated[int | None, typer.Option(help="Worker processes (0: every core).")] = None,
    address: Annotated[str | None, typer.Option(help="Dask scheduler or Ray cluster address.")] = None,
    retry_failed: Annotated[bool, typer.Option(help="Run failed runs again.")] = False,
) -> None:
    """Run a campaign; finished runs are skipped, so a killed campaign resumes where it stopped."""
    from netpen.study.campaign import finished_run_ids, load_campaign, run_campaign

    if engine is not None and engine not in ("process", "dask", "ray"):
        _fail(f"--engine: {engine!r} is not one of process, dask, ray")
    try:
        c = load_campaign(campaign)
    except ScenarioError as exc:
        _fail(str(exc))
    done = finished_run_ids(out, include_failed=not retry_failed)
    with _bar("campaign") as bar:
        # a resumed campaign starts where it stopped (no progress sample: the ETA stays honest)
        task = bar.add_task("campaign", total=len(c.runs), completed=sum(r.run_id in done for r in c.runs))
        failures: list[str] = []

        def progress(done: int, to_do: int, row: dict) -> None:
            bar.update(task, completed=len(c.runs) - to_do + done)
            if row["status"] != "ok":
                failures.append(f"{row['run_id']}: {str(row['error'])[:120]}")

        try:
            summary = run_campaign(c, out, engine, workers, address, retry_failed, progress)
        except ScenarioError as exc:
            _fail(str(exc))
        except KeyboardInterrupt:
            n_done = len(finished_run_ids(out))
            err_console.print(
                f"interrupted: {n_done} finished runs are in {out}/results/; run the same command "
                "again to resume with the missing runs"
            )
            raise typer.Exit(130) from None
        bar.update(task, completed=len(c.runs))
    table = Table(title=f"Campaign {campaign.name}")
    table.add_column("runs")
    table.add_column("count", justify="right")
    for name, value in (
        ("in the campaign", summary.total),
        ("already finished (skipped)", summary.skipped),
        ("run now", summary.ran),
        ("ok", summary.ok),
        ("failed", summary.failed),
    ):
        table.add_row(name, str(value))
    if summary.ran:
        table.add_row("throughput", f"{summary.runs_per_minute:.1f} runs/min")
    console.print(table)
    for f in failures[:10]:
        console.print(f"[red]failed[/] {f}", markup=True)
    console.print(f"wrote {out}/results/ (one Parquet file a run) and {out}/results.parquet")
    # a script or CI job must not take a campaign with failed runs for a good one; a resumed
    # campaign counts the failures it skipped too (they are in its results)
    ids = {r.run_id for r in c.runs}
    failed = len(ids & (finished_run_ids(out) - finished_run_ids(out, include_failed=False)))
    if failed:
        earlier = failed - summary.failed
        note = (
            f", {earlier} of them in an earlier invocation (--retry-failed runs them again)"
            if earlier
            else ""
        )
        err_console.print(
            f"{failed} of {len(ids)} run(s) failed{note}; their errors are in {out}/results.parquet",
            markup=False,
        )
        raise typer.Exit(EXIT_RUNS_FAILED)


@app.command()
def tune(
    spec: Annotated[Path, typer.Argument(help="Tuning TOML (scenarios, trials, set, params, objective).")],
    out: Annotated[Path, typer.Option("--out", "-o", help="Output folder.")] = Path("runs/tune"),
    workers: Annotated[int | None, typer.Option(help="Parallel trials (0: every core).")] = None,
    engine: Annotated[str, typer.Option(help="process (default), dask or ray.")] = "process",
    address: Annotated[str, typer.Option(help="Dask scheduler or Ray cluster address.")] = "",
) -> None:
    """Search controller and guidance gains with Optuna; writes best.toml and the history."""
    from netpen.study.executor import ENGINES
    from netpen.study.tune import load_tune, run_tuning

    if engine not in ENGINES:
        _fail(f"--engine: {engine!r} is not one of {', '.join(ENGINES)}")

    require("optuna", "netpen tune", "tune")
    try:
        job = load_tune(spec)
    except ScenarioError as exc:
        _fail(str(exc))
    with _bar("tuning", "trials") as bar:
        task = bar.add_task("tuning", total=job.spec.trials)
        try:
            best = run_tuning(
                job, out, workers, lambda d, t: bar.update(task, completed=d), engine=engine, address=address
            )
        except ScenarioError as exc:
            _fail(str(exc))
        except KeyboardInterrupt:
            err_console.print("interrupted: nothing written (best.toml and the history come at the end)")
            raise typer.Exit(130) from None
    table = Table(title=f"Best of {best['trials']} trials: objective {best['best_value']:.5g}")
    table.add_column("parameter")
    table.add_column("best", justify="right")
    for k, v in best["best_params"].items():
        table.add_row(k, f"{v:.5g}")
    console.print(table)
    console.print(f"wrote {out}/best.toml, {out}/history.csv, {out}/history.png")


@app.command()
def envelope(
    scenario: Annotated[
        Path | None, typer.Argument(help="Scenario TOML (default: the built-in cage).")
    ] = None,
    out: Annotated[Path, typer.Option("--out", "-o", help="Output folder.")] = Path("runs/envelope"),
    directions: Annotated[int, typer.Option(help="Current directions, evenly round the compass.")] = 8,
    sea: Annotated[
        list[str] | None, typer.Option(help="Sea state 'HS,TP' (m, s); repeat for more. Default: calm.")
    ] = None,
    max_crosstrack: Annotated[float, typer.Option(help="Limit on max |crosstrack| (m).")] = 0.5,
    min_distance: Annotated[float, typer.Option(help="Limit on the closest approach (m).")] = 1.5,
    progress_fraction: Annotated[
        float, typer.Option(help="Required along-net progress, share of U_d.")
    ] = 0.5,
    speed_max: Annotated[float, typer.Option(help="Highest current speed searched (m/s).")] = 1.0,
    tolerance: Annotated[float, typer.Option(help="Bisection tolerance (m/s).")] = 0.02,
    workers: Annotated[int, typer.Option(help="Worker processes (0: every core).")] = 0,
    engine: Annotated[str, typer.Option(help="process (default), dask or ray.")] = "process",
    address: Annotated[str, typer.Option(help="Dask scheduler or Ray cluster address.")] = "",
) -> None:
    """The operability envelope: the strongest current, per direction and sea state, for net following."""
    from netpen.study.envelope import EnvelopeLimits, operability_envelope, write_envelope
    from netpen.study.executor import ENGINES

    if engine not in ENGINES:
        _fail(f"--engine: {engine!r} is not one of {', '.join(ENGINES)}")

    s = _load(scenario)
    if s.task != "net_following":
        _fail(f"task: the envelope is for net_following, not {s.task!r}")
    seas: list[tuple[float, float]] = []
    for text in sea or ["0,0"]:
        try:
            hs, tp = (float(v) for v in text.split(","))
        except ValueError:
            _fail(f"--sea: {text!r} is not 'HS,TP' (e.g. 1.0,8)")
        if hs < 0 or (hs > 0 and tp <= 0):
            _fail(f"--sea: {text!r}: Hs must be >= 0 and Tp > 0")
        seas.append((hs, tp))
    if directions < 1 or not 0 < tolerance < speed_max:
        _fail("--directions must be >= 1 and 0 < --tolerance < --speed-max")
    limits = EnvelopeLimits(max_crosstrack, min_distance, progress_fraction)
    dirs = [i * 360.0 / directions for i in range(directions)]
    with _bar("envelope", "directions x seas") as bar:
        task = bar.add_task("envelope", total=len(dirs) * len(seas))
        try:
            points = operability_envelope(
                s,
                dirs,
                seas,
                limits,
                speed_max,
                tolerance,
                workers,
                engine,
                address,
                progress=lambda d, t: bar.update(task, completed=d),
            )
        except ScenarioError as exc:
            _fail(str(exc))
        except KeyboardInterrupt:
            err_console.print("interrupted: nothing written (the envelope comes when every bisection ends)")
            raise typer.Exit(130) from None
    written = write_envelope(points, out, f"{s.name}: operability envelope", s.waves.toward_deg)
    table = Table(title=f"Operability envelope of {s.name} (limits: |y_e| <= {max_crosstrack:g} m, "
                  f"d >= {min_distance:g} m, progress >= {progress_fraction:.0%} of U_d)")  # fmt: skip
    for col in ("current toward", "sea", "max current", "fails at", "limited by"):
        table.add_column(col)
    for p in points:
        sea_txt = "calm" if p.hs_m == 0 else f"Hs {p.hs_m:g} m / Tp {p.tp_s:g} s"
        fails = "—" if math.isinf(p.first_failure_mps) else f"{p.first_failure_mps:.2f} m/s"
        table.add_row(f"{p.toward_deg:05.1f}°", sea_txt, f"{p.max_speed_mps:.2f} m/s", fails, p.limited_by)
    console.print(table)
    console.print(f"wrote {out}/: {', '.join(written)}")


@app.command()
def detect(
    images: Annotated[
        list[Path] | None, typer.Argument(help="Image files of a net (any format OpenCV reads).")
    ] = None,
    out: Annotated[Path, typer.Option("--out", "-o", help="Output folder.")] = Path("runs/detect"),
    evaluate: Annotated[
        int,
        typer.Option(
            "--evaluate",
            help="Instead: render this many frames with a known answer (hole, distractor, clean) and "
            "write the detector's precision-recall curve (pr_curve.png, .csv) to the output folder "
            "(a run folder: its report shows it).",
        ),
    ] = 0,
) -> None:
    """Find holes in net images: annotated images and findings.csv (needs the vision extra)."""
    from netpen.vision.holes import detect_images

    require("cv2", "netpen detect", "vision")  # the detector is OpenCV's: say so before any work
    if evaluate > 0:
        from netpen.study.detector_evaluation import evaluate as run_evaluation

        res = run_evaluation(evaluate, out)
        console.print(
            f"{evaluate} frames: AP {res['ap']:.3f}, at the threshold recall {res['recall']:.2f} and "
            f"precision {res['precision']:.2f}; wrote {out}/pr_curve.png and pr_curve.csv"
        )
        return
    images = images or []
    if not images:
        _fail("give image files, or --evaluate N")
    missing = [str(p) for p in images if not p.is_file()]
    if missing:
        _fail(f"{missing[0]}: file not found")
    try:
        found = detect_images(images, out)
    except ValueError as exc:
        _fail(str(exc))
    table = Table(title=f"Holes found in {len(images)} image(s)")
    for col in ("image", "x, y (px)", "size (m)", "confidence"):
        table.add_column(col)
    for name, f in found:
        table.add_row(Path(name).name, f"{f.x_px:.0f}, {f.y_px:.0f}", f"{f.width_m:.2f} x {f.height_m:.2f}",
                      f"{f.confidence:.2f}")  # fmt: skip
    console.print(table)
    console.print(f"wrote {out}/findings.csv and an annotated image per input")


# The device commands import their modules when asked for, not at every netpen start: the live
# runner brings in the brain, the world and numba (seconds), and its protocols need the live extra
# (pymavlink, crcmod, pyserial). So ``netpen inspect`` starts (and takes its signal handlers) in
# well under a second, and without the extra each command is there and says how to get it.
_DEVICE_COMMANDS = {
    "sil": ("netpen.sil.command", "sil"),
    "live": ("netpen.live.command", "live"),
    "replay": ("netpen.live.command", "replay"),
}


def _device_command(name: str):
    """The click command of a device command, its module imported now (a stand-in without the
    live extra)."""
    import importlib

    module, attr = _DEVICE_COMMANDS[name]
    sub = typer.Typer(add_completion=False)
    try:
        fn = getattr(importlib.import_module(module), attr)
    except ImportError as exc:
        if exc.name is not None and exc.name.split(".")[0] == "netpen":
            raise  # netpen's own module: a bug to show, not an extra to install
        missing = (exc.name or "a device library").split(".")[0]

        @sub.command(name, context_settings={"allow_extra_args": True, "ignore_unknown_options": True})
        def unavailable(ctx: typer.Context) -> None:
            """Needs the live extra (pymavlink, crcmod, pyserial), which is not installed."""
            _fail(missing_extra_message(f"netpen {name}", "live", missing))
    else:
        sub.command(name, help=_summary(fn))(fn)
    return typer.main.get_command(sub)


def _summary(fn) -> str:
    """A command's help: its docstring's first paragraph (the numpydoc sections are for the API)."""
    return (fn.__doc__ or "").strip().split("\n\n")[0]


def _register_export_command() -> None:
    """``netpen export``: a run for the field's viewers (the mcap library loads when it runs)."""
    from netpen.export.command import export

    app.command(help=_summary(export))(export)


_register_export_command()


def main() -> None:  # pragma: no cover - console entry point alternative
    sys.exit(app())


if __name__ == "__main__":  # python -m netpen.cli
    main()
