"""Kalman net-state estimator: acquisition that fish cannot fool, and re-initialisation."""

import math

import numpy as np

from netpen.brain.estimator import NetStateEstimator
from netpen.dvl_geometry import DvlGeometry
from netpen.vehicle_config import load_vehicle_config
from netpen.world.nets import wall_net
from netpen.world.sensors import DvlSensor

GEOMETRY = DvlGeometry(math.radians(25.0), np.array(load_vehicle_config("argus-mini").p_dvl_b_m))


def _pings(distance_m: float, t0: float, n: int, seed: int = 0):
    """n noisy pings at 5 Hz facing a wall ``distance_m`` ahead (heading east)."""
    wall = wall_net([0.0, 0.0], bearing_deg=0.0)
    sensor = DvlSensor(GEOMETRY, 10.0, 0.1, 0.01, 0.0, np.random.default_rng(seed))
    eta = np.array([0.0, -distance_m, 3.0, 0.0, 0.0, math.pi / 2])
    return [sensor.measure(t0 + 0.2 * k, eta, np.zeros(6), wall) for k in range(n)]


def _feed(est, msgs):
    for m in msgs:
        est.predict(m.t_s, math.pi / 2)
        est.update(m, 0.0, 0.0, math.pi / 2)


def test_one_clean_looking_false_plane_does_not_initialise():
    est = NetStateEstimator(GEOMETRY)
    school = _pings(1.2, 0.0, 1)  # a fish school echoing like a plane, once
    _feed(est, school)
    assert not est.initialised
    _feed(est, _pings(4.0, 0.4, 10, seed=1))  # then the net, ping after ping
    assert est.initialised and abs(est.d - 4.0) < 0.05


def test_a_filter_locked_on_a_wrong_plane_reinitialises_on_agreeing_clean_pings():
    est = NetStateEstimator(GEOMETRY)
    _feed(est, _pings(1.5, 0.0, 10))  # a consistent wrong plane (say, a school) ...
    assert abs(est.d - 1.5) < 0.05
    _feed(est, _pings(4.0, 2.0, 40, seed=2))  # ... then only the net: its returns fail the gate
    assert abs(est.d - 4.0) < 0.05
    assert est.reinitialisations == 1
