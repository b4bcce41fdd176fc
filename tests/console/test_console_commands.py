"""Commands within the farm: the console refuses what the net and the vehicle do not allow,
answers a malformed request 400 (never 500), refuses ``resume`` after an abort, and shows what
was sent to the autopilot as it was.

The fuzz loop runs a real console on loopback (uvicorn in its thread, port 0) with a fixed
seed, so a failure is the same request every time.
"""

from __future__ import annotations

import http.client
import json
import math
import random
import string
import warnings

import pytest

pytest.importorskip("starlette")
pytest.importorskip("httpx")
pytest.importorskip("uvicorn")

from starlette.exceptions import StarletteDeprecationWarning  # noqa: E402

with warnings.catch_warnings():
    warnings.simplefilter("ignore", StarletteDeprecationWarning)
    from starlette.testclient import TestClient  # noqa: E402

from netpen.brain.operator import COMMANDS  # noqa: E402
from netpen.console import Console, create_app  # noqa: E402
from netpen.console.server import MAX_COMMAND_BYTES, MalformedCommandError, parse_command, sent_thrust  # noqa: E402
from netpen.live.operator_link import OperatorLink  # noqa: E402
from netpen.scenario import default_scenario  # noqa: E402

FUZZ_REQUESTS = 2000
FUZZ_SEED = 20261222


def _link() -> OperatorLink:
    link = OperatorLink(default_scenario(), clock=lambda: 3.0)
    link.info = {"name": "test", "task": "net_following", "rate": 1.0, "n_thrusters": 6, "scenario": {}}
    return link


@pytest.mark.parametrize(
    ("kind", "value", "says"),
    [
        ("set_depth", 100.0, "deeper than the net allows, 14 m (net.wall_depth_m = 15 m"),
        ("set_depth", 1e308, "deeper than the net allows"),
        ("set_depth", 0.2, "shallower than the surface margin"),
        ("set_distance", 0.3, "closer than safety.min_distance_m = 1 m"),
        ("set_distance", 9.0, "dvl.max_range_m"),
        ("set_speed", 3.0, "faster than the vehicle reaches along the net"),
        ("set_speed", "nan", "must be finite"),
        ("set_depth", 10**4000, "must be finite"),
    ],
    ids=lambda v: str(v)[:20],
)
def test_settings_outside_the_farm_are_refused_with_the_reason(kind, value, says):
    link = _link()
    client = TestClient(create_app(link, None, loopback_bind=False))
    r = client.post("/api/command", content=json.dumps({"kind": kind, "value": value}))
    assert r.status_code == 422, r.text
    assert says in r.json()["error"]
    assert link.take() == []
    (ev,) = [e for e in link.events_since(0)[1] if e["event"] == "rejected"]
    assert says in ev["detail"]


def test_settings_inside_the_farm_are_accepted():
    link = _link()
    client = TestClient(create_app(link, None, loopback_bind=False))
    for kind, value in (("set_depth", 14.0), ("set_depth", 0.5), ("set_distance", 1.0), ("set_speed", 0.5)):
        r = client.post("/api/command", json={"kind": kind, "value": value})
        assert r.status_code == 200, (kind, value, r.text)
    assert [s.command.value for s in link.take()] == [14.0, 0.5, 1.0, 0.5]


def test_hello_carries_the_limits():
    link = _link()
    info = TestClient(create_app(link, None, loopback_bind=False)).get("/api/info").json()
    lim = info["limits"]
    assert lim["depth_max_m"] == 14.0 and lim["distance_min_m"] == 1.0 and lim["camera_max_m"] is None
    assert 0.4 < lim["speed_max_mps"] < 0.7


def test_resume_is_refused_after_an_abort_until_a_re_arm():
    link = _link()
    client = TestClient(create_app(link, None, loopback_bind=False))
    link.runner_state("surfacing", True)
    r = client.post("/api/command", json={"kind": "resume"})
    assert r.status_code == 422 and r.json()["error"] == "resume: aborted: re-arm first"
    assert client.post("/api/command", json={"kind": "arm"}).status_code == 200
    r = client.post("/api/command", json={"kind": "resume"})
    assert r.status_code == 422 and "re-arm is queued" in r.json()["error"]
    link.runner_state("holding", False)  # the runner applied the arm: a fresh brain holds
    assert client.post("/api/command", json={"kind": "resume"}).status_code == 200
    assert [s.command.kind for s in link.take()] == ["arm", "resume"]
    assert link.state() == ("holding", False)


def test_manual_override_is_carried_and_only_for_manual():
    link = _link()
    client = TestClient(create_app(link, None, loopback_bind=False))
    ok = client.post("/api/command", json={"kind": "manual", "value": [0.5, 0, 0, 0], "override": True})
    assert ok.status_code == 200
    bad = client.post("/api/command", json={"kind": "hold", "override": True})
    assert bad.status_code == 422 and "manual only" in bad.json()["error"]
    (sub,) = link.take()
    assert sub.override and sub.command.value == (0.5, 0.0, 0.0, 0.0)
    assert "(override)" in [e for e in link.events_since(0)[1] if e["event"] == "command"][0]["detail"]


@pytest.mark.parametrize(
    ("body", "says"),
    [
        ("[" * 2000 + "]" * 2000, "nested deeper"),
        ('{"kind": "hold", "value": ' + "[" * 100 + "]" * 100 + "}", "nested deeper"),
        ("x" * (MAX_COMMAND_BYTES + 1), "too large"),
        ('{"kind": 3}', '"kind" must be'),
        ('{"kind": "set_depth", "value": {"a": 1}}', '"value" must be'),
        ('{"kind": "manual", "value": [1, 2, 3, 4, 5, 6, 7, 8, 9]}', "at most 8 numbers"),
        ('{"kind": "hold", "extra": 1}', "unknown field(s) 'extra'"),
        ('{"kind": "manual", "value": [0, 0, 0, 0], "override": "yes"}', '"override" must be'),
        ("not json", "not JSON"),
        ("[1, 2]", "expected a JSON object"),
        (b"\xff\xfe", "not UTF-8"),
        ('{"kind": "hold", "value": 1' + "0" * 5000 + "}", "too large"),
    ],
)
def test_parse_command_refuses_malformed_requests(body, says):
    with pytest.raises(MalformedCommandError, match=None) as err:
        parse_command(body, frozenset({"kind", "value", "token", "override"}))
    assert says in str(err.value)
    assert len(str(err.value)) < 200  # one line, never the payload echoed


def test_sent_thrust_is_a_share_of_a_full_stick_and_says_what_was_asked():
    row = {"cmd_x_n": 10.0, "cmd_y_n": 0.0, "cmd_z_n": 266.0, "cmd_n_nm": -5.0}
    row |= {"ardusub_x_n": 10.0, "ardusub_y_n": 0.0, "ardusub_z_n": 200.0, "ardusub_n_nm": -5.0}
    out = {a["axis"]: a for a in sent_thrust(row, (100.0, 100.0, 200.0, 50.0))}
    assert out["Z"]["sent"] == 1.0 and math.isclose(out["Z"]["asked"], 1.33) and out["Z"]["saturated"]
    assert out["X"]["sent"] == 0.1 and not out["X"]["saturated"]
    assert out["N"]["sent"] == -0.1
    # a mixer that reports more than a full stick (or no delivered value) is still clamped
    row["ardusub_z_n"] = math.nan
    assert {a["axis"]: a for a in sent_thrust(row, (100.0, 100.0, 200.0, 50.0))}["Z"]["sent"] == 1.0


def _fuzz_body(rng: random.Random) -> bytes:
    """One request body: mostly almost-commands, some junk, some deep or huge."""
    pick = rng.random()
    kinds = list(COMMANDS) + ["", "launch", "set_depth ", "SET_DEPTH", "resume\x00"]
    junk_values = [None, True, -1, 0, 1e308, -1e308, 1e-320, 100, 0.3, "1e999", "nan", "inf", "", "port",
                   "x" * 300, [], [0, 0, 0], [1, 1, 1, 1], [2, 0, 0, 0], ["a", 0, 0, 0], [None] * 4,
                   {"a": 1}, [[0]], 10**30, -0.0]  # fmt: skip
    if pick < 0.6:
        body = {"kind": rng.choice(kinds), "value": rng.choice(junk_values)}
        if rng.random() < 0.2:
            body[rng.choice(["override", "token", "cid", "extra", "__proto__"])] = rng.choice(junk_values)
        return json.dumps(body, allow_nan=True).encode()
    if pick < 0.7:
        n = rng.randint(5, 3000)
        return ("[" * n + "]" * n).encode() if rng.random() < 0.5 else ('{"a":' * n + "1" + "}" * n).encode()
    if pick < 0.75:
        return (
            b'{"kind": "hold", "value": "'
            + b"A" * rng.randint(MAX_COMMAND_BYTES, 3 * MAX_COMMAND_BYTES)
            + b'"}'
        )
    if pick < 0.9:
        return bytes(rng.randrange(256) for _ in range(rng.randint(0, 64)))
    return "".join(rng.choice(string.printable) for _ in range(rng.randint(0, 80))).encode()


def _accepted_ok(body: bytes) -> bool:
    """Whether a body the console accepted is a command the limits allow (checked again here)."""
    msg = json.loads(body)
    v = msg.get("value")
    kind = msg["kind"]
    if kind in ("hold", "stop", "resume", "abort", "arm", "disarm"):
        return v is None
    if kind == "manual":
        return isinstance(v, list) and len(v) == 4 and all(-1 <= float(x) <= 1 for x in v)
    if kind == "set_direction":
        return v in ("starboard", "port")
    v = float(v)
    return {"set_depth": 0.5 <= v <= 14.0, "set_distance": 1.0 <= v <= 6.0, "set_speed": 0 < v <= 0.6}[kind]


def test_fuzz_never_500_and_junk_is_never_accepted():
    link = _link()
    console = Console("127.0.0.1", 0, say=lambda _line: None)
    console.attach(link)
    rng = random.Random(FUZZ_SEED)
    statuses: dict[int, int] = {}
    accepted_bad = []
    try:
        conn = http.client.HTTPConnection("127.0.0.1", console.port, timeout=10)
        for _ in range(FUZZ_REQUESTS):
            body = _fuzz_body(rng)
            try:
                conn.request("POST", "/api/command", body, {"Content-Type": "application/json"})
                resp = conn.getresponse()
                text = resp.read()
            except (ConnectionError, http.client.HTTPException):  # the server closed a bad one: reconnect
                conn.close()
                conn = http.client.HTTPConnection("127.0.0.1", console.port, timeout=10)
                continue
            statuses[resp.status] = statuses.get(resp.status, 0) + 1
            assert resp.status in (200, 400, 422), (resp.status, body[:200], text[:300])
            answer = json.loads(text)
            assert isinstance(answer, dict) and b"Traceback" not in text
            if resp.status == 200 and not _accepted_ok(body):
                accepted_bad.append(body)
            if resp.status != 200:
                assert (
                    answer["ok"] is False and isinstance(answer["error"], str) and len(answer["error"]) < 300
                )
            link.take()
        conn.close()
    finally:
        console.close()
    assert not accepted_bad, accepted_bad[:5]
    assert statuses.get(400, 0) > 300 and statuses.get(422, 0) > 100 and statuses.get(200, 0) > 10, statuses


def test_command_websocket_answers_malformed_messages():
    link = _link()
    client = TestClient(create_app(link, None, loopback_bind=False))
    with client.websocket_connect("/ws/command") as ws:
        assert ws.receive_json()["type"] == "ready"
        ws.send_text("[" * 1000 + "]" * 1000)
        ack = ws.receive_json()
        assert ack["ok"] is False and "nested deeper" in ack["error"]
        ws.send_text(json.dumps({"cid": 1, "kind": "set_depth", "value": 100}))
        ack = ws.receive_json()
        assert ack["ok"] is False and ack["cid"] == 1 and "deeper than the net allows" in ack["error"]
        ws.send_text(json.dumps({"cid": 2, "kind": "hold"}))
        assert ws.receive_json()["ok"] is True
