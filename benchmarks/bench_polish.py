"""The polish (issue 8, item 6) against long searches, side by side in one run.

For each problem of the DE benchmark (``bench_optimize_vs_de.py``) it prints the plain
optimum without and with the polish (``optimize(..., polished=False)`` and the default),
the wall time of each (median of 3), and the best verified designs two long searches find:

* ``starts``: ``--starts`` random IPOPT starts (seeded; pole placements with random
  motor bandwidth, stiffness ratio and damping, and random gains in the DE box), each
  taken alone through the optimiser's own exchange/verify loop and polish;
* ``DE verified`` (with ``--de``): the DE benchmark's verified baseline (exact root
  counts, exchange method) with a larger budget, on the polish's floor back-off
  (``polish.MIN_BACKOFF``) instead of ``TIGHTEN``; slow (minutes per problem).

``gap`` = (best long search / polished optimum - 1) in per cent; the target is <= 0.05 %.
Every number is a verified stiffness ratio k / Ks (``nan``: nothing verified).

Run: python -W ignore benchmarks/bench_polish.py [--starts 40] [--de] [--de-maxiter N]
[--cases 1 2 3 4]
"""

import argparse
import math
import statistics
import time
from unittest import mock

import bench_optimize_vs_de as de_bench
import numpy as np

from synth.core.model import Gains
from synth.core.problem import load_problem
from synth.synthesis import optimize as optimize_module
from synth.synthesis.optimize import optimize, pole_placement_gains
from synth.synthesis.polish import MIN_BACKOFF


def timed(plant, design, requirements, polished: bool):
    """(result, median wall time of 3) of the plain optimiser."""
    times = []
    for _ in range(3):
        start = time.perf_counter()
        result = optimize(plant, design, requirements, polished=polished)
        times.append(time.perf_counter() - start)
    return result, statistics.median(times)


def random_starts(plant, design, count: int, seed: int = 0) -> list[Gains]:
    """Seeded random starts: three in four pole placements (motor bandwidth 0.05-0.9 of
    the formulation's, stiffness ratio 0.5-8, damping 0.3-1.2), the rest uniform in the
    DE box of scaled gains (K1 > 0)."""
    rng = np.random.default_rng(seed)
    scale = optimize_module.formulation.scaling_for(plant, design)
    w = optimize_module.formulation.bandwidth(plant, design)
    starts = []
    for index in range(count):
        if index % 4 < 3:
            starts.append(pole_placement_gains(
                plant, w * math.exp(rng.uniform(math.log(0.05), math.log(0.9))),
                math.exp(rng.uniform(math.log(0.5), math.log(8.0))), rng.uniform(0.3, 1.2)))
        else:
            low, high = np.array(de_bench.BOUNDS).T
            z = rng.uniform(low, high)
            z[0] = abs(z[0])
            starts.append(Gains(*scale.to_gains(z)))
    return starts


def long_ipopt_search(plant, design, requirements, count: int):
    """(best verified ratio, verified starts, seconds): each start alone through
    ``optimize`` (its own starting points switched off)."""
    found, start_time = [], time.perf_counter()
    with mock.patch.object(optimize_module, "starting_points", lambda *args, **kwargs: []):
        for gains in random_starts(plant, design, count):
            result = optimize(plant, design, requirements, initial=[gains])
            if result.success:
                found.append(result.stiffness_ratio)
    return max(found, default=math.nan), len(found), time.perf_counter() - start_time


def long_de_search(plant, design, requirements, options):
    """The DE benchmark's verified baseline on the floor back-off: (ratio, seconds)."""
    start = time.perf_counter()
    with mock.patch.object(de_bench, "TIGHTEN", MIN_BACKOFF):
        verdict, _ = de_bench.de_verified(plant, design, requirements, options)
    ratio = verdict.to_dict()["stiffness_ratio"] if verdict.verified else math.nan
    return ratio, time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--starts", type=int, default=40, help="random IPOPT starts")
    parser.add_argument("--de", action="store_true", help="also the verified DE baseline")
    parser.add_argument("--de-maxiter", type=int, default=3000, help="DE generations at most")
    parser.add_argument("--de-popsize", type=int, default=30, help="DE population factor")
    parser.add_argument("--de-tol", type=float, default=1e-4, help="DE relative tolerance")
    parser.add_argument("--cases", type=int, nargs="+", help="problem numbers (1-4; all)")
    args = parser.parse_args()
    options = {"maxiter": args.de_maxiter, "popsize": args.de_popsize, "tol": args.de_tol,
               "seed": 0, "polish": False}
    plant = load_problem().plant
    print(f"{'problem':30} {'plain':>8} {'s':>5} | {'polished':>8} {'s':>5} {'steps':>5} "
          f"{'back-off':>8} | {'starts':>8} {'ok':>5} {'s':>6} | {'DE':>8} {'s':>6} | "
          f"{'gap %':>7}")
    cases = [de_bench.CASES[i - 1] for i in args.cases] if args.cases else de_bench.CASES
    for label, design, requirements in cases:
        optimize(plant, design, requirements)  # warm: formulation cache, imports
        plain, plain_seconds = timed(plant, design, requirements, polished=False)
        polished, polished_seconds = timed(plant, design, requirements, polished=True)
        ratio = polished.stiffness_ratio if polished.success else math.nan
        searched, verified, search_seconds = long_ipopt_search(plant, design, requirements,
                                                               args.starts)
        de_ratio, de_seconds = (long_de_search(plant, design, requirements, options)
                                if args.de else (math.nan, math.nan))
        best = max((r for r in (searched, de_ratio) if not math.isnan(r)), default=math.nan)
        print(f"{label:30} {plain.stiffness_ratio:8.5f} {plain_seconds:5.2f} | "
              f"{ratio:8.5f} {polished_seconds:5.2f} {polished.stats.polish_steps:5d} "
              f"{polished.stats.backoff:8.1e} | {searched:8.5f} {verified:2d}/{args.starts:<2d} "
              f"{search_seconds:6.1f} | {de_ratio:8.5f} {de_seconds:6.1f} | "
              f"{100 * (best / ratio - 1):7.3f}", flush=True)
    print("ratios k / Ks, all verified; plain = optimize(polished=False), s = median of 3 "
          "wall times; starts = best of the random starts (each polished), ok = verified "
          "starts; gap = best long search over the polished optimum (target <= 0.05 %)")


if __name__ == "__main__":
    main()
