"""Each law is written once, and so is the brain's glue between the laws: the
compiled engine composes the brain's and the world's own functions, and the python brain
calls the same glue. The engine's source holds scheduling, the world's side and log packing:
no law, no brain state."""

import inspect
import re
import types

import pytest

from netpen.brain import (
    actuation,
    allocation,
    ardusub_mix,
    brain,
    control,
    current_estimate,
    estimator,
    frontend,
    guidance,
    mission,
    mission_reaction,
    navigation,
    net_map,
    net_navigation,
    paths,
    references,
    sea,
    tasks,
    tick,
)
from netpen.dvl_geometry import beam_points_d
from netpen.sim import compiled
from netpen.world import dynamics, net_kernels, sensors

SHARED = {
    "control_step": control.control_step,  # PID, SMC, STA (8.1)-(8.28)
    "los_step": guidance.los_step,  # (7.2), (7.10), (7.14)
    "governor_step": guidance.governor_step,
    "path_crosstrack_m": guidance.path_crosstrack_m,  # (7.11)
    "fit_plane_coefficients": navigation.fit_plane_coefficients,  # (6.2)-(6.3)
    "plane_distance_m": navigation.plane_distance_m,  # (6.11)
    "plane_net_heading_rad": navigation.plane_net_heading_rad,  # (6.5)-(6.6)
    "beam_points_d": beam_points_d,  # (6.1)
    "nav_update": estimator.nav_update,  # the Kalman net-state estimator
    "nav_predict": estimator.nav_predict,
    "nav_status": estimator.nav_status,
    "allocate_into": allocation.allocate_into,  # (2.29) with saturation
    "allocate_ardusub_into": ardusub_mix.allocate_ardusub_into,  # (2.29) inside ArduSub's mixer
    "dvl_returns": sensors.dvl_returns,  # the DVL device model
    "dvl_bottom_track": sensors.dvl_bottom_track,
    "dvl_water_track": sensors.dvl_water_track,
    "attitude_reading": sensors.attitude_reading,
    "depth_reading": sensors.depth_reading,
    "rk4_advance": dynamics.rk4_advance,  # the plant (2.24), RK4
    "net_ray": net_kernels.net_ray,
    "mesh_ray": net_kernels.mesh_ray,  # a meshed net's beams (MeshNet.ray_cast)
    "closest_on_mesh": net_kernels.closest_on_mesh,  # and its ground truth (MeshNet.closest_point)
    "net_closest_point": net_kernels.net_closest_point,  # an analytic net's (Net.closest_point)
    "navigation_velocity_reading": sensors.navigation_velocity_reading,  # NavigationDvl
    "position_reading": sensors.position_reading,  # PositionSensor
    "path_step": tasks.path_step,  # path following (10.2)
    "path_closest_theta": paths.path_closest_theta,  # theta* (6.21)
    "path_point": paths.path_point,  # (6.18), (6.20)
    "natural_spline_coefficients": paths.natural_spline_coefficients,  # the spline of (6.17)
    "averaged_plane": navigation.averaged_plane,  # the future and past planes (6.12)-(6.13)
    "curved_waypoints": paths.curved_waypoints,  # the curved path (6.16)
    "curved_crosstrack": tasks.curved_crosstrack,  # its crosstrack and heading (6.20)-(6.22)
    "feedforward_term_m": guidance.feedforward_term_m,  # (7.12)
    "side_angle_rad": guidance.side_angle_rad,  # alpha of (7.1)
    "depth_rate_update": frontend.depth_rate_update,  # the depth rate's low-pass
    "sea_sample": sea.sea_sample,  # the measured motion spectrum
    "sea_tick": sea.sea_tick,  # the wave filter on the distance, the adaptive margin
    "sea_control": sea.sea_control,  # the wave filter on the feedback, current feedforward
    "mission_step": mission.mission_step,  # the mission supervisor
    "reaction_step": mission_reaction.reaction_step,  # its reaction to a finding
    "current_update": current_estimate.current_update,  # the water-current estimate
}

# the brain's glue: what a message does, the order of a tick, which references a mode asks for
GLUE = {
    "front_attitude": frontend.front_attitude,  # an attitude message
    "front_depth": frontend.front_depth,  # a depth message
    "front_navigation_velocity": frontend.front_navigation_velocity,  # a navigation DVL's message
    "front_position": frontend.front_position,  # a position fix
    "path_references": tick.path_references,  # path following's references
    "path_telemetry": tick.path_telemetry,
    "on_dvl": tick.on_dvl,  # a DVL message (Brain._on_dvl)
    "on_thruster_status": tick.on_thruster_status,  # an ESC report
    "queue_note": tick.queue_note,  # the notes the mission hears, in the order the messages came
    "front_closest_return": frontend.front_closest_return,
    "front_net_track": frontend.front_net_track,  # v_CO = v_dvl - omega x r_dvl
    "front_water_track": frontend.front_water_track,
    "sanitise": net_navigation.sanitise,  # NaN ranges flagged valid are not valid
    "navigation_update": net_navigation.navigation_update,  # the raw fit and the filter
    "navigation_velocity": net_navigation.navigation_velocity,
    "plane_fit_update": navigation.plane_fit_update,  # fit or hold (the thesis's single ping)
    "tick_start": tick.tick_start,  # the hover heading, the prediction, the sea's guidance side
    "navigation_predict": net_navigation.navigation_predict,
    "net_estimate": net_navigation.net_estimate,  # the estimate guidance uses
    "navigation_status": net_navigation.navigation_status,
    "net_references": tick.net_references,  # net following's references
    "net_following_step": tasks.net_following_step,
    "net_model_inputs": tick.net_model_inputs,  # the net models' answers (the curved path, the feedforward)
    "model_telemetry": tick.model_telemetry,  # their comparison (Fig. 10.1)
    "future_and_past_planes": navigation.future_and_past_planes,
    "map_add_ping": net_map.map_add_ping,  # the map net model's hit map: a ping's hits into the ring
    "map_propagate": net_map.map_propagate,  # its dead reckoning
    "map_current_line": net_map.map_current_line,  # the line through the hits nearest the ROV
    "map_ahead_line": net_map.map_ahead_line,  # the next panel's line
    "fit_line": net_map.fit_line,  # a line through hits
    "map_nearest": net_map.map_nearest,  # the two-line model's answer
    "curved_path_record": paths.curved_path_record,
    "guidance_distance": tick.guidance_distance,
    "velocity_error": tick.velocity_error,
    "inspection_notes": tick.inspection_notes,  # what the mission hears before its step
    "inspection_step": tick.inspection_step,  # the supervisor's inputs
    "mission_references": tick.mission_references,  # the references of each mission mode
    "reaction_offset_m": tick.reaction_offset_m,
    "hold_references": references.hold_references,
    "remember_references": tick.remember_references,
    "front_feedback_velocity": frontend.front_feedback_velocity,
    "front_velocity_stale": frontend.front_velocity_stale,
    "front_depth_rate": frontend.front_depth_rate,
    "tick_end": tick.tick_end,  # the end of a tick, whatever made the references
    "control_tick": actuation.control_tick,  # the laws with their overrides, allocation, governor
    "telemetry_row": tick.telemetry_row,  # what the brain reports
    "sliding_telemetry": actuation.sliding_telemetry,
    "fit_distance_m": net_navigation.fit_distance_m,
    "wave_excursion_m": sea.wave_excursion_m,
}
# what the compiled engine itself calls of the brain: the messages and the tick, nothing finer
ENGINE_ENTRY = {
    "front_attitude",
    "front_depth",
    "front_navigation_velocity",
    "front_position",
    "on_dvl",
    "on_thruster_status",
    "brain_tick",
}
# the python brain's owners of the records (their methods call the glue)
PYTHON_OWNERS = (
    brain.Brain,
    actuation.ControlStage,
    frontend.SensorFrontEnd,
    net_navigation.NetNavigation,
    navigation.NetPlaneEstimator,
    tasks.NetFollowingReferences,
    tasks.PathReferences,
    paths.Path,
    net_map.NetPointMap,
)


def _python(fn):
    return getattr(fn, "py_func", fn)


def _code_names(code: types.CodeType) -> set[str]:
    names = set(code.co_names)
    for const in code.co_consts:
        if isinstance(const, types.CodeType):
            names |= _code_names(const)
    return names


def _calls(fn) -> list:
    """The netpen functions (compiled or not) ``fn``'s code names through its module's globals."""
    py = _python(fn)
    out = []
    for name in _code_names(py.__code__):
        obj = py.__globals__.get(name)
        target = _python(obj) if obj is not None else None
        if isinstance(target, types.FunctionType) and target.__module__.startswith("netpen"):
            out.append(obj)
    return out


def _reached(roots) -> set:
    seen, todo = set(), list(roots)
    while todo:
        fn = todo.pop()
        if _python(fn) in seen:
            continue
        seen.add(_python(fn))
        todo.extend(_calls(fn))
    return seen


def _methods(cls) -> list:
    out = []
    for v in vars(cls).values():
        if isinstance(v, property):
            v = v.fget
        if isinstance(v, staticmethod | classmethod):
            v = v.__func__
        if isinstance(v, types.FunctionType):
            out.append(v)
    return out


FROM_ENGINE = _reached([compiled.run_chunk])
FROM_PYTHON_BRAIN = _reached([m for cls in PYTHON_OWNERS for m in _methods(cls)])


@pytest.mark.parametrize("name", sorted(SHARED))
def test_the_compiled_engine_calls_the_definition(name):
    assert _python(SHARED[name]) in FROM_ENGINE


@pytest.mark.parametrize("name", sorted(GLUE))
def test_the_compiled_engine_and_the_python_brain_run_the_same_glue(name):
    fn = GLUE[name]
    assert _python(fn) in FROM_ENGINE, name
    assert _python(fn) in FROM_PYTHON_BRAIN, name


def test_the_compiled_tick_is_the_brains():
    """The engine's control tick is the brain module's (the python brain calls its pieces in the
    same order, with what only it has in between)."""
    assert compiled.brain_tick is tick.brain_tick
    calls = {f.__name__ for f in _calls(tick.brain_tick)}
    assert calls >= {
        "tick_start",
        "inspection_notes",
        "inspection_step",
        "mission_references",
        "net_task_references",
    }
    assert "tick_end" in calls
    assert {f.__name__ for f in _calls(tick.tick_end)} >= {
        "remember_references",
        "control_tick",
        "telemetry_row",
    }


def test_the_compiled_engine_calls_the_brain_only_through_its_messages_and_its_tick():
    brain_functions = {
        _python(obj).__name__
        for obj in _calls(compiled.run_chunk)
        if _python(obj).__module__.startswith("netpen.brain")
    }
    assert brain_functions == ENGINE_ENTRY


def test_the_compiled_engine_restates_no_law():
    source = inspect.getsource(compiled)
    # the marks each law leaves in code: the LOS arctangent, least squares, the STA gain
    # update and square root, the sliding-mode saturation, Kalman gains, the thrust curve, the
    # hit map's line fit
    for mark in ("math.atan(", "lstsq", "alpha_dot", "sqrt(abs(", "/ law.phi", "P_d", "abs(f) /", "svd("):
        assert mark not in source, mark
    # nor the brain's glue or state: no slots of its own for the brain, no law called directly
    assert not re.search(r"\bS(_[A-Z]|\[)", source)
    for mark in (
        "control_step(",
        "los_step(",
        "mission_step(",
        "nav_update(",
        "sea_tick(",
        "current_update(",
    ):
        assert mark not in source, mark
