"""Scenario files: TOML, validated against a typed schema at load.

Every key carries its unit in its name; degrees appear only here (``_deg``).
A wrong key, type, range or a non-finite number raises :class:`ScenarioError`
with one line naming the field, e.g.
``scenario.toml: current.speed_mps: must be >= 0 (got -0.3)``.
"""

from __future__ import annotations

import copy
import hashlib
import math
import re
import tomllib
from pathlib import Path
from typing import Annotated, Any, Literal

import tomli_w
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from netpen.operator_input import OperatorCommandError, validate
from netpen.schema_errors import format_error
from netpen.vehicle_config import (
    VEHICLE_DIR,
    VehicleConfig,
    available_vehicles,
    read_vehicle_file,
    vehicle_config_from_dict,
)


class ScenarioError(ValueError):
    """A scenario could not be loaded; the message is one line naming the field."""


class _Model(BaseModel):
    # strict: "3.0" is not a number; forbid: unknown keys are errors; no inf/nan anywhere.
    # use_attribute_docstrings: the string under each field is its description (the
    # scenario reference, docs/scenario-reference.md, is generated from them).
    model_config = ConfigDict(
        extra="forbid", strict=True, allow_inf_nan=False, frozen=True, use_attribute_docstrings=True
    )


PosFloat = Annotated[float, Field(gt=0)]
NonNegFloat = Annotated[float, Field(ge=0)]
Vec2 = Annotated[list[float], Field(min_length=2, max_length=2)]
Vec3 = Annotated[list[float], Field(min_length=3, max_length=3)]


NetRange = Annotated[list[float], Field(min_length=2, max_length=2)]


class HoleSpec(_Model):
    """One hole placed explicitly, in net coordinates (see :mod:`netpen.world.damage`)."""

    arc_m: float
    """Arc length along the net's outline (a cage: from the north mooring point, clockwise)."""
    depth_m: NonNegFloat
    """Depth of the hole's centre."""
    width_m: PosFloat = 0.3
    """Extent along the outline."""
    height_m: PosFloat = 0.3
    """Extent in depth."""
    shape: Literal["tear", "ellipse"] = "tear"
    """A ragged tear (its outline drawn from seed) or an ellipse."""
    seed: Annotated[int, Field(ge=0)] = 0
    """Seed of the tear's outline."""


class BrokenTwineSpec(_Model):
    """One broken mesh bar placed explicitly."""

    arc_m: float
    """Arc length along the outline."""
    depth_m: NonNegFloat
    """Depth."""
    family: Literal[0, 1] = 0
    """Which of the two diagonal twine families the bar belongs to."""


class RopeSpec(_Model):
    """A rope or seam on the net (a distractor): a thick line."""

    orientation: Literal["vertical", "horizontal"] = "vertical"
    """A vertical line at arc = position_m, or a horizontal one at depth = position_m."""
    position_m: float
    """Arc (vertical) or depth (horizontal) of the line."""
    start_m: float = 0.0
    """Where the line starts (a depth, or an arc)."""
    end_m: float = 15.0
    """Where the line ends (a depth, or an arc)."""
    thickness_m: PosFloat = 0.03
    """Width of the rope."""
    albedo: Annotated[float, Field(ge=0, le=1)] = 0.15
    """Reflectance: below the twine's 0.6 a dark rope, above it a light seam."""


class FoulingSpec(_Model):
    """A round patch of fouling (a distractor: it thickens twine and fills cells)."""

    arc_m: float
    """Arc length of the centre along the outline."""
    depth_m: NonNegFloat
    """Depth of the centre."""
    radius_m: PosFloat = 0.4
    """Radius of the patch."""
    density: Annotated[float, Field(ge=0, le=1)] = 0.6
    """Peak density of the growth."""
    seed: Annotated[int, Field(ge=0)] = 0
    """Seed of the growth's noise texture."""


class DamageSpec(_Model):
    """Damage and distractors on the net (``[net.damage]``), seen by the camera only.

    Explicit items (``[[net.damage.holes]]`` ...) and random ones (``random_holes`` and the
    ``distractors``, drawn with ``seed``) add up. Analytic nets only (not meshed or deformed).
    """

    seed: Annotated[int, Field(ge=0)] | None = None
    """Seed of the random draw; None: the scenario's seed."""
    random_holes: Annotated[int, Field(ge=0, le=1000)] = 0
    """Number of holes drawn at random (70 % tears, 30 % ellipses, aspect at most 2)."""
    hole_size_m: Annotated[list[PosFloat], Field(min_length=2, max_length=2)] = [0.1, 0.5]
    """Range of the random holes' width and height."""
    distractors: list[Literal["ropes", "fouling", "broken"]] = []
    """Random distractors: "ropes" (a cage: a rope at every mooring point; other nets: one
    vertical and one horizontal seam), "fouling" patches, "broken" single bars."""
    fouling_patches: Annotated[int, Field(ge=0, le=1000)] = 3
    """Number of random fouling patches (with "fouling")."""
    broken_twines: Annotated[int, Field(ge=0, le=1000)] = 2
    """Number of random broken bars (with "broken")."""
    fish_density_per_m3: Annotated[float, Field(ge=0, le=10)] = 0.0
    """Fish per cubic metre between the camera and the net (drawn anew for every image)."""
    arc_range_m: NetRange | None = None
    """Where random items go along the outline; None: all of it (a wall: -10 .. 10 m)."""
    depth_range_m: NetRange | None = None
    """Where random items go in depth; None: the side wall 1 m clear of surface and foot."""
    holes: list[HoleSpec] = []
    """Holes placed explicitly."""
    broken: list[BrokenTwineSpec] = []
    """Broken bars placed explicitly."""
    ropes: list[RopeSpec] = []
    """Ropes and seams placed explicitly."""
    fouling: list[FoulingSpec] = []
    """Fouling patches placed explicitly."""

    @model_validator(mode="after")
    def _check(self):
        if self.hole_size_m[1] < self.hole_size_m[0]:
            raise ValueError("hole_size_m: [smallest, largest]")
        for name in ("arc_range_m", "depth_range_m"):
            r = getattr(self, name)
            if r is not None and r[1] <= r[0]:
                raise ValueError(f"{name}: [low, high] with low < high")
        return self


class WallNetSpec(_Model):
    """An (effectively) infinite vertical plane: unit tests and basic checks."""

    kind: Literal["wall"]
    """Selects this net type."""
    point_ne_m: Vec2 = [0.0, 0.0]
    """A point [north, east] on the wall."""
    bearing_deg: float = 0.0
    """Compass direction the wall runs along (0 = a wall running north-south)."""
    damage: DamageSpec | None = None
    """Holes and distractors the camera sees (``[net.damage]``); None: a clean net."""


class BasinNetSpec(_Model):
    """The test basin of the field trials (Fig. 11.2, assumed): a rectangle whose west wall
    has an obtuse corner; concrete floor."""

    kind: Literal["basin"]
    """Selects this net type."""
    origin_ne_m: Vec2 = [0.0, 0.0]
    """South-west corner [north, east]."""
    length_m: PosFloat = 8.0
    """Extent toward north (along the followed west wall)."""
    width_m: PosFloat = 4.0
    """Extent toward east."""
    depth_m: PosFloat = 4.0
    """Depth of the floor."""
    corner_deg: Annotated[float, Field(gt=90, le=180)] = 150.0
    """Interior angle of the corner in the west wall (180 = no corner)."""
    corner_at_m: PosFloat = 5.0
    """Distance of the corner from the south-west corner, along the west wall."""
    rotation_deg: float = 0.0
    """Rotation of the whole basin about its origin, clockwise seen from above."""
    damage: DamageSpec | None = None
    """Holes and distractors the camera sees (``[net.damage]``); None: a clean net."""


class CageNetSpec(_Model):
    """A fish cage: floating collar, scalloped side wall pulled out at the mooring points,
    conical bottom."""

    kind: Literal["cage"]
    """Selects this net type."""
    center_ne_m: Vec2 = [0.0, 0.0]
    """Centre of the collar [north, east]."""
    circumference_m: PosFloat = 157.0
    """Circumference of the collar circle (radius = circumference / 2 pi)."""
    moorings: Annotated[int, Field(ge=3, le=64)] = 8
    """Number of mooring points: the first due north of the centre, the rest clockwise."""
    kink_deg: NonNegFloat = 20.0
    """Turn of the outline at each mooring point: 0 = a circle, 360/moorings = flat panels;
    at most 360/moorings."""
    wall_depth_m: PosFloat = 15.0
    """Depth of the vertical side wall."""
    bottom_depth_m: PosFloat = 25.0
    """Depth of the tip of the conical bottom, below the centre; deeper than wall_depth_m."""
    current_deformation: bool = False
    """A realistic net (meshed): pushed in by the scenario's current, calibrated to measured
    volume loss (20 % at 0.13 m/s, 40 % at 0.35 m/s)."""
    sag_m: NonNegFloat = 0.0
    """Inward sag of the wall between moorings: full at the foot, none at the collar (meshed)."""
    damage: DamageSpec | None = None
    """Holes and distractors the camera sees (``[net.damage]``); None: a clean net."""

    @model_validator(mode="after")
    def _check(self):
        if self.damage is not None and (self.current_deformation or self.sag_m > 0):
            raise ValueError("damage: the camera renders analytic nets only (no current_deformation, sag_m)")
        if self.kink_deg > 360.0 / self.moorings + 1e-9:
            raise ValueError(f"kink_deg: must be <= 360/moorings = {360.0 / self.moorings:g}")
        if self.bottom_depth_m <= self.wall_depth_m:
            raise ValueError("bottom_depth_m: must be deeper than wall_depth_m")
        return self


class MeshNetSpec(_Model):
    """A net from a mesh file (OBJ/STL/PLY; needs pip install 'netpen[mesh]')."""

    kind: Literal["mesh"]
    """Selects this net type."""
    path: str
    """The mesh file (OBJ, STL or PLY); required."""
    scale: PosFloat = 1.0
    """Factor from the file's units to metres."""
    offset_ned_m: Vec3 = [0.0, 0.0, 0.0]
    """Added to every vertex [north, east, down], after scaling."""
    z_up: bool = False
    """The file's z axis points up (most CAD tools): flip it."""
    sha256: str | None = None
    """Checksum of the mesh file; when given, a file that differs is an error (netpen writes
    it into a run's scenario.toml, so a re-run uses the same net)."""

    @model_validator(mode="after")
    def _check(self):
        if not Path(self.path).is_file():
            raise ValueError(f"path: mesh file not found: {self.path}")
        if self.sha256 is not None and file_sha256(self.path) != self.sha256:
            raise ValueError(f"sha256: {self.path} is not the mesh this scenario was written with")
        return self


def file_sha256(path: str | Path) -> str:
    """Hex SHA-256 of a file's bytes."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


NetSpec = Annotated[WallNetSpec | BasinNetSpec | CageNetSpec | MeshNetSpec, Field(discriminator="kind")]


class VehicleSpec(_Model):
    """The vehicle and where it starts."""

    preset: str = "argus-mini"
    """A vehicle name in netpen/vehicles/ or the path of a vehicle TOML file (relative to the
    scenario file)."""
    definition: dict[str, Any] | None = None
    """The vehicle file's tables inline; when given it is the vehicle and preset only names
    it. netpen writes it into a run's scenario.toml, so the run folder alone reproduces the run."""
    position_ned_m: Vec3 = [7.27, 17.55, 6.0]
    """Initial position of the CO [north, east, down]."""
    euler_deg: Vec3 = [0.0, 0.0, 67.5]
    """Initial attitude [roll, pitch, yaw]; yaw is a compass heading."""

    @model_validator(mode="after")
    def _check(self):
        if self.definition is not None:
            try:
                self.config()
            except (KeyError, TypeError, ValueError, IndexError) as exc:
                raise ValueError(
                    f"definition: not a vehicle description ({type(exc).__name__}: {exc})"
                ) from None
        elif not (VEHICLE_DIR / f"{self.preset}.toml").is_file() and not Path(self.preset).is_file():
            raise ValueError(
                f"preset: unknown vehicle {self.preset!r} (have: {', '.join(available_vehicles())})"
            )
        return self

    def config(self) -> VehicleConfig:
        """The vehicle's parameters: the inline definition, else the preset's file."""
        if self.definition is not None:
            return vehicle_config_from_dict(self.definition, Path(self.preset).stem)
        return vehicle_config_from_dict(read_vehicle_file(self.preset), Path(self.preset).stem)


class VehicleErrorSpec(_Model):
    """How far the world's vehicle (the truth) is from its file: each factor multiplies the
    [vehicle] file's value; 1 = the file is exact. The brain never sees these: its model is
    [brain]'s file, unscaled, so a factor other than 1 is a model error the controllers must
    be robust to."""

    mass: Annotated[float, Field(ge=0.5, le=2)] = 1.0
    """Rigid-body mass and inertia (M_RB); weight and buoyancy scale with it, so the trim
    (W/B) is kept: a heavier vehicle ballasted to the same buoyancy."""
    added_mass: Annotated[float, Field(ge=0, le=3)] = 1.0
    """Added mass M_A (every entry): 1.3 = the water the vehicle drags along is 30 % more
    than identified."""
    damping: Annotated[float, Field(ge=0.2, le=5)] = 1.0
    """Linear and quadratic damping together (every DOF): 0.7 = 30 % less drag than
    identified. Multiplies linear_damping and quadratic_damping."""
    linear_damping: Annotated[float, Field(ge=0.2, le=5)] = 1.0
    """Linear damping D only (every DOF), times damping."""
    quadratic_damping: Annotated[float, Field(ge=0.2, le=5)] = 1.0
    """Quadratic damping D_n only (every DOF), times damping."""
    weight_over_buoyancy: Annotated[float, Field(ge=0.9, le=1.1)] = 1.0
    """W/B: 1.01 = the vehicle 1 % heavier for its buoyancy than its file says (the buoyancy
    divided by 1.01); weight, mass and inertia unchanged."""
    thrust: Annotated[float, Field(ge=0.2, le=2)] = 1.0
    """Maximum forward and reverse thrust of every thruster: 0.8 = worn propellers."""

    def factors(self) -> dict[str, float]:
        """The factors by name (what :func:`netpen.world.vehicle.vehicle_with_error` takes)."""
        return self.model_dump()


class WorldSpec(_Model):
    """The simulated world beyond the tables of its own parts ([vehicle], [net], [current],
    ...): what differs from what the brain believes."""

    vehicle_error: VehicleErrorSpec = VehicleErrorSpec()
    """Scales the world's vehicle away from its file, [world.vehicle_error]."""


class BrainSpec(_Model):
    """What the brain knows before it dives: its own vehicle description (mass, added mass,
    damping, restoring, thruster layout and limits), as a real ROV's computer carries the
    team's vehicle file. It is never the world's object and never scaled by
    [world.vehicle_error]."""

    vehicle: str | None = None
    """A vehicle name in netpen/vehicles/ or the path of a vehicle TOML file (relative to the
    scenario file) for the brain's model; unset = the world's [vehicle] file (the nominal
    model: a team's vehicle file is its best estimate). Its thrusters must be the world's
    (same count and order)."""
    definition: dict[str, Any] | None = None
    """The brain's vehicle file's tables inline; when given it is the brain's vehicle and
    vehicle only names it. netpen writes it into a run's scenario.toml, so the run folder
    alone reproduces the run."""

    @model_validator(mode="after")
    def _check(self):
        if self.definition is not None:
            try:
                vehicle_config_from_dict(self.definition, "brain")
            except (KeyError, TypeError, ValueError, IndexError) as exc:
                raise ValueError(
                    f"definition: not a vehicle description ({type(exc).__name__}: {exc})"
                ) from None
        elif self.vehicle is not None and not (
            (VEHICLE_DIR / f"{self.vehicle}.toml").is_file() or Path(self.vehicle).is_file()
        ):
            raise ValueError(
                f"vehicle: unknown vehicle {self.vehicle!r} (have: {', '.join(available_vehicles())})"
            )
        return self


class CurrentSpec(_Model):
    """A constant, irrotational water current."""

    speed_mps: NonNegFloat = 0.0
    """Current speed."""
    toward_deg: float = 0.0
    """Compass direction the water flows toward (90 = to the east)."""


class WavesSpec(_Model):
    """Long-crested waves from a JONSWAP spectrum, seeded random phases."""

    hs_m: NonNegFloat = 0.0
    """Significant wave height; 0 = calm."""
    tp_s: PosFloat = 16.0
    """Peak period."""
    gamma: Annotated[float, Field(ge=1, le=10)] = 3.3
    """JONSWAP peak enhancement."""
    toward_deg: float = 90.0
    """Compass direction the waves travel toward."""
    components: Annotated[int, Field(ge=1, le=2000)] = 100
    """Number of harmonic components the spectrum is split into."""


class DvlSpec(_Model):
    """The forward-looking 4-beam DVL on the nose, aimed at the net."""

    rate_hz: PosFloat = 5.0
    """Ping rate."""
    beam_angle_deg: Annotated[float, Field(gt=0, lt=60)] = 25.0
    """Tilt of each beam from the boresight (gamma of (6.1))."""
    max_range_m: PosFloat = 6.0
    """Range setting: a farther return is invalid."""
    blanking_m: NonNegFloat = 0.1
    """Blanking distance: a nearer return is invalid."""
    range_noise_std_m: NonNegFloat = 0.0
    """Standard deviation of the range noise, per beam."""
    velocity_noise_std_mps: NonNegFloat = 0.0
    """Standard deviation of the velocity noise, per axis."""
    water_track: bool = True
    """The device also outputs velocity relative to the water."""
    range_noise_per_m: NonNegFloat = 0.0
    """Range noise growing with range: sigma = range_noise_std_m + range_noise_per_m * range
    (the real device on a real net; all realism keys zero = ideal)."""
    ping_loss_probability: Annotated[float, Field(ge=0, le=1)] = 0.0
    """Probability that a beam returns nothing, per beam and ping."""
    jump_probability: Annotated[float, Field(ge=0, le=1)] = 0.0
    """Probability of a range jump, per beam and ping."""
    jump_std_m: NonNegFloat = 1.0
    """Standard deviation of a range jump."""
    fish_density: Annotated[float, Field(ge=0, le=10)] = 0.0
    """Early echoes from fish in the beam path; 1 = a dense farm: few clear beams beyond 7 m."""


class NavDvlSpec(_Model):
    """A down-looking navigation DVL locked on the seabed (open-water tests)."""

    enabled: bool = False
    """Fit the navigation DVL."""
    rate_hz: PosFloat = 5.0
    """Update rate."""
    velocity_noise_std_mps: NonNegFloat = 0.0
    """Standard deviation of the velocity noise, per axis."""


class PositioningSpec(_Model):
    """Acoustic positioning (USBL) for path following."""

    enabled: bool = False
    """Fit acoustic positioning (required by task = "path_following")."""
    rate_hz: PosFloat = 10.0
    """Update rate."""
    noise_std_m: NonNegFloat = 0.0
    """Standard deviation of the position noise, per axis."""


class NavigationSpec(_Model):
    """The brain's navigation: "none" = the thesis's raw single-ping fit; "kalman" =
    beam gating, coasting and a Kalman filter on the net-relative state."""

    estimator: Literal["none", "kalman"] = "none"
    """"none": the thesis's raw plane fit of each ping; "kalman": gated beams and a filter."""
    range_sigma_m: PosFloat = 0.03
    """Expected beam range noise (1 sigma) the filter assumes."""
    beam_gate_m: PosFloat = 0.3
    """A beam farther than max(gate, 4 sigma) from the predicted range is rejected."""
    coast_limit_s: PosFloat = 10.0
    """Coasting without a good fit for longer than this: the net is "lost"."""


class CameraSpec(_Model):
    """The inspection camera, looking along the body x axis (a wide-angle lens)."""

    hfov_deg: Annotated[float, Field(gt=0, lt=180)] = 80.0
    """Horizontal field of view."""
    vfov_deg: Annotated[float, Field(gt=0, lt=180)] = 60.0
    """Vertical field of view."""
    min_range_m: NonNegFloat = 0.3
    """Nearest useful range."""
    max_range_m: PosFloat = 4.0
    """Useful range for inspecting the mesh."""
    images: bool | None = None
    """Render camera images during an inspection and run the hole detector on them (python
    engine); None: when [net.damage] is given."""
    frame_spacing_m: PosFloat = 1.0
    """One image per this much travel along the net (the detector needs a few looks per hole)."""
    width_px: Annotated[int, Field(ge=64, le=4096)] = 960
    """Image width; the height follows from hfov_deg and vfov_deg (square pixels)."""
    attenuation_per_m: NonNegFloat = 0.2
    """Turbidity: beam attenuation coefficient of the water (light goes lamp -> net -> camera)."""
    backscatter: NonNegFloat = 0.008
    """Turbidity: radiance of a long water path on the axis, relative to a white target at 1 m."""
    noise_std_dn: NonNegFloat = 2.0
    """Sensor noise, standard deviation in digital numbers of 255."""

    def images_on(self, damage: DamageSpec | None) -> bool:
        """Whether an inspection renders images: ``images``, or by default when there is damage."""
        return bool(self.images) if self.images is not None else damage is not None


class PayloadSpec(_Model):
    """The inspection payload (netpen.inspection): what it makes of an inspection's data beyond
    the findings of the camera images (those follow [camera] images)."""

    net_shape: bool = False
    """After the mission, reconstruct the net's shape (radius vs azimuth and depth about the cage
    centre, the volume lost, where it is pushed in) from every DVL hit and the dead-reckoned
    track (a cage; python engine)."""


class ReactionSpec(_Model):
    """The reaction to a finding (``[mission.reaction]``): when the payload's detector
    sees a likely hole, the mission stops along-net motion, holds station relative to the net,
    closes to ``inspection_distance_m`` for a confirming look, backs out and resumes where it
    stopped. The look is held the sea's measured set (the worst excursion inside the held distance
    while following) outside inspection_distance_m. A safety gate refuses the look (logged, with
    the reason) while the thrusters are saturated on average, or the sea's adaptive margin or its
    set leaves no room to close in, and backs out early when they saturate or the net comes
    closer than inspection_distance_m - 0.2 m; only a finding the camera's vertical field of view
    covers from inspection_distance_m is looked at.
    Needs camera images (python engine)."""

    enabled: bool = False
    """React to findings (off: the mission never stops for one)."""
    inspection_distance_m: PosFloat = 2.0
    """Distance to the net of the confirming look: at least mission.min_distance_m (closer
    would back off), within the camera's useful range."""
    confirm_s: PosFloat = 10.0
    """Dwell of the confirming look."""
    min_confidence: Annotated[float, Field(ge=0, le=1)] = 0.6
    """A detection this confident (the detector's 0..1) is worth a look."""
    merge_radius_m: PosFloat = 1.0
    """A detection within this of a finding already looked at (along the net and in depth) is
    the same finding: no second look."""
    max_per_band: Annotated[int, Field(ge=0)] = 3
    """At most this many looks per depth band (the rest is noted and left to the merge)."""
    frame_interval_s: PosFloat = 1.0
    """During the look, one camera frame per this much time (it does not travel)."""


class MissionSpec(_Model):
    """The inspection mission (task = "inspection"): dive, search, follow a lap per depth
    band, step down, ascend."""

    depths_m: list[NonNegFloat] = []
    """Explicit depth bands; empty: spaced from first to last by the camera footprint."""
    first_depth_m: NonNegFloat = 3.0
    """Shallowest band (when depths_m is empty)."""
    last_depth_m: NonNegFloat = 12.0
    """Deepest band (when depths_m is empty); not shallower than first_depth_m."""
    footprint_overlap: Annotated[float, Field(ge=0, lt=0.9)] = 0.15
    """Overlap of the camera's vertical footprint between neighbouring bands (fraction)."""
    min_distance_m: PosFloat = 1.5
    """Closer than this to the net (two readings in a row): back off."""
    max_depth_m: PosFloat = 20.0
    """Deeper than this: abort and surface."""
    lap_margin_deg: NonNegFloat = 15.0
    """A lap is complete when the estimated net normal has swept 360 degrees plus this."""
    lost_net_timeout_s: PosFloat = 20.0
    """Net lost for longer than this after coasting: abort."""
    saturation_abort_s: PosFloat = 60.0
    """Thrusters saturated for longer than this: abort."""
    search_speed_mps: PosFloat = 0.2
    """Speed through the water on the expanding-square search."""
    search_leg_s: PosFloat = 60.0
    """Unit leg time of the search: legs of 1, 1, 2, 2, 3, ... times this."""
    search_timeout_s: PosFloat = 300.0
    """No net found after this long: abort."""
    abort_on_thruster_failure: bool = True
    """Escape from the net and surface when a thruster fails."""
    reaction: ReactionSpec = ReactionSpec()
    """The reaction to a finding (off by default)."""
    plan: Literal["fixed", "predict", "fastest"] = "fixed"
    """Mission timing (brain/mission_timing.py): "fixed" flies the bands top-down in
    guidance.direction; "predict" also predicts the mission time from the current estimate when
    the first lap begins and after every lap (events, metrics); "fastest" predicts and chooses
    the band order (before the dive) and the travel direction (when the first lap begins) that
    finish soonest. Python engine only, unless "fixed"."""
    steps_along_net: bool = False
    """Keep moving along the net while stepping to the next depth band, the step counting toward
    the next band's lap (the neighbouring bands' footprint overlap covers the slanted strip);
    false: along-net motion waits at each step."""

    @model_validator(mode="after")
    def _check(self):
        if self.last_depth_m < self.first_depth_m:
            raise ValueError("last_depth_m: must not be shallower than first_depth_m")
        return self


Window = Annotated[list[NonNegFloat], Field(min_length=2, max_length=2)]


class FaultsSpec(_Model):
    """Injected faults (fault tests). Times in seconds from the start; unset = none."""

    dvl_frozen_from_s: NonNegFloat | None = None
    """From then on the DVL repeats its last message."""
    dvl_blackout_s: Window | None = None
    """[start, end]: no returns on any beam."""
    dvl_stuck_beam: Annotated[int, Field(ge=1, le=4)] | None = None
    """This beam (1-4) reports a constant range."""
    dvl_stuck_range_m: PosFloat = 2.0
    """The range the stuck beam reports."""
    dvl_stuck_from_s: NonNegFloat = 0.0
    """When the beam gets stuck."""
    dvl_nan_s: Window | None = None
    """[start, end]: NaN ranges and velocity, flags still valid."""
    thruster_failed: Annotated[int, Field(ge=1, le=16)] | None = None
    """This thruster (1-based, vehicle-file order) produces no thrust ..."""
    thruster_failed_from_s: NonNegFloat = 0.0
    """... from then on."""
    current_step_at_s: NonNegFloat | None = None
    """The current changes at once, at this time, to the speed and direction below."""
    current_step_speed_mps: NonNegFloat = 0.5
    """Current speed after the step."""
    current_step_toward_deg: float = 90.0
    """Compass direction the current flows toward after the step."""


class DepthSensorSpec(_Model):
    """The pressure depth sensor."""

    rate_hz: PosFloat = 10.0
    """Update rate."""
    noise_std_m: NonNegFloat = 0.0
    """Standard deviation of the depth noise."""


class AttitudeSensorSpec(_Model):
    """The attitude and heading reference (angles and angular rates)."""

    rate_hz: PosFloat = 20.0
    """Update rate."""
    angle_noise_std_deg: NonNegFloat = 0.0
    """Standard deviation of the roll, pitch and yaw noise."""
    rate_noise_std_degps: NonNegFloat = 0.0
    """Standard deviation of the angular-rate noise (degrees per second)."""


class SpeedSupervisorSpec(_Model):
    """(7.14). mode "safe" slows only the along-net motion; "thesis" scales all of it."""

    enabled: bool = False
    """Use the speed supervisor."""
    mode: Literal["safe", "thesis"] = "safe"
    """"safe": slow the along-net motion, keep correcting the distance; "thesis": (7.14)."""
    e_tol: PosFloat = 0.05
    """Below this combined error, full speed (Gamma = 1)."""
    e_max: PosFloat = 1.0
    """Above this combined error, no speed (Gamma = 0); larger than e_tol."""
    q: Annotated[list[NonNegFloat], Field(min_length=3, max_length=3)] = [1.0, 1.0, 1.0]
    """Diagonal of the weight Q on [y_e, u~, v~]."""

    @model_validator(mode="after")
    def _check(self):
        if self.e_max <= self.e_tol:
            raise ValueError("e_max: must be larger than e_tol")
        return self


class GuidanceSpec(_Model):
    """Line-of-sight guidance along the net (chapter 7)."""

    distance_m: PosFloat = 3.0
    """Desired distance to the net, d_d."""
    speed_mps: PosFloat = 0.35
    """Desired speed along the net, U_d."""
    depth_m: NonNegFloat = 6.0
    """Desired depth."""
    direction: Literal["starboard", "port"] = "starboard"
    """Travel direction, facing the net ("starboard": to the right; clockwise inside a cage)."""
    lookahead_m: PosFloat = 1.0
    """Lookahead distance Delta of (7.2)."""
    thrust_limited_speed: bool = True
    """Slow the along-net motion while the thrusters saturate, so distance keeping keeps its
    thrust (netpen's addition; false = the thesis's plain (7.2))."""
    net_model: Literal["plane", "curved", "map"] = "plane"
    """"plane" (one ping, the thesis), "curved" (past/present/future planes, 6.6), "map"
    (many pings: corner anticipation, netpen's)."""
    feedforward_rho_m: NonNegFloat = 0.0
    """rho of (7.12), 0 <= rho <= lookahead_m (7.13)."""
    along_track_gain_m: PosFloat = 0.25
    """Lambda of (6.16)."""
    map_memory_s: PosFloat = 20.0
    """net_model = "map": how long DVL hits are kept."""
    look_ahead_yaw_deg: Annotated[float, Field(ge=0, le=45)] = 0.0
    """Heading turned from the net normal toward the travel direction: corner anticipation, and
    part of the along-net force on surge (forward), which relieves the reverse surge that holds
    the distance where the current pushes onto the net."""
    compare_net_models: bool = False
    """Log the alternatives' crosstracks too (Fig. 10.1)."""
    sigma: NonNegFloat = 0.0
    """Integral gain sigma of (7.10)."""
    relative_velocity: bool = False
    """Track water-relative velocities (7.10)."""
    heading_offset_deg: float = -90.0
    """Path following: heading relative to the path tangent."""
    speed_supervisor: SpeedSupervisorSpec = SpeedSupervisorSpec()
    """The speed supervisor (7.14)."""

    @model_validator(mode="after")
    def _check(self):
        if self.feedforward_rho_m > self.lookahead_m:
            raise ValueError("feedforward_rho_m: must not exceed lookahead_m (7.13)")
        return self


class PathSpec(_Model):
    """The path of task = "path_following" (10.2)."""

    waypoints_ne_m: Annotated[list[Vec2], Field(min_length=2)] = [[0.0, 0.0], [100.0, 0.0]]
    """Waypoints [[north, east], ...], at least two."""
    kind: Literal["line", "spline"] = "line"
    """Straight lines between the waypoints, or a cubic spline through them (6.17)."""


class _SignalSpec(_Model):
    """A reference signal; offset and amplitude carry the DOF's unit in their names."""

    kind: Literal["hold", "step", "sine", "pulse"] = "hold"
    """hold: offset; step: offset + amplitude from t0_s; sine: offset + amplitude
    sin(omega (t - t0_s)) from t0_s (10.1); pulse: offset + amplitude in the first half of
    every period after t0_s."""
    t0_s: NonNegFloat = 0.0
    """Start time of the step, sine or pulse train."""
    omega_radps: NonNegFloat = 0.0
    """Angular frequency of the sine."""
    period_s: PosFloat = 60.0
    """Period of the pulse train."""


class HeadingSignalSpec(_SignalSpec):
    """Heading reference (compass degrees)."""

    offset_deg: float = 0.0
    """Offset (or the held value)."""
    amplitude_deg: float = 0.0
    """Amplitude of the step, sine or pulse."""


class DepthSignalSpec(_SignalSpec):
    """Depth reference."""

    offset_m: float = 6.0
    """Offset (or the held value)."""
    amplitude_m: float = 0.0
    """Amplitude of the step, sine or pulse."""


class VelocitySignalSpec(_SignalSpec):
    """Surge or sway velocity reference."""

    offset_mps: float = 0.0
    """Offset (or the held value)."""
    amplitude_mps: float = 0.0
    """Amplitude of the step, sine or pulse."""


class ReferencesSpec(_Model):
    """Time-signal references per DOF for task = "reference_tracking" (control tests, 10.3)."""

    heading: HeadingSignalSpec = HeadingSignalSpec()
    """Heading reference."""
    depth: DepthSignalSpec = DepthSignalSpec()
    """Depth reference."""
    surge: VelocitySignalSpec = VelocitySignalSpec()
    """Surge velocity reference."""
    sway: VelocitySignalSpec = VelocitySignalSpec()
    """Sway velocity reference."""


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
    """Gain overrides for one DOF; unset = Table 10.3.1. Only the chosen law's gains are
    allowed. Gains are in SI units per the DOF's error (rad, m or m/s)."""

    kp: NonNegFloat | None = None
    """PID: proportional gain."""
    ki: NonNegFloat | None = None
    """PID: integral gain."""
    kd: NonNegFloat | None = None
    """PID: derivative gain."""
    antiwindup_time_s: PosFloat | None = None
    """Any law: back-calculation anti-windup time constant (default 1 s)."""
    lam: NonNegFloat | None = None
    """SMC: lambda of the sliding surface; STA: lambda in beta (8.27)."""
    k_s: NonNegFloat | None = None
    """SMC: switching gain."""
    k_d: NonNegFloat | None = None
    """SMC: linear gain on s."""
    phi: PosFloat | None = None
    """SMC: boundary-layer thickness."""
    g_z_n: float | None = None
    """SMC depth: restoring-force estimate g^_z of (8.7); unset = from the vehicle file."""
    mass_estimate_kg: PosFloat | None = None
    """SMC depth: mass used for g^_z instead of the vehicle file's."""
    epsilon: NonNegFloat | None = None
    """STA: epsilon of (8.27)."""
    gamma: NonNegFloat | None = None
    """STA: gamma of the adaptation (8.26)."""
    omega: NonNegFloat | None = None
    """STA: omega of the adaptation (8.26)."""
    alpha_m: NonNegFloat | None = None
    """STA: |s| threshold of the adaptation (8.26) (mu of the decreasing-gain law)."""
    alpha0: NonNegFloat | None = None
    """STA: initial gain alpha; unset = half the DOF's thrust authority."""
    alpha_min: NonNegFloat | None = None
    """sta-shtessel: lower bound of the gain (default 0.05)."""
    eta: NonNegFloat | None = None
    """sta-shtessel: growth rate at the lower bound (default 0.05)."""

    def given(self) -> dict:
        return {k: v for k, v in self.model_dump().items() if v is not None}


class ControlGainsSpec(_Model):
    """Gain overrides per DOF."""

    heading: GainsSpec = GainsSpec()
    """Heading gains."""
    depth: GainsSpec = GainsSpec()
    """Depth gains."""
    surge: GainsSpec = GainsSpec()
    """Surge gains."""
    sway: GainsSpec = GainsSpec()
    """Sway gains."""


ControllerName = Literal["pid", "smc", "sta", "sta-shtessel"]


class ControlSpec(_Model):
    """The control law of each DOF (chapter 8)."""

    heading: ControllerName = "pid"
    """Heading law: PID (8.1), SMC (8.4)-(8.5), STA (8.25)-(8.28) or decreasing-gain STA."""
    depth: ControllerName = "pid"
    """Depth law: PID (8.2), SMC (8.6)-(8.7), STA or decreasing-gain STA."""
    surge: ControllerName = "pid"
    """Surge law: PID (8.3), SMC (8.8)-(8.9), STA or decreasing-gain STA."""
    sway: ControllerName = "pid"
    """Sway law: PID (8.3), SMC (8.8)-(8.9), STA or decreasing-gain STA."""
    gains: ControlGainsSpec = ControlGainsSpec()
    """Gain overrides, [control.gains.<dof>]."""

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


class SafetySpec(_Model):
    """The safety floor under every task (net following, path following, reference tracking, the
    inspection, the operator's manual control): a control-barrier filter on the commanded force
    that keeps the vehicle from closing on the net faster than it can stop before the floor, from
    the brain's own measurements and vehicle model (brain/safety.py)."""

    enabled: bool = True
    """Filter the commanded force (false: the tasks command what they like, and nothing keeps
    them off the net)."""
    min_distance_m: PosFloat = 1.0
    """The floor, m: the filter keeps the distance to the net, less the stopping distance and the
    wave margin, above this. It sits under mission.min_distance_m, where the inspection backs off
    first."""
    gamma_per_s: PosFloat = 0.5
    """How fast the barrier may shrink, 1/s: larger lets the vehicle approach the floor later and
    brake harder."""
    authority_fraction: Annotated[float, Field(gt=0, le=1)] = 0.9
    """Share of the allocator's horizontal thrust away from the net the filter counts on (the rest
    is left for heading and depth)."""
    wave_sigmas: NonNegFloat = 2.0
    """Wave margin in standard deviations of the measured wave excursion (seakeeping.wave_filter;
    none without it)."""
    beyond_s: PosFloat = 5.0
    """The estimated current onto the net beyond what the away thrust holds for this long: the
    inspection leaves the net (escape to the surface)."""


class AllocationSpec(_Model):
    """Where the brain's thrust allocation draws its limits (brain/allocation.py): the thrusters'
    own (the thesis, a vehicle whose computer drives its thrusters) or ArduSub's MANUAL path (a
    vehicle flown through ArduSub's sticks, ``netpen live``): axis commands within the joystick
    gain, its frame's linear motor mix, quadratic thrust (brain/ardusub_mix.py). Then the laws'
    anti-windup, the speed governor and the safety floor see what ArduSub delivers."""

    mode: Literal["thrusters", "ardusub"] = "thrusters"
    """"thrusters": each thrust within its forward and reverse limit; "ardusub": inside ArduSub's
    mixer at js_gain (the brain's vehicle's factors must span its [X, Y, Z, N]: an ArduSub frame
    or derived factors, netpen.sil.mixer)."""
    js_gain: Annotated[float, Field(gt=0, le=1)] = 0.5
    """ArduSub's JS_GAIN (mode "ardusub"): the largest axis command a full stick gives; at 0.5
    (ArduSub's default) a quarter of the thrust. A runner changes it in flight with
    ControlStage.set_js_gain (the pilot's gain buttons)."""
    js_throttle_gain: Annotated[float, Field(gt=0, le=1)] = 1.0
    """ArduSub's JS_THR_GAIN (mode "ardusub"): an extra scale on the throttle (Z) command."""


class SeakeepingSpec(_Model):
    """The brain's additions for holding the line in a real sea (netpen's;
    netpen.brain.sea): each off by default, which is the thesis."""

    wave_filter: bool = False
    """Notch the waves out of the net distance guidance reads and the surge and sway feedback, at
    the frequency measured from the water-track motion spectrum (Fossen's wave filtering)."""
    filter_velocity: bool = True
    """wave_filter: also notch the surge and sway velocity feedback (false: the distance only)."""
    notch_depth: Annotated[float, Field(gt=0, le=1)] = 0.15
    """wave_filter: the notch's gain at the wave frequency (zeta_z / zeta_p; 1 = no notch)."""
    notch_width: Annotated[float, Field(gt=0, le=2)] = 0.7
    """wave_filter: the relative damping zeta_p of the notch's poles (its width)."""
    max_period_s: PosFloat = 8.5
    """wave_filter: a sea whose measured mean period (about 0.65 Tp) is longer than this is a swell the
    loops follow: not filtered (8.5 s: Hs 1 m / Tp 8 s is filtered, Tp 16 s is not)."""
    current_feedforward: bool = False
    """Feed the brain's water-current estimate forward into the surge and sway forces (the damping of
    the relative velocity, from the brain's vehicle file), so the laws do not relearn the current
    at every side of the cage."""
    adaptive_distance: bool = False
    """Raise the following distance ahead of time where the current and the waves push the
    vehicle toward the net harder than its reverse thrust holds, and lower it again when it can;
    logged as d_margin_m and bounded so that d_d + margin stays within camera.max_range_m."""
    surge_priority: bool = False
    """When the thrusters saturate, serve the surge force and yaw moment (facing the net: the
    distance to it) before the sway force (the along-net speed), instead of shrinking all three
    alike; the speed governor then slows the along-net speed."""
    sway_share: Annotated[float, Field(ge=0, lt=1)] = 0.0
    """surge_priority: the share of the sway demand served together with surge (the rest gets what
    is left); 0: the along-net speed always yields first."""
    governor_surge_only: bool = False
    """surge_priority: the thrust-limited speed governor slows the along-net speed only while the
    surge demand saturates (the allocation already takes the sway force first), not at every wave
    crest that cuts the sway. Suits laws with anti-windup (PID); the adaptive super-twisting laws,
    whose gain only grows, need the governor to slow whenever the sway saturates (false)."""
    current_speedup: bool = False
    """Where the brain's current estimate runs along the net in the travel direction, go faster over
    ground by that current (U_d + V_along), so the speed through the water and the thrust stay those
    of U_d in still water; bounded by max_speedup. The speed governor still slows it when saturated."""
    max_speedup: Annotated[float, Field(ge=0, le=2)] = 0.5
    """current_speedup: the along-net speed stays below (1 + this) U_d."""
    thrust_reserve: Annotated[float, Field(gt=0, le=1)] = 0.8
    """adaptive_distance: the share of the reverse surge thrust the margin counts on."""
    margin_safety: PosFloat = 1.5
    """adaptive_distance: the margin is this times the predicted drift during a wave."""
    margin_lookahead_deg: Annotated[float, Field(ge=0, le=90)] = 30.0
    """adaptive_distance: how far ahead (in net normal) the push is predicted."""
    margin_raise_mps: PosFloat = 0.05
    """adaptive_distance: the fastest the margin grows."""
    margin_lower_mps: PosFloat = 0.01
    """adaptive_distance: the fastest the margin shrinks."""


class SimSpec(_Model):
    """Simulation rates and engine."""

    physics_hz: Annotated[float, Field(gt=0, le=10_000)] = 100.0
    """Fixed RK4 step rate of the plant; every sensor and the GNC run at most this fast."""
    control_hz: PosFloat = 10.0
    """GNC rate; physics_hz / control_hz must be a whole number."""
    engine: Literal["python", "compiled"] = "python"
    """"python": the brain and world objects, every feature (the reference); "compiled": one fused
    numba loop, faster, that logs the same trajectory and metrics as the reference
    (tests/sim/test_compiled_engine.py). It runs net following, path following, reference tracking
    and the inspection mission with any net model (plane, curved or the hit map; the feedforward
    and compare_net_models too), on any net (wall, basin, cage, a cage deformed by the current or
    sagging, a mesh file), with the navigation DVL and positioning, faults included, and no
    operator schedule, camera images or payload; any other scenario is refused when it is loaded,
    naming the key that stops it (docs/performance.md)."""

    @model_validator(mode="after")
    def _check(self):
        ratio = self.physics_hz / self.control_hz
        if abs(ratio - round(ratio)) > 1e-9 or ratio < 1:
            raise ValueError("control_hz: physics_hz / control_hz must be a whole number >= 1")
        return self


class MetricsSpec(_Model):
    """How the run is scored."""

    settle_s: NonNegFloat = 60.0
    """Error metrics ignore the first settle_s."""
    collision_distance_m: PosFloat = 0.45
    """A true distance to the net below this is a collision."""


class OperatorActionSpec(_Model):
    """One operator command at a given time, as the console would send it
    (:mod:`netpen.brain.operator`)."""

    t_s: NonNegFloat
    """When the command reaches the brain (it applies at the next tick), s."""
    command: Literal[
        "hold", "stop", "resume", "abort", "manual", "set_distance", "set_speed", "set_depth", "set_direction"
    ]
    """What the operator does (``manual``: sticks; ``set_*``: a new d_d, U_d, z_d or direction)."""
    value: float | str | list[float] | None = None
    """The new setting (m, m/s, "starboard"/"port"), the manual sticks [surge, sway, heave, yaw]
    as fractions in [-1, 1], or nothing."""


class Scenario(_Model):
    """One simulation run: the world, the vehicle, the brain's settings and the scoring."""

    name: str = "default-cage"
    """Name of the run (used for the default output folder)."""
    seed: Annotated[int, Field(ge=0)] = 1
    """Seed of every random stream (noise, waves): a scenario and its seed give the same run."""
    duration_s: PosFloat = 600.0
    """Simulated time."""
    task: Literal["net_following", "path_following", "reference_tracking", "inspection"] = "net_following"
    """What the brain does: follow the net at one depth, follow [path], track [references],
    or run the inspection mission."""
    net: NetSpec = CageNetSpec(kind="cage")
    """The net; kind = "wall", "basin", "cage" or "mesh" selects the table's keys."""
    vehicle: VehicleSpec = VehicleSpec()
    """The vehicle and its start (the world's vehicle: the truth the plant simulates)."""
    world: WorldSpec = WorldSpec()
    """How the world differs from what the brain believes (model error)."""
    brain: BrainSpec = BrainSpec()
    """The brain's own vehicle model."""
    current: CurrentSpec = CurrentSpec()
    """Water current."""
    waves: WavesSpec = WavesSpec()
    """Waves."""
    dvl: DvlSpec = DvlSpec()
    """The forward-looking DVL."""
    nav_dvl: NavDvlSpec = NavDvlSpec()
    """The down-looking navigation DVL."""
    positioning: PositioningSpec = PositioningSpec()
    """Acoustic positioning."""
    navigation: NavigationSpec = NavigationSpec()
    """The brain's net estimator."""
    camera: CameraSpec = CameraSpec()
    """The inspection camera (coverage)."""
    mission: MissionSpec = MissionSpec()
    """The inspection mission."""
    payload: PayloadSpec = PayloadSpec()
    """The inspection payload's analyses."""
    faults: FaultsSpec = FaultsSpec()
    """Injected faults."""
    depth_sensor: DepthSensorSpec = DepthSensorSpec()
    """The depth sensor."""
    attitude_sensor: AttitudeSensorSpec = AttitudeSensorSpec()
    """The attitude sensor."""
    guidance: GuidanceSpec = GuidanceSpec()
    """Guidance."""
    path: PathSpec = PathSpec()
    """The path for path following."""
    references: ReferencesSpec = ReferencesSpec()
    """Reference signals for reference tracking."""
    control: ControlSpec = ControlSpec()
    """Control laws and gains."""
    seakeeping: SeakeepingSpec = SeakeepingSpec()
    """The brain's wave filter, current feedforward and adaptive safety margin."""
    safety: SafetySpec = SafetySpec()
    """The safety floor under every task: never closer to the net than min_distance_m."""
    allocation: AllocationSpec = AllocationSpec()
    """The thrust allocation's limits: the thrusters' own, or ArduSub's mixer at its gains."""
    sim: SimSpec = SimSpec()
    """Simulation settings."""
    metrics: MetricsSpec = MetricsSpec()
    operator: list[OperatorActionSpec] = []
    """Operator commands at given times (``[[operator]]`` tables), e.g. the field trial's changes
    of distance, speed and direction during net following (appendix A). Python engine only."""
    """Scoring."""

    @model_validator(mode="after")
    def _check(self):
        for i, action in enumerate(self.operator):
            try:
                validate(action.command, action.value, self)
            except OperatorCommandError as err:
                raise ValueError(f"operator.{i}.{err}") from None
        if self.task == "path_following" and not self.positioning.enabled:
            raise ValueError("positioning.enabled: path following needs acoustic positioning")
        physics_hz = self.sim.physics_hz
        for name, rate_hz in self.sampling_rates_hz().items():
            if rate_hz > physics_hz:
                raise ValueError(
                    f"{name}: {rate_hz:g} Hz is faster than sim.physics_hz = {physics_hz:g} Hz "
                    "(nothing samples faster than the physics steps)"
                )
        if self.brain.vehicle is not None or self.brain.definition is not None:
            brain_units = self.brain_vehicle_config().thrusters.names
            world_units = self.vehicle.config().thrusters.names
            if len(brain_units) != len(world_units):
                raise ValueError(
                    f"brain.vehicle: {len(brain_units)} thrusters, the world's vehicle has "
                    f"{len(world_units)} (the brain commands the world's thrusters)"
                )
        r = self.mission.reaction
        if r.enabled:
            if r.inspection_distance_m < self.mission.min_distance_m:
                raise ValueError(
                    f"mission.reaction.inspection_distance_m: {r.inspection_distance_m:g} m is closer than "
                    f"mission.min_distance_m = {self.mission.min_distance_m:g} m (the look would back off)"
                )
            if not self.camera.min_range_m <= r.inspection_distance_m <= self.camera.max_range_m:
                raise ValueError(
                    f"mission.reaction.inspection_distance_m: {r.inspection_distance_m:g} m is outside the "
                    f"camera's useful range {self.camera.min_range_m:g}-{self.camera.max_range_m:g} m"
                )
            if self.task == "inspection" and not self.camera.images_on(getattr(self.net, "damage", None)):
                raise ValueError(
                    "mission.reaction.enabled: the reaction needs camera images "
                    "([net.damage] or camera.images)"
                )
        if self.sim.engine == "compiled":
            reason = compiled_engine_unsupported(self)
            if reason is not None:
                raise ValueError(f"sim.engine: 'compiled' cannot run this scenario: {reason} (use 'python')")
        return self

    def brain_vehicle_file(self) -> dict:
        """The tables of the brain's vehicle file: [brain]'s definition or file, else the
        world's [vehicle] (its definition or its file), as written (unscaled)."""
        if self.brain.definition is not None:
            return self.brain.definition
        if self.brain.vehicle is not None:
            return read_vehicle_file(self.brain.vehicle)
        if self.vehicle.definition is not None:
            return self.vehicle.definition
        return read_vehicle_file(self.vehicle.preset)

    def brain_vehicle_name(self) -> str:
        """The brain's vehicle file as the scenario names it: [brain]'s vehicle, else the world's
        [vehicle] preset (a preset name or a path; with an inline definition, the name it keeps)."""
        return self.brain.vehicle if self.brain.vehicle is not None else self.vehicle.preset

    def brain_vehicle_config(self) -> VehicleConfig:
        """The brain's vehicle model (:meth:`brain_vehicle_file`): a new object, never the
        world's, and never scaled by [world.vehicle_error]."""
        return vehicle_config_from_dict(self.brain_vehicle_file(), Path(self.brain_vehicle_name()).stem)

    def sampling_rates_hz(self) -> dict[str, float]:
        """Every rate the runner schedules, by the key that sets it."""
        rates = {
            "sim.control_hz": self.sim.control_hz,
            "dvl.rate_hz": self.dvl.rate_hz,
            "depth_sensor.rate_hz": self.depth_sensor.rate_hz,
            "attitude_sensor.rate_hz": self.attitude_sensor.rate_hz,
        }
        if self.nav_dvl.enabled:
            rates["nav_dvl.rate_hz"] = self.nav_dvl.rate_hz
        if self.positioning.enabled:
            rates["positioning.rate_hz"] = self.positioning.rate_hz
        return rates

    def with_changes(self, **dotted: Any) -> Scenario:
        """A validated copy with fields replaced by dotted path.

        ``scenario.with_changes(**{"current.speed_mps": 0.3})``; a path ending in ``[i]`` replaces
        one element of a list field (``"vehicle.position_ned_m[2]"``: the start depth), the rest
        kept. Changes apply in order, so a whole table given first can be refined by later paths.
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
            value = copy.deepcopy(value)  # a table given here is refined by later paths: not the caller's
            element = _ELEMENT.fullmatch(leaf)
            if element is None:
                node[leaf] = value
                continue
            name, index = element.group(1), int(element.group(2))
            items = node.get(name) if isinstance(node, dict) else None
            if not isinstance(items, list):
                raise ScenarioError(f"{path}: {'.'.join([*parents, name])} is not a list field")
            if index >= len(items):
                raise ScenarioError(f"{path}: index {index} is past the end (the list has {len(items)})")
            node[name] = [*items[:index], value, *items[index + 1 :]]
        return scenario_from_dict(data, source="<with_changes>")

    def to_toml(self, self_contained: bool = False) -> str:
        """The scenario as TOML, every default filled in.

        ``self_contained``: also embed what lives in other files -- the world's and the
        brain's vehicle descriptions (``vehicle.definition``, ``brain.definition``) and the
        mesh file's checksum (``net.sha256``, its path absolute) -- so the text alone
        reproduces the run from any folder.
        """
        data = self.model_dump(exclude_none=True)
        if self_contained:
            if self.vehicle.definition is None:
                data["vehicle"]["definition"] = read_vehicle_file(self.vehicle.preset)
            # the brain's own copy, even when it is the world's file: editing the saved
            # [vehicle.definition] then changes the truth only, as a model error should
            data["brain"]["definition"] = self.brain_vehicle_file()
            if self.net.kind == "mesh":
                data["net"]["path"] = str(Path(self.net.path).resolve())
                data["net"]["sha256"] = file_sha256(self.net.path)
        return tomli_w.dumps(data)


_ELEMENT = re.compile(r"(\w+)\[(\d+)\]")  # a list field's element in a dotted path: name[i]


def compiled_engine_unsupported(s: Scenario) -> str | None:
    """None when ``sim.engine = "compiled"`` can run ``s``, else the field that stops it."""
    checks = [
        (not s.operator, "operator: operator commands need the python engine"),
        (getattr(s.net, "damage", None) is None, "net.damage: camera images need the python engine"),
        (not s.camera.images, "camera.images: camera images need the python engine"),
        (not s.payload.net_shape, "payload.net_shape: needs the python engine"),
        (not s.mission.reaction.enabled, "mission.reaction: the reaction needs the payload (python engine)"),
    ]
    # last: the default inspection has plan "fastest", so a reason named above is the more telling one
    checks.append(
        (
            s.mission.plan == "fixed",
            'mission.plan: mission timing needs the python engine (or plan "fixed": on the default '
            "inspection the same mission)",
        )
    )
    for ok, reason in checks:
        if not ok:
            return reason
    return None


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


def _resolve_paths(data: dict, base_dir: Path) -> dict:
    """Relative file paths inside a scenario (a vehicle file, a mesh) are relative to the
    scenario file, not to the working directory: made absolute here."""
    data = dict(data)
    vehicle = data.get("vehicle")
    if isinstance(vehicle, dict) and isinstance(vehicle.get("preset"), str):
        preset = Path(vehicle["preset"])
        if (preset.suffix or len(preset.parts) > 1) and not preset.is_absolute():
            data["vehicle"] = {**vehicle, "preset": str((base_dir / preset).resolve())}
    brain = data.get("brain")
    if isinstance(brain, dict) and isinstance(brain.get("vehicle"), str):
        own = Path(brain["vehicle"])
        if (own.suffix or len(own.parts) > 1) and not own.is_absolute():
            data["brain"] = {**brain, "vehicle": str((base_dir / own).resolve())}
    net = data.get("net")
    if isinstance(net, dict) and isinstance(net.get("path"), str) and not Path(net["path"]).is_absolute():
        data["net"] = {**net, "path": str((base_dir / net["path"]).resolve())}
    return data


def scenario_from_dict(
    data: dict, source: str = "<scenario>", base_dir: str | Path | None = None
) -> Scenario:
    """Validate a scenario given as a dict (the tables of a TOML file).

    ``base_dir``: the folder relative paths inside the scenario are relative to (the
    scenario file's folder); None leaves them as they are.
    """
    try:
        _reject_non_finite(data)
    except ScenarioError as exc:
        raise ScenarioError(f"{source}: {exc}") from None
    if base_dir is not None:
        data = _resolve_paths(data, Path(base_dir).resolve())
    try:
        return Scenario.model_validate(data)
    except ValidationError as exc:
        raise ScenarioError(format_error(exc.errors()[0], source)) from None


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
    return scenario_from_dict(data, source=p.name, base_dir=p.parent)


def default_scenario() -> Scenario:
    """The built-in default: 157 m cage, 8 moorings, d_d 3 m, U_d 0.35 m/s, 6 m, starboard, 600 s."""
    return Scenario()


def default_inspection_scenario() -> Scenario:
    """The built-in inspection: the 157 m cage in a 0.35 m/s current and Hs 1 m / Tp 8 s
    waves, a DVL with 2 % ping loss, 1 % range jumps, 2 cm noise and moderate fish; depth
    bands from 3 to 12 m spaced by the camera footprint, flown in the band order and direction that
    finish soonest with the depth steps along the net and the mission time predicted;
    the Kalman navigation."""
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
            # mission timing: the band order and travel direction that finish soonest, the
            # mission time predicted and re-predicted; the depth steps fly along the net
            "mission": {
                "first_depth_m": 3.0,
                "last_depth_m": 12.0,
                "plan": "fastest",
                "steps_along_net": True,
            },
            "metrics": {"settle_s": 0.0},
            # the bow 10 deg toward the travel direction: part of the along-net force becomes
            # forward surge, which relieves the reverse surge that holds the distance where the
            # current pushes onto the net (docs/seakeeping.md)
            "guidance": {"look_ahead_yaw_deg": 10.0},
            # the seakeeping additions (docs/seakeeping.md); the thesis: all off
            "seakeeping": {
                "wave_filter": True,
                "current_feedforward": True,
                "adaptive_distance": True,
                "surge_priority": True,
                "sway_share": 0.3,
                "governor_surge_only": True,
                "current_speedup": True,
                "max_speedup": 1.0,
                "margin_safety": 1.0,
            },
        },
        source="<default inspection>",
    )
