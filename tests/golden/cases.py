"""The golden-log cases: one short scenario per task and feature of the brain.

``python -m tests.golden.freeze`` runs each on the reference (python) engine and writes
``tests/golden/<case>.parquet``; ``tests/sim/test_golden.py`` runs them again and compares
every logged column. Frozen before the GNC was rewritten once; a later
change of behaviour re-freezes them in the commit that explains it.
"""

from __future__ import annotations

from pathlib import Path

from netpen.scenario import Scenario, default_inspection_scenario, default_scenario, load_scenario

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
STEPS = {
    **{f"references.{d}.kind": "step" for d in ("heading", "depth", "surge", "sway")},
    **{f"references.{d}.t0_s": 10.0 for d in ("heading", "depth", "surge", "sway")},
    "references.heading.amplitude_deg": 90.0,
    "references.depth.amplitude_m": 2.0,
    "references.surge.amplitude_mps": 0.2,
    "references.sway.amplitude_mps": 0.2,
}
OPEN_WATER = {
    "net": {"kind": "wall", "point_ne_m": [2000.0, 0.0], "bearing_deg": 90.0},
    "nav_dvl.enabled": True,
    "nav_dvl.rate_hz": 10.0,
    "positioning.enabled": True,
    "vehicle.position_ned_m": [0.0, 5.0, 6.0],
    "vehicle.euler_deg": [0.0, 0.0, -90.0],
    "metrics.settle_s": 0.0,
}
REALISTIC_DVL = {
    "dvl.range_noise_std_m": 0.02,
    "dvl.velocity_noise_std_mps": 0.01,
    "dvl.ping_loss_probability": 0.05,
    "dvl.jump_probability": 0.02,
    "dvl.fish_density": 0.5,
    "depth_sensor.noise_std_m": 0.01,
    "attitude_sensor.angle_noise_std_deg": 0.2,
}
# the seakeeping additions are on in the default inspection; the goldens were frozen
# without them
SEAKEEPING_OFF = {
    "seakeeping.wave_filter": False,
    "seakeeping.current_feedforward": False,
    "seakeeping.adaptive_distance": False,
    "seakeeping.surge_priority": False,
    "seakeeping.current_speedup": False,
}
# mission timing and the steps along the net are on in the default inspection; the
# goldens were frozen without them
# ... and without the default inspection's heading offset (both came after the goldens)
MISSION_TIMING_OFF = {
    "mission.plan": "fixed",
    "mission.steps_along_net": False,
    "guidance.look_ahead_yaw_deg": 0.0,
}
THESIS_CONTROL = {
    "control.heading": "smc",
    "control.depth": "sta",
    "control.surge": "sta",
    "control.sway": "sta",
}


def _faulted(**changes) -> Scenario:
    return default_inspection_scenario().with_changes(
        **{"duration_s": 300.0, "mission.depths_m": [3.0], **SEAKEEPING_OFF, **MISSION_TIMING_OFF, **changes}
    )


def cases() -> dict[str, Scenario]:
    """Every case by name (each is a few minutes of simulated time at most)."""
    cage = default_scenario().with_changes(duration_s=120.0)
    return {
        "cage_pid": cage,
        "cage_port_current": load_scenario(EXAMPLES / "cage-port-current.toml").with_changes(
            duration_s=120.0
        ),
        "basin_trial": load_scenario(EXAMPLES / "basin-trial.toml"),
        "cage_thesis_current_waves": cage.with_changes(
            **THESIS_CONTROL,
            **{"current.speed_mps": 0.35, "current.toward_deg": 90.0, "waves.hs_m": 1.0, "waves.tp_s": 16.0},
        ),
        "cage_shtessel_supervisor": cage.with_changes(
            **{"control.surge": "sta-shtessel", "control.sway": "sta-shtessel", "control.heading": "smc"},
            **{"guidance.speed_supervisor.enabled": True, "guidance.speed_supervisor.mode": "thesis"},
        ),
        "wall_port_ilos": load_scenario(EXAMPLES / "wall.toml").with_changes(
            duration_s=120.0,
            **{"guidance.direction": "port", "guidance.relative_velocity": True, "guidance.sigma": 0.05},
            **{"current.speed_mps": 0.3, "current.toward_deg": 90.0},
        ),
        "cage_curved_feedforward": cage.with_changes(
            **{
                "guidance.net_model": "curved",
                "guidance.feedforward_rho_m": 1.0,
                "guidance.compare_net_models": True,
            }
        ),
        "cage_map_lookahead": cage.with_changes(
            **{"guidance.net_model": "map", "guidance.look_ahead_yaw_deg": 10.0}
        ),
        "cage_kalman_realistic_dvl": cage.with_changes(**REALISTIC_DVL, **{"navigation.estimator": "kalman"}),
        "cage_raw_fit_realistic_dvl": cage.with_changes(**REALISTIC_DVL),
        "deformed_cage": cage.with_changes(
            duration_s=60.0, **{"net.current_deformation": True, "current.speed_mps": 0.2, "net.sag_m": 0.5}
        ),
        "path_spline_smc": default_scenario().with_changes(
            task="path_following",
            duration_s=120.0,
            **OPEN_WATER,
            **{f"control.{d}": "smc" for d in ("heading", "depth", "surge", "sway")},
            **{"path.waypoints_ne_m": [[0.0, 0.0], [25.0, -25.0], [50.0, 0.0]], "path.kind": "spline"},
            **{"current.speed_mps": 0.2, "current.toward_deg": 45.0},
        ),
        "reference_steps_pid": default_scenario().with_changes(
            task="reference_tracking", duration_s=60.0, **OPEN_WATER, **STEPS
        ),
        "reference_steps_sta": default_scenario().with_changes(
            task="reference_tracking",
            duration_s=60.0,
            **OPEN_WATER,
            **STEPS,
            **{f"control.{d}": "sta" for d in ("heading", "depth", "surge", "sway")},
        ),
        "inspection_first_600_s": default_inspection_scenario().with_changes(
            duration_s=600.0, **SEAKEEPING_OFF, **MISSION_TIMING_OFF
        ),
        "inspection_dvl_frozen": _faulted(**{"faults.dvl_frozen_from_s": 150.0}),
        "inspection_thruster_failed": _faulted(
            **{"faults.thruster_failed": 2, "faults.thruster_failed_from_s": 150.0}
        ),
        "inspection_blackout_nan_stuck": _faulted(
            **{
                "faults.dvl_blackout_s": [120.0, 130.0],
                "faults.dvl_nan_s": [160.0, 165.0],
                "faults.dvl_stuck_beam": 3,
                "faults.dvl_stuck_from_s": 200.0,
                "faults.current_step_at_s": 240.0,
                "faults.current_step_speed_mps": 0.45,
            }
        ),
    }
