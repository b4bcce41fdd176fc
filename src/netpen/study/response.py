"""Step- and tracking-response figures of merit for the controller comparison."""

from __future__ import annotations

import math

import numpy as np


def step_metrics(t: np.ndarray, y: np.ndarray, t0: float, y0: float, y1: float) -> dict[str, float]:
    """Rise time (10-90 %), 2 % settling time and overshoot (%) of a step from y0 to y1 at t0."""
    m = t >= t0
    t, y = t[m] - t0, y[m]
    span = y1 - y0
    frac = (y - y0) / span
    rise = math.nan
    i10, i90 = np.argmax(frac >= 0.1), np.argmax(frac >= 0.9)
    if frac[i10] >= 0.1 and frac[i90] >= 0.9:
        rise = float(t[i90] - t[i10])
    outside = np.abs(frac - 1.0) > 0.02
    settle = (
        float(t[np.nonzero(outside)[0][-1] + 1])
        if outside.any() and outside[-1] == 0
        else (0.0 if not outside.any() else math.nan)
    )
    overshoot = max(0.0, float(np.max(frac) - 1.0) * 100.0)
    return {"rise_time_s": rise, "settling_time_s": settle, "overshoot_pct": overshoot}


def input_metrics(t: np.ndarray, force: np.ndarray) -> dict[str, float]:
    """RMS force and input activity (total variation of the force per second)."""
    duration = float(t[-1] - t[0]) if len(t) > 1 else math.nan
    return {
        "rms_force": float(np.sqrt(np.mean(force**2))),
        "input_activity_per_s": float(np.sum(np.abs(np.diff(force))) / duration),
    }
