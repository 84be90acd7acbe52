"""Wall time of a 30-point ψ sweep (0 to 0.55 rad, delay 1 ms) with 1 and 2 workers,
measured side by side in one run.

Run: python benchmarks/bench_sweep.py
"""

import time

import numpy as np

from synth.core.model import DesignModel
from synth.core.problem import Requirements, load_problem
from synth.synthesis.sweep import sweep


def main() -> None:
    problem = load_problem()
    values = np.linspace(0.0, 0.55, 30)
    times = {}
    for workers in (1, 2):
        start = time.perf_counter()
        points = sweep(problem.plant, DesignModel(1e-3), Requirements(0.3, 30.0, "design"),
                       "psi", values, workers=workers)
        times[workers] = time.perf_counter() - start
        verified = sum(p.result["success"] for p in points)
        print(f"{workers} worker(s): {times[workers]:.1f} s wall, {verified}/30 points verified")
    print(f"speed-up with 2 workers: {times[1] / times[2]:.2f}x")


if __name__ == "__main__":
    main()
