"""Scenario -> (world, brain). The only place that knows both halves' constructors."""

from __future__ import annotations

import math

import numpy as np

from netpen.brain.brain import BrainConfig, NetFollowingBrain
from netpen.brain.control import THESIS_PID_GAINS
from netpen.brain.guidance import GuidanceParams, SpeedGovernorParams
from netpen.dvl_geometry import DvlGeometry
from netpen.scenario import Scenario
from netpen.vehicle_config import VehicleConfig, load_vehicle_config
from netpen.world.current import ConstantCurrent
from netpen.world.nets import Net, basin_net, cage_net, wall_net
from netpen.world.sensors import AttitudeSensor, DepthSensor, DvlSensor
from netpen.world.world import World

# Independent noise streams per sensor, all derived from the scenario seed.
_STREAMS = ("dvl", "depth", "attitude")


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
    return cage_net(
        n.center_ne_m, n.circumference_m, n.moorings, n.kink_deg, n.wall_depth_m, n.bottom_depth_m
    )


def dvl_geometry(s: Scenario, vehicle: VehicleConfig) -> DvlGeometry:
    return DvlGeometry(math.radians(s.dvl.beam_angle_deg), np.array(vehicle.p_dvl_b_m))


def build_world(s: Scenario, vehicle: VehicleConfig | None = None) -> World:
    vehicle = vehicle or load_vehicle_config(s.vehicle.preset)
    rngs = dict(
        zip(
            _STREAMS,
            (np.random.default_rng(q) for q in np.random.SeedSequence(s.seed).spawn(3)),
            strict=True,
        )
    )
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
        ),
        depth_sensor=DepthSensor(s.depth_sensor.noise_std_m, rngs["depth"]),
        attitude_sensor=AttitudeSensor(
            math.radians(s.attitude_sensor.angle_noise_std_deg),
            math.radians(s.attitude_sensor.rate_noise_std_degps),
            rngs["attitude"],
        ),
        eta0=eta0,
    )


def build_brain(s: Scenario, vehicle: VehicleConfig | None = None) -> NetFollowingBrain:
    vehicle = vehicle or load_vehicle_config(s.vehicle.preset)
    g = s.guidance
    gains = {
        dof: THESIS_PID_GAINS[dof].with_overrides(**getattr(s.control.gains, dof).model_dump())
        for dof in THESIS_PID_GAINS
    }
    return NetFollowingBrain(
        BrainConfig(
            vehicle=vehicle,
            dvl=dvl_geometry(s, vehicle),
            guidance=GuidanceParams(g.distance_m, g.speed_mps, g.depth_m, g.direction, g.lookahead_m),
            control_hz=s.sim.control_hz,
            gains=gains,
            speed_governor=SpeedGovernorParams(enabled=g.thrust_limited_speed),
        )
    )
