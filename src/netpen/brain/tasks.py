"""Reference generators, one per task: what the vehicle should do this tick.

- :class:`NetFollowingReferences`: the thesis's method; the net model is the
  single-ping plane fit (``plane``), the curved path through the past/present/future
  planes of (6.16) (``curved``), or the multi-ping hit map that anticipates corners
  (``map``, :mod:`netpen.brain.net_map`);
- :class:`PathReferences`: a waypoint path (straight lines or a cubic spline) with
  the heading at a chosen angle to it (10.2), on acoustic positioning;
- reference tracking needs no generator: a :class:`~netpen.brain.references.ReferenceSchedule`.

Net following passes no reference accelerations: its psi_d changes in steps at
each ping, and differentiating it would kick the yaw thrusters. Fewer than three
valid beams: hold the last net estimate (phase "hold"). No fit for
``net_timeout_s``: stop along-net motion and hover (phase "lost"). No fit yet:
hover (phase "wait").
"""

from __future__ import annotations

import math

import numpy as np

from netpen.brain.guidance import (
    CrabbingLos,
    GuidanceParams,
    NetFollowingGuidance,
    crosstrack_from_distance,
    feedforward_crosstrack,
    side_angle,
)
from netpen.brain.navigation import NetEstimate, leading_beams
from netpen.brain.net_map import NetPointMap
from netpen.brain.paths import Path, curved_path_from_planes
from netpen.brain.references import References
from netpen.frames import wrap_angle
from netpen.messages import PositionMessage


class NetFollowingReferences:
    """Net-following references from the net estimate, with the net model chosen.

    Parameters
    ----------
    params : GuidanceParams
        Guidance parameters (distance, speed, depth, direction, LOS, supervisor).
    net_model : {"plane", "curved", "map"}
        The single-ping plane fit, the curved path through the past/present/future planes
        (6.16)-(6.22), or the multi-ping hit map (:class:`~netpen.brain.net_map.NetPointMap`).
    along_track_gain_m : float
        Along-track scale of the curved path's control points, m (see
        :func:`~netpen.brain.paths.curved_path_from_planes`).
    map_memory_s : float
        How long the map model keeps a ping's hits, s.
    compare_net_models : bool
        Also compute the curved-path crosstrack for telemetry when it does not steer.
    net_timeout_s : float
        With no fit for longer than this, s, the phase is "lost" and the vehicle hovers.
    dt_s : float
        Brain tick, s.
    """

    def __init__(
        self,
        params: GuidanceParams,
        net_model: str,
        along_track_gain_m: float,
        map_memory_s: float,
        compare_net_models: bool,
        net_timeout_s: float,
        dt_s: float,
    ):
        self.params = params
        self.net_model = net_model
        self.along_track_gain_m = along_track_gain_m
        self.compare_net_models = compare_net_models
        self.net_timeout_s = net_timeout_s
        self.dt_s = dt_s
        self.guidance = NetFollowingGuidance(params)
        self.net_map = NetPointMap(map_memory_s)
        self.reset()

    def retarget(self, params: GuidanceParams) -> None:
        """New guidance parameters from the operator (:meth:`NetFollowingGuidance.retarget`).

        Parameters
        ----------
        params : GuidanceParams
            The new guidance parameters.
        """
        self.params = params
        self.guidance.retarget(params)

    def reset(self) -> None:
        """Reset the guidance, empty the map and forget the cached curved path."""
        self.guidance.reset()
        self.net_map.reset()
        self._curved_cache: tuple[float, tuple[float, float] | None] = (math.nan, None)

    def on_ping(self, raw: NetEstimate | None, beam_valid: np.ndarray, p_dvl_b_m, attitude) -> None:
        """The map model keeps every fresh ping's hits in its DVL-odometry frame.

        Does nothing for the other models, or without a fresh fit.

        Parameters
        ----------
        raw : NetEstimate or None
            The raw single-ping fit of this ping (its ``points_d`` are the valid hits, m, {d}).
        beam_valid : numpy.ndarray of bool, shape (4,)
            Beam validity of the ping.
        p_dvl_b_m : numpy.ndarray, shape (3,)
            DVL position relative to the CO, m, {b}.
        attitude : AttitudeMessage
            Vehicle attitude at the ping (rad, {b} relative to NED).
        """
        if raw is None or not raw.fresh or self.net_model != "map":
            return
        lead = np.zeros(4, bool)
        lead[list(leading_beams(self.params.direction))] = True
        a = attitude
        self.net_map.add_ping(
            raw.t_fit_s, raw.points_d, lead[np.asarray(beam_valid, bool)], p_dvl_b_m,
            a.roll_rad, a.pitch_rad, a.yaw_rad,
        )  # fmt: skip

    def propagate(self, velocity_b: np.ndarray, psi: float) -> None:
        """Dead-reckon the map's frame with the velocity over ground.

        Parameters
        ----------
        velocity_b : numpy.ndarray, shape (3,)
            Velocity over ground at the CO, m/s, body frame {b}.
        psi : float
            Heading, rad, NED.
        """
        self.net_map.propagate(velocity_b, psi, self.dt_s)

    def hover(self, heading_rad: float | None) -> References:
        """References that hold heading and depth with no horizontal motion.

        Parameters
        ----------
        heading_rad : float or None
            Heading to hold, rad, NED.

        Returns
        -------
        References
            psi_d, u_d = v_d = 0, z_d from the parameters.
        """
        return self.guidance.hover(heading_rad)

    def step(
        self,
        t_s: float,
        psi: float,
        est: NetEstimate | None,
        hover_heading: float | None,
        speed_scale: float,
        velocity_error: tuple[float, float],
        extra: dict,
    ) -> tuple[str, References]:
        """(phase, references): "wait", "lost", "follow" or "hold", from the estimate guidance uses.

        The raw fit's estimate carries its future and past planes. Diagnostics (``psi_f_rad``,
        ``ye_ff_m`` of (7.12) with rho = 1 m, ``ye_curved_m``, ``d_est_m``) go into ``extra``.

        Parameters
        ----------
        t_s : float
            Time, s.
        psi : float
            Heading, rad, NED.
        est : NetEstimate or None
            The net estimate (distance m, net-normal heading rad NED); None: none yet.
        hover_heading : float or None
            Heading to hold while waiting for a first estimate, rad, NED.
        speed_scale : float
            Scale in [0, 1] on the along-path speed (thrust governor).
        velocity_error : tuple of float
            (u - u_d, v - v_d), m/s, body frame, for the supervisor (7.14).
        extra : dict
            Telemetry dictionary, filled in place.

        Returns
        -------
        phase : str
            "wait" (no estimate), "lost" (estimate older than ``net_timeout_s``), "follow" (a
            fresh fit) or "hold" (the held estimate).
        refs : References
            Heading, surge, sway and depth references.
        """
        if est is None:
            return "wait", self.guidance.hover(hover_heading)
        if t_s - est.t_fit_s > self.net_timeout_s:
            return "lost", self.guidance.hover(est.net_heading_rad)
        phase = "follow" if est.fresh else "hold"
        g = self.params
        distance, heading = est.distance_m, est.net_heading_rad
        # diagnostics of the alternatives the thesis compares in Fig. 10.1
        y_plane = crosstrack_from_distance(est.distance_m, g.distance_m, g.direction)
        wants_curved = self.net_model == "curved" or self.compare_net_models
        curved = self._curved_crosstrack(est) if wants_curved else None
        if est.future_heading_rad is not None:
            extra["psi_f_rad"] = est.future_heading_rad
            extra["ye_ff_m"] = feedforward_crosstrack(
                y_plane, heading, est.future_heading_rad, 1.0, g.direction
            )
        if curved is not None:
            extra["ye_curved_m"] = curved[0]
        if self.net_model == "map":
            near = self.net_map.nearest()
            if near is not None:
                distance, heading = near
        if self.net_model == "curved" and curved is not None:
            y_e, psi_d = curved
            psi_d = wrap_angle(psi_d + self.guidance.yaw_bias_rad)
            u_d, v_d = self.guidance.los.step(psi, psi_d, y_e, self.dt_s, speed_scale, velocity_error)
            refs = References(psi_d, u_d, v_d, g.depth_m, y_e, relative_velocity=g.relative_velocity)
        else:
            refs = self.guidance.step(
                distance, heading, psi, self.dt_s, speed_scale, est.future_heading_rad, velocity_error
            )
        extra["d_est_m"] = distance
        return phase, refs

    def _curved_crosstrack(self, est: NetEstimate) -> tuple[float, float] | None:
        """(y_e, psi_d) of the curved-path method (6.16)-(6.22), or None without 4 beams.
        Computed once per ping."""
        if est.future_heading_rad is None or est.past_heading_rad is None:
            return None
        if self._curved_cache[0] == est.t_fit_s:
            return self._curved_cache[1]
        g = self.params
        headings = (est.past_heading_rad, est.net_heading_rad, est.future_heading_rad)
        distances = (est.past_distance_m, est.distance_m, est.future_distance_m)
        normals = [np.array([math.cos(h), math.sin(h)]) for h in headings]
        path = curved_path_from_planes(
            normals, [d - g.distance_m for d in distances], self.along_track_gain_m, g.direction
        )
        # the path runs in the travel direction; the CO is the origin of the waypoint frame
        pp = path.closest(np.zeros(2), theta_guess=1.0, window=1.0)
        psi_d = wrap_angle(pp.gamma_p_rad + side_angle(g.direction))  # (6.22)
        self._curved_cache = (est.t_fit_s, (pp.crosstrack_m, psi_d))
        return pp.crosstrack_m, psi_d


class PathReferences:
    """Path following (10.2): the closest path point, the heading at ``heading_offset_rad`` to the
    tangent (7.1), and the crabbing LOS on the crosstrack.

    Parameters
    ----------
    params : GuidanceParams
        Guidance parameters (speed, depth, LOS, supervisor).
    path : Path
        The waypoint path, m, north-east.
    heading_offset_rad : float
        Heading relative to the path tangent, rad (alpha of (7.1)).
    dt_s : float
        Brain tick, s.
    """

    def __init__(self, params: GuidanceParams, path: Path, heading_offset_rad: float, dt_s: float):
        self.params = params
        self.path = path
        self.heading_offset_rad = heading_offset_rad
        self.dt_s = dt_s
        self.los = CrabbingLos(params, heading_offset_rad)
        self.reset()

    def reset(self) -> None:
        """Reset the LOS law and forget the path parameter of the last closest point."""
        self.los.reset()
        self._theta: float | None = None

    def step(
        self,
        psi: float,
        position: PositionMessage | None,
        hover: References,
        speed_scale: float,
        velocity_error: tuple[float, float],
        extra: dict,
    ) -> tuple[str, References]:
        """(phase, references): "wait" (no position yet), "track" or "done".

        Writes ``north_est_m``, ``east_est_m`` and ``ye_path_m`` into ``extra``.

        Parameters
        ----------
        psi : float
            Heading, rad, NED.
        position : PositionMessage or None
            Latest acoustic position (north, east in m, NED); None: none yet.
        hover : References
            References returned while waiting for a position.
        speed_scale : float
            Scale in [0, 1] on the along-path speed.
        velocity_error : tuple of float
            (u - u_d, v - v_d), m/s, body frame, for the supervisor (7.14).
        extra : dict
            Telemetry dictionary, filled in place.

        Returns
        -------
        phase : str
            "wait", "track" or "done" (the end of the path reached: zero velocity).
        refs : References
            Heading (with the feedforward rate curvature times speed), velocity and depth references.
        """
        g = self.params
        if position is None:
            return "wait", hover
        p = np.array([position.north_m, position.east_m])
        pp = self.path.closest(p, self._theta)
        self._theta = pp.theta
        extra["north_est_m"], extra["east_est_m"] = p
        extra["ye_path_m"] = pp.crosstrack_m
        psi_d = wrap_angle(pp.gamma_p_rad + self.heading_offset_rad)  # (7.1)
        if pp.theta >= self.path.theta_max - 1e-6:
            return "done", References(psi_d, 0.0, 0.0, g.depth_m, pp.crosstrack_m)
        u_d, v_d = self.los.step(psi, psi_d, pp.crosstrack_m, self.dt_s, speed_scale, velocity_error)
        along = g.speed_mps * speed_scale
        return "track", References(
            psi_d,
            u_d,
            v_d,
            g.depth_m,
            pp.crosstrack_m,
            psi_rate_d_radps=pp.curvature_1pm * along,
            relative_velocity=g.relative_velocity,
        )
