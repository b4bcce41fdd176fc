"""What crosses the world/brain boundary: sensor messages in, thruster commands out.

These are exactly what a real ROV's drivers deliver and accept; nothing here
carries simulator truth. Times are seconds on the vehicle's clock.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, slots=True)
class DvlMessage:
    """One ping of a forward-looking 4-beam DVL (Nortek DVL1000-like).

    ``slant_range_m[j]`` is the range along beam j (NaN where ``beam_valid[j]``
    is False: out of range, inside blanking or no target). ``velocity_d_mps`` is
    the DVL's velocity relative to the target ("bottom track" on the net), in
    {d}; NaN unless ``velocity_valid`` (the device needs 3 valid beams).
    ``water_velocity_d_mps`` is the water-track velocity (relative to the water
    layer in front of the transducer), NaN when the device does not output it.
    """

    t_s: float
    slant_range_m: np.ndarray  # (4,)
    beam_valid: np.ndarray  # (4,) bool
    velocity_d_mps: np.ndarray  # (3,)
    velocity_valid: bool
    water_velocity_d_mps: np.ndarray | None = None  # (3,)
    figure_of_merit_mps: float = float("nan")  # the device's estimate of its velocity error


@dataclass(frozen=True, slots=True)
class DepthMessage:
    """Pressure-derived depth below the surface, metres (z in {n})."""

    t_s: float
    depth_m: float


@dataclass(frozen=True, slots=True)
class AttitudeMessage:
    """AHRS output: zyx Euler angles (rad) and body angular rates (rad/s)."""

    t_s: float
    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    p_radps: float
    q_radps: float
    r_radps: float


@dataclass(frozen=True, slots=True)
class VelocityMessage:
    """Body velocity over ground from a down-looking navigation DVL locked on the seabed, {b}."""

    t_s: float
    velocity_b_mps: np.ndarray  # (3,)


@dataclass(frozen=True, slots=True)
class PositionMessage:
    """Horizontal position from an acoustic positioning system (USBL), {n}, metres."""

    t_s: float
    north_m: float
    east_m: float


@dataclass(frozen=True, slots=True)
class ThrusterStatusMessage:
    """ESC telemetry: which thrusters answer and spin (False = failed), vehicle file order."""

    t_s: float
    ok: np.ndarray  # (n_thrusters,) bool


SensorMessage = (
    DvlMessage | DepthMessage | AttitudeMessage | VelocityMessage | PositionMessage | ThrusterStatusMessage
)


@dataclass(frozen=True, slots=True)
class ThrusterCommand:
    """Normalised thruster commands n_i in [-1, 1], one per thruster, in the vehicle file's order."""

    t_s: float
    normalized: np.ndarray  # (n_thrusters,)
