"""The one grid helper (synth.analysis.grids): refinement where a response turns fast and
the polish of the worst grid points, checked against closed forms."""

import math

import numpy as np
import pytest

from synth.analysis.grids import polish_worst, refine_where_turning
from synth.core import budget


def resonance(w, wn=100.0, zeta=1e-4):
    """``1 / (s^2 + 2 zeta wn s + wn^2)`` at ``s = jw``: its phase drops by pi within
    about ``2 zeta wn`` of ``wn``."""
    s = 1j * np.asarray(w, dtype=float)
    return 1 / (s * s + 2 * zeta * wn * s + wn * wn)


def test_refinement_resolves_a_narrow_resonance():
    grid = np.geomspace(1.0, 1e4, 50)  # steps over the resonance: one jump of about pi
    refined, resolved = refine_where_turning(resonance, grid, what="test", rounds=30,
                                             phase_step_rad=0.1)
    assert resolved
    steps = np.abs(np.angle(resonance(refined[1:]) / resonance(refined[:-1])))
    assert steps.max() <= 0.1 < np.abs(np.angle(resonance(grid[1:]) / resonance(grid[:-1]))).max()
    assert set(grid) <= set(refined)  # only ever adds points
    assert refined.size < 5 * grid.size + 400  # only where it turns


def test_too_few_rounds_say_so():
    _, resolved = refine_where_turning(resonance, np.geomspace(1.0, 1e4, 50), what="test",
                                       rounds=2, phase_step_rad=0.1)
    assert not resolved


def test_a_magnitude_step_refines_a_dip_without_a_phase_turn():
    def dip(w):  # real, positive: no phase at all, a narrow notch in size
        return (1.0 - 0.999 * np.exp(-((np.asarray(w) - 50.0) / 0.01) ** 2)).astype(complex)

    grid = np.linspace(40.0, 60.0, 21)
    phase_only, _ = refine_where_turning(dip, grid, what="test", rounds=20, phase_step_rad=0.1)
    both, resolved = refine_where_turning(dip, grid, what="test", rounds=20,
                                          phase_step_rad=0.1, log_magnitude_step=0.1)
    assert phase_only.size == grid.size and resolved and both.size > grid.size
    assert np.abs(np.diff(np.log(np.abs(dip(both))))).max() <= 0.1


def test_a_stack_of_responses_refines_for_each():
    def two(w):
        return np.array([resonance(w, 100.0), resonance(w, 1000.0)])

    refined, resolved = refine_where_turning(two, np.geomspace(1.0, 1e4, 50), what="test",
                                             rounds=30, phase_step_rad=0.1)
    assert resolved
    for wn in (100.0, 1000.0):
        assert np.sum(np.abs(refined - wn) < wn * 1e-3) > 10


def test_the_refinement_respects_the_budget():
    with budget.time_limit(1e-9), pytest.raises(budget.BudgetExceeded, match="the test grid"):
        refine_where_turning(resonance, np.geomspace(1.0, 1e4, 50), what="the test grid",
                             rounds=5, phase_step_rad=0.1)


def test_polish_finds_the_minimum_between_grid_points():
    wn, zeta = 100.0, 0.05

    def size(w):  # |s^2 + 2 zeta wn s + wn^2|: least at wn sqrt(1 - 2 zeta^2)
        return float(abs(1 / resonance(w, wn, zeta)))

    grid = np.geomspace(10.0, 1000.0, 40)
    values = np.array([size(w) for w in grid])
    best, where = polish_worst(size, grid, values, k=3, largest=False)
    exact = wn * math.sqrt(1 - 2 * zeta**2)
    assert where == pytest.approx(exact, rel=1e-6) and best < values.min()
    assert best == pytest.approx(size(exact), rel=1e-9)


def test_polish_of_the_largest_among_candidates():
    grid = np.linspace(0.0, 10.0, 101)
    values = np.sin(grid)  # peaks at pi/2 (and 5 pi/2, outside the candidates)
    candidates = np.nonzero(grid < 5.0)[0]
    best, where = polish_worst(lambda w: float(np.sin(w)), grid, values, k=2, largest=True,
                               candidates=candidates)
    assert where == pytest.approx(math.pi / 2, abs=1e-7) and best == pytest.approx(1.0)
    none, at = polish_worst(math.sin, grid, values, k=5, largest=True,
                            candidates=np.array([], dtype=int))
    assert (none, at) == (float(values.max()), float(grid[values.argmax()]))
