"""The package's layers, read from the source (AST): every file imports only from its own
folder or the folders below it, and no modules import each other in a cycle.

Layers, lowest first: util < model < motion, analysis < control < sim < io < batch, identify
< studies < report < cli (``motion`` and ``analysis`` side by side: neither imports the other;
``batch`` and ``identify`` likewise). The
top-level ``armbench/__init__.py`` is the composition root and may name any layer. Imports
inside functions and under ``TYPE_CHECKING`` count: a lazy import is still a dependency.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[1] / "src" / "armbench"
RANK = {
    "util": 0,
    "model": 1,
    "motion": 2,
    "analysis": 2,
    "control": 3,
    "sim": 4,
    "io": 5,
    "batch": 6,
    "identify": 6,
    "studies": 7,
    "report": 8,
    "cli": 9,
}


def _module(path: Path) -> str:
    parts = list(path.relative_to(PKG.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _imports(path: Path) -> set[str]:
    """Every armbench module or name ``path`` imports, as absolute dotted names."""
    return _imports_of(path.read_text(), _module(path), path.name == "__init__.py")


def _imports_of(source: str, mod: str, is_pkg: bool) -> set[str]:
    out: set[str] = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = mod.split(".") if is_pkg else mod.split(".")[:-1]
                base = base[: len(base) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target == "armbench" or target.startswith("armbench."):
                out.update(f"{target}.{a.name}" for a in node.names)
        elif isinstance(node, ast.Import):
            out.update(a.name for a in node.names if a.name.startswith("armbench"))
    return out


FILES = sorted(p for p in PKG.rglob("*.py") if p != PKG / "__init__.py")
MODULES = {_module(p) for p in FILES} | {"armbench"}


def _resolve(name: str) -> str:
    """The module an imported name lives in (a name imported from a module is the module)."""
    while name not in MODULES:
        name = name.rsplit(".", 1)[0]
    return name


def _folder(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def _graph() -> dict[str, set[str]]:
    return {_module(p): {_resolve(n) for n in _imports(p)} - {_module(p)} for p in FILES}


def test_every_file_lies_in_a_layer() -> None:
    loose = [p.name for p in PKG.glob("*.py") if p.name not in ("__init__.py",)]
    assert loose == [], f"modules at the package root belong in a layer's folder: {loose}"
    assert {_folder(_module(p)) for p in FILES} <= set(RANK)


def _wrong(here: str, names: set[str]) -> list[str]:
    """The imported names that lie in a folder not below ``here`` (nor ``here`` itself)."""
    wrong = []
    for name in sorted(names):
        there = _folder(_resolve(name))
        if there == here:
            continue
        if there == "" or RANK[there] >= RANK[here]:
            wrong.append(f"{name} ({there or 'the composition root'})")
    return wrong


@pytest.mark.parametrize("path", FILES, ids=lambda p: str(p.relative_to(PKG)))
def test_imports_only_from_its_layer_or_below(path: Path) -> None:
    here = _folder(_module(path))
    wrong = _wrong(here, _imports(path))
    assert wrong == [], f"{path.relative_to(PKG)} ({here}) imports upward or sideways: {wrong}"


def test_no_import_cycles() -> None:
    graph = _graph()
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    cycles: list[list[str]] = []

    def visit(v: str) -> None:  # Tarjan's strongly connected components
        index[v] = low[v] = len(index)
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
    assert cycles == [], f"modules that import each other: {cycles}"


def test_the_layer_rule_catches_an_upward_import() -> None:
    # the checker itself, on a made-up model module: the simulator (above), the motion
    # layer (sideways of nothing, above model), the composition root and a lazy import
    # inside a function are named; util (below) and its own folder are not
    source = (
        "from armbench.sim.plant import PlantModel\n"
        "from ..util.errors import ValidationError\n"
        "from . import terms\n"
        "from armbench import Robot\n"
        "def f():\n"
        "    from armbench.motion import trajectory\n"
    )
    names = _imports_of(source, "armbench.model.fake", False)
    assert "armbench.util.errors.ValidationError" in names and "armbench.model.terms" in names
    assert _wrong("model", names) == [
        "armbench.Robot (the composition root)",
        "armbench.motion.trajectory (motion)",
        "armbench.sim.plant.PlantModel (sim)",
    ]
    # motion and analysis stand side by side: neither may import the other
    assert _wrong("motion", {"armbench.analysis.metrics"}) == [
        "armbench.analysis.metrics (analysis)"
    ]
