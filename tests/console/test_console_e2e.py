"""The console in headless Chromium against ``netpen sil --rate 4``.

One session (module fixture) serves every test: ``netpen sil`` in its own process on loopback
ports the OS picked, in lock-step with the live runner (``--lockstep``: simulated time, at
most RATE times real time, so a loaded machine slows the run rather than making the brain
late), the live runner in a thread of this process with a
:class:`~netpen.console.Console` bound to 0.0.0.0 with a token (so the token rule is in force;
every connection goes to 127.0.0.1), and the page in the system's Chromium driven by Playwright
(no ``playwright install``) with a scripted ``navigator.getGamepads``. The script, on the
brain's clock:

1. page load; 3 s (real) of telemetry to count the update rate; a tokenless command (HTTP and
   the command websocket) sent straight to the server;
2. net following for :data:`FOLLOW_S`, then d_d 3 -> 2.5 m typed and "set" clicked;
3. :data:`DISTANCE_WINDOW_S` later: a click on "hold";
4. the gamepad's left stick pushed right (sway) for :data:`MANUAL_S`, then let go.

The tests then read the run's log, events and sil's truth log.
"""

from __future__ import annotations

import contextlib
import json
import math
import re
import threading
import time

import numpy as np
import pyarrow.parquet as pq
import pytest

pytest.importorskip("starlette")
pytest.importorskip("uvicorn")
playwright_api = pytest.importorskip("playwright.sync_api")

from netpen.console import Console  # noqa: E402
from netpen.live import run_live  # noqa: E402
from netpen.report.chromium import chromium_executable, launch_chromium  # noqa: E402
from netpen.scenario import default_scenario  # noqa: E402
from netpen.sil import read_truth_log  # noqa: E402
from netpen.sil.process import start_sil, stop_sil  # noqa: E402

RATE = 4.0
TOKEN = "e2e-token-7f3a"
DT_S = 1.0 / default_scenario().sim.control_hz  # the brain's tick
FOLLOW_S = 12.0  # brain seconds of net following before d_d changes
NEW_D_D_M = 2.5
DISTANCE_WINDOW_S = 60.0  # the acceptance: 2.5 +/- 0.1 m within this
DISTANCE_TOL_M = 0.1
DWELL_S = 10.0  # settled = this long within the tolerance
HOLD_WITHIN_S = 0.5
MANUAL_S = 6.0
AFTER_S = 3.0
REAL_LIMIT_S = 900.0  # hard bound on the whole session (about 45 s idle; the lock-step world slows
# with the machine, not the test: each wait bounds real time only, generously)

pytestmark = pytest.mark.skipif(chromium_executable() is None, reason="no chromium on PATH")

GAMEPAD = """
window.__pad = {axes: [0, 0, 0, 0], buttons: new Array(17).fill(0)};
Object.defineProperty(navigator, "getGamepads", {configurable: true, value: () => [{
  id: "scripted Xbox controller", index: 0, connected: true, mapping: "standard",
  timestamp: performance.now(), axes: window.__pad.axes.slice(),
  buttons: window.__pad.buttons.map((v) => ({pressed: v > 0.5, touched: v > 0, value: v})),
}]});
"""


def _wait(cond, limit_s: float, what: str):
    deadline = time.monotonic() + limit_s
    while time.monotonic() < deadline:
        v = cond()
        if v:
            return v
        time.sleep(0.05)
    raise AssertionError(f"timed out waiting for {what}")


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("console")
    truth, out = tmp / "truth.parquet", tmp / "run"
    rec: dict = {"errors": []}
    clock = tmp / "clock"
    proc, ports = start_sil(RATE, truth, lockstep=clock)
    stop = threading.Event()
    timer = threading.Timer(REAL_LIMIT_S, stop.set)
    timer.start()
    console = Console(bind="0.0.0.0", port=0, token=TOKEN, say=lambda _: None)
    result: dict = {}

    def fly():
        try:
            result["summary"] = run_live(
                default_scenario(),
                f"waterlinked+tcp://127.0.0.1:{ports['A50 JSON']}",
                f"mavlink+udpout://127.0.0.1:{ports['MAVLink']}",
                out,
                rate=RATE,
                duration_s=600.0,
                stop=stop,
                viewers=[console],
                lockstep=clock,
            )
        except Exception as exc:  # reported by the tests
            result["error"] = exc

    run = threading.Thread(target=fly, daemon=True)
    try:
        assert set(ports) == {"A50 JSON", "MAVLink"}, f"no ready lines from netpen sil: {ports}"
        run.start()
        _wait(console.ready.is_set, 120.0, "the console")
        base = f"http://127.0.0.1:{console.port}"
        with playwright_api.sync_playwright() as pw:
            browser = launch_chromium(pw)
            page = browser.new_page(viewport={"width": 1500, "height": 1000})
            page.on("pageerror", lambda e: rec["errors"].append(f"pageerror: {e}"))
            page.on("console", lambda m: m.type == "error" and rec["errors"].append(f"console: {m.text}"))
            page.add_init_script(GAMEPAD)
            page.goto(f"{base}/?token={TOKEN}")
            nc = "window.netpenConsole"
            _wait(lambda: page.evaluate(f"{nc}.rowFrames") > 0, 120.0, "the first telemetry")
            access = "document.getElementById('access').textContent"
            _wait(lambda: page.evaluate(access) == "commanding (token)", 10.0, "the command websocket")
            # 1. update rate, and a tokenless command from outside the page
            n0 = page.evaluate(f"{nc}.rowTimesMs.length")
            brain_t0_s = page.evaluate(f"{nc}.lastRow.t_s")
            time.sleep(3.0)
            times = page.evaluate(f"{nc}.rowTimesMs")[n0 - 1 :]
            real_s = (times[-1] - times[0]) / 1000.0
            rec["update_hz"] = (len(times) - 1) / real_s
            # what the brain made meanwhile: on a loaded machine the lock-step world runs slower
            # than its rate, and the page can only show rows that exist
            rec["brain_rows_hz"] = (page.evaluate(f"{nc}.lastRow.t_s") - brain_t0_s) / DT_S / real_s
            rec["shown_t_s"] = page.evaluate("document.getElementById('t-s').textContent")
            import httpx
            import websockets.sync.client as wsc

            r = httpx.post(f"{base}/api/command", json={"kind": "hold"}, timeout=5.0)
            rec["tokenless_http"] = (r.status_code, r.json())
            with wsc.connect(f"ws://127.0.0.1:{console.port}/ws/command", open_timeout=5.0) as ws:
                rec["tokenless_ws"] = json.loads(ws.recv(timeout=5.0))
                with contextlib.suppress(Exception):
                    ws.recv(timeout=5.0)
                rec["tokenless_ws_close"] = ws.close_code

            def row():
                return page.evaluate(f"{nc}.lastRow")

            # 2. net following, then d_d 3 -> 2.5 m
            t_follow = _wait(lambda: row()["phase"] == "follow" and row()["t_s"], 300.0, "net following")
            _wait(lambda: row()["t_s"] >= t_follow + FOLLOW_S, 180.0, "following")
            page.fill("#in-distance", str(NEW_D_D_M))
            page.click("#btn-set-distance")
            # 3. the window, then hold
            ack = _wait(lambda: page.evaluate(f"{nc}.acks")[-1:] or None, 10.0, "the ack")[0]
            rec["distance_ack"] = ack
            rec["distance_ack_text"] = _wait(
                lambda: "applied" in (t := page.inner_text("#acks li:first-child")) and t, 10.0, "applied"
            )
            t_set = row()["t_s"]
            # a depth below the net's foot is refused on the page, with the reason
            rec["state_following"] = page.inner_text("#runner-state")
            rec["limits_text"] = page.inner_text("#limits")
            page.fill("#in-depth", "100")
            page.click("#btn-set-depth")
            rec["depth_refused_text"] = _wait(
                lambda: "error" in (t := page.inner_text("#acks li:first-child")) and t, 10.0, "depth refused"
            )
            rec["thrust_text"] = page.inner_text("#thrust")
            _wait(lambda: row()["t_s"] >= t_set + DISTANCE_WINDOW_S, 300.0, "the distance window")
            page.click("#btn-hold")
            rec["hold_ack_text"] = _wait(
                lambda: "applied" in (t := page.inner_text("#acks li:first-child")) and t,
                10.0,
                "hold applied",
            )
            t_hold = row()["t_s"]
            _wait(lambda: row()["t_s"] >= t_hold + AFTER_S, 120.0, "holding")
            rec["state_holding"] = page.inner_text("#runner-state")
            # 4. the gamepad: sway right, then let go
            rec["manual_sent_before"] = len([s for s in page.evaluate(f"{nc}.sent") if s["kind"] == "manual"])
            page.evaluate("window.__pad.axes[0] = 0.7")
            t_pad = row()["t_s"]
            _wait(lambda: row()["t_s"] >= t_pad + MANUAL_S, 120.0, "manual driving")
            page.evaluate("window.__pad.axes[0] = 0.0")
            t_release = row()["t_s"]
            _wait(lambda: row()["t_s"] >= t_release + AFTER_S, 120.0, "the release")
            rec["manual_sent"] = [s for s in page.evaluate(f"{nc}.sent") if s["kind"] == "manual"]
            rec["page_errors"] = page.evaluate(f"{nc}.errors")
            page.screenshot(path=str(tmp / "console.png"))
            browser.close()
    finally:
        stop.set()
        timer.cancel()
        if run.is_alive():
            run.join(30.0)
        stop_sil(proc)
    assert "error" not in result, result.get("error")
    rec.update(result)
    rec["log"] = _columns(pq.read_table(out / "log.parquet"))
    rec["events"] = [json.loads(line) for line in (out / "events.jsonl").read_text().splitlines()]
    rec["truth"] = _columns(read_truth_log(truth))
    return rec


def _columns(table) -> dict[str, np.ndarray]:
    return {n: np.asarray(table.column(n).to_pylist()) for n in table.column_names}


def _queued(events, kind: str) -> list[dict]:
    return [
        e for e in events if e["event"] == "command" and f" {kind}" in e["detail"] and "queued" in e["detail"]
    ]


def test_page_loads_without_script_errors_and_updates_at_5_hz(session):
    assert session["errors"] == [] and session["page_errors"] == []
    print(f"telemetry updates in the page: {session['update_hz']:.1f} Hz")
    print(f"the brain made {session['brain_rows_hz']:.1f} rows a second meanwhile")
    # 5 Hz where the brain makes rows that fast (bench_console.py times the idle case)
    assert session["update_hz"] >= min(5.0, 0.8 * session["brain_rows_hz"])
    assert float(session["shown_t_s"]) > 0.0  # the header shows the brain's clock


def test_hold_click_changes_the_phase_within_half_a_second(session):
    log, events = session["log"], session["events"]
    hold = [e for e in _queued(events, "hold") if "console 127.0.0.1" in e["detail"]]
    assert len(hold) == 1, hold  # the tokenless one was refused, not queued
    t_arrival = hold[0]["t_s"]
    after = np.flatnonzero((log["t_s"] >= t_arrival) & (log["phase"] == "operator_hold"))
    assert after.size > 0, "no operator_hold after the click"
    delay = log["t_s"][after[0]] - t_arrival
    print(f"hold: phase operator_hold {delay:.3f} s (simulated) after the click arrived")
    assert delay <= HOLD_WITHIN_S
    assert log["phase"][after[0] - 1] == "follow"  # it was following the net
    assert (
        "applied" in session["hold_ack_text"]
        and f"#{hold[0]['detail'].split()[0][1:]}" in session["hold_ack_text"]
    )
    brain = [e for e in events if e["event"] == "brain" and e.get("code") == "OPERATOR_HOLD"]
    assert brain and abs(brain[0]["t_s"] - log["t_s"][after[0]]) < 1e-9


def test_changing_d_d_brings_the_true_distance_to_2_5_m(session):
    log, truth, events = session["log"], session["truth"], session["events"]
    assert session["distance_ack"]["ok"] is True and "applied" in session["distance_ack_text"]
    queued = _queued(events, "set_distance")
    assert len(queued) == 1 and "set_distance 2.5" in queued[0]["detail"]
    t_cmd = queued[0]["t_s"]
    applied = [e for e in events if e["event"] == "operator" and "set_distance 2.5" in e["detail"]]
    assert applied and applied[0]["t_s"] - t_cmd <= 0.2 + 1e-9  # lock-step: tick times in floating point
    # the brain's clock -> sil's: the runner arms just before its first tick
    armed = truth["armed"] > 0
    offset_s = truth["t_s"][armed][0] - log["t_s"][0]
    t_true = truth["t_s"] - offset_s
    assert log["phase"][np.searchsorted(log["t_s"], t_cmd)] == "follow"
    window = armed & (t_true >= t_cmd) & (t_true <= t_cmd + DISTANCE_WINDOW_S)
    d = truth["d_true_m"][window]
    t = t_true[window]
    assert t[-1] - t_cmd >= DISTANCE_WINDOW_S - 0.5
    before = truth["d_true_m"][armed & (t_true >= t_cmd - 5.0) & (t_true < t_cmd)]
    assert abs(np.mean(before) - 3.0) < 0.15, "following at 3 m before the change"
    # settled: the first moment from which the distance stays within the tolerance for
    # DWELL_S. Not "until the end of the window": the cage's mooring corners, one every
    # ~50 s at 0.35 m/s, take the true distance 0.14 m off d_d for a few seconds with the
    # thesis's plane (docs/reproduce.md), wherever the wall clock put the click.
    inside = np.abs(d - NEW_D_D_M) <= DISTANCE_TOL_M
    dt_s = float(np.median(np.diff(t)))
    run = np.convolve(inside.astype(int), np.ones(int(round(DWELL_S / dt_s)), dtype=int), "valid")
    dwell = np.flatnonzero(run == int(round(DWELL_S / dt_s)))
    assert dwell.size, f"never {DWELL_S} s within the tolerance"
    settled_s = t[dwell[0]] - t_cmd
    print(
        f"d_d 3 -> 2.5 m: true distance within +/-{DISTANCE_TOL_M} m for {DWELL_S:.0f} s from "
        f"{settled_s:.1f} s (simulated) after the command; over the window "
        f"{d[t >= t[dwell[0]]].min():.3f}..{d[t >= t[dwell[0]]].max():.3f} m"
    )
    assert settled_s <= DISTANCE_WINDOW_S - DWELL_S


def test_gamepad_drives_in_manual_and_letting_go_holds(session):
    log, sent = session["log"], session["manual_sent"]
    new = sent[session["manual_sent_before"] :]
    assert len(new) >= 10 and all(s["value"][1] > 0.5 and s["value"][0] == 0.0 for s in new[:-1])
    assert new[-1]["value"] == [0, 0, 0, 0]  # the release
    manual = log["phase"] == "operator_manual"
    assert manual.sum() >= 0.7 * MANUAL_S * 10  # 10 Hz ticks
    assert np.all(log["tau_cmd_y_n"][manual] > 0.0), "sway to starboard demanded"
    last = np.flatnonzero(manual)[-1]
    assert log["phase"][last + 1] == "operator_hold" and np.all(log["phase"][last + 1 :] == "operator_hold")
    gaps = np.diff(log["t_s"][manual])
    assert gaps.max() < 0.5, "manual the whole time the stick was out (no timeout in between)"


def test_command_without_token_is_refused_and_logged(session):
    status, body = session["tokenless_http"]
    assert status == 403 and not body["ok"] and "no token" in body["error"]
    assert session["tokenless_ws"]["type"] == "refused" and "no token" in session["tokenless_ws"]["error"]
    assert session["tokenless_ws_close"] == 4401
    rejected = [e for e in session["events"] if e["event"] == "rejected" and "token" in e["detail"]]
    assert len(rejected) == 2 and all(
        "no token" in e["detail"] and "console 127.0.0.1" in e["detail"] for e in rejected
    )
    assert session["summary"]["operator_rejected"] == 3  # and the page's set_depth 100 (below)
    ops = " ".join(session["log"]["operator_command"])
    assert ops.count("hold") == 1  # only the page's hold reached the brain


def test_the_header_and_the_refusals_are_the_runners(session):
    assert session["state_following"] == "following" and session["state_holding"] == "holding"
    assert "depth 0.5–14.00 m" in session["limits_text"] and "U_d <= 0.54 m/s" in session["limits_text"]
    assert (
        "set_depth 100: error: guidance.depth_m: 100 m is deeper than the net allows, 14 m"
        in (session["depth_refused_text"])
    )
    shares = [float(s.split()[0]) for s in re.findall(r"sent\n?\s*(-?\d+ %)", session["thrust_text"])]
    assert shares and all(abs(v) <= 100 for v in shares), session["thrust_text"]
    print(f"header: {session['state_following']} -> {session['state_holding']}; {session['limits_text']}")


def test_run_was_clean(session):
    summary = session["summary"]
    assert summary["interrupted"] and not summary["aborted"] and summary["vehicle_lost"] == 0
    assert math.isfinite(summary["overrun_fraction"])
    print(f"overrun fraction with the console and the browser: {summary['overrun_fraction']:.4f}")
