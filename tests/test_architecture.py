"""The layout's rules (ARCHITECTURE.md): layers depend one way, no import cycles, the processing
is blind to the simulator, no module over ~500 lines, services stay thin."""

from __future__ import annotations

import ast
from pathlib import Path

from tests.helpers import ROOT

PKG = ROOT / "loadcomp"

# layer → the layers it may import (besides itself); services/ may import anything
ALLOWED: dict[str, set[str]] = {
    "proto": set(),
    "runtime": {"proto"},
    "protocols": {"runtime", "proto"},
    "processing": {"runtime", "proto"},
    "sim": {"protocols", "runtime", "proto"},
    "recording": {"processing", "runtime", "proto"},
    "calibration": {"recording", "processing", "runtime", "proto"},
    "analysis": {"calibration", "recording", "processing", "sim", "protocols", "runtime",
                 "proto"},
    "catalog": {"analysis", "calibration", "recording", "processing", "sim", "protocols",
                "runtime", "proto"},
    "commands": {"catalog", "analysis", "calibration", "recording", "processing", "sim",
                 "protocols", "runtime", "proto"},
}
BLIND = ("processing", "calibration")
"""Layers that must never see the simulator, directly or through what they import."""
MAX_LINES = 520


def _modules() -> dict[str, Path]:
    out = {}
    for p in PKG.rglob("*.py"):
        if p.name.endswith("_pb2.py"):
            continue
        rel = p.relative_to(ROOT).with_suffix("")
        parts = list(rel.parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = p
    return out


def _imports(path: Path, name: str) -> set[str]:
    """Every loadcomp module ``path`` imports, at any depth of the file (lazy imports too)."""
    tree = ast.parse(path.read_text())
    pkg = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                up = pkg.split(".")[: len(pkg.split(".")) - node.level + 1]
                base = ".".join(up + ([base] if base else []))
            found.add(base)
            found.update(f"{base}.{a.name}" for a in node.names)
    return {m for m in found if m == "loadcomp" or m.startswith("loadcomp.")}


def _graph() -> dict[str, set[str]]:
    mods = _modules()
    graph: dict[str, set[str]] = {}
    for name, path in mods.items():
        deps = set()
        for m in _imports(path, name):
            while m and m not in mods:  # `from a.b import c` where c is a name, not a module
                m = m.rpartition(".")[0]
            if m and m != name:
                deps.add(m)
        graph[name] = deps
    return graph


def _layer(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else None


def test_every_module_belongs_to_a_layer() -> None:
    layers = {_layer(m) for m in _graph()} - {None}
    assert layers <= set(ALLOWED), layers - set(ALLOWED)


def test_dependencies_point_one_way() -> None:
    bad = []
    for mod, deps in _graph().items():
        src = _layer(mod)
        if src is None:
            continue
        for d in deps:
            dst = _layer(d)
            if dst is not None and dst != src and dst not in ALLOWED[src]:
                bad.append(f"{mod} → {d}")
    assert not bad, "\n".join(sorted(bad))


def test_no_import_cycles() -> None:
    graph = _graph()
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    cycles: list[list[str]] = []
    counter = [0]

    def visit(v: str) -> None:  # Tarjan's strongly connected components
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                cycles.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    assert not cycles, cycles


def test_the_processing_and_the_calibration_never_see_the_simulator() -> None:
    graph = _graph()
    for mod in graph:
        if _layer(mod) not in BLIND:
            continue
        seen, todo = set(), [mod]
        while todo:
            m = todo.pop()
            for d in graph.get(m, ()):
                if d not in seen:
                    seen.add(d)
                    todo.append(d)
        assert not any(_layer(d) == "sim" for d in seen), (mod, sorted(
            d for d in seen if _layer(d) == "sim"))
        text = _modules()[mod].read_text()
        assert "cfg.sim" not in text and ".sim[" not in text, mod


def test_modules_are_small_enough_to_read_in_one_sitting() -> None:
    big = {str(p.relative_to(ROOT)): n for p in [*PKG.rglob("*.py"), *(ROOT / "services").glob(
        "*.py")] if not p.name.endswith("_pb2.py")
        and (n := len(p.read_text().splitlines())) > MAX_LINES}
    assert not big, big


def test_services_are_wiring_only() -> None:
    """A service module defines no classes of its own logic beyond small adapters."""
    for p in (ROOT / "services").glob("*.py"):
        n = len(p.read_text().splitlines())
        assert n <= 420, (p.name, n)
