"""Path geometry (6.17)-(6.21) and Theorem 1 on straight and curved paths."""

import math

import numpy as np
import pytest

from netpen.brain.guidance import CrabbingLos, GuidanceParams
from netpen.brain.paths import Path, curved_path_from_planes


def test_crosstrack_sign_is_right_of_travel():
    p = Path([[0.0, 0.0], [100.0, 0.0]])  # travel north
    assert p.closest([10.0, 2.0]).crosstrack_m == pytest.approx(2.0)  # east of it: right
    assert p.closest([10.0, -3.0]).crosstrack_m == pytest.approx(-3.0)


def test_spline_passes_through_waypoints_and_is_c2():
    p = Path([[0.0, 0.0], [25.0, -25.0], [50.0, 0.0]], "spline")
    for j, w in enumerate(p.waypoints):
        np.testing.assert_allclose(p.position(j), w, atol=1e-12)
    h = 1e-6
    d2_left, d2_right = p._spline(1 - h, 2), p._spline(1 + h, 2)
    np.testing.assert_allclose(d2_left, d2_right, atol=1e-4)


@pytest.mark.parametrize(
    "waypoints, kind",
    [([[0.0, 0.0], [200.0, 0.0]], "line"), ([[0.0, 0.0], [25.0, -25.0], [50.0, 0.0]], "spline")],
)
@pytest.mark.parametrize("start_offset", [-4.0, 3.0])
def test_theorem_1_perfect_velocity_tracking(waypoints, kind, start_offset):
    """xi = 0 (u = u_d, v = v_d, psi = psi_d): y_e -> 0 on straight and curved paths."""
    path = Path(waypoints, kind)
    alpha = -math.pi / 2
    los = CrabbingLos(GuidanceParams(speed_mps=0.35, lookahead_m=1.0), alpha)
    gamma0 = path.at(0.0, [0, 0]).gamma_p_rad
    p = np.array([-start_offset * math.sin(gamma0), start_offset * math.cos(gamma0)])
    theta, dt = None, 0.05
    errors = []
    for _ in range(int(150 / dt)):
        pp = path.closest(p, theta)
        theta = pp.theta
        if theta > path.theta_max - 0.05:
            break
        psi_d = pp.gamma_p_rad + alpha
        u, v = los.step(psi_d, psi_d, pp.crosstrack_m, dt)
        p = p + dt * np.array(
            [u * math.cos(psi_d) - v * math.sin(psi_d), u * math.sin(psi_d) + v * math.cos(psi_d)]
        )
        errors.append(abs(pp.crosstrack_m))
    assert errors[0] > 2.0
    assert max(errors[-100:]) < 0.02


def test_curved_path_from_identical_planes_is_the_straight_line():
    n = [np.array([1.0, 0.0])] * 3
    path = curved_path_from_planes(n, [0.5, 0.5, 0.5], 0.25, "starboard")
    pp = path.closest(np.zeros(2), 1.0, 1.0)
    # 0.5 m too far: the path lies toward the net, the ROV right of travel, y_e = d - d_d (7.11)
    assert pp.crosstrack_m == pytest.approx(0.5)
    assert pp.gamma_p_rad == pytest.approx(math.pi / 2)  # the path runs to starboard (east)
