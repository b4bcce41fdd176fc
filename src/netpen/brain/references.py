"""What guidance hands to control, and time-signal references for control tests.

References carry the desired heading, depth and surge/sway velocities and,
where they are known analytically, their derivatives (feedforward). Net
following leaves the derivatives at zero: its references come from plane fits
that change in steps at every ping.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal


@dataclass(frozen=True)
class References:
    psi_d_rad: float
    u_d_mps: float
    v_d_mps: float
    depth_d_m: float
    y_e_m: float = math.nan  # path-frame crosstrack the references were made from
    psi_rate_d_radps: float = 0.0
    psi_accel_d_radps2: float = 0.0
    depth_rate_d_mps: float = 0.0
    u_dot_d_mps2: float = 0.0
    v_dot_d_mps2: float = 0.0
    relative_velocity: bool = False  # u_d, v_d are relative to the water (7.10)


SignalKind = Literal["hold", "step", "sine", "pulse"]


@dataclass(frozen=True)
class Signal:
    """r(t) with analytic first and second derivatives.

    hold: offset. step: offset + amplitude for t >= t0. sine: offset + amplitude
    sin(omega (t - t0)) for t >= t0 (the thesis's (10.1)). pulse: offset + amplitude
    during the first half of every period after t0 (a pulse train, Fig. 10.19).
    """

    kind: SignalKind = "hold"
    offset: float = 0.0
    amplitude: float = 0.0
    t0_s: float = 0.0
    omega_radps: float = 0.0
    period_s: float = 60.0

    def value(self, t: float) -> tuple[float, float, float]:
        if t < self.t0_s or self.kind == "hold":
            return self.offset, 0.0, 0.0
        tau = t - self.t0_s
        if self.kind == "step":
            return self.offset + self.amplitude, 0.0, 0.0
        if self.kind == "sine":
            w, a = self.omega_radps, self.amplitude
            return (
                self.offset + a * math.sin(w * tau),
                a * w * math.cos(w * tau),
                -a * w * w * math.sin(w * tau),
            )
        on = (tau % self.period_s) < 0.5 * self.period_s
        return self.offset + (self.amplitude if on else 0.0), 0.0, 0.0


@dataclass(frozen=True)
class ReferenceSchedule:
    """Independent references per DOF (control experiments, 10.3)."""

    heading: Signal
    depth: Signal
    surge: Signal
    sway: Signal

    def at(self, t: float) -> References:
        psi, psi_dot, psi_dd = self.heading.value(t)
        z, z_dot, _ = self.depth.value(t)
        u, u_dot, _ = self.surge.value(t)
        v, v_dot, _ = self.sway.value(t)
        return References(psi, u, v, z, math.nan, psi_dot, psi_dd, z_dot, u_dot, v_dot)
