"""Control with its overrides, and allocation: references in, thruster commands out.

Four laws (:mod:`netpen.brain.control`) act on heading, depth, surge and sway; the
generalized force [X, Y, Z, N] goes to the saturating allocation
(:mod:`netpen.brain.allocation`), whose delivered force feeds the laws' anti-windup
and whose horizontal scale drives the thrust-limited speed governor. The allocation is the
thrusters' own (2.29) or, with a mixer record (``ControlParams.mix``, the scenario's
``[allocation] mode = "ardusub"``), ArduSub's MANUAL mixer at its joystick gains
(:mod:`netpen.brain.ardusub_mix`): then what the laws, the governor and the safety floor's
authority see is the thrust ArduSub delivers for the live runner's sticks. Three
situations override the surge and sway laws:

- escaping (the mission's last resort): all the horizontal force pushes away from
  the net, in {n}, at any heading while the bow turns away (the forward thrust is
  the stronger one), with yaw allocated first so the turn is not starved;
- no velocity feedback while searching open water: the thrust the damping model
  says moves the vehicle at the search speed (through the water);
- no velocity feedback otherwise: a loop on a stale value would wind up and drive
  the vehicle away, so hold the slow (20 s) average of the horizontal thrust, what
  balanced the current before the loss; backing off adds a push away. Hovering blind (the
  references at rest: the net lost, the DVL dark or frozen) with a current estimate, hold
  only the force that balances the estimated current through the damping model (2.24): the
  average also carries the along-net force, which on a curved wall drives the vehicle into
  the net it no longer sees.

The tick is written once, as the compiled :func:`control_tick` over the parameter record
:class:`ControlParams` and a state array whose every slot has a name (``C[C_HELD_X]`` is the
held surge thrust); :class:`ControlStage` owns one such state, the laws' states and the
allocator, and the compiled engine calls the same function.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from netpen._jit import njit
from netpen.brain.allocation import Allocation, ArduSubAllocation, allocate_into, allocators_by_failure
from netpen.brain.ardusub_mix import MixParams, allocate_ardusub_into, unused_mix_params
from netpen.brain.control import PID, STA_THESIS, ControlLaw, ControlState, control_step, make_controller
from netpen.brain.guidance import GovernorParams, SpeedGovernorParams, governor_params, governor_step
from netpen.brain.references import (
    REF_DEPTH_D,
    REF_DEPTH_RATE_D,
    REF_PSI_ACCEL_D,
    REF_PSI_D,
    REF_PSI_RATE_D,
    REF_RELATIVE,
    REF_U_D,
    REF_U_DOT_D,
    REF_V_D,
    REF_V_DOT_D,
)
from netpen.brain.safety import (
    AUTHORITY_DIRECTIONS,
    SafetyBound,
    SafetyParams,
    authority_along_n,
    damping_n,
    failure_row,
    leave_push_s,
    safety_apply,
    safety_heading_rad,
    safety_push,
)
from netpen.brain.sea import sea_control
from netpen.frames import wrap_angle

ORDER = ("surge", "sway", "depth", "heading")  # = [X, Y, Z, N]
HELD_AVERAGE_S = 20.0  # the held thrust's averaging time: the current's share, not the waves'
BACK_OFF_PUSH_N = 30.0  # added astern while coasting with a reference astern
# the share of the authority along the escape served before its turn: half, so neither the push
# (a saturated heading law) nor the turn (the push) starves the other
ESCAPE_PUSH_SHARE = 0.5
BACK_OFF_SPEED_MPS = -0.2  # the surge reference while the mission backs off from the net


class ControlParams(NamedTuple):
    """What :func:`control_tick` reads: the four laws in :data:`ORDER`, the governor, the escape
    push and the brain's vehicle damping of surge and sway (the open-water search thrust)."""

    laws: tuple[ControlLaw, ControlLaw, ControlLaw, ControlLaw]
    governor: GovernorParams
    escape_force_n: float
    damping_linear: tuple[float, float]  # D_l of surge, sway (2.24)
    damping_quadratic: tuple[float, float]  # D_q of surge, sway
    safety: SafetyParams  # the safety floor under every task (netpen.brain.safety)
    mix: MixParams  # mode 1: allocate inside ArduSub's mixer at its gains (netpen.brain.ardusub_mix)


# -- the control stage's state: one float array, a name for every slot ----------------------------
(
    C_HELD_X, C_HELD_Y,  # the slow average of the surge and sway thrust, N (held without velocity)
    C_FF_ADDED_X, C_FF_ADDED_Y,  # the feedforward in last tick's surge and sway command, N
    C_FF_X, C_FF_Y,  # this tick's feedforward, N (NaN: the sea laws not in use), for telemetry
    C_HAVE_APPLIED,  # whether C_APPLIED holds an allocation's delivered force
    C_HSCALE,  # the allocation's scale of the horizontal demand (< 1: saturated)
    C_SPEED_SCALE,  # the thrust-limited speed governor's scale on U_d
    C_FAILED,  # bit i set: thruster i failed (the ESC telemetry's report)
) = range(10)  # fmt: skip
C_APPLIED = 10  # [X, Y, Z, N] the last allocation delivered, N and N m [4]
# the safety floor of this tick (netpen.brain.safety.SafetyBound, NaN: none), what it did, and its memory
(
    C_SAFE_ALPHA, C_SAFE_BOUND, C_SAFE_AWAY, C_SAFE_MARGIN, C_SAFE_CLOSING, C_SAFE_ONTO, C_SAFE_LIMIT,
    C_SAFE_NORMAL,  # the normal's heading toward the net, rad, NED
    C_SAFE_FORCE, C_SAFE_ACTIVE,  # the force moved away from the net (N) and whether it was (0/1)
    C_SAFE_BEYOND_T,  # since when the current onto the net is beyond the vehicle, s (NaN: it is not)
    C_SAFE_D_LAST, C_SAFE_T_LAST, C_SAFE_RATE,  # the distance's last value (m), time (s), rate (m/s)
) = range(14, 28)  # fmt: skip
C_SAFE_PINGS = (
    28  # the last pings' nearest returns (netpen.brain.safety.nearest_return_m), m, newest first [3]
)
C_SAFE_PING_TS = 31  # and their times, s [3]
C_SAFE_CURRENT_RAD = 34  # the direction the estimated current flows toward, rad, NED (NaN: none)
C_SAFE_PINNED_T = 35  # since when inside the barrier at full thrust, not opening it, s (NaN: not)
C_SIZE = 36


def control_state() -> np.ndarray:
    """The state of a control stage that has not run: nothing held, no allocation, full speed.

    Returns
    -------
    numpy.ndarray, shape (C_SIZE,)
        The state; slots named by the ``C_*`` constants.
    """
    C = np.zeros(C_SIZE)
    C[C_FF_X] = C[C_FF_Y] = math.nan
    C[C_HSCALE] = C[C_SPEED_SCALE] = 1.0
    C[C_SAFE_ALPHA:C_SIZE] = math.nan
    return C


@njit
def safety_store(C, b: SafetyBound) -> None:
    """Keep this tick's safety bound in the control state, for :func:`safety_enforce`.

    Parameters
    ----------
    C : numpy.ndarray, shape (C_SIZE,)
        The stage's state, written in place.
    b : SafetyBound
        The bound (:data:`~netpen.brain.safety.NO_BOUND`: none).
    """
    C[C_SAFE_ALPHA], C[C_SAFE_BOUND], C[C_SAFE_AWAY] = b.alpha_rad, b.bound_n, b.away_n
    C[C_SAFE_MARGIN] = b.margin_m
    C[C_SAFE_CLOSING], C[C_SAFE_ONTO], C[C_SAFE_LIMIT] = b.closing_mps, b.onto_mps, b.limit_mps


@njit
def stored_bound(C) -> SafetyBound:
    """The bound :func:`safety_store` kept.

    Parameters
    ----------
    C : numpy.ndarray, shape (C_SIZE,)
        The stage's state.

    Returns
    -------
    SafetyBound
        This tick's bound (alpha NaN: none).
    """
    return SafetyBound(C[C_SAFE_ALPHA], C[C_SAFE_BOUND], C[C_SAFE_AWAY], C[C_SAFE_MARGIN], C[C_SAFE_CLOSING],
                       C[C_SAFE_ONTO], C[C_SAFE_LIMIT])  # fmt: skip


@njit
def safety_heading(C, psi_d_rad) -> float:
    """The heading reference under the floor (:func:`~netpen.brain.safety.safety_heading_rad` with
    the bound :func:`safety_store` kept): the task's, squared up to a net near the bow while the
    floor requires an away push; the task's where the sea is beyond the vehicle (the escape turns).

    Parameters
    ----------
    C : numpy.ndarray, shape (C_SIZE,)
        The stage's state (the bound).
    psi_d_rad : float
        The task's heading reference, rad, NED.

    Returns
    -------
    float
        The heading the heading law tracks, rad, NED.
    """
    if math.isnan(C[C_SAFE_ALPHA]) or math.isfinite(C[C_SAFE_BEYOND_T]):
        return psi_d_rad
    return safety_heading_rad(stored_bound(C), C[C_SAFE_NORMAL], psi_d_rad)


@njit
def safety_enforce(C, tau) -> tuple[float, float]:
    """The safety floor on the demand, in place, before allocation (:func:`~netpen.brain.safety.safety_apply`
    with the bound :func:`safety_store` kept; no bound: nothing changes and nothing is noted).

    Parameters
    ----------
    C : numpy.ndarray, shape (C_SIZE,)
        The stage's state (the bound in, what it did out).
    tau : numpy.ndarray, shape (4,)
        The demanded [X, Y, Z, N], N and N m, {b}.

    Returns
    -------
    tuple of float
        The away push the allocator serves first (:func:`~netpen.brain.safety.safety_push`), N, {b}.
    """
    if math.isnan(C[C_SAFE_ALPHA]):
        C[C_SAFE_FORCE] = C[C_SAFE_ACTIVE] = math.nan
        return 0.0, 0.0
    b = stored_bound(C)
    turning = math.isfinite(C[C_SAFE_BEYOND_T])
    force = safety_apply(b, tau)
    C[C_SAFE_FORCE], C[C_SAFE_ACTIVE] = force, 1.0 if force > 0.0 or b.bound_n < 0.0 else 0.0
    return safety_push(b, turning)


@njit
def control_tick(p: ControlParams, C, laws_state, refs, search, dt_s, psi_rad, r_radps, depth_m,
                 depth_rate_mps, u_mps, v_mps, stale, escape_rad, sea, sea_p, sea_state, have_current,
                 current_n_mps, current_e_mps, B_pinv, B, lo, hi, tau, forces, commands,
                 achieved):  # fmt: skip
    """One control tick: the demanded [X, Y, Z, N] and its allocation, the governor.

    Laws (8.1)-(8.28) act on the tracking errors (with the references' rates and accelerations
    fed forward); the escape, open-water search and stale velocity overrides of the module
    docstring replace surge and sway; the sea laws filter the feedback and add the feedforward.

    Parameters
    ----------
    p : ControlParams
        The laws and the rest of the stage's parameters.
    C : numpy.ndarray, shape (C_SIZE,)
        The stage's state, updated in place.
    laws_state : tuple of ControlState
        The laws' states, in :data:`ORDER`.
    refs : numpy.ndarray, shape (REF_SIZE,)
        The references of this tick (``REF_*`` slots).
    search : bool
        The mission searches open water (the open-water override when the velocity is stale).
    dt_s : float
        Time step, s.
    psi_rad, r_radps : float
        Heading (rad, NED) and yaw rate (rad/s, {b}).
    depth_m, depth_rate_mps : float
        Depth and its rate, m and m/s (NED, down positive).
    u_mps, v_mps : float
        Surge and sway velocity at the CO, m/s, {b} (through the water for relative references).
    stale : bool
        No velocity to act on: the surge and sway laws are overridden.
    escape_rad : float
        Escaping: the NED direction to push in, rad; NaN otherwise.
    sea : bool
        Apply the sea laws (:mod:`netpen.brain.sea`).
    sea_p : SeaParams
        The sea laws' parameters.
    sea_state : SeaState
        Their state.
    have_current : bool
        Whether the water current estimate has a value.
    current_n_mps, current_e_mps : float
        The averaged water current, m/s, {n}.
    B_pinv, B : numpy.ndarray
        The allocation's pseudo-inverse (n_thr, 4) and configuration matrix (4, n_thr) (not read
        when ``p.mix`` allocates inside ArduSub's mixer).
    lo, hi : numpy.ndarray
        The thrust limits, N (negative reverse, positive forward).
    tau : numpy.ndarray, shape (4,)
        Written: the demanded [X, Y, Z, N], N and N m, {b}.
    forces, commands : numpy.ndarray, shape (n_thr,)
        Written: thruster forces (N) and normalized commands.
    achieved : numpy.ndarray, shape (4,)
        Written: the [X, Y, Z, N] the allocation delivers.

    Returns
    -------
    laws_state : tuple of ControlState
        The laws' new states.
    sea_state : SeaState
        The sea laws' new state.
    """
    fx, fy = 0.0, 0.0
    u_d, v_d, relative = refs[REF_U_D], refs[REF_V_D], refs[REF_RELATIVE] > 0.5
    if sea:  # the wave-filtered feedback and the current feedforward
        u_mps, v_mps, fx, fy, sea_state = sea_control(
            sea_p, sea_state, dt_s, u_mps, v_mps, u_d, v_d, relative, psi_rad, have_current, current_n_mps,
            current_e_mps,
        )  # fmt: skip
        C[C_FF_X], C[C_FF_Y] = fx, fy
    laws = p.laws  # and the states, and C_APPLIED + i: in ORDER, surge, sway, depth, heading
    s0, s1, s2, s3 = laws_state
    have_applied = C[C_HAVE_APPLIED] > 0
    escaping = not math.isnan(escape_rad)
    blind_hold = not escaping and not search and stale and u_d == 0.0 and v_d == 0.0 and have_current
    if escaping:  # the whole horizontal force away from the net, in {n}, while the bow turns
        away_b = escape_rad - psi_rad
        tau[0], tau[1] = p.escape_force_n * math.cos(away_b), p.escape_force_n * math.sin(away_b)
    elif stale and search:  # open water: the thrust the damping model says (2.24)
        tau[0] = damping_n(p.damping_linear[0], p.damping_quadratic[0], u_d)
        tau[1] = damping_n(p.damping_linear[1], p.damping_quadratic[1], v_d)
    elif blind_hold:
        # hovering blind (the net lost, the DVL dark or frozen): hold against the estimated current
        # only; the held average also carries the along-net force, which on a curved wall drives the
        # vehicle into the net it can no longer see
        c, s_ = math.cos(psi_rad), math.sin(psi_rad)
        cu, cv = c * current_n_mps + s_ * current_e_mps, -s_ * current_n_mps + c * current_e_mps
        tau[0] = -damping_n(p.damping_linear[0], p.damping_quadratic[0], cu)  # (2.24)
        tau[1] = -damping_n(p.damping_linear[1], p.damping_quadratic[1], cv)
    elif stale:  # no velocity: hold the slow average thrust; backing off adds a push away
        tau[0] = C[C_HELD_X] + (-BACK_OFF_PUSH_N if u_d < 0 else 0.0)
        tau[1] = C[C_HELD_Y]
    else:  # the laws' anti-windup sees their own share of what was delivered
        f0, s0 = control_step(laws[0], s0, u_mps - u_d, 0.0, refs[REF_U_DOT_D], dt_s,
                              C[C_APPLIED] - C[C_FF_ADDED_X], have_applied)  # fmt: skip
        f1, s1 = control_step(laws[1], s1, v_mps - v_d, 0.0, refs[REF_V_DOT_D], dt_s,
                              C[C_APPLIED + 1] - C[C_FF_ADDED_Y], have_applied)  # fmt: skip
        tau[0], tau[1] = fx + f0, fy + f1
    law_branch = not escaping and not stale
    C[C_FF_ADDED_X], C[C_FF_ADDED_Y] = (fx, fy) if law_branch else (0.0, 0.0)
    if not stale:  # the held average: what balanced the current, not the wave-frequency part
        C[C_HELD_X] += (dt_s / HELD_AVERAGE_S) * (tau[0] - C[C_HELD_X])
        C[C_HELD_Y] += (dt_s / HELD_AVERAGE_S) * (tau[1] - C[C_HELD_Y])
    tau[2], s2 = control_step(laws[2], s2, depth_m - refs[REF_DEPTH_D],
                              depth_rate_mps - refs[REF_DEPTH_RATE_D], 0.0, dt_s, C[C_APPLIED + 2],
                              have_applied)  # fmt: skip
    tau[3], s3_next = control_step(laws[3], s3, wrap_angle(psi_rad - refs[REF_PSI_D]),
                                   r_radps - refs[REF_PSI_RATE_D], refs[REF_PSI_ACCEL_D], dt_s,
                                   C[C_APPLIED + 3], have_applied)  # fmt: skip
    # the search turns the bow round: its lag is no heading error to integrate, and the law that
    # takes the net's heading after it must not start wound up
    s3 = ControlState(s3.integral, s3_next.last_command, s3_next.s, s3.alpha, s3.v) if search else s3_next
    # the floor under every task: the laws' anti-windup sees what it let through, its push served first
    push_x, push_y = safety_enforce(C, tau)
    if escaping:
        # the escape's own push away from the net comes first, at most ESCAPE_PUSH_SHARE of the
        # authority along it, so the bow's turn (served next) and the push share the thrust
        row = failure_row(p.safety, C[C_FAILED])
        cap = ESCAPE_PUSH_SHARE * authority_along_n(p.safety, escape_rad - psi_rad, row)
        scale = min(1.0, cap / p.escape_force_n) if p.escape_force_n > 0.0 else 0.0
        push_x, push_y = scale * tau[0], scale * tau[1]
    if blind_hold and push_x == 0.0 and push_y == 0.0:  # the hold against the current comes first too
        push_x, push_y = tau[0], tau[1]
    first = sea and sea_p.surge_priority  # distance keeping first
    share = sea_p.sway_share if first else 1.0
    if p.mix.mode == 1:  # the thrust ArduSub delivers for the live runner's sticks
        h_scale, _, s_x = allocate_ardusub_into(p.mix, tau, escaping, share, push_x, push_y, forces, commands,
                                                achieved)  # fmt: skip
    else:
        h_scale, _, s_x = allocate_into(tau, B_pinv, B, lo, hi, escaping, share, push_x, push_y, forces,
                                        commands, achieved)  # fmt: skip
    C[C_HSCALE], C[C_HAVE_APPLIED] = h_scale, 1.0
    for i in range(4):
        C[C_APPLIED + i] = achieved[i]
    surge_only = first and sea_p.governor_surge_only  # the governor reads the distance axis only
    C[C_SPEED_SCALE] = governor_step(p.governor, C[C_SPEED_SCALE], s_x if surge_only else h_scale, dt_s)
    return (s0, s1, s2, s3), sea_state


@njit
def sliding_telemetry(laws, laws_state, out, s_slots, alpha_slots) -> None:
    """s of the sliding laws and alpha of the super-twisting ones (NaN for the others).

    Parameters
    ----------
    laws : tuple of ControlLaw
        The laws, in :data:`ORDER`.
    laws_state : tuple of ControlState
        Their states.
    out : numpy.ndarray
        Written: ``out[s_slots[i]]`` is s of law i for SMC and STA laws, ``out[alpha_slots[i]]``
        alpha for STA laws, else NaN.
    s_slots, alpha_slots : tuple of int
        Where, in :data:`ORDER`.
    """
    s0, s1, s2, s3 = laws_state
    states = (s0, s1, s2, s3)
    for i in range(4):
        out[s_slots[i]] = states[i].s if laws[i].law != PID else math.nan
        out[alpha_slots[i]] = states[i].alpha if laws[i].law >= STA_THESIS else math.nan


class ControlStage:
    """The four controllers, the allocation (with failed thrusters) and the speed governor: the
    owner of :func:`control_tick`'s parameters (``params``), its state (``C``) and the laws' states
    (the brain's tick, :func:`netpen.brain.tick.tick_end`, runs it).

    Parameters
    ----------
    vehicle : VehicleConfig
        The vehicle: thrusters, mass matrix and damping.
    controllers : dict of str to (str, dict)
        Per DOF ("heading", "depth", "surge", "sway"): the law ("pid", "smc", "sta",
        "sta-shtessel") and its gain overrides.
    governor : SpeedGovernorParams
        Parameters of the thrust-limited speed governor.
    safety : SafetyParams or None
        The safety floor's settings (its model part is filled here, from ``vehicle``; None: the
        defaults).
    mix : MixParams or None
        Allocate inside ArduSub's mixer (``mode`` 1, :meth:`netpen.sil.mixer.ArduSubMixer.kernel_params`:
        the thrust a vehicle flown through MANUAL sticks gets; the gains change with
        :meth:`set_js_gain`); None or ``mode`` 0: the thrusters' own limits (2.29).
    """

    def __init__(self, vehicle, controllers: dict[str, tuple[str, dict]], governor: SpeedGovernorParams,
                 safety: SafetyParams | None = None, mix: MixParams | None = None):  # fmt: skip
        self.vehicle = vehicle
        self.controllers = {
            dof: make_controller(kind, dof, overrides, vehicle)
            for dof, (kind, overrides) in controllers.items()
        }
        # [m]: the allocation without the thrusters of failure mask m ([0]: healthy)
        self.allocators_by_failure = allocators_by_failure(vehicle.thrusters)
        self.allocator = self.allocators_by_failure[0]
        self._healthy = self.allocator  # without failures: the authorities' allocation
        self._governor = governor_params(governor)
        self._safety_settings = safety or SafetyParams()
        self._build(mix if mix is not None else unused_mix_params(vehicle.thrusters.count))
        # scratch for control_tick's allocation: thruster forces (N) and the delivered [X, Y, Z, N]
        self.forces, self.achieved = np.empty(vehicle.thrusters.count), np.empty(4)
        self.reset()

    def _build(self, mix: MixParams) -> None:
        """The authorities, the escape push, the safety floor's model and ``params`` for an allocation."""
        self.mix = mix
        self.ardusub = ArduSubAllocation(mix) if mix.mode == 1 else None
        # full stick per axis, each way: what the allocation delivers of a demand on that axis alone
        self.authority_n = self._axis_authority(1.0)
        self.reverse_authority_n = self._axis_authority(-1.0)
        # escape push: three quarters of the forward surge force, leaving the rest for turning
        self.escape_force_n = 0.75 * float(self.authority_n[0])
        vehicle = self.vehicle
        D_l, D_q, M = vehicle.D_linear, vehicle.D_quadratic, vehicle.M
        # the safety floor's model: the brain's own mass, damping and authority along every direction
        angles = 2.0 * np.pi * np.arange(AUTHORITY_DIRECTIONS) / AUTHORITY_DIRECTIONS
        demands = 1e6 * np.stack([np.cos(angles), np.sin(angles), 0 * angles, 0 * angles], axis=1)

        def table(allocate) -> tuple:
            # the delivered force's component along the demand (off it where thrusters are lost)
            return tuple(max(0.0, float(allocate(t).tau_achieved[:2] @ t[:2]) / 1e6) for t in demands)

        # a row per failure mask, [0] healthy (ArduSub mixes over every motor: the healthy row only)
        if self.ardusub is not None:
            authority = np.array([table(self._healthy_allocation)])
        else:
            authority = np.array([table(a.allocate) for a in self.allocators_by_failure])
        self.safety = self._safety_settings._replace(
            mass_kg=(float(M[0, 0]), float(M[1, 1])), damping_linear=(float(D_l[0]), float(D_l[1])),
            damping_quadratic=(float(D_q[0]), float(D_q[1])), authority_n=authority,
            leave_push_s=leave_push_s(float(M[0, 0]), float(D_l[0]), float(D_q[0]), self.escape_force_n),
        )  # fmt: skip
        self.params = ControlParams(
            tuple(self.controllers[d].law for d in ORDER), self._governor, self.escape_force_n,
            (float(D_l[0]), float(D_l[1])), (float(D_q[0]), float(D_q[1])), self.safety, mix,
        )  # fmt: skip

    def _healthy_allocation(self, tau) -> Allocation:
        """The allocation in use without failures: ArduSub's mixer, else the thrusters' own."""
        if self.ardusub is not None:
            return self.ardusub.allocate(tau)
        return self._healthy.allocate(tau)

    def _axis_authority(self, sign: float) -> np.ndarray:
        """|[X, Y, Z, N]| the healthy allocation delivers for a saturating demand on each axis alone."""
        return np.array(
            [
                abs(float(self._healthy_allocation(sign * 1e6 * np.eye(4)[i]).tau_achieved[i]))
                for i in range(4)
            ]
        )

    def use_mixer(self, mix: MixParams | None) -> None:
        """Allocate inside ArduSub's mixer from now on (or, None, to the thrusters' own limits again).

        For a runner that flies the brain through ArduSub's sticks whatever its scenario said
        (``netpen live``: ``ArduSubMixer(vehicle).kernel_params(js_gain, js_throttle_gain)``);
        like :meth:`set_js_gain` it updates the authorities, the escape push and the safety
        floor's table, not the sea laws' reverse authority or the mission timing, which the
        brain took from the stage when it was built (the scenario's ``[allocation]`` sets those too).

        Parameters
        ----------
        mix : MixParams or None
            The mixer and its gains (``mode`` 1), or None.
        """
        self._build(mix if mix is not None else unused_mix_params(self.vehicle.thrusters.count))

    def set_js_gain(self, js_gain: float, js_throttle_gain: float = 1.0) -> bool:
        """ArduSub's joystick gains changed (the pilot's gain buttons): allocate inside the new range.

        Updates the allocation's feasible set, the per-axis authorities, the escape push and the
        safety floor's authority table (:data:`~netpen.brain.safety.AUTHORITY_DIRECTIONS`
        allocations, 1-2 ms compiled); the laws' states and the rest of the state
        are kept. Nothing happens without an ``"ardusub"`` allocation or when the gains are unchanged.

        Parameters
        ----------
        js_gain : float
            ``JS_GAIN``, (0, 1].
        js_throttle_gain : float
            ``JS_THR_GAIN``, (0, 1].

        Returns
        -------
        bool
            True when that changed the allocation.

        Raises
        ------
        ValueError
            For a gain outside (0, 1].
        """
        for name, g in (("js_gain", js_gain), ("js_throttle_gain", js_throttle_gain)):
            if not 0.0 < g <= 1.0:
                raise ValueError(f"{name} must be in (0, 1], got {g!r}")
        m = self.mix
        if m.mode != 1 or (m.js_gain == js_gain and m.js_throttle_gain == js_throttle_gain):
            return False
        self._build(m._replace(js_gain=float(js_gain), js_throttle_gain=float(js_throttle_gain)))
        return True

    def reset(self) -> None:
        """Restore the allocation without failures, full speed, the laws and the held thrust."""
        self.allocator = self.allocators_by_failure[0]
        for c in self.controllers.values():
            c.reset()
        self.C = control_state()

    # the state by name
    held_horizontal = property(lambda self: self.C[C_HELD_X : C_HELD_Y + 1].copy(),
                               doc="the held (slow average) surge and sway thrust, N")  # fmt: skip
    feedforward = property(lambda self: self.C[C_FF_X : C_FF_Y + 1].copy(),
                           doc="this tick's surge and sway feedforward, N (NaN: no sea laws)")  # fmt: skip
    horizontal_scale = property(lambda self: float(self.C[C_HSCALE]),
                                doc="the allocation's scale of the horizontal demand")  # fmt: skip
    speed_scale = property(lambda self: float(self.C[C_SPEED_SCALE]),
                           doc="the thrust-limited speed governor's scale on U_d")  # fmt: skip

    @property
    def laws_state(self) -> tuple[ControlState, ControlState, ControlState, ControlState]:
        """The laws' states, in :data:`ORDER`."""
        c = self.controllers
        return (c["surge"].state, c["sway"].state, c["depth"].state, c["heading"].state)

    @laws_state.setter
    def laws_state(self, states) -> None:
        for dof, st in zip(ORDER, states, strict=True):
            self.controllers[dof].state = st

    def set_failed_thrusters(self, failed: tuple[int, ...]) -> bool:
        """Re-allocate without the failed thrusters.

        Parameters
        ----------
        failed : tuple of int
            0-based indices of the failed thrusters.

        Returns
        -------
        bool
            True when that changed the allocator.
        """
        if failed == self.allocator.failed:
            return False
        self.allocator = self.allocators_by_failure[sum(1 << i for i in failed)]
        return True

    def direct(self, fractions: np.ndarray) -> tuple[np.ndarray, Allocation]:
        """Manual control: [X, Y, Z, N] as fractions of :attr:`authority_n`, allocated directly.

        The laws do not run; they are reset, so the hold that follows a release starts afresh
        rather than from a state that integrated while the operator drove. The safety floor
        (the bound the brain kept this tick, :func:`safety_store`) acts on the sticks too.

        Parameters
        ----------
        fractions : numpy.ndarray, shape (4,)
            Surge, sway, heave (down positive) and yaw demand, each in [-1, 1].

        Returns
        -------
        tau : numpy.ndarray, shape (4,)
            Demanded [X, Y, Z, N], N and N m, body frame.
        alloc : Allocation
            The thruster commands and the force they deliver.
        """
        tau = np.clip(np.asarray(fractions, float), -1.0, 1.0) * self.authority_n
        push = safety_enforce(self.C, tau)
        for c in self.controllers.values():
            c.reset()
        allocator = self.ardusub if self.ardusub is not None else self.allocator
        alloc = allocator.allocate(tau, push_xy=push)
        self.C[C_HAVE_APPLIED] = 0.0  # no anti-windup history across the hand-over
        self.C[C_HSCALE] = alloc.horizontal_scale
        return tau, alloc

    def sliding_telemetry(self) -> dict[str, float]:
        """s of the sliding laws and alpha of the super-twisting ones, by DOF.

        Returns
        -------
        dict of str to float
            ``s_<dof>`` for SMC and STA laws, ``alpha_<dof>`` for STA laws.
        """
        values = np.empty(8)  # s, then alpha, in ORDER
        sliding_telemetry(self.params.laws, self.laws_state, values, (0, 1, 2, 3), (4, 5, 6, 7))
        out = {}
        for i, dof in enumerate(ORDER):
            if not math.isnan(values[i]):
                out[f"s_{dof}"] = float(values[i])
            if not math.isnan(values[4 + i]):
                out[f"alpha_{dof}"] = float(values[4 + i])
        return out
