"""The net as a compliant barrier: the contact force of the hull on the net (truth, world side).

The hull is the box of the vehicle's outer size (``[hull] size_m``, half extents a_i along the
body axes e_i) centred on the CO. The net near the contact is taken as locally plane: q is the
nearest point of any surface the hull can touch (:func:`~netpen.world.net_kernels.hull_closest`),
d = |p - q| the distance of the CO from it and n = (p - q) / d the unit normal from the net
toward the vehicle, in {n}. The box reaches toward the net by its support

    h(n) = sum_i a_i |n . e_i|

so it penetrates the net by delta = h(n) - d where positive. The force acts at the box's point
nearest the net, r_c = -sum_i a_i tanh((n . e_i) / eps) e_i in {b}: the leading corner when the
hull meets the net askew, the face centre when face-on (the tanh, eps = 0.1, blends the two so
the moment is continuous; the corner's moment is what turns a box flat against a wall).

Normal force, a one-sided Kelvin-Voigt spring-damper (no pull):

    F_n = max(0, k delta + c delta_dot),  delta_dot = -n . v_c

with v_c the velocity of the contact point in {n} (v + omega x r_c, rotated). Tangential,
Coulomb friction regularised by a tanh of the sliding speed (so it is smooth and RK4 can step
it):

    F_t = -mu F_n tanh(|v_t| / v_s) v_t / |v_t|,  v_t = v_c - (n . v_c) n

The wrench on the body is F = F_n n + F_t at r_c: R^T F and r_c x R^T F in {b}.

Parameters and why:

- k = 10 kN/m (:data:`NET_STIFFNESS_NPM`). A tensioned net panel under a load patch of radius a
  resists like a membrane, k = 2 pi T / ln(L / a) for a membrane tension T (N/m) and a panel of
  size L. A cage wall held down by its sinker tube carries T of the order of 0.5-1 kN/m (a
  sinker of 50-100 kg/m of circumference): k of 1-2 kN/m for L = 10 m, a = 0.3 m, a real bulge of
  0.15-0.3 m under a mini ROV's full thrust. The model is stiffer on purpose (T of about
  5.5 kN/m): the distances are measured from the CO and are unsigned, so the penetration must
  stay a small fraction of the hull's half size for the normal never to flip. At the Argus
  Mini's full surge thrust (4 x 100 N x cos 45 deg = 283 N) the static penetration is 2.8 cm; a
  1 m/s impact at full thrust peaks at 3.9 cm, with a peak force of 2.0 kN (mostly the damper's
  c v at first touch) (tests/world/test_contact.py). What the world must show is that the net
  pushes back, when, where and how hard, not the net's own bulge.
- c = 2 zeta sqrt(k m) with zeta = 1 (:data:`CONTACT_DAMPING_RATIO`) and m = M_11 = m + X_udot,
  the surge mass with added mass (the nose meets the net first): critical, so the vehicle does
  not bounce off (a net absorbs an impact; it does not spring back). For the Argus Mini
  c = 2400 N s/m.
- mu = 0.3 (:data:`NET_FRICTION_COEFFICIENT`): wet nylon (polyamide) twine on a polymer or
  painted hull; tabulated wet polymer-on-polymer coefficients are 0.1-0.4.
- v_s = 0.05 m/s (:data:`FRICTION_SLIP_SPEED_MPS`): below it friction fades linearly, like a
  viscous damper mu F_n / v_s.

RK4 at the plant's step (``sim.physics_hz`` 100 Hz by default, dt = 0.01 s) stays well inside
its stability region: for the Argus Mini omega_n dt = sqrt(k / m) dt = 0.083, c dt / m = 0.17,
and the friction's mu F_n / v_s dt / m = 0.12 at full thrust (RK4 is stable to about 2.8).

A single contact, at the nearest surface: a corner where two surfaces meet (a basin's wall and
floor) pushes back from the nearer one only.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from netpen._jit import njit
from netpen.world.net_kernels import hull_closest

NET_STIFFNESS_NPM = 10_000.0  # k, N/m: see the module docstring
CONTACT_DAMPING_RATIO = 1.0  # zeta of c = 2 zeta sqrt(k M_11)
NET_FRICTION_COEFFICIENT = 0.3  # mu, wet nylon twine on a polymer hull
FRICTION_SLIP_SPEED_MPS = 0.05  # v_s of the tanh regularisation, m/s
SUPPORT_SMOOTHING = 0.1  # eps of the contact point's tanh blend (corner <-> face centre)
GATE_MARGIN_M = 1e-6  # the plant's no-contact shortcut keeps this much in hand for rounding


class ContactParams(NamedTuple):
    """The net's contact law for one vehicle (:func:`contact_params`); all zero: no contact.

    Attributes
    ----------
    stiffness_npm : float
        k, N/m (0 switches the contact off).
    damping_nspm : float
        c, N s/m.
    friction : float
        mu, dimensionless.
    slip_speed_mps : float
        v_s, m/s.
    """

    stiffness_npm: float
    damping_nspm: float
    friction: float
    slip_speed_mps: float


NO_CONTACT = ContactParams(0.0, 0.0, 0.0, 1.0)


def contact_params(M_11_kg: float) -> ContactParams:
    """The net's contact law (module docstring) for a vehicle of surge mass ``M_11_kg``.

    Parameters
    ----------
    M_11_kg : float
        m + X_udot, the surge entry of M = M_RB + M_A, kg.

    Returns
    -------
    ContactParams
        k, c = 2 zeta sqrt(k M_11), mu and v_s.
    """
    k = NET_STIFFNESS_NPM
    return ContactParams(
        k,
        2.0 * CONTACT_DAMPING_RATIO * math.sqrt(k * M_11_kg),
        NET_FRICTION_COEFFICIENT,
        FRICTION_SLIP_SPEED_MPS,
    )


@njit
def hull_reach_m(half_m: np.ndarray) -> float:
    """The farthest any point of the hull box lies from the CO (its half diagonal), m.

    Parameters
    ----------
    half_m : numpy.ndarray, shape (3,)
        Half extents of the hull box along x_b, y_b, z_b, m.

    Returns
    -------
    float
        sqrt(a_x^2 + a_y^2 + a_z^2), m: no contact is possible farther from the net.
    """
    return math.sqrt(half_m[0] ** 2 + half_m[1] ** 2 + half_m[2] ** 2)


@njit
def hull_contact(eta, nu, half_m, net, C, tau):
    """The net's contact wrench on the hull (module docstring), written into ``tau``.

    Parameters
    ----------
    eta : numpy.ndarray, shape (>= 6,)
        Pose [x, y, z, phi, theta, psi]: position in {n} (m), zyx Euler angles (rad).
    nu : numpy.ndarray, shape (>= 6,)
        Body velocity [u, v, w, p, q, r] in {b}, m/s and rad/s (over the ground: the net is still).
    half_m : numpy.ndarray, shape (3,)
        Half extents of the hull box, m.
    net : NetKernel
        The net (every surface the hull can touch).
    C : ContactParams
        The contact law.
    tau : numpy.ndarray, shape (6,)
        Receives the wrench [X, Y, Z, K, M, N] in {b}, N and N m (zero without contact).

    Returns
    -------
    distance_m : float
        d, the CO's distance from the nearest surface, m.
    force_n : float
        |F|, the contact force's magnitude (normal and friction), N.
    penetration_m : float
        delta, how far the hull is into the net, m (<= 0: clear).
    c0, c1, c2 : float
        The contact point (the hull's point nearest the net) in {n}, m.
    """
    for i in range(6):
        tau[i] = 0.0
    p0, p1, p2 = eta[0], eta[1], eta[2]
    q0, q1, q2 = hull_closest(p0, p1, p2, net)
    w0, w1, w2 = p0 - q0, p1 - q1, p2 - q2
    d = math.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
    if not d > 1e-9:  # no normal to push along (the CO on the surface: never at bounded penetration)
        return d, 0.0, 0.0, p0, p1, p2
    n0, n1, n2 = w0 / d, w1 / d, w2 / d
    phi, theta, psi = eta[3], eta[4], eta[5]
    cphi, sphi = math.cos(phi), math.sin(phi)
    cth, sth = math.cos(theta), math.sin(theta)
    cpsi, spsi = math.cos(psi), math.sin(psi)
    # R_nb (2.7), as frames.rotation_from_euler
    R00, R01, R02 = cpsi * cth, -spsi * cphi + cpsi * sth * sphi, spsi * sphi + cpsi * cphi * sth
    R10, R11, R12 = spsi * cth, cpsi * cphi + sphi * sth * spsi, -cpsi * sphi + sth * spsi * cphi
    R20, R21, R22 = -sth, cth * sphi, cth * cphi
    nb0 = R00 * n0 + R10 * n1 + R20 * n2  # n in {b}: R^T n
    nb1 = R01 * n0 + R11 * n1 + R21 * n2
    nb2 = R02 * n0 + R12 * n1 + R22 * n2
    delta = half_m[0] * abs(nb0) + half_m[1] * abs(nb1) + half_m[2] * abs(nb2) - d  # h(n) - d
    r0 = -half_m[0] * math.tanh(nb0 / SUPPORT_SMOOTHING)
    r1 = -half_m[1] * math.tanh(nb1 / SUPPORT_SMOOTHING)
    r2 = -half_m[2] * math.tanh(nb2 / SUPPORT_SMOOTHING)
    c0 = p0 + R00 * r0 + R01 * r1 + R02 * r2
    c1 = p1 + R10 * r0 + R11 * r1 + R12 * r2
    c2 = p2 + R20 * r0 + R21 * r1 + R22 * r2
    if delta <= 0.0:
        return d, 0.0, delta, c0, c1, c2
    u, v, w, p, q, r = nu[0], nu[1], nu[2], nu[3], nu[4], nu[5]
    vb0, vb1, vb2 = u + q * r2 - r * r1, v + r * r0 - p * r2, w + p * r1 - q * r0  # v + omega x r_c
    vc0 = R00 * vb0 + R01 * vb1 + R02 * vb2
    vc1 = R10 * vb0 + R11 * vb1 + R12 * vb2
    vc2 = R20 * vb0 + R21 * vb1 + R22 * vb2
    v_n = n0 * vc0 + n1 * vc1 + n2 * vc2  # -delta_dot
    f_n = max(0.0, C.stiffness_npm * delta - C.damping_nspm * v_n)
    t0, t1, t2 = vc0 - v_n * n0, vc1 - v_n * n1, vc2 - v_n * n2
    slide = math.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
    f_t = C.friction * f_n * math.tanh(slide / C.slip_speed_mps) / slide if slide > 1e-12 else 0.0
    F0, F1, F2 = f_n * n0 - f_t * t0, f_n * n1 - f_t * t1, f_n * n2 - f_t * t2
    Fb0 = R00 * F0 + R10 * F1 + R20 * F2  # R^T F
    Fb1 = R01 * F0 + R11 * F1 + R21 * F2
    Fb2 = R02 * F0 + R12 * F1 + R22 * F2
    tau[0], tau[1], tau[2] = Fb0, Fb1, Fb2
    tau[3], tau[4], tau[5] = r1 * Fb2 - r2 * Fb1, r2 * Fb0 - r0 * Fb2, r0 * Fb1 - r1 * Fb0
    return d, math.sqrt(F0 * F0 + F1 * F1 + F2 * F2), delta, c0, c1, c2


@njit
def may_touch(x, gate, reach_m: float, C) -> bool:
    """:func:`gated_hull_contact`'s shortcut alone, without the net: False when no contact is
    possible (contact off, or the last query proves the net out of reach), so the caller need not
    pass the net at all (the plant's RK4 stages).

    Parameters
    ----------
    x : numpy.ndarray, shape (>= 3,)
        The CO's position in {n} first, m.
    gate : numpy.ndarray, shape (5,)
        As :func:`gated_hull_contact`.
    reach_m : float
        :func:`hull_reach_m` of the hull, m.
    C : ContactParams
        The contact law.

    Returns
    -------
    bool
        Whether the net must be asked.
    """
    if not C.stiffness_npm > 0.0:
        return False
    if gate[0] == 0.0:
        return True
    g0, g1, g2 = x[0] - gate[1], x[1] - gate[2], x[2] - gate[3]
    return not math.sqrt(g0 * g0 + g1 * g1 + g2 * g2) < gate[4] - reach_m - GATE_MARGIN_M


@njit
def gated_hull_contact(eta, nu, half_m, net, C, gate, tau) -> bool:
    """:func:`hull_contact` behind an exact shortcut: the plant's hot path.

    The nearest-surface query (a mesh's is a loop over its triangles) is skipped while the CO
    is provably too far for any contact: the last query found the CO ``gate[4]`` from the net
    at ``gate[1:4]``, so by the triangle inequality the net is at least gate[4] - |p - gate[1:4]|
    away now, and no hull point reaches past :func:`hull_reach_m`. The result is the same with
    or without the shortcut.

    Parameters
    ----------
    eta, nu, half_m, net, C
        As :func:`hull_contact`.
    gate : numpy.ndarray, shape (5,)
        [valid, x, y, z of the last query (m), its distance (m)]; updated by a query.
    tau : numpy.ndarray, shape (6,)
        Receives the contact wrench in {b}, N and N m (untouched when the result is False).

    Returns
    -------
    bool
        Whether ``tau`` holds a wrench (False: no contact, nothing written).
    """
    if not may_touch(eta, gate, hull_reach_m(half_m), C):
        return False
    d, f, _, _, _, _ = hull_contact(eta, nu, half_m, net, C, tau)
    gate[0], gate[1], gate[2], gate[3], gate[4] = 1.0, eta[0], eta[1], eta[2], d
    return f > 0.0


def hull_contacts(eta: np.ndarray, nu: np.ndarray, half_m: np.ndarray, net, C: ContactParams) -> dict:
    """The contact along a trajectory: :func:`hull_contact` at each state (the metrics' record).

    Parameters
    ----------
    eta : numpy.ndarray, shape (k, 6)
        Poses in {n}, m and rad.
    nu : numpy.ndarray, shape (k, 6)
        Body velocities in {b}, m/s and rad/s.
    half_m : numpy.ndarray, shape (3,)
        Half extents of the hull box, m.
    net : NetKernel
        The net.
    C : ContactParams
        The contact law.

    Returns
    -------
    dict of numpy.ndarray
        ``force_n`` (k,), N; ``penetration_m`` (k,), m (<= 0 clear); ``point_ned_m`` (k, 3),
        the hull's point nearest the net, m.
    """
    k = len(eta)
    force, pen, point = np.zeros(k), np.zeros(k), np.zeros((k, 3))
    tau = np.empty(6)
    eta = np.ascontiguousarray(eta, float)
    nu = np.ascontiguousarray(nu, float)
    half_m = np.ascontiguousarray(half_m, float)
    for i in range(k):
        _, force[i], pen[i], c0, c1, c2 = hull_contact(eta[i], nu[i], half_m, net, C, tau)
        point[i] = c0, c1, c2
    return {"force_n": force, "penetration_m": pen, "point_ned_m": point}
