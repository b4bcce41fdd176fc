"""``report.html``: one self-contained page a person opens after an inspection.

Works offline: plotly.js is embedded (no CDN) and the PNG figures are inlined
as data URIs. It holds an interactive 3-D scene (the net, the trajectory
coloured by the true crosstrack error, DVL hits), the mission timeline, the
figures and the metrics. A small script records render status and any script
error on ``<body>`` (``data-rendered``, ``data-scene-points``, ``data-errors``) so
a headless browser test can check the page.
"""

from __future__ import annotations

import base64
import html
import json
import math
from pathlib import Path

import numpy as np
import plotly.graph_objects as go

from netpen.frames import rotation_from_euler
from netpen.world.nets import Net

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
                line={"color": "rgba(90,90,90,0.5)", "width": 2},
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
                line={"color": "rgba(90,90,90,0.35)", "width": 1},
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


def scene_figure(cols: dict, net: Net, beams_b: np.ndarray, p_dvl_b: np.ndarray) -> go.Figure:
    z_max = net.wall_depth_m if math.isfinite(net.wall_depth_m) else float(np.nanmax(cols["down_m"]) + 3)
    fig = go.Figure(_net_wireframe(net, z_max))
    step = max(1, len(cols["t_s"]) // 4000)
    ye = np.nan_to_num(cols["ye_true_m"][::step])
    fig.add_trace(
        go.Scatter3d(
            x=cols["east_m"][::step],
            y=cols["north_m"][::step],
            z=-cols["down_m"][::step],
            mode="lines",
            name="trajectory (colour: true crosstrack, m)",
            line={
                "color": ye,
                "colorscale": "RdBu",
                "cmin": -0.5,
                "cmax": 0.5,
                "width": 5,
                "colorbar": {"title": {"text": "y_e* [m]"}, "len": 0.6},
            },
            text=[
                f"t {t:.0f} s, {p}" for t, p in zip(cols["t_s"][::step], cols["phase"][::step], strict=True)
            ],
            hovertemplate="%{text}<br>y_e* %{line.color:.2f} m<extra></extra>",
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
                marker={"size": 1.5, "color": "rgba(230,120,0,0.6)"},
            )
        )
    fig.update_layout(
        scene={
            "xaxis_title": "east [m]",
            "yaxis_title": "north [m]",
            "zaxis_title": "up [m]",
            "aspectmode": "data",
        },
        margin={"l": 0, "r": 0, "t": 30, "b": 0},
        height=650,
        title="Net, trajectory and DVL hits",
        legend={"x": 0.0, "y": 1.0},
    )
    return fig


def timeline_figure(cols: dict) -> go.Figure:
    t, phase = cols["t_s"], cols["phase"]
    fig = go.Figure()
    start = 0
    colours = {}
    palette = [
        "#4C78A8",
        "#F58518",
        "#54A24B",
        "#E45756",
        "#72B7B2",
        "#B279A2",
        "#FF9DA6",
        "#9D755D",
        "#BAB0AC",
    ]
    for i in range(1, len(t) + 1):
        if i == len(t) or phase[i] != phase[start]:
            p = phase[start]
            colours.setdefault(p, palette[len(colours) % len(palette)])
            fig.add_trace(
                go.Bar(
                    x=[t[min(i, len(t) - 1)] - t[start]],
                    y=["mission"],
                    base=[t[start]],
                    orientation="h",
                    marker_color=colours[p],
                    name=p,
                    legendgroup=p,
                    showlegend=p not in [tr.name for tr in fig.data],
                    hovertext=f"{p}: {t[start]:.0f} s",
                )
            )
            start = i
    fig.add_trace(go.Scatter(x=t, y=cols["down_m"], name="depth [m]", yaxis="y2", line={"color": "black"}))
    fig.update_layout(
        barmode="stack",
        height=300,
        title="Mission timeline",
        xaxis_title="time [s]",
        yaxis2={"overlaying": "y", "side": "right", "autorange": "reversed", "title": "depth [m]"},
        margin={"l": 60, "r": 60, "t": 40, "b": 40},
    )
    return fig


def _img(path: Path) -> str:
    data = base64.b64encode(path.read_bytes()).decode()
    return (
        f'<figure><img alt="{path.stem}" src="data:image/png;base64,{data}">'
        f"<figcaption>{path.stem}</figcaption></figure>"
    )


def write_report(
    out_dir: Path, cols: dict, net: Net, metrics: dict, beams_b: np.ndarray, p_dvl_b: np.ndarray, title: str
) -> Path:
    out_dir = Path(out_dir)
    scene = scene_figure(cols, net, beams_b, p_dvl_b).to_html(
        full_html=False, include_plotlyjs=True, div_id="scene3d-plot"
    )
    timeline = timeline_figure(cols).to_html(full_html=False, include_plotlyjs=False)
    rows = []
    for k, v in metrics.items():
        if isinstance(v, list):
            v = "<br>".join(html.escape(json.dumps(x) if not isinstance(x, str) else x) for x in v) or "-"
        elif isinstance(v, float):
            v = f"{v:.4g}"
        else:
            v = html.escape(str(v))
        rows.append(f"<tr><th>{html.escape(k)}</th><td>{v}</td></tr>")
    figures = "".join(_img(p) for p in sorted(out_dir.glob("*.png")))
    outcome = html.escape(str(metrics.get("mission_outcome", "")))
    coverage = 100 * metrics.get("coverage_fraction", float("nan"))
    closest = metrics.get("min_true_distance_m", float("nan"))
    page = f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>netpen report: {html.escape(title)}</title>
{STATUS_SCRIPT}
<style>
body {{ font-family: system-ui, sans-serif; margin: 1.5em; color: #222; }}
table {{ border-collapse: collapse; font-size: 0.9em; }} th, td {{ border: 1px solid #ccc; padding: 3px 8px;
text-align: left; vertical-align: top; }} th {{ background: #f4f4f4; }}
figure {{ display: inline-block; margin: 0.5em; }} img {{ max-width: 640px; }}
.outcome {{ font-size: 1.2em; font-weight: bold; }}
</style></head>
<body>
<h1>netpen inspection report: {html.escape(title)}</h1>
<p class="outcome">Outcome: {outcome or "n/a"} &mdash; coverage {coverage:.1f} %,
closest approach {closest:.2f} m</p>
<div id="scene3d">{scene}</div>
<div id="timeline">{timeline}</div>
<h2>Metrics</h2><table>{"".join(rows)}</table>
<h2>Figures</h2>{figures}
{FINISH_SCRIPT}
</body></html>"""
    path = out_dir / "report.html"
    path.write_text(page)
    return path
