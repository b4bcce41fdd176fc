"""netpen's layers point one way: each module imports only from its own layer and those below.

From the bottom up (the units are the top-level modules and packages of ``src/netpen``):

1. **shared**: ``_jit``, ``_extras``, ``frames``, ``dvl_geometry``, ``messages``,
   ``vehicle_config``: conventions, the messages that cross the world/brain boundary and the
   vehicle file. They import only each other.
2. **parts**, side by side, each seeing only the shared layer:

   * the **brain** (``brain``): the GNC stack (``tests/test_boundary.py`` also checks that what
     crosses its boundary carries no truth);
   * the **payload** (``vision``, ``inspection``): it sees camera images and the brain's
     readings, never the world's truth;
   * the **drivers** (``devices``): the real protocols, neither the brain nor the world;
   * the **world** (``world``): the simulated truth.

3. **schema**: ``scenario``, ``scenario_reference``, ``schema_errors``, ``operator_input``,
   ``operator_limits``, ``metric_info``: the scenario, what its settings and metrics mean and
   the checks of an operator's command. It reads the brain's own tables (the commands, the
   allocator's authority) and nothing of the world, the drivers or the runners.
4. **runners**: ``sim``, ``sil``, ``live``, ``console``, ``report``, ``export``, ``study``,
   ``cli``, ``_entry``, ``__main__`` and the package itself (its lazy library API). They put
   the layers below together and call each other (a run writes its report, ``sil`` and the
   simulator share ArduSub's mixer), except that the console, a viewer the live runner
   attaches, starts no run, and only the command line runs the studies.

Every import counts, a function's lazy one included. Nothing in ``src`` imports the
repository's ``benchmarks`` or ``tests``.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import netpen

SRC = Path(netpen.__file__).parent

SHARED = ("_jit", "_extras", "frames", "dvl_geometry", "messages", "vehicle_config")
BRAIN = ("brain",)
PAYLOAD = ("vision", "inspection")
DRIVERS = ("devices",)
WORLD = ("world",)
SCHEMA = (
    "scenario",
    "scenario_reference",
    "schema_errors",
    "operator_input",
    "operator_limits",
    "metric_info",
)
RUNNERS = ("sim", "sil", "live", "console", "report", "export", "study", "cli", "_entry", "__main__", "")
CONSOLE = ("console",)
STUDY_CALLERS = ("study", "cli")  # the studies themselves, and the command line that runs them
OUTSIDE_THE_PACKAGE = ("benchmarks", "tests")


def _module_name(path: Path) -> str:
    """``netpen.a.b`` for ``src/netpen/a/b.py`` (``netpen.a`` for its ``__init__.py``)."""
    parts = ["netpen", *path.relative_to(SRC).with_suffix("").parts]
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _unit(module: str) -> str:
    """The top-level module or package a netpen module belongs to ("" for the package itself)."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def _resolve(node: ast.ImportFrom, module: str, is_package: bool) -> list[str]:
    """The modules a ``from ... import ...`` names (``from netpen import x`` names ``netpen.x``)."""
    if node.level:
        base = module.split(".")
        base = base[: len(base) - node.level + (1 if is_package else 0)]
        target = ".".join(base + ([node.module] if node.module else []))
    else:
        target = node.module or ""
    if target == "netpen" or (node.level and not node.module):
        return [f"{target}.{a.name}" for a in node.names]
    return [target]


def _imports(path: Path) -> list[tuple[int, str]]:
    """(line, imported module) for every import of a file, at any depth (lazy ones included)."""
    module = _module_name(path)
    found = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            found += [(node.lineno, m) for m in _resolve(node, module, path.name == "__init__.py")]
    return found


def _netpen_imports(path: Path) -> list[tuple[int, str]]:
    """The imports of netpen's own modules, as (line, module)."""
    return [(line, m) for line, m in _imports(path) if m == "netpen" or m.startswith("netpen.")]


def _files(units: tuple[str, ...]) -> list[Path]:
    """The source files of the given units."""
    return [p for p in sorted(SRC.rglob("*.py")) if _unit(_module_name(p)) in units]


def _offences(units: tuple[str, ...], allowed: tuple[str, ...]) -> list[str]:
    """``file:line imports module`` for each import of netpen by ``units`` outside ``allowed``."""
    return [
        f"{path.relative_to(SRC.parent)}:{line} imports {m}"
        for path in _files(units)
        for line, m in _netpen_imports(path)
        if _unit(m) not in allowed
    ]


def _units() -> set[str]:
    """Every top-level module and package of ``src/netpen``."""
    return {_unit(_module_name(p)) for p in SRC.rglob("*.py")}


def test_every_module_has_a_layer():
    """A new top-level module or package is placed in a layer before anything can check it."""
    placed = {*SHARED, *BRAIN, *PAYLOAD, *DRIVERS, *WORLD, *SCHEMA, *RUNNERS}
    unplaced = sorted(_units() - placed)
    assert not unplaced, f"in no layer of tests/test_layers.py: {['netpen.' + u for u in unplaced]}"


def test_shared_modules_import_only_each_other():
    offences = _offences(SHARED, SHARED)
    assert not offences, "a shared module imports above its layer:\n" + "\n".join(offences)


def test_brain_imports_only_the_shared_layer():
    offences = _offences(BRAIN, (*SHARED, *BRAIN))
    assert not offences, "the brain imports beyond the shared layer:\n" + "\n".join(offences)


def test_payload_sees_only_images_and_the_shared_layer():
    """The payload works on what a camera delivers: no world, no simulator."""
    offences = _offences(PAYLOAD, (*SHARED, *PAYLOAD))
    assert not offences, "the payload imports beyond the shared layer:\n" + "\n".join(offences)


def test_drivers_import_no_brain_world_or_simulator():
    offences = _offences(DRIVERS, (*SHARED, *DRIVERS))
    assert not offences, "a driver imports beyond the shared layer:\n" + "\n".join(offences)


def test_world_imports_only_the_shared_layer():
    offences = _offences(WORLD, (*SHARED, *WORLD))
    assert not offences, "the world imports beyond the shared layer:\n" + "\n".join(offences)


def test_schema_imports_nothing_from_the_runners():
    """The schema sits on the brain and the shared layer: no runner, no world, no driver."""
    offences = _offences(SCHEMA, (*SHARED, *BRAIN, *SCHEMA))
    assert not offences, "the schema imports above its layer:\n" + "\n".join(offences)


def test_the_console_starts_no_run():
    """The console is a viewer the live runner attaches; it starts neither ``sil`` nor a run."""
    starters = ("sim", "sil", "live", "study", "cli")
    offences = _offences(CONSOLE, tuple(_units() - set(starters)))
    assert not offences, "the console imports a runner:\n" + "\n".join(offences)


def test_only_the_command_line_runs_the_studies():
    product = tuple(_units() - set(STUDY_CALLERS))
    offences = _offences(product, tuple(_units() - {"study"}))
    assert not offences, "the product imports the studies:\n" + "\n".join(offences)


def test_nothing_in_the_package_imports_the_repository():
    offences = [
        f"{path.relative_to(SRC.parent)}:{line} imports {m}"
        for path in sorted(SRC.rglob("*.py"))
        for line, m in _imports(path)
        if m.split(".")[0] in OUTSIDE_THE_PACKAGE
    ]
    assert not offences, "the package imports the repository's scripts:\n" + "\n".join(offences)


def _unit_graph() -> dict[str, dict[str, str]]:
    """unit -> {imported unit: the first ``file:line imports module`` that makes the edge}."""
    graph: dict[str, dict[str, str]] = {}
    for path in sorted(SRC.rglob("*.py")):
        unit = _unit(_module_name(path))
        edges = graph.setdefault(unit, {})
        for line, m in _netpen_imports(path):
            if _unit(m) != unit:
                edges.setdefault(_unit(m), f"{path.relative_to(SRC.parent)}:{line} imports {m}")
    return graph


def _cycles(graph: dict[str, dict[str, str]]) -> list[list[str]]:
    """The strongly connected components with more than one unit (Tarjan's algorithm)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph.get(v, {}):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def test_no_import_cycle_below_the_runners():
    """Two units below the runners never import each other, directly or round a loop.

    The layer tests catch a cycle that crosses layers; this one also catches one inside a layer
    (the schema's modules among themselves, the payload's two packages).
    """
    graph = _unit_graph()
    bad = [c for c in _cycles(graph) if set(c) - set(RUNNERS)]
    lines = [
        f"netpen.{a} -> netpen.{b}: {graph[a][b]}" for c in bad for a in c for b in c if b in graph.get(a, {})
    ]
    assert not bad, "import cycles " + str(bad) + ":\n" + "\n".join(lines)


@pytest.mark.parametrize(
    ("source", "expected"),
    [
        ("import netpen.world.nets\n", ["netpen.world.nets"]),
        ("from netpen import metric_info\n", ["netpen.metric_info"]),
        ("def f():\n    from netpen.sim.verdict import run_verdict\n", ["netpen.sim.verdict"]),
        ("from . import holes\n", ["netpen.vision.holes"]),
        ("from .holes import analyse\n", ["netpen.vision.holes"]),
    ],
)
def test_the_scan_sees_every_form_of_import(tmp_path, monkeypatch, source, expected):
    """Absolute, ``from netpen import``, lazy (in a function) and relative imports all count."""
    package = tmp_path / "netpen" / "vision"
    package.mkdir(parents=True)
    (package / "probe.py").write_text(source)
    monkeypatch.setitem(globals(), "SRC", tmp_path / "netpen")
    assert [m for _, m in _imports(package / "probe.py")] == expected
