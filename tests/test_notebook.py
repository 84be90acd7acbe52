"""The paper notebook runs (examples are tests) and stays paired with its jupytext script."""

from pathlib import Path

import pytest

NOTEBOOK = Path(__file__).parent.parent / "notebooks" / "paper.ipynb"


@pytest.mark.slow
def test_notebook_is_paired_with_its_script():
    jupytext = pytest.importorskip("jupytext")
    notebook = jupytext.read(NOTEBOOK)
    script = jupytext.read(NOTEBOOK.with_suffix(".py"))
    assert [c.source for c in notebook.cells] == [c.source for c in script.cells]


@pytest.mark.slow
@pytest.mark.filterwarnings("ignore")
def test_notebook_runs():
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    notebook = nbformat.read(NOTEBOOK, as_version=4)
    nbclient.NotebookClient(notebook, timeout=300, kernel_name="python3").execute()
    outputs = "".join(o.get("text", "") for c in notebook.cells if c.cell_type == "code"
                      for o in c.get("outputs", []))
    assert "2.3983 x Ks" in outputs and "verified: True" in outputs
    assert "needs psi >= 0.0887" in outputs and "needs psi >= 0.559" in outputs
    # the headline optimum as synth.optimize returns it (docs/theory.md §12's digital facts)
    assert "1 kHz: min|1+L1| 0.054" in outputs and "2 kHz: min|1+L1| 0.515" in outputs
    assert "4 kHz: min|1+L1| 0.753" in outputs
