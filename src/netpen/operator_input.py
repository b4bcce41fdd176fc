"""An operator's command as received (JSON from the console), checked against the running
scenario before it reaches the brain (:mod:`netpen.brain.operator` says what each does).

The brain never reads the scenario, so the schema's ranges are applied here: a setting is
tried on a copy of the scenario's guidance table (:class:`~netpen.scenario.GuidanceSpec`) and a
bad value gets the schema's one-line message naming the field, e.g.
``guidance.distance_m: Input should be greater than 0 (got -1.0)``.
"""

from __future__ import annotations

import math

from pydantic import ValidationError

from netpen.brain.operator import COMMANDS, MISSION_OWNS, SETTINGS, OperatorCommand
from netpen.operator_limits import (
    LimitError,
    OperatorLimits,
    check_setting,
    operator_limits,
    standoff_slant_range_m,
)
from netpen.schema_errors import format_error


class OperatorCommandError(ValueError):
    """A command the brain will not take; the message is one line naming the field."""


def validate(
    kind: str, value, scenario, source: str = "operator", limits: OperatorLimits | None = None
) -> OperatorCommand:
    """Check a command against the scenario's schema and the run's limits; its canonical form.

    Beyond the schema, a depth, distance or speed must lie in the band the net and the
    vehicle allow (:mod:`netpen.operator_limits`).

    Parameters
    ----------
    kind : str
        The command (:data:`COMMANDS`).
    value : object
        Its value as received (a number or string for settings, four numbers for
        ``manual``, nothing otherwise).
    scenario : Scenario
        The running scenario: the schema's ranges and its task.
    source : str
        Who sent it, for the log.
    limits : OperatorLimits or None
        The run's bands (:func:`~netpen.operator_limits.operator_limits`); None: worked out
        from ``scenario`` when a setting needs them.

    Returns
    -------
    OperatorCommand
        The command with its value converted (float, str or a tuple of 4 floats).

    Raises
    ------
    OperatorCommandError
        Unknown command, a missing or bad value (the schema's message naming the field), a
        setting outside the run's limits, or a setting the inspection mission owns.
    """
    if not isinstance(kind, str) or kind not in COMMANDS:
        raise OperatorCommandError(f"unknown command {_show(kind)}; known: {', '.join(COMMANDS)}")
    if kind == "manual":
        try:
            if not isinstance(value, list | tuple) or any(isinstance(v, bool | str) for v in value):
                raise TypeError
            sticks = tuple(float(v) for v in value)
        except (TypeError, ValueError, OverflowError):
            raise OperatorCommandError("manual: needs four numbers (surge, sway, heave, yaw)") from None
        if len(sticks) != 4 or not all(math.isfinite(v) and -1.0 <= v <= 1.0 for v in sticks):
            raise OperatorCommandError(f"manual: needs four numbers in [-1, 1], got {_show(value)}")
        return OperatorCommand(kind, sticks, source)
    if kind not in SETTINGS:
        if value is not None:
            raise OperatorCommandError(f"{kind}: takes no value (got {_show(value)})")
        return OperatorCommand(kind, None, source)
    field = SETTINGS[kind]
    if kind in MISSION_OWNS and scenario.task == "inspection":
        raise OperatorCommandError(f"{field}: the inspection mission sets it; hold and change the plan")
    if value is None:
        raise OperatorCommandError(f"{field}: needs a value")
    if kind != "set_direction":
        if isinstance(value, str):
            try:
                value = float(value)
            except ValueError:
                raise OperatorCommandError(f"{field}: must be a number (got {_show(value)})") from None
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise OperatorCommandError(f"{field}: must be a number (got {_show(value)})")
        try:
            value = float(value)
        except OverflowError:
            raise OperatorCommandError(f"{field}: must be finite (got {_show(value)})") from None
        if not math.isfinite(value):
            raise OperatorCommandError(f"{field}: must be finite (got {_show(value)})")
    name = field.split(".")[1]
    # the guidance table alone (no recursion when a scenario checks its own schedule), validated
    # by its own schema class: the schema imports this module, so this module does not import it
    guidance_spec = type(scenario.guidance)
    try:
        guidance = guidance_spec.model_validate({**scenario.guidance.model_dump(), name: value})
    except ValidationError as err:
        raise OperatorCommandError(
            format_error(err.errors()[0], "").removeprefix(": ").replace(name, field, 1)
        ) from None
    changed = scenario.model_copy(update={"guidance": guidance})
    if kind == "set_distance":
        _check_distance(changed)
    if kind in ("set_depth", "set_distance", "set_speed"):
        try:
            check_setting(kind, float(getattr(guidance, name)), limits or operator_limits(scenario))
        except LimitError as err:
            raise OperatorCommandError(str(err)) from None
    return OperatorCommand(kind, getattr(guidance, name), source)


def _show(value, max_chars: int = 40) -> str:
    """A received value for a message: its repr, cut short (a message never echoes a huge payload)."""
    try:
        text = repr(value)
    except ValueError:  # an int too long for str()
        return "a huge number"
    return text if len(text) <= max_chars else text[: max_chars - 3] + "..."


def _check_distance(s) -> None:
    """A following distance the DVL can see and the mission's safety limit allows."""
    d = s.guidance.distance_m
    slant = standoff_slant_range_m(s)
    if slant > s.dvl.max_range_m:
        raise OperatorCommandError(
            f"guidance.distance_m: {d:g} m needs a {slant:.{'2f' if slant < 1e6 else '3g'}} m slant range, "
            "beyond dvl.max_range_m "
            f"= {s.dvl.max_range_m:g} m"
        )
    if s.task == "inspection" and d <= s.mission.min_distance_m:
        raise OperatorCommandError(
            f"guidance.distance_m: {d:g} m is not beyond mission.min_distance_m = "
            f"{s.mission.min_distance_m:g} m"
        )


__all__ = ["OperatorCommandError", "validate"]
