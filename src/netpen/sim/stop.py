"""Stopping a run on SIGINT or SIGTERM without corrupting what it wrote.

A signal arriving in the middle of a numba kernel, a Parquet write or a worker thread must not
unwind through them (an exception raised there can crash the interpreter or leave a half-written
file). So while a run goes, :func:`stop_on_signals` replaces the two handlers by one that only
notes the signal; the runner looks at the note between steps (the python engine) or between
chunks (the compiled engine), stops, closes its log and raises :class:`RunInterrupted`. The
previous handlers come back when the run ends, so a library caller keeps its own.

This module imports nothing heavy: the command line installs the handlers before it imports the
simulator (numba), so a signal during start-up is noted too.
"""

from __future__ import annotations

import multiprocessing
import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager

__all__ = ["RunInterrupted", "StopRequest", "active_request", "stop_on_signals"]

SIGNALS = (signal.SIGINT, signal.SIGTERM)


class StopRequest:
    """Which signal asked the run to stop, if one did.

    Attributes
    ----------
    signum : int or None
        The first signal received (``signal.SIGINT`` or ``signal.SIGTERM``); None: none yet.
    """

    def __init__(self) -> None:
        self.signum: int | None = None

    def __bool__(self) -> bool:
        return self.signum is not None

    @property
    def name(self) -> str:
        """str: The signal's name ("SIGINT"), or "" when none came."""
        return signal.Signals(self.signum).name if self.signum is not None else ""

    @property
    def exit_code(self) -> int:
        """int: The shell's code for a process ended by the signal: 128 + its number (130, 143)."""
        return 128 + int(self.signum) if self.signum is not None else 0

    def note(self, signum: int, frame=None) -> None:
        """The signal handler: keep the first signal, nothing else (safe anywhere).

        Parameters
        ----------
        signum : int
            The signal received.
        frame : frame, optional
            The interrupted frame (unused).
        """
        if self.signum is None:
            self.signum = signum


_active: StopRequest | None = None


def active_request() -> StopRequest | None:
    """The request of the :func:`stop_on_signals` block being run, if any.

    Returns
    -------
    StopRequest or None
        None outside such a block.
    """
    return _active


def _default_handler(signum: int):
    return signal.default_int_handler if signum == signal.SIGINT else signal.SIG_DFL


@contextmanager
def stop_on_signals() -> Iterator[StopRequest]:
    """Note SIGINT and SIGTERM instead of acting on them, for the block's duration.

    Nested blocks share the outer block's request (the command line's covers its run's). The
    handlers are installed only in the main thread of a main process, and only for a signal
    whose handler is still Python's default: a pool worker ignoring SIGINT (its parent ends it)
    or a host that handles SIGTERM itself keeps its own. Outside those the request stays empty.

    Yields
    ------
    StopRequest
        Set by the first signal; the previous handlers are restored when the block ends.
    """
    global _active
    if _active is not None:
        yield _active
        return
    request = StopRequest()
    previous = {}
    if threading.current_thread() is threading.main_thread() and multiprocessing.parent_process() is None:
        for signum in SIGNALS:
            if signal.getsignal(signum) is _default_handler(signum):
                previous[signum] = signal.signal(signum, request.note)
    _active = request
    try:
        yield request
    finally:
        _active = None
        for signum, handler in previous.items():
            signal.signal(signum, handler)


class RunInterrupted(KeyboardInterrupt):
    """A run stopped by SIGINT or SIGTERM, after closing its log (a KeyboardInterrupt, so a
    script calling :func:`netpen.simulate` in a loop stops as it did before).

    Parameters
    ----------
    request : StopRequest
        The signal that stopped it.
    stage : str
        When: "starting" (nothing simulated), "running" (the log holds what ran, the metrics
        cover it) or "reporting" (the run was complete; the figures and report were cut short).
    result : netpen.sim.runner.SimResult or None
        What ran (None when nothing did).
    out_dir : pathlib.Path or None
        The run folder.

    Attributes
    ----------
    signal_name : str
        "SIGINT" or "SIGTERM".
    exit_code : int
        130 for SIGINT, 143 for SIGTERM.
    stage, result, out_dir
        As given.
    """

    def __init__(self, request: StopRequest, stage: str, result=None, out_dir=None):
        self.signal_name = request.name
        self.exit_code = request.exit_code
        self.stage = stage
        self.result = result
        self.out_dir = out_dir
        super().__init__(f"{self.signal_name} while {stage}")
