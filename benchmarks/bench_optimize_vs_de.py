"""synth (IPOPT + exchange method) against scipy's differential_evolution on the same
gridded constraints, side by side in one run. Prints, for each problem, the best
verified stiffness ratio, the wall time and the time ratio.

Run: python benchmarks/bench_optimize_vs_de.py [--maxiter 300] [--tol 0]
"""

import argparse
import math
import time

import numpy as np
from scipy.optimize import NonlinearConstraint, differential_evolution

from synth import formulation
from synth.margins import required_disk_radius
from synth.model import DesignModel, Gains
from synth.optimize import TIGHTEN, optimize
from synth.problem import Requirements, load_problem
from synth.verify import verify

CASES = [
    ("0.1 ms, psi 0.3", DesignModel(1e-4), Requirements(0.3, 30.0, "design")),
    ("1 ms, psi 0.3", DesignModel(1e-3), Requirements(0.3, 30.0, "design")),
    ("1 ms + 200 Hz filter, psi 0.3", DesignModel(1e-3, 2 * math.pi * 200),
     Requirements(0.3, 30.0, "design")),
]


def differential_evolution_baseline(plant, design, requirements, maxiter: int, tol: float,
                                    seed: int = 0):
    """DE over the same scaled variables, objective and constraints (the first grid)."""
    grid = formulation.initial_grid(plant, design)
    form = formulation.build(plant, design, requirements.certificate, slots=grid.size)
    alpha = required_disk_radius(math.radians(requirements.phase_margin_deg)) * (1 + TIGHTEN)
    parameters = form.parameters(grid, requirements.psi_rad * (1 - TIGHTEN), alpha)

    import casadi as ca

    z = ca.MX.sym("z", 4)  # the grid data baked in: a cheap call per evaluation
    constraints = ca.Function("g", [z], [form.constraint_function(z, ca.DM(parameters))])

    def objective(z):
        return float(form.objective_function(z)) if z[0] > 0 else 1e9

    constraint = NonlinearConstraint(lambda z: np.array(constraints(z)).ravel(), form.lbg,
                                     np.inf)
    bounds = [(-30.0, 30.0)] * 4  # the box of order-one scaled gains around every optimum here
    result = differential_evolution(objective, bounds, constraints=[constraint], seed=seed,
                                    maxiter=maxiter, polish=False, tol=tol)
    gains = Gains(*form.scaling.to_gains(result.x))
    verdict = verify(plant, gains, design, requirements)
    return verdict, result


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--maxiter", type=int, default=300, help="DE generations")
    parser.add_argument("--tol", type=float, default=0.0,
                        help="DE convergence tolerance (0: spend every generation)")
    args = parser.parse_args()
    plant = load_problem().plant
    print(f"{'problem':32} {'synth ratio':>12} {'synth s':>8} {'DE ratio':>10} {'DE s':>8} "
          f"{'DE/synth time':>14}")
    for label, design, requirements in CASES:
        optimize(plant, design, requirements)  # warm: formulation cache, imports
        formulation_cache_free = time.perf_counter()
        result = optimize(plant, design, requirements)
        synth_seconds = time.perf_counter() - formulation_cache_free
        synth_ratio = result.stiffness_ratio if result.success else float("nan")
        start = time.perf_counter()
        verdict, de = differential_evolution_baseline(plant, design, requirements, args.maxiter,
                                                      args.tol)
        de_seconds = time.perf_counter() - start
        de_ratio = verdict.to_dict()["stiffness_ratio"] if verdict.verified else float("nan")
        print(f"{label:32} {synth_ratio:12.4f} {synth_seconds:8.2f} "
              f"{de_ratio:10.4f} {de_seconds:8.2f} {de_seconds / synth_seconds:14.1f}"
              + ("" if verdict.verified else f"   (DE result not verified: "
                 f"{', '.join(c.name for c in verdict.failed())}; nfev {de.nfev})"))


if __name__ == "__main__":
    main()
