"""The runner: a world, a brain and a clock, wired through messages only.

Per physics step k (t = k / physics_hz): sensors that are due sample the
world and their messages go to the brain; at a control tick the brain steps,
its command goes to the world (held until the next tick) and one log row is
written (truth + the brain's telemetry); then the world advances to the next
event with fixed-step RK4.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa

from netpen._extras import require
from netpen.brain.telemetry import TELEMETRY_KEYS, TELEMETRY_STRING_KEYS
from netpen.frames import wrap_angle
from netpen.operator_input import validate
from netpen.scenario import Scenario
from netpen.sim.build import build_brain, build_payload, build_world, camera_images
from netpen.sim.log import RANGE_COLUMNS, STATE_COLUMNS, WATER_COLUMNS, RunLog, columns_of, thrust_columns
from netpen.sim.metrics import compute_metrics, mission_metrics
from netpen.sim.schedule import PeriodicSchedule
from netpen.sim.stop import RunInterrupted, StopRequest, stop_on_signals
from netpen.sim.verdict import run_verdict

ProgressFn = Callable[[float, float], None]  # (sim time done, sim time total)
StatusFn = Callable[[str], None]  # what the run is doing now ("simulating", ...)

# what a run writes into its folder; a new run removes a previous run's files first, so a
# folder never mixes the figures of one run with the log of another
RUN_OUTPUT_PATTERNS = ("log.parquet", "log.arrows", "metrics.json", "scenario.toml", "events.jsonl",
                       "report.html", "*.png", "findings.json", "findings.csv",
                       "findings/finding_*.png")  # fmt: skip
COMPILING = "loading compiled kernels (compiling on the first run only)"


def previous_run_files(out_dir: str | Path) -> list[Path]:
    """Files of an earlier run in ``out_dir`` that a new run there replaces."""
    out = Path(out_dir)
    return sorted({p for pattern in RUN_OUTPUT_PATTERNS for p in out.glob(pattern)}) if out.is_dir() else []


@dataclass
class SimResult:
    """What a run produced. ``log`` is the columnar table (one row per control tick);
    ``payload`` the inspection payload (an inspection on the python engine: its findings, DVL
    hits and the net's measured shape), else None."""

    scenario: Scenario
    metrics: dict
    log: pa.Table
    out_dir: Path | None
    payload: object = None

    def column(self, name: str) -> np.ndarray:
        return self.log.column(name).to_numpy()

    @property
    def columns(self) -> dict[str, np.ndarray]:
        return columns_of(self.log)


def simulate(
    scenario: Scenario,
    out_dir: str | Path | None = None,
    progress: ProgressFn | None = None,
    figures: bool = False,
    status: StatusFn | None = None,
) -> SimResult:
    """Run a scenario.

    Parameters
    ----------
    scenario : Scenario
        What to run (validated).
    out_dir : str or pathlib.Path, optional
        Where to write log.parquet (streamed while the run goes), metrics.json,
        scenario.toml (self-contained: ``netpen run OUT_DIR/scenario.toml`` repeats the
        run from anywhere) and, with ``figures``, the PNG figures and report.html. A
        previous run's files there are removed first (:func:`previous_run_files`).
        None: in memory only.
    progress : callable, optional
        ``progress(sim_time_done_s, sim_time_total_s)``, called as the run goes.
    figures : bool
        Also write the figures and report.html.
    status : callable, optional
        ``status(text)`` when the run changes what it is doing (compiling, simulating).

    Returns
    -------
    SimResult
        The scenario, the metrics (as in metrics.json), the log table and the folder.

    Raises
    ------
    netpen.sim.stop.RunInterrupted
        SIGINT or SIGTERM came (handled while the run goes, :func:`~netpen.sim.stop.stop_on_signals`):
        the log was closed (a readable log.parquet) and metrics.json holds what ran, marked
        ``interrupted``; a KeyboardInterrupt.
    netpen._extras.MissingExtraError
        The scenario needs an extra that is not installed (:func:`require_extras`).
    netpen.world.mesh_net.MeshFileError
        A mesh net's file cannot be a net.
    """
    with stop_on_signals() as stop:
        return _simulate(scenario, out_dir, progress, figures, status, stop)


def require_extras(s: Scenario) -> None:
    """Raise before anything runs when scenario ``s`` needs an optional part that is missing.

    The default install runs every scenario except a python-engine inspection with camera
    images (``[camera] images``, or ``[net.damage]``): its hole detector is OpenCV's (the
    ``vision`` extra). An inspection without images (the built-in one) needs nothing more; its
    payload keeps the odometry, the DVL hits and the net's shape. A mesh net needs the ``mesh``
    extra, raised where the file is read (:func:`netpen.world.mesh_net.read_mesh_file`).

    Parameters
    ----------
    s : Scenario
        The scenario to run.

    Raises
    ------
    netpen._extras.MissingExtraError
        One line naming the feature and the extra.
    """
    if s.task == "inspection" and s.sim.engine == "python" and camera_images(s):
        require("cv2", "the inspection's hole detection ([camera] images, [net.damage])", "vision")


def _simulate(s: Scenario, out_dir, progress, figures: bool, status, stop: StopRequest) -> SimResult:
    """:func:`simulate` inside its signal handlers: ``stop`` is checked between steps (python
    engine) or chunks (compiled engine) and before each figure; a stop closes the log, writes
    the metrics of what ran and raises :class:`~netpen.sim.stop.RunInterrupted`."""
    require_extras(s)
    out = Path(out_dir) if out_dir is not None else None
    world = build_world(s)
    brain = build_brain(s)
    if out is not None:
        for stale in previous_run_files(out):
            stale.unlink()
        out.mkdir(parents=True, exist_ok=True)
        (out / "scenario.toml").write_text(s.to_toml(self_contained=True))
    if stop:
        raise RunInterrupted(stop, "starting", None, out)
    log = RunLog(out)
    say = status or (lambda text: None)
    say(COMPILING)

    events: list = []
    payload = None  # the inspection payload (python engine)
    if s.sim.engine == "compiled":
        from netpen.sim.compiled import run_compiled, warm_up

        warm_up(s, world, brain)  # kernel compile/load is not part of the run's wall time
        say("simulating")
        wall_start = time.perf_counter()
        events_file = _events_file(s, out)
        try:
            events = run_compiled(
                s,
                world,
                brain,
                log,
                progress,
                on_events=lambda evs: _write_events(events_file, evs),
                stop=stop,
            )
        finally:
            table = log.close()
            if events_file is not None:
                events_file.close()
    else:
        world.warm_up()  # kernel compile/load is not part of the run's wall time
        say("simulating")
        wall_start = time.perf_counter()
        table, events, payload = _run_python(s, world, brain, log, out, progress, stop)
    wall_time = time.perf_counter() - wall_start
    if stop:
        _stopped(s, out, table, events, payload, world, wall_time, stop)
    if progress is not None:  # a mission may end before duration_s: the bar shows where it did
        progress(float(table.column("t_s")[-1].as_py()) if table.num_rows else 0.0, s.duration_s)
    cols = columns_of(table)
    metrics = compute_metrics(cols, s, world.net, wall_time)
    metrics["engine"] = s.sim.engine
    coverage = None
    if s.task == "inspection":
        from netpen.sim.build import camera_config, mission_bands
        from netpen.sim.coverage import coverage_map

        bands = mission_bands(s)
        metrics.update(mission_metrics(events, bands, cols))
        coverage = coverage_map(cols, world.net, camera_config(s), (min(bands), max(bands)))
        metrics["coverage_fraction"] = coverage.fraction if coverage is not None else math.nan
        metrics["unseen_patches"] = coverage.unseen_patches() if coverage is not None else []
    findings = score = None
    if payload is not None:
        from netpen.sim.inspection_score import inspection_results

        findings, score, extra = inspection_results(payload, world, s)
        metrics.update(extra)
    metrics["verdict_status"], metrics["verdict"], metrics["verdict_reasons"] = run_verdict(metrics, s, cols)
    result = SimResult(s, metrics, table, out, payload)
    if out is None:
        return result
    (out / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n")

    def reporting_stopped() -> None:
        # each file is whole when this is asked: a stop leaves no half-written figure
        if stop:
            metrics["interrupted"] = (
                f"{stop.name} while writing the figures and report (the run was complete)"
            )
            (out / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n")
            raise RunInterrupted(stop, "reporting", result, out)

    if findings is not None and world.camera is not None:
        from netpen.sim.inspection_score import write_findings

        write_findings(out, findings, score, payload.looks)
    if figures:
        reporting_stopped()
        from netpen.report.figures import write_figures

        write_figures(cols, world.net, s, out)
        reporting_stopped()
        if coverage is not None:
            from netpen.sim.coverage import write_coverage_figure

            write_coverage_figure(coverage, out / "coverage.png")
            reporting_stopped()
        if payload is not None:
            from netpen.report.findings import write_findings_figures, write_shape_figure

            if world.camera is not None:
                write_findings_figures(out, payload, findings, world.damage)
                reporting_stopped()
            if payload.shape is not None:
                from netpen.sim.inspection_score import true_shape

                write_shape_figure(out, payload.shape, true_shape(world.net, payload.shape))
                reporting_stopped()
        from netpen.report.html import write_report

        geometry = world.dvl.geometry  # where the beams really point (the scene shows the truth)
        write_report(
            out, cols, world.net, metrics, geometry.unit_beams_d(), geometry.p_dvl_b_m, s.name, scenario=s
        )
    return result


def _stopped(s: Scenario, out, table, events, payload, world, wall_time: float, stop: StopRequest) -> None:
    """A run stopped by a signal: the metrics of what ran, marked interrupted, into metrics.json
    (no findings, figures or report: they need the whole mission, and a stop asked for an end),
    then :class:`~netpen.sim.stop.RunInterrupted`."""
    if payload is not None:
        payload.finish()  # its detector thread
    if table.num_rows == 0:
        raise RunInterrupted(stop, "starting", None, out)
    cols = columns_of(table)
    t_end = float(cols["t_s"][-1])
    note = f"{stop.name} at t = {t_end:.1f} s of {s.duration_s:g} s"
    try:
        metrics = compute_metrics(cols, s, world.net, wall_time)
        if s.task == "inspection":
            from netpen.sim.build import mission_bands

            metrics.update(mission_metrics(events, mission_bands(s), cols))
        reasons = run_verdict(metrics, s, cols)[2]
    except Exception as exc:  # a run cut very short can lack what a metric needs
        metrics = {"sim_time_s": t_end, "metrics_error": f"{type(exc).__name__}: {exc}"}
        reasons = []
    metrics["engine"] = s.sim.engine
    metrics["interrupted"] = note
    metrics["verdict_status"] = "interrupted"
    metrics["verdict"] = f"INTERRUPTED ({note}): the metrics cover what ran"
    metrics["verdict_reasons"] = reasons
    if out is not None:
        (out / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n")
    raise RunInterrupted(stop, "running", SimResult(s, metrics, table, out, payload), out)


def _run_python(
    s: Scenario, world, brain, log: RunLog, out: Path | None, progress, stop: StopRequest | None = None
) -> tuple:
    """The reference engine: the world and brain objects, message by message. Returns the
    log table, the brain's mission events and the inspection payload (None unless an
    inspection): it gets the sensor messages and the brain's telemetry, and triggers the
    world's camera when it wants a frame. A ``stop`` that is set ends the loop before the next
    step."""
    physics_hz = s.sim.physics_hz
    dt = 1.0 / physics_hz
    total_steps = int(round(s.duration_s * physics_hz))
    control = PeriodicSchedule(s.sim.control_hz, physics_hz)
    sensors = [  # fixed order: attitude first, the DVL fit uses it
        (PeriodicSchedule(s.attitude_sensor.rate_hz, physics_hz), world.sample_attitude),
        (PeriodicSchedule(s.depth_sensor.rate_hz, physics_hz), world.sample_depth),
        (PeriodicSchedule(s.dvl.rate_hz, physics_hz), world.sample_dvl),
        (PeriodicSchedule(2.0, physics_hz), world.sample_thruster_status),  # ESC telemetry
    ]
    if world.nav_dvl is not None:
        sensors.append((PeriodicSchedule(s.nav_dvl.rate_hz, physics_hz), world.sample_nav_dvl))
    if world.positioning is not None:
        sensors.append((PeriodicSchedule(s.positioning.rate_hz, physics_hz), world.sample_position))
    thruster_matrix = world.params.thruster_matrix
    d_d = s.guidance.distance_m
    last_ranges = np.full(4, np.nan)
    progress_every = max(1, total_steps // 200)
    events: list = []
    events_file = _events_file(s, out)
    operator = sorted(
        ((a.t_s, i, validate(a.command, a.value, s, source="scenario")) for i, a in enumerate(s.operator)),
        key=lambda x: x[:2],
    )
    payload = build_payload(s) if s.task == "inspection" else None
    camera = world.camera is not None and payload is not None
    stop = stop if stop is not None else StopRequest()
    k = 0
    try:
        while k <= total_steps and stop.signum is None:
            t = k * dt
            for schedule, sample in sensors:
                if schedule.fire_if_due(k):
                    msg = sample(t)
                    brain.handle(msg)
                    if payload is not None:
                        payload.handle(msg)
                    if hasattr(msg, "slant_range_m"):
                        last_ranges = msg.slant_range_m
            if control.fire_if_due(k):
                while operator and operator[0][0] <= t:
                    cmd = operator.pop(0)[2]
                    brain.command(cmd)
                    if cmd.kind == "set_distance":  # the truth crosstrack is against what is asked
                        d_d = cmd.value
                output = brain.step(t)
                world.command(output.command.normalized)
                log.append(_log_row(t, world, output.telemetry, last_ranges, thruster_matrix, d_d))
                events.extend(output.events)
                _write_events(events_file, output.events)
                if payload is not None:
                    payload.observe(t, output.telemetry)
                    if camera and payload.wants_frame(t):
                        payload.handle(world.sample_camera(t))
                    for msg in payload.take_messages():  # alerts and verdicts: the brain's next tick
                        brain.handle(msg)
                if output.done:
                    break
            if progress is not None and k % progress_every == 0:
                progress(t, s.duration_s)
            next_k = min([total_steps + 1, control.next_step] + [sc.next_step for sc, _ in sensors])
            world.advance(dt, next_k - k)
            k = next_k
            world.t_s = k * dt  # exact on the step grid, no accumulated rounding
    finally:
        table = log.close()
        if events_file is not None:
            events_file.close()
    return table, events, payload


def _events_file(s: Scenario, out: Path | None):
    """events.jsonl of a run with a folder and events (an inspection, operator commands), open
    for writing (else None)."""
    has_events = s.task == "inspection" or bool(s.operator)
    return open(out / "events.jsonl", "w") if out is not None and has_events else None  # noqa: SIM115


def _write_events(events_file, events) -> None:
    """Append mission events to events.jsonl as they happen (flushed: a kill loses none)."""
    if events_file is None or not events:
        return
    for ev in events:
        # tick times carry float noise (0.30000000000000004): ms is plenty
        events_file.write(json.dumps({**asdict(ev), "t_s": round(ev.t_s, 3)}) + "\n")
    events_file.flush()


def _log_row(t, world, telemetry, ranges, thruster_matrix, d_d) -> dict:
    eta, nu = world.x[0:6], world.x[6:12]
    thrust = world.thrust_n()
    tau = thruster_matrix @ thrust
    d_true, psi_true = world.net.distance_and_bearing(eta[:3])
    state = (
        t, *eta[:5], wrap_angle(eta[5]), *nu, d_true, d_true - d_d, psi_true, tau[0], tau[1], tau[2], tau[5],
    )  # fmt: skip
    row = dict(zip(STATE_COLUMNS, state, strict=True))
    row.update(zip(thrust_columns(len(thrust)), thrust, strict=True))
    row.update(zip(RANGE_COLUMNS, ranges, strict=True))
    row.update(zip(WATER_COLUMNS, world.water_velocity_ned(), strict=True))
    for name in TELEMETRY_KEYS:
        row[name] = float(telemetry.get(name, math.nan))
    for name in TELEMETRY_STRING_KEYS:
        row[name] = str(telemetry.get(name, "init" if name == "phase" else ""))
    return {k: (v if isinstance(v, str) else float(v)) for k, v in row.items()}
