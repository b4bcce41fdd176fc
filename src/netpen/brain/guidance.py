"""Net-following guidance for a fully actuated ROV (chapter 7).

The ROV keeps its heading on the net normal (psi_d from the plane fit) and
crabs along the net; (7.2) turns the crosstrack error into surge and sway
velocity references.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

from netpen.frames import wrap_angle

Direction = Literal["starboard", "port"]


def side_angle(direction: Direction) -> float:
    """alpha of (7.1): heading relative to the path tangent; -pi/2 starboard, +pi/2 port."""
    return -math.pi / 2 if direction == "starboard" else math.pi / 2


def crosstrack_from_distance(distance_m: float, desired_m: float, direction: Direction) -> float:
    """Path-frame crosstrack y_e, positive right of travel (7.11 with SPEC §7's sign):
    d - d_d travelling to starboard, d_d - d travelling to port."""
    return distance_m - desired_m if direction == "starboard" else desired_m - distance_m


def velocity_references(
    psi_rad: float,
    psi_d_rad: float,
    y_e_m: float,
    speed_mps: float,
    lookahead_m: float,
    alpha_rad: float,
) -> tuple[float, float]:
    """(u_d, v_d) of (7.2): U_d [cos, sin](-psi~ - alpha - atan(y_e / Delta))."""
    psi_tilde = wrap_angle(psi_rad - psi_d_rad)
    chi = -psi_tilde - alpha_rad - math.atan(y_e_m / lookahead_m)
    return speed_mps * math.cos(chi), speed_mps * math.sin(chi)


@dataclass(frozen=True)
class GuidanceParams:
    distance_m: float = 3.0  # d_d
    speed_mps: float = 0.35  # U_d
    depth_m: float = 6.0  # z_d
    direction: Direction = "starboard"
    lookahead_m: float = 1.0  # Delta


@dataclass(frozen=True)
class References:
    psi_d_rad: float
    u_d_mps: float
    v_d_mps: float
    depth_d_m: float
    y_e_m: float


class NetFollowingGuidance:
    """Stateless apart from its parameters: (7.1)-(7.2) with psi_d on the net normal."""

    def __init__(self, params: GuidanceParams):
        self.params = params
        self.alpha_rad = side_angle(params.direction)

    def reset(self) -> None:
        pass

    def step(
        self, distance_m: float, net_heading_rad: float, psi_rad: float, speed_scale: float = 1.0
    ) -> References:
        """References for the current estimate; ``speed_scale`` in [0, 1] scales U_d."""
        p = self.params
        y_e = crosstrack_from_distance(distance_m, p.distance_m, p.direction)
        u_d, v_d = velocity_references(
            psi_rad, net_heading_rad, y_e, speed_scale * p.speed_mps, p.lookahead_m, self.alpha_rad
        )
        return References(net_heading_rad, u_d, v_d, p.depth_m, y_e)

    def hover(self, psi_d_rad: float) -> References:
        """References with no net in sight: hold heading and depth, no horizontal motion."""
        return References(psi_d_rad, 0.0, 0.0, self.params.depth_m, math.nan)


@dataclass(frozen=True)
class SpeedGovernorParams:
    enabled: bool = True
    slowdown_time_s: float = 1.0  # U_d falls at (1 - s) / T per second while saturated
    recovery_time_s: float = 20.0  # and recovers from 0 to full in this time once not


class ThrustLimitedSpeed:
    """Yields along-net speed to distance keeping when the thrusters run out.

    The allocation keeps the direction of the demanded horizontal force and
    shrinks it by s < 1 when a thruster saturates. Shrinking it evenly also
    takes force from the distance-keeping surge demand, so in a strong current
    the ROV would drift toward (or away from) the net to buy along-net speed.
    This governor lowers the speed scale gamma (U_d,eff = gamma U_d) while the
    horizontal demand saturates and lets it recover slowly once it does not,
    so the distance is held and the ROV makes the headway its thrust allows.
    It differs from the thesis's speed supervisor (7.14), which reacts to
    tracking errors; the two compose.
    """

    def __init__(self, params: SpeedGovernorParams):
        self.params = params
        self.reset()

    def reset(self) -> None:
        self.scale = 1.0

    def update(self, horizontal_scale: float, dt_s: float) -> float:
        p = self.params
        if not p.enabled:
            return 1.0
        if horizontal_scale < 1.0 - 1e-9:
            self.scale -= dt_s * (1.0 - horizontal_scale) / p.slowdown_time_s
        else:
            self.scale += dt_s / p.recovery_time_s
        self.scale = min(1.0, max(0.0, self.scale))
        return self.scale
