"""Bad input: one line naming the field, exit code 2, never a traceback."""

from pathlib import Path

import pytest
from typer.testing import CliRunner

import netpen
from netpen.cli import app

from .conftest import EXAMPLES

runner = CliRunner()

BAD = {
    "malformed": ('name = "x"\n[current\nspeed_mps = 0.2\n', "invalid TOML"),
    "unknown key": ("[current]\nspeed_mps = 0.2\nsped_mps = 0.1\n", "current.sped_mps: unknown key"),
    "string for a number": ('[guidance]\nspeed_mps = "fast"\n', "guidance.speed_mps"),
    "negative speed": ("[current]\nspeed_mps = -0.3\n", "current.speed_mps"),
    "nan": ("[dvl]\nrate_hz = nan\n", "dvl.rate_hz: must be a finite number"),
    "inf in a list": ("[vehicle]\nposition_ned_m = [0.0, inf, 6.0]\n", "vehicle.position_ned_m[1]"),
    "wrong net key": ('[net]\nkind = "wall"\nmoorings = 8\n', "net.moorings: unknown key"),
    "unknown net kind": ('[net]\nkind = "pond"\n', "net.kind"),
    "bad rate ratio": ("[sim]\ncontrol_hz = 7.0\n", "sim.control_hz"),
    "sensor faster than physics": (
        "[dvl]\nrate_hz = 2e7\n",
        "dvl.rate_hz: 2e+07 Hz is faster than sim.physics_hz = 100 Hz",
    ),
    "physics absurdly fast": ("[sim]\nphysics_hz = 1e9\n", "sim.physics_hz"),
    "engine cannot run mission timing": (
        '[sim]\nengine = "compiled"\n[mission]\nplan = "predict"\n',
        "sim.engine: 'compiled' cannot run this scenario: mission.plan",
    ),
    "engine cannot run the operator": (
        '[sim]\nengine = "compiled"\n[[operator]]\nt_s = 5.0\ncommand = "hold"\n',
        "sim.engine: 'compiled' cannot run this scenario: operator",
    ),
    "not a vehicle": ('[vehicle.definition]\nname = "x"\n', "vehicle.definition: not a vehicle description"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_scenario_gives_one_line_and_exit_2(tmp_path, case):
    text, expected = BAD[case]
    path = tmp_path / "bad.toml"
    path.write_text(text)
    for command in (["check", str(path)], ["run", str(path), "--out", str(tmp_path / "out")]):
        result = runner.invoke(app, command)
        assert result.exit_code == 2, result.output
        lines = [ln for ln in result.stderr.splitlines() if ln.strip()]
        assert len(lines) == 1, result.stderr
        assert expected in lines[0]
        assert "Traceback" not in result.output
    with pytest.raises(netpen.ScenarioError, match=expected.split(":")[0].replace("[", r"\[")):
        netpen.load_scenario(path)


def test_missing_file(tmp_path):
    missing = tmp_path / "nope.toml"
    result = runner.invoke(app, ["check", str(missing)])
    assert result.exit_code == 2
    assert result.stderr.strip().splitlines() == [f"error: {missing}: file not found"]
    with pytest.raises(netpen.ScenarioError, match="file not found"):
        netpen.load_scenario(missing)


@pytest.mark.parametrize("example", sorted(p.name for p in EXAMPLES.glob("*.toml")))
def test_examples_are_valid(example):
    result = runner.invoke(app, ["check", str(EXAMPLES / example)])
    assert result.exit_code == 0, result.output


def test_default_example_is_the_builtin_default():
    assert netpen.load_scenario(EXAMPLES / "default-cage.toml") == netpen.default_scenario()


def test_run_writes_every_output(tmp_path):
    short = tmp_path / "short.toml"
    short.write_text(
        Path(EXAMPLES / "wall.toml").read_text().replace("duration_s = 180.0", "duration_s = 15.0")
    )
    out = tmp_path / "out"
    result = runner.invoke(app, ["run", str(short), "--out", str(out)])
    assert result.exit_code == 0, result.output
    expected = {"log.parquet", "metrics.json", "scenario.toml"} | {
        f"{n}.png" for n in ("crosstrack", "heading", "speed", "thrusters", "track_ne", "track_3d")
    }
    assert expected <= {p.name for p in out.iterdir()}
    assert "Real-time factor" in result.output
    assert "NOT SCORED: too short to score: ran 15 s" in result.output


def test_inspection_example_is_the_builtin_inspection():
    from netpen.scenario import default_inspection_scenario

    assert netpen.load_scenario(EXAMPLES / "inspection.toml") == default_inspection_scenario()


def test_gain_of_another_law_is_rejected(tmp_path):
    path = tmp_path / "g.toml"
    path.write_text('[control]\nheading = "smc"\n[control.gains.heading]\nkp = 3.0\n')
    with pytest.raises(netpen.ScenarioError, match=r"control\.gains\.heading\.kp: not a gain of 'smc'"):
        netpen.load_scenario(path)


def test_engine_mismatch_is_one_line_from_inspect_and_sweep(tmp_path):
    mission = tmp_path / "mission.toml"
    mission.write_text('task = "inspection"\n[sim]\nengine = "compiled"\n[mission]\nplan = "fastest"\n')
    result = runner.invoke(app, ["inspect", str(mission), "--out", str(tmp_path / "o")])
    assert result.exit_code == 2
    assert result.stderr.strip().splitlines() == [
        "error: mission.toml: sim.engine: 'compiled' cannot run this scenario: mission.plan: mission "
        'timing needs the python engine (or plan "fixed": on the default inspection the same mission) '
        "(use 'python')"
    ]
    campaign = tmp_path / "c.toml"
    campaign.write_text(
        'base = "inspection"\nseeds = [1]\n[set]\n"sim.engine" = "compiled"\n"mission.plan" = "predict"\n'
    )
    result = runner.invoke(app, ["sweep", str(campaign), "--out", str(tmp_path / "s")])
    assert result.exit_code == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1
    assert "sim.engine: 'compiled' cannot run this scenario: mission.plan" in lines[0]


def test_run_engine_option_mismatch_is_one_line(tmp_path):
    path = tmp_path / "faulty.toml"
    path.write_text('duration_s = 20.0\n[[operator]]\nt_s = 5.0\ncommand = "hold"\n')
    result = runner.invoke(app, ["run", str(path), "--engine", "compiled", "--out", str(tmp_path / "o")])
    assert result.exit_code == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert "operator: operator commands need the python engine" in lines[0]


@pytest.mark.parametrize(
    ("text", "warning"),
    [
        ("[dvl]\nmax_range_m = 2.0\n", "dvl.max_range_m: 2 m is shorter than the beams' slant range"),
        ("duration_s = 30.0\n", "duration_s: 30 s is not longer than metrics.settle_s = 60 s"),
    ],
)
def test_check_warns_about_what_it_can_foresee(tmp_path, text, warning):
    path = tmp_path / "s.toml"
    path.write_text(text)
    result = runner.invoke(app, ["check", str(path)])
    assert result.exit_code == 0
    assert warning in result.stderr
    assert "ok with 1 warning(s)" in result.stdout


def test_check_of_a_sound_scenario_warns_nothing():
    result = runner.invoke(app, ["check", str(EXAMPLES / "default-cage.toml")])
    assert result.exit_code == 0 and result.stderr == ""
