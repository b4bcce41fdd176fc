"""A small TCP device server: many clients, broadcast output, per-client input handling.

One thread per server, one ``selectors`` loop: it accepts clients, reads what they
send (handed to ``on_data`` on that thread) and writes what :meth:`TcpDeviceServer.broadcast`
or :meth:`TcpDeviceServer.send_to` queued. Sockets never block: a client that stops
reading has its backlog capped at ``max_backlog_bytes`` (newer output to it is
dropped and counted, as a real device's TCP buffer overflows), so a stuck client
cannot stall the simulation or the other clients. The loop waits at most
``poll_s`` real seconds, so :meth:`close` returns promptly.
"""

from __future__ import annotations

import contextlib
import logging
import selectors
import socket
import threading
from collections.abc import Callable
from dataclasses import dataclass, field

__all__ = ["TcpClient", "TcpDeviceServer"]

log = logging.getLogger("netpen.sil")

RECV_BYTES = 65536


@dataclass(eq=False)
class TcpClient:
    """One connected client. ``state`` is for the device's own per-client parser."""

    sock: socket.socket
    address: tuple
    out: bytearray = field(default_factory=bytearray)
    dropped_bytes: int = 0
    state: object = None


class TcpDeviceServer:
    """Listening TCP socket plus its serving thread.

    Parameters
    ----------
    name : str
        Device name for logs and the thread.
    host, port : str, int
        Where to listen; port 0 picks a free port (:attr:`port`).
    on_data : callable or None
        ``on_data(client, data)`` for bytes a client sent (on the server thread); it must
        not raise (an exception is logged and counted in :attr:`handler_errors`).
    on_connect : callable or None
        ``on_connect(client)`` when a client connects (set up ``client.state``).
    max_clients : int
        Further connections are accepted and closed at once.
    max_backlog_bytes : int
        Unsent bytes kept per client.
    poll_s : float
        Longest real-time wait of the loop, s.
    """

    def __init__(
        self,
        name: str,
        host: str,
        port: int,
        on_data: Callable[[TcpClient, bytes], None] | None = None,
        on_connect: Callable[[TcpClient], None] | None = None,
        max_clients: int = 16,
        max_backlog_bytes: int = 1 << 20,
        poll_s: float = 0.02,
    ):
        self.name = name
        self.on_data = on_data
        self.on_connect = on_connect
        self.max_clients = int(max_clients)
        self.max_backlog_bytes = int(max_backlog_bytes)
        self.poll_s = float(poll_s)
        self.handler_errors = 0
        self.refused_clients = 0
        self.connections = 0
        family = socket.AF_INET6 if ":" in host else socket.AF_INET
        sock = socket.socket(family, socket.SOCK_STREAM)
        try:
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            sock.bind((host, int(port)))
            sock.listen(8)
            sock.setblocking(False)
        except OSError:
            sock.close()
            raise
        self._sock = sock
        self.host = host
        self.port = sock.getsockname()[1]
        self._lock = threading.Lock()
        self._write_lock = threading.Lock()
        self._clients: dict[socket.socket, TcpClient] = {}
        self._wake_r, self._wake_w = socket.socketpair()
        self._wake_r.setblocking(False)
        self._wake_w.setblocking(False)
        self._sel = selectors.DefaultSelector()
        self._sel.register(self._sock, selectors.EVENT_READ, "listen")
        self._sel.register(self._wake_r, selectors.EVENT_READ, "wake")
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=f"sil-{name}", daemon=True)
        self._thread.start()

    # ------------------------------------------------------------------ output

    @property
    def client_count(self) -> int:
        """Number of connected clients."""
        with self._lock:
            return len(self._clients)

    def broadcast(self, data: bytes) -> None:
        """Queue ``data`` for every connected client (any thread).

        A client whose backlog would exceed ``max_backlog_bytes`` drops the whole of ``data``.

        Parameters
        ----------
        data : bytes
            A whole record or line.
        """
        with self._lock:
            for c in self._clients.values():
                self._queue(c, data)
        self._wake()

    def send_to(self, client: TcpClient, data: bytes) -> None:
        """Queue ``data`` for one client (any thread); nothing if it has disconnected.

        Parameters
        ----------
        client : TcpClient
            The client.
        data : bytes
            A whole record or line.
        """
        with self._lock:
            if client.sock in self._clients:
                self._queue(client, data)
        self._wake()

    def _queue(self, c: TcpClient, data: bytes) -> None:
        if len(c.out) + len(data) > self.max_backlog_bytes:
            c.dropped_bytes += len(data)  # a whole record or line, never half of one
        else:
            c.out += data

    def _wake(self) -> None:
        with contextlib.suppress(OSError):  # the pipe is full: the loop is awake anyway
            self._wake_w.send(b"\0")

    # ------------------------------------------------------------------ lifecycle

    def close(self, timeout_s: float = 0.5) -> None:
        """Stop the thread, close every socket (idempotent).

        Parameters
        ----------
        timeout_s : float, optional
            Longest real-time wait for the serving thread to end, s.
        """
        self._stop.set()
        self._wake()
        if self._thread.is_alive():
            self._thread.join(timeout_s)
        with self._lock:
            clients = list(self._clients.values())
            self._clients.clear()
        for c in clients:
            with contextlib.suppress(OSError):
                c.sock.close()
        for s in (self._sock, self._wake_r, self._wake_w):
            with contextlib.suppress(OSError):
                s.close()
        with contextlib.suppress(Exception):
            self._sel.close()

    # ------------------------------------------------------------------ loop

    def _run(self) -> None:
        while not self._stop.is_set():
            self._update_interest()
            try:
                events = self._sel.select(self.poll_s)
            except (OSError, ValueError):
                break  # closed under us
            for key, mask in events:
                if key.data == "listen":
                    self._accept()
                elif key.data == "wake":
                    with contextlib.suppress(OSError):
                        while self._wake_r.recv(4096):
                            pass
                else:
                    c: TcpClient = key.data
                    if mask & selectors.EVENT_READ:
                        self._read(c)
                    if mask & selectors.EVENT_WRITE:
                        self._write(c)
            for c in self._pending_clients():
                self._write(c)

    def _pending_clients(self) -> list[TcpClient]:
        with self._lock:
            return [c for c in self._clients.values() if c.out]

    def _update_interest(self) -> None:
        with self._lock:
            items = list(self._clients.values())
        for c in items:
            want = selectors.EVENT_READ | (selectors.EVENT_WRITE if c.out else 0)
            with contextlib.suppress(KeyError, ValueError, OSError):
                if self._sel.get_key(c.sock).events != want:
                    self._sel.modify(c.sock, want, c)

    def _accept(self) -> None:
        for _ in range(8):  # bounded: a connection flood cannot starve the output
            try:
                sock, addr = self._sock.accept()
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                return
            if self.client_count >= self.max_clients:
                self.refused_clients += 1
                sock.close()
                continue
            sock.setblocking(False)
            with contextlib.suppress(OSError):
                sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            c = TcpClient(sock, addr)
            if self.on_connect is not None:
                try:
                    self.on_connect(c)
                except Exception:
                    self.handler_errors += 1
                    log.exception("%s: connect handler failed", self.name)
            with self._lock:
                self._clients[sock] = c
            self._sel.register(sock, selectors.EVENT_READ, c)
            self.connections += 1
            log.info("%s: client %s connected", self.name, addr)

    def _drop(self, c: TcpClient) -> None:
        with self._lock:
            self._clients.pop(c.sock, None)
        with contextlib.suppress(KeyError, ValueError):
            self._sel.unregister(c.sock)
        with contextlib.suppress(OSError):
            c.sock.close()
        log.info("%s: client %s disconnected", self.name, c.address)

    def _read(self, c: TcpClient) -> None:
        try:
            data = c.sock.recv(RECV_BYTES)
        except (BlockingIOError, InterruptedError):
            return
        except OSError:
            self._drop(c)
            return
        if not data:
            self._drop(c)
            return
        if self.on_data is not None:
            try:
                self.on_data(c, data)
            except Exception:
                self.handler_errors += 1
                log.exception("%s: input handler failed", self.name)

    def flush(self) -> None:
        """Hand every client's queued output to its socket now, from the calling thread.

        A lock-step world calls it after each step, so a step's records are in the kernel (and,
        on loopback, in the client's socket) before the world says the step is done. What a
        client's full socket does not take stays queued for the server thread.
        """
        for c in self._pending_clients():
            self._write(c, drop=False)

    def _write(self, c: TcpClient, drop: bool = True) -> None:
        with self._write_lock:  # two writers (flush and the loop) must not send the same bytes
            with self._lock:
                if c.sock not in self._clients or not c.out:
                    return
                chunk = bytes(c.out)
            try:
                n = c.sock.send(chunk)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                if drop:  # the loop drops it (the selector is the loop's)
                    self._drop(c)
                return
            with self._lock:
                del c.out[:n]
