"""Safety is measured against every surface, not only the net being followed."""

import math

import numpy as np
import pytest

import netpen
from netpen.sim.build import build_net
from netpen.world.clearance import surface_clearance
from netpen.world.nets import basin_net, cage_net, wall_net

from ..conftest import EXAMPLES


def _drive(net: dict, position, yaw_deg, surge_mps=0.0, depth_m=None, duration_s=60.0):
    """Reference tracking with a bottom-locked velocity: the vehicle drives where it is told (the
    brain's safety floor off: these tests are of the world, which must stop what the brain lets
    through)."""
    depth = position[2] if depth_m is None else depth_m
    return netpen.simulate(
        netpen.default_scenario().with_changes(
            task="reference_tracking",
            duration_s=duration_s,
            net=net,
            **{
                "vehicle.position_ned_m": list(position),
                "vehicle.euler_deg": [0.0, 0.0, yaw_deg],
                "nav_dvl.enabled": True,
                "references.heading.offset_deg": yaw_deg,
                "references.surge.offset_mps": surge_mps,
                "references.depth.offset_m": depth,
                "safety.enabled": False,
            },
        )
    )


@pytest.mark.parametrize(
    ("net", "start", "yaw_deg", "surge_mps", "depth_m", "surface"),
    [
        (
            {"kind": "wall", "point_ne_m": [10.0, 0.0], "bearing_deg": 90.0},
            (6.0, 0.0, 3.0),
            0.0,
            0.3,
            None,
            "net",
        ),
        ({"kind": "basin"}, (6.0, 2.0, 2.0), 0.0, 0.3, None, "north end wall"),
        ({"kind": "cage"}, (0.0, 0.0, 20.0), 0.0, 0.0, 30.0, "cone bottom"),
    ],
    ids=["wall", "basin end wall", "cone bottom"],
)
def test_driving_into_a_surface_is_a_contact_at_that_surface_and_not_a_pass_through(
    net, start, yaw_deg, surge_mps, depth_m, surface
):
    """The net pushes back (world/contact.py): the vehicle stops at the surface it drives into,
    and the metrics and the verdict name the contact."""
    r = _drive(net, start, yaw_deg, surge_mps, depth_m)
    m = r.metrics
    assert m["collided"] and m["min_clearance_m"] > 0
    assert all(c["passed_through_s"] is None for c in m["contacts"])
    met = next(c for c in m["contacts"] if c["surface"] == surface)
    assert met["peak_force_n"] > 100.0 and 0.0 < met["max_penetration_m"] < 0.06
    assert m["verdict_status"] == "failed"
    assert f"contact with the {surface} at {met['t_s']:.1f} s" in m["verdict"]


def test_basin_example_reports_the_contact_with_the_east_wall():
    """The basin example drives into its east wall (it used to leave the basin through it)."""
    s = netpen.load_scenario(EXAMPLES / "basin-trial.toml").with_changes(duration_s=120.0)
    r = netpen.simulate(s)
    first = r.metrics["contacts"][0]
    assert first["surface"] == "east wall" and first["passed_through_s"] is None
    assert first["peak_force_n"] > 0.0
    assert first["place_ned_m"][1] == pytest.approx(s.net.width_m, abs=0.06)  # on the wall, east = width
    assert r.metrics["collided"] and np.max(r.column("east_m")) < s.net.width_m
    assert "contact with the east wall" in r.metrics["verdict"]


def test_clearance_inside_a_basin_is_the_distance_to_the_nearest_of_its_surfaces():
    net = basin_net()
    north, east, down = np.array([6.5, 1.0, 0.8]), np.array([3.5, 2.0, 2.0]), np.array([1.0, 3.9, 1.0])
    c = surface_clearance(net, north, east, down)
    # 0.5 m from the east wall (east = 4); 0.1 m above the floor (4 m deep); 0.8 m from the south end
    assert c.distance_m == pytest.approx([0.5, 0.1, 0.8])
    assert [c.names[i] for i in c.surface] == ["east wall", "floor", "south end wall"]


def test_clearance_to_the_cone_matches_the_geometry_and_below_it_is_negative():
    net = cage_net()
    # from a point on the axis the nearest generator of the cone is the steepest, the one to
    # where the scalloped rim comes nearest the centre (mid-panel): a line from (r_min, 15 m)
    # to (0, 25 m) in the (radius, depth) plane
    r_min = min(net._radius_at(a) for a in np.linspace(-math.pi, math.pi, 7201))
    slope = 10.0 / r_min
    z = 22.0
    cone_at_axis = 25.0
    expected = (cone_at_axis - z) / math.hypot(1.0, slope)
    c = surface_clearance(net, np.array([0.0, 0.0]), np.array([0.0, 0.0]), np.array([z, 26.0]))
    assert c.names[c.surface[0]] == "cone bottom"
    assert c.distance_m[0] == pytest.approx(expected, rel=1e-3)
    assert c.distance_m[1] < 0  # below the tip: outside the net


def test_open_wall_sign_follows_the_starting_side():
    net = wall_net([0.0, 0.0], 90.0)  # a wall along east-west through the origin
    c = surface_clearance(net, np.array([-3.0, -1.0, 1.0]), np.zeros(3), np.full(3, 2.0))
    assert c.distance_m == pytest.approx([3.0, 1.0, -1.0])


def test_followed_net_distance_is_unchanged_for_the_cage():
    s = netpen.default_scenario()
    net = build_net(s)
    p = np.array([[7.27, 17.55, 6.0], [0.0, 20.0, 10.0]])
    c = surface_clearance(net, *p.T)
    assert c.distance_m == pytest.approx([net.distance_and_bearing(q)[0] for q in p], abs=1e-9)
