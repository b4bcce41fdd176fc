"""Net geometry: ray casting and closest points against analytic answers."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from netpen.world.nets import basin_net, cage_net, wall_net

R_CAGE = 157.0 / (2 * math.pi)


def test_wall_ray_and_distance():
    net = wall_net([0.0, 0.0], bearing_deg=0.0)  # runs north along east = 0
    p = np.array([0.0, -3.0, 5.0])
    assert net.distance_and_bearing(p) == pytest.approx((3.0, math.pi / 2))
    d = np.array([1.0, 1.0, 0.5]) / 1.5  # unit ray heading east-north-down
    assert net.ray_cast(p, d) == pytest.approx(3.0 / d[1])
    assert net.ray_cast(p, np.array([0.0, -1.0, 0.0])) == math.inf  # facing away


def test_beam_leaving_the_water_has_no_target():
    net = wall_net([0.0, 0.0], 0.0)
    p = np.array([0.0, -5.0, 0.5])
    up = np.array([0.0, 0.6, -0.8])  # would reach the wall 4.2 m above the surface
    assert net.ray_cast(p, up) == math.inf


def test_round_cage_distance_is_radius_minus_offset():
    net = cage_net(kink_deg=0.0)
    for bearing in np.linspace(0, 2 * math.pi, 13):
        r = 20.0
        p = np.array([r * math.cos(bearing), r * math.sin(bearing), 6.0])
        d, psi = net.distance_and_bearing(p)
        assert d == pytest.approx(R_CAGE - r, abs=1e-9)
        assert math.cos(psi - bearing) == pytest.approx(1.0)


def test_flat_panel_cage_distance_to_panel_middle():
    net = cage_net(moorings=8, kink_deg=45.0)  # a regular octagon
    apothem = R_CAGE * math.cos(math.pi / 8)
    mid_bearing = math.radians(22.5)
    p = np.array([15 * math.cos(mid_bearing), 15 * math.sin(mid_bearing), 6.0])
    assert net.distance_and_bearing(p)[0] == pytest.approx(apothem - 15.0, abs=1e-9)


def test_scalloped_arc_bulges_between_moorings():
    """With a kink, each arc bulges outward beyond the chord by its sagitta."""
    kink = math.radians(20.0)
    turn = math.radians(45.0) - kink
    chord = 2 * R_CAGE * math.sin(math.pi / 8)
    rho = chord / (2 * math.sin(turn / 2))
    sagitta = rho * (1 - math.cos(turn / 2))
    net = cage_net(kink_deg=20.0)
    mid_bearing = math.radians(22.5)
    expected = R_CAGE * math.cos(math.pi / 8) + sagitta
    u = np.array([math.cos(mid_bearing), math.sin(mid_bearing), 0.0])
    assert net.ray_cast(np.array([0.0, 0.0, 6.0]), u) == pytest.approx(expected, abs=1e-9)
    # mooring points lie on the collar circle
    assert net.ray_cast(np.array([0.0, 0.0, 6.0]), np.array([1.0, 0.0, 0.0])) == pytest.approx(R_CAGE)


@settings(max_examples=60, deadline=None)
@given(
    st.floats(0, 2 * math.pi),
    st.floats(0, 20.0),
    st.floats(1, 14),
    st.floats(0, 2 * math.pi),
    st.floats(-0.5, 0.5),
)
def test_ray_hits_lie_on_the_net(bearing, r, z, az, elev):
    """Every ray-cast hit is a point of the net: its distance to the net is zero."""
    net = cage_net()
    p = np.array([r * math.cos(bearing), r * math.sin(bearing), z])
    d = np.array([math.cos(az) * math.cos(elev), math.sin(az) * math.cos(elev), math.sin(elev)])
    t = net.ray_cast(p, d)
    if math.isfinite(t):
        hit = p + t * d
        assert net.distance_and_bearing(hit)[0] == pytest.approx(0.0, abs=1e-6)


def test_cone_bottom():
    net = cage_net()
    # straight down 0.5 m north of the centre: the cone's radius there is 0.5 m
    depth_at_half_metre = 25.0 - 10.0 * 0.5 / R_CAGE  # mooring point due north: radius R
    assert net.ray_cast(np.array([0.5, 0.0, 10.0]), np.array([0.0, 0.0, 1.0])) == pytest.approx(
        depth_at_half_metre - 10.0
    )
    # a point just above the tip is nearer the cone than the wall
    d, _ = net.distance_and_bearing(np.array([0.0, 0.0, 22.0]))
    slope = math.atan2(R_CAGE, 10.0)  # half-angle of the (round-ish) cone
    assert d == pytest.approx(3.0 * math.sin(slope), rel=0.03)


def test_basin_corner_and_floor():
    net = basin_net(corner_deg=150.0, corner_at_m=5.0)
    p = np.array([2.0, 2.0, 1.5])
    assert net.distance_and_bearing(p)[0] == pytest.approx(2.0)  # the followed west wall
    assert net.ray_cast(p, np.array([0.0, 0.0, 1.0])) == pytest.approx(2.5)  # floor
    # past the corner the wall turns 30 degrees toward the basin's inside
    q = np.array([7.0, 3.0, 1.5])
    inset = 3.0 * math.tan(math.radians(30))
    n_hat = np.array([-math.sin(math.radians(30)), math.cos(math.radians(30))])
    expected = abs((q[:2] - np.array([5.0, 0.0])) @ n_hat)
    assert net.distance_and_bearing(q)[0] == pytest.approx(expected)
    assert inset < 4.0
