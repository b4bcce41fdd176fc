"""The water current as the vehicle sees it: bottom track minus water track.

A DVL that tracks both the net (over ground) and the water gives the current at
the vehicle, V_c = v_ground - v_water, rotated to {n} with the compass. It is
averaged over ``time_constant_s`` (waves move the water at their own period) and
reported to the mission log whenever it has changed by more than
``report_change_mps`` since the last report, once the change has settled (a
four times faster average agrees with it), so a step is reported once, with its
new value: an operator must know that the sea changed under the vehicle, even
when the vehicle copes.
"""

from __future__ import annotations

import math

import numpy as np


class WaterCurrentEstimate:
    def __init__(
        self, time_constant_s: float = 20.0, report_change_mps: float = 0.15, settled_mps: float = 0.05
    ):
        self.time_constant_s = time_constant_s
        self.report_change_mps = report_change_mps
        self.settled_mps = settled_mps
        self.reset()

    def reset(self) -> None:
        self.current_n_mps: np.ndarray | None = None  # (north, east), averaged
        self._fast_n_mps: np.ndarray | None = None
        self._t_s = math.nan
        self._reported_n_mps: np.ndarray | None = None
        self._samples_s = 0.0

    def update(self, t_s: float, v_ground_b: np.ndarray, v_water_b: np.ndarray, yaw_rad: float) -> None:
        c, s = math.cos(yaw_rad), math.sin(yaw_rad)
        dx, dy = float(v_ground_b[0] - v_water_b[0]), float(v_ground_b[1] - v_water_b[1])
        sample = np.array([c * dx - s * dy, s * dx + c * dy])
        if self.current_n_mps is None:
            self.current_n_mps, self._fast_n_mps = sample, sample
        else:
            dt = max(0.0, t_s - self._t_s)
            a = min(1.0, dt / self.time_constant_s)
            self.current_n_mps = self.current_n_mps + a * (sample - self.current_n_mps)
            self._fast_n_mps = self._fast_n_mps + min(1.0, 4.0 * a) * (sample - self._fast_n_mps)
            self._samples_s += dt
        self._t_s = t_s

    def report(self) -> str | None:
        """A log line when the averaged current changed enough since the last one."""
        if self.current_n_mps is None or self._samples_s < self.time_constant_s:
            return None  # not settled yet
        now = self.current_n_mps
        if float(np.hypot(*(now - self._fast_n_mps))) > self.settled_mps:
            return None  # still changing
        was = self._reported_n_mps
        if was is not None and float(np.hypot(*(now - was))) < self.report_change_mps:
            return None
        self._reported_n_mps = now.copy()
        speed = float(np.hypot(*now))
        toward = math.degrees(math.atan2(now[1], now[0])) % 360.0
        before = "" if was is None else f" (was {float(np.hypot(*was)):.2f} m/s)"
        return f"water current {speed:.2f} m/s toward {toward:03.0f} deg{before}"
