"""Where an operator's settings may take the vehicle: the net's geometry and the vehicle's envelope.

The scenario's schema only says a depth is not negative and a distance is positive; a
``set_depth 100`` in a pen whose net ends at 25 m passes it. :func:`operator_limits` works out,
once per run, the band each setting must lie in, from what the *brain* knows before it dives
(the scenario's ``[net]`` description, its own vehicle file, the DVL and camera tables), never
from the simulator's truth:

depth (``set_depth``)
    from :data:`SURFACE_MARGIN_M` below the surface to :data:`NET_MARGIN_M` above the net's
    lowest followable depth: a cage's wall depth (below it the conical bottom slopes inward),
    a basin's floor. A wall or a mesh net gives no depth bound from its description.
distance (``set_distance``)
    at least the safety floor (``[safety] min_distance_m``, which the brain's safety layer
    enforces; during an inspection also beyond
    ``mission.min_distance_m``); at most what the DVL's beams reach
    (:func:`standoff_slant_range_m` within ``dvl.max_range_m``) and, when a
    camera looks at the net (an inspection, or ``camera.images``), its useful range.
speed (``set_speed``)
    at most the along-net speed the brain's own vehicle reaches at full sway authority
    (the bow is on the net normal, so along the net is sway): the speed whose damping
    ``D_l v + D_q v^2`` uses the whole sway force the allocation delivers.

:func:`check_setting` applies them; :func:`netpen.operator_input.validate` calls it for every
command source (the console, scripts, a scenario's ``[[operator]]`` schedule), so there is one
check point. :func:`limit_manual` is the same floor for the sticks (see its notes).

The current the vehicle holds
-----------------------------
The same envelope bounds the sea a scenario may ask for. Following the net, the bow is on the
net normal all the way round the cage, so at the downstream wall the current pushes straight
onto the net and only the astern (reverse surge) thrust holds the vehicle off it; elsewhere
the current runs along the net (sway) or away from it. :func:`holding_capability` is the
current the brain's vehicle holds at rest with a whole axis of thrust, (2.24) against the
allocation's force; its ``onto_net_mps`` (astern) is the vehicle's holding capability.
:func:`current_check` compares the currents a scenario asks for with it (``netpen check``
refuses beyond it without ``--force``, ``netpen run`` warns, ``netpen live`` refuses to start
and watches the brain's own current estimate). It lives here, next to the speed limit, because
both are the one balance of damping against the allocation's force along an axis
(:func:`axis_force_n`, :func:`~netpen.brain.safety.holdable_speed_mps`): the along-net speed at
full sway thrust is the along-net current held at rest.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

SURFACE_MARGIN_M = 0.5  # shallower than this the vehicle is at the surface (an abort ends there)
NET_MARGIN_M = 1.0  # kept above the net's foot: the vehicle's height plus its depth-keeping error


@dataclass(frozen=True)
class OperatorLimits:
    """The bands the operator's settings must lie in (module notes).

    Attributes
    ----------
    depth_min_m, depth_max_m : float
        Depth band, m (``depth_max_m`` is inf when the net gives no bound).
    depth_reason : str
        What bounds the depth from below the surface, e.g. ``net.wall_depth_m = 15 m - 1 m``.
    distance_min_m : float
        The safety floor on d_d, m.
    distance_floor_reason : str
        Where the floor comes from.
    camera_max_m : float
        The camera's useful range when a camera looks at the net, m (inf otherwise).
    speed_max_mps : float
        Along-net speed at full sway authority, m/s.
    """

    depth_min_m: float
    depth_max_m: float
    depth_reason: str
    distance_min_m: float
    distance_floor_reason: str
    camera_max_m: float
    speed_max_mps: float


class LimitError(ValueError):
    """A setting outside its band; the message is one line naming the field and the bound."""


def net_depth_m(scenario) -> tuple[float, str] | None:
    """The deepest depth at which the net can be followed, from the scenario's net description.

    Parameters
    ----------
    scenario : Scenario
        The running scenario (its ``[net]`` table: the brain's knowledge of the pen).

    Returns
    -------
    tuple of (float, str) or None
        The depth, m, and the field it comes from; None for a net without a depth bound (a
        wall, a mesh file).
    """
    net = scenario.net
    if net.kind == "cage":
        return float(net.wall_depth_m), f"net.wall_depth_m = {net.wall_depth_m:g} m"
    if net.kind == "basin":
        return float(net.depth_m), f"net.depth_m = {net.depth_m:g} m"
    return None


def distance_floor_m(scenario) -> tuple[float, str]:
    """The safety floor on the distance to the net.

    Parameters
    ----------
    scenario : Scenario
        The running scenario (its ``[safety] min_distance_m``, the floor the brain's safety
        layer enforces).

    Returns
    -------
    tuple of (float, str)
        The floor, m, and where it comes from.
    """
    floor = scenario.safety.min_distance_m
    return float(floor), f"safety.min_distance_m = {floor:g} m"


def standoff_slant_range_m(s) -> float:
    """Slant range along a beam to a net straight ahead at the desired distance d_d.

    The DVL sits ``p_dvl_x`` ahead of the CO, so the net is d_d - p_dvl_x ahead of it along the
    boresight, and a beam tilted by gamma reaches it at (d_d - p_dvl_x) / cos(gamma), (6.1).

    Parameters
    ----------
    s : Scenario
        The scenario (its vehicle, ``guidance.distance_m`` and ``dvl.beam_angle_deg``).

    Returns
    -------
    float
        Slant range, m.
    """
    p_dvl_x = float(s.vehicle.config().p_dvl_b_m[0])
    return (s.guidance.distance_m - p_dvl_x) / math.cos(math.radians(s.dvl.beam_angle_deg))


def axis_force_n(vehicle, axis: int, sign: float) -> float:
    """The force the allocation delivers along one body axis for a saturating demand on it alone.

    Parameters
    ----------
    vehicle : VehicleConfig
        The brain's vehicle (its thrusters).
    axis : int
        0 surge (X), 1 sway (Y).
    sign : float
        +1 ahead / to starboard, -1 astern / to port.

    Returns
    -------
    float
        The force's size, N (the demand is huge, so ``tau_achieved`` is the axis's limit with the
        other axes, yaw included, held at zero).
    """
    import numpy as np

    from netpen.brain.allocation import ThrustAllocator

    demand = np.zeros(4)
    demand[axis] = math.copysign(1e6, sign)
    return abs(float(ThrustAllocator(vehicle.thrusters).allocate(demand).tau_achieved[axis]))


@dataclass(frozen=True)
class HoldingCapability:
    """The current the vehicle holds at rest with a whole axis of thrust (module notes).

    Each speed is the positive root c of ``D_q c^2 + D_l c = F``, the damping (2.24)
    ``D(v) = D_l v + D_q v |v|`` of that axis taking the allocation's whole force F along it.

    Attributes
    ----------
    onto_net_mps : float
        A current onto the net, held off by the astern thrust (the bow on the net normal): the
        vehicle's holding capability, m/s.
    ahead_mps : float
        A current on the bow, held by the ahead thrust (the vehicle turned into it), m/s.
    sway_mps : float
        A current along the net, held by the sway thrust (the weaker of the two ways), m/s;
        also the along-net speed at full sway thrust.
    astern_n, ahead_n, sway_n : float
        The forces, N.
    """

    onto_net_mps: float
    ahead_mps: float
    sway_mps: float
    astern_n: float
    ahead_n: float
    sway_n: float

    def summary(self) -> str:
        """The capability as one line.

        Returns
        -------
        str
            ``holds 0.50 m/s onto the net (212 N astern), 0.61 m/s bow-on (283 N ahead), 0.54 m/s
            along the net (212 N sway)``.
        """
        return (
            f"holds {self.onto_net_mps:.2f} m/s onto the net ({self.astern_n:.0f} N astern), "
            f"{self.ahead_mps:.2f} m/s bow-on ({self.ahead_n:.0f} N ahead), "
            f"{self.sway_mps:.2f} m/s along the net ({self.sway_n:.0f} N sway)"
        )


def _held_mps(d_l: float, d_q: float, force_n: float) -> float:
    """holdable_speed_mps, with an undamped axis holding any current."""
    from netpen.brain.safety import holdable_speed_mps

    if d_l <= 0.0 and d_q <= 0.0:
        return math.inf
    return float(holdable_speed_mps(float(d_l), float(d_q), float(force_n)))


def holding_capability(vehicle, axis_force=axis_force_n) -> HoldingCapability:
    """The current the vehicle holds at rest along each horizontal axis, from its file (module notes).

    The allocation's force along the axis (:func:`axis_force_n`) against the axis's damping
    (2.24), D(c) = D_l c + D_q c |c| = F, solved by
    :func:`~netpen.brain.safety.holdable_speed_mps` (the safety floor's own balance, at the
    whole force rather than the floor's ``authority_fraction`` of it).

    Parameters
    ----------
    vehicle : VehicleConfig
        The brain's vehicle (its thrusters and damping ``D_linear``, ``D_quadratic``).
    axis_force : callable, optional
        ``axis_force(vehicle, axis, sign)``: the force, N, along one body axis (default the
        allocation's, :func:`axis_force_n`; ``netpen live`` passes what ArduSub's pilot path
        delivers at its ``JS_GAIN``).

    Returns
    -------
    HoldingCapability
        The currents held onto the net (astern), on the bow (ahead) and along the net (sway),
        and the forces.
    """
    d_l, d_q = vehicle.D_linear, vehicle.D_quadratic
    astern, ahead = axis_force(vehicle, 0, -1.0), axis_force(vehicle, 0, 1.0)
    sway = min(axis_force(vehicle, 1, 1.0), axis_force(vehicle, 1, -1.0))
    return HoldingCapability(
        onto_net_mps=_held_mps(d_l[0], d_q[0], astern),
        ahead_mps=_held_mps(d_l[0], d_q[0], ahead),
        sway_mps=_held_mps(d_l[1], d_q[1], sway),
        astern_n=astern,
        ahead_n=ahead,
        sway_n=sway,
    )


def max_along_net_speed_mps(vehicle) -> float:
    """The along-net (sway) speed at which damping takes the whole sway force the allocation gives.

    Parameters
    ----------
    vehicle : VehicleConfig
        The brain's vehicle (its thrusters and damping ``D_linear``, ``D_quadratic``).

    Returns
    -------
    float
        Speed, m/s: the positive root of ``D_q v^2 + D_l v = Y_max`` (the weaker way), which is
        :attr:`HoldingCapability.sway_mps`.
    """
    return holding_capability(vehicle).sway_mps


@dataclass(frozen=True)
class AskedCurrent:
    """A current a scenario asks for.

    Attributes
    ----------
    key : str
        The scenario key that sets its speed (``current.speed_mps``,
        ``faults.current_step_speed_mps``).
    speed_mps : float
        Its speed, m/s.
    toward_deg : float
        The compass direction it flows toward, degrees.
    from_s : float
        When it starts, s (0: from the start).
    """

    key: str
    speed_mps: float
    toward_deg: float
    from_s: float = 0.0


@dataclass(frozen=True)
class CurrentCheck:
    """The currents a scenario asks for against the vehicle's holding capability.

    Attributes
    ----------
    capability : HoldingCapability
        The brain's vehicle's (:func:`holding_capability`).
    vehicle_file : str
        The vehicle file as the scenario names it (``argus-mini.toml``).
    currents : tuple of AskedCurrent
        Every current the run meets: the constant one and, when it happens within the run, the
        step of ``[faults]``.
    beyond : tuple of str
        One line per current beyond ``capability.onto_net_mps`` in a task that follows the net
        (empty: all are held).
    """

    capability: HoldingCapability
    vehicle_file: str
    currents: tuple[AskedCurrent, ...]
    beyond: tuple[str, ...]

    def summary(self) -> str:
        """The vehicle's capability as one line (``netpen check`` prints it).

        Returns
        -------
        str
            ``vehicle (argus-mini.toml) holds 0.50 m/s onto the net (212 N astern), ...``.
        """
        return f"vehicle ({self.vehicle_file}) {self.capability.summary()}"


NET_TASKS = ("net_following", "inspection")  # the tasks that hold the vehicle at the net


def vehicle_file_label(scenario) -> str:
    """The brain's vehicle file as the scenario names it: a preset's file name, else the path.

    Parameters
    ----------
    scenario : Scenario
        The scenario.

    Returns
    -------
    str
        E.g. ``argus-mini.toml`` for the preset ``argus-mini``.
    """
    from pathlib import Path

    name = scenario.brain_vehicle_name()
    return name if Path(name).suffix else f"{name}.toml"


def beyond_capability_text(
    what: str, speed_mps: float, capability: HoldingCapability, vehicle_file: str
) -> str:
    """The one line that says a current is beyond the vehicle's holding capability.

    Parameters
    ----------
    what : str
        The current, e.g. ``current.speed_mps = 0.62 m/s (toward 090)``.
    speed_mps : float
        Its speed, m/s (shown beside a capability that rounds to the same two decimals with a
        third one, so the line never reads "0.50 is beyond 0.50").
    capability : HoldingCapability
        The vehicle's.
    vehicle_file : str
        The vehicle file's name (:func:`vehicle_file_label`).

    Returns
    -------
    str
        ``<what> is beyond the vehicle's holding capability: 0.50 m/s onto the net (212 N astern
        against its damping, argus-mini.toml)``.
    """
    held = capability.onto_net_mps
    digits = 3 if f"{held:.2f}" == f"{speed_mps:.2f}" else 2
    return (
        f"{what} is beyond the vehicle's holding capability: {held:.{digits}f} m/s onto the net "
        f"({capability.astern_n:.0f} N astern against its damping, {vehicle_file})"
    )


def current_check(scenario, capability: HoldingCapability | None = None) -> CurrentCheck:
    """The currents a scenario asks for, and which are beyond the vehicle's holding capability.

    The constant ``[current]`` and, when ``faults.current_step_at_s`` falls within
    ``duration_s``, the step's speed, each against the brain's vehicle's ``onto_net_mps``
    (:func:`holding_capability`) whatever its direction: going round the cage, the vehicle
    meets every current head-on at the downstream wall. Only the tasks that follow the net
    (:data:`NET_TASKS`) are held against it; path following and reference tracking list the
    currents with nothing beyond.

    Parameters
    ----------
    scenario : Scenario
        The scenario.
    capability : HoldingCapability, optional
        The vehicle's (default :func:`holding_capability` of the brain's vehicle file).

    Returns
    -------
    CurrentCheck
        The capability, the currents and one line per current beyond it.
    """
    capability = capability or holding_capability(scenario.brain_vehicle_config())
    label = vehicle_file_label(scenario)
    c, f = scenario.current, scenario.faults
    currents = [AskedCurrent("current.speed_mps", float(c.speed_mps), float(c.toward_deg))]
    if f.current_step_at_s is not None and f.current_step_at_s < scenario.duration_s:
        currents.append(
            AskedCurrent(
                "faults.current_step_speed_mps",
                float(f.current_step_speed_mps),
                float(f.current_step_toward_deg),
                float(f.current_step_at_s),
            )
        )
    beyond = []
    if scenario.task in NET_TASKS:
        for a in currents:
            if a.speed_mps > capability.onto_net_mps:
                when = f", from {a.from_s:g} s" if a.from_s > 0 else ""
                what = f"{a.key} = {a.speed_mps:g} m/s (toward {a.toward_deg % 360:03.0f}{when})"
                beyond.append(beyond_capability_text(what, a.speed_mps, capability, label))
    return CurrentCheck(capability, label, tuple(currents), tuple(beyond))


def operator_limits(scenario) -> OperatorLimits:
    """The bands of the operator's settings for a run (module notes).

    Parameters
    ----------
    scenario : Scenario
        The running scenario.

    Returns
    -------
    OperatorLimits
        Depth, distance and speed bands.
    """
    net = net_depth_m(scenario)
    if net is None:
        depth_max, reason = math.inf, f"net.kind = {scenario.net.kind!r} gives no depth bound"
    else:
        depth_max, reason = net[0] - NET_MARGIN_M, f"{net[1]} - {NET_MARGIN_M:g} m margin"
    floor, floor_reason = distance_floor_m(scenario)
    camera_on = scenario.task == "inspection" or bool(scenario.camera.images)
    return OperatorLimits(
        depth_min_m=SURFACE_MARGIN_M,
        depth_max_m=depth_max,
        depth_reason=reason,
        distance_min_m=floor,
        distance_floor_reason=floor_reason,
        camera_max_m=float(scenario.camera.max_range_m) if camera_on else math.inf,
        speed_max_mps=max_along_net_speed_mps(scenario.brain_vehicle_config()),
    )


def check_setting(kind: str, value: float, limits: OperatorLimits) -> None:
    """Refuse a depth, distance or speed outside its band (the DVL range: see the module notes).

    Parameters
    ----------
    kind : str
        ``set_depth``, ``set_distance`` or ``set_speed`` (others pass).
    value : float
        The new setting, m or m/s.
    limits : OperatorLimits
        The run's bands.

    Raises
    ------
    LimitError
        Not finite, or outside the band; the message names the field and the bound.
    """
    if kind not in ("set_depth", "set_distance", "set_speed"):
        return
    field = {"set_depth": "guidance.depth_m", "set_distance": "guidance.distance_m"}.get(
        kind, "guidance.speed_mps"
    )
    if not math.isfinite(value):
        raise LimitError(f"{field}: must be finite (got {value!r})")
    if kind == "set_depth":
        if value < limits.depth_min_m:
            raise LimitError(
                f"{field}: {value:g} m is shallower than the surface margin {limits.depth_min_m:g} m"
            )
        if value > limits.depth_max_m:
            raise LimitError(
                f"{field}: {value:g} m is deeper than the net allows, {limits.depth_max_m:g} m "
                f"({limits.depth_reason})"
            )
    elif kind == "set_distance":
        if value < limits.distance_min_m:
            raise LimitError(f"{field}: {value:g} m is closer than {limits.distance_floor_reason}")
        if value > limits.camera_max_m:
            raise LimitError(
                f"{field}: {value:g} m is beyond the camera's useful range camera.max_range_m = "
                f"{limits.camera_max_m:g} m"
            )
    elif value > limits.speed_max_mps:
        raise LimitError(
            f"{field}: {value:g} m/s is faster than the vehicle reaches along the net "
            f"({limits.speed_max_mps:.2f} m/s at full sway thrust)"
        )


def limit_manual(
    sticks: tuple[float, ...],
    limits: OperatorLimits,
    distance_m: float,
    depth_m: float,
    override: bool = False,
) -> tuple[tuple[float, ...], str]:
    """The manual sticks with the pushes past the floor removed, unless the operator overrides.

    The bow is on the net normal while following, so a forward surge closes the distance:
    closer than the floor, forward surge is zeroed; deeper than the depth band, heave down is
    zeroed. Everything else (backing off, climbing, sway, yaw) passes. A distance or depth that
    is not known (NaN) does not limit.

    Parameters
    ----------
    sticks : tuple of 4 float
        Surge, sway, heave (down positive), yaw fractions in [-1, 1].
    limits : OperatorLimits
        The run's bands.
    distance_m : float
        The brain's estimated distance to the net, m (NaN: none).
    depth_m : float
        The brain's depth, m (NaN: none).
    override : bool
        The operator holds the override: nothing is removed (the caller logs it).

    Returns
    -------
    sticks : tuple of 4 float
        The sticks to apply.
    reason : str
        What was removed, "" when nothing.
    """
    if override:
        return tuple(sticks), ""
    surge, sway, heave, yaw = sticks
    why = []
    if surge > 0 and math.isfinite(distance_m) and distance_m < limits.distance_min_m:
        surge = 0.0
        why.append(f"surge toward the net at {distance_m:.2f} m ({limits.distance_floor_reason})")
    if heave > 0 and math.isfinite(depth_m) and depth_m > limits.depth_max_m:
        heave = 0.0
        why.append(f"heave down at {depth_m:.2f} m (limit {limits.depth_max_m:g} m)")
    return (surge, sway, heave, yaw), "; ".join(why)


__all__ = [
    "AskedCurrent",
    "CurrentCheck",
    "HoldingCapability",
    "LimitError",
    "NET_MARGIN_M",
    "NET_TASKS",
    "OperatorLimits",
    "SURFACE_MARGIN_M",
    "axis_force_n",
    "beyond_capability_text",
    "check_setting",
    "current_check",
    "distance_floor_m",
    "holding_capability",
    "limit_manual",
    "max_along_net_speed_mps",
    "net_depth_m",
    "operator_limits",
    "vehicle_file_label",
]
