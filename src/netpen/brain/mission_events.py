"""The mission log's typed events: their codes and texts, the compiled writers, the log entries.

Events are (t_s, code, from_phase, to_phase, args) rows of :data:`EVENT_DTYPE`, written by
the compiled functions into a small buffer that the caller owns; :class:`EventCode` is the
one table of codes with the text template of each, and :func:`describe` turns an event back
into its text. A note is an event whose phases are equal: :func:`record_note` writes one,
:func:`transition` changes the phase and writes why. :func:`events_from_rows` turns the rows
into the log's :class:`MissionEvent` entries.
"""

from __future__ import annotations

import string
from collections.abc import Sequence
from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from netpen._jit import njit
from netpen.brain.mission_records import PHASES

ESCAPING = ": escaping away from the net to the surface"  # every escape's reason ends so
N_EVENT_ARGS = 3
MAX_EVENTS_PER_TICK = 8  # a tick records at most 5 (2 notes, 3 transitions): room to spare
EVENT_DTYPE = np.dtype(
    [
        ("t_s", np.float64),
        ("code", np.int64),  # an EventCode
        ("from_phase", np.int64),  # into PHASES
        ("to_phase", np.int64),  # = from_phase: a note
        ("args", np.float64, (N_EVENT_ARGS,)),  # the template's fields in order; NaN beyond them
    ]
)


class _Formatter(string.Formatter):
    """str.format plus the specs ``mask`` (a bit mask of thrusters, shown 1-based: "1, 3") and
    ``side`` (+1 starboard, -1 port)."""

    def format_field(self, value, format_spec):
        if format_spec == "mask":
            bits = int(value)
            return ", ".join(str(i + 1) for i in range(63) if bits >> i & 1)
        if format_spec == "side":  # +1 starboard, -1 port
            return "starboard" if value > 0 else "port"
        return format(value, format_spec)


_FORMATTER = _Formatter()


class EventCode(IntEnum):
    """Every event the mission log knows: code, text template (its fields are the event's
    arguments, in order) and whether a note is once-only (``once``: remembered in
    ``MissionState.noted``). Codes are stable (they are in events.jsonl) and below 63."""

    def __new__(cls, value: int, template: str | None, once: bool = False):
        obj = int.__new__(cls, value)
        obj._value_ = value
        obj.template = template
        obj.once = once
        obj.arg_names = tuple(f for _, f, _, _ in _FORMATTER.parse(template or "") if f)
        return obj

    TEXT = 0, None  # free text from Python (MissionSupervisor.note/abort/escape with a str)
    # progress
    AT_FIRST_DEPTH = 1, "at the first depth {depth_m:.1f} m"
    NET_SEEN = 2, "net seen at {distance_m:.1f} m"
    ACQUIRED = 3, "holding {distance_m:g} m from the net; band 1 at {depth_m:.1f} m"
    LAP_DONE = 4, "lap done; to band {band:.0f} at {depth_m:.1f} m"
    LAST_LAP_DONE = 5, "lap done at the last band ({depth_m:.1f} m)"
    AT_BAND = 6, "at band {band:.0f} ({depth_m:.1f} m)"
    AT_SURFACE = 7, "at the surface"
    # back-off
    TOO_CLOSE = 8, "{distance_m:.2f} m from the net, closer than {min_distance_m:g} m"
    CLEAR = 9, "clear of the net again"
    BACKED_OFF_HOLDING = 10, "backed off for {limit_s:g} s: holding"
    # aborts
    DEPTH_LIMIT = 11, "depth {depth_m:.1f} m beyond the limit {max_depth_m:.1f} m"
    DVL_FROZEN = 12, "DVL frozen: its messages repeat"
    NET_LOST = 13, "net lost: no good fit for {timeout_s:g} s after coasting"
    SATURATED_TOO_LONG = 14, "thrusters saturated for more than {limit_s:g} s"
    NO_NET_FOUND = 15, "no net found in {timeout_s:g} s of search"
    THRUSTERS_FAILED = 16, "thruster(s) {thrusters:mask} failed: too little thrust left to work near the net"
    # escapes (aborts that turn the bow from the net)
    ESCAPE_OVERPOWERED = (
        17,
        "thrusters saturated for {duration_s:.0f} s and {lost_m:.2f} m lost to the net" + ESCAPING,
    )
    ESCAPE_NET_CLOSING = 18, "net closing to {distance_m:.2f} m at full reverse thrust" + ESCAPING
    ESCAPE_STILL_CLOSE = 19, "still {distance_m:.2f} m from the net after backing off" + ESCAPING
    ESCAPE_THRUSTERS_FAILED = (
        20,
        "thruster(s) {thrusters:mask} failed: too little thrust left to work near the net" + ESCAPING,
    )
    ESCAPE_CURRENT = (  # the safety floor's measure of the sea (netpen.brain.safety)
        61,
        "current {speed_mps:.2f} m/s onto the net toward {toward_deg:03.0f} deg beyond the vehicle's "
        "{limit_mps:.2f} m/s" + ESCAPING,
    )
    # notes (from the supervisor, then from the brain)
    NET_LOST_COASTING = 21, "net lost: coasting on the last estimate", True
    SATURATED = (
        22,
        "thrusters saturated for {duration_s:g} s: along-net speed yields to distance keeping",
        True,
    )
    VELOCITY_LOST = 23, "no DVL velocity: holding the last horizontal thrust while coasting", True
    DVL_BEAM_REJECTED = 24, "DVL beam {beam:.0f} rejected (stuck or inconsistent): navigating on the others"
    DVL_NAN_RANGES = 25, "DVL message with NaN ranges flagged valid: those beams are ignored", True
    THRUSTERS_REPORT_FAILURE = 26, "thruster(s) {thrusters:mask} report failure: allocation uses the others"
    THRUSTERS_HEALTHY = 27, "all thrusters report healthy again", True
    CURRENT = 28, "water current {speed_mps:.2f} m/s toward {toward_deg:03.0f} deg"
    CURRENT_CHANGED = (
        29,
        "water current {speed_mps:.2f} m/s toward {toward_deg:03.0f} deg (was {was_mps:.2f} m/s)",
    )
    # operator actions (netpen.brain.operator), in every task
    OPERATOR_HOLD = 30, "operator: hold"
    OPERATOR_RESUME = 31, "operator: autonomy resumed"
    OPERATOR_MANUAL = 32, "operator: manual control"
    OPERATOR_RELEASED = 33, "operator: manual input released: holding"
    OPERATOR_ABORT = 34, "operator: abort to the surface"
    OPERATOR_DISTANCE = 35, "operator: desired distance {distance_m:g} m (was {was_m:g} m)"
    OPERATOR_SPEED = 36, "operator: desired speed {speed_mps:g} m/s (was {was_mps:g} m/s)"
    OPERATOR_DEPTH = 37, "operator: desired depth {depth_m:g} m (was {was_m:g} m)"
    OPERATOR_DIRECTION = 38, "operator: travel to {side:side} (was {was:side})"
    # the reaction to a finding (netpen.inspection.payload alerts, the brain applies them)
    FINDING_ALERT = 39, "payload: finding {finding:.0f} worth a look (confidence {confidence:.2f})"
    REACT_STOP = (
        40,
        "finding {finding:.0f} at net heading {azimuth_deg:03.0f} deg, depth {depth_m:.1f} m: "
        "stopping along-net motion",
    )
    REACT_STOPPED = 41, "stopped ({speed_mps:.2f} m/s along the net): closing to {distance_m:.2f} m"
    REACT_NOT_STOPPED = (
        42,
        "still {speed_mps:.2f} m/s along the net after {limit_s:g} s: closing to {distance_m:.2f} m anyway",
    )
    REACT_AT_DISTANCE = (
        43,
        "at {distance_m:.2f} m: confirming look at finding {finding:.0f} for {confirm_s:g} s",
    )
    REACT_NOT_AT_DISTANCE = (
        44,
        "{distance_m:.2f} m from the net after {limit_s:g} s: confirming look at finding {finding:.0f} "
        "from there",
    )
    REACT_LOOKED = 45, "look at finding {finding:.0f} done: backing out to {distance_m:g} m"
    REACT_RESUME = 46, "back at {distance_m:.2f} m: resuming along-net motion after finding {finding:.0f}"
    REACT_NOT_BACK = (
        47,
        "{distance_m:.2f} m from the net after {limit_s:g} s: resuming along-net motion after finding "
        "{finding:.0f}",
    )
    REACT_SKIPPED_BAND = 48, "finding {finding:.0f} not looked at: {count:.0f} looks in this band already"
    REACT_SKIPPED_PHASE = 49, "finding {finding:.0f} not looked at: not following the net"
    FINDING_CONFIRMED = (
        58,
        "payload: finding {finding:.0f} confirmed by the close look (best frame {frame:.0f}, "
        "confidence {confidence:.2f})",
    )
    FINDING_REJECTED = (
        59,
        "payload: finding {finding:.0f} not confirmed by the close look (seen in {seen:.0f} of "
        "{frames:.0f} frames)",
    )
    # the reaction's safety gate: no close look the thrusters cannot afford
    REACT_REFUSED_SATURATED = (
        54,
        "finding {finding:.0f} not looked at: thrusters saturated ({scale:.2f} of the demand met on "
        "average, below {limit:.2f}): no thrust to spare for closing in",
    )
    REACT_REFUSED_MARGIN = (
        55,
        "finding {finding:.0f} not looked at: the sea raised the distance margin by {margin_m:.2f} m: "
        "no closing in",
    )
    REACT_REFUSED_SEA = (
        60,
        "finding {finding:.0f} not looked at: the sea has set the vehicle {set_m:.2f} m inside the distance "
        "held in this band: a look at {distance_m:.2f} m cannot come closer than the following distance",
    )
    REACT_SATURATED = (
        56,
        "thrusters saturated for {duration_s:g} s during the reaction to finding {finding:.0f}: "
        "backing out early",
    )
    REACT_TOO_CLOSE = (
        57,
        "{distance_m:.2f} m from the net, closer than {limit_m:.2f} m, during the reaction to finding "
        "{finding:.0f}: backing out early",
    )
    # mission timing (netpen.brain.mission_timing), [mission] plan = "predict" or "fastest"
    MISSION_PREDICTED = 50, "mission predicted: {total_s:.0f} s ({lap_s:.0f} s a lap, {speed_mps:.2f} m/s)"
    MISSION_REPREDICTED = 51, "mission time re-predicted {total_s:.0f} s (laps {ratio:.2f} x the prediction)"
    DIRECTION_CHOSEN = 52, "plan: travel to {side:side}, {saving_s:.0f} s a lap sooner than the other way"
    BANDS_ORDERED = 53, "plan: bands from {first_m:.1f} m to {last_m:.1f} m, {saving_s:.0f} s sooner"


assert all(0 <= c < 63 and len(c.arg_names) <= N_EVENT_ARGS for c in EventCode)
ONCE_MASK = sum(1 << int(c) for c in EventCode if c.once)  # a global int: numba freezes it


@dataclass
class MissionEvent:
    """One entry of the mission log: a transition, or a note when the phases are equal."""

    t_s: float
    from_phase: str
    to_phase: str
    reason: str  # the text, = describe(self)
    code: EventCode = EventCode.TEXT
    args: tuple[float, ...] = ()  # the template's fields, in order


def describe(event: MissionEvent | int, args: Sequence[float] = ()) -> str:
    """The text of an event.

    Parameters
    ----------
    event : MissionEvent or int
        An event (its ``code`` and ``args``; free text is its ``reason``), or an
        :class:`EventCode`.
    args : sequence of float
        With a code: the template's fields in order (thruster masks, band and beam
        numbers as floats too).

    Returns
    -------
    str
        The reason text, exactly as the mission log has always written it.
    """
    if isinstance(event, MissionEvent):
        if event.code == EventCode.TEXT:
            return event.reason
        code, args = EventCode(event.code), event.args
    else:
        code = EventCode(event)
    if code.template is None:
        raise ValueError("free text (EventCode.TEXT) has no template")
    if len(args) != len(code.arg_names):
        raise ValueError(
            f"{code.name} takes {len(code.arg_names)} arguments {code.arg_names}, got {len(args)}"
        )
    return _FORMATTER.format(
        code.template, **{k: float(v) for k, v in zip(code.arg_names, args, strict=True)}
    )


# -- the compiled writers ------------------------------------------------------------------------


@njit
def _emit(events, n, t_s, code, from_phase, to_phase, a0, a1, a2):
    """Write one event into row ``n`` of ``events``; the next free row."""
    if n >= events.shape[0]:  # numba does not bounds-check: never write past the buffer
        raise ValueError("mission event buffer full")
    e = events[n]
    e["t_s"] = t_s
    e["code"] = code
    e["from_phase"] = from_phase
    e["to_phase"] = to_phase
    e["args"][0] = a0
    e["args"][1] = a1
    e["args"][2] = a2
    return n + 1


@njit
def transition(events, n, t_s, phase, since_s, to_phase, code, a0, a1, a2):
    """Change phase, recording why; nothing when already there.

    Parameters
    ----------
    events : numpy.ndarray of EVENT_DTYPE
        The buffer; written at row ``n``.
    n : int
        The first free row.
    t_s : float
        Time, s.
    phase : int
        The phase now, into :data:`~netpen.brain.mission_records.PHASES`.
    since_s : float
        When it began, s.
    to_phase : int
        The phase to go to.
    code : int
        An :class:`EventCode`: why.
    a0, a1, a2 : float
        The template's fields in order; NaN beyond them.

    Returns
    -------
    (int, float, int)
        The phase, when it began (s) and the next free row.
    """
    if to_phase != phase:
        n = _emit(events, n, t_s, code, phase, to_phase, a0, a1, a2)
        return to_phase, t_s, n
    return phase, since_s, n


@njit
def record_note(events, n, t_s, phase, noted, code, a0, a1, a2):
    """Record a note (an event that keeps the phase); a once-only code only once.

    Parameters
    ----------
    events : numpy.ndarray of EVENT_DTYPE
        The buffer; written at row ``n``.
    n : int
        The first free row.
    t_s : float
        Time, s.
    phase : int
        The phase, into :data:`~netpen.brain.mission_records.PHASES` (both of the note's phases).
    noted : int
        The once-only notes recorded so far, bit ``1 << code`` each (``MissionState.noted``).
    code : int
        An :class:`EventCode`.
    a0, a1, a2 : float
        The template's fields in order; NaN beyond them.

    Returns
    -------
    (int, int)
        ``noted`` with this note's bit when it is once-only, and the next free row.
    """
    bit = 1 << code
    if ONCE_MASK & bit:
        if noted & bit:
            return noted, n
        noted |= bit
    return noted, _emit(events, n, t_s, code, phase, phase, a0, a1, a2)


# -- the log -------------------------------------------------------------------------------------


def events_from_rows(rows: np.ndarray, noted: set[str], text: str | None = None) -> list[MissionEvent]:
    """The log entries of event rows (:data:`EVENT_DTYPE`) the compiled supervisor wrote.

    A note whose text is in ``noted`` is dropped (every note is logged once), and its text
    is added there.

    Parameters
    ----------
    rows : numpy.ndarray of EVENT_DTYPE
        The rows, in order.
    noted : set of str
        The texts of the notes already logged; updated.
    text : str, optional
        The text of a free-text (``EventCode.TEXT``) row.

    Returns
    -------
    list of MissionEvent
    """
    out = []
    for row in rows:
        code = EventCode(int(row["code"]))
        args = tuple(float(a) for a in row["args"][: len(code.arg_names)])
        reason = text if code == EventCode.TEXT else describe(code, args)
        frm, to = PHASES[int(row["from_phase"])], PHASES[int(row["to_phase"])]
        if frm == to:
            if reason in noted:
                continue
            noted.add(reason)
        out.append(MissionEvent(float(row["t_s"]), frm, to, reason, code, args))
    return out
