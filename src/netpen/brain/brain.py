"""The net-following brain: navigation -> guidance -> control -> allocation.

It receives sensor messages (``handle``) and, once per control period,
``step`` returns thruster commands. ``telemetry`` exposes its internal values
for the log. It never sees simulator truth.

Decisions documented here:
- Heading derivative is taken on the measurement (x~_dot = r): psi_d comes from
  a plane fit that changes in steps at every ping, and differentiating it would
  kick the yaw thrusters. Net following passes no reference accelerations
  (their finite differences are ping-rate steps); the controllers accept them
  for smooth references.
- When the thrusters saturate, along-net speed yields to distance keeping
  (:class:`~netpen.brain.guidance.ThrustLimitedSpeed`); switch it off with
  ``guidance.thrust_limited_speed = false`` for the thesis's plain (7.2).
- Velocity for surge/sway control is the DVL's bottom-track velocity moved to
  the CO with the gyro rates: v_CO = v_dvl - omega x r_dvl.
- Fewer than three valid beams: hold the last net estimate (phase "hold").
  No fit for longer than ``net_timeout_s``: stop along-net motion and hover
  on the last heading (phase "lost"). No fit yet: hover (phase "wait").
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from netpen.brain.allocation import ThrustAllocator
from netpen.brain.control import THESIS_PID_GAINS, PidController, PidGains
from netpen.brain.guidance import (
    GuidanceParams,
    NetFollowingGuidance,
    SpeedGovernorParams,
    ThrustLimitedSpeed,
)
from netpen.brain.navigation import NetPlaneEstimator
from netpen.dvl_geometry import DvlGeometry
from netpen.frames import cross3, wrap_angle
from netpen.messages import (
    AttitudeMessage,
    DepthMessage,
    DvlMessage,
    SensorMessage,
    ThrusterCommand,
)
from netpen.vehicle_config import VehicleConfig

PHASES = ("init", "wait", "follow", "hold", "lost")


@dataclass(frozen=True)
class BrainConfig:
    vehicle: VehicleConfig
    dvl: DvlGeometry
    guidance: GuidanceParams
    control_hz: float = 10.0
    gains: dict[str, PidGains] = field(default_factory=lambda: dict(THESIS_PID_GAINS))
    net_timeout_s: float = 3.0
    speed_governor: SpeedGovernorParams = field(default_factory=SpeedGovernorParams)


class NetFollowingBrain:
    def __init__(self, config: BrainConfig):
        self.config = config
        self.dt_s = 1.0 / config.control_hz
        M = config.vehicle.M
        self.estimator = NetPlaneEstimator(config.dvl)
        self.guidance = NetFollowingGuidance(config.guidance)
        self.controllers = {
            "heading": PidController(config.gains["heading"], M[5, 5]),
            "depth": PidController(config.gains["depth"], M[2, 2]),
            "surge": PidController(config.gains["surge"], M[0, 0]),
            "sway": PidController(config.gains["sway"], M[1, 1]),
        }
        self.allocator = ThrustAllocator(config.vehicle.thrusters)
        self.governor = ThrustLimitedSpeed(config.speed_governor)
        self.reset()

    def reset(self) -> None:
        self.estimator.reset()
        self.governor.reset()
        for c in self.controllers.values():
            c.reset()
        self._attitude: AttitudeMessage | None = None
        self._depth: DepthMessage | None = None
        self._velocity_b = np.zeros(3)
        self._velocity_t_s = -math.inf
        self._hover_heading: float | None = None
        self._tau_achieved: np.ndarray | None = None
        self.telemetry: dict[str, float | str] = {"phase": "init"}

    # -- messages in ---------------------------------------------------------------------
    def handle(self, msg: SensorMessage) -> None:
        if isinstance(msg, AttitudeMessage):
            self._attitude = msg
        elif isinstance(msg, DepthMessage):
            self._depth = msg
        elif isinstance(msg, DvlMessage):
            self._on_dvl(msg)
        else:
            raise TypeError(f"unknown message type {type(msg).__name__}")

    def _on_dvl(self, msg: DvlMessage) -> None:
        if self._attitude is None:
            return  # cannot place the hits in {n} without attitude
        a = self._attitude
        self.estimator.update(msg, a.roll_rad, a.pitch_rad, a.yaw_rad)
        if msg.velocity_valid:
            omega = np.array([a.p_radps, a.q_radps, a.r_radps])
            self._velocity_b = msg.velocity_d_mps - cross3(omega, self.config.dvl.p_dvl_b_m)
            self._velocity_t_s = msg.t_s

    # -- commands out ---------------------------------------------------------------------
    def step(self, t_s: float) -> ThrusterCommand:
        n_thr = self.config.vehicle.thrusters.count
        if self._attitude is None or self._depth is None:
            self.telemetry = {"phase": "init"}
            return ThrusterCommand(t_s, np.zeros(n_thr))
        att, depth = self._attitude, self._depth
        psi = att.yaw_rad
        est = self.estimator.estimate
        if self._hover_heading is None:
            self._hover_heading = psi
        if est is None:
            phase, refs = "wait", self.guidance.hover(self._hover_heading)
        elif t_s - est.t_fit_s > self.config.net_timeout_s:
            phase, refs = "lost", self.guidance.hover(est.net_heading_rad)
        else:
            phase = "follow" if est.fresh else "hold"
            refs = self.guidance.step(est.distance_m, est.net_heading_rad, psi, self.governor.scale)

        u, v = self._velocity_b[0], self._velocity_b[1]
        applied = self._tau_achieved
        dt = self.dt_s
        c = self.controllers
        tau = np.array(
            [
                c["surge"].step(u - refs.u_d_mps, 0.0, dt, applied=_get(applied, 0)),
                c["sway"].step(v - refs.v_d_mps, 0.0, dt, applied=_get(applied, 1)),
                c["depth"].step(depth.depth_m - refs.depth_d_m, 0.0, dt, applied=_get(applied, 2)),
                c["heading"].step(
                    wrap_angle(psi - refs.psi_d_rad), att.r_radps, dt, applied=_get(applied, 3)
                ),
            ]
        )
        alloc = self.allocator.allocate(tau)
        self._tau_achieved = alloc.tau_achieved
        self.governor.update(alloc.horizontal_scale, dt)
        d_d = self.config.guidance.distance_m
        self.telemetry = {
            "phase": phase,
            "d_est_m": est.distance_m if est is not None else math.nan,
            "ye_est_m": est.distance_m - d_d if est is not None else math.nan,
            "psi_d_rad": refs.psi_d_rad,
            "u_d_mps": refs.u_d_mps,
            "v_d_mps": refs.v_d_mps,
            "depth_d_m": refs.depth_d_m,
            "u_est_mps": float(u),
            "v_est_mps": float(v),
            "beams_used": est.beams_used if est is not None else 0,
            "estimate_age_s": t_s - est.t_fit_s if est is not None else math.nan,
            "tau_cmd_x_n": tau[0],
            "tau_cmd_y_n": tau[1],
            "tau_cmd_z_n": tau[2],
            "tau_cmd_n_nm": tau[3],
            "horizontal_scale": alloc.horizontal_scale,
            "speed_scale": self.governor.scale,
        }
        return ThrusterCommand(t_s, alloc.commands)


def _get(arr: np.ndarray | None, i: int) -> float | None:
    return None if arr is None else float(arr[i])
