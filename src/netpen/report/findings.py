"""The findings of an inspection in the report: the unrolled net map, thumbnails, the table.

Written next to the run's other outputs: ``findings_map.png`` (arc x depth: the frames' footprints,
the findings, and in simulation the planted holes and distractors), ``findings/finding_<k>.png``
(the best crop of each finding) and ``net_shape.png`` (the measured radius and the deformation),
read back by :func:`findings_html` for report.html.
"""

from __future__ import annotations

import base64
import json
import math
from pathlib import Path

import numpy as np

FINDINGS_DIR = "findings"
FINDINGS_PNGS = ("findings_map", "pr_curve", "net_shape")  # shown in the findings section only


def write_findings_figures(
    out_dir, payload, findings: list, damage=None, perimeter_m: float = math.inf
) -> None:
    """The findings map and the thumbnails.

    Parameters
    ----------
    out_dir : path-like
        The run folder.
    payload : InspectionPayload
        The run's payload (its chart and frame footprints).
    findings : list of NetFinding
        The merged findings.
    damage : NetDamage, optional
        The planted truth (simulation): drawn as outlines.
    perimeter_m : float
        The arc axis' extent, m (inf: from the data).
    """
    import cv2
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    out = Path(out_dir)
    chart = payload.chart()
    P = chart.perimeter_m if math.isfinite(chart.perimeter_m) else perimeter_m
    fig, ax = plt.subplots(figsize=(12, 4.2))
    for fp in payload.footprints:
        a0 = chart.arc_m(fp.s_net_m, fp.band)
        ax.add_patch(Rectangle((a0 + fp.along_lo_m, fp.depth_lo_m), fp.along_hi_m - fp.along_lo_m,
                               fp.depth_hi_m - fp.depth_lo_m, color="0.85", lw=0, zorder=0))  # fmt: skip
    if damage is not None:
        for r in damage.ropes:
            if r.orientation == "vertical":
                ax.plot([r.position_m, r.position_m], [r.start_m, r.end_m], color="0.55", lw=1, zorder=1)
        for f in damage.fouling:
            ax.add_patch(plt.Circle((f.arc_m, f.depth_m), f.radius_m, color="tab:green", alpha=0.3, zorder=1))
        for i, h in enumerate(damage.holes):
            poly = h.polygon_m()
            ax.fill(poly[:, 0], poly[:, 1], fc="none", ec="tab:blue", lw=1.2, zorder=2)
            ax.annotate(str(i), (h.arc_m, h.depth_m - 0.5 * h.height_m - 0.15), color="tab:blue", fontsize=7,
                        ha="center", va="bottom")  # fmt: skip
    for k, f in enumerate(findings):
        ax.add_patch(Rectangle((f.arc_m - f.width_m / 2, f.depth_m - f.height_m / 2), f.width_m, f.height_m,
                               fc="none", ec="tab:red", lw=1.5, zorder=3))  # fmt: skip
        ax.annotate(f"F{k + 1}", (f.arc_m, f.depth_m + f.height_m / 2 + 0.1), color="tab:red", fontsize=8,
                    ha="center", va="top")  # fmt: skip
    ax.set_xlim(0, P if math.isfinite(P) else None)
    ax.invert_yaxis()
    ax.set_xlabel("arc along the net (m, from the north mooring point, clockwise)")
    ax.set_ylabel("depth (m)")
    title = "Findings (red F) on the unrolled net; grey: what the camera saw"
    ax.set_title(
        title + ("; blue: planted holes, green: fouling, grey lines: ropes" if damage else ""), fontsize=9
    )
    fig.tight_layout()
    fig.savefig(out / "findings_map.png", dpi=110)
    plt.close(fig)
    thumbs = out / FINDINGS_DIR
    thumbs.mkdir(exist_ok=True)
    for old in thumbs.glob("finding_*.png"):
        old.unlink()
    for k, f in enumerate(findings):
        if f.thumbnail is not None:
            cv2.imwrite(str(thumbs / f"finding_{k + 1}.png"), f.thumbnail)


def write_shape_figure(out_dir, shape, truth: np.ndarray | None = None) -> None:
    """The measured net shape: inward displacement from the design vs azimuth and depth.

    Parameters
    ----------
    out_dir : path-like
        The run folder.
    shape : NetShape
        The reconstruction.
    truth : numpy.ndarray, optional
        The world's radius on the same bins (simulation), for a second panel.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = [("measured (DVL)", shape.design_m - shape.radius_m)]
    if truth is not None:
        panels.append(("world's net", shape.design_m - truth))
    fig, axes = plt.subplots(1, len(panels), figsize=(6 * len(panels), 3.6), squeeze=False)
    vmax = float(np.nanmax([np.nanmax(p) for _, p in panels])) if panels else 1.0
    az = np.degrees(shape.azimuth_rad)
    for ax, (name, disp) in zip(axes[0], panels, strict=True):
        im = ax.pcolormesh(
            az, shape.depth_m, disp, vmin=0.0, vmax=max(vmax, 0.1), cmap="magma_r", shading="nearest"
        )
        ax.invert_yaxis()
        ax.set_xlabel("azimuth from the cage centre (deg)")
        ax.set_ylabel("depth (m)")
        ax.set_title(f"net pushed in from the design, {name}", fontsize=9)
        fig.colorbar(im, ax=ax, label="m")
    fig.tight_layout()
    fig.savefig(Path(out_dir) / "net_shape.png", dpi=110)
    plt.close(fig)


def _png(path: Path, alt: str, cls: str = "") -> str:
    data = base64.b64encode(path.read_bytes()).decode()
    return f'<img class="{cls}" alt="{alt}" src="data:image/png;base64,{data}">'


def findings_html(out_dir, metrics: dict) -> str:
    """The report's findings section: map, table with thumbnails, detector PR curve, net shape.

    Parameters
    ----------
    out_dir : path-like
        The run folder (findings.json, findings_map.png, findings/, pr_curve.png, net_shape.png).
    metrics : dict
        The run's metrics (``findings_*``, ``shape_*``).

    Returns
    -------
    str
        An HTML section, or "" when the run has neither findings nor a measured shape.
    """
    out = Path(out_dir)
    parts = []
    fj = out / "findings.json"
    if fj.is_file():
        rows = json.loads(fj.read_text())
        summary = f"{len(rows)} finding(s) from {metrics.get('findings_frames', 0)} frames"
        if "findings_recall" in metrics and metrics.get("findings_holes"):
            summary += (
                f"; against the planted holes: recall {metrics['findings_recall']:.2f}, precision "
                f"{metrics['findings_precision']:.2f}, largest error "
                f"{metrics['findings_arc_error_max_m']:.2f} m "
                f"along the net and {metrics['findings_depth_error_max_m']:.2f} m in depth"
            )
        parts.append(f"<p>{summary}.</p>")
        if (out / "findings_map.png").is_file():
            parts.append(f"<figure>{_png(out / 'findings_map.png', 'findings map')}</figure>")
        head = ("#", "", "arc (m)", "depth (m)", "size (m)", "confidence", "seen / in view", "true hole")
        body = []
        for k, r in enumerate(rows, 1):
            thumb = out / FINDINGS_DIR / f"finding_{k}.png"
            img = _png(thumb, f"finding {k}", "thumb") if thumb.is_file() else ""
            true = r.get("true_hole", "")
            true = "" if true == "" else ("no" if true < 0 else str(true))
            body.append(
                f"<tr><td>F{k}</td><td>{img}</td><td>{r['arc_m']:.2f}</td><td>{r['depth_m']:.2f}</td>"
                f"<td>{r['width_m']:.2f} x {r['height_m']:.2f}</td><td>{r['confidence']:.2f}</td>"
                f"<td>{r['sightings']} / {r['views']}</td><td>{true}</td></tr>"
            )
        parts.append(
            "<table class='findings'><tr>" + "".join(f"<th>{h}</th>" for h in head) + "</tr>" + "".join(body)
            + "</table><p class='hint'>Also in findings.csv and findings.json.</p>"
        )  # fmt: skip
    if (out / "pr_curve.png").is_file():
        parts.append(
            "<h3>The detector alone</h3><p class='hint'>Precision-recall over rendered frames with a known "
            "answer (hole, distractor or clean net; ranges 1.5-4 m): "
            "<code>netpen detect --evaluate 500 --out RUN</code>.</p>"
            f"<figure>{_png(out / 'pr_curve.png', 'precision-recall curve')}</figure>"
        )
    if (out / "net_shape.png").is_file():
        s = metrics
        text = (
            f"The net's shape from {s.get('shape_hits', 0)} DVL hits: volume loss of the inspected slab "
            f"{100 * s.get('shape_slab_volume_loss', math.nan):.1f} %"
        )
        if "shape_slab_volume_loss_true" in s:
            text += (
                f" (world: {100 * s['shape_slab_volume_loss_true']:.1f} %), radius error "
                f"{s.get('shape_radius_rms_m', math.nan):.2f} m RMS"
            )
        text += (
            f"; pushed in most at azimuth {s.get('shape_pushed_in_azimuth_deg', math.nan):.0f} deg, "
            f"{s.get('shape_pushed_in_depth_m', math.nan):.1f} m deep, "
            f"by {s.get('shape_pushed_in_m', math.nan):.2f} m."
        )
        parts.append(
            f"<h3>Net shape</h3><p>{text}</p><figure>{_png(out / 'net_shape.png', 'net shape')}</figure>"
        )
    if not parts:
        return ""
    return '<section id="findings"><h2>Findings</h2>' + "".join(parts) + "</section>"
