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

    @model_validator(mode="after")
    def _check(self):
        if self.kink_deg > 360.0 / self.moorings + 1e-9:
            raise ValueError(f"kink_deg: must be <= 360/moorings = {360.0 / self.moorings:g}")
        if self.bottom_depth_m <= self.wall_depth_m:
            raise ValueError("bottom_depth_m: must be deeper than wall_depth_m")
        return self


NetSpec = Annotated[WallNetSpec | BasinNetSpec | CageNetSpec, Field(discriminator="kind")]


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


class DvlSpec(_Model):
    rate_hz: PosFloat = 5.0
    beam_angle_deg: Annotated[float, Field(gt=0, lt=60)] = 25.0
    max_range_m: PosFloat = 6.0
    blanking_m: NonNegFloat = 0.1
    range_noise_std_m: NonNegFloat = 0.0
    velocity_noise_std_mps: NonNegFloat = 0.0


class DepthSensorSpec(_Model):
    rate_hz: PosFloat = 10.0
    noise_std_m: NonNegFloat = 0.0


class AttitudeSensorSpec(_Model):
    rate_hz: PosFloat = 20.0
    angle_noise_std_deg: NonNegFloat = 0.0
    rate_noise_std_degps: NonNegFloat = 0.0


class GuidanceSpec(_Model):
    distance_m: PosFloat = 3.0
    speed_mps: PosFloat = 0.35
    depth_m: NonNegFloat = 6.0
    direction: Literal["starboard", "port"] = "starboard"
    lookahead_m: PosFloat = 1.0
    # Slow the along-net motion while the thrusters saturate, so distance keeping
    # keeps its thrust (netpen's addition; false = the thesis's plain (7.2)).
    thrust_limited_speed: bool = True


class GainsSpec(_Model):
    kp: NonNegFloat | None = None
    ki: NonNegFloat | None = None
    kd: NonNegFloat | None = None
    antiwindup_time_s: PosFloat | None = None


class ControlGainsSpec(_Model):
    heading: GainsSpec = GainsSpec()
    depth: GainsSpec = GainsSpec()
    surge: GainsSpec = GainsSpec()
    sway: GainsSpec = GainsSpec()


class ControlSpec(_Model):
    heading: Literal["pid"] = "pid"
    depth: Literal["pid"] = "pid"
    surge: Literal["pid"] = "pid"
    sway: Literal["pid"] = "pid"
    gains: ControlGainsSpec = ControlGainsSpec()


class SimSpec(_Model):
    physics_hz: PosFloat = 100.0
    control_hz: PosFloat = 10.0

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
    net: NetSpec = CageNetSpec(kind="cage")
    vehicle: VehicleSpec = VehicleSpec()
    current: CurrentSpec = CurrentSpec()
    dvl: DvlSpec = DvlSpec()
    depth_sensor: DepthSensorSpec = DepthSensorSpec()
    attitude_sensor: AttitudeSensorSpec = AttitudeSensorSpec()
    guidance: GuidanceSpec = GuidanceSpec()
    control: ControlSpec = ControlSpec()
    sim: SimSpec = SimSpec()
    metrics: MetricsSpec = MetricsSpec()

    def with_changes(self, **dotted: Any) -> Scenario:
        """A validated copy with fields replaced by dotted path.

        ``scenario.with_changes(**{"current.speed_mps": 0.3})``
        """
        data = self.model_dump()
        for path, value in dotted.items():
            node = data
            *parents, leaf = path.split(".")
            for p in parents:
                node = node[p]
            node[leaf] = value
        return scenario_from_dict(data, source="<with_changes>")

    def to_toml(self) -> str:
        return tomli_w.dumps(self.model_dump(exclude_none=True))


def _format_error(err: dict, source: str) -> str:
    loc = [str(p) for p in err["loc"]]
    # a discriminated union puts its tag in the path ("net.cage.moorings"): drop it
    if len(loc) >= 2 and loc[0] == "net" and loc[1] in ("wall", "basin", "cage"):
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
        field, msg = "net.kind", "must be one of 'wall', 'basin', 'cage'"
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
