"""Public API carries numpydoc docstrings (the python-control rule, ``control/tests/docstrings_test.py``).

For every public function, method and class of the modules in ``DOCUMENTED_MODULES`` (names
without a leading underscore, defined in that module, not imported into it):

(a) the docstring exists and is not blank;
(b) a function or method with parameters (other than ``self``/``cls``) has a ``Parameters``
    section naming each of them (``*args``/``**kwargs`` may be written with or without stars,
    ``x, y : float`` names both);
(c) a function that returns something (a return annotation other than ``None``, or a
    ``return <value>`` in its own body) has a ``Returns`` section (``Yields`` for a generator);
(d) a class with a hand-written ``__init__`` names its parameters in the class docstring
    (numpydoc puts them there, not on ``__init__``).

Members generated for NamedTuples, dataclasses and enums (``__init__``, ``_replace``, field
accessors, ...) are not checked; properties need only a docstring (one line is enough).
Numba-compiled functions are checked through their Python source (``py_func``).

Add a module to ``DOCUMENTED_MODULES`` once its docstrings are complete.
"""

from __future__ import annotations

import ast
import dataclasses
import enum
import functools
import importlib
import inspect
import textwrap

import pytest
from numpydoc.docscrape import FunctionDoc

DOCUMENTED_MODULES = [
    "netpen.frames",
    "netpen.messages",
    "netpen.dvl_geometry",
    "netpen.vehicle_config",
    "netpen.scenario_reference",
    "netpen.world.camera",
    "netpen.world.clearance",
    "netpen.world.current",
    "netpen.world.damage",
    "netpen.world.dynamics",
    "netpen.world.mesh_net",
    "netpen.world.net_kernels",
    "netpen.world.nets",
    "netpen.world.sensors",
    "netpen.world.vehicle",
    "netpen.world.waves",
    "netpen.world.world",
    "netpen.sim.log",
    "netpen.sim.schedule",
    "netpen.sim.metrics",
    "netpen.metric_info",
    "netpen.sim.verdict",
    "netpen.sim.coverage",
    "netpen.report.figures",
    "netpen.report.html",
    "netpen.report.markdown",
    "netpen.report.chromium",
    "netpen.devices.ardusub",
    "netpen.devices.ardusub_params",
    "netpen.devices.framing",
    "netpen.devices.links",
    "netpen.devices.mounting",
    "netpen.devices.nortek",
    "netpen.devices.sim_a50",
    "netpen.devices.sim_ardusub",
    "netpen.devices.waterlinked",
    "netpen.vision.holes",
    "netpen.live.runner",
    "netpen.live.command",
    "netpen.live.operator_link",
    "netpen.operator_input",
    "netpen.operator_limits",
    "netpen.schema_errors",
    "netpen.brain.operator",
    "netpen.console.security",
    "netpen.console.server",
    "netpen.sil.process",
    "netpen.console.foxglove",
    "netpen.export.mcap_export",
    "netpen.export.command",
    "netpen.study.executor",
    "netpen.study.campaign",
    "netpen.study.envelope",
    "netpen.study.tune",
    "netpen.study.robustness",
    "netpen.study.safety",
    "netpen.study.reproduce",
    "netpen.study.response",
    "netpen.study.detector_evaluation",
    "netpen.brain.control",
    "netpen.brain.guidance",
    "netpen.brain.estimator",
    "netpen.brain.navigation",
    "netpen.brain.frontend",
    "netpen.brain.net_navigation",
    "netpen.brain.tasks",
    "netpen.brain.actuation",
    "netpen.brain.tick",
    "netpen.brain.telemetry",
    "netpen.brain.brain",
    "netpen.brain.mission",
    "netpen.brain.mission_camera",
    "netpen.brain.mission_records",
    "netpen.brain.mission_plan",
    "netpen.brain.mission_events",
    "netpen.brain.mission_reaction",
    "netpen.brain.mission_supervisor",
    "netpen.brain.allocation",
    "netpen.brain.references",
    "netpen.brain.paths",
    "netpen.brain.net_map",
    "netpen.brain.current_estimate",
    "netpen.sil.server",
    "netpen.sil.mixer",
    "netpen.sil.tcp",
    "netpen.sil.truth",
    "netpen.sil.command",
]


def _unwrap(obj):
    """The Python function behind a numba dispatcher, ``functools.wraps`` or ``lru_cache``."""
    obj = getattr(obj, "py_func", obj)
    return inspect.unwrap(obj)


def _is_routine(obj) -> bool:
    return inspect.isfunction(_unwrap(obj))


def _generated_names(cls) -> set[str]:
    """Members that NamedTuple, dataclass or Enum machinery writes, not the author."""
    names = set()
    if issubclass(cls, tuple) and hasattr(cls, "_fields"):
        names |= set(cls._fields)
    if dataclasses.is_dataclass(cls):
        names |= {f.name for f in dataclasses.fields(cls)}
    if issubclass(cls, enum.Enum):
        names |= set(cls.__members__)
    return names


def _documented_objects():
    """(qualified name, object, kind) for every public member that must carry a docstring."""
    found = []
    for module_name in DOCUMENTED_MODULES:
        module = importlib.import_module(module_name)
        for name, obj in vars(module).items():
            if name.startswith("_"):
                continue
            target = _unwrap(obj)
            if getattr(target, "__module__", None) != module_name:
                continue  # imported, documented where it is defined
            qualname = f"{module_name}.{name}"
            if inspect.isclass(target):
                found.append((qualname, target, "class"))
                generated = _generated_names(target)
                for member_name, member in vars(target).items():
                    if member_name.startswith("_") or member_name in generated:
                        continue
                    if isinstance(member, property | functools.cached_property):
                        found.append((f"{qualname}.{member_name}", member, "property"))
                    elif isinstance(member, staticmethod | classmethod):
                        found.append((f"{qualname}.{member_name}", member.__func__, "method"))
                    elif _is_routine(member):
                        found.append((f"{qualname}.{member_name}", _unwrap(member), "method"))
            elif _is_routine(target):
                found.append((qualname, target, "function"))
    return found


OBJECTS = _documented_objects()


def _documented_names(doc: FunctionDoc, section: str) -> set[str]:
    names = set()
    for parameter in doc[section]:
        for name in parameter.name.split(","):
            names.add(name.strip().lstrip("*"))
    return names


def _argument_names(func) -> list[str]:
    params = list(inspect.signature(func).parameters.values())
    return [p.name for p in params if p.name not in ("self", "cls")]


def _body_returns_value(func) -> tuple[bool, bool]:
    """(returns a value, is a generator), from ``func``'s own body (nested defs excluded)."""
    try:
        source = textwrap.dedent(inspect.getsource(func))
    except (OSError, TypeError):
        return False, False
    tree = ast.parse(source)
    node = tree.body[0]
    returns = yields = False
    stack = list(ast.iter_child_nodes(node))
    while stack:
        child = stack.pop()
        if isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef | ast.Lambda | ast.ClassDef):
            continue
        if isinstance(child, ast.Return) and child.value is not None:
            returns = returns or not (isinstance(child.value, ast.Constant) and child.value.value is None)
        if isinstance(child, ast.Yield | ast.YieldFrom):
            yields = True
        stack.extend(ast.iter_child_nodes(child))
    return returns, yields


def _annotated_return(func) -> bool:
    annotation = inspect.signature(func).return_annotation
    return annotation not in (inspect.Signature.empty, None, "None", type(None))


def _check_function(func, problems: list[str], where: str = "") -> None:
    doc = FunctionDoc(func)
    documented = _documented_names(doc, "Parameters") | _documented_names(doc, "Other Parameters")
    missing = [name for name in _argument_names(func) if name not in documented]
    if missing:
        problems.append(f"Parameters{where} does not name {missing}")
    returns, yields = _body_returns_value(func)
    if yields:
        if not (doc["Yields"] or doc["Returns"]):
            problems.append("generator without a Yields section")
    elif (returns or _annotated_return(func)) and not doc["Returns"]:
        problems.append("returns a value but has no Returns section")


@pytest.mark.parametrize(("qualname", "obj", "kind"), OBJECTS, ids=[o[0] for o in OBJECTS])
def test_public_docstring(qualname, obj, kind):
    text = _own_docstring(obj, kind)
    assert text and text.strip(), f"{qualname} has no docstring"
    if kind == "property":
        return
    problems: list[str] = []
    if kind == "class":
        init = vars(obj).get("__init__")
        if init is not None and inspect.isfunction(init) and not _generated_init(obj):
            doc = FunctionDoc(init, doc=text)
            documented = _documented_names(doc, "Parameters") | _documented_names(doc, "Other Parameters")
            missing = [name for name in _argument_names(init) if name not in documented]
            if missing:
                problems.append(f"class Parameters does not name the __init__ arguments {missing}")
    else:
        _check_function(obj, problems)
    assert not problems, f"{qualname}: " + "; ".join(problems)


def _own_docstring(obj, kind: str) -> str | None:
    """The docstring written on ``obj`` itself: not inherited, not the ``Name(field, ...)`` signature
    that dataclass and NamedTuple write for an undocumented class."""
    if kind != "class":
        return inspect.cleandoc(obj.__doc__) if obj.__doc__ else None
    text = vars(obj).get("__doc__")
    if not text or text.startswith(f"{obj.__name__}("):
        return None
    return inspect.cleandoc(text)


def _generated_init(cls) -> bool:
    """True when ``__init__`` was written by the dataclass or NamedTuple machinery, not in the module."""
    init = vars(cls)["__init__"]
    module_file = inspect.getsourcefile(inspect.getmodule(cls))
    return init.__code__.co_filename != module_file


def test_modules_have_members():
    """Every listed module is walked (a typo in DOCUMENTED_MODULES would check nothing)."""
    walked = {
        module
        for module in DOCUMENTED_MODULES
        for qualname, _, _ in OBJECTS
        if qualname.startswith(module + ".")
    }
    empty = [m for m in DOCUMENTED_MODULES if m not in walked]
    assert not empty, f"no public members found in {empty}"
