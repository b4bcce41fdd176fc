"""Scenario files: TOML, validated against a typed schema at load.

Every key carries its unit in its name; degrees appear only here (``_deg``).
A wrong key, type, range or a non-finite number raises :class:`ScenarioError`
with one line naming the field, e.g.
``scenario.toml: current.speed_mps: must be >= 0 (got -0.3)``.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import Annotated, Any, Literal

import tomli_w
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from netpen.vehicle_config import VEHICLE_DIR, available_vehicles


class ScenarioError(ValueError):
    """A scenario could not be loaded; the message is one line naming the field."""


class _Model(BaseModel):
    # strict: "3.0" is not a number; forbid: unknown keys are errors; no inf/nan anywhere.
    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False, frozen=True)


PosFloat = Annotated[float, Field(gt=0)]
NonNegFloat = Annotated[float, Field(ge=0)]
Vec2 = Annotated[list[float], Field(min_length=2, max_length=2)]
Vec3 = Annotated[list[float], Field(min_length=3, max_length=3)]


class WallNetSpec(_Model):
    kind: Literal["wall"]
    point_ne_m: Vec2 = [0.0, 0.0]
    bearing_deg: float = 0.0


class BasinNetSpec(_Model):
    kind: Literal["basin"]
    origin_ne_m: Vec2 = [0.0, 0.0]
    length_m: PosFloat = 8.0
    width_m: PosFloat = 4.0
    depth_m: PosFloat = 4.0
    corner_deg: Annotated[float, Field(gt=90, le=180)] = 150.0
    corner_at_m: PosFloat = 5.0
    rotation_deg: float = 0.0


class CageNetSpec(_Model):
    kind: Literal["cage"]
    center_ne_m: Vec2 = [0.0, 0.0]
    circumference_m: PosFloat = 157.0
    moorings: Annotated[int, Field(ge=3, le=64)] = 8
    kink_deg: NonNegFloat = 20.0
    wall_depth_m: PosFloat = 15.0
    bottom_depth_m: PosFloat = 25.0
    # a realistic net (meshed): pushed in by the scenario's current, calibrated to measured
    # volume loss (20 % at 0.13 m/s, 40 % at 0.35 m/s), and sagging between moorings
    current_deformation: bool = False
    sag_m: NonNegFloat = 0.0

    @model_validator(mode="after")
    def _check(self):
        if self.kink_deg > 360.0 / self.moorings + 1e-9:
            raise ValueError(f"kink_deg: must be <= 360/moorings = {360.0 / self.moorings:g}")
        if self.bottom_depth_m <= self.wall_depth_m:
            raise ValueError("bottom_depth_m: must be deeper than wall_depth_m")
        return self


class MeshNetSpec(_Model):
    """A net from a mesh file (OBJ/STL/PLY; needs pip install 'netpen[mesh]')."""

    kind: Literal["mesh"]
    path: str
    scale: PosFloat = 1.0
    offset_ned_m: Vec3 = [0.0, 0.0, 0.0]
    z_up: bool = False  # the file's z axis points up (most CAD tools): flip it

    @model_validator(mode="after")
    def _check(self):
        if not Path(self.path).is_file():
            raise ValueError(f"path: mesh file not found: {self.path}")
        return self


NetSpec = Annotated[WallNetSpec | BasinNetSpec | CageNetSpec | MeshNetSpec, Field(discriminator="kind")]


class VehicleSpec(_Model):
    preset: str = "argus-mini"
    position_ned_m: Vec3 = [7.27, 17.55, 6.0]
    euler_deg: Vec3 = [0.0, 0.0, 67.5]

    @model_validator(mode="after")
    def _check(self):
        if not (VEHICLE_DIR / f"{self.preset}.toml").is_file() and not Path(self.preset).is_file():
            raise ValueError(
                f"preset: unknown vehicle {self.preset!r} (have: {', '.join(available_vehicles())})"
            )
        return self


class CurrentSpec(_Model):
    speed_mps: NonNegFloat = 0.0
    toward_deg: float = 0.0


class WavesSpec(_Model):
    hs_m: NonNegFloat = 0.0  # significant wave height; 0 = calm
    tp_s: PosFloat = 16.0  # peak period
    gamma: Annotated[float, Field(ge=1, le=10)] = 3.3  # JONSWAP peak enhancement
    toward_deg: float = 90.0  # compass direction the waves travel toward
    components: Annotated[int, Field(ge=1, le=2000)] = 100


class DvlSpec(_Model):
    rate_hz: PosFloat = 5.0
    beam_angle_deg: Annotated[float, Field(gt=0, lt=60)] = 25.0
    max_range_m: PosFloat = 6.0
    blanking_m: NonNegFloat = 0.1
    range_noise_std_m: NonNegFloat = 0.0
    velocity_noise_std_mps: NonNegFloat = 0.0
    water_track: bool = True  # the device also outputs velocity relative to the water
    # the real device on a real net (SPEC §5); all zero = ideal
    range_noise_per_m: NonNegFloat = 0.0  # sigma grows with range: std + per_m * range
    ping_loss_probability: Annotated[float, Field(ge=0, le=1)] = 0.0  # per beam and ping
    jump_probability: Annotated[float, Field(ge=0, le=1)] = 0.0  # per beam and ping
    jump_std_m: NonNegFloat = 1.0
    fish_density: Annotated[float, Field(ge=0, le=10)] = 0.0  # 1 = a dense farm: few clear beams beyond 7 m


class NavDvlSpec(_Model):
    """A down-looking navigation DVL locked on the seabed (open-water tests)."""

    enabled: bool = False
    rate_hz: PosFloat = 5.0
    velocity_noise_std_mps: NonNegFloat = 0.0


class PositioningSpec(_Model):
    """Acoustic positioning (USBL) for path following."""

    enabled: bool = False
    rate_hz: PosFloat = 10.0
    noise_std_m: NonNegFloat = 0.0


class NavigationSpec(_Model):
    """The brain's navigation: "none" = the thesis's raw single-ping fit; "kalman" =
    beam gating, coasting and a Kalman filter on the net-relative state."""

    estimator: Literal["none", "kalman"] = "none"
    range_sigma_m: PosFloat = 0.03
    beam_gate_m: PosFloat = 0.3
    coast_limit_s: PosFloat = 10.0


class CameraSpec(_Model):
    """The inspection camera, looking along the body x axis (a wide-angle lens)."""

    hfov_deg: Annotated[float, Field(gt=0, lt=180)] = 80.0
    vfov_deg: Annotated[float, Field(gt=0, lt=180)] = 60.0
    min_range_m: NonNegFloat = 0.3
    max_range_m: PosFloat = 4.0  # useful range for inspecting the mesh


class MissionSpec(_Model):
    depths_m: list[NonNegFloat] = []  # explicit bands; empty: spaced from the camera footprint
    first_depth_m: NonNegFloat = 3.0
    last_depth_m: NonNegFloat = 12.0
    footprint_overlap: Annotated[float, Field(ge=0, lt=0.9)] = 0.15
    min_distance_m: PosFloat = 1.5
    max_depth_m: PosFloat = 20.0
    lap_margin_deg: NonNegFloat = 15.0
    lost_net_timeout_s: PosFloat = 20.0
    saturation_abort_s: PosFloat = 60.0
    search_speed_mps: PosFloat = 0.2
    search_leg_s: PosFloat = 60.0
    search_timeout_s: PosFloat = 300.0
    abort_on_thruster_failure: bool = True  # escape from the net and surface when a thruster fails

    @model_validator(mode="after")
    def _check(self):
        if self.last_depth_m < self.first_depth_m:
            raise ValueError("last_depth_m: must not be shallower than first_depth_m")
        return self


Window = Annotated[list[NonNegFloat], Field(min_length=2, max_length=2)]


class FaultsSpec(_Model):
    """Injected faults (fault tests). Times in seconds from the start; unset = none."""

    dvl_frozen_from_s: NonNegFloat | None = None  # the DVL repeats its last message
    dvl_blackout_s: Window | None = None  # [start, end]: no returns on any beam
    dvl_stuck_beam: Annotated[int, Field(ge=1, le=4)] | None = None  # one beam reports a constant range
    dvl_stuck_range_m: PosFloat = 2.0
    dvl_stuck_from_s: NonNegFloat = 0.0
    dvl_nan_s: Window | None = None  # [start, end]: NaN ranges and velocity, flags still valid
    thruster_failed: Annotated[int, Field(ge=1, le=16)] | None = None  # 1-based, produces no thrust ...
    thruster_failed_from_s: NonNegFloat = 0.0  # ... from then on
    current_step_at_s: NonNegFloat | None = None  # the current changes at once to:
    current_step_speed_mps: NonNegFloat = 0.5
    current_step_toward_deg: float = 90.0


class DepthSensorSpec(_Model):
    rate_hz: PosFloat = 10.0
    noise_std_m: NonNegFloat = 0.0


class AttitudeSensorSpec(_Model):
    rate_hz: PosFloat = 20.0
    angle_noise_std_deg: NonNegFloat = 0.0
    rate_noise_std_degps: NonNegFloat = 0.0


class SpeedSupervisorSpec(_Model):
    """(7.14). mode "safe" slows only the along-net motion; "thesis" scales all of it."""

    enabled: bool = False
    mode: Literal["safe", "thesis"] = "safe"
    e_tol: PosFloat = 0.05
    e_max: PosFloat = 1.0
    q: Annotated[list[NonNegFloat], Field(min_length=3, max_length=3)] = [1.0, 1.0, 1.0]

    @model_validator(mode="after")
    def _check(self):
        if self.e_max <= self.e_tol:
            raise ValueError("e_max: must be larger than e_tol")
        return self


class GuidanceSpec(_Model):
    distance_m: PosFloat = 3.0
    speed_mps: PosFloat = 0.35
    depth_m: NonNegFloat = 6.0
    direction: Literal["starboard", "port"] = "starboard"
    lookahead_m: PosFloat = 1.0
    # Slow the along-net motion while the thrusters saturate, so distance keeping
    # keeps its thrust (netpen's addition; false = the thesis's plain (7.2)).
    thrust_limited_speed: bool = True
    # net model: "plane" (one ping, the thesis), "curved" (past/present/future planes,
    # 6.6), "map" (many pings: corner anticipation, netpen's)
    net_model: Literal["plane", "curved", "map"] = "plane"
    feedforward_rho_m: NonNegFloat = 0.0  # rho of (7.12), 0 <= rho <= lookahead (7.13)
    along_track_gain_m: PosFloat = 0.25  # Lambda of (6.16)
    map_memory_s: PosFloat = 20.0
    look_ahead_yaw_deg: Annotated[float, Field(ge=0, le=45)] = 0.0  # heading turned toward travel
    compare_net_models: bool = False  # log the alternatives' crosstracks too (Fig. 10.1)
    sigma: NonNegFloat = 0.0  # integral gain of (7.10)
    relative_velocity: bool = False  # track water-relative velocities (7.10)
    heading_offset_deg: float = -90.0  # path following: heading relative to the path tangent
    speed_supervisor: SpeedSupervisorSpec = SpeedSupervisorSpec()

    @model_validator(mode="after")
    def _check(self):
        if self.feedforward_rho_m > self.lookahead_m:
            raise ValueError("feedforward_rho_m: must not exceed lookahead_m (7.13)")
        return self


class PathSpec(_Model):
    waypoints_ne_m: Annotated[list[Vec2], Field(min_length=2)] = [[0.0, 0.0], [100.0, 0.0]]
    kind: Literal["line", "spline"] = "line"


class _SignalSpec(_Model):
    """A reference signal; offset and amplitude carry the DOF's unit in their names."""

    kind: Literal["hold", "step", "sine", "pulse"] = "hold"
    t0_s: NonNegFloat = 0.0
    omega_radps: NonNegFloat = 0.0
    period_s: PosFloat = 60.0


class HeadingSignalSpec(_SignalSpec):
    offset_deg: float = 0.0
    amplitude_deg: float = 0.0


class DepthSignalSpec(_SignalSpec):
    offset_m: float = 6.0
    amplitude_m: float = 0.0


class VelocitySignalSpec(_SignalSpec):
    offset_mps: float = 0.0
    amplitude_mps: float = 0.0


class ReferencesSpec(_Model):
    heading: HeadingSignalSpec = HeadingSignalSpec()
    depth: DepthSignalSpec = DepthSignalSpec()
    surge: VelocitySignalSpec = VelocitySignalSpec()
    sway: VelocitySignalSpec = VelocitySignalSpec()


GAIN_KEYS = {
    "pid": ("kp", "ki", "kd", "antiwindup_time_s"),
    "smc": ("lam", "k_s", "k_d", "phi", "antiwindup_time_s", "g_z_n", "mass_estimate_kg"),
    "sta": ("lam", "epsilon", "gamma", "omega", "alpha_m", "alpha0", "antiwindup_time_s"),
    "sta-shtessel": (
        "lam",
        "epsilon",
        "gamma",
        "omega",
        "alpha_m",
        "alpha0",
        "alpha_min",
        "eta",
        "antiwindup_time_s",
    ),
}


class GainsSpec(_Model):
    kp: NonNegFloat | None = None
    ki: NonNegFloat | None = None
    kd: NonNegFloat | None = None
    antiwindup_time_s: PosFloat | None = None
    lam: NonNegFloat | None = None
    k_s: NonNegFloat | None = None
    k_d: NonNegFloat | None = None
    phi: PosFloat | None = None
    g_z_n: float | None = None
    mass_estimate_kg: PosFloat | None = None
    epsilon: NonNegFloat | None = None
    gamma: NonNegFloat | None = None
    omega: NonNegFloat | None = None
    alpha_m: NonNegFloat | None = None
    alpha0: NonNegFloat | None = None
    alpha_min: NonNegFloat | None = None
    eta: NonNegFloat | None = None

    def given(self) -> dict:
        return {k: v for k, v in self.model_dump().items() if v is not None}


class ControlGainsSpec(_Model):
    heading: GainsSpec = GainsSpec()
    depth: GainsSpec = GainsSpec()
    surge: GainsSpec = GainsSpec()
    sway: GainsSpec = GainsSpec()


ControllerName = Literal["pid", "smc", "sta", "sta-shtessel"]


class ControlSpec(_Model):
    heading: ControllerName = "pid"
    depth: ControllerName = "pid"
    surge: ControllerName = "pid"
    sway: ControllerName = "pid"
    gains: ControlGainsSpec = ControlGainsSpec()

    @model_validator(mode="after")
    def _check(self):
        for dof in ("heading", "depth", "surge", "sway"):
            kind = getattr(self, dof)
            for key in getattr(self.gains, dof).given():
                if key not in GAIN_KEYS[kind]:
                    raise ValueError(
                        f"gains.{dof}.{key}: not a gain of {kind!r} (its gains: {', '.join(GAIN_KEYS[kind])})"
                    )
        return self


class SimSpec(_Model):
    physics_hz: PosFloat = 100.0
    control_hz: PosFloat = 10.0
    # "python": the brain and world objects, every feature (the reference); "compiled": the
    # fused numba loop of net following (PID, plane, ideal sensors), ~10x faster, same result
    engine: Literal["python", "compiled"] = "python"

    @model_validator(mode="after")
    def _check(self):
        ratio = self.physics_hz / self.control_hz
        if abs(ratio - round(ratio)) > 1e-9 or ratio < 1:
            raise ValueError("control_hz: physics_hz / control_hz must be a whole number >= 1")
        return self


class MetricsSpec(_Model):
    settle_s: NonNegFloat = 60.0
    collision_distance_m: PosFloat = 0.45


class Scenario(_Model):
    name: str = "default-cage"
    seed: Annotated[int, Field(ge=0)] = 1
    duration_s: PosFloat = 600.0
    task: Literal["net_following", "path_following", "reference_tracking", "inspection"] = "net_following"
    net: NetSpec = CageNetSpec(kind="cage")
    vehicle: VehicleSpec = VehicleSpec()
    current: CurrentSpec = CurrentSpec()
    waves: WavesSpec = WavesSpec()
    dvl: DvlSpec = DvlSpec()
    nav_dvl: NavDvlSpec = NavDvlSpec()
    positioning: PositioningSpec = PositioningSpec()
    navigation: NavigationSpec = NavigationSpec()
    camera: CameraSpec = CameraSpec()
    mission: MissionSpec = MissionSpec()
    faults: FaultsSpec = FaultsSpec()
    depth_sensor: DepthSensorSpec = DepthSensorSpec()
    attitude_sensor: AttitudeSensorSpec = AttitudeSensorSpec()
    guidance: GuidanceSpec = GuidanceSpec()
    path: PathSpec = PathSpec()
    references: ReferencesSpec = ReferencesSpec()
    control: ControlSpec = ControlSpec()
    sim: SimSpec = SimSpec()
    metrics: MetricsSpec = MetricsSpec()

    @model_validator(mode="after")
    def _check(self):
        if self.task == "path_following" and not self.positioning.enabled:
            raise ValueError("positioning.enabled: path following needs acoustic positioning")
        return self

    def with_changes(self, **dotted: Any) -> Scenario:
        """A validated copy with fields replaced by dotted path.

        ``scenario.with_changes(**{"current.speed_mps": 0.3})``
        """
        data = self.model_dump()
        for path, value in dotted.items():
            node = data
            *parents, leaf = path.split(".")
            for i, p in enumerate(parents):
                if not isinstance(node, dict) or p not in node or not isinstance(node[p], dict | None):
                    raise ScenarioError(f"{'.'.join(parents[: i + 1])}: unknown table (in {path!r})")
                if node[p] is None:
                    node[p] = {}
                node = node[p]
            node[leaf] = value
        return scenario_from_dict(data, source="<with_changes>")

    def to_toml(self) -> str:
        return tomli_w.dumps(self.model_dump(exclude_none=True))


def _format_error(err: dict, source: str) -> str:
    loc = [str(p) for p in err["loc"]]
    # a discriminated union puts its tag in the path ("net.cage.moorings"): drop it
    if len(loc) >= 2 and loc[0] == "net" and loc[1] in ("wall", "basin", "cage", "mesh"):
        del loc[1]
    field = ".".join(loc)
    typ = err["type"]
    got = err.get("input")
    msg = err["msg"]
    if typ == "extra_forbidden":
        msg = "unknown key"
    elif typ == "value_error":
        msg = msg.removeprefix("Value error, ")
        if ": " in msg:  # our validators name the field themselves
            sub, msg = msg.split(": ", 1)
            field = f"{field}.{sub}" if field else sub
    elif typ == "finite_number":
        msg = "must be a finite number"
    elif typ == "union_tag_invalid":
        field, msg = "net.kind", "must be one of 'wall', 'basin', 'cage', 'mesh'"
    elif typ == "missing":
        msg = "required key is missing"
    detail = "" if typ in ("missing", "extra_forbidden") or isinstance(got, dict) else f" (got {got!r})"
    return f"{source}: {field}: {msg}{detail}"


def _reject_non_finite(data: Any, path: str = "") -> None:
    """TOML allows nan and inf; a scenario does not."""
    if isinstance(data, float) and not math.isfinite(data):
        raise ScenarioError(f"{path}: must be a finite number (got {data!r})")
    if isinstance(data, dict):
        for k, v in data.items():
            _reject_non_finite(v, f"{path}.{k}" if path else k)
    elif isinstance(data, list):
        for i, v in enumerate(data):
            _reject_non_finite(v, f"{path}[{i}]")


def scenario_from_dict(data: dict, source: str = "<scenario>") -> Scenario:
    try:
        _reject_non_finite(data)
    except ScenarioError as exc:
        raise ScenarioError(f"{source}: {exc}") from None
    try:
        return Scenario.model_validate(data)
    except ValidationError as exc:
        raise ScenarioError(_format_error(exc.errors()[0], source)) from None


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario TOML file; raises ScenarioError naming the field."""
    p = Path(path)
    if not p.is_file():
        raise ScenarioError(f"{p}: file not found")
    try:
        with p.open("rb") as fh:
            data = tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{p}: invalid TOML: {exc}") from None
    except UnicodeDecodeError:
        raise ScenarioError(f"{p}: invalid TOML: not UTF-8 text") from None
    return scenario_from_dict(data, source=p.name)


def default_scenario() -> Scenario:
    """The built-in default: 157 m cage, 8 moorings, d_d 3 m, U_d 0.35 m/s, 6 m, starboard, 600 s."""
    return Scenario()


def default_inspection_scenario() -> Scenario:
    """The built-in inspection: the 157 m cage in a 0.35 m/s current and Hs 1 m / Tp 8 s
    waves, a DVL with 2 % ping loss, 1 % range jumps, 2 cm noise and moderate fish; depth
    bands from 3 to 12 m spaced by the camera footprint; the Kalman navigation."""
    return scenario_from_dict(
        {
            "name": "inspection",
            "seed": 1,
            "duration_s": 7200.0,
            "task": "inspection",
            "vehicle": {"position_ned_m": [6.0, 8.0, 0.5], "euler_deg": [0.0, 0.0, 30.0]},
            "current": {"speed_mps": 0.35, "toward_deg": 90.0},
            "waves": {"hs_m": 1.0, "tp_s": 8.0, "toward_deg": 90.0},
            "dvl": {
                "range_noise_std_m": 0.02,
                "velocity_noise_std_mps": 0.01,
                "ping_loss_probability": 0.02,
                "jump_probability": 0.01,
                "fish_density": 0.5,
            },
            "navigation": {"estimator": "kalman"},
            "mission": {"first_depth_m": 3.0, "last_depth_m": 12.0},
            "metrics": {"settle_s": 0.0},
        },
        source="<default inspection>",
    )
