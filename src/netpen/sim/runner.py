"""The runner: a world, a brain and a clock, wired through messages only.

Per physics step k (t = k / physics_hz): sensors that are due sample the
world and their messages go to the brain; at a control tick the brain steps,
its command goes to the world (held until the next tick) and one log row is
written (truth + the brain's telemetry); then the world advances to the next
event with fixed-step RK4.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa

from netpen.brain.brain import TELEMETRY_KEYS
from netpen.scenario import Scenario
from netpen.sim.build import build_brain, build_world
from netpen.sim.log import RunLog, columns_of
from netpen.sim.metrics import compute_metrics
from netpen.sim.schedule import PeriodicSchedule
from netpen.vehicle_config import load_vehicle_config

ProgressFn = Callable[[float, float], None]  # (sim time done, sim time total)


@dataclass
class SimResult:
    """What a run produced. ``log`` is the columnar table (one row per control tick)."""

    scenario: Scenario
    metrics: dict
    log: pa.Table
    out_dir: Path | None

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
) -> SimResult:
    """Run a scenario. With ``out_dir``, writes log.parquet, metrics.json, scenario.toml
    (and the PNG figures when ``figures``) there, streaming the log as it goes."""
    s = scenario
    out = Path(out_dir) if out_dir is not None else None
    vehicle = load_vehicle_config(s.vehicle.preset)
    world = build_world(s, vehicle)
    brain = build_brain(s, vehicle)
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        (out / "scenario.toml").write_text(s.to_toml())
    log = RunLog(out)

    physics_hz = s.sim.physics_hz
    dt = 1.0 / physics_hz
    total_steps = int(round(s.duration_s * physics_hz))
    control = PeriodicSchedule(s.sim.control_hz, physics_hz)
    sensors = [  # fixed order: attitude first, the DVL fit uses it
        (PeriodicSchedule(s.attitude_sensor.rate_hz, physics_hz), world.sample_attitude),
        (PeriodicSchedule(s.depth_sensor.rate_hz, physics_hz), world.sample_depth),
        (PeriodicSchedule(s.dvl.rate_hz, physics_hz), world.sample_dvl),
    ]
    if world.nav_dvl is not None:
        sensors.append((PeriodicSchedule(s.nav_dvl.rate_hz, physics_hz), world.sample_nav_dvl))
    if world.positioning is not None:
        sensors.append((PeriodicSchedule(s.positioning.rate_hz, physics_hz), world.sample_position))
    thruster_matrix = world.params.thruster_matrix
    d_d = s.guidance.distance_m
    last_ranges = np.full(4, np.nan)
    progress_every = max(1, total_steps // 200)
    world.warm_up()  # kernel compile/load is not part of the run's wall time
    wall_start = time.perf_counter()
    k = 0
    try:
        while k <= total_steps:
            t = k * dt
            for schedule, sample in sensors:
                if schedule.fire_if_due(k):
                    msg = sample(t)
                    brain.handle(msg)
                    if hasattr(msg, "slant_range_m"):
                        last_ranges = msg.slant_range_m
            if control.fire_if_due(k):
                cmd = brain.step(t)
                world.command(cmd.normalized)
                log.append(_log_row(t, world, brain.telemetry, last_ranges, thruster_matrix, d_d))
            if progress is not None and k % progress_every == 0:
                progress(t, s.duration_s)
            next_k = min([total_steps + 1, control.next_step] + [sc.next_step for sc, _ in sensors])
            world.advance(dt, next_k - k)
            k = next_k
            world.t_s = k * dt  # exact on the step grid, no accumulated rounding
    finally:
        table = log.close()
    wall_time = time.perf_counter() - wall_start
    if progress is not None:
        progress(s.duration_s, s.duration_s)
    metrics = compute_metrics(columns_of(table), s, world.net, wall_time)
    if out is not None:
        import json

        (out / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n")
        if figures:
            from netpen.report.figures import write_figures

            write_figures(columns_of(table), world.net, s, out)
    return SimResult(s, metrics, table, out)


def _log_row(t, world, telemetry, ranges, thruster_matrix, d_d) -> dict:
    eta, nu = world.x[0:6], world.x[6:12]
    thrust = world.thrust_n()
    tau = thruster_matrix @ thrust
    d_true, psi_true = world.net.distance_and_bearing(eta[:3])
    row = {
        "t_s": t,
        "north_m": eta[0],
        "east_m": eta[1],
        "down_m": eta[2],
        "roll_rad": eta[3],
        "pitch_rad": eta[4],
        "yaw_rad": math.atan2(math.sin(eta[5]), math.cos(eta[5])),
        "u_mps": nu[0],
        "v_mps": nu[1],
        "w_mps": nu[2],
        "p_radps": nu[3],
        "q_radps": nu[4],
        "r_radps": nu[5],
        "d_true_m": d_true,
        "ye_true_m": d_true - d_d,
        "psi_true_rad": psi_true,
        "tau_x_n": tau[0],
        "tau_y_n": tau[1],
        "tau_z_n": tau[2],
        "tau_n_nm": tau[5],
    }
    for i, f in enumerate(thrust, start=1):
        row[f"thrust_{i}_n"] = f
    for i, r in enumerate(ranges, start=1):
        row[f"range_{i}_m"] = r
    water = world.water_velocity_ned()
    row["water_n_mps"], row["water_e_mps"], row["water_d_mps"] = water
    for name in TELEMETRY_KEYS:
        row[name] = float(telemetry.get(name, math.nan))
    row["phase"] = str(telemetry.get("phase", "init"))
    return {k: (v if isinstance(v, str) else float(v)) for k, v in row.items()}
