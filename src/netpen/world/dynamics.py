"""6-DOF rigid-body + hydrodynamics of an ROV in a current (the plant's hot path).

Plain functions over float64 arrays, compiled by numba (see :mod:`netpen._jit`).
State vector of the plant, x (18,): [eta (6), nu (6), n_thr (6)], where
eta = [x, y, z, phi, theta, psi] in {n}, nu = [u, v, w, p, q, r] in {b}, and
n_thr are the thrusters' normalised spin states in [-1, 1] (first-order lag
toward the commanded n). Equations of motion (2.24):

    M_RB nu_dot + C_RB(nu) nu + M_A nu_r_dot + C_A(nu_r) nu_r + D(nu_r) nu_r + g(eta) = tau

with nu_r = nu - nu_c. The water velocity v_c (current plus wave orbital
velocity, {n}) and its acceleration a_c give nu_c = R^T v_c and
nu_c_dot = R^T a_c - omega x nu_c in {b}. The added-mass part of the wave
inertia force, M_A a_c, comes with M_A nu_r_dot; the Froude-Krylov part,
rho Vol a_c = (B / g) a_c, is added on the translational DOFs (SPEC §3).

The world's plant adds two things the free rigid body (:func:`nu_dot_from_forces`, a vehicle
deep in open water) does not have:

- The sea surface. Buoyancy falls as the hull leaves the water: B is scaled by the submerged
  volume fraction of a sphere of the displaced volume (radius r_B = (3 B / (4 pi rho g))^(1/3))
  centred on the centre of buoyancy, :func:`submerged_fraction`, with the surface at the local
  wave elevation zeta (z = -zeta in {n}; z = 0 in calm water). A positively buoyant vehicle
  therefore floats with its CB at the depth where B f = W. The CB stays at r_b, and damping,
  added mass and the Froude-Krylov force are those of the submerged hull (a model of the
  vehicle below the surface, not of a planing or heaving floating body).
- The net, a compliant barrier: :mod:`netpen.world.contact` (the hull box's spring-damper and
  friction at the contact point), queried only when the hull can reach the net.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from netpen._jit import njit
from netpen.frames import eta_dot_from_nu, rotation_from_euler
from netpen.world.contact import NO_CONTACT, ContactParams, gated_hull_contact, hull_reach_m, may_touch
from netpen.world.net_kernels import NO_NET, NetKernel
from netpen.world.waves import elevation_from_terms, wave_kinematics, wave_sums_anchor, wave_sums_near


class PlantParams(NamedTuple):
    """Flat arrays the compiled plant needs; built once from a VehicleConfig.

    Matrices and vectors are in {b}, SNAME order [X Y Z K M N].

    Attributes
    ----------
    M_RB, M_A : numpy.ndarray, shape (6, 6)
        Rigid-body (2.13) and added mass matrices, kg and kg m^2.
    M_inv : numpy.ndarray, shape (6, 6)
        Inverse of M_RB + M_A.
    D_linear, D_quadratic : numpy.ndarray, shape (6,)
        Linear and quadratic damping coefficients of D(nu_r).
    weight_n, buoyancy_n : float
        W and B, N.
    r_g_m, r_b_m : numpy.ndarray, shape (3,)
        Centres of gravity and buoyancy in {b}, m.
    thruster_matrix : numpy.ndarray, shape (6, n_thrusters)
        T of tau = T f (2.29), with f in N.
    thrust_forward_n, thrust_reverse_n : float
        k of f = k |n| n for n > 0 and n < 0, N.
    thruster_time_constant_s : float
        First-order lag of the spin state toward its command, s.
    displaced_mass_kg : float
        rho * volume = B / g, kg, for the Froude-Krylov force.
    hull_half_m : numpy.ndarray, shape (3,)
        Half extents of the hull box along x_b, y_b, z_b (``[hull] size_m`` / 2), m: what meets
        the net (:mod:`netpen.world.contact`).
    buoyancy_radius_m : float
        r_B, radius of the sphere of the displaced volume B / (rho g) about the CB, m: how the
        buoyancy falls at the surface (:func:`submerged_fraction`).
    """

    M_RB: np.ndarray  # (6, 6)
    M_A: np.ndarray  # (6, 6)
    M_inv: np.ndarray  # (6, 6), inverse of M_RB + M_A
    D_linear: np.ndarray  # (6,)
    D_quadratic: np.ndarray  # (6,)
    weight_n: float
    buoyancy_n: float
    r_g_m: np.ndarray  # (3,)
    r_b_m: np.ndarray  # (3,)
    thruster_matrix: np.ndarray  # (6, n_thr): tau = T f
    thrust_forward_n: float  # k for n > 0
    thrust_reverse_n: float  # k for n < 0
    thruster_time_constant_s: float
    displaced_mass_kg: float  # rho * volume = B / g, for the Froude-Krylov force
    hull_half_m: np.ndarray  # (3,) half extents of the hull box, m
    buoyancy_radius_m: float  # r_B of the displaced-volume sphere about the CB, m


class EnvParams(NamedTuple):
    """The water around the vehicle: a constant current plus N wave components (N may be 0).

    Attributes
    ----------
    current_n : numpy.ndarray, shape (3,)
        Current velocity in {n}, m/s.
    wave_omega : numpy.ndarray, shape (N,)
        Angular frequency of each component, rad/s.
    wave_amp : numpy.ndarray, shape (N,)
        Amplitude of each component, m.
    wave_k : numpy.ndarray, shape (N,)
        Wavenumber of each component, rad/m.
    wave_phase : numpy.ndarray, shape (N,)
        Phase of each component, rad.
    wave_direction_ne : numpy.ndarray, shape (2,)
        Horizontal unit vector (north, east) the waves travel toward.
    wave_anchor : numpy.ndarray, shape (3, N)
        Scratch of :func:`rk4_advance`: the last step's waves (cos, sin, decay per component),
        so the next call continues from them (:func:`new_wave_anchor` makes both).
    wave_anchor_at : numpy.ndarray, shape (5,)
        Where and when that was: [valid, x_b m, z m, t s, t of the last direct evaluation s].
    net : NetKernel
        The net the hull can touch (default: none).
    contact : ContactParams
        Its contact law for this vehicle (default: off), :func:`netpen.world.contact.contact_params`.
    contact_gate : numpy.ndarray, shape (5,)
        Scratch of the contact's shortcut (:func:`netpen.world.contact.gated_hull_contact`):
        where the net was last measured from; :func:`new_contact_gate` makes it.
    """

    current_n: np.ndarray  # (3,) m/s in {n}
    wave_omega: np.ndarray  # (N,) rad/s
    wave_amp: np.ndarray  # (N,) m
    wave_k: np.ndarray  # (N,) rad/m
    wave_phase: np.ndarray  # (N,) rad
    wave_direction_ne: np.ndarray  # (2,) unit vector the waves travel toward
    wave_anchor: np.ndarray  # (3, N) rk4_advance's scratch: the last step's wave terms
    wave_anchor_at: np.ndarray  # (5,) [valid, x_b, z, t, t of the last direct evaluation]
    net: NetKernel = NO_NET
    contact: ContactParams = NO_CONTACT
    contact_gate: np.ndarray = np.zeros(5)  # never written while contact is off


def new_contact_gate() -> np.ndarray:
    """An empty ``contact_gate`` for :class:`EnvParams` (0: no measurement yet).

    Returns
    -------
    numpy.ndarray, shape (5,)
        [valid, x, y, z, distance].
    """
    return np.zeros(5)


REANCHOR_S = 1.0  # rk4_advance evaluates the waves directly at least this often (rounding hygiene)


def new_wave_anchor(n_components: int) -> tuple[np.ndarray, np.ndarray]:
    """Empty ``wave_anchor`` and ``wave_anchor_at`` arrays for :class:`EnvParams`.

    Parameters
    ----------
    n_components : int
        Number of wave components N.

    Returns
    -------
    anchor : numpy.ndarray, shape (3, N)
        Scratch for the wave terms.
    at : numpy.ndarray, shape (5,)
        Its position, time and validity (0: not valid yet).
    """
    return np.zeros((3, n_components)), np.zeros(5)


@njit
def water_motion(p_n: np.ndarray, t_s: float, E: EnvParams) -> tuple[np.ndarray, np.ndarray]:
    """Water velocity and acceleration at a point: the current plus the wave orbital motion.

    Parameters
    ----------
    p_n : numpy.ndarray, shape (3,)
        Point in {n}, m.
    t_s : float
        Simulation time, s.
    E : EnvParams
        The water: constant current and wave components.

    Returns
    -------
    v_c_n : numpy.ndarray, shape (3,)
        Water velocity in {n}, m/s.
    a_c_n : numpy.ndarray, shape (3,)
        Water acceleration in {n}, m/s^2 (the current is constant, so waves only).
    """
    vel, acc = wave_kinematics(
        p_n, t_s, E.wave_omega, E.wave_amp, E.wave_k, E.wave_phase, E.wave_direction_ne
    )
    return vel + E.current_n, acc


@njit
def _momenta(M: np.ndarray, nu: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """a = M11 nu1 + M12 nu2 and b = M21 nu1 + M22 nu2, the blocks of M nu used by (2.15)."""
    a = np.zeros(3)
    b = np.zeros(3)
    for i in range(3):
        for j in range(6):
            a[i] += M[i, j] * nu[j]
            b[i] += M[3 + i, j] * nu[j]
    return a, b


@njit
def coriolis_matrix(M: np.ndarray, nu: np.ndarray) -> np.ndarray:
    """Coriolis-centripetal matrix C(nu) of a mass matrix by the parameterisation (2.15).

    Skew-symmetric: C = [0, -S(a); -S(a), -S(b)] with a = M11 nu1 + M12 nu2, b = M21 nu1 + M22 nu2.

    Parameters
    ----------
    M : numpy.ndarray, shape (6, 6)
        Mass matrix (M_RB or M_A) in {b}.
    nu : numpy.ndarray, shape (6,)
        Body velocity [u, v, w, p, q, r] in {b} (nu_r for M_A), m/s and rad/s.

    Returns
    -------
    numpy.ndarray, shape (6, 6)
        C(nu) in {b}.
    """
    a, b = _momenta(M, nu)
    C = np.zeros((6, 6))
    # -S(a) and -S(b) written out: -S(v) has entries [0, v3, -v2; -v3, 0, v1; v2, -v1, 0]
    for row_off, col_off, v in ((0, 3, a), (3, 0, a), (3, 3, b)):
        C[row_off + 0, col_off + 1] = v[2]
        C[row_off + 0, col_off + 2] = -v[1]
        C[row_off + 1, col_off + 0] = -v[2]
        C[row_off + 1, col_off + 2] = v[0]
        C[row_off + 2, col_off + 0] = v[1]
        C[row_off + 2, col_off + 1] = -v[0]
    return C


@njit
def restoring_forces(
    eta: np.ndarray, weight_n: float, buoyancy_n: float, r_g: np.ndarray, r_b: np.ndarray
) -> np.ndarray:
    """Restoring forces g(eta) of (2.23), on the left-hand side of (2.24).

    Parameters
    ----------
    eta : numpy.ndarray, shape (6,)
        Pose [x, y, z, phi, theta, psi]: position in {n} (m), zyx Euler angles (rad).
    weight_n, buoyancy_n : float
        W and B, N.
    r_g, r_b : numpy.ndarray, shape (3,)
        Centres of gravity and buoyancy in {b}, m.

    Returns
    -------
    numpy.ndarray, shape (6,)
        g(eta) in {b}, N and N m.
    """
    phi, theta = eta[3], eta[4]
    sphi, cphi = math.sin(phi), math.cos(phi)
    sth, cth = math.sin(theta), math.cos(theta)
    W, B = weight_n, buoyancy_n
    xg, yg, zg = r_g[0], r_g[1], r_g[2]
    xb, yb, zb = r_b[0], r_b[1], r_b[2]
    g = np.empty(6)
    g[0] = (W - B) * sth
    g[1] = -(W - B) * cth * sphi
    g[2] = -(W - B) * cth * cphi
    g[3] = -(yg * W - yb * B) * cth * cphi + (zg * W - zb * B) * cth * sphi
    g[4] = (zg * W - zb * B) * sth + (xg * W - xb * B) * cth * cphi
    g[5] = -(xg * W - xb * B) * cth * sphi - (yg * W - yb * B) * sth
    return g


@njit
def submerged_fraction(depth_m: float, radius_m: float) -> float:
    """Submerged volume fraction of a sphere whose centre is ``depth_m`` below the surface.

    A spherical cap of height h has volume pi h^2 (3 r - h) / 3, so with h = depth + r clipped
    to [0, 2 r] the fraction is h^2 (3 r - h) / (4 r^3): 0 in the air, 1/2 with the centre on
    the surface, exactly 1 once the top is under water; its derivative is continuous.

    Parameters
    ----------
    depth_m : float
        Depth of the sphere's centre below the local surface, m (negative: above it).
    radius_m : float
        Sphere radius, m.

    Returns
    -------
    float
        The fraction in [0, 1].
    """
    h = depth_m + radius_m
    if h >= 2.0 * radius_m:
        return 1.0
    if h <= 0.0:
        return 0.0
    return h * h * (3.0 * radius_m - h) / (4.0 * radius_m**3)


@njit
def damping_forces(nu_r: np.ndarray, D_linear: np.ndarray, D_quadratic: np.ndarray) -> np.ndarray:
    """Damping D(nu_r) nu_r with D = diag(D_linear) + diag(D_quadratic * abs(nu_r)) (SPEC §2).

    Parameters
    ----------
    nu_r : numpy.ndarray, shape (6,)
        Velocity relative to the water in {b}, m/s and rad/s.
    D_linear, D_quadratic : numpy.ndarray, shape (6,)
        Linear and quadratic damping coefficients.

    Returns
    -------
    numpy.ndarray, shape (6,)
        D(nu_r) nu_r in {b}, N and N m.
    """
    return (D_linear + D_quadratic * np.abs(nu_r)) * nu_r


@njit
def coriolis_forces(M: np.ndarray, nu: np.ndarray) -> np.ndarray:
    """C(nu) nu without forming C, (2.15).

    With a = M11 nu1 + M12 nu2 and b = M21 nu1 + M22 nu2, C(nu) nu = [nu2 x a; nu1 x a + nu2 x b];
    equal to ``coriolis_matrix(M, nu) @ nu``.

    Parameters
    ----------
    M : numpy.ndarray, shape (6, 6)
        Mass matrix (M_RB or M_A) in {b}.
    nu : numpy.ndarray, shape (6,)
        Body velocity in {b} (nu_r for M_A), m/s and rad/s.

    Returns
    -------
    numpy.ndarray, shape (6,)
        C(nu) nu in {b}, N and N m.
    """
    a, b = _momenta(M, nu)
    out = np.empty(6)
    out[0] = nu[4] * a[2] - nu[5] * a[1]
    out[1] = nu[5] * a[0] - nu[3] * a[2]
    out[2] = nu[3] * a[1] - nu[4] * a[0]
    out[3] = nu[1] * a[2] - nu[2] * a[1] + nu[4] * b[2] - nu[5] * b[1]
    out[4] = nu[2] * a[0] - nu[0] * a[2] + nu[5] * b[0] - nu[3] * b[2]
    out[5] = nu[0] * a[1] - nu[1] * a[0] + nu[3] * b[1] - nu[4] * b[0]
    return out


@njit
def nu_dot_from_forces(
    eta: np.ndarray, nu: np.ndarray, tau: np.ndarray, v_c_n: np.ndarray, a_c_n: np.ndarray, P: PlantParams
) -> np.ndarray:
    """Body accelerations nu_dot from the equations of motion (2.24) in moving water.

    Includes the added-mass part of the water's acceleration and the Froude-Krylov force.

    Parameters
    ----------
    eta : numpy.ndarray, shape (6,)
        Pose [x, y, z, phi, theta, psi]: position in {n} (m), zyx Euler angles (rad).
    nu : numpy.ndarray, shape (6,)
        Body velocity [u, v, w, p, q, r] in {b}, m/s and rad/s.
    tau : numpy.ndarray, shape (6,)
        Generalized force in {b}, N and N m.
    v_c_n : numpy.ndarray, shape (3,)
        Water velocity in {n}, m/s.
    a_c_n : numpy.ndarray, shape (3,)
        Water acceleration in {n}, m/s^2.
    P : PlantParams
        The vehicle's flat plant parameters.

    Returns
    -------
    numpy.ndarray, shape (6,)
        nu_dot in {b}, m/s^2 and rad/s^2.
    """
    R_nb = rotation_from_euler(eta[3], eta[4], eta[5])
    nu_c = np.zeros(6)
    for i in range(3):
        nu_c[i] = R_nb[0, i] * v_c_n[0] + R_nb[1, i] * v_c_n[1] + R_nb[2, i] * v_c_n[2]
    nu_r = nu - nu_c
    # M_A nu_r_dot = M_A (nu_dot - nu_c_dot) with nu_c_dot = R^T a_c - omega x nu_c,
    # so the term M_A nu_c_dot moves to the right-hand side.
    a_c_b = np.zeros(3)
    for i in range(3):
        a_c_b[i] = R_nb[0, i] * a_c_n[0] + R_nb[1, i] * a_c_n[1] + R_nb[2, i] * a_c_n[2]
    nu_c_dot = np.zeros(6)
    nu_c_dot[0] = a_c_b[0] - (nu[4] * nu_c[2] - nu[5] * nu_c[1])
    nu_c_dot[1] = a_c_b[1] - (nu[5] * nu_c[0] - nu[3] * nu_c[2])
    nu_c_dot[2] = a_c_b[2] - (nu[3] * nu_c[1] - nu[4] * nu_c[0])
    rhs = (
        tau
        - coriolis_forces(P.M_RB, nu)
        - coriolis_forces(P.M_A, nu_r)
        - damping_forces(nu_r, P.D_linear, P.D_quadratic)
        - restoring_forces(eta, P.weight_n, P.buoyancy_n, P.r_g_m, P.r_b_m)
    )
    nu_dot = np.zeros(6)
    for i in range(6):
        acc = rhs[i]
        for j in range(6):
            acc += P.M_A[i, j] * nu_c_dot[j]
        rhs[i] = acc
    for i in range(3):  # Froude-Krylov: the pressure gradient that accelerates the water
        rhs[i] += P.displaced_mass_kg * a_c_b[i]
    for i in range(6):
        for j in range(6):
            nu_dot[i] += P.M_inv[i, j] * rhs[j]
    return nu_dot


@njit
def thrust_from_spin(n: np.ndarray, forward_n: float, reverse_n: float) -> np.ndarray:
    """Quadratic thrust f = k abs(n) n (Fig. 9.3), with k chosen by the sign of n.

    Parameters
    ----------
    n : numpy.ndarray, shape (n_thrusters,)
        Normalised spin states in [-1, 1].
    forward_n, reverse_n : float
        k for n >= 0 and for n < 0: the thrust at full spin, N.

    Returns
    -------
    numpy.ndarray, shape (n_thrusters,)
        Thrust of each thruster along its direction, N.
    """
    f = np.empty(n.shape[0])
    for i in range(n.shape[0]):
        k = forward_n if n[i] >= 0.0 else reverse_n
        f[i] = k * abs(n[i]) * n[i]
    return f


@njit
def plant_derivative(
    x: np.ndarray, t_s: float, n_cmd: np.ndarray, E: EnvParams, P: PlantParams
) -> np.ndarray:
    """State derivative of the plant: kinematics (2.6), kinetics (2.24), thruster lag, with the
    sea surface and the net's contact (module docstring).

    Parameters
    ----------
    x : numpy.ndarray, shape (12 + n_thrusters,)
        Plant state [eta (6), nu (6), n_thr]: pose in {n} (m, rad), body velocity in {b}
        (m/s, rad/s), normalised thruster spin states in [-1, 1].
    t_s : float
        Simulation time, s.
    n_cmd : numpy.ndarray, shape (n_thrusters,)
        Commanded normalised thruster spins in [-1, 1], held over the call.
    E : EnvParams
        The water: constant current and wave components.
    P : PlantParams
        The vehicle's flat plant parameters.

    Returns
    -------
    numpy.ndarray, shape (12 + n_thrusters,)
        x_dot: [eta_dot (m/s, rad/s), nu_dot (m/s^2, rad/s^2), n_thr_dot (1/s)].
    """
    x_dot = np.empty(x.shape[0])
    plant_derivative_into(x, t_s, n_cmd, E, P, x_dot, np.empty(18 + x.shape[0]))
    return x_dot


@njit
def _subtract_coriolis(M: np.ndarray, nu: np.ndarray, off: int, rhs: np.ndarray) -> None:
    """rhs -= C(nu) nu for the mass matrix M, nu = v[off:off + 6] (see coriolis_forces)."""
    a0 = a1 = a2 = b0 = b1 = b2 = 0.0
    for j in range(6):
        vj = nu[off + j]
        a0 += M[0, j] * vj
        a1 += M[1, j] * vj
        a2 += M[2, j] * vj
        b0 += M[3, j] * vj
        b1 += M[4, j] * vj
        b2 += M[5, j] * vj
    n0, n1, n2, n3, n4, n5 = nu[off], nu[off + 1], nu[off + 2], nu[off + 3], nu[off + 4], nu[off + 5]
    rhs[0] -= n4 * a2 - n5 * a1
    rhs[1] -= n5 * a0 - n3 * a2
    rhs[2] -= n3 * a1 - n4 * a0
    rhs[3] -= n1 * a2 - n2 * a1 + n4 * b2 - n5 * b1
    rhs[4] -= n2 * a0 - n0 * a2 + n5 * b0 - n3 * b2
    rhs[5] -= n0 * a1 - n1 * a0 + n3 * b1 - n4 * b0


@njit
def plant_derivative_into(
    x: np.ndarray,
    t_s: float,
    n_cmd: np.ndarray,
    E: EnvParams,
    P: PlantParams,
    out: np.ndarray,
    ws: np.ndarray,
) -> None:
    """State derivative of the plant into ``out`` without temporaries (the hot path).

    The same equations as eta_dot_from_nu (2.6), water_motion, nu_dot_from_forces (2.24)
    with Froude-Krylov, thrust_from_spin and the first-order thruster lag, written out
    in scalars: small-array allocations, not arithmetic, are what a plant step costs. Then
    the world's two additions (module docstring): the buoyancy of the submerged fraction
    (:func:`submerged_fraction` at the local wave surface) and the net's contact wrench
    (:func:`netpen.world.contact.gated_hull_contact`).

    Parameters
    ----------
    x : numpy.ndarray, shape (12 + n_thrusters,)
        Plant state [eta (6), nu (6), n_thr]: pose in {n} (m, rad), body velocity in {b}
        (m/s, rad/s), normalised thruster spin states in [-1, 1].
    t_s : float
        Simulation time, s.
    n_cmd : numpy.ndarray, shape (n_thrusters,)
        Commanded normalised thruster spins in [-1, 1], held over the call.
    E : EnvParams
        The water: constant current and wave components.
    P : PlantParams
        The vehicle's flat plant parameters.
    out : numpy.ndarray, shape (12 + n_thrusters,)
        Receives x_dot, as :func:`plant_derivative` returns it.
    ws : numpy.ndarray, shape (18 + len(x),)
        Scratch space, overwritten.
    """
    dn = E.wave_direction_ne
    terms = np.empty((3, E.wave_omega.shape[0]))
    waves = wave_sums_anchor(
        terms, dn[0] * x[0] + dn[1] * x[1], max(x[2], 0.0), t_s, E.wave_omega, E.wave_amp, E.wave_k,
        E.wave_phase,
    )  # fmt: skip
    touching = gated_hull_contact(x, x[6:12], P.hull_half_m, E.net, E.contact, E.contact_gate, ws[12:18])
    wet = buoyancy_fraction(x, elevation_from_terms(terms, E.wave_amp), P)
    _plant_derivative_with_waves(x, n_cmd, E.current_n, dn, P, out, ws, waves, wet, touching)


@njit
def buoyancy_fraction(x: np.ndarray, zeta_m: float, P: PlantParams) -> float:
    """The submerged fraction of the displaced-volume sphere about the CB (:func:`submerged_fraction`).

    Parameters
    ----------
    x : numpy.ndarray, shape (>= 6,)
        Pose [x, y, z, phi, theta, psi] first: position in {n} (m), zyx Euler angles (rad).
    zeta_m : float
        Surface elevation above the vehicle, m (positive up; 0 in calm water).
    P : PlantParams
        The vehicle (r_b and r_B).

    Returns
    -------
    float
        f in [0, 1]: B is scaled by it.
    """
    sphi, cphi = math.sin(x[3]), math.cos(x[3])
    sth, cth = math.sin(x[4]), math.cos(x[4])
    # depth of the CB, z + (R_nb r_b)_z with the last row of R_nb (2.7), below the surface z = -zeta
    z_cb = x[2] - sth * P.r_b_m[0] + cth * sphi * P.r_b_m[1] + cth * cphi * P.r_b_m[2]
    return submerged_fraction(z_cb + zeta_m, P.buoyancy_radius_m)


@njit
def _surface_reach_m(E: EnvParams, P: PlantParams) -> float:
    """The CO depth below which the buoyancy sphere is under water whatever the waves: no crest
    rises above sum(a), and the CB lies within |r_b| of the CO (deeper, f = 1 and zeta is moot)."""
    bound = math.sqrt(P.r_b_m[0] ** 2 + P.r_b_m[1] ** 2 + P.r_b_m[2] ** 2) + P.buoyancy_radius_m
    for i in range(E.wave_amp.shape[0]):
        bound += abs(E.wave_amp[i])
    return bound


@njit
def _plant_derivative_with_waves(x, n_cmd, current_n, dn, P, out, ws, waves, wet, touching) -> None:
    """:func:`plant_derivative_into` given the wave sums at the vehicle (waves.wave_sums), the
    submerged fraction of the buoyancy (:func:`buoyancy_fraction`) and, when
    ``touching``, the net's contact wrench in ws[12:18] (contact.gated_hull_contact). It takes
    the current and the waves' direction, not EnvParams: passing the net into every stage
    costs more than the stage itself."""
    phi, theta, psi = x[3], x[4], x[5]
    cphi, sphi = math.cos(phi), math.sin(phi)
    cth, sth = math.cos(theta), math.sin(theta)
    cpsi, spsi = math.cos(psi), math.sin(psi)
    tth = math.tan(theta)
    # R_nb (2.7) and T_Theta (2.8), as in frames.py
    R00, R01, R02 = cpsi * cth, -spsi * cphi + cpsi * sth * sphi, spsi * sphi + cpsi * cphi * sth
    R10, R11, R12 = spsi * cth, cpsi * cphi + sphi * sth * spsi, -cpsi * sphi + sth * spsi * cphi
    R20, R21, R22 = -sth, cth * sphi, cth * cphi
    u, v, w, p, q, r = x[6], x[7], x[8], x[9], x[10], x[11]
    out[0] = R00 * u + R01 * v + R02 * w  # (2.6)
    out[1] = R10 * u + R11 * v + R12 * w
    out[2] = R20 * u + R21 * v + R22 * w
    out[3] = p + sphi * tth * q + cphi * tth * r
    out[4] = cphi * q - sphi * r
    out[5] = sphi / cth * q + cphi / cth * r
    # the water: current plus wave orbital motion at the vehicle (waves.wave_sums)
    u_h, vz, a_h, az = waves
    vc0, vc1, vc2 = u_h * dn[0] + current_n[0], u_h * dn[1] + current_n[1], vz + current_n[2]
    ac0, ac1, ac2 = a_h * dn[0], a_h * dn[1], az
    # nu_c = R^T v_c; nu_r = nu - nu_c (in ws[0:6]); a_c in {b}; nu_c_dot = R^T a_c - omega x nu_c
    c0 = R00 * vc0 + R10 * vc1 + R20 * vc2
    c1 = R01 * vc0 + R11 * vc1 + R21 * vc2
    c2 = R02 * vc0 + R12 * vc1 + R22 * vc2
    nu_r = ws
    nu_r[0], nu_r[1], nu_r[2], nu_r[3], nu_r[4], nu_r[5] = u - c0, v - c1, w - c2, p, q, r
    ab0 = R00 * ac0 + R10 * ac1 + R20 * ac2
    ab1 = R01 * ac0 + R11 * ac1 + R21 * ac2
    ab2 = R02 * ac0 + R12 * ac1 + R22 * ac2
    ncd0 = ab0 - (q * c2 - r * c1)
    ncd1 = ab1 - (r * c0 - p * c2)
    ncd2 = ab2 - (p * c1 - q * c0)
    # thrust: f = k |n| n (Fig. 9.3), tau = T f
    rhs = ws[6:12]
    n_thr = x.shape[0] - 12
    for i in range(6):
        acc = 0.0
        for j in range(n_thr):
            nj = x[12 + j]
            k = P.thrust_forward_n if nj >= 0.0 else P.thrust_reverse_n
            acc += P.thruster_matrix[i, j] * (k * abs(nj) * nj)
        rhs[i] = acc
    # (2.24): M nu_dot = tau - C_RB(nu) nu - C_A(nu_r) nu_r - D(nu_r) nu_r - g(eta) + M_A nu_c_dot + FK
    _subtract_coriolis(P.M_RB, x, 6, rhs)
    _subtract_coriolis(P.M_A, nu_r, 0, rhs)
    for i in range(6):
        rhs[i] -= (P.D_linear[i] + P.D_quadratic[i] * abs(nu_r[i])) * nu_r[i]
    xg, yg, zg = P.r_g_m[0], P.r_g_m[1], P.r_g_m[2]
    xb, yb, zb = P.r_b_m[0], P.r_b_m[1], P.r_b_m[2]
    W, B = P.weight_n, P.buoyancy_n * wet  # the buoyancy of the submerged part
    rhs[0] -= (W - B) * sth  # g(eta) of (2.23)
    rhs[1] -= -(W - B) * cth * sphi
    rhs[2] -= -(W - B) * cth * cphi
    rhs[3] -= -(yg * W - yb * B) * cth * cphi + (zg * W - zb * B) * cth * sphi
    rhs[4] -= (zg * W - zb * B) * sth + (xg * W - xb * B) * cth * cphi
    rhs[5] -= -(xg * W - xb * B) * cth * sphi - (yg * W - yb * B) * sth
    for i in range(6):
        rhs[i] += P.M_A[i, 0] * ncd0 + P.M_A[i, 1] * ncd1 + P.M_A[i, 2] * ncd2
    m_fk = P.displaced_mass_kg  # Froude-Krylov: the pressure gradient that accelerates the water
    rhs[0] += m_fk * ab0
    rhs[1] += m_fk * ab1
    rhs[2] += m_fk * ab2
    if touching:  # the net pushing back (contact.py); nothing is added while clear of it
        for i in range(6):
            rhs[i] += ws[12 + i]
    for i in range(6):
        acc = 0.0
        for j in range(6):
            acc += P.M_inv[i, j] * rhs[j]
        out[6 + i] = acc
    for i in range(n_thr):
        out[12 + i] = (n_cmd[i] - x[12 + i]) / P.thruster_time_constant_s


@njit
def rk4_advance(
    x: np.ndarray, t0_s: float, n_cmd: np.ndarray, E: EnvParams, dt_s: float, steps: int, P: PlantParams
) -> np.ndarray:
    """Advance the plant by ``steps`` fixed RK4 steps of ``dt_s`` with the command held.

    Parameters
    ----------
    x : numpy.ndarray, shape (12 + n_thrusters,)
        Plant state [eta (6), nu (6), n_thr]: pose in {n} (m, rad), body velocity in {b}
        (m/s, rad/s), normalised thruster spin states in [-1, 1].
    t0_s : float
        Simulation time at ``x``, s.
    n_cmd : numpy.ndarray, shape (n_thrusters,)
        Commanded normalised thruster spins in [-1, 1], held over the call.
    E : EnvParams
        The water: constant current and wave components.
    dt_s : float
        Step length, s.
    steps : int
        Number of steps.
    P : PlantParams
        The vehicle's flat plant parameters.

    Returns
    -------
    numpy.ndarray, shape (12 + n_thrusters,)
        The state at t0_s + steps * dt_s; ``x`` is not modified.
    """
    n = x.shape[0]
    x = x.copy()
    k1, k2, k3, k4, xt = np.empty(n), np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    ws = np.empty(18 + n)
    # The waves are evaluated directly at most once per REANCHOR_S (and whenever time went
    # back); every other stage is within a step of the last first stage, where
    # waves.wave_sums_near gives the same sums (to rounding) from that anchor without
    # transcendental calls, and each step's first stage moves the anchor on (kept in E
    # between calls).
    omega, amp, k, phase, dn = E.wave_omega, E.wave_amp, E.wave_k, E.wave_phase, E.wave_direction_ne
    anchor, at = E.wave_anchor, E.wave_anchor_at
    stage = np.empty_like(anchor)  # the terms at stages 2-4
    surface_reach = _surface_reach_m(E, P)  # deeper than this the surface does not matter
    net, C, gate, current_n = E.net, E.contact, E.contact_gate, E.current_n
    reach = hull_reach_m(P.hull_half_m)
    tau_c = ws[12:18]
    h = 0.5 * dt_s
    for i in range(steps):
        t = t0_s + i * dt_s
        x_b, z = dn[0] * x[0] + dn[1] * x[1], max(x[2], 0.0)
        if at[0] == 0.0 or t < at[3] or t - at[4] >= REANCHOR_S:
            waves = wave_sums_anchor(anchor, x_b, z, t, omega, amp, k, phase)
            at[0], at[4] = 1.0, t
        else:
            waves = wave_sums_near(anchor, anchor, x_b - at[1], z - at[2], t - at[3], omega, k)
        at[1], at[2], at[3] = x_b, z, t
        x_b0, z0 = x_b, z  # the stages below are relative to this step's anchor
        wet = buoyancy_fraction(x, elevation_from_terms(anchor, amp), P) if x[2] <= surface_reach else 1.0
        touching = may_touch(x, gate, reach, C) and gated_hull_contact(
            x, x[6:12], P.hull_half_m, net, C, gate, tau_c
        )
        _plant_derivative_with_waves(x, n_cmd, current_n, dn, P, k1, ws, waves, wet, touching)
        for j in range(n):
            xt[j] = x[j] + h * k1[j]
        waves = wave_sums_near(
            anchor, stage, dn[0] * xt[0] + dn[1] * xt[1] - x_b0, max(xt[2], 0.0) - z0, h, omega, k
        )
        wet = buoyancy_fraction(xt, elevation_from_terms(stage, amp), P) if xt[2] <= surface_reach else 1.0
        touching = may_touch(xt, gate, reach, C) and gated_hull_contact(
            xt, xt[6:12], P.hull_half_m, net, C, gate, tau_c
        )
        _plant_derivative_with_waves(xt, n_cmd, current_n, dn, P, k2, ws, waves, wet, touching)
        for j in range(n):
            xt[j] = x[j] + h * k2[j]
        waves = wave_sums_near(
            anchor, stage, dn[0] * xt[0] + dn[1] * xt[1] - x_b0, max(xt[2], 0.0) - z0, h, omega, k
        )
        wet = buoyancy_fraction(xt, elevation_from_terms(stage, amp), P) if xt[2] <= surface_reach else 1.0
        touching = may_touch(xt, gate, reach, C) and gated_hull_contact(
            xt, xt[6:12], P.hull_half_m, net, C, gate, tau_c
        )
        _plant_derivative_with_waves(xt, n_cmd, current_n, dn, P, k3, ws, waves, wet, touching)
        for j in range(n):
            xt[j] = x[j] + dt_s * k3[j]
        waves = wave_sums_near(
            anchor, stage, dn[0] * xt[0] + dn[1] * xt[1] - x_b0, max(xt[2], 0.0) - z0, dt_s, omega, k
        )
        wet = buoyancy_fraction(xt, elevation_from_terms(stage, amp), P) if xt[2] <= surface_reach else 1.0
        touching = may_touch(xt, gate, reach, C) and gated_hull_contact(
            xt, xt[6:12], P.hull_half_m, net, C, gate, tau_c
        )
        _plant_derivative_with_waves(xt, n_cmd, current_n, dn, P, k4, ws, waves, wet, touching)
        for j in range(n):
            x[j] = x[j] + (dt_s / 6.0) * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
    return x


@njit
def rk4_advance_forced(
    eta: np.ndarray,
    nu: np.ndarray,
    tau: np.ndarray,
    v_c_n: np.ndarray,
    dt_s: float,
    steps: int,
    P: PlantParams,
) -> np.ndarray:
    """RK4 of the 12-state rigid body under a constant generalized force (no thrusters, no waves).

    Parameters
    ----------
    eta : numpy.ndarray, shape (6,)
        Pose [x, y, z, phi, theta, psi]: position in {n} (m), zyx Euler angles (rad).
    nu : numpy.ndarray, shape (6,)
        Body velocity in {b}, m/s and rad/s.
    tau : numpy.ndarray, shape (6,)
        Generalized force held constant, in {b}, N and N m.
    v_c_n : numpy.ndarray, shape (3,)
        Constant current in {n}, m/s.
    dt_s : float
        Step length, s.
    steps : int
        Number of steps.
    P : PlantParams
        The vehicle's flat plant parameters.

    Returns
    -------
    numpy.ndarray, shape (12,)
        [eta, nu] after ``steps * dt_s`` seconds.
    """
    y = np.empty(12)
    y[0:6] = eta
    y[6:12] = nu
    for _ in range(steps):
        k1 = _forced_derivative(y, tau, v_c_n, P)
        k2 = _forced_derivative(y + 0.5 * dt_s * k1, tau, v_c_n, P)
        k3 = _forced_derivative(y + 0.5 * dt_s * k2, tau, v_c_n, P)
        k4 = _forced_derivative(y + dt_s * k3, tau, v_c_n, P)
        y = y + (dt_s / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return y


@njit
def _forced_derivative(y: np.ndarray, tau: np.ndarray, v_c_n: np.ndarray, P: PlantParams):
    out = np.empty(12)
    out[0:6] = eta_dot_from_nu(y[0:6], y[6:12])
    out[6:12] = nu_dot_from_forces(y[0:6], y[6:12], tau, v_c_n, np.zeros(3), P)
    return out
