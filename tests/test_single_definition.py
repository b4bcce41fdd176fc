"""Each law is written once: the compiled engine composes the brain's and the world's own
functions (issue 10). Its source holds scheduling and log packing, no law."""

import inspect

import pytest

from netpen.brain import allocation, control, estimator, frontend, guidance, navigation, sea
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
    "dvl_returns": sensors.dvl_returns,  # the DVL device model
    "dvl_bottom_track": sensors.dvl_bottom_track,
    "dvl_water_track": sensors.dvl_water_track,
    "attitude_reading": sensors.attitude_reading,
    "depth_reading": sensors.depth_reading,
    "rk4_advance": dynamics.rk4_advance,  # the plant (2.24), RK4
    "net_ray": net_kernels.net_ray,
    "depth_rate_update": frontend.depth_rate_update,  # the depth rate's low-pass
    "sea_sample": sea.sea_sample,  # the measured motion spectrum (issue 13)
    "sea_tick": sea.sea_tick,  # the wave filter on the distance, the adaptive margin
    "sea_control": sea.sea_control,  # the wave filter on the feedback, current feedforward
}


@pytest.mark.parametrize("name", sorted(SHARED))
def test_the_compiled_engine_calls_the_definition(name):
    assert getattr(compiled, name) is SHARED[name]


def test_the_compiled_engine_restates_no_law():
    source = inspect.getsource(compiled)
    # the marks each law leaves in code: the LOS arctangent, least squares, the STA gain
    # update and square root, the sliding-mode saturation, Kalman gains, the thrust curve
    for mark in ("math.atan(", "lstsq", "alpha_dot", "sqrt(abs(", "/ law.phi", "P_d", "abs(f) /"):
        assert mark not in source, mark
