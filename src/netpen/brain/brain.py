"""The brain: sensor front end -> navigation -> references -> control -> allocation.

It receives sensor messages (``handle``) and, once per control period, ``step``
returns a :class:`~netpen.brain.telemetry.BrainOutput`: the thruster command, the
telemetry, the mission's new events and whether the task is done. It never sees
simulator truth, and its vehicle model is its own (``BrainConfig.vehicle``).
Each job has its module:

- :mod:`netpen.brain.frontend`: the latest readings, velocity and depth rate;
- :mod:`netpen.brain.net_navigation`: one net estimate for the raw fit and the Kalman filter;
- :mod:`netpen.brain.tasks`: the references of net following and path following
  (reference tracking reads a :class:`~netpen.brain.references.ReferenceSchedule`);
- :mod:`netpen.brain.mission`: the inspection's supervisor (glued in here);
- :mod:`netpen.brain.actuation`: control with its overrides, allocation, the governor;
- :mod:`netpen.brain.telemetry`: what it reports;
- :mod:`netpen.brain.operator`: what an operator may command (:meth:`Brain.command`).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from netpen.brain.actuation import BACK_OFF_SPEED_MPS, ControlStage
from netpen.brain.control import DOFS
from netpen.brain.current_estimate import REPORT_CHANGED, REPORT_FIRST, WaterCurrentEstimate
from netpen.brain.estimator import EstimatorParams
from netpen.brain.frontend import SensorFrontEnd
from netpen.brain.guidance import GuidanceParams, SpeedGovernorParams
from netpen.brain.mission import (
    CameraConfig,
    EventCode,
    MissionEvent,
    MissionParams,
    MissionSupervisor,
    describe,
)
from netpen.brain.mission_timing import MissionTimer
from netpen.brain.net_navigation import NetNavigation
from netpen.brain.operator import ASCENT_RATE_MPS, MANUAL_TIMEOUT_S, SURFACE_DEPTH_M, OperatorCommand
from netpen.brain.paths import Path
from netpen.brain.references import References, ReferenceSchedule
from netpen.brain.sea import SeaParams, SeaStage, sea_tick
from netpen.brain.tasks import NetFollowingReferences, PathReferences
from netpen.brain.telemetry import TELEMETRY_KEYS, TELEMETRY_STRING_KEYS, BrainOutput
from netpen.dvl_geometry import DvlGeometry
from netpen.frames import wrap_angle
from netpen.messages import (
    AttitudeMessage,
    DepthMessage,
    DvlMessage,
    FindingAlert,
    FindingMessage,
    FindingVerdict,
    PositionMessage,
    SensorMessage,
    ThrusterCommand,
    ThrusterStatusMessage,
    VelocityMessage,
)
from netpen.vehicle_config import VehicleConfig

TASKS = ("net_following", "path_following", "reference_tracking", "inspection")


@dataclass(frozen=True)
class BrainConfig:
    """Everything the brain is built from; its vehicle model is its own, not the simulator's.

    Attributes
    ----------
    vehicle : VehicleConfig
        The brain's model of the vehicle (mass, damping, thrusters).
    dvl : DvlGeometry
        Beam geometry and mounting of the forward DVL.
    guidance : GuidanceParams
        Guidance parameters (chapter 7).
    control_hz : float
        Control rate, Hz.
    task : {"net_following", "path_following", "reference_tracking", "inspection"}
        What the brain does.
    controllers : dict of str to (str, dict)
        Per DOF: the law ("pid", "smc", "sta", "sta-shtessel") and its gain overrides.
    net_model : {"plane", "curved", "map"}
        Net model of net following.
    along_track_gain_m : float
        Lambda of (6.16), m.
    map_memory_s : float
        Memory of the map net model, s.
    compare_net_models : bool
        Also log the (7.12) and curved crosstracks (Fig. 10.1).
    path : Path or None
        Path of path following (north-east, m).
    path_heading_offset_rad : float
        alpha for path following, rad (7.1).
    references : ReferenceSchedule or None
        Signals of reference tracking.
    net_timeout_s : float
        Without a fit for this long, s, net following hovers ("lost").
    estimator : EstimatorParams or None
        Kalman filter tuning; None: the thesis's raw single-ping fit.
    mission : MissionParams or None
        Inspection mission parameters (None: defaults).
    camera : CameraConfig
        The camera, for the inspection's depth bands.
    speed_governor : SpeedGovernorParams
        Thrust-limited speed governor.
    sea : SeaParams
        The wave filter, current feedforward and adaptive margin (:mod:`netpen.brain.sea`;
        all off: the thesis).
    mission_plan : {"fixed", "predict", "fastest"}
        Mission timing (:mod:`netpen.brain.mission_timing`): none, the predicted mission time, or
        the prediction and the band order and travel direction that finish soonest.
    net_circumference_m : float or None
        The cage's nominal collar circumference (the farm's specification), m, for the
        prediction; None: no lap to predict (no prediction).
    """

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
    sea: SeaParams = field(default_factory=SeaParams)
    mission_plan: str = "fixed"
    net_circumference_m: float | None = None


class Brain:
    """The GNC stack of one vehicle (see the module docstring).

    Parameters
    ----------
    config : BrainConfig
        What the brain is built from.

    Raises
    ------
    ValueError
        For an unknown task, path following without a path, or reference tracking without
        references.
    """

    def __init__(self, config: BrainConfig):
        if config.task not in TASKS:
            raise ValueError(f"unknown task {config.task!r}")
        if config.task == "path_following" and config.path is None:
            raise ValueError("path following needs a path")
        if config.task == "reference_tracking" and config.references is None:
            raise ValueError("reference tracking needs references")
        self.config = config
        self.dt_s = 1.0 / config.control_hz
        g = config.guidance
        needs_planes = g.feedforward_rho_m > 0 or config.net_model == "curved" or config.compare_net_models
        self.front = SensorFrontEnd(config.dvl.p_dvl_b_m)
        self.navigation = NetNavigation(
            config.dvl, g.direction, needs_planes, config.net_timeout_s, config.estimator
        )
        self.current = WaterCurrentEstimate()
        self.net_following = NetFollowingReferences(
            g, config.net_model, config.along_track_gain_m, config.map_memory_s, config.compare_net_models,
            config.net_timeout_s, self.dt_s,
        )  # fmt: skip
        self.path_following = (
            PathReferences(g, config.path, config.path_heading_offset_rad, self.dt_s)
            if config.path is not None
            else None
        )
        self.control = ControlStage(config.vehicle, config.controllers, config.speed_governor)
        self.sea = SeaStage(self._sea_params(config))
        self.reset()

    def _sea_params(self, cfg: BrainConfig) -> SeaParams:
        """The sea laws' switches with what the brain's own vehicle and camera say: the damping of
        surge and sway, the reverse surge authority, the margin's bound (camera range - d_d)."""
        D_l, D_q = cfg.vehicle.D_linear, cfg.vehicle.D_quadratic
        reverse = float(self.control.reverse_authority_n[0])
        return cfg.sea._replace(
            damping_linear_u=float(D_l[0]), damping_linear_v=float(D_l[1]),
            damping_quadratic_u=float(D_q[0]), damping_quadratic_v=float(D_q[1]),
            reverse_authority_n=reverse,
            max_margin_m=max(0.0, cfg.camera.max_range_m - cfg.guidance.distance_m),
            speed_mps=cfg.guidance.speed_mps,
            starboard=cfg.guidance.direction == "starboard",
        )  # fmt: skip

    # the parts the compiled engine reads its records from
    @property
    def controllers(self):
        """The four DOF controllers, by DOF name."""
        return self.control.controllers

    @property
    def allocator(self):
        """The thrust allocator in use (with the failed thrusters)."""
        return self.control.allocator

    @property
    def governor(self):
        """The thrust-limited speed governor."""
        return self.control.governor

    @property
    def guidance(self):
        """The net-following guidance law."""
        return self.net_following.guidance

    @property
    def nav(self):
        """The Kalman filter, or None with the thesis's raw fit."""
        return self.navigation.kalman

    def reset(self) -> None:
        """Return every part to its initial state (a new mission supervisor for inspections)."""
        cfg = self.config
        self.mission = (
            MissionSupervisor(
                cfg.mission or MissionParams(), cfg.camera, cfg.guidance.distance_m, cfg.guidance.direction
            )
            if cfg.task == "inspection"
            else None
        )
        self.front.reset()
        self.navigation.reset()
        self.current.reset()
        self.sea.reset()
        self._sea_distance = math.nan  # the distance guidance reads (wave-filtered, minus the margin)
        self.net_following.reset()
        if self.path_following is not None:
            self.path_following.reset()
        self.control.reset()
        self._notes: list[tuple] = []  # (t, code or text, *args) for the mission's log
        self._events_reported = 0
        self._escape_away_rad: float | None = None
        self._hover_heading: float | None = None
        self._last_refs: References | None = None
        self.operator_mode = "auto"  # netpen.brain.operator.MODES
        self._operator_queue: list[OperatorCommand] = []
        self._operator_events: list[MissionEvent] = []
        self._manual: tuple[float, np.ndarray] | None = None  # (t received, sticks)
        self._hold: tuple[float, float] | None = None  # (heading, depth) held without a net estimate
        self._last_phase = "init"
        self._findings: list[FindingAlert | FindingVerdict] = []  # the payload's, for the next tick
        self.timing = MissionTimer(self) if self.mission is not None and cfg.mission_plan != "fixed" else None

    # -- messages in ---------------------------------------------------------------------
    def handle(self, msg: SensorMessage | FindingMessage) -> None:
        """Take one sensor message (any of :data:`netpen.messages.SensorMessage`) or a message of
        the inspection payload (:data:`netpen.messages.FindingMessage`).

        Attitude, depth, navigation velocity and position go to the front end, DVL pings to
        navigation (and the velocity, water track and current estimate), thruster status to the
        allocation (failures are noted for the mission). The payload's finding alerts and
        verdicts are queued for the mission and applied at the next tick, like operator commands
        (ignored unless the task is an inspection).

        Parameters
        ----------
        msg : SensorMessage or FindingMessage
            The message.

        Raises
        ------
        TypeError
            For a message of an unknown type.
        """
        if isinstance(msg, AttitudeMessage):
            self.front.on_attitude(msg)
        elif isinstance(msg, DepthMessage):
            self.front.on_depth(msg)
        elif isinstance(msg, DvlMessage):
            self._on_dvl(msg)
        elif isinstance(msg, VelocityMessage):
            self.front.on_navigation_dvl(msg)
        elif isinstance(msg, PositionMessage):
            self.front.on_position(msg)
        elif isinstance(msg, ThrusterStatusMessage):
            failed = tuple(int(i) for i in np.flatnonzero(~np.asarray(msg.ok, bool)))
            if self.control.set_failed_thrusters(failed):
                mask = float(sum(1 << i for i in failed))
                self._notes.append(
                    (msg.t_s, EventCode.THRUSTERS_REPORT_FAILURE, mask)
                    if failed
                    else (msg.t_s, EventCode.THRUSTERS_HEALTHY)
                )
        elif isinstance(msg, FindingAlert | FindingVerdict):
            if self.mission is not None:
                self._findings.append(msg)
        else:
            raise TypeError(f"unknown message type {type(msg).__name__}")

    def _on_dvl(self, msg: DvlMessage) -> None:
        attitude = self.front.attitude
        if attitude is None:
            return  # cannot place the hits in {n} without attitude
        msg, had_nan = NetNavigation.sanitised(msg)
        if had_nan:
            self._notes.append((msg.t_s, EventCode.DVL_NAN_RANGES))
        raw = self.navigation.update(msg, attitude)
        lever = self.front.lever_velocity_b()
        velocity = self.navigation.velocity_dvl_b(msg)
        if velocity is not None:
            self.front.on_net_track(msg.t_s, velocity, lever)
        water = msg.water_velocity_d_mps
        if water is not None and np.all(np.isfinite(water)):
            self.front.on_water_track(water, lever)
            if velocity is not None:
                self.current.update(
                    msg.t_s, self.front.velocity_b, self.front.water_velocity_b, attitude.yaw_rad
                )
                if self.sea.active:
                    self.sea.sample(
                        msg.t_s, self.front.velocity_b, self.front.water_velocity_b, attitude.yaw_rad,
                        self.current.current_n_mps,
                    )  # fmt: skip
        self.net_following.on_ping(raw, msg.beam_valid, self.config.dvl.p_dvl_b_m, attitude)

    # -- operator -------------------------------------------------------------------------
    def command(self, cmd: OperatorCommand) -> None:
        """Queue an operator command (:mod:`netpen.brain.operator`); the next tick applies it.

        Parameters
        ----------
        cmd : OperatorCommand
            A checked command (:func:`netpen.operator_input.validate`); vehicle commands
            (arm, disarm) are not the brain's and are ignored.
        """
        self._operator_queue.append(cmd)

    def _operator_note(self, t_s: float, to_phase: str, code: EventCode, *args: float) -> None:
        self._operator_events.append(
            MissionEvent(t_s, self._last_phase, to_phase, describe(code, args), code, args)
        )

    def _enter(self, t_s: float, mode: str, code: EventCode) -> None:
        if mode in ("hold", "abort"):
            att, refs = self.front.attitude, self._last_refs
            depth = refs.depth_d_m if refs is not None and mode == "hold" else self.front.depth.depth_m
            self._hold = (att.yaw_rad, depth)
            self._hold_t_s = t_s
        self.operator_mode = mode
        self._operator_note(t_s, f"operator_{mode}" if mode != "auto" else self._last_phase, code)

    def _apply_operator(self, t_s: float) -> None:
        cfg = self.config
        for cmd in self._operator_queue:
            k, mode = cmd.kind, self.operator_mode
            if mode == "abort":
                continue  # latched
            if k in ("hold", "stop") and mode != "hold":
                self._enter(t_s, "hold", EventCode.OPERATOR_HOLD)
            elif k == "resume" and mode != "auto":
                self._enter(t_s, "auto", EventCode.OPERATOR_RESUME)
            elif k == "abort":
                self._enter(t_s, "abort", EventCode.OPERATOR_ABORT)
            elif k == "manual":
                sticks = np.asarray(cmd.value, float)
                if np.any(sticks != 0.0):
                    self._manual = (t_s, sticks)
                    if mode != "manual":
                        self._enter(t_s, "manual", EventCode.OPERATOR_MANUAL)
                elif mode == "manual":
                    self._manual = None
                    self._enter(t_s, "hold", EventCode.OPERATOR_RELEASED)
            elif k in ("set_distance", "set_speed", "set_depth", "set_direction"):
                g = cfg.guidance
                name, code = {
                    "set_distance": ("distance_m", EventCode.OPERATOR_DISTANCE),
                    "set_speed": ("speed_mps", EventCode.OPERATOR_SPEED),
                    "set_depth": ("depth_m", EventCode.OPERATOR_DEPTH),
                    "set_direction": ("direction", EventCode.OPERATOR_DIRECTION),
                }[k]
                was, new = getattr(g, name), cmd.value
                if new == was:
                    continue
                cfg = dataclasses.replace(cfg, guidance=dataclasses.replace(g, **{name: new}))
                self.net_following.retarget(cfg.guidance)
                self.sea.params = self._sea_params(cfg)
                self.navigation.plane.direction = cfg.guidance.direction
                if self.mission is not None and name == "distance_m":
                    self.mission.plan = self.mission.plan._replace(distance_m=float(new))
                if name == "direction":
                    new, was = (1.0 if v == "starboard" else -1.0 for v in (new, was))
                self._operator_note(t_s, self._last_phase, code, float(new), float(was))
        self.config = cfg
        self._operator_queue.clear()
        if self.operator_mode == "manual" and t_s - self._manual[0] > MANUAL_TIMEOUT_S:
            self._manual = None
            self._enter(t_s, "hold", EventCode.OPERATOR_RELEASED)

    def set_direction(self, direction: str) -> None:
        """Travel the other way along the net from now (the mission's plan, not the operator).

        Parameters
        ----------
        direction : {"starboard", "port"}
            The new travel direction.
        """
        cfg = self.config
        cfg = dataclasses.replace(cfg, guidance=dataclasses.replace(cfg.guidance, direction=direction))
        self.net_following.retarget(cfg.guidance)
        self.sea.params = self._sea_params(cfg)
        self.navigation.plane.direction = direction
        self.config = cfg
        if self.mission is not None:
            self.mission.plan = self.mission.plan._replace(sign=1.0 if direction == "starboard" else -1.0)
            self.mission.sign = self.mission.plan.sign

    def _operator_references(self, t_s: float) -> References:
        """Hold: face the net (or keep the held heading) at the held depth; abort: up a depth ramp
        at :data:`ASCENT_RATE_MPS` to the surface (a step of several metres would saturate the
        depth loop and wind its integral up)."""
        heading, depth = self._hold
        est = self.navigation.estimate(t_s)
        if self.operator_mode == "hold":
            if est is not None:
                heading = est.net_heading_rad
            return References(heading, 0.0, 0.0, depth)
        t_abort = self._hold_t_s
        ramp = depth - ASCENT_RATE_MPS * (t_s - t_abort)
        if ramp <= 0.0:
            return References(heading, 0.0, 0.0, 0.0)
        return References(heading, 0.0, 0.0, ramp, depth_rate_d_mps=-ASCENT_RATE_MPS)

    # -- references -----------------------------------------------------------------------
    def _velocity_error(self) -> tuple[float, float]:
        """The velocity error against the last references (the speed supervisor's input)."""
        if self._last_refs is None:
            return 0.0, 0.0
        u, v = self.front.feedback_velocity(self._last_refs.relative_velocity)
        return u - self._last_refs.u_d_mps, v - self._last_refs.v_d_mps

    def _net_references(
        self, t_s: float, psi: float, extra: dict, along_scale: float = 1.0, distance_offset_m: float = 0.0
    ):
        est = self.navigation.estimate(t_s)
        if est is not None and self.sea.active:  # the wave-filtered distance, against d_d + margin
            est = dataclasses.replace(est, distance_m=self._sea_distance)
        if est is not None and distance_offset_m != 0.0:
            # a reaction's distance reference: the crosstrack d - d_ref = (d + offset) - d_d, so the
            # guidance keeps its d_d (and its state) while the vehicle closes in
            est = dataclasses.replace(est, distance_m=est.distance_m + distance_offset_m)
        out = self.net_following.step(
            t_s,
            psi,
            est,
            self._hover_heading,
            self.control.governor.scale
            * along_scale
            * (self.sea.state.speed_factor if self.sea.active else 1.0),
            self._velocity_error(),
            extra,
        )
        if est is not None and self.sea.active:
            extra["d_est_m"] = self.navigation.estimate(t_s).distance_m
        return out

    def _sea_tick(self, t_s: float) -> None:
        """The sea laws' guidance side (:func:`~netpen.brain.sea.sea_tick`): the distance guidance
        reads and the margin."""
        est = self.navigation.estimate(t_s)
        cur = self.current.current_n_mps
        have = cur is not None
        self._sea_distance, self.sea.state = sea_tick(
            self.sea.params, self.sea.state, self.dt_s, est is not None,
            est.distance_m if est is not None else math.nan,
            est.net_heading_rad if est is not None else math.nan,
            have, float(cur[0]) if have else 0.0, float(cur[1]) if have else 0.0,
        )  # fmt: skip

    def _inspection_references(self, t_s: float, psi: float, depth_m: float, extra: dict):
        nav, mission = self.navigation, self.mission
        est = nav.estimate(t_s)
        status = nav.status(t_s)
        seen = est is not None and status in ("ok", "coasting")
        for beam in nav.failed_beams():
            mission.note(t_s, EventCode.DVL_BEAM_REJECTED, float(beam))
        for t_note, reason, *args in self._notes:
            mission.note(t_note, reason, *args)
        self._notes.clear()
        kind, speed, toward, was = self.current.report()
        if kind == REPORT_FIRST:
            mission.note(t_s, EventCode.CURRENT, speed, toward)
        elif kind == REPORT_CHANGED:
            mission.note(t_s, EventCode.CURRENT_CHANGED, speed, toward, was)
        failed = self.control.allocator.failed
        if failed and mission.params.abort_on_thruster_failure:
            mask = float(sum(1 << i for i in failed))
            if est is not None:
                mission.escape(t_s, est.net_heading_rad, EventCode.ESCAPE_THRUSTERS_FAILED, mask)
            else:
                mission.abort(t_s, EventCode.THRUSTERS_FAILED, mask)
        if not self.front.velocity_fresh(t_s) and mission.state.phase in ("follow", "step_depth"):
            mission.note(t_s, EventCode.VELOCITY_LOST)
        self._apply_findings(t_s)
        along = None
        if seen and self.front.velocity_fresh(t_s):
            # velocity over ground along the net's tangent (the normal turned 90 deg to starboard)
            u, v = self.front.velocity_b[:2]
            rel = est.net_heading_rad - psi
            along = float(-math.sin(rel) * u + math.cos(rel) * v)
        if self.timing is not None:
            self.timing.before(t_s, depth_m)
        n_events = len(mission.events)
        cmd = mission.step(
            t_s,
            depth_m,
            psi,
            status,
            est.distance_m if seen else None,
            est.net_heading_rad if seen else None,
            self.control.horizontal_scale,
            None if seen else nav.closest_return_m,
            along,
            self._wave_excursion_m(),
        )
        if self.timing is not None:
            self.timing.after(t_s, depth_m, mission.events[n_events:])
        extra["mission_band"] = float(mission.state.band + 1)
        if cmd.mode == "follow" and seen:
            # a reaction's distance (on top of the sea laws' margin, which stays in force)
            offset = 0.0 if cmd.distance_d_m is None else self.config.guidance.distance_m - cmd.distance_d_m
            _, refs = self._net_references(
                t_s, psi, extra, along_scale=cmd.speed_scale, distance_offset_m=offset
            )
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
            return cmd.phase, References(est.net_heading_rad, BACK_OFF_SPEED_MPS, 0.0, cmd.depth_d_m)
        heading = est.net_heading_rad if est is not None else self._hover_heading
        return cmd.phase, References(heading, 0.0, 0.0, cmd.depth_d_m)

    def _wave_excursion_m(self) -> float:
        """Standard deviation of the wave-induced horizontal displacement, m: the wave velocity's
        (sqrt m0) over the wave filter's frequency; 0 without the wave filter or a spectrum yet."""
        if not (self.sea.active and self.sea.params.wave_filter):
            return 0.0
        period = self.sea.wave_period_s
        m0 = self.sea.state.spectrum.m0
        if not (math.isfinite(period) and period > 0 and m0 > 0):
            return 0.0
        return math.sqrt(m0) * period / (2.0 * math.pi)

    def _apply_findings(self, t_s: float) -> None:
        """The payload's alerts and verdicts queued since the last tick, to the mission."""
        for msg in self._findings:
            if isinstance(msg, FindingAlert):
                # the gate refuses to close in where the sea laws' adaptive margin leaves no room
                margin = self.sea.margin_m if self.sea.active and self.sea.params.adaptive_distance else 0.0
                self.mission.alert(
                    t_s, msg.finding, msg.confidence, msg.azimuth_rad, msg.depth_m, margin,
                    self.config.guidance.distance_m,
                )  # fmt: skip
            elif msg.confirmed:
                self.mission.note(
                    t_s, EventCode.FINDING_CONFIRMED, msg.finding, msg.best_frame, msg.confidence
                )
            else:
                self.mission.note(t_s, EventCode.FINDING_REJECTED, msg.finding, msg.seen, msg.frames)
        self._findings.clear()

    # -- commands out ---------------------------------------------------------------------
    def step(self, t_s: float) -> BrainOutput:
        """One control tick at time ``t_s`` (s on the vehicle's clock).

        Parameters
        ----------
        t_s : float
            Time, s.

        Returns
        -------
        BrainOutput
            The thruster command, the telemetry (``TELEMETRY_KEYS`` and the phase and navigation
            status), the mission events since the last tick and whether the task is done. Before
            attitude and depth arrive: zero thrust and phase "init".
        """
        cfg = self.config
        n_thr = cfg.vehicle.thrusters.count
        front = self.front
        if not front.ready:
            return BrainOutput(ThrusterCommand(t_s, np.zeros(n_thr)), {"phase": "init"})
        att, depth = front.attitude, front.depth
        psi = att.yaw_rad
        if self._hover_heading is None:
            self._hover_heading = psi
        if front.velocity_fresh(t_s):
            self.net_following.propagate(front.velocity_b, psi)
        self.navigation.predict(t_s, psi)
        if self.sea.active:
            self._sea_tick(t_s)
        extra: dict[str, float] = {}
        self._apply_operator(t_s)
        cfg = self.config
        if self.operator_mode != "auto":
            return self._operator_step(t_s, att, depth.depth_m, extra)
        if cfg.task == "inspection":
            phase, refs = self._inspection_references(t_s, psi, depth.depth_m, extra)
        elif cfg.task == "reference_tracking":
            phase, refs = "track", cfg.references.at(t_s)
        elif cfg.task == "path_following":
            phase, refs = self.path_following.step(
                psi,
                front.position,
                self.net_following.hover(self._hover_heading),
                self.control.governor.scale,
                self._velocity_error(),
                extra,
            )
        else:
            phase, refs = self._net_references(t_s, psi, extra)
        self._last_refs = refs
        u, v = front.feedback_velocity(refs.relative_velocity)
        stale = front.velocity_stale(t_s, refs.relative_velocity)
        tau, alloc = self.control.step(
            refs, phase, self.dt_s, psi, att.r_radps, depth.depth_m, front.depth_rate(t_s), u, v, stale,
            self._escape_away_rad, self.sea if self.sea.active else None, self.current.current_n_mps,
        )  # fmt: skip
        telemetry = self._telemetry(t_s, phase, refs, tau, alloc.horizontal_scale, stale, extra)
        events, done = self._events(), False
        if self.mission is not None:
            done = self.mission.state.phase in ("done", "aborted")
        self._last_phase = phase
        return BrainOutput(ThrusterCommand(t_s, alloc.commands), telemetry, events, done)

    def _events(self) -> tuple:
        events = tuple(self._operator_events)
        self._operator_events.clear()
        if self.mission is not None:
            events = tuple(self.mission.events[self._events_reported :]) + events
            self._events_reported = len(self.mission.events)
        return events

    def _operator_step(self, t_s: float, att, depth_m: float, extra: dict) -> BrainOutput:
        """A tick the operator drives: manual thrust, hold or the surfacing of an abort."""
        front, mode = self.front, self.operator_mode
        phase = f"operator_{mode}"
        refs = (
            self._operator_references(t_s) if mode != "manual" else References(att.yaw_rad, 0.0, 0.0, depth_m)
        )
        u, v = front.feedback_velocity(False)
        stale = front.velocity_stale(t_s, False)
        if mode == "manual":
            tau, alloc = self.control.direct(self._manual[1])
        else:
            tau, alloc = self.control.step(
                refs,
                phase,
                self.dt_s,
                att.yaw_rad,
                att.r_radps,
                depth_m,
                front.depth_rate(t_s),
                u,
                v,
                stale,
                None,
            )
        self._last_refs = refs
        telemetry = self._telemetry(t_s, phase, refs, tau, alloc.horizontal_scale, stale, extra)
        done = mode == "abort" and depth_m <= SURFACE_DEPTH_M
        if done and self._last_phase != phase + "_done":
            self._operator_note(t_s, "aborted", EventCode.AT_SURFACE)
            phase = telemetry["phase"] = phase + "_done"
        self._last_phase = phase
        return BrainOutput(ThrusterCommand(t_s, alloc.commands), telemetry, self._events(), done)

    def _sea_telemetry(self) -> dict[str, float]:
        """The sea laws' telemetry, each NaN while its law is off."""
        p, ff = self.sea.params, self.control.feedforward
        return {
            "tau_ff_x_n": float(ff[0]) if p.current_feedforward else math.nan,
            "tau_ff_y_n": float(ff[1]) if p.current_feedforward else math.nan,
            "d_margin_m": self.sea.margin_m if p.adaptive_distance else math.nan,
            "wave_period_s": self.sea.wave_period_s if p.wave_filter else math.nan,
        }

    def _telemetry(self, t_s, phase, refs, tau, horizontal_scale, stale, extra) -> dict[str, float | str]:
        cfg, front, nav = self.config, self.front, self.navigation
        est = nav.estimate(t_s)
        d_est = extra.pop("d_est_m", est.distance_m if est is not None else math.nan)
        wv = front.water_velocity_b
        path = self.path_following
        los = path.los if cfg.task == "path_following" and path is not None else self.guidance.los
        tel = {k: math.nan for k in TELEMETRY_KEYS}
        tel.update(
            {
                "d_est_m": d_est,
                "ye_est_m": d_est - cfg.guidance.distance_m,
                "psi_d_rad": refs.psi_d_rad,
                "psi_n_est_rad": wrap_angle(refs.psi_d_rad - self.guidance.yaw_bias_rad),
                "u_d_mps": refs.u_d_mps,
                "v_d_mps": refs.v_d_mps,
                "depth_d_m": refs.depth_d_m,
                "u_est_mps": float(front.velocity_b[0]),
                "v_est_mps": float(front.velocity_b[1]),
                "ur_est_mps": float(wv[0]) if wv is not None else math.nan,
                "vr_est_mps": float(wv[1]) if wv is not None else math.nan,
                "beams_used": est.beams_used if est is not None else 0,
                "estimate_age_s": t_s - est.t_fit_s if est is not None else math.nan,
                "tau_cmd_x_n": tau[0],
                "tau_cmd_y_n": tau[1],
                "tau_cmd_z_n": tau[2],
                "tau_cmd_n_nm": tau[3],
                "horizontal_scale": horizontal_scale,
                "speed_scale": self.control.governor.scale,
                "supervisor_gamma": los.gamma,
                "y_int_m": los.y_int,
                **self._sea_telemetry(),
                **extra,
            }
        )
        tel.update(self.control.sliding_telemetry())
        tel["velocity_stale"] = float(stale)
        tel["d_fit_m"] = nav.fit_distance_m
        if nav.kalman is not None:
            t_fit = nav.kalman.t_fit_s
            tel["nav_time_since_fit_s"] = t_s - t_fit if math.isfinite(t_fit) else math.nan
            tel["nav_rejected_beams"] = float(nav.kalman.rejected_beams)
        tel["nav_status"] = nav.status(t_s)
        tel["phase"] = phase
        return tel


__all__ = ["Brain", "BrainConfig", "BrainOutput", "TELEMETRY_KEYS", "TELEMETRY_STRING_KEYS"]
