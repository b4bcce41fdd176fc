"""A camera that renders the net (world side: it knows the truth).

Pinhole camera, grayscale, one ray per pixel *corner*: the corner grid gives every
pixel both its net coordinates and its footprint on the net, so the sub-pixel
twine (2.5 mm at 3-4 m is a third of a pixel) is drawn with its exact coverage
over the footprint rather than a thresholded point sample.

Image formation, per pixel (radiances relative to a white target lit by the lamp at 1 m)::

    L = B beam (1 - exp(-2 c r)) + exp(-2 c r) (rho E + tau B beam),   E = beam cos(i) / r^2

with ``c`` the attenuation coefficient (1/m), ``B`` the backscatter of a long water path,
``beam`` the lamp's beam profile about the optical axis (a co-located vehicle lamp),
``rho`` the reflectance of what the footprint sees (twine, rope, fouling), ``tau`` the
fraction of it open to the water behind the net, ``i`` the incidence angle and ``r``
the range. Open water (through a mesh cell, a hole, or with no net in view) is
``B beam``. Fish are composited in front of the net with the same law at their own
range. Then auto-exposure, motion blur along the image-plane motion, sensor noise
and 8-bit quantisation.

Frames: the camera frame {c} has x to the right of the image, y down the image and z
along the optical axis; by default it sits at the DVL position on the nose and looks
along x_b (so x_c = y_b, y_c = z_b, z_c = x_b).

The mesh is a diamond lattice in net coordinates (u, v) = (arc_m, depth_m): two twine
families with bars at +-``mesh_angle_deg`` from horizontal, bar length (knot to knot)
``half_mesh_m``; the lines of one family are ``half_mesh_m sin(2 angle)`` apart.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from netpen._jit import njit
from netpen.frames import rotation_from_euler
from netpen.world import damage as dmg
from netpen.world.damage import FishSchool, NetDamage
from netpen.world.net_kernels import _ray_cone
from netpen.world.nets import Net

EPS = 1e-9

# material codes of the corner grid
MAT_NONE, MAT_WALL, MAT_CONE, MAT_FLOOR = 0, 1, 2, 3

# reflectances that are not parameters
FOULING_ALBEDO = 0.45
FLOOR_ALBEDO = 0.25


@dataclass(frozen=True)
class CameraParams:
    """Camera, net appearance, water and lamp.

    Attributes
    ----------
    width_px, height_px : int
        Image size (px); pixels are square, so the vertical field of view follows from ``hfov_deg``.
    hfov_deg : float
        Horizontal field of view (deg).
    position_b_m : tuple
        Camera position in {b} (m); default on the nose at the DVL.
    tilt_deg : float
        Optical axis pitched down from x_b by this much (deg).
    half_mesh_m : float
        Mesh bar length, knot to knot (m).
    twine_m : float
        Twine diameter (m).
    mesh_angle_deg : float
        Bars at +- this angle from the horizontal (deg); 45 is a square mesh hung as diamonds.
    twine_albedo : float
        Reflectance of clean twine.
    attenuation_per_m : float
        Beam attenuation coefficient c (1/m); light goes lamp -> net -> camera, 2 r.
    backscatter : float
        Radiance of a long water path on the axis (relative to a white target at 1 m).
    lamp_beam_deg : float
        1/e half-angle of the lamp's beam about the optical axis (deg).
    psf_px : float
        Standard deviation of the optics' blur (px).
    noise_std_dn : float
        Sensor noise, standard deviation (digital numbers of 255).
    exposure_s : float
        Exposure time (s): the motion blur length.
    auto_exposure : bool
        Gain so that the 99.5th percentile of the frame maps to ``ae_target_dn``; else ``gain``.
    ae_target_dn : float
    gain : float
        Digital numbers per unit radiance, when not auto-exposing.
    max_range_m : float
        The net farther than this is not drawn (lost in the water; the far side of a pen).
    seed : int
        Seed of the generator used when ``render`` gets none.
    """

    width_px: int = 960
    height_px: int = 540
    hfov_deg: float = 80.0
    position_b_m: tuple[float, float, float] = (0.45, 0.0, 0.0)
    tilt_deg: float = 0.0
    half_mesh_m: float = 0.025
    twine_m: float = 0.0025
    mesh_angle_deg: float = 45.0
    twine_albedo: float = 0.6
    attenuation_per_m: float = 0.2
    backscatter: float = 0.008
    lamp_beam_deg: float = 50.0
    psf_px: float = 0.5
    noise_std_dn: float = 2.0
    exposure_s: float = 0.008
    auto_exposure: bool = True
    ae_target_dn: float = 210.0
    gain: float = 1500.0
    max_range_m: float = 12.0
    seed: int = 0

    @property
    def focal_px(self) -> float:
        """Focal length (px)."""
        return 0.5 * self.width_px / math.tan(math.radians(self.hfov_deg) / 2)

    @property
    def vfov_deg(self) -> float:
        """Vertical field of view (deg), from the horizontal one and the image's aspect (square pixels)."""
        return math.degrees(2 * math.atan(0.5 * self.height_px / self.focal_px))

    @property
    def line_spacing_m(self) -> float:
        """Distance between neighbouring parallel twines (m)."""
        return self.half_mesh_m * math.sin(2 * math.radians(self.mesh_angle_deg))


@dataclass(frozen=True)
class VisibleItem:
    """Ground truth of one damage item or distractor in one frame.

    ``kind`` is ``"hole"``, ``"broken"``, ``"rope"`` or ``"fouling"``; ``index`` its position in
    the ``NetDamage`` tuple; ``center_px`` (x, y) and ``bbox_px`` (x0, y0, x1, y1, clipped to
    the image) in pixels; ``range_m`` from the camera to its centre; ``width_m``/``height_m``
    its extent on the net.
    """

    kind: str
    index: int
    center_px: tuple[float, float]
    bbox_px: tuple[float, float, float, float]
    range_m: float
    width_m: float
    height_m: float


# -- compiled kernels ----------------------------------------------------------------------------


@njit
def _wall_hit(o, d, table, cand):
    """Nearest intersection of the ray with the candidate outline segments (the vertical wall).

    The same tests as ``net_kernels.outline_ray`` (equal t), but also the segment and, on a
    straight segment, the fraction along it. Returns (t, segment, fraction); t = inf if none.
    """
    best, bi, bf = math.inf, -1, 0.0
    d0, d1 = d[0], d[1]
    a = d0 * d0 + d1 * d1
    if a < 1e-12:
        return best, bi, bf
    for kk in range(cand.shape[0]):
        k = cand[kk]
        if table[k, 0] == 0.0:
            e0 = table[k, 3] - table[k, 1]
            e1 = table[k, 4] - table[k, 2]
            den = d0 * e1 - d1 * e0
            if abs(den) > EPS:
                w0, w1 = table[k, 1] - o[0], table[k, 2] - o[1]
                t = (w0 * e1 - w1 * e0) / den
                s = (w0 * d1 - w1 * d0) / den
                if t > EPS and s >= -EPS and s <= 1 + EPS and t < best:
                    best, bi, bf = t, k, min(max(s, 0.0), 1.0)
        else:
            oc0, oc1 = o[0] - table[k, 5], o[1] - table[k, 6]
            b = oc0 * d0 + oc1 * d1
            c = oc0 * oc0 + oc1 * oc1 - table[k, 7] * table[k, 7]
            disc = b * b - a * c
            if disc < 0:
                continue
            sq = math.sqrt(disc)
            for root in range(2):
                t = (-b - sq) / a if root == 0 else (-b + sq) / a
                if t > EPS and t < best:
                    q0, q1 = o[0] + t * d0, o[1] + t * d1
                    if (q0 - table[k, 12]) * table[k, 14] + (q1 - table[k, 13]) * table[k, 15] >= -1e-9:
                        best, bi, bf = t, k, -1.0  # fraction: the caller's, once
    return best, bi, bf


@njit
def _cast_grid(
    o,
    R_nc,
    fx,
    cx,
    cy,
    table,
    cand,
    net_f,
    line_A,
    line_e,
    arc_C,
    arc_rho,
    arc_n,
    arc_mid,
    arc_origin,
    perimeter,
    max_range,
    U,
    V,
    T,
    M,
    CI,
    INV,
):
    """Cast one ray through every pixel corner; fill net coordinates U, V (m), range T (m),
    material M and cosine of incidence CI, all (H + 1, W + 1). INV (H + 1, W + 1) holds the
    inverse length of the corner's ray (x, y, 1) in {c} (fixed per camera)."""
    H1, W1 = U.shape
    wall, bottom = net_f[0], net_f[1]
    d = np.empty(3)
    for iy in range(H1):
        yc = (iy - cy) / fx
        for ix in range(W1):
            xc = (ix - cx) / fx
            inv = INV[iy, ix]
            for r in range(3):
                d[r] = (R_nc[r, 0] * xc + R_nc[r, 1] * yc + R_nc[r, 2]) * inv
            M[iy, ix] = MAT_NONE
            T[iy, ix] = math.inf
            if o[2] < 0.0:
                continue
            t_surface = -o[2] / d[2] if d[2] < -EPS else math.inf
            t, k, f = _wall_hit(o, d, table, cand)
            mat = MAT_WALL
            if not (math.isfinite(t) and o[2] + t * d[2] <= wall + 1e-9):
                t = math.inf
                if bottom == 1.0 and d[2] > EPS:
                    t = (wall - o[2]) / d[2]
                    mat = MAT_FLOOR
                elif bottom == 2.0 and d[2] > EPS:
                    t = _ray_cone(o, d, max_range, net_f, line_A, line_e, arc_C, arc_rho, arc_n, arc_mid)
                    mat = MAT_CONE
            if not (t < t_surface and t <= max_range):
                continue
            T[iy, ix] = t
            M[iy, ix] = mat
            p0, p1, p2 = o[0] + t * d[0], o[1] + t * d[1], o[2] + t * d[2]
            if mat == MAT_WALL:
                if table[k, 0] == 1.0:  # the fraction along an arc, from the angle about its centre
                    rel = math.atan2(p1 - table[k, 6], p0 - table[k, 5]) - table[k, 8]
                    if rel > math.pi:
                        rel -= 2 * math.pi
                    elif rel < -math.pi:
                        rel += 2 * math.pi
                    f = min(max(rel / table[k, 9], 0.0), 1.0)
                u = table[k, 10] + f * table[k, 11] - arc_origin
                if perimeter > 0.0:
                    u = u % perimeter
                U[iy, ix] = u
                V[iy, ix] = p2
                if table[k, 0] == 0.0:
                    e0, e1 = table[k, 3] - table[k, 1], table[k, 4] - table[k, 2]
                    ne = math.hypot(e0, e1)
                    CI[iy, ix] = abs(d[0] * e1 - d[1] * e0) / ne
                else:
                    r0, r1 = p0 - table[k, 5], p1 - table[k, 6]
                    CI[iy, ix] = abs(d[0] * r0 + d[1] * r1) / math.hypot(r0, r1)
            elif mat == MAT_CONE:
                # approximately isometric: circumference at this radius, slant length down the cone
                h0, h1 = p0 - net_f[3], p1 - net_f[4]
                rad = math.hypot(h0, h1)
                s = (net_f[2] - p2) / (net_f[2] - wall)
                rim = rad / max(s, 1e-6)
                U[iy, ix] = math.atan2(h1, h0) * rad
                V[iy, ix] = wall + (p2 - wall) * math.sqrt(1.0 + (rim / (net_f[2] - wall)) ** 2)
                CI[iy, ix] = 0.7
            else:
                U[iy, ix] = p0
                V[iy, ix] = p1
                CI[iy, ix] = abs(d[2])


@njit
def _hash01(ix, iy, seed):
    """A deterministic pseudo-random number in [0, 1) for an integer lattice point."""
    h = (ix * 374761393 + iy * 668265263 + (seed & 0xFFFFFF) * 1442695041) & 0xFFFFFFFF
    h = ((h ^ (h >> 13)) * 1274126177) & 0xFFFFFFFF
    h = h ^ (h >> 16)
    return h / 4294967296.0


@njit
def _value_noise(x, y, seed):
    """Smooth value noise in [0, 1) at unit lattice scale."""
    x0, y0 = math.floor(x), math.floor(y)
    fx, fy = x - x0, y - y0
    sx, sy = fx * fx * (3 - 2 * fx), fy * fy * (3 - 2 * fy)
    ix, iy = int(x0), int(y0)
    a = _hash01(ix, iy, seed)
    b = _hash01(ix + 1, iy, seed)
    c = _hash01(ix, iy + 1, seed)
    e = _hash01(ix + 1, iy + 1, seed)
    return (a + (b - a) * sx) + ((c + (e - c) * sx) - (a + (b - a) * sx)) * sy


@njit
def _stripes(s, w, p, tw):
    """Fraction of the interval [s - w/2, s + w/2] covered by stripes of width tw centred on
    multiples of p: the exact box-filtered coverage of one twine family."""
    if tw >= p:
        return 1.0
    if w < 1e-12:
        r = (s + 0.5 * tw) % p
        return 1.0 if r < tw else 0.0
    y1 = s + 0.5 * tw + 0.5 * w
    y0 = s + 0.5 * tw - 0.5 * w
    k1, k0 = math.floor(y1 / p), math.floor(y0 / p)
    F1 = k1 * tw + min(y1 - k1 * p, tw)
    F0 = k0 * tw + min(y0 - k0 * p, tw)
    return (F1 - F0) / w


@njit
def _band(x, w, half):
    """Fraction of [x - w/2, x + w/2] inside [-half, half] (a rope across its width)."""
    if w < 1e-12:
        return 1.0 if abs(x) <= half else 0.0
    lo = max(x - 0.5 * w, -half)
    hi = min(x + 0.5 * w, half)
    return max(hi - lo, 0.0) / w


@njit
def _in_polygon(x, y, pts, i0, i1):
    inside = False
    j = i1 - 1
    for i in range(i0, i1):
        xi, yi, xj, yj = pts[i, 0], pts[i, 1], pts[j, 0], pts[j, 1]
        if (yi > y) != (yj > y) and x < (xj - xi) * (y - yi) / (yj - yi) + xi:
            inside = not inside
        j = i
    return inside


@njit
def _bar_removed(fam, i, j, mu, mv, hole_box, poly_idx, poly_pts, broken):
    """True if the bar (family, i, j) with midpoint (mu, mv) is gone (inside a hole, or broken)."""
    for h in range(hole_box.shape[0]):
        in_box = hole_box[h, 0] <= mu <= hole_box[h, 2] and hole_box[h, 1] <= mv <= hole_box[h, 3]
        if in_box and _in_polygon(mu, mv, poly_pts, poly_idx[h], poly_idx[h + 1]):
            return True
    for b in range(broken.shape[0]):
        if broken[b, 0] == fam and broken[b, 1] == i and broken[b, 2] == j:
            return True
    return False


@njit
def _shade(
    BEAM,
    U,
    V,
    T,
    M,
    CI,
    fx,
    cx,
    cy,
    mesh,
    optics,
    perimeter,
    hole_box,
    poly_idx,
    poly_pts,
    broken,
    ropes,
    fouling,
    fish,
    out,
):
    """Radiance of every pixel from its four corners (see the module docstring).

    mesh: [line spacing p, twine width, sin a, cos a, twine albedo, psf px]
    optics: [c, backscatter B]
    broken: (k, 5) [family, line index, bar index, u, v]
    ropes: (k, 7) [vertical?, position, start, end, thickness, albedo, 0]
    fouling: (k, 5) [u, v, radius, density, seed]
    fish: (k, 8) [cx, cy, semi-major, semi-minor, cos, sin, range, radiance], far to near
    """
    H, W = out.shape
    p, tw0, sa, ca, alb_t, psf = mesh[0], mesh[1], mesh[2], mesh[3], mesh[4], mesh[5]
    c_att, B = optics[0], optics[1]
    blur_k = 1.0 + 6.0 * psf * psf  # box footprint plus Gaussian optics, matched in variance
    half_p = 0.5 * perimeter
    mean_cov = min(1.0, 2.0 * tw0 / p)
    # one box around all holes and broken bars: most pixels skip the per-bar test
    any_lo_u, any_lo_v, any_hi_u, any_hi_v = math.inf, math.inf, -math.inf, -math.inf
    for h in range(hole_box.shape[0]):
        any_lo_u = min(any_lo_u, hole_box[h, 0])
        any_lo_v = min(any_lo_v, hole_box[h, 1])
        any_hi_u = max(any_hi_u, hole_box[h, 2])
        any_hi_v = max(any_hi_v, hole_box[h, 3])
    for b in range(broken.shape[0]):
        any_lo_u = min(any_lo_u, broken[b, 3] - 2 * p)
        any_lo_v = min(any_lo_v, broken[b, 4] - 2 * p)
        any_hi_u = max(any_hi_u, broken[b, 3] + 2 * p)
        any_hi_v = max(any_hi_v, broken[b, 4] + 2 * p)
    for iy in range(H):
        for ix in range(W):
            beam = BEAM[iy, ix]
            water = B * beam
            n_hit = 0
            n_floor = 0
            for dy in range(2):
                for dx in range(2):
                    m = M[iy + dy, ix + dx]
                    if MAT_WALL <= m <= MAT_CONE:
                        n_hit += 1
                    elif m == MAT_FLOOR:
                        n_floor += 1
            r = math.inf
            if n_hit == 0 and n_floor == 0:
                L = water
            else:
                r = 0.0
                ci = 0.0
                nr = 0
                for dy in range(2):
                    for dx in range(2):
                        if math.isfinite(T[iy + dy, ix + dx]):
                            r += T[iy + dy, ix + dx]
                            ci += CI[iy + dy, ix + dx]
                            nr += 1
                r /= nr
                ci /= nr
                if n_hit == 0:
                    frac = n_floor / 4.0
                    rho = (
                        frac * FLOOR_ALBEDO * (0.8 + 0.4 * _value_noise(U[iy, ix] * 5.0, V[iy, ix] * 5.0, 7))
                    )
                    tau = 1.0 - frac
                elif n_hit < 4:
                    # the edge of the net (water line, foot of the wall): its mean coverage, no detail
                    frac = n_hit / 4.0
                    rho = frac * mean_cov * alb_t
                    tau = 1.0 - frac * mean_cov
                else:
                    u00 = U[iy, ix]
                    du01 = U[iy, ix + 1] - u00
                    du10 = U[iy + 1, ix] - u00
                    du11 = U[iy + 1, ix + 1] - u00
                    if perimeter > 0.0:  # arc_m wraps on a closed outline
                        if du01 > half_p:
                            du01 -= perimeter
                        elif du01 < -half_p:
                            du01 += perimeter
                        if du10 > half_p:
                            du10 -= perimeter
                        elif du10 < -half_p:
                            du10 += perimeter
                        if du11 > half_p:
                            du11 -= perimeter
                        elif du11 < -half_p:
                            du11 += perimeter
                    v00 = V[iy, ix]
                    dv01 = V[iy, ix + 1] - v00
                    dv10 = V[iy + 1, ix] - v00
                    dv11 = V[iy + 1, ix + 1] - v00
                    u = u00 + 0.25 * (du01 + du10 + du11)
                    v = v00 + 0.25 * (dv01 + dv10 + dv11)
                    ux = 0.5 * (du01 + du11 - du10)
                    uy = 0.5 * (du10 + du11 - du01)
                    vx = 0.5 * (dv01 + dv11 - dv10)
                    vy = 0.5 * (dv10 + dv11 - dv01)
                    # fouling density here
                    foul = 0.0
                    fill = 0.0
                    for q in range(fouling.shape[0]):
                        du = u - fouling[q, 0]
                        dv = v - fouling[q, 1]
                        rr = fouling[q, 2]
                        if abs(du) < rr and abs(dv) < rr:
                            d2 = (du * du + dv * dv) / (rr * rr)
                            if d2 < 1.0:
                                sd = int(fouling[q, 4])
                                n1 = _value_noise(u / 0.06, v / 0.06, sd)
                                n2 = _value_noise(u / 0.02, v / 0.02, sd + 1)
                                g = fouling[q, 3] * (1.0 - d2) ** 2 * (0.5 + 0.5 * n1 + 0.3 * (n2 - 0.5))
                                foul = max(foul, min(g, 1.0))
                                fill = max(fill, min(max(1.6 * g * (0.6 + 0.8 * n2) - 0.35, 0.0), 1.0))
                    tw = tw0 * (1.0 + 2.0 * foul)
                    alb = alb_t + (FOULING_ALBEDO - alb_t) * foul
                    # the two twine families: s0 = n0 . (u, v), s1 = n1 . (u, v)
                    s0 = -sa * u + ca * v
                    s1 = sa * u + ca * v
                    g0x, g0y = -sa * ux + ca * vx, -sa * uy + ca * vy
                    g1x, g1y = sa * ux + ca * vx, sa * uy + ca * vy
                    w0 = math.sqrt((g0x * g0x + g0y * g0y) * blur_k)
                    w1 = math.sqrt((g1x * g1x + g1y * g1y) * blur_k)
                    c0 = _stripes(s0, w0, p, tw)
                    c1 = _stripes(s1, w1, p, tw)
                    if any_lo_u <= u <= any_hi_u and any_lo_v <= v <= any_hi_v:
                        # the bar of each family under the pixel, and its midpoint in (u, v)
                        i0 = math.floor(s0 / p + 0.5)
                        j0 = math.floor(s1 / p)
                        m0, m1 = i0 * p, (j0 + 0.5) * p
                        if c0 > 0.0 and _bar_removed(
                            0,
                            i0,
                            j0,
                            (m1 - m0) / (2 * sa),
                            (m0 + m1) / (2 * ca),
                            hole_box,
                            poly_idx,
                            poly_pts,
                            broken,
                        ):
                            c0 = 0.0
                        i1 = math.floor(s1 / p + 0.5)
                        j1 = math.floor(s0 / p)
                        m0, m1 = (j1 + 0.5) * p, i1 * p
                        if c1 > 0.0 and _bar_removed(
                            1,
                            i1,
                            j1,
                            (m1 - m0) / (2 * sa),
                            (m0 + m1) / (2 * ca),
                            hole_box,
                            poly_idx,
                            poly_pts,
                            broken,
                        ):
                            c1 = 0.0
                    cov = 1.0 - (1.0 - c0) * (1.0 - c1)
                    rho = cov * alb + (1.0 - cov) * fill * FOULING_ALBEDO
                    tau = (1.0 - cov) * (1.0 - fill)
                    for q in range(ropes.shape[0]):
                        if ropes[q, 0] == 1.0:  # vertical
                            x = u - ropes[q, 1]
                            if perimeter > 0.0:
                                x = (x + half_p) % perimeter - half_p
                            along = v
                            wx = math.sqrt((ux * ux + uy * uy) * blur_k)
                        else:
                            x = v - ropes[q, 1]
                            along = u
                            wx = math.sqrt((vx * vx + vy * vy) * blur_k)
                        half = 0.5 * ropes[q, 4]
                        if abs(x) < half + wx and ropes[q, 2] <= along <= ropes[q, 3]:
                            rc = _band(x, wx, half)
                            if rc > 0.0:
                                # twisted strands: a helical stripe pattern; darker at the rope's flanks
                                strand = 0.75 + 0.25 * math.sin(
                                    2 * math.pi * (along + 0.6 * x) / (2.2 * half)
                                )
                                shade = math.sqrt(max(1.0 - (x / half) ** 2, 0.05))
                                rho = rc * ropes[q, 5] * strand * shade + (1.0 - rc) * rho
                                tau = (1.0 - rc) * tau
                ext = math.exp(-2.0 * c_att * r)
                E = beam * ci / (r * r)
                L = water * (1.0 - ext) + ext * (rho * E + tau * water)
            for q in range(fish.shape[0]):
                if fish[q, 6] >= r:
                    continue
                dxp = ix + 0.5 - fish[q, 0]
                dyp = iy + 0.5 - fish[q, 1]
                a, b = fish[q, 2], fish[q, 3]
                if abs(dxp) > a + 1.0 or abs(dyp) > a + 1.0:
                    continue
                xl = dxp * fish[q, 4] + dyp * fish[q, 5]
                yl = -dxp * fish[q, 5] + dyp * fish[q, 4]
                # tapered body: thinner toward the tail (xl < 0)
                bb = b * (1.0 - 0.35 * max(-xl / a, 0.0))
                rho_e = math.sqrt((xl / a) ** 2 + (yl / max(bb, 0.3)) ** 2)
                fc = min(max((1.0 - rho_e) * bb + 0.5, 0.0), 1.0)
                if fc > 0.0:
                    L = fc * fish[q, 7] + (1.0 - fc) * L
            out[iy, ix] = L


@njit
def _motion_blur(img, fx_px, fy_px, out):
    """Average along the segment [-f/2, +f/2] (px) through every pixel (bilinear samples)."""
    H, W = img.shape
    length = math.hypot(fx_px, fy_px)
    n = int(math.ceil(2.0 * length)) + 1
    for iy in range(H):
        for ix in range(W):
            acc = 0.0
            for k in range(n):
                s = k / (n - 1) - 0.5
                x = min(max(ix + s * fx_px, 0.0), W - 1.001)
                y = min(max(iy + s * fy_px, 0.0), H - 1.001)
                x0, y0 = int(x), int(y)
                ax, ay = x - x0, y - y0
                acc += (
                    (1 - ax) * (1 - ay) * img[y0, x0]
                    + ax * (1 - ay) * img[y0, x0 + 1]
                    + (1 - ax) * ay * img[y0 + 1, x0]
                    + ax * ay * img[y0 + 1, x0 + 1]
                )
            out[iy, ix] = acc / n


# -- the camera ----------------------------------------------------------------------------------


def _rotation_b_from_c(tilt_deg: float) -> np.ndarray:
    """R_bc: x_c = y_b, y_c = z_b, z_c = x_b, then the optical axis pitched down by tilt."""
    base = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    return rotation_from_euler(0.0, -math.radians(tilt_deg), 0.0) @ base


class NetCamera:
    """Renders the net seen by the vehicle's camera, and the ground truth of what is in view.

    Parameters
    ----------
    params : CameraParams, optional
        Camera, net appearance, water and lamp; default ``CameraParams()``.

    Examples
    --------
    >>> cam = NetCamera(CameraParams())
    >>> img = cam.render(eta, nu, net, damage)  # (540, 960) uint8
    """

    def __init__(self, params: CameraParams | None = None):
        self.params = params or CameraParams()
        p = self.params
        self.R_bc = _rotation_b_from_c(p.tilt_deg)
        self.rng = np.random.default_rng(p.seed)
        H, W = p.height_px, p.width_px
        self._grids = (
            np.empty((H + 1, W + 1)),
            np.empty((H + 1, W + 1)),
            np.empty((H + 1, W + 1)),
            np.empty((H + 1, W + 1), dtype=np.int64),
            np.empty((H + 1, W + 1)),
        )
        self._damage_cache: tuple | None = None
        # fixed per camera: inverse ray lengths at the pixel corners, the lamp's beam at the centres
        f = p.focal_px
        xc = (np.arange(W + 1) - 0.5 * W) / f
        yc = (np.arange(H + 1) - 0.5 * H) / f
        self._inv = np.ascontiguousarray(1.0 / np.sqrt(xc[None, :] ** 2 + yc[:, None] ** 2 + 1.0))
        xm, ym = 0.5 * (xc[1:] + xc[:-1]), 0.5 * (yc[1:] + yc[:-1])
        theta = np.arctan(np.hypot(xm[None, :], ym[:, None]))
        self._beam = np.ascontiguousarray(np.exp(-((theta / math.radians(p.lamp_beam_deg)) ** 2)))

    # -- pose ------------------------------------------------------------------------------
    def pose_n(self, eta) -> tuple[np.ndarray, np.ndarray]:
        """Camera origin and orientation in {n} for a vehicle pose.

        Parameters
        ----------
        eta : array_like, shape (6,)
            Vehicle pose [x, y, z, phi, theta, psi] in {n}, m and rad (zyx Euler).

        Returns
        -------
        o_n : numpy.ndarray, shape (3,)
            Camera origin in {n}, m.
        R_nc : numpy.ndarray, shape (3, 3)
            Rotation from {c} to {n}.
        """
        eta = np.asarray(eta, float)
        R_nb = rotation_from_euler(eta[3], eta[4], eta[5])
        o = eta[:3] + R_nb @ np.asarray(self.params.position_b_m, float)
        return o, np.ascontiguousarray(R_nb @ self.R_bc)

    def project(self, eta, points_n) -> tuple[np.ndarray, np.ndarray]:
        """Pinhole projection of points in {n} into the image.

        Parameters
        ----------
        eta : array_like, shape (6,)
            Vehicle pose [x, y, z, phi, theta, psi] in {n}, m and rad (zyx Euler).
        points_n : array_like, shape (k, 3)
            Points in {n}, m.

        Returns
        -------
        px : numpy.ndarray, shape (k, 2)
            Pixel coordinates (x right, y down; pixel centres at +0.5), px; not finite behind the camera.
        depth_m : numpy.ndarray, shape (k,)
            Depth along the optical axis z_c, m (<= 0 behind the camera).
        """
        o, R_nc = self.pose_n(eta)
        pc = (np.atleast_2d(np.asarray(points_n, float)) - o) @ R_nc
        f = self.params.focal_px
        z = pc[:, 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            x = f * pc[:, 0] / z + 0.5 * self.params.width_px
            y = f * pc[:, 1] / z + 0.5 * self.params.height_px
        return np.column_stack([x, y]), z

    # -- damage as kernel arrays ---------------------------------------------------------------
    def _damage_arrays(self, damage: NetDamage | None):
        key = id(damage)
        if (
            self._damage_cache is not None
            and self._damage_cache[0] == key
            and self._damage_cache[1] is damage
        ):
            return self._damage_cache[2]
        p = self.params
        a = p.half_mesh_m
        holes = damage.holes if damage else ()
        polys = [h.polygon_m() for h in holes]
        hole_box = np.array([[*q.min(axis=0) - a, *q.max(axis=0) + a] for q in polys]).reshape(-1, 4)
        poly_idx = np.cumsum([0] + [len(q) for q in polys]).astype(np.int64)
        poly_pts = np.vstack(polys) if polys else np.zeros((0, 2))
        sp = p.line_spacing_m
        sa, ca = math.sin(math.radians(p.mesh_angle_deg)), math.cos(math.radians(p.mesh_angle_deg))
        broken = []
        for b in damage.broken if damage else ():
            s0 = -sa * b.arc_m + ca * b.depth_m
            s1 = sa * b.arc_m + ca * b.depth_m
            if b.family == 0:
                broken.append([0, math.floor(s0 / sp + 0.5), math.floor(s1 / sp), b.arc_m, b.depth_m])
            else:
                broken.append([1, math.floor(s1 / sp + 0.5), math.floor(s0 / sp), b.arc_m, b.depth_m])
        broken = np.array(broken, dtype=float).reshape(-1, 5)
        ropes = np.array(
            [
                [
                    1.0 if r.orientation == "vertical" else 0.0,
                    r.position_m,
                    min(r.start_m, r.end_m),
                    max(r.start_m, r.end_m),
                    r.thickness_m,
                    r.albedo,
                    0.0,
                ]
                for r in (damage.ropes if damage else ())
            ]
        ).reshape(-1, 7)
        fouling = np.array(
            [
                [f.arc_m, f.depth_m, f.radius_m, f.density, f.seed % (1 << 24)]
                for f in (damage.fouling if damage else ())
            ]
        ).reshape(-1, 5)
        arrays = (hole_box, poly_idx, poly_pts, broken, ropes, fouling)
        self._damage_cache = (key, damage, arrays)
        return arrays

    def _fish(self, damage: NetDamage | None, r_center: float, rng) -> np.ndarray:
        """Fish of this frame, (k, 8), far to near (see ``_shade``)."""
        p = self.params
        school = damage.fish if damage else None
        if school is None or school.density_per_m3 <= 0 or not math.isfinite(r_center):
            return np.zeros((0, 8))
        z1 = 0.9 * min(r_center, p.max_range_m)
        z0 = school.min_range_m
        if z1 <= z0:
            return np.zeros((0, 8))
        f = p.focal_px
        W, H = p.width_px, p.height_px
        volume = (z1**3 - z0**3) / 3 * (W / f) * (H / f)  # the view frustum between z0 and z1
        n = int(rng.poisson(school.density_per_m3 * volume))
        if n == 0:
            return np.zeros((0, 8))
        z = np.cbrt(rng.uniform(z0**3, z1**3, n))  # uniform in volume
        x = rng.uniform(-0.1 * W, 1.1 * W, n)
        y = rng.uniform(-0.1 * H, 1.1 * H, n)
        length = rng.uniform(*school.length_range_m, n)
        heading = rng.normal(0.0, math.radians(15.0), n) + np.where(rng.random(n) < 0.5, 0.0, math.pi)
        return self.fish_rows(x, y, length, heading, z, school)

    def fish_rows(self, x_px, y_px, length_m, heading_rad, range_m, school: FishSchool) -> np.ndarray:
        """Fish as the renderer draws them, from where they are in the image and how far.

        Parameters
        ----------
        x_px, y_px : array_like
            Centre of each fish in the image, px.
        length_m : array_like
            Body length, m.
        heading_rad : array_like
            Body axis from the image's x axis, rad.
        range_m : array_like
            Distance from the camera, m (in front of the net).
        school : FishSchool
            Their aspect and albedo.

        Returns
        -------
        numpy.ndarray, shape (k, 8)
            [cx, cy, semi-major, semi-minor, cos, sin, range, radiance] per fish, far to near.
        """
        p = self.params
        f = p.focal_px
        W, H = p.width_px, p.height_px
        x, y, z = (np.atleast_1d(np.asarray(v, float)) for v in (x_px, y_px, range_m))
        length, heading = (
            np.atleast_1d(np.asarray(length_m, float)),
            np.atleast_1d(np.asarray(heading_rad, float)),
        )
        a = 0.5 * f * length / z
        b = a / school.aspect
        xn, yn = (x - 0.5 * W) / f, (y - 0.5 * H) / f
        beam = np.exp(-((np.arctan(np.hypot(xn, yn)) / math.radians(p.lamp_beam_deg)) ** 2))
        ext = np.exp(-2 * p.attenuation_per_m * z)
        water = p.backscatter * beam
        radiance = water * (1 - ext) + ext * school.albedo * beam / z**2
        fish = np.column_stack([x, y, a, b, np.cos(heading), np.sin(heading), z, radiance])
        return np.ascontiguousarray(fish[np.argsort(-z)])

    def _candidates(self, net: Net, o: np.ndarray) -> np.ndarray:
        """Outline segments that can be within ``max_range_m`` of the camera (a cheap cull)."""
        table = dmg.outline_table(net)
        keep = []
        for k, row in enumerate(table):
            d2, _ = dmg._closest_on_segment(row, o[:2])
            if d2 <= self.params.max_range_m**2:
                keep.append(k)
        return np.array(keep, dtype=np.int64)

    # -- rendering -----------------------------------------------------------------------------
    def radiance(self, eta, net: Net, damage: NetDamage | None = None, rng=None) -> np.ndarray:
        """Radiance image before exposure, blur and noise (the image formation law of the module docstring).

        Parameters
        ----------
        eta : array_like, shape (6,)
            Vehicle pose [x, y, z, phi, theta, psi] in {n}, m and rad (zyx Euler).
        net : Net
            The net in view (an analytic net: the renderer works in its net coordinates).
        damage : NetDamage or None
            Damage and distractors on the net; None: a clean net.
        rng : numpy.random.Generator, optional
            For fish and noise; default the camera's own (seeded by ``params.seed``).

        Returns
        -------
        numpy.ndarray of float64, shape (height_px, width_px)
            Radiance relative to a white target lit by the lamp at 1 m.
        """
        p = self.params
        rng = self.rng if rng is None else rng
        o, R_nc = self.pose_n(eta)
        U, V, T, M, CI = self._grids
        table = dmg.outline_table(net)
        perimeter = dmg.perimeter_m(net) if net.outline.closed else 0.0
        f = p.focal_px
        cx, cy = 0.5 * p.width_px, 0.5 * p.height_px
        _cast_grid(
            o,
            R_nc,
            f,
            cx,
            cy,
            table,
            self._candidates(net, o),
            net.kernel_params,
            *net.outline.kernel_arrays[:6],
            dmg.arc_origin_m(net),
            perimeter,
            p.max_range_m,
            U,
            V,
            T,
            M,
            CI,
            self._inv,
        )
        hole_box, poly_idx, poly_pts, broken, ropes, fouling = self._damage_arrays(damage)
        iy, ix = p.height_px // 2, p.width_px // 2
        fish = self._fish(damage, float(T[iy, ix]), rng)
        a = math.radians(p.mesh_angle_deg)
        mesh = np.array([p.line_spacing_m, p.twine_m, math.sin(a), math.cos(a), p.twine_albedo, p.psf_px])
        optics = np.array([p.attenuation_per_m, p.backscatter])
        out = np.empty((p.height_px, p.width_px))
        _shade(
            self._beam,
            U,
            V,
            T,
            M,
            CI,
            f,
            cx,
            cy,
            mesh,
            optics,
            perimeter,
            hole_box,
            poly_idx,
            poly_pts,
            broken,
            ropes,
            fouling,
            fish,
            out,
        )
        return out

    def image_motion_px(self, eta, nu, range_m: float) -> tuple[float, float]:
        """Image-plane motion of the image centre during one exposure (optical flow times exposure time).

        Parameters
        ----------
        eta : array_like, shape (6,)
            Vehicle pose [x, y, z, phi, theta, psi] in {n}, m and rad (zyx Euler).
        nu : array_like, shape (6,)
            Vehicle velocity [u, v, w, p, q, r] in {b}, m/s and rad/s.
        range_m : float
            Range to what the image centre sees, m (inf: only rotation counts).

        Returns
        -------
        fx_px, fy_px : float
            Blur length along x and y of the image, px.
        """
        p = self.params
        nu = np.asarray(nu, float)
        w_b = nu[3:]
        v_b = nu[:3] + np.cross(w_b, np.asarray(p.position_b_m, float))
        v_c, w_c = self.R_bc.T @ v_b, self.R_bc.T @ w_b
        z = range_m if math.isfinite(range_m) else 1e9
        # optical flow at the principal point: translation over depth plus rotation
        fx = p.focal_px * p.exposure_s * (-v_c[0] / z - w_c[1])
        fy = p.focal_px * p.exposure_s * (-v_c[1] / z + w_c[0])
        return float(fx), float(fy)

    def render(
        self,
        eta,
        nu=None,
        net: Net | None = None,
        damage: NetDamage | None = None,
        t_s: float = 0.0,
        rng=None,
    ) -> np.ndarray:
        """Grayscale image of the net seen from the vehicle pose.

        Radiance, then auto-exposure (or fixed gain), motion blur along the image-plane motion (when
        longer than 0.3 px), sensor noise and 8-bit quantisation.

        Parameters
        ----------
        eta : array_like, shape (6,)
            Vehicle pose [x, y, z, phi, theta, psi] in {n}, m and rad (zyx Euler).
        nu : array_like, shape (6,), optional
            Vehicle velocity [u, v, w, p, q, r] in {b}, m/s and rad/s, for the motion blur; None: at rest.
        net : Net
            The net in view (an analytic net: the renderer works in its net coordinates).
        damage : NetDamage or None
            Damage and distractors on the net; None: a clean net.
        t_s : float
            Time of the frame, s; the scene is static apart from the fish, which are drawn anew for
            every frame, so the time does not enter the image.
        rng : numpy.random.Generator, optional
            For fish and noise; default the camera's own (seeded by ``params.seed``).

        Returns
        -------
        numpy.ndarray of uint8, shape (height_px, width_px)
            The image.
        """
        p = self.params
        rng = self.rng if rng is None else rng
        L = self.radiance(eta, net, damage, rng)
        if p.auto_exposure:
            sample = L[::7, ::7].ravel()
            level = float(
                np.partition(sample, int(0.995 * (sample.size - 1)))[int(0.995 * (sample.size - 1))]
            )
            gain = p.ae_target_dn / max(level, 1e-12)
        else:
            gain = p.gain
        img = L * gain
        if nu is not None:
            mx, my = self.image_motion_px(eta, nu, float(self._grids[2][p.height_px // 2, p.width_px // 2]))
            if math.hypot(mx, my) > 0.3:
                blurred = np.empty_like(img)
                _motion_blur(img, mx, my, blurred)
                img = blurred
        if p.noise_std_dn > 0:
            img += p.noise_std_dn * rng.standard_normal(img.shape, dtype=np.float32)
        return np.clip(img + 0.5, 0, 255).astype(np.uint8)

    def render_with_truth(
        self,
        eta,
        nu=None,
        net: Net | None = None,
        damage: NetDamage | None = None,
        t_s: float = 0.0,
        rng=None,
    ) -> tuple[np.ndarray, list[VisibleItem]]:
        """:meth:`render` and :meth:`truth` of the same frame.

        Parameters
        ----------
        eta : array_like, shape (6,)
            Vehicle pose [x, y, z, phi, theta, psi] in {n}, m and rad (zyx Euler).
        nu : array_like, shape (6,), optional
            Vehicle velocity [u, v, w, p, q, r] in {b}, m/s and rad/s, for the motion blur; None: at rest.
        net : Net
            The net in view (an analytic net: the renderer works in its net coordinates).
        damage : NetDamage or None
            Damage and distractors on the net; None: a clean net.
        t_s : float
            Time of the frame, s (see :meth:`render`).
        rng : numpy.random.Generator, optional
            For fish and noise; default the camera's own (seeded by ``params.seed``).

        Returns
        -------
        image : numpy.ndarray of uint8, shape (height_px, width_px)
            The image.
        items : list of VisibleItem
            What is in view.
        """
        return self.render(eta, nu, net, damage, t_s, rng), self.truth(eta, net, damage)

    # -- ground truth --------------------------------------------------------------------------
    def truth(
        self, eta, net: Net, damage: NetDamage | None, max_range_m: float | None = None
    ) -> list[VisibleItem]:
        """Damage items and distractors in view.

        An item is in view when its centre is in the image, in front of the camera, not hidden by
        another part of the net, and nearer than ``max_range_m``. Computed from the same geometry as
        the image: outlines in net coordinates mapped to {n} and projected through the pinhole.

        Parameters
        ----------
        eta : array_like, shape (6,)
            Vehicle pose [x, y, z, phi, theta, psi] in {n}, m and rad (zyx Euler).
        net : Net
            The net in view (an analytic net: the renderer works in its net coordinates).
        damage : NetDamage or None
            Damage and distractors on the net; None: a clean net.
        max_range_m : float, optional
            Farthest item reported, m; default the camera's ``max_range_m``.

        Returns
        -------
        list of VisibleItem
            Holes, broken bars, fouling and ropes in view (empty without damage).
        """
        if damage is None:
            return []
        p = self.params
        max_r = p.max_range_m if max_range_m is None else max_range_m
        o, _ = self.pose_n(eta)
        items = []

        def add(kind, index, outline_uv, center_uv, width_m, height_m):
            pts_n = np.array([dmg.net_point(net, u, v) for u, v in outline_uv])
            c_n = dmg.net_point(net, *center_uv)
            (c_px,), (zc,) = self.project(eta, c_n[None, :])
            if not zc > 0:
                return
            if not (0 <= c_px[0] < p.width_px and 0 <= c_px[1] < p.height_px):
                return
            r = float(np.linalg.norm(c_n - o))
            if r > max_r:
                return
            ray = (c_n - o) / r
            if net.ray_cast(o, ray) < r - 0.02:  # another part of the net is in front
                return
            px, z = self.project(eta, pts_n)
            px = px[z > 0]
            x0, y0 = np.clip(px.min(axis=0), 0, None)
            x1, y1 = px.max(axis=0)
            x1, y1 = min(x1, p.width_px), min(y1, p.height_px)
            items.append(
                VisibleItem(
                    kind,
                    index,
                    (float(c_px[0]), float(c_px[1])),
                    (float(x0), float(y0), float(x1), float(y1)),
                    r,
                    width_m,
                    height_m,
                )
            )

        for i, h in enumerate(damage.holes):
            add("hole", i, h.polygon_m(), (h.arc_m, h.depth_m), h.width_m, h.height_m)
        a = p.half_mesh_m
        for i, b in enumerate(damage.broken):
            add(
                "broken",
                i,
                [(b.arc_m - a, b.depth_m - a), (b.arc_m + a, b.depth_m + a)],
                (b.arc_m, b.depth_m),
                a,
                a,
            )
        for i, f in enumerate(damage.fouling):
            ang = np.linspace(0, 2 * math.pi, 24, endpoint=False)
            ring = np.column_stack([f.arc_m + f.radius_m * np.cos(ang), f.depth_m + f.radius_m * np.sin(ang)])
            add("fouling", i, ring, (f.arc_m, f.depth_m), 2 * f.radius_m, 2 * f.radius_m)
        for i, r in enumerate(damage.ropes):
            # the rope's point nearest the optical axis stands for it
            along = np.linspace(r.start_m, r.end_m, 200)
            uv = (
                np.column_stack([np.full_like(along, r.position_m), along])
                if r.orientation == "vertical"
                else np.column_stack([along, np.full_like(along, r.position_m)])
            )
            pts = np.array([dmg.net_point(net, u, v) for u, v in uv])
            px, z = self.project(eta, pts)
            ok = (
                (z > 0)
                & (px[:, 0] >= 0)
                & (px[:, 0] < p.width_px)
                & (px[:, 1] >= 0)
                & (px[:, 1] < p.height_px)
            )
            if not ok.any():
                continue
            k = int(
                np.argmin(
                    np.where(ok, np.hypot(px[:, 0] - p.width_px / 2, px[:, 1] - p.height_px / 2), np.inf)
                )
            )
            length = abs(r.end_m - r.start_m)
            wh = (r.thickness_m, length) if r.orientation == "vertical" else (length, r.thickness_m)
            add("rope", i, uv[ok], tuple(uv[k]), *wh)
        return items
