"""The net's shape from DVL hits: a synthetic lap round a cage pushed in on one side, seen
from a drifting dead-reckoned frame; the reconstruction must find the surface and the loss."""

import math

import numpy as np

from netpen.inspection.shape import reconstruct
from netpen.world.nets import cage_net

DESIGN = cage_net()
TILT = math.radians(25.0)  # the DVL's beam angle
GRID = np.linspace(0.0, 2 * math.pi, 1440, endpoint=False)
TABLE = np.array([DESIGN._radius_at(a) for a in GRID])


def design_radius(az):
    return np.interp(np.asarray(az) % (2 * math.pi), GRID, TABLE, period=2 * math.pi)


def pushed_in(az, push_m=3.0):
    """The true net: pushed in by up to ``push_m`` about azimuth 270 deg (the same at every depth)."""
    return design_radius(az) - push_m * np.maximum(0.0, np.cos(np.asarray(az) - math.radians(270))) ** 2


def _lap(center_dr, drift_mps, depths=(5.0, 8.0), lap_s=800.0, rate_hz=5.0, tilt=TILT, push_m=3.0):
    """DVL pings of a vehicle 3 m inside the net, facing it, a lap and 15 deg per depth (as the
    mission sweeps: the overlap is where the dead reckoning's drift shows)."""
    beams_b = np.array([[math.cos(tilt), 0.0, math.sin(tilt)], [math.cos(tilt), 0.0, -math.sin(tilt)]] * 2)
    rows, spans, t0 = [], [], 0.0
    for z in depths:
        ts = t0 + np.arange(0.0, lap_s * 375.0 / 360.0, 1.0 / rate_hz)
        for t in ts:
            az = 2 * math.pi * (t - t0) / lap_s
            r_v = pushed_in(az, push_m) - 3.0  # the vehicle's CO from the true centre
            true_ne = r_v * np.array([math.cos(az), math.sin(az)])
            dr_ne = true_ne + center_dr + drift_mps * t  # what the vehicle believes
            rng = (pushed_in(az, push_m) - r_v - 0.45) / math.cos(tilt)
            rows.append([t, *dr_ne, z, 0.0, 0.0, az, rng, rng, rng, rng])
        spans.append((ts[0], ts[-1] + 1e-6))
        t0 = ts[-1] + 60.0
    return np.array(rows), beams_b, spans


def test_reconstruction_recovers_the_pushed_in_surface_and_the_volume_loss():
    center_dr, drift = np.array([-12.0, -18.0]), np.array([0.0, 0.003])
    hits, beams_b, spans = _lap(center_dr, drift)
    # the drift given (a lap alone cannot tell a drift from a push-in this broad and deep)
    shape = reconstruct(
        hits, beams_b, (0.45, 0.0, 0.0), design_radius, center_dr + [1.5, -1.0], spans, [drift] * len(spans)
    )
    ok = np.isfinite(shape.radius_m)
    truth = pushed_in(shape.at_azimuth_rad[ok])
    assert ok.sum() >= 0.95 * 3 * 72  # every azimuth at the three depth rows the beams hit
    assert np.sqrt(np.mean((shape.radius_m[ok] - truth) ** 2)) < 0.1
    # the volume lost over the inspected depths, against the exact ratio of the two outlines
    rows = np.all(ok, axis=1)
    az = shape.azimuth_rad
    exact = 1.0 - np.sum(pushed_in(az) ** 2) / np.sum(design_radius(az) ** 2)
    assert rows.any() and abs(shape.slab_volume_loss() - exact) < 0.005
    where = shape.pushed_in()
    assert abs(where["azimuth_deg"] - 270.0) <= 5.0 and abs(where["displacement_m"] - 3.0) < 0.2
    # the centre found where the dead reckoning had it, at each lap's mid time
    for t_mid, n, e, *_ in shape.centers:
        assert np.hypot(*(np.array([n, e]) - (center_dr + drift * t_mid))) < 0.05


def test_the_drift_is_fitted_where_the_net_is_not_pushed_in():
    center_dr, drift = np.array([3.0, -4.0]), np.array([0.002, -0.001])
    hits, beams_b, spans = _lap(center_dr, drift, push_m=0.0)
    shape = reconstruct(hits, beams_b, (0.45, 0.0, 0.0), design_radius, center_dr + [1.0, 1.0], spans)
    assert np.allclose(shape.centers[:, 3:], drift, atol=3e-4)
    ok = np.isfinite(shape.radius_m)
    assert np.sqrt(np.mean((shape.radius_m[ok] - design_radius(shape.at_azimuth_rad[ok])) ** 2)) < 0.05


def test_a_stray_beam_does_not_become_net():
    center_dr = np.zeros(2)
    hits, beams_b, spans = _lap(center_dr, np.zeros(2), depths=(6.0,))
    hits[::7, 8] = 1.0  # a fish 1 m ahead in beam 2 on every seventh ping
    shape = reconstruct(hits, beams_b, (0.45, 0.0, 0.0), design_radius, center_dr, spans, [np.zeros(2)])
    ok = np.isfinite(shape.radius_m)
    assert np.max(np.abs(shape.radius_m[ok] - pushed_in(shape.at_azimuth_rad[ok]))) < 0.1
