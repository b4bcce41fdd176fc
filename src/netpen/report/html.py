"""``report.html``: one self-contained page a person opens after an inspection.

Works offline: plotly.js is embedded (no CDN) and the PNG figures are inlined
as data URIs. From the top: the verdict (a status badge with its word and
symbol, never colour alone), the metrics with their units and the limits they
are judged by (:mod:`netpen.metric_info`), the interactive 3-D scene (the net, the
trajectory coloured by the true crosstrack error, DVL hits), mission time in all
and per band, contacts, the mission timeline, the time plots, the events
(phase transitions apart from notes), coverage and every value of metrics.json.
A small script records render status, any script error and any plot label cut off at
its plot's edge on ``<body>`` (``data-rendered``, ``data-scene-points``, ``data-errors``,
``data-clipped-text``) so a headless browser test can check the page.
"""

from __future__ import annotations

import base64
import html
import json
import math
import re
from pathlib import Path

import numpy as np
import plotly.graph_objects as go
from plotly.subplots import make_subplots

from netpen.frames import rotation_from_euler
from netpen.metric_info import METRICS, format_value, limit_text, within_limit
from netpen.report.figures import (
    ALERT_PHASES,
    CROSSTRACK_CMAP,
    TIME_PLOTS,
    band_depths,
    crosstrack_norm,
    phase_colour,
    phase_segments,
    tracking_mask,
)
from netpen.report.findings import FINDINGS_PNGS, findings_html
from netpen.world.nets import Net

# verdict badges in Okabe-Ito colours, each with its own symbol and word so the status
# reads without colour too; (background, text colour, symbol)
STATUS_STYLE = {
    "ok": ("#009E73", "#ffffff", "\u2714"),
    "warning": ("#E69F00", "#000000", "!"),
    "failed": ("#D55E00", "#ffffff", "\u2716"),
    "not scored": ("#BBBBBB", "#000000", "\u2013"),
}

STATUS_SCRIPT = """
<script>
window.__netpenErrors = [];
window.addEventListener('error', function (e) { window.__netpenErrors.push(String(e.message)); });
(function () {
  var origError = console.error;
  console.error = function () {
    window.__netpenErrors.push(Array.prototype.join.call(arguments, ' '));
    origError.apply(console, arguments);
  };
})();
</script>
"""

FINISH_SCRIPT = """
<script>
(function () {
  function finish() {
    var scene = document.getElementById('scene3d');
    var gd = scene ? scene.querySelector('.js-plotly-plot') : null;
    var points = 0;
    if (gd && gd._fullData) {
      gd._fullData.forEach(function (t) { points += (t._length || 0); });
    }
    var canvases = scene ? scene.querySelectorAll('canvas').length : 0;
    document.body.setAttribute('data-scene-points', String(points));
    document.body.setAttribute('data-scene-canvases', String(canvases));
    document.body.setAttribute('data-errors', JSON.stringify(window.__netpenErrors));
    document.body.setAttribute('data-rendered', gd && gd._fullLayout ? '1' : '0');
    document.body.setAttribute('data-clipped-text', JSON.stringify(clippedText()));
  }
  // every SVG label of every plot (titles, ticks, legends, colour bars) that reaches past its
  // plot's box, where the page cuts it off
  function clippedText() {
    var out = [];
    document.querySelectorAll('.js-plotly-plot').forEach(function (plot) {
      var box = plot.getBoundingClientRect();
      plot.querySelectorAll('svg text').forEach(function (el) {
        var text = (el.textContent || '').trim();
        var r = el.getBoundingClientRect();
        if (!text || r.width === 0 || r.height === 0) { return; }
        if (r.left < box.left - 1 || r.right > box.right + 1 || r.top < box.top - 1 ||
            r.bottom > box.bottom + 1) {
          out.push(plot.id + ': ' + text);
        }
      });
    });
    return out;
  }
  if (document.readyState === 'complete') { setTimeout(finish, 500); }
  else { window.addEventListener('load', function () { setTimeout(finish, 500); }); }
})();
</script>
"""


def _net_wireframe(net: Net, z_max: float) -> list[go.Scatter3d]:
    outline = net.outline.sample(12)
    traces = []
    depths = np.linspace(0.0, z_max, 6)
    for z in depths:
        traces.append(
            go.Scatter3d(
                x=outline[:, 1],
                y=outline[:, 0],
                z=np.full(len(outline), -z),
                mode="lines",
                line={"color": "rgba(70,70,70,0.6)", "width": 2.5},
                showlegend=False,
                hoverinfo="skip",
            )
        )
    for p in outline[:: max(1, len(outline) // 32)]:
        traces.append(
            go.Scatter3d(
                x=[p[1], p[1]],
                y=[p[0], p[0]],
                z=[0.0, -z_max],
                mode="lines",
                line={"color": "rgba(70,70,70,0.4)", "width": 1.5},
                showlegend=False,
                hoverinfo="skip",
            )
        )
    traces[0].showlegend = True
    traces[0].name = "net"
    return traces


def _dvl_hits(cols: dict, geometry_beams_b: np.ndarray, p_dvl_b: np.ndarray, every: int = 20) -> np.ndarray:
    pts = []
    for i in range(0, len(cols["t_s"]), every):
        R = rotation_from_euler(cols["roll_rad"][i], cols["pitch_rad"][i], cols["yaw_rad"][i])
        origin = np.array([cols["north_m"][i], cols["east_m"][i], cols["down_m"][i]]) + R @ p_dvl_b
        for j in range(4):
            r = cols[f"range_{j + 1}_m"][i]
            if np.isfinite(r):
                pts.append(origin + r * (R @ geometry_beams_b[j]))
    return np.array(pts) if pts else np.zeros((0, 3))


def _depth_ticks(z_max: float) -> list[float]:
    """Depths [m] for the 3-D scene's vertical axis: 0 to ``z_max``, at most 5 (short at true scale)."""
    step = next((s for s in (1.0, 2.0, 5.0, 10.0, 20.0, 50.0) if z_max / s <= 4), 100.0)
    return [float(z) for z in np.arange(0.0, z_max + 1e-9, step)]


def _plotly_colourscale(cmap, n: int = 11) -> list[list]:
    """A matplotlib colour map as a plotly colour scale, so the PNGs and the page agree."""
    out = []
    for x in np.linspace(0.0, 1.0, n):
        r, g, b, _ = cmap(float(x))
        out.append([float(x), f"rgb({int(255 * r)},{int(255 * g)},{int(255 * b)})"])
    return out


def scene_figure(
    cols: dict, net: Net, beams_b: np.ndarray, p_dvl_b: np.ndarray, settle_s: float = 0.0
) -> go.Figure:
    """The interactive 3-D scene: net wireframe, trajectory coloured by y_e*, DVL hits.

    Parameters
    ----------
    cols : dict of numpy.ndarray
        The log's columns.
    net : Net
        The world's net.
    beams_b : numpy.ndarray
        (4, 3) unit beam directions of the forward DVL in {b}.
    p_dvl_b : numpy.ndarray
        The DVL's position in {b} [m].
    settle_s : float
        Samples before this do not set the colour limits.

    Returns
    -------
    plotly.graph_objects.Figure
        The scene.
    """
    z_max = net.wall_depth_m if math.isfinite(net.wall_depth_m) else float(np.nanmax(cols["down_m"]) + 3)
    fig = go.Figure(_net_wireframe(net, z_max))
    step = max(1, len(cols["t_s"]) // 4000)
    ye_all = np.asarray(cols["ye_true_m"], float)
    norm, extend = crosstrack_norm(ye_all, tracking_mask(cols, settle_s))
    ye = np.nan_to_num(ye_all[::step])
    clipped = " (beyond: end colour)" if extend != "neither" else ""
    fig.add_trace(
        go.Scatter3d(
            x=cols["east_m"][::step],
            y=cols["north_m"][::step],
            z=-cols["down_m"][::step],
            mode="lines",
            name="trajectory (colour: true crosstrack)",
            line={
                "color": ye,
                "colorscale": _plotly_colourscale(CROSSTRACK_CMAP),
                "cmin": norm.vmin,
                "cmax": norm.vmax,
                "width": 6,
                # under the scene, not beside it: a colour bar and its title at the side take
                # their width from the scene, which pushed the axis titles off the canvas
                "colorbar": {
                    "title": {
                        "text": f"true crosstrack y<sub>e</sub>* = d* − d<sub>d</sub> [m]: "
                        f"− closer to the net, + farther{clipped}",
                        "side": "top",
                    },
                    "orientation": "h",
                    "x": 0.5,
                    "xanchor": "center",
                    "y": 0.0,
                    "yanchor": "top",
                    "len": 0.8,
                    "thickness": 14,
                    "tickformat": ".2f",
                },
            },
            text=[
                f"t {t:.1f} s, {p}, depth {z:.1f} m"
                for t, p, z in zip(
                    cols["t_s"][::step], cols["phase"][::step], cols["down_m"][::step], strict=True
                )
            ],
            hovertemplate="%{text}<br>y<sub>e</sub>* %{line.color:.2f} m<extra></extra>",
        )
    )
    hits = _dvl_hits(cols, beams_b, p_dvl_b, every=max(1, len(cols["t_s"]) // 1500))
    if len(hits):
        fig.add_trace(
            go.Scatter3d(
                x=hits[:, 1],
                y=hits[:, 0],
                z=-hits[:, 2],
                mode="markers",
                name="DVL hits",
                # purple: apart from the trajectory's orange and blue, and from the grey net
                marker={"size": 1.3, "color": "rgba(170,51,119,0.35)"},
            )
        )
    axis = {
        "backgroundcolor": "#f4f4f4",
        "gridcolor": "#d0d0d0",
        "showbackground": True,
        "tickfont": {"size": 12},
    }
    # z is up (the surface on top) but labelled as depth, like every other depth in the report
    depth_ticks = _depth_ticks(z_max)
    fig.update_layout(
        template="plotly_white",
        scene={
            "xaxis": {**axis, "title": {"text": "east [m]", "font": {"size": 14}}},
            "yaxis": {**axis, "title": {"text": "north [m]", "font": {"size": 14}}},
            "zaxis": {
                **axis,
                "title": {"text": "depth [m, down]", "font": {"size": 14}},
                "tickvals": [-z for z in depth_ticks],
                "ticktext": [f"{z:g}" for z in depth_ticks],
            },
            "aspectmode": "data",
            # far enough that the axis titles, drawn outside the tick labels, stay on the canvas
            "camera": {"eye": {"x": 2.0, "y": 2.0, "z": 1.08}},
        },
        margin={"l": 0, "r": 0, "t": 36, "b": 0},
        title={"text": "Net, trajectory and DVL hits", "font": {"size": 16}},
        legend={"x": 0.0, "y": 1.0, "font": {"size": 13}, "bgcolor": "rgba(255,255,255,0.8)"},
    )
    return fig


PREDICTION_STYLE = {  # kind: legend label, colour, marker
    "predicted": ("predicted end, when the first lap began", "#D55E00", "diamond"),
    "repredicted": ("re-predicted end, after each lap", "#CC79A7", "circle"),
}
ACTUAL_END_COLOUR = "#009E73"

_PREDICTION = re.compile(r"mission (?:time )?(re-)?predicted:? ([-\d.]+) s")


def mission_predictions(events: list[dict], metrics: dict | None = None) -> list[dict]:
    """Every prediction of the mission's end the brain made, in time order.

    From the events (``mission predicted`` when the first lap began, ``mission time
    re-predicted`` after each lap); without such events, the two the metrics keep
    (``predicted_mission_time_s`` and ``repredicted_mission_time_s``, whose times are unknown).

    Parameters
    ----------
    events : list of dict
        From :func:`load_events` (``t_s``, ``reason``, and where recorded ``code`` and ``args``).
    metrics : dict, optional
        The run's metrics, for the fallback.

    Returns
    -------
    list of dict
        ``kind`` ("predicted" or "repredicted"), ``t_s`` (when it was made, s; NaN when
        unknown), ``end_s`` (the predicted mission time, s) and ``lap`` (laps done before it).
    """
    from netpen.brain.mission_events import EventCode

    out = []
    for e in events:
        code, args = e.get("code"), e.get("args") or []
        if code in (EventCode.MISSION_PREDICTED, EventCode.MISSION_REPREDICTED) and args:
            kind, end = ("predicted" if code == EventCode.MISSION_PREDICTED else "repredicted"), args[0]
        elif m := _PREDICTION.search(str(e.get("reason", ""))):
            kind, end = ("repredicted" if m[1] else "predicted"), m[2]
        else:
            continue
        out.append({"kind": kind, "t_s": float(e.get("t_s", math.nan)), "end_s": float(end)})
    if not out and metrics:
        for kind in PREDICTION_STYLE:
            value = metrics.get(f"{kind}_mission_time_s")
            if isinstance(value, int | float) and math.isfinite(value):
                out.append({"kind": kind, "t_s": math.nan, "end_s": float(value)})
    laps = 0
    for p in out:
        laps += p["kind"] == "repredicted"
        p["lap"] = laps
    return out


def timeline_notes(events: list[dict]) -> list[dict]:
    """The notes (events without a phase change) the timeline marks on the depth.

    A prediction of the mission's end is left out: the timeline draws it in its own panel.

    Parameters
    ----------
    events : list of dict
        From :func:`load_events`.

    Returns
    -------
    list of dict
        The notes, in time order.
    """
    return [
        e
        for e in events
        if e.get("from_phase") == e.get("to_phase") and not _PREDICTION.search(str(e.get("reason", "")))
    ]


def timeline_figure(cols: dict, bands_m=None, notes=(), metrics=None, predictions=None) -> go.Figure:
    """The mission timeline: the phases as a strip above depth against time (depth down), and
    with mission timing the predicted ends of the mission below.

    Parameters
    ----------
    cols : dict of numpy.ndarray
        The log's columns.
    bands_m : sequence of float, optional
        Band depths to mark [m]; by default read from the log.
    notes : sequence of dict
        Events that did not change the phase (``t_s``, ``reason``), marked on the depth.
    metrics : dict, optional
        The run's metrics: the actual end (``mission_time_s``), and the predictions when
        ``predictions`` is not given.
    predictions : list of dict, optional
        From :func:`mission_predictions`: each one is a mark in a third panel, at the time it
        was made against the end it predicted, with the actual end as a line; by default the
        two predictions in ``metrics``.

    Returns
    -------
    plotly.graph_objects.Figure
        The timeline.
    """
    t = np.asarray(cols["t_s"], float)
    down = np.asarray(cols["down_m"], float)
    if predictions is None:
        predictions = mission_predictions([], metrics)
    predictions = [p for p in predictions if math.isfinite(p["end_s"])]
    rows, heights = (3, [0.11, 0.6, 0.29]) if predictions else (2, [0.14, 0.86])
    fig = make_subplots(rows=rows, cols=1, shared_xaxes=True, row_heights=heights, vertical_spacing=0.04)
    by_phase: dict[str, list[tuple[float, float]]] = {}
    for p, a, b in phase_segments(t, cols["phase"]):
        by_phase.setdefault(p, []).append((a, b))
    for p, spans in by_phase.items():
        fig.add_trace(
            go.Bar(
                x=[b - a for a, b in spans],
                base=[a for a, _ in spans],
                y=["phase"] * len(spans),
                orientation="h",
                marker={
                    "color": phase_colour(p),
                    "line": {"color": "#555555", "width": 0.5},
                    "pattern": {"shape": "/" if p in ALERT_PHASES else ""},
                },
                name=p.replace("_", " "),
                legend="legend",
                showlegend=True,  # a lone phase would otherwise hide its legend
                customdata=[[a, b, b - a] for a, b in spans],
                hovertemplate=f"{p}: %{{customdata[0]:.1f}}–%{{customdata[1]:.1f}} s "
                "(%{customdata[2]:.1f} s)<extra></extra>",
            ),
            row=1,
            col=1,
        )
    step = max(1, len(t) // 5000)
    fig.add_trace(
        go.Scatter(
            x=t[::step],
            y=down[::step],
            name="depth",
            line={"color": "#0072B2", "width": 1.5},
            legend="legend2",
            hovertemplate="%{x:.1f} s: %{y:.1f} m<extra>depth</extra>",
        ),
        row=2,
        col=1,
    )
    if "depth_d_m" in cols:
        fig.add_trace(
            go.Scatter(
                x=t[::step],
                y=np.asarray(cols["depth_d_m"], float)[::step],
                name="depth reference",
                line={"color": "#000000", "width": 1, "dash": "dash"},
                legend="legend2",
                hovertemplate="%{x:.1f} s: %{y:.1f} m<extra>reference</extra>",
            ),
            row=2,
            col=1,
        )
    bands = list(bands_m) if bands_m is not None else band_depths(cols)
    for k, z in enumerate(bands, start=1):
        fig.add_hline(y=z, line={"color": "#777777", "width": 1, "dash": "dot"}, row=2, col=1)
        # labels in the right margin, where no curve runs under them
        fig.add_annotation(
            x=1.0,
            xref="paper",
            xanchor="left",
            xshift=6,
            y=z,
            yref="y2",
            text=f"band {k}: {z:.1f} m",
            showarrow=False,
            font={"size": 12, "color": "#333333"},
        )
    if notes:
        nt = np.array([n["t_s"] for n in notes], float)
        fig.add_trace(
            go.Scatter(
                x=nt,
                y=np.interp(nt, t, down) if t.size else nt * 0,
                mode="markers",
                name="note (no phase change)",
                marker={"symbol": "diamond-open", "size": 10, "color": "#000000", "line": {"width": 1.5}},
                text=[n["reason"] for n in notes],
                hovertemplate="%{x:.1f} s: %{text}<extra>note</extra>",
                legend="legend2",
            ),
            row=2,
            col=1,
        )
    deepest = float(np.nanmax(np.r_[down, bands])) if np.isfinite(down).any() else 1.0
    fig.update_yaxes(showticklabels=False, fixedrange=True, row=1, col=1)
    fig.update_yaxes(
        title={"text": "depth [m] (down)", "font": {"size": 14}},
        range=[deepest * 1.08 + 0.3, min(0.0, float(np.nanmin(down)))],  # reversed: depth grows down
        tickfont={"size": 13},
        zeroline=False,
        row=2,
        col=1,
    )
    fig.update_xaxes(title={"text": "time [s]", "font": {"size": 14}}, tickfont={"size": 13}, row=rows, col=1)
    if t.size:  # the bars' autorange pads past the run
        fig.update_xaxes(range=[float(t[0]), float(t[-1])])
    fig.update_layout(
        template="plotly_white",
        showlegend=True,
        barmode="overlay",
        bargap=0.0,
        height=440,
        title={"text": "Mission timeline", "font": {"size": 16}},
        margin={"l": 70, "r": 110, "t": 90, "b": 50},
        legend={
            "orientation": "h",
            "x": 0.0,
            "y": 1.02,
            "yanchor": "bottom",
            "font": {"size": 13},
            "title": {"text": "phase: "},
        },
        legend2={
            "orientation": "h",
            "x": 1.0,
            "xanchor": "right",
            "y": 1.02,
            "yanchor": "bottom",
            "font": {"size": 13},
        },
    )
    if predictions:
        _prediction_panel(fig, predictions, (metrics or {}).get("mission_time_s"), t)
    return fig


def _prediction_panel(fig: go.Figure, predictions: list[dict], actual, t: np.ndarray) -> None:
    """The third row of the timeline: each predicted end at the time it was made, the actual end."""
    t0 = float(t[0]) if t.size else 0.0
    # each value on the side of its mark away from the step line's rise or fall into it
    ordered = sorted(predictions, key=lambda p: p["t_s"] if math.isfinite(p["t_s"]) else t0)
    side = {
        id(p): "bottom center" if k and ordered[k - 1]["end_s"] > p["end_s"] else "top center"
        for k, p in enumerate(ordered)
    }
    for kind, (label, colour, symbol) in PREDICTION_STYLE.items():
        mine = [p for p in predictions if p["kind"] == kind]
        if not mine:
            continue
        # a prediction without its time (metrics only) sits at the start of the run
        x = [p["t_s"] if math.isfinite(p["t_s"]) else t0 for p in mine]
        text = ["first lap began" if kind == "predicted" else f"after lap {p['lap']}" for p in mine]
        fig.add_trace(
            go.Scatter(
                x=x,
                y=[p["end_s"] for p in mine],
                mode="markers+text",
                name=label,
                texttemplate="%{y:.0f} s",
                textposition=[side[id(p)] for p in mine],
                textfont={"size": 11, "color": "#333333"},
                cliponaxis=False,
                marker={
                    "symbol": symbol,
                    "size": 10,
                    "color": colour,
                    "line": {"color": "#000000", "width": 1},
                },
                customdata=text,
                hovertemplate="%{customdata} (%{x:.0f} s): end predicted at %{y:.0f} s<extra></extra>",
                legend="legend3",
            ),
            row=3,
            col=1,
        )
    fig.add_trace(  # each prediction holds until the next: the brain's view of the end over time
        go.Scatter(
            x=[p["t_s"] if math.isfinite(p["t_s"]) else t0 for p in ordered],
            y=[p["end_s"] for p in ordered],
            mode="lines",
            line={"color": "#777777", "width": 1, "shape": "hv"},
            showlegend=False,
            hoverinfo="skip",
        ),
        row=3,
        col=1,
    )
    ends = [p["end_s"] for p in predictions]
    if isinstance(actual, int | float) and math.isfinite(actual):
        fig.add_trace(
            go.Scatter(
                x=[t0, float(t[-1]) if t.size else t0],
                y=[float(actual), float(actual)],
                mode="lines",
                name=f"actual end: {actual:.0f} s",
                line={"color": ACTUAL_END_COLOUR, "width": 1.5},
                legend="legend3",
                hovertemplate=f"actual end: {actual:.0f} s<extra></extra>",
            ),
            row=3,
            col=1,
        )
        ends.append(float(actual))
    lo, hi = min(ends), max(ends)
    pad = max(0.25 * (hi - lo), 50.0)  # room for the value above or below each mark
    fig.update_yaxes(
        title={"text": "predicted<br>end [s]", "font": {"size": 14}},
        range=[lo - pad, hi + pad],
        tickfont={"size": 13},
        row=3,
        col=1,
    )
    fig.update_layout(
        height=600,
        margin={"b": 100},
        legend3={
            "orientation": "h",
            "x": 0.0,
            "y": -0.12,
            "yanchor": "top",
            "font": {"size": 13},
            "title": {"text": "mission time: "},
        },
    )


# -- page parts --------------------------------------------------------------------------------


def _esc(x) -> str:
    return html.escape(str(x))


def _num(x, fmt: str = "{:.1f}", unit: str = "") -> str:
    """A number at the given precision, "n/a" when missing or not finite (never 'nan')."""
    if x is None or isinstance(x, bool) or not isinstance(x, int | float) or not math.isfinite(x):
        return "n/a"
    return fmt.format(x) + (f" {unit}" if unit else "")


def _plain(v) -> str:
    """Any metrics.json value as short text, for the table of all values."""
    if isinstance(v, float):
        return _num(v, "{:.4g}")
    if isinstance(v, list):
        return "; ".join(_plain(x) for x in v) if v else "none"
    if isinstance(v, dict):
        return ", ".join(f"{k} {_plain(x)}" for k, x in v.items())
    return "n/a" if v is None or v == "" else str(v)


def verdict_html(metrics: dict) -> str:
    """The verdict banner: a badge (symbol and word, coloured by status), the line, the reasons.

    Parameters
    ----------
    metrics : dict
        The run's metrics, with ``verdict_status``, ``verdict`` and ``verdict_reasons``.

    Returns
    -------
    str
        An HTML fragment.
    """
    status = str(metrics.get("verdict_status", "not scored"))
    bg, fg, symbol = STATUS_STYLE.get(status, STATUS_STYLE["not scored"])
    line = str(metrics.get("verdict", "") or "no verdict in metrics.json")
    prefix = f"{status.upper()}: "
    if line.upper().startswith(prefix.upper()):
        line = line[len(prefix) :]
    reasons = metrics.get("verdict_reasons") or []
    items = "".join(f"<li>{_esc(r)}</li>" for r in reasons)
    return (
        f'<section id="verdict" class="verdict" data-status="{_esc(status)}" style="border-color:{bg}">'
        f'<span class="badge" style="background:{bg};color:{fg}">{symbol} {_esc(status.upper())}</span>'
        f'<span class="verdict-line">{_esc(line)}</span>'
        + (f'<ul class="reasons">{items}</ul>' if items else "")
        + "</section>"
    )


def metrics_table_html(metrics: dict, scenario) -> str:
    """The metrics in ``metric_info.METRICS`` order: label, value, limit and check.

    Parameters
    ----------
    metrics : dict
        The run's metrics.
    scenario : Scenario or None
        The scenario the limits come from; without it no limit is shown.

    Returns
    -------
    str
        An HTML table.
    """
    rows = []
    for m in METRICS:
        if m.key not in metrics:
            continue
        value = metrics[m.key]
        if isinstance(value, str) and not value:
            continue  # e.g. no abort reason: an empty row says nothing
        limit = limit_text(m.key, scenario) if scenario is not None else ""
        ok = within_limit(m.key, value, scenario) if scenario is not None else None
        check = {
            True: '<span class="pass">\u2714 pass</span>',
            False: '<span class="fail">\u2716 fail</span>',
        }.get(ok, '<span class="na">n/a</span>' if limit else '<span class="na">&ndash;</span>')
        scope = "tracking" if m.scope.startswith("after") else "whole run"
        rows.append(
            f'<tr class="{"fail-row" if ok is False else ""}" data-key="{_esc(m.key)}">'
            f'<th title="{_esc(m.means)}">{_esc(m.label)}</th>'
            f'<td class="num">{_esc(format_value(m.key, value))}</td>'
            f"<td class='nw'>{_esc(limit) or '&ndash;'}</td><td class='nw'>{check}</td>"
            f'<td class="scope">{scope}</td></tr>'
        )
    return (
        '<table class="metrics"><thead><tr><th>metric</th><th>value</th><th>limit</th><th>check</th>'
        '<th title="tracking: scored while following the net, after settle_s">scope</th></tr></thead>'
        f"<tbody>{''.join(rows)}</tbody></table>"
    )


def _duration_words(seconds: float) -> str:
    s = int(round(seconds))
    h, rem = divmod(s, 3600)
    m, sec = divmod(rem, 60)
    return (f"{h} h " if h else "") + (f"{m} min " if h or m else "") + f"{sec} s"


def mission_time_html(metrics: dict) -> str:
    """The report section on mission time, in all and per depth band (depth, time and share).

    Parameters
    ----------
    metrics : dict
        The run's metrics.json.

    Returns
    -------
    str
        An HTML ``<section>``, or "" when the run had no mission.
    """
    if "mission_time_s" not in metrics:
        return ""
    total = metrics["mission_time_s"]
    words = f" ({_duration_words(total)})" if isinstance(total, int | float) and math.isfinite(total) else ""
    bands = metrics.get("depth_bands_m") or []
    times = metrics.get("band_time_s") or []
    rows = []
    for k, z in enumerate(bands, start=1):
        bt = times[k - 1] if k - 1 < len(times) else None
        reached = isinstance(bt, int | float) and bt > 0
        share = _num(100 * bt / total, "{:.0f}", "%") if reached and total else "&ndash;"
        rows.append(
            f"<tr><td>{k}</td><td class='num'>{_num(z, '{:.1f}', 'm')}</td>"
            f"<td class='num'>{_num(bt, '{:.1f}', 's') if reached else 'not reached'}</td>"
            f"<td class='num'>{share}</td></tr>"
        )
    table = (
        '<table class="bands"><thead><tr><th>band</th><th>depth</th><th>time</th><th>share</th></tr></thead>'
        f"<tbody>{''.join(rows)}</tbody></table>"
        if rows
        else ""
    )
    return (
        '<section id="mission-time"><h2>Mission time</h2>'
        f'<p class="total">Total: <b>{_esc(format_value("mission_time_s", total))}</b>{_esc(words)}</p>'
        f"{predicted_time_html(metrics)}"
        f"{table}<p class='hint'>A band's time runs from its first to its last sample "
        "(band 1 includes the dive and the search).</p></section>"
    )


def predicted_time_html(metrics: dict) -> str:
    """Predicted versus actual mission time (``mission.plan`` "predict" or "fastest"), and the
    time ratio; "" when neither is in the metrics.

    Parameters
    ----------
    metrics : dict
        The run's metrics.json.

    Returns
    -------
    str
        An HTML table (class ``timing``).
    """
    actual = metrics.get("mission_time_s")
    rows = []
    for key, label in (
        ("predicted_mission_time_s", "predicted when the first lap began"),
        ("repredicted_mission_time_s", "re-predicted after the first lap"),
    ):
        value = metrics.get(key)
        if not isinstance(value, int | float) or not math.isfinite(value):
            continue
        share = (
            f"actual / predicted {actual / value:.2f}"
            if isinstance(actual, int | float) and math.isfinite(actual) and value > 0
            else ""
        )
        rows.append(
            f"<tr><th>{_esc(label)}</th><td class='num'>{_esc(format_value(key, value))}</td>"
            f"<td class='num'>{share}</td></tr>"
        )
    if rows:
        rows.append(
            f"<tr><th>actual</th><td class='num'>{_esc(format_value('mission_time_s', actual))}</td>"
            "<td></td></tr>"
        )
    ratio = metrics.get("mission_time_ratio")
    if isinstance(ratio, int | float) and math.isfinite(ratio):
        rows.append(
            "<tr><th title='mission time over the time the distance travelled along the net takes at U_d'>"
            f"mission time / (along-net distance / U_d)</th><td class='num'>{ratio:.2f}</td><td></td></tr>"
        )
    return f'<table class="timing"><tbody>{"".join(rows)}</tbody></table>' if rows else ""


def contacts_html(metrics: dict, scenario) -> str:
    """The report section listing each contact (closer than the collision distance).

    Without contacts, the section states the closest approach instead.

    Parameters
    ----------
    metrics : dict
        The run's metrics.json.
    scenario : Scenario or None
        The scenario that ran, for the collision limit; None omits the limit.

    Returns
    -------
    str
        An HTML ``<section>``.
    """
    contacts = metrics.get("contacts") or []
    limit = limit_text("min_clearance_m", scenario) if scenario is not None else ""
    if not contacts:
        closest = format_value("min_clearance_m", metrics.get("min_clearance_m"))
        surface = metrics.get("closest_surface") or "n/a"
        return (
            '<section id="contacts"><h2>Contacts</h2>'
            f"<p>No contact. Closest approach {_esc(closest)} to the {_esc(surface)}"
            + (f" (limit {_esc(limit)})" if limit else "")
            + ".</p></section>"
        )
    rows = "".join(
        f"<tr><td class='num'>{_num(c.get('t_s'), '{:.1f}', 's')}</td><td>{_esc(c.get('surface', ''))}</td>"
        f"<td class='num'>{_num(c.get('clearance_m'), '{:.2f}', 'm')}</td>"
        f"<td>{_passed(c.get('passed_through_s'))}</td></tr>"
        for c in contacts
    )
    return (
        f'<section id="contacts"><h2>Contacts <span class="count fail">{len(contacts)}</span></h2>'
        + (
            f"<p class='hint'>closer than the collision distance ({_esc(limit)} clearance needed)</p>"
            if limit
            else ""
        )
        + "<table><thead><tr><th>time</th><th>surface</th><th>closest clearance</th>"
        f"<th>passed through at</th></tr></thead><tbody>{rows}</tbody></table></section>"
    )


def _passed(t_s) -> str:
    return "no" if t_s is None else _num(t_s, "{:.1f}", "s")


_TRANSITION = re.compile(r"^\s*([-\d.]+) s (\S+) -> (\S+): (.*)$")
# "12.0 s (follow continues): reason", as sim/metrics.py words a note; "(follow) reason" before it
_NOTE = re.compile(r"^\s*([-\d.]+) s \((\S+)(?: continues)?\):? (.*)$")


def load_events(out_dir: Path, metrics: dict) -> list[dict]:
    """The mission's events as dicts (``t_s``, ``from_phase``, ``to_phase``, ``reason``).

    events.jsonl when it belongs to this run (as many events as ``mission_events``), else
    parsed from ``mission_events``; an event whose phases are equal is a note.

    Parameters
    ----------
    out_dir : Path
        The run folder.
    metrics : dict
        The run's metrics.

    Returns
    -------
    list of dict
        The events in time order.
    """
    texts = metrics.get("mission_events") or []
    path = Path(out_dir) / "events.jsonl"
    if path.is_file():
        try:
            events = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
        except json.JSONDecodeError:
            events = []
        if events and len(events) == len(texts):
            return events
    events = []
    for text in texts:
        if m := _TRANSITION.match(text):
            events.append({"t_s": float(m[1]), "from_phase": m[2], "to_phase": m[3], "reason": m[4]})
        elif m := _NOTE.match(text):
            events.append({"t_s": float(m[1]), "from_phase": m[2], "to_phase": m[2], "reason": m[3]})
    return events


def events_html(events: list[dict], cols: dict | None = None) -> str:
    """The events table: transitions (a phase change) and notes (no phase change) apart.

    Times are shown at 0.1 s and the depth there at 0.1 m.

    Parameters
    ----------
    events : list of dict
        From :func:`load_events`.
    cols : dict of numpy.ndarray, optional
        The log's columns, for the depth at each event.

    Returns
    -------
    str
        An HTML fragment (empty without events).
    """
    if not events:
        return ""
    t = np.asarray(cols["t_s"], float) if cols is not None else np.zeros(0)
    down = np.asarray(cols["down_m"], float) if cols is not None else np.zeros(0)
    rows = []
    n_notes = 0
    for e in events:
        note = e.get("from_phase") == e.get("to_phase")
        n_notes += note
        te = e.get("t_s")
        depth = float(np.interp(te, t, down)) if t.size and isinstance(te, int | float) else None
        to = e.get("to_phase", "")
        if note:
            kind = '<span class="tag note-tag">note</span>'
            change = f"during {_esc(e.get('from_phase', ''))} (no change)"
        else:
            warm = " alert" if to in ALERT_PHASES else ""
            kind = f'<span class="tag transition-tag{warm}">transition</span>'
            change = (
                f"{_esc(e.get('from_phase', ''))} &rarr; "
                f'<span class="phase-chip" style="background:{phase_colour(to)}">{_esc(to)}</span>'
            )
        rows.append(
            f'<tr class="{"note" if note else "transition"}"><td class="num">{_num(te, "{:.1f}", "s")}</td>'
            f'<td class="num">{_num(depth, "{:.1f}", "m")}</td><td>{kind}</td><td>{change}</td>'
            f"<td>{_esc(e.get('reason', ''))}</td></tr>"
        )
    n_trans = len(events) - n_notes
    return (
        f'<section id="events"><h2>Events</h2><p class="hint">{_count(n_trans, "phase transition")} and '
        f"{_count(n_notes, 'note')}. A transition changes the phase; a note is recorded during a phase "
        "and does not change it.</p>"
        "<table class='events'><thead><tr><th>time</th><th>depth</th><th>kind</th><th>phase</th>"
        f"<th>reason</th></tr></thead><tbody>{''.join(rows)}</tbody></table></section>"
    )


def _count(n: int, word: str) -> str:
    return f"{n} {word}{'' if n == 1 else 's'}"


def _depth_text(z: float) -> str:
    # coverage cells are 0.25 m: two decimals where needed, none wasted
    return f"{z:.2f}".rstrip("0").rstrip(".")


def unseen_html(metrics: dict, n: int = 9) -> str:
    """The largest unseen patches of the net, numbered as on the coverage figure.

    Parameters
    ----------
    metrics : dict
        The run's metrics.json.
    n : int
        List at most this many patches.

    Returns
    -------
    str
        HTML (a paragraph and a table), or "" when the run has no coverage.
    """
    if "coverage_fraction" not in metrics:
        return ""
    patches = metrics.get("unseen_patches") or []
    cover = format_value("coverage_fraction", metrics.get("coverage_fraction"))
    if not patches:
        return f"<p>Net coverage {_esc(cover)}: no unseen patch.</p>"
    rows = []
    for k, p in enumerate(patches[:n], start=1):
        a0, a1 = p["azimuth_deg"]
        if p.get("azimuth_span_deg", 0) >= 360:
            az = "all round"
        else:
            az = f"{a0:.0f}&ndash;{a1:.0f}&deg;" + (" (across north)" if p.get("crosses_north") else "")
        z0, z1 = p["depth_m"]
        share = p.get("unseen_share")
        rows.append(
            f"<tr><td>{k}</td><td class='num'>{_depth_text(z0)}&ndash;{_depth_text(z1)} m</td><td>{az}</td>"
            f"<td class='num'>{_num(p.get('area_m2'), '{:.1f}', 'm²')}</td>"
            f"<td class='num'>{_num(100 * share if share is not None else None, '{:.0f}', '%')}</td></tr>"
        )
    more = (
        f"<p class='hint'>and {len(patches) - n} smaller ones (metrics.json)</p>" if len(patches) > n else ""
    )
    return (
        f"<p>Net coverage {_esc(cover)}. Unseen patches, largest first:</p>"
        "<table><thead><tr><th>#</th><th>depth</th><th>azimuth</th><th>unseen area</th>"
        "<th title='share of the patch extent (depth x azimuth) that is unseen; "
        "metrics.json lists its parts'>of its extent</th></tr></thead>"
        f"<tbody>{''.join(rows)}</tbody></table>{more}"
    )


FIGURE_TITLES = {
    "crosstrack": "Crosstrack error",
    "heading": "Heading and heading error",
    "speed": "Speed, surge and sway",
    "thrusters": "Thruster forces and generalized force",
    "depth": "Depth and depth error",
    "track_ne": "Track, north-east plane",
    "track_3d": "Track in 3-D",
    "coverage": "Net coverage map",
}


def _img(path: Path) -> str:
    data = base64.b64encode(path.read_bytes()).decode()
    title = FIGURE_TITLES.get(path.stem, path.stem)
    return (
        f'<figure id="fig-{_esc(path.stem)}"><img alt="{_esc(title)}" src="data:image/png;base64,{data}">'
        f"<figcaption>{_esc(title)}</figcaption></figure>"
    )


def all_values_html(metrics: dict) -> str:
    """Every value of metrics.json under its raw key, for whoever wants the file's view.

    Parameters
    ----------
    metrics : dict
        The run's metrics.json.

    Returns
    -------
    str
        An HTML ``<details>`` block with one table row per key.
    """
    rows = "".join(f"<tr><th>{_esc(k)}</th><td>{_esc(_plain(v))}</td></tr>" for k, v in metrics.items())
    return (
        '<details id="all-values"><summary>All values in metrics.json</summary>'
        f"<table class='raw'>{rows}</table></details>"
    )


def _scenario_of(out_dir: Path):
    """The scenario the runner wrote next to the report (for the limits), or None."""
    path = out_dir / "scenario.toml"
    if not path.is_file():
        return None
    try:
        from netpen.scenario import load_scenario

        return load_scenario(path)
    except Exception:  # a report without limits beats no report
        return None


CSS = """
img.thumb { width: 72px; height: 72px; image-rendering: pixelated; }
table.findings td { vertical-align: middle; }
body { font-family: system-ui, -apple-system, "Segoe UI", sans-serif; margin: 0; color: #1f1f1f;
  background: #ffffff; font-size: 15px; }
main { max-width: 1500px; margin: 0 auto; padding: 12px 22px 40px; }
h1 { font-size: 1.45em; margin: 0.2em 0 0.3em; } h2 { font-size: 1.15em; margin: 1.1em 0 0.4em; }
nav a { margin-right: 1.1em; color: #0B5394; text-decoration: none; font-size: 0.95em; }
.verdict { display: flex; flex-wrap: wrap; align-items: center; gap: 0.4em 1em; border: 3px solid;
  border-radius: 8px; padding: 10px 14px; margin: 8px 0 12px; background: #fafafa; }
.badge { font-weight: 700; font-size: 1.25em; padding: 4px 14px; border-radius: 6px; letter-spacing: 0.04em; }
.verdict-line { font-size: 1.12em; font-weight: 600; }
.reasons { flex-basis: 100%; margin: 0.2em 0 0 1.2em; padding: 0; }
.top { display: grid; grid-template-columns: minmax(540px, 0.9fr) minmax(560px, 1.1fr); gap: 18px;
  align-items: start; }
@media (max-width: 1150px) { .top { grid-template-columns: 1fr; } }
table { border-collapse: collapse; font-size: 0.92em; }
th, td { border-bottom: 1px solid #dddddd; padding: 3px 9px; text-align: left; vertical-align: top; }
thead th { background: #f0f0f0; border-bottom: 2px solid #bbbbbb; font-weight: 600; }
tbody th { font-weight: 500; }
td.nw, td.scope { white-space: nowrap; }
td.num { text-align: right; font-variant-numeric: tabular-nums; white-space: nowrap; }
td.scope, .hint, .na { color: #666666; font-size: 0.9em; }
.pass { color: #00664A; font-weight: 600; } .fail { color: #A63D00; font-weight: 700; }
tr.fail-row { background: #FBE9DF; }
.metrics th[title] { cursor: help; }
.side { display: flex; flex-wrap: wrap; gap: 6px 36px; }
.total { font-size: 1.05em; margin: 0.2em 0 0.5em; }
.count { font-size: 0.8em; border: 1px solid; border-radius: 10px; padding: 0 7px; }
.tag { font-size: 0.8em; border-radius: 4px; padding: 1px 6px; border: 1px solid #888888;
  white-space: nowrap; }
.transition-tag { background: #e8eef7; }
.transition-tag.alert { background: #FBE2D5; border-color: #A63D00; }
.note-tag { background: #ffffff; border-style: dashed; }
tr.note td { color: #555555; font-style: italic; }
.phase-chip { padding: 0 6px; border-radius: 4px; border: 1px solid #999999; }
.plots { display: grid; grid-template-columns: repeat(auto-fill, minmax(640px, 1fr)); gap: 8px 16px; }
figure { margin: 0; } figure img { width: 100%; height: auto; border: 1px solid #eeeeee; }
figcaption { color: #555555; font-size: 0.9em; margin: 2px 0 8px; }
#coverage figure { max-width: 1100px; }
#scene3d { aspect-ratio: 1 / 1; min-height: 460px; max-height: 720px; }
details { margin-top: 1.5em; } .raw td { word-break: break-word; max-width: 900px; }
"""


def write_report(
    out_dir: Path,
    cols: dict,
    net: Net,
    metrics: dict,
    beams_b: np.ndarray,
    p_dvl_b: np.ndarray,
    title: str,
    scenario=None,
) -> Path:
    """Write ``report.html`` into ``out_dir``.

    Parameters
    ----------
    out_dir : Path
        The run folder; its PNG figures and events.jsonl are read from there.
    cols : dict of numpy.ndarray
        The log's columns.
    net : Net
        The world's net.
    metrics : dict
        The run's metrics (with the verdict).
    beams_b : numpy.ndarray
        (4, 3) unit beam directions of the forward DVL in {b}.
    p_dvl_b : numpy.ndarray
        The DVL's position in {b} [m].
    title : str
        The run's name.
    scenario : Scenario, optional
        The scenario that ran, for the limits; by default read from ``out_dir/scenario.toml``.

    Returns
    -------
    Path
        The report's path.
    """
    out_dir = Path(out_dir)
    if scenario is None:
        scenario = _scenario_of(out_dir)
    settle = scenario.metrics.settle_s if scenario is not None else 0.0
    scene = scene_figure(cols, net, beams_b, p_dvl_b, settle).to_html(
        full_html=False,
        include_plotlyjs=True,
        div_id="scene3d-plot",
        # as tall as its box (CSS keeps the box square): the scene fills a plot by its height,
        # so a fixed height in a narrow column pushed the axis titles off the sides
        default_height="100%",
        config={"responsive": True},
    )
    events = load_events(out_dir, metrics)
    predictions = mission_predictions(events, metrics)
    notes = timeline_notes(events)
    timeline = timeline_figure(cols, metrics.get("depth_bands_m"), notes, metrics, predictions).to_html(
        full_html=False, include_plotlyjs=False, div_id="timeline-plot"
    )
    pngs = {p.stem: p for p in sorted(out_dir.glob("*.png")) if p.stem not in FINDINGS_PNGS}
    findings = findings_html(out_dir, metrics)
    time_plots = "".join(_img(pngs.pop(n)) for n in TIME_PLOTS if n in pngs)
    tracks = "".join(_img(pngs.pop(n)) for n in ("track_ne", "track_3d") if n in pngs)
    coverage_png = _img(pngs.pop("coverage")) if "coverage" in pngs else ""
    others = "".join(_img(p) for p in pngs.values())
    coverage = unseen_html(metrics)
    kind = "inspection" if "mission_time_s" in metrics else "run"
    coverage_section = (
        f'<section id="coverage"><h2>Coverage</h2>{coverage}{coverage_png}</section>'
        if coverage or coverage_png
        else ""
    )
    nav = [("metrics", "Metrics"), ("scene3d", "3-D scene")]
    nav += [("mission-time", "Mission time")] if "mission_time_s" in metrics else []
    nav += [("timeline", "Timeline"), ("time-plots", "Time plots")]
    nav += [("events", "Events")] if events else []
    nav += [("coverage", "Coverage")] if coverage or coverage_png else []
    nav += [("findings", "Findings")] if findings else []
    nav += [("tracks", "Track"), ("all-values", "All values")]
    page = f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>netpen report: {_esc(title)}</title>
{STATUS_SCRIPT}
<style>{CSS}</style></head>
<body>
<main>
<h1>netpen {kind} report: {_esc(title)}</h1>
{verdict_html(metrics)}
<nav>{"".join(f'<a href="#{a}">{t}</a>' for a, t in nav)}</nav>
<div class="top">
<section id="metrics"><h2>Metrics</h2>{metrics_table_html(metrics, scenario)}
<p class="hint">Hover a metric for what it means. Check: &#x2714; pass / &#x2716; fail against the
limit; &ndash; not judged. Scope "tracking": scored while following the net after settle_s;
"whole run": every sample.</p></section>
<div id="scene3d">{scene}</div>
</div>
<div class="side">{mission_time_html(metrics)}{contacts_html(metrics, scenario)}</div>
<section id="timeline"><h2>Timeline</h2>{timeline}</section>
<section id="time-plots"><h2>Time plots</h2>
<p class="hint">Shaded by phase. The y axes are scaled to the tracking phases; what lies outside
(the initial approach) is clipped and labelled on the plot.</p>
<div class="plots">{time_plots}</div></section>
{events_html(events, cols)}
{coverage_section}
{findings}
<section id="tracks"><h2>Track</h2><div class="plots">{tracks}{others}</div></section>
{all_values_html(metrics)}
</main>
{FINISH_SCRIPT}
</body></html>"""
    path = out_dir / "report.html"
    path.write_text(page)
    return path
