"""What guidance hands to control, and time-signal references for control tests.

References carry the desired heading, depth and surge/sway velocities and,
where they are known analytically, their derivatives (feedforward). Net
following leaves the derivatives at zero: its references come from plane fits
that change in steps at every ping.

The compiled glue of a tick (:mod:`netpen.brain.tick`) passes references as one float
array whose every slot has a name (``refs[REF_U_D]`` is u_d), the fields of
:class:`References` in order; :meth:`References.write` and :meth:`References.read`
convert.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from netpen._jit import njit


@dataclass(frozen=True)
class References:
    """What guidance hands to control for one tick.

    Attributes
    ----------
    psi_d_rad : float
        Desired heading, rad, NED.
    u_d_mps, v_d_mps : float
        Desired surge and sway velocity, m/s, body frame (through the water when
        ``relative_velocity``).
    depth_d_m : float
        Desired depth, m (NED, down positive).
    y_e_m : float
        Path-frame crosstrack the references were made from, m (NaN: none).
    psi_rate_d_radps : float
        Desired yaw rate, rad/s (feedforward).
    psi_accel_d_radps2 : float
        Desired yaw acceleration, rad/s^2.
    depth_rate_d_mps : float
        Desired depth rate, m/s.
    u_dot_d_mps2, v_dot_d_mps2 : float
        Desired surge and sway accelerations, m/s^2.
    relative_velocity : bool
        u_d, v_d are relative to the water (7.10).
    """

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

    def write(self, refs) -> None:
        """Write these references into a references array (the ``REF_*`` slots).

        Parameters
        ----------
        refs : numpy.ndarray, shape (REF_SIZE,)
            The array, written in place (``REF_RELATIVE`` is 1.0 for relative velocities).
        """
        refs[:] = (
            self.psi_d_rad, self.u_d_mps, self.v_d_mps, self.depth_d_m, self.y_e_m, self.psi_rate_d_radps,
            self.psi_accel_d_radps2, self.depth_rate_d_mps, self.u_dot_d_mps2, self.v_dot_d_mps2,
            1.0 if self.relative_velocity else 0.0,
        )  # fmt: skip

    @staticmethod
    def read(refs) -> References:
        """The references of a references array (the ``REF_*`` slots).

        Parameters
        ----------
        refs : numpy.ndarray, shape (REF_SIZE,)
            The array.

        Returns
        -------
        References
            The same references as a record.
        """
        values = [float(v) for v in refs[:REF_RELATIVE]]
        return References(*values, relative_velocity=bool(refs[REF_RELATIVE] > 0.5))


# -- the same fields as one float array, a name for every slot (the compiled glue's form) ------
(
    REF_PSI_D, REF_U_D, REF_V_D, REF_DEPTH_D, REF_Y_E, REF_PSI_RATE_D, REF_PSI_ACCEL_D, REF_DEPTH_RATE_D,
    REF_U_DOT_D, REF_V_DOT_D, REF_RELATIVE,
) = range(11)  # fmt: skip
REF_SIZE = 11


@njit
def hold_references(refs, psi_d_rad: float, u_d_mps: float, depth_d_m: float) -> None:
    """Write references that hold heading and depth with surge ``u_d_mps`` and no sway (no
    feedforward, velocities over ground, no crosstrack); compiled.

    Parameters
    ----------
    refs : numpy.ndarray, shape (REF_SIZE,)
        The references array, written in place.
    psi_d_rad : float
        Heading, rad, NED.
    u_d_mps : float
        Surge reference, m/s, body frame.
    depth_d_m : float
        Depth, m (NED, down positive).
    """
    for i in range(REF_SIZE):
        refs[i] = 0.0
    refs[REF_PSI_D], refs[REF_U_D], refs[REF_DEPTH_D], refs[REF_Y_E] = psi_d_rad, u_d_mps, depth_d_m, math.nan


SignalKind = Literal["hold", "step", "sine", "pulse"]
SIGNAL_KINDS = ("hold", "step", "sine", "pulse")
HOLD, STEP, SINE, PULSE = range(4)
# a signal as a float row (Signal.row): its kind's code, offset, amplitude, t0 (s), omega (rad/s), period (s)
SIG_KIND, SIG_OFFSET, SIG_AMPLITUDE, SIG_T0, SIG_OMEGA, SIG_PERIOD = range(6)
# the rows of a schedule (ReferenceSchedule.record)
SCHEDULE_HEADING, SCHEDULE_DEPTH, SCHEDULE_SURGE, SCHEDULE_SWAY = range(4)


@njit
def signal_value(sig, t_s) -> tuple[float, float, float]:
    """A signal (:class:`Signal`) and its first two time derivatives at ``t_s``.

    Parameters
    ----------
    sig : numpy.ndarray, shape (6,)
        The signal's row (the ``SIG_*`` slots).
    t_s : float
        Time, s.

    Returns
    -------
    r, r_dot, r_ddot : float
        Value (in the DOF's unit), its rate (per s) and acceleration (per s^2); the
        derivatives are zero except for the sine.
    """
    kind, offset, a = sig[SIG_KIND], sig[SIG_OFFSET], sig[SIG_AMPLITUDE]
    if t_s < sig[SIG_T0] or kind == HOLD:
        return offset, 0.0, 0.0
    tau = t_s - sig[SIG_T0]
    if kind == STEP:
        return offset + a, 0.0, 0.0
    if kind == SINE:  # (10.1)
        w = sig[SIG_OMEGA]
        return offset + a * math.sin(w * tau), a * w * math.cos(w * tau), -a * w * w * math.sin(w * tau)
    on = (tau % sig[SIG_PERIOD]) < 0.5 * sig[SIG_PERIOD]  # a pulse train (Fig. 10.19)
    return offset + (a if on else 0.0), 0.0, 0.0


@njit
def schedule_references(schedule, t_s, refs) -> None:
    """Reference tracking's references at ``t_s``, the analytic derivatives fed forward.

    Parameters
    ----------
    schedule : numpy.ndarray, shape (4, 6)
        The signals of heading (rad), depth (m), surge and sway (m/s), as rows (the
        ``SCHEDULE_*`` rows of :attr:`ReferenceSchedule.record`).
    t_s : float
        Time, s.
    refs : numpy.ndarray, shape (REF_SIZE,)
        Written: the references (over ground, no crosstrack).
    """
    psi, psi_dot, psi_dd = signal_value(schedule[SCHEDULE_HEADING], t_s)
    z, z_dot, _ = signal_value(schedule[SCHEDULE_DEPTH], t_s)
    u, u_dot, _ = signal_value(schedule[SCHEDULE_SURGE], t_s)
    v, v_dot, _ = signal_value(schedule[SCHEDULE_SWAY], t_s)
    refs[REF_PSI_D], refs[REF_U_D], refs[REF_V_D], refs[REF_DEPTH_D], refs[REF_Y_E] = psi, u, v, z, math.nan
    refs[REF_PSI_RATE_D], refs[REF_PSI_ACCEL_D], refs[REF_DEPTH_RATE_D] = psi_dot, psi_dd, z_dot
    refs[REF_U_DOT_D], refs[REF_V_DOT_D], refs[REF_RELATIVE] = u_dot, v_dot, 0.0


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

    @property
    def row(self) -> np.ndarray:
        """The signal as :func:`signal_value` reads it (the ``SIG_*`` slots)."""
        return np.array([
            SIGNAL_KINDS.index(self.kind), self.offset, self.amplitude, self.t0_s, self.omega_radps,
            self.period_s,
        ], dtype=float)  # fmt: skip

    def value(self, t: float) -> tuple[float, float, float]:
        """The signal and its first two time derivatives at ``t`` (:func:`signal_value`).

        Parameters
        ----------
        t : float
            Time, s.

        Returns
        -------
        r, r_dot, r_ddot : float
            Value (in the DOF's unit), its rate (per s) and acceleration (per s^2); the
            derivatives are zero except for the sine.
        """
        r, r_dot, r_ddot = signal_value(self.row, float(t))
        return float(r), float(r_dot), float(r_ddot)


@dataclass(frozen=True)
class ReferenceSchedule:
    """Independent references per DOF (control experiments, 10.3).

    Attributes
    ----------
    heading : Signal
        psi_d(t), rad, NED.
    depth : Signal
        z_d(t), m (down positive).
    surge, sway : Signal
        u_d(t), v_d(t), m/s, body frame.
    """

    heading: Signal
    depth: Signal
    surge: Signal
    sway: Signal

    @property
    def record(self) -> np.ndarray:
        """The schedule as :func:`schedule_references` reads it: heading, depth, surge and sway rows."""
        return np.stack([s.row for s in (self.heading, self.depth, self.surge, self.sway)])

    def at(self, t: float) -> References:
        """The references at time ``t``, with the analytic derivatives as feedforward
        (:func:`schedule_references`).

        Parameters
        ----------
        t : float
            Time, s.

        Returns
        -------
        References
            Heading, depth, surge and sway references and their rates.
        """
        refs = np.empty(REF_SIZE)
        schedule_references(self.record, float(t), refs)
        return References.read(refs)
