"""Gain schedules: for each target low-frequency stiffness, the verified gains with the
largest disk margin of L1 and L2 that reach it, so that a robot can switch impedance at
run time (the paper's motivation).

Each target starts from the maximum-stiffness optimum with K2 moved so that
``K1 Ks / (Ks + K1 + K2)`` equals the target (K2 alone sets the numerator's stiffness).
"""

from __future__ import annotations

from concurrent.futures import ProcessPoolExecutor

from ..core import budget
from ..core.model import DesignModel, Gains, Plant
from ..core.requirements import Requirements

MAXIMUM_NOTE = ("the unpolished optimum each target starts from; synth optimize polishes "
                "it (a smaller back-off) and reports a slightly higher maximum")


def _start_for(best: Gains, plant: Plant, target: float) -> Gains:
    K2 = best.K1 * plant.Ks / target - plant.Ks - best.K1
    return Gains(best.K1, best.B1, K2, best.B2)


def _solve_target(task) -> dict:
    plant, design, requirements, target, start, (deadline, limit) = task
    from .optimize import optimize

    with budget.time_limit_until(deadline, limit):  # the command's deadline, in a worker too
        result = optimize(plant, design, requirements, initial=[start],
                          target_stiffness=target)
    data = result.to_dict()
    data.pop("verify_seconds", None)
    data.get("solver", {}).pop("seconds", None)
    return data


def schedule(plant: Plant, design: DesignModel, requirements: Requirements,
             targets: list[float], workers: int = 1) -> tuple[dict, list[dict]]:
    """(maximum-stiffness result, per-target results). Targets above the maximum verified
    stiffness are reported unreachable without a solve."""
    from .optimize import optimize

    # unpolished: the per-target solves start from these gains, and from the polished
    # optimum (on its constraints, 0.001 % back-off) the 1 ms schedule's softest target
    # lost the joint's stability (test_schedule_reaches_each_target_with_a_verified_margin)
    best = optimize(plant, design, requirements, polished=False)
    if not best.success:
        return best.to_dict(), []
    k_max = best.verdict.to_dict()["stiffness_nm_per_rad"]
    tasks = [(plant, design, requirements, t, _start_for(best.gains, plant, t),
              budget.deadline_at()) for t in targets if t <= k_max]
    if workers > 1 and len(tasks) > 1:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            solved = list(pool.map(_solve_target, tasks))
    else:
        solved = [_solve_target(t) for t in tasks]
    results, index = [], 0
    for target in targets:
        if target <= k_max:
            results.append(solved[index])
            index += 1
        else:
            results.append({"success": False, "verified": False,
                            "diagnosis": f"above the maximum verified stiffness "
                                         f"{k_max:.6g} Nm/rad for these requirements"})
    return best.to_dict(), results
