"""Digital against continuous: verification and optimisation time, one run each; prints
the figures (issue 9).

The continuous problem is the headline one (ψ = 0.3, 1 ms delay); the digital one runs
at 2 kHz, one sample of computation delay, backward-difference velocity, the problem
file's 0.1 ms transport delay on top. Verification is of the headline optimum's gains.
Also: the time-domain ψ cross-check (``synth verify --cross-check``) at 1 and 2 kHz
(no transport delay), the digital optimum with and without the polish, and with a
required digital joint-loop margin of 0.1.

Run: python benchmarks/bench_digital.py (on a shared, loaded machine also with
OPENBLAS_NUM_THREADS=1: OpenBLAS threads on tiny matrices, e.g. scipy's expm, then cost
milliseconds per call; measured 20-50x on every figure here).
"""

import time

from synth.analysis.digital import sampled_design, verify_digital
from synth.analysis.verify import verify
from synth.core.model import DesignModel, Gains
from synth.core.problem import Requirements, load_problem
from synth.outputs.psi_cross_check import cross_check_psi
from synth.synthesis.optimize import optimize

HEADLINE = Gains(57901.93161500674, 236.64813205372292, -36653.03538768733,
                 -172.64301900392195)


def _timed(run):
    start = time.perf_counter()
    value = run()
    return value, time.perf_counter() - start


def main() -> None:
    problem = load_problem()
    requirements = Requirements(0.3, 30.0, "design")
    continuous_design = DesignModel(1e-3)
    sampled = sampled_design(2000, 1.0, None, problem.design)
    verify(problem.plant, HEADLINE, continuous_design, requirements)  # warm imports, caches
    verify_digital(problem.plant, HEADLINE, sampled, requirements)
    verdict, seconds = _timed(lambda: verify(problem.plant, HEADLINE, continuous_design,
                                             requirements))
    print(f"verify, continuous (1 ms):            {seconds * 1e3:8.1f} ms  {verdict.status}")
    digital, seconds = _timed(lambda: verify_digital(problem.plant, HEADLINE, sampled,
                                                     requirements))
    print(f"verify, digital only (2 kHz, d = 1):  {seconds * 1e3:8.1f} ms  {digital.status}")
    for rate in (1000, 10000):
        other = sampled_design(rate, 1.0, None, problem.design)
        digital, seconds = _timed(lambda s=other: verify_digital(problem.plant, HEADLINE, s,
                                                                 requirements))
        print(f"verify, digital only ({rate / 1e3:g} kHz, d = 1): {seconds * 1e3:8.1f} ms  "
              f"{digital.status}")
    for rate in (1000, 2000):
        check, seconds = _timed(lambda r=rate: cross_check_psi(
            problem.plant, HEADLINE, sampled_design(r, 1.0)))
        largest, where = check.largest_difference
        print(f"ψ cross-check ({rate / 1e3:g} kHz, d = 1, T = 0): {seconds:8.2f} s   measured ψ "
              f"{check.psi_measured:.4f}, approximation {check.psi_approximation:.4f} "
              f"(stated error {check.stated_error_rad:+.4f}), largest phase difference "
              f"{largest:.4f} rad at {where:.1f} rad/s, bounded {check.bounded}")
    result, seconds = _timed(lambda: optimize(problem.plant, continuous_design, requirements))
    print(f"optimize, continuous (1 ms):          {seconds:8.2f} s   k/Ks "
          f"{result.stiffness_ratio:.4f}, {result.stats.solves} solves, "
          f"{result.stats.exchange_rounds} exchange rounds")
    for polished in (False, True):
        result, seconds = _timed(lambda p=polished: optimize(
            problem.plant, problem.design, requirements, sampled=sampled, polished=p))
        print(f"optimize, digital (2 kHz, d = 1){', polished' if polished else ''}: "
              f"{seconds:8.2f} s   k/Ks {result.stiffness_ratio:.4f}, {result.stats.solves} "
              f"solves, {result.stats.exchange_rounds} exchange rounds, back-off "
              f"{100 * result.stats.backoff:.2g} % (each: continuous at T_eq + digital verdict)")
    joint = Requirements(0.3, 30.0, "design", joint_margin=0.1)
    result, seconds = _timed(lambda: optimize(problem.plant, problem.design, joint,
                                              sampled=sampled))
    print(f"optimize, digital, joint margin 0.1:  {seconds:8.2f} s   k/Ks "
          f"{result.stiffness_ratio:.4f}, verified {result.success}, digital |1 + L3| "
          f"{result.verdict.data['joint_loop']['disk']:.4f}")


if __name__ == "__main__":
    main()
