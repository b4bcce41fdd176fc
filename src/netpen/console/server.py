"""The console's web server: a Starlette app on uvicorn in its own thread and asyncio loop.

The live runner's thread only publishes each tick's row to the
:class:`~netpen.live.operator_link.OperatorLink` (a dict assignment under a lock). Everything
else happens here, in the console's thread: a *hub* task samples the link's latest row and
new events at :data:`PUSH_HZ` (real time), turns them into one JSON text frame (encoded once,
whatever the number of viewers) and hands it to every telemetry websocket; the coverage map,
the DVL rate and the command acknowledgements are worked out here too.

Endpoints (docs/console.md):

``GET /``, ``/static/...``
    the page (HTML, JS, CSS shipped with the package; no build step, no network).
``GET /api/info``, ``GET /api/state``
    static run information; the latest row (JSON), for scripts.
``WS /ws/telemetry``
    read-only: a ``hello`` (info, history, events, coverage) then ``tick`` frames.
``POST /api/command``, ``WS /ws/command``
    commands (``{"kind", "value", "token"}``), checked by :mod:`netpen.console.security`
    then :meth:`OperatorLink.submit`; refusals go to :meth:`OperatorLink.reject`.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import math
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import asdict
from importlib import resources
from typing import Any

from netpen.console.security import is_loopback, new_token, origin_ok, token_ok

PUSH_HZ = 10.0  # frames per real second to every viewer
HISTORY_ROWS = 900  # kept for a viewer that connects late (90 s real)
KEPT_EVENTS = 500
CLIENT_QUEUE = 20  # frames queued per viewer before a slow one starts losing them
COVERAGE_HEADING_DEG = 5.0  # coverage map bins: net-normal heading x depth
COVERAGE_DEPTH_M = 0.5
FOLLOW_PHASES = ("follow", "step_depth")  # the vehicle is at stand-off, looking at the net
DVL_RATE_WINDOW_S = 3.0  # brain seconds over which the DVL report rate is measured
HEADING_KEYS = ("psi_est_rad", "yaw_est_rad", "yaw_rad")  # the first finite one is the heading
DEPTH_KEYS = ("depth_est_m", "depth_m", "down_m")
MAX_COMMAND_BYTES = 4096  # a command is a few dozen bytes; anything bigger is refused unread
MAX_JSON_DEPTH = 4  # {"value": [...]} is two deep
MAX_VALUE_ITEMS = 8  # manual takes four
MAX_TEXT_CHARS = 256  # a kind, a direction, a token, a cid
HTTP_FIELDS = frozenset({"kind", "value", "token", "override"})
WS_FIELDS = frozenset({"cid", "kind", "value", "override"})


class MalformedCommandError(ValueError):
    """A request that is not a command: answered 400 with this one-line reason."""


def _json_depth(text: str) -> int:
    """The deepest nesting of brackets outside strings (checked before the parser recurses)."""
    depth = deepest = 0
    in_string = escaped = False
    for ch in text:
        if in_string:
            if escaped:
                escaped = False
            elif ch == "\\":
                escaped = True
            elif ch == '"':
                in_string = False
        elif ch == '"':
            in_string = True
        elif ch in "[{":
            depth += 1
            deepest = max(deepest, depth)
        elif ch in "]}":
            depth -= 1
    return deepest


def _scalar_ok(v: Any) -> bool:
    if isinstance(v, str):
        return len(v) <= MAX_TEXT_CHARS
    return v is None or isinstance(v, bool | int | float)


def parse_command(data: bytes | str, fields: frozenset[str]) -> dict[str, Any]:
    """A command request's JSON object, checked for shape before anything reads its values.

    Parameters
    ----------
    data : bytes or str
        The request body or websocket message.
    fields : frozenset of str
        The keys allowed (``kind`` is required).

    Returns
    -------
    dict
        The object: ``kind`` a string, ``value`` null, a number, a string or a short list
        of numbers, ``override`` a bool, the rest short strings or numbers.

    Raises
    ------
    MalformedCommandError
        Too large, not UTF-8, not JSON, nested too deep, not an object, unknown keys, wrong
        types; the message says which (it never echoes the payload).
    """
    if len(data) > MAX_COMMAND_BYTES:
        raise MalformedCommandError(
            f"request too large ({len(data)} bytes; a command is at most {MAX_COMMAND_BYTES})"
        )
    try:
        text = data.decode("utf-8") if isinstance(data, bytes) else data
    except UnicodeDecodeError:
        raise MalformedCommandError("request is not UTF-8 text") from None
    if _json_depth(text) > MAX_JSON_DEPTH:
        raise MalformedCommandError(f"JSON nested deeper than {MAX_JSON_DEPTH} levels")
    try:
        body = json.loads(text)
    except (ValueError, RecursionError) as err:  # ValueError: bad JSON, an int too long to read
        raise MalformedCommandError(f"not JSON ({type(err).__name__})") from None
    if not isinstance(body, dict):
        raise MalformedCommandError('expected a JSON object {"kind": ..., "value": ...}')
    unknown = sorted(str(k)[:32] for k in body if k not in fields)
    if unknown:
        raise MalformedCommandError(
            f"unknown field(s) {', '.join(map(repr, unknown))}; known: {', '.join(sorted(fields))}"
        )
    kind = body.get("kind")
    if not isinstance(kind, str) or not 0 < len(kind) <= MAX_TEXT_CHARS:
        raise MalformedCommandError('"kind" must be a command name (a string)')
    value = body.get("value")
    if isinstance(value, list):
        if len(value) > MAX_VALUE_ITEMS or not all(_scalar_ok(v) and not isinstance(v, str) for v in value):
            raise MalformedCommandError(f'"value": a list must hold at most {MAX_VALUE_ITEMS} numbers')
    elif not _scalar_ok(value):
        raise MalformedCommandError('"value" must be null, a number, a short string or a list of numbers')
    if not isinstance(body.get("override", False), bool):
        raise MalformedCommandError('"override" must be true or false')
    for key in ("token", "cid"):
        if key in body and not (_scalar_ok(body[key]) and not isinstance(body[key], bool)):
            raise MalformedCommandError(f'"{key}" must be a short string or a number')
    return body


def _finite(v: Any) -> bool:
    return isinstance(v, int | float) and math.isfinite(v)


def clean_row(row: dict[str, Any] | None) -> dict[str, Any] | None:
    """A log row as JSON can carry it: NaN and infinities become None.

    Parameters
    ----------
    row : dict or None
        A tick's log row.

    Returns
    -------
    dict or None
        The same keys; floats that are not finite replaced by None.
    """
    if row is None:
        return None
    return {k: (v if not isinstance(v, float) or math.isfinite(v) else None) for k, v in row.items()}


def first_finite(row: dict[str, Any], keys: tuple[str, ...]) -> float | None:
    """The first of ``keys`` with a finite value in ``row``.

    Parameters
    ----------
    row : dict
        A (cleaned or raw) log row.
    keys : tuple of str
        Column names in order of preference.

    Returns
    -------
    float or None
        The value, or None when none is finite.
    """
    for k in keys:
        v = row.get(k)
        if _finite(v):
            return float(v)
    return None


def coverage_bin(row: dict[str, Any]) -> tuple[int, int] | None:
    """The coverage-map cell a tick sweeps: (net-normal heading bin, depth bin), or None.

    While following the net (phase in :data:`FOLLOW_PHASES`, an estimate in hand) the brain's
    ``psi_n_est_rad`` is the heading of the net normal it follows (``psi_d_rad`` less any
    deliberate heading offset, ``guidance.look_ahead_yaw_deg``): the patch of net abreast;
    the depth is the measured one when the log has it, else the depth
    reference. Telemetry only: no truth.

    Parameters
    ----------
    row : dict
        A tick's log row.

    Returns
    -------
    tuple of int or None
        ``(floor(heading_deg / 5), floor(depth_m / 0.5))``, heading in [0, 360) deg.
    """
    if row.get("phase") not in FOLLOW_PHASES or not _finite(row.get("d_est_m")):
        return None
    psi = row.get("psi_n_est_rad")
    depth = first_finite(row, DEPTH_KEYS)
    depth = depth if depth is not None else row.get("depth_d_m")
    if not (_finite(psi) and _finite(depth)):
        return None
    heading_deg = math.degrees(psi) % 360.0
    return int(heading_deg // COVERAGE_HEADING_DEG), int(math.floor(depth / COVERAGE_DEPTH_M))


SENT_AXES = (  # the axis, what was asked of the autopilot, what its mixer delivers for the sticks sent
    ("X", "cmd_x_n", "ardusub_x_n"),
    ("Y", "cmd_y_n", "ardusub_y_n"),
    ("Z", "cmd_z_n", "ardusub_z_n"),
    ("N", "cmd_n_nm", "ardusub_n_nm"),
)


def sent_thrust(row: dict[str, Any], authority_n) -> list[dict[str, Any]]:
    """Per axis, the share of the full-stick authority sent to the autopilot, and what was asked.

    The brain's allocation may ask more of an axis than a full stick gives (its own thrust model
    is not ArduSub's mixer), so the demand over the authority is not what is sent: the sticks
    are at most full. ``sent`` is what the mixer delivers for the sticks sent (``ardusub_*``,
    clamped to [-1, 1]); ``asked`` the demand, unclamped; ``saturated`` says the stick is at
    its end.

    Parameters
    ----------
    row : dict
        A tick's log row.
    authority_n : sequence of 4 float
        Full-stick authority [X N, Y N, Z N, N N m].

    Returns
    -------
    list of dict
        ``{"axis", "sent", "asked", "saturated"}`` for each axis with finite values.
    """
    out = []
    for (axis, asked_key, sent_key), full in zip(SENT_AXES, authority_n, strict=True):
        asked, sent = row.get(asked_key), row.get(sent_key)
        if not (_finite(asked) and _finite(full) and full > 0):
            continue
        asked_fraction = float(asked) / float(full)
        sent_fraction = float(sent) / float(full) if _finite(sent) else asked_fraction
        sent_fraction = max(-1.0, min(1.0, sent_fraction))
        out.append(
            {
                "axis": axis,
                "sent": sent_fraction,
                "asked": asked_fraction,
                "saturated": abs(asked_fraction) >= 0.99 or abs(sent_fraction) >= 0.99,
            }
        )
    return out


def _limits_info(link) -> dict[str, Any] | None:
    """The run's command limits for the page (infinite bounds as None)."""
    limits = getattr(link, "limits", None)
    if limits is None:
        return None
    return {
        k: (v if not isinstance(v, float) or math.isfinite(v) else None) for k, v in asdict(limits).items()
    }


class Hub:
    """The console thread's view of the run: samples the link, fans frames out to viewers.

    Parameters
    ----------
    link : OperatorLink
        The live run's link.
    push_hz : float
        Frames per real second.
    """

    def __init__(self, link, push_hz: float = PUSH_HZ):
        self.link = link
        self.period_s = 1.0 / push_hz
        self.clients: set[asyncio.Queue] = set()
        self.history: deque = deque(maxlen=HISTORY_ROWS)
        self.events: deque = deque(maxlen=KEPT_EVENTS)
        self.coverage: set[tuple[int, int]] = set()
        self.applied: dict[int, float] = {}  # command id -> brain time it was applied, s
        self.frames = 0
        self._n_events = 0
        self._seq = 0
        self._dvl: deque = deque()  # (t_s, dvl_reports) over the last DVL_RATE_WINDOW_S
        self._ticks: deque = deque()  # (wall monotonic s, seq) over the last 2 s real

    def _track(self, ev: dict[str, Any]) -> dict[str, Any] | None:
        """Note when a command was applied (events carry the command's id); None for events not
        to show (manual sticks come at 10 Hz while driving: in events.jsonl, not on screen)."""
        if ev.get("event") in ("command", "operator") and ev.get("kind") == "manual":
            return None
        if ev.get("event") == "operator" and "id" in ev:
            self.applied[int(ev["id"])] = float(ev["t_s"])
        return ev

    def sample(self) -> str:
        """One frame from the link's current state (called at ``push_hz`` in the console loop).

        Returns
        -------
        str
            The ``tick`` frame as JSON text.
        """
        seq, row = self.link.latest()
        total, new = self.link.events_since(self._n_events)
        self._n_events = total
        shown, applied = [], []
        for ev in new:
            ev = self._track(ev)
            if ev is None:
                continue
            shown.append(ev)
            self.events.append(ev)
            if ev.get("event") == "operator" and "id" in ev:
                applied.append({"id": ev["id"], "t_s": ev["t_s"]})
        frame: dict[str, Any] = {"type": "tick", "seq": seq, "events": shown, "applied": applied}
        now = time.monotonic()
        self._ticks.append((now, seq))
        while now - self._ticks[0][0] > 2.0:
            self._ticks.popleft()
        w0, s0 = self._ticks[0]
        frame["ticks_per_s"] = (seq - s0) / (now - w0) if now > w0 else None
        if row is not None and seq != self._seq:
            self._seq = seq
            clean = clean_row(row)
            self.history.append(clean)
            frame["row"] = clean
            frame["thrust_sent"] = sent_thrust(row, self.link.info.get("authority_n", (math.nan,) * 4))
            cell = coverage_bin(row)
            if cell is not None and cell not in self.coverage:
                self.coverage.add(cell)
                frame["coverage_new"] = [cell]
            t, n = row.get("t_s"), row.get("dvl_reports")
            if _finite(t) and _finite(n):
                self._dvl.append((t, n))
                while t - self._dvl[0][0] > DVL_RATE_WINDOW_S:
                    self._dvl.popleft()
                t0, n0 = self._dvl[0]
                frame["dvl_hz"] = (n - n0) / (t - t0) if t - t0 > 0.5 else None
        self.frames += 1
        return json.dumps(frame, default=str)

    def hello(self, can_command: bool, token_required: bool) -> str:
        """The first frame a viewer gets: static info and everything so far.

        Parameters
        ----------
        can_command : bool
            Whether the page may send commands without a token (loopback, no token set).
        token_required : bool
            Whether commands need a token.

        Returns
        -------
        str
            The ``hello`` frame as JSON text.
        """
        info = {k: v for k, v in self.link.info.items() if k != "scenario"}
        info["limits"] = _limits_info(self.link)
        return json.dumps(
            {
                "type": "hello",
                "info": info,
                "token_required": token_required,
                "can_command": can_command,
                "history": list(self.history),
                "events": list(self.events),
                "coverage": sorted(self.coverage),
                "coverage_bin": [COVERAGE_HEADING_DEG, COVERAGE_DEPTH_M],
                "applied": [{"id": k, "t_s": v} for k, v in self.applied.items()],
                "push_hz": 1.0 / self.period_s,
            },
            default=str,
        )

    async def run(self) -> None:
        """Sample and fan out until cancelled."""
        while True:
            text = self.sample()
            for q in list(self.clients):
                if q.full():  # a slow viewer loses its oldest frame, never blocks the others
                    with contextlib.suppress(asyncio.QueueEmpty):
                        q.get_nowait()
                q.put_nowait(text)
            await asyncio.sleep(self.period_s)


def create_app(link, token: str | None = None, loopback_bind: bool = True, push_hz: float = PUSH_HZ):
    """The console's Starlette app over ``link`` (module notes; security: :mod:`netpen.console.security`).

    Parameters
    ----------
    link : OperatorLink
        The live run's link (or anything with its methods).
    token : str or None
        The command token; None: commands need none.
    loopback_bind : bool
        The server listens on loopback only (the Host check against DNS rebinding).
    push_hz : float
        Telemetry frames per real second.

    Returns
    -------
    starlette.applications.Starlette
        The app; ``app.state.hub`` is its :class:`Hub`.
    """
    from starlette.applications import Starlette
    from starlette.requests import Request
    from starlette.responses import HTMLResponse, JSONResponse
    from starlette.routing import Mount, Route, WebSocketRoute
    from starlette.staticfiles import StaticFiles
    from starlette.websockets import WebSocket, WebSocketDisconnect

    hub = Hub(link, push_hz)
    static = resources.files("netpen.console") / "static"

    def who(conn) -> str:
        return f"console {conn.client.host if conn.client else '?'}"

    def check(conn, kind: str, given: str | None) -> str | None:
        """None when the command may go on, else the reason (also logged as a rejection)."""
        origin, host = conn.headers.get("origin"), conn.headers.get("host")
        if not origin_ok(origin, host, loopback_bind):
            reason = f"{kind}: refused: origin {origin!r} is not this console (host {host!r})"
        elif not token_ok(token, given):
            reason = f"{kind}: refused: {'no' if not given else 'wrong'} token (this console requires one)"
        else:
            return None
        link.reject(link.clock(), reason, who(conn))
        return reason

    async def index(request: Request):
        return HTMLResponse((static / "index.html").read_text(encoding="utf-8"))

    async def info(request: Request):
        return JSONResponse(
            json.loads(hub.hello(token is None, token is not None))["info"]
            | {"token_required": token is not None}
        )

    async def state(request: Request):
        seq, row = link.latest()
        return JSONResponse({"seq": seq, "row": clean_row(row)})

    async def read_body(request: Request) -> bytes:
        """The body, but no more than one byte past the limit (a huge one is never held)."""
        declared = request.headers.get("content-length", "")
        if declared.isdigit() and int(declared) > MAX_COMMAND_BYTES:
            raise MalformedCommandError(
                f"request too large ({declared} bytes; a command is at most {MAX_COMMAND_BYTES})"
            )
        body = b""
        async for chunk in request.stream():
            body += chunk
            if len(body) > MAX_COMMAND_BYTES:
                break
        return body

    async def command(request: Request):
        try:
            body = parse_command(await read_body(request), HTTP_FIELDS)
        except MalformedCommandError as err:
            # logged like any refusal, but only once it passed the origin check: a foreign page
            # must not be able to fill the log
            origin, host = request.headers.get("origin"), request.headers.get("host")
            if origin_ok(origin, host, loopback_bind):
                link.reject(link.clock(), f"malformed command: {err}", who(request))
            return JSONResponse({"ok": False, "error": f"malformed command: {err}"}, 400)
        given = request.headers.get("x-netpen-token") or body.get("token")
        refused = check(request, body["kind"], given if isinstance(given, str) else None)
        if refused is not None:
            return JSONResponse({"ok": False, "error": refused}, 403)
        res = link.submit(body["kind"], body.get("value"), who(request), body.get("override", False))
        return JSONResponse(res, 200 if res["ok"] else 422)

    async def telemetry(ws: WebSocket):
        await ws.accept()
        q: asyncio.Queue = asyncio.Queue(CLIENT_QUEUE)
        hub.clients.add(q)
        try:
            await ws.send_text(hub.hello(token is None, token is not None))
            while True:
                await ws.send_text(await q.get())
        except (WebSocketDisconnect, RuntimeError, OSError):
            pass
        finally:
            hub.clients.discard(q)

    async def command_ws(ws: WebSocket):
        origin, host = ws.headers.get("origin"), ws.headers.get("host")
        if not origin_ok(origin, host, loopback_bind):
            check(ws, "command websocket", None)
            await ws.close(code=4403)  # before accept: the handshake is answered 403
            return
        await ws.accept()
        given = ws.query_params.get("token")
        refused = check(ws, "command websocket", given)
        if refused is not None:
            await ws.send_json({"type": "refused", "error": refused})
            await ws.close(code=4401)
            return
        await ws.send_json({"type": "ready"})
        try:
            while True:
                data = await ws.receive()
                if data.get("type") == "websocket.disconnect":
                    break
                try:
                    msg = parse_command(data.get("text") or data.get("bytes") or b"", WS_FIELDS)
                except MalformedCommandError as err:
                    link.reject(link.clock(), f"malformed command: {err}", who(ws))
                    await ws.send_json(
                        {"type": "ack", "cid": None, "ok": False, "error": f"malformed command: {err}"}
                    )
                    continue
                res = link.submit(msg["kind"], msg.get("value"), who(ws), msg.get("override", False))
                await ws.send_json({"type": "ack", "cid": msg.get("cid"), **res})
        except (WebSocketDisconnect, RuntimeError):
            pass

    @contextlib.asynccontextmanager
    async def lifespan(app):
        task = asyncio.create_task(hub.run())
        try:
            yield
        finally:
            task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await task

    app = Starlette(
        routes=[
            Route("/", index),
            Route("/api/info", info),
            Route("/api/state", state),
            Route("/api/command", command, methods=["POST"]),
            WebSocketRoute("/ws/telemetry", telemetry),
            WebSocketRoute("/ws/command", command_ws),
            Mount("/static", StaticFiles(directory=str(static)), name="static"),
        ],
        lifespan=lifespan,
    )
    app.state.hub = hub
    return app


class Console:
    """The operator's console as a live-runner viewer: ``run_live(..., viewers=[Console()])``.

    :meth:`attach` starts the web server in a background thread (its own asyncio loop) on
    ``bind:port``; :meth:`close` stops it. On a non-loopback ``bind`` commands need a token
    (generated when not given, printed by :meth:`attach`); see docs/console.md.

    Parameters
    ----------
    bind : str
        Address to listen on (127.0.0.1: this machine only).
    port : int
        TCP port (0: one the OS picks; :attr:`port` tells which after :meth:`attach`).
    token : str or None
        Command token; None: none on loopback, a generated one on any other address.
    say : callable, optional
        Receives the start-up lines (the URL, the token); ``print`` by default.
    push_hz : float
        Telemetry frames per real second.
    """

    def __init__(
        self,
        bind: str = "127.0.0.1",
        port: int = 8765,
        token: str | None = None,
        say: Callable[[str], None] | None = None,
        push_hz: float = PUSH_HZ,
    ):
        if not 0 <= int(port) <= 65535:
            raise ValueError(f"console port must be 0..65535, got {port}")
        self.bind = bind
        self.port = int(port)
        self.loopback = is_loopback(bind)
        self.token = token if token else (None if self.loopback else new_token())
        self.say = say or print
        self.push_hz = push_hz
        self.app = None
        self.ready = threading.Event()  # set once serving, :attr:`port` and :attr:`url` final
        self._server = None
        self._thread: threading.Thread | None = None

    @property
    def url(self) -> str:
        """The page's address (with the token when one is required), for this machine."""
        host = "127.0.0.1" if self.bind in ("0.0.0.0", "::", "") else self.bind
        host = f"[{host}]" if ":" in host else host
        query = f"?token={self.token}" if self.token else ""
        return f"http://{host}:{self.port}/{query}"

    def attach(self, link) -> None:
        """Serve the console over ``link`` (called by the runner before the first tick).

        Parameters
        ----------
        link : OperatorLink
            The live run's link.

        Raises
        ------
        RuntimeError
            The server did not start (e.g. the port is taken).
        """
        import uvicorn

        self.app = create_app(link, self.token, self.loopback, self.push_hz)
        config = uvicorn.Config(
            self.app,
            host=self.bind,
            port=self.port,
            log_level="warning",
            access_log=False,
            lifespan="on",
            ws="websockets-sansio",
            ws_max_size=MAX_COMMAND_BYTES * 16,  # telemetry goes out; only commands come in
            timeout_graceful_shutdown=1,
        )
        self._server = uvicorn.Server(config)
        self._thread = threading.Thread(target=self._server.run, name="netpen-console", daemon=True)
        self._thread.start()
        deadline = time.monotonic() + 10.0
        while not self._server.started and self._thread.is_alive() and time.monotonic() < deadline:
            time.sleep(0.01)
        if not self._server.started:
            self.close()
            raise RuntimeError(f"console: could not serve on {self.bind}:{self.port}")
        self.port = self._server.servers[0].sockets[0].getsockname()[1]
        self.ready.set()
        self.say(f"console: {self.url}")
        if self.token:
            self.say(f"console: commands need the token {self.token} (viewing does not)")

    def close(self) -> None:
        """Stop the server and its thread (called by the runner at the end)."""
        if self._server is not None:
            self._server.should_exit = True
        if self._thread is not None:
            self._thread.join(timeout=5.0)
        self._thread = None


__all__ = [
    "Console",
    "Hub",
    "MalformedCommandError",
    "PUSH_HZ",
    "parse_command",
    "sent_thrust",
    "clean_row",
    "coverage_bin",
    "create_app",
    "first_finite",
]
