"""Frequency grids: refine where a response turns fast, then polish the worst points.

Every gridded check of the verifier does the same two things (docs/theory.md §8-9): halve
the grid wherever a complex response (``1 + L``, the joint port's admittance, a
characteristic function) turns or changes size by more than a step between neighbours, so
that a lightly damped root's narrow dip is not stepped over; then polish the ``k`` worst
grid points with a bounded scalar search between their neighbours. These are the one
implementation, with their settings named at each use (margins, the design-model and
sampled-data ψ, the parameter margins, the all-checks interval).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..core import budget


def refine_where_turning(values_at: Callable[[np.ndarray], np.ndarray], grid: np.ndarray, *,
                         what: str, rounds: int, phase_step_rad: float,
                         log_magnitude_step: float | None = None,
                         ignore_zeros: bool = False) -> tuple[np.ndarray, bool]:
    """``grid`` [rad/s] halved between neighbours where the complex ``values_at(grid)``
    turns by more than ``phase_step_rad`` or (with ``log_magnitude_step``) changes its
    ``log |.|`` by more than that, at most ``rounds`` times: (grid, whether no step was
    left too large). ``values_at`` may return a stack ``(m, n)`` of responses (a step of
    any one counts). Each round runs under the caps and deadline of
    :mod:`synth.core.budget` (``what`` names the grid in their messages). A zero value
    raises ``FloatingPointError`` under ``np.errstate(divide="raise")`` unless
    ``ignore_zeros`` (then that step is not refined)."""
    errors = "ignore" if ignore_zeros else None
    for _ in range(rounds):
        budget.check(what)
        budget.cap(grid.size, budget.MAX_GRID_POINTS, what)
        values = values_at(grid)
        with np.errstate(divide=errors, invalid=errors):
            ratio = values[..., 1:] / values[..., :-1]
            jumps = np.abs(np.angle(ratio)) > phase_step_rad
            if log_magnitude_step is not None:
                jumps |= np.abs(np.log(np.abs(ratio))) > log_magnitude_step
        jumps = jumps.reshape(-1, grid.size - 1).any(axis=0)
        if not jumps.any():
            return grid, True
        grid = np.union1d(grid, 0.5 * (grid[:-1] + grid[1:])[jumps])
    return grid, False


def polish_worst(function: Callable[[float], float], grid: np.ndarray, values: np.ndarray,
                 *, k: int, largest: bool, candidates: np.ndarray | None = None,
                 relative_xatol: float = 1e-10) -> tuple[float, float]:
    """The worst of ``values`` (``function`` on ``grid``; the largest or the smallest),
    its ``k`` worst grid points (among ``candidates``, indices; default all) each polished
    by a bounded scalar search of ``function`` between the point's neighbours: (worst
    value, where [rad/s]). Searched: a narrower extreme between grid points than the
    refinement resolves is not seen."""
    from scipy.optimize import minimize_scalar

    sign = -1.0 if largest else 1.0
    index = int(values.argmax() if largest else values.argmin())
    best, where = float(values[index]), float(grid[index])
    pool = np.arange(values.size) if candidates is None else np.asarray(candidates)
    order = np.argsort(values[pool])
    for i in pool[order[-k:] if largest else order[:k]]:
        lo, hi = grid[max(i - 1, 0)], grid[min(i + 1, grid.size - 1)]
        found = minimize_scalar(lambda w: sign * function(w), bounds=(lo, hi),
                                method="bounded", options={"xatol": relative_xatol * hi})
        if found.fun < sign * best:  # sign * found.fun is the function's value there
            best, where = float(sign * found.fun), float(found.x)
    return best, where
