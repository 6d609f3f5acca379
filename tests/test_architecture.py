"""The layering of docs/architecture.md, checked on the source: each layer imports only
the layers below it, no import cycle, no private name imported across modules, no long
orchestration function, and the old module paths still import."""

from __future__ import annotations

import ast
import importlib
from pathlib import Path

import networkx as nx
import numpy as np
import pytest

import routeplan

PACKAGE = Path(__file__).resolve().parent.parent / "routeplan"

# bottom to top; a module may import its own layer's modules and those of lower layers
LAYERS = [
    ("base", ["routeplan.errors", "routeplan.version"]),
    ("core", ["routeplan.core", "routeplan.atr", "routeplan.detection"]),
    ("flight", ["routeplan.flight"]),
    ("model", ["routeplan.model"]),
    ("io", ["routeplan.io"]),
    ("planning", ["routeplan.planning"]),
    ("baselines", ["routeplan.baselines"]),
    ("verify", ["routeplan.verify"]),
    ("planner", ["routeplan.planner", "routeplan.replan"]),
    ("analysis", ["routeplan.analysis"]),
    ("plotting", ["routeplan.plotting", "routeplan.htmlmap"]),
    ("cli", ["routeplan.cli"]),
    ("api", ["routeplan"]),
]

# numerical kernels: long sequences of in-place array arithmetic, not orchestration
KERNELS = {
    ("routeplan.core.exposure", "__init__"),  # _Pairs: the shared terms of Eqs. (3.2), (4.2)
    ("routeplan.core.exposure", "_segment_exposure_grad_numpy"),
    ("routeplan.core.kernel_numba", "_pair"),  # one pair of the compiled loops, inlined: splitting it costs speed
    ("routeplan.core.kernel_numba", "_quad_py"),  # six quadrature nodes unrolled in registers
}
MAX_LINES = 60


def _module_name(path):
    rel = path.relative_to(PACKAGE.parent).with_suffix("")
    parts = list(rel.parts)
    is_pkg = parts[-1] == "__init__"
    if is_pkg:
        parts = parts[:-1]
    return ".".join(parts), is_pkg


def _modules():
    out = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        name, is_pkg = _module_name(path)
        out[name] = (path, is_pkg, ast.parse(path.read_text(), str(path)))
    return out


MODULES = _modules()


def _resolve(name, is_pkg, node):
    """The absolute module of an ImportFrom, and the names it takes."""
    if node.level == 0:
        return node.module, [a.name for a in node.names]
    base = name.split(".") if is_pkg else name.split(".")[:-1]
    base = base[: len(base) - (node.level - 1)]
    target = ".".join(base + ([node.module] if node.module else []))
    return target, [a.name for a in node.names]


def _imports():
    """(importer, imported module, names) for every import of a routeplan module, anywhere in the file."""
    edges = []
    for name, (_path, is_pkg, tree) in MODULES.items():
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom):
                target, names = _resolve(name, is_pkg, node)
                if target and target.split(".")[0] == "routeplan":
                    # "from . import x" may name a submodule
                    mods = [f"{target}.{n}" for n in names if f"{target}.{n}" in MODULES]
                    edges.append((name, mods[0] if len(mods) == len(names) and mods else target, names))
                    edges.extend((name, m, []) for m in mods[1:])
            elif isinstance(node, ast.Import):
                edges.extend((name, a.name, []) for a in node.names if a.name.split(".")[0] == "routeplan")
    return edges


EDGES = _imports()


def _layer(module):
    best = None
    for i, (_, prefixes) in enumerate(LAYERS):
        for p in prefixes:
            if module == p or module.startswith(p + "."):
                if best is None or len(p) > best[1]:
                    best = (i, len(p))
    assert best is not None, f"{module} is in no layer of docs/architecture.md"
    return best[0]


def test_every_module_has_a_layer():
    for name in MODULES:
        _layer(name)


def test_layers_import_only_downwards():
    bad = [(a, b) for a, b, _ in EDGES if b in MODULES and _layer(b) > _layer(a)]
    assert not bad, "imports from a higher layer:\n" + "\n".join(f"{a} -> {b}" for a, b in bad)


def test_no_import_cycle():
    graph = nx.DiGraph((a, b) for a, b, _ in EDGES if b in MODULES and a != b)
    cycles = list(nx.simple_cycles(graph))
    assert not cycles, f"import cycles: {cycles[:5]}"


def test_no_private_name_crosses_a_module():
    bad = [(a, b, n) for a, b, names in EDGES for n in names
           if n.startswith("_") and n != "__version__" and b != a]
    bad += [(a, b, "") for a, b, _ in EDGES if any(p.startswith("_") for p in b.split(".")[1:])]
    assert not bad, "private names imported across modules:\n" + "\n".join(f"{a}: {n} from {b}" for a, b, n in bad)


def _functions():
    for name, (_path, _pkg, tree) in MODULES.items():
        for node in ast.walk(tree):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                body = node.body
                if isinstance(body[0], ast.Expr) and isinstance(getattr(body[0], "value", None), ast.Constant):
                    body = body[1:]  # the docstring does not count
                if body:
                    yield name, node.name, body[-1].end_lineno - body[0].lineno + 1


def test_no_long_function():
    long = [(m, f, n) for m, f, n in _functions() if n > MAX_LINES and (m, f) not in KERNELS]
    assert not long, f"functions over {MAX_LINES} lines (cut them along their steps): {long}"


def test_the_kernel_exemptions_are_still_needed():
    lengths = {(m, f): n for m, f, n in _functions()}
    assert all(k in lengths for k in KERNELS), "an exempted kernel no longer exists"


def test_no_reference_to_a_design_file_outside_the_repository():
    hits = [name for name, (path, _, _) in MODULES.items() if "DESIGN.md" in path.read_text()]
    assert not hits, f"modules citing DESIGN.md (not in the repository; cite docs/architecture.md): {hits}"


@pytest.mark.parametrize("old", sorted(importlib.import_module("routeplan").MOVED_MODULES))
def test_old_module_paths_still_import(old):
    new = importlib.import_module("routeplan").MOVED_MODULES[old]
    assert importlib.import_module(old) is importlib.import_module(new)
    module = importlib.import_module(new)  # and it keeps its own spec, so relative imports in it stay quiet
    assert module.__spec__.name == new and module.__spec__.parent == module.__package__


def test_an_old_path_import_leaves_relative_imports_quiet():
    """After ``import routeplan.topology`` (an old path), code in the module it names makes
    function-level relative imports under warnings-as-errors (they warned, and so failed,
    when the old path's spec replaced the module's own)."""
    import warnings

    importlib.import_module("routeplan.topology")
    from routeplan.planning import topology

    rng = np.random.default_rng(3)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        topology._counts = None  # the compiled kernel looked up again: a relative import inside
        assert topology.winding_numbers(np.array([[0.0, 0.0], [2.0, 0.0], [1.0, 2.0], [0.0, 0.0]]),
                                        np.array([[1.0, 0.5], [5.0, 5.0]])).tolist() == [1, 0]
        routeplan.plan(routeplan.Scenario([routeplan.Threat("R", rng.uniform(1, 2, 2), 1.0)],
                                          start=(0, 0), goal=(3, 3), bounds=(-1, -1, 4, 4)))


DOCS = PACKAGE.parent / "docs" / "architecture.md"


def test_architecture_doc_holds_the_option_table():
    from routeplan.planning.options import option_markdown

    assert option_markdown() in DOCS.read_text(), "regenerate the table: routeplan.planning.options.option_markdown()"


def test_architecture_doc_names_every_module():
    text = DOCS.read_text()
    missing = []
    for name, (path, is_pkg, _) in MODULES.items():
        rel = path.relative_to(PACKAGE).with_suffix("")
        short = str(rel.parent) if is_pkg else str(rel)
        if short in (".",) or short.startswith("analysis/study") or short.startswith("core/analytic"):
            continue  # the package and the two subpackages are named as a whole
        leaf = short.split("/")[-1]
        if f"`{short}`" not in text and f"`{leaf}`" not in text and leaf not in text:
            missing.append(short)
    assert not missing, f"docs/architecture.md does not name: {missing}"
