"""Byte links with receive timestamps: TCP client, serial port, raw recorder and replay.

Every chunk read is paired with ``time.monotonic()`` taken as soon as it
arrived, so decoders downstream can time-stamp what they decode. Links never
interpret the bytes; :class:`RawRecorder` stores them as hex inside JSON lines
and :func:`read_recording` only decodes hex (nothing is evaluated or unpickled).
All waits are bounded by the caller's timeout.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import select
import socket
import time
from collections.abc import Iterator
from pathlib import Path
from typing import IO

from netpen.devices.framing import RejectCounter

Chunk = tuple[float, bytes]
# reconnect backoff of a device link, s: the first wait, doubling up to the cap (a few seconds,
# so a rebooted DVL is picked up quickly)
BACKOFF_INITIAL_S = 0.1
BACKOFF_MAX_S = 3.0


class TcpClientLink:
    """A TCP client that reconnects by itself, with exponential backoff.

    Parameters
    ----------
    host : str
        Address to connect to (tests use 127.0.0.1).
    port : int
        TCP port (Water Linked JSON: 16171).
    backoff_initial_s : float
        Wait before the first reconnection attempt after a failure or drop.
    backoff_max_s : float
        Cap of the doubling backoff (a few seconds, so a rebooted DVL is
        picked up quickly).
    connect_timeout_s : float
        Bound on one connection attempt.
    max_chunk : int
        Largest single ``recv``.
    max_chunks_per_read : int
        Bound on the chunks one ``read`` drains (keeps a flooding peer from
        holding the caller).
    clock : callable, optional
        The clock the backoff runs on, s (default ``time.monotonic``); a lock-step runner
        gives its simulated clock, so a DVL that returns is picked up at the same simulated
        time however fast the run goes. Waits and the connect timeout stay real.

    Attributes
    ----------
    counters : RejectCounter
        ``"connects"``, ``"connect_failures"``, ``"disconnects"``, ``"write_failures"``.
    """

    def __init__(
        self,
        host: str,
        port: int,
        backoff_initial_s: float = BACKOFF_INITIAL_S,
        backoff_max_s: float = BACKOFF_MAX_S,
        connect_timeout_s: float = 1.0,
        max_chunk: int = 65536,
        max_chunks_per_read: int = 64,
        clock=None,
    ) -> None:
        self.host, self.port = host, int(port)
        self._clock = clock if clock is not None else time.monotonic
        self.max_chunks_per_read = int(max_chunks_per_read)
        self.backoff_initial_s = float(backoff_initial_s)
        self.backoff_max_s = float(backoff_max_s)
        self.connect_timeout_s = float(connect_timeout_s)
        self.max_chunk = int(max_chunk)
        self.counters = RejectCounter()
        self._sock: socket.socket | None = None
        self._backoff_s = self.backoff_initial_s
        self._next_attempt = -math.inf  # time of the next allowed attempt (on clock)
        self._closed = False

    @property
    def connected(self) -> bool:
        """Whether a connection is up right now."""
        return self._sock is not None

    def _schedule_retry(self) -> None:
        self._next_attempt = self._clock() + self._backoff_s
        self._backoff_s = min(self.backoff_max_s, self._backoff_s * 2.0)

    def _drop(self) -> None:
        if self._sock is not None:
            with contextlib.suppress(OSError):
                self._sock.close()
            self._sock = None
            self.counters.count("disconnects")
            self._schedule_retry()

    def _try_connect(self, deadline: float) -> None:
        if self._closed or self._clock() < self._next_attempt:
            return
        timeout = max(0.01, min(self.connect_timeout_s, deadline - time.monotonic()))
        try:
            s = socket.create_connection((self.host, self.port), timeout=timeout)
        except OSError:
            self.counters.count("connect_failures")
            self._schedule_retry()
            return
        s.setblocking(False)
        self._sock = s
        self._backoff_s = self.backoff_initial_s
        self.counters.count("connects")

    def read(self, timeout_s: float) -> list[Chunk]:
        """Wait up to ``timeout_s`` for data, connecting or reconnecting as the backoff allows.

        Returns as soon as something arrived (with all that is immediately available), or at the
        timeout.

        Parameters
        ----------
        timeout_s : float
            Longest wait, s (negative counts as 0).

        Returns
        -------
        list of tuple of (float, bytes)
            ``(receive_time_monotonic_s, data)`` chunks, at most ``max_chunks_per_read``; empty on timeout.
        """
        deadline = time.monotonic() + max(0.0, float(timeout_s))
        out: list[Chunk] = []
        while not self._closed:
            if self._sock is None:
                self._try_connect(deadline)
                if self._sock is None:
                    wait = min(deadline - time.monotonic(), self._next_attempt - self._clock())
                    if time.monotonic() >= deadline:
                        break
                    time.sleep(max(0.0, min(wait, 0.05)))
                    continue
            remaining = deadline - time.monotonic()
            try:
                ready, _, _ = select.select([self._sock], [], [], max(0.0, remaining))
            except (OSError, ValueError):
                self._drop()
                continue
            if not ready:
                break
            try:
                data = self._sock.recv(self.max_chunk)
            except BlockingIOError:
                continue
            except OSError:
                self._drop()
                continue
            if not data:
                self._drop()
                if out:
                    break
                continue
            out.append((time.monotonic(), data))
            if len(out) >= self.max_chunks_per_read:
                break
            # Got data: drain what is already waiting, without waiting any longer.
            deadline = time.monotonic()
        return out

    def write(self, data: bytes, timeout_s: float = 1.0) -> bool:
        """Send all of ``data``.

        Parameters
        ----------
        data : bytes
            What to send.
        timeout_s : float
            Longest wait for the socket to accept it all, s.

        Returns
        -------
        bool
            True when all was sent; False if not connected, on timeout, or when the connection failed
            (it is then dropped and reconnected later).
        """
        if self._sock is None:
            return False
        deadline = time.monotonic() + timeout_s
        view = memoryview(bytes(data))
        while view:
            try:
                n = self._sock.send(view)
                view = view[n:]
            except BlockingIOError:
                if time.monotonic() >= deadline:
                    self.counters.count("write_failures")
                    return False
                select.select([], [self._sock], [], 0.05)
            except OSError:
                self.counters.count("write_failures")
                self._drop()
                return False
        return True

    def close(self) -> None:
        """Close for good (no more reconnection)."""
        self._closed = True
        if self._sock is not None:
            with contextlib.suppress(OSError):
                self._sock.close()
            self._sock = None

    def __enter__(self) -> TcpClientLink:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class SerialLink:
    """A serial port through pyserial's ``serial_for_url`` (``loop://`` works in tests).

    Parameters
    ----------
    url : str
        Device path (``/dev/ttyUSB0``) or pyserial URL.
    baudrate : int
        115200 for both Water Linked and the DVL1000's default.
    max_chunk : int
        Largest read after the first byte, bytes.

    Attributes
    ----------
    counters : RejectCounter
        ``"read_errors"``, ``"write_failures"``.
    """

    def __init__(self, url: str, baudrate: int = 115200, max_chunk: int = 65536) -> None:
        import serial  # pyserial; imported here so the codecs work without it

        self._serial_mod = serial
        self.port = serial.serial_for_url(url, baudrate=baudrate, timeout=0)
        self.max_chunk = int(max_chunk)
        self.counters = RejectCounter()

    def read(self, timeout_s: float) -> list[Chunk]:
        """Wait up to ``timeout_s`` for a first byte, then take what is waiting.

        Parameters
        ----------
        timeout_s : float
            Longest wait, s.

        Returns
        -------
        list of tuple of (float, bytes)
            One ``(receive_time_monotonic_s, data)`` chunk, or empty on timeout or a port error.
        """
        try:
            self.port.timeout = max(0.0, float(timeout_s))
            first = self.port.read(1)
            if not first:
                return []
            t = time.monotonic()
            self.port.timeout = 0
            rest = self.port.read(min(self.max_chunk, max(0, self.port.in_waiting)))
        except (self._serial_mod.SerialException, OSError):
            self.counters.count("read_errors")
            return []
        return [(t, bytes(first) + bytes(rest))]

    def write(self, data: bytes) -> bool:
        """Write ``data`` and flush.

        Parameters
        ----------
        data : bytes
            What to send.

        Returns
        -------
        bool
            False on a port error.
        """
        try:
            self.port.write(bytes(data))
            self.port.flush()
        except (self._serial_mod.SerialException, OSError):
            self.counters.count("write_failures")
            return False
        return True

    def close(self) -> None:
        """Close the port."""
        with contextlib.suppress(self._serial_mod.SerialException, OSError):
            self.port.close()

    def __enter__(self) -> SerialLink:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class RawRecorder:
    """Append every received chunk with its receive time to a JSON-lines file.

    Each line is ``{"t": <receive_time_s>, "hex": "<payload>"}`` (optionally with
    a ``"src"`` tag), flushed as it is written so a crash loses at most the line
    being written.

    Parameters
    ----------
    path : str or Path
        File to append to (created if missing).
    source : str or None
        Optional tag stored on every line (e.g. ``"dvl-json"``).
    fsync : bool
        Also ``os.fsync`` after each line (slower; for power-loss safety).
    """

    def __init__(self, path: str | Path, source: str | None = None, fsync: bool = False) -> None:
        self.path = Path(path)
        self.source = source
        self.fsync = fsync
        self._f: IO[str] | None = open(self.path, "a", encoding="ascii")  # noqa: SIM115 - closed in close()
        self.count = 0

    def record(self, receive_time_s: float, data: bytes) -> None:
        """Append one chunk as a JSON line.

        Parameters
        ----------
        receive_time_s : float
            When it arrived (the link's monotonic receive time), s.
        data : bytes
            The chunk, stored as hex.

        Raises
        ------
        ValueError
            If the recorder is closed.
        """
        if self._f is None:
            raise ValueError("recorder is closed")
        obj: dict[str, object] = {"t": float(receive_time_s), "hex": bytes(data).hex()}
        if self.source is not None:
            obj["src"] = self.source
        self._f.write(json.dumps(obj) + "\n")
        self._f.flush()
        if self.fsync:
            os.fsync(self._f.fileno())
        self.count += 1

    def record_all(self, chunks: list[Chunk]) -> list[Chunk]:
        """Record each chunk and hand the list back (so it can wrap ``link.read``).

        Parameters
        ----------
        chunks : list of tuple of (float, bytes)
            ``(receive_time_s, data)`` chunks.

        Returns
        -------
        list of tuple of (float, bytes)
            ``chunks``, unchanged.
        """
        for t, b in chunks:
            self.record(t, b)
        return chunks

    def close(self) -> None:
        """Close the file."""
        if self._f is not None:
            self._f.close()
            self._f = None

    def __enter__(self) -> RawRecorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def read_recording(path: str | Path, counters: RejectCounter | None = None) -> Iterator[Chunk]:
    """Read a :class:`RawRecorder` file back, in order.

    Lines that are not valid records (truncated last line, bad hex, wrong types) are skipped and
    counted. Never raises on content (a missing file still raises ``FileNotFoundError``).

    Parameters
    ----------
    path : str or pathlib.Path
        The recording.
    counters : RejectCounter, optional
        Counts skipped lines under ``"bad_lines"``.

    Yields
    ------
    tuple of (float, bytes)
        ``(receive_time_s, data)`` of each recorded chunk.
    """
    with open(path, encoding="ascii", errors="replace") as f:
        for line in f:
            try:
                obj = json.loads(line)
                t = obj["t"]
                if isinstance(t, bool) or not isinstance(t, int | float) or not math.isfinite(t):
                    raise ValueError("bad time")
                data = bytes.fromhex(obj["hex"])
            except (ValueError, KeyError, TypeError, RecursionError):
                if counters is not None:
                    counters.count("bad_lines")
                continue
            yield float(t), data
