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
    (:func:`netpen.sim.verdict.standoff_slant_range_m` within ``dvl.max_range_m``) and, when a
    camera looks at the net (an inspection, or ``camera.images``), its useful range.
speed (``set_speed``)
    at most the along-net speed the brain's own vehicle reaches at full sway authority
    (the bow is on the net normal, so along the net is sway): the speed whose damping
    ``D_l v + D_q v^2`` uses the whole sway force the allocation delivers.

:func:`check_setting` applies them; :func:`netpen.operator_input.validate` calls it for every
command source (the console, scripts, a scenario's ``[[operator]]`` schedule), so there is one
check point. :func:`limit_manual` is the same floor for the sticks (see its notes).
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


def max_along_net_speed_mps(vehicle) -> float:
    """The along-net (sway) speed at which damping takes the whole sway force the allocation gives.

    Parameters
    ----------
    vehicle : VehicleConfig
        The brain's vehicle (its thrusters and damping ``D_linear``, ``D_quadratic``).

    Returns
    -------
    float
        Speed, m/s: the positive root of ``D_q v^2 + D_l v = Y_max``.
    """
    import numpy as np

    from netpen.brain.allocation import ThrustAllocator

    y_max_n = abs(
        float(ThrustAllocator(vehicle.thrusters).allocate(np.array([0.0, 1e6, 0.0, 0.0])).tau_achieved[1])
    )
    d_l, d_q = float(vehicle.D_linear[1]), float(vehicle.D_quadratic[1])
    if d_q > 0:
        return (-d_l + math.sqrt(d_l * d_l + 4.0 * d_q * y_max_n)) / (2.0 * d_q)
    return y_max_n / d_l if d_l > 0 else math.inf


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
    "LimitError",
    "NET_MARGIN_M",
    "OperatorLimits",
    "SURFACE_MARGIN_M",
    "check_setting",
    "distance_floor_m",
    "limit_manual",
    "max_along_net_speed_mps",
    "net_depth_m",
    "operator_limits",
]
