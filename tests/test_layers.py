"""The import layers: pyproject.toml's import-linter contracts are kept (among them mobo's own
layers), the packages import each other only downwards, and no package has an import cycle
among its modules.

Imports inside functions count (grimp reads every ``import`` statement of a module).
"""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("records", "twin", "rl", "mobo", "baselines", "deploy")
#: the project's packages each package may import (docs/architecture.md)
ALLOWED = {
    "records": set(),
    "twin": {"records"},
    "rl": {"records", "twin"},
    "mobo": {"records", "twin"},
    "baselines": {"records", "twin"},
    "deploy": {"records", "twin", "rl", "mobo", "baselines"},
}


def _env() -> dict[str, str]:
    return {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]),
    }


@pytest.fixture(scope="module")
def graph():
    grimp = pytest.importorskip(
        "grimp", reason="grimp (a dependency of import-linter) is not installed"
    )
    if str(ROOT) not in sys.path:
        sys.path.insert(0, str(ROOT))
    for p in PACKAGES:
        origin = Path(importlib.util.find_spec(p).origin).resolve()
        assert origin.is_relative_to(ROOT), f"{p} is imported from {origin}, not this checkout"
    return grimp.build_graph(*PACKAGES, cache_dir=None)


def _modules(graph, package: str) -> set[str]:
    return {m for m in graph.modules if m == package or m.startswith(package + ".")}


def _cycles(graph, package: str) -> list[list[str]]:
    """The strongly connected components of more than one module among ``package``'s own
    imports, each sorted: the groups of modules that import each other in a ring."""
    mods = _modules(graph, package)
    edges = {m: sorted(graph.find_modules_directly_imported_by(m) & mods) for m in mods}
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    comps: list[list[str]] = []
    for root in sorted(mods):  # Tarjan, iterative
        if root in index:
            continue
        work = [(root, 0)]
        while work:
            v, i = work.pop()
            if i == 0:
                index[v] = low[v] = len(index)
                stack.append(v)
                on.add(v)
            if i < len(edges[v]):
                work.append((v, i + 1))
                w = edges[v][i]
                if w not in index:
                    work.append((w, 0))
                elif w in on:
                    low[v] = min(low[v], index[w])
                continue
            if low[v] == index[v]:
                comp = []
                while True:
                    w = stack.pop()
                    on.discard(w)
                    comp.append(w)
                    if w == v:
                        break
                if len(comp) > 1:
                    comps.append(sorted(comp))
            if work:
                parent = work[-1][0]
                low[parent] = min(low[parent], low[v])
    return comps


def _a_cycle(graph, comp: list[str]) -> list[str]:
    """One import cycle through ``comp[0]`` inside the component: a -> ... -> a."""
    inside = set(comp)
    start = comp[0]
    prev = {start: None}
    frontier = [start]
    while frontier:  # breadth first: a shortest way back to start
        nxt = []
        for v in frontier:
            for w in sorted(graph.find_modules_directly_imported_by(v) & inside):
                if w == start:
                    path = [v]
                    while prev[path[-1]] is not None:
                        path.append(prev[path[-1]])
                    return [*reversed(path), start]
                if w not in prev:
                    prev[w] = v
                    nxt.append(w)
        frontier = nxt
    raise AssertionError(f"no cycle through {start}")


def _describe(graph, cycle: list[str]) -> str:
    lines = []
    for a, b in zip(cycle, cycle[1:], strict=False):
        details = graph.get_import_details(importer=a, imported=b)
        where = ", ".join(f"l.{d['line_number']} {d['line_contents']!r}" for d in details[:2])
        lines.append(f"  {a} -> {b} ({where})")
    return "\n".join(lines)


def test_import_linter_contracts_are_kept():
    if importlib.util.find_spec("importlinter") is None:
        pytest.skip("import-linter is not installed (the dev extra)")
    with open(ROOT / "pyproject.toml", "rb") as f:
        contracts = tomllib.load(f)["tool"]["importlinter"]["contracts"]
    assert any(c["type"] == "layers" for c in contracts)
    # mobo's modules in layers of their own (cli on top, config near the bottom)
    (mobo,) = [c for c in contracts if c["type"] == "layers" and c.get("containers") == ["mobo"]]
    assert mobo["layers"].index("cli") < mobo["layers"].index("sweep")
    assert mobo["layers"].index("strategies") < mobo["layers"].index("config")
    code = "from importlinter.cli import lint_imports_command; lint_imports_command()"
    done = subprocess.run(
        [sys.executable, "-c", code, "--no-cache", "--config", str(ROOT / "pyproject.toml")],
        cwd=ROOT,
        env=_env(),
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    assert f"Contracts: {len(contracts)} kept, 0 broken." in done.stdout, done.stdout


@pytest.mark.parametrize("package", PACKAGES)
def test_a_package_imports_only_the_packages_below_it(graph, package):
    wrong = []
    for m in sorted(_modules(graph, package)):
        for t in sorted(graph.find_modules_directly_imported_by(m)):
            top = t.split(".")[0]
            if top in PACKAGES and top != package and top not in ALLOWED[package]:
                wrong.append(f"{m} -> {t}")
    assert not wrong, f"{package} may import only {sorted(ALLOWED[package])}:\n" + "\n".join(wrong)


@pytest.mark.parametrize("package", PACKAGES)
def test_no_import_cycle_inside_a_package(graph, package):
    comps = _cycles(graph, package)
    assert not comps, "import cycles:\n" + "\n\n".join(
        _describe(graph, _a_cycle(graph, c)) for c in comps
    )


def test_the_cycle_finder_finds_a_cycle():
    class Graph:  # a -> b -> c -> a, and d -> a
        edges = {"p.a": {"p.b"}, "p.b": {"p.c"}, "p.c": {"p.a"}, "p.d": {"p.a"}}
        modules = set(edges)

        def find_modules_directly_imported_by(self, m):
            return self.edges[m]

    g = Graph()
    assert _cycles(g, "p") == [["p.a", "p.b", "p.c"]]
    assert _a_cycle(g, ["p.a", "p.b", "p.c"]) == ["p.a", "p.b", "p.c", "p.a"]
