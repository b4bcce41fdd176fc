"""Path geometry (6.17)-(6.21) and Theorem 1 on straight and curved paths."""

import math

import numpy as np
import pytest

from netpen.brain.guidance import CrabbingLos, GuidanceParams
from netpen.brain.paths import Path, _derivatives, curved_path_from_planes


def test_crosstrack_sign_is_right_of_travel():
    p = Path([[0.0, 0.0], [100.0, 0.0]])  # travel north
    assert p.closest([10.0, 2.0]).crosstrack_m == pytest.approx(2.0)  # east of it: right
    assert p.closest([10.0, -3.0]).crosstrack_m == pytest.approx(-3.0)


def test_spline_passes_through_waypoints_and_is_c2():
    p = Path([[0.0, 0.0], [25.0, -25.0], [50.0, 0.0]], "spline")
    for j, w in enumerate(p.waypoints):
        np.testing.assert_allclose(p.position(j), w, atol=1e-12)
    h = 1e-6
    # the second derivative the compiled evaluator uses, either side of the inner waypoint
    d2_left, d2_right = _derivatives(p.record, 1 - h)[1], _derivatives(p.record, 1 + h)[1]
    np.testing.assert_allclose(d2_left, d2_right, atol=1e-4)
    assert np.max(np.abs(d2_left)) > 1.0  # a curved path: C2 is not trivially zero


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


def _scipy_theta(spline, q, lo, hi) -> float:
    """theta* the way Path found it with scipy before it was compiled."""
    from scipy.optimize import minimize_scalar

    grid = np.linspace(lo, hi, 41)
    k = int(np.argmin([float(np.sum((spline(t) - q) ** 2)) for t in grid]))
    return minimize_scalar(
        lambda t: float(np.sum((spline(t) - q) ** 2)),
        bounds=(grid[max(k - 1, 0)], grid[min(k + 1, 40)]),
        method="bounded",
        options={"xatol": 1e-9},
    ).x


def test_the_compiled_geometry_is_scipys_spline_and_bounded_minimisation():
    """Path's compiled evaluator and theta* search give what scipy's CubicSpline and
    minimize_scalar(method="bounded") give (the path following of the golden logs)."""
    from scipy.interpolate import CubicSpline

    rng = np.random.default_rng(0)
    for trial in range(40):
        w = rng.normal(size=(int(rng.integers(3, 6)), 2)) * 20.0
        path, spline = Path(w, "spline"), CubicSpline(np.arange(len(w)), w, bc_type="natural")
        q = rng.normal(size=2) * 20.0
        guess = None if trial % 2 else 0.8  # the whole path, or a window of 0.5 about a guess
        lo, hi = (0.0, path.theta_max) if guess is None else (0.8 - 0.5, 0.8 + 0.5)
        theta = path.closest(q, guess).theta
        assert abs(theta - _scipy_theta(spline, q, lo, hi)) <= 1e-12, trial
        np.testing.assert_allclose(path.position(theta), spline(theta), rtol=0, atol=1e-12)
