"""The compiled engine against the reference (the brain and world objects): same trajectory."""

import math
from pathlib import Path

import numpy as np
import pytest

import netpen
from netpen.scenario import ScenarioError, load_scenario
from tests.golden.cases import cases as golden_cases

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"

TOL = 1e-9
# Log columns allowed to differ between the engines, each with the reason. None today: every
# column of the log (state, truth, forces, the six thrusts, the four ranges, the brain's
# telemetry including supervisor_gamma, y_int_m and psi_d_rad, phase and nav_status) agrees.
KNOWN_COLUMN_DIFFERENCES: dict[str, str] = {}
# Metrics that are not results of the simulation: the engine's name and how long it took.
ENGINE_DEPENDENT_METRICS = {"engine": "the engine's name", "wall_time_s": "a timing",
                            "realtime_factor": "a timing"}  # fmt: skip


def _both(s):
    ref = netpen.simulate(s.with_changes(**{"sim.engine": "python"}))
    fast = netpen.simulate(s.with_changes(**{"sim.engine": "compiled"}))
    return ref, fast


CASES = {
    "default cage": {"duration_s": 120.0},
    "cage, current and waves": {
        "duration_s": 120.0,
        "current.speed_mps": 0.35,
        "current.toward_deg": 200.0,
        "waves.hs_m": 1.0,
        "waves.tp_s": 8.0,
        "guidance.speed_supervisor.enabled": True,
    },
    "thesis controllers (heading SMC, others STA), current and waves": {
        "duration_s": 120.0,
        "control.heading": "smc",
        "control.depth": "sta",
        "control.surge": "sta",
        "control.sway": "sta-shtessel",
        "current.speed_mps": 0.3,
        "current.toward_deg": 100.0,
        "waves.hs_m": 0.8,
        "waves.tp_s": 10.0,
    },
    "noisy sensors and a realistic DVL (loss, jumps, fish), waves": {
        "duration_s": 120.0,
        "seed": 11,
        "dvl.range_noise_std_m": 0.02,
        "dvl.range_noise_per_m": 0.005,
        "dvl.velocity_noise_std_mps": 0.01,
        "dvl.ping_loss_probability": 0.05,
        "dvl.jump_probability": 0.02,
        "dvl.fish_density": 0.5,
        "depth_sensor.noise_std_m": 0.02,
        "attitude_sensor.angle_noise_std_deg": 0.3,
        "attitude_sensor.rate_noise_std_degps": 0.2,
        "waves.hs_m": 0.6,
        "waves.tp_s": 8.0,
    },
    "Kalman navigation, realistic DVL with fish, current": {
        "duration_s": 150.0,
        "seed": 4,
        "navigation.estimator": "kalman",
        "dvl.range_noise_std_m": 0.02,
        "dvl.velocity_noise_std_mps": 0.01,
        "dvl.ping_loss_probability": 0.05,
        "dvl.jump_probability": 0.02,
        "dvl.fish_density": 0.5,
        "current.speed_mps": 0.3,
        "current.toward_deg": 45.0,
    },
    "all SMC, basin": {
        "duration_s": 80.0,
        "net": {"kind": "basin"},
        "vehicle.position_ned_m": [1.0, 2.0, 2.0],
        "vehicle.euler_deg": [0.0, 0.0, -90.0],
        "guidance.depth_m": 2.0,
        "guidance.distance_m": 1.5,
        "guidance.speed_mps": 0.2,
        "control.heading": "smc",
        "control.depth": "smc",
        "control.surge": "smc",
        "control.sway": "smc",
        "metrics.settle_s": 0.0,
    },
    "seakeeping: wave filter, current feedforward, adaptive margin; thesis laws, current and waves": {
        "duration_s": 150.0,
        "control.heading": "smc",
        "control.depth": "sta",
        "control.surge": "sta",
        "control.sway": "sta",
        "current.speed_mps": 0.35,
        "current.toward_deg": 90.0,
        "waves.hs_m": 1.0,
        "waves.tp_s": 7.0,
        "seakeeping.wave_filter": True,
        "seakeeping.current_feedforward": True,
        "seakeeping.adaptive_distance": True,
    },
    "seakeeping: surge priority, current speed-up, governor on surge; thesis case": {
        "duration_s": 150.0,
        "control.heading": "smc",
        "control.depth": "sta",
        "control.surge": "sta",
        "control.sway": "sta",
        "current.speed_mps": 0.35,
        "current.toward_deg": 90.0,
        "waves.hs_m": 1.0,
        "waves.tp_s": 16.0,
        "guidance.lookahead_m": 0.4,
        "seakeeping.current_feedforward": True,
        "seakeeping.surge_priority": True,
        "seakeeping.sway_share": 0.3,
        "seakeeping.governor_surge_only": True,
        "seakeeping.current_speedup": True,
    },
    "wall to port, relative velocity with integral action": {
        "duration_s": 90.0,
        "net": {"kind": "wall"},
        "vehicle.position_ned_m": [0.0, -4.0, 6.0],
        "vehicle.euler_deg": [0.0, 0.0, 90.0],
        "guidance.direction": "port",
        "guidance.relative_velocity": True,
        "guidance.sigma": 0.05,
        "current.speed_mps": 0.2,
        "current.toward_deg": 30.0,
        "metrics.settle_s": 0.0,
    },
    "DVL blackout 40-52 s and a beam stuck at 2 m from 70 s, raw fit, then a current step": {
        "duration_s": 120.0,
        "faults.dvl_blackout_s": [40.0, 52.0],
        "faults.dvl_stuck_beam": 3,
        "faults.dvl_stuck_from_s": 70.0,
        "faults.current_step_at_s": 90.0,
        "faults.current_step_speed_mps": 0.3,
        "faults.current_step_toward_deg": 120.0,
    },
    "DVL frozen from 50 s, Kalman navigation (it detects the repeats)": {
        "duration_s": 80.0,
        "navigation.estimator": "kalman",
        "faults.dvl_frozen_from_s": 50.0,
    },
    "NaN ranges and velocity flagged valid 45-50 s, raw fit": {
        "duration_s": 70.0,
        "faults.dvl_nan_s": [45.0, 50.0],
    },
    "thruster 2 failed from 40 s: the world stops it, the brain re-allocates on its ESC report": {
        "duration_s": 90.0,
        "faults.thruster_failed": 2,
        "faults.thruster_failed_from_s": 40.0,
    },
    # reference tracking in the cage (velocity from the net track): the laws with the references'
    # rates and accelerations fed forward (PID's M_ii x_dd_d, the heading's psi_dot_d and psi_dd_d)
    "reference tracking: steps of every DOF, PID": {
        "task": "reference_tracking",
        "duration_s": 60.0,
        **{f"references.{d}.kind": "step" for d in ("heading", "depth", "surge", "sway")},
        **{f"references.{d}.t0_s": 10.0 for d in ("heading", "depth", "surge", "sway")},
        "references.heading.offset_deg": 67.5,  # facing the net, as the vehicle starts: the DVL sees it
        "references.heading.amplitude_deg": 10.0,
        "references.depth.amplitude_m": 1.0,
        "references.surge.amplitude_mps": 0.1,
        "references.sway.amplitude_mps": 0.1,
        "metrics.settle_s": 0.0,
    },
    "reference tracking: sines (the feedforward), a heading pulse train, STA depth and sway": {
        "task": "reference_tracking",
        "duration_s": 60.0,
        "references.heading.kind": "pulse",
        "references.heading.offset_deg": 67.5,
        "references.heading.amplitude_deg": 10.0,
        "references.heading.period_s": 20.0,
        **{f"references.{d}.kind": "sine" for d in ("depth", "surge")},
        **{f"references.{d}.omega_radps": 0.3 for d in ("depth", "surge")},
        "references.depth.amplitude_m": 0.5,
        "references.surge.amplitude_mps": 0.1,
        "control.depth": "sta",
        "control.sway": "sta",
        "metrics.settle_s": 0.0,
    },
    "beam stuck at 1.5 m from 40 s, Kalman navigation (its gate)": {
        "duration_s": 100.0,
        "navigation.estimator": "kalman",
        "faults.dvl_stuck_beam": 2,
        "faults.dvl_stuck_range_m": 1.5,
        "faults.dvl_stuck_from_s": 40.0,
    },
}


def _same_value(a, b) -> bool:
    if isinstance(a, bool) or isinstance(b, bool) or isinstance(a, str) or isinstance(b, str):
        return a == b
    if isinstance(a, int | float) and isinstance(b, int | float):
        return (math.isnan(a) and math.isnan(b)) or abs(a - b) <= TOL
    if isinstance(a, list | tuple) and isinstance(b, list | tuple):
        return len(a) == len(b) and all(_same_value(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_same_value(a[k], b[k]) for k in a)
    return a == b


@pytest.mark.parametrize("changes", CASES.values(), ids=CASES.keys())
def test_compiled_and_reference_logs_agree_column_by_column(changes):
    """Every logged column of the two engines: floats to 1e-9 with NaN in the same rows,
    string columns equal; and every metric but the engine-dependent ones."""
    _assert_same_run(*_both(netpen.default_scenario().with_changes(**changes)))


INSPECTIONS = {
    # the main job: realistic DVL with fish, Kalman navigation, current and waves (dive,
    # search, acquire, follow, the water-current notes)
    "default inspection, first 600 s": {"duration_s": 600.0},
    # a whole mission that ends (done at the surface): two bands in calm water, raw plane fit
    "two bands, calm, raw fit, to the surface": {
        "mission.depths_m": [3.0, 5.0],
        "current.speed_mps": 0.0,
        "waves.hs_m": 0.0,
        "navigation.estimator": "none",
    },
    # a hung DVL in the first band: detected, abort to the surface
    "DVL frozen from 120 s": {"duration_s": 300.0, "faults.dvl_frozen_from_s": 120.0},
    # a thruster lost in the first band: escape from the net, surface
    "thruster 3 failed from 150 s": {
        "duration_s": 300.0,
        "faults.thruster_failed": 3,
        "faults.thruster_failed_from_s": 150.0,
    },
    # NaN fields flagged valid in the first band: ignored, noted once (at the message's time)
    "NaN ranges and velocity 200-205 s": {"duration_s": 260.0, "faults.dvl_nan_s": [200.0, 205.0]},
    # a long blackout in the first band: coasting on the last thrust, then the saturation abort
    "DVL blackout 250-290 s in the first band (coasting, then the saturation abort)": {
        "duration_s": 400.0,
        "faults.dvl_blackout_s": [250.0, 290.0],
    },
}


# scenarios of their own: path following in open water (positioning and the navigation DVL), and
# nets the world holds as triangles (a cage the current deforms, a net from a mesh file)
OPEN_WATER = {
    "net": {"kind": "wall", "point_ne_m": [2000.0, 0.0], "bearing_deg": 90.0},
    "nav_dvl.enabled": True,
    "positioning.enabled": True,
    "vehicle.position_ned_m": [0.0, 5.0, 6.0],
    "vehicle.euler_deg": [0.0, 0.0, -90.0],
    "metrics.settle_s": 0.0,
}
SCENARIOS = {
    "path following: a spline, all SMC, current (the golden case: nav DVL at 10 Hz, positioning)": lambda: (
        golden_cases()["path_spline_smc"]
    ),
    # ... to the path's end ("done"), with integral action (7.10) and the supervisor (7.14)
    "path following: straight lines, noisy positioning and nav DVL, relative velocity, PID": lambda: (
        netpen.default_scenario().with_changes(
            task="path_following",
            duration_s=90.0,
            seed=3,
            **{
                **OPEN_WATER,
                "vehicle.position_ned_m": [0.0, 1.0, 6.0],
                "vehicle.euler_deg": [0.0, 0.0, -120.0],
            },
            **{"path.waypoints_ne_m": [[0.0, 0.0], [6.0, -4.0], [12.0, 0.0]], "path.kind": "line"},
            **{"positioning.noise_std_m": 0.3, "nav_dvl.velocity_noise_std_mps": 0.01},
            **{"guidance.relative_velocity": True, "guidance.sigma": 0.05, "guidance.speed_mps": 0.3},
            **{"current.speed_mps": 0.1, "current.toward_deg": 300.0},
            **{"guidance.speed_supervisor.enabled": True},
        )
    ),
    "a cage deformed by a 0.2 m/s current with sagging walls (a meshed world net)": lambda: (
        netpen.default_scenario().with_changes(
            duration_s=60.0, **{"net.current_deformation": True, "current.speed_mps": 0.2, "net.sag_m": 0.5}
        )
    ),
    "a net from a mesh file (examples/mesh-cage.toml), waves": lambda: _mesh_file(),
    # the net models of chapter 6: the curved path through the past, present and future planes
    # (6.16)-(6.22) with the feedforward (7.12) and the comparison of Fig. 10.1 (the golden case) ...
    "the curved net model, feedforward and the comparison (the golden case)": lambda: golden_cases()[
        "cage_curved_feedforward"
    ],
    # ... and the plane with the feedforward, travelling to port (the other leading beams), in a
    # current with waves and a realistic DVL, the curved crosstrack logged alongside
    "the plane with feedforward to port, comparing the curved path; current, waves, realistic DVL": lambda: (
        netpen.default_scenario().with_changes(
            duration_s=120.0,
            **{"guidance.direction": "port", "guidance.feedforward_rho_m": 0.5},
            **{"guidance.compare_net_models": True, "guidance.along_track_gain_m": 0.4},
            **{"current.speed_mps": 0.25, "current.toward_deg": 45.0, "waves.hs_m": 0.6, "waves.tp_s": 8.0},
            **{"dvl.range_noise_std_m": 0.02, "dvl.ping_loss_probability": 0.05, "dvl.fish_density": 0.5},
        )
    ),
    # the hit map (brain/net_map.py): the ring of pings, the dead reckoning, the current and ahead
    # lines, the nearer one steering (the golden case, with the heading offset) ...
    "the map net model with a heading offset (the golden case)": lambda: golden_cases()["cage_map_lookahead"],
    # ... and travelling to port (the other leading beams) on the Kalman estimator (the raw fit kept
    # for the map) with a short memory, in a current with waves and a realistic DVL
    "the map net model to port, Kalman estimator, 8 s memory; current, waves, realistic DVL": lambda: (
        netpen.default_scenario().with_changes(
            duration_s=120.0,
            seed=5,
            **{"guidance.net_model": "map", "guidance.direction": "port", "guidance.map_memory_s": 8.0},
            **{"navigation.estimator": "kalman"},
            **{"current.speed_mps": 0.25, "current.toward_deg": 150.0, "waves.hs_m": 0.6, "waves.tp_s": 8.0},
            **{"dvl.range_noise_std_m": 0.02, "dvl.ping_loss_probability": 0.05, "dvl.fish_density": 0.5},
        )
    ),
}


def _mesh_file():
    pytest.importorskip("trimesh")  # loading a mesh file needs it (pip install 'netpen[mesh]')
    return load_scenario(EXAMPLES / "mesh-cage.toml").with_changes(
        duration_s=60.0, **{"waves.hs_m": 0.6, "waves.tp_s": 8.0}
    )


@pytest.mark.parametrize("make", SCENARIOS.values(), ids=SCENARIOS.keys())
def test_compiled_and_reference_agree_on_paths_and_meshed_nets(make):
    _assert_same_run(*_both(make()))


@pytest.mark.parametrize("changes", INSPECTIONS.values(), ids=INSPECTIONS.keys())
def test_compiled_and_reference_inspections_agree(changes):
    from netpen.scenario import default_inspection_scenario

    # mission timing (plan "fastest" in the default inspection) is python-only; there it keeps the
    # planned order and direction (tests/brain/test_mission_timing.py): "fixed" flies the same mission
    ref, fast = _both(default_inspection_scenario().with_changes(**{"mission.plan": "fixed", **changes}))
    _assert_same_run(ref, fast)
    assert ref.metrics["mission_events"] == fast.metrics["mission_events"]


def _assert_same_run(ref, fast) -> None:
    assert ref.log.column_names == fast.log.column_names
    assert ref.log.num_rows == fast.log.num_rows > 0
    assert set(KNOWN_COLUMN_DIFFERENCES) <= set(ref.log.column_names)
    compared = 0
    for name in ref.log.column_names:
        if name in KNOWN_COLUMN_DIFFERENCES:
            continue
        a, b = ref.column(name), fast.column(name)
        if a.dtype.kind == "O" or b.dtype.kind == "O":
            assert list(a) == list(b), name
        else:
            a, b = a.astype(float), b.astype(float)
            assert np.array_equal(np.isnan(a), np.isnan(b)), name
            finite = ~np.isnan(a)
            if finite.any():  # (s and alpha exist only for the sliding laws)
                gap = a[finite] - b[finite]
                if name.endswith("_rad"):  # an angle at the wrap is +pi in one engine, -pi in the other
                    gap = np.angle(np.exp(1j * gap))
                assert np.max(np.abs(gap)) <= TOL, name
        compared += 1
    assert compared == len(ref.log.column_names) - len(KNOWN_COLUMN_DIFFERENCES)
    assert ref.metrics.keys() == fast.metrics.keys()
    for key in ref.metrics.keys() - ENGINE_DEPENDENT_METRICS.keys():
        assert _same_value(ref.metrics[key], fast.metrics[key]), (key, ref.metrics[key], fast.metrics[key])
    assert ref.metrics["engine"] == "python" and fast.metrics["engine"] == "compiled"


@pytest.mark.parametrize(
    "changes, field",
    [
        ({"mission.plan": "fastest"}, "mission.plan"),
        ({"operator": [{"t_s": 5.0, "command": "hold"}]}, "operator"),
    ],
)
def test_what_the_compiled_engine_cannot_run_is_named(changes, field):
    # refused when the scenario is validated, before anything is built
    with pytest.raises(ScenarioError, match=r"sim\.engine: 'compiled' cannot run this scenario: " + field):
        netpen.default_scenario().with_changes(**{**changes, "sim.engine": "compiled", "duration_s": 1.0})
