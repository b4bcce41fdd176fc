"""Control with its overrides, and allocation: references in, thruster commands out.

Four laws (:mod:`netpen.brain.control`) act on heading, depth, surge and sway; the
generalized force [X, Y, Z, N] goes to the saturating allocation
(:mod:`netpen.brain.allocation`), whose delivered force feeds the laws' anti-windup
and whose horizontal scale drives the thrust-limited speed governor. Three
situations override the surge and sway laws:

- escaping (the mission's last resort): all the horizontal force pushes away from
  the net, in {n}, at any heading while the bow turns away (the forward thrust is
  the stronger one), with yaw allocated first so the turn is not starved;
- no velocity feedback while searching open water: the thrust the damping model
  says moves the vehicle at the search speed (through the water);
- no velocity feedback otherwise: a loop on a stale value would wind up and drive
  the vehicle away, so hold the slow (20 s) average of the horizontal thrust, what
  balanced the current before the loss; backing off adds a push away.
"""

from __future__ import annotations

import math

import numpy as np

from netpen.brain.allocation import Allocation, ThrustAllocator
from netpen.brain.control import DOFS, DofError, make_controller
from netpen.brain.guidance import SpeedGovernorParams, ThrustLimitedSpeed
from netpen.brain.references import References
from netpen.brain.sea import sea_control
from netpen.frames import wrap_angle

ORDER = ("surge", "sway", "depth", "heading")  # = [X, Y, Z, N]
HELD_AVERAGE_S = 20.0  # the held thrust's averaging time: the current's share, not the waves'
BACK_OFF_PUSH_N = 30.0  # added astern while coasting with a reference astern
BACK_OFF_SPEED_MPS = -0.2  # the surge reference while the mission backs off from the net


class ControlStage:
    """The four controllers, the allocation (with failed thrusters) and the speed governor.

    Parameters
    ----------
    vehicle : VehicleConfig
        The vehicle: thrusters, mass matrix and damping.
    controllers : dict of str to (str, dict)
        Per DOF ("heading", "depth", "surge", "sway"): the law ("pid", "smc", "sta",
        "sta-shtessel") and its gain overrides.
    governor : SpeedGovernorParams
        Parameters of the thrust-limited speed governor.
    """

    def __init__(self, vehicle, controllers: dict[str, tuple[str, dict]], governor: SpeedGovernorParams):
        self.vehicle = vehicle
        self.controllers = {
            dof: make_controller(kind, dof, overrides, vehicle)
            for dof, (kind, overrides) in controllers.items()
        }
        self.allocator = ThrustAllocator(vehicle.thrusters)
        # full stick per axis, each way: what the allocation delivers of a demand on that axis alone
        self.authority_n = self._axis_authority(1.0)
        self.reverse_authority_n = self._axis_authority(-1.0)
        # escape push: three quarters of the forward surge force, leaving the rest for turning
        self.escape_force_n = 0.75 * float(self.authority_n[0])
        self.governor = ThrustLimitedSpeed(governor)
        self.reset()

    def _axis_authority(self, sign: float) -> np.ndarray:
        """|[X, Y, Z, N]| the healthy allocation delivers for a saturating demand on each axis alone."""
        return np.array(
            [abs(float(self.allocator.allocate(sign * 1e6 * np.eye(4)[i]).tau_achieved[i])) for i in range(4)]
        )

    def reset(self) -> None:
        """Restore the allocation without failures, the governor, the laws and the held thrust."""
        self.allocator = ThrustAllocator(self.vehicle.thrusters)
        self.governor.reset()
        for c in self.controllers.values():
            c.reset()
        self.held_horizontal = np.zeros(2)
        self.ff_added = np.zeros(2)  # the feedforward in last tick's surge and sway command, N
        self.feedforward = np.full(2, np.nan)  # this tick's (NaN: the sea laws are not in use)
        self.tau_achieved: np.ndarray | None = None
        self.horizontal_scale = 1.0

    def set_failed_thrusters(self, failed: tuple[int, ...]) -> bool:
        """Re-allocate without the failed thrusters.

        Parameters
        ----------
        failed : tuple of int
            0-based indices of the failed thrusters.

        Returns
        -------
        bool
            True when that changed the allocator.
        """
        if failed == self.allocator.failed:
            return False
        self.allocator = ThrustAllocator(self.vehicle.thrusters, failed=failed)
        return True

    def step(
        self,
        refs: References,
        phase: str,
        dt_s: float,
        psi: float,
        r_radps: float,
        depth_m: float,
        depth_rate_mps: float,
        u_mps: float,
        v_mps: float,
        velocity_stale: bool,
        escape_away_rad: float | None,
        sea=None,
        current_n_mps: np.ndarray | None = None,
    ) -> tuple[np.ndarray, Allocation]:
        """The demanded generalized force [X, Y, Z, N] and its allocation, for one tick.

        Laws (8.1)-(8.28) act on the tracking errors; the escape, open-water search and stale
        velocity overrides of the module docstring replace surge and sway.

        Parameters
        ----------
        refs : References
            The references of this tick.
        phase : str
            Mission phase ("search" selects the open-water override when the velocity is stale).
        dt_s : float
            Time step, s.
        psi : float
            Heading, rad, NED.
        r_radps : float
            Yaw rate r, rad/s, body frame.
        depth_m : float
            Depth, m (NED, down positive).
        depth_rate_mps : float
            Depth rate, m/s (down positive).
        u_mps, v_mps : float
            Surge and sway velocity at the CO, m/s, body frame (through the water for relative
            references).
        velocity_stale : bool
            No velocity to act on: the surge and sway laws are overridden.
        escape_away_rad : float or None
            Escaping: the NED direction to push in, rad; None otherwise.
        sea : SeaStage or None, optional
            The sea laws (:mod:`netpen.brain.sea`): the wave filter on the surge and sway
            feedback and the current feedforward added to their laws; None: neither.
        current_n_mps : numpy.ndarray or None, optional
            The averaged water current (north, east), m/s, {n}; None before the first sample.

        Returns
        -------
        tau : numpy.ndarray, shape (4,)
            Demanded [X, Y, Z, N], N and N m, body frame.
        alloc : Allocation
            The thruster commands and the force they deliver.
        """
        ff = (0.0, 0.0)
        if sea is not None:
            have = current_n_mps is not None
            cn, ce = (float(current_n_mps[0]), float(current_n_mps[1])) if have else (0.0, 0.0)
            u_mps, v_mps, fx, fy, sea.state = sea_control(
                sea.params, sea.state, dt_s, u_mps, v_mps, refs.u_d_mps, refs.v_d_mps, refs.relative_velocity,
                psi, have, cn, ce,
            )  # fmt: skip
            ff = (fx, fy)
            self.feedforward = np.array(ff)
        errors = {
            "surge": DofError(u_mps - refs.u_d_mps, 0.0, refs.u_dot_d_mps2),
            "sway": DofError(v_mps - refs.v_d_mps, 0.0, refs.v_dot_d_mps2),
            "depth": DofError(depth_m - refs.depth_d_m, depth_rate_mps - refs.depth_rate_d_mps),
            "heading": DofError(
                wrap_angle(psi - refs.psi_d_rad), r_radps - refs.psi_rate_d_radps, refs.psi_accel_d_radps2
            ),
        }
        applied = self.tau_achieved
        tau = np.zeros(4)
        added = np.zeros(2)
        for i, dof in enumerate(ORDER):
            horizontal = dof in ("surge", "sway")
            if escape_away_rad is not None and horizontal:
                away_b = escape_away_rad - psi
                tau[i] = self.escape_force_n * (math.cos(away_b) if i == 0 else math.sin(away_b))
            elif velocity_stale and phase == "search" and horizontal:
                speed = refs.u_d_mps if i == 0 else refs.v_d_mps
                D_l, D_q = self.vehicle.D_linear, self.vehicle.D_quadratic
                tau[i] = D_l[i] * speed + D_q[i] * speed * abs(speed)
            elif velocity_stale and horizontal:
                push = -BACK_OFF_PUSH_N if (i == 0 and refs.u_d_mps < 0) else 0.0
                tau[i] = self.held_horizontal[i] + push
            else:
                ff_i = ff[i] if horizontal else 0.0
                last_ff = self.ff_added[i] if horizontal else 0.0
                tau[i] = ff_i + self.controllers[dof].step(  # the law's anti-windup sees its own share
                    errors[dof], dt_s, applied=None if applied is None else float(applied[i]) - last_ff
                )
                if horizontal:
                    added[i] = ff_i
        self.ff_added = added
        if not velocity_stale:
            self.held_horizontal += (dt_s / HELD_AVERAGE_S) * (tau[:2] - self.held_horizontal)
        first = sea is not None and sea.params.surge_priority  # distance keeping first (issue 13)
        share = sea.params.sway_share if first else 1.0
        alloc = self.allocator.allocate(tau, yaw_first=escape_away_rad is not None, sway_share=share)
        self.tau_achieved = alloc.tau_achieved
        self.horizontal_scale = alloc.horizontal_scale
        surge_only = first and sea.params.governor_surge_only  # the governor reads the distance axis only
        self.governor.update(alloc.surge_scale if surge_only else alloc.horizontal_scale, dt_s)
        return tau, alloc

    def direct(self, fractions: np.ndarray) -> tuple[np.ndarray, Allocation]:
        """Manual control: [X, Y, Z, N] as fractions of :attr:`authority_n`, allocated directly.

        The laws do not run; they are reset, so the hold that follows a release starts afresh
        rather than from a state that integrated while the operator drove.

        Parameters
        ----------
        fractions : numpy.ndarray, shape (4,)
            Surge, sway, heave (down positive) and yaw demand, each in [-1, 1].

        Returns
        -------
        tau : numpy.ndarray, shape (4,)
            Demanded [X, Y, Z, N], N and N m, body frame.
        alloc : Allocation
            The thruster commands and the force they deliver.
        """
        tau = np.clip(np.asarray(fractions, float), -1.0, 1.0) * self.authority_n
        for c in self.controllers.values():
            c.reset()
        alloc = self.allocator.allocate(tau)
        self.tau_achieved = None  # no anti-windup history across the hand-over
        self.horizontal_scale = alloc.horizontal_scale
        return tau, alloc

    def sliding_telemetry(self) -> dict[str, float]:
        """s of the sliding laws and alpha of the super-twisting ones, by DOF.

        Returns
        -------
        dict of str to float
            ``s_<dof>`` for SMC and STA laws, ``alpha_<dof>`` for STA laws.
        """
        from netpen.brain.control import SmcController, StaController

        out = {}
        for dof in DOFS:
            ctrl = self.controllers[dof]
            if isinstance(ctrl, SmcController | StaController):
                out[f"s_{dof}"] = ctrl.s
            if isinstance(ctrl, StaController):
                out[f"alpha_{dof}"] = ctrl.alpha
        return out
