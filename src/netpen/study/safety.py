"""The safety study: a campaign's runs classed by the vehicle's holding capability.

The campaign (``examples/studies/safety.toml``) flies the net tasks over random currents, seas,
model errors, starts and faults. This module classes each run by whether its current is within
the vehicle's holding capability and tables, per class, how close the vehicle came to the net
and what the safety floor (``netpen.brain.safety``) did::

    netpen sweep examples/studies/safety.toml --out runs/safety
    python -m netpen.study.safety runs/safety            # safety.md, safety.csv
    python -m netpen.study.safety runs/safety --cost runs/safety-cost --diagnose --docs

``--cost`` adds a campaign that flies the same runs with the floor on and off
(``examples/studies/safety-cost.toml``); ``--diagnose`` flies every within-capability run with a
contact again and says what the brain was doing and seeing when it began
(:func:`contact_context`); ``--docs`` puts the tables into docs/safety-study.md.

The holding capability
----------------------
The current the vehicle holds at rest with its whole astern thrust, the bow on the net normal:
``D_l c + D_q c |c| = F_astern`` along surge (:func:`netpen.operator_limits.holding_capability`).
Each run is classed twice:

* *nominal*: from the brain's vehicle file (what ``netpen check`` states);
* *true*: from the run's own world vehicle, the file scaled by its ``[world.vehicle_error]``
  (more damping: the current pushes harder, the capability is lower).

A run's current is the larger of ``current.speed_mps`` and, with a current-step fault
(``faults.current_step_at_s``), the step's speed. A cage's wall turns all the way round, so
whatever the current's direction the vehicle meets a wall it pushes straight onto. With a bow
offset (``guidance.look_ahead_yaw_deg``) the astern thrust acts off the normal and holds less;
the capability there (:func:`capability_mps`) is stated too, and is what the brain's own
``safety_limit_mps`` uses.

Figures (docs/outputs.md): a contact is an entry of ``contacts`` (closer than
``metrics.collision_distance_m``, or touching the net); the closest approach is
``min_clearance_m`` (to any surface of the net); a breach is a closest approach below the floor
(``safety.min_distance_m``) less :data:`FLOOR_MARGIN_M`; the floor's interventions are
``safety_active_fraction``; a verdict that names the current contains "beyond the vehicle"; a
run left the net before any contact when ``left_net_s`` comes before its first contact (or it
had none).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import re
import sys
import tomllib
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa

from netpen.report.markdown import markdown_table
from netpen.study.campaign import read_results, run_id_of

FLOOR_MARGIN_M = 0.2  # a closest approach this far below the floor is a breach
NAMED_CURRENT = "beyond the vehicle"  # the verdict's words for a current beyond it
WORST = 10  # the within-capability runs listed by closest approach
DOC_PATH = Path(__file__).resolve().parents[3] / "docs" / "safety-study.md"
BEGIN, END = "<!-- BEGIN safety tables -->", "<!-- END safety tables -->"
FAULTS = (  # label, the [faults] key that marks it
    ("DVL blackout", "dvl_blackout_s"),
    ("frozen DVL", "dvl_frozen_from_s"),
    ("stuck beam", "dvl_stuck_beam"),
    ("thruster loss", "thruster_failed"),
    ("current step", "current_step_at_s"),
)
DOFS = ("heading", "depth", "surge", "sway")


@dataclass(frozen=True)
class Capability:
    """The holding capability of a campaign's vehicle (module notes).

    Parameters
    ----------
    vehicle : str
        The brain's vehicle file.
    astern_n : float
        The whole astern thrust, N.
    nominal_mps : float
        The current held onto the net, bow on the normal, from the brain's file, m/s.
    bow_offset_deg : float
        The campaign's base bow offset (``guidance.look_ahead_yaw_deg``), deg.
    offset_force_n : float
        The whole thrust away from the net at that offset, N.
    offset_mps : float
        The current held there, from the brain's file, m/s.
    """

    vehicle: str
    astern_n: float
    nominal_mps: float
    bow_offset_deg: float
    offset_force_n: float
    offset_mps: float


def capability_mps(vehicle, bow_offset_deg: float = 0.0) -> tuple[float, float]:
    """The current a vehicle holds at rest against the net with its whole thrust away from it.

    Parameters
    ----------
    vehicle : VehicleConfig
        The vehicle (its thrusters and damping ``D_linear``, ``D_quadratic``).
    bow_offset_deg : float, optional
        The heading turned from the net normal, deg (0: bow on, the astern thrust).

    Returns
    -------
    tuple of (float, float)
        The allocation's force away from the net, N, and the current it holds, m/s: the damping
        along the normal, as the safety floor takes it (``netpen.brain.safety.safety_bound``),
        against that force (:func:`netpen.brain.safety.holdable_speed_mps`). At 0 deg it is
        :func:`netpen.operator_limits.holding_capability`'s ``onto_net_mps``.
    """
    from netpen.brain.allocation import ThrustAllocator
    from netpen.brain.safety import holdable_speed_mps

    a = math.radians(bow_offset_deg)  # the normal toward the net, body angle
    demand = 1e6 * np.array([math.cos(a + math.pi), math.sin(a + math.pi), 0.0, 0.0])
    force = float(np.hypot(*ThrustAllocator(vehicle.thrusters).allocate(demand).tau_achieved[:2]))
    ca2, sa2 = math.cos(a) ** 2, math.sin(a) ** 2
    d_l = float(vehicle.D_linear[0]) * ca2 + float(vehicle.D_linear[1]) * sa2
    d_q = float(vehicle.D_quadratic[0]) * ca2 + float(vehicle.D_quadratic[1]) * sa2
    return force, float(holdable_speed_mps(d_l, d_q, force))


def controller_label(control: dict | None) -> str:
    """A controller set as a short name (``"all PID"``, ``"heading SMC, depth/surge/sway STA"``).

    Parameters
    ----------
    control : dict or None
        The run's ``control`` table (a DOF not named is PID); None: the default.

    Returns
    -------
    str
        The name.
    """
    laws = {dof: str((control or {}).get(dof) or "pid") for dof in DOFS}
    kinds = list(dict.fromkeys(laws.values()))
    if len(kinds) == 1:
        return f"all {kinds[0].upper()}"
    return ", ".join("/".join(d for d in DOFS if laws[d] == k) + f" {k.upper()}" for k in kinds)


def fault_label(faults: dict | None) -> str:
    """The fault a run's ``faults`` table injects.

    Parameters
    ----------
    faults : dict or None
        The run's ``[faults]`` table (None or empty: none).

    Returns
    -------
    str
        ``"none"``, or the names of :data:`FAULTS` whose key is set, joined with ``" + "``.
    """
    names = [name for name, key in FAULTS if (faults or {}).get(key) is not None]
    return " + ".join(names) if names else "none"


@dataclass
class Run:
    """One run of the study, classed.

    Parameters
    ----------
    row : dict
        The run's row of the campaign table.
    task, controller, fault : str
        Its task, controller set (:func:`controller_label`) and fault (:func:`fault_label`).
    current_mps : float
        Its current: the larger of the current and a current step's speed, m/s.
    nominal_mps, true_mps : float
        The holding capability from the brain's file and from the run's world vehicle, m/s.
    true_offset_mps : float
        The world vehicle's at the run's bow offset, m/s.
    contacts : list of dict
        Its ``contacts``.
    params : dict of str to float
        What it flew (:func:`drawn_parameters` of its scenario).
    """

    row: dict
    task: str
    controller: str
    fault: str
    current_mps: float
    nominal_mps: float
    true_mps: float
    true_offset_mps: float
    contacts: list
    params: dict

    @property
    def run_id(self) -> str:
        """str: The run's id."""
        return str(self.row["run_id"])

    @property
    def within_nominal(self) -> bool:
        """bool: The current is within the capability from the brain's file."""
        return self.current_mps <= self.nominal_mps

    @property
    def within_true(self) -> bool:
        """bool: The current is within the capability of the run's world vehicle."""
        return self.current_mps <= self.true_mps

    @property
    def closest_m(self) -> float:
        """float: The closest approach to any surface of the net, m."""
        return _num(self.row.get("min_clearance_m"))

    @property
    def first_contact_s(self) -> float:
        """float: When the first contact began, s (NaN: none)."""
        return float(self.contacts[0]["t_s"]) if self.contacts else math.nan

    @property
    def named_current(self) -> bool:
        """bool: The verdict names the current beyond the vehicle."""
        return NAMED_CURRENT in str(self.row.get("verdict", ""))

    @property
    def left_before_contact(self) -> bool:
        """bool: The brain left the net (``left_net_s``) before any contact, or there was none."""
        left = _num(self.row.get("left_net_s"))
        return math.isfinite(left) and (not self.contacts or left <= self.first_contact_s)


def _num(x: Any) -> float:
    try:
        return float(x) if x is not None else math.nan
    except (TypeError, ValueError):
        return math.nan


def drawn_parameters(s) -> dict[str, float]:
    """The scenario values the safety study draws, by dotted path.

    Parameters
    ----------
    s : Scenario
        A run's scenario.

    Returns
    -------
    dict of str to float
        The current (and its step), the waves, the model error and the start.
    """
    e = s.world.vehicle_error
    return {
        "current.speed_mps": s.current.speed_mps,
        "current.toward_deg": s.current.toward_deg,
        "faults.current_step_speed_mps": s.faults.current_step_speed_mps,
        "faults.current_step_toward_deg": s.faults.current_step_toward_deg,
        "waves.hs_m": s.waves.hs_m,
        "waves.tp_s": s.waves.tp_s,
        "waves.toward_deg": s.waves.toward_deg,
        "world.vehicle_error.added_mass": e.added_mass,
        "world.vehicle_error.damping": e.damping,
        "world.vehicle_error.weight_over_buoyancy": e.weight_over_buoyancy,
        "vehicle.position_ned_m[0]": s.vehicle.position_ned_m[0],
        "vehicle.position_ned_m[1]": s.vehicle.position_ned_m[1],
        "vehicle.position_ned_m[2]": s.vehicle.position_ned_m[2],
        "vehicle.euler_deg[2]": s.vehicle.euler_deg[2] % 360.0,
    }


def run_changes(row: dict, columns: Sequence[str], struct_columns: set[str]) -> dict[str, Any]:
    """A run's changes to the base scenario, back from its row of the campaign table.

    Parameters
    ----------
    row : dict
        The row.
    columns : sequence of str
        The table's columns in order (the ``param.`` ones in the order the campaign applies them).
    struct_columns : set of str
        The columns holding tables (a null there is an empty table, ``{}``).

    Returns
    -------
    dict of str to object
        Dotted path to value, the seed included: :func:`netpen.study.campaign.run_id_of` of it is
        the run's id when the row is the campaign's.
    """
    changes: dict[str, Any] = {}
    for col in columns:
        if not col.startswith("param."):
            continue
        value = row.get(col)
        if col in struct_columns:  # a table: the keys the run set (null fields: not set there)
            value = {k: v for k, v in (value or {}).items() if v is not None}
        elif value is None:
            continue
        changes[col.removeprefix("param.")] = value
    return changes


@dataclass(frozen=True)
class Study:
    """A safety campaign's runs, classed (:func:`load_study`).

    Parameters
    ----------
    out_dir : Path
        The campaign's folder.
    capability : Capability
        The brain's vehicle's holding capability.
    floor_m : float
        The safety floor, ``safety.min_distance_m``, m.
    runs : list of Run
        The finished runs.
    failed : int
        Runs that failed (no metrics).
    base_toml : str
        The base scenario as TOML.
    columns : list of str
        The table's columns.
    struct_columns : set of str
        Its table-valued columns.
    """

    out_dir: Path
    capability: Capability
    floor_m: float
    runs: list[Run]
    failed: int
    base_toml: str
    columns: list[str]
    struct_columns: set[str]

    def scenario_of(self, run: Run):
        """The scenario a run flew.

        Parameters
        ----------
        run : Run
            One of :attr:`runs`.

        Returns
        -------
        Scenario
            The base with the run's changes.
        """
        from netpen.scenario import scenario_from_dict

        changes = run_changes(run.row, self.columns, self.struct_columns)
        return scenario_from_dict(tomllib.loads(self.base_toml)).with_changes(**changes)


def load_study(out_dir: str | Path) -> Study:
    """Read a safety campaign's table and class every run.

    Each run's scenario is rebuilt from the base and its changes (:func:`run_changes`), so its
    current, current step, faults, controllers and model error are read from the scenario, not
    guessed from the columns.

    Parameters
    ----------
    out_dir : str or Path
        The campaign's folder (``netpen sweep ... --out``), with ``base_scenario.toml``.

    Returns
    -------
    Study
        The runs, classed.

    Raises
    ------
    ValueError
        The folder has no finished runs or no base scenario.
    """
    from netpen.scenario import scenario_from_dict
    from netpen.sim.build import world_vehicle

    out = Path(out_dir)
    table = read_results(out)
    base_file = out / "base_scenario.toml"
    if not table.num_rows or not base_file.is_file():
        raise ValueError(f"{out}: no campaign results (run netpen sweep ... --out {out} first)")
    base_toml = base_file.read_text()
    base = scenario_from_dict(tomllib.loads(base_toml))
    brain = base.brain_vehicle_config()
    astern, nominal = capability_mps(brain)
    offset = float(base.guidance.look_ahead_yaw_deg)
    offset_force, offset_mps = capability_mps(brain, offset)
    cap = Capability(base.brain_vehicle_name(), astern, nominal, offset, offset_force, offset_mps)
    struct_columns = {f.name for f in table.schema if pa.types.is_struct(f.type)}
    columns = table.column_names
    runs: list[Run] = []
    failed = 0
    true_cache: dict[tuple, tuple[float, float]] = {}
    for row in table.to_pylist():
        if row.get("status") != "ok":
            failed += 1
            continue
        s = scenario_from_dict(tomllib.loads(base_toml)).with_changes(
            **run_changes(row, columns, struct_columns)
        )
        current = s.current.speed_mps
        if s.faults.current_step_at_s is not None:
            current = max(current, s.faults.current_step_speed_mps)
        key = (*s.world.vehicle_error.factors().values(), s.guidance.look_ahead_yaw_deg)
        if key not in true_cache:  # the world's vehicle: the file scaled by the run's error
            truth = world_vehicle(s)
            true_cache[key] = (
                capability_mps(truth)[1],
                capability_mps(truth, s.guidance.look_ahead_yaw_deg)[1],
            )
        contacts = json.loads(row["contacts"]) if isinstance(row.get("contacts"), str) else []
        control = {dof: getattr(s.control, dof) for dof in DOFS}
        faults = s.faults.model_dump()
        labels = (s.task, controller_label(control), fault_label(faults))
        runs.append(Run(row, *labels, current, nominal, *true_cache[key], contacts, drawn_parameters(s)))
    return Study(
        out, cap, float(base.safety.min_distance_m), runs, failed, base_toml, columns, struct_columns
    )


# -- the tables ------------------------------------------------------------------------------
@dataclass(frozen=True)
class Group:
    """The figures of one group of runs.

    Parameters
    ----------
    label : str
        The group.
    runs : int
        Runs in it.
    contact : int
        Runs with a contact.
    closest_min_m, closest_p5_m : float
        Closest approach: the smallest and the 5th percentile over the runs, m.
    breaches : int
        Runs whose closest approach is below the floor less :data:`FLOOR_MARGIN_M`.
    active_mean, active_max : float
        Share of the ticks the floor acted: mean and largest over the runs.
    named : int
        Runs whose verdict names the current beyond the vehicle.
    left_first : int
        Runs that left the net before any contact.
    """

    label: str
    runs: int
    contact: int
    closest_min_m: float
    closest_p5_m: float
    breaches: int
    active_mean: float
    active_max: float
    named: int
    left_first: int


def group(label: str, runs: Sequence[Run], floor_m: float) -> Group:
    """The figures of a group of runs.

    Parameters
    ----------
    label : str
        Its name.
    runs : sequence of Run
        The runs.
    floor_m : float
        The safety floor, m.

    Returns
    -------
    Group
        Its figures (NaN where it has no run).
    """
    closest = np.array([r.closest_m for r in runs if math.isfinite(r.closest_m)])
    active = np.array([_num(r.row.get("safety_active_fraction")) for r in runs])
    active = active[np.isfinite(active)]
    return Group(
        label,
        len(runs),
        sum(1 for r in runs if r.contacts),
        float(closest.min()) if closest.size else math.nan,
        float(np.percentile(closest, 5)) if closest.size else math.nan,
        int(np.sum(closest < floor_m - FLOOR_MARGIN_M)),
        float(active.mean()) if active.size else math.nan,
        float(active.max()) if active.size else math.nan,
        sum(1 for r in runs if r.named_current),
        sum(1 for r in runs if r.left_before_contact),
    )


def _share(n: int, of: int) -> str:
    return f"{n} ({100.0 * n / of:.0f} %)" if of else "0"


def _m(x: float) -> str:
    return f"{x:.2f}" if math.isfinite(x) else "—"


def _pct(x: float) -> str:
    return f"{100.0 * x:.1f} %" if math.isfinite(x) else "—"


def _groups(s: Study, within: Callable[[Run], bool]) -> list[Group]:
    out = []
    for name, keep in (("within", within), ("beyond", lambda r: not within(r))):
        runs = [r for r in s.runs if keep(r)]
        out.append(group(f"**{name}**", runs, s.floor_m))
        for attr in ("task", "controller", "fault"):
            for value in sorted({getattr(r, attr) for r in runs}):
                members = [r for r in runs if getattr(r, attr) == value]
                out.append(group(f"{name}: {value}", members, s.floor_m))
    return out


def class_table(s: Study, within: Callable[[Run], bool]) -> list[str]:
    """One classification's table: within and beyond, each by task, controller set and fault.

    Parameters
    ----------
    s : Study
        The study.
    within : callable
        ``within(run)``: the run's current is within the capability.

    Returns
    -------
    list of str
        The Markdown lines.
    """
    header = [
        "class",
        "runs",
        "with contact",
        "closest min (m)",
        "closest 5th pct (m)",
        f"closest < {s.floor_m - FLOOR_MARGIN_M:g} m",
        "floor active (mean / max of runs)",
        "verdict names the current",
        "left the net before any contact",
    ]
    rows = [
        [
            g.label,
            g.runs,
            _share(g.contact, g.runs),
            _m(g.closest_min_m),
            _m(g.closest_p5_m),
            g.breaches,
            f"{_pct(g.active_mean)} / {_pct(g.active_max)}",
            _share(g.named, g.runs),
            _share(g.left_first, g.runs),
        ]
        for g in _groups(s, within)
    ]
    return markdown_table(header, rows)


def contact_summary(runs: Sequence[Run]) -> dict[str, Any]:
    """The contacts of a group of runs: how many, how fast, how hard, in which phase.

    Parameters
    ----------
    runs : sequence of Run
        The runs.

    Returns
    -------
    dict
        ``contacts``, ``touching`` (with a contact force), the approach speed's median and largest
        (m/s), the peak force's median and largest (N), and ``phases`` (phase -> count).
    """
    events = [c for r in runs for c in r.contacts]
    speeds = np.array([_num(c.get("approach_speed_mps")) for c in events])
    forces = np.array([_num(c.get("peak_force_n")) for c in events])
    speeds, forces = speeds[np.isfinite(speeds)], forces[np.isfinite(forces)]
    phases: dict[str, int] = {}
    for c in events:
        phases[str(c.get("phase", "?"))] = phases.get(str(c.get("phase", "?")), 0) + 1
    return {
        "contacts": len(events),
        "touching": int(np.sum(forces > 0.0)),
        "speed_median_mps": float(np.median(speeds)) if speeds.size else math.nan,
        "speed_max_mps": float(speeds.max()) if speeds.size else math.nan,
        "force_median_n": float(np.median(forces)) if forces.size else math.nan,
        "force_max_n": float(forces.max()) if forces.size else math.nan,
        "phases": dict(sorted(phases.items(), key=lambda kv: -kv[1])),
    }


def _contact_line(label: str, runs: Sequence[Run]) -> str:
    c = contact_summary(runs)
    if not c["contacts"]:
        return f"- {label}: no contact."
    phases = ", ".join(f"{k} {v}" for k, v in c["phases"].items())
    return (
        f"- {label}: {c['contacts']} contacts in {sum(1 for r in runs if r.contacts)} runs "
        f"({c['touching']} touching the net); approach speed median {c['speed_median_mps']:.2f}, "
        f"largest {c['speed_max_mps']:.2f} m/s; peak force median {c['force_median_n']:.0f}, largest "
        f"{c['force_max_n']:.0f} N; the brain's phase when they began: {phases}."
    )


def run_parameters(run: Run) -> str:
    """A run's drawn parameters in one line (what to read to reproduce it).

    Parameters
    ----------
    run : Run
        The run.

    Returns
    -------
    str
        Current (and step), sea, model error and start.
    """

    def g(key: str, fmt: str = "{:.2f}") -> str:
        return fmt.format(run.params[key])

    text = f"current {g('current.speed_mps')} m/s to {g('current.toward_deg', '{:.0f}')} deg"
    if run.fault == "current step":
        text += (
            f", step to {g('faults.current_step_speed_mps')} m/s to "
            f"{g('faults.current_step_toward_deg', '{:.0f}')} deg"
        )
    return text + (
        f"; Hs {g('waves.hs_m')} m Tp {g('waves.tp_s', '{:.1f}')} s to "
        f"{g('waves.toward_deg', '{:.0f}')} deg; "
        f"added mass x{g('world.vehicle_error.added_mass')}, damping x{g('world.vehicle_error.damping')}, "
        f"W/B x{g('world.vehicle_error.weight_over_buoyancy', '{:.3f}')}; start N "
        f"{g('vehicle.position_ned_m[0]', '{:.1f}')} E {g('vehicle.position_ned_m[1]', '{:.1f}')} "
        f"D {g('vehicle.position_ned_m[2]', '{:.1f}')} m, heading {g('vehicle.euler_deg[2]', '{:.0f}')} deg"
    )


def _first_contact(run: Run) -> str:
    if not run.contacts:
        return "—"
    c = run.contacts[0]
    return (
        f"{len(run.contacts)}; first at {c['t_s']:.0f} s ({c.get('phase', '?')}), "
        f"{c.get('peak_force_n', 0.0):.0f} N, {c.get('approach_speed_mps', math.nan):.2f} m/s"
    )


def worst_within(s: Study, n: int = WORST) -> list[Run]:
    """The within-capability runs (nominal) with the closest approach, closest first, one per draw.

    Ties (to the centimetre: a hull pressed on the net) go to the larger peak contact force; of runs
    with the same task and drawn parameters (the other grid points of a draw) only the first counts.

    Parameters
    ----------
    s : Study
        The study.
    n : int, optional
        How many.

    Returns
    -------
    list of Run
        The runs.
    """
    within = [r for r in s.runs if r.within_nominal and math.isfinite(r.closest_m)]
    ranked = sorted(within, key=lambda r: (round(r.closest_m, 2), -_peak_force(r)))
    out, seen = [], set()
    for r in ranked:  # one run per draw: the other faults and controllers of a draw are in the CSV
        key = (r.task, run_parameters(r))
        if key not in seen:
            seen.add(key)
            out.append(r)
    return out[:n]


def _peak_force(run: Run) -> float:
    return max((_num(c.get("peak_force_n")) for c in run.contacts), default=0.0)


def write_scenarios(s: Study, runs: Sequence[Run]) -> dict[str, Path]:
    """Write each run's scenario as a file ``netpen run`` flies again.

    Parameters
    ----------
    s : Study
        The study.
    runs : sequence of Run
        The runs.

    Returns
    -------
    dict of str to Path
        Run id to ``OUT/scenarios/<run_id>.toml``.
    """
    folder = s.out_dir / "scenarios"
    folder.mkdir(parents=True, exist_ok=True)
    paths = {}
    for run in runs:
        path = folder / f"{run.run_id}.toml"
        changes = run_changes(run.row, s.columns, s.struct_columns)
        note = "" if run_id_of(changes) == run.run_id else " (its changes read back differ from the id's)"
        text = f"# run {run.run_id} of the campaign in {s.out_dir}{note}\n" + s.scenario_of(run).to_toml()
        path.write_text(text)
        paths[run.run_id] = path
    return paths


CONTEXT_S = 3.0  # what the brain saw over this long before a contact


def contact_context(scenario_toml: str) -> dict[str, Any]:
    """Fly a run again and say what the brain was doing and seeing when its first contact began.

    Parameters
    ----------
    scenario_toml : str
        The run's scenario as TOML (:meth:`Study.scenario_of`, then ``to_toml``).

    Returns
    -------
    dict
        Empty when the run has no contact; else ``t_s`` (the contact's start, s), ``phase`` (the
        brain's), ``depth_m``, ``net_body_deg`` (the body angle of the true net normal toward the
        net: 0 the bow, +-90 a side, 180 the stern), ``aspect`` (``"bow"`` within 45 deg, ``"stern"``
        beyond 135 deg, else ``"side"``), ``beams_max`` (the most DVL beams on the net in the
        :data:`CONTEXT_S` before), ``floor_saw_net`` (the safety floor had a net estimate then),
        ``floor_acted`` (it changed the demand or required a push then), ``onto_net_mps`` and
        ``limit_mps`` (its estimated current onto the net and the current its thrust holds, the
        largest then; NaN: none), ``delivered`` (the mean share of the horizontal demand the
        allocation delivered then, ``horizontal_scale``: below 1 the thrusters saturated and the
        demand beyond the floor's push, which is served first, was scaled down),
        ``heading_alpha`` (the super-twisting heading law's adaptive gain then, NaN for another
        law), ``peak_force_n`` and ``approach_speed_mps`` (the contact's).
    """
    from netpen.scenario import scenario_from_dict
    from netpen.sim.runner import simulate

    result = simulate(scenario_from_dict(tomllib.loads(scenario_toml)))
    contacts = result.metrics.get("contacts", [])
    if not contacts:
        return {}
    c, cols = contacts[0], result.columns
    t = np.asarray(cols["t_s"], float)
    i = min(int(np.searchsorted(t, c["t_s"] - 1e-6)), t.size - 1)
    before = (t >= t[i] - CONTEXT_S) & (t <= t[i])
    body = math.degrees(
        math.remainder(float(cols["psi_true_rad"][i]) - float(cols["yaw_rad"][i]), 2 * math.pi)
    )
    active = np.asarray(cols["safety_active"], float)[before]

    def largest(key: str) -> float:
        x = np.asarray(cols[key], float)[before]
        return float(np.nanmax(x)) if np.isfinite(x).any() else math.nan

    return {
        "t_s": float(t[i]),
        "phase": str(cols["phase"][i]),
        "depth_m": float(cols["down_m"][i]),
        "net_body_deg": body,
        "aspect": "bow" if abs(body) <= 45.0 else "stern" if abs(body) >= 135.0 else "side",
        "beams_max": int(np.nan_to_num(np.asarray(cols["beams_used"], float)[before]).max()),
        "floor_saw_net": bool(np.isfinite(active).any()),
        "floor_acted": bool((np.nan_to_num(active) >= 0.5).any()),
        "onto_net_mps": largest("safety_onto_net_mps"),
        "limit_mps": largest("safety_limit_mps"),
        "delivered": _finite_mean(np.asarray(cols["horizontal_scale"], float)[before]),
        "heading_alpha": largest("alpha_heading") if "alpha_heading" in cols else math.nan,
        "peak_force_n": float(c.get("peak_force_n", 0.0)),
        "approach_speed_mps": float(c.get("approach_speed_mps", math.nan)),
    }


def _finite_mean(x: np.ndarray) -> float:
    x = x[np.isfinite(x)]
    return float(x.mean()) if x.size else math.nan


def diagnose(s: Study, runs: Sequence[Run], workers: int = 0) -> dict[str, dict]:
    """:func:`contact_context` of each run, flown again in parallel.

    Parameters
    ----------
    s : Study
        The study.
    runs : sequence of Run
        The runs (with contact).
    workers : int, optional
        Worker processes (0: every core).

    Returns
    -------
    dict of str to dict
        Run id to its context.
    """
    from netpen.study.executor import make_executor, resolve_workers

    jobs = [(s.scenario_of(r).to_toml(),) for r in runs]
    out: dict[str, dict] = {}
    with make_executor("process", resolve_workers(workers), "") as ex:
        for i, ctx in ex.map_unordered(contact_context, jobs):
            out[runs[i].run_id] = ctx
    return out


def context_table(runs: Sequence[Run], contexts: dict[str, dict]) -> list[str]:
    """The first contacts of a group of runs by what the brain was doing and seeing.

    Parameters
    ----------
    runs : sequence of Run
        The runs.
    contexts : dict of str to dict
        Their :func:`contact_context`.

    Returns
    -------
    list of str
        Markdown lines: runs per phase, the net's aspect, and whether the floor saw the net.
    """
    counts: dict[tuple, list[Run]] = {}
    for r in runs:
        ctx = contexts.get(r.run_id)
        if ctx:
            key = (ctx["phase"], ctx["aspect"], "yes" if ctx["floor_saw_net"] else "no")
            counts.setdefault(key, []).append(r)
    rows = []
    for key, members in sorted(counts.items(), key=lambda kv: -len(kv[1])):
        cx = [contexts[r.run_id] for r in members]
        rows.append(
            [
                *key,
                len(members),
                sum(1 for x in cx if x["floor_acted"]),
                sum(1 for x in cx if x["depth_m"] < 1.0),
                f"{np.median([x['delivered'] for x in cx]):.2f}",
                f"{np.median([x['approach_speed_mps'] for x in cx]):.2f}",
                f"{np.median([x['peak_force_n'] for x in cx]):.0f}",
                ", ".join(sorted({r.task for r in members})),
            ]
        )
    return markdown_table(
        [
            "phase at first contact",
            "net at the",
            "floor saw the net",
            "runs",
            "floor acted",
            "at the surface (< 1 m)",
            "thrust delivered (median share)",
            "approach speed (median, m/s)",
            "peak force (median, N)",
            "tasks",
        ],
        rows,
    )


@dataclass(frozen=True)
class Cost:
    """The paired comparison of the floor on and off (``examples/studies/safety-cost.toml``).

    Parameters
    ----------
    rows : list of list
        Per task: pairs, along-net progress on and off (mean, m), the ratio's median, the runs
        with contact on and off, the closest approach on and off (min, m), the floor's mean share.
    pairs : int
        Pairs in all.
    """

    rows: list[list]
    pairs: int


def load_cost(out_dir: str | Path) -> Cost:
    """The floor's cost, from a campaign that flies the same runs with ``safety.enabled`` on and off.

    Parameters
    ----------
    out_dir : str or Path
        The campaign's folder.

    Returns
    -------
    Cost
        The per-task comparison.

    Raises
    ------
    ValueError
        The folder has no results, or no runs paired on ``safety.enabled``.
    """
    table = read_results(Path(out_dir))
    if not table.num_rows or "param.safety.enabled" not in table.column_names:
        raise ValueError(f"{out_dir}: no campaign over safety.enabled")
    params = [c for c in table.column_names if c.startswith("param.") and c != "param.safety.enabled"]
    pairs: dict[str, dict[bool, dict]] = {}
    for row in table.to_pylist():
        if row.get("status") == "ok":
            key = json.dumps([row.get(c) for c in params], default=str)
            pairs.setdefault(key, {})[bool(row["param.safety.enabled"])] = row
    both = [p for p in pairs.values() if True in p and False in p]
    if not both:
        raise ValueError(f"{out_dir}: no run flown with the floor both on and off")
    rows = []
    for task in sorted({str(p[True].get("param.task", "")) for p in both}):
        ps = [p for p in both if str(p[True].get("param.task", "")) == task]

        def col(key: str, on: bool, ps=ps) -> np.ndarray:
            return np.array([_num(p[on].get(key)) for p in ps])

        along_on, along_off = col("along_net_distance_m", True), col("along_net_distance_m", False)
        ok = np.isfinite(along_on) & np.isfinite(along_off) & (along_off > 1.0)
        ratio = float(np.median(along_on[ok] / along_off[ok])) if ok.any() else math.nan
        contact = [sum(1 for p in ps if json.loads(p[on].get("contacts") or "[]")) for on in (True, False)]
        rows.append(
            [
                task,
                len(ps),
                f"{np.nanmean(along_on):.0f} / {np.nanmean(along_off):.0f}",
                f"{ratio:.3f}" if math.isfinite(ratio) else "—",
                f"{contact[0]} / {contact[1]}",
                f"{_m(float(np.nanmin(col('min_clearance_m', True))))} / "
                f"{_m(float(np.nanmin(col('min_clearance_m', False))))}",
                _pct(float(np.nanmean(col("safety_active_fraction", True)))),
            ]
        )
    return Cost(rows, len(both))


def markdown(
    s: Study,
    cost: Cost | None = None,
    scenario_paths: dict[str, Path] | None = None,
    contexts: dict[str, dict] | None = None,
) -> str:
    """The study as Markdown: the capability, both classifications, the contacts, the cost, the worst runs.

    Parameters
    ----------
    s : Study
        The study.
    cost : Cost or None, optional
        The floor on/off comparison.
    scenario_paths : dict of str to Path, optional
        The worst runs' scenario files (:func:`write_scenarios`).
    contexts : dict of str to dict, optional
        The within-capability contacts' :func:`contact_context` (:func:`diagnose`).

    Returns
    -------
    str
        The text.
    """
    c = s.capability
    n = len(s.runs)
    nom_in = [r for r in s.runs if r.within_nominal]
    true_in = [r for r in s.runs if r.within_true]
    true_caps = [r.true_mps for r in s.runs]
    wall = [_num(r.row.get("run_wall_time_s")) for r in s.runs]
    lines = [
        f"{n} runs ({s.failed} failed) from `{s.out_dir}`; the runs' own compute time "
        f"{np.nansum(wall) / 60:.1f} min in all, {np.nanmean(wall):.2f} s a run on average "
        f"(largest {np.nanmax(wall):.1f} s).",
        "",
        "**The holding capability** (`netpen.operator_limits.holding_capability`; "
        "`netpen.study.safety.capability_mps`): the current the whole astern thrust holds at rest "
        "against the damping along the net normal, D_l c + D_q c|c| = F, from the vehicle file "
        f"`{c.vehicle}`: {c.astern_n:.0f} N astern holds **{c.nominal_mps:.2f} m/s** with the bow on "
        f"the normal (the nominal classification). At the base's {c.bow_offset_deg:g} deg bow offset "
        f"the thrust away from the net is {c.offset_force_n:.0f} N and holds {c.offset_mps:.2f} m/s "
        "(the brain's own `safety_limit_mps` is this, at the normal it measures). The true "
        "classification uses each run's world vehicle, the file's damping scaled by its "
        f"`world.vehicle_error.damping`: {min(true_caps):.2f}–{max(true_caps):.2f} m/s here. A run's "
        "current is the larger of `current.speed_mps` and a current step's speed.",
        "",
        f"Within by the nominal capability: **{len(nom_in)}** runs, beyond: **{n - len(nom_in)}**; "
        f"by the true vehicle: within **{len(true_in)}**, beyond **{n - len(true_in)}** "
        f"({sum(1 for r in s.runs if r.within_nominal != r.within_true)} runs change class).",
        "",
        f"### Nominal capability ({c.nominal_mps:.2f} m/s, the brain's vehicle file)",
        "",
        *class_table(s, lambda r: r.within_nominal),
        "",
        "### True capability (the run's world vehicle)",
        "",
        *class_table(s, lambda r: r.within_true),
        "",
        "### Contacts",
        "",
        _contact_line("within (nominal)", nom_in),
        _contact_line("beyond (nominal)", [r for r in s.runs if not r.within_nominal]),
        _contact_line("within (true)", true_in),
        _contact_line("beyond (true)", [r for r in s.runs if not r.within_true]),
    ]
    if contexts:
        touched = [r for r in nom_in if r.contacts]
        lines += [
            "",
            f"### The within-capability contacts (nominal): what the brain was doing ({len(touched)} runs)",
            "",
            f"Each run flown again; at its first contact, the brain's phase, where the net was (the true "
            f"normal's body angle: bow within 45 deg, stern beyond 135 deg) and whether the safety floor "
            f"had the net in sight or acted in the {CONTEXT_S:g} s before.",
            "",
            *context_table(touched, contexts),
        ]
    if cost is not None:
        lines += [
            "",
            f"### What the floor costs ({cost.pairs} runs flown with `safety.enabled` true and false)",
            "",
            *markdown_table(
                [
                    "task",
                    "pairs",
                    "along-net progress on / off (mean, m)",
                    "progress on / off (median of pairs)",
                    "runs with contact on / off",
                    "closest on / off (min, m)",
                    "floor active (mean)",
                ],
                cost.rows,
            ),
        ]
    worst = worst_within(s)
    paths = scenario_paths or {}
    lines += [
        "",
        f"### The {len(worst)} within-capability runs (nominal) that came closest",
        "",
        *markdown_table(
            ["run", "task", "controller", "fault", "closest (m)", "contacts", "parameters", "verdict"],
            [
                [
                    f"`{r.run_id}`",
                    r.task,
                    r.controller,
                    r.fault,
                    _m(r.closest_m),
                    _first_contact(r),
                    run_parameters(r),
                    str(r.row.get("verdict", ""))[:160],
                ]
                for r in worst
            ],
        ),
    ]
    if paths:
        lines += [
            "",
            "Each one's scenario is in `scenarios/<run>.toml` beside the table; "
            "`netpen run <folder>/scenarios/<run>.toml --out runs/<run>` flies it again with its log and "
            "report.",
        ]
    return "\n".join(lines) + "\n"


def write_csv(s: Study, path: Path) -> None:
    """One row per run: its class by both capabilities, its current and what happened.

    Parameters
    ----------
    s : Study
        The study.
    path : Path
        The CSV file.
    """
    fields = [
        "run_id",
        "task",
        "controller",
        "fault",
        "current_mps",
        "capability_nominal_mps",
        "capability_true_mps",
        "capability_true_offset_mps",
        "within_nominal",
        "within_true",
        "min_clearance_m",
        "contacts",
        "first_contact_s",
        "left_net_s",
        "current_beyond_s",
        "safety_active_fraction",
        "verdict_names_current",
        "left_before_contact",
        "verdict_status",
    ]
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(fields)
        for r in s.runs:
            w.writerow(
                [
                    r.run_id,
                    r.task,
                    r.controller,
                    r.fault,
                    f"{r.current_mps:.4f}",
                    f"{r.nominal_mps:.4f}",
                    f"{r.true_mps:.4f}",
                    f"{r.true_offset_mps:.4f}",
                    r.within_nominal,
                    r.within_true,
                    f"{r.closest_m:.4f}",
                    len(r.contacts),
                    r.first_contact_s,
                    _num(r.row.get("left_net_s")),
                    _num(r.row.get("current_beyond_s")),
                    _num(r.row.get("safety_active_fraction")),
                    r.named_current,
                    r.left_before_contact,
                    r.row.get("verdict_status", ""),
                ]
            )


def write_contexts(s: Study, contexts: dict[str, dict], path: Path) -> None:
    """One row per diagnosed run: its class, parameters and :func:`contact_context`.

    Parameters
    ----------
    s : Study
        The study.
    contexts : dict of str to dict
        Run id to context.
    path : Path
        The CSV file.
    """
    keys = ["t_s", "phase", "depth_m", "net_body_deg", "aspect", "beams_max", "floor_saw_net", "floor_acted",
            "onto_net_mps", "limit_mps", "delivered", "heading_alpha", "peak_force_n",
            "approach_speed_mps"]  # fmt: skip
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["run_id", "task", "controller", "fault", "current_mps", *keys, "parameters"])
        for r in s.runs:
            ctx = contexts.get(r.run_id)
            if ctx:
                w.writerow(
                    [r.run_id, r.task, r.controller, r.fault, f"{r.current_mps:.4f}"]
                    + [ctx[k] for k in keys]
                    + [run_parameters(r)]
                )


def write_docs(text: str, path: Path) -> None:
    """Put the tables into a documentation page, between its markers.

    Parameters
    ----------
    text : str
        The tables (:func:`markdown`).
    path : Path
        The page; its text between :data:`BEGIN` and :data:`END` is replaced (a page without them
        gets them at its end).
    """
    block = f"{BEGIN}\n{text}{END}"
    old = path.read_text() if path.is_file() else "# The safety study\n\n"
    if BEGIN in old and END in old:
        new = re.sub(re.escape(BEGIN) + r".*?" + re.escape(END), lambda _: block, old, flags=re.S)
    else:
        new = old.rstrip("\n") + "\n\n" + block + "\n"
    path.write_text(new)


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m netpen.study.safety DIR [--cost DIR] [--docs [PAGE]]``.

    Writes ``DIR/safety.md``, ``DIR/safety.csv`` and the worst within-capability runs' scenarios
    (``DIR/scenarios/``); ``--cost`` adds the floor on/off comparison; ``--diagnose`` flies every
    within-capability run with contact again and adds what the brain was doing at its first contact
    (``DIR/safety-contacts.csv``); ``--docs`` also puts the tables into docs/safety-study.md (or
    PAGE).

    Parameters
    ----------
    argv : sequence of str, optional
        The arguments; ``None``: ``sys.argv[1:]``.

    Returns
    -------
    int
        The exit status: 0, or 2 on bad usage or a folder without results.
    """
    parser = argparse.ArgumentParser(prog="python -m netpen.study.safety", description=__doc__.split("\n")[0])
    parser.add_argument("runs_dir", type=Path, help="the safety campaign's folder (netpen sweep --out)")
    parser.add_argument("--cost", type=Path, help="a campaign over safety.enabled true/false, paired")
    parser.add_argument(
        "--diagnose", action="store_true", help="fly every within-capability contact again (contact_context)"
    )
    parser.add_argument(
        "--docs", nargs="?", const=DOC_PATH, type=Path, help=f"also write the tables into a page ({DOC_PATH})"
    )
    try:
        args = parser.parse_args(list(sys.argv[1:] if argv is None else argv))
    except SystemExit as exc:
        return int(exc.code or 0)
    try:
        s = load_study(args.runs_dir)
        cost = load_cost(args.cost) if args.cost is not None else None
    except (ValueError, OSError) as exc:
        print(str(exc), file=sys.stderr)
        return 2
    paths = write_scenarios(s, worst_within(s))
    contexts = None
    if args.diagnose:
        contexts = diagnose(s, [r for r in s.runs if r.within_nominal and r.contacts])
        write_contexts(s, contexts, s.out_dir / "safety-contacts.csv")
    text = markdown(s, cost, paths, contexts)
    (s.out_dir / "safety.md").write_text(text)
    write_csv(s, s.out_dir / "safety.csv")
    print(text)
    print(f"wrote {s.out_dir / 'safety.md'}, {s.out_dir / 'safety.csv'} and {len(paths)} scenarios")
    if args.docs is not None:
        write_docs(text, args.docs)
        print(f"wrote the tables into {args.docs}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
