"""The inspection supervisor's records and the name tables their codes index.

The compiled supervisor (:func:`netpen.brain.mission.mission_step`, with the reaction to a
finding of :mod:`netpen.brain.mission_reaction`) works over named records
(``NETPEN_NO_JIT=1`` runs the very same code as Python):

- :class:`MissionParams` -- the scenario's ``[mission]`` keys plus the internal
  constants (immutable; :func:`compiled_params` gives the form the kernel takes);
- :class:`MissionState` -- everything the supervisor remembers, returned anew by
  every call (phases and modes are integer codes into :data:`PHASES`/:data:`MODES`,
  "none" is NaN);
- :class:`MissionInputs` -- one tick's measurements;
- :class:`MissionCommandRecord` -- the tick's command, in codes.

What is fixed for a run beyond the parameters (the depth bands, the following distance, the
travel direction) is :class:`netpen.brain.mission_plan.MissionPlan`.

The state is a NamedTuple returned anew rather than a mutable numba record: it is
the pattern ``PlantParams``/``EnvParams`` already use, it behaves the same in
numba and in plain Python (where a structured-array record would be slow and
awkward), it cannot alias, and a fast engine simply carries it in a loop variable.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from netpen._jit import njit
from netpen.brain.sea import SeaParams
from netpen.brain.tasks import SEARCH_LEG_S, SEARCH_SPEED_MPS

# -- the name tables: one code per name, in this order ---------------------------------------------

PHASES = (
    "dive",
    "search",
    "acquire",
    "follow",
    "step_depth",
    "back_off",
    "ascend",
    "abort",
    "aborted",
    "done",
    # the reaction to a finding (appended: the older codes stay what they were)
    "react_stop",  # along-net motion stops; distance and heading to the net held
    "react_close",  # the distance reference ramps in to the inspection distance
    "react_look",  # the confirming look: held at the inspection distance for confirm_s
    "react_back",  # the distance reference ramps back out to the band's d_d
)
DIVE, SEARCH, ACQUIRE, FOLLOW, STEP_DEPTH, BACK_OFF, ASCEND, ABORT, ABORTED, DONE = range(10)
REACT_STOP, REACT_CLOSE, REACT_LOOK, REACT_BACK = range(10, 14)
PHASE_CODES = {name: code for code, name in enumerate(PHASES)}

MODES = ("hover", "search", "follow", "back_off", "ascend", "escape")
MODE_HOVER, MODE_SEARCH, MODE_FOLLOW, MODE_BACK_OFF, MODE_ASCEND, MODE_ESCAPE = range(len(MODES))

NAV_STATUSES = ("ok", "coasting", "lost", "searching", "dvl_frozen")  # the brain's navigation status
NAV_OK, NAV_COASTING, NAV_LOST, NAV_SEARCHING, NAV_DVL_FROZEN = range(len(NAV_STATUSES))
NAV_STATUS_CODES = {name: code for code, name in enumerate(NAV_STATUSES)}


class MissionParams(NamedTuple):
    """The supervisor's parameters: the scenario's ``[mission]`` keys, then internal constants.

    Distances and depths in m, times in s, speeds in m/s, angles in degrees. Immutable
    and hashable (``depths_m`` is a tuple); :func:`compiled_params` gives the form the
    compiled functions take, with ``depths_m`` as a float64 array.
    """

    # -- the scenario's [mission] keys
    depths_m: tuple[float, ...] = ()  # explicit bands; empty: spaced from the camera footprint
    first_depth_m: float = 3.0
    last_depth_m: float = 12.0
    footprint_overlap: float = 0.15  # fraction of the vertical footprint shared by neighbouring bands
    min_distance_m: float = 1.5
    max_depth_m: float = 20.0
    lap_margin_deg: float = 15.0  # sweep this much beyond 360 deg of net normal per band
    lost_net_timeout_s: float = 20.0
    saturation_abort_s: float = 60.0
    search_speed_mps: float = SEARCH_SPEED_MPS
    search_leg_s: float = SEARCH_LEG_S
    search_timeout_s: float = 300.0
    abort_on_thruster_failure: bool = True  # a crippled vehicle leaves the net and surfaces
    # -- the scenario's [mission.reaction] keys (netpen.sim.build maps them)
    react: bool = False  # react to the payload's finding alerts (off: alerts are ignored)
    inspection_distance_m: float = 2.0  # the confirming look's distance to the net
    confirm_s: float = 10.0  # the confirming look's dwell
    max_reactions_per_band: int = 3  # more alerts in one band are noted, not looked at
    steps_along_net: bool = False  # keep moving along the net during depth steps (brain/mission_timing.py)
    # -- internal constants
    react_distance_rate_mps: float = SeaParams().raise_mps  # the distance reference's ramp: the
    # adaptive margin's own rate of change of d_d (netpen.brain.sea), smooth enough not to overshoot
    react_stop_speed_mps: float = 0.05  # along-net speed below this: stopped
    react_settle_s: float = 2.0  # stopped (or at the distance) this long before the next step
    react_step_s: float = 40.0  # a reaction step that has not settled in this long moves on anyway
    react_hold_m: float = 1.0  # drifted this far along the net from where it stopped: back at U_d ...
    react_hold_scale: float = 1.0  # ... but never faster than U_d
    react_hold_ti_s: float = 8.0  # integral time of the hold: U_d is through the water, and a
    # current along the net needs a steady pull against it
    acquire_tolerance_m: float = 0.3
    back_off_limit_s: float = 8.0  # at 0.2 m/s: at most ~1.6 m backward, where no sensor looks
    overpowered_scale: float = 0.9  # horizontal demand scaled below this on average: saturated ...
    overpowered_avg_s: float = 8.0  # (the average's time constant, about a wave period)
    overpowered_s: float = 10.0  # ... for longer than this ...
    overpowered_loss_m: float = 0.5  # ... while the net came this much closer: escape
    escape_closing_m: float = 0.2  # closer than this beyond where back_off began: backing off fails
    acquire_hold_s: float = 5.0
    depth_rate_mps: float = 0.2
    ascend_rate_mps: float = 0.25
    saturated_scale: float = 0.5  # horizontal allocation scale below this: the thrusters are saturated
    saturation_note_s: float = 5.0  # saturated this long: tell the operator along-net speed yields
    close_ticks: int = 5  # too close this many ticks in a row (0.5 s at 10 Hz): one fish is no reason
    clear_margin_m: float = 0.5  # back_off ends this far beyond min_distance_m (hysteresis)
    escape_grace_s: float = 1.0  # backing off needs this long before a closing net counts
    dive_tolerance_m: float = 0.3  # at the first depth within this
    band_tolerance_m: float = 0.2  # at a new band within this
    surface_depth_m: float = 0.5  # shallower than this: at the surface
    ascend_lead_m: float = 1.0  # the depth reference leads the depth this much while ascending


class MissionState(NamedTuple):
    """Everything the supervisor remembers between ticks. Codes index the name tables;
    NaN means "none" (not yet, or not now)."""

    phase: int = DIVE  # into PHASES
    band: int = 0  # index into MissionPlan.bands_m
    since_s: float = 0.0  # when the phase began, s
    swept_rad: float = 0.0  # net normal swept in the travel direction on this band, rad
    last_net_heading_rad: float = math.nan
    search_heading_rad: float = math.nan  # the heading when the search began
    acquire_ok_since_s: float = math.nan  # within acquire_tolerance_m since
    saturated_since_s: float = math.nan  # horizontal scale below saturated_scale since
    resume_phase: int = ACQUIRE  # where back_off returns to
    lost_since_s: float = math.nan  # navigation "lost" since
    close_count: int = 0  # ticks in a row closer than min_distance_m
    back_off_entry_m: float = math.inf  # first trusted distance in this back_off, m
    escape_heading_rad: float = math.nan  # away from the net, once escaping
    saturated_from_s: float = math.nan  # when the averaged saturation began ...
    saturated_from_m: float = math.nan  # ... and the averaged distance then, m
    scale_avg: float = 1.0  # horizontal allocation scale, averaged over a wave period
    last_t_s: float = math.nan  # the previous tick
    distance_avg_m: float = math.nan  # net distance, averaged like scale_avg, m
    noted: int = 0  # bit (1 << code) set once a once-only note (EventCode.once) is recorded
    # the reaction to a finding
    finding: float = math.nan  # the payload's id of the finding being looked at
    finding_band: int = -1  # the band the reactions are counted for ...
    reactions: int = 0  # ... and how many began in it
    distance_ref_m: float = math.nan  # the ramped distance reference; NaN: the plan's distance
    react_ok_since_s: float = math.nan  # stopped / at the distance since
    drift_m: float = 0.0  # along the net (in the travel direction) since it stopped, m
    drift_int_m_s: float = 0.0  # its integral (the hold's integral action), m s
    finding_ahead_m: float = 0.0  # where the finding was, along the net ahead of the camera at the alert, m
    # the sea's measured set toward the net (the reaction's gate and look distance)
    dip_m: float = 0.0  # the worst excursion inside the distance held in this band so far, m
    dip_band: int = -1  # the band dip_m is measured in
    dip_prev_m: float = 0.0  # the band before's, m (where this band's lap has not been yet)


class MissionInputs(NamedTuple):
    """One supervisor tick's inputs; NaN means "none"."""

    t_s: float
    depth_m: float
    yaw_rad: float
    nav_status: int  # into NAV_STATUSES
    distance_m: float  # the trusted net distance, m
    net_heading_rad: float  # the trusted net normal (toward the net), rad
    horizontal_scale: float  # how much of the horizontal demand the allocation achieved (0..1)
    closest_return_m: float  # nearest raw DVL return along the boresight, m (safety only)
    along_speed_mps: float  # velocity over the net along its tangent, m/s (NaN: none); the reaction's
    wave_excursion_m: float  # std of the wave-induced horizontal displacement, m (0: none); the reaction's
    margin_m: float  # the sea laws' adaptive margin held on top of the distance reference, m (0: none)


class MissionCommandRecord(NamedTuple):
    """The compiled step's command, in codes (see :class:`MissionCommand`)."""

    phase: int  # into PHASES
    depth_d_m: float
    mode: int  # into MODES
    speed_scale: float = 1.0  # along-net speed
    heading_d_rad: float = math.nan  # NaN: none
    surge_d_mps: float = 0.0
    distance_d_m: float = math.nan  # the distance to hold from the net, m; NaN: the plan's


def compiled_params(p: MissionParams) -> MissionParams:
    """``p`` as the compiled functions take it.

    Every scalar of its default's type (an int where a float belongs would compile a second
    kernel) and ``depths_m`` a float64 array (one compiled type for any number of bands).

    Parameters
    ----------
    p : MissionParams
        The parameters.

    Returns
    -------
    MissionParams
        The same values, typed for the kernel.
    """
    defaults = MissionParams._field_defaults
    values = {k: type(defaults[k])(v) for k, v in p._asdict().items() if k != "depths_m"}
    return MissionParams(depths_m=np.asarray(p.depths_m, np.float64).reshape(-1), **values)


@njit
def state_with(st, phase, since_s, escape_heading_rad, noted):
    """``st`` with the fields abort, escape and note change (numba has no ``_replace``).

    Parameters
    ----------
    st : MissionState
        The state.
    phase : int
        The phase, into :data:`PHASES`.
    since_s : float
        When the phase began, s.
    escape_heading_rad : float
        The escape heading, rad (NaN: not escaping).
    noted : int
        The once-only notes recorded, a bit per event code.

    Returns
    -------
    MissionState
        ``st`` with those four fields.
    """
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
        escape_heading_rad=escape_heading_rad,
        saturated_from_s=st.saturated_from_s,
        saturated_from_m=st.saturated_from_m,
        scale_avg=st.scale_avg,
        last_t_s=st.last_t_s,
        distance_avg_m=st.distance_avg_m,
        noted=noted,
        finding=st.finding,
        finding_band=st.finding_band,
        reactions=st.reactions,
        distance_ref_m=st.distance_ref_m,
        react_ok_since_s=st.react_ok_since_s,
        drift_m=st.drift_m,
        drift_int_m_s=st.drift_int_m_s,
        finding_ahead_m=st.finding_ahead_m,
        dip_m=st.dip_m,
        dip_band=st.dip_band,
        dip_prev_m=st.dip_prev_m,
    )
