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
- :mod:`netpen.brain.mission`: the inspection's supervisor (glued in here), with its reaction
  to a finding (:mod:`netpen.brain.mission_reaction`) and its Python owner
  (:mod:`netpen.brain.mission_supervisor`);
- :mod:`netpen.brain.actuation`: control with its overrides, allocation, the governor;
- :mod:`netpen.brain.telemetry`: what it reports;
- :mod:`netpen.brain.operator`: what an operator may command (:meth:`Brain.command`);
- :mod:`netpen.brain.tick`: the glue between them (what a DVL message does, the order of a
  tick, which references a mission mode asks for), as compiled functions over the parts'
  named records, which the compiled engine calls too.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from netpen.brain.actuation import C_HSCALE, ControlStage
from netpen.brain.ardusub_mix import MixParams
from netpen.brain.control import DOFS
from netpen.brain.current_estimate import WaterCurrentEstimate
from netpen.brain.estimator import NAV_STATUS, EstimatorParams
from netpen.brain.frontend import (
    F_DEPTH,
    F_YAW,
    SensorFrontEnd,
    front_velocity_stale,
)
from netpen.brain.guidance import GuidanceParams, SpeedGovernorParams
from netpen.brain.mission_camera import CameraConfig
from netpen.brain.mission_events import EventCode, MissionEvent, describe
from netpen.brain.mission_plan import mission_plan
from netpen.brain.mission_records import MODE_FOLLOW, MissionParams, MissionState, compiled_params
from netpen.brain.mission_supervisor import MissionSupervisor
from netpen.brain.mission_timing import MissionTimer
from netpen.brain.net_navigation import NetNavigation
from netpen.brain.operator import ASCENT_RATE_MPS, MANUAL_TIMEOUT_S, SURFACE_DEPTH_M, OperatorCommand
from netpen.brain.paths import Path
from netpen.brain.references import (
    REF_DEPTH_D,
    REF_SIZE,
    References,
    ReferenceSchedule,
    hold_references,
    schedule_references,
)
from netpen.brain.safety import SafetyParams
from netpen.brain.sea import SeaParams, SeaStage
from netpen.brain.tasks import PLANE, NetFollowingReferences, PathReferences
from netpen.brain.telemetry import TELEMETRY_KEYS, TELEMETRY_STRING_KEYS, BrainOutput
from netpen.brain.tick import (
    B_ESCAPE,
    B_HAVE_REFS,
    B_LAST_REFS,
    PHASE_NAMES,
    BrainSetup,
    TickRecords,
    inspection_notes,
    inspection_step,
    mission_references,
    model_telemetry,
    net_model_inputs,
    net_task_references,
    on_dvl,
    on_thruster_status,
    path_references,
    path_telemetry,
    reaction_offset_m,
    remember_references,
    safety_tick,
    telemetry_row,
    tick_end,
    tick_start,
    tick_state,
)
from netpen.dvl_geometry import DvlGeometry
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

NO_WATER = np.full(3, np.nan)  # a DVL message without water track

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
    safety : SafetyParams
        The safety floor under every task (:mod:`netpen.brain.safety`; its model part is the
        brain's vehicle's, filled by the control stage).
    allocation_mix : MixParams or None
        Allocate inside ArduSub's mixer at its joystick gains (:mod:`netpen.brain.ardusub_mix`;
        a vehicle flown through MANUAL sticks); None: the thrusters' own limits (2.29).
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
    safety: SafetyParams = field(default_factory=SafetyParams)
    allocation_mix: MixParams | None = None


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
            config.dvl, g.direction, needs_planes, config.net_timeout_s, config.estimator,
            raw_fit=config.net_model == "map",
        )  # fmt: skip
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
        self.control = ControlStage(
            config.vehicle, config.controllers, config.speed_governor, config.safety, config.allocation_mix
        )
        self.sea = SeaStage(self._sea_params(config))
        self._refs = np.zeros(REF_SIZE)  # this tick's references (the REF_* slots)
        # reference tracking's signals as rows (schedule_references)
        self._schedule = config.references.record if config.references is not None else np.zeros((4, 6))
        self._tel = np.zeros(len(TELEMETRY_KEYS))  # this tick's telemetry row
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

    # the parts, by what they are
    @property
    def controllers(self):
        """The four DOF controllers, by DOF name."""
        return self.control.controllers

    @property
    def allocator(self):
        """The thrust allocator in use (with the failed thrusters)."""
        return self.control.allocator

    @property
    def guidance(self):
        """The net-following guidance law."""
        return self.net_following.guidance

    @property
    def nav(self):
        """The Kalman filter, or None with the thesis's raw fit."""
        return self.navigation.kalman

    def setup(self) -> BrainSetup:
        """The brain's parameters as :func:`~netpen.brain.tick.brain_tick` reads them (the compiled
        engine's), from its own objects.

        Returns
        -------
        BrainSetup
            The navigation, guidance, control, sea, current and mission records, the control
            period and the allocations (healthy, and without each single thruster).
        """
        cfg, g = self.config, self.config.guidance
        sup = self.mission
        mission = sup.kernel_params if sup is not None else compiled_params(MissionParams())
        plan = (
            sup.plan
            if sup is not None
            else mission_plan(MissionParams(), CameraConfig(), g.distance_m, g.direction)
        )
        a = self.control.allocators_by_failure[0]
        pf = self.path_following
        # a placeholder path for the other tasks (brain_tick reads it only when following a path)
        path = (pf or PathReferences(g, Path([[0.0, 0.0], [1.0, 0.0]]), 0.0, self.dt_s)).record
        return BrainSetup(
            self.navigation.params, self.net_following.record, self.net_following.map_record,
            self._los().record, self.control.params,
            self.sea.params, self.current.params, sup is not None, cfg.task == "reference_tracking",
            self._schedule, cfg.task == "path_following", path, mission, plan, self.dt_s,
            (a.B_pinv, a.B, a.lo, a.hi),
            np.stack([failed.B_pinv for failed in self.control.allocators_by_failure]),
        )  # fmt: skip

    def records(self) -> TickRecords:
        """Copies of the brain's records as they are now (the compiled engine runs on them).

        Returns
        -------
        TickRecords
            The readings, raw fit, filter, tick and control state arrays and the laws', LOS,
            mission, current and sea states.
        """
        nav = self.navigation
        return TickRecords(
            self.front.F.copy(), nav.R.copy(), nav.N.copy(), self.B.copy(), self.control.C.copy(),
            self.net_following.net_map.M.copy(),
            self.control.laws_state, self._los().state,
            self.mission.record if self.mission is not None else MissionState(), self.current.state,
            self.sea.state,
        )  # fmt: skip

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
        self.net_following.reset()
        if self.path_following is not None:
            self.path_following.reset()
        self.control.reset()
        self.B = tick_state()  # hover heading, last references, escape, queued notes (netpen.brain.tick)
        self._events_reported = 0
        self.operator_mode = "auto"  # netpen.brain.operator.MODES
        self._operator_queue: list[OperatorCommand] = []
        self._operator_events: list[MissionEvent] = []
        self._manual: tuple[float, np.ndarray] | None = None  # (t received, sticks)
        self._hold: tuple[float, float] | None = None  # (heading, depth) held without a net estimate
        self._last_phase = "init"
        self._comparison = [math.nan] * 3  # this tick's net models' comparison (net_model_inputs)
        self._findings: list[FindingAlert | FindingVerdict] = []  # the payload's, for the next tick
        self.timing = MissionTimer(self) if self.mission is not None and cfg.mission_plan != "fixed" else None

    # -- messages in ---------------------------------------------------------------------
    def handle(self, msg: SensorMessage | FindingMessage) -> None:
        """Take one sensor message (any of :data:`netpen.messages.SensorMessage`) or a message of
        the inspection payload (:data:`netpen.messages.FindingMessage`).

        Attitude, depth, navigation velocity and position go to the front end, DVL pings to
        navigation (and the velocity, water track and current estimate,
        :func:`~netpen.brain.tick.on_dvl`), thruster status to the allocation (failures are noted
        for the mission, :func:`~netpen.brain.tick.on_thruster_status`). The payload's finding
        alerts and verdicts are queued for the mission and applied at the next tick, like operator
        commands (ignored unless the task is an inspection).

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
            mask = float(sum(1 << i for i in failed))
            if on_thruster_status(self.B, self.control.C, float(msg.t_s), mask, self.mission is not None):
                self.control.set_failed_thrusters(failed)
        elif isinstance(msg, FindingAlert | FindingVerdict):
            if self.mission is not None:
                self._findings.append(msg)
        else:
            raise TypeError(f"unknown message type {type(msg).__name__}")

    def _on_dvl(self, msg: DvlMessage) -> None:
        F, nav = self.front.F, self.navigation
        ranges = np.ascontiguousarray(msg.slant_range_m, dtype=float)
        valid = np.array(msg.beam_valid, dtype=np.bool_)  # a copy: sanitised in place
        water = msg.water_velocity_d_mps
        water = NO_WATER if water is None else np.ascontiguousarray(water, dtype=float)
        nf = self.net_following
        _, self.current.state, self.sea.state = on_dvl(
            self.B, F, nav.R, nav.N, nf.net_map.M, nav.params, nf.map_record, self.current.params,
            self.sea.params, float(msg.t_s), ranges, valid,
            np.ascontiguousarray(msg.velocity_d_mps, dtype=float), bool(msg.velocity_valid), water,
            float(msg.figure_of_merit_mps), self.current.state, self.sea.state, self.mission is not None,
        )  # fmt: skip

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
            F, B = self.front.F, self.B
            held = B[B_HAVE_REFS] > 0 and mode == "hold"
            depth = B[B_LAST_REFS + REF_DEPTH_D] if held else F[F_DEPTH]
            self._hold = (float(F[F_YAW]), float(depth))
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
                self.navigation.set_direction(cfg.guidance.direction)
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
        self.navigation.set_direction(direction)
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
    def _model_inputs(self, t_s: float, offset_m: float):
        """What the net models answer (:func:`~netpen.brain.tick.net_model_inputs`); the
        comparison of Fig. 10.1 kept for the telemetry."""
        nav, nf = self.navigation, self.net_following
        model, *self._comparison = net_model_inputs(
            self.B, nav.R, nav.N, nf.net_map.M, nav.params, nf.record, nf.map_record, self.sea.active, t_s,
            offset_m,
        )  # fmt: skip
        return model

    def _net_references(self, t_s: float, refs: np.ndarray) -> tuple[str, float]:
        nav, nf, los, sea = self.navigation, self.net_following, self.guidance.los, self.sea
        model = self._model_inputs(t_s, 0.0)
        phase, distance, los.state = net_task_references(
            self.B, self.control.C, self.front.F, nav.R, nav.N, nav.params, self.control.safety, nf.record,
            los.record, los.state, sea.active, sea.state.speed_factor, self.control.speed_scale, t_s, model,
            refs,
        )  # fmt: skip
        return PHASE_NAMES[phase], distance

    def _inspection_references(self, t_s: float, refs: np.ndarray) -> tuple[str, float, float]:
        nav, mission, nf, los = self.navigation, self.mission, self.net_following, self.guidance.los
        B, F, C, sea = self.B, self.front.F, self.control.C, self.sea
        mission.record, self.current.state, n = inspection_notes(
            B, F, nav.R, nav.N, C, nav.params, self.current.params, self.control.safety,
            mission.kernel_params.abort_on_thruster_failure, t_s, mission.record, self.current.state,
            mission.buffer, 0,
        )  # fmt: skip
        mission.keep(n)
        self._apply_findings(t_s)
        depth_m = float(F[F_DEPTH])
        if self.timing is not None:
            self.timing.before(t_s, depth_m)
        n_events = len(mission.events)
        mission.record, cmd, n = inspection_step(
            mission.kernel_params, mission.plan, F, nav.R, nav.N, nav.params, sea.params, sea.state,
            C[C_HSCALE], t_s, mission.record, mission.buffer, 0,
        )  # fmt: skip
        mission.keep(n)
        if self.timing is not None:
            self.timing.after(t_s, depth_m, mission.events[n_events:])
        model = PLANE
        if cmd.mode == MODE_FOLLOW:
            model = self._model_inputs(t_s, reaction_offset_m(cmd, nf.record))
        phase, distance, los.state = mission_references(
            cmd, B, F, nav.R, nav.N, nav.params, nf.record, los.record, los.state, sea.active,
            sea.state.speed_factor, self.control.speed_scale, t_s, model, refs,
        )  # fmt: skip
        return PHASE_NAMES[phase], distance, float(mission.record.band + 1)

    def _apply_findings(self, t_s: float) -> None:
        """The payload's alerts and verdicts queued since the last tick, to the mission."""
        for msg in self._findings:
            if isinstance(msg, FindingAlert):
                # the gate refuses to close in where the sea laws' adaptive margin leaves no room
                margin = self.sea.margin_m if self.sea.active and self.sea.params.adaptive_distance else 0.0
                self.mission.alert(
                    t_s, msg.finding, msg.confidence, msg.azimuth_rad, msg.depth_m, margin,
                    self.config.guidance.distance_m, msg.ahead_m,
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

        The order is :func:`~netpen.brain.tick.brain_tick`'s: the tick's start, the references
        of the task, control and allocation, the telemetry; with the operator's commands after
        the start and what only the python brain has (mission timing, the payload's findings) in
        their places.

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
        front, F, nav, B = self.front, self.front.F, self.navigation, self.B
        if not front.ready:
            return BrainOutput(ThrusterCommand(t_s, np.zeros(cfg.vehicle.thrusters.count)), {"phase": "init"})
        t_s = float(t_s)
        nf = self.net_following
        self.sea.state = tick_start(
            B,
            F,
            nav.R,
            nav.N,
            nf.net_map.M,
            nav.params,
            nf.map_record,
            self.sea.params,
            self.dt_s,
            t_s,
            self.current.state,
            self.sea.state,
        )
        extra: dict[str, float] = {}
        self._apply_operator(t_s)
        cfg = self.config
        if self.operator_mode != "auto":
            return self._operator_step(t_s, extra)
        refs = self._refs
        distance, band = math.nan, math.nan
        self._comparison = [math.nan] * 3  # the net models' comparison (net_model_inputs)
        if cfg.task == "inspection":
            phase, distance, band = self._inspection_references(t_s, refs)
        elif cfg.task == "reference_tracking":
            phase = "track"
            schedule_references(self._schedule, t_s, refs)
        elif cfg.task == "path_following":
            pf = self.path_following
            code, path_crosstrack, pf.los.state = path_references(
                B, F, pf.record, pf.los.record, pf.los.state, self.control.speed_scale, refs
            )
            phase = PHASE_NAMES[code]
        else:
            phase, distance = self._net_references(t_s, refs)
        commands, telemetry = self._tick_end(
            t_s,
            phase,
            refs,
            phase == "search",
            B[B_ESCAPE],
            self.sea.active,
            distance,
            band,
            extra,
            path_crosstrack if cfg.task == "path_following" else None,
        )
        events, done = self._events(), False
        if self.mission is not None:
            done = self.mission.state.phase in ("done", "aborted")
        self._last_phase = phase
        return BrainOutput(ThrusterCommand(t_s, commands), telemetry, events, done)

    def _events(self) -> tuple:
        events = tuple(self._operator_events)
        self._operator_events.clear()
        if self.mission is not None:
            events = tuple(self.mission.events[self._events_reported :]) + events
            self._events_reported = len(self.mission.events)
        return events

    def _operator_step(self, t_s: float, extra: dict) -> BrainOutput:
        """A tick the operator drives: manual thrust, hold or the surfacing of an abort."""
        F, mode = self.front.F, self.operator_mode
        phase = f"operator_{mode}"
        refs = self._refs
        if mode != "manual":
            self._operator_references(t_s).write(refs)
            nan = math.nan
            commands, telemetry = self._tick_end(t_s, phase, refs, False, nan, False, nan, nan, extra)
        else:  # the sticks, allocated directly; the laws do not run
            hold_references(refs, F[F_YAW], 0.0, F[F_DEPTH])
            remember_references(self.B, refs)
            nav, current = self.navigation, self.current.state
            have_current = not math.isnan(current.north_mps)
            cn, ce = (current.north_mps, current.east_mps) if have_current else (0.0, 0.0)
            safety_tick(
                self.control.safety, self.control.C, F, nav.R, nav.N, nav.params, self.sea.params,
                self.sea.state, t_s, have_current, cn, ce,
            )  # fmt: skip
            tau, alloc = self.control.direct(self._manual[1])
            commands = alloc.commands
            nav, control = self.navigation, self.control
            telemetry_row(
                self._tel, t_s, F, nav.R, nav.N, control.C, nav.params, self.net_following.record.distance_m,
                self.net_following.record.yaw_bias_rad, refs, math.nan, tau, self.guidance.los.gamma,
                self.guidance.los.y_int, bool(front_velocity_stale(F, t_s, False)), math.nan,
                control.params.laws, control.laws_state, self.sea.params, self.sea.state,
            )  # fmt: skip
            telemetry = self._telemetry(nav.status(t_s), phase, extra)
        done = mode == "abort" and F[F_DEPTH] <= SURFACE_DEPTH_M
        if done and self._last_phase != phase + "_done":
            self._operator_note(t_s, "aborted", EventCode.AT_SURFACE)
            phase = telemetry["phase"] = phase + "_done"
        self._last_phase = phase
        return BrainOutput(ThrusterCommand(t_s, commands), telemetry, self._events(), bool(done))

    def _los(self):
        """The LOS law of the task: path following's, else net following's."""
        path = self.path_following
        return path.los if self.config.task == "path_following" and path is not None else self.guidance.los

    def _tick_end(self, t_s, phase, refs, search, escape_rad, apply_sea, distance, band, extra,
                  path_crosstrack_m=None):  # fmt: skip
        """The end of a tick (:func:`~netpen.brain.tick.tick_end`): control, allocation and the
        telemetry (path following's with its crosstrack). Returns the thruster commands and the
        telemetry."""
        nav, control, los = self.navigation, self.control, self._los()
        current, a, following = self.current.state, control.allocator, self.net_following.record
        have_current = not math.isnan(current.north_mps)
        cn, ce = (current.north_mps, current.east_mps) if have_current else (0.0, 0.0)
        tau, commands = np.empty(4), np.empty(a.B_pinv.shape[0])
        control.laws_state, self.sea.state, nav_status = tick_end(
            control.params, nav.params, self.sea.params, control.C, self.front.F, nav.R, nav.N, self.B,
            control.laws_state, self.sea.state, refs, bool(search), t_s, self.dt_s, float(escape_rad),
            bool(apply_sea), have_current, cn, ce, a.B_pinv, a.B, a.lo, a.hi, tau, control.forces, commands,
            control.achieved, self._tel, following.distance_m, following.yaw_bias_rad, float(distance),
            los.gamma, los.y_int, float(band),
        )  # fmt: skip
        if path_crosstrack_m is not None:
            path_telemetry(self._tel, self.front.F, float(path_crosstrack_m))
        if not math.isnan(distance):  # the net models' comparison, on a tick that follows the net
            model_telemetry(self._tel, *self._comparison)
        return commands, self._telemetry(NAV_STATUS[nav_status], phase, extra)

    def _telemetry(self, nav_status: str, phase: str, extra: dict) -> dict[str, float | str]:
        """The tick's telemetry row as a dictionary, with the python brain's own keys (``extra``),
        the phase and the navigation status."""
        tel: dict[str, float | str] = dict(zip(TELEMETRY_KEYS, self._tel.tolist(), strict=True))
        tel.update(extra)
        tel["nav_status"] = nav_status
        tel["phase"] = phase
        return tel


__all__ = ["Brain", "BrainConfig", "BrainOutput", "TELEMETRY_KEYS", "TELEMETRY_STRING_KEYS"]
