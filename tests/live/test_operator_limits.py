"""The operator's limits from the net's description and the brain's vehicle (netpen.operator_limits),
and their use at the one check point every command source goes through (operator_input.validate)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from netpen.brain.allocation import ThrustAllocator
from netpen.operator_input import OperatorCommandError, validate
from netpen.operator_limits import (
    NET_MARGIN_M,
    SURFACE_MARGIN_M,
    LimitError,
    check_setting,
    distance_floor_m,
    limit_manual,
    max_along_net_speed_mps,
    operator_limits,
)
from netpen.scenario import default_scenario, scenario_from_dict


def _scenario(**tables):
    return scenario_from_dict(tables, source="test")


def test_the_depth_band_follows_the_nets_description():
    cage = operator_limits(default_scenario())
    assert cage.depth_min_m == SURFACE_MARGIN_M and cage.depth_max_m == 15.0 - NET_MARGIN_M
    basin = operator_limits(_scenario(net={"kind": "basin", "depth_m": 4.0}))
    assert basin.depth_max_m == 3.0 and "net.depth_m = 4 m" in basin.depth_reason
    wall = operator_limits(_scenario(net={"kind": "wall"}))
    assert math.isinf(wall.depth_max_m)
    check_setting("set_depth", 40.0, wall)  # nothing in a wall's description bounds it
    with pytest.raises(LimitError, match="deeper than the net allows, 3 m"):
        check_setting("set_depth", 3.5, basin)


def test_the_safety_floor_is_the_safety_layers():
    s = default_scenario()
    assert distance_floor_m(s) == (
        s.safety.min_distance_m,
        f"safety.min_distance_m = {s.safety.min_distance_m:g} m",
    )
    raised = s.with_changes(**{"safety.min_distance_m": 1.8})
    assert distance_floor_m(raised) == (1.8, "safety.min_distance_m = 1.8 m")


def test_the_speed_limit_is_where_damping_takes_the_whole_sway_thrust():
    vehicle = default_scenario().brain_vehicle_config()
    v = max_along_net_speed_mps(vehicle)
    y_max = abs(
        float(ThrustAllocator(vehicle.thrusters).allocate(np.array([0, 1e6, 0, 0.0])).tau_achieved[1])
    )
    drag = float(vehicle.D_linear[1]) * v + float(vehicle.D_quadratic[1]) * v * v
    assert math.isclose(drag, y_max, rel_tol=1e-9)
    assert 0.35 < v < 1.0  # the default U_d fits


def test_the_camera_bounds_the_distance_during_an_inspection():
    s = _scenario(task="inspection", camera={"max_range_m": 2.5})
    limits = operator_limits(s)
    assert limits.camera_max_m == 2.5
    with pytest.raises(OperatorCommandError, match="camera's useful range"):
        validate("set_distance", 2.8, s)
    assert validate("set_distance", 2.0, s).value == 2.0


def test_every_source_is_checked_a_scenario_schedule_too():
    with pytest.raises(
        Exception, match=r"operator\.0\.guidance\.depth_m: 30 m is deeper than the net allows"
    ):
        _scenario(operator=[{"t_s": 1.0, "command": "set_depth", "value": 30.0}])
    ok = _scenario(operator=[{"t_s": 1.0, "command": "set_depth", "value": 12.0}])
    assert ok.operator[0].value == 12.0


@pytest.mark.parametrize(
    "junk", [float("nan"), float("inf"), "1e999", "-inf", 10**400, True, [1.0], {"a": 1}]
)
def test_non_finite_and_wrong_types_are_refused(junk):
    for kind in ("set_depth", "set_distance", "set_speed"):
        with pytest.raises(OperatorCommandError):
            validate(kind, junk, default_scenario())


@pytest.mark.parametrize(
    "junk", ["1234", [0, 0, 0], [True, 0, 0, 0], [0, 0, 0, float("nan")], [2, 0, 0, 0], 7]
)
def test_manual_needs_four_finite_fractions(junk):
    with pytest.raises(OperatorCommandError):
        validate("manual", junk, default_scenario())


def test_limit_manual_cuts_only_the_push_past_the_floor():
    limits = operator_limits(default_scenario())
    assert limit_manual((0.5, 0.1, 0.4, 0.2), limits, 3.0, 6.0) == ((0.5, 0.1, 0.4, 0.2), "")
    sticks, why = limit_manual((0.5, 0.1, 0.4, 0.2), limits, 0.8, 14.5)
    assert sticks == (0.0, 0.1, 0.0, 0.2) and "surge toward the net" in why and "heave down" in why
    assert limit_manual((-0.5, 0, -0.4, 0), limits, 0.8, 14.5) == ((-0.5, 0, -0.4, 0), "")  # back off, climb
    assert limit_manual((0.5, 0, 0.4, 0), limits, 0.8, 14.5, override=True) == ((0.5, 0, 0.4, 0), "")
    assert limit_manual((0.5, 0, 0, 0), limits, math.nan, math.nan) == ((0.5, 0, 0, 0), "")
