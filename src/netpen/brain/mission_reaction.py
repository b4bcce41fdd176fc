"""The reaction to a finding: the payload's alert, then stop, close in, look, back out, resume.

:func:`mission_alert` takes the payload's alert "a finding worth a look" and begins the
reaction (phase ``react_stop``), or notes why not (the safety gate). :func:`reaction_step` is
the reaction's own state machine, one tick of it, which
:func:`netpen.brain.mission.mission_step` runs in the phases ``react_stop``, ``react_close``,
``react_look`` and ``react_back`` (compiled, like the supervisor).
"""

from __future__ import annotations

import math

from netpen._jit import njit
from netpen.brain.mission_events import EventCode, record_note, transition
from netpen.brain.mission_plan import depth_ramp
from netpen.brain.mission_records import (
    FOLLOW,
    MODE_FOLLOW,
    REACT_BACK,
    REACT_CLOSE,
    REACT_LOOK,
    REACT_STOP,
    MissionState,
    state_with,
)


@njit
def _settled(ok, t_s, ok_since_s, hold_s):
    """(settled, ok_since_s): ``ok`` continuously for ``hold_s``."""
    if not ok:
        return False, math.nan
    ok_since_s = t_s if math.isnan(ok_since_s) else ok_since_s
    return t_s - ok_since_s >= hold_s, ok_since_s


@njit
def reaction_step(p, plan, t, dt, inp, phase, since_s, events, n, target, distance_ref, ok_since, finding,
                  drift, drift_int, saturated_s, sea_set_m, finding_ahead_m):  # fmt: skip
    """One tick of the reaction to a finding: stop, close in, look, back out, resume.

    Each step holds the bow on the net normal (mode follow: the LOS law keeps its crosstrack
    correction, so the distance is held relative to the net). ``react_stop`` asks for no
    along-net speed until the vehicle stands still. From the alert on, the along-net velocity
    over the net is integrated into ``drift``; after the stop the along-net speed asked for
    brings the camera to the finding (``finding_ahead_m`` along from the camera's axis at the
    alert: stopping carries the vehicle past it, a metre or two), a PI law: a fraction
    -(e + int e dt / ``react_hold_ti_s``) / ``react_hold_m`` of U_d with e = drift -
    ``finding_ahead_m``, at most ``react_hold_scale`` (the integral frozen while saturated). U_d
    is through the water: without the integral a current along the net carries the vehicle off
    the finding. The distance reference moves at ``react_distance_rate_mps``
    (:func:`depth_ramp` as a rate limiter) so the distance loop is never asked for a step. A
    step that does not settle in ``react_step_s`` moves on, saying so.

    The look's distance is ``inspection_distance_m`` plus ``sea_set_m`` (the worst excursion
    inside the held distance the supervisor measured in this band and the one before), so the
    sea that set the vehicle in while following sets it no closer than the inspection distance.

    The safety gate: before the look is over, thrusters saturated for longer than
    ``saturation_note_s`` (``saturated_s``: the supervisor's own saturation, horizontal scale below
    ``saturated_scale``, the SATURATED note's criterion) or the trusted distance below
    ``inspection_distance_m`` - ``band_tolerance_m`` (the close step's own tolerance) end the
    reaction early: it backs out at once, saying why.

    Parameters
    ----------
    p : MissionParams
        As :func:`~netpen.brain.mission_records.compiled_params` gives it.
    plan : MissionPlan
        Its following distance and travel sign.
    t : float
        Time, s.
    dt : float
        Time since the supervisor's previous tick, s.
    inp : MissionInputs
        This tick's measurements.
    phase : int
        One of the reaction's phases (``REACT_STOP`` ... ``REACT_BACK``).
    since_s : float
        When the phase began, s.
    events : numpy.ndarray of EVENT_DTYPE
        The buffer; written from row ``n``.
    n : int
        The first free row.
    target : float
        The band's depth, m: the depth reference throughout.
    distance_ref : float
        The ramped distance reference, m; NaN: the plan's distance.
    ok_since : float
        Stopped (or at the distance) since, s; NaN: not.
    finding : float
        The payload's id of the finding.
    drift : float
        Along the net in the travel direction since the alert, m.
    drift_int : float
        Its integral (the hold's integral action), m s.
    saturated_s : float
        How long the thrusters have been saturated, s (0: not).
    sea_set_m : float
        The sea's measured set inside the held distance, m.
    finding_ahead_m : float
        Where the finding was along the net ahead of the camera at the alert, m.

    Returns
    -------
    tuple
        (phase, since_s, n, distance_ref, ok_since, finding, drift, drift_int, cmd_phase,
        cmd_depth, cmd_mode, cmd_speed, cmd_distance); cmd_phase -1: the reaction is over
        (FOLLOW decides this tick).
    """
    nan = math.nan
    seen = not math.isnan(inp.distance_m)
    # the look's reference keeps the sea's set outside the inspection distance (never beyond d_d):
    # the worst excursion inside the held distance measured in this band and the one before
    # (``sea_set_m``), or one standard deviation of the wave-induced displacement the wave filter
    # lets the vehicle ride, whichever is more
    outside_m = max(inp.wave_excursion_m, sea_set_m)
    near = max(p.inspection_distance_m, min(p.inspection_distance_m + outside_m, plan.distance_m))
    if math.isnan(distance_ref):
        distance_ref = plan.distance_m
    elapsed = t - since_s
    if not math.isnan(inp.along_speed_mps):
        drift += plan.sign * inp.along_speed_mps * dt  # in the travel direction, since the alert
    too_close_m = p.inspection_distance_m - p.band_tolerance_m
    if phase != REACT_BACK and saturated_s > p.saturation_note_s:
        phase, since_s, n = transition(
            events, n, t, phase, since_s, REACT_BACK, EventCode.REACT_SATURATED, p.saturation_note_s,
            finding, nan,
        )  # fmt: skip
        ok_since = nan
    elif phase != REACT_BACK and seen and inp.distance_m < too_close_m:
        phase, since_s, n = transition(
            events, n, t, phase, since_s, REACT_BACK, EventCode.REACT_TOO_CLOSE, inp.distance_m, too_close_m,
            finding,
        )  # fmt: skip
        ok_since = nan
    if phase == REACT_STOP:
        speed = abs(inp.along_speed_mps)  # NaN (no velocity): never settled, the timeout moves on
        done, ok_since = _settled(speed < p.react_stop_speed_mps, t, ok_since, p.react_settle_s)
        if done:
            phase, since_s, n = transition(
                events, n, t, phase, since_s, REACT_CLOSE, EventCode.REACT_STOPPED, speed, near, nan
            )
            ok_since = nan
        elif elapsed > p.react_step_s:
            phase, since_s, n = transition(
                events, n, t, phase, since_s, REACT_CLOSE, EventCode.REACT_NOT_STOPPED, speed,
                p.react_step_s, near,
            )  # fmt: skip
            ok_since = nan
    elif phase == REACT_CLOSE:
        distance_ref = depth_ramp(distance_ref, near, p.react_distance_rate_mps, dt)
        there = seen and distance_ref == near and abs(inp.distance_m - near) < p.band_tolerance_m
        done, ok_since = _settled(there, t, ok_since, p.react_settle_s)
        if done:
            phase, since_s, n = transition(
                events, n, t, phase, since_s, REACT_LOOK, EventCode.REACT_AT_DISTANCE, inp.distance_m,
                finding, p.confirm_s,
            )  # fmt: skip
            ok_since = nan
        elif elapsed > p.react_step_s:
            phase, since_s, n = transition(
                events, n, t, phase, since_s, REACT_LOOK, EventCode.REACT_NOT_AT_DISTANCE, inp.distance_m,
                p.react_step_s, finding,
            )  # fmt: skip
            ok_since = nan
    elif phase == REACT_LOOK:
        if elapsed >= p.confirm_s:
            phase, since_s, n = transition(
                events,
                n,
                t,
                phase,
                since_s,
                REACT_BACK,
                EventCode.REACT_LOOKED,
                finding,
                plan.distance_m,
                nan,
            )
    else:  # REACT_BACK
        distance_ref = depth_ramp(distance_ref, plan.distance_m, p.react_distance_rate_mps, dt)
        there = (
            seen
            and distance_ref == plan.distance_m
            and abs(inp.distance_m - plan.distance_m) < p.acquire_tolerance_m
        )
        done, ok_since = _settled(there, t, ok_since, 0.0)
        timeout = elapsed > p.react_step_s
        if done or timeout:
            code = EventCode.REACT_RESUME if done else EventCode.REACT_NOT_BACK
            a1 = finding if done else p.react_step_s
            a2 = nan if done else finding
            phase, since_s, n = transition(events, n, t, phase, since_s, FOLLOW, code, inp.distance_m, a1, a2)
            return phase, since_s, n, nan, nan, nan, 0.0, 0.0, -1, 0.0, MODE_FOLLOW, 1.0, nan
    if phase == REACT_LOOK:  # a look begun on the timeout keeps closing in while it looks
        distance_ref = depth_ramp(distance_ref, near, p.react_distance_rate_mps, dt)
    speed = 0.0
    if phase != REACT_STOP:  # hold the camera at the finding: stopping carried it past
        demand = -(drift - finding_ahead_m + drift_int / p.react_hold_ti_s) / p.react_hold_m
        speed = max(-p.react_hold_scale, min(p.react_hold_scale, demand))
        if speed == demand:  # anti-windup: integrate only while the demand is met
            drift_int += (drift - finding_ahead_m) * dt
    return (phase, since_s, n, distance_ref, ok_since, finding, drift, drift_int, phase, target, MODE_FOLLOW,
            speed, distance_ref)  # fmt: skip


@njit
def mission_alert(p, st, t_s, finding, confidence, azimuth_rad, depth_m, events, n, margin_m=0.0,
                  distance_d_m=math.inf, ahead_m=0.0):  # fmt: skip
    """The payload's alert "a finding worth a look": begin the reaction, or note why not.

    Only while following the net (``FOLLOW``), with the reaction on (``p.react``), when the
    vehicle can afford to close in (the safety gate: thrusters not saturated on average,
    ``scale_avg`` at least ``overpowered_scale``, and the sea laws' adaptive margin not raised so
    far that ``inspection_distance_m`` + margin reaches the following distance: the margin stays
    in force on top of the look's distance, so such a look could come no closer, and the sea
    pushes harder than the reverse thrust holds; nor the sea's measured set, ``dip_m`` or
    ``dip_prev_m``: the worst excursion inside the held distance in this band or the one before,
    which the look keeps outside the inspection distance) and
    with fewer than ``max_reactions_per_band`` reactions begun in this band. The alert is
    noted first (its reason: the finding and the detector's confidence), then the transition
    to ``react_stop`` (where the finding is) or the note why it is not looked at.

    Parameters
    ----------
    p : MissionParams
        As :func:`compiled_params` gives it.
    st : MissionState
        The supervisor's state.
    t_s : float
        Time, s.
    finding : float
        The payload's id of the finding.
    confidence : float
        The detector's confidence in [0, 1].
    azimuth_rad : float
        Net normal heading (toward the net) where the finding is, rad, NED: its azimuth in
        net coordinates.
    depth_m : float
        Depth of the finding, m.
    events : numpy.ndarray of EVENT_DTYPE
        The buffer; written from row ``n``.
    n : int
        The first free row.
    margin_m : float
        The sea laws' adaptive margin on the following distance now, m (0: none raised).
    distance_d_m : float
        The following distance d_d the margin is added to, m.
    ahead_m : float
        How far along the net the finding lies ahead of the camera's axis, in the travel
        direction, m: the reaction's hold brings the camera back to it.

    Returns
    -------
    (MissionState, int)
        The new state and the next free row.
    """
    if not p.react:
        return st, n
    nan = math.nan
    noted, n = record_note(
        events, n, t_s, st.phase, st.noted, EventCode.FINDING_ALERT, finding, confidence, nan
    )
    st = state_with(st, st.phase, st.since_s, st.escape_heading_rad, noted)
    if st.phase != FOLLOW:
        noted, n = record_note(
            events, n, t_s, st.phase, st.noted, EventCode.REACT_SKIPPED_PHASE, finding, nan, nan
        )
        return state_with(st, st.phase, st.since_s, st.escape_heading_rad, noted), n
    if st.scale_avg < p.overpowered_scale:
        noted, n = record_note(
            events, n, t_s, st.phase, st.noted, EventCode.REACT_REFUSED_SATURATED, finding, st.scale_avg,
            p.overpowered_scale,
        )  # fmt: skip
        return state_with(st, st.phase, st.since_s, st.escape_heading_rad, noted), n
    if margin_m > 0.0 and p.inspection_distance_m + margin_m >= distance_d_m:
        noted, n = record_note(
            events, n, t_s, st.phase, st.noted, EventCode.REACT_REFUSED_MARGIN, finding, margin_m, nan
        )
        return state_with(st, st.phase, st.since_s, st.escape_heading_rad, noted), n
    sea_set_m = max(st.dip_m, st.dip_prev_m)
    if p.inspection_distance_m + sea_set_m > distance_d_m - p.band_tolerance_m:  # no closer than this
        noted, n = record_note(
            events, n, t_s, st.phase, st.noted, EventCode.REACT_REFUSED_SEA, finding, sea_set_m,
            p.inspection_distance_m,
        )  # fmt: skip
        return state_with(st, st.phase, st.since_s, st.escape_heading_rad, noted), n
    reactions = st.reactions if st.finding_band == st.band else 0
    if reactions >= p.max_reactions_per_band:
        noted, n = record_note(
            events, n, t_s, st.phase, st.noted, EventCode.REACT_SKIPPED_BAND, finding, float(reactions), nan
        )
        return state_with(st, st.phase, st.since_s, st.escape_heading_rad, noted), n
    az_deg = math.degrees(azimuth_rad) % 360.0
    phase, since_s, n = transition(events, n, t_s, st.phase, st.since_s, REACT_STOP, EventCode.REACT_STOP,
                                   finding, az_deg, depth_m)  # fmt: skip
    return MissionState(
        phase=phase,
        band=st.band,
        since_s=since_s,
        swept_rad=st.swept_rad,
        last_net_heading_rad=st.last_net_heading_rad,
        search_heading_rad=st.search_heading_rad,
        acquire_ok_since_s=st.acquire_ok_since_s,
        saturated_since_s=st.saturated_since_s,
        resume_phase=st.resume_phase,
        lost_since_s=st.lost_since_s,
        close_count=st.close_count,
        back_off_entry_m=st.back_off_entry_m,
        escape_heading_rad=st.escape_heading_rad,
        saturated_from_s=st.saturated_from_s,
        saturated_from_m=st.saturated_from_m,
        scale_avg=st.scale_avg,
        last_t_s=st.last_t_s,
        distance_avg_m=st.distance_avg_m,
        noted=st.noted,
        finding=finding,
        finding_band=st.band,
        reactions=reactions + 1,
        distance_ref_m=math.nan,
        react_ok_since_s=math.nan,
        drift_m=0.0,
        drift_int_m_s=0.0,
        finding_ahead_m=ahead_m,
        dip_m=st.dip_m,
        dip_band=st.dip_band,
        dip_prev_m=st.dip_prev_m,
    ), n
