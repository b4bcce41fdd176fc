"""Evaluation of the hole detector on rendered frames with a known answer.

Every frame is one of: a hole (0.1-0.5 m), a distractor (rope, fouling patch, a broken
bar, or a dense fish school) or clean net; range to the net uniform in 1.5-4 m, the view
up to ~30 deg off the net's normal (yaw) and 10 deg in pitch, random turbidity and
fish. A finding matches a hole when its centre lies in the hole's image box grown by a
quarter of its size (at least 10 px); each hole matches at most one finding. Over all
findings sorted by confidence this gives the precision-recall curve and the average
precision (area under the interpolated curve).

The frames are rendered with the world's camera over planted damage, so the answer is the
world's truth: the evaluation is a study of the detector, not part of :mod:`netpen.vision`,
which sees only images.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from netpen.frames import rotation_from_euler
from netpen.vision.holes import DetectorParams, Finding, analyse
from netpen.world import damage as dmg
from netpen.world.camera import CameraParams, NetCamera
from netpen.world.damage import BrokenTwine, FishSchool, Fouling, Hole, NetDamage, Rope
from netpen.world.nets import Net, cage_net


def view_pose(
    net: Net,
    arc_m: float,
    depth_m: float,
    range_m: float,
    yaw_off_deg: float = 0.0,
    pitch_off_deg: float = 0.0,
    position_b_m=(0.45, 0.0, 0.0),
) -> np.ndarray:
    """Vehicle pose that puts the camera ``range_m`` from a net point, looking at it.

    The camera sits at ``position_b_m`` in {b} and looks along x_b; its line of sight is turned
    ``yaw_off_deg`` (about down) and ``pitch_off_deg`` (nose up) off the net's normal; roll is 0.

    Parameters
    ----------
    net : Net
        The net.
    arc_m, depth_m : float
        The point looked at, in net coordinates, m.
    range_m : float
        Camera-to-point distance, m.
    yaw_off_deg : float
        Line of sight turned off the net's normal about down, deg.
    pitch_off_deg : float
        Line of sight pitched nose up, deg.
    position_b_m : array_like, shape (3,)
        Camera position in {b}, m.

    Returns
    -------
    numpy.ndarray, shape (6,)
        eta [x, y, z, phi, theta, psi] in {n}, m and rad.
    """
    p, _, n = dmg.net_frame(net, arc_m, depth_m)
    psi = math.atan2(n[1], n[0]) + math.radians(yaw_off_deg)
    theta = math.radians(pitch_off_deg)
    d = np.array([math.cos(psi) * math.cos(theta), math.sin(psi) * math.cos(theta), -math.sin(theta)])
    camera_n = p - range_m * d
    R_nb = rotation_from_euler(0.0, theta, psi)
    o = camera_n - R_nb @ np.asarray(position_b_m, float)
    return np.array([*o, 0.0, theta, psi])


@dataclass
class Frame:
    """One evaluation frame: what was rendered and what the detector found.

    Attributes
    ----------
    kind : str
        Scene kind: "hole", "rope", "fouling", "broken", "fish" or "clean".
    range_m : float
        Camera range to the net point looked at, m.
    yaw_deg : float
        Yaw of the line of sight off the net's normal, deg.
    holes_px : list of tuple
        Image boxes (x0, y0, x1, y1) of the visible holes, px (ground truth).
    findings : list of Finding
        The detector's findings, all confidences.
    """

    kind: str  # "hole", "rope", "fouling", "broken", "fish", "clean"
    range_m: float
    yaw_deg: float
    holes_px: list  # image boxes of the visible holes, (x0, y0, x1, y1)
    findings: list[Finding]


def _scene(rng: np.random.Generator, net: Net, kind: str):
    """Damage, view pose and camera for one frame of the given kind."""
    arc = float(rng.uniform(5.0, 14.0))  # inside the first panel, clear of the mooring ropes
    depth = float(rng.uniform(4.0, 9.0))
    r = float(rng.uniform(1.5, 4.0))
    yaw = float(rng.uniform(-30.0, 30.0))
    pitch = float(rng.uniform(-10.0, 10.0))
    # the item somewhere in the central part of the view
    du, dv = rng.uniform(-0.25, 0.25) * r, rng.uniform(-0.15, 0.15) * r
    u, v = arc + du, depth + dv
    holes, broken, ropes, fouling = (), (), (), ()
    fish = FishSchool(float(rng.choice([0.0, 0.0, 0.3, 1.0])))
    if kind == "hole":
        w = float(rng.uniform(0.1, 0.5))
        h = float(np.clip(w * rng.uniform(0.6, 1.6), 0.1, 0.5))
        holes = (Hole(u, v, w, h, "tear" if rng.random() < 0.7 else "ellipse", int(rng.integers(2**31))),)
    elif kind == "rope":
        if rng.random() < 0.6:
            ropes = (
                Rope("vertical", u, 0.0, 15.0, float(rng.uniform(0.02, 0.05)), float(rng.uniform(0.03, 0.9))),
            )
        else:
            ropes = (
                Rope(
                    "horizontal", v, 0.0, 40.0, float(rng.uniform(0.015, 0.04)), float(rng.uniform(0.03, 0.9))
                ),
            )
    elif kind == "fouling":
        fouling = (
            Fouling(
                u, v, float(rng.uniform(0.15, 0.6)), float(rng.uniform(0.3, 1.0)), int(rng.integers(2**31))
            ),
        )
    elif kind == "broken":
        broken = (BrokenTwine(u, v, int(rng.integers(2))),)
    elif kind == "fish":
        fish = FishSchool(float(rng.uniform(1.0, 3.0)))
    params = CameraParams(
        attenuation_per_m=float(rng.uniform(0.05, 0.3)),
        backscatter=float(rng.uniform(0.002, 0.015)),
        noise_std_dn=float(rng.uniform(1.0, 3.0)),
        seed=int(rng.integers(2**31)),
    )
    eta = view_pose(net, arc, depth, r, yaw, pitch)
    return NetDamage(holes, broken, ropes, fouling, fish), eta, params, r, yaw


KINDS = ("hole", "hole", "hole", "rope", "fouling", "broken", "fish", "clean")


def run_frames(n_frames: int, seed: int = 0, detector: DetectorParams | None = None) -> list[Frame]:
    """Render ``n_frames`` scenes (kinds cycling through ``KINDS``: 3/8 with holes) and run the detector.

    Parameters
    ----------
    n_frames : int
        Number of frames.
    seed : int
        Seed of the scene generator.
    detector : DetectorParams, optional
        Detector settings (default ``DetectorParams()``; every finding is kept for scoring).

    Returns
    -------
    list of Frame
        The frames with their ground truth and findings.
    """
    rng = np.random.default_rng(seed)
    net = cage_net()
    det = replace(detector or DetectorParams(), keep_all=True)
    cameras: dict = {}
    frames = []
    for i in range(n_frames):
        kind = KINDS[i % len(KINDS)]
        damage, eta, params, r, yaw = _scene(rng, net, kind)
        # one camera per image size (its fixed tables); the water and noise per frame
        cam = cameras.setdefault((params.width_px, params.height_px), NetCamera(params))
        cam.params = params
        img, truth = cam.render_with_truth(eta, None, net, damage, rng=np.random.default_rng(params.seed))
        holes_px = [t.bbox_px for t in truth if t.kind == "hole"]
        frames.append(Frame(kind, r, yaw, holes_px, analyse(img, det)["findings"]))
    return frames


def _matches(f: Finding, box) -> bool:
    x0, y0, x1, y1 = box
    gx = max(0.25 * (x1 - x0), 10.0)
    gy = max(0.25 * (y1 - y0), 10.0)
    return x0 - gx <= f.x_px <= x1 + gx and y0 - gy <= f.y_px <= y1 + gy


def pr_curve(frames: list[Frame]) -> dict:
    """Precision and recall over confidence thresholds, and the average precision.

    A finding is a true positive when it matches a not yet matched hole box of its frame.

    Parameters
    ----------
    frames : list of Frame
        Rendered and detected frames (:func:`run_frames`).

    Returns
    -------
    dict
        ``confidence``, ``precision``, ``recall`` (arrays, most confident first), ``ap`` (the
        area under the interpolated curve) and ``n_holes``.
    """
    scored = []  # (confidence, is true positive)
    n_holes = sum(len(fr.holes_px) for fr in frames)
    for fr in frames:
        used = set()
        for f in sorted(fr.findings, key=lambda f: -f.confidence):
            hit = next((k for k, box in enumerate(fr.holes_px) if k not in used and _matches(f, box)), None)
            if hit is not None:
                used.add(hit)
            scored.append((f.confidence, hit is not None))
    scored.sort(key=lambda s: -s[0])
    conf = np.array([s[0] for s in scored])
    tp = np.cumsum([s[1] for s in scored])
    fp = np.cumsum([not s[1] for s in scored])
    precision = tp / np.maximum(tp + fp, 1)
    recall = tp / max(n_holes, 1)
    # interpolated precision (monotone), integrated over recall
    interp = np.maximum.accumulate(precision[::-1])[::-1] if len(precision) else precision
    r_prev, ap = 0.0, 0.0
    for r, pr in zip(recall, interp, strict=True):
        ap += (r - r_prev) * pr
        r_prev = r
    return {"confidence": conf, "precision": precision, "recall": recall, "ap": float(ap), "n_holes": n_holes}


def rates_at(frames: list[Frame], threshold: float) -> dict:
    """Recall and precision at one threshold, and the false findings per frame kind.

    Parameters
    ----------
    frames : list of Frame
        Rendered and detected frames (:func:`run_frames`).
    threshold : float
        Confidence threshold in [0, 1].

    Returns
    -------
    dict
        ``recall``, ``precision`` and ``false_by_kind`` (frame kind to number of false findings).
    """
    tp = fp = 0
    false_by_kind: dict[str, int] = {}
    n_holes = 0
    for fr in frames:
        n_holes += len(fr.holes_px)
        used = set()
        for f in sorted(fr.findings, key=lambda f: -f.confidence):
            if f.confidence < threshold:
                continue
            hit = next((k for k, box in enumerate(fr.holes_px) if k not in used and _matches(f, box)), None)
            if hit is None:
                fp += 1
                false_by_kind[fr.kind] = false_by_kind.get(fr.kind, 0) + 1
            else:
                used.add(hit)
                tp += 1
    return {"recall": tp / max(n_holes, 1), "precision": tp / max(tp + fp, 1), "false_by_kind": false_by_kind}


def evaluate(
    n_frames: int = 500, out_dir="vision_eval", seed: int = 0, detector: DetectorParams | None = None
) -> dict:
    """Render, detect, score; write ``pr_curve.png`` and ``pr_curve.csv`` to ``out_dir``.

    Parameters
    ----------
    n_frames : int
        Number of frames.
    out_dir : str or pathlib.Path
        Output folder (created if missing).
    seed : int
        Seed of the scene generator.
    detector : DetectorParams, optional
        Detector settings (default ``DetectorParams()``; every finding is kept for scoring).

    Returns
    -------
    dict
        ``ap``, ``n_holes``, ``recall``, ``precision`` and ``false_by_kind`` at the detector's
        threshold, and ``missed_range_yaw``: (range m, yaw deg) of each frame whose hole was missed.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    frames = run_frames(n_frames, seed, detector)
    pr = pr_curve(frames)
    thr = (detector or DetectorParams()).threshold
    at = rates_at(frames, thr)
    with open(out / "pr_curve.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["confidence", "precision", "recall"])
        for c, p, r in zip(pr["confidence"], pr["precision"], pr["recall"], strict=True):
            w.writerow([f"{c:.4f}", f"{p:.4f}", f"{r:.4f}"])
    fig, ax = plt.subplots(figsize=(5, 4))
    ax.plot(pr["recall"], pr["precision"], lw=1.5)
    ax.plot([at["recall"]], [at["precision"]], "o", label=f"threshold {thr:g}")
    ax.set_xlabel("recall")
    ax.set_ylabel("precision")
    ax.set_xlim(0, 1.02)
    ax.set_ylim(0, 1.02)
    ax.set_title(f"hole detector, {n_frames} frames, AP {pr['ap']:.3f}")
    ax.legend(loc="lower left")
    fig.tight_layout()
    fig.savefig(out / "pr_curve.png", dpi=120)
    plt.close(fig)
    missed = [
        (round(fr.range_m, 2), round(fr.yaw_deg, 1))
        for fr in frames
        if fr.holes_px and not any(f.confidence >= thr and _matches(f, fr.holes_px[0]) for f in fr.findings)
    ]
    return {"ap": pr["ap"], "n_holes": pr["n_holes"], **at, "missed_range_yaw": missed}
