"""Time one full verification (all 13 checks) of the Table I gains, and the parameter margins
(D-decomposition) that `synth verify` adds to it; prints the figures.

Run: python benchmarks/bench_verify.py
"""

import statistics
import time

from synth.analysis.parameter_margins import of_verdict
from synth.analysis.verify import verify
from synth.core.problem import load_problem


def main(repeats: int = 20) -> None:
    problem = load_problem()
    verify(problem.plant, problem.gains, problem.design, problem.requirements)  # warm caches
    for label, design in (("delay 0.1 ms", problem.design),
                          ("delay 1 ms, filter 200 Hz",
                           type(problem.design)(1e-3, 2 * 3.141592653589793 * 200))):
        times, margin_times = [], []
        for _ in range(repeats):
            start = time.perf_counter()
            verdict = verify(problem.plant, problem.gains, design, problem.requirements)
            middle = time.perf_counter()
            of_verdict(verdict)
            times.append(middle - start)
            margin_times.append(time.perf_counter() - middle)
        print(f"verify Table I, {label}: median {statistics.median(times) * 1e3:.1f} ms, "
              f"max {max(times) * 1e3:.1f} ms over {repeats} runs; parameter margins add "
              f"median {statistics.median(margin_times) * 1e3:.1f} ms, "
              f"max {max(margin_times) * 1e3:.1f} ms")


if __name__ == "__main__":
    main()
