"""ArduSub over MAVLink: netpen as a ground-control-station client of an ArduSub vehicle.

The client speaks MAVLink through pymavlink (``pymavlink.mavutil`` with the
``ardupilotmega`` dialect) and does four things:

* it is a GCS: a HEARTBEAT every second (``MAV_TYPE_GCS``) from **system id
  255**, because ArduSub only accepts MANUAL_CONTROL from ``SYSID_MYGCS``
  (default 255) and only counts heartbeats from that id for its GCS failsafe;
* it tracks the vehicle: the first autopilot whose heartbeat it sees (its
  sysid/compid), armed state (``MAV_MODE_FLAG_SAFETY_ARMED`` in ``base_mode``),
  flight mode (``custom_mode``, see :data:`ARDUSUB_MODES`) and the age of the
  last heartbeat;
* it turns telemetry into netpen sensor messages: ATTITUDE into
  :class:`netpen.messages.AttitudeMessage` and depth into
  :class:`netpen.messages.DepthMessage`;
* it commands: flight mode, arm/disarm (waiting for COMMAND_ACK) and the
  brain's body-force demand as MANUAL_CONTROL sticks (:meth:`ArduSubClient.send_body_force`).
* it reads the vehicle's settings as a ground station does: parameters by name
  (:meth:`ArduSubClient.read_parameters`, bounded retries), stream rates asked for
  (:meth:`ArduSubClient.set_message_interval`) and measured (:meth:`ArduSubClient.message_count`
  on the client's clock), and the pilot gain ArduSub reports (:attr:`ArduSubClient.pilot_gain`:
  NAMED_VALUE_FLOAT ``PilotGain``, and the ``#Gain is 75%`` STATUSTEXT a gain button sends at
  once, put on the nearest step of ``JS_GAIN_MIN``..``JS_GAIN_MAX``).

Connection
----------
BlueOS exposes a UDP "GCS server link" that *listens* on port 14550, so netpen
normally connects with ``udpout:<vehicle-ip>:14550`` (netpen sends first, the
server answers to the address it heard from). ``udpin:0.0.0.0:14550`` is the
other way round (netpen listens, for an autopilot or router configured to push
to netpen). Any pymavlink URL works (``tcp:``, serial devices). The default,
``udpout:127.0.0.1:14550``, is loopback: it reaches the simulated vehicle of
:mod:`netpen.devices.sim_ardusub` and never a real address.

Depth source
------------
Default ``depth_source="vfr_hud"``: depth = -VFR_HUD.alt. ArduSub fills
VFR_HUD.alt with its own altitude estimate (``get_alt_msl``: the estimator fed
by the depth sensor, with the surface pressure calibrated at boot and its water
density setting), so netpen uses the very depth that ArduSub's depth hold and
the pilot's display use, with no second calibration to keep in step.
``depth_source="scaled_pressure2"`` computes depth
from the external sensor's absolute pressure (SCALED_PRESSURE2.press_abs, hPa)
as ``(p - p_surface) / (rho g)``, with ``water_density_kgpm3`` and
``surface_pressure_hpa`` as parameters (:meth:`ArduSubClient.calibrate_surface_pressure`
takes the surface pressure from the current reading); use it when netpen's depth
must not depend on ArduSub's estimator or its origin altitude.

Stick mapping
-------------
MANUAL_CONTROL axes (ArduSub's pilot-input convention): ``x`` forward, ``y``
right (starboard), ``r`` clockwise yaw seen from above, each -1000..1000; ``z``
is throttle 0..1000 with 500 neutral and **z > 500 up**. In netpen's body frame
{b} (x forward, y starboard, z down) that is X -> x, Y -> y, N -> r with the same
sign, and Z (positive down) -> z = 500 - 500 s_Z.

ArduSub multiplies the sticks by its joystick gain (``JS_GAIN``, default 0.5;
the throttle additionally by ``JS_THR_GAIN``, default 1.0; ``joystick.cpp``: RC override
1500 +- 400 gain stick/1000 us) and MANUAL mode hands the normalised channels to the motor
mixer as one command per axis (:func:`stick_to_axis_command`, inverse
:func:`axis_command_to_stick`); the mixer sums them with the frame's motor factors, and the
PWM is linear in the motor command while a T200's thrust grows roughly with its square (as
netpen's thruster model ``f = k|n|n`` assumes). With the default gain 0.5 the commands reach
at most 0.5, a quarter of the authority: set ``js_gain`` to the vehicle's ``JS_GAIN`` (raise
it to 1.0 for autonomous work so full authority is reachable).

:func:`force_fraction_to_stick` maps a force fraction ``phi`` of the authority per axis to
the command ``c = sign(phi) sqrt(|phi|)`` (``c = phi`` for ``thrust_curve="linear"``), then
stick ``s = c / gain``. That is exact for one axis at a time, in the direction whose
authority is the normaliser; because ArduSub mixes the commands *before* each thruster's
nonlinearity, combined demands couple (two axes at ``c_x``, ``c_y`` run motors at
``c_x +- c_y``, so the sway force grows with ``c_x c_y``), and a weaker-direction normaliser
over-delivers the stronger direction by forward/reverse thrust. The exact inverse of the
whole path is :meth:`netpen.sil.mixer.ArduSubMixer.sticks_for`, what ``netpen live`` uses.
"Authority" is what ArduSub's mixer delivers at full stick on one axis:
:func:`ardusub_authority_n` computes it from the vehicle file and ArduSub's motor factors
(BlueROV2 Heavy: 127.6 N in X and Y, 160.8 N in Z, 30.2 N m in N), slightly more than
netpen's allocator authority (:func:`netpen.sil.mixer.vehicle_authority_n`), which also
balances the other moments.

Robustness
----------
Everything received is parsed defensively: pymavlink's robust parser turns
bad bytes into BAD_DATA messages, which are counted, as are messages whose
values are not finite; nothing received raises. Messages from a system other
than the tracked vehicle are counted and ignored, except MANUAL_CONTROL from
another GCS (visible when a router forwards it), which is reported as operator
input (:attr:`ArduSubClient.operator_input`).
"""

from __future__ import annotations

import contextlib
import math
import re
import threading
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from netpen.messages import AttitudeMessage, DepthMessage

__all__ = [
    "ARDUSUB_FRAME_FACTORS",
    "ARDUSUB_MODES",
    "DEFAULT_URL",
    "GCS_SYSTEM_ID",
    "ArduSubClient",
    "ClientStats",
    "CommandResult",
    "OperatorInput",
    "PilotGain",
    "StickInput",
    "VehicleStatus",
    "ardusub_authority_n",
    "axis_command_to_stick",
    "force_fraction_to_stick",
    "mode_name",
    "mode_number",
    "stick_to_axis_command",
    "stick_to_force_fraction",
]

# ArduSub flight modes by ``custom_mode`` (ArduSub/mode.h).
ARDUSUB_MODES: dict[str, int] = {
    "STABILIZE": 0,
    "ACRO": 1,
    "ALT_HOLD": 2,
    "AUTO": 3,
    "GUIDED": 4,
    "CIRCLE": 7,
    "SURFACE": 9,
    "POSHOLD": 16,
    "MANUAL": 19,
    "MOTOR_DETECT": 20,
    "SURFTRAK": 21,
}
_MODE_NAMES = {v: k for k, v in ARDUSUB_MODES.items()}

DEFAULT_URL = "udpout:127.0.0.1:14550"
GCS_SYSTEM_ID = 255  # ArduSub's SYSID_MYGCS default
# MAV_COMP_ID_ONBOARD_COMPUTER: distinct from QGroundControl's 190 so a router
# that learns routes per (sysid, compid) keeps netpen and a pilot's GCS apart.
DEFAULT_COMPONENT_ID = 191

# MAVLink enum values used here (common.xml); numbers rather than attribute
# look-ups so this module does not depend on which dialect module pymavlink has loaded.
MAV_TYPE_GCS = 6
MAV_TYPE_SUBMARINE = 12
MAV_AUTOPILOT_INVALID = 8
MAV_AUTOPILOT_ARDUPILOTMEGA = 3
MAV_MODE_FLAG_SAFETY_ARMED = 128
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = 1
MAV_STATE_ACTIVE = 4
MAV_CMD_DO_SET_MODE = 176
MAV_CMD_COMPONENT_ARM_DISARM = 400
MAVLINK_MSG_ID_SET_MODE = 11
MAV_RESULT_ACCEPTED = 0
MAV_CMD_SET_MESSAGE_INTERVAL = 511
PARAM_RETRY_S = 1.0  # devices' seconds between PARAM_REQUEST_READ retries (ArduPilot answers at once)
PARAM_ATTEMPTS = 3  # requests per parameter before it counts as not served
PARAM_MIN_REAL_WAIT_S = 0.2  # real floor of a retry's wait: a fast devices' clock must not outrun the reply
RATE_TIMES_KEPT = 2000  # receive times kept per message type for the rate measurement (bounded)
# ArduSub's STATUSTEXT on a gain button (joystick.cpp: handle_jsbutton_press): "#Gain is 75%", "#Gain: 50%"
_GAIN_TEXT = re.compile(r"^#Gain(?: is|:)\s*(\d+(?:\.\d+)?)%")

STANDARD_GRAVITY_MPS2 = 9.80665  # the value ArduPilot uses to turn pressure into depth
STICK_MAX = 1000
THROTTLE_NEUTRAL = 500


def mode_number(mode: int | str) -> int:
    """ArduSub ``custom_mode`` for a mode given by name (case-insensitive) or number.

    Parameters
    ----------
    mode : int or str
        Mode number, or a name of :data:`ARDUSUB_MODES` (``"ALT_HOLD"``).

    Returns
    -------
    int
        The ``custom_mode`` number.

    Raises
    ------
    ValueError
        For an unknown name.
    """
    if isinstance(mode, str):
        key = mode.strip().upper()
        if key not in ARDUSUB_MODES:
            raise ValueError(f"unknown ArduSub mode {mode!r} (known: {', '.join(ARDUSUB_MODES)})")
        return ARDUSUB_MODES[key]
    return int(mode)


def mode_name(custom_mode: int | None) -> str:
    """Name of an ArduSub ``custom_mode``.

    Parameters
    ----------
    custom_mode : int or None
        The heartbeat's ``custom_mode``.

    Returns
    -------
    str
        The mode's name, ``"MODE(n)"`` for an unknown number, ``"UNKNOWN"`` for None.
    """
    if custom_mode is None:
        return "UNKNOWN"
    return _MODE_NAMES.get(int(custom_mode), f"MODE({int(custom_mode)})")


# --------------------------------------------------------------------------- stick mapping


@dataclass(frozen=True, slots=True)
class StickInput:
    """One MANUAL_CONTROL stick set in ArduSub's convention.

    ``x`` forward, ``y`` right, ``r`` clockwise yaw (from above), each in
    -1000..1000; ``z`` throttle in 0..1000, 500 neutral, above 500 up.
    """

    x: int
    y: int
    z: int
    r: int


def _check_curve(thrust_curve: str) -> None:
    if thrust_curve not in ("linear", "quadratic"):
        raise ValueError(f"thrust_curve must be 'linear' or 'quadratic', not {thrust_curve!r}")


def _check_gain(name: str, gain: float) -> None:
    if not (0.0 < gain <= 1.0) or not math.isfinite(gain):
        raise ValueError(f"{name} must be in (0, 1], got {gain!r}")


def _axis_gains(js_gain: float, js_throttle_gain: float) -> np.ndarray:
    _check_gain("js_gain", js_gain)
    _check_gain("js_throttle_gain", js_throttle_gain)
    return np.array([js_gain, js_gain, js_gain * js_throttle_gain, js_gain])


def axis_command_to_stick(
    axis_command_xyzn, js_gain: float = 0.5, js_throttle_gain: float = 1.0
) -> StickInput:
    """MANUAL_CONTROL sticks for ArduSub's per-axis commands (what its mixer gets).

    ArduSub turns each stick into an RC override linear in the stick and scaled by its
    joystick gain (``joystick.cpp``: 1500 +- 400 ``JS_GAIN`` stick/1000 us), and MANUAL mode
    hands the normalised channels (-1..1) to the motor mixer as its forward, lateral,
    throttle and yaw inputs. This is the inverse of that, in netpen's {b} signs.

    Parameters
    ----------
    axis_command_xyzn : array_like, shape (4,)
        Mixer inputs [forward (X), lateral (Y, starboard), Z (down: minus ArduSub's
        throttle), yaw (N, clockwise)], each in [-1, 1]; non-finite entries count as 0.
    js_gain : float
        The vehicle's ``JS_GAIN`` (0, 1].
    js_throttle_gain : float
        The vehicle's ``JS_THR_GAIN`` (0, 1]: an extra scale on the throttle.

    Returns
    -------
    StickInput
        Integer sticks, clipped to their ranges (a command beyond what the gain
        allows saturates at full stick).
    """
    gains = _axis_gains(js_gain, js_throttle_gain)
    c = np.asarray(axis_command_xyzn, dtype=float).reshape(-1)
    if c.shape != (4,):
        raise ValueError(f"axis_command_xyzn must have 4 entries [X, Y, Z, N], got shape {c.shape}")
    stick = np.clip(np.where(np.isfinite(c), c, 0.0) / gains, -1.0, 1.0)
    x = int(round(STICK_MAX * stick[0]))
    y = int(round(STICK_MAX * stick[1]))
    # Z is positive down in {b}; ArduSub's throttle is up above 500.
    z = int(round(THROTTLE_NEUTRAL - THROTTLE_NEUTRAL * stick[2]))
    r = int(round(STICK_MAX * stick[3]))
    return StickInput(x=x, y=y, z=min(max(z, 0), 2 * THROTTLE_NEUTRAL), r=r)


def stick_to_axis_command(
    x: float, y: float, z: float, r: float, js_gain: float = 0.5, js_throttle_gain: float = 1.0
) -> np.ndarray:
    """ArduSub's per-axis mixer inputs for MANUAL_CONTROL sticks (clamped to their ranges first).

    Parameters
    ----------
    x, y : float
        Forward and lateral sticks, -1000..1000 (1000 = full forward / starboard).
    z : float
        Throttle stick, 0..1000 with 500 neutral (0 = full down).
    r : float
        Yaw stick, -1000..1000 (1000 = full clockwise).
    js_gain : float
        The vehicle's ``JS_GAIN`` (0, 1].
    js_throttle_gain : float
        The vehicle's ``JS_THR_GAIN`` (0, 1].

    Returns
    -------
    numpy.ndarray, shape (4,)
        [forward (X), lateral (Y), Z (down), yaw (N)] in [-1, 1], {b} signs.
    """
    gains = _axis_gains(js_gain, js_throttle_gain)
    sx = min(max(float(x), -STICK_MAX), STICK_MAX) / STICK_MAX
    sy = min(max(float(y), -STICK_MAX), STICK_MAX) / STICK_MAX
    sz = (THROTTLE_NEUTRAL - min(max(float(z), 0.0), 2 * THROTTLE_NEUTRAL)) / THROTTLE_NEUTRAL
    sr = min(max(float(r), -STICK_MAX), STICK_MAX) / STICK_MAX
    return np.array([sx, sy, sz, sr]) * gains


def force_fraction_to_stick(
    fraction_xyzn,
    js_gain: float = 0.5,
    js_throttle_gain: float = 1.0,
    thrust_curve: str = "quadratic",
) -> StickInput:
    """MANUAL_CONTROL sticks that make ArduSub deliver a body-force fraction on one axis.

    Exact for a demand on one axis at a time, as a fraction of the authority in *that
    axis's direction*; ArduSub mixes the axes linearly before each thruster's quadratic
    curve, so for mixed demands the axes couple (see the module docstring). The live
    runner uses :meth:`netpen.sil.mixer.ArduSubMixer.sticks_for`, the exact inverse.

    Parameters
    ----------
    fraction_xyzn : array_like, shape (4,)
        Demanded force per axis as a fraction of the vehicle's authority, in
        {b}: [X forward, Y starboard, Z down, N clockwise yaw]; clipped to [-1, 1].
        A non-finite entry is treated as 0 (neutral on that axis).
    js_gain : float
        The vehicle's ``JS_GAIN`` (0, 1]: ArduSub scales every stick by it.
    js_throttle_gain : float
        The vehicle's ``JS_THR_GAIN`` (0, 1]: an extra scale on the throttle (z).
    thrust_curve : {"quadratic", "linear"}
        How thrust follows the thruster command: ``"quadratic"`` (f ~ |c| c,
        netpen's thruster model) or ``"linear"``.

    Returns
    -------
    StickInput
        Integer sticks, clipped to their ranges (a demand beyond what the gain
        allows saturates at full stick).
    """
    _check_curve(thrust_curve)
    phi = np.asarray(fraction_xyzn, dtype=float).reshape(-1)
    if phi.shape != (4,):
        raise ValueError(f"fraction_xyzn must have 4 entries [X, Y, Z, N], got shape {phi.shape}")
    phi = np.clip(np.where(np.isfinite(phi), phi, 0.0), -1.0, 1.0)
    # Command (after ArduSub's gain) that delivers phi through the thrust curve.
    command = np.sign(phi) * np.sqrt(np.abs(phi)) if thrust_curve == "quadratic" else phi
    return axis_command_to_stick(command, js_gain, js_throttle_gain)


def stick_to_force_fraction(
    x: float,
    y: float,
    z: float,
    r: float,
    js_gain: float = 0.5,
    js_throttle_gain: float = 1.0,
    thrust_curve: str = "quadratic",
) -> np.ndarray:
    """Body-force fraction [X, Y, Z, N] ArduSub delivers for MANUAL_CONTROL sticks, one axis at a time.

    The inverse of :func:`force_fraction_to_stick` (up to the integer rounding of the sticks):
    the square (with sign) of :func:`stick_to_axis_command` for ``"quadratic"``. Sticks are
    clamped to their ranges first, as ArduSub does.

    Parameters
    ----------
    x, y : float
        Forward and lateral sticks, -1000..1000 (1000 = full forward / starboard).
    z : float
        Throttle stick, 0..1000 with 500 neutral (0 = full down).
    r : float
        Yaw stick, -1000..1000 (1000 = full clockwise).
    js_gain : float
        The vehicle's ``JS_GAIN`` (0, 1]: ArduSub scales every stick by it.
    js_throttle_gain : float
        The vehicle's ``JS_THR_GAIN`` (0, 1]: an extra scale on the throttle (z).
    thrust_curve : {"quadratic", "linear"}
        How thrust follows the thruster command: ``"quadratic"`` (f ~ abs(c) c, netpen's thruster
        model) or ``"linear"``.

    Returns
    -------
    numpy.ndarray, shape (4,)
        Fractions of authority in {b}: X forward, Y starboard, Z down, N clockwise.
    """
    _check_curve(thrust_curve)
    command = stick_to_axis_command(x, y, z, r, js_gain, js_throttle_gain)
    return np.abs(command) * command if thrust_curve == "quadratic" else command


# ArduSub's motor factors (libraries/AP_Motors/AP_Motors6DOF.cpp), one row per motor
# 1..n, columns (roll, pitch, yaw, throttle, forward, lateral); throttle is up-positive.
ARDUSUB_FRAME_FACTORS: dict[str, np.ndarray] = {
    "vectored": np.array(
        [
            [0, 0, 1, 0, -1, 1],
            [0, 0, -1, 0, -1, -1],
            [0, 0, -1, 0, 1, 1],
            [0, 0, 1, 0, 1, -1],
            [1, 0, 0, -1, 0, 0],
            [-1, 0, 0, -1, 0, 0],
        ],
        dtype=float,
    ),
    "vectored_6dof": np.array(
        [
            [0, 0, 1, 0, -1, 1],
            [0, 0, -1, 0, -1, -1],
            [0, 0, -1, 0, 1, 1],
            [0, 0, 1, 0, 1, -1],
            [1, -1, 0, -1, 0, 0],
            [-1, -1, 0, -1, 0, 0],
            [1, 1, 0, -1, 0, 0],
            [-1, 1, 0, -1, 0, 0],
        ],
        dtype=float,
    ),
}


def ardusub_authority_n(vehicle, frame: str = "vectored_6dof") -> np.ndarray:
    """What ArduSub's mixer delivers at full stick (gain 1) per axis [X, Y, Z, N], weaker direction.

    The normaliser that makes "full authority" mean what the vehicle really
    delivers in MANUAL mode: for each axis, every motor at its ArduSub factor
    times full command, thrust ``max_forward_n`` or ``max_reverse_n`` per sign,
    through the vehicle file's geometry. Requires the vehicle file's thrusters
    in ArduSub's motor order (as ``bluerov2.toml`` is).

    Parameters
    ----------
    vehicle : netpen.vehicle_config.VehicleConfig
    frame : {"vectored_6dof", "vectored"}
        ArduSub FRAME_CONFIG: BlueROV2 Heavy (8 thrusters) or standard (6).

    Returns
    -------
    numpy.ndarray, shape (4,)
        N, N, N, N m.
    """
    if frame not in ARDUSUB_FRAME_FACTORS:
        raise ValueError(f"frame must be one of {sorted(ARDUSUB_FRAME_FACTORS)}, not {frame!r}")
    factors = ARDUSUB_FRAME_FACTORS[frame]
    thr = vehicle.thrusters
    if thr.count != factors.shape[0]:
        raise ValueError(f"frame {frame!r} has {factors.shape[0]} motors, the vehicle {thr.count}")
    T = thr.configuration_matrix
    out = []
    # (factor column, wrench row, sign: ArduSub's throttle is up, netpen's Z down)
    for column, row in ((4, 0), (5, 1), (3, 2), (2, 5)):
        delivered = []
        for sign in (1.0, -1.0):
            command = sign * factors[:, column]
            thrust = np.where(command >= 0, thr.max_forward_n, thr.max_reverse_n) * command
            delivered.append(abs(float((T @ thrust)[row])))
        out.append(min(delivered))
    return np.array(out)


# --------------------------------------------------------------------------- state records


@dataclass(frozen=True, slots=True)
class VehicleStatus:
    """What the last vehicle heartbeat said. ``t_s`` on the client's clock."""

    system_id: int
    component_id: int
    mav_type: int
    autopilot: int
    base_mode: int
    custom_mode: int
    system_status: int
    t_s: float

    @property
    def armed(self) -> bool:
        """Whether the heartbeat's base mode has the safety-armed flag."""
        return bool(self.base_mode & MAV_MODE_FLAG_SAFETY_ARMED)

    @property
    def mode(self) -> str:
        """The heartbeat's flight mode name (:func:`mode_name`)."""
        return mode_name(self.custom_mode)


@dataclass(frozen=True, slots=True)
class OperatorInput:
    """A MANUAL_CONTROL seen from another GCS (an operator's joystick), client clock."""

    t_s: float
    system_id: int
    component_id: int
    target: int
    x: int
    y: int
    z: int
    r: int
    buttons: int


@dataclass(frozen=True, slots=True)
class CommandResult:
    """Outcome of a command: ``result`` is the COMMAND_ACK's MAV_RESULT, None on timeout."""

    command: int
    result: int | None
    elapsed_s: float

    @property
    def accepted(self) -> bool:
        """Whether the vehicle acknowledged with MAV_RESULT_ACCEPTED."""
        return self.result == MAV_RESULT_ACCEPTED

    @property
    def timed_out(self) -> bool:
        """Whether no COMMAND_ACK arrived in time."""
        return self.result is None


@dataclass(frozen=True, slots=True)
class PilotGain:
    """The vehicle's pilot (joystick) gain as last reported, client clock.

    ``source`` is ``"PilotGain"`` (NAMED_VALUE_FLOAT, exact, at the EXT_STAT rate) or
    ``"statustext"`` (ArduSub's ``#Gain is 75%`` on a gain button: sent at once, whole percent).
    ``serial`` counts the reports that changed the value.
    """

    gain: float
    source: str
    t_s: float
    serial: int


@dataclass
class ClientStats:
    """Counters of the link, for health reporting. All only ever increase."""

    received: int = 0
    malformed: int = 0  # BAD_DATA, unknown message ids, non-finite values, receive errors
    foreign_system: int = 0  # from a system other than the tracked vehicle (ignored)
    other_component: int = 0  # from the vehicle's system but another component (ignored)
    before_vehicle: int = 0  # telemetry before any vehicle heartbeat (ignored)
    operator_manual_control: int = 0  # MANUAL_CONTROL from another GCS (reported)
    callback_errors: int = 0
    heartbeats_sent: int = 0
    manual_control_sent: int = 0
    commands_sent: int = 0
    params_requested: int = 0
    other_gcs: set[tuple[int, int]] = field(default_factory=set)  # (sysid, compid) of GCS heartbeats heard


# --------------------------------------------------------------------------- the client


class ArduSubClient:
    """A GCS-side driver for one ArduSub vehicle.

    Parameters
    ----------
    url : str
        pymavlink connection string (see the module notes: ``udpout:HOST:14550``
        for BlueOS's GCS server link).
    source_system : int
        Our MAVLink system id; must equal the vehicle's ``SYSID_MYGCS`` (255)
        for MANUAL_CONTROL and the GCS failsafe to count us.
    source_component : int
        Our component id.
    vehicle_system_id : int or None
        Track only this vehicle; None takes the first autopilot heard.
    depth_source : {"vfr_hud", "scaled_pressure2"}
        Where depth comes from (see module notes).
    water_density_kgpm3 : float
        Density for pressure -> depth (``"scaled_pressure2"`` only); 1025 sea water.
    surface_pressure_hpa : float
        Absolute pressure at the surface, hPa (``"scaled_pressure2"`` only).
    js_gain, js_throttle_gain, thrust_curve
        The vehicle's joystick gains and thrust curve for the stick mapping
        (:func:`force_fraction_to_stick`).
    heartbeat_period_s : float
        GCS heartbeat period on ``clock`` (1 s).
    clock : callable
        Time source for stamps, heartbeat age and the heartbeat schedule,
        seconds; inject a simulation clock to run scaled in time.
    poll_s : float
        Longest real-time wait of the receive loop, s (bounds shutdown and
        heartbeat jitter).
    on_attitude, on_depth, on_operator_input : callable or None
        Called from the receive thread with each new message; exceptions are
        counted (``stats.callback_errors``), never propagated.
    start : bool
        Open the connection and start the receive/heartbeat thread now.
    """

    def __init__(
        self,
        url: str = DEFAULT_URL,
        *,
        source_system: int = GCS_SYSTEM_ID,
        source_component: int = DEFAULT_COMPONENT_ID,
        vehicle_system_id: int | None = None,
        depth_source: str = "vfr_hud",
        water_density_kgpm3: float = 1025.0,
        surface_pressure_hpa: float = 1013.25,
        js_gain: float = 0.5,
        js_throttle_gain: float = 1.0,
        thrust_curve: str = "quadratic",
        heartbeat_period_s: float = 1.0,
        clock: Callable[[], float] = time.monotonic,
        poll_s: float = 0.02,
        on_attitude: Callable[[AttitudeMessage], None] | None = None,
        on_depth: Callable[[DepthMessage], None] | None = None,
        on_operator_input: Callable[[OperatorInput], None] | None = None,
        start: bool = True,
    ):
        if depth_source not in ("vfr_hud", "scaled_pressure2"):
            raise ValueError(f"depth_source must be 'vfr_hud' or 'scaled_pressure2', not {depth_source!r}")
        if not water_density_kgpm3 > 0:
            raise ValueError("water_density_kgpm3 must be positive")
        if not heartbeat_period_s > 0 or not poll_s > 0:
            raise ValueError("heartbeat_period_s and poll_s must be positive")
        _check_gain("js_gain", js_gain)
        _check_gain("js_throttle_gain", js_throttle_gain)
        _check_curve(thrust_curve)
        self.url = url
        self.source_system = int(source_system)
        self.source_component = int(source_component)
        self.depth_source = depth_source
        self.water_density_kgpm3 = float(water_density_kgpm3)
        self.surface_pressure_hpa = float(surface_pressure_hpa)
        self.js_gain = float(js_gain)
        self.js_throttle_gain = float(js_throttle_gain)
        self.thrust_curve = thrust_curve
        self.heartbeat_period_s = float(heartbeat_period_s)
        self.clock = clock
        self.poll_s = float(poll_s)
        self.on_attitude = on_attitude
        self.on_depth = on_depth
        self.on_operator_input = on_operator_input
        self.stats = ClientStats()

        self._wanted_sysid = vehicle_system_id
        self._lock = threading.Lock()
        self._send_lock = threading.Lock()
        self._ack_cond = threading.Condition(self._lock)
        self._acks: dict[int, tuple[int, int]] = {}  # command -> (serial, result)
        self._ack_serial = 0
        self._vehicle: VehicleStatus | None = None
        self._vehicle_id: tuple[int, int] | None = None
        self._attitude: AttitudeMessage | None = None
        self._depth: DepthMessage | None = None
        self._pressure_hpa: float | None = None
        self._operator: OperatorInput | None = None
        self._messages: deque = deque(maxlen=1000)  # bounded: a stalled consumer loses the oldest
        self._last_sticks: StickInput | None = None
        self._params: dict[str, float] = {}  # PARAM_VALUE by name, as the vehicle last served it
        self._pilot_gain: PilotGain | None = None
        self._rx_times: dict[str, deque] = {}  # message type -> receive times on ``clock`` (bounded)
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._conn = None
        if start:
            self.start()

    # ------------------------------------------------------------------ lifecycle

    def start(self) -> None:
        """Open the MAVLink connection and start the receive/heartbeat thread (idempotent)."""
        if self._thread is not None:
            return
        from pymavlink import mavutil

        self._conn = mavutil.mavlink_connection(
            self.url,
            source_system=self.source_system,
            source_component=self.source_component,
            dialect="ardupilotmega",
            robust_parsing=True,
        )
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name="ardusub-client", daemon=True)
        self._thread.start()

    def close(self, timeout_s: float = 2.0) -> None:
        """Stop heartbeats and reception and close the connection (idempotent).

        Stopping sends nothing more: the vehicle's own failsafes (pilot input,
        GCS heartbeat) take over, which is the intended behaviour when netpen stops.

        Parameters
        ----------
        timeout_s : float
            Longest wait for the reception thread to stop, s.
        """
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout_s)
            self._thread = None
        if self._conn is not None:
            with contextlib.suppress(OSError):
                self._conn.close()
            self._conn = None

    def __enter__(self) -> ArduSubClient:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    @property
    def local_address(self) -> tuple[str, int] | None:
        """Our UDP socket's (host, port), when the connection is UDP and bound; else None."""
        port = getattr(self._conn, "port", None)
        try:
            return port.getsockname() if port is not None else None
        except OSError:
            return None

    # ------------------------------------------------------------------ state

    @property
    def vehicle(self) -> VehicleStatus | None:
        """The last heartbeat of the tracked vehicle, or None before the first."""
        with self._lock:
            return self._vehicle

    @property
    def connected(self) -> bool:
        """A vehicle heartbeat has been heard within 3 heartbeat periods."""
        return self.heartbeat_age_s <= 3.0 * self.heartbeat_period_s

    @property
    def heartbeat_age_s(self) -> float:
        """Time since the vehicle's last heartbeat on ``clock``, s (inf before the first)."""
        v = self.vehicle
        return math.inf if v is None else self.clock() - v.t_s

    @property
    def armed(self) -> bool:
        """Whether the last heartbeat said armed (False before the first one)."""
        v = self.vehicle
        return v is not None and v.armed

    @property
    def mode(self) -> str:
        """The vehicle's flight mode name ("UNKNOWN" before the first heartbeat)."""
        v = self.vehicle
        return mode_name(None if v is None else v.custom_mode)

    @property
    def latest_attitude(self) -> AttitudeMessage | None:
        """The last attitude received (:class:`AttitudeMessage`, on ``clock``), or None."""
        with self._lock:
            return self._attitude

    @property
    def latest_depth(self) -> DepthMessage | None:
        """The last depth received (:class:`DepthMessage`, on ``clock``), or None."""
        with self._lock:
            return self._depth

    @property
    def operator_input(self) -> OperatorInput | None:
        """The last MANUAL_CONTROL seen from another GCS, or None."""
        with self._lock:
            return self._operator

    def operator_active(self, within_s: float = 1.0) -> bool:
        """Whether another GCS sent MANUAL_CONTROL recently: an operator may be flying.

        Parameters
        ----------
        within_s : float
            How recent counts, s on the client's ``clock``.

        Returns
        -------
        bool
            True when operator input arrived within ``within_s``.
        """
        op = self.operator_input
        return op is not None and self.clock() - op.t_s <= within_s

    @property
    def last_sticks(self) -> StickInput | None:
        """The sticks of the last MANUAL_CONTROL we sent."""
        return self._last_sticks

    @property
    def parameters(self) -> dict[str, float]:
        """Every parameter the vehicle has served us (PARAM_VALUE), by name: a copy."""
        with self._lock:
            return dict(self._params)

    @property
    def pilot_gain(self) -> PilotGain | None:
        """The vehicle's pilot gain as last reported (:class:`PilotGain`), None before any report."""
        with self._lock:
            return self._pilot_gain

    def read_parameters(
        self,
        names: Sequence[str],
        attempts: int = PARAM_ATTEMPTS,
        retry_s: float = PARAM_RETRY_S,
        rate: float = 1.0,
    ) -> dict[str, float | None]:
        """Read parameters by name (PARAM_REQUEST_READ, ``param_index`` -1), with bounded retries.

        Every name not yet answered is asked again each ``retry_s`` of the devices' clock
        (``clock``), at most ``attempts`` times. A vehicle whose clock stands (a lock-step world
        before its brain attaches) is retried by real time instead, ``retry_s / rate`` real
        seconds (at least PARAM_MIN_REAL_WAIT_S), so the wait is bounded either way.

        Parameters
        ----------
        names : sequence of str
            Parameter names (at most 16 characters, ArduPilot's limit).
        attempts : int
            Requests per name, >= 1.
        retry_s : float
            Devices' seconds between requests.
        rate : float
            Speed of the devices' clock against real time (``netpen sil --rate``; 1 for hardware).

        Returns
        -------
        dict
            Value by name; None for a name the vehicle did not serve (an unknown name gets no
            answer from ArduPilot).
        """
        if attempts < 1 or not (retry_s > 0 and rate > 0):
            raise ValueError("attempts must be >= 1, retry_s and rate positive")
        wanted = [str(n) for n in names]
        for n in wanted:
            if not n or len(n) > 16:
                raise ValueError(f"parameter name {n!r}: 1 to 16 characters")
        sysid, compid = self._vehicle_id if self._vehicle_id else (1, 1)
        for _ in range(attempts):
            missing = [n for n in wanted if n not in self.parameters]
            if not missing:
                break
            for n in missing:
                self._send(lambda mav, n=n: mav.param_request_read_send(sysid, compid, n.encode("ascii"), -1))
                self.stats.params_requested += 1
            t_dev, t_real = self.clock(), time.monotonic()
            real_s = max(retry_s / rate, PARAM_MIN_REAL_WAIT_S)
            while self.clock() - t_dev < retry_s and time.monotonic() - t_real < real_s:
                if all(n in self.parameters for n in missing):
                    break
                time.sleep(0.005)
        got = self.parameters
        return {n: got.get(n) for n in wanted}

    def set_message_interval(self, message_id: int, rate_hz: float, timeout_s: float = 3.0) -> CommandResult:
        """Ask for a message at a rate (MAV_CMD_SET_MESSAGE_INTERVAL) and wait for the COMMAND_ACK.

        Parameters
        ----------
        message_id : int
            MAVLink message id (ATTITUDE 30, VFR_HUD 74, SCALED_PRESSURE2 137).
        rate_hz : float
            Wanted rate, Hz (positive).
        timeout_s : float
            Longest wait for the COMMAND_ACK, s (real time).

        Returns
        -------
        CommandResult
            ACCEPTED, or the vehicle's refusal (FAILED for a message it does not send),
            ``result=None`` on timeout.
        """
        if not (math.isfinite(rate_hz) and rate_hz > 0):
            raise ValueError(f"rate_hz must be positive, got {rate_hz!r}")
        interval_us = float(round(1e6 / rate_hz))
        command = MAV_CMD_SET_MESSAGE_INTERVAL
        return self.command_long(command, float(message_id), interval_us, timeout_s=timeout_s)

    def message_count(self, message_type: str, t_from_s: float = -math.inf, t_to_s: float = math.inf) -> int:
        """How many messages of a type came from the vehicle in [t_from_s, t_to_s) (client clock).

        Parameters
        ----------
        message_type : str
            MAVLink message name (``"ATTITUDE"``, ``"HEARTBEAT"``, ...).
        t_from_s, t_to_s : float
            The window on the client's ``clock``, s (the last RATE_TIMES_KEPT receive times are kept).

        Returns
        -------
        int
            The count.
        """
        with self._lock:
            times = list(self._rx_times.get(message_type, ()))
        return sum(1 for t in times if t_from_s <= t < t_to_s)

    def drain_messages(self) -> list:
        """Attitude and depth messages received since the last call, oldest first (at most 1000 kept).

        Returns
        -------
        list of AttitudeMessage or DepthMessage
            The messages, timestamped on the client's ``clock``.
        """
        with self._lock:
            out = list(self._messages)
            self._messages.clear()
        return out

    def calibrate_surface_pressure(self) -> float:
        """Take the current SCALED_PRESSURE2 reading as the surface pressure (vehicle at the surface).

        Returns
        -------
        float
            The new ``surface_pressure_hpa``, hPa.

        Raises
        ------
        RuntimeError
            Before any SCALED_PRESSURE2 reading.
        """
        with self._lock:
            p = self._pressure_hpa
        if p is None:
            raise RuntimeError("no SCALED_PRESSURE2 received yet")
        self.surface_pressure_hpa = p
        return p

    def wait_for_vehicle(self, timeout_s: float = 5.0) -> VehicleStatus | None:
        """Block (real time) until a vehicle heartbeat has been heard.

        Parameters
        ----------
        timeout_s : float
            Longest wait, s.

        Returns
        -------
        VehicleStatus or None
            The vehicle's status, None on timeout.
        """
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            v = self.vehicle
            if v is not None:
                return v
            time.sleep(0.01)
        return self.vehicle

    # ------------------------------------------------------------------ commands

    def send_manual_control(self, x: int, y: int, z: int, r: int, buttons: int = 0) -> StickInput:
        """Send raw MANUAL_CONTROL sticks (clamped to ArduSub's ranges) to the vehicle.

        Parameters
        ----------
        x, y, r : int
            Forward, lateral and yaw sticks, -1000..1000.
        z : int
            Throttle stick, 0..1000 with 500 neutral.
        buttons : int
            Button bit field.

        Returns
        -------
        StickInput
            The sticks as sent, after clamping.
        """
        sticks = StickInput(
            x=int(min(max(x, -STICK_MAX), STICK_MAX)),
            y=int(min(max(y, -STICK_MAX), STICK_MAX)),
            z=int(min(max(z, 0), 2 * THROTTLE_NEUTRAL)),
            r=int(min(max(r, -STICK_MAX), STICK_MAX)),
        )
        target = self._vehicle_id[0] if self._vehicle_id else 1
        self._send(
            lambda mav: mav.manual_control_send(target, sticks.x, sticks.y, sticks.z, sticks.r, int(buttons))
        )
        self.stats.manual_control_sent += 1
        self._last_sticks = sticks
        return sticks

    def send_body_force(self, tau_xyzn_n: Sequence[float], authority_n: Sequence[float]) -> StickInput:
        """Send the brain's force demand as MANUAL_CONTROL.

        Parameters
        ----------
        tau_xyzn_n : sequence of 4 floats
            Generalized force demand in {b}: [X (N), Y (N), Z (N, down), N (N m, clockwise)].
        authority_n : sequence of 4 floats
            The vehicle's thrust authority per axis in the same units, all
            positive: :func:`ardusub_authority_n` (what ArduSub's mixer delivers
            at full stick, the faithful choice) or
            :func:`netpen.sil.mixer.vehicle_authority_n` (netpen's allocator, which balances
            moments and so is a little lower).
            The per-axis mapping (:func:`force_fraction_to_stick`) is exact one axis at a
            time; for combined demands send the sticks of
            :meth:`netpen.sil.mixer.ArduSubMixer.sticks_for` with :meth:`send_manual_control`.

        Returns
        -------
        StickInput
            The sticks sent (see :func:`force_fraction_to_stick` for the mapping).
        """
        tau = np.asarray(tau_xyzn_n, dtype=float).reshape(-1)
        auth = np.asarray(authority_n, dtype=float).reshape(-1)
        if tau.shape != (4,) or auth.shape != (4,):
            raise ValueError("tau_xyzn_n and authority_n need 4 entries each [X, Y, Z, N]")
        if not np.all(np.isfinite(auth) & (auth > 0)):
            raise ValueError(f"authority_n must be positive and finite, got {auth}")
        sticks = force_fraction_to_stick(tau / auth, self.js_gain, self.js_throttle_gain, self.thrust_curve)
        return self.send_manual_control(sticks.x, sticks.y, sticks.z, sticks.r)

    def send_neutral(self) -> StickInput:
        """Send centred sticks (no force demand).

        Returns
        -------
        StickInput
            The neutral sticks sent.
        """
        return self.send_manual_control(0, 0, THROTTLE_NEUTRAL, 0)

    def arm(self, timeout_s: float = 3.0, force: bool = False) -> CommandResult:
        """Arm (COMMAND_LONG MAV_CMD_COMPONENT_ARM_DISARM, param1 1) and wait for COMMAND_ACK.

        Parameters
        ----------
        timeout_s : float
            Longest wait for the COMMAND_ACK, s (real time).
        force : bool
            Send ArduPilot's magic 21196 in param2 to override pre-arm checks.

        Returns
        -------
        CommandResult
            The COMMAND_ACK's MAV_RESULT (``result=None`` on timeout).
        """
        magic = 21196.0 if force else 0.0  # ArduPilot's "force" value for param2
        return self.command_long(MAV_CMD_COMPONENT_ARM_DISARM, 1.0, magic, timeout_s=timeout_s)

    def disarm(self, timeout_s: float = 3.0, force: bool = False) -> CommandResult:
        """Disarm (param1 0) and wait for COMMAND_ACK.

        Parameters
        ----------
        timeout_s : float
            Longest wait for the COMMAND_ACK, s (real time).
        force : bool
            Send ArduPilot's magic 21196 in param2 (disarm even when the vehicle refuses).

        Returns
        -------
        CommandResult
            The COMMAND_ACK's MAV_RESULT (``result=None`` on timeout).
        """
        magic = 21196.0 if force else 0.0
        return self.command_long(MAV_CMD_COMPONENT_ARM_DISARM, 0.0, magic, timeout_s=timeout_s)

    def set_mode(
        self, mode: int | str, timeout_s: float = 3.0, method: str = "command", confirm: bool = True
    ) -> CommandResult:
        """Change the flight mode and wait for COMMAND_ACK.

        Parameters
        ----------
        mode : int or str
            ``custom_mode`` number or name (:data:`ARDUSUB_MODES`).
        timeout_s : float
            Longest wait for the COMMAND_ACK, s (real time).
        method : {"command", "set_mode"}
            ``"command"``: COMMAND_LONG MAV_CMD_DO_SET_MODE (param1 CUSTOM_MODE_ENABLED, param2 the
            mode); ``"set_mode"``: the SET_MODE message (ArduPilot acknowledges it with COMMAND_ACK
            command 11).
        confirm : bool
            After an accepting ACK, also wait (within ``timeout_s``) for a heartbeat that shows the
            new mode; a heartbeat that does not is reported as ``result=None``.

        Returns
        -------
        CommandResult
            The COMMAND_ACK's MAV_RESULT (``result=None`` on timeout).
        """
        number = mode_number(mode)
        t0 = time.monotonic()
        if method == "command":
            flags = float(MAV_MODE_FLAG_CUSTOM_MODE_ENABLED)
            res = self.command_long(MAV_CMD_DO_SET_MODE, flags, float(number), timeout_s=timeout_s)
        elif method == "set_mode":
            target = self._vehicle_id[0] if self._vehicle_id else 1
            res = self._send_and_wait_ack(
                MAVLINK_MSG_ID_SET_MODE,
                lambda mav: mav.set_mode_send(target, MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, number),
                timeout_s,
            )
        else:
            raise ValueError(f"method must be 'command' or 'set_mode', not {method!r}")
        if not (confirm and res.accepted):
            return res
        deadline = t0 + timeout_s
        while time.monotonic() < deadline:
            v = self.vehicle
            if v is not None and v.custom_mode == number:
                return CommandResult(res.command, res.result, time.monotonic() - t0)
            time.sleep(0.01)
        return CommandResult(res.command, None, time.monotonic() - t0)

    def command_long(self, command: int, *params: float, timeout_s: float = 3.0) -> CommandResult:
        """Send COMMAND_LONG (up to 7 params) to the vehicle and wait for its COMMAND_ACK.

        Resent every 0.5 s (``confirmation`` counting the retransmissions, as MAVLink's command
        protocol asks) until an ACK arrives or ``timeout_s`` ends.

        Parameters
        ----------
        command : int
            MAV_CMD number.
        *params : float
            param1.. of the command (missing ones are 0).
        timeout_s : float
            Longest wait for the COMMAND_ACK, s (real time).

        Returns
        -------
        CommandResult
            The COMMAND_ACK's MAV_RESULT (``result=None`` on timeout).

        Raises
        ------
        ValueError
            For more than 7 params.
        """
        p = [float(v) for v in params] + [0.0] * (7 - len(params))
        if len(p) != 7:
            raise ValueError("COMMAND_LONG has at most 7 params")
        sysid, compid = self._vehicle_id if self._vehicle_id else (1, 1)
        confirmation = [0]

        def send(mav):
            mav.command_long_send(sysid, compid, int(command), confirmation[0] % 256, *p)
            confirmation[0] += 1

        return self._send_and_wait_ack(int(command), send, timeout_s, resend_s=0.5)

    # ------------------------------------------------------------------ internals

    def _send(self, fn) -> None:
        conn = self._conn
        if conn is None:
            raise RuntimeError("client is not started (or closed)")
        with self._send_lock:
            fn(conn.mav)

    def _send_and_wait_ack(self, command: int, send, timeout_s: float, resend_s: float | None = None):
        t0 = time.monotonic()
        with self._lock:
            serial_before = self._acks.get(command, (0, 0))[0]
        deadline = t0 + timeout_s
        next_send = t0
        while True:
            now = time.monotonic()
            if now >= next_send:
                self._send(send)
                self.stats.commands_sent += 1
                next_send = math.inf if resend_s is None else now + resend_s
            with self._ack_cond:
                serial, result = self._acks.get(command, (0, 0))
                if serial > serial_before:
                    return CommandResult(command, result, time.monotonic() - t0)
                wait = min(deadline, next_send) - time.monotonic()
                if time.monotonic() >= deadline:
                    return CommandResult(command, None, time.monotonic() - t0)
                self._ack_cond.wait(max(0.0, min(wait, 0.05)))

    def _send_heartbeat(self) -> None:
        try:
            self._send(
                lambda mav: mav.heartbeat_send(MAV_TYPE_GCS, MAV_AUTOPILOT_INVALID, 0, 0, MAV_STATE_ACTIVE)
            )
            self.stats.heartbeats_sent += 1
        except (OSError, RuntimeError):
            pass  # a closed or unreachable socket: the receive loop carries on

    def _run(self) -> None:
        next_heartbeat = self.clock()
        while not self._stop.is_set():
            now = self.clock()
            if now >= next_heartbeat:
                self._send_heartbeat()
                # Schedule from the previous slot, but never in a burst after a stall.
                next_heartbeat = max(next_heartbeat + self.heartbeat_period_s, now)
            conn = self._conn
            if conn is None:
                break
            try:
                msg = conn.recv_match(blocking=True, timeout=self.poll_s)
            except Exception:  # a parser or socket error must not end reception
                self.stats.malformed += 1
                time.sleep(self.poll_s)
                continue
            if msg is None:
                continue
            try:
                self.handle_message(msg)
            except Exception:  # a message with impossible content: count and go on
                self.stats.malformed += 1

    def handle_message(self, msg) -> None:
        """Take one parsed MAVLink message as if it had arrived on the link.

        The reception thread calls it for every message; :func:`netpen.live.replay` and the live
        runner's recorded-stream pipeline call it with messages they parsed from recorded bytes,
        so both go through the same checks (garbage, foreign systems, non-finite values).

        Parameters
        ----------
        msg : pymavlink.dialects.v20.ardupilotmega.MAVLink_message
            The message (``BAD_DATA`` and unknown ids are counted as malformed).
        """
        mtype = msg.get_type()
        self.stats.received += 1
        if mtype == "BAD_DATA" or mtype.startswith("UNKNOWN_"):
            # Unknown ids cannot have their checksum verified: treated as garbage.
            self.stats.malformed += 1
            return
        sysid, compid = msg.get_srcSystem(), msg.get_srcComponent()
        now = self.clock()
        if mtype == "MANUAL_CONTROL":
            # We never hear our own MANUAL_CONTROL, so any we do hear is another
            # GCS (an operator) whose traffic a router forwarded to us.
            self._record_operator(msg, sysid, compid, now)
            return
        if mtype == "HEARTBEAT":
            self._handle_heartbeat(msg, sysid, compid, now)
            if self._vehicle_id == (sysid, compid):
                self._note_time(mtype, now)
            return
        vid = self._vehicle_id
        if vid is None:
            self.stats.before_vehicle += 1
            return
        if sysid != vid[0]:
            self.stats.foreign_system += 1
            return
        if compid != vid[1]:
            self.stats.other_component += 1
            return
        self._note_time(mtype, now)
        if mtype == "PARAM_VALUE":
            value = float(msg.param_value)
            name = msg.param_id if isinstance(msg.param_id, str) else msg.param_id.decode("ascii", "replace")
            name = name.rstrip("\x00")
            if not (name and math.isfinite(value)):
                self.stats.malformed += 1
                return
            with self._lock:
                self._params[name] = value
        elif mtype == "NAMED_VALUE_FLOAT":
            name = msg.name if isinstance(msg.name, str) else msg.name.decode("ascii", "replace")
            if name.rstrip("\x00") == "PilotGain":
                value = float(msg.value)
                if not (math.isfinite(value) and 0.0 < value <= 1.0):
                    self.stats.malformed += 1
                    return
                self._set_pilot_gain(value, "PilotGain", now)
        elif mtype == "STATUSTEXT":
            text = msg.text if isinstance(msg.text, str) else msg.text.decode("ascii", "replace")
            m = _GAIN_TEXT.match(text.rstrip("\x00"))
            if m:
                percent = float(m.group(1))
                if 0.0 < percent <= 100.0:
                    self._set_pilot_gain(self._snap_gain(percent / 100.0), "statustext", now)
        elif mtype == "ATTITUDE":
            values = (msg.roll, msg.pitch, msg.yaw, msg.rollspeed, msg.pitchspeed, msg.yawspeed)
            if not all(math.isfinite(v) for v in values):
                self.stats.malformed += 1
                return
            att = AttitudeMessage(now, *(float(v) for v in values))
            with self._lock:
                self._attitude = att
                self._messages.append(att)
            self._callback(self.on_attitude, att)
        elif mtype == "VFR_HUD":
            if self.depth_source == "vfr_hud":
                if not math.isfinite(msg.alt):
                    self.stats.malformed += 1
                    return
                self._publish_depth(DepthMessage(now, -float(msg.alt)))
        elif mtype == "SCALED_PRESSURE2":
            p = float(msg.press_abs)
            if not (math.isfinite(p) and p > 0):
                self.stats.malformed += 1
                return
            with self._lock:
                self._pressure_hpa = p
            if self.depth_source == "scaled_pressure2":
                rho_g = self.water_density_kgpm3 * STANDARD_GRAVITY_MPS2
                depth = (p - self.surface_pressure_hpa) * 100.0 / rho_g  # hPa -> Pa
                self._publish_depth(DepthMessage(now, depth))
        elif mtype == "COMMAND_ACK":
            with self._ack_cond:
                self._ack_serial += 1
                self._acks[int(msg.command)] = (self._ack_serial, int(msg.result))
                self._ack_cond.notify_all()

    def _note_time(self, mtype: str, now: float) -> None:
        with self._lock:
            times = self._rx_times.get(mtype)
            if times is None:
                times = self._rx_times[mtype] = deque(maxlen=RATE_TIMES_KEPT)
            times.append(now)

    def _snap_gain(self, gain: float) -> float:
        """A STATUSTEXT gain (whole percent) put on ArduSub's exact value: the nearest step of
        JS_GAIN_MIN..JS_GAIN_MAX in JS_GAIN_STEPS (or the toggle's 0.5 and 1.0) within half a
        percent; the percent itself when the steps are not known or none is that close."""
        with self._lock:
            p = dict(self._params)
        candidates = [0.5, 1.0]
        lo, hi, steps = p.get("JS_GAIN_MIN"), p.get("JS_GAIN_MAX"), p.get("JS_GAIN_STEPS")
        if lo is not None and hi is not None and steps is not None and 2 <= int(steps) <= 10:
            lo, hi = min(max(lo, 0.1), 0.8), min(max(hi, lo), 1.0)  # as ArduSub clamps them
            n = int(steps)
            candidates += [lo + k * (hi - lo) / (n - 1) for k in range(n)]
        best = min(candidates, key=lambda c: abs(c - gain))
        return best if abs(best - gain) <= 0.005 else gain

    def _set_pilot_gain(self, gain: float, source: str, now: float) -> None:
        with self._lock:
            old = self._pilot_gain
            changed = old is None or abs(old.gain - gain) > 1e-6
            serial = (old.serial if old is not None else 0) + int(changed)
            self._pilot_gain = PilotGain(gain, source, now, serial)

    def _handle_heartbeat(self, msg, sysid: int, compid: int, now: float) -> None:
        if msg.type == MAV_TYPE_GCS:
            self.stats.other_gcs.add((sysid, compid))
            self.stats.foreign_system += 1
            return
        vid = self._vehicle_id
        if vid is None:
            is_autopilot = msg.autopilot != MAV_AUTOPILOT_INVALID
            if not is_autopilot or (self._wanted_sysid is not None and sysid != self._wanted_sysid):
                self.stats.foreign_system += 1
                return
            self._vehicle_id = vid = (sysid, compid)
        if (sysid, compid) != vid:
            if sysid == vid[0]:
                self.stats.other_component += 1
            else:
                self.stats.foreign_system += 1
            return
        status = VehicleStatus(
            system_id=sysid,
            component_id=compid,
            mav_type=int(msg.type),
            autopilot=int(msg.autopilot),
            base_mode=int(msg.base_mode),
            custom_mode=int(msg.custom_mode),
            system_status=int(msg.system_status),
            t_s=now,
        )
        with self._lock:
            self._vehicle = status

    def _record_operator(self, msg, sysid: int, compid: int, now: float) -> None:
        op = OperatorInput(
            t_s=now,
            system_id=sysid,
            component_id=compid,
            target=int(msg.target),
            x=int(msg.x),
            y=int(msg.y),
            z=int(msg.z),
            r=int(msg.r),
            buttons=int(msg.buttons),
        )
        with self._lock:
            self._operator = op
        self.stats.operator_manual_control += 1
        self._callback(self.on_operator_input, op)

    def _publish_depth(self, depth: DepthMessage) -> None:
        with self._lock:
            self._depth = depth
            self._messages.append(depth)
        self._callback(self.on_depth, depth)

    def _callback(self, fn, arg) -> None:
        if fn is None:
            return
        try:
            fn(arg)
        except Exception:  # a consumer's bug must not stop the link
            self.stats.callback_errors += 1
