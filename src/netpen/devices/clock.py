"""The lock-step clock: a simulated clock that the world and the brain share, so neither runs ahead.

By default ``netpen sil`` paces its world on the wall clock (``rate`` times real time) and
``netpen live`` ticks on the same scaled wall clock: a slow or loaded machine then makes the
brain late against the world (ticks late or skipped, DVL reports older than they should be),
which is what a field run would see. With a :class:`LockstepClock` shared by both, time is
simulated time only and advances in turns:

* the **world** processes a physics step at simulated time ``t`` only once the brain has
  served its tick at ``t - lead_s`` (``lead_s``: the brain's control period), and publishes
  ``world_next_s``, the time of its next unprocessed step, after everything up to it was
  sent (its DVL records handed to the kernel, its MAVLink telemetry sent);
* the **brain** ticks at ``t`` once ``world_next_s > t``, reads what the devices sent, sends
  its command and marks the tick served (:meth:`LockstepClock.serve`).

So the brain's tick ``t`` consumes exactly what the world produced up to ``t``, and the
world applies the command of tick ``t`` from its next control tick on (one control period
of command latency, as on the wall clock), whatever the machine's load: a run is the same
run at any speed. The world may also be paced at most ``rate`` times real time (a console
and a gamepad need a human's time scale); a late world does not catch up in a burst.

A third party (a test, a rehearsal script) can stop the world at a simulated time with
:meth:`LockstepClock.hold_world_at` (the brain then waits too), act, and release it: its
actions then happen at that simulated time exactly.

Attach and detach: until the first brain attaches the world stands at time 0 (``netpen
sil``); after a brain detaches (or its process has died) the world runs free, paced at its
``rate``, until another attaches. A brain attaches with
:meth:`LockstepClock.attach`; the world answers with the brain's first tick time (its next
control tick), from which the brain ticks every ``lead_s``.

Sharing: the state is 64 bytes in a file (``netpen sil --lockstep FILE`` creates it,
``netpen live --lockstep FILE`` opens it), mapped into both processes; each field has one
writer. In one process (tests), :meth:`LockstepClock.create` without a path keeps it in
memory. Delivery: both sides read a device's bytes after the other side published that it
sent them; on loopback the kernel has them by then (a send on loopback delivers into the
receiving socket before it returns).
"""

from __future__ import annotations

import math
import mmap
import os
import struct
import time
from collections.abc import Callable
from pathlib import Path

__all__ = ["LockstepClock", "LockstepTimeoutError"]

_MAGIC = b"NPLOCK01"
# offset: field (writer)
_WORLD_NEXT = 8  # f64 world_next_s: time of the world's next unprocessed step (world)
_SERVED = 16  # f64 served_s: the brain's last served tick (brain)
_LEAD = 24  # f64 lead_s: how far past served_s the world may process (brain, at attach)
_FIRST = 32  # f64 first_tick_s: the brain's first tick, NaN until attached (world)
_PID = 40  # i64 brain_pid: the attached brain's process, 0: none (brain; the world clears it)
_HOLD = 48  # f64 hold_s: the world stops after this time (a third party; +inf: no hold)
# 56..63: reserved
SIZE = 64
POLL_S = 0.0002  # real seconds between looks at the other side (a tick is a few of them)


class LockstepTimeoutError(TimeoutError):
    """The other side did not move within the real-time bound (it stalled or died)."""


def _pid_alive(pid: int) -> bool:
    """Whether process ``pid`` exists and is not a zombie (a killed child not yet reaped)."""
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    try:
        with open(f"/proc/{pid}/stat", "rb") as f:
            state = f.read().rsplit(b")", 1)[1].split()[0]
        return state not in (b"Z", b"X")
    except (OSError, IndexError):
        return True  # no /proc: existence is all we can tell


class LockstepClock:
    """A simulated clock shared by a world and a brain (see the module notes).

    Use :meth:`create` (the world's side, or in-process) or :meth:`open` (the brain's side).

    Parameters
    ----------
    buf : mmap.mmap or bytearray
        The 64-byte shared state.
    path : pathlib.Path or None
        Its file, if any.
    """

    def __init__(self, buf, path: Path | None = None):
        if bytes(buf[0:8]) != _MAGIC:
            raise ValueError(f"{path or 'buffer'}: not a netpen lock-step clock")
        self._buf = buf
        self.path = path

    # ------------------------------------------------------------------ construction

    @classmethod
    def create(cls, path: str | Path | None = None) -> LockstepClock:
        """A new clock at simulated time 0, no brain attached, no hold.

        Parameters
        ----------
        path : str or pathlib.Path, optional
            File to share it through (created or overwritten); None: in memory (one process).

        Returns
        -------
        LockstepClock
            The clock.
        """
        init = bytearray(SIZE)
        init[0:8] = _MAGIC
        struct.pack_into("<dddd", init, _WORLD_NEXT, 0.0, -math.inf, 0.0, math.nan)
        struct.pack_into("<qd", init, _PID, 0, math.inf)
        if path is None:
            return cls(init)
        p = Path(path)
        tmp = p.with_name(p.name + ".tmp")
        tmp.write_bytes(bytes(init))
        os.replace(tmp, p)  # a brain opening it never sees half a header
        return cls._map(p)

    @classmethod
    def open(cls, path: str | Path) -> LockstepClock:
        """The clock a world created at ``path``.

        Parameters
        ----------
        path : str or pathlib.Path
            The file (``netpen sil --lockstep FILE``).

        Returns
        -------
        LockstepClock
            The clock.

        Raises
        ------
        FileNotFoundError
            No such file.
        ValueError
            Not a lock-step clock file.
        """
        return cls._map(Path(path))

    @classmethod
    def _map(cls, path: Path) -> LockstepClock:
        with open(path, "r+b") as f:
            if os.fstat(f.fileno()).st_size < SIZE:
                raise ValueError(f"{path}: not a netpen lock-step clock")
            buf = mmap.mmap(f.fileno(), SIZE)
        return cls(buf, path)

    def close(self) -> None:
        """Unmap the file (the in-memory clock has nothing to release)."""
        if isinstance(self._buf, mmap.mmap):
            self._buf.close()

    # ------------------------------------------------------------------ fields

    def _get(self, fmt: str, offset: int):
        # One writer per field; an aligned 8-byte word is read again until two reads agree, so
        # a read racing the writer never yields a torn value.
        a = struct.unpack_from(fmt, self._buf, offset)[0]
        while True:
            b = struct.unpack_from(fmt, self._buf, offset)[0]
            if a == b or (a != a and b != b):
                return b
            a = b

    def _set(self, fmt: str, offset: int, value) -> None:
        struct.pack_into(fmt, self._buf, offset, value)

    @property
    def world_next_s(self) -> float:
        """Simulated time of the world's next unprocessed step, s: everything before it was sent."""
        return self._get("<d", _WORLD_NEXT)

    @property
    def served_s(self) -> float:
        """The brain's last served tick, s (-inf before its first)."""
        return self._get("<d", _SERVED)

    @property
    def lead_s(self) -> float:
        """How far past :attr:`served_s` the world may process, s (the brain's period)."""
        return self._get("<d", _LEAD)

    @property
    def first_tick_s(self) -> float:
        """The attached brain's first tick, s (NaN while none is attached)."""
        return self._get("<d", _FIRST)

    @property
    def brain_pid(self) -> int:
        """The attached (or attaching) brain's process id (0: none)."""
        return self._get("<q", _PID)

    @property
    def hold_s(self) -> float:
        """The world processes no step after this time, s (+inf: no hold)."""
        return self._get("<d", _HOLD)

    # ------------------------------------------------------------------ the world's side

    def world_limit_s(self) -> float:
        """The latest step time the world may process now, s (+inf: free running).

        The world answers attach requests (:meth:`attach_requested`, :meth:`world_attach`)
        and looks for a dead brain (:meth:`brain_gone`) itself, between its steps.

        Returns
        -------
        float
            ``min(served_s + lead_s, hold_s)`` while a brain is attached; ``hold_s`` otherwise.
        """
        hold = self.hold_s
        pid = self.brain_pid
        if pid == 0:
            return hold
        if not math.isnan(self.first_tick_s):
            return min(self.served_s + self.lead_s, hold)
        return hold  # a request not answered yet (world_attach answers it between steps)

    def attach_requested(self) -> bool:
        """Whether a brain asked to attach and has no first tick yet.

        Returns
        -------
        bool
            True until :meth:`world_attach` answers.
        """
        return self.brain_pid != 0 and math.isnan(self.first_tick_s)

    def world_attach(self, first_tick_s: float) -> None:
        """Answer an attach request: the brain's first tick is ``first_tick_s``.

        The world may process up to that tick (included), then waits for the brain.

        Parameters
        ----------
        first_tick_s : float
            A step time at or after the world's next unprocessed step, s.
        """
        self._set("<d", _SERVED, first_tick_s - self.lead_s)
        self._set("<d", _FIRST, first_tick_s)

    def world_published(self, next_s: float) -> None:
        """Everything before ``next_s`` was processed and sent.

        Parameters
        ----------
        next_s : float
            Simulated time of the next unprocessed step, s.
        """
        self._set("<d", _WORLD_NEXT, next_s)

    def brain_gone(self) -> bool:
        """Detach an attached brain whose process has died (SIGKILL, a crash): the world runs free.

        Returns
        -------
        bool
            True when a dead brain was detached.
        """
        pid = self.brain_pid
        if pid == 0 or _pid_alive(pid):
            return False
        self._detach()
        return True

    # ------------------------------------------------------------------ the brain's side

    def attach(self, lead_s: float, timeout_s: float = 30.0, pid: int | None = None) -> float:
        """Attach a brain ticking every ``lead_s``; wait for the world's answer.

        Parameters
        ----------
        lead_s : float
            The brain's tick period in simulated time, s.
        timeout_s : float
            Longest real wait for the world, s.
        pid : int, optional
            The brain's process (default: this one), which the world watches.

        Returns
        -------
        float
            The first tick's simulated time, s.

        Raises
        ------
        LockstepTimeoutError
            The world did not answer (it is not running).
        ValueError
            Another living brain is attached.
        """
        if not (math.isfinite(lead_s) and lead_s > 0):
            raise ValueError(f"lead_s must be positive, got {lead_s}")
        other = self.brain_pid
        if other not in (0, os.getpid()) and _pid_alive(other):
            raise ValueError(f"another brain (process {other}) is attached to this lock-step clock")
        self._set("<d", _FIRST, math.nan)
        self._set("<d", _LEAD, float(lead_s))
        self._set("<q", _PID, os.getpid() if pid is None else int(pid))
        deadline = time.monotonic() + timeout_s
        while math.isnan(first := self.first_tick_s):
            if time.monotonic() >= deadline:
                self._detach()
                raise LockstepTimeoutError(f"the world did not answer the attach within {timeout_s} s")
            time.sleep(POLL_S * 10)
        return first

    def wait_world(self, t_s: float, timeout_s: float = 30.0, stop: Callable[[], bool] | None = None) -> bool:
        """Wait until the world has processed and sent everything up to ``t_s`` (included).

        Parameters
        ----------
        t_s : float
            The tick's simulated time, s.
        timeout_s : float
            Longest real wait, s.
        stop : callable, optional
            Polled while waiting; True ends the wait (returns False).

        Returns
        -------
        bool
            True when the world is past ``t_s``; False when ``stop`` said so.

        Raises
        ------
        LockstepTimeoutError
            The world did not get there within ``timeout_s`` (stalled, or no longer running).
        """
        eps = 1e-9
        deadline = None
        n = 0
        while self.world_next_s <= t_s + eps:
            if stop is not None and stop():
                return False
            n += 1
            if n == 50:  # the common case returns before ever reading the wall clock
                deadline = time.monotonic() + timeout_s
            elif deadline is not None and n % 50 == 0 and time.monotonic() >= deadline:
                raise LockstepTimeoutError(f"the world did not reach t = {t_s:.3f} s within {timeout_s} s")
            time.sleep(POLL_S)
        return True

    def serve(self, t_s: float) -> None:
        """The brain's tick at ``t_s`` is served (its command sent): the world may go on.

        Parameters
        ----------
        t_s : float
            The tick's simulated time, s.
        """
        self._set("<d", _SERVED, float(t_s))

    def detach(self) -> None:
        """The brain leaves (the end of a run): the world runs free again."""
        if self.brain_pid == os.getpid():
            self._detach()

    def _detach(self) -> None:
        self._set("<q", _PID, 0)
        self._set("<d", _FIRST, math.nan)
        self._set("<d", _SERVED, -math.inf)

    # ------------------------------------------------------------------ a third party

    def hold_world_at(self, t_s: float) -> None:
        """Stop the world after its step at ``t_s`` (``math.inf``: release).

        Parameters
        ----------
        t_s : float
            Simulated time, s.
        """
        self._set("<d", _HOLD, float(t_s))

    def wait_held(self, timeout_s: float = 30.0) -> float:
        """Wait until the world stands at its hold (:meth:`hold_world_at`).

        Parameters
        ----------
        timeout_s : float
            Longest real wait, s.

        Returns
        -------
        float
            The world's next unprocessed step, s (after the hold time).

        Raises
        ------
        LockstepTimeoutError
            The world did not get there.
        """
        hold = self.hold_s
        deadline = time.monotonic() + timeout_s
        while (nxt := self.world_next_s) <= hold + 1e-9:
            if time.monotonic() >= deadline:
                raise LockstepTimeoutError(
                    f"the world did not reach its hold at {hold:.3f} s in {timeout_s} s"
                )
            time.sleep(POLL_S * 10)
        return nxt
