"""Scenario -> (world, brain). The only place that knows both halves' constructors."""

from __future__ import annotations

import math

import numpy as np

from netpen.brain.ardusub_mix import MixParams
from netpen.brain.brain import Brain, BrainConfig
from netpen.brain.control import DOFS
from netpen.brain.estimator import EstimatorParams
from netpen.brain.guidance import GuidanceParams, SpeedGovernorParams, SupervisorParams
from netpen.brain.mission_camera import CameraConfig
from netpen.brain.mission_plan import depth_bands
from netpen.brain.mission_records import MissionParams
from netpen.brain.paths import Path
from netpen.brain.references import ReferenceSchedule, Signal
from netpen.brain.safety import SafetyParams
from netpen.brain.sea import SeaParams
from netpen.dvl_geometry import DvlGeometry
from netpen.inspection.payload import InspectionPayload, PayloadConfig, ReactionConfig
from netpen.scenario import Scenario
from netpen.vehicle_config import VehicleConfig
from netpen.world.camera import CameraParams, NetCamera
from netpen.world.current import ConstantCurrent
from netpen.world.damage import BrokenTwine, FishSchool, Fouling, Hole, NetDamage, Rope, random_damage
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
_STREAMS = ("dvl", "depth", "attitude", "waves", "nav_dvl", "positioning", "camera")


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
    net = build_net(s)
    images = camera_images(s)
    return World(
        vehicle=vehicle,
        net=net,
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
        camera=NetCamera(camera_params(s, vehicle)) if images else None,
        damage=build_damage(s, net) if images else None,
        camera_rng=rngs["camera"],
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
            mission_plan=s.mission.plan,
            net_circumference_m=getattr(s.net, "circumference_m", None) if s.net.kind == "cage" else None,
            camera=camera_config(s),
            sea=sea_params(s),
            safety=SafetyParams(
                s.safety.enabled,
                s.safety.min_distance_m,
                s.safety.gamma_per_s,
                s.safety.authority_fraction,
                s.safety.wave_sigmas,
                s.safety.beyond_s,
            ),
            allocation_mix=allocation_mix(s, vehicle),
        )
    )


def allocation_mix(s: Scenario, vehicle) -> MixParams | None:
    """The [allocation] table as the brain's mixer record: ArduSub's mixer on the brain's vehicle
    at the scenario's gains (mode "ardusub"), else None (the thrusters' own limits).

    Parameters
    ----------
    s : Scenario
        The scenario.
    vehicle : VehicleConfig
        The brain's vehicle.

    Returns
    -------
    MixParams or None
        The record for :class:`~netpen.brain.actuation.ControlStage`.

    Raises
    ------
    ValueError
        When ArduSub's factors for the brain's vehicle do not span its [X, Y, Z, N].
    """
    a = s.allocation
    if a.mode != "ardusub":
        return None
    # here, not at the top: the netpen.sil package imports its server, which imports this module
    from netpen.sil.mixer import ArduSubMixer

    mixer = ArduSubMixer(vehicle)
    if not mixer.invertible:
        raise ValueError(
            f"allocation.mode: 'ardusub' needs mixer factors that span the brain's vehicle's [X, Y, Z, N]; "
            f"its {mixer.source} factors do not"
        )
    return mixer.kernel_params(a.js_gain, a.js_throttle_gain)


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
    m = s.mission.model_dump(exclude={"plan"})  # the plan is the brain's (BrainConfig.mission_plan)
    r = m.pop("reaction")  # the supervisor's share of [mission.reaction]; the payload has the rest
    return MissionParams(
        **{**m, "depths_m": tuple(m["depths_m"])},
        react=r["enabled"],
        inspection_distance_m=r["inspection_distance_m"],
        confirm_s=r["confirm_s"],
        max_reactions_per_band=r["max_per_band"],
    )


def mission_bands(s: Scenario) -> list[float]:
    """The inspection's depth bands (m), as the brain's supervisor plans them."""
    return depth_bands(_mission(s), camera_config(s), s.guidance.distance_m)


def camera_images(s: Scenario) -> bool:
    """Whether the run renders camera images: an inspection with [camera] images on (by
    default when [net.damage] is given)."""
    return s.task == "inspection" and s.camera.images_on(getattr(s.net, "damage", None))


def image_height_px(s: Scenario) -> int:
    """Image height (px) from [camera] width_px, hfov_deg and vfov_deg (square pixels)."""
    c = s.camera
    ratio = math.tan(math.radians(c.vfov_deg) / 2) / math.tan(math.radians(c.hfov_deg) / 2)
    return max(16, int(round(c.width_px * ratio)))


def camera_params(s: Scenario, vehicle: VehicleConfig | None = None) -> CameraParams:
    """The world's camera for [camera]: field of view, image size, turbidity and noise; the
    camera sits at the DVL (the nose) of ``vehicle`` (default: [vehicle]'s) and looks along x_b."""
    c = s.camera
    vehicle = vehicle or s.vehicle.config()
    return CameraParams(
        width_px=c.width_px,
        height_px=image_height_px(s),
        hfov_deg=c.hfov_deg,
        position_b_m=tuple(float(v) for v in vehicle.p_dvl_b_m),
        attenuation_per_m=c.attenuation_per_m,
        backscatter=c.backscatter,
        noise_std_dn=c.noise_std_dn,
        seed=s.seed,
    )


def build_damage(s: Scenario, net: Net) -> NetDamage:
    """[net.damage] as the world's :class:`NetDamage`: the explicit items plus the random draw
    (seeded by ``damage.seed``, else the scenario's seed); a clean net without the table."""
    d = getattr(s.net, "damage", None)
    if d is None:
        return NetDamage()
    drawn = random_damage(
        net,
        d.random_holes,
        tuple(d.hole_size_m),
        seed=s.seed if d.seed is None else d.seed,
        distractors=tuple(d.distractors),
        arc_range_m=tuple(d.arc_range_m) if d.arc_range_m else None,
        depth_range_m=tuple(d.depth_range_m) if d.depth_range_m else None,
        n_fouling=d.fouling_patches,
        n_broken=d.broken_twines,
    )
    return NetDamage(
        tuple(Hole(h.arc_m, h.depth_m, h.width_m, h.height_m, h.shape, h.seed) for h in d.holes)
        + drawn.holes,
        tuple(BrokenTwine(b.arc_m, b.depth_m, b.family) for b in d.broken) + drawn.broken,
        tuple(Rope(r.orientation, r.position_m, r.start_m, r.end_m, r.thickness_m, r.albedo) for r in d.ropes)
        + drawn.ropes,
        tuple(Fouling(f.arc_m, f.depth_m, f.radius_m, f.density, f.seed) for f in d.fouling) + drawn.fouling,
        FishSchool(d.fish_density_per_m3),
    )


def build_payload(s: Scenario) -> InspectionPayload:
    """The inspection payload of scenario ``s``: the camera as [camera] describes it, at the nose
    of the brain's vehicle (:func:`brain_vehicle`), its DVL beams for the net's shape, and for a
    cage the design's perimeter and mooring points (:func:`_design_chart`)."""
    vehicle = brain_vehicle(s)
    c = s.camera
    config = PayloadConfig(
        width_px=c.width_px,
        height_px=image_height_px(s),
        hfov_deg=c.hfov_deg,
        camera_b_m=tuple(float(v) for v in vehicle.p_dvl_b_m),
        frame_spacing_m=c.frame_spacing_m,
        max_range_m=c.max_range_m,
        images=camera_images(s),
        reaction=_reaction(s),
        **_design_chart(s),
    )
    return InspectionPayload(config, dvl_geometry(s, vehicle).unit_beams_d(), vehicle.p_dvl_b_m)


def _reaction(s: Scenario) -> ReactionConfig | None:
    """The payload's share of [mission.reaction] (None when off); the travel direction tells it
    which way the odometry grows."""
    r = s.mission.reaction
    if not r.enabled:
        return None
    return ReactionConfig(
        min_confidence=r.min_confidence,
        merge_radius_m=r.merge_radius_m,
        travel_sign=1.0 if s.guidance.direction == "starboard" else -1.0,
        frame_interval_s=r.frame_interval_s,
        inspection_distance_m=r.inspection_distance_m,
    )


def design_cage(s: Scenario) -> Net:
    """The cage as designed (the farm's drawing): [net]'s cage without current deformation or sag."""
    n = s.net
    return cage_net(
        n.center_ne_m, n.circumference_m, n.moorings, n.kink_deg, n.wall_depth_m, n.bottom_depth_m
    )


def _design_chart(s: Scenario) -> dict:
    """What the payload's chart may know of a cage's design: its perimeter and, as landmarks, the
    net normal heading at each mooring point (its bearing from the centre) with its arc. Nothing
    for other nets."""
    if s.net.kind != "cage":
        return {}
    from netpen.world import damage as dmg

    design = design_cage(s)
    c = np.asarray(design.center_ne, float)
    arcs = dmg.mooring_arcs_m(design)
    heads = []
    for a in arcs:
        q = dmg.net_point(design, float(a), 0.0)[:2] - c
        heads.append(math.atan2(q[1], q[0]))
    return {
        "perimeter_m": dmg.perimeter_m(design),
        "landmark_headings_rad": tuple(heads),
        "landmark_arcs_m": tuple(float(a) for a in arcs),
    }
