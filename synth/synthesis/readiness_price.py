"""The price of the remedies a ``fragile`` readiness grade proposes (synth.analysis.readiness).

A joint-loop disk (``--joint-margin``) of a continuous design is priced by one plain
optimisation with it, verified but not polished (about a second): the stiffness it reaches,
a little below the polished optimum ``synth optimize --joint-margin`` gives. A digital design
(a digital synthesis) is not priced here, and the remedy says so.

An uncertainty box (``--uncertain``, a robust synthesis, minutes) is priced by an
*estimate* that costs about a second: the scenario NLP of
:class:`synth.synthesis.robust_optimize.ScenarioLoops` with two scenarios only, the
nominal plant and the box's *weak corner* (each parameter of the box at the end of its
range on the side where its one-parameter margin of the readiness summary is shortest),
solved once on its initial frequency grids (the first start IPOPT solves), without the
frequency exchange, the verifier, the robust verifier or the polish. A robust design must
pass at that corner too, so the estimate is an upper estimate of what the robust synthesis
verifies (both searched, local optima; the grid can miss a violation the exchange would
add, which lowers the stiffness further); the remedy's line says "estimate". Bounded in
work (the optimiser's starts) rather than by a wall clock of its own, so the same command
prints the same price on every machine; the command's ``--time-limit`` still applies
(``benchmarks/bench_readiness_price.py`` prints its cost; docs/theory.md §11, "Robust
synthesis").
"""

from __future__ import annotations

from dataclasses import replace

from ..core import budget
from ..core.errors import SynthError


def price_remedies(readiness, plant, design, requirements, sampled=None, box=None,
                   estimate_box: bool = True) -> None:
    """Fill in ``stiffness_ratio`` / ``price_note`` of ``readiness.remedies`` in place.

    ``box`` is the uncertainty box the gains were made for (a box remedy widens it);
    ``estimate_box`` False leaves the box remedy unpriced (``synth verify`` stays fast)."""
    priced = []
    for remedy in readiness.remedies:
        flag = remedy.flags[0]
        if flag.startswith("--joint-margin") and sampled is not None:
            priced.append(replace(remedy, price_note="not estimated: a digital synthesis "
                                  "(minutes; synth optimize --sample-rate with it gives it)"))
        elif flag.startswith("--joint-margin"):
            priced.append(_joint_margin_price(remedy, plant, design, requirements,
                                              float(flag.split()[1])))
        elif flag.startswith("--uncertain") and sampled is None and estimate_box:
            priced.append(_box_price(remedy, readiness, plant, design, requirements, box))
        else:
            priced.append(replace(remedy, price_note="not estimated here: synth optimize "
                                  "prints an estimate, a robust synthesis with these options "
                                  "gives it"))
    readiness.remedies = priced


def _joint_margin_price(remedy, plant, design, requirements, margin: float):
    from .optimize import optimize

    try:
        result = optimize(plant, design, replace(requirements, joint_margin=margin),
                          polished=False)  # quick: the polish adds the last 0.2 %
    except (budget.BudgetExceeded, SynthError) as err:
        return replace(remedy, price_note=f"not estimated ({err})")
    if result.success:
        return replace(remedy, stiffness_ratio=result.stiffness_ratio,
                       price_note="estimated by a verified optimisation with it, not polished")
    return replace(remedy, price_note="no verified design with it: " + result.diagnosis[:120])


def weak_corner(box, margins: dict) -> dict[str, float]:
    """The corner of ``box`` where each parameter sits at the end of its range on the side
    its readiness margin (:class:`synth.analysis.readiness.Margin`) is shortest (the low
    side when the margin is unknown)."""
    corner = box.nominal_point()
    for name, (low, high) in box.ranges.items():
        m = margins.get(name)
        corner[name] = high if m is not None and m.high < -m.low else low
    return corner


def box_estimate(plant, design, requirements, box, margins: dict):
    """``(stiffness_ratio or None, note)``: the stiffest gains the NLP finds on its grid at
    the nominal plant and at :func:`weak_corner` (see the module docstring): the robust
    synthesis's scenario NLP (:class:`synth.synthesis.robust_optimize.ScenarioLoops`) at
    those two points, solved from the optimiser's starts in turn until one is usable."""
    import math

    from ..core.model import Gains, stiffness_ratio
    from . import formulation
    from .exchange import STATUS_MAP, TIGHTEN, USABLE, design_parameters, solve_nlp, start_vectors
    from .optimize import starting_points
    from .robust_optimize import ScenarioLoops

    if budget.remaining_s() < 1.0:
        return None, "not estimated: the time limit came first"
    loops = ScenarioLoops(plant, design, requirements, box)
    loops.at([box.nominal_point(), weak_corner(box, margins)])
    grids = loops.initial_grids()
    alpha, psi = design_parameters(requirements)
    wc0 = [math.log(formulation.bandwidth(plant, design) / 3)] if loops.with_wc else []
    try:
        form = loops.formulation(grids)
        parameters = loops.parameters(form, grids, psi, alpha,
                                      requirements.joint_margin * (1 + TIGHTEN), 0.0)
        for x0 in start_vectors(form, starting_points(plant, design), wc0):
            budget.check("the box remedy's estimate")
            x, raw, _ = solve_nlp(form, x0, parameters)
            if STATUS_MAP.get(raw, "failed") in USABLE:
                gains = Gains(*map(float, form.scaling.to_gains(x[:4])))
                return stiffness_ratio(plant, gains), ""
    except budget.TimeLimitExceeded:
        return None, "not estimated: the time limit came first"
    except SynthError as err:
        return None, f"not estimated ({err})"
    return None, "no start led IPOPT to gains meeting the requirements at the box's weak corner"


def _box_price(remedy, readiness, plant, design, requirements, box):
    from ..core.uncertainty import box_from_arguments

    try:
        wider = box_from_arguments([flag.split(None, 1)[1] for flag in remedy.flags], plant,
                                   design, base=box or None)
    except SynthError as err:
        return replace(remedy, price_note=f"not estimated ({err})")
    ratio, note = box_estimate(plant, design, requirements, wider, readiness.margins)
    if ratio is None:
        return replace(remedy, price_note=note)
    return replace(remedy, stiffness_ratio=ratio, price_note=(
        "estimate: the optimiser's grid at the nominal plant and the box's weak corner, not "
        "verified (the robust synthesis verifies about this or less)"))
