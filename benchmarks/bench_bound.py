"""The certified stiffness bound (synth bound, docs/theory.md §14) on the six reference
problems, with the optimiser's time beside it. One run each.

For each problem: the verified optimum ``k/Ks`` (synth optimize), the bound, the gap
``1 - optimum / bound`` (target < 1 %), the frequencies the bound used, and both wall
times (target: bound < 60 s). ``improved``: the bound's maximiser verified and beat the
optimiser's result (then it is the optimum and the gap is measured against it).

Run: python -W ignore benchmarks/bench_bound.py [--cases 1 2 ...] [--time-limit 60]
"""

import argparse
import math
import time

from synth.analysis.bound import stiffness_bound
from synth.core.model import DesignModel, Plant
from synth.core.problem import Requirements
from synth.synthesis.optimize import optimize

VALKYRIE = Plant(0.44, 17.9, 1180.0, 0.29)
SMALL = Plant(0.05, 2.0, 350.0, 0.06)
CASES = [
    ("Valkyrie 1 ms, psi 0.1", VALKYRIE, DesignModel(1e-3), Requirements(0.1)),
    ("Valkyrie 1 ms, psi 0.3", VALKYRIE, DesignModel(1e-3), Requirements(0.3)),
    ("Valkyrie 1 ms, psi 0.5", VALKYRIE, DesignModel(1e-3), Requirements(0.5)),
    ("Valkyrie 0.5 ms, psi 0.3", VALKYRIE, DesignModel(5e-4), Requirements(0.3)),
    ("Valkyrie 0.25 ms + 300 Hz, psi 0.3", VALKYRIE, DesignModel(2.5e-4, 2 * math.pi * 300),
     Requirements(0.3)),
    ("small plant 1 ms, psi 0.3", SMALL, DesignModel(1e-3), Requirements(0.3)),
]


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--cases", type=int, nargs="*", default=list(range(1, len(CASES) + 1)))
    parser.add_argument("--time-limit", type=float, default=60.0)
    args = parser.parse_args()
    print(f"{'problem':<36} {'optimum':>8} {'bound':>8} {'gap %':>6} {'freqs':>5} "
          f"{'opt s':>6} {'bound s':>7} closed improved")
    for index in args.cases:
        name, plant, design, requirements = CASES[index - 1]
        start = time.perf_counter()
        result = optimize(plant, design, requirements)
        t_opt = time.perf_counter() - start
        bound = stiffness_bound(plant, design, requirements,
                                optimum=result.gains if result.success else None,
                                time_limit_s=args.time_limit)
        gap = bound.gap
        print(f"{name:<36} {bound.optimum or math.nan:8.4f} {bound.bound:8.4f} "
              f"{100 * gap if gap is not None else math.nan:6.3f} {len(bound.frequencies):5d} "
              f"{t_opt:6.1f} {bound.seconds:7.1f} {'yes' if bound.closed else 'no':>6} "
              f"{'yes' if bound.improved else 'no':>8}", flush=True)


if __name__ == "__main__":
    main()
