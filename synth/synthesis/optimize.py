"""Maximise the low-frequency stiffness subject to the ψ certificate and margins.

Pipeline: starting points (pole placement, well spread) -> IPOPT on a frequency grid
-> the verifier on the continuum -> add the frequencies where it found a violation
(an exchange method) -> solve again, until the result verifies or the failure is
clear. Only a verified result is reported as a success.
"""

from __future__ import annotations

import functools
import math
import time
from dataclasses import dataclass, replace

import numpy as np

from ..analysis.checks import JOINT_STABILITY, WINDING
from ..analysis.margins import required_disk_radius
from ..analysis.verify import Verdict, verify, violation_frequencies
from ..core import budget
from ..core.errors import InputError, SolverError
from ..core.model import DesignModel, Gains, Plant, stiffness_ratio
from ..core.requirements import Requirements
from ..core.sampling import SampledDesign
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


@dataclass
class SolverStats:
    status: str
    iterations: int
    seconds: float
    grid_points: int
    exchange_rounds: int
    starts: int
    solves: int
    polish_steps: int = 0  # back-off reductions kept by the polish (module polish)
    backoff: float | None = None  # the relative back-off of the result's alpha and psi
    joint_disk: float | None = None  # the radius |1 + L3| >= r kept on the grid (0: none)

    def as_dict(self) -> dict:
        return {"status": self.status, "iterations": self.iterations, "seconds": self.seconds,
                "grid_points": self.grid_points, "exchange_rounds": self.exchange_rounds,
                "starts": self.starts, "solves": self.solves, "polish_steps": self.polish_steps,
                "backoff": self.backoff, "joint_disk": self.joint_disk,
                "backend": "casadi/ipopt"}


@dataclass
class OptimizationResult:
    """The optimiser's answer. ``success`` only when the verifier verified ``gains``."""

    success: bool
    gains: Gains | None
    verdict: Verdict | None
    stats: SolverStats
    diagnosis: str = ""
    certificate_frequency: float | None = None

    @property
    def stiffness_ratio(self) -> float:
        return stiffness_ratio(self.verdict.plant, self.gains) if self.gains else math.nan

    def to_dict(self) -> dict:
        data = self.verdict.to_dict() if self.verdict else {}
        data["solver"] = self.stats.as_dict()
        data["success"] = self.success
        data["diagnosis"] = self.diagnosis
        if self.certificate_frequency is not None:
            data["certificate_frequency_rad_s"] = self.certificate_frequency
        return data


def pole_placement_gains(plant: Plant, motor_frequency: float, ratio: float,
                         damping: float = 0.7) -> Gains:
    """Gains that place ``D = Jm (s^2 + 2 z wd s + wd^2)`` and ``N = Jm (s^2 + 2 z wn s + wn^2)``
    with ``wn = wd / sqrt(ratio)``, so the stiffness ratio is ``ratio`` (eq. 3)."""
    wd = motor_frequency
    wn = wd / math.sqrt(ratio)
    K1 = plant.Jm * wd**2
    B1 = 2 * damping * wd * plant.Jm - plant.Bm
    K2 = plant.Jm * wn**2 - plant.Ks - K1
    B2 = 2 * damping * wn * plant.Jm - plant.Bm - B1
    return Gains(K1, B1, K2, B2)


def starting_points(plant: Plant, design: DesignModel,
                    ratios: tuple[float, ...] = (1.0, 4.0)) -> list[Gains]:
    """Well-spread starts: motor-loop bandwidths and stiffness ratios, far apart first."""
    w = formulation.bandwidth(plant, design)
    low, high = min(ratios), max(ratios)
    spread = ((0.15, low), (0.4, high), (0.4, low), (0.15, high),
              (0.25, math.sqrt(low * high)), (0.6, math.sqrt(low * high)))
    starts = []
    for f, r in spread:
        try:
            starts.append(pole_placement_gains(plant, f * w, r))
        except InputError:  # beyond the handled gain range (limits.GAIN_LIMIT): not a start
            continue
    return starts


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
    return len(candidates) >= 2 and _same(candidates[0][0], candidates[1][0])


def _same(a: float, b: float) -> bool:
    return abs(a - b) <= 1e-6 * max(abs(a), abs(b))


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


def refined_grid(grid: np.ndarray, frequencies: list[float]) -> np.ndarray:
    """``grid`` with points added around each of ``frequencies`` [rad/s] (exchange step)."""
    if not frequencies:
        return grid
    return np.union1d(grid, np.concatenate([np.asarray(frequencies) * f for f in SPREAD]))


def optimize(plant: Plant, design: DesignModel, requirements: Requirements,
             initial: list[Gains] | None = None, warm_start: Gains | None = None,
             max_rounds: int = 8,
             verbose: bool = False, target_stiffness: float | None = None,
             sampled=None, polished: bool = True) -> OptimizationResult:
    """Maximise ``K1 Ks / (Ks + K1 + K2)`` with a verified certificate (see module doc).

    IPOPT through CasADi, several starts, the exchange method with the verifier on the
    continuum and then the polish (paper Sec. III–V; docs/theory.md §6, §8, §11). A
    success is a verified result; the stiffness itself is searched (a local optimum).

    Parameters
    ----------
    plant : Plant
        The SEA: ``Jm`` [kg m^2], ``Bm`` [Nm s/rad], ``Ks`` [Nm/rad], ``Jj`` [kg m^2],
        reflected to the joint side (paper eq. 1).
    design : DesignModel
        The transport delay ``delay_s`` [s] and derivative-filter cutoff
        ``filter_cutoff_rad_s`` [rad/s] (paper eqs. 4–6); a delay or a filter is needed.
    requirements : Requirements
        ψ [rad], the phase margin of L1, L2 [deg], the ψ certificate and the joint-loop
        disk ``joint_margin`` (dimensionless, ``min|1 + L3|``).
    initial : list of Gains, optional
        Extra starting points, gains in [Nm/rad] and [Nm s/rad].
    warm_start : Gains, optional
        A neighbouring problem's optimum (a sweep's previous point; [Nm/rad], [Nm s/rad]),
        solved first with a small initial barrier.
    max_rounds : int
        Exchange rounds (solve, verify, add the violated frequencies) at most.
    verbose : bool
        Print IPOPT's iterations.
    target_stiffness : float, optional
        Fix the rendered stiffness ``k`` [Nm/rad] and maximise the disk margin of L1, L2
        instead; the result verifies at the phase margin that disk guarantees.
    sampled : SampledDesign, optional
        Design the digital controller at this sample rate [Hz], computation delay
        [samples] and velocity estimator (:mod:`synth.synthesis.digital_synthesis`,
        docs/theory.md §12); None: continuous time.
    polished : bool
        Finish with :func:`polish.polish` (not with ``target_stiffness``): the back-off
        ``TIGHTEN`` shrunk step by step while the result still verifies.

    Returns
    -------
    OptimizationResult
        ``success`` only for a verified optimum, with ``gains``, ``stiffness_ratio``
        (dimensionless ``k / Ks``), the ``verdict`` and solver statistics; otherwise a
        one-line ``diagnosis``.

    Raises
    ------
    InputError
        A problem with no upper bound on the gains (neither delay nor filter). Infeasible
        requirements (e.g. a 60° phase margin with a delay) are a failed result with its
        diagnosis, not an exception.
    BudgetExceeded
        The deadline of :func:`synth.core.budget.time_limit` passed.

    Examples
    --------
    >>> import synth
    >>> case = synth.Case.load(delay="1ms", psi="0.3rad")
    >>> result = synth.optimize(case.plant, case.design, case.requirements)
    >>> result.success, round(result.stiffness_ratio, 2)  # doctest: +SKIP
    (True, 2.59)
    """
    if sampled is not None:
        return optimize_digital(plant, design, requirements, sampled, initial, warm_start,
                                max_rounds, verbose, polished)
    return _optimize(plant, design, requirements, initial, warm_start, max_rounds, verbose,
                     target_stiffness, polished=polished)


def optimize_digital(plant: Plant, design: DesignModel, requirements: Requirements,
                     sampled: SampledDesign, initial: list[Gains] | None = None,
                     warm_start: Gains | None = None, max_rounds: int = 8,
                     verbose: bool = False, polished: bool = True) -> OptimizationResult:
    """Maximise the stiffness of the digital controller ``sampled``
    (:mod:`synth.synthesis.digital_synthesis`); success only when the sampled-data verdict
    (:func:`synth.analysis.digital.sampled_verdict`) is verified. ``polished``: finish with
    the polish (``_polish``) on the digital NLP, each step verified by that verdict."""
    from .digital_synthesis import DigitalLoops

    loops = DigitalLoops(plant, design, requirements, sampled)
    return _optimize(plant, loops.equivalent, requirements, initial, warm_start, max_rounds,
                     verbose, None, digital=loops, polished=polished)


def _optimize(plant: Plant, design: DesignModel, requirements: Requirements,
              initial: list[Gains] | None, warm_start: Gains | None, max_rounds: int,
              verbose: bool, target_stiffness: float | None, digital=None,
              polished: bool = False) -> OptimizationResult:
    """:func:`optimize`; ``digital`` (synth.synthesis.digital_synthesis) swaps in the digital loops'
    margin constraints and the sampled-data verdict (the polish too)."""
    if design.is_nominal:
        raise InputError("synth optimize needs a delay or a derivative filter: the nominal "
                         "model alone puts no upper bound on the gains (paper, Sec. III-A); "
                         "give --delay or --filter")
    start = time.perf_counter()
    if design.delay_s > 0 and requirements.phase_margin_deg >= 60 - 1e-9:  # alpha >= 1
        stats = SolverStats("infeasible", 0, time.perf_counter() - start, 0, 0, 0, 0)
        return OptimizationResult(False, None, None, stats, diagnosis=(
            f"a phase margin of {requirements.phase_margin_deg:g} deg asks |1 + L| >= "
            f"2 sin(PM/2) >= 1 at every frequency, but with delay L(jw) spirals into 0 through "
            "every phase, so |1 + L| < 1 somewhere for any gains; ask for less than 60 deg"))
    alpha = required_disk_radius(math.radians(requirements.phase_margin_deg)) * (1 + TIGHTEN)
    psi = requirements.psi_rad * (1 - TIGHTEN)
    grid = formulation.initial_grid(plant, design)
    schedule = target_stiffness is not None
    target = target_stiffness or 0.0
    form = formulation_for(plant, design, requirements.certificate, grid.size, verbose, schedule)
    required_joint_disk = requirements.joint_margin * (1 + TIGHTEN)
    if digital is not None:
        form = formulation_for(plant, design, requirements.certificate, grid.size + 1, verbose,
                               schur_forms=digital.schur_forms, digital_joint=True)
    parameters = form.parameters(grid, psi, alpha, required_joint_disk, target)
    if digital is not None:
        parameters = digital.parameters(form, grid, parameters)
    with_wc = requirements.certificate == "theorem3"
    wc0 = [math.log(formulation.bandwidth(plant, design) / 3)] if with_wc else []
    wc0 += [alpha] if schedule else []
    ratios = (target / plant.Ks,) if schedule else (1.0, 4.0)
    given = [warm_start] if warm_start else []
    given += initial or []
    starts = [*given, *starting_points(plant, design, ratios)]
    candidates, iterations, solves = [], 0, 0
    for index, gains in enumerate(starts):
        budget.check("the optimiser's starts")
        x0 = np.concatenate([form.scaling.to_z(list(gains.as_dict().values())), wc0])
        x, raw, its = _solve(form, x0, parameters, warm=index == 0 and warm_start is not None)
        iterations, solves = iterations + its, solves + 1
        status = STATUS_MAP.get(raw, "failed")
        if status in USABLE:
            candidates.append((float(form.objective_function(x)), x, status, x0))
            candidates.sort(key=lambda c: c[0])
            if solves >= (2 if given else MIN_STARTS) and _agree(candidates):
                break  # the best optimum was reached from two different starts
    best_failure: Verdict | None = None
    rounds, seen = 0, []
    for objective, x, status, x_start in candidates[:MAX_CANDIDATES]:
        if any(_same(objective, other) for other in seen):
            continue  # the same optimum, reached from another start
        seen.append(objective)
        round_grid, joint_disk, joint_restarts = grid, required_joint_disk, 0
        for _ in range(max_rounds):
            budget.check("the optimiser's exchange rounds")
            try:
                gains = Gains(*form.scaling.to_gains(x[:4]))
            except InputError:  # IPOPT left the handled gain range: not a candidate
                break
            wc = math.exp(x[4]) if with_wc else None
            checked = requirements
            if schedule:  # verify at the phase margin the achieved disk guarantees
                disk = float(x[-1]) / (1 + TIGHTEN)
                checked = replace(
                    requirements,
                    phase_margin_deg=math.degrees(2 * math.asin(min(disk, 1.99) / 2)))
            verdict = (verify(plant, gains, design, checked, certificate_frequency=wc)
                       if digital is None else digital.verify(gains, wc))
            if verdict.verified:
                steps, backoff = 0, TIGHTEN
                if polished and not schedule:
                    done, backoff, joint_disk, round_grid = _polish(
                        plant, design, requirements, round_grid, x, verdict, joint_disk,
                        verbose, digital)
                    x, verdict, steps = done.x, done.verdict, done.steps
                    gains, iterations = verdict.gains, iterations + done.iterations
                    wc, solves = math.exp(x[4]) if with_wc else None, solves + done.solves
                stats = SolverStats(status, iterations, time.perf_counter() - start,
                                    len(round_grid), rounds, len(starts), solves, steps,
                                    backoff, joint_disk)
                return OptimizationResult(True, gains, verdict, stats, certificate_frequency=wc)
            if best_failure is None:
                best_failure = verdict
            failed = verdict.failed_keys()
            if failed & WINDING:
                break  # wrong winding of L1 or L2: no grid point repairs it; next candidate
            new = violation_frequencies(verdict)
            x_from = x
            if (failed & JOINT_STABILITY
                    and joint_disk < JOINT_DISK):
                # L3 crossed -1 between grid points: again from the stable start, with L3's
                # closest approach on the grid and the disk switched on (a required disk
                # grows by sqrt(10) from the second restart on)
                if not joint_disk:
                    joint_disk = JOINT_DISK
                elif joint_restarts:
                    joint_disk = min(JOINT_DISK, joint_disk * math.sqrt(10))
                joint_restarts += 1
                x_from = x_start
                new.append(verdict.data["joint_loop"].get("disk_at_rad_s") or round_grid[-1])
            round_grid = refined_grid(round_grid, new)
            if not new or round_grid.size > MAX_GRID:
                break
            rounds += 1
            round_form = formulation_for(plant, design, requirements.certificate,
                                         round_grid.size + (digital is not None), verbose,
                                         schedule, digital.schur_forms if digital else (),
                                         digital is not None)
            round_parameters = round_form.parameters(round_grid, psi, alpha, joint_disk, target)
            if digital is not None:
                round_parameters = digital.parameters(round_form, round_grid, round_parameters)
            for x_try in (x_from, x_start):  # warm start first; its own start if that fails
                x, raw, its = _solve(round_form, x_try, round_parameters,
                                     warm=x_try is not x_start)
                iterations, solves = iterations + its, solves + 1
                status = STATUS_MAP.get(raw, "failed")
                if status in USABLE:
                    break
            if status not in USABLE:
                break
    stats = SolverStats("not_verified" if candidates else "no_feasible_start", iterations,
                        time.perf_counter() - start, len(grid), rounds, len(starts), solves)
    return OptimizationResult(False, None, best_failure, stats,
                              diagnosis=diagnose(design, requirements, best_failure))


def _polish(plant: Plant, design: DesignModel, requirements: Requirements, grid: np.ndarray,
            x: np.ndarray, verdict: Verdict, joint_disk: float, verbose: bool, digital=None
            ) -> tuple[polish.Polished, float, float, np.ndarray]:
    """:func:`polish.polish` with the plain verifier, warm on ``grid`` (the exchange grid);
    with ``digital`` (:class:`~synth.synthesis.digital_synthesis.DigitalLoops`) on the
    digital NLP (its L1, L2, Schur and joint rows) with the sampled-data verdict.

    First the back-off ``b``: the grid asks ``alpha (1 + b)``, ``psi (1 - b)`` and a
    required joint disk ``R (1 + b)``. Then, if the optimiser switched on a larger joint
    disk itself (``JOINT_DISK``, a guard of the joint's stability, no requirement), that
    disk shrinks by ``JOINT_DISK_SHRINK`` a step, down to ``max(R (1 + b),
    JOINT_DISK_FLOOR)``; the verifier's joint stability check decides. Returns the polish
    (steps, solves and iterations of both phases), its back-off, its joint disk and its
    grid.
    """
    with_wc = requirements.certificate == "theorem3"
    radius = required_disk_radius(math.radians(requirements.phase_margin_deg))
    own_disk = joint_disk > requirements.joint_margin * (1 + TIGHTEN) * (1 + 1e-12)
    state = {"grid": grid}

    def build(size: int) -> formulation.Formulation:
        if digital is None:
            return formulation_for(plant, design, requirements.certificate, size, verbose)
        return formulation_for(plant, design, requirements.certificate, size + 1, verbose,
                               schur_forms=digital.schur_forms, digital_joint=True)

    def solve_at(x_from: np.ndarray, backoff: float, disk: float):
        form = build(state["grid"].size)
        parameters = form.parameters(state["grid"], requirements.psi_rad * (1 - backoff),
                                     radius * (1 + backoff), disk)
        if digital is not None:
            parameters = digital.parameters(form, state["grid"], parameters)
        solution, raw, iterations = _solve(form, x_from, parameters, warm=True)
        return (solution if STATUS_MAP.get(raw) in USABLE else None), iterations

    form = build(grid.size)

    def verify_candidate(z: np.ndarray) -> Verdict:
        wc = math.exp(z[4]) if with_wc else None
        gains = Gains(*form.scaling.to_gains(z[:4]))
        if digital is not None:
            return digital.verify(gains, wc)
        return verify(plant, gains, design, requirements, certificate_frequency=wc)

    def objective(z: np.ndarray) -> float:
        return float(form.objective_function(z))

    def refine(failed: Verdict) -> bool:
        new = violation_frequencies(failed)
        if JOINT_STABILITY & failed.failed_keys():
            new += [w for w in [failed.data["joint_loop"].get("disk_at_rad_s")] if w]
        grown = refined_grid(state["grid"], new)
        if not new or grown.size > MAX_GRID:
            return False
        state["grid"] = grown
        return True

    def required_disk(backoff: float) -> float:
        return requirements.joint_margin * (1 + backoff)

    done = polish.polish(
        lambda z, b: solve_at(z, b, joint_disk if own_disk else required_disk(b)),
        verify_candidate, objective, x, verdict, TIGHTEN, refine)
    backoff, disk = done.backoff, joint_disk if own_disk else required_disk(done.backoff)
    least = max(required_disk(backoff), JOINT_DISK_FLOOR)
    if own_disk and joint_disk > least:
        disks = polish.polish(lambda z, scale: solve_at(z, backoff, joint_disk * scale),
                              verify_candidate, objective, done.x, done.verdict, 1.0, refine,
                              floor=least / joint_disk, shrink=JOINT_DISK_SHRINK)
        disk = joint_disk * disks.backoff
        done = replace(disks, steps=done.steps + disks.steps, tried=done.tried + disks.tried,
                       solves=done.solves + disks.solves,
                       iterations=done.iterations + disks.iterations)
    return done, backoff, disk, state["grid"]


def _solve(form: formulation.Formulation, x0: np.ndarray, parameters: np.ndarray,
           warm: bool = False):
    try:
        return form.solve(x0, parameters, warm)
    except RuntimeError as err:
        raise SolverError(f"IPOPT failed: {err}") from err


def diagnose(design: DesignModel, requirements: Requirements, verdict: Verdict | None) -> str:
    """One line on what blocks a verified result."""
    setting = (f"psi = {requirements.psi_rad:g} rad, delay {design.delay_s * 1e3:g} ms, "
               f"PM {requirements.phase_margin_deg:g} deg, certificate "
               f"{requirements.certificate}")
    if requirements.joint_margin:
        setting += f", joint margin {requirements.joint_margin:g}"
    if verdict is None:
        return (f"no starting point led IPOPT to a feasible point ({setting}): the "
                "constraints cannot all hold; try a larger psi or a smaller phase margin")
    failed = "; ".join(f"{c.name}: {c.measured} (limit {c.limit})" for c in verdict.failed())
    hint = ""
    if requirements.psi_rad == 0 and design.delay_s > 0:
        hint = " (Theorem 2: with delay, passivity needs B2 = K2 = 0 and |B1| <= Bm)"
    return f"no gains verify with {setting}{hint}; at the best candidate: {failed}"
