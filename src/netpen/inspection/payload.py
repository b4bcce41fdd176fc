"""The inspection payload: camera frames along the net, hole detection, the findings map.

What it sees, and nothing else: the camera's images, the attitude, depth and DVL messages
(the same the brain gets) and the brain's telemetry every control tick (its estimates: the
net normal heading ``psi_n_est_rad`` during net following, the distance to the net, the velocity over
the net, the phase and the depth band). From these it keeps

- the odometry along the net (:mod:`netpen.inspection.netmap`), and triggers a frame every
  ``frame_spacing_m`` of net travelled while following the net;
- per frame, the detector's findings placed on the net through the camera model: the ray
  through a detection, rotated by the measured attitude into the net's frame (normal psi_n_est_rad),
  meets the net plane at the camera's distance from it;
- every DVL ping with the dead-reckoned position (:mod:`netpen.inspection.shape`).

At the end :meth:`InspectionPayload.findings` fits the chart by lap closure and merges the
detections of all frames.

The reaction (with a :class:`ReactionConfig`)
---------------------------------------------
The payload tells the brain "a finding worth a look" as a typed message
(:class:`~netpen.messages.FindingAlert`, taken from :meth:`InspectionPayload.take_messages`
and applied by the brain at its next tick); it never commands motion itself. A detection at
least ``min_confidence`` confident becomes a *candidate* at its place in odometry terms (along
the net, depth); the alert goes out once the candidate is ``lead_m`` ahead of the camera's axis
(the stopping distance, so the vehicle stops with the finding in the middle of the image) and not
once it has passed more than ``behind_m`` behind it, and only when its depth lies inside the
camera's vertical field of view from ``inspection_distance_m`` (the close look could not see it
otherwise: it stays a finding without a look). The mission may still refuse the alert (its safety
gate, :func:`netpen.brain.mission_reaction.mission_alert`). A detection within ``merge_radius_m`` of a
candidate is the same finding: it never triggers a second look (within a lap: odometry is not
closed until the end). While the mission looks (phase ``react_look``) frames are taken every
``frame_interval_s``; when the look ends the payload sends its verdict
(:class:`~netpen.messages.FindingVerdict`): confirmed when at least ``confirm_fraction`` of the
look's frames detected it, with the most confident of those as the best frame. With a reaction
the detector runs in the vehicle's loop (no worker thread), so when an alert goes out does not
depend on the machine's timing.
"""

from __future__ import annotations

import math
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import numpy as np

from netpen.frames import rotation_from_euler, wrap_angle
from netpen.inspection.netmap import Footprint, MergeParams, NetFinding, Sighting, fit_chart, merge_sightings
from netpen.messages import (
    AttitudeMessage,
    CameraImage,
    DepthMessage,
    DvlMessage,
    FindingAlert,
    FindingMessage,
    FindingVerdict,
)
from netpen.vision.holes import DetectorParams, detect_holes

MAX_PENDING = 3  # frames waiting for the detector before the loop waits for it

# phases in which psi_n_est_rad is the net normal and the odometry runs
NET_PHASES = ("follow", "step_depth", "back_off", "react_stop", "react_close", "react_look", "react_back")
LOOK_PHASE = "react_look"  # the mission's confirming look (netpen.brain.mission_reaction)


@dataclass(frozen=True)
class ReactionConfig:
    """When a detection is worth a look, and how a look confirms it (module docstring).

    Attributes
    ----------
    min_confidence : float
        A detection at least this confident (0..1) is a candidate.
    merge_radius_m : float
        A detection within this of a candidate (along the net and in depth) is the same finding, m.
    travel_sign : float
        +1 when the odometry grows as the vehicle travels (starboard), -1 (port).
    lead_m : float
        Alert when the candidate is this far ahead of the camera's axis along the net, m: about
        the distance the vehicle takes to stop from the along-net speed.
    behind_m : float
        A candidate farther than this behind the camera's axis is passed: no alert, m.
    frame_interval_s : float
        During the look, a frame per this much time, s.
    confirm_fraction : float
        Confirmed when at least this fraction of the look's frames detected it (and one did).
    match_m : float
        A look frame's detection is the finding's when its centre is within this plus half its
        size of the candidate (along and in depth), m: the odometry drifts little while stopped.
    inspection_distance_m : float
        The mission's confirming-look distance to the net (``[mission.reaction]
        inspection_distance_m``), m: only a candidate whose depth the camera's vertical field of
        view covers from there is alerted; one outside it is a finding without a look.
    """

    min_confidence: float = 0.6
    merge_radius_m: float = 1.0
    travel_sign: float = 1.0
    lead_m: float = 0.4
    behind_m: float = 0.5
    frame_interval_s: float = 1.0
    confirm_fraction: float = 0.5
    match_m: float = 0.4
    inspection_distance_m: float = 2.0


@dataclass
class Candidate:
    """A detection worth a look, in odometry terms (:class:`ReactionConfig`).

    Attributes
    ----------
    finding : int
        Its id (in the alert, the verdict and the findings output).
    band : int
        Depth band it was seen in (1-based).
    s_net_m : float
        Its place along the net, odometry, m.
    depth_m : float
        Depth of its centre, m.
    confidence : float
        The most confident detection of it, 0..1.
    azimuth_rad : float
        Net normal heading of that frame, rad, NED.
    state : str
        "candidate", "alerted", "passed" or "out_of_view" (outside the camera's vertical field of
        view at the inspection distance: no alert, a finding without a look).
    """

    finding: int
    band: int
    s_net_m: float
    depth_m: float
    confidence: float
    azimuth_rad: float
    state: str = "candidate"


@dataclass
class Look:
    """One confirming look: which finding, when, the frames and the verdict.

    Attributes
    ----------
    finding : int
        The candidate looked at.
    t_stop_s, t_start_s, t_end_s : float
        When the mission stopped for it, began and ended the look, s.
    frames : list of int
        The look's frames.
    seen : int
        Frames that detected the finding.
    best_frame : int
        The most confident of those (-1: none).
    best_sighting : int
        Its index in the payload's sightings (-1: none).
    confidence : float
        That detection's confidence (NaN: none).
    confirmed : bool or None
        The verdict (None until the look ends).
    """

    finding: int
    t_stop_s: float
    t_start_s: float = math.nan
    t_end_s: float = math.nan
    frames: list = field(default_factory=list)
    seen: int = 0
    best_frame: int = -1
    best_sighting: int = -1
    confidence: float = math.nan
    confirmed: bool | None = None

    def as_dict(self) -> dict:
        """The look as plain numbers (looks.json).

        Returns
        -------
        dict
            Every attribute, times rounded to 0.01 s.
        """
        return {
            "finding": self.finding,
            "t_stop_s": round(self.t_stop_s, 2),
            "t_start_s": round(self.t_start_s, 2),
            "t_end_s": round(self.t_end_s, 2),
            "frames": list(self.frames),
            "seen": self.seen,
            "best_frame": self.best_frame,
            "confidence": None if math.isnan(self.confidence) else round(self.confidence, 3),
            "confirmed": self.confirmed,
        }


@dataclass(frozen=True)
class PayloadConfig:
    """The payload's camera and rules (the vehicle's own description, not the world's).

    Attributes
    ----------
    width_px, height_px : int
        Image size, px.
    hfov_deg : float
        Horizontal field of view, deg (square pixels).
    camera_b_m : tuple of float
        Camera position in {b}, m; it looks along x_b.
    frame_spacing_m : float
        A frame per this much net travelled while following the net, m.
    max_range_m : float
        No frames when the net is farther than this from the camera, m.
    detector : DetectorParams
        Hole detector settings; its threshold is low (0.3): weak detections count as evidence when
        the same place is detected in several frames (``merge``).
    merge : MergeParams
        How detections of several frames become findings.
    thumbnail_px : int
        Side of the crop kept per detection, px (0: none).
    images : bool
        Whether the payload triggers frames at all.
    perimeter_m : float, optional
        The net's design perimeter (the farm's drawing), m; None: from lap closure alone.
    landmark_headings_rad, landmark_arcs_m : tuple of float
        Net normal headings at known arcs of the design (a cage: its mooring points), for the
        chart's anchors; empty: none.
    heading_lag_s : float
        How far the brain's net normal estimate lags the net where the DVL measures it, s (its
        filtering): the chart pairs each heading with the footprint's odometry this much earlier.
        0.2 s for the Kalman estimator at 5 Hz pings, measured in simulation against the true
        normal at the boresight's hit: the time shift that zeroes the mean difference over a band
        (``benchmarks/bench_heading_lag.py``: 0.2 s with 0.2 m/s current and Hs 0.5 m, about 0 in
        the default 0.35 m/s and Hs 1 m, where the vehicle travels slower). The 1 s used before
        was measured against the normal under the vehicle, which the bow's look-ahead yaw moves
        off the footprint.
    detector_thread : bool
        Run the detector in a worker thread beside the vehicle's loop (not with a reaction).
    reaction : ReactionConfig or None
        Alert the brain to findings worth a look and judge the looks; None: no reaction.
    """

    width_px: int = 960
    height_px: int = 661
    hfov_deg: float = 80.0
    camera_b_m: tuple[float, float, float] = (0.45, 0.0, 0.0)
    frame_spacing_m: float = 1.0
    max_range_m: float = 4.0
    detector: DetectorParams = field(default_factory=lambda: DetectorParams(threshold=0.3))
    merge: MergeParams = field(default_factory=MergeParams)
    thumbnail_px: int = 96
    images: bool = True
    perimeter_m: float | None = None
    landmark_headings_rad: tuple[float, ...] = ()
    landmark_arcs_m: tuple[float, ...] = ()
    heading_lag_s: float = 0.2
    detector_thread: bool = True
    reaction: ReactionConfig | None = None

    @property
    def focal_px(self) -> float:
        """Focal length, px."""
        return 0.5 * self.width_px / math.tan(math.radians(self.hfov_deg) / 2)


def _body_from_camera(xn: np.ndarray, yn: np.ndarray) -> np.ndarray:
    """Ray directions in {b} for normalised image coordinates (x right, y down, camera along x_b)."""
    return np.stack([np.ones_like(xn), xn, yn], axis=-1)


def on_net(
    xn: np.ndarray,
    yn: np.ndarray,
    roll: float,
    pitch: float,
    yaw: float,
    psi_n: float,
    camera_range_m: float,
    camera_depth_m: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Where rays through image points meet the net plane, in the net's own frame.

    The net is taken as the vertical plane whose normal has heading ``psi_n`` (toward the net),
    ``camera_range_m`` ahead of the camera along that normal.

    Parameters
    ----------
    xn, yn : numpy.ndarray
        Normalised image coordinates ((x - cx) / f, (y - cy) / f), any shape.
    roll, pitch, yaw : float
        Measured attitude, rad.
    psi_n : float
        Heading of the net normal, toward the net, rad.
    camera_range_m : float
        Camera-to-net distance along the normal, m.
    camera_depth_m : float
        Depth of the camera, m.

    Returns
    -------
    along_m : numpy.ndarray
        Offset along the net (positive to the right of the normal, i.e. clockwise seen from
        above for an outward normal), m; NaN for rays that miss the plane.
    depth_m : numpy.ndarray
        Depth of the point on the net, m.
    """
    R = rotation_from_euler(0.0, 0.0, -psi_n) @ rotation_from_euler(roll, pitch, yaw)
    rays = _body_from_camera(np.asarray(xn, float), np.asarray(yn, float)) @ R.T
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(rays[..., 0] > 1e-6, camera_range_m / rays[..., 0], np.nan)
    return t * rays[..., 1], camera_depth_m + t * rays[..., 2]


class InspectionPayload:
    """The payload computer of an inspection: frames, detections, odometry, DVL hits.

    Parameters
    ----------
    config : PayloadConfig
        Camera and rules.
    dvl_beams_b : numpy.ndarray, shape (4, 3), optional
        Unit beam directions in {b} and (with ``p_dvl_b_m``) the DVL's position, to keep every hit
        for the shape of the net.
    p_dvl_b_m : array_like, shape (3,), optional
        DVL position in {b}, m.
    """

    def __init__(self, config: PayloadConfig, dvl_beams_b=None, p_dvl_b_m=None):
        self.config = config
        self.beams_b = None if dvl_beams_b is None else np.asarray(dvl_beams_b, float)
        self.p_dvl_b = np.zeros(3) if p_dvl_b_m is None else np.asarray(p_dvl_b_m, float)
        self.att: AttitudeMessage | None = None
        self.depth_m = math.nan
        # odometry
        self.t_prev = math.nan
        self.psi_n_prev = math.nan
        self.psi_unwrapped = math.nan
        self.s_path = 0.0
        self.s_net = 0.0
        self.ne = np.zeros(2)  # dead-reckoned position from the start of the odometry, m
        self.started = False
        self.band = 0
        self.phase = "init"
        self.d_est = math.nan
        self.psi_n = math.nan
        self._last_frame_s = -math.inf
        # records
        self.track: list[tuple] = []  # track_arrays' columns, one row per tick
        self.hits: list[tuple] = []  # (t, north, east, depth, roll, pitch, yaw, r1..r4)
        self.sightings: list[Sighting] = []
        self.footprints: list[Footprint] = []
        self.frame_times: dict[int, float] = {}
        self.thumbnails: dict[int, np.ndarray] = {}
        self.frames = 0
        self.shape = None  # the net's shape, when reconstructed after the run
        self.start = None  # (net normal heading, distance, dead-reckoned position) when following began
        self._pending: list = []
        # with a reaction the detector runs in the loop: an alert's time must not depend on timing
        threaded = config.images and config.detector_thread and config.reaction is None
        self._pool = ThreadPoolExecutor(1) if threaded else None
        # the reaction
        self.candidates: list[Candidate] = []
        self.looks: list[Look] = []
        self._outbox: list[FindingMessage] = []
        self._alerted: Candidate | None = None  # the last alert, until the mission stops for it
        self._last_frame_t = -math.inf

    # -- inputs ----------------------------------------------------------------------------------
    def handle(self, msg) -> None:
        """Take a sensor message or a camera image.

        Parameters
        ----------
        msg : AttitudeMessage, DepthMessage, DvlMessage or CameraImage
            Other messages are ignored (the payload needs none of them).
        """
        if isinstance(msg, AttitudeMessage):
            self.att = msg
        elif isinstance(msg, DepthMessage):
            self.depth_m = msg.depth_m
        elif isinstance(msg, DvlMessage):
            if self.started and self.att is not None and self.beams_b is not None:
                a = self.att
                self.hits.append(
                    (msg.t_s, *self.ne, self.depth_m, a.roll_rad, a.pitch_rad, a.yaw_rad, *msg.slant_range_m)
                )
        elif isinstance(msg, CameraImage):
            self._frame(msg)

    def observe(self, t_s: float, telemetry: dict) -> None:
        """The brain's telemetry of one control tick: advance the odometry.

        Parameters
        ----------
        t_s : float
            Time of the tick, s.
        telemetry : dict
            The brain's telemetry (``netpen.brain.telemetry.TELEMETRY_KEYS`` and the phase).
        """
        phase = str(telemetry.get("phase", "init"))
        # the net normal, not the heading reference: they differ by guidance.look_ahead_yaw_deg
        psi_n = float(telemetry.get("psi_n_est_rad", math.nan))
        u, v = float(telemetry.get("u_est_mps", math.nan)), float(telemetry.get("v_est_mps", math.nan))
        d = float(telemetry.get("d_est_m", math.nan))
        band = telemetry.get("mission_band", math.nan)
        if math.isfinite(band):
            self.band = int(band)
        previous, self.phase = self.phase, phase
        self.d_est = d
        if phase in NET_PHASES and math.isfinite(psi_n):
            self.started = True
        if not self.started or self.att is None:
            self.t_prev = t_s
            return
        dt = t_s - self.t_prev if math.isfinite(self.t_prev) else 0.0
        self.t_prev = t_s
        yaw = self.att.yaw_rad
        vel_ok = math.isfinite(u) and math.isfinite(v)
        v_ne = (
            np.array([math.cos(yaw) * u - math.sin(yaw) * v, math.sin(yaw) * u + math.cos(yaw) * v])
            if vel_ok
            else np.zeros(2)
        )
        self.ne = self.ne + v_ne * dt
        if phase in NET_PHASES and math.isfinite(psi_n):
            if not math.isfinite(self.psi_n_prev):
                self.psi_n_prev = psi_n
                self.psi_unwrapped = psi_n
                self.start = (psi_n, d, self.ne.copy())
            dpsi = wrap_angle(psi_n - self.psi_n_prev)
            tangent = np.array([-math.sin(psi_n), math.cos(psi_n)])
            ds_path = float(v_ne @ tangent) * dt
            self.s_path += ds_path
            self.s_net += ds_path + (d if math.isfinite(d) else 0.0) * dpsi
            self.psi_unwrapped += dpsi
            self.psi_n_prev = psi_n
            self.psi_n = psi_n
        self.track.append(
            (t_s, self.s_net, self.psi_unwrapped, self.band, float(phase == "follow"), *self.ne, self.depth_m,
             self._heading_footprint_s())
        )  # fmt: skip
        if self.config.reaction is not None:
            self._react(t_s, previous, phase)

    # -- the reaction ----------------------------------------------------------------------------
    def take_messages(self) -> list[FindingMessage]:
        """The alerts and verdicts for the brain since the last call (module docstring).

        Returns
        -------
        list of FindingAlert or FindingVerdict
            In the order raised; the brain applies them at its next tick.
        """
        out, self._outbox = self._outbox, []
        return out

    def _camera_axis_s(self) -> float:
        """Where the camera's axis meets the net, odometry, m."""
        if self.att is None or not math.isfinite(self.psi_n) or not math.isfinite(self.d_est):
            return self.s_net
        return self.s_net + self._camera_geometry()[2]

    def _react(self, t_s: float, previous: str, phase: str) -> None:
        """Follow the mission's reaction phases: alert, open a look, close it with a verdict."""
        r = self.config.reaction
        look = self.looks[-1] if self.looks else None
        if phase == "react_stop" and previous != "react_stop" and self._alerted is not None:
            self.looks.append(Look(self._alerted.finding, t_s))  # the mission stopped for the alert
            self._alerted = None
            look = self.looks[-1]
        if look is not None and look.confirmed is None:
            if phase == LOOK_PHASE and previous != LOOK_PHASE:
                look.t_start_s = t_s
            elif previous == LOOK_PHASE and phase != LOOK_PHASE:
                self._verdict(t_s, look)
        if phase != "follow":
            return
        axis = self._camera_axis_s()
        for c in self.candidates:
            if c.state != "candidate" or c.band != self.band:
                continue
            ahead = r.travel_sign * (c.s_net_m - axis)
            if ahead < -r.behind_m:
                c.state = "passed"
            elif ahead <= r.lead_m and not self._in_look_view(c):
                c.state = "out_of_view"  # the close look could not see it: a finding without a look
            elif ahead <= r.lead_m:
                c.state = "alerted"
                self._alerted = c
                alert = FindingAlert(t_s, c.finding, c.confidence, c.azimuth_rad, c.depth_m, ahead)
                self._outbox.append(alert)
                break  # one at a time: the mission stops for this one (or notes why not)

    def _look_half_height_m(self) -> float:
        """Half the height of the net the camera sees from the inspection distance, m (a level
        camera facing the net: its range there times the vertical field of view's half tangent)."""
        c = self.config
        return (c.reaction.inspection_distance_m - c.camera_b_m[0]) * 0.5 * c.height_px / c.focal_px

    def _in_look_view(self, c: Candidate) -> bool:
        """Whether the candidate's depth lies inside the camera's vertical field of view from the
        inspection distance, the camera at its depth now (the band's)."""
        if self.att is None:
            return False
        camera_depth = self._camera_geometry()[1] if math.isfinite(self.psi_n) else self.depth_m
        return abs(c.depth_m - camera_depth) <= self._look_half_height_m()

    def _candidate(self, sighting: Sighting, psi_n: float) -> None:
        """A confident detection becomes a candidate, unless it is one already (merge radius)."""
        r = self.config.reaction
        if sighting.confidence < r.min_confidence:
            return
        s = sighting.s_net_m + sighting.along_m
        for c in self.candidates:
            if (
                abs(c.s_net_m - s) <= r.merge_radius_m
                and abs(c.depth_m - sighting.depth_m) <= r.merge_radius_m
            ):
                if c.state == "candidate" and sighting.confidence > c.confidence:
                    c.s_net_m, c.depth_m = s, sighting.depth_m  # the better look places it
                    c.confidence, c.azimuth_rad = sighting.confidence, psi_n
                return
        self.candidates.append(
            Candidate(
                len(self.candidates) + 1, sighting.band, s, sighting.depth_m, sighting.confidence, psi_n
            )
        )

    def _verdict(self, t_s: float, look: Look) -> None:
        """Judge a look by its frames' detections at the candidate's place; send the verdict."""
        r = self.config.reaction
        self.finish_pending()
        c = self.candidates[look.finding - 1]
        frames = set(look.frames)
        best: dict[int, tuple[float, int]] = {}  # frame -> (confidence, sighting index)
        for i, sg in enumerate(self.sightings):
            if sg.frame not in frames or sg.confidence < self.config.merge.min_confidence:
                continue
            if (
                abs(sg.s_net_m + sg.along_m - c.s_net_m) <= r.match_m + 0.5 * sg.width_m
                and abs(sg.depth_m - c.depth_m) <= r.match_m + 0.5 * sg.height_m
                and sg.confidence > best.get(sg.frame, (-1.0, -1))[0]
            ):
                best[sg.frame] = (sg.confidence, i)
        look.t_end_s = t_s
        look.seen = len(best)
        look.confirmed = bool(best) and look.seen >= r.confirm_fraction * len(frames)
        if best:
            frame, (conf, idx) = max(best.items(), key=lambda kv: (kv[1][0], -kv[0]))
            look.best_frame, look.best_sighting, look.confidence = frame, idx, conf
        self._outbox.append(
            FindingVerdict(
                t_s, look.finding, look.confirmed, look.best_frame, look.confidence, look.seen, len(frames)
            )
        )

    def wants_frame(self, t_s: float) -> bool:
        """Whether the camera should be triggered now.

        While following the net (phase "follow"), with the net in range, once per
        ``frame_spacing_m`` of net travelled; during a reaction's look (phase "react_look"),
        once per ``frame_interval_s``.

        Parameters
        ----------
        t_s : float
            Time, s.

        Returns
        -------
        bool
            True: trigger the camera.
        """
        c = self.config
        looking = c.reaction is not None and self.phase == LOOK_PHASE
        if not c.images or not (self.phase == "follow" or looking) or self.att is None:
            return False
        if not math.isfinite(self.d_est) or self.d_est - c.camera_b_m[0] > c.max_range_m:
            return False
        if looking:  # standing still: frames by time
            return t_s - self._last_frame_t >= c.reaction.frame_interval_s - 1e-9
        return abs(self.s_net - self._last_frame_s) >= c.frame_spacing_m

    # -- frames ----------------------------------------------------------------------------------
    def _camera_geometry(self) -> tuple[float, float, float]:
        """(camera range to the net along its normal, camera depth, the camera's offset along the
        net from the vehicle's odometry point) from the latest estimates."""
        return self._sensor_geometry(self.config.camera_b_m)

    def _sensor_geometry(self, p_b_m) -> tuple[float, float, float]:
        """(range to the net along its normal, depth, offset along the net from the vehicle's
        odometry point) of a sensor at ``p_b_m`` in {b}, from the latest estimates."""
        a = self.att
        R = rotation_from_euler(a.roll_rad, a.pitch_rad, a.yaw_rad)
        p_n = R @ np.asarray(p_b_m, float)
        normal = np.array([math.cos(self.psi_n), math.sin(self.psi_n), 0.0])
        tangent = np.array([-math.sin(self.psi_n), math.cos(self.psi_n), 0.0])
        return self.d_est - float(p_n @ normal), self.depth_m + float(p_n[2]), float(p_n @ tangent)

    def _heading_footprint_s(self) -> float:
        """Odometry of where the net normal was measured: the DVL's beams straddle its boresight
        (x_b), so the plane fit's normal is the net's where x_b meets it -- ahead of the vehicle's
        own point by d tan(yaw - psi_n) when the bow is turned off the normal (look-ahead yaw).
        On a curved net the two normals differ; pairing each heading with its own place keeps
        the chart's datum from shifting by that offset (0.5 m at 3 m and 10 degrees)."""
        if self.att is None or not (math.isfinite(self.psi_n) and math.isfinite(self.d_est)):
            return self.s_net
        a = self.att
        r_m, z_m, s_off = self._sensor_geometry(self.p_dvl_b)
        along, _ = on_net(np.zeros(1), np.zeros(1), a.roll_rad, a.pitch_rad, a.yaw_rad, self.psi_n, r_m, z_m)
        return self.s_net + s_off + (float(along[0]) if math.isfinite(along[0]) else 0.0)

    def _frame(self, msg: CameraImage) -> None:
        c = self.config
        self._last_frame_s = self.s_net
        self._last_frame_t = msg.t_s
        if self.att is None or not math.isfinite(self.psi_n) or not math.isfinite(self.d_est):
            return
        k = self.frames
        self.frames += 1
        self.frame_times[k] = msg.t_s
        if c.reaction is not None and self.phase == LOOK_PHASE and self.looks:
            self.looks[-1].frames.append(k)
        r_cam, z_cam, s_cam = self._camera_geometry()
        a = self.att
        f, W, H = c.focal_px, c.width_px, c.height_px
        # the footprint: the image corners (less the detector's border margin) on the net
        m = 0.04 * W
        xs = (np.array([m, W - m, m, W - m]) - 0.5 * W) / f
        ys = (np.array([m, m, H - m, H - m]) - 0.5 * H) / f
        along, depth = on_net(xs, ys, a.roll_rad, a.pitch_rad, a.yaw_rad, self.psi_n, r_cam, z_cam)
        if not np.all(np.isfinite(along)):
            return
        self.footprints.append(
            Footprint(
                k,
                self.band,
                self.s_net,
                s_cam + float(np.max(along[[0, 2]])),
                s_cam + float(np.min(along[[1, 3]])),
                float(np.max(depth[[0, 1]])),
                float(np.min(depth[[2, 3]])),
            )
        )
        ctx = (
            k,
            self.band,
            self.s_net + s_cam,
            (a.roll_rad, a.pitch_rad, a.yaw_rad),
            self.psi_n,
            r_cam,
            z_cam,
        )
        if self._pool is None:
            self._place(ctx, msg.image, detect_holes(msg.image, c.detector))
        else:
            # the detector runs beside the vehicle's loop (OpenCV releases the GIL); results are
            # placed in frame order, so the outcome does not depend on timing
            self._pending.append((ctx, msg.image, self._pool.submit(detect_holes, msg.image, c.detector)))
            while self._pending and (self._pending[0][2].done() or len(self._pending) > MAX_PENDING):
                self._drain_one()

    def _drain_one(self) -> None:
        ctx, image, fut = self._pending.pop(0)
        self._place(ctx, image, fut.result())

    def finish_pending(self) -> None:
        """Wait for the frames still being detected."""
        while self._pending:
            self._drain_one()

    def finish(self) -> None:
        """Wait for the frames still being detected (call before reading the results)."""
        self.finish_pending()
        if self._pool is not None:
            self._pool.shutdown()
            self._pool = None

    def _place(self, ctx, image: np.ndarray, found) -> None:
        """Put one frame's detections on the net (odometry terms) and keep their crops."""
        c = self.config
        k, band, s_net, (roll, pitch, yaw), psi_n, r_cam, z_cam = ctx
        f, W, H = c.focal_px, c.width_px, c.height_px
        for det in found:
            x0, y0, x1, y1 = det.bbox
            xn = (np.array([det.x_px]) - 0.5 * W) / f
            yn = (np.array([det.y_px]) - 0.5 * H) / f
            al, dz = on_net(xn, yn, roll, pitch, yaw, psi_n, r_cam, z_cam)
            if not math.isfinite(al[0]):
                continue
            self.sightings.append(
                Sighting(
                    k,
                    band,
                    s_net,
                    float(al[0]),
                    float(dz[0]),
                    float(det.width_m),
                    float(det.height_m),
                    float(det.confidence),
                    float(det.elongation),
                )
            )
            if c.reaction is not None and self.phase != LOOK_PHASE:
                # a look's frames judge its candidate; what else they show (a fish close to the
                # camera) is no new candidate to stop for: the lap's frames will see any hole there
                self._candidate(self.sightings[-1], psi_n)
            if c.thumbnail_px > 0 and det.confidence >= 0.5:
                h = c.thumbnail_px
                half = max(h // 2, int(0.6 * max(x1 - x0, y1 - y0)))
                cx, cy = int(det.x_px), int(det.y_px)
                crop = image[max(cy - half, 0) : cy + half, max(cx - half, 0) : cx + half]
                step = max(1, crop.shape[0] // h)
                self.thumbnails[len(self.sightings) - 1] = np.ascontiguousarray(crop[::step, ::step])

    # -- results ---------------------------------------------------------------------------------
    def track_arrays(self) -> dict[str, np.ndarray]:
        """The odometry record, one row per control tick since net following began.

        Returns
        -------
        dict of numpy.ndarray
            ``t_s``, ``s_net_m``, ``psi_unwrapped_rad``, ``band``, ``following`` (1 in phase
            "follow"), ``north_dr_m``, ``east_dr_m`` (dead-reckoned from the start), ``depth_m``,
            ``s_heading_m`` (the odometry where the net normal was measured: the DVL's footprint).
        """
        names = ("t_s", "s_net_m", "psi_unwrapped_rad", "band", "following", "north_dr_m", "east_dr_m",
                 "depth_m", "s_heading_m")  # fmt: skip
        arr = np.array(self.track, float).reshape(-1, len(names))
        return {n: arr[:, i] for i, n in enumerate(names)}

    def band_spans_s(self) -> list[tuple[float, float]]:
        """(start, end) times of each depth band's net following, s (the laps).

        Returns
        -------
        list of tuple of float
            One span per band, in order.
        """
        tr = self.track_arrays()
        out = []
        for b in sorted(set(tr["band"][tr["following"] > 0].astype(int).tolist())):
            sel = (tr["band"] == b) & (tr["following"] > 0)
            out.append((float(tr["t_s"][sel].min()), float(tr["t_s"][sel].max())))
        return out

    def center_guess(self, design_radius) -> np.ndarray | None:
        """Where the design's centre is in the dead-reckoning frame, from the first net estimate.

        The vehicle began following ``d`` from the net along its normal heading ``psi``: the net
        point is ``d`` ahead, the centre the design radius behind it.

        Parameters
        ----------
        design_radius : callable
            Radius of the design outline vs azimuth (rad, array in, array out).

        Returns
        -------
        numpy.ndarray, shape (2,), or None
            (north, east), m; None before net following began.
        """
        if self.start is None:
            return None
        psi, d, ne = self.start
        n = np.array([math.cos(psi), math.sin(psi)])
        return ne + (d - float(design_radius(np.array([psi]))[0])) * n

    def chart(self):
        """The net-fixed chart from lap closure over the following phases (:func:`fit_chart`).

        Returns
        -------
        Chart
            Perimeter and per-band datum.
        """
        c = self.config
        tr = self.track_arrays()
        sel = tr["following"] > 0
        # each heading where it was measured (the DVL's footprint) and when (the estimate's lag)
        s_lag = np.interp(tr["t_s"] - c.heading_lag_s, tr["t_s"], tr["s_heading_m"])
        landmarks = (
            (np.array(c.landmark_headings_rad), np.array(c.landmark_arcs_m))
            if c.landmark_headings_rad
            else None
        )
        return fit_chart(
            s_lag[sel],
            tr["psi_unwrapped_rad"][sel],
            tr["band"][sel].astype(int),
            c.perimeter_m,
            landmarks,
        )

    def findings(self, params: MergeParams | None = None) -> list[NetFinding]:
        """The findings on the net-fixed chart, merged over frames.

        Parameters
        ----------
        params : MergeParams, optional
            Merging rules; default the configuration's.

        Returns
        -------
        list of NetFinding
            Most confident first.
        """
        self.finish()
        chart = self.chart()
        found = merge_sightings(
            self.sightings,
            self.footprints,
            chart,
            params or self.config.merge,
            self.frame_times,
            self.thumbnails,
        )
        self._mark_looked(found, chart)
        return found

    def _mark_looked(self, found: list[NetFinding], chart) -> None:
        """Mark each finding a look judged (the nearest within its half size plus the merge gate)
        with the verdict, and give a confirmed one the look's best frame and crop (closer: sharper)."""
        P, gate = chart.perimeter_m, self.config.merge
        for look in self.looks:
            if look.confirmed is None:
                continue
            c = self.candidates[look.finding - 1]
            arc = chart.arc_m(c.s_net_m, c.band)
            best, best_d = None, math.inf
            for f in found:
                da = arc - f.arc_m
                if math.isfinite(P):
                    da = (da + 0.5 * P) % P - 0.5 * P
                dz = c.depth_m - f.depth_m
                if (
                    abs(da) <= 0.5 * f.width_m + gate.gate_along_m + self.config.reaction.match_m
                    and abs(dz) <= 0.5 * f.height_m + gate.gate_depth_m
                    and math.hypot(da, dz) < best_d
                ):
                    best, best_d = f, math.hypot(da, dz)
            if best is None:
                continue
            best.confirmed = look.confirmed
            best.look = look.finding
            if look.confirmed and look.best_frame >= 0:
                best.look_frame = look.best_frame
                best.look_t_s = self.frame_times.get(look.best_frame, math.nan)
                crop = self.thumbnails.get(look.best_sighting)
                if crop is not None:
                    best.thumbnail = crop
