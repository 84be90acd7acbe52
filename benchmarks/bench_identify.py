"""Time `synth identify` on 20 repeats of 20 s records at 2 kHz (issue 18 target: < 5 s):
20 clamped and 20 free records of the Table I plant from the test bench (40 dB SNR), read
from their CSV files and identified; prints wall and CPU time (this process) separately
for reading, for the identification, and for both, the machine's load average beside
them (a shared machine inflates wall time), and the largest relative error.

Run: python benchmarks/bench_identify.py
"""

import os
import tempfile
import time
from pathlib import Path

from synth.analysis.identify import identify
from synth.core.model import Plant
from synth.core.records import load_record
from synth.outputs.bench import BenchSettings, write_experiments

PLANT = Plant(0.44, 17.9, 1180.0, 0.29)


def _clock() -> tuple[float, float]:
    return time.perf_counter(), time.process_time()


def _since(start: tuple[float, float]) -> tuple[float, float]:
    wall, cpu = _clock()
    return wall - start[0], cpu - start[1]


def main(repeats: int = 20) -> None:
    with tempfile.TemporaryDirectory() as folder:
        start = _clock()
        paths = []
        for kind in ("clamped", "free"):
            paths += write_experiments(PLANT, kind, Path(folder), repeats,
                                       BenchSettings(duration_s=20.0))
        print(f"bench: {len(paths)} records of 20 s at 2 kHz written in "
              f"{_since(start)[0]:.1f} s (wall)")
        start = _clock()
        records = [load_record(p) for p in paths]
        read = _since(start)
        middle = _clock()
        result = identify(records)
        fit = _since(middle)
        total = _since(start)
    truth = {"Jm": 0.44, "Bm": 17.9, "Ks": 1180.0, "Jj": 0.29, "delay": 1e-4}
    worst = max(abs(result.estimates[k] / v - 1) for k, v in truth.items())
    load = ", ".join(f"{v:.2f}" for v in os.getloadavg())
    print(f"identify: {repeats} repeats x 2 kinds (target < 5 s), load average {load}")
    for name, (wall, cpu) in (("read", read), ("identify", fit), ("read + identify", total)):
        print(f"  {name:16} wall {wall:6.2f} s   cpu {cpu:6.2f} s")
    print(f"  largest relative error {worst:.3%}")


if __name__ == "__main__":
    main()
