"""The console's app without a run: token and Origin checks, command routing, telemetry frames.

A real :class:`~netpen.live.operator_link.OperatorLink` over the default scenario stands in for
the run (nothing ticks: commands stay queued, and :meth:`take` shows what the brain would get).
"""

from __future__ import annotations

import json
import math
import warnings

import pytest

pytest.importorskip("starlette")
pytest.importorskip("httpx")

from starlette.exceptions import StarletteDeprecationWarning  # noqa: E402

with warnings.catch_warnings():  # starlette's note that it prefers httpx2 over httpx
    warnings.simplefilter("ignore", StarletteDeprecationWarning)
    from starlette.testclient import TestClient  # noqa: E402
from starlette.websockets import WebSocketDisconnect  # noqa: E402

from netpen.console import Console, create_app  # noqa: E402
from netpen.console.security import is_loopback, origin_ok, token_ok  # noqa: E402
from netpen.console.server import clean_row, coverage_bin  # noqa: E402
from netpen.live.operator_link import OperatorLink  # noqa: E402
from netpen.scenario import default_scenario  # noqa: E402

HOST = "testserver"  # TestClient's Host header
TOKEN = "s3cret-token"


def _link() -> OperatorLink:
    link = OperatorLink(default_scenario(), clock=lambda: 12.5)
    link.info = {"name": "test", "task": "net_following", "rate": 1.0, "n_thrusters": 6, "scenario": {}}
    return link


def _rejections(link: OperatorLink) -> list[dict]:
    return [e for e in link.events_since(0)[1] if e["event"] == "rejected"]


def test_loopback_and_tokens():
    assert (
        is_loopback("127.0.0.1") and is_loopback("::1") and is_loopback("[::1]") and is_loopback("localhost")
    )
    assert is_loopback("127.1.2.3")
    assert not is_loopback("0.0.0.0") and not is_loopback("192.168.1.10") and not is_loopback("example.org")
    assert token_ok(None, None) and token_ok(None, "anything")
    assert token_ok("abc", "abc") and not token_ok("abc", "abd") and not token_ok("abc", None)
    assert not token_ok("abc", "")


def test_origin_rules():
    # the page this server served
    assert origin_ok("http://127.0.0.1:8765", "127.0.0.1:8765", loopback_bind=True)
    assert origin_ok(None, "127.0.0.1:8765", loopback_bind=True)  # a script, not a browser
    # another site in the operator's browser
    assert not origin_ok("http://evil.example", "127.0.0.1:8765", loopback_bind=True)
    assert not origin_ok("http://127.0.0.1:9999", "127.0.0.1:8765", loopback_bind=True)
    assert not origin_ok("null", "127.0.0.1:8765", loopback_bind=True)
    # DNS rebinding: both name the attacker's host, which resolves to 127.0.0.1
    assert not origin_ok("http://evil.example:8765", "evil.example:8765", loopback_bind=True)
    # on a LAN bind the served host is whatever the operator typed
    assert origin_ok("http://rov-laptop.local:8765", "rov-laptop.local:8765", loopback_bind=False)
    assert origin_ok("http://10.0.0.5", "10.0.0.5:80", loopback_bind=False)
    assert not origin_ok("https://10.0.0.5", "10.0.0.5:80", loopback_bind=False)


def test_console_token_default():
    assert Console("127.0.0.1").token is None
    lan = Console("0.0.0.0")
    assert lan.token and len(lan.token) >= 20 and lan.token in lan.url
    assert Console("0.0.0.0").token != lan.token
    assert Console("0.0.0.0", token="given").token == "given"
    with pytest.raises(ValueError):
        Console(port=70000)


def test_commands_route_to_the_link_on_loopback():
    link = _link()
    with TestClient(create_app(link, None, loopback_bind=False)) as client:
        r = client.post("/api/command", json={"kind": "set_distance", "value": 2.5})
        assert r.status_code == 200 and r.json()["ok"] and r.json()["id"] == 1
        r = client.post("/api/command", json={"kind": "hold"})
        assert r.status_code == 200 and r.json()["id"] == 2
        r = client.post("/api/command", json={"kind": "set_distance", "value": -1})
        assert r.status_code == 422 and not r.json()["ok"]
        assert r.json()["error"].startswith("guidance.distance_m")  # the schema's message, verbatim
        r = client.post("/api/command", content=b"not json", headers={"content-type": "application/json"})
        assert r.status_code == 400
    taken = link.take()
    assert [(s.command.kind, s.command.value) for s in taken] == [("set_distance", 2.5), ("hold", None)]
    assert all(s.command.source.startswith("console ") for s in taken)


def test_token_is_required_and_refusals_are_logged():
    link = _link()
    with TestClient(create_app(link, TOKEN, loopback_bind=False)) as client:
        r = client.post("/api/command", json={"kind": "hold"})
        assert r.status_code == 403 and "no token" in r.json()["error"]
        r = client.post("/api/command", json={"kind": "hold", "token": "wrong"})
        assert r.status_code == 403 and "wrong token" in r.json()["error"]
        r = client.post("/api/command", json={"kind": "abort"}, headers={"X-Netpen-Token": TOKEN})
        assert r.status_code == 200 and r.json()["ok"]
        r = client.post("/api/command", json={"kind": "hold", "token": TOKEN})
        assert r.status_code == 200 and r.json()["ok"]
        # read-only viewers need no token
        assert client.get("/").status_code == 200 and "netpen console" in client.get("/").text
        assert client.get("/static/console.js").status_code == 200
        info = client.get("/api/info").json()
        assert info["token_required"] is True and "scenario" not in info
        assert client.get("/api/state").json() == {"seq": 0, "row": None}
    assert [s.command.kind for s in link.take()] == ["abort", "hold"]
    rej = _rejections(link)
    assert len(rej) == 2 and link.rejected == 2
    assert "no token" in rej[0]["detail"] and "wrong token" in rej[1]["detail"]
    assert all(e["t_s"] == 12.5 and "console" in e["detail"] for e in rej)


def test_foreign_origin_is_refused_even_with_the_token():
    link = _link()
    with TestClient(create_app(link, TOKEN, loopback_bind=False)) as client:
        r = client.post(
            "/api/command", json={"kind": "hold", "token": TOKEN}, headers={"Origin": "http://evil.example"}
        )
        assert r.status_code == 403 and "origin" in r.json()["error"]
        r = client.post(
            "/api/command", json={"kind": "hold", "token": TOKEN}, headers={"Origin": f"http://{HOST}"}
        )
        assert r.status_code == 200
        with (
            pytest.raises(WebSocketDisconnect),
            client.websocket_connect(
                f"/ws/command?token={TOKEN}", headers={"Origin": "http://evil.example"}
            ) as ws,
        ):
            ws.receive_json()
    assert [s.command.kind for s in link.take()] == ["hold"]
    assert len(_rejections(link)) == 2


def test_command_websocket():
    link = _link()
    with TestClient(create_app(link, TOKEN, loopback_bind=False)) as client:
        with client.websocket_connect("/ws/command") as ws:  # no token: told why, then closed
            msg = ws.receive_json()
            assert msg["type"] == "refused" and "no token" in msg["error"]
            with pytest.raises(WebSocketDisconnect):
                ws.receive_json()
        with client.websocket_connect(f"/ws/command?token={TOKEN}") as ws:
            assert ws.receive_json()["type"] == "ready"
            ws.send_json({"cid": 7, "kind": "manual", "value": [0.5, 0, 0, 0]})
            ack = ws.receive_json()
            assert ack["cid"] == 7 and ack["ok"] and ack["id"] == 1
            ws.send_json({"cid": 8, "kind": "manual", "value": [2, 0, 0, 0]})
            ack = ws.receive_json()
            assert ack["cid"] == 8 and not ack["ok"] and "[-1, 1]" in ack["error"]
            ws.send_json({"cid": 9, "kind": "set_direction", "value": "port"})
            assert ws.receive_json()["ok"]
    taken = link.take()
    assert [s.command.kind for s in taken] == ["manual", "set_direction"]
    assert taken[0].command.value == (0.5, 0.0, 0.0, 0.0)
    assert len(_rejections(link)) == 2  # the tokenless websocket and the bad stick value


def _row(t_s: float, seq_phase: str = "follow", **extra) -> dict:
    row = {"t_s": t_s, "phase": seq_phase, "d_est_m": 3.0, "ye_est_m": 0.0, "psi_d_rad": math.pi / 2}
    row["psi_n_est_rad"] = row["psi_d_rad"]
    row.update({"depth_d_m": 6.0, "dvl_reports": 5.0 * t_s, "range_1_m": math.nan, "yaw_rad": math.nan})
    row.update(extra)
    return row


def test_hub_frames_acks_coverage_and_dvl_rate():
    link = _link()
    app = create_app(link, None, loopback_bind=True)
    hub = app.state.hub
    link.publish(_row(10.0))
    frame = json.loads(hub.sample())
    assert frame["row"]["range_1_m"] is None and frame["row"]["d_est_m"] == 3.0  # NaN -> null
    assert frame["coverage_new"] == [[18, 12]]  # 90 deg / 5, 6 m / 0.5
    res = link.submit("set_distance", 2.5, "console 127.0.0.1")
    manual = link.submit("manual", [0.2, 0, 0, 0], "console 127.0.0.1")
    # what the runner writes when it applies them at the next tick
    link.event(
        10.1,
        "operator",
        "set_distance 2.5 from console 127.0.0.1: applied",
        id=res["id"],
        kind="set_distance",
    )
    link.event(10.1, "operator", "manual ... applied", id=manual["id"], kind="manual")
    link.publish(_row(12.0))
    frame = json.loads(hub.sample())
    assert frame["applied"] == [{"id": res["id"], "t_s": 10.1}]
    assert [e["event"] for e in frame["events"]] == ["command", "operator"]  # manual ones not shown
    assert abs(frame["dvl_hz"] - 5.0) < 1e-9
    assert "coverage_new" not in frame  # the same cell
    frame = json.loads(hub.sample())  # no new tick: no row
    assert "row" not in frame and frame["seq"] == 2
    hello = json.loads(hub.hello(True, False))
    assert len(hello["history"]) == 2 and hello["coverage"] == [[18, 12]]
    assert hello["applied"] == [{"id": res["id"], "t_s": 10.1}]


def test_coverage_bin_needs_following():
    assert coverage_bin(_row(1.0, "search")) is None
    assert coverage_bin(_row(1.0, d_est_m=math.nan)) is None
    assert coverage_bin(_row(1.0, psi_n_est_rad=-math.pi / 2, depth_est_m=3.2)) == (54, 6)
    # The bow turned 10 deg off the net normal (guidance.look_ahead_yaw_deg): the cell is the
    # net normal's (270 deg), not the heading reference's (280 deg).
    turned = -math.pi / 2 + math.radians(10.0)
    offset = _row(1.0, psi_n_est_rad=-math.pi / 2, psi_d_rad=turned, depth_est_m=3.2)
    assert coverage_bin(offset) == (54, 6)
    assert clean_row(None) is None and clean_row({"a": math.inf, "b": "x"}) == {"a": None, "b": "x"}


def test_live_command_line_options(tmp_path):
    import typer
    from typer.testing import CliRunner

    from netpen.live.command import live

    app = typer.Typer()
    app.command()(live)
    app.command()(lambda: None)  # a second command keeps "live" a subcommand
    res = CliRunner().invoke(app, ["live", "--console", "--console-port", "70000", "--out", str(tmp_path)])
    assert res.exit_code == 2 and "--console-port" in res.output
    res = CliRunner().invoke(app, ["live", "--foxglove", "--foxglove-port", "-1", "--out", str(tmp_path)])
    assert res.exit_code == 2 and "--foxglove-port" in res.output
    res = CliRunner().invoke(app, ["live", "--help"])
    assert "--console-bind" in res.output and "--foxglove" in res.output
