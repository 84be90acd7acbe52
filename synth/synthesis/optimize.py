"""Maximise the low-frequency stiffness subject to the ψ certificate and margins.

Pipeline: starting points (pole placement, well spread) -> IPOPT on a frequency grid
-> the verifier on the continuum -> add the frequencies where it found a violation
(an exchange method) -> solve again, until the result verifies or the failure is
clear. Only a verified result is reported as a success.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

from ..analysis.verify import Verdict, violation_frequencies  # noqa: F401  (re-exported)
from ..core.errors import InputError
from ..core.model import DesignModel, Gains, Plant, stiffness_ratio
from ..core.requirements import Requirements
from ..core.sampling import SampledDesign
from . import formulation
from .digital_synthesis import DigitalLoops
from .exchange import (  # noqa: F401  (re-exported: the optimiser's constants and helpers)
    JOINT_DISK,
    JOINT_DISK_FLOOR,
    JOINT_DISK_SHRINK,
    MAX_CANDIDATES,
    MAX_GRID,
    MIN_STARTS,
    SPREAD,
    STATUS_MAP,
    TIGHTEN,
    USABLE,
    ContinuousLoops,
    Loops,
    Start,
    State,
    design_parameters,
    exchange,
    formulation_for,
    polish_found,
    refined_grid,
    start_vectors,
)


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
    the polish (:func:`synth.synthesis.exchange.polish_found`) on the digital NLP, each
    step verified by that verdict."""
    loops = DigitalLoops(plant, design, requirements, sampled, verbose)
    return _optimize(plant, loops.equivalent, requirements, initial, warm_start, max_rounds,
                     verbose, None, loops=loops, polished=polished)


def _optimize(plant: Plant, design: DesignModel, requirements: Requirements,
              initial: list[Gains] | None, warm_start: Gains | None, max_rounds: int,
              verbose: bool, target_stiffness: float | None, loops: Loops | None = None,
              polished: bool = False) -> OptimizationResult:
    """:func:`optimize` through the one engine (:func:`synth.synthesis.exchange.exchange`)
    on ``loops``: the continuous one-plant loops by default, the digital ones
    (:class:`~synth.synthesis.digital_synthesis.DigitalLoops`) for a sampled design."""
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
    schedule = target_stiffness is not None
    target = target_stiffness or 0.0
    if loops is None:
        loops = ContinuousLoops(plant, design, requirements, verbose, schedule)
    alpha, _ = design_parameters(requirements)
    state = State(loops.initial_grids(), requirements.joint_margin * (1 + TIGHTEN))
    initial_points = state.grids[0].size
    wc0 = [math.log(formulation.bandwidth(plant, design) / 3)] if loops.with_wc else []
    wc0 += [alpha] if schedule else []
    ratios = (target / plant.Ks,) if schedule else (1.0, 4.0)
    given = [warm_start] if warm_start else []
    given += initial or []
    gains_starts = [*given, *starting_points(plant, design, ratios)]
    vectors = start_vectors(loops.formulation(state.grids), gains_starts, wc0)
    starts = [Start(x0, warm=index == 0 and warm_start is not None)
              for index, x0 in enumerate(vectors)]
    found = exchange(loops, state, starts, max_rounds=max_rounds,
                     min_starts=2 if given else MIN_STARTS, target=target)
    if found.x is None:
        stats = SolverStats("not_verified" if found.candidates else "no_feasible_start",
                            state.iterations, time.perf_counter() - start, initial_points,
                            state.rounds, len(starts), state.solves)
        return OptimizationResult(False, None, found.first_failure, stats,
                                  diagnosis=diagnose(design, requirements, found.first_failure))
    x, verdict, gains = found.x, found.verdicts[0], found.gains
    steps, backoff, disk = 0, TIGHTEN, state.joint_disk
    if polished and not schedule:
        done, backoff, disk = polish_found(loops, state, found, verdict)
        x, verdict, steps = done.x, done.verdict, done.steps
        gains = verdict.gains
    stats = SolverStats(found.status, state.iterations, time.perf_counter() - start,
                        state.grids[0].size, state.rounds, len(starts), state.solves, steps,
                        backoff, disk)
    return OptimizationResult(True, gains, verdict, stats,
                              certificate_frequency=math.exp(x[4]) if loops.with_wc else None)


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
