"""Robust synthesis: maximum nominal stiffness with gains verified for every plant and
delay in an uncertainty box (issue 8 item 4; docs/theory.md §11, "Robust synthesis").

Pipeline, a scenario exchange around the optimiser's frequency exchange:

1. scenarios: the nominal point and the box's ``2^n`` vertices (for more than
   :data:`VERTEX_PARAMETERS` parameters: the ``2n`` axis extremes and
   :data:`SOBOL_SCENARIOS` Sobol points instead);
2. IPOPT on every scenario's constraint block at once
   (:func:`synth.synthesis.formulation.build_scenarios`), objective the nominal stiffness ratio;
3. frequency exchange per scenario with the plain verifier: the one engine
   (:func:`synth.synthesis.exchange.exchange` on :class:`ScenarioLoops`), as for
   :func:`synth.synthesis.optimize.optimize`;
4. the robust verifier over the whole box (:func:`synth.analysis.robust.verify_robust`); its
   worst points become new scenarios and the problem is solved again from the last
   gains, until it verifies (the only success) or the round or scenario budget ends.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from ..analysis.robust_digital import cell_map
from ..analysis.verify import Verdict
from ..core import budget
from ..core.errors import InputError
from ..core.model import DesignModel, Gains, Plant
from ..core.requirements import Requirements
from ..core.sampling import SampledDesign
from ..core.uncertainty import UncertaintyBox
from . import formulation, polish
from .exchange import (
    TIGHTEN,
    Found,
    Start,
    State,
    exchange,
    joint_disk_at,
    polish_found,
    start_vectors,
)
from .optimize import OptimizationResult, SolverStats, optimize, starting_points
from .robust_digital_synthesis import RobustDigitalLoops
from .scenarios import RobustCandidate, ScenarioLoops

VERTEX_PARAMETERS = 4  # up to this many uncertain parameters: all 2^n vertices as scenarios
SOBOL_SCENARIOS = 8  # with more: axis extremes and this many Sobol points
MAX_SCENARIO_ROUNDS = 6  # robust verifications (solve, verify, add worst points) at most
MAX_SCENARIOS = 40  # scenarios at most
DEFER_RESERVE = 4.0  # a digital box certificate waits for the polish only while this many
#   times the time spent so far is left before the deadline (the polish must end in one)
NEW_PER_ROUND = 4  # worst points of the robust verifier taken per round
FREQUENCY_ROUNDS = 8  # frequency-exchange rounds per scenario round
SAME_POINT = 1e-6  # two points closer than this in unit-box coordinates are one scenario


@dataclass
class RobustSolverStats(SolverStats):
    """:class:`synth.synthesis.optimize.SolverStats` plus the scenario exchange."""

    scenarios: int = 0
    scenario_rounds: int = 0

    def as_dict(self) -> dict:
        return {**super().as_dict(), "scenarios": self.scenarios,
                "scenario_rounds": self.scenario_rounds}


@dataclass
class RobustOptimizationResult(OptimizationResult):
    """``success`` only when the robust verifier verified ``gains`` over ``box``;
    ``verdict`` is the plain verifier's at the nominal point."""

    box: UncertaintyBox | None = None
    robust: object | None = None  # synth.analysis.robust's verdict over the box (None: not reached)
    scenario_points: list[dict[str, float]] | None = None
    robust_digital: object | None = None  # synth.analysis.robust_digital's (a digital design)

    def to_dict(self) -> dict:
        data = super().to_dict()
        if self.robust_digital is not None:
            data["robust_digital"] = self.robust_digital.to_dict()
        if self.robust is not None:
            robust = {**self.robust.to_dict(), "verified": self.robust.verified,
                      "status": self.robust.status}
        elif not self.box and self.verdict is not None:  # nothing uncertain: the plain verdict
            robust = {"verified": self.success, "status": self.verdict.status,
                      "method": "no uncertain parameter: the plain verifier's verdict"}
        else:
            robust = {"verified": False, "status": "not verified"}
        data["robust"] = {**robust, "uncertainty": self.box.to_dict() if self.box else {},
                          "scenario_points": self.scenario_points or []}
        return data


def initial_scenarios(box: UncertaintyBox) -> list[dict[str, float]]:
    """The nominal point, then the vertices (at most :data:`VERTEX_PARAMETERS`
    parameters), else the axis extremes (each parameter at its bounds, the others
    nominal) and :data:`SOBOL_SCENARIOS` scrambled-Sobol points."""
    points = [box.nominal_point()]
    if len(box.names) <= VERTEX_PARAMETERS:
        candidates = box.vertices()
    else:
        candidates = [{**box.nominal_point(), name: bound}
                      for name in box.names for bound in box.ranges[name]]
        candidates += box.sample(SOBOL_SCENARIOS)
    for point in candidates:
        _add_distinct(points, point, box)
    return points


def _add_distinct(points: list[dict], point: dict, box: UncertaintyBox) -> bool:
    """Append ``point`` unless it is (within :data:`SAME_POINT`) one of ``points``; a
    parameter the point does not name (a worst point found over fewer parameters) is at its
    nominal value."""
    point = {**box.nominal_point(), **point}
    unit = box.to_unit(point)
    if any(np.max(np.abs(box.to_unit(p) - unit)) < SAME_POINT for p in points):
        return False
    points.append({n: float(point[n]) for n in box.names})
    return True


@dataclass
class ScenarioSolution:
    """Gains that pass the plain verifier at every scenario point (not more: only the
    robust verifier speaks for the box). ``gains`` None when no solve got there."""

    gains: Gains | None
    x: np.ndarray | None
    verdicts: list[Verdict]  # the plain verifier's, one per scenario (nominal first)
    diagnosis: str


class ScenarioSynthesis:
    """The multi-scenario NLP through the one engine (:func:`synth.synthesis.exchange.
    exchange` on :class:`ScenarioLoops`): state kept from one scenario round to the next
    (grids, the joint-loop disk, the last optimum, counters)."""

    def __init__(self, plant: Plant, design: DesignModel, requirements: Requirements,
                 box: UncertaintyBox, warm_start: Gains | None = None, verbose: bool = False,
                 loops: ScenarioLoops | None = None):
        self.plant, self.design, self.requirements, self.box = plant, design, requirements, box
        self.loops = loops or ScenarioLoops(plant, design, requirements, box, verbose)
        self.with_wc = requirements.certificate == "theorem3"
        self.wc0 = [math.log(formulation.bandwidth(plant, design) / 3)] if self.with_wc else []
        self.warm_start = warm_start
        self.starts = [*([warm_start] if warm_start else []), *starting_points(plant, design)]
        self.state = State([], requirements.joint_margin * (1 + TIGHTEN))
        self.x_best: np.ndarray | None = None

    @property
    def grids(self) -> list[np.ndarray]:
        return self.state.grids

    @property
    def joint_disk(self) -> float:
        return self.state.joint_disk

    def solve(self, points: list[dict[str, float]]) -> ScenarioSolution:
        """Maximise the nominal stiffness with every point's constraint block, starting
        from the last optimum when there is one (else the spread of pole placements, until
        two agree), then the frequency exchange per scenario (the engine, its grids and
        joint disk kept from round to round)."""
        box, loops = self.box, self.loops
        loops.at(points)
        self.state.grids += loops.initial_grids()[len(self.state.grids):]
        form = loops.formulation(self.state.grids)
        tries = [Start(self.x_best, True)] if self.x_best is not None else []
        tries += [Start(x0, g is self.warm_start)
                  for g, x0 in zip(self.starts, start_vectors(form, self.starts, self.wc0),
                                   strict=True)]
        # a digital box takes the first start IPOPT solves (the others, far from feasible
        # for every member, cost minutes each on the digital rows); the continuous one
        # waits for two starts to agree
        found = exchange(loops, self.state, tries, max_rounds=FREQUENCY_ROUNDS, min_starts=1,
                         agree=self.x_best is None and not loops.digital, max_candidates=2,
                         distinct=False, fresh=False)
        if not found.candidates:
            return ScenarioSolution(None, None, [], (
                f"no start led IPOPT to a point feasible for all {len(points)} scenarios of "
                f"the box ({box.describe()}): the requirements cannot all hold over it; try a "
                "narrower box, a larger psi or a smaller phase margin"))
        if found.x is not None:
            self.x_best = found.x
            return ScenarioSolution(found.gains, found.x, found.verdicts, "")
        return ScenarioSolution(None, None, found.verdicts, (
            f"no gains pass the plain verifier at all {len(points)} scenarios of the box "
            f"({box.describe()}); at the best candidate: "
            f"{_first_failure(found.verdicts, points)}"))

    def joint_disk_at(self, backoff: float) -> float:
        """The joint-loop disk the NLP asks at back-off ``backoff``
        (:func:`synth.synthesis.exchange.joint_disk_at`)."""
        return joint_disk_at(self.requirements, self.state.joint_disk, backoff)

    def polish(self, points: list[dict[str, float]], solution: ScenarioSolution,
               judged: RobustCandidate) -> polish.Polished:
        """The engine's polish (:func:`synth.synthesis.exchange.polish_found`) from a
        robust-verified ``solution``: each step solves every scenario's block with the
        back-off shrunk, and is kept only when the plain verifier passes at every scenario
        (else an exchange round adds its violation frequencies to that scenario's grid)
        and then the robust verifier verifies the box. The polished point's verdict is a
        :class:`RobustCandidate`."""
        self.loops.at(points)
        found = Found(solution.x, solution.gains, solution.verdicts, "optimal", 1)
        done, _, _ = polish_found(self.loops, self.state, found, judged,
                                  shrink_joint_disk=False)
        return done

    def stats(self, status: str, start: float, points: list, rounds: int) -> RobustSolverStats:
        state = self.state
        return RobustSolverStats(status, state.iterations, time.perf_counter() - start,
                                 max((g.size for g in state.grids), default=0),
                                 state.rounds, len(self.starts), state.solves,
                                 scenarios=len(points), scenario_rounds=rounds)

    @property
    def status(self) -> str:
        return self.state.status


def optimize_robust(plant: Plant, design: DesignModel, requirements: Requirements,
                    box: UncertaintyBox, warm_start: Gains | None = None,
                    max_rounds: int = MAX_SCENARIO_ROUNDS,
                    max_scenarios: int = MAX_SCENARIOS, verbose: bool = False,
                    polished: bool = True, sampled: SampledDesign | None = None,
                    workers: int = 1) -> RobustOptimizationResult:
    """Maximise the nominal ``K1 Ks / (Ks + K1 + K2)`` subject to the requirements at
    every plant and delay of ``box`` (see the module doc).

    Parameters
    ----------
    plant, design, requirements : the nominal problem, as for
        :func:`synth.synthesis.optimize.optimize`.
    box : the uncertainty box (:class:`synth.core.uncertainty.UncertaintyBox`); an empty box
        is the plain optimisation.
    warm_start : gains to start from first (a sweep's neighbour); the last round's gains
        start every later round.
    max_rounds, max_scenarios : the scenario-exchange budget.
    polished : finish with :func:`synth.synthesis.polish.polish` (issue 8 item 6), every
        step verified by the plain verifier at every scenario and then the robust verifier.
    sampled : a digital controller (:class:`synth.core.sampling.SampledDesign`): robust
        digital synthesis (:mod:`synth.synthesis.robust_digital_synthesis`), the digital
        rows per scenario, every scenario checked by the sampled-data verdict, the box by
        the robust digital verifier and the continuous robust verifier side by side.
    workers : processes for the robust digital synthesis's independent tasks, the box
        certificate's cells and the scenarios' verdicts
        (:func:`synth.analysis.robust_digital.cell_map`; the same answer for any number).

    Returns
    -------
    RobustOptimizationResult
        ``success`` only when ``synth.analysis.robust.verify_robust`` verified the gains over the
        box (and, with ``sampled``, ``synth.analysis.robust_digital.verify_robust_digital``
        too); otherwise a one-line ``diagnosis``.
    """
    start = time.perf_counter()
    if not box:
        plain = optimize(plant, design, requirements, warm_start=warm_start, verbose=verbose,
                         polished=polished, sampled=sampled)
        stats = RobustSolverStats(**vars(plain.stats), scenarios=1, scenario_rounds=0)
        return RobustOptimizationResult(plain.success, plain.gains, plain.verdict, stats,
                                        plain.diagnosis, plain.certificate_frequency, box,
                                        None, [])
    if design.is_nominal:
        raise InputError("synth optimize needs a delay or a derivative filter: the nominal "
                         "model alone puts no upper bound on the gains (paper, Sec. III-A); "
                         "give --delay or --filter")
    if design.delay_s > 0 and requirements.phase_margin_deg >= 60 - 1e-9:
        plain = optimize(plant, design, requirements)  # its one-line infeasibility diagnosis
        stats = RobustSolverStats(**vars(plain.stats))
        return RobustOptimizationResult(False, None, None, stats, plain.diagnosis, box=box)
    if sampled is None:
        synthesis = ScenarioSynthesis(plant, design, requirements, box, warm_start, verbose)
        return _scenario_rounds(synthesis, box, max_rounds, max_scenarios, polished, start)
    with cell_map(workers) as tasks_map:  # one pool for the whole synthesis
        loops = RobustDigitalLoops(plant, design, requirements, box, sampled, verbose,
                                   tasks_map)
        synthesis = ScenarioSynthesis(plant, sampled.continuous_equivalent(), requirements,
                                      box, warm_start, verbose, loops)
        return _scenario_rounds(synthesis, box, max_rounds, max_scenarios, polished, start)


def _scenario_rounds(synthesis: ScenarioSynthesis, box: UncertaintyBox, max_rounds: int,
                     max_scenarios: int, polished: bool, start: float
                     ) -> RobustOptimizationResult:
    """The scenario exchange of :func:`optimize_robust` (its module doc): solve on the
    scenarios, judge the box, add the box verdicts' worst points, until a verified box."""
    points = initial_scenarios(box)
    rv, solution, scenario_round = None, None, 0
    for scenario_round in range(1, max_rounds + 1):
        solution = synthesis.solve(points)
        if solution.gains is None:
            diagnosis = solution.diagnosis
            break
        # a digital box's certificate waits for the polish, which certifies the point it
        # keeps; near a deadline the round certifies at once (a polish cut short by the
        # deadline then keeps a certified start, as without the wait)
        defer = (polished and synthesis.loops.digital
                 and budget.remaining_s() >= DEFER_RESERVE * (time.perf_counter() - start))
        rv = (synthesis.loops.box_verdict(solution.gains, solution.verdicts, certify=False)
              if defer else synthesis.loops.box_verdict(solution.gains, solution.verdicts))
        if rv.verified or rv.screened:
            gains, verdicts, x = solution.gains, solution.verdicts, solution.x
            steps, backoff = 0, TIGHTEN
            if polished:
                done = synthesis.polish(points, solution, rv)
                verdicts, rv, x = done.verdict.verdicts, done.verdict, done.x
                gains, steps, backoff = verdicts[0].gains, done.steps, done.backoff
        if rv.verified:
            stats = synthesis.stats("optimal", start, points, scenario_round)
            stats.polish_steps, stats.backoff = steps, backoff
            stats.joint_disk = synthesis.joint_disk_at(backoff)
            return RobustOptimizationResult(
                True, gains, verdicts[0], stats,
                certificate_frequency=math.exp(x[4]) if synthesis.with_wc else None,
                box=box, robust=rv.robust, scenario_points=points,
                robust_digital=rv.robust_digital)
        added = [p for p in rv.worst_points[:NEW_PER_ROUND] if _add_distinct(points, p, box)]
        if not added:
            diagnosis = (f"the robust verifier says {rv.status} over {box.describe()}, and "
                         "its worst points are already scenarios that the plain verifier "
                         f"passes ({len(points)} scenarios, {scenario_round} rounds)")
            break
        if len(points) > max_scenarios:
            diagnosis = (f"scenario budget ({max_scenarios}) spent: the robust verifier still "
                         f"finds failing points, e.g. {_describe_point(added[0])}")
            break
    else:
        diagnosis = (f"round budget ({max_rounds} scenario rounds, {len(points)} scenarios) "
                     f"spent: the robust verifier says {rv.status if rv else 'nothing'} over "
                     f"{box.describe()}")
    verdicts = solution.verdicts if solution else []
    stats = synthesis.stats("not_verified" if verdicts else synthesis.status, start, points,
                            scenario_round)
    return RobustOptimizationResult(False, None, verdicts[0] if verdicts else None, stats,
                                    f"no robust gains: {diagnosis}", box=box,
                                    robust=rv.robust if rv else None, scenario_points=points,
                                    robust_digital=rv.robust_digital if rv else None)


def _describe_point(point: dict[str, float]) -> str:
    return ", ".join(f"{n} = {v:.4g}" for n, v in point.items())


def _first_failure(verdicts: list[Verdict], points: list[dict]) -> str:
    for verdict, point in zip(verdicts, points, strict=False):
        if not verdict.verified:
            failed = "; ".join(f"{c.name}: {c.measured} (limit {c.limit})"
                               for c in verdict.failed())
            return f"at {_describe_point(point)}: {failed}"
    return "no verdict"
