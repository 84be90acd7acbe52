"""The package's layers and its import graph (docs/architecture.md).

Data flows core -> analysis -> synthesis -> outputs -> the front (``synth/__init__``, the
CLI modules): a module imports only from its own layer or below, so the verifier (core,
analysis) cannot depend on the optimiser, and nothing below the CLI depends on it. No two
modules import each other, directly or round a longer loop. Lazy imports inside a function
count: a cycle hidden in a function body is still a cycle. The checks find the imports
themselves (from the source, with ``ast``), and are themselves tested on planted packages.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).parent.parent / "synth"
LAYERS = ("core", "analysis", "synthesis", "outputs")  # then the front: everything else
FRONT = len(LAYERS)


def module_name(path: Path, root: Path) -> str:
    """Dotted name of ``path`` inside the package at ``root`` (``synth.core.model``)."""
    parts = list(path.relative_to(root.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def modules(root: Path) -> dict[str, Path]:
    return {module_name(p, root): p for p in sorted(root.rglob("*.py"))}


def _resolve(node: ast.ImportFrom, here: str, is_package: bool) -> str:
    if node.level == 0:
        return node.module or ""
    base = here.split(".") if is_package else here.split(".")[:-1]
    base = base[:len(base) - (node.level - 1)]
    return ".".join([*base, node.module] if node.module else base)


def imports_of(path: Path, root: Path, known: set[str]) -> set[str]:
    """Modules of the package that ``path`` imports: at the top, in a function, or under
    ``TYPE_CHECKING``; ``from X import name`` counts ``X.name`` when that is a module."""
    here = module_name(path, root)
    package = root.name
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        targets = []
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = _resolve(node, here, path.name == "__init__.py")
            targets = [f"{base}.{alias.name}" if f"{base}.{alias.name}" in known else base
                       for alias in node.names]
        for target in targets:
            if target != package and not target.startswith(package + "."):
                continue
            while target not in known and "." in target:  # a name inside a module
                target = target.rsplit(".", 1)[0]
            if target in known and target != here:
                found.add(target)
    return found


def import_graph(root: Path) -> dict[str, set[str]]:
    known = set(modules(root))
    return {name: imports_of(path, root, known) for name, path in modules(root).items()}


def layer(name: str) -> int:
    """0 core, 1 analysis, 2 synthesis, 3 outputs, 4 the front (the package itself, the CLI)."""
    parts = name.split(".")
    return LAYERS.index(parts[1]) if len(parts) > 1 and parts[1] in LAYERS else FRONT


def upward_imports(graph: dict[str, set[str]]) -> list[tuple[str, str]]:
    """(importer, imported) pairs where a module imports from a layer above its own."""
    return sorted((a, b) for a, targets in graph.items() for b in targets
                  if layer(b) > layer(a))


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan)."""
    index, low, stack, on_stack, found = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.get(v, ())):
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


# ------------------------------------------------------------------ the real package


def test_the_graph_sees_the_package():
    graph = import_graph(PACKAGE)
    assert {"synth.core.model", "synth.analysis.verify", "synth.synthesis.optimize",
            "synth.outputs.report", "synth.cli"} <= set(graph)
    assert "synth.core.model" in graph["synth.analysis.verify"]


def test_no_module_imports_from_a_layer_above_it():
    """core -> nothing above; analysis -> no synthesis/outputs; synthesis -> no outputs;
    outputs -> not the CLI or the package front door (lazy imports included)."""
    assert upward_imports(import_graph(PACKAGE)) == []


def test_no_import_cycles():
    assert cycles(import_graph(PACKAGE)) == []


@pytest.mark.parametrize("module", ["simulate", "contact_plots"])
def test_time_domain_and_contact_outputs_never_import_the_optimiser(module):
    """Simulation and contact plots show what the verifier checks: no synthesis either."""
    graph = import_graph(PACKAGE)
    assert not {m for m in graph[f"synth.outputs.{module}"] if layer(m) == 2}


# --------------------------------------------------- the checks on planted packages


def plant_package(tmp_path: Path, files: dict[str, str]) -> Path:
    root = tmp_path / "synth"
    for sub in ("", *LAYERS):
        (root / sub).mkdir(parents=True, exist_ok=True)
        (root / sub / "__init__.py").write_text("")
    for name in ("core/model.py", "analysis/verify.py", "synthesis/optimize.py",
                 "outputs/report.py", "cli.py"):
        (root / name).write_text("X = 1\n")
    for name, text in files.items():
        (root / name).write_text(text)
    return root


@pytest.mark.parametrize("importer, line", [
    ("core/model.py", "from ..analysis.verify import X"),  # core -> analysis
    ("core/model.py", "import synth.outputs.report"),  # core -> outputs
    ("analysis/verify.py", "from ..synthesis import optimize"),  # analysis -> synthesis
    ("analysis/verify.py", "from synth.outputs.report import X"),  # analysis -> outputs
    ("synthesis/optimize.py", "from ..outputs.report import X"),  # synthesis -> outputs
    ("outputs/report.py", "from ..cli import X"),  # outputs -> the CLI
    ("outputs/report.py", "from .. import X"),  # outputs -> the package front door
])
@pytest.mark.parametrize("lazy", [False, True])
def test_a_planted_upward_import_is_found(tmp_path, importer, line, lazy):
    text = f"def late():\n    {line}\n" if lazy else f"{line}\n"
    root = plant_package(tmp_path, {importer: text})
    found = upward_imports(import_graph(root))
    assert len(found) == 1 and found[0][0] == module_name(root / importer, root), found


def test_a_planted_downward_import_is_allowed(tmp_path):
    root = plant_package(tmp_path, {"outputs/report.py": "from ..synthesis.optimize import X\n",
                                    "cli.py": "from .outputs import report\n"})
    graph = import_graph(root)
    assert "synth.outputs.report" in graph["synth.cli"]
    assert upward_imports(graph) == [] and cycles(graph) == []


@pytest.mark.parametrize("lazy", [False, True])
def test_a_planted_cycle_is_found(tmp_path, lazy):
    """analysis.a -> analysis.b -> analysis.c -> analysis.a, one of them inside a function."""
    back = "def late():\n    from .a import X\n" if lazy else "from .a import X\n"
    root = plant_package(tmp_path, {"analysis/a.py": "from .b import X\n",
                                    "analysis/b.py": "from . import c\nX = 1\n",
                                    "analysis/c.py": back})
    assert cycles(import_graph(root)) == [["synth.analysis.a", "synth.analysis.b",
                                           "synth.analysis.c"]]


def test_a_planted_two_module_cycle_between_layers_is_found(tmp_path):
    root = plant_package(tmp_path, {"cli.py": "def f():\n    from .cli_more import g\n",
                                    "cli_more.py": "def g():\n    from .cli import f\n"})
    assert cycles(import_graph(root)) == [["synth.cli", "synth.cli_more"]]


# ------------------------------------------------------------ third-party imports

IMPORT_NAMES = {"python-flint": "flint", "pyyaml": "yaml"}  # distribution -> import name


def declared_imports(extras: tuple[str, ...] = ()) -> set[str]:
    import re
    import tomllib

    project = tomllib.loads((PACKAGE.parent / "pyproject.toml").read_text())["project"]
    requirements = [*project["dependencies"],
                    *(r for e in extras for r in project["optional-dependencies"][e])]
    names = {re.split(r"[\[<>=!~ ;]", r, maxsplit=1)[0].lower() for r in requirements}
    return {IMPORT_NAMES.get(n, n.replace("-", "_")) for n in names}


def third_party_imports(root: Path) -> dict[str, set[str]]:
    """Per module, the top-level names of what it imports from outside the package and the
    standard library (at the top or lazily)."""
    import sys

    found = {}
    for name, path in modules(root).items():
        names = set()
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                names.update(alias.name.split(".")[0] for alias in node.names)
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names.add(node.module.split(".")[0])
        found[name] = {n for n in names if n != root.name and n not in sys.stdlib_module_names}
    return found


def test_every_third_party_import_is_a_declared_dependency():
    """cvxpy and clarabel are the ``bench`` extra (one benchmark): synth never imports them;
    dask only lazily, behind the ``distributed`` extra; pandas only lazily, behind the
    ``fast`` extra (identify's reader, with numpy's reader when it is missing)."""
    allowed = declared_imports(("distributed", "fast"))
    assert not {"cvxpy", "clarabel"} & declared_imports()
    undeclared = {m: sorted(n - allowed) for m, n in third_party_imports(PACKAGE).items()
                  if n - allowed}
    assert undeclared == {}


def test_an_undeclared_import_is_found(tmp_path):
    root = plant_package(tmp_path, {"analysis/verify.py": "def f():\n    import cvxpy\n"})
    assert third_party_imports(root)["synth.analysis.verify"] == {"cvxpy"}
