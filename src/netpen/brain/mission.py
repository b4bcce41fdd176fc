"""The inspection's supervisor: the mission state machine, compiled.

dive -> search -> acquire -> follow (one lap) -> step_depth -> follow ... ->
ascend -> done, with safety first at every step:

- never closer than ``min_distance_m``: back off (phase ``back_off``) until clear,
  rather than only stopping;
- abort to the surface (phase ``abort`` then ``aborted``) on a lost net, a frozen
  DVL, a depth beyond ``max_depth_m`` or sustained thruster saturation;
- escape when backing off does not work (the net keeps closing at full reverse
  thrust, e.g. a current through the net stronger than the reverse thrusters):
  abort, turn the bow away from the net and push away from it on the stronger
  forward thrust while ascending (mode ``escape``).

Every transition is recorded with its time and reason (typed events,
:mod:`netpen.brain.mission_events`).

The whole decision logic is :func:`mission_step`, a numba-compiled function over the named
records of :mod:`netpen.brain.mission_records` and the plan of
:mod:`netpen.brain.mission_plan` (``NETPEN_NO_JIT=1`` runs the very same code as Python). The
reaction to a finding is its own state machine (:mod:`netpen.brain.mission_reaction`), run
from here in its phases. :func:`mission_note`, :func:`mission_abort` and
:func:`mission_escape` are what the brain's glue records between steps;
:class:`netpen.brain.mission_supervisor.MissionSupervisor` is the thin Python owner the brain
uses.
"""

from __future__ import annotations

import math

from netpen._jit import njit
from netpen.brain.mission_events import EventCode, record_note, transition
from netpen.brain.mission_plan import depth_ramp
from netpen.brain.mission_reaction import reaction_step
from netpen.brain.mission_records import (
    ABORT,
    ABORTED,
    ACQUIRE,
    ASCEND,
    BACK_OFF,
    DIVE,
    DONE,
    FOLLOW,
    MODE_ASCEND,
    MODE_BACK_OFF,
    MODE_ESCAPE,
    MODE_FOLLOW,
    MODE_HOVER,
    MODE_SEARCH,
    NAV_COASTING,
    NAV_DVL_FROZEN,
    NAV_LOST,
    NAV_OK,
    REACT_BACK,
    REACT_STOP,
    SEARCH,
    STEP_DEPTH,
    MissionCommandRecord,
    MissionState,
    state_with,
)
from netpen.brain.tasks import expanding_square_leg
from netpen.frames import wrap_angle


@njit
def _abort(events, n, t_s, phase, since_s, code, a0, a1, a2):
    """Abort to the surface unless already aborting; (phase, since_s, n)."""
    if phase not in (ABORT, ABORTED):
        return transition(events, n, t_s, phase, since_s, ABORT, code, a0, a1, a2)
    return phase, since_s, n


@njit
def _escape(events, n, t_s, phase, since_s, escape_heading_rad, toward_net_rad, code, a0, a1, a2):
    """Abort, turning the bow away from the net (``toward_net_rad`` + pi);
    (phase, since_s, escape_heading_rad, n)."""
    if phase not in (ABORT, ABORTED, DONE):
        escape_heading_rad = wrap_angle(toward_net_rad + math.pi)
        phase, since_s, n = _abort(events, n, t_s, phase, since_s, code, a0, a1, a2)
    return phase, since_s, escape_heading_rad, n


@njit
def _near_net(phase):
    """The phases that work near the net."""
    return phase in (ACQUIRE, FOLLOW, STEP_DEPTH, BACK_OFF) or _reacting(phase)


@njit
def _reacting(phase):
    """The phases of the reaction to a finding."""
    return REACT_STOP <= phase <= REACT_BACK


@njit
def mission_note(st, t_s, code, a0, a1, a2, events, n):
    """Record a note that does not change the phase (a once-only code only once).

    Parameters
    ----------
    st : MissionState
    t_s : float
        Time, s.
    code : int
        An :class:`EventCode`.
    a0, a1, a2 : float
        The template's fields in order; NaN beyond them.
    events : numpy.ndarray of EVENT_DTYPE
        The buffer; written from row ``n``.
    n : int
        The first free row.

    Returns
    -------
    (MissionState, int)
        The new state and the next free row.
    """
    noted, n = record_note(events, n, t_s, st.phase, st.noted, code, a0, a1, a2)
    return state_with(st, st.phase, st.since_s, st.escape_heading_rad, noted), n


@njit
def mission_abort(st, t_s, code, a0, a1, a2, events, n):
    """Abort to the surface (unless already aborting) for the reason ``code``.

    Parameters
    ----------
    st : MissionState
        The supervisor's state.
    t_s : float
        Time, s.
    code : int
        An :class:`EventCode`.
    a0, a1, a2 : float
        The template's fields in order; NaN beyond them.
    events : numpy.ndarray of EVENT_DTYPE
        The buffer; written from row ``n``.
    n : int
        The first free row.

    Returns
    -------
    (MissionState, int)
        The new state and the next free row.
    """
    phase, since_s, n = _abort(events, n, t_s, st.phase, st.since_s, code, a0, a1, a2)
    return state_with(st, phase, since_s, st.escape_heading_rad, st.noted), n


@njit
def mission_escape(st, t_s, toward_net_rad, code, a0, a1, a2, events, n):
    """Abort, turning the bow from the net and pushing away (unless aborting or done already).

    The escape heading is ``toward_net_rad`` + pi. ``code`` should be an ``ESCAPE_*`` one (its
    text says so).

    Parameters
    ----------
    st : MissionState
        The supervisor's state.
    t_s : float
        Time, s.
    toward_net_rad : float
        Heading of the net normal toward the net, rad, NED.
    code : int
        An :class:`EventCode`.
    a0, a1, a2 : float
        The template's fields in order; NaN beyond them.
    events : numpy.ndarray of EVENT_DTYPE
        The buffer; written from row ``n``.
    n : int
        The first free row.

    Returns
    -------
    (MissionState, int)
        The new state and the next free row.
    """
    phase, since_s, heading, n = _escape(
        events, n, t_s, st.phase, st.since_s, st.escape_heading_rad, toward_net_rad, code, a0, a1, a2
    )
    return state_with(st, phase, since_s, heading, st.noted), n


@njit
def _watch_overpowered(p, distance_d_m, t_s, phase, distance_m, horizontal_scale, scale_avg, last_t_s,
                       distance_avg_m, saturated_from_s, saturated_from_m):  # fmt: skip
    """Escape early when saturated thrusters lose ground to the net: by the time the
    vehicle is at min_distance_m it is too late to turn away. Scale and distance are
    averaged over about a wave period, so the wave-frequency swings do not count.
    ``distance_d_m`` is the distance held (the plan's, or a reaction's ramped reference:
    closing in on purpose is no ground lost).

    Returns (scale_avg, last_t_s, distance_avg_m, saturated_from_s, saturated_from_m,
    escape, saturated_for_s, lost_m)."""
    dt = 0.0 if math.isnan(last_t_s) else max(0.0, t_s - last_t_s)
    a = min(1.0, dt / p.overpowered_avg_s)
    scale_avg += a * (horizontal_scale - scale_avg)
    escape, saturated_for_s, lost_m = False, math.nan, math.nan
    if not _near_net(phase) or math.isnan(distance_m):
        saturated_from_s, saturated_from_m, distance_avg_m = math.nan, math.nan, math.nan
    else:
        distance_avg_m = (
            distance_m if math.isnan(distance_avg_m) else distance_avg_m + a * (distance_m - distance_avg_m)
        )
        if scale_avg >= p.overpowered_scale:
            saturated_from_s, saturated_from_m = math.nan, math.nan
        elif math.isnan(saturated_from_s):
            saturated_from_s, saturated_from_m = t_s, distance_avg_m
        else:
            saturated_for_s = t_s - saturated_from_s
            lost_m = saturated_from_m - distance_avg_m
            escape = (
                saturated_for_s >= p.overpowered_s
                and lost_m >= p.overpowered_loss_m
                and distance_avg_m < distance_d_m - p.overpowered_loss_m
            )
    return scale_avg, t_s, distance_avg_m, saturated_from_s, saturated_from_m, escape, saturated_for_s, lost_m


# -- the parts of a tick ---------------------------------------------------------------------------


@njit
def _safety(p, plan, st, inp, toward_net, events, n):
    """Safety, in every phase but the last ones: abort beyond ``max_depth_m``, on a frozen DVL, on
    a net lost for ``lost_net_timeout_s`` or thrusters saturated for ``saturation_abort_s``;
    escape when saturated thrusters lose ground to the net.

    Returns (phase, since_s, n, noted, lost_since, escape_heading, saturated_since, scale_avg,
    last_t, distance_avg, saturated_from_s, saturated_from_m)."""
    nan = math.nan
    t = inp.t_s
    phase, since_s, noted, lost_since = st.phase, st.since_s, st.noted, st.lost_since_s
    escape_heading, saturated_since = st.escape_heading_rad, st.saturated_since_s
    scale_avg, last_t, distance_avg = st.scale_avg, st.last_t_s, st.distance_avg_m
    saturated_from_s, saturated_from_m = st.saturated_from_s, st.saturated_from_m
    if phase not in (ABORT, ABORTED, DONE, ASCEND):
        if inp.depth_m > p.max_depth_m:
            phase, since_s, n = _abort(
                events, n, t, phase, since_s, EventCode.DEPTH_LIMIT, inp.depth_m, p.max_depth_m, nan
            )
        elif inp.nav_status == NAV_DVL_FROZEN:
            phase, since_s, n = _abort(events, n, t, phase, since_s, EventCode.DVL_FROZEN, nan, nan, nan)
        elif _near_net(phase) and inp.nav_status == NAV_LOST:
            lost_since = t if math.isnan(lost_since) else lost_since
            if t - lost_since > p.lost_net_timeout_s:
                phase, since_s, n = _abort(
                    events, n, t, phase, since_s, EventCode.NET_LOST, p.lost_net_timeout_s, nan, nan
                )
            else:
                noted, n = record_note(events, n, t, phase, noted, EventCode.NET_LOST_COASTING, nan, nan, nan)
        if inp.nav_status != NAV_LOST:
            lost_since = nan
        held_m = plan.distance_m if math.isnan(st.distance_ref_m) else st.distance_ref_m
        scale_avg, last_t, distance_avg, saturated_from_s, saturated_from_m, overpowered, for_s, lost_m = (
            _watch_overpowered(
                p, held_m, t, phase, inp.distance_m, inp.horizontal_scale, scale_avg, last_t, distance_avg,
                saturated_from_s, saturated_from_m,
            )
        )  # fmt: skip
        if overpowered:
            phase, since_s, escape_heading, n = _escape(
                events, n, t, phase, since_s, escape_heading, toward_net, EventCode.ESCAPE_OVERPOWERED,
                for_s, lost_m, nan,
            )  # fmt: skip
        if inp.horizontal_scale < p.saturated_scale:
            saturated_since = t if math.isnan(saturated_since) else saturated_since
            if t - saturated_since > p.saturation_note_s:
                noted, n = record_note(
                    events, n, t, phase, noted, EventCode.SATURATED, p.saturation_note_s, nan, nan
                )
            if t - saturated_since > p.saturation_abort_s:
                phase, since_s, n = _abort(
                    events, n, t, phase, since_s, EventCode.SATURATED_TOO_LONG, p.saturation_abort_s, nan, nan
                )
        else:
            saturated_since = nan
    return (phase, since_s, n, noted, lost_since, escape_heading, saturated_since, scale_avg, last_t,
            distance_avg, saturated_from_s, saturated_from_m)  # fmt: skip


@njit
def _back_off(p, inp, phase, since_s, close_count, resume_phase, back_off_entry, escape_heading, toward_net,
              events, n):  # fmt: skip
    """Never closer than ``min_distance_m``: back off, in any phase that moves near the net (the
    search too), until clear; escape when the net keeps closing, or is still too close after
    ``back_off_limit_s``.

    Returns (phase, since_s, n, close_count, resume_phase, back_off_entry, escape_heading,
    backing_off); backing_off: this tick's command is the back-off's."""
    nan = math.nan
    t = inp.t_s
    distance = inp.distance_m
    seen = not math.isnan(distance)
    backing_off = False
    if phase == SEARCH or _near_net(phase):
        closest = inp.closest_return_m
        if math.isnan(closest):
            nearest = distance  # NaN too when neither sees the net
        elif math.isnan(distance):
            nearest = closest
        else:
            nearest = min(distance, closest)
        close_count = close_count + 1 if nearest < p.min_distance_m else 0
        # a few ticks in a row: one noisy return (a fish) is no reason to move
        if close_count >= p.close_ticks and phase != BACK_OFF:
            resume_phase = phase
            back_off_entry = math.inf
            phase, since_s, n = transition(
                events, n, t, phase, since_s, BACK_OFF, EventCode.TOO_CLOSE, nearest, p.min_distance_m, nan
            )
        if phase == BACK_OFF:
            # Escaping is for a net that the trusted estimate sees closing; a raw return
            # alone (a fish?) is enough to back off, never to abort the mission.
            if seen and math.isinf(back_off_entry):
                back_off_entry = distance  # the first trusted distance while backing off
            if math.isnan(nearest) or nearest > p.min_distance_m + p.clear_margin_m:
                phase, since_s, n = transition(
                    events, n, t, phase, since_s, resume_phase, EventCode.CLEAR, nan, nan, nan
                )
            elif seen and t - since_s > p.escape_grace_s and distance < back_off_entry - p.escape_closing_m:
                phase, since_s, escape_heading, n = _escape(
                    events, n, t, phase, since_s, escape_heading, toward_net, EventCode.ESCAPE_NET_CLOSING,
                    distance, nan, nan,
                )  # fmt: skip
            elif t - since_s > p.back_off_limit_s:
                if seen and distance < p.min_distance_m:
                    phase, since_s, escape_heading, n = _escape(
                        events, n, t, phase, since_s, escape_heading, toward_net,
                        EventCode.ESCAPE_STILL_CLOSE, distance, nan, nan,
                    )  # fmt: skip
                else:  # nothing looks backward: never back off blindly for long
                    phase, since_s, n = transition(
                        events, n, t, phase, since_s, resume_phase, EventCode.BACKED_OFF_HOLDING,
                        p.back_off_limit_s, nan, nan,
                    )  # fmt: skip
            else:
                backing_off = True
    return phase, since_s, n, close_count, resume_phase, back_off_entry, escape_heading, backing_off


@njit
def _dive(p, inp, target, phase, since_s, events, n):
    """Dive to the first band; there, acquire the net when it is in sight, else search for it.
    (phase, since_s, n)."""
    nan = math.nan
    if abs(inp.depth_m - target) < p.dive_tolerance_m:
        seen = not math.isnan(inp.distance_m)
        phase, since_s, n = transition(
            events, n, inp.t_s, phase, since_s, ACQUIRE if seen else SEARCH, EventCode.AT_FIRST_DEPTH,
            target, nan, nan,
        )  # fmt: skip
    return phase, since_s, n


@njit
def _search(p, inp, phase, since_s, search_heading, events, n):
    """The expanding square until the net is seen (then acquire it); none in ``search_timeout_s``:
    abort.

    Returns (phase, since_s, n, search_heading, searching, heading_d); searching: this tick's
    command is the search's, on the heading ``heading_d``."""
    nan = math.nan
    t = inp.t_s
    seen = not math.isnan(inp.distance_m)
    searching, heading_d = False, nan
    if seen and (inp.nav_status == NAV_OK or inp.nav_status == NAV_COASTING):
        phase, since_s, n = transition(
            events, n, t, phase, since_s, ACQUIRE, EventCode.NET_SEEN, inp.distance_m, nan, nan
        )
    elif t - since_s > p.search_timeout_s:
        phase, since_s, n = _abort(
            events, n, t, phase, since_s, EventCode.NO_NET_FOUND, p.search_timeout_s, nan, nan
        )
    else:
        if math.isnan(search_heading):
            search_heading = inp.yaw_rad
        leg = expanding_square_leg((t - since_s) / p.search_leg_s)
        searching = True
        heading_d = wrap_angle(search_heading + leg * math.pi / 2)
    return phase, since_s, n, search_heading, searching, heading_d


@njit
def _acquire(p, plan, inp, target, phase, since_s, acquire_ok_since, swept, last_heading, events, n):
    """Hold the following distance; within ``acquire_tolerance_m`` of it for ``acquire_hold_s``:
    follow, the lap's sweep starting from here.

    Returns (phase, since_s, n, acquire_ok_since, swept, last_heading)."""
    t = inp.t_s
    distance, heading = inp.distance_m, inp.net_heading_rad
    seen = not math.isnan(distance)
    if seen and abs(distance - plan.distance_m) < p.acquire_tolerance_m:
        acquire_ok_since = t if math.isnan(acquire_ok_since) else acquire_ok_since
        if t - acquire_ok_since > p.acquire_hold_s:
            swept, last_heading = 0.0, heading
            phase, since_s, n = transition(
                events, n, t, phase, since_s, FOLLOW, EventCode.ACQUIRED, plan.distance_m, target, math.nan
            )
    else:
        acquire_ok_since = math.nan
    return phase, since_s, n, acquire_ok_since, swept, last_heading


@njit
def _sweep(sign, heading, swept, last_heading):
    """The net normal swept in the travel direction (``sign``) on this band; the sum telescopes,
    so heading noise does not add up. (swept, last_heading)."""
    if not math.isnan(heading) and not math.isnan(last_heading):
        swept += sign * wrap_angle(heading - last_heading)
    if not math.isnan(heading):
        last_heading = heading
    return swept, last_heading


@njit
def _sea_set(plan, inp, measuring, band, distance_ref, dip, dip_band, dip_prev):
    """How far the sea sets the vehicle inside the distance guidance holds (the plan's or the
    reaction's reference, plus the sea laws' margin), worst on this band: the reaction's look
    keeps this much outside it. A new band starts its own measure, the last band's kept for
    what is ahead. ``measuring``: this tick counts. (dip, dip_band, dip_prev)."""
    if band != dip_band:
        dip_prev = dip if dip_band >= 0 else 0.0
        dip, dip_band = 0.0, band
    if measuring:
        held_m = plan.distance_m if math.isnan(distance_ref) else distance_ref
        dip = max(dip, held_m + inp.margin_m - inp.distance_m)
    return dip, dip_band, dip_prev


@njit
def _follow(p, bands, t, target, phase, since_s, band, swept, events, n):
    """Follow the net round the band; a lap swept (360 deg plus ``lap_margin_deg``): step to the
    next band, or ascend after the last.

    Returns (phase, since_s, n, band, swept, following); following: this tick's command is
    the band's."""
    following = False
    if swept >= 2 * math.pi + math.radians(p.lap_margin_deg):
        if band + 1 < bands.shape[0]:
            band += 1
            if p.steps_along_net:  # the next lap's sweep starts now, the step flies along the net
                swept = 0.0
            phase, since_s, n = transition(
                events,
                n,
                t,
                phase,
                since_s,
                STEP_DEPTH,
                EventCode.LAP_DONE,
                band + 1.0,
                bands[band],
                math.nan,
            )
        else:
            phase, since_s, n = transition(
                events, n, t, phase, since_s, ASCEND, EventCode.LAST_LAP_DONE, target, math.nan, math.nan
            )
    else:
        following = True
    return phase, since_s, n, band, swept, following


@njit
def _step_depth(p, plan, inp, phase, since_s, band, swept, last_heading, events, n):
    """The depth reference ramps to the new band at ``depth_rate_mps``; within
    ``band_tolerance_m`` of it: follow (a new lap, or the one the step began:
    ``steps_along_net``).

    Returns (phase, since_s, n, swept, last_heading, target, z_ref): the band's depth and the
    ramp's, m."""
    t = inp.t_s
    bands = plan.bands_m
    heading = inp.net_heading_rad
    if p.steps_along_net:  # the step counts toward the new band's lap
        swept, last_heading = _sweep(plan.sign, heading, swept, last_heading)
    target = bands[band]
    start = bands[band - 1] if band > 0 else target
    z_ref = depth_ramp(start, target, p.depth_rate_mps, t - since_s)
    if abs(inp.depth_m - target) < p.band_tolerance_m:
        if not p.steps_along_net:
            swept, last_heading = 0.0, heading
        phase, since_s, n = transition(
            events, n, t, phase, since_s, FOLLOW, EventCode.AT_BAND, band + 1.0, target, math.nan
        )
    return phase, since_s, n, swept, last_heading, target, z_ref


@njit
def _surface(p, inp, phase, since_s, events, n):
    """Ascending or aborting: at the surface, done or aborted. (phase, since_s, n)."""
    if inp.depth_m < p.surface_depth_m:
        phase, since_s, n = transition(
            events, n, inp.t_s, phase, since_s, DONE if phase == ASCEND else ABORTED, EventCode.AT_SURFACE,
            math.nan, math.nan, math.nan,
        )  # fmt: skip
    return phase, since_s, n


@njit
def _ascent_mode(plan, inp, escape_heading):
    """How to rise: escaping (bow from the net), backing away from a net closer than the following
    distance (too close to rise straight up), or straight up."""
    distance = inp.distance_m
    if not math.isnan(escape_heading):
        return MODE_ESCAPE
    if not math.isnan(distance) and distance < plan.distance_m:
        return MODE_BACK_OFF
    return MODE_ASCEND


@njit
def mission_step(p, plan, st, inp, events, n):
    """One supervisor tick: safety, back-off, then the phase's own work.

    Parameters
    ----------
    p : MissionParams
        As :func:`~netpen.brain.mission_records.compiled_params` gives it.
    plan : MissionPlan
    st : MissionState
    inp : MissionInputs
        ``distance_m``/``net_heading_rad`` are the trusted estimate (NaN when there is
        none); ``closest_return_m`` (NaN: none) counts for safety even before the
        estimate trusts the net.
    events : numpy.ndarray of EVENT_DTYPE
        Written from row ``n``; at most 5 events a tick (MAX_EVENTS_PER_TICK rows are
        plenty).
    n : int
        The first free row of ``events``.

    Returns
    -------
    (MissionState, MissionCommandRecord, int)
        The new state, this tick's command and the next free row of ``events``.
    """
    nan = math.nan
    t = inp.t_s
    bands = plan.bands_m
    # the state as locals, packed into a new record at the one exit
    band, swept = st.band, st.swept_rad
    last_heading, search_heading = st.last_net_heading_rad, st.search_heading_rad
    acquire_ok_since = st.acquire_ok_since_s
    finding, finding_band, reactions = st.finding, st.finding_band, st.reactions
    dip, dip_band, dip_prev = st.dip_m, st.dip_band, st.dip_prev_m
    distance_ref, react_ok_since, drift, drift_int = (
        st.distance_ref_m,
        st.react_ok_since_s,
        st.drift_m,
        st.drift_int_m_s,
    )
    dt = 0.0 if math.isnan(st.last_t_s) else max(0.0, inp.t_s - st.last_t_s)  # before safety updates it

    distance, heading = inp.distance_m, inp.net_heading_rad
    seen = not math.isnan(distance)
    target = bands[min(band, bands.shape[0] - 1)]
    toward_net = inp.yaw_rad if math.isnan(heading) else heading  # the bow faces the net
    (phase, since_s, n, noted, lost_since, escape_heading, saturated_since, scale_avg, last_t, distance_avg,
     saturated_from_s, saturated_from_m) = _safety(p, plan, st, inp, toward_net, events, n)  # fmt: skip
    # the command, once a phase has decided it
    cmd_phase, cmd_depth, cmd_mode, cmd_speed, cmd_heading, cmd_surge = phase, 0.0, MODE_ASCEND, 1.0, nan, 0.0
    cmd_distance = nan
    phase, since_s, n, close_count, resume_phase, back_off_entry, escape_heading, decided = _back_off(
        p, inp, phase, since_s, st.close_count, st.resume_phase, st.back_off_entry_m, escape_heading,
        toward_net, events, n,
    )  # fmt: skip
    if decided:
        cmd_phase, cmd_depth, cmd_mode = BACK_OFF, target, MODE_BACK_OFF
    # -- the phases (a transition falls through to the new phase's work) ------------------------
    if not decided and phase == DIVE:
        phase, since_s, n = _dive(p, inp, target, phase, since_s, events, n)
        decided = True
        cmd_phase, cmd_depth, cmd_mode = DIVE, target, MODE_HOVER
    if not decided and phase == SEARCH:
        phase, since_s, n, search_heading, decided, heading_d = _search(
            p, inp, phase, since_s, search_heading, events, n
        )
        if decided:
            cmd_phase, cmd_depth, cmd_mode = SEARCH, target, MODE_SEARCH
            cmd_heading, cmd_surge = heading_d, p.search_speed_mps
    if not decided and phase == ACQUIRE:
        phase, since_s, n, acquire_ok_since, swept, last_heading = _acquire(
            p, plan, inp, target, phase, since_s, acquire_ok_since, swept, last_heading, events, n
        )
        decided = True  # this tick still holds the distance: the lap starts on the next
        cmd_phase, cmd_depth, cmd_mode, cmd_speed = ACQUIRE, target, MODE_FOLLOW, 0.0
    if not decided and (phase == FOLLOW or _reacting(phase)):
        # a reaction's stop sweeps (almost) nothing, and what it drifts along the net is real travel
        swept, last_heading = _sweep(plan.sign, heading, swept, last_heading)
    measuring = not decided and seen and (phase in (FOLLOW, STEP_DEPTH) or _reacting(phase))
    dip, dip_band, dip_prev = _sea_set(plan, inp, measuring, band, distance_ref, dip, dip_band, dip_prev)
    if not decided and _reacting(phase):
        (phase, since_s, n, distance_ref, react_ok_since, finding, drift, drift_int, cmd_phase, cmd_depth,
         cmd_mode, cmd_speed, cmd_distance) = reaction_step(
            p, plan, t, dt, inp, phase, since_s, events, n, target, distance_ref, react_ok_since, finding,
            drift, drift_int, 0.0 if math.isnan(saturated_since) else t - saturated_since,
            max(dip, dip_prev), st.finding_ahead_m,
        )  # fmt: skip
        decided = cmd_phase >= 0
    if not decided and phase == FOLLOW:
        phase, since_s, n, band, swept, decided = _follow(
            p, bands, t, target, phase, since_s, band, swept, events, n
        )
        if decided:
            cmd_phase, cmd_depth, cmd_mode = FOLLOW, target, MODE_FOLLOW
    if not decided and phase == STEP_DEPTH:
        phase, since_s, n, swept, last_heading, target, z_ref = _step_depth(
            p, plan, inp, phase, since_s, band, swept, last_heading, events, n
        )
        decided = True
        if phase == FOLLOW:  # at the new band
            cmd_phase, cmd_depth, cmd_mode = FOLLOW, target, MODE_FOLLOW
        else:  # along-net motion waits for the new band (or flies on: steps_along_net)
            cmd_speed = 1.0 if p.steps_along_net else 0.0
            cmd_phase, cmd_depth, cmd_mode = STEP_DEPTH, z_ref, MODE_FOLLOW
    if not decided and phase in (ASCEND, ABORT):
        phase, since_s, n = _surface(p, inp, phase, since_s, events, n)
        decided = True
        cmd_phase, cmd_depth = phase, max(0.0, inp.depth_m - p.ascend_lead_m)
        cmd_mode = _ascent_mode(plan, inp, escape_heading)
        if cmd_mode == MODE_ESCAPE:
            cmd_heading = escape_heading
    if not decided:  # done or aborted
        cmd_phase, cmd_depth, cmd_mode = phase, 0.0, MODE_ASCEND
    new = MissionState(
        phase=phase,
        band=band,
        since_s=since_s,
        swept_rad=swept,
        last_net_heading_rad=last_heading,
        search_heading_rad=search_heading,
        acquire_ok_since_s=acquire_ok_since,
        saturated_since_s=saturated_since,
        resume_phase=resume_phase,
        lost_since_s=lost_since,
        close_count=close_count,
        back_off_entry_m=back_off_entry,
        escape_heading_rad=escape_heading,
        saturated_from_s=saturated_from_s,
        saturated_from_m=saturated_from_m,
        scale_avg=scale_avg,
        last_t_s=last_t,
        distance_avg_m=distance_avg,
        noted=noted,
        finding=finding,
        finding_band=finding_band,
        reactions=reactions,
        distance_ref_m=distance_ref,
        react_ok_since_s=react_ok_since,
        drift_m=drift,
        drift_int_m_s=drift_int,
        finding_ahead_m=st.finding_ahead_m,
        dip_m=dip,
        dip_band=dip_band,
        dip_prev_m=dip_prev,
    )
    cmd = MissionCommandRecord(
        phase=cmd_phase,
        depth_d_m=cmd_depth,
        mode=cmd_mode,
        speed_scale=cmd_speed,
        heading_d_rad=cmd_heading,
        surge_d_mps=cmd_surge,
        distance_d_m=cmd_distance,
    )
    return new, cmd, n
