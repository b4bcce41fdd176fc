"""The brain: navigation -> guidance -> control -> allocation, on messages only.

It receives sensor messages (``handle``) and, once per control period, ``step``
returns thruster commands; ``telemetry`` exposes its internal values for the
log. It never sees simulator truth. Three tasks share the same navigation,
controllers and allocation:

- ``net_following``: the thesis's method; the net model is the single-ping
  plane fit (``plane``), the curved path through the past/present/future planes
  of (6.16) (``curved``), or the multi-ping hit map that anticipates corners
  (``map``, :mod:`netpen.brain.net_map`);
- ``path_following``: a waypoint path (straight lines or a cubic spline) with
  the heading at a chosen angle to it (10.2), on acoustic positioning;
- ``reference_tracking``: time-signal references per DOF (control tests, 10.3).

Decisions documented here:
- Heading error rate is r - psi_d_dot with psi_d_dot from the reference when it
  is known analytically; net following passes 0 (its psi_d changes in steps at
  each ping, differentiating it would kick the yaw thrusters).
- Velocity over ground: the forward DVL's bottom track on the net, moved to the
  CO with the gyro rates (v_CO = v_dvl - omega x r_dvl), else a navigation DVL.
  Relative-velocity guidance (7.10) uses the DVL's water track.
- Depth rate: from the body velocity and attitude; without a velocity, a
  filtered difference of depth readings.
- Fewer than three valid beams: hold the last net estimate (phase "hold"). No
  fit for ``net_timeout_s``: stop along-net motion and hover (phase "lost").
  No fit yet: hover (phase "wait").
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from netpen.brain.allocation import ThrustAllocator
from netpen.brain.control import DOFS, DofError, SmcController, StaController, make_controller
from netpen.brain.current_estimate import WaterCurrentEstimate
from netpen.brain.estimator import EstimatorParams, NetStateEstimator
from netpen.brain.guidance import (
    CrabbingLos,
    GuidanceParams,
    NetFollowingGuidance,
    SpeedGovernorParams,
    ThrustLimitedSpeed,
    crosstrack_from_distance,
    feedforward_crosstrack,
    side_angle,
)
from netpen.brain.mission import CameraConfig, MissionParams, MissionSupervisor
from netpen.brain.navigation import NetPlaneEstimator, leading_beams
from netpen.brain.net_map import NetPointMap
from netpen.brain.paths import Path, curved_path_from_planes
from netpen.brain.references import References, ReferenceSchedule
from netpen.dvl_geometry import DvlGeometry
from netpen.frames import cross3, rotation_from_euler, wrap_angle
from netpen.messages import (
    AttitudeMessage,
    DepthMessage,
    DvlMessage,
    PositionMessage,
    SensorMessage,
    ThrusterCommand,
    ThrusterStatusMessage,
    VelocityMessage,
)
from netpen.vehicle_config import VehicleConfig

TELEMETRY_STRING_KEYS = ("phase", "nav_status")
VELOCITY_TIMEOUT_S = 1.0

# Telemetry keys the brain reports every tick (NaN when not applicable).
TELEMETRY_KEYS = (
    "d_est_m",
    "ye_est_m",
    "psi_d_rad",
    "u_d_mps",
    "v_d_mps",
    "depth_d_m",
    "u_est_mps",
    "v_est_mps",
    "ur_est_mps",
    "vr_est_mps",
    "beams_used",
    "estimate_age_s",
    "tau_cmd_x_n",
    "tau_cmd_y_n",
    "tau_cmd_z_n",
    "tau_cmd_n_nm",
    "horizontal_scale",
    "speed_scale",
    "supervisor_gamma",
    "y_int_m",
    "ye_path_m",
    "velocity_stale",
    "d_fit_m",
    "nav_time_since_fit_s",
    "nav_rejected_beams",
    "mission_band",
    "psi_f_rad",
    "ye_ff_m",
    "ye_curved_m",
    "north_est_m",
    "east_est_m",
    *(f"s_{d}" for d in DOFS),
    *(f"alpha_{d}" for d in DOFS),
)


@dataclass(frozen=True)
class BrainConfig:
    vehicle: VehicleConfig
    dvl: DvlGeometry
    guidance: GuidanceParams
    control_hz: float = 10.0
    task: str = "net_following"
    controllers: dict[str, tuple[str, dict]] = field(default_factory=lambda: {d: ("pid", {}) for d in DOFS})
    net_model: str = "plane"  # "plane" | "curved" | "map"
    along_track_gain_m: float = 0.25  # Lambda of (6.16)
    map_memory_s: float = 20.0
    compare_net_models: bool = False  # also log the (7.12) and curved crosstracks (Fig. 10.1)
    path: Path | None = None
    path_heading_offset_rad: float = -math.pi / 2  # alpha for path following
    references: ReferenceSchedule | None = None
    net_timeout_s: float = 3.0
    estimator: EstimatorParams | None = None  # None: the thesis's raw single-ping fit
    mission: MissionParams | None = None
    camera: CameraConfig = field(default_factory=CameraConfig)
    speed_governor: SpeedGovernorParams = field(default_factory=SpeedGovernorParams)


class Brain:
    def __init__(self, config: BrainConfig):
        if config.task not in ("net_following", "path_following", "reference_tracking", "inspection"):
            raise ValueError(f"unknown task {config.task!r}")
        if config.task == "path_following" and config.path is None:
            raise ValueError("path following needs a path")
        if config.task == "reference_tracking" and config.references is None:
            raise ValueError("reference tracking needs references")
        self.config = config
        self.dt_s = 1.0 / config.control_hz
        needs_planes = (
            config.guidance.feedforward_rho_m > 0 or config.net_model == "curved" or config.compare_net_models
        )
        self.estimator = NetPlaneEstimator(
            config.dvl, config.guidance.direction, future_and_past=needs_planes
        )
        self.net_map = NetPointMap(config.map_memory_s)
        self.current = WaterCurrentEstimate()
        self.guidance = NetFollowingGuidance(config.guidance)
        self.path_los = CrabbingLos(config.guidance, config.path_heading_offset_rad)
        self.controllers = {
            dof: make_controller(kind, dof, overrides, config.vehicle)
            for dof, (kind, overrides) in config.controllers.items()
        }
        self.allocator = ThrustAllocator(config.vehicle.thrusters)
        self.governor = ThrustLimitedSpeed(config.speed_governor)
        self.nav = NetStateEstimator(config.dvl, config.estimator) if config.estimator is not None else None
        # escape push: three quarters of the forward surge force, leaving the rest for turning
        self._escape_force_n = 0.75 * float(self.allocator.allocate(np.array([1e6, 0, 0, 0])).tau_achieved[0])
        self.reset()

    def reset(self) -> None:
        cfg = self.config
        self.mission = (
            MissionSupervisor(
                cfg.mission or MissionParams(), cfg.camera, cfg.guidance.distance_m, cfg.guidance.direction
            )
            if cfg.task == "inspection"
            else None
        )
        if self.nav is not None:
            self.nav.reset()
        self._last_horizontal_scale = 1.0
        self._notes: list[tuple[float, str]] = []  # for the mission log
        self._closest_return_m: float | None = None
        self._held_horizontal = np.zeros(2)
        self._escape_away_rad: float | None = None
        self.allocator = ThrustAllocator(cfg.vehicle.thrusters)
        self.estimator.reset()
        self.net_map.reset()
        self.current.reset()
        self.guidance.reset()
        self.path_los.reset()
        self.governor.reset()
        for c in self.controllers.values():
            c.reset()
        self._attitude: AttitudeMessage | None = None
        self._depth: DepthMessage | None = None
        self._depth_rate = 0.0
        self._velocity_b = np.zeros(3)
        self._velocity_t_s = -math.inf
        self._water_velocity_b: np.ndarray | None = None
        self._position: PositionMessage | None = None
        self._theta: float | None = None
        self._hover_heading: float | None = None
        self._tau_achieved: np.ndarray | None = None
        self._last_refs: References | None = None
        self._curved_cache: tuple[float, tuple[float, float] | None] = (math.nan, None)
        self.telemetry: dict[str, float | str] = {"phase": "init"}

    # -- messages in ---------------------------------------------------------------------
    def handle(self, msg: SensorMessage) -> None:
        if isinstance(msg, AttitudeMessage):
            self._attitude = msg
        elif isinstance(msg, DepthMessage):
            if self._depth is not None and msg.t_s > self._depth.t_s:
                raw = (msg.depth_m - self._depth.depth_m) / (msg.t_s - self._depth.t_s)
                k = min(1.0, (msg.t_s - self._depth.t_s) / 0.5)  # 0.5 s low-pass
                self._depth_rate += k * (raw - self._depth_rate)
            self._depth = msg
        elif isinstance(msg, DvlMessage):
            self._on_dvl(msg)
        elif isinstance(msg, VelocityMessage):
            if msg.t_s - self._velocity_t_s > 0.5 * VELOCITY_TIMEOUT_S:  # net track has priority
                self._velocity_b = np.asarray(msg.velocity_b_mps, float)
                self._velocity_t_s = msg.t_s
        elif isinstance(msg, PositionMessage):
            self._position = msg
        elif isinstance(msg, ThrusterStatusMessage):
            failed = tuple(int(i) for i in np.flatnonzero(~np.asarray(msg.ok, bool)))
            if failed != self.allocator.failed:
                self.allocator = ThrustAllocator(self.config.vehicle.thrusters, failed=failed)
                self._notes.append(
                    (
                        msg.t_s,
                        "thruster(s) "
                        + ", ".join(str(i + 1) for i in failed)
                        + " report failure: allocation uses the others"
                        if failed
                        else "all thrusters report healthy again",
                    )
                )
        else:
            raise TypeError(f"unknown message type {type(msg).__name__}")

    def _on_dvl(self, msg: DvlMessage) -> None:
        if self._attitude is None:
            return  # cannot place the hits in {n} without attitude
        a = self._attitude
        if not np.all(np.isfinite(np.asarray(msg.slant_range_m)[np.asarray(msg.beam_valid, bool)])):
            # a device that flags NaN ranges valid: trust the data, not the flags
            valid = np.asarray(msg.beam_valid, bool) & np.isfinite(np.asarray(msg.slant_range_m))
            self._notes.append(
                (msg.t_s, "DVL message with NaN ranges flagged valid: those beams are ignored")
            )
            msg = DvlMessage(
                msg.t_s,
                msg.slant_range_m,
                valid,
                msg.velocity_d_mps,
                msg.velocity_valid and bool(np.all(np.isfinite(msg.velocity_d_mps))),
                msg.water_velocity_d_mps,
                msg.figure_of_merit_mps,
            )
        est = self.estimator.update(msg, a.roll_rad, a.pitch_rad, a.yaw_rad)
        ranges = np.asarray(msg.slant_range_m, float)[np.asarray(msg.beam_valid, bool)]
        ranges = ranges[np.isfinite(ranges)]
        # the second-nearest return along the boresight, as a distance from the CO: two beams
        # must agree that the net is close, so one fish echo does not trigger a back-off
        self._closest_return_m = (
            float(
                np.sort(ranges)[1] * math.cos(self.config.dvl.beam_angle_rad) + self.config.dvl.p_dvl_b_m[0]
            )
            if len(ranges) >= 2
            else None
        )
        omega = np.array([a.p_radps, a.q_radps, a.r_radps])
        lever = cross3(omega, self.config.dvl.p_dvl_b_m)
        if self.nav is not None:
            self.nav.update(msg, a.roll_rad, a.pitch_rad, a.yaw_rad)
        fresh_velocity = msg.velocity_valid and np.all(np.isfinite(msg.velocity_d_mps))
        if self.nav is not None and self.nav.frozen:
            fresh_velocity = False
        if fresh_velocity:
            v = self.nav.velocity_b if self.nav is not None else msg.velocity_d_mps
            self._velocity_b = v - lever
            self._velocity_t_s = msg.t_s
        if msg.water_velocity_d_mps is not None and np.all(np.isfinite(msg.water_velocity_d_mps)):
            self._water_velocity_b = msg.water_velocity_d_mps - lever
            if fresh_velocity:
                self.current.update(msg.t_s, self._velocity_b, self._water_velocity_b, a.yaw_rad)
        if est is not None and est.fresh and self.config.net_model == "map":
            lead = np.zeros(4, bool)
            lead[list(leading_beams(self.config.guidance.direction))] = True
            self.net_map.add_ping(
                msg.t_s,
                est.points_d,
                lead[np.asarray(msg.beam_valid, bool)],
                self.config.dvl.p_dvl_b_m,
                a.roll_rad,
                a.pitch_rad,
                a.yaw_rad,
            )

    # -- references -----------------------------------------------------------------------
    def _velocity_error(self) -> tuple[float, float]:
        if self._last_refs is None:
            return 0.0, 0.0
        u, v = self._feedback_velocity(self._last_refs)
        return u - self._last_refs.u_d_mps, v - self._last_refs.v_d_mps

    def _net_estimate(self, t_s: float):
        """The net estimate guidance uses: the filter's, or the thesis's last raw fit."""
        if self.nav is not None:
            return self.nav.estimate(t_s)
        return self.estimator.estimate

    def _nav_status(self, t_s: float) -> str:
        if self.nav is not None:
            return self.nav.status(t_s)
        est = self.estimator.estimate
        if est is None:
            return "searching"
        return "ok" if t_s - est.t_fit_s < self.config.net_timeout_s else "lost"

    def _inspection_references(self, t_s: float, psi: float, depth_m: float, extra: dict):
        est = self._net_estimate(t_s)
        status = self._nav_status(t_s)
        seen = est is not None and status in ("ok", "coasting")
        nav = self.nav
        if nav is not None:
            for beam in nav.failed_beams:
                self.mission.note(
                    t_s,
                    f"DVL beam {beam} rejected (stuck or inconsistent): navigating on the others",
                )
        for t_note, text in self._notes:
            self.mission.note(t_note, text)
        self._notes.clear()
        current_change = self.current.report()
        if current_change is not None:
            self.mission.note(t_s, current_change)
        if self.allocator.failed and self.mission.params.abort_on_thruster_failure:
            failed = ", ".join(str(i + 1) for i in self.allocator.failed)
            reason = f"thruster(s) {failed} failed: too little thrust left to work near the net"
            if est is not None:
                self.mission.escape(t_s, est.net_heading_rad, reason)
            else:
                self.mission.abort(t_s, reason)
        if t_s - self._velocity_t_s > VELOCITY_TIMEOUT_S and self.mission.state.phase in (
            "follow",
            "step_depth",
        ):
            self.mission.note(t_s, "no DVL velocity: holding the last horizontal thrust while coasting")
        cmd = self.mission.step(
            t_s,
            depth_m,
            psi,
            status,
            est.distance_m if seen else None,
            est.net_heading_rad if seen else None,
            self._last_horizontal_scale,
            None if seen else self._closest_return_m,
        )
        extra["mission_band"] = float(self.mission.state.band + 1)
        if cmd.mode == "follow" and seen:
            phase, refs = self._net_references(t_s, psi, extra, along_scale=cmd.speed_scale)
            return cmd.phase, References(
                refs.psi_d_rad,
                refs.u_d_mps,
                refs.v_d_mps,
                cmd.depth_d_m,
                refs.y_e_m,
                relative_velocity=refs.relative_velocity,
            )
        if cmd.mode == "search":
            return cmd.phase, References(cmd.heading_d_rad, cmd.surge_d_mps, 0.0, cmd.depth_d_m)
        if cmd.mode == "escape":
            self._escape_away_rad = cmd.heading_d_rad
            return cmd.phase, References(cmd.heading_d_rad, 0.0, 0.0, cmd.depth_d_m)
        if cmd.mode == "back_off" and est is not None:
            return cmd.phase, References(est.net_heading_rad, -0.2, 0.0, cmd.depth_d_m)
        heading = est.net_heading_rad if est is not None else self._hover_heading
        return cmd.phase, References(heading, 0.0, 0.0, cmd.depth_d_m)

    def _net_references(self, t_s: float, psi: float, extra: dict, along_scale: float = 1.0):
        cfg = self.config
        est = self._net_estimate(t_s)
        if est is None:
            return "wait", self.guidance.hover(self._hover_heading)
        if t_s - est.t_fit_s > cfg.net_timeout_s:
            return "lost", self.guidance.hover(est.net_heading_rad)
        phase = "follow" if est.fresh else "hold"
        g = cfg.guidance
        distance, heading = est.distance_m, est.net_heading_rad
        # diagnostics of the alternatives the thesis compares in Fig. 10.1
        y_plane = crosstrack_from_distance(est.distance_m, g.distance_m, g.direction)
        curved = self._curved_crosstrack(est) if cfg.net_model == "curved" or cfg.compare_net_models else None
        if est.future_heading_rad is not None:
            extra["psi_f_rad"] = est.future_heading_rad
            extra["ye_ff_m"] = feedforward_crosstrack(
                y_plane, heading, est.future_heading_rad, 1.0, g.direction
            )
        if curved is not None:
            extra["ye_curved_m"] = curved[0]
        if cfg.net_model == "map":
            near = self.net_map.nearest()
            if near is not None:
                distance, heading = near
        speed_scale = self.governor.scale * along_scale
        velocity_error = self._velocity_error()
        if cfg.net_model == "curved" and curved is not None:
            y_e, psi_d = curved
            psi_d = wrap_angle(psi_d + self.guidance.yaw_bias_rad)
            u_d, v_d = self.guidance.los.step(psi, psi_d, y_e, self.dt_s, speed_scale, velocity_error)
            refs = References(psi_d, u_d, v_d, g.depth_m, y_e, relative_velocity=g.relative_velocity)
        else:
            refs = self.guidance.step(
                distance, heading, psi, self.dt_s, speed_scale, est.future_heading_rad, velocity_error
            )
        extra["d_est_m"] = distance
        return phase, refs

    def _curved_crosstrack(self, est) -> tuple[float, float] | None:
        """(y_e, psi_d) of the curved-path method (6.16)-(6.22), or None without 4 beams.
        Computed once per ping."""
        if est.future_heading_rad is None or est.past_heading_rad is None:
            return None
        if self._curved_cache[0] == est.t_fit_s:
            return self._curved_cache[1]
        g = self.config.guidance
        headings = (est.past_heading_rad, est.net_heading_rad, est.future_heading_rad)
        distances = (est.past_distance_m, est.distance_m, est.future_distance_m)
        normals = [np.array([math.cos(h), math.sin(h)]) for h in headings]
        path = curved_path_from_planes(
            normals, [d - g.distance_m for d in distances], self.config.along_track_gain_m, g.direction
        )
        # the path runs in the travel direction; the CO is the origin of the waypoint frame
        pp = path.closest(np.zeros(2), theta_guess=1.0, window=1.0)
        psi_d = wrap_angle(pp.gamma_p_rad + side_angle(g.direction))  # (6.22)
        self._curved_cache = (est.t_fit_s, (pp.crosstrack_m, psi_d))
        return pp.crosstrack_m, psi_d

    def _path_references(self, psi: float, extra: dict) -> tuple[str, References]:
        cfg, g = self.config, self.config.guidance
        if self._position is None:
            return "wait", self.guidance.hover(self._hover_heading)
        p = np.array([self._position.north_m, self._position.east_m])
        pp = cfg.path.closest(p, self._theta)
        self._theta = pp.theta
        extra["north_est_m"], extra["east_est_m"] = p
        extra["ye_path_m"] = pp.crosstrack_m
        alpha = cfg.path_heading_offset_rad
        psi_d = wrap_angle(pp.gamma_p_rad + alpha)  # (7.1)
        if pp.theta >= cfg.path.theta_max - 1e-6:
            return "done", References(psi_d, 0.0, 0.0, g.depth_m, pp.crosstrack_m)
        u_d, v_d = self.path_los.step(
            psi, psi_d, pp.crosstrack_m, self.dt_s, self.governor.scale, self._velocity_error()
        )
        along = g.speed_mps * self.governor.scale
        return "track", References(
            psi_d,
            u_d,
            v_d,
            g.depth_m,
            pp.crosstrack_m,
            psi_rate_d_radps=pp.curvature_1pm * along,
            relative_velocity=g.relative_velocity,
        )

    # -- feedback --------------------------------------------------------------------------
    def _feedback_velocity(self, refs: References) -> tuple[float, float]:
        if refs.relative_velocity and self._water_velocity_b is not None:
            return float(self._water_velocity_b[0]), float(self._water_velocity_b[1])
        return float(self._velocity_b[0]), float(self._velocity_b[1])

    def _depth_rate_estimate(self, t_s: float) -> float:
        if t_s - self._velocity_t_s <= VELOCITY_TIMEOUT_S:
            a = self._attitude
            R = rotation_from_euler(a.roll_rad, a.pitch_rad, a.yaw_rad)
            return float(R[2] @ self._velocity_b)
        return self._depth_rate

    # -- commands out ---------------------------------------------------------------------
    def step(self, t_s: float) -> ThrusterCommand:
        cfg = self.config
        n_thr = cfg.vehicle.thrusters.count
        if self._attitude is None or self._depth is None:
            self.telemetry = {"phase": "init"}
            return ThrusterCommand(t_s, np.zeros(n_thr))
        att, depth = self._attitude, self._depth
        psi = att.yaw_rad
        if self._hover_heading is None:
            self._hover_heading = psi
        if t_s - self._velocity_t_s <= VELOCITY_TIMEOUT_S:
            self.net_map.propagate(self._velocity_b, psi, self.dt_s)
        if self.nav is not None:
            self.nav.predict(t_s, psi)
        extra: dict[str, float] = {}
        if cfg.task == "inspection":
            phase, refs = self._inspection_references(t_s, psi, depth.depth_m, extra)
        elif cfg.task == "reference_tracking":
            phase, refs = "track", cfg.references.at(t_s)
        elif cfg.task == "path_following":
            phase, refs = self._path_references(psi, extra)
        else:
            phase, refs = self._net_references(t_s, psi, extra)
        self._last_refs = refs

        u, v = self._feedback_velocity(refs)
        applied = self._tau_achieved
        dt = self.dt_s
        c = self.controllers
        errors = {
            "surge": DofError(u - refs.u_d_mps, 0.0, refs.u_dot_d_mps2),
            "sway": DofError(v - refs.v_d_mps, 0.0, refs.v_dot_d_mps2),
            "depth": DofError(
                depth.depth_m - refs.depth_d_m, self._depth_rate_estimate(t_s) - refs.depth_rate_d_mps
            ),
            "heading": DofError(
                wrap_angle(psi - refs.psi_d_rad), att.r_radps - refs.psi_rate_d_radps, refs.psi_accel_d_radps2
            ),
        }
        order = ("surge", "sway", "depth", "heading")  # = [X, Y, Z, N]
        velocity_stale = t_s - self._velocity_t_s > VELOCITY_TIMEOUT_S and not (
            refs.relative_velocity and self._water_velocity_b is not None
        )
        tau = np.zeros(4)
        for i, d in enumerate(order):
            if self._escape_away_rad is not None and d in ("surge", "sway"):
                # Escaping: all the horizontal force pushes away from the net, in {n}, at any
                # heading while the bow turns away (the forward thrust is the stronger one).
                away_b = self._escape_away_rad - psi
                tau[i] = self._escape_force_n * (math.cos(away_b) if i == 0 else math.sin(away_b))
            elif velocity_stale and phase == "search" and d in ("surge", "sway"):
                # Searching open water: no return, no velocity. Thrust that the damping model
                # says moves the vehicle at the search speed (through the water).
                v_d = refs.u_d_mps if i == 0 else refs.v_d_mps
                D_l, D_q = cfg.vehicle.D_linear, cfg.vehicle.D_quadratic
                tau[i] = D_l[i] * v_d + D_q[i] * v_d * abs(v_d)
            elif velocity_stale and d in ("surge", "sway"):
                # No velocity feedback: a loop on a stale value would wind up and drive the
                # vehicle away. Hold the slow average of the horizontal thrust, what balanced
                # the current before the loss (coasting); backing off adds a push away.
                tau[i] = self._held_horizontal[i] + (-30.0 if (i == 0 and refs.u_d_mps < 0) else 0.0)
            else:
                tau[i] = c[d].step(errors[d], dt, applied=_get(applied, i))
        if not velocity_stale:
            # a slow (20 s) average: the thrust that balances the current, not the wave-frequency part
            self._held_horizontal += (dt / 20.0) * (tau[:2] - self._held_horizontal)
        alloc = self.allocator.allocate(tau, yaw_first=self._escape_away_rad is not None)
        self._tau_achieved = alloc.tau_achieved
        self._last_horizontal_scale = alloc.horizontal_scale
        self.governor.update(alloc.horizontal_scale, dt)
        est = self._net_estimate(t_s)
        d_d = cfg.guidance.distance_m
        d_est = extra.pop("d_est_m", est.distance_m if est is not None else math.nan)
        wv = self._water_velocity_b
        tel = {k: math.nan for k in TELEMETRY_KEYS}
        tel.update(
            {
                "d_est_m": d_est,
                "ye_est_m": d_est - d_d,
                "psi_d_rad": refs.psi_d_rad,
                "u_d_mps": refs.u_d_mps,
                "v_d_mps": refs.v_d_mps,
                "depth_d_m": refs.depth_d_m,
                "u_est_mps": float(self._velocity_b[0]),
                "v_est_mps": float(self._velocity_b[1]),
                "ur_est_mps": float(wv[0]) if wv is not None else math.nan,
                "vr_est_mps": float(wv[1]) if wv is not None else math.nan,
                "beams_used": est.beams_used if est is not None else 0,
                "estimate_age_s": t_s - est.t_fit_s if est is not None else math.nan,
                "tau_cmd_x_n": tau[0],
                "tau_cmd_y_n": tau[1],
                "tau_cmd_z_n": tau[2],
                "tau_cmd_n_nm": tau[3],
                "horizontal_scale": alloc.horizontal_scale,
                "speed_scale": self.governor.scale,
                "supervisor_gamma": self.guidance.los.gamma
                if cfg.task == "net_following"
                else self.path_los.gamma,
                "y_int_m": (self.guidance.los if cfg.task == "net_following" else self.path_los).y_int,
                **extra,
            }
        )
        for dof, ctrl in c.items():
            if isinstance(ctrl, SmcController | StaController):
                tel[f"s_{dof}"] = ctrl.s
            if isinstance(ctrl, StaController):
                tel[f"alpha_{dof}"] = ctrl.alpha
        tel["velocity_stale"] = float(velocity_stale)
        raw = self.estimator.estimate
        tel["d_fit_m"] = (
            self.nav.raw_distance_m
            if self.nav is not None
            else (raw.distance_m if raw is not None else math.nan)
        )
        if self.nav is not None:
            tel["nav_time_since_fit_s"] = (
                t_s - self.nav.t_fit_s if math.isfinite(self.nav.t_fit_s) else math.nan
            )
            tel["nav_rejected_beams"] = float(self.nav.rejected_beams)
        tel["nav_status"] = self._nav_status(t_s)
        tel["phase"] = phase
        self.telemetry = tel
        return ThrusterCommand(t_s, alloc.commands)


def _get(arr: np.ndarray | None, i: int) -> float | None:
    return None if arr is None else float(arr[i])


__all__ = ["Brain", "BrainConfig", "TELEMETRY_KEYS"]
