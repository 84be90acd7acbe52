"""One synthesis engine: the continuous, digital and robust optimisers all run the one
exchange loop (synth.synthesis.exchange.exchange), and no optimiser keeps a copy."""

from __future__ import annotations

import ast
import inspect
import math
from pathlib import Path

import pytest

from synth.analysis.digital import sampled_design
from synth.core.model import DesignModel
from synth.core.problem import Requirements, load_problem
from synth.core.uncertainty import box_from_arguments
from synth.synthesis import exchange, optimize, robust_optimize

SYNTHESIS = Path(optimize.__file__).parent
PROBLEM = load_problem()  # valkyrie (paper Table I)
PLANT = PROBLEM.plant


@pytest.fixture
def calls(monkeypatch):
    """Count (and pass on) the calls to the engine, by the loops kind each ran on."""
    seen: list[str] = []
    real = exchange.exchange

    def counted(loops, *args, **kwargs):
        seen.append(type(loops).__name__)
        return real(loops, *args, **kwargs)

    for module in (optimize, robust_optimize):
        monkeypatch.setattr(module, "exchange", counted)
    return seen


@pytest.mark.slow
def test_continuous_optimiser_runs_the_engine(calls):
    result = optimize.optimize(PLANT, DesignModel(1e-3), Requirements(psi_rad=0.3),
                               polished=False)
    assert result.success and calls == ["ContinuousLoops"]


@pytest.mark.slow
def test_digital_optimiser_runs_the_engine(calls):
    design = PROBLEM.design
    sampled = sampled_design(2000, 1.0, None, design)
    result = optimize.optimize(PLANT, design, Requirements(psi_rad=0.3), sampled=sampled,
                               polished=False)
    assert result.success and calls == ["DigitalLoops"]


@pytest.mark.slow
def test_robust_optimiser_runs_the_engine_each_scenario_round(calls):
    box = box_from_arguments(["Jj=±5%"], PLANT, DesignModel(1e-3))
    result = robust_optimize.optimize_robust(PLANT, DesignModel(1e-3),
                                             Requirements(psi_rad=0.3), box, polished=False)
    assert result.success
    assert calls == ["ScenarioLoops"] * result.stats.scenario_rounds


def test_no_optimiser_module_keeps_its_own_exchange_loop():
    """The exchange's own moves (violation frequencies added to a grid, the joint disk
    switched on) appear in the engine only: no other synthesis module calls
    violation_frequencies or refined_grid, nor names JOINT_DISK in code."""
    for path in SYNTHESIS.glob("*.py"):
        if path.name == "exchange.py":
            continue
        tree = ast.parse(path.read_text())
        names = {node.id for node in ast.walk(tree) if isinstance(node, ast.Name)}
        names |= {node.attr for node in ast.walk(tree) if isinstance(node, ast.Attribute)}
        called = {n.func.id if isinstance(n.func, ast.Name) else getattr(n.func, "attr", "")
                  for n in ast.walk(tree) if isinstance(n, ast.Call)}
        assert not called & {"violation_frequencies", "refined_grid"}, path.name
        assert "JOINT_DISK" not in names, path.name


def test_digital_parameters_are_written_by_the_formulation_layout():
    """The digital loops hand forms to Formulation.with_forms: no parameter offsets
    computed in digital_synthesis."""
    from synth.synthesis import digital_synthesis

    source = inspect.getsource(digital_synthesis)
    assert "with_forms" in source and "FORM_SIZE" not in source
    assert "SHARED_PARAMETERS" not in source


def test_refined_grid_adds_the_spread_around_each_violation():
    grid = exchange.refined_grid(exchange.np.array([1.0, 10.0]), [100.0])
    assert all(math.isclose(w, 100.0 * f) for w, f in zip(grid[2:], exchange.SPREAD,
                                                          strict=True))
