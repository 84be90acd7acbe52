"""The inputs of issue 11, each in a fresh process (start-up included): exit code, wall
time and the answer's first line. Prints a table; run ``python benchmarks/bench_reliability.py``."""

from __future__ import annotations

import subprocess
import sys
import time

CASES = [
    ["verify", "--gains", "K1=1e300,B1=1,K2=0,B2=0"],
    ["verify", "--gains", "K1=1e-300,B1=0,K2=-1180,B2=0"],
    ["verify", "--delay", "1e9"],
    ["verify", "--delay", "10s"],
    ["verify", "--delay", "1s"],
    ["verify", "--delay", "1ns"],
    ["verify", "--delay", "10s", "--time-limit", "none"],
]


def main() -> None:
    print(f"{'command':<52}  exit  wall [s]  answer")
    for argv in CASES:
        start = time.perf_counter()
        done = subprocess.run([sys.executable, "-m", "synth.cli", *argv], capture_output=True,
                              text=True, check=False)
        seconds = time.perf_counter() - start
        lines = (done.stdout.strip().splitlines() or [""])
        answer = done.stderr.strip() or lines[-1]
        print(f"{'synth ' + ' '.join(argv):<52}  {done.returncode:4d}  {seconds:8.2f}  "
              f"{answer[:90]}")


if __name__ == "__main__":
    main()
