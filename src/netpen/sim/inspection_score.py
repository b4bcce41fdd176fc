"""The payload's findings and measured net shape against the world (simulation only: truth).

A finding is true when its centre lies within a hole's half extent plus the gate (0.5 m along
the net, 0.3 m in depth, the acceptance tolerances of the inspection); each hole matches at most one
finding (the nearest), every other finding is false. Arc differences wrap on a closed net.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np

from netpen.inspection.netmap import NetFinding
from netpen.inspection.shape import NetShape, fill_azimuth, reconstruct
from netpen.scenario import Scenario
from netpen.sim.build import design_cage
from netpen.world import damage as dmg
from netpen.world.damage import NetDamage

GATE_ALONG_M = 0.5
GATE_DEPTH_M = 0.3


def score_findings(
    findings: list[NetFinding],
    damage: NetDamage,
    perimeter_m: float,
    min_size_m: float = 0.1,
    depth_window_m: tuple[float, float] | None = None,
) -> dict:
    """Recall, precision and location errors of the findings against the planted holes.

    Parameters
    ----------
    findings : list of NetFinding
        The payload's findings.
    damage : NetDamage
        The world's damage (truth).
    perimeter_m : float
        The net's true perimeter, m (inf for an open net).
    min_size_m : float
        Holes whose larger extent is below this do not count toward the recall (a finding on one
        is still true).
    depth_window_m : tuple of float, optional
        Only holes whose centre is in this depth range count toward the recall (the inspected
        depths); None: all.

    Returns
    -------
    dict
        ``holes`` (counted), ``found``, ``findings``, ``true``, ``false``, ``recall``,
        ``precision``, ``arc_error_max_m``, ``depth_error_max_m``, ``arc_error_rms_m``,
        ``depth_error_rms_m`` (over the true findings) and ``matches`` (per finding: the hole
        index or -1, and the errors).
    """
    holes = damage.holes
    counted = [
        i
        for i, h in enumerate(holes)
        if max(h.width_m, h.height_m) >= min_size_m
        and (depth_window_m is None or depth_window_m[0] <= h.depth_m <= depth_window_m[1])
    ]
    taken: dict[int, int] = {}
    matches = []
    order = sorted(range(len(findings)), key=lambda k: -findings[k].confidence)
    for k in order:
        f = findings[k]
        best, best_d = -1, math.inf
        for i, h in enumerate(holes):
            if i in taken:
                continue
            da = f.arc_m - h.arc_m
            if math.isfinite(perimeter_m):
                da = (da + 0.5 * perimeter_m) % perimeter_m - 0.5 * perimeter_m
            dz = f.depth_m - h.depth_m
            if abs(da) <= 0.5 * h.width_m + GATE_ALONG_M and abs(dz) <= 0.5 * h.height_m + GATE_DEPTH_M:
                d = math.hypot(da, dz)
                if d < best_d:
                    best, best_d, err = i, d, (da, dz)
        if best >= 0:
            taken[best] = k
            matches.append({"finding": k, "hole": best, "arc_error_m": err[0], "depth_error_m": err[1]})
        else:
            matches.append({"finding": k, "hole": -1, "arc_error_m": math.nan, "depth_error_m": math.nan})
    true = [m for m in matches if m["hole"] >= 0]
    found = sum(1 for i in counted if i in taken)
    ea = np.array([m["arc_error_m"] for m in true])
    ez = np.array([m["depth_error_m"] for m in true])
    return {
        "holes": len(counted),
        "found": found,
        "findings": len(findings),
        "true": len(true),
        "false": len(findings) - len(true),
        "recall": found / len(counted) if counted else math.nan,
        "precision": len(true) / len(findings) if findings else math.nan,
        "arc_error_max_m": float(np.max(np.abs(ea))) if len(ea) else math.nan,
        "depth_error_max_m": float(np.max(np.abs(ez))) if len(ez) else math.nan,
        "arc_error_rms_m": float(np.sqrt(np.mean(ea**2))) if len(ea) else math.nan,
        "depth_error_rms_m": float(np.sqrt(np.mean(ez**2))) if len(ez) else math.nan,
        "matches": matches,
    }


def findings_metrics(score: dict, chart_perimeter_m: float, true_perimeter_m: float, frames: int) -> dict:
    """The metrics.json keys of the findings (``findings_*``).

    Parameters
    ----------
    score : dict
        :func:`score_findings`.
    chart_perimeter_m : float
        The payload's lap-closure perimeter, m.
    true_perimeter_m : float
        The net's perimeter, m.
    frames : int
        Camera frames taken.

    Returns
    -------
    dict
        Flat keys, floats and ints only.
    """
    keys = ("holes", "found", "findings", "true", "false", "recall", "precision", "arc_error_max_m",
            "depth_error_max_m", "arc_error_rms_m", "depth_error_rms_m")  # fmt: skip
    out = {f"findings_{k}": score[k] for k in keys}
    out["findings_frames"] = frames
    out["findings_chart_perimeter_m"] = chart_perimeter_m
    out["findings_perimeter_error_m"] = chart_perimeter_m - true_perimeter_m
    return out


def looks_metrics(looks: list, findings: list[NetFinding], damage: NetDamage, perimeter_m: float) -> dict:
    """The reaction's confirming looks (``findings_looks*`` keys): how many, how many confirmed, and
    recall and precision once the findings a look did not confirm are dropped.

    Parameters
    ----------
    looks : list of netpen.inspection.payload.Look
        The payload's looks (empty without a reaction: the "after" scores equal the findings').
    findings : list of NetFinding
        The merged findings, marked by the looks.
    damage : NetDamage
        The world's damage (truth).
    perimeter_m : float
        The net's true perimeter, m.

    Returns
    -------
    dict
        ``findings_looks``, ``findings_looks_confirmed``, ``findings_recall_after_looks``,
        ``findings_precision_after_looks``.
    """
    kept = [f for f in findings if f.confirmed is not False]
    after = score_findings(kept, damage, perimeter_m)
    return {
        "findings_looks": len(looks),
        "findings_looks_confirmed": sum(1 for look in looks if look.confirmed),
        "findings_recall_after_looks": after["recall"],
        "findings_precision_after_looks": after["precision"],
    }


def write_findings(out_dir, findings: list[NetFinding], score: dict | None = None, looks=None) -> None:
    """findings.json and findings.csv (for a maintenance system), one row per finding.

    Parameters
    ----------
    out_dir : path-like
        The run folder.
    findings : list of NetFinding
        The findings.
    score : dict, optional
        :func:`score_findings`: adds the matched true hole (simulation only).
    looks : list of netpen.inspection.payload.Look, optional
        The reaction's confirming looks: looks.json.
    """
    out = Path(out_dir)
    rows = [f.as_dict() for f in findings]
    if score is not None:
        by_finding = {m["finding"]: m for m in score["matches"]}
        for k, row in enumerate(rows):
            row["true_hole"] = by_finding.get(k, {}).get("hole", -1)
    (out / "findings.json").write_text(json.dumps(rows, indent=2) + "\n")
    if looks:  # the reaction's confirming looks, each with its verdict and best frame
        (out / "looks.json").write_text(json.dumps([look.as_dict() for look in looks], indent=2) + "\n")
    with open(out / "findings.csv", "w", newline="") as fh:
        names = list(rows[0]) if rows else ["arc_m", "depth_m", "width_m", "height_m", "confidence"]
        w = csv.DictWriter(fh, fieldnames=names)
        w.writeheader()
        w.writerows(rows)


def true_perimeter_m(net) -> float:
    """The net's true perimeter (m) for an analytic closed outline, else inf.

    Parameters
    ----------
    net : Net
        The world's net.

    Returns
    -------
    float
        Perimeter, m.
    """
    try:
        return dmg.perimeter_m(net) if net.outline.closed else math.inf
    except (AttributeError, KeyError):
        return math.inf


def design_radius_function(s: Scenario):
    """The cage's design outline (the scenario's cage, undeformed: the farm's drawing) as a radius
    vs compass azimuth about its centre, tabulated every 0.1 deg.

    Parameters
    ----------
    s : Scenario
        A scenario with a cage net.

    Returns
    -------
    callable
        ``radius(azimuth_rad_array) -> radius_m_array``.
    """
    design = design_cage(s)
    grid = np.linspace(0.0, 2 * math.pi, 3600, endpoint=False)
    table = np.array([design._radius_at(a) for a in grid])
    return lambda az: np.interp(np.asarray(az) % (2 * math.pi), grid, table, period=2 * math.pi)


def true_shape(net, shape: NetShape) -> np.ndarray:
    """The world's net radius where the shape's bins were measured, from the true cage centre (truth).

    Parameters
    ----------
    net : Net or MeshNet
        The world's net (deformed or not), with ``center_ne``.
    shape : NetShape
        The reconstruction whose bins to fill.

    Returns
    -------
    numpy.ndarray, shape (nz, na)
        Radius, m.
    """
    c = np.asarray(net.center_ne, float)
    out = np.empty_like(shape.radius_m)
    for i, z_c in enumerate(shape.depth_m):
        for j, a_c in enumerate(shape.azimuth_rad):
            # where the bin's hits were (their median), else the bin's centre
            a, z = a_c, z_c
            if shape.at_azimuth_rad is not None and math.isfinite(shape.at_azimuth_rad[i, j]):
                a, z = shape.at_azimuth_rad[i, j], shape.at_depth_m[i, j]
            out[i, j] = net.ray_cast(np.array([c[0], c[1], z]), np.array([math.cos(a), math.sin(a), 0.0]))
    return out


def shape_metrics(shape: NetShape, net) -> dict:
    """The measured shape against the world's net (``shape_*`` keys of metrics.json).

    Parameters
    ----------
    shape : NetShape
        The reconstruction from the DVL hits.
    net : Net or MeshNet
        The world's net (truth).

    Returns
    -------
    dict
        ``shape_hits``, ``shape_bins``, ``shape_radius_rms_m`` (over the bins with hits: per bin
        the median over its hits of the measured radius less the world's at the hit),
        ``shape_radius_bias_m``, ``shape_surface_rms_m`` (the same with the hits' distance from the
        world's net surface, which a radius misjudges where the net runs nearly radially, on the
        flanks of a push-in), ``shape_depth_range_m``, ``shape_slab_volume_loss`` and its true
        value ``shape_slab_volume_loss_true`` over the same bins, ``shape_volume_loss_error_pp``,
        ``shape_world_volume_loss`` (the whole pen, when the world's net is deformed) and where the
        net is pushed in (``shape_pushed_in_*``).
    """
    truth = true_shape(net, shape)
    ok = np.isfinite(shape.radius_m) & np.isfinite(truth)
    err = (shape.radius_m - truth)[ok]
    surface = np.abs(err)
    if shape.samples is not None and len(shape.samples):
        # hit by hit: the measured radius against the world's at the hit's own azimuth and depth,
        # the median per bin (the net's radius changes fast across a bin where it is pushed in)
        c = np.asarray(net.center_ne, float)
        az, z, r, key = shape.samples.T
        r_true = np.array(
            [net.ray_cast(np.array([c[0], c[1], zz]), np.array([math.cos(a), math.sin(a), 0.0])) for a, zz in
             zip(az, z, strict=True)]
        )  # fmt: skip
        e = r - r_true
        good = np.isfinite(e) & np.isfinite(shape.radius_m.ravel()[key.astype(int)])
        keys = key[good].astype(int)
        err = np.array([np.median(e[good][keys == k]) for k in np.unique(keys)])
        # and the distance of each hit from the world's net surface (signed: inside negative)
        pts = np.column_stack([c[0] + r * np.cos(az), c[1] + r * np.sin(az), z])
        dist = np.array([np.linalg.norm(net.closest_point(q) - q) for q in pts]) * np.sign(e)
        surface = np.array([np.median(dist[good][keys == k]) for k in np.unique(keys)])
    rows = np.all(np.isfinite(fill_azimuth(shape.radius_m)), axis=1)
    loss = shape.slab_volume_loss()
    loss_true = (
        float(1.0 - np.sum(truth[rows] ** 2) / np.sum(shape.design_m[rows] ** 2)) if rows.any() else math.nan
    )
    pushed = shape.pushed_in()
    return {
        "shape_hits": shape.hits,
        "shape_bins": len(err),
        "shape_radius_rms_m": float(np.sqrt(np.mean(err**2))) if len(err) else math.nan,
        "shape_radius_bias_m": float(np.mean(err)) if len(err) else math.nan,
        "shape_surface_rms_m": float(np.sqrt(np.mean(surface**2))) if len(surface) else math.nan,
        "shape_depth_range_m": [float(shape.depth_m[rows].min()), float(shape.depth_m[rows].max())]
        if rows.any()
        else [],
        "shape_slab_volume_loss": loss,
        "shape_slab_volume_loss_true": loss_true,
        "shape_volume_loss_error_pp": 100.0 * (loss - loss_true),
        "shape_world_volume_loss": float(getattr(net, "volume_loss", 0.0)),
        "shape_pushed_in_azimuth_deg": pushed["azimuth_deg"],
        "shape_pushed_in_depth_m": pushed["depth_m"],
        "shape_pushed_in_m": pushed["displacement_m"],
    }


def inspection_results(payload, world, s: Scenario) -> tuple[list, dict | None, dict]:
    """What the payload found and measured, scored against the world (truth) for metrics.json.

    Parameters
    ----------
    payload : InspectionPayload
        The run's payload (after the run).
    world : World
        The run's world (truth: damage, net).
    s : Scenario
        The scenario.

    Returns
    -------
    findings : list of NetFinding
        The merged findings (empty without images).
    score : dict or None
        :func:`score_findings` when the world has damage.
    metrics : dict
        ``findings_*`` and ``shape_*`` keys.
    """
    out: dict = {}
    findings, score = [], None
    if world.camera is not None:
        findings = payload.findings()
        P = true_perimeter_m(world.net)
        score = score_findings(findings, world.damage, P)
        out.update(findings_metrics(score, payload.chart().perimeter_m, P, payload.frames))
        out.update(looks_metrics(payload.looks, findings, world.damage, P))
    if s.payload.net_shape and s.net.kind == "cage" and len(payload.hits) > 100:
        radius = design_radius_function(s)
        shape = reconstruct(
            np.array(payload.hits),
            payload.beams_b,
            payload.p_dvl_b,
            radius,
            payload.center_guess(radius),
            payload.band_spans_s(),
        )
        payload.shape = shape
        out.update(shape_metrics(shape, world.net))
    return findings, score, out
