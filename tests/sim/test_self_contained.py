"""A run folder reproduces its run from anywhere; paths are relative to the scenario file."""

import os
import shutil
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

import netpen
from netpen.cli import app
from netpen.vehicle_config import VEHICLE_DIR

runner = CliRunner()


@pytest.fixture
def project(tmp_path):
    """A user's own folder: a vehicle file, a mesh net and a scenario naming both relatively."""
    trimesh = pytest.importorskip("trimesh")
    from netpen.world.mesh_net import cage_mesh
    from netpen.world.nets import cage_net

    root = tmp_path / "project"
    (root / "vehicles").mkdir(parents=True)
    (root / "nets").mkdir()
    (root / "scenarios").mkdir()
    vehicle = (VEHICLE_DIR / "argus-mini.toml").read_text().replace("mass_kg = 90.0", "mass_kg = 95.0")
    (root / "vehicles" / "heavier.toml").write_text(vehicle)
    mesh = cage_mesh(cage_net(circumference_m=60.0), n_az=72, n_wall=6, n_bottom=3)
    trimesh.Trimesh(mesh.vertices, mesh.faces).export(root / "nets" / "cage.obj")
    (root / "scenarios" / "mine.toml").write_text(
        'name = "mine"\nduration_s = 25.0\n'
        '[vehicle]\npreset = "../vehicles/heavier.toml"\nposition_ned_m = [0.0, 6.0, 4.0]\n'
        "euler_deg = [0.0, 0.0, 90.0]\n"
        '[net]\nkind = "mesh"\npath = "../nets/cage.obj"\n'
        "[guidance]\ndepth_m = 4.0\n"
    )
    return root


def test_paths_resolve_against_the_scenario_file(project, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # not the scenario's folder
    s = netpen.load_scenario(project / "scenarios" / "mine.toml")
    assert Path(s.net.path) == (project / "nets" / "cage.obj").resolve()
    assert s.vehicle.config().mass_kg == 95.0


def test_run_folder_reproduces_the_run_from_another_folder(project, tmp_path, monkeypatch):
    monkeypatch.chdir(project)
    first = runner.invoke(app, ["run", "scenarios/mine.toml", "--out", "out", "--no-figures"])
    assert first.exit_code == 0, first.output
    saved = (project / "out" / "scenario.toml").read_text()
    assert "[vehicle.definition.rigid_body]" in saved and "sha256 =" in saved
    # the project's own files are gone: the folder alone must carry the vehicle
    shutil.move(project / "vehicles", tmp_path / "vehicles-moved")
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    again = runner.invoke(
        app, ["run", str(project / "out" / "scenario.toml"), "--out", "again", "--no-figures"]
    )
    assert again.exit_code == 0, again.output
    a, b = netpen.read_log(project / "out"), netpen.read_log(elsewhere / "again")
    assert a.column_names == b.column_names and a.num_rows == b.num_rows > 0
    for name in a.column_names:
        x, y = a.column(name).to_numpy(zero_copy_only=False), b.column(name).to_numpy(zero_copy_only=False)
        if x.dtype.kind == "f":
            np.testing.assert_array_equal(x, y, err_msg=name)
        else:
            assert list(x) == list(y), name


def test_a_changed_mesh_is_refused(project, tmp_path, monkeypatch):
    monkeypatch.chdir(project)
    assert runner.invoke(app, ["run", "scenarios/mine.toml", "--out", "out", "--no-figures"]).exit_code == 0
    with open(project / "nets" / "cage.obj", "a") as fh:
        fh.write("# edited\n")
    result = runner.invoke(app, ["check", "out/scenario.toml"])
    assert result.exit_code == 2
    assert "net.sha256:" in result.stderr and "not the mesh this scenario was written with" in result.stderr


def test_simulate_into_a_used_folder_removes_the_previous_run(tmp_path):
    out = tmp_path / "o"
    netpen.simulate(netpen.default_scenario().with_changes(duration_s=10.0), out, figures=True)
    assert (out / "crosstrack.png").is_file()
    (out / "notes.txt").write_text("mine")  # not netpen's: kept
    netpen.simulate(netpen.default_scenario().with_changes(duration_s=10.0), out, figures=False)
    assert not list(out.glob("*.png")) and not (out / "report.html").exists()
    assert (out / "notes.txt").read_text() == "mine" and (out / "log.parquet").is_file()
    assert os.path.getsize(out / "metrics.json") > 0
