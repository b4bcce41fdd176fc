"""A live Foxglove WebSocket feed of a run (``netpen live --foxglove``), through the foxglove SDK.

Like the console, a viewer of the run's :class:`~netpen.live.operator_link.OperatorLink`
(``attach``/``close``) that samples the latest row at :data:`FEED_HZ` in its own thread, so
the tick pays nothing. Channels, each on its own :class:`foxglove.Context` (no global state):

``/netpen/telemetry``
    the log row as JSON (NaN as null): plot any column in Foxglove's Plot panel.
``/netpen/dvl_beams``
    ``foxglove.SceneUpdate`` in frame ``base_link`` ({b}): a line from the DVL to each
    valid beam's hit, and the estimated net line at ``d_est`` (as in the console's top view).
``/netpen/events``
    ``foxglove.Log``: the run's events (mission, operator, refusals) as they happen.

Binds 127.0.0.1 only: it carries no commands, but neither has it any access control.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable

from netpen.console.server import clean_row

FEED_HZ = 10.0


class FoxgloveFeed:
    """Serve a run to Foxglove over its WebSocket protocol (module notes).

    Parameters
    ----------
    port : int
        TCP port on 127.0.0.1 (0: any free one; :attr:`port` after :meth:`attach`).
    say : callable, optional
        Receives the start-up line.
    feed_hz : float
        Samples per real second.
    """

    def __init__(self, port: int = 8766, say: Callable[[str], None] | None = None, feed_hz: float = FEED_HZ):
        self.port = int(port)
        self.say = say or print
        self.period_s = 1.0 / feed_hz
        self.published = 0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._server = None
        self._context = None

    def attach(self, link) -> None:
        """Start the server and the sampling thread over ``link``.

        Parameters
        ----------
        link : OperatorLink
            The live run's link.
        """
        import foxglove
        from foxglove.channels import LogChannel, SceneUpdateChannel

        ctx = self._context = foxglove.Context()  # kept: its channels close when it is collected
        self._server = foxglove.start_server(name="netpen", host="127.0.0.1", port=self.port, context=ctx)
        self.port = self._server.port
        row_schema = foxglove.Schema(  # a schemaless JSON channel is not advertised
            name="netpen.LogRow", encoding="jsonschema", data=b'{"type": "object"}'
        )
        channels = (
            foxglove.Channel("/netpen/telemetry", schema=row_schema, message_encoding="json", context=ctx),
            SceneUpdateChannel("/netpen/dvl_beams", context=ctx),
            LogChannel("/netpen/events", context=ctx),
        )
        self._thread = threading.Thread(
            target=self._run, args=(link, *channels), name="netpen-foxglove", daemon=True
        )
        self._thread.start()
        self.say(f"foxglove: ws://127.0.0.1:{self.port} (open in Foxglove: Open connection)")

    def _run(self, link, telemetry, beams, events) -> None:
        from foxglove.messages import (
            Color,
            LinePrimitive,
            LinePrimitiveLineType,
            Log,
            LogLevel,
            Point3,
            SceneEntity,
            SceneUpdate,
            Timestamp,
        )

        info = link.info
        u_d = info.get("beam_unit_vectors_d", [])
        p = info.get("p_dvl_b_m", [0.0, 0.0, 0.0])
        seen_seq = n_events = 0
        while not self._stop.wait(self.period_s):
            seq, row = link.latest()
            now_ns = time.time_ns()
            stamp = Timestamp(sec=now_ns // 1_000_000_000, nsec=now_ns % 1_000_000_000)
            total, new = link.events_since(n_events)
            n_events = total
            for ev in new:
                level = (
                    LogLevel.Warning if ev.get("event") in ("rejected", "hold", "abort") else LogLevel.Info
                )
                events.log(
                    Log(timestamp=stamp, level=level, message=f"{ev['event']}: {ev.get('detail', '')}",
                        name="netpen", file="", line=0)
                )  # fmt: skip
            if row is None or seq == seen_seq:
                continue
            seen_seq = seq
            telemetry.log(clean_row(row), log_time=now_ns)
            points = []
            for j, u in enumerate(u_d):
                r = row.get(f"range_{j + 1}_m", math.nan)
                if isinstance(r, float) and math.isfinite(r):
                    points += [Point3(x=p[0], y=p[1], z=p[2])]
                    points += [Point3(x=p[0] + r * u[0], y=p[1] + r * u[1], z=p[2] + r * u[2])]
            lines = [
                LinePrimitive(
                    type=LinePrimitiveLineType.LineList, points=points, thickness=0.03,
                    color=Color(r=1.0, g=0.7, b=0.25, a=1.0),
                )
            ]  # fmt: skip
            d = row.get("d_est_m", math.nan)
            if isinstance(d, float) and math.isfinite(d):
                lines.append(
                    LinePrimitive(
                        type=LinePrimitiveLineType.LineStrip,
                        points=[Point3(x=d, y=-5.0, z=0.0), Point3(x=d, y=5.0, z=0.0)],
                        thickness=0.06, color=Color(r=0.25, g=0.7, b=1.0, a=1.0),
                    )
                )  # fmt: skip
            beams.log(
                SceneUpdate(
                    entities=[SceneEntity(timestamp=stamp, frame_id="base_link", id="dvl", lines=lines)]
                ),
                log_time=now_ns,
            )
            self.published += 1

    def close(self) -> None:
        """Stop the sampling thread and the server."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
        if self._server is not None:
            self._server.stop()
            self._server = None


__all__ = ["FEED_HZ", "FoxgloveFeed"]
