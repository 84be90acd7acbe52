"""Robust synthesis against what a user would script instead, and robust-verification time
against the number of uncertain parameters (issue 8), measured side by side in one run.

1. Valkyrie at 1 ms, ψ 0.3, PM 30 deg, box Jj 0.15-0.6 kg m^2, Ks ±10 %, delay
   0.5-1.2 ms:

   - ``synth optimize --uncertain`` (:func:`synth.synthesis.robust_optimize.optimize_robust`):
     nominal + vertices, frequency and scenario exchange, success only when the robust
     verifier verifies, then the polish (and, beside it, the same without the polish);
   - the scripted alternative: the same multi-scenario NLP and frequency exchange on a
     fixed grid (the nominal point and the 3^k grid of each range's low end, centre and
     high end), then a check afterwards at random plants of the box with the plain
     verifier, and for comparison the robust verifier's verdict on its gains (not timed
     with it: the script has no such step).

2. :func:`synth.analysis.robust.verify_robust` wall time for 1, 2, 4 and 6 uncertain parameters
   (design model 1 ms and a 200 Hz derivative filter, so that the filter cutoff can be
   uncertain; the gains: the issue's plain PD pair K1 20000, B1 100, K2 = B2 = 0). With
   the filter the PD pair misses the 30 deg margins at some corners of the larger boxes;
   the verifier still certifies stability and searches every worst case there, so the
   times are those of a full verification.

Run: python benchmarks/bench_robust.py [--samples 200]
"""

import argparse
import itertools
import math
import time

import numpy as np

from synth.analysis.verify import verify
from synth.core.model import DesignModel, Gains, stiffness_ratio
from synth.core.problem import Requirements, load_problem
from synth.core.uncertainty import box_from_arguments
from synth.synthesis.robust_optimize import ScenarioSynthesis, optimize_robust

BOX = ["Jj=0.15:0.6", "Ks=±10%", "delay=0.5ms:1.2ms"]
VERIFY_BOXES = {1: ["Jj=±20%"], 2: ["Jj=±20%", "Ks=±10%"],
                4: ["Jj=±20%", "Ks=±10%", "delay=0.9ms:1.1ms", "Jm=±5%"],
                6: ["Jj=±20%", "Ks=±10%", "delay=0.9ms:1.1ms", "Jm=±5%", "Bm=±20%",
                    "filter=180Hz:220Hz"]}
PD_PAIR = Gains(20000.0, 100.0, 0.0, 0.0)


def grid_points(box, levels: int = 3) -> list[dict[str, float]]:
    """The nominal point, then the ``levels^k`` grid of each range's evenly spaced values."""
    axes = [np.linspace(*box.ranges[n], levels) for n in box.names]
    return [box.nominal_point()] + [dict(zip(box.names, map(float, values), strict=True))
                                    for values in itertools.product(*axes)]


def random_check(plant, gains, design, requirements, box, samples: int, seed: int = 1):
    """Plain-verifier failures at ``samples`` uniform random plants of ``box``."""
    rng = np.random.default_rng(seed)
    failures = 0
    for u in rng.random((samples, len(box.names))):
        point_plant, point_design = box.model_at(box.from_unit(u), plant, design)
        failures += not verify(point_plant, gains, point_design, requirements).verified
    return failures


def compare_synthesis(samples: int) -> None:
    from synth.analysis.robust import verify_robust

    problem = load_problem()
    plant, design, requirements = problem.plant, DesignModel(1e-3), Requirements(0.3, 30.0)
    box = box_from_arguments(BOX, plant, design)
    print(f"box: {box.describe()}; valkyrie, delay 1 ms, psi 0.3 rad, PM 30 deg")

    start = time.perf_counter()
    rough = optimize_robust(plant, design, requirements, box, polished=False)
    rough_s = time.perf_counter() - start
    start = time.perf_counter()
    robust = optimize_robust(plant, design, requirements, box)
    robust_s = time.perf_counter() - start
    failures = random_check(plant, robust.gains, design, requirements, box, samples
                            ) if robust.success else math.nan

    start = time.perf_counter()
    points = grid_points(box)
    solution = ScenarioSynthesis(plant, design, requirements, box).solve(points)
    grid_solve_s = time.perf_counter() - start
    start = time.perf_counter()
    grid_failures = (random_check(plant, solution.gains, design, requirements, box, samples)
                     if solution.gains else math.nan)
    grid_check_s = time.perf_counter() - start
    grid_robust = (verify_robust(plant, solution.gains, design, requirements, box)
                   if solution.gains else None)

    print(f"{'method':<44} {'k/Ks':>7} {'time [s]':>9} {'scenarios':>9} "
          f"{'random fails':>12}  robust verifier")
    s = robust.stats
    print(f"{'synth optimize --uncertain (robust)':<44} "
          f"{robust.stiffness_ratio if robust.success else math.nan:7.4f} {robust_s:9.2f} "
          f"{s.scenarios:9d} {failures:>8}/{samples}  "
          f"{robust.robust.status if robust.robust else 'not reached'}")
    print(f"{'  the same, not polished':<44} "
          f"{rough.stiffness_ratio if rough.success else math.nan:7.4f} {rough_s:9.2f} "
          f"{rough.stats.scenarios:9d} {'-':>8}/{samples}  "
          f"{rough.robust.status if rough.robust else 'not reached'}")
    ratio = stiffness_ratio(plant, solution.gains) if solution.gains else math.nan
    print(f"{'3^k grid + random check (scripted)':<44} {ratio:7.4f} "
          f"{grid_solve_s + grid_check_s:9.2f} {len(points):9d} {grid_failures:>8}/{samples}  "
          f"{grid_robust.status if grid_robust else 'no gains'}")
    print(f"  (scripted: {grid_solve_s:.2f} s solve + {grid_check_s:.2f} s random check; "
          f"robust: {s.scenario_rounds} scenario rounds, {s.solves} IPOPT solves; its "
          f"random check is not in its time)")


def verification_times() -> None:
    from synth.analysis.robust import verify_robust

    problem = load_problem()
    design = DesignModel(1e-3, 2 * math.pi * 200)
    requirements = Requirements(0.3, 30.0)
    print("\nrobust verification (verify_robust), PD pair K1 20000, B1 100, K2 = B2 = 0, "
          "delay 1 ms, filter 200 Hz")
    print(f"{'parameters':>10} {'time [s]':>9}  {'status':<13} {'stability':<13} box")
    for count, items in VERIFY_BOXES.items():
        box = box_from_arguments(items, problem.plant, design)
        start = time.perf_counter()
        verdict = verify_robust(problem.plant, PD_PAIR, design, requirements, box)
        seconds = time.perf_counter() - start
        print(f"{count:>10} {seconds:9.2f}  {verdict.status:<13} "
              f"{verdict.stability_status:<13} {box.describe()}")
        for line in verdict.failures():
            print(f"{'':>10} {'':>9}  fails: {line}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=200,
                        help="random plants for the afterwards check (default 200)")
    args = parser.parse_args()
    compare_synthesis(args.samples)
    verification_times()


if __name__ == "__main__":
    main()
