"""Time one full verification (all 13 checks) of the Table I gains, and the parameter margins
that `synth verify` adds to it: the exact stability intervals (D-decomposition) and the
searched interval on which every required check passes; prints the figures.

Run: python benchmarks/bench_verify.py
"""

import statistics
import time

import synth
from synth.analysis.all_checks_interval import all_checks_intervals
from synth.analysis.verdict_margins import of_verdict
from synth.synthesis.optimize import pole_placement_gains

# the headline optimum (synth optimize --psi 0.3 --delay 1ms, docs/theory.md §11)
HEADLINE = synth.Gains(57901.93161500674, 236.64813205372292, -36653.03538768733,
                       -172.64301900392195)


def _ms(values: list[float]) -> str:
    return f"median {statistics.median(values) * 1e3:.1f} ms, max {max(values) * 1e3:.1f} ms"


def main(repeats: int = 20) -> None:
    table1 = synth.Case.load()  # the bundled problem, as `synth verify` reads it
    plant = table1.plant
    synth.verify(plant, table1.gains, table1.design, table1.requirements)  # warm caches
    filtered = synth.Case.load(delay="1ms", filter="200Hz")
    ms = synth.Case.load(delay="1ms")
    placed = pole_placement_gains(plant, 80.0, 0.6, 0.7)  # verifies with the filter
    cases = (("Table I, delay 0.1 ms", table1.gains, table1),
             ("Table I, delay 1 ms, filter 200 Hz (not verified)", table1.gains, filtered),
             ("headline optimum, delay 1 ms", HEADLINE, ms),
             ("pole placement 80 rad/s, delay 1 ms, filter 200 Hz", placed, filtered),
             ("pole placement, delay 1 ms, joint margin 0.2", placed,
              synth.Case.load(delay="1ms", joint_margin=0.2)))
    for label, gains, case in cases:
        times, margin_times, search_times = [], [], []
        for _ in range(repeats):
            start = time.perf_counter()
            verdict = synth.verify(plant, gains, case.design, case.requirements)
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
