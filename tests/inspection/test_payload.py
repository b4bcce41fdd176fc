"""The payload places what the camera sees on the net: its camera model against the world's."""

import math

import numpy as np
import pytest

from netpen.inspection.payload import on_net
from netpen.vision.evaluate import view_pose
from netpen.world import damage as dmg
from netpen.world.camera import CameraParams, NetCamera
from netpen.world.nets import wall_net


@pytest.mark.parametrize(
    "yaw_deg, pitch_deg, roll_deg", [(0.0, 0.0, 0.0), (12.0, -5.0, 3.0), (-20.0, 8.0, -4.0)]
)
def test_on_net_inverts_the_world_camera(yaw_deg, pitch_deg, roll_deg):
    net = wall_net((0.0, 0.0), 0.0)  # a wall running north-south
    cam = NetCamera(CameraParams(width_px=640, height_px=440))
    eta = view_pose(net, 1.0, 6.0, 2.5, yaw_off_deg=yaw_deg, pitch_off_deg=pitch_deg)
    eta[3] = math.radians(roll_deg)
    p0, t0, n0 = dmg.net_frame(net, 1.0, 6.0)
    psi_n = math.atan2(n0[1], n0[0])
    o, _ = cam.pose_n(eta)
    r_cam = float((p0 - o) @ n0)  # camera to the net along the normal
    targets = [(1.0 + da, 6.0 + dz) for da, dz in [(0.0, 0.0), (0.8, -0.4), (-1.1, 0.5)]]
    pts = np.array([dmg.net_point(net, a, z) for a, z in targets])
    px, _ = cam.project(eta, pts)
    f = cam.params.focal_px
    xn, yn = (px[:, 0] - 320) / f, (px[:, 1] - 220) / f
    along, depth = on_net(xn, yn, eta[3], eta[4], eta[5], psi_n, r_cam, o[2])
    # along the net from the camera's foot on it, toward the tangent (right of the outward normal)
    expect_along = np.array([(p - o) @ t0 for p in pts])
    assert np.allclose(along, expect_along, atol=1e-6)
    assert np.allclose(depth, [z for _, z in targets], atol=1e-6)
