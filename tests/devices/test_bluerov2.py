"""The BlueROV2 Heavy vehicle file: it loads, pushes in X, Y, Z and N, and its damping is what it says."""

from __future__ import annotations

import math

import numpy as np
import pytest

from netpen.devices.ardusub import ardusub_authority_n
from netpen.sil.mixer import vehicle_authority_n
from netpen.vehicle_config import available_vehicles, load_vehicle_config
from netpen.world.vehicle import vehicle_model

# ArduSub SUB_FRAME_VECTORED_6DOF motor factors, columns (roll, pitch, yaw, throttle, forward, lateral),
# motors 1..8 (AP_Motors6DOF.cpp). Throttle is up-positive in ArduSub.
ARDUSUB_FACTORS = np.array(
    [
        [0, 0, 1, 0, -1, 1],
        [0, 0, -1, 0, -1, -1],
        [0, 0, -1, 0, 1, 1],
        [0, 0, 1, 0, 1, -1],
        [1, -1, 0, -1, 0, 0],
        [-1, -1, 0, -1, 0, 0],
        [1, 1, 0, -1, 0, 0],
        [-1, 1, 0, -1, 0, 0],
    ],
    dtype=float,
)


@pytest.fixture(scope="module")
def cfg():
    return load_vehicle_config("bluerov2")


def _quadratic_root(linear: float, quadratic: float, force: float) -> float:
    """Positive root of linear * u + quadratic * u^2 = force."""
    return (-linear + math.sqrt(linear**2 + 4.0 * quadratic * force)) / (2.0 * quadratic)


def test_loads_with_sourced_values(cfg):
    assert "bluerov2" in available_vehicles()
    assert cfg.name == "bluerov2" and cfg.thrusters.count == 8
    assert cfg.mass_kg == 13.5
    assert cfg.buoyancy_n > cfg.weight_n  # slightly positive in sea water
    assert cfg.buoyancy_n - cfg.weight_n == pytest.approx(13.5 * 9.81 * (1 / 0.983 - 1), rel=1e-9)
    assert cfg.r_b_m[2] < 0.0  # buoyancy above gravity: statically stable in roll and pitch
    np.testing.assert_allclose(np.linalg.norm(cfg.thrusters.directions, axis=1), 1.0)
    assert cfg.thrusters.max_forward_n > cfg.thrusters.max_reverse_n > 0
    assert cfg.p_dvl_b_m[0] > 0.229  # ahead of the 457 mm frame


def test_configuration_matrix_has_full_rank_in_x_y_z_n(cfg):
    T = cfg.thrusters.configuration_matrix
    assert T.shape == (6, 8)
    assert np.linalg.matrix_rank(T[[0, 1, 2, 5]]) == 4
    assert np.linalg.matrix_rank(T) == 6  # the Heavy also reaches roll and pitch


@pytest.mark.parametrize(
    ("column", "axis"),
    [
        (4, 0),  # forward -> X
        (5, 1),  # lateral -> Y
        (3, 2),  # throttle -> -Z
        (2, 5),  # yaw -> N
        (0, 3),  # roll -> K
        (1, 4),  # pitch -> M
    ],
)
def test_ardusub_mixer_pushes_along_the_intended_axis(cfg, column, axis):
    """ArduSub's motor factors for one axis, as equal thrusts, give a wrench along that axis in this
    file's geometry: the thruster directions agree with ArduSub's mixer."""
    tau = cfg.thrusters.configuration_matrix @ ARDUSUB_FACTORS[:, column]
    sign = -1.0 if column == 3 else 1.0  # ArduSub throttle is up; netpen Z is down
    assert sign * tau[axis] > 0
    others = np.delete(tau, axis)
    # Front and rear thrusters sit at slightly different x (0.14 vs 0.15 m): a small cross-coupling.
    assert np.all(np.abs(others) <= 0.05 * abs(tau[axis]) + 1e-9)


def test_full_stick_authority_through_ardusubs_mixer(cfg):
    """Full stick: the 4 horizontal T200s at full command, two forward (50.0 N), two reverse (40.2 N)."""
    pair = 50.0 + 40.2
    c45 = math.cos(math.radians(45.0))
    auth = ardusub_authority_n(cfg, frame="vectored_6dof")
    # X and Y: every horizontal thruster contributes cos 45 of its thrust.
    assert auth[0] == pytest.approx(2 * pair * c45) and auth[1] == pytest.approx(2 * pair * c45)
    assert auth[2] == pytest.approx(4 * 40.2)  # up is the weaker direction: all four in reverse
    # N: lever arms x + y = 0.232 m (front) and 0.242 m (rear) for thrust at 45 degrees.
    assert auth[3] == pytest.approx((0.232 + 0.242) * pair * c45)
    # netpen's allocator also balances the other moments, so it asks a little less of each axis.
    assert np.all(vehicle_authority_n(cfg) <= auth + 1e-9)
    with pytest.raises(ValueError, match="6 motors"):
        ardusub_authority_n(cfg, frame="vectored")


@pytest.mark.parametrize("force_n", [20.0, 60.0, 110.0])
def test_steady_surge_speed_matches_the_damping_model(cfg, force_n):
    """Constant surge force X: the plant settles at D_l u + D_q u^2 = X (other DOFs held by cancelling
    the net buoyancy, as in the argus-mini check)."""
    expected = _quadratic_root(cfg.D_linear[0], cfg.D_quadratic[0], force_n)
    # 13.7 u + 141 u^2 = 110 N -> u = 0.836 m/s.
    if force_n == 110.0:
        assert expected == pytest.approx(0.8363, abs=1e-3)
    model = vehicle_model("bluerov2")
    g_z = cfg.weight_n - cfg.buoyancy_n
    _, nu = model.simulate_forced(np.zeros(6), np.zeros(6), [force_n, 0, -g_z, 0, 0, 0], duration_s=30.0)
    assert nu[0] == pytest.approx(expected, rel=0.01)
    assert np.all(np.abs(nu[1:]) < 1e-3)


def test_steady_heave_and_sway_match_the_damping_model(cfg):
    """Sway has no linear term in [vB] (217 v^2 = Y); heave has both (33 w + 190 w^2 = Z)."""
    model = vehicle_model("bluerov2")
    g_z = cfg.weight_n - cfg.buoyancy_n
    _, nu = model.simulate_forced(np.zeros(6), np.zeros(6), [0, 30.0, -g_z, 0, 0, 0], duration_s=40.0)
    assert nu[1] == pytest.approx(math.sqrt(30.0 / 217.0), rel=0.01)
    _, nu = model.simulate_forced(
        [0, 0, 20.0, 0, 0, 0], np.zeros(6), [0, 0, 40.0 - g_z, 0, 0, 0], duration_s=30.0
    )
    assert nu[2] == pytest.approx(_quadratic_root(33.0, 190.0, 40.0), rel=0.01)
