"""The DVL reports like a device: invalid when out of range, blanked or without target."""

import math

import numpy as np

from netpen.dvl_geometry import DvlGeometry
from netpen.world.nets import wall_net
from netpen.world.sensors import DvlSensor

GEOM = DvlGeometry(math.radians(25.0), np.array([0.45, 0.0, 0.0]))
WALL = wall_net([0.0, 0.0], 0.0)


def _measure(distance_m, depth_m=6.0, yaw=math.pi / 2, max_range=6.0, blanking=0.1, nu=None):
    eta = np.array([0.0, -distance_m, depth_m, 0.0, 0.0, yaw])
    sensor = DvlSensor(GEOM, max_range, blanking, 0.0, 0.0, np.random.default_rng(0))
    return sensor.measure(0.0, eta, np.zeros(6) if nu is None else nu, WALL)


def test_slant_ranges_follow_beam_geometry():
    msg = _measure(3.45)  # DVL 3 m from the wall, facing it
    assert msg.beam_valid.all()
    np.testing.assert_allclose(msg.slant_range_m, 3.0 / math.cos(math.radians(25.0)))


def test_out_of_range_and_no_target_are_invalid():
    far = _measure(8.0)
    assert not far.beam_valid.any() and np.isnan(far.slant_range_m).all()
    away = _measure(3.0, yaw=-math.pi / 2)  # facing away from the wall
    assert not away.beam_valid.any()
    assert not away.velocity_valid and np.isnan(away.velocity_d_mps).all()


def test_blanking_distance():
    msg = _measure(0.5, blanking=0.2)  # DVL 0.05 m from the wall: inside blanking
    assert not msg.beam_valid.any()


def test_upward_beams_above_the_surface_have_no_target():
    msg = _measure(5.2, depth_m=0.8)  # up-looking beams 3, 4 would hit the wall in the air
    assert list(msg.beam_valid) == [True, True, False, False]
    assert msg.velocity_valid is False  # two beams are not enough for a velocity


def test_bottom_track_velocity_is_the_transducer_velocity():
    nu = np.array([0.1, 0.2, 0.0, 0.0, 0.0, 0.3])
    msg = _measure(3.45, nu=nu)
    # v_dvl = v + omega x r_dvl = [0.1, 0.2 + 0.3 * 0.45, 0]
    np.testing.assert_allclose(msg.velocity_d_mps, [0.1, 0.2 + 0.135, 0.0], atol=1e-12)
