"""The package's import graph has no circles (issue 27's first rule).

Every ``import`` and ``from ... import`` in every module counts, at module level, inside
a function (a lazy import is still an arrow) or under ``if TYPE_CHECKING:`` (a type's
home is a dependency too). ``from package import submodule`` is an arrow to the submodule,
not to the package's ``__init__``."""

from __future__ import annotations

import ast
from pathlib import Path

import networkx as nx

import condyle

ROOT = Path(condyle.__file__).resolve().parent


def _modules() -> dict[str, Path]:
    mods = {}
    for p in ROOT.rglob("*.py"):
        parts = p.relative_to(ROOT.parent).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        mods[name] = p
    return mods


def _graph() -> nx.DiGraph:
    mods = _modules()

    def resolve(name: str) -> str | None:
        while name and name not in mods:
            name = name.rpartition(".")[0]
        return name or None

    g = nx.DiGraph()
    for name, p in mods.items():
        g.add_node(name)
        tree = ast.parse(p.read_text(encoding="utf-8"))
        pkg = name if p.name == "__init__.py" else name.rpartition(".")[0]
        for node in ast.walk(tree):
            targets: list[str] = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = pkg.split(".")[: len(pkg.split(".")) - node.level + 1]
                    mod = ".".join(base + ([node.module] if node.module else []))
                else:
                    mod = node.module or ""
                subs = [
                    f"{mod}.{a.name}" for a in node.names if f"{mod}.{a.name}" in mods
                ]
                rest = [a for a in node.names if f"{mod}.{a.name}" not in mods]
                targets = subs + ([mod] if rest else [])
            for t in targets:
                if t.startswith("condyle"):
                    r = resolve(t)
                    if r and r != name:
                        g.add_edge(name, r)
    return g


def test_the_graph_sees_the_imports():
    """The checker itself: known arrows are there (it would miss nothing silently)."""
    g = _graph()
    assert g.has_edge("condyle.solver.solve", "condyle.solver._pack")
    assert g.has_edge("condyle.solver.solve", "condyle.solver.sliding")  # lazy
    assert g.has_edge("condyle.anatomy.lenhart_model", "condyle.anatomy.extract")
    assert not g.has_edge("condyle.plots.fits", "condyle.fitting")  # duck-typed
    assert g.has_edge("condyle.paper.report", "condyle.paper.summary")
    assert len(g) > 100


def test_no_import_circles():
    g = _graph()
    circles = [sorted(c) for c in nx.strongly_connected_components(g) if len(c) > 1]
    assert circles == [], "import circles: " + "; ".join(" <-> ".join(c) for c in circles)


def test_the_kernel_mechanism_imports_nothing_of_condyle():
    g = _graph()
    assert list(g.successors("condyle._numba")) == []


def test_the_model_and_the_calibration_do_not_reach_up():
    """The two arrows issue 27 found running back up are gone: the model package reads
    the knee geometry record from itself (not from anatomy), and the calibration reads
    the in-vivo reference from condyle.invivo (not from the paper study)."""
    g = _graph()
    up = [
        (a, b)
        for a, b in g.edges()
        if (a.startswith("condyle.model") and b.startswith("condyle.anatomy"))
        or (a == "condyle.calibration" and b.startswith("condyle.paper"))
    ]
    assert up == []
    assert g.has_edge("condyle.calibration", "condyle.invivo")
