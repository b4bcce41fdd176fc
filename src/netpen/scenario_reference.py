"""The scenario reference (docs/scenario-reference.md), generated from the schema.

Walks :class:`netpen.scenario.Scenario` recursively (the discriminated ``[net]``
union included) and writes, for every key: its dotted path, type, unit, default,
allowed range or choices and description. Units come from the name's suffix
(``_m`` metres, ``_mps`` m/s, ``_deg`` degrees, ...); descriptions are the field
docstrings of ``netpen/scenario.py``. ``tests/test_docs.py`` fails when the file
in the repository differs from what this module renders, so the reference cannot
go stale. Rewrite it with::

    python -m netpen.scenario_reference            # docs/scenario-reference.md (+ metric table)
    python -m netpen.scenario_reference OUT.md     # the scenario reference to another file

It also regenerates the metric table of docs/outputs.md (between its two marker
comments) from :mod:`netpen.metric_info`.
"""

from __future__ import annotations

import inspect
import sys
import types
import typing
from pathlib import Path
from typing import Annotated, Any, Literal, Union

import annotated_types as at
from pydantic import BaseModel
from pydantic.fields import FieldInfo

from netpen import metric_info
from netpen.scenario import Scenario

DOC_PATH = Path(__file__).resolve().parents[2] / "docs" / "scenario-reference.md"
COMMAND = "python -m netpen.scenario_reference"

# suffix -> unit, longest suffix first
UNIT_SUFFIXES = (
    ("_per_m", "m/m"),
    ("_radps", "rad/s"),
    ("_degps", "deg/s"),
    ("_mps", "m/s"),
    ("_deg", "deg"),
    ("_rad", "rad"),
    ("_hz", "Hz"),
    ("_kg", "kg"),
    ("_nm", "N m"),
    ("_m", "m"),
    ("_s", "s"),
    ("_n", "N"),
)
# names whose suffix is a symbol, not a unit: the SMC switching gain k_s and the STA
# threshold alpha_m (in the unit of the sliding variable)
NOT_A_UNIT = {"k_s", "alpha_m"}


def unit_of(name: str) -> str:
    """The unit a scenario key's name implies by its suffix (``_m`` -> m, ``_mps`` -> m/s, ...).

    Parameters
    ----------
    name : str
        A scenario key (the last part of its dotted path).

    Returns
    -------
    str
        The unit, or "—" when the suffix names none (or is a symbol, as in ``k_s``).
    """
    if name in NOT_A_UNIT:
        return "—"
    for suffix, unit in UNIT_SUFFIXES:
        if name.endswith(suffix):
            return unit
    return "—"


def _num(x: Any) -> str:
    return f"{x:g}" if isinstance(x, float) else str(x)


def _constraints(meta: list) -> list[str]:
    out = []
    for m in meta:
        items = m.metadata if isinstance(m, FieldInfo) else [m]
        for c in items:
            if isinstance(c, at.Gt):
                out.append(f"> {_num(c.gt)}")
            elif isinstance(c, at.Ge):
                out.append(f"≥ {_num(c.ge)}")
            elif isinstance(c, at.Lt):
                out.append(f"< {_num(c.lt)}")
            elif isinstance(c, at.Le):
                out.append(f"≤ {_num(c.le)}")
            elif isinstance(c, at.MinLen):
                out.append(f"min_len {c.min_length}")
            elif isinstance(c, at.MaxLen):
                out.append(f"max_len {c.max_length}")
    return out


def _length(cons: list[str]) -> tuple[str, list[str]]:
    """Turn min_len/max_len into words; return (length text, other constraints)."""
    lo = next((int(c.split()[1]) for c in cons if c.startswith("min_len")), None)
    hi = next((int(c.split()[1]) for c in cons if c.startswith("max_len")), None)
    rest = [c for c in cons if not c.startswith(("min_len", "max_len"))]
    if lo is not None and lo == hi:
        return f"{lo} values", rest
    if lo is not None and hi is not None:
        return f"{lo}–{hi} values", rest
    if lo is not None:
        return f"at least {lo} values", rest
    if hi is not None:
        return f"at most {hi} values", rest
    return "", rest


def _describe(ann: Any, meta: list) -> tuple[str, str]:
    """(type, allowed values) of an annotation plus its field-level constraints."""
    origin = typing.get_origin(ann)
    if origin is Annotated:
        base, *extra = typing.get_args(ann)
        return _describe(base, [*extra, *meta])
    if origin in (Union, types.UnionType):
        args = [a for a in typing.get_args(ann) if a is not type(None)]
        typ, allowed = _describe(args[0], meta)
        return typ, f"{allowed}; or unset" if allowed else "or unset"
    if origin is Literal:
        return "string", ", ".join(f'"{v}"' for v in typing.get_args(ann))
    if origin is list:
        (item,) = typing.get_args(ann)
        item_type, item_allowed = _describe(item, [])
        length, rest = _length(_constraints(meta))
        parts = [p for p in (length, ", ".join(rest)) if p]
        if item_allowed:
            parts.append(f"each: {item_allowed}" if item_type.startswith("list") else f"each {item_allowed}")
        return f"list of {item_type}", "; ".join(parts)
    names = {float: "float", int: "integer", bool: "boolean", str: "string"}
    cons = _constraints(meta)
    if len(cons) == 2 and cons[0][0] in "≥>" and cons[1][0] in "≤<":  # lo < x <= hi
        lo, hi = cons
        sym = {"≥": "≤", ">": "<"}[lo[0]]
        return names.get(ann, str(ann)), f"{lo[2:]} {sym} x {hi}"
    return names.get(ann, getattr(ann, "__name__", str(ann))), ", ".join(cons)


def _default(field: FieldInfo) -> str:
    if field.is_required():
        return "required"
    return _value(field.default)


def _value(v: Any) -> str:
    if v is None:
        return "unset"
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return f'"{v}"'
    if isinstance(v, list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    return repr(v)


def _model_of(ann: Any) -> type[BaseModel] | None:
    """The table type of a field: a model, or an optional model (``SomeSpec | None``), else None."""
    if typing.get_origin(ann) in (Union, types.UnionType):
        args = [a for a in typing.get_args(ann) if a is not type(None)]
        if len(args) == 1 and len(typing.get_args(ann)) == 2:
            ann = args[0]
    return ann if isinstance(ann, type) and issubclass(ann, BaseModel) else None


def _union_models(ann: Any) -> list[type[BaseModel]]:
    """The model variants of a (possibly Annotated) union; [] if it is not one."""
    if typing.get_origin(ann) is Annotated:
        ann = typing.get_args(ann)[0]
    if typing.get_origin(ann) in (Union, types.UnionType):
        models = [_model_of(a) for a in typing.get_args(ann)]
        if models and all(models):
            return models
    return []


def _cell(text: str) -> str:
    return " ".join(text.split()).replace("|", "\\|")


def _doc(cls: type) -> str:
    return inspect.cleandoc(cls.__doc__) if cls.__dict__.get("__doc__") else ""


def _list_item_model(annotation) -> type[BaseModel] | None:
    """The table type of an array of tables (``list[SomeSpec]``), else None."""
    if typing.get_origin(annotation) is list:
        (item,) = typing.get_args(annotation)
        if isinstance(item, type) and issubclass(item, BaseModel):
            return item
    return None


class _Writer:
    def __init__(self) -> None:
        self.lines: list[str] = []
        self.emitted: set = set()  # (table type, path): a table shared by variants appears once

    def section(self, title: str, doc: str, rows: list[tuple[str, FieldInfo]]) -> None:
        self.lines += ["", f"## {title}", ""]
        if doc:
            self.lines += [_cell(doc), ""]
        self.lines += [
            "| key | type | unit | default | allowed | description |",
            "|---|---|---|---|---|---|",
        ]
        for path, field in rows:
            typ, allowed = _describe(field.annotation, list(field.metadata))
            name = path.rsplit(".", 1)[-1]
            self.lines.append(
                f"| `{path}` | {typ} | {unit_of(name)} | `{_default(field)}` | {_cell(allowed) or '—'} "
                f"| {_cell(field.description or '')} |"
            )

    def model(self, cls: type[BaseModel], path: str, title: str, note: str = "", fixed: dict | None = None):
        """One table for ``cls`` at dotted ``path``, then its sub-tables in field order."""
        rows, subs = [], []
        fields = cls.model_fields
        grouped: dict[type, list[str]] = {}
        for name, field in fields.items():
            sub = _model_of(field.annotation)
            if sub is not None:
                grouped.setdefault(sub, []).append(name)
        done: set[type] = set()
        for name, field in fields.items():
            prefix = f"{path}.{name}" if path else name
            sub = _model_of(field.annotation)
            variants = _union_models(field.annotation)
            item = _list_item_model(field.annotation)
            if item is not None:  # an array of tables: its row here, its keys in their own table
                rows.append((prefix, field))
                subs.append(("array", prefix, item, field.description or ""))
            elif variants:
                subs.append(("union", prefix, variants, field))
            elif sub is not None:
                if sub in done:
                    continue
                done.add(sub)
                names = grouped[sub]
                if len(names) > 1:
                    stem = f"{path}.<dof>" if path else "<dof>"
                    subs.append(("model", stem, sub, f"`<dof>` is one of {', '.join(names)}."))
                else:
                    subs.append(("model", prefix, sub, ""))
            else:
                rows.append((prefix, field))
        doc = " ".join(p for p in (note, _doc(cls)) if p)
        if rows:
            self.section(title, doc, rows)
        for kind, prefix, target, extra in subs:
            if kind == "union":
                tag = next(iter(target[0].model_fields))  # the discriminator, e.g. "kind"
                self.lines += ["", f"## `[{prefix}]`", "", _cell(extra.description or ""), ""]
                for variant in target:
                    (value,) = typing.get_args(variant.model_fields[tag].annotation)
                    self.model(variant, prefix, f'`[{prefix}]` with `{tag} = "{value}"`')
            elif kind == "array":
                self.model(target, prefix, f"`[[{prefix}]]` (each entry)")
            elif (target, prefix) not in self.emitted:
                self.emitted.add((target, prefix))
                self.model(target, prefix, f"`[{prefix}]`", extra)


def render() -> str:
    """The scenario reference: one Markdown table per scenario table, walked from :class:`Scenario`.

    Returns
    -------
    str
        The whole of docs/scenario-reference.md.
    """
    w = _Writer()
    w.lines += [
        "# Scenario reference",
        "",
        f"<!-- GENERATED by `{COMMAND}` from the schema in src/netpen/scenario.py: do not edit. -->",
        "",
        "Every key of a scenario file, generated from the typed schema that validates it. A scenario is "
        "TOML; every key is optional (a missing key takes its default) except `kind` in `[net]` and "
        "`path` of a mesh net. Unknown keys, wrong types (a string where a number belongs, or `1.0` "
        "for an integer key; an integer is fine for a float key), values outside the allowed range, "
        "NaN and infinity are errors that name the key. Units follow from the key's suffix: `_m` metres, "
        "`_mps` m/s, `_deg` degrees, `_s` seconds, `_hz` hertz, `_n` newtons, `_kg` kilograms, "
        "`_radps` rad/s, `_degps` deg/s. "
        "Directions are compass degrees (0 = north, 90 = east) toward which something moves. "
        "Besides the ranges listed, a few keys are checked against each other; their descriptions "
        "say so.",
    ]
    w.model(Scenario, "", "Top level")
    return "\n".join(w.lines) + "\n"


METRICS_DOC = DOC_PATH.parent / "outputs.md"
METRICS_BEGIN = f"<!-- BEGIN metric table, GENERATED by `{COMMAND}` from netpen.metric_info -->"
METRICS_END = "<!-- END metric table -->"


def render_metrics() -> str:
    """The metric table of docs/outputs.md, from :mod:`netpen.metric_info`.

    One row per metric: key, label, unit, scope and the limit it is judged by for the built-in
    net following and inspection scenarios.

    Returns
    -------
    str
        The Markdown table, without the marker comments.
    """
    from netpen.scenario import default_inspection_scenario, default_scenario

    following, inspection = default_scenario(), default_inspection_scenario()
    lines = [
        "| key | label | unit | scored | limit (net following) | limit (inspection) | meaning |",
        "|---|---|---|---|---|---|---|",
    ]
    for m in metric_info.METRICS:
        limits = [metric_info.limit_text(m.key, s) or "—" for s in (following, inspection)]
        lines.append(
            f"| `{m.key}` | {_cell(m.label)} | {m.unit or '—'} | {m.scope} | {limits[0]} | {limits[1]} "
            f"| {_cell(m.means) or '—'} |"
        )
    return "\n".join(lines)


def replace_metric_table(text: str) -> str:
    """``text`` with the block between the metric-table markers regenerated.

    Parameters
    ----------
    text : str
        The contents of docs/outputs.md (must contain both markers).

    Returns
    -------
    str
        ``text`` with :func:`render_metrics` between the markers.
    """
    begin, end = text.index(METRICS_BEGIN), text.index(METRICS_END)
    return f"{text[: begin + len(METRICS_BEGIN)]}\n{render_metrics()}\n{text[end:]}"


def main(argv: list[str] | None = None) -> int:
    """Write the scenario reference (and, to the default path, the metric table of docs/outputs.md).

    Parameters
    ----------
    argv : list of str, optional
        Command-line arguments (default ``sys.argv[1:]``): an optional output path; without one
        docs/scenario-reference.md is written and the metric table of docs/outputs.md regenerated.

    Returns
    -------
    int
        Exit status, 0.
    """
    args = sys.argv[1:] if argv is None else argv
    out = Path(args[0]) if args else DOC_PATH
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(render())
    print(f"wrote {out}")
    if not args and METRICS_DOC.is_file() and METRICS_BEGIN in METRICS_DOC.read_text():
        METRICS_DOC.write_text(replace_metric_table(METRICS_DOC.read_text()))
        print(f"wrote the metric table of {METRICS_DOC}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
