"""Nets as triangle meshes: a cage deformed by the current, or a mesh file.

A :class:`MeshNet` speaks the same interface as :class:`netpen.world.nets.Net`
(ray casting for the DVL and the camera, closest points for ground truth), with
compiled brute-force kernels (a few thousand triangles).

**Current-induced deformation** (``deformed_cage``). Full-scale cages lose volume
in a current: about 20 % at 0.13 m/s and 40 % at 0.35 m/s (Lader et al. 2008),
about 40 % above 0.5 m/s (Klebert et al.). The model pushes the upstream wall
inward and lifts the bottom:

    r(phi, z) = r0(phi) (1 - A g(phi) f(z)),  g = max(0, cos(phi - phi_up)),  f = sqrt(z / wall_depth)
    bottom tip raised by A (bottom_depth - wall_depth), the cone following the wall's foot

with phi_up the azimuth the current comes from. One amplitude A(U) is solved so
that the enclosed volume loss equals the calibration curve
loss(U) = 0.42 (1 - exp(-(U / 0.172)^1.56)), a saturating fit through the three
measured points (0.13 m/s: 20 %, 0.35 m/s: 40 %, > 0.5 m/s: ~40-42 %).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from scipy.optimize import brentq

from netpen.world.net_kernels import MESH_RANGE_M, NetKernel, closest_on_mesh, mesh_ray, no_outline
from netpen.world.nets import Net, Outline, _line_outline

LOSS_MAX = 0.42
LOSS_U0_MPS = 0.172
LOSS_EXPONENT = 1.56


def volume_loss_target(current_mps: float) -> float:
    """Calibrated volume loss of a cage in a current: 0.42 (1 - exp(-(U / 0.172)^1.56)).

    Parameters
    ----------
    current_mps : float
        Current speed U, m/s (negative counts as 0).

    Returns
    -------
    float
        Lost fraction of the still-water volume, in [0, 0.42).
    """
    return LOSS_MAX * (1.0 - math.exp(-((max(current_mps, 0.0) / LOSS_U0_MPS) ** LOSS_EXPONENT)))


@dataclass(frozen=True)
class MeshNet:
    """A net surface as triangles in {n} (z down), with the interface of :class:`Net`.

    Parameters
    ----------
    kind : str
        "cage" (a deformed analytic cage) or "mesh" (from a file).
    vertices : numpy.ndarray, shape (n, 3)
        Vertices in {n}, m.
    faces : numpy.ndarray of int, shape (m, 3)
        Vertex indices of each triangle.
    center_ne : numpy.ndarray, shape (2,), or None
        Where laps and coverage azimuths are measured from (north, east), m.
    wall_depth_m : float
        Bound of the side wall for plots and coverage, m.
    outline : Outline
        The net's horizontal section at the surface (plots).
    bottom : str, optional
        "cone" for a cage, None otherwise.
    volume_loss : float
        Fraction of the still-water volume lost to the current's deformation.
    """

    kind: str
    vertices: np.ndarray  # (n, 3)
    faces: np.ndarray  # (m, 3) int
    center_ne: np.ndarray | None
    wall_depth_m: float
    outline: Outline  # the net's horizontal section at the surface (plots)
    bottom: str | None = None
    volume_loss: float = 0.0

    def __post_init__(self):
        v = np.ascontiguousarray(self.vertices, float)
        f = np.asarray(self.faces, np.int64)
        object.__setattr__(self, "_v0", np.ascontiguousarray(v[f[:, 0]]))
        object.__setattr__(self, "_e1", np.ascontiguousarray(v[f[:, 1]] - v[f[:, 0]]))
        object.__setattr__(self, "_e2", np.ascontiguousarray(v[f[:, 2]] - v[f[:, 0]]))
        centres = v[f].mean(axis=1)
        radii = np.max(np.linalg.norm(v[f] - centres[:, None, :], axis=2), axis=1)
        object.__setattr__(self, "_centres", np.ascontiguousarray(centres))
        object.__setattr__(self, "_radii", np.ascontiguousarray(radii))

    def ray_cast(self, origin_n: np.ndarray, direction_n: np.ndarray, t_max: float = MESH_RANGE_M) -> float:
        """Range along a unit ray to the first triangle hit (brute force over the mesh).

        Parameters
        ----------
        origin_n : numpy.ndarray, shape (3,)
            Ray origin in {n}, m.
        direction_n : numpy.ndarray, shape (3,)
            Unit ray direction in {n}.
        t_max : float
            Longest range searched, m.

        Returns
        -------
        float
            Range, m; inf if nothing is hit within ``t_max``, the origin is above the surface or
            the ray leaves the water before it meets the net.
        """
        o = np.ascontiguousarray(origin_n, dtype=float)
        d = np.ascontiguousarray(direction_n, dtype=float)
        return mesh_ray(o, d, self._v0, self._e1, self._e2, t_max)

    @cached_property
    def kernel(self) -> NetKernel:
        """The mesh as compiled code reads it (:class:`~netpen.world.net_kernels.NetKernel`)."""
        outline = no_outline()
        return NetKernel(
            True, np.zeros(5), np.zeros(0), outline[:6], outline,
            self._v0, self._e1, self._e2, self._centres, self._radii, outline,
        )  # fmt: skip

    def closest_point(self, p_n: np.ndarray) -> np.ndarray:
        """Nearest point of the mesh to a point.

        Parameters
        ----------
        p_n : numpy.ndarray, shape (3,)
            Point in {n}, m.

        Returns
        -------
        numpy.ndarray, shape (3,)
            Nearest mesh point in {n}, m.
        """
        return closest_on_mesh(
            np.asarray(p_n, float), self._v0, self._e1, self._e2, self._centres, self._radii
        )

    def distance_and_bearing(self, p_n: np.ndarray) -> tuple[float, float]:
        """Ground truth (d*, psi*): distance to the mesh and the direction of its nearest point.

        Parameters
        ----------
        p_n : numpy.ndarray, shape (3,)
            Point in {n}, m.

        Returns
        -------
        distance_m : float
            d*, m.
        bearing_rad : float
            psi*, yaw angle of the horizontal direction toward the nearest point, rad.
        """
        q = self.closest_point(p_n)
        v = q - np.asarray(p_n, float)
        return float(np.linalg.norm(v)), math.atan2(v[1], v[0])

    def _radius_at(self, azimuth_rad: float) -> float:
        c = self.center_ne
        z = 0.5 * min(self.wall_depth_m, 10.0)
        return self.ray_cast(
            np.array([c[0], c[1], z]), np.array([math.cos(azimuth_rad), math.sin(azimuth_rad), 0.0])
        )

    def enclosed_volume_m3(self) -> float:
        """Volume enclosed by the mesh and the water surface.

        By the divergence theorem over the faces; closing the top at z = 0 with the surface ring
        adds nothing.

        Returns
        -------
        float
            Volume, m^3.
        """
        v = self.vertices[self.faces]
        return float(abs(np.einsum("ij,ij->i", v[:, 0], np.cross(v[:, 1], v[:, 2])).sum()) / 6.0)


def _ring(net: Net, n_az: int) -> np.ndarray:
    c = net.center_ne
    az = np.linspace(0.0, 2 * math.pi, n_az, endpoint=False)
    r = np.array([net._radius_at(a) for a in az])
    return az, r, c


def cage_mesh(
    net: Net,
    n_az: int = 180,
    n_wall: int = 16,
    n_bottom: int = 6,
    amplitude: float = 0.0,
    upstream_azimuth_rad: float = 0.0,
    sag_m: float = 0.0,
    moorings: int = 8,
) -> MeshNet:
    """Triangulate an analytic cage (side wall and cone), optionally deformed by a current.

    The wall radius is r0(phi) (1 - A g(phi) sqrt(z / H)) with g = max(0, cos(phi - phi_up)) (never
    below 0.1 r0) and the cone tip is raised by min(A, 0.9) (D - H); optionally the wall sags
    inward by up to ``sag_m`` midway between mooring points.

    Parameters
    ----------
    net : Net
        An analytic cage (:func:`cage_net`) with a centre.
    n_az : int
        Vertices per ring (azimuth resolution).
    n_wall : int
        Rings of quads down the side wall.
    n_bottom : int
        Rings of quads down the cone.
    amplitude : float
        Deformation amplitude A, dimensionless (0 = undeformed).
    upstream_azimuth_rad : float
        Azimuth phi_up (from the centre, compass, rad) of the wall the current comes from.
    sag_m : float
        Inward sag of the wall midway between mooring points, m.
    moorings : int
        Number of mooring points (where the sag is zero).

    Returns
    -------
    MeshNet
        Kind "cage", with a cone bottom.
    """
    az, r0, c = _ring(net, n_az)
    if sag_m > 0:
        frac = (az / (2 * math.pi / moorings)) % 1.0  # 0 at a mooring point, 0.5 midway
        r0 = r0 - sag_m * np.sin(math.pi * frac) ** 2
    H, D = net.wall_depth_m, net.bottom_depth_m
    g = np.maximum(0.0, np.cos(az - upstream_azimuth_rad))
    zs = np.linspace(0.0, H, n_wall + 1)
    rings = []
    for z in zs:
        r = r0 * np.maximum(0.1, 1.0 - amplitude * g * math.sqrt(z / H))  # never through the centre
        if sag_m > 0:  # the sag is zero at the collar and full at the foot of the wall
            r = r + sag_m * np.sin(math.pi * frac) ** 2 * (1.0 - z / H)
        rings.append(np.column_stack([c[0] + r * np.cos(az), c[1] + r * np.sin(az), np.full(n_az, z)]))
    tip_z = D - min(amplitude, 0.9) * (D - H)
    foot = rings[-1]
    for k in range(1, n_bottom):
        s = 1.0 - k / n_bottom
        ring = np.column_stack(
            [
                c[0] + s * (foot[:, 0] - c[0]),
                c[1] + s * (foot[:, 1] - c[1]),
                np.full(n_az, tip_z - s * (tip_z - H)),
            ]
        )
        rings.append(ring)
    vertices = np.vstack(rings + [np.array([[c[0], c[1], tip_z]])])
    faces = []
    n_rings = len(rings)
    for k in range(n_rings - 1):
        for j in range(n_az):
            a, b = k * n_az + j, k * n_az + (j + 1) % n_az
            faces += [[a, b, a + n_az], [b, b + n_az, a + n_az]]
    tip = len(vertices) - 1
    last = (n_rings - 1) * n_az
    for j in range(n_az):
        faces.append([last + j, last + (j + 1) % n_az, tip])
    return MeshNet("cage", vertices, np.array(faces), c, H, _line_outline(vertices[:n_az, :2], True), "cone")


def deformed_cage(net: Net, current_mps: float, toward_deg: float, **mesh_kw) -> MeshNet:  # noqa: D401
    """The cage pushed in by a current: amplitude A solved for the calibrated volume loss.

    Parameters
    ----------
    net : Net
        An analytic cage (:func:`cage_net`).
    current_mps : float
        Current speed, m/s.
    toward_deg : float
        Compass direction the current flows toward, degrees.
    **mesh_kw
        Further arguments of :func:`cage_mesh` (resolution, sag).

    Returns
    -------
    MeshNet
        The deformed cage, with the volume loss reached in ``volume_loss``.
    """
    upstream = math.radians(toward_deg) + math.pi  # the wall the current comes from
    still = cage_mesh(net, **mesh_kw).enclosed_volume_m3()
    target = volume_loss_target(current_mps)
    if target <= 1e-6:
        return cage_mesh(net, **mesh_kw)

    def loss(a: float) -> float:
        return (
            1.0
            - cage_mesh(net, amplitude=a, upstream_azimuth_rad=upstream, **mesh_kw).enclosed_volume_m3()
            / still
        )

    amplitude = brentq(lambda a: loss(a) - target, 0.0, 1.5, xtol=1e-4)
    mesh = cage_mesh(net, amplitude=amplitude, upstream_azimuth_rad=upstream, **mesh_kw)
    return MeshNet(
        mesh.kind,
        mesh.vertices,
        mesh.faces,
        mesh.center_ne,
        mesh.wall_depth_m,
        mesh.outline,
        mesh.bottom,
        volume_loss=loss(amplitude),
    )


# A mesh file's plausible size: the largest side of its bounding box, after net.scale, m. A net pen
# is metres to about a hundred metres across (a 40-200 m circumference cage is 13-64 m wide and
# 10-50 m deep; the largest offshore pens about 110 m); a test-basin net is a few metres. Outside
# these bounds the file is almost surely in other units: a CAD export in millimetres puts a 10 m
# net at 10,000, one in kilometres at 0.01.
MESH_EXTENT_BOUNDS_M = (1.0, 1000.0)
MESH_SUFFIXES = (".obj", ".stl", ".ply")
# edges of one face only, deeper than this below the net's top: gaps in the wall the DVL sees through
GAP_DEPTH_M = 0.5


class MeshFileError(ValueError):
    """A mesh file that cannot be a net; the message is one line naming the file and the fault."""


@dataclass(frozen=True)
class MeshFile:
    """A mesh file read and checked (:func:`read_mesh_file`).

    Attributes
    ----------
    vertices : numpy.ndarray, shape (n, 3)
        Vertices in {n}: scaled, z down (flipped when the file is z-up), offset, m.
    faces : numpy.ndarray of int, shape (m, 3)
        Vertex indices of each triangle (polygons are split into triangles).
    extent_m : numpy.ndarray, shape (3,)
        Size of the bounding box along x, y, z, m.
    closed : bool
        Every edge is shared by two triangles (a solid, not an open net).
    warnings : tuple of str
        What makes the file doubtful as a net without making it unusable, one line each.
    """

    vertices: np.ndarray
    faces: np.ndarray
    extent_m: np.ndarray
    closed: bool
    warnings: tuple[str, ...]


def read_mesh_file(path, scale: float = 1.0, z_up: bool = False, offset_ned_m=(0.0, 0.0, 0.0)) -> MeshFile:
    """Read an OBJ/STL/PLY file as a net and check it (needs the ``mesh`` extra: trimesh).

    Errors (:class:`MeshFileError`): an unknown suffix, an empty or unreadable file, no
    triangles (random bytes or text read as a mesh give none), non-finite coordinates, face
    indices outside the vertices, only degenerate triangles, or a size outside
    :data:`MESH_EXTENT_BOUNDS_M` (another unit than metres: ``net.scale`` fixes it).
    Warnings: a closed mesh (a solid: a net pen is open at its top), gaps in the wall (edges of
    one triangle below the top), a net that lies above the surface (a z-up file read as NED).

    Parameters
    ----------
    path : str or pathlib.Path
        The mesh file.
    scale : float
        Factor from the file's units to metres.
    z_up : bool
        The file is z-up (z is flipped) rather than NED.
    offset_ned_m : array_like, shape (3,)
        Added to the (scaled) vertices in {n}, m.

    Returns
    -------
    MeshFile
        The triangles (scaled, z down, offset) and the warnings.

    Raises
    ------
    MeshFileError
        The file cannot be a net (one line: the file and the fault).
    netpen._extras.MissingExtraError
        trimesh is not installed.
    """
    from pathlib import Path

    from netpen._extras import require

    p = Path(path)
    suffix = p.suffix.lower()
    if suffix not in MESH_SUFFIXES:
        raise MeshFileError(f"{p}: not an OBJ, STL or PLY file (suffix {p.suffix or 'none'!r})")
    try:
        size = p.stat().st_size
    except OSError as exc:
        raise MeshFileError(f"{p}: cannot be read ({exc.strerror})") from None
    if size == 0:
        raise MeshFileError(f"{p}: empty file")
    trimesh = require("trimesh", "a net from a mesh file (net.kind = 'mesh')", "mesh")
    kind = suffix[1:].upper()
    try:
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # trimesh warns about what the checks below report
            m = trimesh.load(p, force="mesh")
    except Exception as exc:  # trimesh raises what its parsers raise: any of it means unreadable
        detail = str(exc).strip().splitlines()[0][:120] if str(exc).strip() else type(exc).__name__
        raise MeshFileError(f"{p}: not a readable {kind} file ({detail})") from None
    faces = np.asarray(getattr(m, "faces", np.zeros((0, 3))), dtype=np.int64)
    v = np.asarray(getattr(m, "vertices", np.zeros((0, 3))), dtype=float)
    if faces.ndim != 2 or faces.shape[0] == 0:
        raise MeshFileError(f"{p}: no triangles: not {kind} mesh data (text, random bytes or only points?)")
    if faces.shape[1] != 3:
        raise MeshFileError(f"{p}: faces of {faces.shape[1]} vertices, not triangles")
    if not np.all(np.isfinite(v)):
        raise MeshFileError(f"{p}: coordinates that are not finite numbers (NaN or inf)")
    if faces.min() < 0 or faces.max() >= len(v):
        raise MeshFileError(f"{p}: faces that index vertices it does not have")
    v = v * scale
    if z_up:
        v[:, 2] = -v[:, 2]
    v = v + np.asarray(offset_ned_m, float)
    tri = v[faces]
    area2 = np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    if not np.any(area2 > 0.0):
        raise MeshFileError(f"{p}: every triangle is degenerate (zero area)")
    extent = v.max(axis=0) - v.min(axis=0)
    largest = float(extent.max())
    lo, hi = MESH_EXTENT_BOUNDS_M
    if not lo <= largest <= hi:
        hint = (
            f"millimetres? net.scale = {scale / 1000:g}"
            if largest > hi
            else f"kilometres? net.scale = {scale * 1000:g}"
        )
        raise MeshFileError(
            f"{p}: {largest:.4g} m across (net.scale {scale:g}); a net is {lo:g} to {hi:g} m: "
            f"in other units ({hint})"
        )
    # boundary edges: used by one triangle only
    edges = np.sort(faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    unique, counts = np.unique(edges, axis=0, return_counts=True)
    boundary = unique[counts == 1]
    closed = boundary.shape[0] == 0
    warns = []
    upside_down = float(v[:, 2].max()) <= 0.0
    if upside_down:
        warns.append(f"{p}: the whole net lies above the surface (down <= 0): a z-up file? net.z_up = true")
    if closed:
        warns.append(f"{p}: the mesh is closed (a solid?); a net pen is open at its top: every face is net")
    elif not upside_down:  # upside down, the top would be the bottom: no gaps to tell
        top = float(v[:, 2].min())
        gaps = int(np.count_nonzero(np.all(v[boundary, 2] > top + GAP_DEPTH_M, axis=1)))
        if gaps:
            warns.append(
                f"{p}: {gaps} open edge(s) more than {GAP_DEPTH_M:g} m below the top: gaps in the net "
                "the DVL sees through"
            )
    return MeshFile(v, faces, extent, closed, tuple(warns))


def mesh_from_file(path, scale: float = 1.0, offset_ned_m=(0.0, 0.0, 0.0), z_up: bool = False) -> MeshNet:
    """A net from an OBJ/STL/PLY file (needs the ``mesh`` extra: trimesh).

    Parameters
    ----------
    path : str or pathlib.Path
        The mesh file; coordinates in metres.
    scale : float
        Factor applied to the coordinates.
    offset_ned_m : array_like, shape (3,)
        Added to the (scaled) vertices in {n}, m.
    z_up : bool
        The file is z-up (z is flipped) rather than NED.

    Returns
    -------
    MeshNet
        Kind "mesh"; centre the mean horizontal vertex position, outline from the vertices within
        0.5 m of the shallowest one, wall depth the deepest vertex.

    Raises
    ------
    MeshFileError
        The file cannot be a net (:func:`read_mesh_file`).
    netpen._extras.MissingExtraError
        trimesh is not installed.
    """
    read = read_mesh_file(path, scale, z_up, offset_ned_m)
    v = read.vertices
    c = v[:, :2].mean(axis=0)
    top = v[v[:, 2] <= v[:, 2].min() + 0.5, :2]
    ang = np.arctan2(top[:, 1] - c[1], top[:, 0] - c[0])
    outline = _line_outline(top[np.argsort(ang)], True)
    return MeshNet("mesh", v, read.faces, c, float(v[:, 2].max()), outline)
