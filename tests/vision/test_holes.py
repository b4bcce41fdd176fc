"""The hole detector on rendered frames: planted holes are found and sized; distractors are not holes."""

import math

import cv2
import numpy as np
import pytest

from netpen.vision import DetectorParams, detect_holes, detect_images
from netpen.vision.evaluate import pr_curve, run_frames, view_pose
from netpen.world.camera import CameraParams, NetCamera
from netpen.world.damage import FishSchool, Fouling, Hole, NetDamage, Rope
from netpen.world.nets import cage_net

NET = cage_net()


def _frame(damage, range_m, seed, yaw_deg=0.0):
    rng = np.random.default_rng(seed)
    cam = NetCamera(CameraParams(seed=seed, attenuation_per_m=float(rng.uniform(0.05, 0.25))))
    eta = view_pose(NET, 10.0, 6.0, range_m, yaw_off_deg=yaw_deg + float(rng.uniform(-10, 10)))
    return cam.render_with_truth(eta, None, NET, damage, rng=rng)


@pytest.mark.parametrize("range_m", [2.0, 3.5])
def test_planted_holes_found_and_sized(range_m):
    found = total = 0
    for size in (0.1, 0.2, 0.4):
        for seed in range(4):
            rng = np.random.default_rng(100 + seed)
            hole = Hole(10.0 + rng.uniform(-0.3, 0.3), 6.0 + rng.uniform(-0.2, 0.2), size, size, "ellipse")
            img, truth = _frame(NetDamage(holes=(hole,)), range_m, seed)
            (t,) = truth
            total += 1
            best = next(iter(detect_holes(img)), None)
            if best is None:
                continue
            near = math.hypot(best.x_px - t.center_px[0], best.y_px - t.center_px[1]) < 0.1 * img.shape[1]
            sized = abs(math.sqrt(best.width_m * best.height_m) / size - 1) < 0.35
            found += near and sized
    assert found >= 0.9 * total, f"{found}/{total} holes found and sized at {range_m} m"


def test_no_holes_on_clean_net_and_distractors():
    scenes = [
        NetDamage(),
        NetDamage(ropes=(Rope("vertical", 10.0, 0.0, 15.0, 0.04, 0.05),)),
        NetDamage(ropes=(Rope("horizontal", 6.0, 0.0, 40.0, 0.03, 0.8),)),
        NetDamage(fouling=(Fouling(10.0, 6.0, 0.5, 0.9, 3),)),
        NetDamage(fish=FishSchool(2.0)),
    ]
    false = frames = 0
    for k, scene in enumerate(scenes):
        for seed in range(2):
            img, _ = _frame(scene, 1.5 + 2.5 * ((k + seed) % 3) / 2, 10 * k + seed)
            frames += 1
            false += bool(detect_holes(img))
    assert false <= 0.1 * frames, f"false findings in {false}/{frames} frames"


def test_detect_images_writes_annotated_pngs_and_csv(tmp_path):
    img, _ = _frame(NetDamage(holes=(Hole(10.0, 6.0, 0.3, 0.3, "ellipse"),)), 2.5, 0)
    colour = cv2.cvtColor(img, cv2.COLOR_GRAY2BGR)
    cv2.imwrite(str(tmp_path / "a.png"), colour)
    cv2.imwrite(str(tmp_path / "b.jpg"), img)
    rows = detect_images([tmp_path / "a.png", tmp_path / "b.jpg"], tmp_path / "out")
    assert (tmp_path / "out" / "a_holes.png").exists() and (tmp_path / "out" / "b_holes.png").exists()
    lines = (tmp_path / "out" / "findings.csv").read_text().splitlines()
    assert lines[0] == "image,x_px,y_px,width_m,height_m,confidence"
    assert len(lines) == 1 + len(rows) and len(rows) >= 2
    assert all(0.0 <= f.confidence <= 1.0 for _, f in rows)


def test_detector_ignores_a_featureless_image():
    assert detect_holes(np.full((300, 400), 80, np.uint8)) == []
    assert detect_holes(np.random.default_rng(0).integers(0, 255, (300, 400)).astype(np.uint8)) == []


def test_evaluation_average_precision():
    frames = run_frames(60, seed=1, detector=DetectorParams())
    assert pr_curve(frames)["ap"] >= 0.85


def test_netpen_detect_command_on_an_operators_photo(tmp_path):
    from typer.testing import CliRunner

    from netpen.cli import app

    img, truth = _frame(NetDamage(holes=(Hole(10.0, 6.0, 0.3, 0.3, "ellipse"),)), 2.5, 1)
    cv2.imwrite(str(tmp_path / "photo.png"), img)
    result = CliRunner().invoke(app, ["detect", str(tmp_path / "photo.png"), "--out", str(tmp_path / "out")])
    assert result.exit_code == 0, result.output
    lines = (tmp_path / "out" / "findings.csv").read_text().splitlines()
    assert len(lines) >= 2 and lines[1].startswith(str(tmp_path / "photo.png"))
    missing = CliRunner().invoke(app, ["detect", str(tmp_path / "nope.png")])
    assert missing.exit_code == 2 and "nope.png: file not found" in missing.stderr


def test_netpen_detect_evaluate_writes_the_pr_curve(tmp_path):
    from typer.testing import CliRunner

    from netpen.cli import app

    result = CliRunner().invoke(app, ["detect", "--evaluate", "8", "--out", str(tmp_path)])
    assert result.exit_code == 0, result.output
    assert "AP" in result.output and (tmp_path / "pr_curve.png").is_file()
    rows = (tmp_path / "pr_curve.csv").read_text().splitlines()
    assert rows[0] == "confidence,precision,recall"
    conf = [float(r.split(",")[0]) for r in rows[1:]]
    assert conf == sorted(conf, reverse=True)  # most confident first, as the curve is drawn
    nothing = CliRunner().invoke(app, ["detect"])
    assert nothing.exit_code == 2 and "--evaluate" in nothing.stderr
