"""The hole detector on rendered frames: planted holes are found and sized; distractors are not holes."""

import math

import cv2
import numpy as np
import pytest

from netpen.inspection.netmap import Chart, Footprint, Sighting, merge_sightings
from netpen.study.detector_evaluation import pr_curve, run_frames, view_pose
from netpen.vision import DetectorParams, detect_holes, detect_images
from netpen.vision.holes import analyse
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


class _PlacedFishCamera(NetCamera):
    """The camera with fish where a test puts them (drawn by the renderer's own law), not at random."""

    def __init__(self, params, fish):
        super().__init__(params)
        self.placed = fish  # (x_px, y_px, length_m, heading_rad, range_m) each

    def _fish(self, damage, r_center, rng):
        if not self.placed:
            return np.zeros((0, 8))
        x, y, length, heading, z = zip(*self.placed, strict=True)
        return self.fish_rows(x, y, length, heading, z, FishSchool())


def _nearest(found, xy):
    return min(found, key=lambda f: math.hypot(f.x_px - xy[0], f.y_px - xy[1]), default=None)


@pytest.mark.parametrize("fish_range_m", [1.2, 2.0])
def test_a_fish_beside_a_hole_neither_hides_nor_widens_it(fish_range_m):
    # a fish (darker than the water: it hides the backscatter behind it) over the hole's right side;
    # nearer than ~0.8 m a fish reads at the water level itself and one frame cannot tell it from
    # the water behind a hole (the frames' merge does: fish move)
    hole = Hole(10.0, 6.0, 0.3, 0.3, "ellipse")
    eta = view_pose(NET, 10.0, 6.0, 2.5)
    params = CameraParams(seed=3)
    (t,) = NetCamera(params).truth(eta, NET, NetDamage(holes=(hole,)))
    x0, y0, x1, y1 = t.bbox_px
    a_px = 0.5 * params.focal_px * 0.45 / fish_range_m  # the fish's half length in the image
    cam = _PlacedFishCamera(params, [(x1 + 0.6 * a_px, 0.5 * (y0 + y1), 0.45, 0.0, fish_range_m)])
    img = cam.render(eta, None, NET, NetDamage(holes=(hole,)), rng=np.random.default_rng(3))
    best = _nearest(detect_holes(img), t.center_px)
    assert best is not None and best.confidence >= 0.5
    assert math.hypot(best.x_px - t.center_px[0], best.y_px - t.center_px[1]) < 0.05 * img.shape[1]
    assert 0.75 < best.width_m / hole.width_m < 1.3 and 0.75 < best.height_m / hole.height_m < 1.3


def test_holes_in_turbid_water_are_found_and_sized_and_the_clean_net_is_quiet():
    # attenuation 0.4 /m, backscatter 0.02: the backscatter is many times the net's contrast over it
    turbid = {"attenuation_per_m": 0.4, "backscatter": 0.02}
    good = total = 0
    for range_m in (2.0, 3.0):
        for size in (0.15, 0.3):
            for seed in range(2):
                hole = Hole(10.0 + 0.2 * seed, 6.0, size, size, "ellipse")
                cam = NetCamera(CameraParams(seed=seed, **turbid))
                img, (t,) = cam.render_with_truth(
                    view_pose(NET, 10.0, 6.0, range_m), None, NET, NetDamage(holes=(hole,)),
                    rng=np.random.default_rng(seed),
                )  # fmt: skip
                best = _nearest(detect_holes(img), t.center_px)
                total += 1
                good += bool(
                    best is not None
                    and math.hypot(best.x_px - t.center_px[0], best.y_px - t.center_px[1])
                    < 0.05 * img.shape[1]
                    and abs(math.sqrt(best.width_m * best.height_m) / size - 1) < 0.35
                )
    assert good == total, f"{good}/{total} turbid holes found and sized"
    false = 0
    for range_m in (1.5, 2.5, 3.5):  # at 3.5 m the lamp's fall-off leaves the corners in the noise
        for seed in range(2):
            cam = NetCamera(CameraParams(seed=seed, **turbid))
            img = cam.render(
                view_pose(NET, 10.0, 6.0, range_m), None, NET, NetDamage(), rng=np.random.default_rng(seed)
            )
            false += len(detect_holes(img))
    assert false <= 1, f"{false} false findings on 6 turbid frames of a clean net"


def test_the_noise_estimate_is_the_sensor_noise():
    # the mesh's blurred twine in the cells is not noise (a statistic of quiet blocks read it as
    # two to three times the sensor noise on a clear net)
    for noise_dn in (1.0, 2.0, 4.0):
        for range_m in (1.5, 3.5):
            cam = NetCamera(CameraParams(noise_std_dn=noise_dn))
            img = cam.render(
                view_pose(NET, 10.0, 6.0, range_m), None, NET, NetDamage(), rng=np.random.default_rng(1)
            )
            est_dn = 255.0 * analyse(img)["sigma_n"]
            expected = math.hypot(noise_dn, 1 / math.sqrt(12))  # and the 8-bit quantisation
            assert abs(est_dn / expected - 1) < 0.25, (noise_dn, range_m, est_dn)


@pytest.mark.parametrize("albedo", [0.05, 0.8])
def test_a_rope_across_a_hole_does_not_extend_it(albedo):
    # a vertical rope across the hole: the detection stays the hole's height (the rope's band of
    # lost contrast is cut from it), a dark rope no longer hides the hole
    hole = Hole(10.0, 6.0, 0.3, 0.3, "ellipse")
    damage = NetDamage(holes=(hole,), ropes=(Rope("vertical", 10.05, 0.0, 15.0, 0.04, albedo),))
    cam = NetCamera(CameraParams(seed=2))
    img, truth = cam.render_with_truth(
        view_pose(NET, 10.0, 6.0, 2.5), None, NET, damage, rng=np.random.default_rng(2)
    )
    t = next(i for i in truth if i.kind == "hole")
    found = [
        f for f in detect_holes(img) if abs(f.y_px - t.center_px[1]) < 0.5 * (t.bbox_px[3] - t.bbox_px[1])
    ]
    assert found, "the hole behind the rope is not found"
    assert all(f.height_m < 1.3 * hole.height_m for f in found)
    assert max(f.width_m for f in found) > 0.5 * hole.width_m


def _along_net(damage, n_frames, seed, spacing_m=1.0, range_m=2.5, depth_m=6.0):
    """Frames every ``spacing_m`` along the net (camera square to it), their detections placed on the
    net through the pinhole model, and the footprints; odometry = arc."""
    params = CameraParams(seed=seed)
    cam = NetCamera(params)
    rng = np.random.default_rng(seed)
    f, W, H = params.focal_px, params.width_px, params.height_px
    sightings, footprints = [], []
    for k in range(n_frames):
        arc = 6.0 + spacing_m * k
        img = cam.render(view_pose(NET, arc, depth_m, range_m), None, NET, damage, rng=rng)
        half_w, half_h = 0.46 * W / f * range_m, 0.46 * H / f * range_m
        footprints.append(Footprint(k, 1, arc, -half_w, half_w, depth_m - half_h, depth_m + half_h))
        for d in detect_holes(img, DetectorParams(threshold=0.3)):
            sightings.append(Sighting(k, 1, arc, (d.x_px - 0.5 * W) / f * range_m,
                                      depth_m + (d.y_px - 0.5 * H) / f * range_m, d.width_m, d.height_m,
                                      d.confidence, d.elongation))  # fmt: skip
    return merge_sightings(sightings, footprints, Chart(math.inf, {}))


def test_fish_in_front_of_a_clean_net_make_no_finding_and_a_hole_among_them_one():
    fish = FishSchool(1.0)  # a dense school: several fish in every frame
    assert _along_net(NetDamage(fish=fish), 7, seed=4) == []
    hole = Hole(9.0, 6.2, 0.25, 0.3, "tear", 7)
    (found,) = _along_net(NetDamage(holes=(hole,), fish=fish), 7, seed=5)
    assert abs(found.arc_m - hole.arc_m) < 0.15 and abs(found.depth_m - hole.depth_m) < 0.1
