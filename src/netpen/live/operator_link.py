"""Between the live runner's tick thread and whoever watches and commands (the console).

The runner *publishes* each tick's log row and the new events (a dict assignment and a
list append under a lock: the tick pays nothing for a viewer) and *takes* the commands
queued since the last tick. Viewers read the latest row and the events at their own
rate, in their own thread; commands go in through :meth:`OperatorLink.submit`, which
checks them against the scenario and the run's limits (:func:`netpen.operator_input.validate`
with :mod:`netpen.operator_limits`) and against the runner's state (after an abort, ``resume``
is refused until a re-arm), and answers at once: accepted (queued for the next tick, with an
id) or rejected (with the one-line reason). Every submission, accepted or not, becomes an
event, so the run's events.jsonl says who asked for what and what came of it.
"""

from __future__ import annotations

import itertools
import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from netpen.brain.operator import OperatorCommand
from netpen.operator_input import OperatorCommandError, validate
from netpen.operator_limits import operator_limits
from netpen.scenario import Scenario

MAX_EVENTS = 10_000  # kept for late viewers; older ones are in events.jsonl


@dataclass(frozen=True)
class Submitted:
    """A command accepted for the next tick.

    Attributes
    ----------
    id : int
        Its number in this run (1, 2, ...).
    command : OperatorCommand
        The checked command.
    t_received_s : float
        Brain clock when it arrived, s.
    override : bool
        Manual input with the operator's override held: the floor does not cut it.
    """

    id: int
    command: OperatorCommand
    t_received_s: float
    override: bool = False


class OperatorLink:
    """The live runner's exchange with viewers and operators (module notes).

    Parameters
    ----------
    scenario : Scenario
        The running scenario: commands are checked against it.
    clock : callable
        The brain's clock, s (the runner's scaled monotonic clock).
    """

    def __init__(self, scenario: Scenario, clock: Callable[[], float]):
        self.scenario = scenario
        self.clock = clock
        self._lock = threading.Lock()
        self._ids = itertools.count(1)
        self._queue: list[Submitted] = []
        self._row: dict[str, Any] | None = None
        self._seq = 0
        self._events: list[dict[str, Any]] = []
        self._n_events = 0  # including those dropped beyond MAX_EVENTS
        self.info: dict[str, Any] = {}
        self.rejected = 0
        self.limits = operator_limits(scenario)  # worked out once: every command is checked against it
        self._state = "waiting"  # the runner's word (runner.RUNNER_STATES or the phase)
        self._abort_latched = False
        self._rearm_queued = False  # an arm accepted while aborted, not applied yet

    # -- viewers and operators (any thread)
    def submit(
        self, kind: str, value: Any = None, source: str = "operator", override: bool = False
    ) -> dict[str, Any]:
        """Check a command and queue it for the next tick.

        Parameters
        ----------
        kind : str
            The command (:data:`netpen.brain.operator.COMMANDS`).
        value : object
            Its value as received (JSON).
        source : str
            Who sent it (e.g. ``console 127.0.0.1``).
        override : bool
            ``manual`` only: the operator holds the override, the floor does not cut the
            sticks (logged by the runner).

        Returns
        -------
        dict
            ``{"ok": True, "id": n, "t_s": ...}`` or ``{"ok": False, "error": "..."}``.
        """
        t = self.clock()
        try:
            cmd = validate(kind, value, self.scenario, source=source, limits=self.limits)
            if override is not False and (kind != "manual" or override is not True):
                raise OperatorCommandError("override: true with manual only")
            with self._lock:
                if kind == "resume" and self._abort_latched:
                    raise OperatorCommandError(
                        "resume: aborted: re-arm first"
                        + (" (the re-arm is queued)" if self._rearm_queued else "")
                    )
                if kind == "arm" and self._abort_latched:
                    self._rearm_queued = True
                sub = Submitted(next(self._ids), cmd, t, bool(override))
                self._queue.append(sub)
        except OperatorCommandError as err:
            label = kind if isinstance(kind, str) and len(kind) <= 40 else "command"
            self.reject(t, f"{label}: {err}" if not str(err).startswith(label) else str(err), source)
            return {"ok": False, "error": str(err), "t_s": t}
        self.event(
            t,
            "command",
            f"#{sub.id} {cmd.describe()}{' (override)' if sub.override else ''} from {source}: queued",
            id=sub.id,
            kind=cmd.kind,
        )
        return {"ok": True, "id": sub.id, "t_s": t}

    def reject(self, t_s: float, reason: str, source: str) -> None:
        """Log a refused command (bad value, missing token, wrong origin).

        Parameters
        ----------
        t_s : float
            Brain clock, s.
        reason : str
            Why, one line.
        source : str
            Who sent it.
        """
        self.rejected += 1
        self.event(t_s, "rejected", f"{reason} (from {source})")

    def latest(self) -> tuple[int, dict[str, Any] | None]:
        """The latest tick's row and its number (0 before the first tick).

        Returns
        -------
        seq : int
            Ticks published so far.
        row : dict or None
            The log row of the latest tick.
        """
        with self._lock:
            return self._seq, self._row

    def events_since(self, n: int) -> tuple[int, list[dict[str, Any]]]:
        """The events after the first ``n`` (those older than :data:`MAX_EVENTS` are dropped).

        Parameters
        ----------
        n : int
            How many the caller has seen.

        Returns
        -------
        total : int
            Events so far.
        new : list of dict
            Events ``n`` onward that are still kept.
        """
        with self._lock:
            first = self._n_events - len(self._events)
            return self._n_events, list(self._events[max(n - first, 0) :])

    def state(self) -> tuple[str, bool]:
        """The runner's state as last published.

        Returns
        -------
        state : str
            Its word (``following``, ``holding``, ``surfacing``, ``aborted``, ``disarmed``, ...).
        abort_latched : bool
            An abort holds until a re-arm.
        """
        with self._lock:
            return self._state, self._abort_latched

    # -- the runner (tick thread)
    def runner_state(self, state: str, abort_latched: bool) -> None:
        """The runner's state after a tick (``resume`` is refused while an abort is latched).

        Parameters
        ----------
        state : str
            The runner's word for the header.
        abort_latched : bool
            An abort holds until a re-arm.
        """
        with self._lock:
            self._state = state
            if not abort_latched:
                self._rearm_queued = False
            self._abort_latched = abort_latched

    def take(self) -> list[Submitted]:
        """The commands queued since the last call, in arrival order.

        Returns
        -------
        list of Submitted
            The accepted commands.
        """
        with self._lock:
            out, self._queue = self._queue, []
        return out

    def publish(self, row: dict[str, Any]) -> None:
        """This tick's log row (the viewers read the latest).

        Parameters
        ----------
        row : dict
            The tick's log row.
        """
        with self._lock:
            self._row = row
            self._seq += 1

    def event(self, t_s: float, event: str, detail: str = "", **extra: Any) -> None:
        """Record an event for the viewers (the runner also writes it to events.jsonl).

        Parameters
        ----------
        t_s : float
            Brain clock, s.
        event : str
            Kind (e.g. ``command``, ``rejected``, ``operator``, ``hold``).
        detail : str
            One line.
        **extra
            More fields (JSON-serialisable).
        """
        with self._lock:
            self._events.append({"t_s": t_s, "event": event, "detail": detail, **extra})
            self._n_events += 1
            if len(self._events) > MAX_EVENTS:
                del self._events[: len(self._events) - MAX_EVENTS]


__all__ = ["MAX_EVENTS", "OperatorLink", "Submitted"]
