"""The brain against devices given by URL (``netpen live``), and the replay of what they sent.

Devices
-------
``--dvl waterlinked+tcp://HOST:16171`` (Water Linked A50/A125 JSON,
:class:`~netpen.devices.waterlinked.JsonStreamParser`) or ``nortek+tcp://HOST:9002``
(Nortek DVL1000 DF21 binary, :class:`~netpen.devices.nortek.BinaryStreamDecoder`), read
through :class:`~netpen.devices.links.TcpClientLink` (reconnects with backoff); the vehicle
``mavlink+udpout://HOST:14550`` (also ``mavlink+udpin://`` and ``mavlink+tcp://``), an
ArduSub vehicle through :class:`~netpen.devices.ardusub.ArduSubClient`. Connections go to
those URLs only; the defaults are loopback. Every byte received goes through the drivers'
total parsers (pymavlink's robust parser and the client's checks for MAVLink); rejections
are counted in the summary; nothing received is evaluated. Bottom-track DVL reports reach the
brain as pings; a water-track report (A50 ``velocity_water``, DVL1000 water-track records) has
no ranges, so its velocity rides on the next ping (``water_velocity_d_mps``) if it is at most
``WATER_TRACK_MAX_AGE_S`` old, feeding the brain's water-relative velocity and current estimate.
It is never taken for bottom track. An A50 sends one or the other, as its ``range_mode`` says
(``wt``: water track only): a water-track-only stream gives the brain no pings at all, so its
DVL is lost (the DVL watchdog holds, then surfaces) rather than flown on the water's velocity;
the first water-track report after :data:`WATER_ONLY_NOTE_S` without bottom track is a
``dvl_water_track_only`` event saying so. The A50's ``position_local`` reports are counted
(``position_local``) and not used.

Clock
-----
The brain's time is the runner's own **scaled monotonic clock**,
``t_s = (time.monotonic() - t0) * rate``, and every message is stamped with its
*receive* time on that clock (the DVL chunk's receive time from the link, the MAVLink
datagram's receive time). Not the devices' timestamps: the A50's ``time_of_validity`` is
on the DVL's Unix clock, ATTITUDE's ``time_boot_ms`` on the autopilot's and the DVL1000's
on its own, and without a clock synchronisation they cannot be put on one axis with each
other or with the ticks; receive times can, at the cost of counting the transport latency
(milliseconds on a tether, times ``rate``) as measurement age. ``rate`` is the speed of
the other side's clock: ``netpen sil --rate 4`` runs simulated time four times faster, so
``netpen live --rate 4`` ticks every ``1 / (control_hz * rate)`` real seconds, which is
``1 / control_hz`` of simulated time (hardware: ``rate = 1``). The ArduSub client's
heartbeats and heartbeat ages run on the same clock.

**Lock-step** (``lockstep=``, ``netpen live --lockstep FILE`` against ``netpen sil
--lockstep FILE``; :mod:`netpen.devices.clock`): the brain's time is the world's simulated
time. Tick ``k`` is at ``t_first + k / control_hz`` (the world names ``t_first``, its next
control tick, when the brain attaches); the runner waits until the world has sent
everything up to the tick, reads the DVL socket dry and waits until the MAVLink reader has
handed over all the socket held, stamps all of it with the tick's time, steps the brain,
sends the command and heartbeat (every simulated second), and marks the tick served, which
lets the world run on to the next tick. Nothing depends on how the threads and processes
are scheduled, so a loaded machine gives the same run, only slower (``rate`` is then the
world's fastest pace); no tick is late or skipped. The recording's receive times are
simulated seconds (``meta.json``: ``clock`` "lockstep", ``t0_monotonic_s`` 0, ``rate`` 1), so
:func:`replay` re-flies it as any other. At the end (or if the brain's process dies) the
world runs free again.

Ticks and deadlines
-------------------
Tick ``k`` is due at ``t_start + k * period`` (real). Between ticks the runner reads the
DVL (bounded waits). At a tick it takes everything received since the previous tick, from
both devices, sorted by receive time, hands it to the brain and steps the brain at the
tick's time. A tick that finishes later than one period after its deadline is an
*overrun*; slots the runner could not start at all are *skipped* (counted as overruns
too). Both are in the log (``tick_late_s``, ``overrun``) and the summary.

Commands
--------
ArduSub allocates itself, so the runner sends a wrench [X, Y, Z, N] as MANUAL_CONTROL at
every tick: the wrench the brain's own allocation delivers on its vehicle model (its thruster
commands through ``f = k |n| n``, what the brain's anti-windup and speed governor believe went
out, with its saturation priorities already applied; not the controllers' raw demand
``tau_cmd_*``, which may exceed any authority), after the watchdogs (log ``cmd_*``). The sticks
come from :meth:`netpen.sil.mixer.ArduSubMixer.sticks_for` on the brain's vehicle: the exact
inverse of ArduSub's MANUAL path (stick times ``JS_GAIN``, the frame's linear motor mix, the
thrusters' quadratic curve with their forward and reverse thrust), so the steady wrench
ArduSub delivers is the wrench sent, combined axes included. ArduSub mixes the axis commands
linearly *before* the quadratic curve, so a per-axis mapping (``sqrt`` of each axis's force
fraction) is exact one axis at a time only: on the inspection's saturated tick (full reverse
surge, 5 % sway, 11 % heave) it delivered 80 % of the reverse surge and 3.3 times the sway
asked for through the Argus Mini. Where the wrench does not fit ArduSub's linear range (a
motor beyond full command, an axis beyond ``JS_GAIN``; the ``vectored`` frame's
forward/vertical decoupling) it is given up by priority: Z is served first, then the surge
force and the yaw moment together, then as much of the sway force (facing the net: the
along-net motion) as still fits. The log says what was delivered: ``ardusub_*`` (the mixer's
steady wrench for the sticks sent) and ``ardusub_share_x`` .. ``ardusub_share_n`` (the share
of each axis of ``cmd_*`` that fits, 1: all). The brain allocates inside ArduSub's mixer at
the gains in force (:meth:`~netpen.brain.actuation.ControlStage.use_mixer`, then
:meth:`~netpen.brain.actuation.ControlStage.set_js_gain` on every gain change), so its
anti-windup, speed governor and safety floor count on the thrust ArduSub delivers (at
``JS_GAIN`` 0.5 a quarter) and the sticks deliver all of the wrench it sends (a thruster-box
allocation held only 83-95 % of it at its saturation boundary, and at 0.5 far less).
``LiveOptions.authority_n`` (``--authority``) replaces this with the per-axis mapping
(:func:`~netpen.devices.ardusub.force_fraction_to_stick`, fractions of that authority) for a
vehicle whose ArduSub factors the model cannot invert. The gain is the vehicle's: after the
first heartbeat the runner reads ArduSub's parameters, asks for the streams and refuses unsafe
settings (:mod:`netpen.live.preflight`; ``LiveOptions.js_gain``, when given, must agree with the
vehicle's gain), and each pilot gain the vehicle reports in flight (a gain button: STATUSTEXT
``#Gain is 75%`` at once, NAMED_VALUE_FLOAT ``PilotGain``) maps the sticks from that tick on (a
``pilot_gain`` event; the log's ``js_gain``). 0.5 is ArduSub's default and ``netpen sil``'s
(then at most a quarter of the authority is reachable; set ``JS_GAIN_DEFAULT`` 1 on the vehicle,
``netpen sil --js-gain 1`` when rehearsing). The runner sets MANUAL mode and arms after those
checks, and disarms at the end if it armed.

Watchdogs (all on the brain's clock)
------------------------------------
* DVL silent or frozen (the device's last report again, its ping time and all: a DVL without
  a lock is alive) for more than
  ``hold_after_s`` (1 s): **hold**: the along-net (X, Y) demand is zeroed, the depth and
  heading demand (Z, N) stay the brain's; state ``hold``. The hold ends once
  ``resume_after_reports`` fresh reports came in a row (default 5: one second at the DVL's
  5 Hz, as long as the silence that starts a hold; fewer lets a DVL that delivers in bursts
  on a loaded machine start and stop the vehicle every second). Each hold that ends is a
  *flap*: ``watchdog_flaps`` in the log and the summary.
* the same for more than ``abort_after_s`` (5 s): **abort** (latched until the operator
  re-arms): the runner commands the surface (Z up at ``abort_up_fraction`` of the authority,
  nothing else); ``abort``.
* vehicle heartbeat older than ``heartbeat_timeout_s`` (3 s): logged, nothing is sent
  (the vehicle's own failsafes act); ``vehicle_lost``.
* MANUAL_CONTROL from another GCS within ``operator_within_s`` (1 s): the brain yields
  (nothing is sent) and says so; ``operator``.
* Ctrl-C (``KeyboardInterrupt``) or the ``stop`` event: neutral sticks, disarm if the
  runner armed, every file closed, ``summary.json`` written (``netpen live`` treats SIGTERM
  as Ctrl-C and exits 143, or 130 after Ctrl-C).
State changes are events (``events.jsonl``, the summary).

The current the vehicle holds
-----------------------------
The vehicle's holding capability is the current its astern thrust holds off the net
(:func:`netpen.operator_limits.holding_capability`, ``onto_net_mps``). :func:`run_live`
refuses a scenario whose current (or current step) is beyond it unless ``options.force``
(``netpen live --force``). During the run, the first time the brain's own water-current
estimate (bottom track minus water track, :mod:`netpen.brain.current_estimate`) has settled
beyond it, the run says so once (a ``current_beyond`` event). Before the task has followed the
net, and in autonomy, it also refuses to go to the net: it commands the brain to hold (the
operator's ``hold``, which keeps heading and depth where it is), and the operator decides:
``resume`` flies on, ``abort`` surfaces. With ``force``, or once the net is being followed, it
only says so: at the net holding does not help, and leaving it is the brain's (its safety
floor's escape, when ``[safety]`` is enabled) or the pilot's.

Operators and viewers
---------------------
Every run has an :class:`~netpen.live.operator_link.OperatorLink`: each tick publishes its
log row there, and the commands submitted since the previous tick (checked against the
scenario and the run's limits when they arrive, :mod:`netpen.operator_limits`) are applied
before the brain steps: brain commands
(:mod:`netpen.brain.operator`) go to :meth:`Brain.command`, ``arm``/``disarm`` to the
vehicle (in a worker thread: the acknowledgement wait must not stall the ticks). The
commands applied are in the log (``operator_command``) and ``ticks.jsonl`` (so
:func:`replay` applies them at the same ticks), and with the brain's own events
(mission and operator, typed) in ``events.jsonl``. ``viewers`` (the console, a
Foxglove feed) are attached to the link before the first tick and closed at the end.

* Manual sticks pass :func:`netpen.operator_limits.limit_manual` at the tick (it needs the
  brain's distance and depth of the previous tick): forward surge closer than the floor and
  heave down below the net's depth limit are cut (a ``manual_limited`` event), unless the
  command carries the operator's override (a ``manual_override`` event). The brain's own
  safety filter, when it has one, sits under this; this is the operator's check point.
* An abort (the watchdog's, or the operator's, which the brain latches) holds until an
  ``arm`` is applied: the runner clears its latch and starts the brain afresh (a ``rearmed``
  event), which holds once it has a heading and a depth; ``resume`` then flies the task. The
  link refuses ``resume`` meanwhile ("aborted: re-arm first").
* ``runner_state`` is the header's word: vehicle_lost, surfacing, aborted, disarmed,
  yielding, holding, manual, following, or else the mission phase.

Output folder
-------------
``log.parquet`` (``log.arrows`` while running): the simulation's columns
(:func:`netpen.sim.log.log_columns` of the brain's vehicle; the truth columns are NaN,
the ranges are the last DVL report's) followed by :data:`LIVE_COLUMNS`;
``dvl.raw.jsonl`` and ``mavlink.raw.jsonl``: every chunk/datagram as it arrived with its
monotonic receive time (:class:`~netpen.devices.links.RawRecorder`); ``ticks.jsonl``: per
tick its time, lateness and how many chunks of each stream it consumed; ``meta.json``
(the clock, ``"wall"`` or ``"lockstep"``, its origin and rate, options, the scenario);
``events.jsonl``; ``summary.json``.

Replay
------
:func:`replay` re-parses the recorded streams with the same parsers, hands each tick the
chunks that tick consumed live (``ticks.jsonl``), in the same order and with the same
receive times, and steps the brain at the recorded tick times; the watchdogs read the
same recorded state. With the same scenario the log is the live log, command for command;
with other gains it is the field trial re-flown by another brain (same inputs, no plant).
"""

from __future__ import annotations

import contextlib
import dataclasses
import fcntl
import json
import math
import termios
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

import numpy as np

from netpen.brain.current_estimate import NO_REPORT, current_report
from netpen.brain.operator import VEHICLE_COMMANDS, OperatorCommand
from netpen.brain.telemetry import TELEMETRY_KEYS, TELEMETRY_STRING_KEYS
from netpen.devices import nortek as nk
from netpen.devices import waterlinked as wl
from netpen.devices.ardusub import ArduSubClient, force_fraction_to_stick, stick_to_axis_command
from netpen.devices.clock import POLL_S, LockstepClock, LockstepTimeoutError
from netpen.devices.framing import RejectCounter
from netpen.devices.links import (
    BACKOFF_INITIAL_S,
    BACKOFF_MAX_S,
    Chunk,
    RawRecorder,
    SerialLink,
    TcpClientLink,
    read_recording,
)
from netpen.devices.mounting import nortek_dvl1000_forward, waterlinked_a50_forward
from netpen.live import preflight as pf
from netpen.live.operator_link import OperatorLink, Submitted
from netpen.messages import DvlMessage
from netpen.operator_limits import (
    NET_TASKS,
    SURFACE_MARGIN_M,
    beyond_capability_text,
    current_check,
    holding_capability,
    limit_manual,
    operator_limits,
    vehicle_file_label,
)
from netpen.scenario import Scenario, scenario_from_dict
from netpen.sil.mixer import AXIS_WRENCH_ROWS, ArduSubMixer
from netpen.sim.build import build_brain
from netpen.sim.log import RANGE_COLUMNS, RunLog, log_columns

__all__ = [
    "DEFAULT_DVL_URL",
    "DEFAULT_VEHICLE_URL",
    "LIVE_COLUMNS",
    "DeviceUrl",
    "LiveError",
    "LiveOptions",
    "parse_dvl_url",
    "parse_vehicle_url",
    "replay",
    "run_live",
]

DEFAULT_DVL_URL = "waterlinked+tcp://127.0.0.1:16171"
DEFAULT_VEHICLE_URL = "mavlink+udpout://127.0.0.1:14550"
WATER_TRACK_MAX_AGE_S = 1.0  # a water-track velocity older than this is not paired with a ping
WATER_ONLY_NOTE_S = 2.0  # water track this long without bottom track: the device is in water tracking
LOCKSTEP_WAIT_S = 30.0  # real seconds a lock-step brain waits for its world before it ends the run
LOCKSTEP_FENCE_S = 1.0  # real seconds to wait for the MAVLink reader to take what the world sent
MAX_DVL_READS = 1000  # bound on the reads that drain the DVL at a lock-step tick
DVL_KINDS = {"waterlinked": wl.JSON_PORT, "nortek": 9002}
VEHICLE_TRANSPORTS = ("udpout", "udpin", "tcp")
LIVE_COLUMNS = (
    "live_state",  # run | hold | abort | vehicle_lost | operator | waiting
    "command_sent",  # 1 when MANUAL_CONTROL went out at this tick
    "cmd_x_n",  # the wrench asked of ArduSub [X, Y, Z, N]: the brain's allocation, after the watchdogs
    "cmd_y_n",
    "cmd_z_n",
    "cmd_n_nm",
    "stick_x",
    "stick_y",
    "stick_z",
    "stick_r",
    "ardusub_x_n",  # what ArduSub's mixer delivers for the sticks sent [X, Y, Z, N] (steady state)
    "ardusub_y_n",
    "ardusub_z_n",
    "ardusub_n_nm",
    "ardusub_share_x",  # share of each axis of cmd_* inside ArduSub's linear range (1: all)
    "ardusub_share_y",
    "ardusub_share_z",
    "ardusub_share_n",
    "dvl_age_s",  # since the last DVL report that changed, brain clock
    "heartbeat_age_s",
    "wall_s",  # real seconds since the clock origin
    "tick_late_s",  # real lateness of the tick's start
    "overrun",
    "dvl_chunks",  # chunks consumed so far (cumulative)
    "mavlink_chunks",
    "dvl_reports",  # bottom-track reports parsed so far (cumulative; the console's DVL rate)
    "operator_command",  # the operator commands applied at this tick ("; "-separated, "" when none)
    "psi_est_rad",  # the heading the brain measured (AHRS; the truth columns are NaN live)
    "depth_est_m",  # the depth the brain measured
    "overruns",  # ticks that overran so far (cumulative)
    "runner_state",  # what the operator needs to know first: RUNNER_STATES, else the mission phase
    "abort_latched",  # 1 after an abort (the watchdog's or the operator's) until a re-arm
    "watchdog_flaps",  # DVL watchdog hold -> resume cycles so far (cumulative)
    "js_gain",  # the vehicle's pilot gain the sticks of this tick were mapped with
)
RUNNER_STATES = (  # the header's words, most urgent first; "following" and the phases otherwise
    "vehicle_lost",
    "surfacing",  # aborted, still below the surface margin
    "aborted",  # aborted and at the surface
    "disarmed",
    "yielding",  # another GCS drives
    "holding",
    "manual",
    "following",
)
FOLLOWING_PHASES = ("follow", "step_depth")
FILES = {
    "dvl": "dvl.raw.jsonl",
    "mavlink": "mavlink.raw.jsonl",
    "ticks": "ticks.jsonl",
    "meta": "meta.json",
    "events": "events.jsonl",
    "summary": "summary.json",
}


class LiveError(RuntimeError):
    """The live run could not start (no vehicle heartbeat, a refused arm)."""


@dataclass(frozen=True)
class DeviceUrl:
    """A parsed device URL ``kind+transport://host:port``.

    Attributes
    ----------
    kind : str
        ``"waterlinked"``, ``"nortek"`` or ``"mavlink"``.
    transport : str
        ``"tcp"`` for a DVL; ``"udpout"``, ``"udpin"`` or ``"tcp"`` for MAVLink.
    host : str
        Address (brackets of an IPv6 literal removed); for a serial DVL the device path or
        pyserial URL (``/dev/ttyUSB0``, ``socket://127.0.0.1:9002``).
    port : int
        Port (0 for a serial DVL).
    baud : int
        Serial baud rate.
    """

    kind: str
    transport: str
    host: str
    port: int
    baud: int = 115200  # serial only

    def pymavlink(self) -> str:
        """The pymavlink connection string ``transport:host:port``.

        Returns
        -------
        str
            E.g. ``"udpout:127.0.0.1:14550"``.
        """
        return f"{self.transport}:{self.host}:{self.port}"


def _split(url: str, what: str) -> tuple[str, str, str, int | None]:
    parts = urlsplit(url)
    if "+" not in parts.scheme:
        raise ValueError(f"{what}: {url!r} is not kind+transport://host:port")
    kind, transport = parts.scheme.split("+", 1)
    try:
        port = parts.port
    except ValueError as exc:
        raise ValueError(f"{what}: bad port in {url!r}") from exc
    if not parts.hostname:
        raise ValueError(f"{what}: no host in {url!r}")
    if parts.path not in ("", "/") or parts.query or parts.fragment:
        raise ValueError(f"{what}: {url!r} has a path or query; expected kind+transport://host:port")
    return kind, transport, parts.hostname, port


def parse_dvl_url(url: str) -> DeviceUrl:
    """Parse ``waterlinked+tcp://HOST[:16171]``, ``nortek+tcp://HOST[:9002]`` or a serial DVL,
    ``waterlinked+serial:/dev/ttyUSB0[?baud=115200]`` (the A50's ``wrz``/``wru`` protocol) or
    ``nortek+serial:DEVICE`` (DF21 binary records); DEVICE may be any pyserial URL.

    Parameters
    ----------
    url : str
        The DVL's URL.

    Returns
    -------
    DeviceUrl
        Its parts (the protocol's default port when none is given).

    Raises
    ------
    ValueError
        An unknown kind or transport, a missing host or a bad port.
    """
    head, sep, rest = url.partition("+serial:")
    if sep:  # KIND+serial:DEVICE[?baud=N]
        if head not in DVL_KINDS:
            raise ValueError(f"--dvl: kind {head!r} is not one of {', '.join(DVL_KINDS)}")
        device, _, query = rest.partition("?")
        device = device[2:] if device.startswith("///") else device  # serial:///dev/ttyUSB0
        baud = 115200
        if query:
            key, _, value = query.partition("=")
            if key != "baud" or not value.isdigit() or int(value) <= 0:
                raise ValueError(f"--dvl: {url!r}: the only option is ?baud=N")
            baud = int(value)
        if not device:
            raise ValueError(f"--dvl: no serial device in {url!r}")
        return DeviceUrl(head, "serial", device, 0, baud)
    kind, transport, host, port = _split(url, "--dvl")
    if kind not in DVL_KINDS:
        raise ValueError(f"--dvl: kind {kind!r} is not one of {', '.join(DVL_KINDS)}")
    if transport != "tcp":
        raise ValueError(f"--dvl: transport {transport!r} is not one of tcp, serial")
    return DeviceUrl(kind, transport, host, DVL_KINDS[kind] if port is None else port)


def parse_vehicle_url(url: str) -> DeviceUrl:
    """Parse ``mavlink+udpout://HOST[:14550]`` (or ``+udpin``, ``+tcp``).

    Parameters
    ----------
    url : str
        The vehicle's URL.

    Returns
    -------
    DeviceUrl
        Its parts (port 14550 when none is given).

    Raises
    ------
    ValueError
        Not ``mavlink``, an unknown transport, a missing host or a bad port.
    """
    kind, transport, host, port = _split(url, "--vehicle")
    if kind != "mavlink":
        raise ValueError(f"--vehicle: kind {kind!r} is not mavlink")
    if transport not in VEHICLE_TRANSPORTS:
        raise ValueError(f"--vehicle: transport {transport!r} is not one of {', '.join(VEHICLE_TRANSPORTS)}")
    return DeviceUrl(kind, transport, host, 14550 if port is None else port)


DEFAULT_JS_GAIN = 0.5  # ArduSub's JS_GAIN_DEFAULT: the pipeline's gain until the vehicle's is set
RESUME_AFTER_REPORTS = 5  # fresh DVL reports in a row that end a watchdog hold (1 s at 5 Hz)


@dataclass(frozen=True)
class LiveOptions:
    """The runner's settings (stored with the recording; replay uses them again).

    Attributes
    ----------
    js_gain : float or None
        The vehicle's pilot gain as the operator believes it: None (the default) takes the
        vehicle's own (PilotGain, else its boot gain from JS_GAIN_DEFAULT, :mod:`netpen.live.preflight`);
        a value must agree with the vehicle's or the run is refused. The recording stores the
        gain flown at the start.
    js_throttle_gain : float
        JS_THR_GAIN (read from the vehicle at the start; the recording stores it).
    authority_n : tuple of 4 float or None
        Full-stick authority [X N, Y N, Z N, N N m] for the per-axis stick mapping; None: the
        exact inverse of ArduSub's mixer for the brain's vehicle (and its authority).
    hold_after_s : float
        DVL silent or frozen this long (brain clock, s): hold.
    abort_after_s : float
        DVL silent or frozen this long: abort to the surface (latched).
    heartbeat_timeout_s : float
        Vehicle heartbeat older than this: stop commanding.
    operator_within_s : float
        Another GCS's MANUAL_CONTROL this recent: yield.
    abort_up_fraction : float
        Upward Z demand while aborting, fraction of the Z authority.
    arm : bool
        Set MANUAL and arm at the start (and disarm at the end).
    resume_after_reports : int
        After a hold, command again only once this many fresh DVL reports came in a row (a
        frozen repeat starts the count again). The default, :data:`RESUME_AFTER_REPORTS`, is
        one second of the DVL's 5 Hz: as long a good stretch as the silence (``hold_after_s``)
        that started the hold, so a DVL that delivers in bursts on a loaded machine holds
        once instead of holding and resuming every second.
    force : bool
        Fly in a current beyond the vehicle's holding capability: the scenario's is not refused,
        and the brain's estimate beyond it before the net is followed is said, not held
        (module notes).
    """

    js_gain: float | None = None
    js_throttle_gain: float = 1.0
    authority_n: tuple[float, float, float, float] | None = None
    hold_after_s: float = 1.0
    abort_after_s: float = 5.0
    heartbeat_timeout_s: float = 3.0
    operator_within_s: float = 1.0
    abort_up_fraction: float = 0.2
    arm: bool = True
    resume_after_reports: int = RESUME_AFTER_REPORTS
    force: bool = False

    def __post_init__(self) -> None:
        if self.js_gain is not None and not (0.0 < self.js_gain <= 1.0):
            raise ValueError(f"js_gain must be in (0, 1], got {self.js_gain}")
        if not (0.0 < self.js_throttle_gain <= 1.0):
            raise ValueError(f"js_throttle_gain must be in (0, 1], got {self.js_throttle_gain}")
        if self.authority_n is not None:
            a = tuple(float(v) for v in self.authority_n)
            if len(a) != 4 or not all(math.isfinite(v) and v > 0 for v in a):
                raise ValueError(f"authority_n must be 4 positive numbers, got {self.authority_n}")
            object.__setattr__(self, "authority_n", a)
        for name in ("hold_after_s", "abort_after_s", "heartbeat_timeout_s", "operator_within_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be positive, got {v}")
        if self.abort_after_s <= self.hold_after_s:
            raise ValueError("abort_after_s must be longer than hold_after_s")
        if not (0.0 <= self.abort_up_fraction <= 1.0):
            raise ValueError(f"abort_up_fraction must be in [0, 1], got {self.abort_up_fraction}")
        if not (isinstance(self.resume_after_reports, int) and self.resume_after_reports >= 1):
            raise ValueError(
                f"resume_after_reports must be a whole number >= 1, not {self.resume_after_reports}"
            )


def _rejections(counter: dict, ok_keys: tuple[str, ...]) -> dict[str, int]:
    return {k: int(v) for k, v in counter.items() if k not in ok_keys}


class _Pipeline:
    """Bytes -> messages -> brain -> watchdogs -> command; the same code for live and replay."""

    def __init__(
        self,
        scenario: Scenario,
        dvl_kind: str,
        t0_mono_s: float,
        rate: float,
        options: LiveOptions,
        on_event: Callable[[dict[str, Any]], None] | None = None,
        datagrams: bool = True,
        dvl_transport: str = "tcp",
    ):
        from pymavlink.dialects.v20 import ardupilotmega as mavlink2

        self.scenario, self.options = scenario, options
        self.t0, self.rate = float(t0_mono_s), float(rate)
        self.brain = build_brain(scenario)
        self.n_thrusters = self.brain.config.vehicle.thrusters.count
        vehicle = self.brain.config.vehicle
        # ArduSub's MANUAL mixing through the brain's vehicle: the exact inverse for the sticks
        # (unless an authority is given: then the per-axis mapping) and, either way, what they deliver.
        self.mixer = ArduSubMixer(vehicle)
        self.exact_mapping = options.authority_n is None
        self.authority_n = np.array(
            self.mixer.authority_n if self.exact_mapping else options.authority_n, float
        )
        if self.exact_mapping and not self.mixer.invertible:
            raise LiveError(
                f"the {self.mixer.source} ArduSub factors of this vehicle do not span its [X, Y, Z, N]: "
                "give --authority for the per-axis stick mapping"
            )
        beam_deg = float(scenario.dvl.beam_angle_deg)
        self.dvl_kind = dvl_kind
        if dvl_kind == "waterlinked":
            self.dvl_parser = wl.SerialStreamParser() if dvl_transport == "serial" else wl.JsonStreamParser()
            self.mounting = waterlinked_a50_forward(beam_angle_deg=beam_deg)
        else:
            self.dvl_parser = nk.BinaryStreamDecoder()
            self.mounting = nortek_dvl1000_forward(beam_angle_deg=beam_deg)
        self.dvl_counts = (
            RejectCounter()
        )  # bottom_track, water_track(_paired, _invalid), other_ignored, ...frozen_repeats
        # UDP: each datagram holds whole packets, so each gets a fresh parser (garbage in one
        # must not swallow the next); TCP is one byte stream with one parser.
        self._new_parser = lambda: _robust_parser(mavlink2)
        self.datagrams = datagrams
        self._mav = self._new_parser()
        self._now = 0.0
        # The client's own checks (vehicle tracking, finite values, depth source), fed by hand.
        # the gain the sticks are mapped with: the start's, then each change the vehicle reports
        self.js_gain = options.js_gain if options.js_gain is not None else DEFAULT_JS_GAIN
        self.js_throttle_gain = options.js_throttle_gain
        self._gain_serial = 0  # the decoder's PilotGain serial last taken
        self.decoder = ArduSubClient(clock=lambda: self._now, js_gain=self.js_gain, start=False)
        self.streams_wanted = pf.wanted_streams(scenario, self.decoder.depth_source)
        self._streams_judged = False
        self.mav_parse_errors = 0
        self.last_ranges = np.full(4, np.nan)
        self._water: tuple[float, np.ndarray] | None = None  # (t, velocity in {d}) of the last water track
        self._bottom_s: float | None = None  # brain time of the last bottom-track report
        self._water_only_noted = False  # said once per spell without bottom track
        self._last_dvl: tuple[np.ndarray, np.ndarray] | None = None
        self._last_change_s: float | None = None
        self._first_tick_s: float | None = None
        self._fresh_streak = 0  # fresh DVL reports in a row (a frozen repeat restarts it)
        self._holding = False  # the DVL watchdog's hold, with its resume hysteresis
        self.state = "waiting"
        self.aborted = False  # the watchdog's abort (latched until a re-arm)
        self.flaps = 0  # DVL watchdog holds that ended by resuming
        self.limits = operator_limits(scenario)  # the floor manual input keeps (operator_limits)
        self._nav = (math.nan, math.nan)  # the brain's distance and depth at the last tick, m
        self._manual_note = ("", False)  # (limit reason, override) last logged for manual input
        self._rearm_hold = False  # after a re-arm: hold once the fresh brain has a heading and depth
        # the current the vehicle holds off the net, against the brain's own estimate (module notes)
        self.capability = pilot_capability(vehicle, self.js_gain)
        if self.exact_mapping:  # the brain allocates inside ArduSub's mixer at the gains in force
            self.brain.control.use_mixer(self.mixer.kernel_params(self.js_gain, self.js_throttle_gain))
        self._vehicle_file = vehicle_file_label(scenario)
        self._watch_current = scenario.task in NET_TASKS
        self._followed = False  # the task has followed the net
        self.events: list[dict[str, Any]] = []
        self.on_event = on_event
        self.counts = {"hold": 0, "abort": 0, "vehicle_lost": 0, "operator": 0, "run": 0}
        self.commands_sent = 0
        self.dvl_chunks = 0
        self.mavlink_chunks = 0
        # the brain's own allocation per thruster (fractions): what it would command its vehicle
        # model; ArduSub allocates for itself, so this is a view of the demand, not what was flown
        self.demand_columns = tuple(f"thruster_demand_{i}" for i in range(1, self.n_thrusters + 1))
        self.columns = log_columns(self.n_thrusters) + LIVE_COLUMNS + self.demand_columns

    def brain_time(self, t_mono_s: float) -> float:
        return (t_mono_s - self.t0) * self.rate

    def set_gains(self, js_gain: float, js_throttle_gain: float) -> None:
        """The gains read from the vehicle at the start (before the first tick)."""
        self.js_gain, self.js_throttle_gain = float(js_gain), float(js_throttle_gain)
        self._gains_changed()

    def _gains_changed(self) -> None:
        """The capability and the brain's allocation (the mixer's range) at the gains in force."""
        self.capability = pilot_capability(self.brain.config.vehicle, self.js_gain)
        self.brain.control.set_js_gain(self.js_gain, self.js_throttle_gain)

    def _follow_gain(self, t_s: float) -> None:
        """Take a pilot gain the vehicle reported (a gain button): the sticks of this tick on."""
        g = self.decoder.pilot_gain
        if g is None or g.serial == self._gain_serial:
            return
        self._gain_serial = g.serial
        if abs(g.gain - self.js_gain) <= 1e-6:
            return
        old, self.js_gain = self.js_gain, g.gain
        self._gains_changed()
        self._note(
            t_s,
            "pilot_gain",
            f"the vehicle's pilot gain is {g.gain:g} (was {old:g}, from {g.source}): the sticks follow it",
            js_gain=g.gain,
            was=old,
            source=g.source,
        )

    def _judge_streams(self, t_s: float) -> None:
        """Once, STREAM_WINDOW_S after the first tick: the streams' rates over that window."""
        t0 = self._first_tick_s
        if self._streams_judged or t0 is None or t_s < t0 + pf.STREAM_WINDOW_S:
            return
        self._streams_judged = True
        names = ("HEARTBEAT", *self.streams_wanted)
        counts = {n: self.decoder.message_count(n, t0, t0 + pf.STREAM_WINDOW_S) for n in names}
        lines = pf.stream_rate_lines(counts, pf.STREAM_WINDOW_S, self.streams_wanted)
        bad = [ln for ln in lines if not ln.ok or ln.warning]
        rates = {n: counts[n] / pf.STREAM_WINDOW_S for n in names}
        detail = ", ".join(f"{n} {r:.1f} Hz" for n, r in rates.items())
        if bad:
            detail += "; " + "; ".join(f"{ln.item}: {ln.detail}" for ln in bad)
        self._note(t_s, "streams", detail, rates_hz=rates, ok=all(ln.ok and not ln.warning for ln in lines))

    # -- bytes in
    def _dvl_messages(self, t_mono_s: float, data: bytes) -> list[tuple[DvlMessage, float]]:
        """The bottom-track pings in ``data``, each with the device's own ping time (s, its
        clock): a device that repeats a message repeats that time too, one without a lock does not."""
        t = self.brain_time(t_mono_s)
        out = []
        for item in self.dvl_parser.feed(data):
            if self.dvl_kind == "waterlinked":
                if isinstance(item, wl.PositionLocalReport):  # the A50's dead reckoning: not used
                    self.dvl_counts.count("position_local")
                    continue
                if not isinstance(item, wl.VelocityReport):
                    self.dvl_counts.count("other_ignored")
                    continue
                msg = wl.dvl_message_from_velocity(item, self.mounting, t)
                water = item.type == "velocity_water"
                device_s = item.time_of_validity * 1e-6
            else:
                msg = nk.dvl_message_from_bottom_track(item, self.mounting, t)
                water = item.water_track
                device_s = item.ping_time_unix_s()
            if water:
                self._on_water_track(msg)
                self._water_only(t)
                continue
            self._bottom_s, self._water_only_noted = t, False
            self.dvl_counts.count("bottom_track")
            out.append((self._with_water_track(msg), device_s))
        return out

    def _on_water_track(self, msg: DvlMessage) -> None:
        """Keep a water-track report's velocity for the next bottom-track ping (it has no ranges)."""
        v = msg.water_velocity_d_mps
        if v is not None and np.all(np.isfinite(v)):
            self._water = (msg.t_s, np.asarray(v, float))
            self.dvl_counts.count("water_track")
        else:
            self.dvl_counts.count("water_track_invalid")

    def _water_only(self, t_s: float) -> None:
        """Say once when water track keeps coming without bottom track (an A50 in ``range_mode`` wt)."""
        if self._water_only_noted:
            return
        if self._bottom_s is None:
            self._bottom_s = t_s  # the spell starts with the first report seen
        if t_s - self._bottom_s >= WATER_ONLY_NOTE_S:
            self._water_only_noted = True
            self._note(
                t_s,
                "dvl_water_track_only",
                "the DVL sends water track only (an A50 with range_mode wt): no ranges and no velocity "
                "over the net, so the brain has no DVL; set range_mode auto for bottom track",
            )

    def _with_water_track(self, msg: DvlMessage) -> DvlMessage:
        """The ping with the latest water track attached, if it is younger than WATER_TRACK_MAX_AGE_S."""
        if self._water is None or msg.t_s - self._water[0] > WATER_TRACK_MAX_AGE_S:
            return msg
        self.dvl_counts.count("water_track_paired")
        return dataclasses.replace(msg, water_velocity_d_mps=self._water[1])

    def _mav_messages(self, t_mono_s: float, data: bytes) -> list:
        self._now = self.brain_time(t_mono_s)
        parser = self._new_parser() if self.datagrams else self._mav
        try:
            msgs = parser.parse_buffer(data) or []
        except Exception:  # pymavlink's robust parser should not raise; count if it does
            self.mav_parse_errors += 1
            return []
        for m in msgs:
            self.decoder.handle_message(m)  # counts BAD_DATA, foreign systems, non-finite values
        return self.decoder.drain_messages()

    def _note(self, t_s: float, event: str, detail: str = "", **extra: Any) -> None:
        ev = {"t_s": t_s, "event": event, "detail": detail, **extra}
        self.events.append(ev)
        if self.on_event is not None:
            self.on_event(ev)

    # -- one tick
    def tick(
        self,
        t_s: float,
        dvl_chunks: list[Chunk],
        mav_chunks: list[Chunk],
        commands: tuple[OperatorCommand, ...] = (),
        command_ids: tuple[int, ...] = (),
        overrides: tuple[bool, ...] = (),
    ) -> dict[str, Any]:
        """Consume the chunks, apply the operator's commands, step the brain at ``t_s``; the log
        row (without the timing columns; ``_vehicle_commands``: arm/disarm for the runner).
        ``overrides``: per command, the operator holds the manual override (no floor)."""
        if self._first_tick_s is None:
            self._first_tick_s = t_s
        if any(c.kind == "arm" for c in commands) and self.abort_latched:
            self._rearm(t_s)
        self.dvl_chunks += len(dvl_chunks)
        self.mavlink_chunks += len(mav_chunks)
        items: list[tuple[float, int, int, Any]] = []
        j = 0
        for t_mono, data in mav_chunks:
            for m in self._mav_messages(t_mono, data):
                items.append((m.t_s, 0, j, m))
                j += 1
        for t_mono, data in dvl_chunks:
            for m, device_s in self._dvl_messages(t_mono, data):
                items.append((m.t_s, 1, j, (m, device_s)))
                j += 1
        items.sort(key=lambda x: x[:3])
        brain = self.brain
        for _, rank, _, m in items:
            if rank == 1:
                # frozen: the device's last message again, its ping time and all (a DVL without a
                # lock, in open water or turned away from the net, is alive: its time moves on)
                m, device_s = m
                key = (np.array([device_s]), m.slant_range_m, m.velocity_d_mps)
                last = self._last_dvl
                if last is not None and all(
                    np.array_equal(a, b, equal_nan=True) for a, b in zip(key, last, strict=True)
                ):
                    self.dvl_counts.count("frozen_repeats")
                    self._fresh_streak = 0
                else:
                    self._last_change_s = m.t_s
                    self._fresh_streak += 1
                self._last_dvl = key
                self.last_ranges = np.where(m.beam_valid, m.slant_range_m, np.nan)
            brain.handle(m)
        self._follow_gain(t_s)
        self._judge_streams(t_s)
        if self._rearm_hold and brain.front.ready:
            brain.command(OperatorCommand("hold", None, "runner (re-armed)"))
            self._rearm_hold = False
        if self._watch_current:
            self._current_beyond(t_s)
        vehicle_commands = []
        for j, cmd in enumerate(commands):
            ids = {"id": command_ids[j]} if j < len(command_ids) else {}
            if cmd.kind == "manual":
                cmd = self._manual(t_s, cmd, j < len(overrides) and overrides[j])
            self._note(t_s, "operator", f"{cmd.describe()} from {cmd.source}: applied", kind=cmd.kind, **ids)
            if cmd.kind in VEHICLE_COMMANDS:
                vehicle_commands.append(cmd.kind)
            else:
                brain.command(cmd)
        out = brain.step(t_s)
        for ev in out.events:  # the mission's and the operator's, typed
            self._note(
                ev.t_s, "brain", ev.reason, code=ev.code.name, from_phase=ev.from_phase, to_phase=ev.to_phase
            )
        tel = out.telemetry
        self._followed = self._followed or str(tel.get("phase", "")) in FOLLOWING_PHASES
        att, depth = brain.front.attitude, brain.front.depth
        tau = self._allocated_wrench(out.command.normalized)
        o = self.options
        since = self._last_change_s if self._last_change_s is not None else self._first_tick_s
        dvl_age = t_s - since
        if not self.aborted and dvl_age > o.abort_after_s:
            self.aborted = True  # the state change below says so, once
        if dvl_age > o.hold_after_s:
            self._holding, self._fresh_streak = True, 0
        elif self._holding and self._fresh_streak >= o.resume_after_reports:
            self._holding = False
            self.flaps += 1
        if self._rearm_hold:  # a fresh brain without a heading and depth yet: no along-net motion
            tau = np.array([0.0, 0.0, 0.0, 0.0])
        if self.aborted:
            state = "abort"
            tau = np.array([0.0, 0.0, -o.abort_up_fraction * self.authority_n[2], 0.0])
        elif self._holding:
            state = "hold"
            tau = np.array([0.0, 0.0, tau[2], tau[3]])
        else:
            state = "run"
        hb = self.decoder.vehicle
        hb_age = t_s - hb.t_s if hb is not None else math.inf
        op = self.decoder.operator_input
        send = True
        if hb_age > o.heartbeat_timeout_s:
            state, send = "vehicle_lost", False
        elif op is not None and t_s - op.t_s <= o.operator_within_s:
            state, send = "operator", False
        if state != self.state:
            details = {
                "hold": f"DVL silent or frozen for {dvl_age:.2f} s: holding (no along-net motion)",
                "vehicle_lost": f"no vehicle heartbeat for {hb_age:.2f} s: not commanding",
                "operator": f"MANUAL_CONTROL from another GCS (sysid {op.system_id if op else 0}): yielding",
                "run": "commanding",
                "abort": f"DVL silent or frozen for {dvl_age:.2f} s: surfacing",
            }
            self._note(t_s, state, details.get(state, ""))
            if state in self.counts:
                self.counts[state] += 1
            self.state = state
        if self.exact_mapping:
            sol = self.mixer.sticks_for(tau, self.js_gain, self.js_throttle_gain)
            sticks, delivered, share = sol.sticks, sol.delivered_n, sol.share
        else:
            gains = (self.js_gain, self.js_throttle_gain)
            sticks = force_fraction_to_stick(tau / self.authority_n, *gains, "quadratic")
            delivered = self.mixer.wrench(
                stick_to_axis_command(sticks.x, sticks.y, sticks.z, sticks.r, *gains)
            )
            share = np.full(4, math.nan)  # the per-axis mapping does not keep to the linear range
        if send:
            self.commands_sent += 1
        row = {c: math.nan for c in log_columns(self.n_thrusters)}
        row["t_s"] = float(t_s)
        row.update(zip(RANGE_COLUMNS, (float(v) for v in self.last_ranges), strict=True))
        for name in TELEMETRY_KEYS:
            row[name] = float(tel.get(name, math.nan))
        for name in TELEMETRY_STRING_KEYS:
            row[name] = str(tel.get(name, "init" if name == "phase" else ""))
        row.update(
            {
                "live_state": state,
                "command_sent": 1.0 if send else 0.0,
                "cmd_x_n": float(tau[0]),
                "cmd_y_n": float(tau[1]),
                "cmd_z_n": float(tau[2]),
                "cmd_n_nm": float(tau[3]),
                "stick_x": float(sticks.x),
                "stick_y": float(sticks.y),
                "stick_z": float(sticks.z),
                "stick_r": float(sticks.r),
                "ardusub_x_n": float(delivered[0]),
                "ardusub_y_n": float(delivered[1]),
                "ardusub_z_n": float(delivered[2]),
                "ardusub_n_nm": float(delivered[3]),
                "ardusub_share_x": float(share[0]),
                "ardusub_share_y": float(share[1]),
                "ardusub_share_z": float(share[2]),
                "ardusub_share_n": float(share[3]),
                "dvl_age_s": float(dvl_age),
                "heartbeat_age_s": float(hb_age),
                "wall_s": math.nan,
                "tick_late_s": math.nan,
                "overrun": 0.0,
                "dvl_chunks": float(self.dvl_chunks),
                "mavlink_chunks": float(self.mavlink_chunks),
                "dvl_reports": float(self.dvl_counts.get("bottom_track", 0)),
                "operator_command": "; ".join(c.describe() for c in commands),
                "psi_est_rad": float(att.yaw_rad) if att is not None else math.nan,
                "depth_est_m": float(depth.depth_m) if depth is not None else math.nan,
                "overruns": math.nan,  # the runner's
                "runner_state": self._runner_state(state, str(row["phase"]), depth),
                "abort_latched": 1.0 if self.abort_latched else 0.0,
                "watchdog_flaps": float(self.flaps),
                "js_gain": float(self.js_gain),
            }
        )
        self._nav = (row.get("d_est_m", math.nan), row["depth_est_m"])
        row.update(zip(self.demand_columns, (float(v) for v in out.command.normalized), strict=True))
        row["_vehicle_commands"] = vehicle_commands
        row["_send"] = send
        row["_sticks"] = sticks
        row["_done"] = bool(out.done)
        return row

    @property
    def abort_latched(self) -> bool:
        """An abort (the watchdog's or the operator's) holds until the operator re-arms."""
        return self.aborted or self.brain.operator_mode == "abort"

    def _rearm(self, t_s: float) -> None:
        """Arm after an abort: the latch is cleared and the brain starts afresh (its abort only a
        new brain leaves), in hold once it has a heading and a depth; ``resume`` flies the task."""
        self.aborted = False
        self._holding, self._fresh_streak = False, 0
        self._last_change_s = t_s  # the DVL's silence is timed afresh from the re-arm
        self.brain.reset()
        self._rearm_hold = True
        self._note(t_s, "rearmed", "re-armed after the abort: a fresh brain holds; resume flies the task")

    def _current_beyond(self, t_s: float) -> None:
        """Once the brain's settled current estimate is beyond the vehicle: say so, once, and
        before the net is followed (in autonomy, without ``force``) hold (module notes)."""
        measured = _settled_current(self.brain.current)
        if measured is None or measured[0] <= self.capability.onto_net_mps:
            return
        self._watch_current = False
        speed, toward = measured
        what = f"measured current {speed:.2f} m/s (toward {toward:03.0f}, the brain's estimate)"
        line = beyond_capability_text(what, speed, self.capability, self._vehicle_file)
        if self._followed:
            then = "following the net already: " + (
                "the safety floor leaves it if it cannot hold it"
                if self.scenario.safety.enabled
                else "the safety floor is off (safety.enabled), the pilot takes it off"
            )
        elif self.options.force:
            then = "flying on (--force)"
        elif self.brain.operator_mode != "auto":
            then = f"the net not followed yet, the operator in {self.brain.operator_mode}"
        else:
            then = "holding before the net: resume flies on, abort surfaces"
            self.brain.command(OperatorCommand("hold", None, "runner (current beyond the vehicle)"))
        limit = self.capability.onto_net_mps
        self._note(
            t_s, "current_beyond", f"{line}; {then}", speed_mps=speed, toward_deg=toward, limit_mps=limit
        )

    def _manual(self, t_s: float, cmd: OperatorCommand, override: bool) -> OperatorCommand:
        """The sticks through the floor (:func:`netpen.operator_limits.limit_manual`), logged when
        they are cut or the operator overrides (once per change, not at the sticks' 10 Hz)."""
        distance_m, depth_m = self._nav
        sticks, reason = limit_manual(cmd.value, self.limits, distance_m, depth_m, override)
        note = (reason, bool(override) and any(v != 0.0 for v in cmd.value))
        if note != self._manual_note:
            self._manual_note = note
            if note[1]:
                self._note(t_s, "manual_override", f"manual override from {cmd.source}: the floor is off")
            elif reason:
                self._note(t_s, "manual_limited", f"manual from {cmd.source}: cut {reason}")
        return dataclasses.replace(cmd, value=sticks) if sticks != cmd.value else cmd

    def _runner_state(self, state: str, phase: str, depth) -> str:
        """The one word the console's header shows (:data:`RUNNER_STATES`, else the phase)."""
        mode = self.brain.operator_mode
        if state == "vehicle_lost":
            return "vehicle_lost"
        if self.abort_latched:
            at_surface = depth is not None and depth.depth_m <= SURFACE_MARGIN_M
            return "aborted" if at_surface or phase.endswith("_done") else "surfacing"
        if not self.decoder.armed:
            return "disarmed"
        if state == "operator":
            return "yielding"
        if state == "hold" or mode == "hold" or self._rearm_hold:
            return "holding"
        if mode == "manual":
            return "manual"
        return "following" if phase in FOLLOWING_PHASES else phase

    def _allocated_wrench(self, normalized: np.ndarray) -> np.ndarray:
        """[X, Y, Z, N] the brain's allocation delivers on its vehicle model: what it believes it commands."""
        n = np.asarray(normalized, float)
        # The brain's commands through its own thrust model (f = k |n| n on the same vehicle file).
        return self.mixer.delivered_wrench(np.where(np.isfinite(n), n, 0.0))[list(AXIS_WRENCH_ROWS)]

    def rejections(self) -> dict[str, Any]:
        dvl = _rejections(self.dvl_parser.counters, ("ok", "lines", "records"))
        st = self.decoder.stats
        return {"dvl": dvl, "mavlink_malformed": int(st.malformed) + self.mav_parse_errors}


def pilot_capability(vehicle, js_gain: float):
    """The current the vehicle holds flown through ArduSub's pilot path: each axis at most
    ``JS_GAIN`` of full stick (:class:`~netpen.sil.mixer.ArduSubMixer`, its linear mix and the
    thrusters' quadratic curve), so at the default 0.5 a quarter of the thrust.

    Parameters
    ----------
    vehicle : VehicleConfig
        The brain's vehicle.
    js_gain : float
        ArduSub's ``JS_GAIN``, (0, 1].

    Returns
    -------
    HoldingCapability
        As :func:`netpen.operator_limits.holding_capability`, with those forces.
    """
    mixer = ArduSubMixer(vehicle)

    def axis_force(_vehicle, axis: int, sign: float) -> float:
        command = np.zeros(4)
        command[axis] = sign * js_gain
        return abs(float(mixer.wrench(command)[axis]))

    return holding_capability(vehicle, axis_force)


def currents_beyond(scenario, js_gain: float) -> list[str]:
    """One line per current the scenario asks for beyond what the vehicle holds flown through
    ArduSub's pilot path at ``js_gain`` (:func:`pilot_capability`); empty when all are held.

    Parameters
    ----------
    scenario : Scenario
        The scenario.
    js_gain : float
        ArduSub's ``JS_GAIN``.

    Returns
    -------
    list of str
        The lines (:func:`netpen.operator_limits.current_check`), naming ``JS_GAIN`` below 1.
    """
    beyond = current_check(scenario, pilot_capability(scenario.brain_vehicle_config(), js_gain)).beyond
    note = f" through ArduSub's pilot path at JS_GAIN {js_gain:g}" if js_gain < 1.0 else ""
    return [line + note for line in beyond]


def _settled_current(estimate) -> tuple[float, float] | None:
    """The brain's averaged current once it has settled, as its first report would give it
    (:func:`~netpen.brain.current_estimate.current_report` on its state with nothing reported, so
    the settling rule is the brain's own): (speed m/s, toward deg), or None while it settles."""
    state = estimate.state._replace(reported_north_mps=math.nan, reported_east_mps=math.nan)
    _, kind, speed, toward, _ = current_report(estimate.params, state)
    return None if kind == NO_REPORT else (float(speed), float(toward))


def _robust_parser(mavlink2):
    parser = mavlink2.MAVLink(None)
    parser.robust_parsing = True
    return parser


def _log_row(row: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in row.items() if not k.startswith("_")}


class _RecordingClient(ArduSubClient):
    """:class:`ArduSubClient` whose connection hands every received datagram to ``on_bytes`` first.

    In lock-step the runner sends the heartbeats at its ticks (``thread_heartbeats`` False), so
    they go out at the same simulated times however the threads are scheduled, and
    :meth:`settle` waits until the reader has handed over everything the socket holds.
    """

    def __init__(self, *args, on_bytes: Callable[[bytes], None], **kwargs):
        self._on_bytes = on_bytes
        self._recv_lock = threading.Lock()
        self.thread_heartbeats = True
        super().__init__(*args, **kwargs)

    def _send_heartbeat(self) -> None:
        if not self.thread_heartbeats and threading.current_thread() is self._thread:
            return
        super()._send_heartbeat()

    def heartbeat_now(self) -> None:
        """Send a GCS heartbeat from the calling thread."""
        super()._send_heartbeat()

    def settle(self, timeout_s: float) -> bool:
        """Wait until the connection's socket is empty and the reader handed over all it read.

        Parameters
        ----------
        timeout_s : float
            Longest real wait, s.

        Returns
        -------
        bool
            False on timeout (the reader thread did not run).
        """
        sock = getattr(self._conn, "port", None)
        if sock is None or not hasattr(sock, "fileno"):
            return True
        deadline = time.monotonic() + timeout_s
        buf = bytearray(4)
        while True:
            with self._recv_lock:  # the reader's recv and hand-over happen under it, as one
                try:
                    fcntl.ioctl(sock.fileno(), termios.FIONREAD, buf)
                except (OSError, ValueError):
                    return True  # closed: nothing more will come
            if int.from_bytes(buf, "little") == 0:
                return True
            if time.monotonic() >= deadline:
                return False
            time.sleep(POLL_S)

    def _run(self) -> None:
        conn = self._conn
        if conn is not None:
            recv = conn.recv

            def recording_recv(*args, **kwargs):
                with self._recv_lock:  # pymavlink's sockets do not block: held for one recv only
                    data = recv(*args, **kwargs)
                    if data:
                        self._on_bytes(bytes(data) if not isinstance(data, str) else data.encode("latin-1"))
                return data

            conn.recv = recording_recv
        super()._run()


def _warm_up(scenario: Scenario) -> None:
    """Load the brain's compiled kernels before the clock starts: a throwaway brain flies
    one simulated second on the scenario's world, frozen at its start (the first real
    tick would otherwise spend a tenth of a second loading them, an overrun)."""
    from netpen.sim.build import build_world

    world = build_world(scenario)
    world.warm_up()
    brain = build_brain(scenario)
    dt = 1.0 / scenario.sim.control_hz
    for k in range(int(round(scenario.sim.control_hz)) + 1):
        t = k * dt
        brain.handle(world.sample_attitude(t))
        brain.handle(world.sample_depth(t))
        brain.handle(world.sample_dvl(t))
        brain.step(t)


def _scenario_dict(scenario: Scenario) -> dict:
    return scenario.model_dump(mode="json")


def _write_json(path: Path, obj: Any) -> None:
    path.write_text(json.dumps(obj, indent=2, default=str) + "\n")


def _preflight(
    client: ArduSubClient,
    scenario: Scenario,
    pipe: _Pipeline,
    options: LiveOptions,
    rate: float,
    measure: bool,
    say: Callable[[str], None],
    clock: Callable[[], float],
    summary: dict[str, Any],
) -> LiveOptions:
    """Read the vehicle's settings, ask for the streams (and on the wall clock measure them),
    refuse what makes autonomy unsafe (:mod:`netpen.live.preflight`); the options with the gains read."""
    settings = pf.read_settings(client, rate=rate)
    gain, gain_line = pf.gain_in_force(settings, options.js_gain)
    lines = [gain_line, *pf.parameter_lines(settings, client.source_system)]
    lines.append(pf.frame_line(settings, pipe.mixer, pipe.n_thrusters, not pipe.exact_mapping))
    wanted = pf.wanted_streams(scenario, client.depth_source)
    lines += pf.request_streams(client, wanted)
    if measure:  # lock-step: the world's clock stands until the first tick; the pipeline judges then
        lines += pf.measure_streams(client, wanted, rate=rate)
    for line in lines:
        say(f"preflight: {line.text()}")
    summary["preflight"] = [line.text() for line in lines]
    failed = [line for line in lines if not line.ok]
    hard = [line for line in failed if not line.forceable]
    why = "; ".join(f"{line.item} {line.value}: {line.detail}" for line in (hard or failed))
    if hard or (failed and not options.force):
        more = "" if hard else "; --force flies anyway"
        raise LiveError(f"refused before arming: {why}{more}")
    if failed:
        say(f"preflight: flying anyway (--force): {why}")
        pipe._note(clock(), "preflight_forced", f"flying anyway (--force): {why}")
    thr = min(max(settings.js_throttle_gain, 1e-6), 1.0)
    pipe.set_gains(gain, thr)
    source = settings.gain_source
    pipe._note(clock(), "preflight", f"the sticks are mapped at pilot gain {gain:g} ({source})", js_gain=gain)
    summary["js_gain"], summary["js_gain_source"] = gain, settings.gain_source
    beyond = currents_beyond(scenario, gain)
    if beyond and not options.force:
        raise ValueError(f"{'; '.join(beyond)}; netpen live --force (LiveOptions.force) flies it")
    return dataclasses.replace(options, js_gain=gain, js_throttle_gain=thr)


def run_live(
    scenario: Scenario,
    dvl_url: str = DEFAULT_DVL_URL,
    vehicle_url: str = DEFAULT_VEHICLE_URL,
    out_dir: str | Path = "runs/live",
    rate: float = 1.0,
    duration_s: float | None = None,
    *,
    options: LiveOptions | None = None,
    stop: threading.Event | None = None,
    vehicle_timeout_s: float = 10.0,
    say: Callable[[str], None] | None = None,
    warm_up: bool = True,
    viewers: Sequence[Any] = (),
    lockstep: str | Path | LockstepClock | None = None,
) -> dict[str, Any]:
    """Fly ``scenario``'s brain against the devices at ``dvl_url`` and ``vehicle_url`` (module notes).

    Parameters
    ----------
    scenario : Scenario
        The brain's settings (task, gains, vehicle model, DVL tilt, control rate).
    dvl_url : str
        ``waterlinked+tcp://HOST:PORT`` or ``nortek+tcp://HOST:PORT``.
    vehicle_url : str
        ``mavlink+udpout://HOST:PORT`` (``udpin``, ``tcp``).
    out_dir : str or pathlib.Path
        Output folder (log, recordings, ticks, meta, events, summary); created.
    rate : float
        Speed of the devices' clock against real time (``netpen sil --rate``; 1 for hardware).
    duration_s : float or None
        Stop after this much brain time from the first tick, s; None runs until ``stop``,
        Ctrl-C or the mission's end.
    options : LiveOptions, optional
        Gains, authority and watchdog limits (defaults: :class:`LiveOptions`).
    stop : threading.Event, optional
        Set it to end the run as Ctrl-C does.
    vehicle_timeout_s : float
        Longest real wait for the vehicle's first heartbeat, s.
    say : callable, optional
        Receives progress and event lines.
    warm_up : bool
        Load the brain's compiled kernels before the clock starts (a throwaway brain on the
        scenario's world), so the first ticks are not late.
    viewers : sequence
        Objects with ``attach(link)`` and ``close()`` (e.g. :class:`netpen.console.Console`):
        attached to the run's :class:`~netpen.live.operator_link.OperatorLink` before the
        first tick, closed at the end.
    lockstep : str, pathlib.Path or LockstepClock, optional
        Tick in lock-step with the world on this clock (its file: ``netpen sil --lockstep
        FILE``): the brain's time is simulated time and no tick is late or skipped (module
        notes). None: the scaled wall clock at ``rate``.

    Returns
    -------
    dict
        The summary (also ``summary.json``): ticks, overruns, skipped, overrun_fraction,
        max_tick_late_s, holds, aborted, vehicle_lost, operator_yields, commands_sent,
        rejections, armed_by_us, interrupted, events, ``preflight`` (the checklist's lines),
        ``js_gain`` and ``js_gain_source`` (the gain read at the start), ... (lock-step: ``clock`` "lockstep",
        ``lockstep_fence_timeouts``, and ``lockstep_world_stopped`` when the world stopped
        answering for ``LOCKSTEP_WAIT_S``).

    Raises
    ------
    ValueError
        A bad URL, rate or duration, a lock-step clock another brain is attached to, or a
        scenario current beyond the vehicle's holding capability without ``options.force``.
    LiveError
        No vehicle heartbeat within ``vehicle_timeout_s``, a pre-flight check failed (an unsafe
        setting without ``options.force``, or a gain that disagrees: :mod:`netpen.live.preflight`),
        or MANUAL/arm refused.
    LockstepTimeoutError
        The lock-step world did not answer the attach.
    """
    options = options or LiveOptions()
    dvl = parse_dvl_url(dvl_url)
    veh = parse_vehicle_url(vehicle_url)
    if not (math.isfinite(rate) and rate > 0):
        raise ValueError(f"rate must be positive, got {rate}")
    if duration_s is not None and not (math.isfinite(duration_s) and duration_s > 0):
        raise ValueError(f"duration_s must be positive, got {duration_s}")
    # before any file or device is opened, at the gain given or else the largest (a current beyond
    # the vehicle at full gain is beyond it at any); again at the gain read from the vehicle
    beyond = currents_beyond(scenario, options.js_gain if options.js_gain is not None else 1.0)
    if beyond and not options.force:
        raise ValueError(f"{'; '.join(beyond)}; netpen live --force (LiveOptions.force) flies it")
    say = say or (lambda _line: None)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    for name in ("dvl", "mavlink", "ticks", "events", "summary"):
        (out / FILES[name]).unlink(missing_ok=True)
    if warm_up:
        say("loading the brain's kernels")
        _warm_up(scenario)
    ls = _lockstep_clock(lockstep)
    t0 = time.monotonic()
    brain_now = [math.nan]  # lock-step: the tick being served (NaN before the first)

    def clock() -> float:
        if ls is None:
            return (time.monotonic() - t0) * rate
        t = brain_now[0]
        return ls.world_next_s if math.isnan(t) else t

    link = OperatorLink(scenario, clock)
    pipe = _Pipeline(
        scenario,
        dvl.kind,
        t0 if ls is None else 0.0,  # lock-step: the receive times are the devices' simulated seconds
        rate if ls is None else 1.0,
        options,
        on_event=lambda ev: link.event(**ev),
        datagrams=veh.transport != "tcp",
        dvl_transport=dvl.transport,
    )
    period_s = 1.0 / (scenario.sim.control_hz * rate)
    link.info = _viewer_info(scenario, pipe, rate, dvl_url, vehicle_url)
    _write_json(
        out / FILES["meta"],
        {
            "format": 1,
            "clock": "wall" if ls is None else "lockstep",
            "t0_monotonic_s": pipe.t0,
            "rate": pipe.rate,
            "devices_rate": rate,
            "dvl_url": dvl_url,
            "dvl_kind": dvl.kind,
            "dvl_transport": dvl.transport,
            "vehicle_url": vehicle_url,
            "control_hz": scenario.sim.control_hz,
            "authority_n": [float(v) for v in pipe.authority_n],
            "options": asdict(options),
            "scenario": _scenario_dict(scenario),
        },
    )
    rec_lock = threading.Lock()
    dvl_rec = RawRecorder(out / FILES["dvl"], source=dvl.kind)
    mav_rec = RawRecorder(out / FILES["mavlink"], source="mavlink")
    mav_pending: list[Chunk] = []

    def on_datagram(data: bytes) -> None:
        with rec_lock:  # file order == queue order: replay's counts index the file
            if ls is not None:  # stamped and recorded by the tick that takes it
                mav_pending.append((math.nan, data))
                return
            t = time.monotonic()
            mav_rec.record(t, data)
            mav_pending.append((t, data))

    log = RunLog(out)
    ticks_f = open(out / FILES["ticks"], "w", encoding="ascii")  # noqa: SIM115 - closed in finally
    events_f = open(out / FILES["events"], "w", encoding="ascii")  # noqa: SIM115
    if dvl.transport == "serial":
        dvl_link = SerialLink(dvl.host, dvl.baud)
    elif ls is not None:  # the reconnect backoff in simulated seconds, on the simulated clock
        dvl_link = TcpClientLink(dvl.host, dvl.port, clock=clock)
    else:  # the reconnect backoff on the devices' clock: a rehearsal at --rate 4 recovers as at rate 1
        dvl_link = TcpClientLink(
            dvl.host, dvl.port, backoff_initial_s=BACKOFF_INITIAL_S / rate, backoff_max_s=BACKOFF_MAX_S / rate
        )
    client = _RecordingClient(veh.pymavlink(), clock=clock, start=False, on_bytes=on_datagram)
    summary: dict[str, Any] = {
        "out_dir": str(out),
        "clock": "wall" if ls is None else "lockstep",
        "rate": rate,
        "dvl_url": dvl_url,
        "vehicle_url": vehicle_url,
    }
    armed_by_us = False
    interrupted = False
    n_ticks = overruns = skipped = fence_timeouts = 0
    max_late = 0.0
    events_written = 0
    dvl_pending: list[Chunk] = []
    wall_start = time.monotonic()
    vehicle_jobs: list[threading.Thread] = []
    first_tick_s: float | None = None

    def vehicle_command(kind: str) -> None:  # arm/disarm wait for an acknowledgement: not on the tick
        nonlocal armed_by_us
        res = client.arm() if kind == "arm" else client.disarm()
        armed_by_us = armed_by_us or (kind == "arm" and res.accepted)
        link.event(clock(), "vehicle", f"{kind}: {'accepted' if res.accepted else 'refused'} ({res.result})")

    def run_tick(t_s: float, now: float, deadline: float, dvl_chunks: list, mav_chunks: list) -> bool:
        """One tick at brain time ``t_s`` (real start ``now``, due at ``deadline``): True to end the run."""
        nonlocal n_ticks, overruns, max_late, events_written, first_tick_s
        if first_tick_s is None:
            first_tick_s = t_s
        late = now - deadline
        submitted = link.take()
        commands = tuple(sub.command for sub in submitted)
        row = pipe.tick(
            t_s,
            dvl_chunks,
            mav_chunks,
            commands,
            tuple(sub.id for sub in submitted),
            tuple(sub.override for sub in submitted),
        )
        link.runner_state(row["runner_state"], pipe.abort_latched)
        if row["_send"]:
            sticks = row["_sticks"]  # exactly the sticks logged
            client.send_manual_control(sticks.x, sticks.y, sticks.z, sticks.r)
        for kind in row["_vehicle_commands"]:
            job = threading.Thread(target=vehicle_command, args=(kind,), daemon=True)
            job.start()
            vehicle_jobs.append(job)
        overrun = ls is None and time.monotonic() > deadline + period_s
        overruns += int(overrun)
        max_late = max(max_late, late)
        row.update(
            {
                "wall_s": now - t0,
                "tick_late_s": late,
                "overrun": float(overrun),
                "overruns": float(overruns),
            }
        )
        log_row = _log_row(row)
        log.append(log_row)
        link.publish(log_row)
        tick = {
            "k": n_ticks,
            "t_s": t_s,
            "wall_s": now - t0,
            "late_s": late,
            "overrun": bool(overrun),
            "dvl_n": pipe.dvl_chunks,
            "mav_n": pipe.mavlink_chunks,
        }
        if commands:
            tick["ops"] = [_command_json(sub) for sub in submitted]
        ticks_f.write(json.dumps(tick) + "\n")
        ticks_f.flush()
        events_written = _write_events(link, events_written, events_f, say)
        n_ticks += 1
        if row["_done"]:
            say("mission done")
            return True
        return duration_s is not None and t_s - first_tick_s >= duration_s

    try:
        for viewer in viewers:
            viewer.attach(link)
        client.start()
        if client.wait_for_vehicle(vehicle_timeout_s) is None:
            raise LiveError(f"no vehicle heartbeat from {vehicle_url} within {vehicle_timeout_s} s")
        say(f"vehicle: sysid {client.vehicle.system_id}, {client.mode}")
        options = _preflight(client, scenario, pipe, options, rate, ls is None, say, clock, summary)
        meta = json.loads((out / FILES["meta"]).read_text())
        meta["options"] = asdict(options)  # the gains flown at the start: replay maps with them
        _write_json(out / FILES["meta"], meta)
        if options.arm:
            res = client.set_mode("MANUAL")
            if not res.accepted:
                raise LiveError(f"MANUAL mode refused or not acknowledged ({res.result})")
            client.send_neutral()
            res = client.arm()
            if not res.accepted:
                raise LiveError(f"arming refused or not acknowledged ({res.result})")
            armed_by_us = True
            say("armed in MANUAL")
        if ls is None:
            t_start = time.monotonic()
            deadline = t_start
            while True:
                if stop is not None and stop.is_set():
                    interrupted = True
                    break
                now = time.monotonic()
                if now < deadline:
                    for t, data in dvl_link.read(min(deadline - now, 0.05)):
                        dvl_rec.record(t, data)
                        dvl_pending.append((t, data))
                    continue
                with rec_lock:
                    mav_chunks = list(mav_pending)
                    mav_pending.clear()
                dvl_chunks, dvl_pending = dvl_pending, []
                end = run_tick((now - t0) * rate, now, deadline, dvl_chunks, mav_chunks)
                deadline += period_s
                behind = time.monotonic() - deadline
                if behind > period_s:  # slots that cannot be started any more: skipped
                    n_skip = int(behind // period_s)
                    skipped += n_skip
                    deadline += n_skip * period_s
                if end:
                    break
        else:
            tick_s = 1.0 / scenario.sim.control_hz  # simulated
            first = ls.attach(tick_s)
            client.thread_heartbeats = False  # from now on at the ticks, on the simulated clock
            say(f"lock-step: first tick at t = {first:.2f} s (simulated, {ls.path or 'in memory'})")
            next_heartbeat = -math.inf
            k = 0
            stopped = stop.is_set if stop is not None else None
            while True:
                if stop is not None and stop.is_set():
                    interrupted = True
                    break
                t_s = first + k * tick_s
                try:
                    if not ls.wait_world(t_s, LOCKSTEP_WAIT_S, stop=stopped):
                        interrupted = True
                        break
                except LockstepTimeoutError as exc:
                    say(f"lock-step: {exc}: ending the run")
                    summary["lockstep_world_stopped"] = True
                    break
                brain_now[0] = t_s
                now = time.monotonic()
                chunks: list[Chunk] = []
                for _ in range(MAX_DVL_READS):  # all the world sent up to t_s is in the socket
                    got = dvl_link.read(0.0)
                    if not got:
                        break
                    chunks += got
                dvl_chunks = [(t_s, data) for _, data in chunks]
                for t, data in dvl_chunks:
                    dvl_rec.record(t, data)
                fence_timeouts += int(not client.settle(LOCKSTEP_FENCE_S))
                with rec_lock:
                    mav_chunks = [(t_s, data) for _, data in mav_pending]
                    mav_pending.clear()
                    for t, data in mav_chunks:
                        mav_rec.record(t, data)
                if t_s >= next_heartbeat:
                    client.heartbeat_now()
                    next_heartbeat = max(next_heartbeat + client.heartbeat_period_s, t_s)
                end = run_tick(t_s, now, now, dvl_chunks, mav_chunks)
                ls.serve(t_s)
                k += 1
                if end:
                    break
    except KeyboardInterrupt:
        interrupted = True
        say("interrupted: neutral, disarming")
    finally:
        if ls is not None:
            ls.detach()  # the world runs free (and its failsafes act) from here
        with contextlib.suppress(Exception):
            if client._conn is not None:
                for _ in range(3):
                    client.send_neutral()
        if armed_by_us:
            with contextlib.suppress(Exception):
                res = client.disarm()
                summary["disarm_accepted"] = res.accepted
        client.close()
        dvl_link.close()
        for viewer in viewers:
            with contextlib.suppress(Exception):
                viewer.close()
        with rec_lock:
            mav_rec.close()
        dvl_rec.close()
        ticks_f.close()
        for job in vehicle_jobs:
            job.join(timeout=5.0)
        _write_events(link, events_written, events_f, say)
        events_f.close()
        log.close()
        # the ticks flown are the log's rows (a signal between a tick's row and its count is no
        # tick lost or gained)
        summary.update(_summary(pipe, log.rows, overruns, skipped, max_late))
        summary.update(
            {
                "armed_by_us": armed_by_us,
                "interrupted": interrupted,
                "wall_time_s": time.monotonic() - wall_start,
                "dvl_link": dict(dvl_link.counters),
                "operator_rejected": link.rejected,
                "vehicle_client": {
                    "received": client.stats.received,
                    "malformed": client.stats.malformed,
                    "manual_control_sent": client.stats.manual_control_sent,
                    "heartbeats_sent": client.stats.heartbeats_sent,
                },
            }
        )
        if ls is not None:
            summary["lockstep_fence_timeouts"] = fence_timeouts
            if isinstance(lockstep, str | Path):
                ls.close()
        _write_json(out / FILES["summary"], summary)
    return summary


def _lockstep_clock(lockstep: str | Path | LockstepClock | None) -> LockstepClock | None:
    """The lock-step clock given as a file (``netpen sil --lockstep FILE``) or an object; None: wall."""
    if lockstep is None or isinstance(lockstep, LockstepClock):
        return lockstep
    return LockstepClock.open(lockstep)


def _command_json(sub: Submitted) -> list:
    cmd = sub.command
    value = list(cmd.value) if isinstance(cmd.value, tuple) else cmd.value
    return [cmd.kind, value, cmd.source, sub.id] + ([True] if sub.override else [])


def _command_from_json(item: list) -> tuple[OperatorCommand, int, bool]:
    kind, value, source, command_id, *override = item
    cmd = OperatorCommand(kind, tuple(value) if isinstance(value, list) else value, source)
    return cmd, int(command_id), bool(override and override[0])


def _write_events(link: OperatorLink, written: int, events_f, say: Callable[[str], None]) -> int:
    """Append the link's new events to events.jsonl (flushed) and say them; the new count."""
    total, new = link.events_since(written)
    for ev in new:
        events_f.write(json.dumps(ev) + "\n")
        say(f"t {ev['t_s']:8.2f} s  {ev['event']}: {ev['detail']}")
    events_f.flush()
    return total


def _viewer_info(scenario: Scenario, pipe: _Pipeline, rate: float, dvl_url: str, vehicle_url: str) -> dict:
    """What a viewer needs once: the scenario, the beams and thrusters, the log's columns."""
    brain = pipe.brain
    geometry = brain.config.dvl
    return {
        "name": scenario.name,
        "task": scenario.task,
        "rate": rate,
        "control_hz": scenario.sim.control_hz,
        "dvl_url": dvl_url,
        "vehicle_url": vehicle_url,
        "n_thrusters": pipe.n_thrusters,
        "authority_n": [float(v) for v in pipe.authority_n],
        "beam_unit_vectors_d": [
            [float(x) for x in r] for r in geometry.unit_beams_d()
        ],  # {d} is aligned with {b}
        "p_dvl_b_m": [float(x) for x in geometry.p_dvl_b_m],
        "guidance": scenario.guidance.model_dump(),
        "columns": list(pipe.columns),
        "scenario": _scenario_dict(scenario),
    }


def _summary(pipe: _Pipeline, n_ticks: int, overruns: int, skipped: int, max_late: float) -> dict[str, Any]:
    slots = n_ticks + skipped
    return {
        "ticks": n_ticks,
        "overruns": overruns,
        "skipped": skipped,
        "overrun_fraction": (overruns + skipped) / slots if slots else 0.0,
        "max_tick_late_s": max_late,
        "holds": pipe.counts["hold"],
        "aborted": pipe.aborted,
        "abort_latched": pipe.abort_latched,
        "watchdog_flaps": pipe.flaps,
        "vehicle_lost": pipe.counts["vehicle_lost"],
        "operator_yields": pipe.counts["operator"],
        "commands_sent": pipe.commands_sent,
        "dvl_reports": dict(pipe.dvl_counts),
        "rejections": pipe.rejections(),
        "events": list(pipe.events),
    }


def _read_jsonl(path: Path) -> list[dict]:
    out = []
    with open(path, encoding="ascii", errors="replace") as f:
        for line in f:
            try:
                obj = json.loads(line)
            except ValueError:
                continue  # a truncated last line of a killed run
            if isinstance(obj, dict):
                out.append(obj)
    return out


def replay(
    recording_dir: str | Path, scenario: Scenario | None = None, out_dir: str | Path | None = None
) -> dict[str, Any]:
    """Fly a :func:`run_live` recording through a brain again, as fast as possible (module notes).

    Parameters
    ----------
    recording_dir : str or pathlib.Path
        A live run's output folder.
    scenario : Scenario, optional
        The brain to fly (other gains re-fly the trial); None: the scenario of the recording.
    out_dir : str or pathlib.Path, optional
        Where the replay's log, events and summary go; None: ``<recording_dir>/replay``.
        Must not be the recording's folder.

    Returns
    -------
    dict
        The summary (as :func:`run_live`'s, with the recorded tick timing; also ``summary.json``).

    Raises
    ------
    FileNotFoundError
        The folder has no ``meta.json`` or ``ticks.jsonl``.
    ValueError
        ``out_dir`` is the recording's folder, or ``meta.json`` is not a live recording.
    """
    rec = Path(recording_dir)
    out = Path(out_dir) if out_dir is not None else rec / "replay"
    if out.resolve() == rec.resolve():
        raise ValueError("replay out_dir must not be the recording's folder (it would overwrite its log)")
    meta = json.loads((rec / FILES["meta"]).read_text())
    if not isinstance(meta, dict) or meta.get("format") != 1:
        raise ValueError(f"{rec / FILES['meta']}: not a netpen live recording")
    if scenario is None:
        scenario = scenario_from_dict(meta["scenario"], source=str(rec / FILES["meta"]))
    opts = dict(meta["options"])
    # a recording from before the option resumed at the first fresh report: replay it so
    opts.setdefault("resume_after_reports", 1)
    opts.setdefault("force", True)  # a recording without the option never held for the current
    if opts.get("authority_n") is not None:
        opts["authority_n"] = tuple(opts["authority_n"])
    options = LiveOptions(**opts)
    ticks = _read_jsonl(rec / FILES["ticks"])
    bad = RejectCounter()
    dvl_chunks = list(read_recording(rec / FILES["dvl"], bad)) if (rec / FILES["dvl"]).is_file() else []
    mav_chunks = (
        list(read_recording(rec / FILES["mavlink"], bad)) if (rec / FILES["mavlink"]).is_file() else []
    )
    datagrams = parse_vehicle_url(meta["vehicle_url"]).transport != "tcp"
    pipe = _Pipeline(
        scenario,
        meta["dvl_kind"],
        float(meta["t0_monotonic_s"]),
        float(meta["rate"]),
        options,
        datagrams=datagrams,
        dvl_transport=meta.get("dvl_transport", "tcp"),
    )
    out.mkdir(parents=True, exist_ok=True)
    log = RunLog(out)
    wall_start = time.monotonic()
    n = overruns = 0
    max_late = 0.0
    di = mi = 0
    try:
        for tk in ticks:
            dn, mn = int(tk["dvl_n"]), int(tk["mav_n"])
            ops = [_command_from_json(c) for c in tk.get("ops", ())]
            row = pipe.tick(
                float(tk["t_s"]),
                dvl_chunks[di:dn],
                mav_chunks[mi:mn],
                tuple(c for c, _, _ in ops),
                tuple(i for _, i, _ in ops),
                tuple(o for _, _, o in ops),
            )
            di, mi = dn, mn
            overrun = bool(tk["overrun"])
            overruns += int(overrun)
            max_late = max(max_late, float(tk["late_s"]))
            row.update(
                {
                    "wall_s": float(tk["wall_s"]),
                    "tick_late_s": float(tk["late_s"]),
                    "overrun": float(overrun),
                    "overruns": float(overruns),
                }
            )
            log.append(_log_row(row))
            n += 1
    finally:
        log.close()
    with open(out / FILES["events"], "w", encoding="ascii") as f:
        for ev in pipe.events:
            f.write(json.dumps(ev) + "\n")
    summary = {"recording": str(rec), "out_dir": str(out), "bad_recording_lines": dict(bad)}
    summary.update(_summary(pipe, n, overruns, 0, max_late))
    summary["wall_time_s"] = time.monotonic() - wall_start
    _write_json(out / FILES["summary"], summary)
    return summary
