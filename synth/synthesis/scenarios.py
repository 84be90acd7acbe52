"""The scenarios of robust synthesis (docs/theory.md §11): the engine's
(:class:`synth.synthesis.exchange.Loops`) multi-scenario loops, one constraint block per
point of an uncertainty box, and the polish's verdict over the box
(:class:`RobustCandidate`). Used by :mod:`synth.synthesis.robust_optimize` and, with the
digital rows, :mod:`synth.synthesis.robust_digital_synthesis`."""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from ..analysis.verify import Verdict, verify
from ..core.model import DesignModel, Gains, Plant
from ..core.requirements import Requirements
from ..core.uncertainty import UncertaintyBox
from . import formulation


@functools.lru_cache(maxsize=8)
def _cached_build(scenarios, certificate, slots, verbose) -> formulation.Formulation:
    return formulation.build_scenarios(scenarios, certificate, slots, verbose=verbose)


def _formulation(scenarios, certificate, grids, verbose) -> formulation.Formulation:
    slots = 16 * math.ceil(max(g.size for g in grids) / 16)
    return _cached_build(tuple(scenarios), certificate, slots, verbose)


@dataclass
class Screened:
    """A polish step's screen (:meth:`synth.synthesis.robust_digital_synthesis.
    RobustDigitalLoops.screen`): the plain verdicts at every scenario and whether the step
    passed; a pass is no verdict on the box (:func:`synth.synthesis.polish.polish`)."""

    verdicts: list[Verdict]
    verified: bool


@dataclass
class RobustCandidate:
    """A polish step's verdict: the plain verifier's at every scenario, then (only when they
    all pass) the robust verifier's over the box; ``verified`` only when that one is (and,
    for a digital controller, the robust digital verifier's ``robust_digital`` too)."""

    verdicts: list[Verdict]
    robust: object | None
    robust_digital: object | None = None
    digital: bool = False  # a digital controller: robust_digital must verify as well

    @property
    def verified(self) -> bool:
        return (self.robust is not None and self.robust.verified
                and (not self.digital or (self.robust_digital is not None
                                          and self.robust_digital.verified)))

    @property
    def screened(self) -> bool:
        """Not verified, but only for want of the digital box certificate: the continuous
        robust verdict verifies and every other check of the robust digital one passes
        (its Schur certificates deferred, :attr:`synth.analysis.robust_digital.
        RobustDigitalVerdict.unexamined_only`). The polish starts from such a point and
        certifies the box once, on the step it keeps (:func:`synth.synthesis.polish.polish`)."""
        return (self.digital and self.robust is not None and self.robust.verified
                and self.robust_digital is not None and self.robust_digital.unexamined_only)

    @property
    def worst_points(self) -> list[dict]:
        """The box points the verdicts found worst (the robust digital verifier's first:
        its counterexamples, then its searched worst cases; then the continuous one's)."""
        points: list[dict] = []
        for verdict in (self.robust_digital, self.robust):
            if verdict is not None and not verdict.verified:
                points += [p for p in verdict.worst_points if p not in points]
        return points

    def searched_points(self) -> list[dict]:
        """The box points the robust digital verdict names, verified or not: its
        counterexamples, then its searched worst cases, most violated first."""
        return list(self.robust_digital.worst_points) if self.robust_digital else []

    @property
    def status(self) -> str:
        if not self.digital:
            return self.robust.status if self.robust is not None else "not verified"
        return ", ".join(f"{label} {v.status if v is not None else 'not reached'}"
                         for label, v in (("continuous", self.robust),
                                          ("digital", self.robust_digital)))


class ScenarioLoops:
    """The engine's (:class:`synth.synthesis.exchange.Loops`) multi-scenario
    implementation: one constraint block per scenario point of the box
    (:func:`synth.synthesis.formulation.build_scenarios`), the plain verifier at each, and
    for the polish the robust verifier over the whole box (:class:`RobustCandidate`)."""

    def __init__(self, plant: Plant, design: DesignModel, requirements: Requirements,
                 box: UncertaintyBox, verbose: bool = False):
        self.plant, self.design, self.requirements, self.box = plant, design, requirements, box
        self.verbose = verbose
        self.with_wc = requirements.certificate == "theorem3"
        self.models: list = []

    def at(self, points: list[dict[str, float]]) -> None:
        """Take ``points`` as the scenarios (the box's plant and design model at each)."""
        self.models = [self.box.model_at(p, self.plant, self.design) for p in points]

    def initial_grids(self) -> list[np.ndarray]:
        return [formulation.initial_grid(*m) for m in self.models]

    def formulation(self, grids: list[np.ndarray]) -> formulation.Formulation:
        return _formulation(self.models, self.requirements.certificate, grids, self.verbose)

    def parameters(self, form, grids, psi, alpha, joint_disk, target) -> np.ndarray:
        return form.parameters(grids, psi, alpha, joint_disk)

    def verdicts(self, gains: Gains, wc: float | None, x=None) -> list[Verdict]:
        return [verify(p, gains, d, self.requirements, certificate_frequency=wc)
                for p, d in self.models]

    digital = False  # a digital controller (robust_digital_synthesis.RobustDigitalLoops)

    def box_verdict(self, gains: Gains, verdicts: list[Verdict]) -> RobustCandidate:
        """The verdict over the whole box of gains that pass at every scenario: the robust
        verifier's (:func:`synth.analysis.robust.verify_robust`)."""
        from ..analysis.robust import verify_robust

        return RobustCandidate(verdicts, verify_robust(self.plant, gains, self.design,
                                                       self.requirements, self.box))

    def judge(self, gains: Gains, wc: float | None) -> RobustCandidate:
        verdicts = self.verdicts(gains, wc)
        if not all(v.verified for v in verdicts):
            return RobustCandidate(verdicts, None, digital=self.digital)
        return self.box_verdict(gains, verdicts)

    def scenario_verdicts(self, judged: RobustCandidate) -> list[Verdict]:
        return judged.verdicts
