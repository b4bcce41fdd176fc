"""The safety floor in closed loop (compiled engine): the vehicle stops short of the net on truth,
under every task, and the sea beyond the vehicle is named."""

import numpy as np
import pytest

import netpen
from netpen.scenario import default_scenario

FLOOR_M = 1.0  # [safety] min_distance_m's default
TOLERANCE_M = 0.2  # on truth (d_true_m): the brain measures the net, it does not know it
WALL = {
    "net": {"kind": "wall", "point_ne_m": [10.0, 0.0], "bearing_deg": 90.0},  # the wall at north 10 m
    "vehicle.euler_deg": [0.0, 0.0, 0.0],  # facing it
    "metrics.settle_s": 0.0,
    "sim.engine": "compiled",
}


def _run(on: bool, **changes):
    s = default_scenario().with_changes(**{**WALL, **changes, "safety.enabled": on})
    result = netpen.simulate(s)
    return result, {k: np.asarray(v) for k, v in result.log.to_pydict().items()}


def _closest_m(cols) -> float:
    return float(np.nanmin(cols["d_true_m"]))


# reference tracking: 0.3 m/s straight at the wall from 5 m, nothing in the task looks at the net
TRACK = {
    "task": "reference_tracking",
    "vehicle.position_ned_m": [5.0, 0.0, 6.0],
    "references.surge.kind": "step",
    "references.surge.t0_s": 0.0,
    "references.surge.amplitude_mps": 0.3,
    "references.depth.offset_m": 6.0,
    "duration_s": 40.0,
}
# net following 0.4 m/s onto the net (within the 0.44 m/s the vehicle holds facing it), the
# guidance asking for the floor itself: the approach overshoots
CURRENT = {
    "vehicle.position_ned_m": [7.0, 0.0, 6.0],
    "guidance.distance_m": 1.0,
    "current.speed_mps": 0.4,
    "current.toward_deg": 0.0,
    "duration_s": 40.0,
}
# the same with a world of 30 % less drag than the brain's model (its damping 30 % too high, so
# it overestimates its braking)
MODEL_ERROR = {**CURRENT, "world.vehicle_error.damping": 0.77}


@pytest.mark.parametrize(
    ("changes", "breached_without"),
    [(TRACK, True), (CURRENT, True), (MODEL_ERROR, False)],
    ids=[
        "reference tracking at a wall",
        "net following, 0.4 m/s onto the net",
        "the same, damping model error",
    ],
)
def test_the_floor_holds_on_truth(changes, breached_without):
    _, without = _run(False, **changes)
    _, with_floor = _run(True, **changes)
    print(
        f"closest approach without the floor {_closest_m(without):.3f} m, with {_closest_m(with_floor):.3f} m"
    )
    if breached_without:  # the task alone goes through the floor ...
        assert _closest_m(without) < FLOOR_M - TOLERANCE_M
    assert _closest_m(with_floor) >= FLOOR_M - TOLERANCE_M  # ... the floor stops it
    assert np.nansum(with_floor["safety_active"]) > 0  # and says so, tick by tick
    acted = with_floor["safety_active"] == 1
    # acting is moving force off the net or requiring an away push; it never adds force toward it
    moved = with_floor["safety_force_n"][acted]
    assert (moved >= 0).all() and (moved > 0).any()


def test_far_from_the_net_it_does_nothing():
    # the same run far from the wall: the columns of a run without the floor, bit for bit
    far = {**TRACK, "vehicle.position_ned_m": [-60.0, 0.0, 6.0], "duration_s": 20.0}
    _, off = _run(False, **far)
    _, on = _run(True, **far)
    for k in ("north_m", "east_m", "tau_cmd_x_n", "tau_cmd_y_n"):
        assert np.array_equal(off[k], on[k]), k
    assert np.nansum(on["safety_active"]) == 0


def test_beyond_the_vehicle_the_verdict_names_the_current():
    result, cols = _run(True, **{**CURRENT, "guidance.distance_m": 3.0, "world.vehicle_error.damping": 1.0,
                                 "current.speed_mps": 0.7, "duration_s": 30.0})  # fmt: skip
    verdict = result.metrics["verdict"]
    assert "current 0.70 m/s toward 000 deg beyond the vehicle's" in verdict
    assert np.nanmax(cols["safety_onto_net_mps"]) > np.nanmax(cols["safety_limit_mps"])


def test_beyond_the_vehicle_the_inspection_leaves_the_net():
    result, _ = _run(True, **{**CURRENT, "task": "inspection", "guidance.distance_m": 3.0,
                              "current.speed_mps": 0.7, "mission.first_depth_m": 6.0,
                              "mission.last_depth_m": 6.0, "duration_s": 60.0})  # fmt: skip
    m = result.metrics
    assert "onto the net toward 000 deg beyond the vehicle's" in m["abort_reason"]
    assert "left the net at" in m["verdict"]
