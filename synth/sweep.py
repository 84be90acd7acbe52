"""Pareto sweeps of the verified stiffness against ψ, delay, filter cutoff or the required
joint-loop margin.

Each point is optimised (warm-started from its neighbour's gains) and verified. A
larger ψ, a smaller delay, a higher filter cutoff or a smaller joint-loop margin never
lowers the verified optimum:
when an easier point comes out below its harder neighbour, it is solved again from that
neighbour's gains.
"""

from __future__ import annotations

import itertools
import math
import sys
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, replace

import numpy as np

from .model import DesignModel, Gains, Plant
from .problem import Requirements

UNITS = {"psi": "rad", "delay": "s", "filter": "rad/s", "joint_margin": ""}


@dataclass(frozen=True)
class SweepPoint:
    value: float
    result: dict  # the keys of `synth optimize --json`


def settings_at(parameter: str, value: float, design: DesignModel, requirements: Requirements):
    if parameter == "psi":
        return design, replace(requirements, psi_rad=value)
    if parameter == "delay":
        return DesignModel(value, design.filter_cutoff_rad_s), requirements
    if parameter == "joint_margin":
        return design, replace(requirements, joint_margin=value)
    return DesignModel(design.delay_s, value), requirements


def _solve_point(task):
    plant, design, requirements, warm_start = task
    from .optimize import optimize

    result = optimize(plant, design, requirements, warm_start=warm_start)
    data = result.to_dict()
    data.pop("verify_seconds", None)
    data.get("solver", {}).pop("seconds", None)  # same inputs, same bytes
    return data


def _ratio(data: dict) -> float:
    return data["stiffness_ratio"] if data.get("success") else -math.inf


def _gains(data: dict) -> Gains | None:
    return Gains(**data["gains"]) if data.get("success") else None


def easier_first(parameter: str) -> bool:
    """Whether a larger value is easier (ψ, filter cutoff) — else smaller is (delay, joint
    margin)."""
    return parameter not in ("delay", "joint_margin")


def sweep(plant: Plant, design: DesignModel, requirements: Requirements, parameter: str,
          values, workers: int = 1, scheduler: str | None = None,
          progress: bool = False) -> list[SweepPoint]:
    """Optimise and verify at each value, in parallel over ``workers`` processes or on the
    Dask cluster at ``scheduler``; then repair monotonicity from the harder neighbour."""
    values = [float(v) for v in values]
    settings = [settings_at(parameter, v, design, requirements) for v in values]
    tasks = [(plant, d, r, None) for d, r in settings]
    results = _map(tasks, workers, scheduler, progress)
    # easiest first; walk from the hardest so that better gains flow towards easier points
    order = sorted(range(len(values)), key=lambda i: values[i], reverse=easier_first(parameter))
    for easy, hard in reversed(list(itertools.pairwise(order))):
        if _ratio(results[hard]) > _ratio(results[easy]) * (1 + 1e-9):
            again = _solve_point((plant, *settings[easy], _gains(results[hard])))
            if _ratio(again) > _ratio(results[easy]):
                results[easy] = again
    return [SweepPoint(v, r) for v, r in zip(values, results, strict=True)]


def _solve_chain(tasks, on_point=None, solve=_solve_point) -> list[dict]:
    """Solve neighbouring points in order, each warm-started from the previous gains
    (a task's last item is its warm start; ``solve`` maps a task to a result dict)."""
    results, previous = [], None
    for task in tasks:
        results.append(solve((*task[:-1], previous)))
        previous = _gains(results[-1]) or previous
        if on_point:
            on_point(len(results))
    return results


def _map(tasks, workers: int, scheduler: str | None, progress: bool,
         solve=_solve_point) -> list[dict]:
    """Contiguous chains of neighbouring points, one per worker (Dask: one task per chain,
    the same chains as the process pool, so both give the same result)."""
    count = max(1, workers)
    bounds = np.linspace(0, len(tasks), min(count, len(tasks)) + 1).round().astype(int)
    chains = [tasks[a:b] for a, b in itertools.pairwise(bounds)]
    if scheduler:
        from dask.distributed import Client

        with Client(scheduler) as client:
            solved = client.gather(client.map(_solve_chain, chains, pure=False, solve=solve))
    elif count == 1 or len(chains) == 1:
        solved = [_solve_chain(tasks, lambda done: _report(done, len(tasks), progress),
                               solve)]
    else:
        solved = [None] * len(chains)
        with ProcessPoolExecutor(max_workers=workers) as pool:
            futures = {pool.submit(_solve_chain, chain, None, solve): i
                       for i, chain in enumerate(chains)}
            done = 0
            for future in as_completed(futures):
                solved[futures[future]] = future.result()
                done += len(chains[futures[future]])
                _report(done, len(tasks), progress)
    return [result for chain in solved for result in chain]


def _report(done: int, total: int, progress: bool) -> None:
    """A progress bar on stderr when it is a terminal; silence otherwise."""
    if progress:
        bar = "#" * int(30 * done / total)
        sys.stderr.write(f"\r[{bar:30}] {done}/{total} points")
        if done == total:
            sys.stderr.write("\n")
        sys.stderr.flush()


def to_rows(parameter: str, points: list[SweepPoint]) -> list[dict]:
    """Flat rows for CSV: the swept value, the verified flag, then the export columns."""
    from .export import design_row

    unit = UNITS[parameter].replace("/", "_per_")
    key = f"{parameter}_{unit}" if unit else parameter
    rows = []
    for point in points:
        row = design_row(point.result)
        rows.append({key: point.value, "verified": row["verified"], **row})
    return rows
