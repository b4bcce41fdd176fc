"""A mesh file that cannot be a net: one line naming the file and the fault, at check and at run."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from netpen.world.mesh_net import MESH_EXTENT_BOUNDS_M, MeshFileError, mesh_from_file, read_mesh_file

trimesh = pytest.importorskip("trimesh")

ROOT = Path(__file__).resolve().parents[2]
NETPEN = Path(sys.executable).with_name("netpen")
SMALL_CAGE = ROOT / "examples" / "nets" / "small-cage.obj"


def _random_bytes(path: Path) -> Path:
    path.write_bytes(np.random.default_rng(3).integers(0, 256, 4000, dtype=np.uint8).tobytes())
    return path


BAD_FILES = {
    # name: (write it, what the one line says)
    "random.stl": (_random_bytes, "no triangles: not STL mesh data"),
    "random.ply": (_random_bytes, "not a readable PLY file"),
    "text.obj": (
        lambda p: p.write_text("a net, honestly\nnothing but words\n"),
        "no triangles: not OBJ mesh data",
    ),
    "empty.stl": (lambda p: p.write_bytes(b""), "empty file"),
    "points.obj": (lambda p: p.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\n"), "no triangles"),
    "flat.obj": (lambda p: p.write_text("v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n"), "zero area"),
    "net.dae": (lambda p: p.write_text("<collada/>"), "not an OBJ, STL or PLY file"),
}


def _scenario(tmp_path: Path, mesh: Path, **net) -> Path:
    extra = "".join(f"{k} = {v}\n" for k, v in net.items())
    path = tmp_path / "mesh.toml"
    path.write_text(
        f'name = "mesh"\nduration_s = 120.0\n[net]\nkind = "mesh"\npath = "{mesh}"\n{extra}'
        "[vehicle]\nposition_ned_m = [5.63, 3.25, 4.0]\neuler_deg = [0.0, 0.0, 30.0]\n"
    )
    return path


def _netpen(*args, cwd):
    return subprocess.run(
        [str(NETPEN), *map(str, args)], cwd=cwd, capture_output=True, text=True, timeout=120, env=os.environ
    )


def _assert_one_line(r, mesh: Path, fault: str):
    assert r.returncode == 2, r.stdout + r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert str(mesh) in lines[0] and fault in lines[0], lines[0]
    assert "Traceback" not in r.stdout + r.stderr


@pytest.mark.parametrize("name", sorted(BAD_FILES))
def test_a_bad_file_is_refused_naming_the_fault(tmp_path, name):
    write, fault = BAD_FILES[name]
    path = tmp_path / name
    write(path)
    with pytest.raises(MeshFileError, match=fault) as err:
        read_mesh_file(path)
    assert str(path) in str(err.value) and "\n" not in str(err.value)
    with pytest.raises(MeshFileError):  # the world's loader refuses it the same way
        mesh_from_file(path)


@pytest.mark.parametrize("name", ["random.stl", "text.obj", "empty.stl"])
def test_check_and_run_refuse_a_bad_file_in_one_line(tmp_path, name):
    write, fault = BAD_FILES[name]
    mesh = tmp_path / name
    write(mesh)
    scenario = _scenario(tmp_path, mesh)
    _assert_one_line(_netpen("check", scenario, cwd=tmp_path), mesh, fault)
    r = _netpen("run", scenario, "--out", tmp_path / "out", cwd=tmp_path)
    _assert_one_line(r, mesh, fault)
    assert not (tmp_path / "out").exists()  # refused before anything was written


def test_a_mesh_in_millimetres_is_refused_with_the_scale_to_use(tmp_path):
    cage = trimesh.load(SMALL_CAGE, force="mesh")
    mm = tmp_path / "cage-mm.stl"
    trimesh.Trimesh(cage.vertices * 1000.0, cage.faces).export(mm)  # a CAD export in millimetres
    with pytest.raises(MeshFileError, match=r"1\.91e\+04 m across .*millimetres\? net\.scale = 0\.001"):
        read_mesh_file(mm, z_up=True)
    assert read_mesh_file(mm, scale=1e-3, z_up=True).warnings == ()  # the scale it names fixes it
    with pytest.raises(MeshFileError, match=r"kilometres\? net\.scale = 1\b"):
        read_mesh_file(SMALL_CAGE, scale=1e-3, z_up=True)
    lo, hi = MESH_EXTENT_BOUNDS_M
    assert lo <= float(read_mesh_file(SMALL_CAGE, z_up=True).extent_m.max()) <= hi
    r = _netpen("check", _scenario(tmp_path, mm, z_up="true"), cwd=tmp_path)
    _assert_one_line(r, mm, "net.scale = 0.001")


def test_the_example_cage_is_clean_and_open(tmp_path):
    read = read_mesh_file(SMALL_CAGE, z_up=True)
    assert read.warnings == () and not read.closed
    assert read.vertices[:, 2].min() == pytest.approx(0.0) and read.vertices[:, 2].max() == pytest.approx(
        12.0
    )
    r = _netpen("check", _scenario(tmp_path, SMALL_CAGE, z_up="true"), cwd=tmp_path)
    assert r.returncode == 0 and "warning" not in r.stderr, r.stderr


def test_doubtful_meshes_are_warnings_not_errors(tmp_path):
    upside_down = read_mesh_file(SMALL_CAGE)  # a z-up file read as NED: above the surface
    assert len(upside_down.warnings) == 1 and "net.z_up = true" in upside_down.warnings[0]
    box = tmp_path / "box.stl"
    trimesh.creation.box((20.0, 20.0, 10.0)).export(box)  # a solid, not a net
    closed = read_mesh_file(box, offset_ned_m=(0.0, 0.0, 6.0))
    assert closed.closed and any("closed" in w for w in closed.warnings)
    torn = tmp_path / "torn.obj"
    cage = trimesh.load(SMALL_CAGE, force="mesh")
    deep = np.flatnonzero(cage.triangles_center[:, 2] < -4.0)  # z-up: below 4 m
    trimesh.Trimesh(cage.vertices, np.delete(cage.faces, deep[:3], axis=0)).export(torn)
    gaps = read_mesh_file(torn, z_up=True)
    assert len(gaps.warnings) == 1 and "gaps in the net" in gaps.warnings[0]
    r = _netpen("check", _scenario(tmp_path, torn, z_up="true"), cwd=tmp_path)
    assert r.returncode == 0 and "ok with 1 warning" in r.stdout, r.stdout + r.stderr
    assert "gaps in the net" in r.stderr
