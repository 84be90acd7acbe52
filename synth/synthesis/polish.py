"""The polish: shrink the optimiser's back-off from a verified point (issue 8, item 6).

The optimiser solves on a frequency grid with the disk radius ``alpha`` raised and ψ
lowered by a relative back-off ``b`` (``optimize.TIGHTEN``, 0.2 %), so that the continuum
still passes between grid points (docs/theory.md §3, §6). That costs about ``b`` of the
optimum. From a verified point the polish shrinks ``b`` step by step (a decade a step,
the last step to ``MIN_BACKOFF``) and re-solves warm on the same exchange grid. A step
that fails the verifier gets up to ``EXCHANGES`` exchange rounds (its violation
frequencies added to the grid, solved again from the last verified point), as in the
optimiser's own loop; if it
still fails, or IPOPT fails, the polish ends. A verified step is kept when the
objective did not get worse (a finer grid can cost more than the step gains; the next
step goes on from it). The result is always the best verified point seen (a start that a
screen only passed is verified last, if no step is: a box certificate run once).

The pieces come in as callables, so the plain optimiser and a robust one (whose
"verified" is a robust verdict) share it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

MIN_BACKOFF = 1e-5  # the smallest relative back-off tried
EXCHANGES = 2  # exchange rounds a failing step gets before the polish ends
SHRINK = 0.1  # each step multiplies the back-off by this


class Judged(Protocol):
    """What the polish needs of a verdict: ``verified`` (plain or robust)."""

    @property
    def verified(self) -> bool: ...


@dataclass
class Polished:
    """The polish's answer: the last verified point and how it got there."""

    x: np.ndarray  # the decision vector of the last verified point
    verdict: Any  # its verdict (what ``verify_candidate`` returned)
    backoff: float  # the back-off that point was solved with (the start's, if none kept)
    steps: int  # steps kept (each verified and no worse)
    tried: int  # steps tried, the failing last one included
    solves: int  # IPOPT solves
    iterations: int  # IPOPT iterations
    stopped: str  # why it ended: "floor" (reached), "not verified" or "solver" (a step
    # failed), "time limit" (the deadline passed: the last verified point is kept; a start
    # only screened is certified then, and past the deadline that certificate fails)


def polish(solve: Callable[[np.ndarray, float], tuple[np.ndarray | None, int]],
           verify_candidate: Callable[[np.ndarray], Judged],
           objective: Callable[[np.ndarray], float],
           x: np.ndarray, verdict: Judged, backoff: float,
           refine: Callable[[Judged], bool] | None = None,
           floor: float = MIN_BACKOFF, shrink: float = SHRINK,
           exchanges: int = EXCHANGES,
           screen: Callable[[np.ndarray], Judged] | None = None) -> Polished:
    """Shrink the back-off from the verified point ``x`` while the result still verifies.

    Parameters
    ----------
    solve
        ``solve(x_from, b)``: the NLP with relative back-off ``b`` on α, ψ and a required
        joint disk, warm from ``x_from``; returns (the solution, or ``None`` when IPOPT
        gave no usable status, and the iterations it took).
    verify_candidate
        The verifier on a solution (the plain verdict, or a robust one); its
        ``verified`` decides.
    objective
        The minimised objective at a solution (``(Ks + K1 + K2) / K1``, the inverse
        stiffness ratio of eq. 3): a step that raises it is not kept.
    x, verdict, backoff
        The starting point, its verdict and the back-off it was solved with. The verdict
        is a verified one, or (only with ``screen``) one that is only ``screened`` (passed
        everything but the expensive part, :func:`screened_only`): then
        ``verify_candidate`` judges ``x`` too if no step kept verifies, and the result may
        be a point that does not verify (its verdict says so).
    refine
        ``refine(verdict)`` adds the frequencies where ``verdict`` failed to the grid the
        next ``solve`` uses and says whether it added any (the exchange step); ``None``:
        no exchange round in the polish.
    floor, shrink
        The last back-off tried, and the factor between steps (``0 < shrink < 1``; the
        last step goes to ``floor``).
    exchanges
        Exchange rounds (``refine``, solve again) a step that fails the verifier gets.
    screen
        A cheaper test that can only reject (a step failing it is not acceptable, e.g. a
        member of the box fails; ``refine`` gets its answer): when given, the steps are judged
        by it, and ``verify_candidate`` (an expensive box certificate) runs only on the
        last step kept; if that one fails, on the steps kept before it, latest first, and
        the first that verifies is the result (none: ``x``). When every kept step would
        verify, the result is the same point as without ``screen``.

    Returns
    -------
    Polished
        A verified point (``x`` itself when no step was kept and ``verdict`` was verified);
        from a screened start, its ``verdict`` is ``verify_candidate``'s and is verified
        unless neither a step nor ``x`` verifies.
    """
    if not (verdict.verified or (screen is not None and screened_only(verdict))):
        raise ValueError("the polish starts from a verified point, or with a screen from "
                         "one the screen passed")
    if not 0 < shrink < 1:
        raise ValueError(f"shrink must lie in (0, 1), got {shrink}")
    best = Polished(x, verdict, backoff, 0, 0, 0, 0, "floor")
    value, current, x_from = objective(x), backoff, x
    judge, start = screen or verify_candidate, (x, verdict, backoff)
    kept: list[tuple[np.ndarray, float]] = []  # the steps kept, awaiting verify_candidate
    from ..core import budget

    while current > floor * (1 + 1e-9):
        if budget.remaining_s() <= 0:  # the deadline: keep the best verified point so far
            best.stopped = "time limit"
            break
        current = max(current * shrink, floor)
        best.tried += 1
        rounds = 0
        while True:
            candidate, iterations = solve(x_from, current)
            best.solves, best.iterations = best.solves + 1, best.iterations + iterations
            if candidate is None:
                best.stopped = "solver"
                return _verified_last(best, kept, verify_candidate, start)
            judged = judge(candidate)
            if judged.verified or rounds == exchanges or refine is None or not refine(judged):
                break
            rounds += 1  # again from the last verified point (a failed candidate may be
            # on the wrong side of a stability boundary that no grid point sees)
        if not judged.verified:
            best.stopped = "not verified"
            return _verified_last(best, kept, verify_candidate, start)
        x_from = candidate  # feasible on the (possibly refined) grid: the next warm start
        candidate_value = objective(candidate)
        if candidate_value <= value:  # else a finer grid cost more than the step gained
            best.x, best.verdict, best.backoff, value = candidate, judged, current, candidate_value
            best.steps += 1
            if screen is not None:
                kept.append((candidate, current))
    return _verified_last(best, kept, verify_candidate, start)


def _verified_last(best: Polished, kept: list, verify_candidate, start: tuple) -> Polished:
    """With a screen (``kept`` the steps it passed, in order): ``best`` at the last of them
    that ``verify_candidate`` verifies, or at ``start`` (point, verdict, back-off; ``steps``
    0) when none does, its verdict ``verify_candidate``'s when it was only screened
    (:func:`screened_only`); without one (``kept`` empty) ``best`` as it is."""
    if not kept:
        if screened_only(best.verdict):
            best.verdict = verify_candidate(best.x)
        return best
    for index in range(len(kept) - 1, -1, -1):
        candidate, backoff = kept[index]
        judged = verify_candidate(candidate)
        if judged.verified:
            best.x, best.verdict, best.backoff, best.steps = candidate, judged, backoff, index + 1
            return best
        best.stopped = "not verified"
    (best.x, best.verdict, best.backoff), best.steps = start, 0
    if screened_only(best.verdict):
        best.verdict = verify_candidate(best.x)
    return best


def screened_only(verdict: Judged) -> bool:
    """A verdict that passed a screen but was not verified (its ``screened`` is true: the
    expensive part, e.g. a box certificate, was deferred to the polish's end)."""
    return not verdict.verified and bool(getattr(verdict, "screened", False))
