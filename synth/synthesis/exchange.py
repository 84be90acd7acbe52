"""One synthesis engine: the frequency-exchange method over a small loops interface.

Every optimiser of synth (continuous :func:`synth.synthesis.optimize.optimize`, digital
:mod:`synth.synthesis.digital_synthesis`, robust :mod:`synth.synthesis.robust_optimize`,
robust digital :mod:`synth.synthesis.robust_digital_synthesis`) is this one loop
(docs/theory.md §3, §6, §11, §12):

1. solve the gridded NLP (:mod:`synth.synthesis.formulation`) from well-spread starts
   until two agree on the best optimum;
2. for each distinct candidate: verify it on the continuum (every scenario's verdict);
3. add the frequencies where a verdict failed to that scenario's grid
   (:func:`synth.analysis.verify.violation_frequencies`); when the joint went unstable
   between grid points, switch on the joint disk ``|1 + L3| >= r`` and go again from
   the candidate's stable start;
4. re-solve warm from the last point, cold from the candidate's start if that fails,
   until every verdict passes (the only success), the grid budget ends or nothing new
   is found;
5. :func:`polish`: shrink the back-off ``TIGHTEN`` from the verified point, each step
   verified (:mod:`synth.synthesis.polish`).

What differs between the optimisers is a :class:`Loops` implementation: which scenarios
(one plant, or the plants of an uncertainty box), which NLP rows (the continuous loops,
or the digital loops on the unit circle with Schur rows, per scenario) and which verdicts
(plain, sampled-data, robust, robust digital side by side with robust). The
formulation owns its parameter layout (:meth:`synth.synthesis.formulation.Formulation.
parameters`, ``with_forms``); a loops implementation only hands it the forms.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field, replace
from typing import Any, Protocol

import numpy as np

from ..analysis.checks import JOINT_STABILITY, WINDING
from ..analysis.margins import required_disk_radius
from ..analysis.verify import Verdict, verify, violation_frequencies
from ..core import budget
from ..core.errors import InputError, SolverError
from ..core.model import DesignModel, Gains, Plant
from ..core.requirements import Requirements
from . import formulation, polish

# IPOPT return_status -> synth's own status values
STATUS_MAP = {
    "Solve_Succeeded": "optimal",
    "Solved_To_Acceptable_Level": "acceptable",
    "Infeasible_Problem_Detected": "infeasible",
    "Maximum_Iterations_Exceeded": "iteration_limit",
    "Restoration_Failed": "restoration_failed",
    "Search_Direction_Becomes_Too_Small": "stalled",
    "Error_In_Step_Computation": "numerical_error",
    "Diverging_Iterates": "unbounded",
    "Invalid_Number_Detected": "numerical_error",
    "Maximum_CpuTime_Exceeded": "time_limit",
}
USABLE = {"optimal", "acceptable", "stalled"}

TIGHTEN = 2e-3  # relative back-off of alpha and psi on the grid, so the continuum passes
JOINT_DISK = 0.1  # radius kept around -1 by the joint loop L3 once the joint went unstable
# (unless a larger one is required)
JOINT_DISK_FLOOR = 1e-3  # the smallest such disk the polish tries
JOINT_DISK_SHRINK = 0.5  # the polish's factor between such disks (L3 may cross -1 between
# grid points once the disk is gone: smaller steps than the back-off's, each verified)
MAX_GRID = 400  # frequencies at most, after exchange rounds
SPREAD = (0.9, 0.96, 0.99, 1.0, 1.01, 1.04, 1.1)  # points added around each violation
MAX_CANDIDATES = 3  # distinct local optima taken through the exchange method
MIN_STARTS = 3  # starts solved before two agreeing on the best optimum may end the search
# (2 when a start is given)


def _agree(candidates: list) -> bool:
    return len(candidates) >= 2 and _same(candidates[0].objective, candidates[1].objective)


def _same(a: float, b: float) -> bool:
    return abs(a - b) <= 1e-6 * max(abs(a), abs(b))


def refined_grid(grid: np.ndarray, frequencies: list[float]) -> np.ndarray:
    """``grid`` with points added around each of ``frequencies`` [rad/s] (exchange step)."""
    if not frequencies:
        return grid
    return np.union1d(grid, np.concatenate([np.asarray(frequencies) * f for f in SPREAD]))


def formulation_for(plant: Plant, design: DesignModel, certificate: str, grid_size: int,
                    verbose: bool = False, schedule: bool = False,
                    schur_forms: tuple = (), digital_joint: bool = False
                    ) -> formulation.Formulation:
    """A CasADi build with room for ``grid_size`` frequencies (rounded up to a multiple of
    16, so exchange rounds rarely rebuild); grid and ψ are parameters. ``schur_forms``:
    characteristic polynomials in ``z`` affine in the gains, kept Schur stable;
    ``digital_joint``: the joint disk on the digital joint loop (digital_synthesis)."""
    return _cached_build(plant, design, certificate, 16 * math.ceil(grid_size / 16), verbose,
                         schedule, schur_forms, digital_joint)


@functools.lru_cache(maxsize=16)
def _cached_build(plant, design, certificate, slots, verbose, schedule, schur_forms,
                  digital_joint=False) -> formulation.Formulation:
    return formulation.build(plant, design, certificate, slots=slots, verbose=verbose,
                             target_stiffness=schedule, schur_forms=schur_forms,
                             digital_joint=digital_joint)


def solve_nlp(form: formulation.Formulation, x0: np.ndarray, parameters: np.ndarray,
              warm: bool = False):
    """IPOPT on ``form`` from ``x0``: (x, raw return_status, iterations); a CasADi error is
    a :class:`~synth.core.errors.SolverError`."""
    try:
        return form.solve(x0, parameters, warm)
    except RuntimeError as err:
        raise SolverError(f"IPOPT failed: {err}") from err


class Loops(Protocol):
    """What the engine needs of an optimiser: its scenarios' grids, NLP and verdicts.

    ``requirements``: what every verdict checks; ``with_wc``: the decision vector holds
    ``log wc`` after the gains (Theorem 3).
    """

    requirements: Requirements
    with_wc: bool

    def initial_grids(self) -> list[np.ndarray]:
        """One starting frequency grid [rad/s] per scenario."""

    def formulation(self, grids: list[np.ndarray]) -> formulation.Formulation:
        """The NLP with room for ``grids`` (cached builds)."""

    def parameters(self, form: formulation.Formulation, grids: list[np.ndarray], psi: float,
                   alpha: float, joint_disk: float, target: float) -> np.ndarray:
        """``form``'s parameter vector on ``grids``: ψ, the disk radius ``alpha``, the
        joint disk, a gain schedule's target stiffness [Nm/rad] and the loops' own forms
        (written by the formulation's layout)."""

    def verdicts(self, gains: Gains, wc: float | None, x: np.ndarray) -> list[Verdict]:
        """The verdict at every scenario (nominal first) of the gains (``x`` the decision
        vector they came from)."""

    def judge(self, gains: Gains, wc: float | None) -> Any:
        """The polish's verdict on gains (``verified`` decides; the scenario verdicts are
        :meth:`scenario_verdicts` of it)."""

    def scenario_verdicts(self, judged: Any) -> list[Verdict]:
        """The per-scenario verdicts inside a :meth:`judge` answer."""


@dataclass
class Start:
    """A decision vector to solve from; ``warm``: near the optimum (small barrier)."""

    x0: np.ndarray
    warm: bool = False


@dataclass
class Candidate:
    objective: float
    x: np.ndarray
    status: str
    x_start: np.ndarray


@dataclass
class State:
    """The engine's state: one grid per scenario, the joint disk, the counters.

    A robust synthesis keeps one :class:`State` from one scenario round to the next.
    """

    grids: list[np.ndarray]
    joint_disk: float
    iterations: int = 0
    solves: int = 0
    rounds: int = 0  # exchange rounds (re-solves after verdicts added frequencies)
    status: str = "no_feasible_start"  # the last solve's


@dataclass
class Found:
    """The exchange's answer. ``x`` None: no candidate verified (``first_failure`` the first
    failing verdict seen, ``verdicts`` the last candidate's last verdicts)."""

    x: np.ndarray | None
    gains: Gains | None
    verdicts: list[Verdict]
    status: str  # the status of the solve that gave ``x`` (or the last one)
    candidates: int  # usable solves from the starts
    first_failure: Verdict | None = None
    form: formulation.Formulation | None = field(default=None, repr=False)


def design_parameters(requirements: Requirements) -> tuple[float, float]:
    """``(alpha, psi)`` the grid asks: the required disk raised and ψ lowered by
    ``TIGHTEN`` so the continuum passes between grid points."""
    alpha = required_disk_radius(math.radians(requirements.phase_margin_deg)) * (1 + TIGHTEN)
    return alpha, requirements.psi_rad * (1 - TIGHTEN)


def _solve(state: State, form, x0, parameters, warm: bool) -> tuple[np.ndarray, str]:
    x, raw, its = solve_nlp(form, x0, parameters, warm)
    state.iterations += its
    state.solves += 1
    state.status = STATUS_MAP.get(raw, "failed")
    return x, state.status


def exchange(loops: Loops, state: State, starts: list[Start], *, max_rounds: int = 8,
             min_starts: int = MIN_STARTS, agree: bool = True,
             max_candidates: int = MAX_CANDIDATES, distinct: bool = True,
             fresh: bool = True, psi: float | None = None, alpha: float | None = None,
             target: float = 0.0) -> Found:
    """The frequency-exchange method (module doc, steps 1-4) over ``loops``.

    ``starts`` are solved in turn until ``min_starts`` gave usable optima and (with
    ``agree``) the best two agree; then up to ``max_candidates`` candidates (``distinct``:
    skipping one with the same objective as one taken) go through at most ``max_rounds``
    exchange rounds each. ``fresh``: each candidate starts from the initial grids and the
    required joint disk (else the grids and disk of ``state`` carry over, as a robust
    synthesis keeps them between scenario rounds). ``psi``, ``alpha``: the grid's (default
    :func:`design_parameters`); ``target``: the fixed stiffness of a gain schedule.
    An exchange round ends the candidate when no scenario's grid grew and the joint disk
    did not change (nothing new to solve), or a grid outgrew ``MAX_GRID``.
    """
    requirements = loops.requirements
    default_alpha, default_psi = design_parameters(requirements)
    alpha = default_alpha if alpha is None else alpha
    psi = default_psi if psi is None else psi
    required_disk = requirements.joint_margin * (1 + TIGHTEN)
    initial = [g.copy() for g in state.grids]
    form = loops.formulation(state.grids)
    parameters = loops.parameters(form, state.grids, psi, alpha, state.joint_disk, target)
    candidates: list[Candidate] = []
    for index, start in enumerate(starts):
        budget.check("the optimiser's starts")
        x, status = _solve(state, form, start.x0, parameters, start.warm)
        if status in USABLE:
            candidates.append(Candidate(float(form.objective_function(x)), x, status,
                                        start.x0))
            candidates.sort(key=lambda c: c.objective)
            if index + 1 >= min_starts and (not agree or _agree(candidates)):
                break  # the best optimum was reached from two different starts
    first_failure: Verdict | None = None
    verdicts: list[Verdict] = []
    seen: list[float] = []
    for candidate in candidates[:max_candidates]:
        if distinct and any(_same(candidate.objective, other) for other in seen):
            continue  # the same optimum, reached from another start
        seen.append(candidate.objective)
        if fresh:
            state.grids, state.joint_disk = [g.copy() for g in initial], required_disk
        x, status, x_start, joint_restarts = candidate.x, candidate.status, candidate.x_start, 0
        form = loops.formulation(state.grids)
        for _ in range(max_rounds):
            budget.check("the optimiser's exchange rounds")
            try:
                gains = Gains(*map(float, form.scaling.to_gains(x[:4])))
            except InputError:  # IPOPT left the handled gain range: not a candidate
                break
            wc = math.exp(x[4]) if loops.with_wc else None
            verdicts = loops.verdicts(gains, wc, x)
            if all(v.verified for v in verdicts):
                return Found(x, gains, verdicts, status, len(candidates), first_failure, form)
            if first_failure is None:
                first_failure = next(v for v in verdicts if not v.verified)
            x_from, grew, disk_before, stop = x, False, state.joint_disk, False
            for index, verdict in enumerate(verdicts):
                if verdict.verified:
                    continue
                failed = verdict.failed_keys()
                if failed & WINDING:
                    stop = True  # wrong winding of L1 or L2: no grid point repairs it
                    break
                new = violation_frequencies(verdict)
                if failed & JOINT_STABILITY and state.joint_disk < JOINT_DISK:
                    # L3 crossed -1 between grid points: again from the stable start, with
                    # L3's closest approach on the grid and the disk switched on (a required
                    # disk grows by sqrt(10) from the second restart on)
                    if not state.joint_disk:
                        state.joint_disk = JOINT_DISK
                    elif joint_restarts:
                        state.joint_disk = min(JOINT_DISK, state.joint_disk * math.sqrt(10))
                    joint_restarts += 1
                    x_from = x_start
                    new.append(verdict.data["joint_loop"].get("disk_at_rad_s")
                               or state.grids[index][-1])
                refined = refined_grid(state.grids[index], new)
                if refined.size > MAX_GRID:
                    stop = True
                    break
                grew |= refined.size > state.grids[index].size
                state.grids[index] = refined
            if stop or not (grew or state.joint_disk != disk_before):
                break
            state.rounds += 1
            form = loops.formulation(state.grids)
            parameters = loops.parameters(form, state.grids, psi, alpha, state.joint_disk,
                                          target)
            for x_try in (x_from, x_start):  # warm start first; its own start if that fails
                x, status = _solve(state, form, x_try, parameters, x_try is not x_start)
                if status in USABLE:
                    break
            if status not in USABLE:
                break
    return Found(None, None, verdicts, state.status, len(candidates), first_failure)


def own_joint_disk(requirements: Requirements, joint_disk: float) -> bool:
    """Whether ``joint_disk`` is the optimiser's own guard (``JOINT_DISK``), larger than the
    required one ``R (1 + TIGHTEN)``."""
    return joint_disk > requirements.joint_margin * (1 + TIGHTEN) * (1 + 1e-12)


def joint_disk_at(requirements: Requirements, joint_disk: float, backoff: float) -> float:
    """The joint-loop disk the NLP asks at back-off ``backoff``: the optimiser's own guard
    once switched on, else the required one, ``R (1 + b)``."""
    if own_joint_disk(requirements, joint_disk):
        return joint_disk
    return requirements.joint_margin * (1 + backoff)


def polish_found(loops: Loops, state: State, found: Found, judged: Any,
                 shrink_joint_disk: bool = True) -> tuple[polish.Polished, float, float]:
    """:func:`synth.synthesis.polish.polish` from the verified ``found`` (``judged`` its
    :meth:`Loops.judge` verdict) on the exchange's grids, each step judged by
    ``loops.judge`` (module doc, step 5), or, when the loops have a ``screen(gains, wc)``
    (a cheaper test that can only reject, with the scenario verdicts for ``refine``), each
    step by the screen and ``loops.judge`` on the last step kept (``polish``'s ``screen``).

    First the back-off ``b``: the grid asks ``alpha (1 + b)``, ``psi (1 - b)`` and a
    required joint disk ``R (1 + b)``. Then (``shrink_joint_disk``), if the optimiser
    switched on a larger joint disk itself (``JOINT_DISK``, a guard of the joint's
    stability, no requirement), that disk shrinks by ``JOINT_DISK_SHRINK`` a step, down to
    ``max(R (1 + b), JOINT_DISK_FLOOR)``; the verdict's joint stability decides. A failing
    step's verdicts add their violation frequencies to the scenario grids (an exchange
    round). Returns the polish (steps, solves and iterations of both phases, also added
    to ``state``), its back-off and its joint disk.
    """
    requirements = loops.requirements
    radius = required_disk_radius(math.radians(requirements.phase_margin_deg))
    joint_disk = state.joint_disk
    own = own_joint_disk(requirements, joint_disk)

    def solve_at(x_from: np.ndarray, backoff: float, disk: float):
        form = loops.formulation(state.grids)
        parameters = loops.parameters(form, state.grids, requirements.psi_rad * (1 - backoff),
                                      radius * (1 + backoff), disk, 0.0)
        solution, raw, iterations = solve_nlp(form, x_from, parameters, warm=True)
        return (solution if STATUS_MAP.get(raw) in USABLE else None), iterations

    form = found.form or loops.formulation(state.grids)

    def verify_candidate(z: np.ndarray):
        gains = Gains(*map(float, form.scaling.to_gains(z[:4])))
        return loops.judge(gains, math.exp(z[4]) if loops.with_wc else None)

    def objective(z: np.ndarray) -> float:
        return float(form.objective_function(z))

    screen = None
    if getattr(loops, "screen", None) is not None:  # a cheaper test that can only reject
        def screen(z: np.ndarray):
            gains = Gains(*map(float, form.scaling.to_gains(z[:4])))
            return loops.screen(gains, math.exp(z[4]) if loops.with_wc else None)

    def refine(failed) -> bool:
        grew = False
        for index, verdict in enumerate(loops.scenario_verdicts(failed)):
            if verdict.verified:
                continue
            new = violation_frequencies(verdict)
            if JOINT_STABILITY & verdict.failed_keys():
                new += [w for w in [verdict.data["joint_loop"].get("disk_at_rad_s")] if w]
            grown = refined_grid(state.grids[index], new)
            if grown.size > MAX_GRID:
                return False
            grew |= grown.size > state.grids[index].size
            state.grids[index] = grown
        return grew  # nothing new (a box-only failure: every scenario passes): it ends

    def required_disk(backoff: float) -> float:
        return requirements.joint_margin * (1 + backoff)

    done = polish.polish(
        lambda z, b: solve_at(z, b, joint_disk if own else required_disk(b)),
        verify_candidate, objective, found.x, judged, TIGHTEN, refine, screen=screen)
    backoff, disk = done.backoff, joint_disk_at(requirements, joint_disk, done.backoff)
    least = max(required_disk(backoff), JOINT_DISK_FLOOR)
    if shrink_joint_disk and own and joint_disk > least:
        disks = polish.polish(lambda z, scale: solve_at(z, backoff, joint_disk * scale),
                              verify_candidate, objective, done.x, done.verdict, 1.0, refine,
                              floor=least / joint_disk, shrink=JOINT_DISK_SHRINK,
                              screen=screen)
        disk = joint_disk * disks.backoff
        done = replace(disks, steps=done.steps + disks.steps, tried=done.tried + disks.tried,
                       solves=done.solves + disks.solves,
                       iterations=done.iterations + disks.iterations)
    state.iterations += done.iterations
    state.solves += done.solves
    return done, backoff, disk


def start_vectors(form: formulation.Formulation, gains: list[Gains],
                  extra: list[float]) -> list[np.ndarray]:
    """Decision vectors of ``gains`` (scaled) followed by ``extra`` (``log wc``, a disk)."""
    return [np.concatenate([form.scaling.to_z(list(g.as_dict().values())), extra])
            for g in gains]


class ContinuousLoops:
    """One plant, the continuous design-model loops and the plain verifier
    (:func:`synth.analysis.verify.verify`). ``schedule``: the NLP of a gain schedule
    (the stiffness fixed, the disk of L1, L2 maximised, verified at the phase margin that
    disk guarantees)."""

    def __init__(self, plant: Plant, design: DesignModel, requirements: Requirements,
                 verbose: bool = False, schedule: bool = False):
        self.plant, self.design, self.requirements = plant, design, requirements
        self.verbose, self.schedule = verbose, schedule
        self.with_wc = requirements.certificate == "theorem3"

    def initial_grids(self) -> list[np.ndarray]:
        return [formulation.initial_grid(self.plant, self.design)]

    def formulation(self, grids: list[np.ndarray]) -> formulation.Formulation:
        return formulation_for(self.plant, self.design, self.requirements.certificate,
                               grids[0].size, self.verbose, self.schedule)

    def parameters(self, form, grids, psi, alpha, joint_disk, target) -> np.ndarray:
        return form.parameters(grids[0], psi, alpha, joint_disk, target)

    def verdicts(self, gains: Gains, wc: float | None, x: np.ndarray) -> list[Verdict]:
        checked = self.requirements
        if self.schedule:  # verify at the phase margin the achieved disk guarantees
            disk = float(x[-1]) / (1 + TIGHTEN)
            checked = replace(checked, phase_margin_deg=math.degrees(
                2 * math.asin(min(disk, 1.99) / 2)))
        return [verify(self.plant, gains, self.design, checked, certificate_frequency=wc)]

    def judge(self, gains: Gains, wc: float | None) -> Verdict:
        return verify(self.plant, gains, self.design, self.requirements,
                      certificate_frequency=wc)

    def scenario_verdicts(self, judged: Verdict) -> list[Verdict]:
        return [judged]
