"""The house keeps its layers: imports only go down, no cycles, no module over 500 lines.

The layers are declared once, in ``docs/architecture.md`` (the ```layers block); this
test reads them from there. Every import counts: module level, inside functions and
under ``if TYPE_CHECKING:``.
"""

from __future__ import annotations

import ast
from pathlib import Path

import networkx as nx
import pytest

import mpctrack

PACKAGE = Path(mpctrack.__file__).parent
ROOT = PACKAGE.parent
DOC = ROOT / "docs" / "architecture.md"
MAX_LINES = 500


def declared_layers(text: str) -> list[tuple[str, list[str]]]:
    """``(layer, module prefixes)`` from the ```layers block, bottom layer first."""
    block = text.split("```layers\n", 1)[1].split("```", 1)[0]
    rows = [line.split() for line in block.splitlines() if line.strip()]
    return [(r[0], r[1:]) for r in reversed(rows)]


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def package_modules() -> dict[str, Path]:
    return {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def imports_of(path: Path, modules: set[str], me: str | None = None) -> set[tuple[str, int]]:
    """Every ``mpctrack`` module imported anywhere in the file, with its line."""
    tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
    me = me or module_name(path)
    pkg = me if path.name == "__init__.py" else me.rpartition(".")[0]
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out |= {(a.name, node.lineno) for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                up = pkg.split(".")[: len(pkg.split(".")) - node.level + 1]
                base = ".".join([*up, base] if base else up)
            for a in node.names:
                sub = f"{base}.{a.name}"
                out.add((sub if sub in modules else base, node.lineno))
    return {(m, n) for m, n in out if m == "mpctrack" or m.startswith("mpctrack.")}


def layer_index(module: str, layers: list[tuple[str, list[str]]]) -> int:
    best, index = -1, None
    for i, (_, prefixes) in enumerate(layers):
        for p in prefixes:
            if (module == p or module.startswith(p + ".")) and len(p) > best:
                best, index = len(p), i
    if index is None:
        raise KeyError(module)
    return index


def violations(edges: dict[str, set[tuple[str, int]]],
               layers: list[tuple[str, list[str]]]) -> list[str]:
    out = []
    for src, targets in sorted(edges.items()):
        for dst, line in sorted(targets):
            if layer_index(dst, layers) > layer_index(src, layers):
                out.append(f"{src}:{line} imports {dst} "
                           f"({layers[layer_index(src, layers)][0]} → "
                           f"{layers[layer_index(dst, layers)][0]}, upward)")
    return out


def cycles(edges: dict[str, set[tuple[str, int]]]) -> list[list[str]]:
    g = nx.DiGraph()
    g.add_edges_from((s, d) for s, ts in edges.items() for d, _ in ts if d != s)
    return [sorted(c) for c in nx.strongly_connected_components(g) if len(c) > 1]


@pytest.fixture(scope="module")
def graph() -> tuple[dict[str, set[tuple[str, int]]], list[tuple[str, list[str]]]]:
    mods = package_modules()
    edges = {m: imports_of(p, set(mods)) for m, p in mods.items()}
    return edges, declared_layers(DOC.read_text(encoding="utf-8"))


def test_every_module_has_a_layer(graph):
    edges, layers = graph
    missing = []
    for m in edges:
        try:
            layer_index(m, layers)
        except KeyError:
            missing.append(m)
    assert not missing, f"modules in no layer of docs/architecture.md: {missing}"


def test_imports_only_go_down(graph):
    edges, layers = graph
    bad = violations(edges, layers)
    assert not bad, "\n".join(bad)


def test_no_import_cycle(graph):
    edges, _ = graph
    assert not cycles(edges), cycles(edges)


def test_no_module_over_500_lines():
    long = {m: n for m, p in package_modules().items()
            if (n := len(p.read_text(encoding="utf-8").splitlines())) > MAX_LINES}
    assert not long, long


def test_the_checks_catch_an_upward_import_and_a_cycle():
    """Not vacuous: a planted upward import and a planted cycle are both reported."""
    layers = [("low", ["pkg.low"]), ("high", ["pkg.high"])]
    edges = {"pkg.low.a": {("pkg.high.b", 3)}, "pkg.high.b": {("pkg.low.a", 1)}}
    assert violations(edges, layers) == ["pkg.low.a:3 imports pkg.high.b (low → high, upward)"]
    assert cycles(edges) == [["pkg.high.b", "pkg.low.a"]]
    assert cycles({"a": {("b", 1)}, "b": set()}) == []


def test_imports_inside_functions_and_type_checking_count(tmp_path):
    """Imports under TYPE_CHECKING, inside functions and relative ones are all edges."""
    probe = tmp_path / "probe.py"
    probe.write_text("from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n"
                     "    from mpctrack.sim.loop import simulate\n"
                     "def f():\n    import mpctrack.cli\n"
                     "    from ..world import geometry\n")
    mods = set(package_modules())
    found = imports_of(probe, mods, me="mpctrack.problem.probe")
    assert found == {("mpctrack.sim.loop", 3), ("mpctrack.cli", 5),
                     ("mpctrack.world.geometry", 6)}, found
    layers = declared_layers(DOC.read_text(encoding="utf-8"))
    assert len(violations({"mpctrack.problem.probe": found}, layers)) == 3
