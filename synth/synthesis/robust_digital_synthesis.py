"""Robust digital synthesis (issue 17, item 2; docs/theory.md §11, §12): the maximum
nominal stiffness of a digital controller whose gains verify for every plant and
transport delay of an uncertainty box, run by
:func:`synth.synthesis.robust_optimize.optimize_robust` with ``sampled``.

The fourth implementation of the engine's loops interface
(:class:`synth.synthesis.exchange.Loops`): scenarios × digital rows. Each scenario point
``q`` of the box is one member's digital controller (:class:`~synth.synthesis.
digital_synthesis.DigitalLoops` at the member's plant and timing,
:func:`synth.analysis.robust_digital.member_sampled`), so each scenario's constraint
block in the multi-scenario NLP (:func:`synth.synthesis.formulation.build_scenarios`)
holds that member's digital ``L1(z)``, ``L2(z)`` disks on the unit circle, the
Schur–Cohn rows of its three characteristics in ``z``, its digital joint disk and the ψ
rows of its sampled-data joint port's fundamental; the nominal checks stay on the
continuous model at the member's equivalent delay ``T + (d + 1/2) Ts``. The objective is
the nominal member's stiffness ratio (eq. 3).

The frequency exchange runs per scenario with the sampled-data verdict
(:func:`synth.analysis.digital.sampled_verdict`); the scenario exchange on the box
verdicts' worst points: the robust digital verifier's
(:func:`synth.analysis.robust_digital.verify_robust_digital`: its counterexamples, then
its searched worst cases) and the continuous robust verifier's
(:func:`synth.analysis.robust.verify_robust`). A result is a success only when both
verify over the box, as ``synth verify --uncertain --sample-rate`` reports them side by
side. The polish's steps are screened (:meth:`RobustDigitalLoops.screen`) and the step it
keeps is judged by both box verdicts; the scenario round defers its digital certificate to
it (docs/theory.md §12).
"""

from __future__ import annotations

import functools
import math

import numpy as np

from ..analysis.digital import verify_digital
from ..analysis.robust_digital import check_box, member_sampled
from ..core import budget
from ..core.model import DesignModel, Gains, Plant
from ..core.requirements import Requirements
from ..core.sampling import SampledDesign
from ..core.uncertainty import UncertaintyBox
from . import formulation
from .digital_synthesis import DigitalLoops, member_verdict
from .scenarios import RobustCandidate, ScenarioLoops, Screened


@functools.lru_cache(maxsize=8)
def _cached_build(scenarios, certificate, slots, verbose, schur_forms
                  ) -> formulation.Formulation:
    return formulation.build_scenarios(scenarios, certificate, slots, verbose=verbose,
                                       digital_joint=len(scenarios),
                                       scenario_schur_forms=schur_forms)


class RobustDigitalLoops(ScenarioLoops):
    """Scenarios × digital rows (module doc): one :class:`DigitalLoops` per scenario."""

    digital = True

    def __init__(self, plant: Plant, design: DesignModel, requirements: Requirements,
                 box: UncertaintyBox, sampled: SampledDesign, verbose: bool = False,
                 tasks_map=map):
        super().__init__(plant, design, requirements, box, verbose)
        # how independent tasks run: the box certificate's cells, the scenarios' verdicts
        # (the built-in map, or a process pool's: synth.analysis.robust_digital.cell_map)
        self.tasks_map = tasks_map
        check_box(box.with_width(), sampled, plant, design)  # a member it cannot run: exit 2
        self.sampled = sampled
        self.members: list[DigitalLoops] = []
        self._known: dict[tuple, DigitalLoops] = {}
        self.points: list[dict[str, float]] = []
        self._worst: list[dict[str, float]] = []  # the last box verdict's worst points
        self._screened: list[tuple] = []  # (gains, wc, scenario verdicts) of the screens

    def at(self, points: list[dict[str, float]]) -> None:
        super().at(points)
        self.points = [dict(p) for p in points]
        self._screened = []  # other scenarios: other verdicts
        self.members = []
        for at_plant, at_design in self.models:
            key = (at_plant, at_design)
            if key not in self._known:
                self._known[key] = DigitalLoops(at_plant, at_design, self.requirements,
                                                member_sampled(self.sampled, at_design),
                                                self.verbose)
            self.members.append(self._known[key])

    def initial_grids(self) -> list[np.ndarray]:
        return [m.initial_grids()[0] for m in self.members]

    def formulation(self, grids: list[np.ndarray]) -> formulation.Formulation:
        slots = 16 * math.ceil((max(g.size for g in grids) + 1) / 16)  # a slot past the grid
        return _cached_build(tuple((m.plant, m.equivalent) for m in self.members),
                             self.requirements.certificate, slots, self.verbose,
                             tuple(m.schur_forms for m in self.members))

    def parameters(self, form, grids, psi, alpha, joint_disk, target) -> np.ndarray:
        parameters = form.parameters(grids, psi, alpha, joint_disk)
        for index, (member, grid) in enumerate(zip(self.members, grids, strict=True)):
            parameters = member.digital_parameters(form, grid, parameters, index)
        return parameters

    def box_verdict(self, gains: Gains, verdicts: list, certify: bool = True
                    ) -> RobustCandidate:
        """The continuous robust verdict (on the design model, as ``synth verify
        --uncertain`` gives it) and the robust digital verdict, side by side.
        ``certify=False``: the digital Schur certificates are deferred (the candidate is at
        best :attr:`~synth.synthesis.scenarios.RobustCandidate.screened`, never verified);
        the scenario round's, when the polish follows and certifies the point it keeps."""
        from ..analysis.robust import verify_robust
        from ..analysis.robust_digital import verify_robust_digital

        robust = verify_robust(self.plant, gains, self.design, self.requirements, self.box)
        digital = verify_robust_digital(self.plant, gains, self.design, self.requirements,
                                        self.box, self.sampled, certify=certify,
                                        cells_map=self.tasks_map)
        found = RobustCandidate(verdicts, robust, digital, digital=True)
        self._worst = [p for p in found.searched_points() if p not in self.points]
        return found

    def verdicts(self, gains: Gains, wc: float | None, x=None) -> list:
        for seen, seen_wc, verdicts in self._screened:  # the screen's, for judge
            if seen == gains and seen_wc == wc:
                return verdicts
        deadline = budget.deadline_at()
        return list(self.tasks_map(_under_deadline, [
            (member_verdict, (m.plant, m.design, m.sampled, self.requirements, gains, wc),
             deadline) for m in self.members]))

    def screen(self, gains: Gains, wc: float | None) -> Screened:
        """The polish's screen of a step (:func:`synth.synthesis.polish.polish`): the
        sampled-data verdict at every scenario, then the plain digital verdict
        (:func:`synth.analysis.digital.verify_digital`) at the box points the last box
        verdict named (its searched worst cases, its counterexamples; not scenarios). It
        can only reject: a member of the box failing the plain digital verdict is a plant
        the gains do not serve (the box verdict asks Schur stability, the disks and ψ at
        every member). A pass proves nothing about the box: the polish runs
        :meth:`judge` (both box verdicts, the certificates) on the step it keeps; the
        scenario verdicts computed here are reused there."""
        verdicts = self.verdicts(gains, wc)
        self._screened.append((gains, wc, verdicts))
        if not all(v.verified for v in verdicts):
            return Screened(verdicts, False)
        tasks, deadline = [], budget.deadline_at()
        for point in self._worst:
            at_plant, at_design = self.box.model_at(point, self.plant, self.design)
            tasks.append((verify_digital, (at_plant, gains,
                                           member_sampled(self.sampled, at_design),
                                           self.requirements), deadline))
        checked = self.tasks_map(_under_deadline, tasks)
        return Screened(verdicts, all(verdict.verified for verdict in checked))


def _under_deadline(task: tuple):
    """``function(*arguments)`` under the caller's deadline (a pool's task: ``(function,
    arguments, deadline)``, the function a module-level one)."""
    function, arguments, deadline = task
    with budget.time_limit_until(*deadline):
        return function(*arguments)
