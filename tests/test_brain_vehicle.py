"""The brain's vehicle model is its own, not the world's.

The world simulates [vehicle] scaled by [world.vehicle_error]; the brain runs with
[brain]'s file (default: the world's file, unscaled). Checked on the objects the
builders and the runner make, and on the plant's physics: the scaled world must behave
as the scaled parameters predict analytically.
"""

import math

import numpy as np
import pytest

import netpen
from netpen.scenario import ScenarioError, load_scenario
from netpen.sim import runner
from netpen.sim.build import build_brain, build_world
from netpen.vehicle_config import VEHICLE_DIR, load_vehicle_config
from netpen.world.vehicle import VehicleModel

ERROR = {
    "world.vehicle_error.added_mass": 1.3,
    "world.vehicle_error.damping": 0.7,
    "world.vehicle_error.weight_over_buoyancy": 1.01,
}


@pytest.fixture(scope="module")
def nominal():
    return load_vehicle_config("argus-mini")


def _with_error(**extra):
    return netpen.default_scenario().with_changes(**ERROR, **extra)


def test_brain_and_world_never_share_the_vehicle_object():
    s = netpen.default_scenario()
    described = s.vehicle.config()
    world, brain = build_world(s, described), build_brain(s)
    assert brain.config.vehicle is not world.vehicle
    assert brain.config.vehicle is not described and world.vehicle is not described
    # no error: the same numbers on both sides (the nominal model is exact)
    np.testing.assert_array_equal(brain.config.vehicle.M, world.vehicle.M)
    assert brain.config.vehicle.buoyancy_n == world.vehicle.buoyancy_n


def test_with_an_error_the_brain_keeps_the_nominal_model_and_the_world_is_scaled(nominal):
    s = _with_error(**{"world.vehicle_error.mass": 1.1, "world.vehicle_error.thrust": 0.8})
    world, brain = build_world(s), build_brain(s)
    mine, truth = brain.config.vehicle, world.vehicle
    np.testing.assert_array_equal(mine.M_RB, nominal.M_RB)
    np.testing.assert_array_equal(mine.M_A, nominal.M_A)
    np.testing.assert_array_equal(mine.D_linear, nominal.D_linear)
    np.testing.assert_array_equal(mine.D_quadratic, nominal.D_quadratic)
    assert mine.buoyancy_n == nominal.buoyancy_n and mine.weight_n == nominal.weight_n
    assert mine.thrusters.max_forward_n == nominal.thrusters.max_forward_n

    np.testing.assert_allclose(truth.M_RB, 1.1 * nominal.M_RB)
    np.testing.assert_allclose(truth.M_A, 1.3 * nominal.M_A)
    np.testing.assert_allclose(truth.D_linear, 0.7 * nominal.D_linear)
    np.testing.assert_allclose(truth.D_quadratic, 0.7 * nominal.D_quadratic)
    assert truth.weight_n == pytest.approx(1.1 * nominal.weight_n)
    # mass keeps the trim; the W/B factor then makes it 1 % heavier for its buoyancy
    assert truth.weight_n / truth.buoyancy_n == pytest.approx(1.01 * nominal.weight_n / nominal.buoyancy_n)
    assert truth.thrusters.max_reverse_n == pytest.approx(0.8 * nominal.thrusters.max_reverse_n)
    # the plant integrates the truth
    np.testing.assert_allclose(world.params.D_linear, truth.D_linear)
    assert world.params.thrust_forward_n == pytest.approx(0.8 * nominal.thrusters.max_forward_n)


def test_the_runner_gives_the_brain_its_own_model(monkeypatch, nominal):
    """The path a real run takes (netpen run, sweeps): capture what the runner built."""
    built = {}

    def spy(name, fn):
        def wrapped(*args, **kwargs):
            built[name.removeprefix("build_")] = made = fn(*args, **kwargs)
            return made

        monkeypatch.setattr(runner, name, wrapped)

    spy("build_world", runner.build_world)
    spy("build_brain", runner.build_brain)
    runner.simulate(_with_error(duration_s=1.0))
    assert built["brain"].config.vehicle is not built["world"].vehicle
    np.testing.assert_array_equal(built["brain"].config.vehicle.M, nominal.M)
    np.testing.assert_allclose(built["world"].vehicle.M_A, 1.3 * nominal.M_A)


@pytest.mark.parametrize("factor", [0.5, 0.7, 1.0, 1.3, 2.0])
def test_scaled_damping_sets_the_steady_surge_speed(factor, nominal):
    """D_l u + D_q u^2 = X at steady state: the speed the scaled damping predicts, not the
    file's. Neutral and without restoring so that surge is the only motion."""
    s = netpen.default_scenario().with_changes(**{"world.vehicle_error.damping": factor})
    model = VehicleModel(build_world(s).vehicle).without(restoring=True)
    force_n = 60.0
    d_l, d_q = factor * nominal.D_linear[0], factor * nominal.D_quadratic[0]
    predicted_mps = (-d_l + math.sqrt(d_l**2 + 4.0 * d_q * force_n)) / (2.0 * d_q)
    tau = np.array([force_n, 0, 0, 0, 0, 0])
    _, nu = model.simulate_forced(np.zeros(6), np.zeros(6), tau, duration_s=60.0)
    assert nu[0] == pytest.approx(predicted_mps, rel=1e-4)
    np.testing.assert_allclose(nu[1:], 0.0, atol=1e-12)
    if factor != 1.0:  # and it is not the nominal speed: the error is really in the plant
        nominal_d = (nominal.D_linear[0], nominal.D_quadratic[0])
        nominal_mps = (-nominal_d[0] + math.sqrt(nominal_d[0] ** 2 + 4 * nominal_d[1] * force_n)) / (
            2 * nominal_d[1]
        )
        assert abs(nu[0] - nominal_mps) > 0.01


@pytest.mark.parametrize("added_mass", [0.0, 0.7, 1.3, 3.0])
def test_scaled_added_mass_sets_the_initial_acceleration(added_mass, nominal):
    s = netpen.default_scenario().with_changes(**{"world.vehicle_error.added_mass": added_mass})
    model = VehicleModel(build_world(s).vehicle).without(restoring=True)
    force_n = 40.0
    _, nu_dot = model.derivative(np.zeros(6), np.zeros(6), np.array([force_n, 0, 0, 0, 0, 0]))
    expected = force_n / (nominal.M_RB[0, 0] + added_mass * nominal.M_A[0, 0])
    assert nu_dot[0] == pytest.approx(expected, rel=1e-12)


@pytest.mark.parametrize("w_over_b", [0.95, 0.99, 1.0, 1.01, 1.05])
def test_the_buoyancy_error_sets_the_sinking_acceleration(w_over_b, nominal):
    """At rest and level, heave accelerates at (W - B) / (m + Z_wdot) with B = W / (W/B)."""
    s = netpen.default_scenario().with_changes(**{"world.vehicle_error.weight_over_buoyancy": w_over_b})
    model = VehicleModel(build_world(s).vehicle)
    _, nu_dot = model.derivative(np.zeros(6), np.zeros(6), np.zeros(6))
    file_w_over_b = nominal.weight_n / nominal.buoyancy_n
    buoyancy_n = nominal.weight_n / (file_w_over_b * w_over_b)
    expected = (nominal.weight_n - buoyancy_n) / (nominal.M_RB[2, 2] + nominal.M_A[2, 2])
    assert nu_dot[2] == pytest.approx(expected, rel=1e-9, abs=1e-12)


def test_no_error_is_the_file_bit_for_bit(nominal):
    truth = build_world(netpen.default_scenario()).vehicle
    for name in ("M_RB", "M_A", "D_linear", "D_quadratic"):
        np.testing.assert_array_equal(getattr(truth, name), getattr(nominal, name), err_msg=name)
    assert (truth.weight_n, truth.buoyancy_n) == (nominal.weight_n, nominal.buoyancy_n)


def test_closed_loop_follows_the_net_under_model_error():
    """Added mass +30 %, damping -30 %, 1 % heavier: the thesis's controllers still hold
    the distance (they are robust); the run differs from the nominal one (the error acts)."""
    changes = {"duration_s": 180.0, "metrics.settle_s": 60.0}
    perturbed = runner.simulate(_with_error(**changes))
    nominal = runner.simulate(netpen.default_scenario().with_changes(**changes))
    d_d = perturbed.scenario.guidance.distance_m
    m = perturbed.metrics
    assert math.isfinite(m["crosstrack_true_max_abs_m"])
    assert m["crosstrack_true_max_abs_m"] < 0.25 * d_d  # following, not drifting off or into the net
    assert not m["collided"] and m["min_clearance_m"] > 0.5 * d_d
    assert not np.allclose(perturbed.column("ye_true_m"), nominal.column("ye_true_m"))


def test_the_run_folder_carries_the_brains_own_copy(tmp_path):
    """scenario.toml embeds [brain.definition]: editing the saved [vehicle.definition]
    then changes the truth only."""
    s = _with_error()
    text = s.to_toml(self_contained=True)
    assert "[brain.definition.hydrodynamics]" in text and "[world.vehicle_error]" in text
    edited = text.replace("mass_kg = 90.0", "mass_kg = 99.0", 1)  # the first: [vehicle.definition]
    path = tmp_path / "scenario.toml"
    path.write_text(edited)
    again = load_scenario(path)
    assert again.vehicle.config().mass_kg == 99.0
    assert again.brain_vehicle_config().mass_kg == 90.0
    assert again.world.vehicle_error == s.world.vehicle_error


def test_brain_vehicle_path_is_relative_to_the_scenario_file(tmp_path, monkeypatch):
    (tmp_path / "v").mkdir()
    (tmp_path / "s").mkdir()
    own = (VEHICLE_DIR / "argus-mini.toml").read_text().replace("mass_kg = 90.0", "mass_kg = 80.0")
    (tmp_path / "v" / "estimate.toml").write_text(own)
    (tmp_path / "s" / "mine.toml").write_text('[brain]\nvehicle = "../v/estimate.toml"\n')
    monkeypatch.chdir(tmp_path)
    s = load_scenario(tmp_path / "s" / "mine.toml")
    assert s.brain_vehicle_config().mass_kg == 80.0
    assert build_brain(s).config.vehicle.mass_kg == 80.0
    assert build_world(s).vehicle.mass_kg == 90.0


@pytest.mark.parametrize(
    ("toml", "expected"),
    [
        ('[brain]\nvehicle = "no-such-rov"\n', "brain.vehicle: unknown vehicle"),
        ('[brain]\nvehicle = "bluerov2"\n', "brain.vehicle: 8 thrusters, the world's vehicle has 6"),
        ('[brain.definition]\nname = "x"\n', "brain.definition: not a vehicle description"),
        ("[world.vehicle_error]\ndamping = 0.0\n", "world.vehicle_error.damping"),
        ("[world.vehicle_error]\nweight_over_buoyancy = 1.5\n", "world.vehicle_error.weight_over_buoyancy"),
        ("[world.vehicle_error]\ndrag = 1.2\n", "world.vehicle_error.drag: unknown key"),
    ],
)
def test_bad_brain_or_error_tables_name_the_field(tmp_path, toml, expected):
    path = tmp_path / "bad.toml"
    path.write_text(toml)
    with pytest.raises(ScenarioError, match=expected.replace("(", r"\(")):
        load_scenario(path)


def test_the_robustness_table_takes_the_worst_seed_and_the_nominal_point(tmp_path):
    from netpen.study.campaign import write_row
    from netpen.study.robustness import controller_label, load_robustness, main

    thesis = {"heading": "smc", "depth": "sta", "surge": "sta", "sway": "sta"}
    pid = dict.fromkeys(("heading", "depth", "surge", "sway"), "pid")
    i = 0
    for control, base_m in ((pid, 0.4), (thesis, 0.5)):
        for damping in (0.7, 1.0, 1.3):
            for seed in (1, 2):
                i += 1
                crosstrack_m = base_m * damping + 0.1 * seed  # seed 2 is the worse one
                write_row(tmp_path, {
                    "run_id": f"r{i}", "param.control": control, "param.seed": seed,
                    "param.world.vehicle_error.damping": damping, "status": "ok",
                    "crosstrack_true_max_abs_m": crosstrack_m, "min_clearance_m": 3.0 - crosstrack_m,
                    "collided": False, "laps": 1.0,
                })  # fmt: skip
    t = load_robustness(tmp_path)
    assert t.axes == ["damping"]
    assert controller_label(thesis) == "heading SMC, depth/surge/sway STA"
    assert set(t.controllers) == {"all PID", "heading SMC, depth/surge/sway STA"}
    assert t.nominal("all PID").max_crosstrack_m == pytest.approx(0.4 + 0.2)
    worst, where = t.worst("heading SMC, depth/surge/sway STA")
    assert worst.max_crosstrack_m == pytest.approx(0.5 * 1.3 + 0.2) and where == {"damping": 1.3}
    assert worst.min_clearance_m == pytest.approx(3.0 - 0.5 * 1.3 - 0.2)
    assert t.one_at_a_time("all PID", "damping", 0.7).max_crosstrack_m == pytest.approx(0.28 + 0.2)
    assert main([str(tmp_path)]) == 0
    assert "damping" in (tmp_path / "robustness.md").read_text()
    assert len((tmp_path / "robustness.csv").read_text().splitlines()) == 1 + 2 * 3
