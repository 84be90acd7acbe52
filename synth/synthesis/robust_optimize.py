"""Robust synthesis: maximum nominal stiffness with gains verified for every plant and
delay in an uncertainty box (issue 8 item 4; docs/theory.md §11, "Robust synthesis").

Pipeline, a scenario exchange around the optimiser's frequency exchange:

1. scenarios: the nominal point and the box's ``2^n`` vertices (for more than
   :data:`VERTEX_PARAMETERS` parameters: the ``2n`` axis extremes and
   :data:`SOBOL_SCENARIOS` Sobol points instead);
2. IPOPT on every scenario's constraint block at once
   (:func:`synth.synthesis.formulation.build_scenarios`), objective the nominal stiffness ratio;
3. frequency exchange per scenario with the plain verifier, as in
   :func:`synth.synthesis.optimize.optimize`;
4. the robust verifier over the whole box (:func:`synth.analysis.robust.verify_robust`); its
   worst points become new scenarios and the problem is solved again from the last
   gains, until it verifies (the only success) or the round or scenario budget ends.
"""

from __future__ import annotations

import functools
import math
import time
from dataclasses import dataclass

import numpy as np

from ..analysis.checks import WINDING, CheckKey
from ..analysis.margins import required_disk_radius
from ..analysis.verify import Verdict, verify
from ..core import budget
from ..core.errors import InputError
from ..core.model import DesignModel, Gains, Plant
from ..core.requirements import Requirements
from ..core.uncertainty import UncertaintyBox
from . import formulation, polish
from .optimize import (
    JOINT_DISK,
    MAX_GRID,
    STATUS_MAP,
    TIGHTEN,
    USABLE,
    OptimizationResult,
    SolverStats,
    _same,
    _solve,
    optimize,
    refined_grid,
    starting_points,
    violation_frequencies,
)

VERTEX_PARAMETERS = 4  # up to this many uncertain parameters: all 2^n vertices as scenarios
SOBOL_SCENARIOS = 8  # with more: axis extremes and this many Sobol points
MAX_SCENARIO_ROUNDS = 6  # robust verifications (solve, verify, add worst points) at most
MAX_SCENARIOS = 40  # scenarios at most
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

    def to_dict(self) -> dict:
        data = super().to_dict()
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


@functools.lru_cache(maxsize=8)
def _cached_build(scenarios, certificate, slots, verbose) -> formulation.Formulation:
    return formulation.build_scenarios(scenarios, certificate, slots, verbose=verbose)


def _formulation(scenarios, certificate, grids, verbose) -> formulation.Formulation:
    slots = 16 * math.ceil(max(g.size for g in grids) / 16)
    return _cached_build(tuple(scenarios), certificate, slots, verbose)


@dataclass
class RobustCandidate:
    """A polish step's verdict: the plain verifier's at every scenario, then (only when they
    all pass) the robust verifier's over the box; ``verified`` only when that one is."""

    verdicts: list[Verdict]
    robust: object | None

    @property
    def verified(self) -> bool:
        return self.robust is not None and self.robust.verified


@dataclass
class ScenarioSolution:
    """Gains that pass the plain verifier at every scenario point (not more: only the
    robust verifier speaks for the box). ``gains`` None when no solve got there."""

    gains: Gains | None
    x: np.ndarray | None
    verdicts: list[Verdict]  # the plain verifier's, one per scenario (nominal first)
    diagnosis: str


class ScenarioSynthesis:
    """The multi-scenario NLP with its per-scenario frequency exchange: state kept from one
    scenario round to the next (grids, the joint-loop disk, the last optimum, counters)."""

    def __init__(self, plant: Plant, design: DesignModel, requirements: Requirements,
                 box: UncertaintyBox, warm_start: Gains | None = None, verbose: bool = False):
        self.plant, self.design, self.requirements, self.box = plant, design, requirements, box
        self.verbose = verbose
        self.alpha = required_disk_radius(math.radians(requirements.phase_margin_deg)) * (
            1 + TIGHTEN)
        self.psi = requirements.psi_rad * (1 - TIGHTEN)
        self.joint_disk = requirements.joint_margin * (1 + TIGHTEN)
        self.with_wc = requirements.certificate == "theorem3"
        self.wc0 = [math.log(formulation.bandwidth(plant, design) / 3)] if self.with_wc else []
        self.warm_start = warm_start
        self.starts = [*([warm_start] if warm_start else []), *starting_points(plant, design)]
        self.grids: list[np.ndarray] = []
        self.x_best: np.ndarray | None = None
        self.counters = {"iterations": 0, "solves": 0, "frequency_rounds": 0}
        self.status = "no_feasible_start"

    def _solve(self, form, x0, parameters, warm):
        x, raw, its = _solve(form, x0, parameters, warm)
        self.counters["iterations"] += its
        self.counters["solves"] += 1
        self.status = STATUS_MAP.get(raw, "failed")
        return x, self.status

    def solve(self, points: list[dict[str, float]], exchange: bool = True) -> ScenarioSolution:
        """Maximise the nominal stiffness with every point's constraint block, starting
        from the last optimum when there is one (else the spread of pole placements, until
        two agree), then the frequency exchange per scenario. ``exchange`` False: the first
        usable solve on the initial grids only, not verified (a quick estimate: its
        ``verdicts`` are empty)."""
        box = self.box
        models = [box.model_at(p, self.plant, self.design) for p in points]
        self.grids += [formulation.initial_grid(*m) for m in models[len(self.grids):]]
        form = _formulation(models, self.requirements.certificate, self.grids, self.verbose)
        parameters = form.parameters(self.grids, self.psi, self.alpha, self.joint_disk)
        tries = [(self.x_best, True)] if self.x_best is not None else []
        tries += [(np.concatenate([form.scaling.to_z(list(g.as_dict().values())), self.wc0]),
                   g is self.warm_start) for g in self.starts]
        candidates = []
        for x0, warm in tries:
            budget.check("the robust optimiser's starts")
            x, status = self._solve(form, x0, parameters, warm)
            if status in USABLE:
                candidates.append((float(form.objective_function(x)), x, x0))
                candidates.sort(key=lambda c: c[0])
                if not exchange or self.x_best is not None or (
                        len(candidates) >= 2 and _same(candidates[0][0], candidates[1][0])):
                    break  # an estimate, from the last round's optimum, or two starts agree
        if not candidates:
            return ScenarioSolution(None, None, [], (
                f"no start led IPOPT to a point feasible for all {len(points)} scenarios of "
                f"the box ({box.describe()}): the requirements cannot all hold over it; try a "
                "narrower box, a larger psi or a smaller phase margin"))
        if not exchange:
            x = candidates[0][1]
            return ScenarioSolution(Gains(*map(float, form.scaling.to_gains(x[:4]))), x, [], "")
        verdicts: list[Verdict] = []
        for _, x_candidate, x_start in candidates[:2]:
            x, verdicts = self._frequency_exchange(x_candidate, x_start, models)
            if x is not None:
                self.x_best = x
                return ScenarioSolution(Gains(*map(float, form.scaling.to_gains(x[:4]))), x,
                                        verdicts, "")
        return ScenarioSolution(None, None, verdicts, (
            f"no gains pass the plain verifier at all {len(points)} scenarios of the box "
            f"({box.describe()}); at the best candidate: {_first_failure(verdicts, points)}"))

    def _frequency_exchange(self, x, x_start, models):
        """Verify ``x`` at every scenario with the plain verifier; add the frequencies of
        the violations to that scenario's grid and solve again (warm), as in
        :func:`synth.synthesis.optimize.optimize`. Returns (x or None, the last verdicts)."""
        certificate = self.requirements.certificate
        joint_restarts = 0
        verdicts: list[Verdict] = []
        form = _formulation(models, certificate, self.grids, self.verbose)
        for _ in range(FREQUENCY_ROUNDS):
            budget.check("the robust optimiser's frequency rounds")
            gains = Gains(*form.scaling.to_gains(x[:4]))
            wc = math.exp(x[4]) if self.with_wc else None
            verdicts = [verify(p, gains, d, self.requirements, certificate_frequency=wc)
                        for p, d in models]
            if all(v.verified for v in verdicts):
                return x, verdicts
            x_from, changed = x, False
            for index, verdict in enumerate(verdicts):
                if verdict.verified:
                    continue
                failed = verdict.failed_keys()
                if failed & WINDING:
                    return None, verdicts  # wrong winding of L1 or L2: no grid point repairs it
                new = violation_frequencies(verdict)
                if CheckKey.DESIGN_JOINT in failed and self.joint_disk < JOINT_DISK:
                    # as in optimize(): the joint-loop disk on, again from the stable start
                    if not self.joint_disk:
                        self.joint_disk = JOINT_DISK
                    elif joint_restarts:
                        self.joint_disk = min(JOINT_DISK, self.joint_disk * math.sqrt(10))
                    joint_restarts += 1
                    x_from = x_start
                    new.append(verdict.data["joint_loop"].get("disk_at_rad_s")
                               or self.grids[index][-1])
                refined = refined_grid(self.grids[index], new)
                if refined.size > MAX_GRID:
                    return None, verdicts
                changed |= refined.size > self.grids[index].size
                self.grids[index] = refined
            if not changed:
                return None, verdicts
            self.counters["frequency_rounds"] += 1
            form = _formulation(models, certificate, self.grids, self.verbose)
            parameters = form.parameters(self.grids, self.psi, self.alpha, self.joint_disk)
            for x_try in (x_from, x_start):  # warm start first; its own start if that fails
                x, status = self._solve(form, x_try, parameters, x_try is not x_start)
                if status in USABLE:
                    break
            if status not in USABLE:
                return None, verdicts
        return None, verdicts

    def joint_disk_at(self, backoff: float) -> float:
        """The joint-loop disk the NLP asks at back-off ``backoff``: the optimiser's own
        guard (``JOINT_DISK``) once switched on, else the required one, ``R (1 + b)``."""
        required = self.requirements.joint_margin
        own = self.joint_disk > required * (1 + TIGHTEN) * (1 + 1e-12)
        return self.joint_disk if own else required * (1 + backoff)

    def polish(self, points: list[dict[str, float]], solution: ScenarioSolution, robust
               ) -> polish.Polished:
        """:func:`synth.synthesis.polish.polish` from a robust-verified ``solution``: each
        step solves every scenario's block with the back-off shrunk, and is kept only when
        the plain verifier passes at every scenario (else an exchange round adds its
        violation frequencies to that scenario's grid) and then the robust verifier
        verifies the box. The polished point's verdict is a :class:`RobustCandidate`."""
        from ..analysis.robust import verify_robust

        models = [self.box.model_at(p, self.plant, self.design) for p in points]
        radius = required_disk_radius(math.radians(self.requirements.phase_margin_deg))

        def solve_at(x_from: np.ndarray, backoff: float):
            form = _formulation(models, self.requirements.certificate, self.grids,
                                self.verbose)
            parameters = form.parameters(self.grids, self.requirements.psi_rad * (1 - backoff),
                                         radius * (1 + backoff), self.joint_disk_at(backoff))
            before = self.counters["iterations"]
            x, status = self._solve(form, x_from, parameters, True)
            return (x if status in USABLE else None), self.counters["iterations"] - before

        form = _formulation(models, self.requirements.certificate, self.grids, self.verbose)

        def verify_candidate(x: np.ndarray) -> RobustCandidate:
            gains = Gains(*map(float, form.scaling.to_gains(x[:4])))
            wc = math.exp(x[4]) if self.with_wc else None
            verdicts = [verify(p, gains, d, self.requirements, certificate_frequency=wc)
                        for p, d in models]
            if not all(v.verified for v in verdicts):
                return RobustCandidate(verdicts, None)
            return RobustCandidate(verdicts, verify_robust(self.plant, gains, self.design,
                                                           self.requirements, self.box))

        def refine(failed: RobustCandidate) -> bool:
            changed = False
            for index, verdict in enumerate(failed.verdicts):
                if verdict.verified:
                    continue
                new = violation_frequencies(verdict)
                if CheckKey.DESIGN_JOINT in verdict.failed_keys():
                    new += [w for w in [verdict.data["joint_loop"].get("disk_at_rad_s")] if w]
                grown = refined_grid(self.grids[index], new)
                if grown.size > MAX_GRID:
                    return False
                changed |= grown.size > self.grids[index].size
                self.grids[index] = grown
            return changed  # a box-only failure (every scenario passes): the polish ends

        return polish.polish(solve_at, verify_candidate,
                             lambda x: float(form.objective_function(x)), solution.x,
                             RobustCandidate(solution.verdicts, robust), TIGHTEN, refine)

    def stats(self, status: str, start: float, points: list, rounds: int) -> RobustSolverStats:
        return RobustSolverStats(status, self.counters["iterations"], time.perf_counter() - start,
                                 max((g.size for g in self.grids), default=0),
                                 self.counters["frequency_rounds"], len(self.starts),
                                 self.counters["solves"], scenarios=len(points),
                                 scenario_rounds=rounds)


def optimize_robust(plant: Plant, design: DesignModel, requirements: Requirements,
                    box: UncertaintyBox, warm_start: Gains | None = None,
                    max_rounds: int = MAX_SCENARIO_ROUNDS,
                    max_scenarios: int = MAX_SCENARIOS, verbose: bool = False,
                    polished: bool = True) -> RobustOptimizationResult:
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

    Returns
    -------
    RobustOptimizationResult
        ``success`` only when ``synth.analysis.robust.verify_robust`` verified the gains over the
        box; otherwise a one-line ``diagnosis``.
    """
    from ..analysis.robust import verify_robust

    start = time.perf_counter()
    if not box:
        plain = optimize(plant, design, requirements, warm_start=warm_start, verbose=verbose,
                         polished=polished)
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
    synthesis = ScenarioSynthesis(plant, design, requirements, box, warm_start, verbose)
    points = initial_scenarios(box)
    rv, solution, scenario_round = None, None, 0
    for scenario_round in range(1, max_rounds + 1):
        solution = synthesis.solve(points)
        if solution.gains is None:
            diagnosis = solution.diagnosis
            break
        rv = verify_robust(plant, solution.gains, design, requirements, box)
        if rv.verified:
            gains, verdicts, x = solution.gains, solution.verdicts, solution.x
            steps, backoff = 0, TIGHTEN
            if polished:
                done = synthesis.polish(points, solution, rv)
                verdicts, rv, x = done.verdict.verdicts, done.verdict.robust, done.x
                gains, steps, backoff = verdicts[0].gains, done.steps, done.backoff
            stats = synthesis.stats("optimal", start, points, scenario_round)
            stats.polish_steps, stats.backoff = steps, backoff
            stats.joint_disk = synthesis.joint_disk_at(backoff)
            return RobustOptimizationResult(
                True, gains, verdicts[0], stats,
                certificate_frequency=math.exp(x[4]) if synthesis.with_wc else None,
                box=box, robust=rv, scenario_points=points)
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
                                    f"no robust gains: {diagnosis}", box=box, robust=rv,
                                    scenario_points=points)


def _describe_point(point: dict[str, float]) -> str:
    return ", ".join(f"{n} = {v:.4g}" for n, v in point.items())


def _first_failure(verdicts: list[Verdict], points: list[dict]) -> str:
    for verdict, point in zip(verdicts, points, strict=False):
        if not verdict.verified:
            failed = "; ".join(f"{c.name}: {c.measured} (limit {c.limit})"
                               for c in verdict.failed())
            return f"at {_describe_point(point)}: {failed}"
    return "no verdict"
