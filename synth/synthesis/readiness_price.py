"""The price of the remedies a ``fragile`` readiness grade proposes (synth.analysis.readiness).

A joint-loop disk (``--joint-margin``) of a continuous design is priced by one plain
optimisation with it, verified but not polished (about a second): the stiffness it reaches,
a little below the polished optimum ``synth optimize --joint-margin`` gives. A digital design
(a digital synthesis) and an uncertainty box (``--uncertain``, a robust synthesis) take
minutes; they are not run here, and the remedy says so.
"""

from __future__ import annotations

from dataclasses import replace

from ..core import budget
from ..core.errors import SynthError


def price_remedies(readiness, plant, design, requirements, sampled=None) -> None:
    """Fill in ``stiffness_ratio`` / ``price_note`` of ``readiness.remedies`` in place."""
    from .optimize import optimize

    priced = []
    for remedy in readiness.remedies:
        flag = remedy.flags[0]
        if flag.startswith("--joint-margin") and sampled is not None:
            priced.append(replace(remedy, price_note="not estimated: a digital synthesis "
                                  "(minutes; synth optimize --sample-rate with it gives it)"))
        elif flag.startswith("--joint-margin"):
            margin = float(flag.split()[1])
            try:
                result = optimize(plant, design, replace(requirements, joint_margin=margin),
                                  polished=False)  # quick: the polish adds the last 0.2 %
            except (budget.BudgetExceeded, SynthError) as err:
                priced.append(replace(remedy, price_note=f"not estimated ({err})"))
                continue
            if result.success:
                priced.append(replace(remedy, stiffness_ratio=result.stiffness_ratio,
                                      price_note="estimated by a verified optimisation with "
                                                 "it, not polished"))
            else:
                priced.append(replace(remedy, price_note="no verified design with it: "
                                      + result.diagnosis[:120]))
        else:
            priced.append(replace(remedy, price_note="not estimated: a robust synthesis "
                                  "(synth optimize with these options) gives it"))
    readiness.remedies = priced
