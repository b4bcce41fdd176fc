"""A simulated ArduSub vehicle endpoint for rehearsal: netpen's GCS side talks to it as to a real ROV.

:class:`SimArduSub` is a MAVLink UDP server (bound to 127.0.0.1, port 14550 by
default like BlueOS's GCS server link; port 0 picks a free one) that behaves, on
the wire, like ArduSub as far as netpen uses it:

* HEARTBEAT at 1 Hz: ``MAV_TYPE_SUBMARINE``, ``MAV_AUTOPILOT_ARDUPILOTMEGA``,
  ``base_mode`` = CUSTOM_MODE_ENABLED (| SAFETY_ARMED when armed),
  ``custom_mode`` = the flight mode (:data:`netpen.devices.ardusub.ARDUSUB_MODES`);
  an extra heartbeat goes out right after an arm/disarm or mode change so a GCS
  sees the change without waiting up to a second (a convenience, not ArduSub's timing);
* ATTITUDE at ``attitude_rate_hz``; VFR_HUD (alt = -depth) and SCALED_PRESSURE2
  (absolute pressure from depth, water density and surface pressure) at
  ``depth_rate_hz``; the vehicle state comes from ``state_provider() ->
  (t_s, roll, pitch, yaw, p, q, r, depth_m)`` (rad, rad/s, m);
* COMMAND_LONG MAV_CMD_COMPONENT_ARM_DISARM (400) and MAV_CMD_DO_SET_MODE (176)
  answered with COMMAND_ACK; SET_MODE answered with COMMAND_ACK (command 11), as
  ArduPilot does; other commands get MAV_RESULT_UNSUPPORTED;
* MANUAL_CONTROL accepted **only from the GCS system id** (``gcs_system_id``,
  ArduSub's SYSID_MYGCS, 255) and addressed to this vehicle; others are counted
  and ignored.

Failsafes (ArduSub's, with its defaults):

* pilot input: armed and no accepted MANUAL_CONTROL for ``pilot_timeout_s``
  (FS_PILOT_TIMEOUT, 3 s) -> sticks neutral and, with ``pilot_failsafe="disarm"``
  (FS_PILOT_INPUT's default), disarm. The timer runs from the later of the last
  MANUAL_CONTROL and the arming, so arming first and sending sticks next is allowed;
* GCS heartbeat: armed and no HEARTBEAT from the GCS system id for
  ``gcs_timeout_s`` (5 s) -> ``gcs_failsafe="neutral"``: sticks neutral until
  heartbeats resume (``"disarm"`` and ``"none"`` are the alternatives; ArduSub's
  FS_GCS_ENABLE offers more actions, e.g. depth hold or surfacing, which this
  endpoint does not model).

Each failsafe raises a STATUSTEXT like ArduSub's ("Lost manual control", "GCS
Failsafe").

The stick input leaves as a normalised body-force demand: :meth:`SimArduSub.current_demand`
returns [X, Y, Z, N] in {b}, per axis the force fraction that axis alone would deliver
after the joystick gain and the thrust curve (:func:`netpen.devices.ardusub.stick_to_force_fraction`:
the signed square of ArduSub's axis command), zero when disarmed or in failsafe.
``netpen sil`` hands it to :meth:`netpen.sil.mixer.ArduSubMixer.thruster_commands`, which
takes the axis commands back and mixes them as ArduSub's frame does (its motor factors and
its saturation handling) for the world's thrusters. The mapping is MANUAL mode's in every
mode: the stabilising controllers of STABILIZE, ALT_HOLD and the others are not modelled.

Time: every schedule and timeout runs on ``clock`` (seconds). The default is a
:class:`ScaledClock` at ``rate`` times real time; pass the same clock to the
client (``ArduSubClient(clock=sim.clock)``) so heartbeats and failsafes agree.

Robustness: every datagram is parsed on its own (a fresh parser per datagram, so
garbage cannot swallow the next packet); undecodable bytes are counted in
``stats.malformed`` and never raise; only a peer that sent a valid MAVLink
packet becomes a destination. The loop waits at most ``poll_s`` real seconds,
handles a bounded number of datagrams per pass and stops on :meth:`SimArduSub.close`.
"""

from __future__ import annotations

import contextlib
import math
import select
import socket
import threading
import time
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from netpen.devices.ardusub import (
    ARDUSUB_MODES,
    GCS_SYSTEM_ID,
    MAV_AUTOPILOT_ARDUPILOTMEGA,
    MAV_CMD_COMPONENT_ARM_DISARM,
    MAV_CMD_DO_SET_MODE,
    MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
    MAV_MODE_FLAG_SAFETY_ARMED,
    MAV_TYPE_SUBMARINE,
    MAVLINK_MSG_ID_SET_MODE,
    STANDARD_GRAVITY_MPS2,
    THROTTLE_NEUTRAL,
    mode_name,
    mode_number,
    stick_to_force_fraction,
)

__all__ = ["ScaledClock", "SimArduSub", "SimStats", "StateProvider"]

StateProvider = Callable[[], tuple[float, float, float, float, float, float, float, float]]

MAV_STATE_STANDBY = 3
MAV_STATE_ACTIVE = 4
MAV_RESULT_ACCEPTED = 0
MAV_RESULT_DENIED = 2
MAV_RESULT_UNSUPPORTED = 3
MAV_SEVERITY_CRITICAL = 2
MAX_PEERS = 8  # GCS destinations kept (least recently heard dropped first)
MAX_DATAGRAMS_PER_PASS = 64  # a flood cannot starve the telemetry schedule
WATER_TEMPERATURE_CDEGC = 1500  # reported with SCALED_PRESSURE2; an assumption (15 degC)


class ScaledClock:
    """Seconds since creation (plus ``start_s``), running at ``rate`` times real time.

    Thread-safe to read; share one instance between the simulated vehicle and the client so
    their schedules agree when rehearsing faster than real time. Call it for the time, s.

    Parameters
    ----------
    rate : float
        Clock seconds per real second (> 0).
    start_s : float
        Reading at creation, s.

    Raises
    ------
    ValueError
        For a rate that is not positive and finite.
    """

    def __init__(self, rate: float = 1.0, start_s: float = 0.0):
        if not (rate > 0 and math.isfinite(rate)):
            raise ValueError(f"rate must be positive, got {rate!r}")
        self.rate = float(rate)
        self.start_s = float(start_s)
        self._t0 = time.monotonic()

    def __call__(self) -> float:
        return self.start_s + self.rate * (time.monotonic() - self._t0)


@dataclass
class SimStats:
    """Counters of the simulated vehicle's link. All only ever increase."""

    datagrams: int = 0
    messages: int = 0
    malformed: int = 0  # undecodable bytes (bad prefix, CRC, truncated) and unknown message ids
    gcs_heartbeats: int = 0  # HEARTBEAT from the GCS system id
    other_heartbeats: int = 0
    manual_control_accepted: int = 0
    manual_control_ignored: int = 0  # wrong sysid or wrong target
    commands: int = 0
    acks_sent: int = 0
    provider_errors: int = 0
    pilot_failsafes: int = 0
    gcs_failsafes: int = 0
    heartbeats_sent: int = 0
    attitude_sent: int = 0


@dataclass(frozen=True, slots=True)
class ManualControlRecord:
    """The last accepted MANUAL_CONTROL (raw sticks) and when it arrived (sim clock)."""

    t_s: float
    system_id: int
    x: int
    y: int
    z: int
    r: int
    buttons: int


class _PeerWriter:
    """File-like sink for pymavlink's ``MAVLink.send``: one datagram to every known GCS peer."""

    def __init__(self, sim: SimArduSub):
        self._sim = sim

    def write(self, buf: bytes) -> None:
        self._sim._sendto_peers(bytes(buf))


class SimArduSub:
    """Simulated ArduSub vehicle on a UDP port (see the module notes).

    Parameters
    ----------
    state_provider : callable or None
        Returns ``(t_s, roll, pitch, yaw, p, q, r, depth_m)`` (rad, rad/s, m,
        zyx Euler angles of {b} in {n}); None means a level vehicle at the surface.
        Called from the server thread; an exception is counted and that
        telemetry skipped.
    host, port : str, int
        Address to bind; port 0 asks the OS for a free one (:attr:`port` tells which).
    system_id, component_id : int
        The vehicle's MAVLink ids (ArduSub: 1, 1).
    gcs_system_id : int
        SYSID_MYGCS: the only system whose MANUAL_CONTROL and heartbeats count.
    initial_mode : int or str
        Flight mode at start (MANUAL).
    attitude_rate_hz, depth_rate_hz, heartbeat_rate_hz : float
        Telemetry rates on ``clock``.
    js_gain, js_throttle_gain, thrust_curve
        Joystick gains (JS_GAIN default 0.5, JS_THR_GAIN 1.0) and thrust curve for
        :meth:`current_demand`.
    pilot_timeout_s, pilot_failsafe : float, {"disarm", "neutral", "none"}
        FS_PILOT_TIMEOUT and FS_PILOT_INPUT.
    gcs_timeout_s, gcs_failsafe : float, {"neutral", "disarm", "none"}
        GCS heartbeat timeout and action.
    water_density_kgpm3, surface_pressure_hpa : float
        For SCALED_PRESSURE2 from depth.
    clock : callable or None
        Simulation time, s; None uses ``ScaledClock(rate)``.
    rate : float
        Time scale of the default clock, and the scale used to turn clock waits
        into real waits when a clock is injected.
    poll_s : float
        Longest real-time wait of the server loop, s.
    on_arm : callable or None
        ``on_arm(now_s)`` at every arming (a disarmed vehicle armed, by command or
        :meth:`set_armed`), with the clock's time; called with the vehicle's lock held, so it
        must be quick and must not call back into the vehicle.
    start : bool
        Bind and start the server thread now.
    """

    def __init__(
        self,
        state_provider: StateProvider | None = None,
        *,
        host: str = "127.0.0.1",
        port: int = 14550,
        system_id: int = 1,
        component_id: int = 1,
        gcs_system_id: int = GCS_SYSTEM_ID,
        initial_mode: int | str = "MANUAL",
        attitude_rate_hz: float = 10.0,
        depth_rate_hz: float = 5.0,
        heartbeat_rate_hz: float = 1.0,
        js_gain: float = 0.5,
        js_throttle_gain: float = 1.0,
        thrust_curve: str = "quadratic",
        pilot_timeout_s: float = 3.0,
        pilot_failsafe: str = "disarm",
        gcs_timeout_s: float = 5.0,
        gcs_failsafe: str = "neutral",
        water_density_kgpm3: float = 1025.0,
        surface_pressure_hpa: float = 1013.25,
        clock: Callable[[], float] | None = None,
        rate: float = 1.0,
        poll_s: float = 0.01,
        on_arm: Callable[[float], None] | None = None,
        start: bool = True,
    ):
        if pilot_failsafe not in ("disarm", "neutral", "none"):
            raise ValueError(f"pilot_failsafe must be 'disarm', 'neutral' or 'none', not {pilot_failsafe!r}")
        if gcs_failsafe not in ("neutral", "disarm", "none"):
            raise ValueError(f"gcs_failsafe must be 'neutral', 'disarm' or 'none', not {gcs_failsafe!r}")
        for name, value in (
            ("attitude_rate_hz", attitude_rate_hz),
            ("depth_rate_hz", depth_rate_hz),
            ("heartbeat_rate_hz", heartbeat_rate_hz),
            ("pilot_timeout_s", pilot_timeout_s),
            ("gcs_timeout_s", gcs_timeout_s),
            ("poll_s", poll_s),
            ("rate", rate),
        ):
            if not (value > 0 and math.isfinite(value)):
                raise ValueError(f"{name} must be positive, got {value!r}")
        # Validate gains and curve once, here, rather than on every demand.
        stick_to_force_fraction(0, 0, THROTTLE_NEUTRAL, 0, js_gain, js_throttle_gain, thrust_curve)
        self.state_provider = state_provider
        self.host = host
        self.system_id = int(system_id)
        self.component_id = int(component_id)
        self.gcs_system_id = int(gcs_system_id)
        self.attitude_period_s = 1.0 / attitude_rate_hz
        self.depth_period_s = 1.0 / depth_rate_hz
        self.heartbeat_period_s = 1.0 / heartbeat_rate_hz
        self.js_gain = float(js_gain)
        self.js_throttle_gain = float(js_throttle_gain)
        self.thrust_curve = thrust_curve
        self.pilot_timeout_s = float(pilot_timeout_s)
        self.pilot_failsafe = pilot_failsafe
        self.gcs_timeout_s = float(gcs_timeout_s)
        self.gcs_failsafe = gcs_failsafe
        self.water_density_kgpm3 = float(water_density_kgpm3)
        self.surface_pressure_hpa = float(surface_pressure_hpa)
        self.rate = float(rate)
        self.clock: Callable[[], float] = clock if clock is not None else ScaledClock(rate)
        self.poll_s = float(poll_s)
        self.on_arm = on_arm
        self.stats = SimStats()

        self._lock = threading.RLock()
        self._mode = mode_number(initial_mode)
        self._armed = False
        self._armed_at_s = -math.inf
        self._manual: ManualControlRecord | None = None
        self._last_gcs_heartbeat_s: float | None = None
        self._pilot_failsafe_active = False
        self._gcs_failsafe_active = False
        self._peers: OrderedDict[tuple[str, int], float] = OrderedDict()
        self._boot_s = self.clock()
        self._mav = mavlink2.MAVLink(
            _PeerWriter(self), srcSystem=self.system_id, srcComponent=self.component_id
        )
        self._send_lock = threading.Lock()
        self._recv_lock = threading.Lock()  # one reader at a time: datagrams handled in arrival order
        self._service_lock = threading.Lock()
        self._next_hb = self._next_att = self._next_depth = self._boot_s  # telemetry schedule, clock
        self._sock: socket.socket | None = None
        self._requested_port = int(port)
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._state_changed = False
        self._pending_text: list[str] = []  # STATUSTEXT to send from the server thread
        if start:
            self.start()

    # ------------------------------------------------------------------ lifecycle

    def start(self) -> None:
        """Bind the UDP socket and start the server thread (idempotent)."""
        if self._thread is not None:
            return
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            sock.bind((self.host, self._requested_port))
        except OSError:
            sock.close()
            raise
        sock.setblocking(False)
        self._sock = sock
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name="sim-ardusub", daemon=True)
        self._thread.start()

    def close(self, timeout_s: float = 2.0) -> None:
        """Stop the server thread and close the socket (idempotent).

        Parameters
        ----------
        timeout_s : float
            Longest wait for the server thread to stop, s.
        """
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout_s)
            self._thread = None
        if self._sock is not None:
            self._sock.close()
            self._sock = None

    def __enter__(self) -> SimArduSub:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    @property
    def port(self) -> int:
        """The bound UDP port."""
        if self._sock is None:
            raise RuntimeError("simulated vehicle is not started")
        return self._sock.getsockname()[1]

    @property
    def url(self) -> str:
        """A pymavlink URL a GCS uses to reach this vehicle (``udpout:host:port``)."""
        return f"udpout:{self.host}:{self.port}"

    # ------------------------------------------------------------------ state

    @property
    def armed(self) -> bool:
        """Whether the simulated vehicle is armed now (failsafes brought up to date first)."""
        with self._lock:
            self._update_failsafes(self.clock())
            return self._armed

    @property
    def mode(self) -> int:
        """Flight mode number (``custom_mode``)."""
        return self._mode

    @property
    def mode_name(self) -> str:
        """Name of the simulated vehicle's flight mode."""
        return mode_name(self._mode)

    @property
    def last_manual_control(self) -> ManualControlRecord | None:
        """The last accepted MANUAL_CONTROL."""
        with self._lock:
            return self._manual

    @property
    def failsafe(self) -> dict[str, bool]:
        """Which failsafes are active now: ``{"pilot_input": ..., "gcs": ...}``."""
        with self._lock:
            self._update_failsafes(self.clock())
            return {"pilot_input": self._pilot_failsafe_active, "gcs": self._gcs_failsafe_active}

    @property
    def peers(self) -> list[tuple[str, int]]:
        """GCS addresses telemetry goes to."""
        with self._lock:
            return list(self._peers)

    def set_armed(self, armed: bool) -> None:
        """Arm or disarm from the vehicle side (as the pilot's arming switch would).

        Parameters
        ----------
        armed : bool
            True to arm, False to disarm.
        """
        with self._lock:
            self._set_armed(bool(armed), self.clock())

    def set_mode(self, mode: int | str) -> None:
        """Change the flight mode from the vehicle side.

        Parameters
        ----------
        mode : int or str
            ``custom_mode`` number or name (:data:`netpen.devices.ardusub.ARDUSUB_MODES`).
        """
        with self._lock:
            self._mode = mode_number(mode)
            self._state_changed = True

    def current_demand(self) -> np.ndarray:
        """The pilot input as a body-force demand, shape (4,).

        Returns
        -------
        numpy.ndarray
            [X forward, Y starboard, Z down, N clockwise] in {b}, fractions of
            the vehicle's thrust authority after ``js_gain``/``js_throttle_gain``
            and the thrust curve; zeros when disarmed, before any MANUAL_CONTROL,
            or while a failsafe holds the sticks neutral.
        """
        with self._lock:
            self._update_failsafes(self.clock())
            if not self._armed or self._manual is None or self._pilot_failsafe_active or self._gcs_neutral():
                return np.zeros(4)
            m = self._manual
            return stick_to_force_fraction(
                m.x, m.y, m.z, m.r, self.js_gain, self.js_throttle_gain, self.thrust_curve
            )

    # ------------------------------------------------------------------ failsafes

    def _gcs_neutral(self) -> bool:
        return self._gcs_failsafe_active and self.gcs_failsafe == "neutral"

    def _set_armed(self, armed: bool, now: float) -> None:
        if armed and not self._armed:
            self._armed_at_s = now
            # A fresh arming starts without a failsafe; the timers restart from now.
            self._pilot_failsafe_active = False
            if self.on_arm is not None:
                self.on_arm(now)
        self._armed = armed
        self._state_changed = True

    def _update_failsafes(self, now: float) -> None:
        """Apply ArduSub's pilot-input and GCS-heartbeat failsafes at time ``now`` (lock held)."""
        if not self._armed:
            return
        last_input = self._manual.t_s if self._manual is not None else -math.inf
        if (
            self.pilot_failsafe != "none"
            and not self._pilot_failsafe_active
            and now - max(last_input, self._armed_at_s) > self.pilot_timeout_s
        ):
            self._pilot_failsafe_active = True
            self.stats.pilot_failsafes += 1
            self._queue_statustext("Lost manual control")
            if self.pilot_failsafe == "disarm":
                self._set_armed(False, now)
                return
        # Silence is measured from the later of the last GCS heartbeat and the arming.
        last_hb = self._last_gcs_heartbeat_s if self._last_gcs_heartbeat_s is not None else -math.inf
        gcs_lost = now - max(last_hb, self._armed_at_s) > self.gcs_timeout_s
        if self.gcs_failsafe != "none" and gcs_lost and not self._gcs_failsafe_active:
            self._gcs_failsafe_active = True
            self.stats.gcs_failsafes += 1
            self._queue_statustext("GCS Failsafe")
            if self.gcs_failsafe == "disarm":
                self._set_armed(False, now)

    def _queue_statustext(self, text: str) -> None:
        # Queued (lock held, any thread) and sent by the server thread.
        self._pending_text.append(text)

    # ------------------------------------------------------------------ server loop

    def _run(self) -> None:
        while not self._stop.is_set():
            sock = self._sock
            if sock is None:
                break
            now = self.clock()
            with self._service_lock:
                due = min(self._next_hb, self._next_att, self._next_depth)
            wait_real = min(max((due - now) / self.rate, 0.0), self.poll_s)
            try:
                readable, _, _ = select.select([sock], [], [], wait_real)
            except (OSError, ValueError):
                break  # socket closed under us: close() is running
            if readable:
                self.poll_input()
            self.service()

    def poll_input(self) -> None:
        """Handle every datagram already received (any thread; the server thread does it too).

        A lock-step world calls it before each step, so a command sent before the brain marked
        its tick served is in force at the step (on loopback the kernel has it by then).
        """
        sock = self._sock
        if sock is not None:
            with self._recv_lock:
                self._drain(sock)

    def service(self) -> None:
        """Apply the failsafes and send what is due at ``clock()`` (heartbeat, ATTITUDE, depth).

        The server thread calls it; a lock-step world calls it after each step as well, so the
        telemetry of a step is sent before the world says the step is done.
        """
        with self._service_lock:
            now = self.clock()
            with self._lock:
                self._update_failsafes(now)
                texts, self._pending_text = self._pending_text, []
                changed, self._state_changed = self._state_changed, False
            for text in texts:
                self._send(lambda mav, t=text: mav.statustext_send(MAV_SEVERITY_CRITICAL, t.encode()))
            if changed or now >= self._next_hb:
                self._send_heartbeat()
                if now >= self._next_hb:
                    self._next_hb = max(self._next_hb + self.heartbeat_period_s, now)
            if now >= self._next_att or now >= self._next_depth:
                state = self._read_state()
                if state is not None:
                    if now >= self._next_att:
                        self._send_attitude(state, now)
                    if now >= self._next_depth:
                        self._send_depth(state, now)
                if now >= self._next_att:
                    self._next_att = max(self._next_att + self.attitude_period_s, now)
                if now >= self._next_depth:
                    self._next_depth = max(self._next_depth + self.depth_period_s, now)

    def _drain(self, sock: socket.socket) -> None:
        for _ in range(MAX_DATAGRAMS_PER_PASS):
            try:
                data, addr = sock.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                return  # e.g. ICMP port unreachable reported on a later recv
            self.stats.datagrams += 1
            self._handle_datagram(data, addr)

    def _handle_datagram(self, data: bytes, addr: tuple[str, int]) -> None:
        # A fresh parser per datagram: a UDP datagram carries whole packets, so
        # leftover bytes are garbage and must not be joined with the next datagram.
        parser = mavlink2.MAVLink(None)
        parser.robust_parsing = True
        try:
            msgs = parser.parse_buffer(data) or []
        except Exception:
            self.stats.malformed += 1
            return
        if parser.buf_len() > 0:
            self.stats.malformed += 1  # a truncated packet at the end
        now = self.clock()
        for msg in msgs:
            # An id this dialect does not know has an unverifiable checksum: garbage
            # as far as this vehicle is concerned.
            if msg.get_type() == "BAD_DATA" or msg.get_type().startswith("UNKNOWN_"):
                self.stats.malformed += 1
                continue
            self.stats.messages += 1
            with self._lock:
                # Only a peer that speaks MAVLink becomes a destination; a new
                # one gets a heartbeat at once rather than at the next 1 Hz slot.
                if addr not in self._peers:
                    self._state_changed = True
                self._peers[addr] = now
                self._peers.move_to_end(addr)
                while len(self._peers) > MAX_PEERS:
                    self._peers.popitem(last=False)
            try:
                self._handle_message(msg, now)
            except Exception:  # impossible field values: count, never crash
                self.stats.malformed += 1

    def _handle_message(self, msg, now: float) -> None:
        mtype = msg.get_type()
        sysid = msg.get_srcSystem()
        if mtype == "HEARTBEAT":
            if sysid == self.gcs_system_id:
                self.stats.gcs_heartbeats += 1
                with self._lock:
                    self._last_gcs_heartbeat_s = now
                    self._gcs_failsafe_active = False
            else:
                self.stats.other_heartbeats += 1
        elif mtype == "MANUAL_CONTROL":
            if sysid != self.gcs_system_id or int(msg.target) != self.system_id:
                self.stats.manual_control_ignored += 1
                return
            record = ManualControlRecord(
                t_s=now,
                system_id=sysid,
                x=int(msg.x),
                y=int(msg.y),
                z=int(msg.z),
                r=int(msg.r),
                buttons=int(msg.buttons),
            )
            with self._lock:
                self._manual = record
                self._pilot_failsafe_active = False
            self.stats.manual_control_accepted += 1
        elif mtype == "COMMAND_LONG":
            if int(msg.target_system) not in (0, self.system_id):
                return
            self.stats.commands += 1
            self._ack(int(msg.command), self._handle_command(msg, now), msg)
        elif mtype == "SET_MODE":
            if int(msg.target_system) != self.system_id:
                return
            self.stats.commands += 1
            result = MAV_RESULT_DENIED
            custom_flag = int(msg.base_mode) & MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
            if custom_flag and int(msg.custom_mode) in ARDUSUB_MODES.values():
                with self._lock:
                    self._mode = int(msg.custom_mode)
                    self._state_changed = True
                result = MAV_RESULT_ACCEPTED
            self._ack(MAVLINK_MSG_ID_SET_MODE, result, msg)

    def _handle_command(self, msg, now: float) -> int:
        command = int(msg.command)
        if command == MAV_CMD_COMPONENT_ARM_DISARM:
            p1 = float(msg.param1)
            if p1 == 1.0:
                with self._lock:
                    self._set_armed(True, now)
                return MAV_RESULT_ACCEPTED
            if p1 == 0.0:
                with self._lock:
                    self._set_armed(False, now)
                return MAV_RESULT_ACCEPTED
            return MAV_RESULT_DENIED
        if command == MAV_CMD_DO_SET_MODE:
            custom = float(msg.param2)
            if (
                int(float(msg.param1)) & MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
                and math.isfinite(custom)
                and int(custom) in ARDUSUB_MODES.values()
            ):
                with self._lock:
                    self._mode = int(custom)
                    self._state_changed = True
                return MAV_RESULT_ACCEPTED
            return MAV_RESULT_DENIED
        return MAV_RESULT_UNSUPPORTED

    # ------------------------------------------------------------------ sending

    def _sendto_peers(self, buf: bytes) -> None:
        sock = self._sock
        if sock is None:
            return
        with self._lock:
            peers = list(self._peers)
        for addr in peers:
            with contextlib.suppress(OSError):  # a vanished peer must not stop the others
                sock.sendto(buf, addr)

    def _send(self, fn) -> None:
        # A value the packer rejects skips that message; the server keeps serving.
        with self._send_lock, contextlib.suppress(Exception):
            fn(self._mav)

    def _ack(self, command: int, result: int, msg) -> None:
        self._send(
            lambda mav: mav.command_ack_send(
                command, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent()
            )
        )
        self.stats.acks_sent += 1

    def _send_heartbeat(self) -> None:
        with self._lock:
            armed, mode = self._armed, self._mode
        base_mode = MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (MAV_MODE_FLAG_SAFETY_ARMED if armed else 0)
        status = MAV_STATE_ACTIVE if armed else MAV_STATE_STANDBY
        autopilot = MAV_AUTOPILOT_ARDUPILOTMEGA
        self._send(lambda mav: mav.heartbeat_send(MAV_TYPE_SUBMARINE, autopilot, base_mode, mode, status))
        self.stats.heartbeats_sent += 1

    def _read_state(self):
        if self.state_provider is None:
            return (self.clock(), 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        try:
            state = tuple(float(v) for v in self.state_provider())
            if len(state) != 8:
                raise ValueError("state_provider must return 8 values")
        except Exception:
            self.stats.provider_errors += 1
            return None
        return state

    def _boot_ms(self, now: float) -> int:
        return int(max(0.0, now - self._boot_s) * 1000.0) & 0xFFFFFFFF

    def _send_attitude(self, state, now: float) -> None:
        _, roll, pitch, yaw, p, q, r, _ = state
        self._send(lambda mav: mav.attitude_send(self._boot_ms(now), roll, pitch, yaw, p, q, r))
        self.stats.attitude_sent += 1

    def _send_depth(self, state, now: float) -> None:
        yaw, depth = state[3], state[7]
        with self._lock:
            m, armed = self._manual, self._armed
        # VFR_HUD.throttle is ArduSub's throttle in percent, 50 at neutral.
        throttle = int(round(m.z / 10.0)) if (armed and m is not None) else 0
        heading_deg = int(round(math.degrees(yaw))) % 360 if math.isfinite(yaw) else 0
        self._send(lambda mav: mav.vfr_hud_send(0.0, 0.0, heading_deg, throttle, -depth, 0.0))
        rho_g = self.water_density_kgpm3 * STANDARD_GRAVITY_MPS2
        press_hpa = self.surface_pressure_hpa + rho_g * depth / 100.0  # Pa -> hPa
        self._send(
            lambda mav: mav.scaled_pressure2_send(self._boot_ms(now), press_hpa, 0.0, WATER_TEMPERATURE_CDEGC)
        )
