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

    Attributes
    ----------
    t_s : float
        Ping time on the vehicle's clock, s.
    slant_range_m : numpy.ndarray, shape (4,)
        Range along each beam, m; NaN where ``beam_valid`` is False (out of range, inside
        blanking or no target).
    beam_valid : numpy.ndarray of bool, shape (4,)
        Which beams saw the target.
    velocity_d_mps : numpy.ndarray, shape (3,)
        The DVL's velocity relative to the target ("bottom track" on the net), in {d}, m/s;
        NaN unless ``velocity_valid``.
    velocity_valid : bool
        Whether the device computed a velocity (it needs 3 valid beams).
    water_velocity_d_mps : numpy.ndarray, shape (3,), or None
        Water-track velocity (relative to the water layer in front of the transducer), in {d},
        m/s; None or NaN when the device does not output it.
    figure_of_merit_mps : float
        The device's estimate of its velocity error, m/s (NaN when not reported).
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
    """Pressure-derived depth below the surface (z in {n}).

    Attributes
    ----------
    t_s : float
        Sample time on the vehicle's clock, s.
    depth_m : float
        Depth below the surface, positive down, m.
    """

    t_s: float
    depth_m: float


@dataclass(frozen=True, slots=True)
class AttitudeMessage:
    """AHRS output: zyx Euler angles of {b} relative to {n} and body angular rates.

    Attributes
    ----------
    t_s : float
        Sample time on the vehicle's clock, s.
    roll_rad, pitch_rad, yaw_rad : float
        phi, theta, psi, rad.
    p_radps, q_radps, r_radps : float
        Body angular rates about the {b} axes, rad/s.
    """

    t_s: float
    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    p_radps: float
    q_radps: float
    r_radps: float


@dataclass(frozen=True, slots=True)
class VelocityMessage:
    """Body velocity over ground from a down-looking navigation DVL locked on the seabed.

    Attributes
    ----------
    t_s : float
        Sample time on the vehicle's clock, s.
    velocity_b_mps : numpy.ndarray, shape (3,)
        Velocity over ground [u, v, w] in {b}, m/s.
    """

    t_s: float
    velocity_b_mps: np.ndarray  # (3,)


@dataclass(frozen=True, slots=True)
class PositionMessage:
    """Horizontal position from an acoustic positioning system (USBL).

    Attributes
    ----------
    t_s : float
        Fix time on the vehicle's clock, s.
    north_m, east_m : float
        Position of the vehicle in {n}, m.
    """

    t_s: float
    north_m: float
    east_m: float


@dataclass(frozen=True, slots=True)
class ThrusterStatusMessage:
    """ESC telemetry: which thrusters answer and spin.

    Attributes
    ----------
    t_s : float
        Sample time on the vehicle's clock, s.
    ok : numpy.ndarray of bool, shape (n_thrusters,)
        True where the thruster works, False where it failed; vehicle file order.
    """

    t_s: float
    ok: np.ndarray  # (n_thrusters,) bool


SensorMessage = (
    DvlMessage | DepthMessage | AttitudeMessage | VelocityMessage | PositionMessage | ThrusterStatusMessage
)


@dataclass(frozen=True, slots=True)
class CameraImage:
    """One frame of the inspection camera, as the camera driver delivers it.

    Not a brain input: the inspection payload (:mod:`netpen.inspection`) takes it, with the
    brain's navigation, and runs the hole detector on it.

    Attributes
    ----------
    t_s : float
        Exposure time on the vehicle's clock, s.
    image : numpy.ndarray of uint8, shape (height_px, width_px)
        The grayscale image.
    """

    t_s: float
    image: np.ndarray  # (H, W) uint8


PayloadMessage = CameraImage


@dataclass(frozen=True, slots=True)
class FindingAlert:
    """The inspection payload to the brain: "a finding worth a look" (the reaction).

    Vehicle-side knowledge only (the payload's detections and odometry). The brain applies it
    at its next tick (:meth:`netpen.brain.brain.Brain.handle`): with the mission's reaction on it
    stops along-net motion, closes in for a confirming look and resumes.

    Attributes
    ----------
    t_s : float
        When the payload raised it, s.
    finding : int
        The payload's id of the finding (the same in the verdict and the findings output).
    confidence : float
        The detector's best confidence for it so far, 0..1.
    azimuth_rad : float
        Net normal heading (toward the net) where it is, rad, NED: its azimuth on the net.
    depth_m : float
        Depth of its centre, m.
    ahead_m : float
        How far along the net it lies ahead of the camera's axis when raised, in the travel
        direction, m (negative: behind): the look brings the camera back to it.
    """

    t_s: float
    finding: int
    confidence: float
    azimuth_rad: float
    depth_m: float
    ahead_m: float = 0.0


@dataclass(frozen=True, slots=True)
class FindingVerdict:
    """The inspection payload to the brain: what the confirming look at a finding showed.

    Attributes
    ----------
    t_s : float
        When the payload decided, s.
    finding : int
        The payload's id of the finding (:class:`FindingAlert`).
    confirmed : bool
        Whether enough of the look's frames detected it.
    best_frame : int
        The look's frame with the most confident detection of it (-1: none).
    confidence : float
        That detection's confidence (NaN: none).
    seen : int
        The look's frames that detected it ...
    frames : int
        ... of this many.
    """

    t_s: float
    finding: int
    confirmed: bool
    best_frame: int
    confidence: float
    seen: int
    frames: int


FindingMessage = FindingAlert | FindingVerdict


@dataclass(frozen=True, slots=True)
class ThrusterCommand:
    """Normalised thruster commands, one per thruster.

    Attributes
    ----------
    t_s : float
        Command time on the vehicle's clock, s.
    normalized : numpy.ndarray, shape (n_thrusters,)
        n_i in [-1, 1] (fraction of full forward/reverse thrust), in the vehicle file's order.
    """

    t_s: float
    normalized: np.ndarray  # (n_thrusters,)
