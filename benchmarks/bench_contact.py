"""Time ``synth simulate`` (2 s weight scenario, 10 kHz step) and ``synth contact``.

Targets (issue 10): the simulation under 2 s, the contact map under 3 s. Prints the
library call (median of a few runs) and the whole command in a fresh process (Python
start-up and imports included).

Run: python benchmarks/bench_contact.py
"""

import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from synth.analysis.contact import contact_map
from synth.core.problem import load_problem
from synth.outputs.simulate import Scenario, simulate


def _median(call, repeats: int) -> tuple[float, float]:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        call()
        times.append(time.perf_counter() - start)
    return statistics.median(times), max(times)


def _command(argv: list[str]) -> float:
    start = time.perf_counter()
    subprocess.run([sys.executable, "-m", "synth.cli", *argv], check=True,
                   capture_output=True)
    return time.perf_counter() - start


def main(repeats: int = 3) -> None:
    problem = load_problem()
    scenario = Scenario("weight", duration_s=2.0, step_s=1e-4)
    median, worst = _median(lambda: simulate(problem.plant, problem.gains, problem.design,
                                             scenario), repeats)
    print(f"simulate weight 2 s at 10 kHz (20000 steps), library: median {median:.3f} s, "
          f"max {worst:.3f} s (target < 2 s)")
    for masses in ([0.0], [0.0, 1.0, 2.0]):
        median, worst = _median(lambda m=masses: contact_map(problem.plant, problem.gains,
                                                             problem.design, m), repeats)
        print(f"contact map, {len(masses)} mass(es), library: median {median:.3f} s, "
              f"max {worst:.3f} s (target < 3 s)")
    with tempfile.TemporaryDirectory() as folder:
        run = Path(folder) / "run.csv"
        seconds = _command(["simulate", "--scenario", "weight", "--duration", "2s", "--step",
                            "100us", "--out", str(run)])
        print(f"synth simulate --scenario weight --duration 2s --step 100us --out run.csv: "
              f"{seconds:.3f} s (fresh process)")
        figure = Path(folder) / "map.png"
        seconds = _command(["contact", "--out", str(figure)])
        print(f"synth contact --out map.png: {seconds:.3f} s (fresh process)")
        seconds = _command(["contact", "--mass", "0:2", "--out", str(Path(folder) / "m3.png")])
        print(f"synth contact --mass 0:2 --out map.png: {seconds:.3f} s (fresh process)")


if __name__ == "__main__":
    main()
