"""The price of robustness: the robust-verified optimum as one parameter's range widens
symmetrically about its nominal value (issue 8 item 5; ``synth sweep uncertainty``).

Each point is a box: the swept parameter in ``[v (1 - w), v (1 + w)]`` for the
half-width ``w`` (a fraction of the nominal value ``v``), the other ranges held fixed;
each is solved by :func:`synth.synthesis.robust_optimize.optimize_robust`. A wider box holds every
plant of a narrower one, so gains verified over the wider box also hold over the
narrower: the optimum never rises with ``w``. Points are solved from the widest down,
each warm-started from its wider neighbour's gains; when a narrower point still comes
out below a wider one, it is solved again from the wider's gains and, if still below,
the wider's gains are verified over the narrower box and taken (monotone repair).
"""

from __future__ import annotations

import itertools

from ..core.model import DesignModel, Gains, Plant
from ..core.requirements import Requirements
from ..core.uncertainty import UncertaintyBox
from .sweep import SweepPoint, _gains, _map, _ratio, chains_for


def box_at(base: UncertaintyBox, name: str, width: float) -> UncertaintyBox:
    """``base`` with ``name`` in ``[v (1 - width), v (1 + width)]`` (``v`` its nominal
    value); ``width`` 0 leaves ``name`` certain."""
    value = base.nominal[name]
    if width <= 0:
        return UncertaintyBox({k: r for k, r in base.ranges.items() if k != name},
                              base.nominal)
    return base.with_range(name, value * (1 - width), value * (1 + width))


def _without_times(data: dict) -> dict:
    data.pop("verify_seconds", None)
    data.get("solver", {}).pop("seconds", None)
    data.get("robust", {}).pop("robust_seconds", None)
    return data


def _solve_robust_point(task) -> dict:
    """``(plant, design, requirements, box, warm_start[, deadline])`` -> result dict."""
    plant, design, requirements, box, warm_start, *rest = task
    from ..core.budget import time_limit_until
    from .robust_optimize import optimize_robust

    deadline, limit_s = rest[0] if rest else (None, None)
    with time_limit_until(deadline, limit_s):
        result = optimize_robust(plant, design, requirements, box, warm_start=warm_start)
    return _without_times(result.to_dict())


def verified_on(plant: Plant, gains: Gains, design: DesignModel, requirements: Requirements,
                box: UncertaintyBox) -> dict:
    """The result dict (as from ``synth optimize --json``) of ``gains`` checked over
    ``box`` by the plain verifier at the nominal point and the robust verifier;
    ``success`` only when both verify."""
    from ..analysis.robust import verify_robust
    from ..analysis.verify import verify
    from .robust_optimize import RobustOptimizationResult, RobustSolverStats

    verdict = verify(plant, gains, design, requirements)
    robust = verify_robust(plant, gains, design, requirements, box) if box else None
    ok = verdict.verified and (robust is None or robust.verified)
    stats = RobustSolverStats("repaired" if ok else "not_verified", 0, 0.0, 0, 0, 0, 0)
    result = RobustOptimizationResult(ok, gains if ok else None, verdict, stats,
                                      "" if ok else "the wider box's gains fail here",
                                      box=box, robust=robust)
    return _without_times(result.to_dict())


def sweep_uncertainty(plant: Plant, design: DesignModel, requirements: Requirements,
                      base: UncertaintyBox, name: str, widths, workers: int = 1,
                      scheduler: str | None = None, progress: bool = False
                      ) -> list[SweepPoint]:
    """Robust optimum at each half-width in ``widths`` (fractions of the nominal value of
    ``name``), over ``workers`` processes or a Dask ``scheduler``; then the monotone
    repair of the module doc. Points come back in the order of ``widths``."""
    widths = [float(w) for w in widths]
    boxes = [box_at(base, name, w) for w in widths]
    order = sorted(range(len(widths)), key=lambda i: widths[i], reverse=True)  # widest first
    tasks = [(plant, design, requirements, boxes[i]) for i in order]
    solved = _map(tasks, chains_for(len(tasks), workers), workers, scheduler, progress, {},
                  None, _solve_robust_point)
    results: list[dict] = [{}] * len(widths)
    for i, data in zip(order, solved, strict=True):
        results[i] = data
    for wide, narrow in itertools.pairwise(order):  # wide: the larger half-width
        if _ratio(results[wide]) <= _ratio(results[narrow]) * (1 + 1e-9):
            continue
        wide_gains = _gains(results[wide])
        again = _solve_robust_point((plant, design, requirements, boxes[narrow], wide_gains))
        if _ratio(again) < _ratio(results[wide]) * (1 - 1e-9):
            taken = verified_on(plant, wide_gains, design, requirements, boxes[narrow])
            taken["repaired_from_halfwidth"] = widths[wide]
            again = max(again, taken, key=_ratio)
        if _ratio(again) > _ratio(results[narrow]):
            results[narrow] = again
    return [SweepPoint(w, r) for w, r in zip(widths, results, strict=True)]
