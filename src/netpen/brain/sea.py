"""Holding the line in a real sea: a wave filter, current and wave feedforward,
and a safety margin that adapts.

Three laws, each written once as compiled functions over the named records
:class:`SeaParams` and :class:`SeaState`; the brain's :class:`SeaStage` owns the
state and the compiled engine carries the same record and calls the same
functions. Every one is switched by its own flag and off by default (the thesis).

- **The measured motion spectrum** (:func:`sea_sample`): at every DVL ping with a
  water track, the instantaneous water velocity at the vehicle V_w = v_ground -
  v_water (the current plus the waves' orbital velocity) minus the averaged current
  (:mod:`netpen.brain.current_estimate`) is the wave part w. Its spectral moments
  m0 = E[|w|^2] and m2 = E[|w_dot|^2] are averaged over ``spectrum_time_s``; the mean
  zero-crossing frequency omega_z = sqrt(m2 / m0) (Rice; Fossen 2021, 10.2.3: the
  frequency a wave filter is tuned to) sets the filter, and sigma_w = sqrt(m0) the
  waves' velocity for the margin.
- **The wave filter** (:func:`sea_tick`, :func:`sea_control`): a second-order notch
  N(s) = (s^2 + 2 zeta_z w0 s + w0^2) / (s^2 + 2 zeta_p w0 s + w0^2) at w0 = omega_z
  (Fossen 2021, (10.28): the cascaded notch of wave filtering), discretised with
  Tustin's rule prewarped at w0, on the net distance guidance reads and on the
  velocity feedback of the surge and sway laws. Unity gain at DC and zeta_z / zeta_p
  at w0: the controllers act on the low-frequency motion. It passes its input
  through until the spectrum has settled and while the sea is calm (sigma_w below
  ``calm_mps``), and for waves slower than ``max_period_s`` (a swell the loops
  follow).
- **Current feedforward** (:func:`feedforward_n`): with references over ground, the
  force the water takes from the commanded motion is the damping of the relative
  velocity nu_r,d = nu_d - nu_c, (2.24) with D(nu_r) of the brain's vehicle file:
  tau_ff = D(nu_r,d) nu_r,d - D(nu_d) nu_d, the current's share only (calm water gives
  0, so nothing changes there), nu_c the averaged current in {b}. The laws then only
  learn what the model misses, not the current anew at every side of the cage. (Feeding
  the instantaneous measured water velocity forward as well, the waves' orbital part,
  was tried and is worse: the damping model misses the waves' inertia forces, and the
  laws' integrators fought the feedforward onto the net.)
- **The adaptive safety margin** (:func:`margin_target_m`, :func:`sea_tick`): facing the
  net along psi_n, the water pushes the vehicle toward it at V_t = V_c . [cos psi_n,
  sin psi_n] + 2 sigma_w (the significant wave velocity). What the vehicle can
  hold against is the relative speed u_h whose damping is ``reserve`` of the reverse
  surge authority (D_l u_h + D_q u_h^2 = reserve F_rev). Beyond it the vehicle drifts
  during half a wave period: by (V_t - u_h) T / pi (a half sine's integral), times
  ``safety``. A push beyond u_h from the current alone cannot be held at any distance
  below the limit: the whole margin. The target is the worst of the net now and
  ``lookahead_deg`` of net normal ahead in the travel direction (ahead of time); the
  margin moves toward it at ``raise_mps`` and back at ``lower_mps`` (smoothly), and
  d_d + margin never exceeds the camera's useful range.
- **Surge priority** (``surge_priority``, :func:`netpen.brain.allocation.allocate_into`): when
  the thrusters saturate, surge and yaw (the distance to the net) are served before the
  sway force (the along-net speed).
- **Current speed-up** (:func:`speed_factor`): where the averaged current runs along the net
  in the travel direction at V_a = V_c . t (t the travel direction, psi_n + 90 deg to
  starboard), the along-net speed over ground rises to U_d + V_a, so the speed through the
  water, and with it the damping and the thrust it takes (2.24), stays that of U_d in still
  water; bounded by ``max_speedup`` U_d. The factor multiplies the governor's scale, which
  still slows the along-net speed when the thrusters saturate.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from netpen._jit import njit
from netpen.brain.current_estimate import water_velocity_ne
from netpen.brain.safety import holdable_speed_mps


class SeaParams(NamedTuple):
    """The switches and tuning of the sea laws (see the module docstring)."""

    wave_filter: bool = False
    current_feedforward: bool = False
    filter_velocity: bool = True  # the wave filter also on the surge and sway feedback
    adaptive_distance: bool = False
    surge_priority: bool = False  # allocation: surge and yaw before sway (brain/allocation.py)
    current_speedup: bool = False  # along-net speed U_d + the current along the travel direction
    max_speedup: float = 0.5  # ... at most (1 + this) U_d
    speed_mps: float = 0.35  # U_d (the build sets it)
    sway_share: float = 0.0  # surge_priority: the share of the sway demand served with surge
    governor_surge_only: bool = False  # surge_priority: the speed governor reads the surge scale only
    # the brain's vehicle: damping of surge and sway (2.24), the reverse surge authority
    damping_linear_u: float = 0.0
    damping_linear_v: float = 0.0
    damping_quadratic_u: float = 0.0
    damping_quadratic_v: float = 0.0
    reverse_authority_n: float = 0.0
    # the measured spectrum and the notch
    spectrum_time_s: float = 60.0
    calm_mps: float = 0.03  # sigma_w below this: no waves to filter
    min_period_s: float = 3.0  # omega_z clipped to these periods
    max_period_s: float = 8.5  # a slower sea is a swell the loops follow: no filter
    notch_zeta_zero: float = 0.1  # zeta_z: the depth of the notch is zeta_z / zeta_p
    notch_zeta_pole: float = 0.7  # zeta_p: its width
    # the margin
    reserve: float = 0.8  # the share of the reverse authority the margin counts on
    safety: float = 1.5
    lookahead_deg: float = 30.0
    raise_mps: float = 0.05
    lower_mps: float = 0.01
    max_margin_m: float = 1.0  # camera useful range - d_d (the build sets it)
    starboard: bool = True


class Spectrum(NamedTuple):
    """The measured water motion: the last sample and the averaged spectral moments."""

    t_sample_s: float = math.nan  # the last water-velocity sample (NaN: none yet)
    wave_n_mps: float = 0.0  # the wave part w of it, {n}
    wave_e_mps: float = 0.0
    m0: float = 0.0  # E[|w|^2], (m/s)^2
    m2: float = 0.0  # E[|w_dot|^2], (m/s^2)^2
    spectrum_s: float = 0.0  # time the moments have averaged
    inst_n_mps: float = math.nan  # the last instantaneous water velocity V_w, {n}
    inst_e_mps: float = math.nan


class NotchState(NamedTuple):
    """One notch filter's states (transposed direct form II); ``init`` False: no history."""

    z1: float = 0.0
    z2: float = 0.0
    init: bool = False


class SeaState(NamedTuple):
    """What the sea laws carry between samples and ticks."""

    spectrum: Spectrum = Spectrum()
    distance: NotchState = NotchState()  # the notch on the net distance ...
    surge: NotchState = NotchState()  # ... and on the surge and sway feedback
    sway: NotchState = NotchState()
    margin_m: float = 0.0  # the adaptive margin on d_d
    margin_target_m: float = 0.0
    ff_x_n: float = 0.0  # the feedforward of the last tick
    ff_y_n: float = 0.0
    speed_factor: float = 1.0  # the current speed-up's factor on the along-net speed


@njit
def sea_on(p: SeaParams) -> bool:
    """Whether any sea law is switched on (off: the brain skips them, the thesis exactly).

    Parameters
    ----------
    p : SeaParams
        The sea laws' parameters.

    Returns
    -------
    bool
        True with the wave filter, the feedforward, the adaptive margin, the surge priority or the
        current speed-up on.
    """
    return (
        p.wave_filter or p.current_feedforward or p.adaptive_distance or p.surge_priority or p.current_speedup
    )


@njit
def sea_sample(p: SeaParams, st: SeaState, t_s, ground_u, ground_v, water_u, water_v, yaw_rad,
               current_n, current_e):  # fmt: skip
    """One water-velocity sample: V_w = v_ground - v_water in {n}, its wave part and the moments.

    Parameters
    ----------
    p : SeaParams
        The sea laws' parameters.
    st : SeaState
        The state before the sample.
    t_s : float
        Time of the sample, s.
    ground_u, ground_v : float
        Surge and sway velocity over ground at the CO, m/s, body frame.
    water_u, water_v : float
        Surge and sway velocity through the water at the CO, m/s, body frame.
    yaw_rad : float
        Heading, rad, NED.
    current_n, current_e : float
        The averaged current (north, east), m/s, {n} (:mod:`netpen.brain.current_estimate`).

    Returns
    -------
    SeaState
        The state with the sample in the averaged moments m0, m2.
    """
    vn, ve = water_velocity_ne(ground_u, ground_v, water_u, water_v, yaw_rad)
    wn, we = vn - current_n, ve - current_e
    sp = st.spectrum
    m0, m2, spent = sp.m0, sp.m2, sp.spectrum_s
    if not math.isnan(sp.t_sample_s) and t_s > sp.t_sample_s:
        dt = t_s - sp.t_sample_s
        spent += dt
        a = dt / min(spent, p.spectrum_time_s)  # the plain mean until spectrum_time_s, then its average
        dn, de = (wn - sp.wave_n_mps) / dt, (we - sp.wave_e_mps) / dt
        m0 += a * (wn * wn + we * we - m0)  # E[|w|^2]
        m2 += a * (dn * dn + de * de - m2)  # E[|w_dot|^2]
    return SeaState(Spectrum(t_s, wn, we, m0, m2, spent, vn, ve), st.distance, st.surge, st.sway, st.margin_m,
                    st.margin_target_m, st.ff_x_n, st.ff_y_n, st.speed_factor)  # fmt: skip


@njit
def wave_frequency_radps(p: SeaParams, st: SeaState) -> float:
    """The notch frequency w0 = sqrt(m2 / m0), or NaN while there is nothing to filter.

    NaN before ``spectrum_time_s`` of samples, in a calm sea (sqrt(m0) < ``calm_mps``) and for
    a sea slower than ``max_period_s``.

    Parameters
    ----------
    p : SeaParams
        The sea laws' parameters.
    st : SeaState
        The state (its moments m0, m2).

    Returns
    -------
    float
        w0, rad/s, clipped to ``min_period_s``; NaN when the filter passes its input through.
    """
    sp = st.spectrum
    if sp.spectrum_s < p.spectrum_time_s or sp.m0 <= 0.0 or math.sqrt(sp.m0) < p.calm_mps:
        return math.nan
    w = math.sqrt(sp.m2 / sp.m0)  # the mean zero-crossing frequency (Rice)
    if w < 2.0 * math.pi / p.max_period_s:
        return math.nan
    return min(w, 2.0 * math.pi / p.min_period_s)


@njit
def wave_excursion_m(p: SeaParams, st: SeaState) -> float:
    """Standard deviation of the wave-induced horizontal displacement, m: the wave velocity's
    (sqrt m0) over the wave filter's frequency.

    Parameters
    ----------
    p : SeaParams
        The sea laws' parameters.
    st : SeaState
        Their state (the measured spectrum).

    Returns
    -------
    float
        The excursion, m; 0 without the wave filter or a spectrum yet.
    """
    if not (sea_on(p) and p.wave_filter):
        return 0.0
    w0 = wave_frequency_radps(p, st)
    period = 2.0 * math.pi / w0 if not math.isnan(w0) else math.nan
    m0 = st.spectrum.m0
    if not (math.isfinite(period) and period > 0 and m0 > 0):
        return 0.0
    return math.sqrt(m0) * period / (2.0 * math.pi)


@njit
def notch_coefficients(w0_radps: float, zeta_zero: float, zeta_pole: float, dt_s: float):
    """Tustin (prewarped at w0) coefficients of N(s) = (s^2 + 2 zeta_z w0 s + w0^2) /
    (s^2 + 2 zeta_p w0 s + w0^2) (Fossen 2021, (10.28)).

    Parameters
    ----------
    w0_radps : float
        Notch frequency, rad/s (below the Nyquist frequency pi / dt_s).
    zeta_zero, zeta_pole : float
        Relative damping of the zeros and the poles (gain zeta_z / zeta_p at w0).
    dt_s : float
        Sample time, s.

    Returns
    -------
    b0, b1, b2, a1, a2 : float
        y_k = b0 x_k + b1 x_(k-1) + b2 x_(k-2) - a1 y_(k-1) - a2 y_(k-2).
    """
    K = w0_radps / math.tan(0.5 * w0_radps * dt_s)  # s = K (1 - z^-1) / (1 + z^-1), prewarped
    K2, w2 = K * K, w0_radps * w0_radps
    nz, npl = 2.0 * zeta_zero * w0_radps * K, 2.0 * zeta_pole * w0_radps * K
    a0 = K2 + npl + w2
    return (K2 + nz + w2) / a0, (2.0 * w2 - 2.0 * K2) / a0, (K2 - nz + w2) / a0, \
        (2.0 * w2 - 2.0 * K2) / a0, (K2 - npl + w2) / a0  # fmt: skip


@njit
def notch_step(coef, x: float, st: NotchState):
    """One sample of the notch in transposed direct form II; a first sample starts it at rest.

    Parameters
    ----------
    coef : tuple of float
        (b0, b1, b2, a1, a2) of :func:`notch_coefficients`.
    x : float
        Input sample (any unit).
    st : NotchState
        The filter's states; ``init`` False starts at the steady state of ``x``.

    Returns
    -------
    y : float
        Output sample (the unit of ``x``).
    state : NotchState
        The new states.
    """
    b0, b1, b2, a1, a2 = coef
    z1, z2 = st.z1, st.z2
    if not st.init:  # the steady state of a constant x (unity DC gain: y = x)
        z2 = (b2 - a2) * x
        z1 = (b1 - a1) * x + z2
    y = b0 * x + z1
    return y, NotchState(b1 * x - a1 * y + z2, b2 * x - a2 * y, True)


@njit
def margin_target_m(p: SeaParams, st: SeaState, current_n: float, current_e: float, net_heading_rad: float,
                    period_s: float) -> float:  # fmt: skip
    """The margin on d_d the sea asks for facing the net now and ahead (module docstring).

    Parameters
    ----------
    p : SeaParams
        The sea laws' parameters.
    st : SeaState
        The state (sigma_w = sqrt(m0)).
    current_n, current_e : float
        The averaged current, m/s, {n}.
    net_heading_rad : float
        Heading facing the net along its normal, rad, NED.
    period_s : float
        The waves' period the drift lasts half of, s.

    Returns
    -------
    float
        Target margin in [0, ``max_margin_m``], m.
    """
    u_hold = holdable_speed_mps(p.damping_linear_u, p.damping_quadratic_u, p.reserve * p.reverse_authority_n)
    wave = 2.0 * math.sqrt(max(st.spectrum.m0, 0.0))
    side = 1.0 if p.starboard else -1.0
    worst = 0.0
    for k in range(3):  # now, half-way and lookahead_deg ahead in the travel direction
        h = net_heading_rad + side * math.radians(p.lookahead_deg) * 0.5 * k
        push = current_n * math.cos(h) + current_e * math.sin(h)
        if push > u_hold:
            return p.max_margin_m  # the current alone is more than the thrusters hold
        worst = max(worst, p.safety * max(0.0, push + wave - u_hold) * period_s / math.pi)
    return min(worst, p.max_margin_m)


@njit
def speed_factor(
    p: SeaParams, have: bool, net_heading_rad: float, current_n: float, current_e: float
) -> float:
    """The current speed-up: (U_d + max(0, V_c . t)) / U_d, at most 1 + ``max_speedup``.

    Parameters
    ----------
    p : SeaParams
        The sea laws' parameters (U_d, the travel direction, the bound).
    have : bool
        Whether there are a net estimate and a current estimate (otherwise 1).
    net_heading_rad : float
        Heading facing the net, rad, NED; travel is 90 deg to its right (starboard) or left.
    current_n, current_e : float
        The averaged current, m/s, {n}.

    Returns
    -------
    float
        Factor >= 1 on the along-net speed.
    """
    if not have or p.speed_mps <= 0.0:
        return 1.0
    travel = net_heading_rad + (0.5 * math.pi if p.starboard else -0.5 * math.pi)
    along = current_n * math.cos(travel) + current_e * math.sin(travel)  # V_c . t
    return 1.0 + min(max(along, 0.0) / p.speed_mps, p.max_speedup)


@njit
def sea_tick(p: SeaParams, st: SeaState, dt_s: float, have_estimate: bool, distance_m: float,
             net_heading_rad: float, have_current: bool, current_n: float, current_e: float):  # fmt: skip
    """The control tick's guidance side: the wave-filtered distance and the adaptive margin.

    Parameters
    ----------
    p : SeaParams
        The sea laws' parameters.
    st : SeaState
        The state of the last tick.
    dt_s : float
        Control period, s.
    have_estimate : bool
        Whether there is a net estimate (``distance_m``, ``net_heading_rad``).
    distance_m : float
        Estimated distance to the net, m.
    net_heading_rad : float
        Heading facing the net, rad, NED.
    have_current : bool
        Whether the current estimate has a value.
    current_n, current_e : float
        The averaged current, m/s, {n}.

    Returns
    -------
    distance : float
        The distance guidance reads, m: filtered with the wave filter on, minus the margin
        (a crosstrack against d_d + margin).
    state : SeaState
        The new state (margin, notch states, the current speed-up's factor).
    """
    w0 = wave_frequency_radps(p, st)
    d = distance_m
    notch = NotchState(0.0, 0.0, False)
    if p.wave_filter and have_estimate and not math.isnan(w0):
        coef = notch_coefficients(w0, p.notch_zeta_zero, p.notch_zeta_pole, dt_s)
        d, notch = notch_step(coef, distance_m, st.distance)
    margin, target = st.margin_m, st.margin_target_m
    if p.adaptive_distance and have_estimate and have_current:
        sp = st.spectrum
        w = math.sqrt(sp.m2 / sp.m0) if sp.m0 > 0.0 else 0.0
        period = 2.0 * math.pi / max(w, 2.0 * math.pi / p.max_period_s)  # the drift's wave period
        target = margin_target_m(p, st, current_n, current_e, net_heading_rad, period)
        if target > margin:  # raise ahead of time, lower slowly: smooth either way
            margin = min(target, margin + p.raise_mps * dt_s)
        else:
            margin = max(target, margin - p.lower_mps * dt_s)
    factor = st.speed_factor
    if p.current_speedup:
        factor = speed_factor(p, have_estimate and have_current, net_heading_rad, current_n, current_e)
    return d - margin, SeaState(st.spectrum, notch, st.surge, st.sway, margin, target, st.ff_x_n, st.ff_y_n,
                                factor)  # fmt: skip


@njit
def feedforward_n(p: SeaParams, st: SeaState, u_d: float, v_d: float, yaw_rad: float, have_current: bool,
                  current_n: float, current_e: float) -> tuple[float, float]:  # fmt: skip
    """Current feedforward: tau_ff = D(nu_r,d) nu_r,d - D(nu_d) nu_d, surge and sway.

    Parameters
    ----------
    p : SeaParams
        The sea laws' parameters (the brain's damping).
    st : SeaState
        The state (unused: the feedforward is of the averaged current).
    u_d, v_d : float
        Surge and sway references over ground, m/s, body frame.
    yaw_rad : float
        Heading, rad, NED.
    have_current : bool
        Whether the current estimate has a value.
    current_n, current_e : float
        The averaged current, m/s, {n}.

    Returns
    -------
    X, Y : float
        Feedforward surge and sway force, N, body frame (0 without a current estimate).
    """
    if not p.current_feedforward or not have_current:
        return 0.0, 0.0
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    uc, vc = c * current_n + s * current_e, -s * current_n + c * current_e  # nu_c in {b}
    ur, vr = u_d - uc, v_d - vc
    x = p.damping_linear_u * (ur - u_d) + p.damping_quadratic_u * (abs(ur) * ur - abs(u_d) * u_d)
    y = p.damping_linear_v * (vr - v_d) + p.damping_quadratic_v * (abs(vr) * vr - abs(v_d) * v_d)
    return x, y


@njit
def sea_control(p: SeaParams, st: SeaState, dt_s: float, u: float, v: float, u_d: float, v_d: float,
                relative: bool, yaw_rad: float, have_current: bool, current_n: float,
                current_e: float):  # fmt: skip
    """The control tick's force side: the wave-filtered velocity feedback and the feedforward.

    Parameters
    ----------
    p : SeaParams
        The sea laws' parameters.
    st : SeaState
        The state after :func:`sea_tick`.
    dt_s : float
        Control period, s.
    u, v : float
        Surge and sway velocity the laws act on, m/s, body frame.
    u_d, v_d : float
        Their references, m/s, body frame.
    relative : bool
        The references are through the water (7.10): no current feedforward (the water is the
        frame they are in).
    yaw_rad : float
        Heading, rad, NED.
    have_current : bool
        Whether the current estimate has a value.
    current_n, current_e : float
        The averaged current, m/s, {n}.

    Returns
    -------
    u, v : float
        The velocity feedback, filtered with the wave filter on, m/s.
    ff_x, ff_y : float
        The feedforward force, N, body frame.
    state : SeaState
        The new state.
    """
    w0 = wave_frequency_radps(p, st)
    nu, nv = NotchState(0.0, 0.0, False), NotchState(0.0, 0.0, False)
    if p.wave_filter and p.filter_velocity and not math.isnan(w0):
        coef = notch_coefficients(w0, p.notch_zeta_zero, p.notch_zeta_pole, dt_s)
        u, nu = notch_step(coef, u, st.surge)
        v, nv = notch_step(coef, v, st.sway)
    fx, fy = 0.0, 0.0
    if not relative:
        fx, fy = feedforward_n(p, st, u_d, v_d, yaw_rad, have_current, current_n, current_e)
    return u, v, fx, fy, SeaState(st.spectrum, st.distance, nu, nv, st.margin_m, st.margin_target_m, fx, fy,
                                  st.speed_factor)  # fmt: skip


class SeaStage:
    """The owner of one :class:`SeaState` (the laws are this module's compiled functions).

    Parameters
    ----------
    params : SeaParams
        Switches and tuning (all off: the thesis).
    """

    def __init__(self, params: SeaParams | None = None):
        self.params = params if params is not None else SeaParams()
        self.reset()

    def reset(self) -> None:
        """Forget the spectrum, the filters' history and the margin."""
        self.state = SeaState()

    @property
    def params(self) -> SeaParams:
        """The switches and tuning."""
        return self._params

    @params.setter
    def params(self, params: SeaParams) -> None:
        self._params = params
        self._active = bool(sea_on(params))  # asked every tick: once per parameter set

    @property
    def active(self) -> bool:
        """Whether any of the sea laws is switched on (:func:`sea_on`)."""
        return self._active

    def sample(self, t_s, v_ground_b, v_water_b, yaw_rad, current_n_mps) -> None:
        """A water-velocity sample (:func:`sea_sample`).

        Parameters
        ----------
        t_s : float
            Time, s.
        v_ground_b, v_water_b : numpy.ndarray, shape (3,)
            Velocity over ground and through the water at the CO, m/s, body frame.
        yaw_rad : float
            Heading, rad, NED.
        current_n_mps : numpy.ndarray, shape (2,)
            The averaged current (north, east), m/s.
        """
        self.state = sea_sample(
            self.params, self.state, float(t_s), float(v_ground_b[0]), float(v_ground_b[1]),
            float(v_water_b[0]), float(v_water_b[1]), float(yaw_rad), float(current_n_mps[0]),
            float(current_n_mps[1]),
        )  # fmt: skip

    @property
    def margin_m(self) -> float:
        """The adaptive margin on d_d, m."""
        return self.state.margin_m

    @property
    def wave_period_s(self) -> float:
        """The period the wave filter is tuned to, s (NaN while it passes its input through)."""
        w0 = wave_frequency_radps(self.params, self.state)
        return 2.0 * math.pi / w0 if not math.isnan(w0) else math.nan
