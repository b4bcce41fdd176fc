"""What each metric of ``metrics.json`` means: its label, unit, format and the limit it is judged by.

Defined once here; the command-line summary, ``report.html`` and ``docs/outputs.md``
read this table, so a metric's name, unit and limit appear the same everywhere.
A limit is a function of the scenario (e.g. the collision distance) returning
``(comparison, value)``, with comparison ``">="`` or ``"<="``; ``None`` means the metric
is reported, not judged.

The table sits beside the schema, not in the simulator, because the schema's documentation
(:mod:`netpen.scenario_reference`) renders it as well: it imports nothing from netpen.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

# the share of the net an inspection must see, and of the time thrusters may saturate,
# before the verdict warns (netpen's choices, shown next to the numbers)
COVERAGE_TARGET = 0.95
SATURATION_WARNING = 0.5
FOLLOWING_TARGET = 0.9  # net following that has the net less of the scored time than this lost it

Limit = Callable[[object], tuple[str, float] | None]


@dataclass(frozen=True)
class MetricInfo:
    """What one metric of metrics.json means.

    Parameters
    ----------
    key : str
        Key in metrics.json.
    label : str
        Readable name.
    unit : str
        Unit of the value ("" for none).
    fmt : str
        Format string for the value alone (``"{:.3f}"``).
    means : str
        What the metric measures, in words.
    scope : str
        "after settle_s" or "whole run": the part of the run it is scored over.
    limit : callable, optional
        Function of the scenario returning ``(comparison, value)`` with comparison ">=" or "<=",
        or None; None (the default) means reported, not judged.
    """

    key: str
    label: str
    unit: str
    fmt: str
    means: str
    scope: str = "after settle_s"
    limit: Limit | None = None


def _collision(s) -> tuple[str, float]:
    return (">=", s.metrics.collision_distance_m)


def _standoff(s) -> tuple[str, float] | None:
    return (">=", s.mission.min_distance_m) if s.task == "inspection" else None


METRICS: tuple[MetricInfo, ...] = (
    MetricInfo("crosstrack_true_max_abs_m", "Max |crosstrack error| (true)", "m", "{:.3f}",
               "largest |d* - d_d|: how far the vehicle strayed from the desired distance"),
    MetricInfo("crosstrack_true_rms_m", "RMS crosstrack error (true)", "m", "{:.3f}", "RMS of d* - d_d"),
    MetricInfo("crosstrack_est_max_abs_m", "Max |crosstrack error| (brain's estimate)", "m", "{:.3f}",
               "largest |d_est - d_d| as the brain saw it"),
    MetricInfo("distance_error_max_abs_m", "Max distance-estimate error", "m", "{:.3f}",
               "largest |d_est - d*|: the net estimate against the truth"),
    MetricInfo("distance_error_rms_m", "RMS distance-estimate error", "m", "{:.3f}", "RMS of d_est - d*"),
    MetricInfo("raw_fit_distance_error_rms_m", "RMS distance error of the raw plane fit", "m", "{:.3f}",
               "the thesis's single-ping fit against the truth, on the same run"),
    MetricInfo("heading_error_commanded_rms_deg", "RMS heading error vs commanded (psi - psi_d)", "deg",
               "{:.2f}", "heading against the brain's heading reference: the tracking error, without "
               "the commanded bow offset"),
    MetricInfo("heading_offset_commanded_deg", "Commanded bow offset from the net normal", "deg", "{:.1f}",
               "mean |psi_d - psi_n_est|: the heading turned on purpose from the net normal toward the "
               "travel direction (guidance.look_ahead_yaw_deg)"),
    MetricInfo("heading_error_rms_deg", "RMS heading error vs the true normal (psi - psi*)", "deg", "{:.2f}",
               "heading against the true net normal; includes the commanded bow offset"),
    MetricInfo("speed_error_rms_mps", "RMS speed error", "m/s", "{:.3f}", "RMS of |(u, v)| - U_d"),
    MetricInfo("min_clearance_m", "Closest approach to any surface", "m", "{:.2f}",
               "smallest distance to any wall, floor, cone or mesh; negative: passed through",
               "whole run", _collision),
    MetricInfo("closest_surface", "Surface of the closest approach", "", "{}",
               "which surface the closest approach was to", "whole run"),
    MetricInfo("min_true_distance_m", "Closest approach to the followed net", "m", "{:.2f}",
               "smallest d* (the net being followed)", "whole run", _standoff),
    MetricInfo("collided", "Collided", "", "{}",
               "true when the clearance fell below metrics.collision_distance_m", "whole run"),
    MetricInfo("safety_active_fraction", "Safety floor active", "", "{:.1%}",
               "share of the logged ticks where the safety floor changed the commanded force or "
               "required an away push (safety_active)", "whole run"),
    MetricInfo("current_beyond_s", "Current beyond the vehicle from", "s", "{:.1f}",
               "first time the brain's estimated current onto the net was beyond what its whole away "
               "thrust holds (safety_onto_net_mps > safety_limit_mps), or the vehicle had been pinned "
               "inside the floor's barrier at full thrust for the floor's beyond_s (safety_pinned_s); "
               "NaN: never", "whole run"),
    MetricInfo("left_net_s", "Left the net at", "s", "{:.1f}",
               "first tick of a leaving phase (abort: the escape to the surface); NaN: never",
               "whole run"),
    MetricInfo("along_net_distance_m", "Distance travelled along the net", "m", "{:.1f}",
               "track projected on the net tangent in the travel direction"),
    MetricInfo("laps", "Laps round the cage", "", "{:.2f}", "full turns about the centre"),
    MetricInfo("mean_abs_thrust_n", "Mean |thrust| per thruster", "N", "{:.1f}", "effort"),
    MetricInfo("following_fraction", "Time following the net", "", "{:.1%}",
               "net following: share of the scored time in phase follow or hold (not lost)",
               "after settle_s", lambda s: (">=", FOLLOWING_TARGET)),
    MetricInfo("thrust_saturation_fraction", "Time in thrust saturation", "", "{:.1%}",
               "share of control ticks whose horizontal demand the thrusters could not meet",
               "after settle_s", lambda s: ("<=", SATURATION_WARNING)),
    MetricInfo("mission_outcome", "Mission outcome", "", "{}", "completed, aborted or incomplete",
               "whole run"),
    MetricInfo("abort_reason", "Abort reason", "", "{}", "why the mission aborted", "whole run"),
    MetricInfo("bands_completed", "Depth bands completed", "", "{}", "laps done at a band depth",
               "whole run"),
    MetricInfo("mission_time_s", "Mission time", "s", "{:.0f}", "from the start to done or aborted",
               "whole run"),
    MetricInfo("mission_time_ratio", "Mission time / (along-net distance / U_d)", "", "{:.2f}",
               "mission time over the time the distance travelled along the net (following phases) "
               "takes at U_d", "whole run"),
    MetricInfo("predicted_mission_time_s", "Mission time predicted when the first lap began", "s", "{:.0f}",
               "the brain's prediction when the first lap began (mission.plan predict or fastest)",
               "whole run"),
    MetricInfo("repredicted_mission_time_s", "Mission time re-predicted after the first lap", "s",
               "{:.0f}", "the prediction corrected by what the first lap took", "whole run"),
    MetricInfo("coverage_fraction", "Net coverage", "", "{:.1%}",
               "share of the side wall between the first and last band the camera saw in range",
               "whole run", lambda s: (">=", COVERAGE_TARGET) if s.task == "inspection" else None),
    MetricInfo("findings_findings", "Findings (holes suspected)", "", "{}",
               "the payload's findings on the net map, merged over camera frames", "whole run"),
    MetricInfo("findings_recall", "Planted holes found", "", "{:.0%}",
               "share of the planted holes >= 0.1 m with a finding on them (simulation)", "whole run"),
    MetricInfo("findings_precision", "Findings that are holes", "", "{:.0%}",
               "share of the findings on a planted hole (simulation)", "whole run"),
    MetricInfo("findings_arc_error_max_m", "Largest finding error along the net", "m", "{:.2f}",
               "of the true findings, from the planted hole's centre (simulation)", "whole run"),
    MetricInfo("findings_depth_error_max_m", "Largest finding error in depth", "m", "{:.2f}",
               "of the true findings, from the planted hole's centre (simulation)", "whole run"),
    MetricInfo("findings_looks", "Confirming looks at findings", "", "{}",
               "the reaction's stops for a close look ([mission.reaction])", "whole run"),
    MetricInfo("findings_looks_confirmed", "Findings confirmed by a close look", "", "{}",
               "looks in which enough frames detected the finding again", "whole run"),
    MetricInfo("findings_precision_after_looks", "Findings that are holes, after the looks", "", "{:.0%}",
               "precision once the findings a look did not confirm are dropped (simulation)", "whole run"),
    MetricInfo("shape_radius_rms_m", "Net shape: RMS radius error", "m", "{:.2f}",
               "the DVL-measured net radius against the world's, over the inspected bins (simulation)",
               "whole run"),
    MetricInfo("shape_slab_volume_loss", "Net shape: volume loss (inspected depths)", "", "{:.1%}",
               "volume inside the measured net over the inspected depths, lost against the design",
               "whole run"),
    MetricInfo("shape_volume_loss_error_pp", "Net shape: volume-loss error", "pp", "{:.1f}",
               "measured minus the world's volume loss over the same depths (simulation)", "whole run"),
    MetricInfo("sim_time_s", "Simulated time", "s", "{:.1f}", "", "whole run"),
    MetricInfo("wall_time_s", "Computing time", "s", "{:.1f}", "", "whole run"),
    MetricInfo("realtime_factor", "Real-time factor", "x", "{:.0f}", "simulated / computing time",
               "whole run"),
)  # fmt: skip
BY_KEY = {m.key: m for m in METRICS}


def format_value(key: str, value) -> str:
    """A metric's value with its unit, for display.

    Parameters
    ----------
    key : str
        Metric key (an unknown key is shown with ``str``).
    value : object
        The value from metrics.json.

    Returns
    -------
    str
        The formatted value and unit, or "n/a" for a missing, empty or NaN value (never "nan").
    """
    info = BY_KEY.get(key)
    if isinstance(value, float) and not math.isfinite(value):
        return "n/a"
    if value is None or value == "":
        return "n/a"
    if info is None:
        return str(value)
    text = info.fmt.format(value)
    return f"{text} {info.unit}" if info.unit and info.unit != "x" else (f"{text}x" if info.unit else text)


def limit_text(key: str, scenario) -> str:
    """The limit of a metric as text (e.g. "≥ 0.45 m").

    Parameters
    ----------
    key : str
        Metric key.
    scenario : Scenario
        The scenario whose settings set the limit.

    Returns
    -------
    str
        The comparison and bound, or "" when the metric is not judged in this scenario.
    """
    info = BY_KEY.get(key)
    if info is None or info.limit is None:
        return ""
    lim = info.limit(scenario)
    if lim is None:
        return ""
    op, value = lim
    shown = f"{value:.0%}" if info.fmt.endswith("%}") else f"{value:g} {info.unit}".strip()
    return f"{'≥' if op == '>=' else '≤'} {shown}"


def within_limit(key: str, value, scenario) -> bool | None:
    """Whether a metric's value meets its limit.

    Parameters
    ----------
    key : str
        Metric key.
    value : object
        The value from metrics.json.
    scenario : Scenario
        The scenario whose settings set the limit.

    Returns
    -------
    bool or None
        True/False against the limit; None when not judged or the value is not a finite number.
    """
    info = BY_KEY.get(key)
    if info is None or info.limit is None or not isinstance(value, int | float) or isinstance(value, bool):
        return None
    lim = info.limit(scenario)
    if lim is None or not math.isfinite(value):
        return None
    op, bound = lim
    return value >= bound if op == ">=" else value <= bound
