"""synth (IPOPT + exchange method) against scipy's differential_evolution, side by side
in one run. Prints, for each problem, the best verified stiffness ratio, the wall time
and the time ratio.

Two baselines, both on synth's gridded constraints (the same scaled variables,
objective, tightening and first frequency grid):

* ``DE grid``: differential_evolution on the gridded constraints alone, as the issue
  states it. The grid cannot see the winding of the Nyquist curve, so its optimum is
  typically unstable and never verifies; its time is the time to an unverified point.
* ``DE verified``: what DE needs to return a verified design: the exact right-half-plane
  root counts of the denominator, numerator and joint quasi-polynomials (the verifier's
  certified Nyquist count) as a further constraint, and the same exchange method as synth
  (verify, add the violating frequencies, solve again from the previous best) until the
  result verifies. This is the baseline the time ratio is meaningful against.

Each verified result also shows the least damping ratio of its joint mode (``zeta j``):
the requirements put margins on L1 and L2 only, so a verified design may leave the
joint nearly undamped; synth keeps ``|1 + L3| >= 0.1`` once it meets joint instability.
The last problem requires a joint-loop margin of both (``--joint-margin 0.05``).

Defaults are scipy's (``maxiter=1000, popsize=15, tol=0.01``), no polishing.
Run: python -W ignore benchmarks/bench_optimize_vs_de.py [--maxiter N] [--tol T]
"""

import argparse
import math
import statistics
import time

import casadi as ca
import numpy as np
from scipy.optimize import NonlinearConstraint, differential_evolution

from synth.analysis.delay import nyquist_rhp_count
from synth.analysis.margins import required_disk_radius
from synth.analysis.verify import verify
from synth.core.model import DesignModel, Gains, characteristic_quasipolynomials
from synth.core.problem import Requirements, load_problem
from synth.synthesis import formulation
from synth.synthesis.optimize import TIGHTEN, optimize, refined_grid, violation_frequencies

CASES = [
    ("0.1 ms, psi 0.3", DesignModel(1e-4), Requirements(0.3, 30.0, "design")),
    ("1 ms, psi 0.3", DesignModel(1e-3), Requirements(0.3, 30.0, "design")),
    ("1 ms + 200 Hz filter, psi 0.3", DesignModel(1e-3, 2 * math.pi * 200),
     Requirements(0.3, 30.0, "design")),
    ("the same, joint margin 0.05", DesignModel(1e-3, 2 * math.pi * 200),
     Requirements(0.3, 30.0, "design", joint_margin=0.05)),
]
BOUNDS = [(-30.0, 30.0)] * 4  # the box of order-one scaled gains around every optimum here


def gridded_problem(plant, design, requirements, grid):
    """Objective and constraint of synth's NLP on ``grid``, as plain callables of z."""
    form = formulation.build(plant, design, requirements.certificate, slots=grid.size)
    alpha = required_disk_radius(math.radians(requirements.phase_margin_deg)) * (1 + TIGHTEN)
    parameters = form.parameters(grid, requirements.psi_rad * (1 - TIGHTEN), alpha,
                                 requirements.joint_margin * (1 + TIGHTEN))
    z = ca.MX.sym("z", 4)  # the grid data baked in: a cheap call per evaluation
    constraints = ca.Function("g", [z], [form.constraint_function(z, ca.DM(parameters))])

    def objective(z):
        return float(form.objective_function(z)) if z[0] > 0 else 1e9

    constraint = NonlinearConstraint(lambda z: np.array(constraints(z)).ravel(), form.lbg,
                                     np.inf)
    return form, objective, constraint


def rhp_root_counts(plant, design, form):
    """The certified right-half-plane root counts (an inconclusive count counts as unstable)."""
    def counts(z):
        quasi = characteristic_quasipolynomials(plant, Gains(*form.scaling.to_gains(z)), design)
        found = [(nyquist_rhp_count(q).rhp_roots, q.degree) for q in quasi.values()]
        return np.array([degree if count is None else count for count, degree in found],
                        dtype=float)
    return NonlinearConstraint(counts, -np.inf, 0.0)


def de_grid(plant, design, requirements, options):
    """DE on the gridded constraints alone: (verdict, grid ratio)."""
    form, objective, constraint = gridded_problem(plant, design, requirements,
                                                  formulation.initial_grid(plant, design))
    result = differential_evolution(objective, BOUNDS, constraints=[constraint], **options)
    gains = Gains(*form.scaling.to_gains(result.x))
    return verify(plant, gains, design, requirements), 1 / result.fun


def de_verified(plant, design, requirements, options, max_runs: int = 6):
    """DE with the exact stability counts and synth's exchange method: (verdict, DE runs)."""
    grid, x0, verdict, runs = formulation.initial_grid(plant, design), None, None, 0
    while runs < max_runs:
        runs += 1
        form, objective, constraint = gridded_problem(plant, design, requirements, grid)
        stability = rhp_root_counts(plant, design, form)
        result = differential_evolution(objective, BOUNDS, constraints=[constraint, stability],
                                        x0=x0, **options)
        verdict = verify(plant, Gains(*form.scaling.to_gains(result.x)), design, requirements)
        new = violation_frequencies(verdict)
        if verdict.verified or not new:
            break
        grid, x0 = refined_grid(grid, new), result.x
    return verdict, runs


def joint_damping(verdict) -> float:
    return verdict.to_dict()["stability"]["joint"]["least_damping_ratio"]


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--maxiter", type=int, default=1000, help="DE generations at most")
    parser.add_argument("--tol", type=float, default=0.01, help="DE relative tolerance")
    args = parser.parse_args()
    options = {"maxiter": args.maxiter, "tol": args.tol, "seed": 0, "polish": False}
    plant = load_problem().plant
    print(f"{'problem':30} {'synth':>8} {'zeta j':>8} {'s':>6} | {'DE grid':>8} {'verified':>8} "
          f"{'s':>6} | {'DE verified':>11} {'zeta j':>8} {'s':>6} {'runs':>4} | "
          f"{'time ratio':>10}")
    for label, design, requirements in CASES:
        optimize(plant, design, requirements)  # warm: formulation cache, imports
        times = []
        for _ in range(3):  # the median of three: one DE run takes far longer than noise
            start = time.perf_counter()
            result = optimize(plant, design, requirements)
            times.append(time.perf_counter() - start)
        synth_seconds = statistics.median(times)
        synth_ratio = result.stiffness_ratio if result.success else math.nan
        synth_zeta = joint_damping(result.verdict) if result.success else math.nan

        start = time.perf_counter()
        grid_verdict, grid_ratio = de_grid(plant, design, requirements, options)
        grid_seconds = time.perf_counter() - start

        start = time.perf_counter()
        verdict, runs = de_verified(plant, design, requirements, options)
        de_seconds = time.perf_counter() - start
        de_ratio = verdict.to_dict()["stiffness_ratio"] if verdict.verified else math.nan
        de_zeta = joint_damping(verdict) if verdict.verified else math.nan
        print(f"{label:30} {synth_ratio:8.4f} {synth_zeta:8.1e} {synth_seconds:6.2f} | "
              f"{grid_ratio:8.4f} {'yes' if grid_verdict.verified else 'no':>8} "
              f"{grid_seconds:6.2f} | {de_ratio:11.4f} {de_zeta:8.1e} {de_seconds:6.1f} "
              f"{runs:4d} | {de_seconds / synth_seconds:10.1f}", flush=True)
    print("time ratio = DE verified wall time / synth wall time (median of 3); ratios are "
          "k / Ks, nan = no verified result")


if __name__ == "__main__":
    main()
