"""The house rules of docs/architecture.md, read from the sources (no import is executed).

Who may import whom (package by package, counting imports inside functions), no import cycle
among the project's modules, and the size limits: a class <= 400 lines, a function <= 80, a
module <= 600."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SOURCES = (ROOT / "src", ROOT / "sitl")

#: The packages each package may import (besides itself); docs/architecture.md draws the same.
ALLOWED: dict[str, set[str]] = {
    "core": set(),
    "model": {"core"},
    "wire": {"core"},
    "analysis": {"core"},
    "autopilots": {"core", "model"},
    "conditions": {"core", "model"},
    "control": {"core", "model", "autopilots"},
    "logs": {"core", "wire", "analysis"},
    "sim": {"core", "model", "autopilots", "conditions", "control", "analysis"},
    "batch": {"core", "model", "conditions", "control", "analysis", "sim"},
    "campaign": {"core", "model", "conditions", "control", "analysis", "sim", "batch"},
    "tune": {"core", "conditions", "batch", "campaign"},
    "offboard": {"core", "model", "wire", "autopilots", "control", "sim", "analysis"},
    "smc_sitl": {"core", "model", "wire", "autopilots", "conditions", "sim"},
    "identify": {"core", "wire", "logs", "autopilots"},
    "cli": {"core", "model", "wire", "autopilots", "conditions", "control", "analysis", "logs",
            "sim", "batch", "campaign", "offboard", "smc_sitl", "identify", "tune"},
}
MAX_CLASS, MAX_FUNCTION, MAX_MODULE = 400, 80, 600


def _modules() -> dict[str, tuple[Path, bool]]:
    """Dotted module name -> (file, is a package's __init__)."""
    out = {}
    for root in SOURCES:
        for path in root.rglob("*.py"):
            parts = list(path.relative_to(root).with_suffix("").parts)
            is_pkg = parts[-1] == "__init__"
            out[".".join(parts[:-1] if is_pkg else parts)] = (path, is_pkg)
    return out


MODULES = _modules()


def _resolve(name: str) -> str | None:
    """The longest prefix of ``name`` that is one of the project's modules."""
    while name:
        if name in MODULES:
            return name
        name = name.rpartition(".")[0]
    return None


def _imports(module: str) -> set[str]:
    """The project's modules that ``module`` imports, anywhere in its body."""
    path, is_pkg = MODULES[module]
    package = module if is_pkg else module.rpartition(".")[0]
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found.update(r for a in node.names if (r := _resolve(a.name)))
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                head = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join(head + ([node.module] if node.module else []))
            for a in node.names:
                r = _resolve(f"{base}.{a.name}") or _resolve(base)
                if r:
                    found.add(r)
    found.discard(module)
    return found


GRAPH = {m: _imports(m) for m in MODULES}


def _package(module: str) -> str:
    parts = module.split(".")
    return parts[0] if parts[0] == "smc_sitl" or len(parts) == 1 else parts[1]


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan, iteratively)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []
    for start in graph:
        if start in index:
            continue
        work = [(start, iter(sorted(graph[start])))]
        index[start] = low[start] = len(index)
        stack.append(start)
        on_stack.add(start)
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
                    found.append(sorted(component))
    return found


def test_the_checker_sees_imports_inside_functions_and_cycles() -> None:
    """GIVEN the project's own graph THEN imports it must see are seen (a checker that saw
    nothing would pass every rule below)."""
    assert "smc_offboard.core.params" in GRAPH["smc_offboard.sim.loop"]
    assert len(GRAPH) > 100 and sum(map(len, GRAPH.values())) > 300


def test_the_cycle_finder_finds_cycles() -> None:
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a", "d"}, "d": set(), "e": {"e2"}, "e2": {"e"}}
    assert sorted(_cycles(graph)) == [["a", "b", "c"], ["e", "e2"]]
    assert _cycles({"a": {"b"}, "b": set()}) == []


def test_no_import_cycle() -> None:
    assert _cycles(GRAPH) == []


def test_each_package_imports_only_what_the_architecture_allows() -> None:
    wrong = sorted(f"{m} imports {d}" for m, deps in GRAPH.items() for d in deps
                   if _package(d) != _package(m)
                   and _package(d) not in ALLOWED.get(_package(m), set()))
    assert wrong == []
    assert {_package(m) for m in MODULES} - {"smc_offboard"} == set(ALLOWED)


def test_the_flight_controller_does_not_know_its_client() -> None:
    """Nothing under sitl/ imports the offboard client or our control laws."""
    assert sorted(d for m, deps in GRAPH.items() if m.startswith("smc_sitl") for d in deps
                  if d.startswith(("smc_offboard.offboard", "smc_offboard.control"))) == []


#: Modules that do I/O (sockets, clocks, files, YAML, plots, MAVLink): no law imports one.
IO_MODULES = {"socket", "time", "os", "io", "pathlib", "subprocess", "threading", "yaml",
              "matplotlib", "pymavlink", "asyncio", "select"}


def _external(module: str) -> set[str]:
    """The top-level names of the modules outside the project that ``module`` imports."""
    found = set()
    for node in ast.walk(ast.parse(MODULES[module][0].read_text())):
        names = ([a.name for a in node.names] if isinstance(node, ast.Import) else
                 [node.module] if isinstance(node, ast.ImportFrom) and not node.level
                 and node.module else [])
        found.update(n.split(".")[0] for n in names if not _resolve(n))
    return found


def test_laws_and_the_plant_do_no_io() -> None:
    """The laws, the autopilots' controllers and the plant are pure: no I/O module."""
    assert {m: _external(m) & IO_MODULES for m in MODULES
            if _package(m) in ("control", "autopilots", "model")
            and _external(m) & IO_MODULES} == {}
    assert "time" in _external("smc_offboard.sim.loop") | _external("smc_sitl.clock")


def _over(text: str, kind: str) -> list[str]:
    """The classes, functions (``kind``) or the module of source ``text`` over their limit."""
    lines = len(text.splitlines())
    if kind == "module":
        return [f"{lines} lines"] if lines > MAX_MODULE else []
    types = (ast.ClassDef,) if kind == "class" else (ast.FunctionDef, ast.AsyncFunctionDef)
    limit = MAX_CLASS if kind == "class" else MAX_FUNCTION
    return [f"{n.name}: {n.end_lineno - n.lineno + 1} lines" for n in ast.walk(ast.parse(text))
            if isinstance(n, types) and n.end_lineno - n.lineno + 1 > limit]


def test_the_size_checker_counts_lines_as_the_limits_mean() -> None:
    """GIVEN a function of 81 lines in a class of 401 THEN both are over; 80 and 400 are not."""
    def source(body: int, pad: int) -> str:
        return ("class A:\n    def f(self):\n" + "        x = 1\n" * (body - 1)
                + "    y = 2\n" * pad)
    assert _over(source(80, 400 - 81), "function") == []
    assert _over(source(80, 400 - 81), "class") == []
    assert _over(source(81, 400 - 82), "function") == ["f: 81 lines"]
    assert _over(source(80, 400 - 80), "class") == ["A: 401 lines"]
    assert _over("x = 1\n" * 601, "module") == ["601 lines"]


@pytest.mark.parametrize("kind", ["class", "function", "module"])
def test_sizes_within_the_house_limits(kind: str) -> None:
    """The project's modules, its tests and its benchmarks."""
    files = [path for path, _ in MODULES.values()]
    files += sorted((ROOT / "tests").rglob("*.py")) + sorted((ROOT / "bench").rglob("*.py"))
    assert [f"{path.relative_to(ROOT)}: {f}" for path in files
            for f in _over(path.read_text(), kind)] == []
