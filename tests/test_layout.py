"""The pipeline's boundaries (docs/architecture.md): data flows core -> analysis -> synthesis
-> outputs; the analysis side (and the core) never imports the synthesis side, so the
verifier cannot depend on the optimiser."""

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).parent.parent / "synth"
FORBIDDEN = {"core": {"synthesis", "outputs"}, "analysis": {"synthesis"}}


def imported_subpackages(path: Path) -> set[str]:
    """Other subpackages of synth that ``path`` imports, at the top or lazily in a function."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            module = node.module or ""
            if node.level == 0 and module.startswith("synth."):
                found.add(module.split(".")[1])
            elif node.level == 2:  # from ..sub.module import x, from .. import sub
                found.update([module.split(".")[0]] if module else
                             [alias.name for alias in node.names])
        elif isinstance(node, ast.Import):
            found.update(alias.name.split(".")[1] for alias in node.names
                         if alias.name.startswith("synth."))
    return found


@pytest.mark.parametrize("side", sorted(FORBIDDEN))
def test_side_never_imports_what_comes_after_it(side):
    files = sorted((PACKAGE / side).glob("*.py"))
    assert len(files) > 1, f"synth/{side}/ has no modules"
    for path in files:
        crossing = imported_subpackages(path) & FORBIDDEN[side]
        assert not crossing, f"{path.name} ({side}) imports synth.{sorted(crossing)}"


@pytest.mark.parametrize("module", ["simulate.py", "contact_plots.py"])
def test_time_domain_and_contact_outputs_never_import_the_optimiser(module):
    """Simulation and contact plots show what the verifier checks: no synthesis either."""
    assert "synthesis" not in imported_subpackages(PACKAGE / "outputs" / module)


@pytest.mark.parametrize("line", ["from ..synthesis.optimize import optimize",
                                  "from ..synthesis import optimize",
                                  "import synth.synthesis.sweep",
                                  "from synth.synthesis.formulation import build"])
def test_the_check_sees_a_lazy_import_across_the_boundary(tmp_path, line):
    probe = tmp_path / "probe.py"
    probe.write_text(f"def late():\n    {line}\n")
    assert "synthesis" in imported_subpackages(probe)
