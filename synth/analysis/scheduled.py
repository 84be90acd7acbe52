"""Verification of a gain schedule between its breakpoints: what the firmware runs
(docs/theory.md §15, on the robust verifier of §11).

The firmware looks the gains up in a :class:`~synth.core.schedule_table.ScheduleTable`
at the joint inertia ``Jj`` of the current pose: in cell ``i`` (``x_i <= Jj <= x_{i+1}``)
it runs ``G(Jj) = (1 - λ) G_i + λ G_{i+1}`` with ``λ(Jj) = (Jj - x_i) / (x_{i+1} - x_i)``.
A cell is verified when, for **every** ``Jj`` in the cell, the gains ``G(Jj)`` and every
other plant and delay of the uncertainty box, every required check passes.

Method (per cell; the cell box is the problem's box with ``Jj`` replaced by the cell)
-----------------------------------------------------------------------------------
1. **One member, plain verifier.** The cell midpoint with its interpolated gains (the
   other parameters nominal) is checked by :func:`synth.analysis.verify.verify`.
2. **Stability, certified** (:func:`synth.analysis.robust.certify_box` with the cell's
   gain map :class:`CellGains`). Each characteristic's coefficients (nominal and design
   model, docs/theory.md §2) are affine in the gains (single-input state feedback:
   ``det(sI - A + b k)`` is affine in ``k``; the filter factor multiplies through) and
   multilinear in Jm, Bm, Ks, Jj, wf (docs/theory.md §11). The scheduled gains are affine
   in ``λ``, so with ``λ`` *a free parameter* the coefficients are multilinear in
   ``(plant, λ)`` jointly, and the value set over a sub-box ``Jj in [a, b]`` ×
   ``λ in [λ(a), λ(b)]`` (× the other ranges) lies in the convex hull of the vertex
   values: the plant vertices times the two gain sets ``G(a)``, ``G(b)``. The firmware's
   members ``(Jj, λ(Jj))`` — the diagonal of that rectangle — lie inside it, so zero
   exclusion over the rectangles is sufficient (conservative: the rectangle holds more
   gain–inertia pairs than the firmware runs). Splitting ``Jj`` halves the ``λ`` range
   too (``λ`` is monotone in ``Jj``), which is tighter than splitting a free ``λ``. With
   step 1's stable member and no root crossing anywhere in the connected box, every
   member is stable. A sub-box vertex whose RHP-root count is positive, with the gains
   the firmware runs there, is a counterexample (confirmed by the plain verifier).
3. **Margins and ψ, searched** (:func:`synth.analysis.robust.search_worst_cases`): the
   disk margins and the ψ needed, worst over the cell along what the firmware runs
   (``Jj`` and ``λ(Jj)`` tied; vertices, Sobol points, Nelder–Mead), labelled "searched".

The cell's answer is a :class:`~synth.analysis.robust.RobustVerdict` (the same checks
and words as ``synth verify --uncertain``). Coefficients are evaluated in floating
point from the rounded interpolated gains, as the robust verifier evaluates its vertex
coefficients (docs/theory.md §11).

The digital controller (:func:`verify_digital_cell`, docs/theory.md §15, on the robust
digital verifier of §12) follows the same steps with the sampled-data loops: step 1 is the
plain digital verdict (:func:`synth.analysis.digital.verify_digital`) at the cell midpoint;
step 2 is the zero exclusion on ``|z| = 1`` of
:func:`synth.analysis.robust_digital.certify_digital_box` with the cell's gain map (each
gain an Arb ball of the affine map over the cell's ``λ`` slice; splitting ``Jj`` splits
``λ``); step 3 the digital margins and the fundamental's ψ, searched along ``(Jj, λ(Jj))``;
the estimator's hidden mode is exact. A digital cell is verified when this digital verdict
and the continuous one of :func:`verify_cell` both are (as robust digital synthesis judges
a box: :class:`synth.synthesis.scenarios.RobustCandidate`).

This module never imports the optimiser.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

from ..core.model import DesignModel, Gains, Plant
from ..core.requirements import Requirements
from ..core.schedule_table import ScheduleTable
from ..core.uncertainty import UncertaintyBox
from .digital import SampledDesign
from .robust import COUNTEREXAMPLE, RobustVerdict, certify_box, search_worst_cases


@dataclass(frozen=True)
class CellGains:
    """The gain map of one cell of a schedule, for the robust verifier
    (:mod:`synth.analysis.robust`, "Scheduled gains")."""

    table: ScheduleTable
    cell: int

    @property
    def parameter(self) -> str:
        return self.table.parameter

    @property
    def bounds(self) -> tuple[float, float]:
        xs = self.table.breakpoints
        return xs[self.cell], xs[self.cell + 1]

    def vertices(self, box: UncertaintyBox) -> tuple[Gains, Gains]:
        """The gains at the ends of ``box``'s range of the parameter (inside the cell)."""
        low, high = box.ranges.get(self.parameter, self.bounds)
        return self.table.gains_at(low), self.table.gains_at(high)

    def at(self, point: dict[str, float]) -> Gains:
        """What the firmware runs at ``point``."""
        return self.table.gains_at(point[self.parameter])

    @property
    def segment(self) -> tuple[tuple[float, float], tuple[Gains, Gains]]:
        """The cell's affine data: its breakpoints and their gain sets (the robust digital
        verifier's gain balls, :func:`synth.analysis.robust_digital.gain_balls`)."""
        return self.bounds, (self.table.gains[self.cell], self.table.gains[self.cell + 1])


def cell_box(box: UncertaintyBox, table: ScheduleTable, cell: int) -> UncertaintyBox:
    """``box`` with the scheduling parameter's range replaced by the cell."""
    xs = table.breakpoints
    return box.with_range(table.parameter, xs[cell], xs[cell + 1]).with_width()


def _cell_centre(plant: Plant, design: DesignModel, box: UncertaintyBox,
                 table: ScheduleTable, cell: int) -> tuple:
    """``(gain map, cell box, midpoint, plant, design)`` of cell ``cell``: the plant and
    design at the midpoint of the scheduling parameter, the rest of ``box`` nominal."""
    gains = CellGains(table, cell)
    low, high = gains.bounds
    piece = cell_box(box, table, cell)
    middle = 0.5 * (low + high)
    centre_plant, centre_design = piece.model_at({table.parameter: middle}, plant, design)
    return gains, piece, middle, centre_plant, centre_design


def _confirmed(stability, piece: UncertaintyBox, gains, middle: float, centre_plant: Plant,
               centre_design: DesignModel, plain) -> dict | None:
    """A certificate's counterexample checked by the plain verdict ``plain(plant, gains,
    design)`` with the gains the firmware runs there (None: no counterexample)."""
    counterexample = next((c for c in stability if c.status == COUNTEREXAMPLE), None)
    if counterexample is None:
        return None
    point = {gains.parameter: middle, **counterexample.counterexample}
    at_plant, at_design = piece.model_at(point, centre_plant, centre_design)
    check = plain(at_plant, gains.at(point), at_design)
    return {"point": point, "verified": check.verified,
            "failed_checks": [c.name for c in check.failed()],
            "confirms": counterexample.key in check.failed_keys()}


def verify_cell(plant: Plant, design: DesignModel, requirements: Requirements,
                box: UncertaintyBox, table: ScheduleTable, cell: int,
                samples: int = 32, refine: int = 24) -> RobustVerdict:
    """Verify cell ``cell`` of ``table`` over the rest of ``box`` (module docstring)."""
    from .verify import verify

    start = time.perf_counter()
    gains, piece, middle, centre_plant, centre_design = _cell_centre(plant, design, box,
                                                                     table, cell)
    nominal = verify(centre_plant, table.gains_at(middle), centre_design, requirements)
    stability = (certify_box(piece, centre_plant, gains, centre_design)
                 if nominal.verified else [])
    confirmed = _confirmed(stability, piece, gains, middle, centre_plant, centre_design,
                           lambda p, g, d: verify(p, g, d, requirements))
    nominal_box = replace(piece, nominal={**piece.nominal, table.parameter: middle})
    worst = search_worst_cases(nominal_box, centre_plant, gains, centre_design, requirements,
                               samples, refine)
    return RobustVerdict(nominal_box, nominal.verified, stability, worst, None, confirmed,
                         time.perf_counter() - start)


def verify_digital_cell(plant: Plant, design: DesignModel, requirements: Requirements,
                        box: UncertaintyBox, table: ScheduleTable, cell: int,
                        sampled: SampledDesign, samples: int = 16, refine: int = 12):
    """Verify cell ``cell`` of ``table`` for the digital controller ``sampled`` over the rest
    of ``box`` (module docstring): a
    :class:`~synth.analysis.robust_digital.RobustDigitalVerdict` (no robust stability
    margin: the cell is the box)."""
    from .digital import verify_digital
    from .robust_digital import (
        RobustDigitalVerdict,
        certify_digital_box,
        check_box,
        hidden_mode,
        member_sampled,
        search_digital_worst_cases,
    )

    start = time.perf_counter()
    gains, piece, middle, centre_plant, centre_design = _cell_centre(plant, design, box,
                                                                     table, cell)
    check_box(piece, sampled, centre_plant, centre_design)
    nominal = verify_digital(centre_plant, table.gains_at(middle),
                             member_sampled(sampled, centre_design), requirements)
    stability = (certify_digital_box(piece, centre_plant, gains, centre_design, sampled)
                 if nominal.verified else [])
    confirmed = _confirmed(stability, piece, gains, middle, centre_plant, centre_design,
                           lambda p, g, d: verify_digital(p, g, member_sampled(sampled, d),
                                                          requirements))
    nominal_box = replace(piece, nominal={**piece.nominal, table.parameter: middle})
    worst = search_digital_worst_cases(nominal_box, centre_plant, gains, centre_design,
                                       sampled, requirements, samples, refine)
    return RobustDigitalVerdict(nominal_box, nominal.verified, stability, worst, None,
                                confirmed, time.perf_counter() - start, sampled,
                                hidden_mode(piece, centre_plant, centre_design, sampled))
