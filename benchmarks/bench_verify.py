"""Time one full verification (all 13 checks) of the Table I gains, and the parameter margins
that `synth verify` adds to it: the exact stability intervals (D-decomposition) and the
searched interval on which every required check passes; prints the figures.

Run: python benchmarks/bench_verify.py
"""

import statistics
import time

from synth.analysis.all_checks_interval import all_checks_intervals
from synth.analysis.verdict_margins import of_verdict
from synth.analysis.verify import verify
from synth.core.model import DesignModel, Gains
from synth.core.problem import Requirements, load_problem
from synth.synthesis.optimize import pole_placement_gains

# the headline optimum (synth optimize --psi 0.3 --delay 1ms, docs/theory.md §11)
HEADLINE = Gains(57901.93161500674, 236.64813205372292, -36653.03538768733, -172.64301900392195)


def _ms(values: list[float]) -> str:
    return f"median {statistics.median(values) * 1e3:.1f} ms, max {max(values) * 1e3:.1f} ms"


def main(repeats: int = 20) -> None:
    problem = load_problem()
    verify(problem.plant, problem.gains, problem.design, problem.requirements)  # warm caches
    filtered = DesignModel(1e-3, 2 * 3.141592653589793 * 200)
    placed = pole_placement_gains(problem.plant, 80.0, 0.6, 0.7)  # verifies with the filter
    cases = (("Table I, delay 0.1 ms", problem.gains, problem.design, problem.requirements),
             ("Table I, delay 1 ms, filter 200 Hz (not verified)", problem.gains, filtered,
              problem.requirements),
             ("headline optimum, delay 1 ms", HEADLINE, DesignModel(1e-3), problem.requirements),
             ("pole placement 80 rad/s, delay 1 ms, filter 200 Hz", placed, filtered,
              problem.requirements),
             ("pole placement, delay 1 ms, joint margin 0.2", placed, DesignModel(1e-3),
              Requirements(joint_margin=0.2)))
    for label, gains, design, requirements in cases:
        times, margin_times, search_times = [], [], []
        for _ in range(repeats):
            start = time.perf_counter()
            verdict = verify(problem.plant, gains, design, requirements)
            middle = time.perf_counter()
            margins = of_verdict(verdict)
            end = time.perf_counter()
            all_checks_intervals(verdict, margins)
            times.append(middle - start)
            margin_times.append(end - middle)
            search_times.append(time.perf_counter() - end)
        print(f"verify {label}: {_ms(times)} over {repeats} runs; parameter margins in "
              f"total (stability intervals and the all-checks interval) add "
              f"{_ms(margin_times)}, of which the all-checks search {_ms(search_times)}")


if __name__ == "__main__":
    main()
