"""What an operator may tell the brain while it runs, checked before it is applied.

An :class:`OperatorCommand` comes from the console (or a script) and is applied by
:meth:`netpen.brain.brain.Brain.command` at the next tick. The brain's operator
*mode* decides who drives:

``auto``
    the task's autonomy (net following, the inspection mission, ...).
``hold``
    station keeping: no along-net motion, the bow on the net normal (or the heading it
    had), the depth it had. Entered by ``hold``, by ``stop``, and whenever manual
    input is released.
``manual``
    the operator's sticks as fractions of the brain's own vehicle's authority per axis
    ([X, Y, Z, N], :meth:`~netpen.brain.actuation.ControlStage.authority_n`), allocated
    by the brain. Input older than :data:`MANUAL_TIMEOUT_S`, or all sticks at zero,
    is a release: **hold**, never autonomy (resuming autonomy takes ``resume``).
``abort``
    to the surface (the depth reference ramps up at :data:`ASCENT_RATE_MPS`, no horizontal
    motion, the heading it had); the task is done at
    :data:`SURFACE_DEPTH_M`. Latched: only a new run leaves it.

Parameter changes (``set_distance``, ``set_speed``, ``set_depth``, ``set_direction``)
change the guidance at the next tick without resetting it (a direction change clears
the LOS integral, whose sign it flips). They are checked before they reach the brain
(:func:`netpen.operator_input.validate`, outside the brain, which never reads the
scenario): against the schema, and against the farm and the vehicle
(:mod:`netpen.operator_limits`: a depth inside the net, d_d at least the safety floor and
within the DVL's reach, U_d within the thrust), so a bad value gets one line naming the
field and the limit.
During an inspection the mission owns the depth and the direction: those two are
refused with a message saying so.
"""

from __future__ import annotations

from dataclasses import dataclass

MODES = ("auto", "hold", "manual", "abort")
MANUAL_TIMEOUT_S = 0.5  # manual input older than this is a release (the console sends at 10 Hz)
SURFACE_DEPTH_M = 0.5  # an operator abort is over this close to the surface
ASCENT_RATE_MPS = 0.2  # an abort's depth ramp: a diver's ascent rate, well within the heave authority
BRAIN_COMMANDS = (
    "hold",
    "stop",  # = hold (stop net following or the mission where it is)
    "resume",  # back to the task's autonomy ("start")
    "abort",
    "manual",  # value: (surge, sway, heave, yaw) fractions in [-1, 1]
    "set_distance",  # d_d, m
    "set_speed",  # U_d, m/s
    "set_depth",  # z_d, m
    "set_direction",  # "starboard" | "port"
)
VEHICLE_COMMANDS = ("arm", "disarm")  # the live runner's, to the autopilot
COMMANDS = BRAIN_COMMANDS + VEHICLE_COMMANDS
SETTINGS = {  # command -> the scenario field it changes
    "set_distance": "guidance.distance_m",
    "set_speed": "guidance.speed_mps",
    "set_depth": "guidance.depth_m",
    "set_direction": "guidance.direction",
}
MISSION_OWNS = ("set_depth", "set_direction")  # refused during an inspection


@dataclass(frozen=True)
class OperatorCommand:
    """One operator command.

    Attributes
    ----------
    kind : str
        One of :data:`COMMANDS`.
    value : float or str or tuple of float or None
        The new setting (m, m/s, "starboard"/"port"), the manual sticks (surge, sway, heave,
        yaw as fractions in [-1, 1]; heave positive down), or None.
    source : str
        Who sent it (e.g. ``console 127.0.0.1``), for the log.
    """

    kind: str
    value: float | str | tuple[float, ...] | None = None
    source: str = "operator"

    def describe(self) -> str:
        """The command as one line for the log, e.g. ``set_distance 2.5``.

        Returns
        -------
        str
            Kind and value.
        """
        if self.value is None:
            return self.kind
        if isinstance(self.value, tuple):
            return f"{self.kind} " + " ".join(f"{v:+.2f}" for v in self.value)
        return f"{self.kind} {self.value:g}" if isinstance(self.value, float) else f"{self.kind} {self.value}"


__all__ = [
    "BRAIN_COMMANDS",
    "COMMANDS",
    "ASCENT_RATE_MPS",
    "MANUAL_TIMEOUT_S",
    "MODES",
    "MISSION_OWNS",
    "OperatorCommand",
    "SETTINGS",
    "SURFACE_DEPTH_M",
    "VEHICLE_COMMANDS",
]
