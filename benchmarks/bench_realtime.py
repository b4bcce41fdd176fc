"""Speed of the simulator on one core (a benchmark, not a test).

    .venv/bin/python benchmarks/bench_realtime.py [--repeat 3] [--no-cold]

Reports, from one run:
- the plant alone (100 Hz RK4, compiled): steps per second and real-time factor;
- the same plant and RK4 step in straightforward NumPy (``numpy_plant.py``, the way
  Fossen's Python Vehicle Simulator is written): steps per second, and the ratio;
- the full closed loop of the default scenario (physics 100 Hz, GNC 10 Hz, DVL 5 Hz)
  on each engine (``sim.engine = "python"``: the readable reference; ``"compiled"``:
  the fused numba loop): wall time and real-time factor;
- the default inspection (``netpen inspect``: the whole mission, realistic DVL, Kalman
  navigation, current and waves) on the compiled engine, wall time and real-time factor
  (``--no-inspection`` skips it). It runs with ``mission.plan = "fixed"`` (mission timing is
  python-only): the prediction is an observer ("fixed" and "predict" fly identical
  trajectories, tests/brain/test_mission_timing.py), and the default's "fastest" keeps the
  planned order and direction there (top-down from the surface; a uniform current round a
  circular cage is a tie), so this is the same mission without the predicted times;
- path following (a spline on positioning and the navigation DVL), net following on nets the
  world holds as triangles (a cage deformed by the current with sagging walls; the mesh file of
  ``examples/mesh-cage.toml``), with the curved net model, the feedforward and the
  comparison of Fig. 10.1, and with the map net model (the hit map, a heading offset of
  10 deg), 600 s each on both engines: real-time factors
  (``--no-tasks`` skips them);
- the first run's compile time, measured in a fresh process with an empty numba cache
  (``--no-cold`` skips it).
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("NUMBA_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

import netpen  # noqa: E402
from netpen.vehicle_config import load_vehicle_config  # noqa: E402
from netpen.world.dynamics import EnvParams, new_wave_anchor, rk4_advance  # noqa: E402
from netpen.world.vehicle import plant_params_from_config  # noqa: E402

sys.path.insert(0, str(Path(__file__).parent))
from numpy_plant import NumpyRov  # noqa: E402

DT_S = 0.01
CURRENT_N = np.array([0.2, 0.1, 0.0])


def _start_state() -> tuple[np.ndarray, np.ndarray]:
    x = np.zeros(18)
    x[2], x[5], x[6], x[7] = 6.0, 0.3, 0.2, -0.05
    n_cmd = np.array([0.3, -0.2, 0.25, -0.1, 0.05, 0.05])
    return x, n_cmd


def plant_compiled(seconds: float) -> tuple[float, np.ndarray]:
    vehicle = load_vehicle_config("argus-mini")
    P = plant_params_from_config(vehicle)
    E = EnvParams(
        CURRENT_N,
        np.zeros(0),
        np.zeros(0),
        np.zeros(0),
        np.zeros(0),
        np.array([1.0, 0.0]),
        *new_wave_anchor(0),
    )
    x, n_cmd = _start_state()
    rk4_advance(x, 0.0, n_cmd, E, DT_S, 1, P)  # load the kernel
    steps = int(seconds / DT_S)
    t0 = time.perf_counter()
    x_end = rk4_advance(x, 0.0, n_cmd, E, DT_S, steps, P)
    return steps / (time.perf_counter() - t0), x_end


def plant_numpy(seconds: float) -> tuple[float, np.ndarray]:
    rov = NumpyRov(load_vehicle_config("argus-mini"), CURRENT_N)
    x, n_cmd = _start_state()
    steps = int(seconds / DT_S)
    t0 = time.perf_counter()
    for _ in range(steps):
        x = rov.rk4(x, n_cmd, DT_S)
    return steps / (time.perf_counter() - t0), x


def closed_loop(engine: str, repeat: int) -> float:
    s = netpen.default_scenario().with_changes(**{"sim.engine": engine})
    netpen.simulate(s.with_changes(duration_s=1.0))  # warm-up: load the kernels
    walls = [netpen.simulate(s).metrics["wall_time_s"] for _ in range(repeat)]
    return s.duration_s / statistics.median(walls)


def inspection() -> tuple[str, float, float]:
    """(engine, simulated mission time, real-time factor) of the default inspection."""
    from netpen.scenario import compiled_engine_unsupported, default_inspection_scenario

    # the prediction is an observer: "fixed" flies the same mission (see the module docstring)
    s = default_inspection_scenario().with_changes(**{"mission.plan": "fixed"})
    engine = "compiled" if compiled_engine_unsupported(s) is None else "python"
    s = s.with_changes(**{"sim.engine": engine})
    netpen.simulate(s.with_changes(duration_s=1.0))  # warm-up: load the kernels
    m = netpen.simulate(s).metrics
    return engine, m["sim_time_s"], m["realtime_factor"]


def task_scenarios() -> dict:
    """600 s of path following, of net following on meshed nets and with the curved and map net
    models (tests/sim/test_compiled_engine.py)."""
    from netpen.scenario import load_scenario

    path = netpen.default_scenario().with_changes(
        task="path_following",
        duration_s=600.0,
        **{"net": {"kind": "wall", "point_ne_m": [2000.0, 0.0], "bearing_deg": 90.0}},
        **{"nav_dvl.enabled": True, "nav_dvl.rate_hz": 10.0, "positioning.enabled": True},
        **{"vehicle.position_ned_m": [0.0, 5.0, 6.0], "vehicle.euler_deg": [0.0, 0.0, -90.0]},
        **{"path.waypoints_ne_m": [[0.0, 0.0], [60.0, -60.0], [120.0, 0.0]], "path.kind": "spline"},
        **{"current.speed_mps": 0.2, "current.toward_deg": 45.0, "metrics.settle_s": 0.0},
    )
    deformed = netpen.default_scenario().with_changes(
        duration_s=600.0, **{"net.current_deformation": True, "current.speed_mps": 0.2, "net.sag_m": 0.5}
    )
    curved = netpen.default_scenario().with_changes(
        duration_s=600.0,
        **{"guidance.net_model": "curved", "guidance.feedforward_rho_m": 1.0},
        **{"guidance.compare_net_models": True},
    )
    hit_map = netpen.default_scenario().with_changes(
        duration_s=600.0, **{"guidance.net_model": "map", "guidance.look_ahead_yaw_deg": 10.0}
    )
    examples = Path(__file__).resolve().parents[1] / "examples"
    out = {"path following (spline)": path, "deformed cage (meshed)": deformed, "curved net model": curved}
    out["map net model"] = hit_map
    try:
        import trimesh  # noqa: F401

        out["mesh file (mesh-cage)"] = load_scenario(examples / "mesh-cage.toml").with_changes(
            duration_s=600.0
        )
    except ImportError:
        pass
    return out


def task_speed(s, engine: str) -> float:
    """Real-time factor of scenario ``s`` on ``engine`` (after a 1-s warm-up run)."""
    s = s.with_changes(**{"sim.engine": engine})
    netpen.simulate(s.with_changes(duration_s=1.0))
    return netpen.simulate(s).metrics["realtime_factor"]


def cold_compile_s(engine: str) -> float:
    """A fresh interpreter with an empty numba cache: the time of a 1-s run is the compile."""
    code = (
        "import time, netpen; s = netpen.default_scenario().with_changes(duration_s=1.0, "
        f"**{{'sim.engine': '{engine}'}}); t0 = time.perf_counter(); netpen.simulate(s); "
        "print(time.perf_counter() - t0)"
    )
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        out = subprocess.run(
            [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
        )
    return float(out.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--no-cold", action="store_true", help="skip the cold-compile measurement")
    ap.add_argument("--no-inspection", action="store_true", help="skip the default inspection")
    ap.add_argument("--no-tasks", action="store_true", help="skip path following and the meshed nets")
    args = ap.parse_args()

    compiled_sps, x_c = plant_compiled(600.0)
    numpy_sps, x_np = plant_numpy(30.0)
    _, x_c30 = plant_compiled(30.0)
    agree = float(np.max(np.abs(x_c30 - x_np)))
    print("plant alone (RK4, 100 Hz, constant current)")
    print(f"  compiled : {compiled_sps:12,.0f} steps/s  = {compiled_sps * DT_S:8,.0f}x real time")
    print(f"  NumPy    : {numpy_sps:12,.0f} steps/s  = {numpy_sps * DT_S:8,.0f}x real time")
    print(
        f"  ratio    : {compiled_sps / numpy_sps:8.0f}x   (same trajectory over 30 s: max |dx| {agree:.1e})"
    )
    print(
        f"closed loop, default scenario ({netpen.default_scenario().duration_s:g} s, median of {args.repeat})"
    )
    for engine in ("python", "compiled"):
        rtf = closed_loop(engine, args.repeat)
        print(f"  {engine:9s}: {rtf:8,.0f}x real time   ({rtf / DT_S / 1e3:,.0f} k physics steps/s)")
    if not args.no_inspection:
        engine, mission_s, rtf = inspection()
        print(f"default inspection ({mission_s:,.0f} s of mission, {engine} engine): {rtf:8,.0f}x real time")
    if not args.no_tasks:
        print("600 s of other tasks and nets: python engine, compiled engine")
        for name, s in task_scenarios().items():
            py, fast = task_speed(s, "python"), task_speed(s, "compiled")
            print(f"  {name:26s}: {py:8,.0f}x  {fast:8,.0f}x real time  ({fast / py:,.0f}x faster)")
    if not args.no_cold:
        for engine in ("python", "compiled"):
            print(f"  first run's compile time ({engine}, empty cache): {cold_compile_s(engine):.1f} s")


if __name__ == "__main__":
    main()
