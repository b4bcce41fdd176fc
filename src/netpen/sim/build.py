"""Scenario -> (world, brain). The only place that knows both halves' constructors."""

from __future__ import annotations

import math

import numpy as np

from netpen.brain.brain import Brain, BrainConfig
from netpen.brain.control import DOFS
from netpen.brain.estimator import EstimatorParams
from netpen.brain.guidance import GuidanceParams, SpeedGovernorParams, SupervisorParams
from netpen.brain.mission import CameraConfig, MissionParams, depth_bands
from netpen.brain.paths import Path
from netpen.brain.references import ReferenceSchedule, Signal
from netpen.brain.sea import SeaParams
from netpen.dvl_geometry import DvlGeometry
from netpen.scenario import Scenario
from netpen.vehicle_config import VehicleConfig
from netpen.world.current import ConstantCurrent
from netpen.world.nets import Net, basin_net, cage_net, wall_net
from netpen.world.sensors import (
    AttitudeSensor,
    DepthSensor,
    DvlFaults,
    DvlImperfections,
    DvlSensor,
    NavigationDvl,
    PositionSensor,
)
from netpen.world.vehicle import vehicle_with_error
from netpen.world.waves import WaveComponents
from netpen.world.world import World, WorldFaults

# Independent random streams, all derived from the scenario seed; appending a
# stream never changes the others.
_STREAMS = ("dvl", "depth", "attitude", "waves", "nav_dvl", "positioning")


def build_net(s: Scenario) -> Net:
    n = s.net
    if n.kind == "wall":
        return wall_net(n.point_ne_m, n.bearing_deg)
    if n.kind == "basin":
        return basin_net(
            n.origin_ne_m,
            n.length_m,
            n.width_m,
            n.depth_m,
            n.corner_deg,
            n.corner_at_m,
            n.rotation_deg,
        )
    if n.kind == "mesh":
        from netpen.world.mesh_net import mesh_from_file

        return mesh_from_file(n.path, n.scale, n.offset_ned_m, n.z_up)
    cage = cage_net(
        n.center_ne_m, n.circumference_m, n.moorings, n.kink_deg, n.wall_depth_m, n.bottom_depth_m
    )
    if not (n.current_deformation or n.sag_m > 0):
        return cage
    from netpen.world.mesh_net import cage_mesh, deformed_cage

    speed = s.current.speed_mps if n.current_deformation else 0.0
    return (
        deformed_cage(cage, speed, s.current.toward_deg, sag_m=n.sag_m, moorings=n.moorings)
        if speed > 0
        else (cage_mesh(cage, sag_m=n.sag_m, moorings=n.moorings))
    )


def dvl_geometry(s: Scenario, vehicle: VehicleConfig) -> DvlGeometry:
    return DvlGeometry(math.radians(s.dvl.beam_angle_deg), np.array(vehicle.p_dvl_b_m))


def world_vehicle(s: Scenario, described: VehicleConfig | None = None) -> VehicleConfig:
    """The world's vehicle (the truth the plant simulates): [vehicle]'s description
    (``described``, or read from the scenario) scaled by [world.vehicle_error]."""
    return vehicle_with_error(described or s.vehicle.config(), **s.world.vehicle_error.factors())


def brain_vehicle(s: Scenario) -> VehicleConfig:
    """The brain's vehicle model: [brain]'s own file (default: the world's file, unscaled),
    read into a new object that the world never holds."""
    return s.brain_vehicle_config()


def build_world(s: Scenario, vehicle: VehicleConfig | None = None) -> World:
    """The world of scenario ``s``; ``vehicle`` is [vehicle]'s description if the caller
    has it loaded already (None: read it), before [world.vehicle_error] scales it."""
    vehicle = world_vehicle(s, vehicle)
    seeds = np.random.SeedSequence(s.seed).spawn(len(_STREAMS))
    rngs = {name: np.random.default_rng(q) for name, q in zip(_STREAMS, seeds, strict=True)}
    w = s.waves
    waves = WaveComponents.jonswap_sea(w.hs_m, w.tp_s, w.gamma, w.toward_deg, w.components, rngs["waves"])
    eta0 = np.array([*s.vehicle.position_ned_m, *np.radians(s.vehicle.euler_deg)])
    return World(
        vehicle=vehicle,
        net=build_net(s),
        current=ConstantCurrent(s.current.speed_mps, s.current.toward_deg),
        dvl=DvlSensor(
            dvl_geometry(s, vehicle),
            s.dvl.max_range_m,
            s.dvl.blanking_m,
            s.dvl.range_noise_std_m,
            s.dvl.velocity_noise_std_mps,
            rngs["dvl"],
            water_track=s.dvl.water_track,
            imperfections=DvlImperfections(
                s.dvl.range_noise_per_m,
                s.dvl.ping_loss_probability,
                s.dvl.jump_probability,
                s.dvl.jump_std_m,
                s.dvl.fish_density,
            ),
            faults=_dvl_faults(s),
        ),
        depth_sensor=DepthSensor(s.depth_sensor.noise_std_m, rngs["depth"]),
        attitude_sensor=AttitudeSensor(
            math.radians(s.attitude_sensor.angle_noise_std_deg),
            math.radians(s.attitude_sensor.rate_noise_std_degps),
            rngs["attitude"],
        ),
        eta0=eta0,
        waves=waves,
        nav_dvl=NavigationDvl(s.nav_dvl.velocity_noise_std_mps, rngs["nav_dvl"])
        if s.nav_dvl.enabled
        else None,
        positioning=PositionSensor(s.positioning.noise_std_m, rngs["positioning"])
        if s.positioning.enabled
        else None,
        faults=WorldFaults(
            thruster_failed=s.faults.thruster_failed - 1 if s.faults.thruster_failed is not None else None,
            thruster_failed_from_s=s.faults.thruster_failed_from_s,
            current_step_at_s=s.faults.current_step_at_s,
            current_step=ConstantCurrent(s.faults.current_step_speed_mps, s.faults.current_step_toward_deg),
        ),
    )


def _dvl_faults(s: Scenario) -> DvlFaults:
    f = s.faults
    return DvlFaults(
        frozen_from_s=f.dvl_frozen_from_s,
        blackout_s=tuple(f.dvl_blackout_s) if f.dvl_blackout_s else None,
        stuck_beam=f.dvl_stuck_beam - 1 if f.dvl_stuck_beam is not None else None,
        stuck_range_m=f.dvl_stuck_range_m,
        stuck_from_s=f.dvl_stuck_from_s,
        nan_s=tuple(f.dvl_nan_s) if f.dvl_nan_s else None,
    )


def _signal(spec, unit_suffix: str, scale: float = 1.0) -> Signal:
    return Signal(
        spec.kind,
        scale * getattr(spec, f"offset_{unit_suffix}"),
        scale * getattr(spec, f"amplitude_{unit_suffix}"),
        spec.t0_s,
        spec.omega_radps,
        spec.period_s,
    )


def build_brain(s: Scenario) -> Brain:
    """The brain of scenario ``s``, with its own vehicle model (:func:`brain_vehicle`): it
    takes no vehicle from the caller, so the world's truth cannot reach it."""
    vehicle = brain_vehicle(s)
    g = s.guidance
    sup = g.speed_supervisor
    r = s.references
    return Brain(
        BrainConfig(
            vehicle=vehicle,
            dvl=dvl_geometry(s, vehicle),
            guidance=GuidanceParams(
                g.distance_m,
                g.speed_mps,
                g.depth_m,
                g.direction,
                g.lookahead_m,
                g.feedforward_rho_m,
                g.sigma,
                g.relative_velocity,
                SupervisorParams(sup.enabled, sup.mode, sup.e_tol, sup.e_max, tuple(sup.q)),
                math.radians(g.look_ahead_yaw_deg),
            ),
            control_hz=s.sim.control_hz,
            task=s.task,
            controllers={
                dof: (getattr(s.control, dof), getattr(s.control.gains, dof).given()) for dof in DOFS
            },
            net_model=g.net_model,
            along_track_gain_m=g.along_track_gain_m,
            map_memory_s=g.map_memory_s,
            compare_net_models=g.compare_net_models,
            path=Path(s.path.waypoints_ne_m, s.path.kind) if s.task == "path_following" else None,
            path_heading_offset_rad=math.radians(g.heading_offset_deg),
            references=ReferenceSchedule(
                _signal(r.heading, "deg", math.pi / 180),
                _signal(r.depth, "m"),
                _signal(r.surge, "mps"),
                _signal(r.sway, "mps"),
            ),
            speed_governor=SpeedGovernorParams(enabled=g.thrust_limited_speed),
            estimator=(
                EstimatorParams(
                    s.navigation.range_sigma_m,
                    s.navigation.beam_gate_m,
                    coast_limit_s=s.navigation.coast_limit_s,
                )
                if s.navigation.estimator == "kalman"
                else None
            ),
            mission=_mission(s),
            camera=camera_config(s),
            sea=sea_params(s),
        )
    )


def sea_params(s: Scenario) -> SeaParams:
    """The [seakeeping] table as the sea laws' switches and tuning; the brain fills in what its own
    vehicle and camera say (damping, reverse thrust, the margin's bound)."""
    k = s.seakeeping
    zeta_p = k.notch_width
    return SeaParams(
        wave_filter=k.wave_filter,
        current_feedforward=k.current_feedforward,
        filter_velocity=k.filter_velocity,
        adaptive_distance=k.adaptive_distance,
        surge_priority=k.surge_priority,
        sway_share=k.sway_share,
        governor_surge_only=k.governor_surge_only,
        current_speedup=k.current_speedup,
        max_speedup=k.max_speedup,
        max_period_s=k.max_period_s,
        notch_zeta_zero=k.notch_depth * zeta_p,
        notch_zeta_pole=zeta_p,
        reserve=k.thrust_reserve,
        safety=k.margin_safety,
        lookahead_deg=k.margin_lookahead_deg,
        raise_mps=k.margin_raise_mps,
        lower_mps=k.margin_lower_mps,
    )


def camera_config(s: Scenario) -> CameraConfig:
    c = s.camera
    return CameraConfig(c.hfov_deg, c.vfov_deg, c.min_range_m, c.max_range_m)


def _mission(s: Scenario) -> MissionParams:
    """The [mission] table as the supervisor's parameters (every scenario key is one of them)."""
    m = s.mission.model_dump()
    return MissionParams(**{**m, "depths_m": tuple(m["depths_m"])})


def mission_bands(s: Scenario) -> list[float]:
    """The inspection's depth bands (m), as the brain's supervisor plans them."""
    return depth_bands(_mission(s), camera_config(s), s.guidance.distance_m)
