"""Pareto sweeps of the verified stiffness against ψ, delay, filter cutoff, the required
joint-loop margin or the digital loop's sample rate.

Each point is optimised (warm-started from its neighbour's gains) and verified. A
larger ψ, a smaller delay, a higher filter cutoff, a smaller joint-loop margin or a
faster sample rate never lowers the verified optimum:
when an easier point comes out below its harder neighbour, it is solved again from that
neighbour's gains.
"""

from __future__ import annotations

import itertools
import json
import math
import sys
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass, replace

import numpy as np

from ..analysis.verify import json_safe
from ..core import budget
from ..core.errors import InputError
from ..core.model import DesignModel, Gains, Plant
from ..core.requirements import Requirements

UNITS = {"psi": "rad", "delay": "s", "filter": "rad/s", "joint_margin": "", "sample_rate": "Hz"}


@dataclass(frozen=True)
class SweepPoint:
    value: float
    result: dict  # the keys of `synth optimize --json`


def settings_at(parameter: str, value: float, design: DesignModel, requirements: Requirements,
                sampled=None):
    """(design, requirements, sampled design or None) at one swept value; a digital
    controller keeps its rate, computation delay and estimator, and follows a swept
    transport delay or filter cutoff (a filter sweep runs the ``filtered`` estimator)."""
    if parameter == "psi":
        return design, replace(requirements, psi_rad=value), sampled
    if parameter == "joint_margin":
        return design, replace(requirements, joint_margin=value), sampled
    if parameter == "sample_rate":
        from ..core.sampling import sampled_design

        samples, velocity = ((sampled.compute_delay_samples, sampled.velocity) if sampled
                             else (1.0, None))
        return design, requirements, sampled_design(value, samples, velocity, design)
    design = (DesignModel(value, design.filter_cutoff_rad_s) if parameter == "delay"
              else DesignModel(design.delay_s, value))
    if sampled is not None:
        from ..core.sampling import SampledDesign

        velocity = "filtered" if parameter == "filter" else sampled.velocity
        sampled = SampledDesign(sampled.sample_rate_hz, sampled.compute_delay_samples,
                                velocity, design.delay_s, design.filter_cutoff_rad_s)
    return design, requirements, sampled


def _solve_point(task):
    """One point: ``(plant, design, requirements, sampled, warm_start[, deadline])`` ->
    result dict, normalised through JSON so that a result read back from a checkpoint is
    identical."""
    plant, design, requirements, sampled, warm_start, *rest = task
    from ..core.budget import time_limit_until
    from ..core.files import json_text
    from .optimize import optimize

    deadline, limit_s = rest[0] if rest else (None, None)
    with time_limit_until(deadline, limit_s):
        result = optimize(plant, design, requirements, warm_start=warm_start, sampled=sampled)
    data = result.to_dict()
    data.pop("verify_seconds", None)
    data.get("solver", {}).pop("seconds", None)  # same inputs, same bytes
    return json.loads(json_text(json_safe(data)))


def _ratio(data: dict) -> float:
    return data["stiffness_ratio"] if data.get("success") else -math.inf


def _gains(data: dict) -> Gains | None:
    return Gains(**data["gains"]) if data.get("success") else None


def easier_first(parameter: str) -> bool:
    """Whether a larger value is easier (ψ, filter cutoff) — else smaller is (delay, joint
    margin)."""
    return parameter not in ("delay", "joint_margin")


def chains_for(points: int, workers: int) -> list[tuple[int, int]]:
    """Contiguous chains ``[start, stop)`` of neighbouring points, one per worker; each
    point is warm-started from the previous point of its chain."""
    bounds = np.linspace(0, points, min(max(1, workers), points) + 1).round().astype(int)
    return [(int(a), int(b)) for a, b in itertools.pairwise(bounds)]


def sweep(plant: Plant, design: DesignModel, requirements: Requirements, parameter: str,
          values, workers: int = 1, scheduler: str | None = None,
          progress: bool = False, finished: dict[int, dict] | None = None,
          on_result=None, chains: list[tuple[int, int]] | None = None,
          sampled=None) -> list[SweepPoint]:
    """Optimise and verify at each value, in parallel over ``workers`` processes or on the
    Dask cluster at ``scheduler``; then repair monotonicity from the harder neighbour.

    Fault tolerance: ``finished`` holds results already known (index -> result, from a
    checkpoint), which are not solved again; ``on_result(index, result)`` is called as
    each point finishes (to checkpoint it); ``chains`` fixes the warm-start chains (those
    of the interrupted run), so a resumed sweep gives the same points as an
    uninterrupted one. On Dask every point is its own task: a killed worker costs only
    the point it was solving, which the scheduler runs again.

    Parameters
    ----------
    plant : Plant
        The SEA (``Jm`` [kg m^2], ``Bm`` [Nm s/rad], ``Ks`` [Nm/rad], ``Jj`` [kg m^2]).
    design : DesignModel
        Delay [s] and filter cutoff [rad/s] of the points that do not sweep them.
    requirements : Requirements
        ψ [rad], phase margin [deg], certificate and joint margin (dimensionless) of the
        points that do not sweep them.
    parameter : str
        What is swept: ``psi`` [rad], ``delay`` [s], ``filter`` [rad/s],
        ``joint_margin`` (dimensionless ``min|1 + L3|``) or ``sample_rate`` [Hz]
        (:data:`UNITS`).
    values : sequence of float
        The swept values, in the unit of ``parameter`` ([rad], [s], [rad/s], [Hz], or
        dimensionless for ``joint_margin``).
    workers : int
        Local worker processes (1: in this process).
    scheduler : str, optional
        Address of a Dask scheduler (``tcp://host:8786``); overrides ``workers``.
    progress : bool
        Draw a progress bar on stderr.
    finished : dict of int to dict, optional
        Points already solved (from a checkpoint), by index.
    on_result : callable, optional
        ``on_result(index, result)`` as each point finishes.
    chains : list of (int, int), optional
        The warm-start chains of an interrupted run.
    sampled : SampledDesign, optional
        Design digital controllers (rate [Hz], computation delay [samples], estimator).

    Returns
    -------
    list of SweepPoint
        One per value, in order: the verified optimum (``stiffness_ratio``, dimensionless
        ``k / Ks``; joint damping ratio, dimensionless) or the diagnosis.

    Examples
    --------
    >>> import synth
    >>> case = synth.Case.load(delay="1ms")
    >>> points = synth.sweep(case.plant, case.design, case.requirements, "psi",
    ...                      [0.1, 0.3])  # doctest: +SKIP
    """
    values = [float(v) for v in values]
    settings = [settings_at(parameter, v, design, requirements, sampled) for v in values]
    tasks = [(plant, d, r, s) for d, r, s in settings]
    chains = chains or chains_for(len(tasks), workers)
    results = _map(tasks, chains, workers, scheduler, progress, dict(finished or {}), on_result)
    # easiest first; walk from the hardest so that better gains flow towards easier points
    order = sorted(range(len(values)), key=lambda i: values[i], reverse=easier_first(parameter))
    for easy, hard in reversed(list(itertools.pairwise(order))):
        if _ratio(results[hard]) > _ratio(results[easy]) * (1 + 1e-9):
            again = _solve_point((plant, *settings[easy], _gains(results[hard]),
                                  budget.deadline_at()))
            if _ratio(again) > _ratio(results[easy]):
                results[easy] = again
    return [SweepPoint(v, r) for v, r in zip(values, results, strict=True)]


def _next_in_chain(tasks, chain: tuple[int, int], results: dict[int, dict]):
    """(index, task) of the chain's first unsolved point, warm-started from the gains of
    the last solved point before it (as an uninterrupted chain would be), or None; the
    task is the point's fields, the warm start and the deadline."""
    previous = None
    for index in range(*chain):
        if index in results:
            previous = _gains(results[index]) or previous
        else:
            return index, (*tasks[index], previous, budget.deadline_at())
    return None


def _map(tasks, chains, workers: int, scheduler: str | None, progress: bool,
         results: dict[int, dict], on_result, solve=None) -> list[dict]:
    """Solve every point not in ``results`` with ``solve`` (default :func:`_solve_point`),
    one task per point, each chain in order (the process pool, Dask and one process give
    the same results)."""
    solve = solve or _solve_point
    def record(index: int, data: dict) -> None:
        results[index] = data
        if on_result:
            on_result(index, data)
        _report(len(results), len(tasks), progress)

    pending = [c for c in chains if _next_in_chain(tasks, c, results) is not None]
    if scheduler:
        from dask.distributed import Client
        from dask.distributed import wait as dask_wait

        try:
            client = Client(scheduler, timeout="10s")
        except (OSError, ValueError, TypeError) as err:
            raise InputError(f"--scheduler {scheduler!r}: cannot connect to a Dask "
                             f"scheduler ({' '.join(str(err).split())[:200]})") from None
        with client:
            _drive(tasks, pending, results, record,
                   lambda task: client.submit(solve, task, pure=False),
                   lambda futures: dask_wait(futures, return_when="FIRST_COMPLETED").done)
    elif max(1, workers) == 1 or len(pending) <= 1:
        for chain in pending:
            while (following := _next_in_chain(tasks, chain, results)) is not None:
                record(following[0], solve(following[1]))
    else:
        pool = ProcessPoolExecutor(max_workers=min(workers, len(pending)))
        try:
            _drive(tasks, pending, results, record, lambda task: pool.submit(solve, task),
                   lambda futures: wait(futures, return_when=FIRST_COMPLETED).done)
        finally:  # an interrupt or a failure: do not wait for the other points
            pool.shutdown(wait=False, cancel_futures=True)
    return [results[i] for i in range(len(tasks))]


def run_tasks(tasks, solve, workers: int = 1, scheduler: str | None = None,
              progress: bool = False, finished: dict[int, dict] | None = None,
              on_result=None) -> list[dict]:
    """Independent tasks (no warm starts: each its own chain) on the machinery of
    :func:`sweep`: ``workers`` local processes or the Dask cluster at ``scheduler``, every
    task one future (a killed Dask worker costs only its task, which the scheduler runs
    again). ``solve((*task, None, (deadline, limit)))`` gives each result; ``finished``
    (index -> result) are not run again; ``on_result(index, result)`` sees each as it
    finishes (to save it). Results in the order of ``tasks``."""
    chains = [(index, index + 1) for index in range(len(tasks))]
    return _map(list(tasks), chains, workers, scheduler, progress, dict(finished or {}),
                on_result, solve)


def _drive(tasks, pending, results, record, submit_task, first_done) -> None:
    """Run every chain in ``pending`` on an executor (a process pool or a Dask client):
    one task per chain in flight, the chain's next task submitted when its last finishes.
    ``submit_task(task)`` returns a future; ``first_done(futures)`` those finished."""
    running = {}

    def submit(chain):
        index, task = _next_in_chain(tasks, chain, results)
        running[submit_task(task)] = (index, chain)

    for chain in pending:
        submit(chain)
    while running:
        for future in first_done(list(running)):
            index, chain = running.pop(future)
            record(index, future.result())
            if _next_in_chain(tasks, chain, results) is not None:
                submit(chain)


def _report(done: int, total: int, progress: bool) -> None:
    """A progress bar on stderr when it is a terminal; silence otherwise."""
    if progress:
        bar = "#" * int(30 * done / total)
        sys.stderr.write(f"\r[{bar:30}] {done}/{total} points")
        if done == total:
            sys.stderr.write("\n")
        sys.stderr.flush()
