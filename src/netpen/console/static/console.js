// netpen operator console: telemetry over /ws/telemetry, commands over /ws/command (docs/console.md).
// Plain JS, no build step, no network beyond this page's own server.
"use strict";

const $ = (id) => document.getElementById(id);
const DEG = 180 / Math.PI;
const WINDOW_S = 90; // brain seconds shown in the time series
const HEADING_KEYS = ["psi_est_rad", "yaw_est_rad", "yaw_rad"];
const DEPTH_KEYS = ["depth_est_m", "depth_m", "down_m"];
// Manual control (the brain's operator `manual`: [surge, sway, heave (down +), yaw] in [-1, 1]).
const MANUAL_PERIOD_MS = 100; // 10 Hz while a stick is out of its dead zone (brain timeout 0.5 s)
const STICK_DEAD = 0.15;
const TRIGGER_DEAD = 0.05;
const KEY_FRACTION = 0.5; // keyboard stick without Shift
// Xbox controller, W3C "standard" gamepad layout (button and axis indices).
const PAD = { A: 0, B: 1, X: 2, Y: 3, LB: 4, RB: 5, LT: 6, RT: 7, BACK: 8, START: 9 };

const state = {
  info: null, tokenRequired: false, token: new URLSearchParams(location.search).get("token") || "",
  rows: [], coverage: new Set(), coverageBin: [5, 0.5], overruns: 0,
  cmdWs: null, cmdReady: false, cid: 0, pending: new Map(), byId: new Map(),
  manualActive: false, keys: new Set(), padPrev: [], lastManual: 0, direction: "starboard",
  appliedEarly: new Map(), cmdRefused: null,
};
// For tests and scripts: what the page has seen and done.
window.netpenConsole = { frames: 0, rowFrames: 0, rowTimesMs: [], lastSeq: 0, errors: [], sent: [], acks: [] };

function finite(v) { return typeof v === "number" && Number.isFinite(v); }
function first(row, keys) { for (const k of keys) if (finite(row[k])) return row[k]; return null; }
function fmt(v, d = 2) { return finite(v) ? v.toFixed(d) : "–"; }
function wrapPi(a) { return Math.atan2(Math.sin(a), Math.cos(a)); }
function dD(row) { return finite(row.d_est_m) && finite(row.ye_est_m) ? row.d_est_m - row.ye_est_m : null; }

// ---------------------------------------------------------------- strip charts (canvas)
class StripChart {
  constructor(canvas, series, opts = {}) {
    this.c = canvas; this.series = series; this.minSpan = opts.minSpan || 1; this.wrapDeg = !!opts.wrapDeg;
  }
  draw(rows) {
    const c = this.c, dpr = window.devicePixelRatio || 1;
    const w = c.clientWidth || 400, h = c.clientHeight || 118;
    if (c.width !== Math.round(w * dpr)) { c.width = Math.round(w * dpr); c.height = Math.round(h * dpr); }
    const g = c.getContext("2d");
    g.setTransform(dpr, 0, 0, dpr, 0, 0);
    g.clearRect(0, 0, w, h);
    if (!rows.length) return;
    const tEnd = rows[rows.length - 1].t_s, t0 = tEnd - WINDOW_S;
    const pts = this.series.map((s) => rows.filter((r) => r.t_s >= t0).map((r) => [r.t_s, s.f(r)]));
    let lo = Infinity, hi = -Infinity;
    for (const p of pts) for (const [, y] of p) if (finite(y)) { lo = Math.min(lo, y); hi = Math.max(hi, y); }
    if (!finite(lo)) { lo = 0; hi = 1; }
    if (hi - lo < this.minSpan) { const m = (hi + lo) / 2; lo = m - this.minSpan / 2; hi = m + this.minSpan / 2; }
    const pad = 0.08 * (hi - lo); lo -= pad; hi += pad;
    const L = 40, R = 6, T = 4, B = 14;
    const X = (t) => L + ((t - t0) / WINDOW_S) * (w - L - R), Y = (y) => T + (1 - (y - lo) / (hi - lo)) * (h - T - B);
    g.strokeStyle = "#2a3642"; g.fillStyle = "#8b97a5"; g.font = "10px sans-serif"; g.lineWidth = 1;
    for (let i = 0; i <= 3; i++) {
      const y = lo + ((hi - lo) * i) / 3;
      g.beginPath(); g.moveTo(L, Y(y)); g.lineTo(w - R, Y(y)); g.stroke();
      g.fillText(y.toFixed(Math.abs(hi - lo) < 3 ? 2 : 0), 2, Y(y) + 3);
    }
    g.fillText(`t ${tEnd.toFixed(0)} s`, w - 60, h - 2);
    this.series.forEach((s, i) => {
      g.strokeStyle = s.color; g.lineWidth = s.width || 1.5; g.setLineDash(s.dash || []);
      g.beginPath();
      let pen = false, prev = null;
      for (const [t, y] of pts[i]) {
        const jump = this.wrapDeg && prev !== null && Math.abs(y - prev) > 180;
        if (!finite(y) || jump) { pen = false; prev = finite(y) ? y : null; if (!jump) continue; }
        if (!pen) { g.moveTo(X(t), Y(y)); pen = true; } else g.lineTo(X(t), Y(y));
        prev = y;
      }
      g.stroke(); g.setLineDash([]);
      g.fillStyle = s.color; g.fillText(s.label, L + 6 + i * 70, T + 10);
    });
  }
}

const charts = {};
function makeCharts() {
  const heading = (r) => { const v = first(r, HEADING_KEYS); return v === null ? null : ((v * DEG) % 360 + 360) % 360; };
  const psiD = (r) => (finite(r.psi_d_rad) ? ((r.psi_d_rad * DEG) % 360 + 360) % 360 : null);
  charts.distance = new StripChart($("ch-distance"), [
    { f: (r) => r.d_est_m, color: "#3fb0ff", label: "d_est" },
    { f: dD, color: "#e8e8e8", label: "d_d", dash: [4, 3] },
  ], { minSpan: 0.5 });
  charts.crosstrack = new StripChart($("ch-crosstrack"), [
    { f: (r) => r.ye_est_m, color: "#ffb13f", label: "ye_est" },
    { f: (r) => (finite(r.ye_est_m) ? 0 : null), color: "#555", label: "" },
  ], { minSpan: 0.3 });
  charts.heading = new StripChart($("ch-heading"), [
    { f: heading, color: "#6fe08a", label: "heading" },
    { f: psiD, color: "#e8e8e8", label: "psi_d", dash: [4, 3] },
  ], { minSpan: 10, wrapDeg: true });
  charts.depth = new StripChart($("ch-depth"), [
    { f: (r) => first(r, DEPTH_KEYS), color: "#c58bff", label: "depth" },
    { f: (r) => r.depth_d_m, color: "#e8e8e8", label: "depth_d", dash: [4, 3] },
  ], { minSpan: 0.5 });
  charts.speed = new StripChart($("ch-speed"), [
    { f: (r) => r.u_est_mps, color: "#3fb0ff", label: "u" },
    { f: (r) => r.v_est_mps, color: "#ffb13f", label: "v" },
    { f: (r) => r.u_d_mps, color: "#3fb0ff", label: "u_d", dash: [4, 3] },
    { f: (r) => r.v_d_mps, color: "#ffb13f", label: "v_d", dash: [4, 3] },
  ], { minSpan: 0.2 });
}

// ---------------------------------------------------------------- top-down view, {b}: x forward (up), y starboard (right)
function beamHits(row) {
  const info = state.info; if (!info) return [];
  const p = info.p_dvl_b_m || [0, 0, 0], hits = [];
  (info.beam_unit_vectors_d || []).forEach((u, j) => {
    const r = row[`range_${j + 1}_m`];
    if (finite(r)) hits.push([p[0] + r * u[0], p[1] + r * u[1]]);
  });
  return hits;
}

function netNormalB(row, hits) {
  // Angle of the net normal in {b} (0: straight ahead). With a heading in the log, the net
  // normal the brain follows (psi_n_est: psi_d less any deliberate heading offset) less the
  // heading; otherwise the line through the beam hits.
  const psi = first(row, HEADING_KEYS);
  if (psi !== null && finite(row.psi_n_est_rad)) return wrapPi(row.psi_n_est_rad - psi);
  if (hits.length >= 2) {
    const mx = hits.reduce((a, h) => a + h[0], 0) / hits.length, my = hits.reduce((a, h) => a + h[1], 0) / hits.length;
    let sxx = 0, syy = 0, sxy = 0;
    for (const [x, y] of hits) { sxx += (x - mx) ** 2; syy += (y - my) ** 2; sxy += (x - mx) * (y - my); }
    const along = 0.5 * Math.atan2(2 * sxy, sxx - syy); // principal direction of the hits = the net line
    let n = along + Math.PI / 2;
    if (Math.cos(n) * mx + Math.sin(n) * my < 0) n += Math.PI; // towards the hits
    return wrapPi(n);
  }
  return 0;
}

function drawTopdown(row) {
  const c = $("topdown"), g = c.getContext("2d"), w = c.width, h = c.height;
  g.clearRect(0, 0, w, h);
  const scale = w / 10; // 10 m across
  const ox = w / 2, oy = h * 0.8;
  const P = (x, y) => [ox + y * scale, oy - x * scale];
  g.strokeStyle = "#1f2a35"; g.lineWidth = 1;
  for (let m = -5; m <= 8; m++) {
    const [, yy] = P(m, 0); g.beginPath(); g.moveTo(0, yy); g.lineTo(w, yy); g.stroke();
    const [xx] = P(0, m); g.beginPath(); g.moveTo(xx, 0); g.lineTo(xx, h); g.stroke();
  }
  g.fillStyle = "#8b97a5"; g.font = "10px sans-serif"; g.fillText("1 m grid, bow up", 4, 12);
  if (!row) return;
  const hits = beamHits(row), beta = netNormalB(row, hits);
  const [vx, vy] = P(0, 0);
  (state.info && state.info.beam_unit_vectors_d ? state.info.beam_unit_vectors_d : []).forEach((u, j) => {
    const r = row[`range_${j + 1}_m`];
    const p = state.info.p_dvl_b_m || [0, 0, 0];
    const [sx, sy] = P(p[0], p[1]);
    const len = finite(r) ? r : 2;
    const [ex, ey] = P(p[0] + len * u[0], p[1] + len * u[1]);
    g.strokeStyle = finite(r) ? "rgba(255,177,63,0.5)" : "rgba(255,80,80,0.35)"; g.setLineDash(finite(r) ? [] : [3, 3]);
    g.beginPath(); g.moveTo(sx, sy); g.lineTo(ex, ey); g.stroke(); g.setLineDash([]);
  });
  if (finite(row.d_est_m)) {
    const d = row.d_est_m, nx = Math.cos(beta), ny = Math.sin(beta);
    const [fx, fy] = P(d * nx, d * ny);
    const [ax, ay] = P(d * nx - 6 * ny, d * ny + 6 * nx), [bx, by] = P(d * nx + 6 * ny, d * ny - 6 * nx);
    g.strokeStyle = "#3fb0ff"; g.lineWidth = 3; g.beginPath(); g.moveTo(ax, ay); g.lineTo(bx, by); g.stroke();
    g.strokeStyle = "#6fe08a"; g.lineWidth = 1.5; g.setLineDash([5, 4]);
    g.beginPath(); g.moveTo(vx, vy); g.lineTo(fx, fy); g.stroke(); g.setLineDash([]);
    g.fillStyle = "#6fe08a"; g.fillText(`d_est ${d.toFixed(2)} m`, (vx + fx) / 2 + 6, (vy + fy) / 2);
  }
  g.fillStyle = "#ffb13f";
  for (const [x, y] of hits) { const [px, py] = P(x, y); g.beginPath(); g.arc(px, py, 4, 0, 2 * Math.PI); g.fill(); }
  g.fillStyle = "#e8e8e8"; g.beginPath(); // the vehicle, bow up
  const [t1x, t1y] = P(0.45, 0), [t2x, t2y] = P(-0.3, -0.25), [t3x, t3y] = P(-0.3, 0.25);
  g.moveTo(t1x, t1y); g.lineTo(t2x, t2y); g.lineTo(t3x, t3y); g.closePath(); g.fill();
}

// ---------------------------------------------------------------- coverage map
function drawCoverage(row) {
  const c = $("coverage"), g = c.getContext("2d"), w = c.width, h = c.height;
  const [hb, db] = state.coverageBin;
  let maxDepth = 10;
  for (const k of state.coverage) maxDepth = Math.max(maxDepth, (Number(k.split(",")[1]) + 2) * db);
  const L = 28, T = 4, B = 14, cw = (w - L - 4) / (360 / hb), ch = (h - T - B) / (maxDepth / db);
  g.clearRect(0, 0, w, h);
  g.fillStyle = "#8b97a5"; g.font = "10px sans-serif";
  for (let a = 0; a <= 360; a += 90) g.fillText(String(a), Math.min(L + (a / hb) * cw - 6, w - 20), h - 2);
  for (let d = 0; d <= maxDepth; d += 2) g.fillText(String(d), 2, T + (d / db) * ch + 4);
  g.fillStyle = "#3fb0ff";
  for (const k of state.coverage) {
    const [i, j] = k.split(",").map(Number);
    g.fillRect(L + i * cw, T + j * ch, Math.max(cw - 0.5, 1), Math.max(ch - 0.5, 1));
  }
  const psi = row && finite(row.psi_n_est_rad) ? ((row.psi_n_est_rad * DEG) % 360 + 360) % 360 : null;
  const depth = row ? first(row, DEPTH_KEYS) ?? row.depth_d_m : null;
  if (psi !== null && finite(depth)) {
    g.strokeStyle = "#ffb13f"; g.lineWidth = 2;
    g.strokeRect(L + Math.floor(psi / hb) * cw - 1, T + Math.floor(depth / db) * ch - 1, cw + 2, ch + 2);
  }
  $("coverage-count").textContent = String(state.coverage.size);
}

// ---------------------------------------------------------------- panels
function setBadge(el, text, cls) { el.textContent = text; el.className = "badge " + (cls || ""); }

function drawThrust(row, frame) {
  const n = state.info ? state.info.n_thrusters : 0, auth = state.info ? state.info.authority_n : [1, 1, 1, 1];
  const bars = [];
  for (let i = 1; i <= n; i++) {
    // the brain's allocation for its vehicle model, fraction of full thrust (live: a view of the
    // demand, ArduSub allocates for itself); in simulation the true thrust would be thrust_i_n
    const v = row[`thruster_demand_${i}`];
    if (finite(v)) bars.push([`T${i}`, v, 1, `${(100 * v).toFixed(0)} %`]);
  }
  // What was sent to the autopilot per axis, as a share of the full-stick authority (never past
  // 100 %: a stick ends there); when the brain asked for more, the bar says so (the server's
  // sent_thrust works it out).
  const sent = frame && frame.thrust_sent ? frame.thrust_sent : [];
  for (const a of sent) {
    const over = Math.abs(a.asked) > Math.abs(a.sent) + 0.005;
    bars.push([a.axis + " sent", a.sent, 1, `${(100 * a.sent).toFixed(0)} %` + (over ? ` (asked ${(100 * a.asked).toFixed(0)} %)` : "")]);
  }
  $("thrust").innerHTML = bars.map(([name, v, full, txt]) => {
    const f = Math.max(-1, Math.min(1, v / full)), left = 50 + Math.min(0, f) * 50, width = Math.abs(f) * 50;
    return `<div class="bar"><span class="name">${name}</span><span class="track"><span class="fill${Math.abs(f) >= 0.99 ? " sat" : ""}" style="left:${left}%;width:${width}%"></span></span><span class="val">${txt}</span></div>`;
  }).join("");
  $("hscale").textContent = fmt(row.horizontal_scale);
}

function showRow(row, frame) {
  $("t-s").textContent = fmt(row.t_s, 1);
  const phase = row.phase || "–";
  setBadge($("phase"), phase, phase.startsWith("operator_abort") ? "bad" : phase.startsWith("operator") ? "warn" : "ok");
  const ls = row.live_state || "–";
  setBadge($("live-state"), ls, ls === "run" ? "ok" : ls === "abort" || ls === "vehicle_lost" ? "bad" : "warn");
  $("band").textContent = finite(row.mission_band) ? String(row.mission_band) : "–";
  $("nav-status").textContent = row.nav_status || "–";
  $("hb-age").textContent = fmt(row.heartbeat_age_s);
  $("dvl-age").textContent = fmt(row.dvl_age_s);
  $("tick-late").textContent = finite(row.tick_late_s) ? (1000 * row.tick_late_s).toFixed(1) : "–";
  if (finite(row.overruns)) state.overruns = row.overruns;
  $("overruns").textContent = String(state.overruns);
  if (frame && finite(frame.dvl_hz)) $("dvl-hz").textContent = frame.dvl_hz.toFixed(1);
  drawThrust(row, frame);
  const rs = row.runner_state || "–";
  setBadge($("runner-state"), rs, rs === "following" ? "ok"
    : ["aborted", "surfacing", "vehicle_lost", "disarmed"].includes(rs) ? "bad" : "warn");
  if (finite(row.watchdog_flaps)) $("flaps").textContent = String(row.watchdog_flaps);
}

function addEvent(ev) {
  const li = document.createElement("li");
  const id = ev.id !== undefined ? ` #${ev.id}` : "";
  li.textContent = `${fmt(ev.t_s, 1)} s  ${ev.event}${id}: ${ev.detail}`;
  if (ev.event === "rejected") li.className = "err";
  const ol = $("events");
  ol.insertBefore(li, ol.firstChild);
  while (ol.children.length > 300) ol.removeChild(ol.lastChild);
}

// ---------------------------------------------------------------- acknowledgements
function ackLine(entry) {
  if (!entry.li) return;
  let text = `${entry.label}: `;
  if (entry.error) text += `error: ${entry.error}`;
  else if (entry.applied !== undefined) text += `#${entry.id} applied at t ${entry.applied.toFixed(2)} s`;
  else if (entry.id !== undefined) text += `#${entry.id} queued`;
  else text += "sending…";
  entry.li.textContent = text;
  entry.li.className = entry.error ? "err" : entry.applied !== undefined ? "applied" : "";
}

function markApplied(id, t) {
  const entry = state.byId.get(id);
  if (entry && entry.applied === undefined) { entry.applied = t; ackLine(entry); }
}

function onAck(entry, res) {
  if (res.ok) { entry.id = res.id; state.byId.set(res.id, entry); if (state.appliedEarly && state.appliedEarly.has(res.id)) markApplied(res.id, state.appliedEarly.get(res.id)); }
  else entry.error = res.error;
  window.netpenConsole.acks.push({ label: entry.label, ok: res.ok, id: res.id, error: res.error });
  if (entry.li) ackLine(entry);
}

// ---------------------------------------------------------------- commands
function send(kind, value = null, quiet = false) {
  // manual input past the floor only while the operator ticks the override (the runner logs it)
  const override = kind === "manual" && $("in-override").checked;
  const entry = { label: value === null ? kind : `${kind} ${value}`, kind };
  window.netpenConsole.sent.push({ kind, value, t_ms: performance.now() });
  if (!quiet) {
    entry.li = document.createElement("li");
    const ol = $("acks"); ol.insertBefore(entry.li, ol.firstChild);
    while (ol.children.length > 40) ol.removeChild(ol.lastChild);
    ackLine(entry);
  }
  if (state.cmdWs && state.cmdReady) {
    const cid = ++state.cid;
    state.pending.set(cid, entry);
    state.cmdWs.send(JSON.stringify(override ? { cid, kind, value, override } : { cid, kind, value }));
  } else {
    fetch("/api/command", {
      method: "POST", headers: { "Content-Type": "application/json", "X-Netpen-Token": state.token },
      body: JSON.stringify(override ? { kind, value, override } : { kind, value }),
    }).then((r) => r.json()).then((res) => onAck(entry, res))
      .catch((e) => onAck(entry, { ok: false, error: String(e) }));
  }
}

function connectCommands() {
  const proto = location.protocol === "https:" ? "wss" : "ws";
  const q = state.token ? `?token=${encodeURIComponent(state.token)}` : "";
  const ws = new WebSocket(`${proto}://${location.host}/ws/command${q}`);
  state.cmdWs = ws; state.cmdReady = false;
  ws.onmessage = (m) => {
    const msg = JSON.parse(m.data);
    if (msg.type === "ready") { state.cmdReady = true; setAccess(); }
    else if (msg.type === "refused") { state.cmdRefused = msg.error; setAccess(); }
    else if (msg.type === "ack") {
      const entry = state.pending.get(msg.cid); state.pending.delete(msg.cid);
      if (entry) onAck(entry, msg);
    }
  };
  ws.onclose = () => {
    state.cmdReady = false; setAccess();
    if (!state.cmdRefused) setTimeout(connectCommands, 1000);
  };
}

function setAccess() {
  const el = $("access");
  if (state.cmdReady) setBadge(el, state.tokenRequired ? "commanding (token)" : "commanding", "ok");
  else if (state.cmdRefused) setBadge(el, "read-only: " + state.cmdRefused, "bad");
  else setBadge(el, state.tokenRequired && !state.token ? "read-only (no token)" : "commands: connecting", "warn");
  $("token-row").style.display = state.tokenRequired ? "" : "none";
}

function wireButtons() {
  document.querySelectorAll("button[data-cmd]").forEach((b) => b.addEventListener("click", () => send(b.dataset.cmd)));
  document.querySelectorAll("button[data-set]").forEach((b) => b.addEventListener("click", () => {
    const el = $(b.dataset.input), raw = el.value.trim();
    const value = b.dataset.set === "set_direction" ? raw : raw === "" ? null : Number(raw);
    send(b.dataset.set, value);
  }));
  $("btn-token").addEventListener("click", () => {
    state.token = $("in-token").value.trim(); state.cmdRefused = null;
    if (state.cmdWs) { state.cmdWs.onclose = null; state.cmdWs.close(); }
    connectCommands();
  });
}

// ---------------------------------------------------------------- manual: gamepad and keyboard
function dead(v, dz) { return Math.abs(v) <= dz ? 0 : Math.sign(v) * (Math.abs(v) - dz) / (1 - dz); }
function clip(v) { return Math.max(-1, Math.min(1, v)); }

function readPad() {
  const pads = navigator.getGamepads ? Array.from(navigator.getGamepads() || []) : [];
  return pads.find((p) => p && p.connected) || null;
}

function padButtons(pad) {
  // Edge-triggered buttons (docs/console.md): A resume, B hold, X stop, Y direction toggle,
  // Back+Start abort, LB+Start arm, LB+Back disarm.
  const now = pad.buttons.map((b) => !!(b && (b.pressed || b.value > 0.5)));
  const was = state.padPrev;
  const rose = (i) => now[i] && !was[i];
  if (now[PAD.BACK] && now[PAD.START] && (rose(PAD.BACK) || rose(PAD.START))) send("abort");
  else if (now[PAD.LB] && rose(PAD.START)) send("arm");
  else if (now[PAD.LB] && rose(PAD.BACK)) send("disarm");
  else if (rose(PAD.A)) send("resume");
  else if (rose(PAD.B)) send("hold");
  else if (rose(PAD.X)) send("stop");
  else if (rose(PAD.Y)) {
    state.direction = state.direction === "starboard" ? "port" : "starboard";
    send("set_direction", state.direction);
  }
  state.padPrev = now;
}

function sticks() {
  let s = [0, 0, 0, 0];
  const pad = readPad();
  $("pad").textContent = pad ? pad.id || "connected" : "none";
  if (pad) {
    padButtons(pad);
    const ax = (i) => (pad.axes && finite(pad.axes[i]) ? pad.axes[i] : 0);
    const trig = (i) => (pad.buttons[i] ? pad.buttons[i].value || 0 : 0);
    s = [-dead(ax(1), STICK_DEAD), dead(ax(0), STICK_DEAD),
      dead(trig(PAD.RT), TRIGGER_DEAD) - dead(trig(PAD.LT), TRIGGER_DEAD), dead(ax(2), STICK_DEAD)];
  }
  const k = state.keys, f = k.has("Shift") ? 1 : KEY_FRACTION;
  const key = (plus, minus) => (k.has(plus) ? f : 0) - (k.has(minus) ? f : 0);
  const kb = [key("w", "s"), key("d", "a"), key("f", "r"), key("e", "q")];
  return s.map((v, i) => clip(v + kb[i]));
}

function manualTick() {
  const s = sticks(), t = performance.now();
  const active = s.some((v) => v !== 0);
  if (active && t - state.lastManual >= MANUAL_PERIOD_MS - 5) {
    send("manual", s.map((v) => Math.round(v * 1000) / 1000), true);
    state.lastManual = t; state.manualActive = true;
    $("manual-status").firstChild.textContent = `manual: ${s.map((v) => v.toFixed(2)).join(" ")} `;
  } else if (!active && state.manualActive) {
    send("manual", [0, 0, 0, 0], true); // the release: the brain holds (never back to autonomy)
    state.manualActive = false;
    $("manual-status").firstChild.textContent = "manual: released (hold) ";
  }
}

function wireKeys() {
  const typing = (e) => e.target && (e.target.tagName === "INPUT" || e.target.tagName === "SELECT");
  const norm = (e) => (e.key.length === 1 ? e.key.toLowerCase() : e.key);
  window.addEventListener("keydown", (e) => {
    if (typing(e)) return;
    const key = norm(e);
    if (key === "x" && e.shiftKey) { send("abort"); e.preventDefault(); return; }
    if (e.repeat) { if ("wasdqerf".includes(key)) e.preventDefault(); return; }
    if (key === " ") { send("hold"); e.preventDefault(); return; }
    if (key === "Enter") { send("resume"); e.preventDefault(); return; }
    state.keys.add(key); if (e.key === "Shift") state.keys.add("Shift");
  });
  window.addEventListener("keyup", (e) => { state.keys.delete(norm(e)); if (e.key === "Shift") state.keys.delete("Shift"); });
  window.addEventListener("blur", () => state.keys.clear()); // no stuck keys when the window loses focus
}

// ---------------------------------------------------------------- telemetry
let drawPending = false;
function scheduleDraw() {
  if (drawPending) return;
  drawPending = true;
  setTimeout(() => {
    drawPending = false;
    const rows = state.rows, row = rows[rows.length - 1];
    for (const c of Object.values(charts)) c.draw(rows);
    drawTopdown(row); drawCoverage(row);
  }, 0);
}

function onHello(msg) {
  state.info = msg.info; state.tokenRequired = msg.token_required;
  state.coverageBin = msg.coverage_bin || state.coverageBin;
  $("run-name").textContent = `${msg.info.name || ""} (${msg.info.task || ""}), x${msg.info.rate}`;
  $("tick-expect").textContent = String((msg.info.control_hz || 10) * (msg.info.rate || 1));
  const g = msg.info.guidance || {};
  if (finite(g.distance_m)) $("in-distance").value = g.distance_m;
  if (finite(g.speed_mps)) $("in-speed").value = g.speed_mps;
  if (finite(g.depth_m)) $("in-depth").value = g.depth_m;
  if (g.direction) { $("in-direction").value = g.direction; state.direction = g.direction; }
  const lim = msg.info.limits;
  if (lim) { // the bands every command is checked against (operator_limits), shown where they are typed
    const hi = (v, unit) => (v === null ? "no limit" : `${v.toFixed(2)} ${unit}`);
    $("limits").textContent = `limits: depth ${lim.depth_min_m.toFixed(1)}–${hi(lim.depth_max_m, "m")}, ` +
      `d_d >= ${lim.distance_min_m.toFixed(2)} m` + (lim.camera_max_m !== null ? ` (<= ${lim.camera_max_m} m camera)` : "") +
      `, U_d <= ${lim.speed_max_mps.toFixed(2)} m/s`;
    $("in-depth").min = lim.depth_min_m; if (lim.depth_max_m !== null) $("in-depth").max = lim.depth_max_m;
    $("in-distance").min = lim.distance_min_m; $("in-speed").max = lim.speed_max_mps.toFixed(2);
  }
  state.rows = msg.history || [];
  for (const c of msg.coverage || []) state.coverage.add(c.join(","));
  $("events").innerHTML = "";
  for (const ev of msg.events || []) addEvent(ev);
  state.appliedEarly = new Map((msg.applied || []).map((a) => [a.id, a.t_s]));
  setAccess();
  if (!state.cmdWs && (!state.tokenRequired || state.token)) connectCommands();
  if (state.rows.length) { showRow(state.rows[state.rows.length - 1], null); scheduleDraw(); }
}

function onTick(msg) {
  const nc = window.netpenConsole;
  nc.frames += 1;
  for (const ev of msg.events || []) addEvent(ev);
  for (const a of msg.applied || []) { state.appliedEarly.set(a.id, a.t_s); markApplied(a.id, a.t_s); }
  for (const c of msg.coverage_new || []) state.coverage.add(c.join(","));
  if (finite(msg.ticks_per_s)) $("tick-rate").textContent = msg.ticks_per_s.toFixed(1);
  if (msg.row) {
    nc.rowFrames += 1; nc.lastSeq = msg.seq; nc.rowTimesMs.push(performance.now());
    if (nc.rowTimesMs.length > 600) nc.rowTimesMs.shift();
    nc.lastRow = msg.row;
    state.rows.push(msg.row);
    const tEnd = msg.row.t_s;
    while (state.rows.length > 2 && state.rows[0].t_s < tEnd - WINDOW_S - 5) state.rows.shift();
    showRow(msg.row, msg);
    const now = performance.now(), recent = nc.rowTimesMs.filter((t) => now - t <= 2000);
    $("update-hz").textContent = recent.length > 1 ? ((recent.length - 1) / ((recent[recent.length - 1] - recent[0]) / 1000)).toFixed(1) : "–";
    scheduleDraw();
  }
}

function connectTelemetry() {
  const proto = location.protocol === "https:" ? "wss" : "ws";
  const ws = new WebSocket(`${proto}://${location.host}/ws/telemetry`);
  ws.onopen = () => setBadge($("conn"), "live", "ok");
  ws.onmessage = (m) => {
    const msg = JSON.parse(m.data);
    if (msg.type === "hello") onHello(msg); else if (msg.type === "tick") onTick(msg);
  };
  ws.onclose = () => { setBadge($("conn"), "disconnected", "bad"); setTimeout(connectTelemetry, 1000); };
}

window.addEventListener("error", (e) => window.netpenConsole.errors.push(String(e.message)));
makeCharts();
wireButtons();
wireKeys();
setInterval(manualTick, 50); // gamepad buttons polled at 20 Hz; manual sent at 10 Hz
connectTelemetry();
