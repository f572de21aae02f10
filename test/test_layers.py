"""The layering of ``ptos_servo`` and ``ptos_sim``: who may import whom, and no import circle.

Every module of both packages is parsed (:mod:`ast`, nothing is imported) and every import
statement read, also those inside functions and under ``if TYPE_CHECKING``, and
``importlib.import_module`` of a literal name. Two rules:

* each import goes from a unit to the same unit or to one :data:`LAYERS` lets it import (a
  unit is a subpackage such as ``ptos_servo.core``, a top-level module such as
  ``ptos_servo.errors``, or ``ptos_sim``; a module belongs to the longest unit that prefixes
  its name); the table itself has no circle, so a permitted import never points back up;
* no circle among modules, the units' own modules included (an import of ``a.b.c`` also
  runs ``a`` and ``a.b``).

A new package gets a row in :data:`LAYERS` (what it may import) before its first module
passes. :data:`ROS_UNITS` are the units that may import ROS (rclpy, messages); the others
are pure (``test_core_no_rclpy`` checks the same at import time).
"""

from __future__ import annotations

import ast
from pathlib import Path
from typing import Iterable, Mapping

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("ptos_servo", "ptos_sim")

_BASE = {"ptos_servo.errors", "ptos_servo.validation"}
#: The units and what each may import besides itself, from the ground up.
LAYERS: dict[str, set[str]] = {
    # the ground: errors, checks of values, parameter files, the workspace's paths
    "ptos_servo": set(),  # the package face (__version__)
    "ptos_servo.errors": set(),
    "ptos_servo.validation": {"ptos_servo.errors"},
    "ptos_servo.paramfile": {"ptos_servo.errors"},
    "ptos_servo.workspace": set(),
    "ptos_servo.processes": {"ptos_servo.workspace"},
    "ptos_servo.setpoints": _BASE,
    "ptos_servo.supervision": _BASE,
    # the motor simulator, pure; beside it the control core, pure and without a plant
    "ptos_sim": _BASE | {"ptos_servo.paramfile"},
    "ptos_servo.core": _BASE | {"ptos_servo.paramfile"},
    "ptos_servo.bag": _BASE | {"ptos_servo"},
    "ptos_servo.diagnostics": {"ptos_servo.core"},  # the drive's health rules (mode names)
    # the CANopen master's pure layers (CiA 402 profile, units, start-up, the cycle), and
    # the emulated CiA 402 drive on the simulator's motor, speaking the master's profile
    "ptos_servo.canopen": _BASE | {"ptos_servo.diagnostics"},  # the levels of its /diagnostics
    "ptos_sim.canopen": _BASE | {"ptos_sim", "ptos_servo.canopen"},
    # above the core: the drive (faults, limits, moves) and the closed loop on a plant
    "ptos_servo.drive": _BASE | {"ptos_servo.core", "ptos_servo.supervision"},
    "ptos_servo.closedloop": _BASE | {"ptos_servo.core", "ptos_sim", "ptos_servo.workspace"},
    "ptos_servo.analysis": _BASE | {"ptos_servo.bag", "ptos_servo.core", "ptos_servo.drive"},
    "ptos_servo.tuning": _BASE | {"ptos_servo.core", "ptos_servo.closedloop", "ptos_servo.paramfile"},
    "ptos_servo.paramdoc": _BASE | {"ptos_servo.core", "ptos_servo.drive", "ptos_servo.supervision",
                                    "ptos_sim"},
    # the demo's campaigns (pure; they start `ptos` processes, they import no node; the
    # simulator's fault bits judge its cases)
    "ptos_servo.demo": _BASE | {"ptos_servo.analysis", "ptos_servo.canopen", "ptos_sim.canopen",
                                "ptos_sim",
                                "ptos_servo.core", "ptos_servo.drive",
                                "ptos_servo.paramfile", "ptos_servo.processes",
                                "ptos_servo.supervision", "ptos_servo.tuning",
                                "ptos_servo.workspace"},
    # the ROS nodes: thin wiring of the pure units to topics, parameters and timers (the
    # fault injector's parameters are the demo's)
    "ptos_servo.nodes": _BASE | {"ptos_servo.bag", "ptos_servo.canopen", "ptos_sim.canopen",
                                 "ptos_servo.core", "ptos_servo.demo",
                                 "ptos_servo.diagnostics", "ptos_servo.drive",
                                 "ptos_servo.paramdoc", "ptos_servo.paramfile",
                                 "ptos_servo.supervision", "ptos_sim"},
    # the command line: may import every unit
    "ptos_servo.cli": {"*"},
}
#: Units that are one module, not a prefix (``ptos_servo`` is the face, not its subpackages).
FACES = {"ptos_servo"}
#: Units that may import ROS 2 (rclpy, message packages): the nodes, the command line (in
#: its handlers) and the bag decoder (rclpy's deserializer, lazily).
ROS_UNITS = {"ptos_servo.nodes", "ptos_servo.cli", "ptos_servo.bag"}
#: Top-level modules that are ROS 2 besides ``*_msgs`` packages.
ROS_MODULES = {"rclpy", "rcl_interfaces", "builtin_interfaces", "std_srvs", "rosidl_runtime_py"}


def module_sources(root: Path = ROOT) -> dict[str, str]:
    """Dotted module name -> source of every module of :data:`PACKAGES` under ``root``."""
    out = {}
    for package in PACKAGES:
        for path in sorted((root / package).rglob("*.py")):
            parts = path.relative_to(root).with_suffix("").parts
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join(parts)] = path.read_text(encoding="utf-8")
    return out


def imported_names(module: str, source: str, is_package: bool) -> set[str]:
    """Every dotted name ``module`` imports (``from a import b``: ``a.b`` and ``a``)."""
    names: set[str] = set()
    package = module if is_package else module.rpartition(".")[0]
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[:len(package.split(".")) - node.level + 1]
                base = ".".join([*anchor, base] if base else anchor)
            names.add(base)
            names.update(f"{base}.{alias.name}" for alias in node.names)
        elif (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
              and node.func.attr == "import_module" and node.args
              and isinstance(node.args[0], ast.Constant) and isinstance(node.args[0].value, str)):
            names.add(node.args[0].value)
    return names


def import_graph(sources: Mapping[str, str]) -> dict[str, set[str]]:
    """Module -> the modules of ``sources`` it imports, explicitly (parents not added)."""
    packages = {m for m in sources if any(other.startswith(m + ".") for other in sources)}
    graph: dict[str, set[str]] = {}
    for module, source in sources.items():
        targets = {name for name in imported_names(module, source, module in packages)
                   if name in sources}
        graph[module] = targets - {module}
    return graph


def external_imports(sources: Mapping[str, str]) -> dict[str, set[str]]:
    """Module -> the top-level names it imports from outside ``sources``."""
    packages = {m for m in sources if any(other.startswith(m + ".") for other in sources)}
    tops = {m.split(".")[0] for m in sources}
    return {module: {name.split(".")[0] for name in imported_names(module, source, module in packages)}
            - tops - {""} for module, source in sources.items()}


def unit_of(module: str, layers: Mapping[str, set[str]] = LAYERS) -> str | None:
    """The longest unit of ``layers`` that is ``module`` or a package of it (a unit of
    :data:`FACES` is its one module only)."""
    parts = module.split(".")
    for n in range(len(parts), 0, -1):
        unit = ".".join(parts[:n])
        if unit in layers and (unit == module or unit not in FACES):
            return unit
    return None


def upward_imports(graph: Mapping[str, set[str]],
                   layers: Mapping[str, set[str]] = LAYERS) -> list[str]:
    """Every import the table does not permit, as ``module -> module (unit -> unit)``; a
    module in no unit is reported too."""
    bad = []
    for module, targets in sorted(graph.items()):
        unit = unit_of(module, layers)
        if unit is None:
            bad.append(f"{module}: in no unit of the table (add a row)")
            continue
        for target in sorted(targets):
            other = unit_of(target, layers)
            if other != unit and "*" not in layers[unit] and other not in layers[unit]:
                bad.append(f"{module} -> {target} ({unit} -> {other})")
    return bad


def circles(graph: Mapping[str, Iterable[str]]) -> list[list[str]]:
    """The strongly connected sets of two or more nodes (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []
    counter = 0

    def visit(start: str) -> None:  # iterative: deep graphs do not hit the recursion limit
        nonlocal counter
        work = [(start, iter(sorted(graph.get(start, ()))))]
        index[start] = low[start] = counter
        counter += 1
        stack.append(start)
        on_stack.add(start)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is not None:
                if child not in index:
                    index[child] = low[child] = counter
                    counter += 1
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(graph.get(child, ())))))
                elif child in on_stack:
                    low[node] = min(low[node], index[child])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                members = []
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    members.append(member)
                    if member == node:
                        break
                if len(members) > 1:
                    found.append(sorted(members))

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return found


def with_parents(graph: Mapping[str, set[str]]) -> dict[str, set[str]]:
    """``graph`` with an edge to every package of each target (importing ``a.b.c`` runs
    ``a/__init__`` and ``a/b/__init__``), where the package is a node of the graph."""
    out = {}
    for module, targets in graph.items():
        extended = set(targets)
        for target in targets:
            parts = target.split(".")
            extended.update(p for p in (".".join(parts[:n]) for n in range(1, len(parts)))
                            if p in graph and not module.startswith(p + ".") and p != module)
        out[module] = extended
    return out


def is_ros(name: str) -> bool:
    return name in ROS_MODULES or name.endswith("_msgs")


# --- the package ------------------------------------------------------------------------

SOURCES = module_sources()
GRAPH = import_graph(SOURCES)


def test_the_parse_sees_the_package() -> None:
    assert {"ptos_servo.core.controller", "ptos_servo.closedloop.simulate", "ptos_sim.pmsm",
            "ptos_servo.nodes.controller", "ptos_servo.cli.main"} <= set(SOURCES)
    assert "ptos_servo.core.params" in GRAPH["ptos_servo.core.controller"]
    # an import inside a function counts (the CLI imports its nodes lazily)
    assert any(t.startswith("ptos_servo.nodes.") for t in GRAPH["ptos_servo.cli.run"] | GRAPH["ptos_servo.cli.record"])


def test_the_table_is_a_layering() -> None:
    assert not circles({unit: allowed - {"*"} for unit, allowed in LAYERS.items()})
    assert all(other in LAYERS for allowed in LAYERS.values() for other in allowed - {"*"})


def test_every_import_is_permitted_by_the_table() -> None:
    assert upward_imports(GRAPH) == []


def test_no_import_circle_among_modules() -> None:
    assert circles(with_parents(GRAPH)) == []


def test_only_the_ros_units_import_ros() -> None:
    found = {module: sorted(filter(is_ros, names)) for module, names in external_imports(SOURCES).items()
             if unit_of(module) not in ROS_UNITS}
    assert {m: names for m, names in found.items() if names} == {}
    assert any(filter(is_ros, external_imports(SOURCES)["ptos_servo.nodes.controller"]))


def test_core_is_the_law_without_a_plant() -> None:
    core = [m for m in GRAPH if unit_of(m) == "ptos_servo.core"]
    assert {unit_of(t) for m in core for t in GRAPH[m]} <= LAYERS["ptos_servo.core"] | {"ptos_servo.core"}
    assert "ptos_sim" not in LAYERS["ptos_servo.core"]


# --- the checks fail where they must ----------------------------------------------------

def test_a_circle_is_found_also_through_a_function_level_import() -> None:
    sources = {
        "pkg": "",
        "pkg.a": "from pkg.b import f\n",
        "pkg.b": "def f():\n    from pkg.c import g\n    return g\n",
        "pkg.c": "import pkg.a\n",
        "pkg.d": "from pkg import a\n",
    }
    graph = import_graph(sources)
    assert graph["pkg.d"] == {"pkg", "pkg.a"}
    assert circles(graph) == [["pkg.a", "pkg.b", "pkg.c"]]
    assert circles(import_graph({**sources, "pkg.c": "import math\n"})) == []


def test_a_circle_through_a_package_face_is_found() -> None:
    sources = {"pkg": "", "pkg.sub": "from pkg.sub import x\n", "pkg.sub.x": "import pkg.z\n",
               "pkg.sub.w": "", "pkg.z": ""}
    assert circles(with_parents(import_graph(sources))) == []
    # pkg.z -> pkg.sub.w runs pkg/sub/__init__, which imports pkg.sub.x -> pkg.z
    sources["pkg.z"] = "from pkg.sub.w import q\n"
    assert circles(import_graph(sources)) == []
    assert circles(with_parents(import_graph(sources))) == [["pkg.sub", "pkg.sub.x", "pkg.z"]]


def test_an_upward_import_is_reported() -> None:
    layers = {"low": set(), "high": {"low"}}
    graph = import_graph({"low": "", "low.a": "def f():\n    import high.b\n", "high": "",
                          "high.b": "from low.a import f\n", "other.c": ""})
    assert upward_imports(graph, layers) == ["low.a -> high.b (low -> high)",
                                             "other.c: in no unit of the table (add a row)"]
    graph["low.a"] = set()
    assert upward_imports({m: t for m, t in graph.items() if m != "other.c"}, layers) == []


def test_relative_imports_are_resolved() -> None:
    graph = import_graph({"pkg": "", "pkg.sub": "", "pkg.sub.a": "from . import b\nfrom ..c import d\n",
                          "pkg.sub.b": "", "pkg.c": ""})
    assert graph["pkg.sub.a"] == {"pkg.sub", "pkg.sub.b", "pkg.c"}
