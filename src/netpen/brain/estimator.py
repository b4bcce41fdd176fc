"""Navigation that survives a real DVL on a real net (the thesis's future work 13.1).

Per ping:
1. Sanitise: a beam with a non-finite range is invalid whatever its flag says; a
   message whose timestamp or content repeats is a frozen device.
2. Gate each beam against the range the current estimate predicts (plane at
   distance d with normal n): jumps and early fish echoes fall outside the gate.
   Without a trusted estimate (acquisition, or "lost") only clean pings
   initialise the filter: four beams whose fit residual is small, confirmed by
   a second clean ping that agrees in distance and heading. (With four beams and
   three plane parameters the residual has one degree of freedom, so a single
   bad beam cannot be told from the others within one ping; and a school of
   fish can, now and then, echo like a plane on one ping but not on two.)
   When the filter has had no accepted fit for ``reinit_after_s`` while clean
   pings agree among themselves on another plane, it re-initialises there: a
   filter locked on a wrong plane rejects the true returns, and this frees it.
3. Fit the plane through the accepted beams ((6.2)-(6.11)).

Between and through pings a Kalman filter carries the net-relative state:
distance d (propagated with the DVL velocity projected on the net normal, so
it coasts through lost pings), net-normal heading psi_n (random walk), and the
body velocity (random walk, updated with the DVL velocity weighted by the
device's figure of merit). Innovation gates reject what the beam gate missed.

It reports its own health: beams in use, time since the last good fit, the
count of rejected beams and a status ("ok", "coasting", "lost", "dvl_frozen").
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from netpen.brain.navigation import (
    NetEstimate,
    PlaneFit,
    distance_from_plane,
    fit_plane,
    net_heading_from_plane,
)
from netpen.dvl_geometry import DvlGeometry
from netpen.frames import rotation_from_euler, wrap_angle
from netpen.messages import DvlMessage


@dataclass(frozen=True)
class EstimatorParams:
    range_sigma_m: float = 0.03  # expected beam range noise (1 sigma)
    beam_gate_m: float = 0.3  # |measured - predicted| beyond max(gate, 4 sigma): rejected
    fit_residual_gate_m: float = 0.05  # acquisition: a 4-beam fit this good initialises
    distance_process_mps: float = 0.05  # random-walk intensity of d beyond the velocity model
    heading_process_radps: float = 0.05  # random walk of the net heading (corners, curvature)
    velocity_process_mps2: float = 0.2
    coast_limit_s: float = 10.0  # without a good fit for longer: "lost"
    frozen_pings: int = 3  # identical messages in a row: the device is frozen
    failed_beam_pings: int = 25  # a beam rejected this many pings in a row is reported failed
    stuck_pings: int = 3  # a beam whose range repeats exactly this many pings is stuck
    confirm_within_s: float = 2.0  # a clean ping confirms a candidate plane this recent ...
    confirm_distance_m: float = 0.25  # ... when their distances agree this well ...
    confirm_heading_rad: float = math.radians(8.0)  # ... and their net headings this well
    reinit_after_s: float = 3.0


def _angle_gate(innovation: float, variance: float, n_sigma: float = 4.0) -> bool:
    return innovation**2 <= n_sigma**2 * variance


class NetStateEstimator:
    def __init__(self, geometry: DvlGeometry, params: EstimatorParams = EstimatorParams()):
        self.geometry = geometry
        self.params = params
        self._beams_b = geometry.unit_beams_d()
        self.reset()

    def reset(self) -> None:
        self.d = math.nan
        self.P_d = 1.0
        self.psi_n = math.nan
        self.P_psi = 1.0
        self.normal_n: np.ndarray | None = None  # 3-D unit normal toward the net
        self.velocity_b = np.zeros(3)
        self.P_v = np.full(3, 1.0)
        self.t_s = math.nan
        self.t_fit_s = -math.inf
        self.beams_used = 0
        self.rejected_beams = 0
        self.beam_rejections_in_row = np.zeros(4, int)
        self.beam_repeats = np.zeros(4, int)
        self._last_ranges = np.full(4, np.nan)
        self.nan_messages = 0
        self.frozen = False
        self._last_key: tuple | None = None
        self._repeats = 0
        self.last_raw_fit: PlaneFit | None = None
        self._candidate: tuple[float, float, float] | None = None  # (t, d, psi) of a clean ping
        self.reinitialisations = 0
        self.raw_distance_m = math.nan  # the thesis's plain fit over every valid beam

    # -- health -------------------------------------------------------------------------
    def status(self, t_s: float) -> str:
        if self.frozen:
            return "dvl_frozen"
        if not math.isfinite(self.d):
            return "searching"
        age = t_s - self.t_fit_s
        if age > self.params.coast_limit_s:
            return "lost"
        return "ok" if age < 1.0 else "coasting"

    @property
    def failed_beams(self) -> list[int]:
        """1-based beams rejected for ``failed_beam_pings`` pings in a row, or stuck."""
        bad = (self.beam_rejections_in_row >= self.params.failed_beam_pings) | (
            self.beam_repeats >= self.params.stuck_pings
        )
        return [j + 1 for j in np.flatnonzero(bad)]

    @property
    def initialised(self) -> bool:
        return math.isfinite(self.d)

    def estimate(self, t_s: float) -> NetEstimate | None:
        if not self.initialised:
            return None
        return NetEstimate(self.t_fit_s, self.d, self.psi_n, self.beams_used, fresh=t_s - self.t_fit_s < 0.5)

    # -- time update -----------------------------------------------------------------------
    def predict(self, t_s: float, yaw_rad: float) -> None:
        """Propagate to t_s with the current velocity estimate (coasting between pings)."""
        if math.isnan(self.t_s):
            self.t_s = t_s
            return
        dt = t_s - self.t_s
        self.t_s = t_s
        if dt <= 0:
            return
        p = self.params
        if self.initialised:
            rel = self.psi_n - yaw_rad
            v_toward = self.velocity_b[0] * math.cos(rel) + self.velocity_b[1] * math.sin(rel)
            self.d -= dt * v_toward
            self.P_d += dt * (p.distance_process_mps**2 + self.P_v[0] + self.P_v[1])
            self.P_psi += dt * p.heading_process_radps**2
        self.P_v += dt * p.velocity_process_mps2**2

    # -- measurement update -----------------------------------------------------------------
    def update(self, msg: DvlMessage, roll: float, pitch: float, yaw: float) -> None:
        key = (msg.t_s, tuple(np.nan_to_num(np.asarray(msg.slant_range_m), nan=-1.0)))
        self._repeats = self._repeats + 1 if key == self._last_key else 0
        self._last_key = key
        self.frozen = self._repeats >= self.params.frozen_pings
        if self._repeats > 0:
            return  # a repeated message carries no new information
        self.predict(msg.t_s, yaw)
        ranges = np.asarray(msg.slant_range_m, float)
        flagged = np.asarray(msg.beam_valid, bool)
        if np.any(flagged & ~np.isfinite(ranges)):
            self.nan_messages += 1  # the device flags a NaN range valid: trust the data, not the flag
        valid = flagged & np.isfinite(ranges)
        # a beam that repeats exactly the same range ping after ping is stuck: real returns
        # always carry noise. Excluded while it keeps repeating.
        same = valid & (ranges == self._last_ranges)
        self.beam_repeats = np.where(same, self.beam_repeats + 1, 0)
        self._last_ranges = ranges.copy()
        valid &= self.beam_repeats < self.params.stuck_pings
        R_nb = rotation_from_euler(roll, pitch, yaw)
        self._update_velocity(msg)
        self.raw_distance_m, raw_fit = self._raw_fit(ranges, valid)
        self.last_raw_fit = raw_fit
        accepted = self._gate_beams(ranges, valid, R_nb)
        self.rejected_beams += int(valid.sum() - accepted.sum())
        self.beam_rejections_in_row = np.where(valid & ~accepted, self.beam_rejections_in_row + 1, 0)
        points = self.geometry.points_from_slant_ranges(ranges)
        confirmed = self._confirmed_clean_plane(msg.t_s, points, valid, R_nb)
        acquiring = not self.initialised or self.status(msg.t_s) == "lost"
        stale = msg.t_s - self.t_fit_s > self.params.reinit_after_s
        if confirmed is not None and (acquiring or stale):
            if self.initialised:
                self.reinitialisations += 1
            self.d, self.psi_n, fit = confirmed
            self.P_d, self.P_psi = self.params.range_sigma_m**2, (self.params.range_sigma_m / 0.7) ** 2
            self.beams_used = 4
            self._accept(msg.t_s, fit, R_nb)
            return
        if acquiring or accepted.sum() < 3:
            self.beams_used = int(accepted.sum()) if not acquiring else 0
            return
        fit = fit_plane(points[accepted])
        d_meas = distance_from_plane(fit, self.geometry.p_dvl_b_m)
        psi_meas = net_heading_from_plane(fit, R_nb)
        self.beams_used = int(accepted.sum())
        r_d = (self.params.range_sigma_m**2) * (2.0 if self.beams_used == 3 else 1.0)
        r_psi = (self.params.range_sigma_m / 0.7) ** 2 * (
            2.0 if self.beams_used == 3 else 1.0
        )  # ~1.4 m baseline
        innov_d = d_meas - self.d
        innov_psi = wrap_angle(psi_meas - self.psi_n)
        consistent = _angle_gate(innov_d, self.P_d + r_d, 5.0) and _angle_gate(
            innov_psi, self.P_psi + r_psi, 5.0
        )
        if not consistent:
            self.rejected_beams += self.beams_used  # a fit a bad beam tilted: not this net
            return
        k = self.P_d / (self.P_d + r_d)
        self.d += k * innov_d
        self.P_d *= 1.0 - k
        k = self.P_psi / (self.P_psi + r_psi)
        self.psi_n = wrap_angle(self.psi_n + k * innov_psi)
        self.P_psi *= 1.0 - k
        self._accept(msg.t_s, fit, R_nb)

    def _accept(self, t_s: float, fit: PlaneFit, R_nb: np.ndarray) -> None:
        self.normal_n = R_nb @ (-fit.normal_d / np.linalg.norm(fit.normal_d))
        self.t_fit_s = t_s

    def _confirmed_clean_plane(
        self, t_s: float, points: np.ndarray, valid: np.ndarray, R_nb: np.ndarray
    ) -> tuple[float, float, PlaneFit] | None:
        """(d, psi_n, fit) when this ping is clean and agrees with the last clean one."""
        if valid.sum() < 4:
            return None
        fit = fit_plane(points)
        if not self._clean(points, valid, fit):
            return None
        p = self.params
        d, psi = distance_from_plane(fit, self.geometry.p_dvl_b_m), net_heading_from_plane(fit, R_nb)
        last, self._candidate = self._candidate, (t_s, d, psi)
        if (
            last is not None
            and t_s - last[0] <= p.confirm_within_s
            and abs(d - last[1]) <= p.confirm_distance_m
            and abs(wrap_angle(psi - last[2])) <= p.confirm_heading_rad
        ):
            return d, psi, fit
        return None

    def _update_velocity(self, msg: DvlMessage) -> None:
        v = np.asarray(msg.velocity_d_mps, float)
        if not msg.velocity_valid or not np.all(np.isfinite(v)):
            return
        fom = msg.figure_of_merit_mps if math.isfinite(msg.figure_of_merit_mps) else 0.01
        r = max(fom, 0.003) ** 2
        innov = v - self.velocity_b
        ok = innov**2 <= 25.0 * (self.P_v + r)
        k = self.P_v / (self.P_v + r)
        self.velocity_b = np.where(ok, self.velocity_b + k * innov, self.velocity_b)
        self.P_v = np.where(ok, (1.0 - k) * self.P_v, self.P_v)

    def _raw_fit(self, ranges: np.ndarray, valid: np.ndarray) -> tuple[float, PlaneFit | None]:
        if valid.sum() < 3:
            return math.nan, None
        fit = fit_plane(self.geometry.points_from_slant_ranges(ranges)[valid])
        return distance_from_plane(fit, self.geometry.p_dvl_b_m), fit

    def _gate_beams(self, ranges: np.ndarray, valid: np.ndarray, R_nb: np.ndarray) -> np.ndarray:
        if not self.initialised or self.normal_n is None or self.status(self.t_s) == "lost":
            return valid.copy()
        n = self.normal_n.copy()
        n[:2] = math.hypot(n[0], n[1]) * np.array([math.cos(self.psi_n), math.sin(self.psi_n)])
        lever = (R_nb @ self.geometry.p_dvl_b_m) @ n
        accepted = valid.copy()
        sigma = self.params.range_sigma_m
        gate = max(self.params.beam_gate_m, 4.0 * math.sqrt(sigma**2 + self.P_d))
        for j in range(4):
            if not valid[j]:
                continue
            cos_inc = (R_nb @ self._beams_b[j]) @ n
            if cos_inc <= 0.05:
                continue
            predicted = (self.d - lever) / cos_inc
            if abs(ranges[j] - predicted) > gate / cos_inc:
                accepted[j] = False
        return accepted

    def _clean(self, points: np.ndarray, accepted: np.ndarray, fit: PlaneFit) -> bool:
        if accepted.sum() < 4:
            return False
        pts = points[accepted]
        residual = np.abs(pts[:, 0] - (fit.b * pts[:, 1] + fit.c * pts[:, 2] + fit.d))
        return bool(residual.max() <= self.params.fit_residual_gate_m)
