"""ArduSub's MANUAL-mode mixer for a netpen vehicle: the simulated vehicle's, and its exact inverse.

The path a MANUAL_CONTROL message takes on ArduSub (``ArduSub/joystick.cpp``,
``mode_manual.cpp``, ``libraries/AP_Motors/AP_Motors6DOF.cpp``), which both sides of a
rehearsal model with this class:

1. each stick becomes an RC override linear in the stick, scaled by ``JS_GAIN``; MANUAL
   mode hands the normalised channels to the motors as one command per axis in [-1, 1]
   (:func:`netpen.devices.ardusub.stick_to_axis_command`);
2. the mixer sums them with its frame's *motor factors*, ``motor_i = sum_j factor_ij
   command_j`` (:attr:`ArduSubMixer.factors`), and handles saturation the way its frame
   does (:meth:`ArduSubMixer.motor_commands`):

   * ``vectored_6dof`` (BlueROV2 Heavy, ``output_armed_stabilizing_vectored_6dof``): the
     vertical group (roll, pitch, throttle) and the horizontal group (yaw, forward,
     lateral) are each divided by their largest motor command when it exceeds 1, then
     added and clipped;
   * ``vectored`` (BlueROV2, ``output_armed_stabilizing_vectored``): no normalisation,
     every motor clipped to [-1, 1]; and the forward command of the "rear" pair (motors
     1-2 going astern, 3-4 going ahead) is limited to ``1 - MOT_FV_CPLNG_K |throttle|``
     (``MOT_FV_CPLNG_K`` default 1.0), the frame's forward/vertical decoupling;
   * any other frame (ArduSub's generic branch, a custom frame): every motor clipped;

3. the output is PWM linear in the motor command (``calc_thrust_to_pwm``: 1500 + 400
   command), and the thrusters' thrust grows with its square (netpen's plant:
   ``f = k |n| n``, ``k`` the forward or the reverse full thrust).

Which factors (the choice, documented):

* If the vehicle's thrusters are in an ArduSub frame's motor order *and* that
  frame's factors push the vehicle the right way on every axis (a BlueROV2 Heavy
  in ``bluerov2.toml``: ``vectored_6dof``; a standard BlueROV2: ``vectored``), the
  mixer uses **ArduSub's own motor factors**
  (:data:`netpen.devices.ardusub.ARDUSUB_FRAME_FACTORS`) and its authority equals
  :func:`netpen.devices.ardusub.ardusub_authority_n`: the simulated vehicle is
  ArduSub.
* Otherwise (netpen's default Argus Mini: its front thrusters face the other way
  from a BlueROV2's, so ArduSub's factors would cancel its surge) the factors are
  **derived from the vehicle's thruster configuration matrix** T (6 x n): for each
  axis the minimum-norm thrust that produces a pure unit wrench on that axis and
  nothing on the other five, ``pinv(T) @ e_axis``, scaled so its largest entry is 1
  (as ArduSub's factors are), mixed with saturation as ArduSub's generic branch does
  (clip). For the Argus Mini these are ArduSub's ``vectored`` factors with motors 1
  and 2 reversed (``MOT_1_DIRECTION = MOT_2_DIRECTION = -1``) and the forward/vertical
  decoupling off (``MOT_FV_CPLNG_K = 0``).

Because the mix is linear in motor command and the thrust quadratic, the delivered
wrench of a *combined* demand is not the sum of the single-axis ones: with the
commands ``c_x`` and ``c_y`` on a vectored layout the motors run at ``c_x +- c_y`` and
the sway force grows with ``c_x c_y``. A per-axis mapping (``c = sqrt(phi)`` for a force
fraction ``phi``) is exact only one axis at a time (and only in the direction whose
authority normalises it). :meth:`ArduSubMixer.solve` inverts the whole path instead:
the per-axis commands whose steady wrench is the demanded [X, Y, Z, N], kept inside the
mixer's linear range (no motor beyond full command, so no frame's saturation handling
acts, and within the joystick gains and the forward/vertical decoupling), with the
vertical group served first, then the surge force and the yaw moment together, then as
much of the sway force as still fits. :meth:`ArduSubMixer.sticks_for` turns that into
MANUAL_CONTROL sticks and says what the sticks deliver.

The solve: with the wrench rows ``T_r`` (X, Y, Z, N) of a vehicle whose factors span
them (``T_r = M F^T``, true of derived factors and of ArduSub's on the BlueROV2 Heavy),
the wrench of axis commands ``c`` is ``M grad Psi(c)`` with the convex potential
``Psi(c) = sum_i k_i |m_i|^3 / 3``, ``m = F c``; the commands for a wrench ``tau``
minimise ``Psi(c) - (M^-1 tau) . c``, a strictly convex problem with one solution,
found by Newton's method with a line search. The wrench is homogeneous of degree 2
in ``c``, so ``c / rho`` delivers ``tau / rho^2``: the largest share of a wrench that fits
follows from its solution in closed form (the sway share that fits, by bisection). The
stabilising controllers of ArduSub's other modes are not modelled (MANUAL's mapping in
every mode, as :class:`SimArduSub` does).

The mixing, the Newton solve and the linear range's use are written once, as the compiled
kernels of :mod:`netpen.brain.ardusub_mix`, which the brain's ``"ardusub"`` allocation shares
(:meth:`ArduSubMixer.kernel_params` gives it this mixer's record): the wrench the brain believes
it commands is the one this class says ArduSub delivers.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from netpen.brain.ardusub_mix import (
    FRAME_GENERIC,
    FRAME_VECTORED,
    FRAME_VECTORED_6DOF,
    MixParams,
    mix_motor_commands,
    mix_solve_exact,
    mix_use,
)
from netpen.devices.ardusub import (
    ARDUSUB_FRAME_FACTORS,
    StickInput,
    axis_command_to_stick,
    stick_to_axis_command,
)
from netpen.vehicle_config import VehicleConfig

__all__ = [
    "AXIS_WRENCH_ROWS",
    "FV_COUPLING_K_DEFAULT",
    "ArduSubMixer",
    "StickSolution",
    "vehicle_authority_n",
]

AXIS_WRENCH_ROWS = (0, 1, 2, 5)
"""Rows of the 6-DOF wrench [X Y Z K M N] that the demand axes [X, Y, Z, N] drive."""

FV_COUPLING_K_DEFAULT = 1.0
"""ArduSub's ``MOT_FV_CPLNG_K`` default: the vectored frame's forward/vertical decoupling."""

# ArduSub factor columns (roll, pitch, yaw, throttle, forward, lateral) for the demand
# axes [X forward, Y starboard, Z down, N clockwise]; throttle is up-positive in
# ArduSub, so netpen's Z (down) is minus the throttle column.
_ARDUSUB_COLUMNS = ((4, 1.0), (5, 1.0), (3, -1.0), (2, 1.0))
_FIT_TOLERANCE = 0.05  # off-axis wrench / on-axis wrench above which a frame does not fit
_X, _Y, _Z = 0, 1, 2  # demand axis indices of forward, lateral and Z
_VERTICAL_AXES = (_Z,)  # ArduSub's roll/pitch/throttle group (roll and pitch are not demanded)
_HORIZONTAL_AXES = (0, 1, 3)  # its yaw/forward/lateral group
_SPAN_TOLERANCE = 1e-9  # |T_r - M F^T| / |T_r| above which the factors do not span the wrench rows
_SCALE_ROUND_OFF = 1e-9  # a limit exceeded by less than this share is the solve's round-off
_SWAY_SHARE_BISECTIONS = 14  # the sway share that fits, to 2^-14 (6e-5) of the sway demand


def vehicle_authority_n(vehicle) -> np.ndarray:
    """Thrust authority [X, Y, Z, N] of a netpen vehicle, the weaker direction per axis.

    A normaliser for :meth:`netpen.devices.ardusub.ArduSubClient.send_body_force`, from the
    brain's own allocator (:func:`netpen.brain.control.thrust_authority`) so the client and the
    brain agree on what "full authority" means. It lives here, not in the driver, because a
    driver does not import the brain.

    Parameters
    ----------
    vehicle : VehicleConfig
        The vehicle.

    Returns
    -------
    numpy.ndarray, shape (4,)
        Authority in surge, sway, heave (N) and yaw (N m), in {b}.
    """
    from netpen.brain.control import thrust_authority

    return np.array([thrust_authority(vehicle, dof) for dof in ("surge", "sway", "depth", "heading")])


def _thrust_curve(forward_n: float, reverse_n: float, command: np.ndarray) -> np.ndarray:
    # The world's thruster model (netpen.world.dynamics.thrust_from_spin), in steady state.
    return np.where(command >= 0.0, forward_n, reverse_n) * np.abs(command) * command


@dataclass(frozen=True)
class StickSolution:
    """MANUAL_CONTROL sticks for a wrench demand and what ArduSub delivers for them.

    Attributes
    ----------
    sticks : StickInput
        The sticks to send.
    axis_command : numpy.ndarray, shape (4,)
        The per-axis commands ArduSub's mixer gets from those sticks, {b} signs.
    delivered_n : numpy.ndarray, shape (4,)
        Steady [X, Y, Z, N] the mixer and the thrusters deliver for them, N and N m.
    share : numpy.ndarray, shape (4,)
        The share of each axis's demand [X, Y, Z, N] that fits ArduSub's linear range
        (1: all of it; :meth:`ArduSubMixer.solve` says what is given up first).
    """

    sticks: StickInput
    axis_command: np.ndarray
    delivered_n: np.ndarray
    share: np.ndarray


class ArduSubMixer:
    """ArduSub's MANUAL mixing through a vehicle's thrusters, forward and inverse.

    Parameters
    ----------
    vehicle : VehicleConfig
        The vehicle (thruster geometry in {b}, forward/reverse thrust, N).
    frame : str or None
        ``"auto"`` (default): ArduSub's factors when a frame fits the vehicle, else
        factors derived from the configuration matrix; ``"derived"``: always derive;
        an ArduSub frame name (``"vectored"``, ``"vectored_6dof"``): that frame's
        factors (ValueError if it does not fit the vehicle).
    fv_coupling_k : float
        ArduSub's ``MOT_FV_CPLNG_K`` for the ``vectored`` frame (other frames ignore it).

    Attributes
    ----------
    factors : numpy.ndarray, shape (n_thrusters, 4)
        Motor command per unit axis command, columns [X, Y, Z, N] in {b}.
    source : str
        ``"ardusub:<frame>"`` or ``"derived"``: where the factors came from.
    authority_positive_n, authority_negative_n : numpy.ndarray, shape (4,)
        |[X, Y, Z, N]| delivered on an axis at full command on that axis alone, toward +
        (forward, starboard, down, clockwise) and toward - (N, N, N, N m). Where that full
        stick also pushes another axis (forward/reverse asymmetry: the Argus Mini's sway and
        yaw surge by 14 %), a *pure* wrench on the axis gets less (:meth:`solve`).
    authority_n : numpy.ndarray, shape (4,)
        The weaker of the two per axis.
    """

    def __init__(
        self, vehicle: VehicleConfig, frame: str | None = "auto", fv_coupling_k: float = FV_COUPLING_K_DEFAULT
    ):
        thr = vehicle.thrusters
        self._T = np.asarray(thr.configuration_matrix, float)
        self._forward_n = float(thr.max_forward_n)
        self._reverse_n = float(thr.max_reverse_n)
        if not (np.isfinite(fv_coupling_k) and fv_coupling_k >= 0.0):
            raise ValueError(f"fv_coupling_k must be a non-negative number, got {fv_coupling_k!r}")
        self.fv_coupling_k = float(fv_coupling_k)
        n = thr.count
        chosen: tuple[np.ndarray, str] | None = None
        if frame in (None, "auto"):
            for name, table in ARDUSUB_FRAME_FACTORS.items():
                if table.shape[0] == n:
                    f = self._from_ardusub(table)
                    if self._fits(f):
                        chosen = (f, f"ardusub:{name}")
                        break
        elif frame != "derived":
            if frame not in ARDUSUB_FRAME_FACTORS:
                raise ValueError(f"frame must be 'auto', 'derived' or one of {sorted(ARDUSUB_FRAME_FACTORS)}")
            table = ARDUSUB_FRAME_FACTORS[frame]
            if table.shape[0] != n:
                raise ValueError(f"frame {frame!r} has {table.shape[0]} motors, the vehicle {n}")
            f = self._from_ardusub(table)
            if not self._fits(f):
                raise ValueError(f"ArduSub frame {frame!r} does not push this vehicle along its axes")
            chosen = (f, f"ardusub:{frame}")
        if chosen is None:
            chosen = (self._derived(), "derived")
        self.factors, self.source = chosen
        self.factors.flags.writeable = False
        self._frame = self.source.removeprefix("ardusub:")
        self.authority_positive_n = self._authority(1.0)
        self.authority_negative_n = self._authority(-1.0)
        self.authority_n = np.minimum(self.authority_positive_n, self.authority_negative_n)
        self._prepare_inverse()

    # -------------------------------------------------------------- construction

    @staticmethod
    def _from_ardusub(table: np.ndarray) -> np.ndarray:
        return np.column_stack([sign * table[:, col] for col, sign in _ARDUSUB_COLUMNS]).astype(float) + 0.0

    def _derived(self) -> np.ndarray:
        P = np.linalg.pinv(self._T)  # n x 6: minimum-norm thrust for a wrench
        cols = []
        for row in AXIS_WRENCH_ROWS:
            c = P[:, row].copy()
            peak = float(np.max(np.abs(c)))
            if peak < 1e-12:
                raise ValueError(f"the vehicle's thrusters cannot produce wrench row {row}")
            c[np.abs(c) < 1e-12 * peak] = 0.0  # pinv round-off: keep idle motors idle
            cols.append(c / peak)
        return np.column_stack(cols)

    def _wrench(self, motor_command: np.ndarray) -> np.ndarray:
        return self._T @ _thrust_curve(self._forward_n, self._reverse_n, motor_command)

    def _fits(self, factors: np.ndarray) -> bool:
        for j, row in enumerate(AXIS_WRENCH_ROWS):
            for sign in (1.0, -1.0):
                w = sign * self._wrench(sign * factors[:, j])
                on = w[row]
                off = np.delete(w[list(AXIS_WRENCH_ROWS)], j)
                if not on > 0.0 or np.max(np.abs(off)) > _FIT_TOLERANCE * on:
                    return False
        return True

    def _authority(self, sign: float) -> np.ndarray:
        return np.array(
            [
                abs(float(self._wrench(sign * self.factors[:, j])[row]))
                for j, row in enumerate(AXIS_WRENCH_ROWS)
            ]
        )

    def _prepare_inverse(self) -> None:
        """The factorisation T_r = M F^T the solve rests on, and the axis groups it may scale apart."""
        T_r = self._T[list(AXIS_WRENCH_ROWS)]
        F = np.asarray(self.factors)
        M = T_r @ np.linalg.pinv(F.T)
        residual = float(np.max(np.abs(M @ F.T - T_r)))
        self._spans = np.linalg.matrix_rank(F) == 4 and residual <= _SPAN_TOLERANCE * float(
            np.max(np.abs(T_r))
        )
        self._M, self._M_inv = M, (np.linalg.inv(M) if self._spans else None)
        # ArduSub's vertical and horizontal motors distinct and the wrench rows uncoupled between
        # them: Z can be served first and the horizontal wrench scaled on its own.
        v, h = list(_VERTICAL_AXES), list(_HORIZONTAL_AXES)
        shared = np.any(F[:, v] != 0.0, axis=1) & np.any(F[:, h] != 0.0, axis=1)
        uncoupled = (
            not np.any(shared)
            and np.allclose(M[np.ix_(v, h)], 0.0, atol=1e-12)
            and np.allclose(M[np.ix_(h, v)], 0.0, atol=1e-12)
        )
        self._groups = (v, h) if uncoupled else (sorted(v + h),)
        frames = {"vectored": FRAME_VECTORED, "vectored_6dof": FRAME_VECTORED_6DOF}
        # writeable C-ordered copies: the kernels' record has one numba type whatever built it
        self._kernel = MixParams(
            0, frames.get(self._frame, FRAME_GENERIC), np.array(F, dtype=float, order="C"),
            np.array(T_r, dtype=float, order="C"), np.array(M, dtype=float, order="C"),
            np.array(self._M_inv if self._spans else np.eye(4), dtype=float, order="C"),
            self._forward_n, self._reverse_n, self.authority_positive_n.copy(),
            self.authority_negative_n.copy(), self.authority_n.copy(), self.fv_coupling_k,
            bool(len(self._groups) == 2), 1.0, 1.0,
        )  # fmt: skip

    def kernel_params(self, js_gain: float = 1.0, js_throttle_gain: float = 1.0) -> MixParams:
        """This mixer as the compiled kernels' record, for the brain's ``"ardusub"`` allocation.

        Parameters
        ----------
        js_gain : float
            ``JS_GAIN``, (0, 1].
        js_throttle_gain : float
            ``JS_THR_GAIN``, (0, 1].

        Returns
        -------
        MixParams
            ``mode`` 1, the factors, the inverse's factorisation and the gains.

        Raises
        ------
        ValueError
            When the factors do not span the vehicle's wrench rows (:attr:`invertible`) or a gain
            is outside (0, 1].
        """
        if not self._spans:
            raise ValueError(f"{self.source} factors do not span this vehicle's [X, Y, Z, N] rows")
        for name, g in (("js_gain", js_gain), ("js_throttle_gain", js_throttle_gain)):
            if not 0.0 < g <= 1.0:
                raise ValueError(f"{name} must be in (0, 1], got {g!r}")
        return self._kernel._replace(mode=1, js_gain=float(js_gain), js_throttle_gain=float(js_throttle_gain))

    # -------------------------------------------------------------------- mixing

    def motor_commands(self, axis_command: np.ndarray) -> np.ndarray:
        """ArduSub's motor outputs for per-axis commands, with its frame's saturation handling.

        Parameters
        ----------
        axis_command : array_like, shape (4,)
            [forward (X), lateral (Y), Z (down: minus ArduSub's throttle), yaw (N)] as MANUAL
            mode hands them to the mixer (:func:`netpen.devices.ardusub.stick_to_axis_command`);
            non-finite entries count as 0, the rest are clipped to [-1, 1].

        Returns
        -------
        numpy.ndarray, shape (n_thrusters,)
            Normalised motor commands in [-1, 1] (PWM 1500 + 400 command).
        """
        c = np.ascontiguousarray(np.asarray(axis_command, float).reshape(4))
        out = np.empty(self.factors.shape[0])
        mix_motor_commands(self._kernel, c, out)  # the one definition, shared with the brain
        return out

    def thruster_commands(self, demand_fraction: np.ndarray) -> np.ndarray:
        """Motor commands for :meth:`SimArduSub.current_demand` (signed squares of the axis commands).

        Parameters
        ----------
        demand_fraction : array_like, shape (4,)
            [X forward, Y starboard, Z down, N clockwise] in {b}, each the signed square of
            the axis command (what :meth:`SimArduSub.current_demand` returns with its quadratic
            thrust curve: the force fraction a demand on that axis alone delivers); non-finite
            entries count as 0, the rest are clipped to [-1, 1].

        Returns
        -------
        numpy.ndarray, shape (n_thrusters,)
            Commands in [-1, 1] for :meth:`netpen.world.world.World.command`.
        """
        phi = np.asarray(demand_fraction, float).reshape(4)
        phi = np.clip(np.where(np.isfinite(phi), phi, 0.0), -1.0, 1.0)
        # Undo the quadratic thrust curve: ArduSub mixes the (PWM-like) command, not thrust.
        return self.motor_commands(np.sign(phi) * np.sqrt(np.abs(phi)))

    def delivered_wrench(self, motor_command: np.ndarray) -> np.ndarray:
        """Steady-state wrench of motor commands (for checks).

        Parameters
        ----------
        motor_command : numpy.ndarray, shape (n_thrusters,)
            Normalised motor commands in [-1, 1].

        Returns
        -------
        numpy.ndarray, shape (6,)
            [X, Y, Z, K, M, N] in {b}, N and N m (quadratic thrust curve, forward/reverse limits).
        """
        return self._wrench(np.asarray(motor_command, float))

    def wrench(self, axis_command: np.ndarray) -> np.ndarray:
        """Steady [X, Y, Z, N] that per-axis commands deliver through ArduSub's mixer and the thrusters.

        Parameters
        ----------
        axis_command : array_like, shape (4,)
            As for :meth:`motor_commands`.

        Returns
        -------
        numpy.ndarray, shape (4,)
            N, N, N, N m in {b}.
        """
        return self._wrench(self.motor_commands(axis_command))[list(AXIS_WRENCH_ROWS)]

    # ------------------------------------------------------------------- inverse

    @property
    def invertible(self) -> bool:
        """Whether :meth:`solve` applies: the factors span the wrench rows (``T_r = M F^T``)."""
        return bool(self._spans)

    def _solve_exact(self, tau: np.ndarray, guess: np.ndarray | None = None) -> np.ndarray:
        """Axis commands whose unsaturated mix delivers ``tau`` (any size: no limits here),
        starting from ``guess`` (the commands of a nearby wrench) when given."""
        out = np.empty(4)
        start = np.zeros(4) if guess is None else np.ascontiguousarray(guess, dtype=float)
        mix_solve_exact(self._kernel, np.ascontiguousarray(tau, dtype=float), start, out)
        return out

    def _use(self, c: np.ndarray, axes: list[int], gains: np.ndarray) -> float:
        """How much of its limits a group's commands use (1: one limit reached; above 1: beyond)."""
        mask = tuple(j in axes for j in range(4))
        return float(mix_use(self._kernel, np.ascontiguousarray(c, dtype=float), mask,
                             np.ascontiguousarray(gains, dtype=float)))  # fmt: skip

    def _scale_into(self, c: np.ndarray, axes: list[int], gains: np.ndarray, share: np.ndarray) -> None:
        """Scale a group's commands into its limits, direction kept (the wrench by 1 / rho^2)."""
        rho = self._use(c, axes, gains)
        if rho > 1.0:
            c[axes] = c[axes] / rho if np.isfinite(rho) else 0.0
            # a demand of exactly the authority is whole, whatever the solve's last bit says
            if rho > 1.0 + _SCALE_ROUND_OFF:
                share[axes] = share[axes] / rho**2

    def solve(self, tau_n, max_axis_command=(1.0, 1.0, 1.0, 1.0)) -> tuple[np.ndarray, np.ndarray]:
        """Per-axis commands that deliver a wrench through ArduSub's mixer, inside its linear range.

        Limits: no motor beyond full command (so no frame's saturation handling acts), no axis
        beyond ``max_axis_command`` (the joystick gains), and on the ``vectored`` frame a forward
        command within its forward/vertical decoupling limit. What does not fit is given up by
        priority, as the brain's surge priority does (netpen.brain.allocation): Z is served
        first; then the surge force and the yaw moment, together (their shares equal,
        direction kept); then the largest share of the sway force that still fits (facing the
        net, sway is the along-net motion, the axis a shortfall costs least).

        Parameters
        ----------
        tau_n : array_like, shape (4,)
            Demanded [X, Y, Z, N] in {b}, N and N m; non-finite entries count as 0.
        max_axis_command : array_like, shape (4,)
            Largest |command| per axis, in (0, 1] (``JS_GAIN``, times ``JS_THR_GAIN`` for Z).

        Returns
        -------
        axis_command : numpy.ndarray, shape (4,)
            [X, Y, Z, N] mixer inputs in {b} signs.
        share : numpy.ndarray, shape (4,)
            The share of each axis's demand they deliver, [X, Y, Z, N] (1: all of it).

        Raises
        ------
        ValueError
            When the vehicle's factors do not span its wrench rows (:attr:`invertible`).
        """
        if not self._spans:
            raise ValueError(
                f"{self.source} factors do not span this vehicle's [X, Y, Z, N] rows: no exact inverse"
            )
        tau = np.asarray(tau_n, float).reshape(4)
        tau = np.where(np.isfinite(tau), tau, 0.0)
        gains = np.asarray(max_axis_command, float).reshape(4)
        share = np.ones(4)
        c = self._solve_exact(tau)
        if len(self._groups) == 1:  # one group: one share, direction kept
            self._scale_into(c, self._groups[0], gains, share)
            return c, share
        vertical, horizontal = self._groups  # separable: each group's commands alone make its wrench
        self._scale_into(c, vertical, gains, share)
        if self._use(c, horizontal, gains) <= 1.0 + _SCALE_ROUND_OFF:
            self._scale_into(c, horizontal, gains, share)  # the last bit of round-off, if any
            return c, share
        without = tau.copy()
        without[_Y] = 0.0
        c_lo = self._solve_exact(without, c)
        if tau[_Y] == 0.0 or self._use(np.r_[c_lo[:2], c[_Z], c_lo[3]], horizontal, gains) >= 1.0:
            c[horizontal] = c_lo[horizontal]
            share[_Y] = 0.0
            self._scale_into(c, horizontal, gains, share)  # surge and yaw together, direction kept
            return c, share
        lo, hi = 0.0, 1.0  # the sway share: c_lo fits at lo, nothing fits at hi
        for _ in range(_SWAY_SHARE_BISECTIONS):
            mid = 0.5 * (lo + hi)
            trial = without.copy()
            trial[_Y] = mid * tau[_Y]
            c_mid = self._solve_exact(trial, c_lo)
            if self._use(np.r_[c_mid[:2], c[_Z], c_mid[3]], horizontal, gains) <= 1.0:
                lo, c_lo = mid, c_mid
            else:
                hi = mid
        c[horizontal] = c_lo[horizontal]
        share[_Y] = lo
        return c, share

    def sticks_for(self, tau_n, js_gain: float = 0.5, js_throttle_gain: float = 1.0) -> StickSolution:
        """MANUAL_CONTROL sticks that make ArduSub deliver a wrench, and what they deliver.

        Parameters
        ----------
        tau_n : array_like, shape (4,)
            Demanded [X, Y, Z, N] in {b}, N and N m.
        js_gain : float
            The vehicle's ``JS_GAIN`` (0, 1].
        js_throttle_gain : float
            The vehicle's ``JS_THR_GAIN`` (0, 1].

        Returns
        -------
        StickSolution
            The sticks, ArduSub's axis commands for them, the steady wrench they deliver
            (through :meth:`wrench`, after the sticks' integer rounding) and the shares of
            the demand that fit.
        """
        gains = np.array([js_gain, js_gain, js_gain * js_throttle_gain, js_gain])
        c, share = self.solve(tau_n, gains)
        sticks = axis_command_to_stick(c, js_gain, js_throttle_gain)
        sent = stick_to_axis_command(sticks.x, sticks.y, sticks.z, sticks.r, js_gain, js_throttle_gain)
        return StickSolution(sticks, sent, self.wrench(sent), share)
