"""The net camera: pinhole geometry, mesh period, planted holes, ground truth, speed knobs."""

import math

import numpy as np
import pytest

from netpen.study.detector_evaluation import view_pose
from netpen.world import damage as dmg
from netpen.world.camera import CameraParams, NetCamera, _wall_hit
from netpen.world.damage import Hole, NetDamage
from netpen.world.net_kernels import net_ray
from netpen.world.nets import cage_net, wall_net


@pytest.fixture(scope="module")
def camera():
    return NetCamera(CameraParams(noise_std_dn=0.0))


def test_local_wall_hit_equals_net_ray():
    net = cage_net()
    table = dmg.outline_table(net)
    cand = np.arange(len(table))
    rng = np.random.default_rng(0)
    for _ in range(300):
        o = np.array([*rng.uniform(-20, 20, 2), rng.uniform(1, 14)])
        d = rng.normal(size=3)
        d[2] *= 0.2
        d /= np.linalg.norm(d)
        t, _, _ = _wall_hit(o, d, table, cand)
        ref = net_ray(o, d, net.kernel_params, *net.outline.kernel_arrays[:6])
        below_water = 0.0 <= o[2] + t * d[2] <= net.wall_depth_m  # the wall, not the cone or the air
        if math.isfinite(t) and below_water:
            assert t == pytest.approx(ref, rel=1e-12, abs=1e-12)


@pytest.mark.parametrize("range_m", [1.5, 3.0])
def test_mesh_period_matches_pinhole(camera, range_m):
    net = wall_net([0.0, 0.0], 0.0)
    eta = view_pose(net, 0.0, 5.0, range_m)
    img = camera.render(eta, None, net, None).astype(float)
    p = camera.params
    # the twine families run at +-45 deg: along an image row their period is spacing / sin(45)
    expected_px = p.focal_px * p.line_spacing_m / math.sin(math.radians(45.0)) / range_m
    rows = img[200:340, 280:680] - img[200:340, 280:680].mean(axis=1, keepdims=True)
    spec = np.abs(np.fft.rfft(rows * np.hanning(rows.shape[1]), n=8192, axis=1)).mean(axis=0)
    freqs = np.fft.rfftfreq(8192)
    band = (freqs > 0.5 / expected_px) & (freqs < 1.5 / expected_px)
    measured_px = 1.0 / freqs[band][np.argmax(spec[band])]
    assert measured_px == pytest.approx(expected_px, rel=0.05)


def test_planted_hole_appears_where_projected(camera):
    net = cage_net()
    hole = Hole(20.3, 6.2, 0.3, 0.3, "ellipse")
    eta = view_pose(net, 20.0, 6.0, 2.5, yaw_off_deg=10.0)
    img, truth = camera.render_with_truth(eta, None, net, NetDamage(holes=(hole,)))
    clean = camera.render(eta, None, net, None).astype(float)
    (item,) = truth
    (proj,), _ = camera.project(eta, dmg.net_point(net, 20.3, 6.2)[None])
    assert item.center_px == pytest.approx(tuple(proj))
    diff = np.abs(clean - img.astype(float)) > 10  # where twine went missing
    yy, xx = np.nonzero(diff)
    assert abs(np.median(xx) - proj[0]) < 4 and abs(np.median(yy) - proj[1]) < 4
    x0, y0, x1, y1 = item.bbox_px
    assert x0 - 3 <= xx.min() and xx.max() <= x1 + 3


def test_twine_coverage_is_antialiased(camera):
    """At 4 m the twine is a third of a pixel: its mean coverage, not a thresholded sample."""
    net = wall_net([0.0, 0.0], 0.0)
    cam = NetCamera(
        CameraParams(noise_std_dn=0.0, attenuation_per_m=0.0, backscatter=0.0, auto_exposure=False)
    )
    L = cam.radiance(view_pose(net, 0.0, 5.0, 4.0), net)
    p = cam.params
    # radiance over a central patch against the analytic mean coverage of two twine families
    c = p.twine_m / p.line_spacing_m
    coverage = 1 - (1 - c) ** 2
    E = 1.0 / 4.0**2  # beam ~1 and cos ~1 on the axis
    patch = L[250:290, 460:500]
    assert patch.mean() == pytest.approx(coverage * p.twine_albedo * E, rel=0.05)
    assert patch.max() < 0.8 * p.twine_albedo * E  # no pixel is all twine: coverage, not a point sample


def test_motion_blur_and_truth_out_of_view(camera):
    net = wall_net([0.0, 0.0], 0.0)
    eta = view_pose(net, 0.0, 5.0, 2.0)
    assert camera.image_motion_px(eta, np.array([0, 0.5, 0, 0, 0, 0]), 2.0)[0] == pytest.approx(
        -camera.params.focal_px * camera.params.exposure_s * 0.25
    )
    far = NetDamage(holes=(Hole(30.0, 5.0, 0.2, 0.2),))
    assert camera.truth(eta, net, far) == []
    img = camera.render(eta, np.array([0.0, 0.5, 0.0, 0.0, 0.0, 0.2]), net, None)
    assert img.shape == (540, 960) and img.dtype == np.uint8
