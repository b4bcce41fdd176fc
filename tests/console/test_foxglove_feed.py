"""The live Foxglove feed: a Foxglove WebSocket client sees netpen's channels and messages."""

from __future__ import annotations

import json
import math
import time

import pytest

pytest.importorskip("foxglove")
wsc = pytest.importorskip("websockets.sync.client")

from netpen.console.foxglove import FoxgloveFeed  # noqa: E402
from netpen.live.operator_link import OperatorLink  # noqa: E402
from netpen.scenario import default_scenario  # noqa: E402


def test_feed_advertises_and_publishes():
    link = OperatorLink(default_scenario(), clock=lambda: 1.0)
    link.info = {"beam_unit_vectors_d": [[0.9, 0.3, 0.3], [0.9, -0.3, 0.3]], "p_dvl_b_m": [0.2, 0.0, 0.1]}
    feed = FoxgloveFeed(port=0, say=lambda _: None, feed_hz=50.0)
    feed.attach(link)
    try:
        assert feed.port > 0
        link.event(1.0, "rejected", "hold: refused: no token")
        with wsc.connect(f"ws://127.0.0.1:{feed.port}", subprotocols=["foxglove.sdk.v1"]) as ws:
            topics: set[str] = set()
            deadline = time.monotonic() + 10.0
            while time.monotonic() < deadline and len(topics) < 3:
                msg = ws.recv(timeout=5.0)
                if isinstance(msg, str):
                    m = json.loads(msg)
                    if m.get("op") == "advertise":
                        topics |= {c["topic"] for c in m["channels"]}
        assert topics == {"/netpen/telemetry", "/netpen/dvl_beams", "/netpen/events"}
        for k in range(5):
            link.publish({"t_s": 1.0 + k, "d_est_m": 3.0, "range_1_m": 3.2, "range_2_m": math.nan})
            time.sleep(0.06)
        deadline = time.monotonic() + 5.0
        while feed.published < 3 and time.monotonic() < deadline:
            time.sleep(0.02)
        assert feed.published >= 3  # one scene and one telemetry message per new row
    finally:
        feed.close()
