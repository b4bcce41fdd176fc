"""Meshed nets: agreement with the analytic cage, deformation calibration, mesh files."""

import math

import numpy as np
import pytest

from netpen.world.mesh_net import MeshNet, cage_mesh, deformed_cage, mesh_from_file, volume_loss_target
from netpen.world.nets import cage_net

CAGE = cage_net()


@pytest.fixture(scope="module")
def mesh():
    return cage_mesh(CAGE)


@pytest.mark.parametrize("p", [[7.27, 17.55, 6.0], [15.0, 3.0, 2.0], [-10.0, -12.0, 12.0], [0.0, 0.0, 22.0]])
def test_meshed_cage_matches_the_analytic_cage(mesh, p):
    p = np.array(p)
    assert mesh.distance_and_bearing(p)[0] == pytest.approx(CAGE.distance_and_bearing(p)[0], abs=0.03)


def test_mesh_rays_hit_the_mesh(mesh):
    rng = np.random.default_rng(3)
    for _ in range(50):
        o = np.array([*rng.uniform(-15, 15, 2), rng.uniform(1, 14)])
        d = rng.normal(size=3)
        d /= np.linalg.norm(d)
        t = mesh.ray_cast(o, d)
        if math.isfinite(t):
            assert mesh.distance_and_bearing(o + t * d)[0] < 1e-6
            assert t == pytest.approx(CAGE.ray_cast(o, d), abs=0.05)


@pytest.mark.parametrize("speed, loss", [(0.13, 0.20), (0.35, 0.40), (0.6, 0.42)])
def test_deformation_is_calibrated_to_measured_volume_loss(speed, loss):
    assert volume_loss_target(speed) == pytest.approx(loss, abs=0.01)
    assert deformed_cage(CAGE, speed, 90.0).volume_loss == pytest.approx(volume_loss_target(speed), abs=0.005)


def test_upstream_wall_is_pushed_in_more_at_depth():
    m = deformed_cage(CAGE, 0.35, 90.0)  # water flows toward the east: the west wall is upstream
    west, east = math.radians(270.0), math.radians(90.0)
    r = {}
    for z in (1.0, 12.0):
        for name, az in (("west", west), ("east", east)):
            r[name, z] = m.ray_cast(np.array([0.0, 0.0, z]), np.array([math.cos(az), math.sin(az), 0.0]))
    assert r["west", 12.0] < r["west", 1.0] < r["east", 1.0] + 1e-6
    assert r["east", 12.0] == pytest.approx(r["east", 1.0], abs=0.05)  # downstream wall unmoved
    tip = m.ray_cast(np.array([0.3, 0.0, 10.0]), np.array([0.0, 0.0, 1.0]))
    assert tip + 10.0 < 24.0  # the bottom is lifted


def test_sag_between_moorings():
    m = cage_mesh(CAGE, sag_m=1.0)
    mid = math.radians(22.5)
    deep = m.ray_cast(np.array([0.0, 0.0, 14.0]), np.array([math.cos(mid), math.sin(mid), 0.0]))
    plain = CAGE.ray_cast(np.array([0.0, 0.0, 14.0]), np.array([math.cos(mid), math.sin(mid), 0.0]))
    assert plain - deep == pytest.approx(
        1.0 * 14.0 / 15.0, abs=0.1
    )  # the full sag at the foot, none at the collar


def test_net_from_an_obj_file(tmp_path, mesh):
    trimesh = pytest.importorskip("trimesh")
    path = tmp_path / "cage.obj"
    trimesh.Trimesh(mesh.vertices, mesh.faces, process=False).export(path)
    loaded = mesh_from_file(path)
    assert isinstance(loaded, MeshNet)
    p = np.array([7.27, 17.55, 6.0])
    assert loaded.distance_and_bearing(p)[0] == pytest.approx(mesh.distance_and_bearing(p)[0], abs=1e-6)
