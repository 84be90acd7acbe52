"""Sweeps over an uncertainty box (issue 8 item 5, issue 17 item 4; docs/theory.md §11,
§12): the price of robustness (``synth sweep uncertainty``, continuous or, with a
digital controller, robust digital) and the stiffness a faster digital loop buys for an
uncertain plant (``synth sweep sample-rate --uncertain``).

Each point is solved by :func:`synth.synthesis.robust_optimize.optimize_robust` — with
a :class:`~synth.core.sampling.SampledDesign` the robust digital synthesis, whose
verdict is the robust digital verdict
(:func:`synth.analysis.robust_digital.verify_robust_digital`) together with the
continuous robust verdict (:func:`synth.analysis.robust.verify_robust`), as ``synth
optimize --uncertain --sample-rate`` judges it — on the warm-start chains, worker
processes, Dask futures and checkpoints of :mod:`synth.synthesis.sweep`.

*Uncertainty sweep.* Each point is a box: the swept parameter in ``[v (1 - w),
v (1 + w)]`` for the half-width ``w`` (a fraction of the nominal value ``v``), the other
ranges held fixed, at one controller (continuous, or one sample rate). A wider box holds
every plant of a narrower one, so gains verified over the wider box also hold over the
narrower (at the same rate): the optimum never rises with ``w``. Points are solved from
the widest down, each warm-started from its wider neighbour's gains; when a narrower
point still comes out below a wider one, it is solved again from the wider's gains and,
if still below, the wider's gains are verified over the narrower box and taken
(monotone repair; the taken point is verified again, never assumed).

*Sample-rate sweep over a box.* Each point is the same box at one rate, warm-started
from the previous rate of its chain. No order between rates is proven — gains verified
at one rate are not known to hold at another (the zero-order hold, the estimator and
the computation delay all change with ``Ts``) — so there is no monotone repair across
rates: each point is what its own search found and verified, and a dip is reported as
it is.
"""

from __future__ import annotations

import itertools

from ..core.model import DesignModel, Gains, Plant
from ..core.requirements import Requirements
from ..core.sampling import SampledDesign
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
    (data.get("robust_digital") or {}).pop("robust_seconds", None)
    return data


def _solve_robust_point(task) -> dict:
    """``(plant, design, requirements, box, sampled, warm_start[, deadline])`` -> result
    dict (``sampled`` None: a continuous controller), normalised through JSON so that a
    result read back from a checkpoint is identical."""
    import json

    from ..analysis.verify import json_safe
    from ..core.budget import time_limit_until
    from ..core.files import json_text
    from .robust_optimize import optimize_robust

    plant, design, requirements, box, sampled, warm_start, *rest = task
    deadline, limit_s = rest[0] if rest else (None, None)
    with time_limit_until(deadline, limit_s):
        result = optimize_robust(plant, design, requirements, box, warm_start=warm_start,
                                 sampled=sampled)
    return json.loads(json_text(json_safe(_without_times(result.to_dict()))))


def verified_on(plant: Plant, gains: Gains, design: DesignModel, requirements: Requirements,
                box: UncertaintyBox, sampled: SampledDesign | None = None) -> dict:
    """The result dict (as from ``synth optimize --json``) of ``gains`` judged over ``box``
    as the robust synthesis judges its own gains (the engine's loops,
    :meth:`synth.synthesis.scenarios.ScenarioLoops.judge`): the plain verifier — with
    ``sampled`` the sampled-data verdict — at the nominal point, then the robust
    verifier over the box (with ``sampled`` the continuous robust and the robust digital
    verdicts side by side); ``success`` only when all verify."""
    import json

    from ..analysis.verify import json_safe
    from ..core.files import json_text
    from .robust_digital_synthesis import RobustDigitalLoops
    from .robust_optimize import RobustOptimizationResult, RobustSolverStats
    from .scenarios import RobustCandidate, ScenarioLoops

    loops = (RobustDigitalLoops(plant, design, requirements, box, sampled) if sampled
             else ScenarioLoops(plant, design, requirements, box))
    loops.at([box.nominal_point()])
    if box:
        judged = loops.judge(gains, None)
        ok = judged.verified
    else:  # nothing uncertain: the nominal verdict alone
        judged = RobustCandidate(loops.verdicts(gains, None), None)
        ok = judged.verdicts[0].verified
    stats = RobustSolverStats("repaired" if ok else "not_verified", 0, 0.0, 0, 0, 0, 0)
    result = RobustOptimizationResult(ok, gains if ok else None, judged.verdicts[0], stats,
                                      "" if ok else "the wider box's gains fail here",
                                      box=box, robust=judged.robust,
                                      robust_digital=judged.robust_digital)
    return json.loads(json_text(json_safe(_without_times(result.to_dict()))))


def uncertainty_tasks(plant: Plant, design: DesignModel, requirements: Requirements,
                      base: UncertaintyBox, name: str, widths,
                      sampled: SampledDesign | None = None) -> tuple[list, list[int]]:
    """(tasks, order): one task per half-width, widest first (``order[k]`` is the index
    in ``widths`` of task ``k``)."""
    widths = [float(w) for w in widths]
    order = sorted(range(len(widths)), key=lambda i: widths[i], reverse=True)
    return [(plant, design, requirements, box_at(base, name, widths[i]), sampled)
            for i in order], order


def sweep_uncertainty(plant: Plant, design: DesignModel, requirements: Requirements,
                      base: UncertaintyBox, name: str, widths, workers: int = 1,
                      scheduler: str | None = None, progress: bool = False,
                      sampled: SampledDesign | None = None,
                      finished: dict[int, dict] | None = None, on_result=None,
                      chains: list[tuple[int, int]] | None = None) -> list[SweepPoint]:
    """Robust optimum at each half-width in ``widths`` (fractions of the nominal value of
    ``name``), over ``workers`` processes or a Dask ``scheduler``; then the monotone
    repair of the module doc. ``sampled``: a digital controller at one rate (the robust
    digital optimum of each box). ``finished``, ``on_result`` and ``chains`` are the
    checkpoint's, as for :func:`synth.synthesis.sweep.sweep`, indexed in the solving
    order (widest first, :func:`uncertainty_tasks`). Points come back in the order of
    ``widths``."""
    widths = [float(w) for w in widths]
    tasks, order = uncertainty_tasks(plant, design, requirements, base, name, widths, sampled)
    if sampled is not None:
        _check_digital_boxes(plant, design, [t[3] for t in tasks], [sampled])
    solved = _map(tasks, chains or chains_for(len(tasks), workers), workers, scheduler,
                  progress, dict(finished or {}), on_result, _solve_robust_point)
    results: list[dict] = [{}] * len(widths)
    boxes: list[UncertaintyBox] = [base] * len(widths)
    for i, task, data in zip(order, tasks, solved, strict=True):
        results[i], boxes[i] = data, task[3]
    for wide, narrow in itertools.pairwise(order):  # wide: the larger half-width
        if _ratio(results[wide]) <= _ratio(results[narrow]) * (1 + 1e-9):
            continue
        wide_gains = _gains(results[wide])
        again = _solve_robust_point((plant, design, requirements, boxes[narrow], sampled,
                                     wide_gains))
        if _ratio(again) < _ratio(results[wide]) * (1 - 1e-9):
            taken = verified_on(plant, wide_gains, design, requirements, boxes[narrow],
                                sampled)
            taken["repaired_from_halfwidth"] = widths[wide]
            again = max(again, taken, key=_ratio)
        if _ratio(again) > _ratio(results[narrow]):
            results[narrow] = again
    return [SweepPoint(w, r) for w, r in zip(widths, results, strict=True)]


def rate_tasks(plant: Plant, design: DesignModel, requirements: Requirements,
               box: UncertaintyBox, rates, sampled: SampledDesign) -> list:
    """One task per sample rate [Hz]: ``sampled``'s computation delay and estimator at
    that rate, over ``box``."""
    from .sweep import settings_at

    return [(plant, design, requirements, box,
             settings_at("sample_rate", float(rate), design, requirements, sampled)[2])
            for rate in rates]


def sweep_sample_rate_box(plant: Plant, design: DesignModel, requirements: Requirements,
                          box: UncertaintyBox, rates, sampled: SampledDesign,
                          workers: int = 1, scheduler: str | None = None,
                          progress: bool = False, finished: dict[int, dict] | None = None,
                          on_result=None, chains: list[tuple[int, int]] | None = None
                          ) -> list[SweepPoint]:
    """The robust digital optimum over ``box`` at each rate in ``rates`` [Hz] (module
    doc: warm starts along the chains, no repair across rates), with ``sampled``'s
    computation delay [samples] and velocity estimator; ``finished``, ``on_result`` and
    ``chains`` as for :func:`synth.synthesis.sweep.sweep`. Points in the order of
    ``rates``."""
    rates = [float(r) for r in rates]
    tasks = rate_tasks(plant, design, requirements, box, rates, sampled)
    _check_digital_boxes(plant, design, [box], [t[4] for t in tasks])
    solved = _map(tasks, chains or chains_for(len(tasks), workers), workers, scheduler,
                  progress, dict(finished or {}), on_result, _solve_robust_point)
    return [SweepPoint(r, data) for r, data in zip(rates, solved, strict=True)]


def _check_digital_boxes(plant: Plant, design: DesignModel, boxes, sampled) -> None:
    """Every (box, controller) pair a digital sweep will solve, checked before any solve
    (:func:`synth.analysis.robust_digital.check_box`): a member the firmware cannot run is
    bad input (one line, exit 2), not a failure found minutes into the sweep."""
    from ..analysis.robust_digital import check_box

    for box, at_rate in itertools.product(boxes, sampled):
        if box:
            check_box(box.with_width(), at_rate, plant, design)
