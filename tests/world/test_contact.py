"""The sea has a surface (world/dynamics.py) and the contact law of the net (world/contact.py)."""

import math

import numpy as np
import pytest

import netpen
from netpen.sim.build import build_world
from netpen.world.contact import (
    NET_STIFFNESS_NPM,
    contact_params,
    hull_contact,
)
from netpen.world.dynamics import submerged_fraction
from netpen.world.nets import wall_net

FULL_AHEAD = np.array([1.0, 1.0, 1.0, 1.0, 0.0, 0.0])  # the four vectored thrusters all forward
SURGE_THRUST_N = 4 * 100.0 * math.cos(math.radians(45.0))  # the Argus Mini's full surge thrust, 283 N

NETS = {
    "wall": ({"kind": "wall", "point_ne_m": [10.0, 0.0], "bearing_deg": 90.0}, (10.0, 0.0, 6.0), 0.0),
    # mid-panel, between the default cage's first two mooring points (0 and 45 degrees)
    "cage": ({"kind": "cage"}, None, 22.5),
    "deformed cage": ({"kind": "cage", "current_deformation": True}, None, 22.5),
    "basin": ({"kind": "basin"}, (8.0, 2.0, 2.0), 0.0),
}


def _world(net: dict, nose_at=None, yaw_deg: float = 0.0, depth_m: float = 6.0, **changes):
    """A world whose vehicle's nose is 1 cm short of the net at ``nose_at`` (heading ``yaw_deg``),
    or, without it, 1 cm short of where a ray from the net's centre along that heading meets it."""
    s = netpen.default_scenario().with_changes(net=net, **changes)
    world = build_world(s)
    half = world.params.hull_half_m[0]
    heading = np.array([math.cos(math.radians(yaw_deg)), math.sin(math.radians(yaw_deg)), 0.0])
    if nose_at is None:  # a cage: find the net along the heading by a ray from its centre
        o = np.array([*world.net.center_ne, depth_m])
        nose_at = o + world.net.ray_cast(o, heading) * heading
    start = np.asarray(nose_at, float) - (half + 0.01) * heading
    start[2] = depth_m
    world.x[0:6] = [*start, 0.0, 0.0, math.radians(yaw_deg)]
    return world


def test_contact_damping_is_critical_for_the_surge_mass_with_added_mass():
    m_11 = 90.0 + 54.0
    C = contact_params(m_11)
    assert C.damping_nspm == pytest.approx(2.0 * math.sqrt(NET_STIFFNESS_NPM * m_11))


def _analytic_float_depth_of_cb_m(weight_over_buoyancy: float, radius_m: float) -> float:
    """The CB's depth where B f(depth) = W for the sphere: h^2 (3 r - h) / (4 r^3) = W / B."""
    r = radius_m
    roots = np.roots([-1.0 / (4 * r**3), 3.0 / (4 * r**2), 0.0, -weight_over_buoyancy])
    h = next(x.real for x in roots if abs(x.imag) < 1e-12 and 0.0 < x.real < 2 * r)
    return h - r


def test_a_disarmed_buoyant_vehicle_floats_at_the_analytic_draft():
    world = _world({"kind": "wall", "point_ne_m": [100.0, 0.0], "bearing_deg": 90.0}, (100.0, 0.0, 3.0))
    world.command(np.zeros(6))
    world.advance(0.01, 30_000)  # 300 s: the rise at 0.046 m/s, then the settling at the surface
    P = world.params
    cb_depth = _analytic_float_depth_of_cb_m(P.weight_n / P.buoyancy_n, P.buoyancy_radius_m)
    z_b = P.r_b_m[2]  # the CB above the CO, level
    assert world.x[2] + z_b == pytest.approx(cb_depth, abs=1e-3)
    assert world.x[2] > 0.0 and abs(world.x[8]) < 1e-4
    # Argus Mini: W / B = 0.99, r_B = 0.277 m: the CB 0.245 m down, the CO 0.425 m
    assert cb_depth == pytest.approx(0.245, abs=0.005)


def test_in_waves_a_disarmed_vehicle_rides_them_under_the_surface():
    world = _world(
        {"kind": "wall", "point_ne_m": [100.0, 0.0], "bearing_deg": 90.0},
        (100.0, 0.0, 1.0),
        depth_m=1.0,
        **{"waves.hs_m": 1.0, "waves.tp_s": 8.0},
    )
    world.command(np.zeros(6))
    world.advance(0.01, 10_000)  # 100 s to settle at the surface
    below_surface, z = [], []
    for _ in range(3000):  # then 300 s
        world.advance(0.01, 10)
        z.append(world.x[2])
        below_surface.append(world.x[2] + world.waves.elevation_m(world.t_s, world.x[0:2])[0])
    # the CO stays below the local surface (the calm draft is 0.425 m) and at the surface
    assert np.all(np.isfinite(z))
    assert min(below_surface) > 0.25 and max(z) < 2.0
    assert np.mean(below_surface) == pytest.approx(0.425, abs=0.25)


def test_submerged_fraction_of_the_sphere():
    r = 0.3
    assert submerged_fraction(r, r) == 1.0 and submerged_fraction(5.0, r) == 1.0
    assert submerged_fraction(-r, r) == 0.0
    assert submerged_fraction(0.0, r) == pytest.approx(0.5)
    # continuous with a continuous slope at both ends of the cap
    eps = 1e-7
    assert submerged_fraction(r - eps, r) == pytest.approx(1.0, abs=1e-12)
    assert submerged_fraction(-r + eps, r) == pytest.approx(0.0, abs=1e-12)


def test_contact_on_a_net_object_without_a_world():
    """hull_contact reads any net kind's kernel: a wall net straight ahead, 2 cm in."""
    net = wall_net((10.0, 0.0), 90.0)
    half = np.array([0.45, 0.325, 0.25])
    eta = np.array([10.0 - 0.43, 0.0, 6.0, 0.0, 0.0, 0.0])
    tau = np.empty(6)
    d, force, penetration, c0, c1, c2 = hull_contact(
        eta, np.zeros(6), half, net.kernel, contact_params(144.0), tau
    )
    assert d == pytest.approx(0.43) and penetration == pytest.approx(0.02)
    assert force == pytest.approx(0.02 * NET_STIFFNESS_NPM)
    assert (c0, c1, c2) == pytest.approx((10.02, 0.0, 6.0), abs=1e-8)  # the nose, 2 cm in
    assert tau[3:] == pytest.approx(np.zeros(3), abs=1e-9)  # face-on: through the CO, no moment
