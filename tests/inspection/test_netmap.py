"""The net-fixed chart (lap closure, landmarks) and the merging of findings, against planted truth."""

import math

import numpy as np

from netpen.inspection.netmap import Chart, Footprint, MergeParams, Sighting, fit_chart, merge_sightings
from netpen.world import damage as dmg
from netpen.world.nets import cage_net


def _lap(net, arc0, laps, scale_error, noise_rad, rng):
    """An ideal vehicle's record: odometry with a scale error, the true net normal plus noise."""
    P = dmg.perimeter_m(net)
    arcs = arc0 + np.linspace(0.0, laps * P, 4000)
    psi = np.array([math.atan2(*dmg.net_frame(net, a, 5.0)[2][:2][::-1]) for a in arcs])
    psi = np.unwrap(psi) + noise_rad * rng.standard_normal(len(arcs))
    s = (arcs - arcs[0]) * (1.0 - scale_error)
    return arcs, s, psi


def test_lap_closure_recovers_arc_coordinates_from_odometry_and_heading():
    net, rng = cage_net(), np.random.default_rng(3)
    P = dmg.perimeter_m(net)
    arcs, s, psi = _lap(net, 26.0, 1.05, 0.015, math.radians(0.5), rng)  # 1.5 % short odometry
    band = np.ones(len(s), int)
    moor = dmg.mooring_arcs_m(net)
    heads = np.array([math.atan2(*dmg.net_point(net, a, 0.0)[:2][::-1]) for a in moor])
    plain = fit_chart(s, psi, band)
    known = fit_chart(s, psi, band, perimeter_m=P, landmarks=(heads, moor))
    err_plain = np.array([(plain.arc_m(x, 1) - a + P / 2) % P - P / 2 for x, a in zip(s, arcs, strict=True)])
    err_known = np.array([(known.arc_m(x, 1) - a + P / 2) % P - P / 2 for x, a in zip(s, arcs, strict=True)])
    assert abs(plain.perimeter_m - P * (1 - 0.015)) < 0.5  # the odometry's perimeter
    assert abs(known.scale - 1 / (1 - 0.015)) < 2e-3
    assert len(known.anchors[1][0]) >= 8  # every mooring kink crossed is an anchor
    assert np.max(np.abs(err_known)) < 0.2 < np.max(np.abs(err_plain))


def test_open_net_chart_is_the_odometry():
    s = np.linspace(0, 30, 100)
    chart = fit_chart(s, np.full(100, 1.2), np.ones(100, int))
    assert math.isinf(chart.perimeter_m)
    assert chart.arc_m(12.5, 1) == 12.5


def _frames(n, s0=0.0, spacing=1.0, band=1):
    return [Footprint(k, band, s0 + k * spacing, -2.0, 2.0, 4.0, 7.0) for k in range(n)]


def test_merging_keeps_holes_seen_in_several_frames_and_drops_transients():
    rng = np.random.default_rng(0)
    chart = fit_chart(np.linspace(0, 30, 50), np.zeros(50), np.ones(50, int))  # odometry = arc
    frames = _frames(40, spacing=0.5)
    holes = [(6.0, 5.0, 0.3), (13.0, 6.2, 0.2)]  # arc, depth, size
    sightings = []
    for fp in frames:
        for arc, depth, size in holes:
            along = arc - fp.s_net_m
            if fp.along_lo_m < along < fp.along_hi_m and rng.random() < 0.8:
                sightings.append(Sighting(fp.frame, 1, fp.s_net_m, along + 0.03 * rng.standard_normal(),
                                          depth + 0.02 * rng.standard_normal(), size, size, 0.9))  # fmt: skip
        if rng.random() < 0.3:  # a fish: anywhere, once
            sightings.append(
                Sighting(fp.frame, 1, fp.s_net_m, rng.uniform(-2, 2), rng.uniform(4, 7), 0.4, 0.2, 0.8)
            )
    found = merge_sightings(sightings, frames, chart, MergeParams(min_sightings=3, min_seen_fraction=0.5))
    assert len(found) == 2
    for f in found:
        arc, depth, _ = min(holes, key=lambda h: abs(h[0] - f.arc_m))
        assert abs(f.arc_m - arc) < 0.05 and abs(f.depth_m - depth) < 0.05
        assert f.sightings >= 3 and f.views >= f.sightings


def test_merging_wraps_around_the_perimeter():
    P = 100.0
    s = np.linspace(0, 2 * P, 400)
    chart = fit_chart(s, 2 * math.pi * s / P, np.ones(400, int), perimeter_m=P)
    frames = _frames(6, s0=97.0)
    sightings = [
        Sighting(fp.frame, 1, fp.s_net_m, 99.9 - fp.s_net_m, 5.0, 0.3, 0.3, 0.9) for fp in frames[:4]
    ]
    sightings += [
        Sighting(fp.frame, 1, fp.s_net_m, 100.1 - fp.s_net_m, 5.0, 0.3, 0.3, 0.9) for fp in frames[:4]
    ]
    found = merge_sightings(sightings, frames, chart)
    assert len(found) == 1
    assert min(found[0].arc_m, P - found[0].arc_m) < 0.15


def test_a_large_detection_does_not_swallow_the_holes_around_it():
    # two holes 1 m apart, each seen in four frames; one frame also has a 2 m blob over both (a
    # fish close to the camera), the most confident detection of all: it must not merge the holes
    chart = Chart(math.inf, {})
    frames = _frames(6)
    holes = [(2.0, 5.5), (3.0, 5.5)]
    sightings = [
        Sighting(fp.frame, 1, fp.s_net_m, arc - fp.s_net_m, depth, 0.25, 0.25, 0.8)
        for fp in frames[:4]
        for arc, depth in holes
    ]
    sightings.append(Sighting(1, 1, frames[1].s_net_m, 2.5 - frames[1].s_net_m, 5.5, 2.0, 2.0, 1.0))
    found = merge_sightings(sightings, frames, chart)
    assert len(found) == 2
    for f, (arc, depth) in zip(sorted(found, key=lambda f: f.arc_m), holes, strict=True):
        assert abs(f.arc_m - arc) < 0.05 and abs(f.depth_m - depth) < 0.05 and f.width_m < 0.3


def test_a_finding_is_sized_by_its_frames_views_of_it():
    # a 0.3 m hole in four frames: whole in one, split in two pieces by a rope across it in two,
    # widened to 0.8 m by a fish beside it in one. Per frame the pieces are one view; the size is
    # the median over the frames and the centre that of the views
    chart = Chart(math.inf, {})
    frames = _frames(5)
    arc, depth = 2.0, 5.5

    def seen(fp, offset, width, conf=0.9):
        return Sighting(fp.frame, 1, fp.s_net_m, arc + offset - fp.s_net_m, depth, width, 0.3, conf)

    sightings = [seen(frames[0], 0.0, 0.3)]
    for fp in frames[1:3]:  # a rope at arc + 0.03: the pieces either side of it
        sightings += [seen(fp, -0.09, 0.12), seen(fp, 0.075, 0.15)]
    sightings.append(seen(frames[3], 0.25, 0.8, conf=0.7))  # the fish on the right
    (f,) = merge_sightings(sightings, frames, chart)
    assert f.sightings == 4
    assert abs(f.width_m - 0.3) < 0.02 and abs(f.height_m - 0.3) < 0.02
    assert abs(f.arc_m - arc) < 0.08 and abs(f.depth_m - depth) < 0.01
