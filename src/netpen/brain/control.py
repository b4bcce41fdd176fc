"""Motion controllers (chapter 8): one per controlled DOF (heading, depth, surge, sway).

Each is a small discrete-time object with explicit state, ``reset()`` and
``step()``. Sign convention of the thesis: the control force opposes the
tracking error x~ = x - x_d. Reference derivatives the thesis adds raw
(psi_dd_d in (8.1), u_d_dot in (8.3)) enter as ``feedforward_accel`` and are
multiplied by the DOF's inertia M_ii (SPEC §8).
"""

from __future__ import annotations

from dataclasses import dataclass, replace


@dataclass(frozen=True)
class PidGains:
    kp: float
    ki: float = 0.0
    kd: float = 0.0
    # Back-calculation anti-windup (Astrom & Hagglund): the integrator is pulled
    # toward what the thrusters actually delivered, with this time constant.
    antiwindup_time_s: float = 1.0

    def with_overrides(self, **kw) -> PidGains:
        return replace(self, **{k: v for k, v in kw.items() if v is not None})


# Table 10.3.1(a): the thesis's simulation gains.
THESIS_PID_GAINS = {
    "heading": PidGains(kp=15.0, ki=0.5, kd=0.1),
    "depth": PidGains(kp=50.0, ki=0.2),
    "surge": PidGains(kp=500.0, ki=120.0),
    "sway": PidGains(kp=500.0, ki=120.0),
}


class PidController:
    """tau = -kp x~ - ki int(x~) - kd x~_dot + M_ii x_dd_d: (8.1) heading, (8.2) depth
    (PI, kd = 0), (8.3) surge/sway (PI).

    The integral state is kept in force units, I = ki int(x~), so the back-calculation
    term (tau_applied - tau_commanded) / T_t acts on it directly. With no saturation
    the two agree and the law is exactly the thesis's.
    """

    def __init__(self, gains: PidGains, inertia: float):
        self.gains = gains
        self.inertia = inertia
        self.reset()

    def reset(self) -> None:
        self.integral = 0.0
        self.last_command = 0.0

    def step(
        self,
        error: float,
        error_rate: float,
        dt_s: float,
        feedforward_accel: float = 0.0,
        applied: float | None = None,
    ) -> float:
        """One control period. ``applied`` is the force the allocation delivered for the
        previous command (None: it delivered all of it)."""
        g = self.gains
        shortfall = 0.0 if applied is None else applied - self.last_command
        # Integrate first so the new command uses the updated state (backward Euler).
        self.integral += dt_s * (g.ki * error - shortfall / g.antiwindup_time_s)
        tau = -g.kp * error - self.integral - g.kd * error_rate + self.inertia * feedforward_accel
        self.last_command = tau
        return tau
