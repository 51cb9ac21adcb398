"""The workspace's import layers (design.md, "Dependencies point one way"), read from the source.

Every module of every workspace Python package (each ``ros_ws/src/*/setup.py`` folder) imports
in a fresh interpreter; the direction of the dependencies holds (description <- planner,
description <- simulator, description <- referee; ROS only in ``pregrasp_planner.nodes``); and
no two modules of ``pregrasp_planner`` import each other in a circle. Imports are read from
each file's AST, wherever they stand (inside functions and ``if TYPE_CHECKING:`` blocks too:
a type-only import is still a dependency of the module's meaning).
"""
from __future__ import annotations

import ast
import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import pytest

REPO_ROOT = Path(__file__).resolve().parents[2]
SRC = REPO_ROOT / "ros_ws" / "src"


@dataclass(frozen=True)
class Module:
    """One module of a workspace package and the absolute module names its file imports."""

    name: str          # dotted, e.g. "pregrasp_planner.planners.reach.planner"
    path: Path
    is_package: bool   # an __init__.py
    imports: frozenset[str]


def _imported_names(tree: ast.AST, name: str, is_package: bool) -> set[str]:
    """Absolute names imported anywhere in a module: ``import a.b`` gives "a.b", ``from a
    import b`` gives "a.b" (b: a submodule, or a name defined in a), ``from a import *`` gives
    "a"; relative imports are resolved."""
    package = name if is_package else name.rpartition(".")[0]
    out: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                parts = package.split(".")
                base = ".".join(parts[:len(parts) - node.level + 1])
                source = f"{base}.{node.module}" if node.module else base
            else:
                source = node.module or ""
            out.update(source if alias.name == "*" else f"{source}.{alias.name}"
                       for alias in node.names)
    return out


def _workspace_modules() -> dict[str, Module]:
    modules: dict[str, Module] = {}
    for setup in sorted(SRC.glob("*/setup.py")):
        for init in sorted(setup.parent.glob("*/__init__.py")):
            top = init.parent
            for path in sorted(top.rglob("*.py")):
                rel = path.relative_to(top.parent).with_suffix("")
                is_package = rel.name == "__init__"
                name = ".".join(rel.parts[:-1] if is_package else rel.parts)
                tree = ast.parse(path.read_text(), filename=str(path))
                modules[name] = Module(name, path, is_package,
                                       frozenset(_imported_names(tree, name, is_package)))
    return modules


MODULES = _workspace_modules()
PACKAGES = sorted({m.split(".")[0] for m in MODULES})


def _top(name: str) -> str:
    return name.split(".")[0]


def _is_ros(top: str) -> bool:
    """rclpy, the ROS client/interface libraries and message packages, and the workspace
    packages that are ROS code themselves (they import rclpy)."""
    return (top in ("rclpy", "rosidl_runtime_py", "rosbag2_py", "launch", "launch_ros")
            or top.startswith("rcl") or top.endswith(("_msgs", "_srvs", "_interfaces"))
            or top in ROS_WORKSPACE_PACKAGES)


ROS_WORKSPACE_PACKAGES = frozenset(
    _top(m.name) for m in MODULES.values() if any(_top(i) == "rclpy" for i in m.imports))


def _violations(package: str, forbidden: Callable[[str], bool], *,
                exempt: str | None = None) -> list[str]:
    """'module imports name' for every import of `package`'s modules (outside the `exempt`
    subpackage) whose top-level package `forbidden(top)` rejects."""
    out = []
    for m in MODULES.values():
        if _top(m.name) != package or (exempt and (m.name + ".").startswith(exempt + ".")):
            continue
        out += [f"{m.name} imports {i}" for i in sorted(m.imports)
                if _top(i) != package and forbidden(_top(i))]
    return out


def test_the_workspace_packages_are_found() -> None:
    assert {"wam_description", "pregrasp_planner", "wam_sim", "pregrasp_referee"} <= set(PACKAGES)
    assert "pregrasp_planner.planners.reach.planner" in MODULES


def test_every_module_imports_in_a_fresh_interpreter() -> None:
    # One interpreter that is not this test process (which has imported much already),
    # importing every module in turn and reporting each failure with its last line.
    code = ("import importlib, sys, traceback\n"
            "failed = []\n"
            "for name in sys.argv[1:]:\n"
            "    try:\n"
            "        importlib.import_module(name)\n"
            "    except BaseException:\n"
            "        failed.append(f'{name}: ' + traceback.format_exc().strip().splitlines()[-1])\n"
            "print('\\n'.join(failed))\n"
            "sys.exit(1 if failed else 0)\n")
    run = subprocess.run([sys.executable, "-c", code, *sorted(MODULES)], capture_output=True,
                         text=True, timeout=300, cwd=REPO_ROOT,
                         env=dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path)))
    assert run.returncode == 0, f"modules that do not import:\n{run.stdout}{run.stderr[-2000:]}"


def test_wam_description_depends_on_no_other_workspace_package_and_no_ros() -> None:
    others = set(PACKAGES) - {"wam_description"}
    assert _violations("wam_description", lambda top: top in others or _is_ros(top)) == []


def test_the_planner_imports_ros_only_in_its_nodes_and_never_the_simulator() -> None:
    assert _violations("pregrasp_planner", lambda top: top == "wam_sim") == []
    assert _violations("pregrasp_planner", _is_ros, exempt="pregrasp_planner.nodes") == []


def test_the_simulator_does_not_import_the_planner() -> None:
    assert _violations("wam_sim", lambda top: top == "pregrasp_planner") == []


def test_the_referee_imports_neither_planner_nor_simulator_nor_ros() -> None:
    banned = {"pregrasp_planner", "wam_sim"}
    assert _violations("pregrasp_referee", lambda top: top in banned or _is_ros(top)) == []


def _module_graph(package: str) -> dict[str, set[str]]:
    """Module -> the modules of `package` it imports (an imported name that is not a module,
    such as a function, stands for the module or package ``__init__`` that defines it)."""
    graph: dict[str, set[str]] = {}
    for m in MODULES.values():
        if _top(m.name) != package:
            continue
        targets = set()
        for i in m.imports:
            if _top(i) != package:
                continue
            while i not in MODULES:
                i = i.rpartition(".")[0]
            if i != m.name:
                targets.add(i)
        graph[m.name] = targets
    return graph


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """One cycle (a -> b -> ... -> a) per strongly connected component of more than one module
    (Tarjan's algorithm, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    on_stack: set[str] = set()
    stack: list[str] = []
    components: list[list[str]] = []
    for root in sorted(graph):
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            v, children = work[-1]
            w = next(children, None)
            if w is not None:
                if w not in index:
                    index[w] = low[w] = len(index)
                    stack.append(w)
                    on_stack.add(w)
                    work.append((w, iter(sorted(graph[w]))))
                elif w in on_stack:
                    low[v] = min(low[v], index[w])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                component = []
                while True:
                    w = stack.pop()
                    on_stack.discard(w)
                    component.append(w)
                    if w == v:
                        break
                if len(component) > 1:
                    components.append(sorted(component))
    return [_a_cycle_in(graph, set(c)) for c in components]


def _a_cycle_in(graph: dict[str, set[str]], component: set[str]) -> list[str]:
    """The shortest cycle through the component's first module (breadth-first search)."""
    start = min(component)
    parent: dict[str, str] = {}
    frontier = [start]
    while frontier:
        nxt = []
        for v in frontier:
            for w in sorted(graph[v] & component):
                if w == start:
                    path = [v]
                    while path[-1] != start:
                        path.append(parent[path[-1]])
                    return list(reversed(path)) + [start]
                if w not in parent:
                    parent[w] = v
                    nxt.append(w)
        frontier = nxt
    raise AssertionError(f"no cycle in the component {sorted(component)}")


def test_cycle_finder_names_the_cycle() -> None:
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a", "d"}, "d": set(), "e": {"e2"}, "e2": {"e"}}
    assert _cycles(graph) == [["a", "b", "c", "a"], ["e", "e2", "e"]]
    assert _cycles({"a": {"b"}, "b": set()}) == []


@pytest.mark.parametrize("package", ["pregrasp_planner"])
def test_no_import_cycle_between_modules(package: str) -> None:
    cycles = _cycles(_module_graph(package))
    assert not cycles, "import cycles:\n" + "\n".join(" -> ".join(c) for c in cycles)
