"""The payload places what the camera sees on the net: its camera model against the world's."""

import math

import numpy as np
import pytest

from netpen.inspection.payload import InspectionPayload, PayloadConfig, on_net
from netpen.messages import AttitudeMessage, DepthMessage
from netpen.study.detector_evaluation import view_pose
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


@pytest.mark.parametrize("yaw_off_deg", [0.0, 10.0, -15.0])
def test_the_chart_pairs_each_heading_with_where_the_dvl_measured_it(yaw_off_deg):
    """A lap inside a circular net with the bow turned off the normal (guidance's look-ahead yaw):
    the DVL's plane fit gives the net's normal where its boresight meets the net, d tan(offset)
    along from the vehicle; the chart must still put the vehicle's own point at its true arc."""
    radius_m, d_m, speed_mps, dt_s = 25.0, 3.0, 0.3, 0.2
    p_dvl_b = np.array([0.3, 0.0, 0.1])
    pay = InspectionPayload(PayloadConfig(images=False, heading_lag_s=0.0), p_dvl_b_m=p_dvl_b)
    off = math.radians(yaw_off_deg)
    rows = []
    for k in range(int(1.1 * 2 * math.pi * (radius_m - d_m) / speed_mps / dt_s)):
        t = k * dt_s
        theta = speed_mps * t / (radius_m - d_m)  # the vehicle's bearing from the centre (its foot's normal)
        pos = (radius_m - d_m) * np.array([math.cos(theta), math.sin(theta)])
        yaw = theta + off
        # where the DVL's boresight meets the circle: the normal the plane fit sees
        o = pos + p_dvl_b[0] * np.array([math.cos(yaw), math.sin(yaw)])
        b = np.array([math.cos(yaw), math.sin(yaw)])
        s_hit = -o @ b + math.sqrt((o @ b) ** 2 - o @ o + radius_m**2)
        hit = o + s_hit * b
        psi_n = math.atan2(hit[1], hit[0])
        # velocity over ground, along the net clockwise seen from above (to starboard), in {b}
        v_n = speed_mps * np.array([-math.sin(theta), math.cos(theta)])
        u = math.cos(yaw) * v_n[0] + math.sin(yaw) * v_n[1]
        v = -math.sin(yaw) * v_n[0] + math.cos(yaw) * v_n[1]
        pay.handle(AttitudeMessage(t, 0.0, 0.0, yaw, 0.0, 0.0, speed_mps / (radius_m - d_m)))
        pay.handle(DepthMessage(t, 5.0))
        pay.observe(t, {"phase": "follow", "psi_n_est_rad": psi_n, "d_est_m": d_m, "u_est_mps": u,
                        "v_est_mps": v, "mission_band": 0.0})  # fmt: skip
        rows.append((pay.s_net, theta))
    chart = pay.chart()
    P = 2 * math.pi * radius_m
    assert chart.perimeter_m == pytest.approx(P, rel=0.02)
    err = [((chart.arc_m(s, 1) - radius_m * th) + 0.5 * P) % P - 0.5 * P for s, th in rows[10:]]
    # the first-order offset d tan(offset) is 0.53 m at 10 deg, 0.80 m at 15 deg; what remains is
    # the flat-net approximation's second order on a 25 m radius (0.05 m at 10 deg, 0.13 m at 15)
    assert max(abs(e) for e in err) < 0.2
