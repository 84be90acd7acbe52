"""Budgets: a wall-clock deadline and caps on grid, collocation and precision sizes.

Every long loop in synth calls :func:`check` (the deadline) and sizes its arrays with
:func:`cap` before allocating them. Exceeding either raises :class:`BudgetExceeded`;
the verifier reports the affected checks as "inconclusive (time limit)" or
"inconclusive (budget)", other commands print one line (see RELIABILITY.md). The
deadline is held in a context variable, so library code needs no extra argument::

    with time_limit(10.0):
        verdict = verify(plant, gains, design, requirements)

The deadline is absolute (``time.time()``), so it can be handed to worker processes
(:func:`deadline_at` / :func:`time_limit_until`).
"""

from __future__ import annotations

import contextvars
import math
import time
from collections.abc import Iterator
from contextlib import contextmanager

from .errors import SynthError

MAX_GRID_POINTS = 1_000_000  # frequencies in any one grid (complex arrays of 16 MB)
MAX_CROSSINGS_POLISHED = 64  # root polishes of phase crossovers per loop

_deadline: contextvars.ContextVar[float | None] = contextvars.ContextVar("synth_deadline",
                                                                         default=None)
_limit_s: contextvars.ContextVar[float | None] = contextvars.ContextVar("synth_limit",
                                                                        default=None)


class BudgetExceeded(SynthError):
    """A computation would exceed a cap (``kind`` "budget") or the deadline ("time limit").

    The message is one line naming where and which limit.
    """

    kind = "budget"


class TimeLimitExceeded(BudgetExceeded):
    """The wall-clock deadline of :func:`time_limit` passed."""

    kind = "time limit"


def check(where: str) -> None:
    """Raise :class:`TimeLimitExceeded` if the current deadline has passed."""
    deadline = _deadline.get()
    if deadline is not None and time.time() > deadline:
        raise TimeLimitExceeded(f"time limit of {_limit_s.get():g} s reached in {where}")


def elapsed_s() -> float | None:
    """Seconds since the current deadline's clock started (None without a deadline)."""
    deadline, limit = _deadline.get(), _limit_s.get()
    if deadline is None or limit is None:
        return None
    return time.time() - (deadline - limit)


def remaining_s() -> float:
    """Seconds left before the current deadline (``inf`` without one)."""
    deadline = _deadline.get()
    return math.inf if deadline is None else deadline - time.time()


def deadline_at() -> tuple[float | None, float | None]:
    """The current (absolute deadline, limit in s), to hand to a worker process."""
    return _deadline.get(), _limit_s.get()


def cap(count: float, limit: int, what: str) -> int:
    """``count`` as an int, or :class:`BudgetExceeded` when it is above ``limit``."""
    if not math.isfinite(count) or count > limit:
        shown = f"{count:.3g}" if math.isfinite(count) else "unbounded"
        raise BudgetExceeded(f"{what} would need {shown} points (cap {limit}); "
                             "see RELIABILITY.md, delay x bandwidth")
    return int(count)


@contextmanager
def time_limit(seconds: float | None) -> Iterator[None]:
    """Run the body under a deadline ``seconds`` from now (None or inf: no deadline).

    A deadline already in force and earlier is kept.
    """
    if seconds is None or math.isinf(seconds):
        yield
        return
    with time_limit_until(time.time() + seconds, seconds):
        yield


@contextmanager
def time_limit_until(deadline: float | None, limit_s: float | None) -> Iterator[None]:
    """Run the body under the absolute deadline ``deadline`` (``time.time()`` seconds)."""
    current = _deadline.get()
    if deadline is None or (current is not None and current <= deadline):
        yield
        return
    tokens = _deadline.set(deadline), _limit_s.set(limit_s)
    try:
        yield
    finally:
        _deadline.reset(tokens[0])
        _limit_s.reset(tokens[1])
