"""The thin Python owner of the compiled supervisor, as the brain uses it.

:class:`MissionSupervisor` holds the supervisor's state, calls the compiled functions
(:func:`netpen.brain.mission.mission_step`, :func:`netpen.brain.mission_reaction.mission_alert`,
notes, aborts and escapes) and keeps the events as :class:`~netpen.brain.mission_events.MissionEvent`;
:class:`MissionCommand` is the tick's command with names for its codes, :class:`MissionStateView`
the state's.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from netpen.brain.mission import mission_abort, mission_escape, mission_note, mission_step
from netpen.brain.mission_camera import CameraConfig
from netpen.brain.mission_events import (
    ESCAPING,
    EVENT_DTYPE,
    MAX_EVENTS_PER_TICK,
    N_EVENT_ARGS,
    EventCode,
    MissionEvent,
    describe,
    events_from_rows,
)
from netpen.brain.mission_plan import depth_bands, mission_plan
from netpen.brain.mission_reaction import mission_alert
from netpen.brain.mission_records import (
    MODES,
    NAV_STATUS_CODES,
    PHASES,
    MissionInputs,
    MissionParams,
    MissionState,
    compiled_params,
)


@dataclass(frozen=True)
class MissionCommand:
    """What the supervisor wants this tick; the brain turns it into references."""

    phase: str
    depth_d_m: float
    mode: str  # "hover", "search", "follow", "back_off", "ascend", "escape"
    speed_scale: float = 1.0  # along-net speed
    heading_d_rad: float | None = None
    surge_d_mps: float = 0.0
    distance_d_m: float | None = None  # the distance to hold from the net (a reaction); None: d_d


class MissionStateView:
    """Read-only view of a :class:`MissionState` with names for its codes.

    ``phase`` and ``resume_phase`` as str, ``band`` as int; every other field as in the record.

    Parameters
    ----------
    record : MissionState
        The state viewed.
    """

    __slots__ = ("record",)

    def __init__(self, record: MissionState):
        self.record = record

    @property
    def phase(self) -> str:
        """Current phase, a name from :data:`PHASES`."""
        return PHASES[self.record.phase]

    @property
    def resume_phase(self) -> str:
        """Phase a back-off returns to, a name from :data:`PHASES`."""
        return PHASES[self.record.resume_phase]

    @property
    def band(self) -> int:
        """Index of the current depth band (0-based)."""
        return int(self.record.band)

    def __getattr__(self, name: str):
        if name == "record":  # not set yet (copy, unpickling): no recursion through __getattr__
            raise AttributeError(name)
        return getattr(self.record, name)

    def __repr__(self) -> str:
        return f"MissionStateView(phase={self.phase!r}, band={self.band}, record={self.record!r})"


def _none_to_nan(x: float | None) -> float:
    return math.nan if x is None else float(x)


def _pad(args: Sequence[float]) -> tuple[float, float, float]:
    a = [float(v) for v in args] + [math.nan] * (N_EVENT_ARGS - len(args))
    return a[0], a[1], a[2]


class MissionSupervisor:
    """The thin Python owner of the compiled supervisor: holds its state, calls
    :func:`mission_step` and keeps the log as :class:`MissionEvent`.

    Parameters
    ----------
    params : MissionParams
    camera : CameraConfig
        Spaces the bands when ``params.depths_m`` is empty.
    distance_m : float
        The following distance, m.
    direction : str
        "starboard" or "port": the travel direction along the net.
    """

    def __init__(self, params: MissionParams, camera: CameraConfig, distance_m: float, direction: str):
        self.params = params
        self.bands = depth_bands(params, camera, distance_m)
        self.distance_m = distance_m
        self.plan = mission_plan(params, camera, distance_m, direction)
        self.sign = self.plan.sign
        self.kernel_params = compiled_params(params)
        self.record = MissionState()
        self.events: list[MissionEvent] = []
        self._noted: set[str] = set()  # every note's text is recorded once, whatever its code
        self._buffer = np.zeros(MAX_EVENTS_PER_TICK, EVENT_DTYPE)
        # for the brain's compiled glue (netpen.brain.tick), which writes several notes at once
        self.buffer = np.zeros(4 * MAX_EVENTS_PER_TICK, EVENT_DTYPE)

    @property
    def state(self) -> MissionStateView:
        """Read-only view of the supervisor's state."""
        return MissionStateView(self.record)

    def _keep(self, n: int, text: str | None = None) -> None:
        """Append the buffer's first ``n`` events to the log (``text`` for free text)."""
        self.events.extend(events_from_rows(self._buffer[:n], self._noted, text))

    def keep(self, n: int) -> None:
        """Append the first ``n`` events the brain's compiled glue wrote into :attr:`buffer` to the
        log (every note's text once).

        Parameters
        ----------
        n : int
            How many rows of :attr:`buffer` were written.
        """
        if n:
            self.events.extend(events_from_rows(self.buffer[:n], self._noted))

    @staticmethod
    def _code_and_text(reason: str | int, args: Sequence[float], suffix: str = "") -> tuple[int, str]:
        if isinstance(reason, str):
            return int(EventCode.TEXT), reason + suffix
        return int(reason), describe(reason, args)

    def note(self, t: float, reason: str | int, *args: float) -> None:
        """Record something the operator must know that does not change the phase, once.

        Parameters
        ----------
        t : float
            Time, s.
        reason : str or int
            Free text, or an :class:`EventCode`.
        *args : float
            The code's template fields.
        """
        code, text = self._code_and_text(reason, args)
        if text in self._noted:
            return
        self.record, n = mission_note(self.record, float(t), code, *_pad(args), self._buffer, 0)
        self._keep(n, text)

    def abort(self, t: float, reason: str | int, *args: float) -> None:
        """Abort to the surface (unless already aborting).

        Parameters
        ----------
        t : float
            Time, s.
        reason : str or int
            Free text, or an :class:`EventCode`.
        *args : float
            The code's template fields.
        """
        code, text = self._code_and_text(reason, args)
        self.record, n = mission_abort(self.record, float(t), code, *_pad(args), self._buffer, 0)
        self._keep(n, text)

    def escape(self, t: float, toward_net_rad: float, reason: str | int, *args: float) -> None:
        """Abort, turning the bow away from the net (``toward_net_rad`` + pi) and pushing away.

        Parameters
        ----------
        t : float
            Time, s.
        toward_net_rad : float
            Heading of the net normal toward the net, rad, NED.
        reason : str or int
            Free text (the log adds ": escaping away from the net to the surface") or an
            ``ESCAPE_*`` :class:`EventCode`.
        *args : float
            The code's template fields.
        """
        code, text = self._code_and_text(reason, args, ESCAPING)
        self.record, n = mission_escape(
            self.record, float(t), float(toward_net_rad), code, *_pad(args), self._buffer, 0
        )
        self._keep(n, text)

    def step(
        self,
        t: float,
        depth_m: float,
        yaw_rad: float,
        nav_status: str,
        distance_m: float | None,
        net_heading_rad: float | None,
        horizontal_scale: float,
        closest_return_m: float | None = None,
        along_speed_mps: float | None = None,
        wave_excursion_m: float = 0.0,
        margin_m: float = 0.0,
    ) -> MissionCommand:
        """One supervisor tick (:func:`mission_step`).

        Parameters
        ----------
        t : float
            Time, s.
        depth_m : float
            Depth, m (NED, down positive).
        yaw_rad : float
            Heading, rad, NED.
        nav_status : str
            The navigation status, one of :data:`NAV_STATUSES`.
        distance_m : float or None
            The trusted net distance, m; None when there is none.
        net_heading_rad : float or None
            The trusted net normal heading toward the net, rad, NED; None when there is none.
        horizontal_scale : float
            How much of the horizontal force demand the allocation achieved, 0..1.
        closest_return_m : float or None, optional
            Nearest raw DVL return along the boresight, m, which counts for safety even before
            the estimate trusts the net.
        along_speed_mps : float or None, optional
            Velocity over the net along its tangent, m/s (a reaction's stop waits for it to
            settle); None when there is none.
        wave_excursion_m : float, optional
            Standard deviation of the wave-induced horizontal displacement, m (0: none); a
            reaction's look keeps it outside the inspection distance.
        margin_m : float, optional
            The sea laws' adaptive margin held on top of the distance reference, m (0: none): the
            sea's set toward the net is measured against reference + margin.

        Returns
        -------
        MissionCommand
            Phase, depth reference (m), mode, along-net speed scale, heading reference (rad, NED,
            or None) and surge reference (m/s).
        """
        inp = MissionInputs(
            float(t),
            float(depth_m),
            float(yaw_rad),
            NAV_STATUS_CODES[nav_status],
            _none_to_nan(distance_m),
            _none_to_nan(net_heading_rad),
            float(horizontal_scale),
            _none_to_nan(closest_return_m),
            _none_to_nan(along_speed_mps),
            float(wave_excursion_m),
            float(margin_m),
        )
        self.record, c, n = mission_step(self.kernel_params, self.plan, self.record, inp, self._buffer, 0)
        self._keep(n)
        return MissionCommand(  # plain floats: without numba the bands' np.float64 would leak out
            PHASES[c.phase],
            float(c.depth_d_m),
            MODES[c.mode],
            float(c.speed_scale),
            None if math.isnan(c.heading_d_rad) else float(c.heading_d_rad),
            float(c.surge_d_mps),
            None if math.isnan(c.distance_d_m) else float(c.distance_d_m),
        )

    def alert(
        self,
        t: float,
        finding: int,
        confidence: float,
        azimuth_rad: float,
        depth_m: float,
        margin_m: float = 0.0,
        distance_d_m: float = math.inf,
        ahead_m: float = 0.0,
    ) -> None:
        """The payload's "a finding worth a look" (:func:`mission_alert`).

        Parameters
        ----------
        t : float
            Time, s.
        finding : int
            The payload's id of the finding.
        confidence : float
            The detector's confidence, 0..1.
        azimuth_rad : float
            Net normal heading (toward the net) at the finding, rad, NED.
        depth_m : float
            Depth of the finding, m.
        margin_m : float
            The sea laws' adaptive distance margin now, m (0: none raised; the gate refuses
            to close in when the inspection distance plus the margin reaches ``distance_d_m``).
        distance_d_m : float
            The following distance d_d, m.
        ahead_m : float
            How far along the net the finding lies ahead of the camera's axis, in the travel
            direction, m.
        """
        self.record, n = mission_alert(
            self.kernel_params, self.record, float(t), float(finding), float(confidence), float(azimuth_rad),
            float(depth_m), self._buffer, 0, float(margin_m), float(distance_d_m), float(ahead_m),
        )  # fmt: skip
        self._keep(n)
