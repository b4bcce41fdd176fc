"""Navigation that survives a real DVL on a real net (the thesis's future work 13.1).

Per ping:
1. Sanitise: a beam with a non-finite range is invalid whatever its flag says; a
   message whose timestamp or content repeats is a frozen device.
2. Gate each beam against the range the current estimate predicts (plane at
   distance d with normal n): jumps and early fish echoes fall outside the gate.
   Without a trusted estimate (acquisition, or "lost") only clean pings
   initialise the filter: four beams whose fit residual is small, confirmed by
   a second clean ping that agrees in distance and heading. (With four beams and
   three plane parameters the residual has one degree of freedom, so a single
   bad beam cannot be told from the others within one ping; and a school of
   fish can, now and then, echo like a plane on one ping but not on two.)
   When the filter has had no accepted fit for ``reinit_after_s`` while clean
   pings agree among themselves on another plane, it re-initialises there: a
   filter locked on a wrong plane rejects the true returns, and this frees it.
3. Fit the plane through the accepted beams ((6.2)-(6.11)).

Between and through pings a Kalman filter carries the net-relative state:
distance d (propagated with the DVL velocity projected on the net normal, so
it coasts through lost pings), net-normal heading psi_n (random walk), and the
body velocity (random walk, updated with the DVL velocity weighted by the
device's figure of merit). Innovation gates reject what the beam gate missed.

It reports its own health: beams in use, time since the last good fit, the
count of rejected beams and a status ("ok", "coasting", "lost", "dvl_frozen").

The filter is written once, as compiled functions (:func:`nav_predict`,
:func:`nav_update`, :func:`nav_status`) over the parameters record
:class:`EstimatorParams` and a state array whose every slot has a name
(``N[N_D]`` is the distance); :class:`NetStateEstimator` owns one such state, and
the compiled engine runs the same functions.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from netpen._jit import njit
from netpen.brain.navigation import (
    NetEstimate,
    fit_plane_coefficients,
    plane_distance_m,
    plane_net_heading_rad,
)
from netpen.dvl_geometry import DvlGeometry, beam_points_d
from netpen.frames import rotation_from_euler, wrap_angle
from netpen.messages import DvlMessage


class EstimatorParams(NamedTuple):
    """Tuning of the net-relative navigation filter (:func:`nav_update`).

    Attributes
    ----------
    range_sigma_m : float
        Expected beam range noise (1 sigma), m.
    beam_gate_m : float
        A beam whose range differs from the predicted one by more than max(gate, 4 sigma), m,
        is rejected.
    fit_residual_gate_m : float
        Acquisition: a 4-beam fit whose worst residual is within this, m, is a clean ping.
    distance_process_mps : float
        Random-walk intensity of d beyond the velocity model, m/sqrt(s).
    heading_process_radps : float
        Random walk of the net heading psi_n (corners, curvature), rad/sqrt(s).
    velocity_process_mps2 : float
        Random walk of the velocity state, m/s/sqrt(s).
    coast_limit_s : float
        Without an accepted fit for longer than this, s, the status is "lost".
    frozen_pings : int
        Identical messages in a row that mark the device frozen.
    failed_beam_pings : int
        A beam rejected this many pings in a row is reported failed.
    stuck_pings : int
        A beam whose range repeats exactly this many pings is stuck.
    confirm_within_s : float
        A clean ping confirms a candidate plane at most this old, s ...
    confirm_distance_m : float
        ... when their distances agree within this, m ...
    confirm_heading_rad : float
        ... and their net headings within this, rad.
    reinit_after_s : float
        Without an accepted fit for this long, s, a confirmed clean plane re-initialises the filter.
    """

    range_sigma_m: float = 0.03  # expected beam range noise (1 sigma)
    beam_gate_m: float = 0.3  # |measured - predicted| beyond max(gate, 4 sigma): rejected
    fit_residual_gate_m: float = 0.05  # acquisition: a 4-beam fit this good initialises
    distance_process_mps: float = 0.05  # random-walk intensity of d beyond the velocity model
    heading_process_radps: float = 0.05  # random walk of the net heading (corners, curvature)
    velocity_process_mps2: float = 0.2
    coast_limit_s: float = 10.0  # without a good fit for longer: "lost"
    frozen_pings: int = 3  # identical messages in a row: the device is frozen
    failed_beam_pings: int = 25  # a beam rejected this many pings in a row is reported failed
    stuck_pings: int = 3  # a beam whose range repeats exactly this many pings is stuck
    confirm_within_s: float = 2.0  # a clean ping confirms a candidate plane this recent ...
    confirm_distance_m: float = 0.25  # ... when their distances agree this well ...
    confirm_heading_rad: float = math.radians(8.0)  # ... and their net headings this well
    reinit_after_s: float = 3.0


# -- the state: one float array, a name for every slot ------------------------------------------
(
    N_D, N_PD, N_PSI, N_PPSI, N_NX, N_NY, N_NZ, N_HAVE_NORMAL, N_VX, N_VY, N_VZ, N_PVX, N_PVY, N_PVZ,
    N_T, N_TFIT, N_BEAMS, N_REJECTED, N_CAND_T, N_CAND_D, N_CAND_PSI, N_HAVE_CAND, N_REINIT, N_RAW_D,
    N_KEY_T, N_KEY_REPEATS, N_FROZEN, N_NAN_MESSAGES,
) = range(28)  # fmt: skip
N_REPEATS = 28  # exact repeats of each beam's range [4]
N_LAST = 32  # the last ranges [4]
N_REJECT_RUN = 36  # pings in a row each beam was gated out [4]
N_KEY_RANGES = 40  # the last message's ranges, NaN as -1, to tell a frozen device [4]
N_SIZE = 44
NAV_SEARCHING, NAV_OK, NAV_LOST, NAV_COASTING, NAV_FROZEN = 1, 2, 3, 4, 5
FRESH_FIT_S = 0.5  # an estimate whose last accepted fit is younger than this is "fresh"
NAV_STATUS = ("", "searching", "ok", "lost", "coasting", "dvl_frozen")  # by code


def initial_state() -> np.ndarray:
    """A filter state that has seen nothing: distance, heading and times NaN, unit variances.

    Returns
    -------
    numpy.ndarray, shape (N_SIZE,)
        The state array; slots named by the ``N_*`` constants.
    """
    N = np.zeros(N_SIZE)
    N[N_D] = N[N_PSI] = N[N_T] = N[N_RAW_D] = N[N_KEY_T] = math.nan
    N[N_PD] = N[N_PPSI] = 1.0
    N[N_PVX] = N[N_PVY] = N[N_PVZ] = 1.0
    N[N_TFIT] = -math.inf
    N[N_LAST : N_LAST + 4] = math.nan
    N[N_KEY_RANGES : N_KEY_RANGES + 4] = math.nan
    return N


@njit
def nav_status(N, t, prm) -> int:
    """The filter's health at time ``t``, a ``NAV_*`` code.

    Parameters
    ----------
    N : numpy.ndarray, shape (N_SIZE,)
        Filter state.
    t : float
        Time, s.
    prm : EstimatorParams
        Tuning (``coast_limit_s``).

    Returns
    -------
    int
        NAV_FROZEN, NAV_SEARCHING (no estimate), NAV_LOST (no fit for longer than
        ``coast_limit_s``), NAV_OK (a fit within 1 s) or NAV_COASTING.
    """
    if N[N_FROZEN] > 0:
        return NAV_FROZEN
    if not math.isfinite(N[N_D]):
        return NAV_SEARCHING
    age = t - N[N_TFIT]
    if age > prm.coast_limit_s:
        return NAV_LOST
    return NAV_OK if age < 1.0 else NAV_COASTING


@njit
def nav_predict(N, t, yaw, prm) -> None:
    """Propagate d with the velocity estimate projected on the net normal (coasting), in place.

    d decreases by dt times the horizontal velocity toward the net, (v_x cos(psi_n - psi) +
    v_y sin(psi_n - psi)); the variances grow with the process noises.

    Parameters
    ----------
    N : numpy.ndarray, shape (N_SIZE,)
        Filter state, modified in place.
    t : float
        Time to propagate to, s.
    yaw : float
        Vehicle heading psi, rad, NED.
    prm : EstimatorParams
        Process noises.
    """
    if math.isnan(N[N_T]):
        N[N_T] = t
        return
    dt = t - N[N_T]
    N[N_T] = t
    if dt <= 0:
        return
    if math.isfinite(N[N_D]):
        rel = N[N_PSI] - yaw
        v_toward = N[N_VX] * math.cos(rel) + N[N_VY] * math.sin(rel)
        N[N_D] -= dt * v_toward
        N[N_PD] += dt * (prm.distance_process_mps**2 + N[N_PVX] + N[N_PVY])
        N[N_PPSI] += dt * prm.heading_process_radps**2
    for i in range(3):
        N[N_PVX + i] += dt * prm.velocity_process_mps2**2


@njit
def _accept(N, t, b, c, R) -> None:
    norm = math.sqrt(1.0 + b * b + c * c)
    m0, m1, m2 = 1.0 / norm, -b / norm, -c / norm  # -n^d / |n^d|
    for i in range(3):
        N[N_NX + i] = R[i, 0] * m0 + R[i, 1] * m1 + R[i, 2] * m2
    N[N_HAVE_NORMAL] = 1.0
    N[N_TFIT] = t


@njit
def _is_repeat(N, t, ranges, prm) -> bool:
    """A message identical to the last one (time and ranges) carries nothing new; three in a
    row is a frozen device."""
    same = t == N[N_KEY_T]
    for j in range(4):
        key = ranges[j] if math.isfinite(ranges[j]) else -1.0
        same = same and key == N[N_KEY_RANGES + j]
        N[N_KEY_RANGES + j] = key
    N[N_KEY_T] = t
    N[N_KEY_REPEATS] = N[N_KEY_REPEATS] + 1.0 if same else 0.0
    N[N_FROZEN] = 1.0 if N[N_KEY_REPEATS] >= prm.frozen_pings else 0.0
    return same


@njit
def nav_update(N, t, ranges, valid_in, velocity_valid, velocity, fom, roll, pitch, yaw, prm, unit_beams,
               beam_vectors, cos_gamma, p_dvl) -> None:  # fmt: skip
    """One DVL ping: sanitise, gate the beams, (re)initialise or update the filter, in place.

    A message identical to the last one is skipped (and counts toward "frozen"); a non-finite
    or exactly repeating range invalidates a beam; the velocity is a per-axis Kalman update
    weighted by the figure of merit (5-sigma gate); beams are gated against the range the
    estimate predicts; a clean 4-beam ping confirmed by the previous clean one (re)initialises;
    otherwise the plane fit of the accepted beams ((6.2)-(6.11)) updates d and psi_n behind a
    5-sigma innovation gate.

    Parameters
    ----------
    N : numpy.ndarray, shape (N_SIZE,)
        Filter state, modified in place.
    t : float
        Time of the ping, s.
    ranges : numpy.ndarray, shape (4,)
        Slant range of each beam, m (NaN: no return).
    valid_in : numpy.ndarray of bool, shape (4,)
        The device's beam-valid flags.
    velocity_valid : bool
        The device's velocity-valid flag.
    velocity : numpy.ndarray, shape (3,)
        Velocity measured by the DVL, m/s, DVL frame {d}.
    fom : float
        Figure of merit of the velocity (1 sigma), m/s.
    roll, pitch, yaw : float
        Vehicle attitude phi, theta, psi, rad (zyx Euler, {b} relative to NED).
    prm : EstimatorParams
        Tuning.
    unit_beams : numpy.ndarray, shape (4, 3)
        Unit beam directions in {d}.
    beam_vectors : numpy.ndarray, shape (4, 3)
        Beam directions scaled to unit boresight component (6.1), {d}.
    cos_gamma : float
        cos of the beam tilt gamma from the boresight.
    p_dvl : tuple of float
        Position of the DVL in {b}, m.
    """
    if _is_repeat(N, t, ranges, prm):
        return  # a repeated message carries no new information
    nav_predict(N, t, yaw, prm)
    valid = np.empty(4, np.bool_)
    nan_flagged = False
    for j in range(4):
        nan_flagged = nan_flagged or (valid_in[j] and not math.isfinite(ranges[j]))
        v = valid_in[j] and math.isfinite(ranges[j])  # trust the data, not the flag
        same = v and ranges[j] == N[N_LAST + j]  # real returns carry noise: a repeat is stuck
        N[N_REPEATS + j] = N[N_REPEATS + j] + 1 if same else 0.0
        N[N_LAST + j] = ranges[j]
        valid[j] = v and N[N_REPEATS + j] < prm.stuck_pings
    if nan_flagged:
        N[N_NAN_MESSAGES] += 1.0
    R = rotation_from_euler(roll, pitch, yaw)
    # velocity: a Kalman update per axis weighted by the figure of merit, 5-sigma gate
    if (
        velocity_valid
        and math.isfinite(velocity[0])
        and math.isfinite(velocity[1])
        and math.isfinite(velocity[2])
    ):
        r = max(fom if math.isfinite(fom) else 0.01, 0.003) ** 2
        for i in range(3):
            innov = velocity[i] - N[N_VX + i]
            if innov**2 <= 25.0 * (N[N_PVX + i] + r):
                k = N[N_PVX + i] / (N[N_PVX + i] + r)
                N[N_VX + i] = N[N_VX + i] + k * innov
                N[N_PVX + i] = (1.0 - k) * N[N_PVX + i]
    points = beam_points_d(ranges, beam_vectors, cos_gamma)
    n_valid = 0
    for j in range(4):
        n_valid += valid[j]
    if n_valid >= 3:  # the thesis's plain fit over every valid beam, for comparison
        b, c, d = fit_plane_coefficients(points, valid)
        N[N_RAW_D] = plane_distance_m(b, c, d, p_dvl)
    else:
        N[N_RAW_D] = math.nan
    # gate each beam against the range the estimate predicts
    accepted = valid.copy()
    initialised = math.isfinite(N[N_D])
    if initialised and N[N_HAVE_NORMAL] > 0 and nav_status(N, N[N_T], prm) != NAV_LOST:
        h = math.hypot(N[N_NX], N[N_NY])
        n0, n1, n2 = h * math.cos(N[N_PSI]), h * math.sin(N[N_PSI]), N[N_NZ]
        q0 = R[0, 0] * p_dvl[0] + R[0, 1] * p_dvl[1] + R[0, 2] * p_dvl[2]
        q1 = R[1, 0] * p_dvl[0] + R[1, 1] * p_dvl[1] + R[1, 2] * p_dvl[2]
        q2 = R[2, 0] * p_dvl[0] + R[2, 1] * p_dvl[1] + R[2, 2] * p_dvl[2]
        lever = q0 * n0 + q1 * n1 + q2 * n2
        gate = max(prm.beam_gate_m, 4.0 * math.sqrt(prm.range_sigma_m**2 + N[N_PD]))
        for j in range(4):
            if not valid[j]:
                continue
            u0 = R[0, 0] * unit_beams[j, 0] + R[0, 1] * unit_beams[j, 1] + R[0, 2] * unit_beams[j, 2]
            u1 = R[1, 0] * unit_beams[j, 0] + R[1, 1] * unit_beams[j, 1] + R[1, 2] * unit_beams[j, 2]
            u2 = R[2, 0] * unit_beams[j, 0] + R[2, 1] * unit_beams[j, 1] + R[2, 2] * unit_beams[j, 2]
            cos_inc = u0 * n0 + u1 * n1 + u2 * n2
            if cos_inc <= 0.05:
                continue
            predicted = (N[N_D] - lever) / cos_inc
            if abs(ranges[j] - predicted) > gate / cos_inc:
                accepted[j] = False
    n_acc = 0
    for j in range(4):
        n_acc += accepted[j]
        N[N_REJECT_RUN + j] = N[N_REJECT_RUN + j] + 1.0 if (valid[j] and not accepted[j]) else 0.0
    N[N_REJECTED] += n_valid - n_acc
    # a clean 4-beam ping, confirmed by the last clean one, (re)initialises
    confirmed = False
    cb = cc = cd = cdist = cpsi = 0.0
    if n_valid == 4:
        cb, cc, cd = fit_plane_coefficients(points, valid)
        worst = 0.0
        for j in range(4):
            worst = max(worst, abs(points[j, 0] - (cb * points[j, 1] + cc * points[j, 2] + cd)))
        if worst <= prm.fit_residual_gate_m:
            cdist, cpsi = plane_distance_m(cb, cc, cd, p_dvl), plane_net_heading_rad(cb, cc, R)
            confirmed = (
                N[N_HAVE_CAND] > 0
                and t - N[N_CAND_T] <= prm.confirm_within_s
                and abs(cdist - N[N_CAND_D]) <= prm.confirm_distance_m
                and abs(wrap_angle(cpsi - N[N_CAND_PSI])) <= prm.confirm_heading_rad
            )
            N[N_CAND_T], N[N_CAND_D], N[N_CAND_PSI], N[N_HAVE_CAND] = t, cdist, cpsi, 1.0
    acquiring = not initialised or nav_status(N, t, prm) == NAV_LOST
    stale = t - N[N_TFIT] > prm.reinit_after_s
    if confirmed and (acquiring or stale):
        if initialised:
            N[N_REINIT] += 1.0
        N[N_D], N[N_PSI] = cdist, cpsi
        N[N_PD], N[N_PPSI] = prm.range_sigma_m**2, (prm.range_sigma_m / 0.7) ** 2
        N[N_BEAMS] = 4.0
        _accept(N, t, cb, cc, R)
        return
    if acquiring or n_acc < 3:
        N[N_BEAMS] = n_acc if not acquiring else 0.0
        return
    b, c, d = fit_plane_coefficients(points, accepted)
    d_meas, psi_meas = plane_distance_m(b, c, d, p_dvl), plane_net_heading_rad(b, c, R)
    N[N_BEAMS] = n_acc
    # three beams fix the plane with no redundancy: half the weight (~1.4 m baseline)
    r_d = prm.range_sigma_m**2 * (2.0 if n_acc == 3 else 1.0)
    r_psi = (prm.range_sigma_m / 0.7) ** 2 * (2.0 if n_acc == 3 else 1.0)
    innov_d = d_meas - N[N_D]
    innov_psi = wrap_angle(psi_meas - N[N_PSI])
    if not (innov_d**2 <= 25.0 * (N[N_PD] + r_d) and innov_psi**2 <= 25.0 * (N[N_PPSI] + r_psi)):
        N[N_REJECTED] += n_acc  # a fit a bad beam tilted: not this net
        return
    k = N[N_PD] / (N[N_PD] + r_d)
    N[N_D] += k * innov_d
    N[N_PD] *= 1.0 - k
    k = N[N_PPSI] / (N[N_PPSI] + r_psi)
    N[N_PSI] = wrap_angle(N[N_PSI] + k * innov_psi)
    N[N_PPSI] *= 1.0 - k
    _accept(N, t, b, c, R)


class NetStateEstimator:
    """The owner of one filter state: messages in, the estimate and its health out.

    Parameters
    ----------
    geometry : DvlGeometry
        Beam geometry and mounting of the DVL.
    params : EstimatorParams or None, optional
        Tuning; None: the defaults.
    """

    def __init__(self, geometry: DvlGeometry, params: EstimatorParams | None = None):
        self.geometry = geometry
        self.params = params if params is not None else EstimatorParams()
        self._beams = (geometry.unit_beams_d(), geometry.beam_vectors_d())
        self._cos_gamma = math.cos(geometry.beam_angle_rad)
        self._p_dvl = tuple(float(c) for c in geometry.p_dvl_b_m)  # as the compiled engine passes it
        self.reset()

    def reset(self) -> None:
        """Forget everything: back to :func:`initial_state`."""
        self.N = initial_state()

    # -- the state by name ----------------------------------------------------------------
    d = property(lambda self: float(self.N[N_D]), doc="estimated distance CO -> net (m)")
    P_d = property(lambda self: float(self.N[N_PD]), doc="variance of the distance estimate (m^2)")
    psi_n = property(lambda self: float(self.N[N_PSI]), doc="net-normal heading toward the net (rad)")
    velocity_b = property(lambda self: self.N[N_VX : N_VX + 3].copy(), doc="body velocity at the DVL (m/s)")
    t_fit_s = property(lambda self: float(self.N[N_TFIT]), doc="time of the last accepted fit (s)")
    beams_used = property(lambda self: int(self.N[N_BEAMS]), doc="beams accepted in the last ping")
    rejected_beams = property(lambda self: int(self.N[N_REJECTED]), doc="count of rejected beams so far")
    reinitialisations = property(lambda self: int(self.N[N_REINIT]), doc="re-initialisations on a new plane")
    nan_messages = property(lambda self: int(self.N[N_NAN_MESSAGES]), doc="messages with a NaN flagged valid")
    frozen = property(lambda self: bool(self.N[N_FROZEN] > 0), doc="True while the DVL repeats itself")
    raw_distance_m = property(lambda self: float(self.N[N_RAW_D]), doc="the thesis's plain fit (m)")

    @property
    def normal_n(self) -> np.ndarray | None:
        """3-D unit normal toward the net, {n}; None before the first fit."""
        return self.N[N_NX : N_NX + 3].copy() if self.N[N_HAVE_NORMAL] > 0 else None

    @property
    def initialised(self) -> bool:
        """True once the filter holds a distance estimate."""
        return math.isfinite(self.N[N_D])

    def status(self, t_s: float) -> str:
        """The filter's health: "searching", "ok", "coasting", "lost" or "dvl_frozen".

        Parameters
        ----------
        t_s : float
            Time, s.

        Returns
        -------
        str
            The status name.
        """
        return NAV_STATUS[nav_status(self.N, t_s, self.params)]

    @property
    def failed_beams(self) -> list[int]:
        """1-based beams rejected for ``failed_beam_pings`` pings in a row, or stuck."""
        p = self.params
        run, repeats = self.N[N_REJECT_RUN : N_REJECT_RUN + 4], self.N[N_REPEATS : N_REPEATS + 4]
        return [j + 1 for j in range(4) if run[j] >= p.failed_beam_pings or repeats[j] >= p.stuck_pings]

    def estimate(self, t_s: float) -> NetEstimate | None:
        """The net estimate at ``t_s``, or None before initialisation.

        Parameters
        ----------
        t_s : float
            Time, s.

        Returns
        -------
        NetEstimate or None
            Time of the last accepted fit (s), distance d (m), net-normal heading psi_n (rad, NED),
            beams used; ``fresh`` when the fit is younger than 0.5 s.
        """
        if not self.initialised:
            return None
        return NetEstimate(
            self.t_fit_s, self.d, self.psi_n, self.beams_used, fresh=t_s - self.t_fit_s < FRESH_FIT_S
        )

    # -- updates -----------------------------------------------------------------------------
    def predict(self, t_s: float, yaw_rad: float) -> None:
        """Propagate to ``t_s`` with the current velocity estimate (coasting between pings).

        Parameters
        ----------
        t_s : float
            Time, s.
        yaw_rad : float
            Vehicle heading psi, rad, NED.
        """
        nav_predict(self.N, t_s, yaw_rad, self.params)

    def update(self, msg: DvlMessage, roll: float, pitch: float, yaw: float) -> None:
        """Feed one DVL message through :func:`nav_update`.

        Parameters
        ----------
        msg : DvlMessage
            The ping: slant ranges (m), beam flags, velocity in {d} (m/s) and figure of merit.
        roll, pitch, yaw : float
            Vehicle attitude phi, theta, psi at the ping, rad (zyx Euler, {b} relative to NED).
        """
        velocity = np.asarray(msg.velocity_d_mps, float)
        nav_update(
            self.N, msg.t_s, np.asarray(msg.slant_range_m, float), np.asarray(msg.beam_valid, np.bool_),
            bool(msg.velocity_valid), velocity, float(msg.figure_of_merit_mps), roll, pitch, yaw, self.params,
            *self._beams, self._cos_gamma, self._p_dvl,
        )  # fmt: skip
