"""Wall time of each command line of issue 22's Why list in a fresh process (start-up
included), its exit code and the last line on stderr. Target: each under 10 s.

Run: python benchmarks/bench_bounds.py
"""

import subprocess
import sys
import time

LINES = [
    "contact --delay=1",
    "contact --filter=200Hz --delay=10",
    "contact --damping-range 0:1e9",
    "contact --delay=0.1",
    "contact --stiffness-range 1e-9:1e12",
    "simulate --scenario contact --wall stiffness=1e12,damping=0,position=0.001",
    "verify --sample-rate 1MHz",
]

for line in LINES:
    start = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "synth", *line.split()], capture_output=True,
                          text=True, check=False)
    seconds = time.perf_counter() - start
    last = (done.stderr.strip().splitlines() or [""])[-1][:60]
    print(f"{seconds:6.2f} s  exit {done.returncode}  synth {line}  | {last}")
