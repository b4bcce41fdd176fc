"""Mission supervisor for an unattended inspection of a whole net pen.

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

Every transition is recorded with its time and reason (``events``). Depth bands
come from a list, or are spaced so that the camera's vertical footprint at the
following distance overlaps between bands.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from netpen.frames import wrap_angle


@dataclass(frozen=True)
class CameraConfig:
    hfov_deg: float = 80.0
    vfov_deg: float = 60.0
    min_range_m: float = 0.3
    max_range_m: float = 4.0  # useful range: beyond it the image of the mesh is not usable


@dataclass(frozen=True)
class MissionParams:
    depths_m: tuple[float, ...] = ()  # explicit bands; empty: spaced from the camera footprint
    first_depth_m: float = 3.0
    last_depth_m: float = 12.0
    footprint_overlap: float = 0.15  # fraction of the vertical footprint shared by neighbouring bands
    min_distance_m: float = 1.5
    max_depth_m: float = 20.0
    lap_margin_deg: float = 15.0  # sweep this much beyond 360 deg of net normal per band
    lost_net_timeout_s: float = 20.0
    saturation_abort_s: float = 60.0
    search_speed_mps: float = 0.2
    search_leg_s: float = 60.0
    search_timeout_s: float = 300.0
    acquire_tolerance_m: float = 0.3
    back_off_limit_s: float = 8.0  # at 0.2 m/s: at most ~1.6 m backward, where no sensor looks
    abort_on_thruster_failure: bool = True  # a crippled vehicle leaves the net and surfaces
    overpowered_scale: float = 0.9  # horizontal demand scaled below this on average: saturated ...
    overpowered_avg_s: float = 8.0  # (the average's time constant, about a wave period)
    overpowered_s: float = 10.0  # ... for longer than this ...
    overpowered_loss_m: float = 0.5  # ... while the net came this much closer: escape
    escape_closing_m: float = 0.2  # closer than this beyond where back_off began: backing off fails
    acquire_hold_s: float = 5.0
    depth_rate_mps: float = 0.2
    ascend_rate_mps: float = 0.25


def _expanding_square_leg(elapsed_legs: float) -> int:
    """Index of the leg flown after ``elapsed_legs`` unit legs of an expanding-square search
    (the search-and-rescue pattern): legs of 1, 1, 2, 2, 3, 3, ... units, each turning 90 deg,
    so the vehicle spirals outward instead of retracing one square."""
    leg, start = 0, 0.0
    while start + (leg // 2 + 1) <= elapsed_legs:
        start += leg // 2 + 1
        leg += 1
    return leg


def depth_bands(p: MissionParams, camera: CameraConfig, distance_m: float) -> list[float]:
    """The bands: the given list, or evenly spaced from first to last with the camera's
    vertical footprint at ``distance_m`` overlapping by ``footprint_overlap``."""
    if p.depths_m:
        return list(p.depths_m)
    footprint = 2.0 * distance_m * math.tan(math.radians(camera.vfov_deg) / 2.0)
    spacing = footprint * (1.0 - p.footprint_overlap)
    span = p.last_depth_m - p.first_depth_m
    n = max(1, math.ceil(span / spacing - 1e-9)) + 1 if span > 0 else 1
    return [p.first_depth_m + i * span / max(n - 1, 1) for i in range(n)]


@dataclass
class MissionEvent:
    t_s: float
    from_phase: str
    to_phase: str
    reason: str


@dataclass
class MissionState:
    phase: str = "dive"
    band: int = 0
    since_s: float = 0.0
    swept_rad: float = 0.0
    last_net_heading: float | None = None
    search_heading: float | None = None
    acquire_ok_since: float | None = None
    saturated_since: float | None = None
    resume_phase: str = "acquire"  # where back_off returns to
    lost_since: float | None = None
    close_count: int = 0
    back_off_entry_m: float = math.inf  # first trusted distance in this back_off
    escape_heading: float | None = None  # away from the net, once escaping
    saturated_from: tuple[float, float] | None = None  # (t, distance) when saturation began
    scale_avg: float = 1.0  # horizontal allocation scale, averaged over a wave period
    last_t_s: float | None = None
    distance_avg: float | None = None  # net distance, averaged like scale_avg
    events: list[MissionEvent] = field(default_factory=list)


@dataclass(frozen=True)
class MissionCommand:
    """What the supervisor wants this tick; the brain turns it into references."""

    phase: str
    depth_d_m: float
    mode: str  # "hover", "search", "follow", "back_off", "ascend", "escape"
    speed_scale: float = 1.0  # along-net speed
    heading_d_rad: float | None = None
    surge_d_mps: float = 0.0


class MissionSupervisor:
    def __init__(self, params: MissionParams, camera: CameraConfig, distance_m: float, direction: str):
        self.params = params
        self.bands = depth_bands(params, camera, distance_m)
        self.distance_m = distance_m
        self.sign = 1.0 if direction == "starboard" else -1.0  # travel sweeps the net normal this way
        self.state = MissionState()
        self._noted: set[str] = set()

    @property
    def events(self) -> list[MissionEvent]:
        return self.state.events

    def _go(self, t: float, phase: str, reason: str) -> None:
        st = self.state
        if phase != st.phase:
            st.events.append(MissionEvent(t, st.phase, phase, reason))
            st.phase = phase
            st.since_s = t

    def note(self, t: float, reason: str) -> None:
        """Record something the operator must know that does not change the phase (once)."""
        if reason not in self._noted:
            self._noted.add(reason)
            self.state.events.append(MissionEvent(t, self.state.phase, self.state.phase, reason))

    def abort(self, t: float, reason: str) -> None:
        if self.state.phase not in ("abort", "aborted"):
            self._go(t, "abort", reason)

    def _watch_overpowered(
        self, t: float, distance_m: float | None, toward_net_rad: float, horizontal_scale: float
    ) -> None:
        """Escape early when saturated thrusters lose ground to the net: by the time the
        vehicle is at min_distance_m it is too late to turn away. Scale and distance are
        averaged over about a wave period, so the wave-frequency swings do not count."""
        p, st = self.params, self.state
        dt = 0.0 if st.last_t_s is None else max(0.0, t - st.last_t_s)
        st.last_t_s = t
        a = min(1.0, dt / p.overpowered_avg_s)
        st.scale_avg += a * (horizontal_scale - st.scale_avg)
        near_net = st.phase in ("acquire", "follow", "step_depth", "back_off")
        if not near_net or distance_m is None:
            st.saturated_from, st.distance_avg = None, None
            return
        st.distance_avg = (
            distance_m if st.distance_avg is None else st.distance_avg + a * (distance_m - st.distance_avg)
        )
        if st.scale_avg >= p.overpowered_scale:
            st.saturated_from = None
            return
        if st.saturated_from is None:
            st.saturated_from = (t, st.distance_avg)
            return
        t0, d0 = st.saturated_from
        lost = d0 - st.distance_avg
        if (
            t - t0 >= p.overpowered_s
            and lost >= p.overpowered_loss_m
            and st.distance_avg < self.distance_m - p.overpowered_loss_m
        ):
            self.escape(
                t,
                toward_net_rad,
                f"thrusters saturated for {t - t0:.0f} s and {lost:.2f} m lost to the net",
            )

    def escape(self, t: float, toward_net_rad: float, reason: str) -> None:
        """Abort, turning the bow away from the net (``toward_net_rad`` + pi) and pushing away."""
        if self.state.phase not in ("abort", "aborted", "done"):
            self.state.escape_heading = wrap_angle(toward_net_rad + math.pi)
            self.abort(t, f"{reason}: escaping away from the net to the surface")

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
    ) -> MissionCommand:
        """One supervisor tick. ``distance_m``/``net_heading_rad`` are the trusted estimate
        (None when there is none); ``closest_return_m`` is the nearest raw DVL return along
        the boresight, which counts for safety even before the estimate trusts the net."""
        p, st = self.params, self.state
        target = self.bands[min(st.band, len(self.bands) - 1)]
        toward_net = net_heading_rad if net_heading_rad is not None else yaw_rad  # the bow faces the net
        # -- safety, in every phase but the last ones ------------------------------------------
        if st.phase not in ("abort", "aborted", "done", "ascend"):
            if depth_m > p.max_depth_m:
                self.abort(t, f"depth {depth_m:.1f} m beyond the limit {p.max_depth_m:.1f} m")
            elif nav_status == "dvl_frozen":
                self.abort(t, "DVL frozen: its messages repeat")
            elif st.phase in ("acquire", "follow", "step_depth", "back_off") and nav_status == "lost":
                st.lost_since = t if st.lost_since is None else st.lost_since
                if t - st.lost_since > p.lost_net_timeout_s:
                    self.abort(t, f"net lost: no good fit for {p.lost_net_timeout_s:g} s after coasting")
                else:
                    self.note(t, "net lost: coasting on the last estimate")
            if nav_status != "lost":
                st.lost_since = None
            self._watch_overpowered(t, distance_m, toward_net, horizontal_scale)
            if horizontal_scale < 0.5:
                st.saturated_since = t if st.saturated_since is None else st.saturated_since
                if t - st.saturated_since > 5.0:
                    self.note(t, "thrusters saturated for 5 s: along-net speed yields to distance keeping")
                if t - st.saturated_since > p.saturation_abort_s:
                    self.abort(t, f"thrusters saturated for more than {p.saturation_abort_s:g} s")
            else:
                st.saturated_since = None
        # -- never closer than min_distance_m: back off, in any phase that moves near the net ----
        if st.phase in ("search", "acquire", "follow", "step_depth", "back_off"):
            candidates = [x for x in (distance_m, closest_return_m) if x is not None]
            nearest = min(candidates) if candidates else None
            too_close = nearest is not None and nearest < p.min_distance_m
            st.close_count = st.close_count + 1 if too_close else 0
            # half a second in a row: one noisy return (a fish) is no reason to move
            if st.close_count >= 5 and st.phase != "back_off":
                st.resume_phase = st.phase
                st.back_off_entry_m = math.inf
                self._go(t, "back_off", f"{nearest:.2f} m from the net, closer than {p.min_distance_m:g} m")
            if st.phase == "back_off":
                # Escaping is for a net that the trusted estimate sees closing; a raw return
                # alone (a fish?) is enough to back off, never to abort the mission.
                if distance_m is not None and math.isinf(st.back_off_entry_m):
                    st.back_off_entry_m = distance_m  # the first trusted distance while backing off
                if nearest is None or nearest > p.min_distance_m + 0.5:
                    self._go(t, st.resume_phase, "clear of the net again")
                elif (
                    distance_m is not None
                    and t - st.since_s > 1.0
                    and distance_m < st.back_off_entry_m - p.escape_closing_m
                ):
                    self.escape(t, toward_net, f"net closing to {distance_m:.2f} m at full reverse thrust")
                elif t - st.since_s > p.back_off_limit_s:
                    if distance_m is not None and distance_m < p.min_distance_m:
                        self.escape(t, toward_net, f"still {distance_m:.2f} m from the net after backing off")
                    else:  # nothing looks backward: never back off blindly for long
                        self._go(t, st.resume_phase, f"backed off for {p.back_off_limit_s:g} s: holding")
                else:
                    return MissionCommand("back_off", target, "back_off")
        # -- the phases --------------------------------------------------------------------------
        if st.phase == "dive":
            if abs(depth_m - target) < 0.3:
                self._go(
                    t, "search" if distance_m is None else "acquire", f"at the first depth {target:.1f} m"
                )
            return MissionCommand("dive", target, "hover")
        if st.phase == "search":
            if distance_m is not None and nav_status in ("ok", "coasting"):
                self._go(t, "acquire", f"net seen at {distance_m:.1f} m")
            elif t - st.since_s > p.search_timeout_s:
                self.abort(t, f"no net found in {p.search_timeout_s:g} s of search")
            else:
                if st.search_heading is None:
                    st.search_heading = yaw_rad
                leg = _expanding_square_leg((t - st.since_s) / p.search_leg_s)
                heading = wrap_angle(st.search_heading + leg * math.pi / 2)
                return MissionCommand(
                    "search", target, "search", heading_d_rad=heading, surge_d_mps=p.search_speed_mps
                )
        if st.phase == "acquire":
            ok = distance_m is not None and abs(distance_m - self.distance_m) < p.acquire_tolerance_m
            if ok:
                st.acquire_ok_since = t if st.acquire_ok_since is None else st.acquire_ok_since
                if t - st.acquire_ok_since > p.acquire_hold_s:
                    st.swept_rad, st.last_net_heading = 0.0, net_heading_rad
                    self._go(
                        t, "follow", f"holding {self.distance_m:g} m from the net; band 1 at {target:.1f} m"
                    )
            else:
                st.acquire_ok_since = None
            return MissionCommand("acquire", target, "follow", speed_scale=0.0)
        if st.phase == "follow":
            if net_heading_rad is not None and st.last_net_heading is not None:
                st.swept_rad += self.sign * wrap_angle(net_heading_rad - st.last_net_heading)
            if net_heading_rad is not None:
                st.last_net_heading = net_heading_rad
            if st.swept_rad >= 2 * math.pi + math.radians(p.lap_margin_deg):
                if st.band + 1 < len(self.bands):
                    st.band += 1
                    self._go(
                        t, "step_depth", f"lap done; to band {st.band + 1} at {self.bands[st.band]:.1f} m"
                    )
                else:
                    self._go(t, "ascend", f"lap done at the last band ({target:.1f} m)")
            else:
                return MissionCommand("follow", target, "follow")
        if st.phase == "step_depth":
            target = self.bands[st.band]
            z_ref = self._ramp(t, target)
            if abs(depth_m - target) < 0.2:
                st.swept_rad, st.last_net_heading = 0.0, net_heading_rad
                self._go(t, "follow", f"at band {st.band + 1} ({target:.1f} m)")
                return MissionCommand("follow", target, "follow")
            return MissionCommand("step_depth", z_ref, "follow", speed_scale=0.0)
        if st.phase in ("ascend", "abort"):
            if depth_m < 0.5:
                self._go(t, "done" if st.phase == "ascend" else "aborted", "at the surface")
            z_ref = max(0.0, depth_m - 1.0)
            if st.escape_heading is not None:
                return MissionCommand(st.phase, z_ref, "escape", heading_d_rad=st.escape_heading)
            close = distance_m is not None and distance_m < self.distance_m
            return MissionCommand(st.phase, z_ref, "back_off" if close else "ascend")
        return MissionCommand(st.phase, 0.0, "ascend")

    def _ramp(self, t: float, target: float) -> float:
        """Depth reference moving toward the next band at depth_rate_mps."""
        st = self.state
        start = self.bands[st.band - 1] if st.band > 0 else target
        dz = self.params.depth_rate_mps * (t - st.since_s)
        return target if abs(target - start) <= dz else start + math.copysign(dz, target - start)
