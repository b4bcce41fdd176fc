"""Motion controllers (chapter 8): one per controlled DOF (heading, depth, surge, sway).

Every controller is a small discrete-time object with explicit state,
``reset()`` and ``step(err, dt_s, applied)`` returning a generalized force for
its DOF. ``err`` carries the tracking error x~ = x - x_d (wrapped for heading),
its rate and the reference acceleration. Sign convention of the thesis: the
force opposes the error. Any DOF can use any law; gains default to Table 10.3.1
and every gain can be overridden from the scenario.

Anti-windup: ``applied`` is the force the allocation actually delivered for the
previous command (None: all of it). Integrating laws pull their integrator
toward it (back-calculation, Astrom & Hagglund); unsaturated, every law is
exactly the thesis's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace
from typing import Protocol

import numpy as np

from netpen._jit import njit

DOFS = ("heading", "depth", "surge", "sway")


@dataclass(frozen=True)
class DofError:
    """Tracking error of one DOF. ``error_rate`` is x~_dot (0 where it is not measured,
    e.g. the acceleration of a velocity DOF); ``ref_accel`` is the raw reference
    derivative the thesis feeds forward (psi_dd_d, u_d_dot)."""

    error: float
    error_rate: float = 0.0
    ref_accel: float = 0.0


class Controller(Protocol):
    def reset(self) -> None: ...

    def step(self, err: DofError, dt_s: float, applied: float | None = None) -> float: ...


def _sat(x: float) -> float:
    return max(-1.0, min(1.0, x))


@njit
def signum(x: float) -> float:
    """sgn(x), 0 at 0 (shared with the compiled engine)."""
    return 1.0 if x > 0 else (-1.0 if x < 0 else 0.0)


class _Gains:
    def with_overrides(self, **kw):
        known = {f.name for f in fields(self)}
        return replace(self, **{k: v for k, v in kw.items() if v is not None and k in known})


# -- PID (8.1)-(8.3) -----------------------------------------------------------------------


@dataclass(frozen=True)
class PidGains(_Gains):
    kp: float
    ki: float = 0.0
    kd: float = 0.0
    antiwindup_time_s: float = 1.0


class PidController:
    """tau = -kp x~ - ki int(x~) - kd x~_dot + M_ii x_dd_d: (8.1) heading, (8.2) depth
    (PI), (8.3) surge/sway (PI). The integral is kept in force units, I = ki int(x~)."""

    def __init__(self, gains: PidGains, inertia: float):
        self.gains = gains
        self.inertia = inertia
        self.reset()

    def reset(self) -> None:
        self.integral = 0.0
        self.last_command = 0.0

    def step(self, err: DofError, dt_s: float, applied: float | None = None) -> float:
        g = self.gains
        shortfall = 0.0 if applied is None else applied - self.last_command
        self.integral += dt_s * (g.ki * err.error - shortfall / g.antiwindup_time_s)
        tau = -g.kp * err.error - self.integral - g.kd * err.error_rate + self.inertia * err.ref_accel
        self.last_command = tau
        return tau


# -- 1st-order sliding mode (8.4)-(8.9) -----------------------------------------------------


@dataclass(frozen=True)
class SmcGains(_Gains):
    lam: float  # lambda of the sliding surface
    k_s: float  # switching gain
    k_d: float  # linear gain on s
    phi: float  # boundary-layer thickness
    antiwindup_time_s: float = 1.0
    # depth only: restoring-force estimate g^_z (8.7). None: from the vehicle file
    # (buoyancy B and weight m g); mass_estimate_kg replaces m (Fig. 10.14's 85 kg).
    g_z_n: float | None = None
    mass_estimate_kg: float | None = None


class SmcController:
    """First-order SMC with a boundary layer.

    PD form (heading (8.4)-(8.5), depth (8.6)-(8.7)): s = -lambda x~ - x~_dot.
    PI form (surge/sway (8.8)-(8.9)): s = -lambda int(x~) - x~.
    tau = k_d s + k_s sat(s / phi) (+ g^_z for depth).
    """

    def __init__(self, gains: SmcGains, integral_surface: bool, bias: float = 0.0):
        self.gains = gains
        self.integral_surface = integral_surface
        self.bias = bias
        self.reset()

    def reset(self) -> None:
        self.integral = 0.0  # int(x~) for the PI form
        self.last_command = 0.0
        self.s = 0.0

    def step(self, err: DofError, dt_s: float, applied: float | None = None) -> float:
        g = self.gains
        if self.integral_surface:
            shortfall = 0.0 if applied is None else applied - self.last_command
            # inside the boundary layer d tau / d int = -lambda (k_d + k_s / phi): a command
            # above what was delivered (shortfall < 0) must raise the integral
            slope = g.lam * (g.k_d + g.k_s / g.phi)
            self.integral += dt_s * (err.error - shortfall / (slope * g.antiwindup_time_s))
            s = -g.lam * self.integral - err.error
        else:
            s = -g.lam * err.error - err.error_rate
        self.s = s
        tau = g.k_d * s + g.k_s * _sat(s / g.phi) + self.bias
        self.last_command = tau
        return tau


# -- adaptive super-twisting (8.25)-(8.28) and Shtessel, Taleb & Plestan (2012) -----------


@dataclass(frozen=True)
class StaGains(_Gains):
    lam: float  # lambda in beta (8.27)
    epsilon: float
    gamma: float
    omega: float
    alpha_m: float  # thesis: |s| threshold of the adaptation (8.26); Shtessel: mu
    # initial gain; not in the thesis. None: half the DOF's thrust authority at a unit
    # sliding variable (alpha0 = F_max / 2), so the law starts with a useful gain on any
    # vehicle and adapts from there instead of from zero.
    alpha0: float | None = None
    alpha_min: float = 0.05  # Shtessel: lower bound alpha_m of the gain (assumed)
    eta: float = 0.05  # Shtessel: growth rate at the lower bound (assumed)
    antiwindup_time_s: float = 1.0


class StaController:
    """tau = -alpha |s|^1/2 sgn(s) + v, v_dot = -beta sgn(s) (8.25).

    ``law="thesis"``: alpha_dot = omega sqrt(gamma/2) while |s| > alpha_m, else 0
    (8.26); beta = 2 epsilon alpha + lambda + 4 epsilon^2 (8.27). The gain can only
    grow, which is what breaks it under repeated reference steps (Fig. 10.19).

    ``law="shtessel"`` (Automatica 48(5), 2012): alpha_dot = omega sqrt(gamma/2)
    sgn(|s| - mu) while alpha > alpha_min, alpha_dot = eta otherwise; beta = 2
    epsilon alpha. The gain also *decreases* inside the band |s| < mu, so it does
    not over-estimate. The thesis's alpha_m (a threshold on |s|) plays the part of
    the paper's mu; alpha_min and eta are not in the thesis and are assumed.

    Sliding variables (8.28): s = x~ + x~_dot for heading and depth, s = x~ for
    surge and sway (``use_rate``).
    """

    def __init__(self, gains: StaGains, use_rate: bool, law: str = "thesis", authority: float = 2.0):
        if law not in ("thesis", "shtessel"):
            raise ValueError(f"unknown STA law {law!r}")
        self.gains = gains
        self.use_rate = use_rate
        self.law = law
        self.alpha0 = gains.alpha0 if gains.alpha0 is not None else 0.5 * authority
        self.reset()

    def reset(self) -> None:
        self.alpha = self.alpha0
        self.v = 0.0
        self.s = 0.0
        self.last_command = 0.0

    @property
    def beta(self) -> float:
        g = self.gains
        if self.law == "thesis":
            return 2 * g.epsilon * self.alpha + g.lam + 4 * g.epsilon**2
        return 2 * g.epsilon * self.alpha

    def step(self, err: DofError, dt_s: float, applied: float | None = None) -> float:
        g = self.gains
        s = err.error + (err.error_rate if self.use_rate else 0.0)
        self.s = s
        rate = g.omega * math.sqrt(g.gamma / 2.0)
        if self.law == "thesis":
            alpha_dot = rate if abs(s) > g.alpha_m else 0.0
        else:
            alpha_dot = rate * signum(abs(s) - g.alpha_m) if self.alpha > g.alpha_min else g.eta
        self.alpha = self.alpha + dt_s * alpha_dot
        if self.law == "shtessel":
            self.alpha = max(self.alpha, 0.0)
        shortfall = 0.0 if applied is None else applied - self.last_command
        self.v += dt_s * (-self.beta * signum(s) + shortfall / g.antiwindup_time_s)
        tau = -self.alpha * math.sqrt(abs(s)) * signum(s) + self.v
        self.last_command = tau
        return tau


# -- defaults (Table 10.3.1) and the factory -----------------------------------------------

THESIS_PID_GAINS = {  # Table 10.3.1(a)
    "heading": PidGains(kp=15.0, ki=0.5, kd=0.1),
    "depth": PidGains(kp=50.0, ki=0.2),
    "surge": PidGains(kp=500.0, ki=120.0),
    "sway": PidGains(kp=500.0, ki=120.0),
}
THESIS_SMC_GAINS = {  # Table 10.3.1(b): lambda, k_s, k_d, phi
    "heading": SmcGains(lam=1.0, k_s=50.0, k_d=10.0, phi=0.5),
    "depth": SmcGains(lam=3.0, k_s=10.0, k_d=30.0, phi=0.5),
    "surge": SmcGains(lam=0.5, k_s=500.0, k_d=5.0, phi=1.0),
    "sway": SmcGains(lam=0.5, k_s=400.0, k_d=3.0, phi=1.0),
}
THESIS_STA_GAINS = {  # Table 10.3.1(c): lambda, epsilon, gamma, omega, alpha_m
    "heading": StaGains(lam=0.5, epsilon=1e-4, gamma=1.0, omega=8.0, alpha_m=0.05),
    "depth": StaGains(lam=0.5, epsilon=1e-4, gamma=1.0, omega=8.0, alpha_m=0.05),
    "surge": StaGains(lam=10.0, epsilon=1e-4, gamma=1.0, omega=8.0, alpha_m=0.15),
    "sway": StaGains(lam=10.0, epsilon=1e-4, gamma=1.0, omega=8.0, alpha_m=0.15),
}
DEFAULT_GAINS = {
    "pid": THESIS_PID_GAINS,
    "smc": THESIS_SMC_GAINS,
    "sta": THESIS_STA_GAINS,
    "sta-shtessel": THESIS_STA_GAINS,
}
INERTIA_INDEX = {"heading": 5, "depth": 2, "surge": 0, "sway": 1}


def restoring_heave_estimate(gains: SmcGains, weight_n: float, buoyancy_n: float, gravity: float) -> float:
    """g^_z for a level vehicle: g_z = -(W - B) on the left of (2.24), so the law adds B - W."""
    if gains.g_z_n is not None:
        return gains.g_z_n
    weight = gains.mass_estimate_kg * gravity if gains.mass_estimate_kg is not None else weight_n
    return buoyancy_n - weight


def thrust_authority(vehicle, dof: str) -> float:
    """The largest force (N or N m) the thrusters deliver in one DOF, in its weaker direction."""
    from netpen.brain.allocation import ThrustAllocator

    alloc = ThrustAllocator(vehicle.thrusters)
    i = ("surge", "sway", "depth", "heading").index(dof)
    demand = np.zeros(4)
    out = []
    for sign in (1.0, -1.0):
        demand[i] = sign * 1e6
        out.append(abs(alloc.allocate(demand).tau_achieved[i]))
    return float(min(out))


def make_controller(kind: str, dof: str, overrides: dict, vehicle) -> Controller:
    """Controller ``kind`` for ``dof`` with Table 10.3.1's gains, overridden by ``overrides``."""
    from netpen.vehicle_config import GRAVITY_MPS2

    if dof not in DOFS:
        raise ValueError(f"unknown DOF {dof!r}")
    gains = DEFAULT_GAINS[kind][dof].with_overrides(**overrides)
    if kind == "pid":
        return PidController(gains, float(vehicle.M[INERTIA_INDEX[dof], INERTIA_INDEX[dof]]))
    if kind == "smc":
        bias = (
            restoring_heave_estimate(gains, vehicle.weight_n, vehicle.buoyancy_n, GRAVITY_MPS2)
            if dof == "depth"
            else 0.0
        )
        return SmcController(gains, integral_surface=dof in ("surge", "sway"), bias=bias)
    law = "shtessel" if kind == "sta-shtessel" else "thesis"
    return StaController(
        gains, use_rate=dof in ("heading", "depth"), law=law, authority=thrust_authority(vehicle, dof)
    )
