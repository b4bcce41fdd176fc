"""Net geometry (SPEC §4): ray casting for the DVL, closest points for ground truth.

A net is a *side wall* (a horizontal outline of straight and circular-arc
segments, extruded vertically from the surface z = 0 down to ``wall_depth_m``)
plus an optional bottom (a flat floor or a cone). Everything is in {n}.

- ``ray_cast(origin_n, direction_n)``: range along a unit ray to the first
  surface below the water line, or ``inf`` (no target / beam leaves the water).
- ``closest_point(p_n)``: nearest point of *the net* (side wall and net
  bottom). A basin's concrete floor reflects DVL beams but is not net, so it
  is left out of d* (the quantity the follower regulates).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from netpen.world.net_kernels import (
    NetKernel,
    cone_closest,
    cone_rim_radii,
    net_closest_point,
    net_ray,
    no_mesh,
    outline_closest,
    outline_ray,
)


@dataclass(frozen=True)
class Outline:
    """Horizontal outline of a net's side wall: straight segments and minor circular arcs, in {n}.

    An arc runs between ``starts[i]`` and ``ends[i]`` on the circle of centre ``centers[i]`` and
    radius ``radii[i]``; it is the minor arc on the side of its chord away from the centre.
    ``radii[i] = inf`` marks a straight segment.

    Parameters
    ----------
    starts, ends : numpy.ndarray, shape (k, 2)
        Segment ends (north, east), m.
    centers : numpy.ndarray, shape (k, 2)
        Arc centres (north, east), m (ignored for straight segments).
    radii : numpy.ndarray, shape (k,)
        Arc radii, m; inf for a straight segment.
    closed : bool
        Whether the last segment ends where the first starts.
    """

    starts: np.ndarray
    ends: np.ndarray
    centers: np.ndarray
    radii: np.ndarray
    closed: bool

    def __post_init__(self):
        # Derived once, as the flat contiguous arrays of the compiled kernels (net_kernels.py):
        # the hot path (4 rays per ping, 1 closest point per tick) reuses them.
        is_arc = np.isfinite(self.radii)
        mid = 0.5 * (self.starts + self.ends)
        n_out = mid - self.centers
        n_out[is_arc] /= np.linalg.norm(n_out[is_arc], axis=1, keepdims=True)

        def flat(a):
            return np.ascontiguousarray(a, dtype=float)

        arrays = (
            flat(self.starts[~is_arc]).reshape(-1, 2),  # line_A
            flat(self.ends[~is_arc] - self.starts[~is_arc]).reshape(-1, 2),  # line_e
            flat(self.centers[is_arc]).reshape(-1, 2),  # arc_C
            flat(self.radii[is_arc]),  # arc_rho
            flat(n_out[is_arc]).reshape(-1, 2),  # arc_n
            flat(mid[is_arc]).reshape(-1, 2),  # arc_mid
            flat(self.starts[is_arc]).reshape(-1, 2),  # arc_S
            flat(self.ends[is_arc]).reshape(-1, 2),  # arc_E
        )
        object.__setattr__(self, "kernel_arrays", arrays)

    def ray_intersect(self, o: np.ndarray, d: np.ndarray) -> float:
        """Distance parameter of the first hit of a horizontal ray on the outline.

        Parameters
        ----------
        o : numpy.ndarray, shape (2,)
            Ray origin (north, east), m.
        d : numpy.ndarray, shape (2,)
            Ray direction (north, east); need not be unit.

        Returns
        -------
        float
            Smallest t > 0 with o + t d on the outline (m when ``d`` is unit), inf if none.
        """
        return outline_ray(float(o[0]), float(o[1]), float(d[0]), float(d[1]), *self.kernel_arrays[:6])

    def closest_point(self, q: np.ndarray) -> np.ndarray:
        """Nearest outline point to a horizontal point.

        Parameters
        ----------
        q : numpy.ndarray, shape (2,)
            Point (north, east), m.

        Returns
        -------
        numpy.ndarray, shape (2,)
            Nearest point of the outline (north, east), m.
        """
        return np.array(outline_closest(float(q[0]), float(q[1]), *self.kernel_arrays))

    def sample(self, points_per_segment: int = 24) -> np.ndarray:
        """Points along the outline, for plots.

        Parameters
        ----------
        points_per_segment : int
            Points per arc (straight segments get their two ends).

        Returns
        -------
        numpy.ndarray, shape (m, 2)
            Points (north, east), m; the first point repeated at the end when closed.
        """
        out = []
        for A, B, C, rho in zip(self.starts, self.ends, self.centers, self.radii, strict=True):
            if not np.isfinite(rho):
                out.append(np.linspace(A, B, 2))
                continue
            a0 = math.atan2(A[1] - C[1], A[0] - C[0])
            a1 = math.atan2(B[1] - C[1], B[0] - C[0])
            da = (a1 - a0 + math.pi) % (2 * math.pi) - math.pi  # minor arc
            ang = a0 + np.linspace(0.0, da, points_per_segment)
            out.append(C + rho * np.column_stack([np.cos(ang), np.sin(ang)]))
        pts = np.vstack(out)
        return np.vstack([pts, pts[:1]]) if self.closed else pts


@dataclass(frozen=True)
class Net:
    """A side wall on an outline, an optional bottom, and what the metrics need; all in {n}.

    Parameters
    ----------
    kind : str
        "wall", "basin", "cage" or "mesh" (the scenario's ``[net] kind``).
    outline : Outline
        Horizontal outline of the side wall, extruded from the surface z = 0 down.
    wall_depth_m : float
        Depth of the side wall's lower edge, m (may be inf).
    bottom : {None, "floor", "cone"}
        None: the wall alone; "floor": flat at ``wall_depth_m``, reflects beams but is not
        net; "cone": a net cone from the wall's lower edge to ``bottom_depth_m`` below
        ``center_ne``.
    bottom_depth_m : float
        Depth of the cone's tip, m.
    center_ne : numpy.ndarray, shape (2,), optional
        Centre of the net (north, east), m.
    truth_outline : Outline, optional
        The part of the side wall that ground truth (d*, psi*) refers to; all of ``outline``
        reflects beams.
    segment_names : tuple of str, optional
        A name per outline segment ("east wall"), for saying which surface the vehicle met;
        None: the side wall is one surface.
    """

    kind: str
    outline: Outline
    wall_depth_m: float
    bottom: str | None = None
    bottom_depth_m: float = math.inf
    center_ne: np.ndarray | None = None
    truth_outline: Outline | None = None
    # a name per outline segment, for saying which surface the vehicle met ("east wall");
    # None: the whole side wall is one surface
    segment_names: tuple[str, ...] | None = None

    def __post_init__(self):
        # net_f of net_kernels: [wall depth, bottom (0 none, 1 floor, 2 cone), cone tip depth, centre n, e]
        c = self.center_ne if self.center_ne is not None else np.zeros(2)
        bottom = {None: 0.0, "floor": 1.0, "cone": 2.0}[self.bottom]
        params = np.array([self.wall_depth_m, bottom, self.bottom_depth_m, c[0], c[1]], dtype=float)
        object.__setattr__(self, "kernel_params", params)

    # -- DVL ---------------------------------------------------------------------------
    def ray_cast(self, origin_n: np.ndarray, direction_n: np.ndarray) -> float:
        """Range along a unit ray to the first underwater surface (DVL beams, camera rays).

        Parameters
        ----------
        origin_n : numpy.ndarray, shape (3,)
            Ray origin in {n}, m.
        direction_n : numpy.ndarray, shape (3,)
            Unit ray direction in {n}.

        Returns
        -------
        float
            Range, m; inf if the ray meets nothing below the water line (or starts above it).
        """
        o = np.ascontiguousarray(origin_n, dtype=float)
        d = np.ascontiguousarray(direction_n, dtype=float)
        return net_ray(o, d, self.kernel_params, *self.outline.kernel_arrays[:6])

    def _radius_at(self, azimuth_rad: float) -> float:
        """Distance from the centre to the outline along a compass azimuth."""
        c = self.center_ne
        return self.outline.ray_intersect(c, np.array([math.cos(azimuth_rad), math.sin(azimuth_rad)]))

    # -- ground truth ------------------------------------------------------------------
    def closest_point(self, p_n: np.ndarray) -> np.ndarray:
        """Nearest point of the net (side wall, or its truth part, and a net cone) to a point.

        Parameters
        ----------
        p_n : numpy.ndarray, shape (3,)
            Point in {n}, m.

        Returns
        -------
        numpy.ndarray, shape (3,)
            Nearest net point in {n}, m; a basin's floor is not net and is left out.
        """
        k = self.kernel
        p0, p1, p2 = (float(c) for c in np.asarray(p_n, float))
        return np.array(net_closest_point(p0, p1, p2, k.net_f, k.rim_r, k.truth, k.outline))

    @cached_property
    def kernel(self) -> NetKernel:
        """The net as compiled code reads it (:class:`~netpen.world.net_kernels.NetKernel`),
        built once: a cone's rim radii sampled here."""
        outline = self.outline.kernel_arrays[:6]
        rim_r = cone_rim_radii(self.kernel_params, *outline) if self.bottom == "cone" else np.zeros(0)
        truth = (self.truth_outline or self.outline).kernel_arrays
        return NetKernel(
            False, self.kernel_params, rim_r, outline, truth, *no_mesh(), wall=self.outline.kernel_arrays
        )

    def _closest_on_cone(self, p: np.ndarray) -> np.ndarray:
        k = self.kernel
        p0, p1, p2 = (float(c) for c in p)
        return np.array(cone_closest(p0, p1, p2, k.net_f, k.rim_r, *k.outline))

    def distance_and_bearing(self, p_n: np.ndarray) -> tuple[float, float]:
        """Ground truth (d*, psi*): distance to the net and the direction of the nearest net point.

        Parameters
        ----------
        p_n : numpy.ndarray, shape (3,)
            Point in {n}, m.

        Returns
        -------
        distance_m : float
            d*, distance to the nearest net point, m.
        bearing_rad : float
            psi*, yaw angle of the horizontal direction toward that point, rad in (-pi, pi].
        """
        q = self.closest_point(p_n)
        v = q - np.asarray(p_n, float)
        return float(np.linalg.norm(v)), math.atan2(v[1], v[0])


# -- constructors ------------------------------------------------------------------------


def _line_outline(points: np.ndarray, closed: bool) -> Outline:
    pts = np.asarray(points, float)
    starts = pts if closed else pts[:-1]
    ends = np.roll(pts, -1, axis=0) if closed else pts[1:]
    k = len(starts)
    return Outline(starts, ends, np.zeros((k, 2)), np.full(k, math.inf), closed)


def wall_net(point_ne_m, bearing_deg: float, half_length_m: float = 1.0e4) -> Net:
    """An (effectively) infinite vertical plane of net.

    Parameters
    ----------
    point_ne_m : array_like, shape (2,)
        A point of the wall (north, east), m.
    bearing_deg : float
        Compass direction the wall runs along, degrees.
    half_length_m : float
        Half the wall's length either side of the point, m.

    Returns
    -------
    Net
        Kind "wall", infinitely deep, no bottom.
    """
    b = math.radians(bearing_deg)
    t = np.array([math.cos(b), math.sin(b)])
    p = np.asarray(point_ne_m, float)
    outline = _line_outline(np.array([p - half_length_m * t, p + half_length_m * t]), False)
    return Net("wall", outline, wall_depth_m=math.inf)


def basin_net(
    origin_ne_m=(0.0, 0.0),
    length_m: float = 8.0,
    width_m: float = 4.0,
    depth_m: float = 4.0,
    corner_deg: float = 150.0,
    corner_at_m: float = 5.0,
    rotation_deg: float = 0.0,
) -> Net:
    """The test basin of Fig. 11.2 as SPEC §4 assumes it (the figure is not available).

    A rectangle ``length_m`` (north) by ``width_m`` (east) whose west wall, followed northward
    (starboard travel, facing west), has an obtuse corner of interior angle ``corner_deg`` at
    ``corner_at_m`` from the south-west corner: past it the wall turns toward the basin's
    inside, as a net does at a mooring point seen from within the cage. Concrete floor at
    ``depth_m``.

    Parameters
    ----------
    origin_ne_m : array_like, shape (2,)
        South-west corner (north, east), m.
    length_m, width_m : float
        Extent along north and east before rotation, m.
    depth_m : float
        Depth of the walls and the floor, m.
    corner_deg : float
        Interior angle of the west wall's corner, degrees.
    corner_at_m : float
        Distance of the corner from the south-west corner, m.
    rotation_deg : float
        Rotation of the whole basin about ``origin_ne_m``, degrees (positive clockwise from above,
        as compass angles).

    Returns
    -------
    Net
        Kind "basin", with a floor; ground truth is the followed west wall (up to the north
        end), segments named by the compass direction they face.

    Raises
    ------
    ValueError
        If the corner's wall would run into the opposite wall.
    """
    turn = math.radians(180.0 - corner_deg)
    run = length_m - corner_at_m
    inset = run * math.tan(turn)
    if inset >= width_m:
        raise ValueError("basin corner turns into the opposite wall")
    local = np.array([[0.0, 0.0], [corner_at_m, 0.0], [length_m, inset], [length_m, width_m], [0.0, width_m]])
    r = math.radians(rotation_deg)
    R = np.array([[math.cos(r), -math.sin(r)], [math.sin(r), math.cos(r)]])
    pts = local @ R.T + np.asarray(origin_ne_m, float)
    outline = _line_outline(pts, True)
    followed = _line_outline(pts[:3], False)
    # named by the compass direction the wall faces out of the basin (for rotation_deg = 0: the
    # followed west wall, its part past the corner, the north end, the east wall, the south end)
    roles = ("wall", "wall past the corner", "end wall", "wall", "end wall")
    names = tuple(
        f"{_compass_name(_outward_bearing_deg(a, b))} {role}"
        for a, b, role in zip(outline.starts, outline.ends, roles, strict=True)
    )
    return Net(
        "basin",
        outline,
        depth_m,
        bottom="floor",
        center_ne=pts.mean(axis=0),
        truth_outline=followed,
        segment_names=names,
    )


def _outward_bearing_deg(start_ne: np.ndarray, end_ne: np.ndarray) -> float:
    """Compass bearing of a basin wall's outward normal. The outline runs north along the
    followed wall first, i.e. clockwise seen from above, so outward is to the left of travel."""
    e = np.asarray(end_ne, float) - np.asarray(start_ne, float)
    return math.degrees(math.atan2(-e[0], e[1])) % 360.0


def _compass_name(bearing_deg: float) -> str:
    names = ("north", "north-east", "east", "south-east", "south", "south-west", "west", "north-west")
    return names[int(((bearing_deg + 22.5) % 360.0) // 45.0)]


def cage_net(
    center_ne_m=(0.0, 0.0),
    circumference_m: float = 157.0,
    moorings: int = 8,
    kink_deg: float = 20.0,
    wall_depth_m: float = 15.0,
    bottom_depth_m: float = 25.0,
) -> Net:
    """Scalloped fish cage (SPEC §4): circular arcs between mooring points with a kink at each.

    Parameters
    ----------
    center_ne_m : array_like, shape (2,)
        Centre of the cage (north, east), m.
    circumference_m : float
        Circumference of the circle through the mooring points, m.
    moorings : int
        Number of mooring points (>= 3), the first due north, then clockwise.
    kink_deg : float
        Angle between neighbouring arcs at a mooring point, degrees in [0, 360/moorings]
        (360/moorings gives flat panels).
    wall_depth_m : float
        Depth of the side wall's lower edge, m.
    bottom_depth_m : float
        Depth of the bottom cone's tip, m.

    Returns
    -------
    Net
        Kind "cage", with a cone bottom.

    Raises
    ------
    ValueError
        For fewer than 3 moorings or a kink outside its range.
    """
    if moorings < 3:
        raise ValueError("a cage needs at least 3 mooring points")
    sector = 2 * math.pi / moorings
    kink = math.radians(kink_deg)
    if not 0.0 <= kink <= sector + 1e-12:
        raise ValueError("kink_deg must lie in [0, 360/moorings]")
    c = np.asarray(center_ne_m, float)
    R = circumference_m / (2 * math.pi)
    bearings = np.arange(moorings) * sector  # first due north, then clockwise
    P = c + R * np.column_stack([np.cos(bearings), np.sin(bearings)])
    starts, ends = P, np.roll(P, -1, axis=0)
    turn = sector - kink
    if turn < 1e-9:  # flat panels
        return Net("cage", _line_outline(P, True), wall_depth_m, "cone", bottom_depth_m, center_ne=c)
    chord = 2 * R * math.sin(sector / 2)
    rho = chord / (2 * math.sin(turn / 2))
    mid = 0.5 * (starts + ends)
    inward = (c - mid) / np.linalg.norm(c - mid, axis=1, keepdims=True)
    centers = mid + rho * math.cos(turn / 2) * inward
    outline = Outline(starts, ends, centers, np.full(moorings, rho), True)
    return Net("cage", outline, wall_depth_m, "cone", bottom_depth_m, center_ne=c)
