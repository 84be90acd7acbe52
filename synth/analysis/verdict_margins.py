"""Parameter margins of a verdict: the orchestration over the exact stability intervals
(:mod:`synth.analysis.parameter_margins`), the searched all-checks interval
(:mod:`synth.analysis.all_checks_interval`) and, on request, bisection on the whole
verifier (docs/theory.md §9). It sits above the modules it orchestrates, so none of them
imports it (no cycle).
"""

from __future__ import annotations

from dataclasses import replace

from ..core.model import DesignModel
from .all_checks_interval import all_checks_intervals
from .checks import PASS, ROOT_OF_STABILITY
from .parameter_margins import ParameterMargin, bisect_on_verifier, parameter_margins
from .verify import verify


def of_verdict(verdict, search: tuple[str, ...] = (), environment=None,
               certificate_frequency: float | None = None) -> dict[str, ParameterMargin]:
    """Parameter margins of a verified (or not) gain set: the exact stability intervals and
    the searched interval on which every required check passes
    (:func:`synth.analysis.all_checks_interval.all_checks_intervals`); for the parameters
    named in ``search`` also that interval by bisection on the whole verifier (slow).
    ``environment`` and ``certificate_frequency`` as given to the verifier.
    """
    stable = {}
    for check in verdict.checks:
        if check.key in ROOT_OF_STABILITY:
            name, nominal = ROOT_OF_STABILITY[check.key]
            stable[f"{'nominal' if nominal else 'design'} {name}"] = check.status == PASS
    margins = parameter_margins(verdict.plant, verdict.gains, verdict.design, stable)
    fast = all_checks_intervals(verdict, margins, environment, certificate_frequency)
    margins = {name: replace(m, all_checks=fast[name]) for name, m in margins.items()}
    plant, design = verdict.plant, verdict.design

    for name, margin in margins.items():
        if name not in search or margin.unknown or margin.stable[0] >= margin.stable[1]:
            continue

        def passes(q, name=name):
            if name == "delay":
                at_plant, at_design = plant, DesignModel(q, design.filter_cutoff_rad_s)
            else:
                at_plant, at_design = replace(plant, **{name: q}), design
            return verify(at_plant, verdict.gains, at_design, verdict.requirements,
                          certificate_frequency, environment).verified

        if not verdict.verified:
            margins[name] = replace(margin, bisected_all=(margin.nominal, margin.nominal))
            continue
        margins[name] = replace(margin, bisected_all=bisect_on_verifier(
            passes, margin.nominal, margin.stable))
    return margins
