"""Time `synth identify` on 20 repeats of 20 s records at 2 kHz (issue 18 target: < 5 s):
20 clamped and 20 free records of the Table I plant from the test bench (40 dB SNR), read
from their CSV files and identified; prints the time to read, to identify, and the
largest relative error.

Run: python benchmarks/bench_identify.py
"""

import tempfile
import time
from pathlib import Path

from synth.analysis.identify import identify
from synth.core.model import Plant
from synth.core.records import load_record
from synth.outputs.bench import BenchSettings, write_experiments

PLANT = Plant(0.44, 17.9, 1180.0, 0.29)


def main(repeats: int = 20) -> None:
    with tempfile.TemporaryDirectory() as folder:
        start = time.perf_counter()
        paths = []
        for kind in ("clamped", "free"):
            paths += write_experiments(PLANT, kind, Path(folder), repeats,
                                       BenchSettings(duration_s=20.0))
        print(f"bench: {len(paths)} records of 20 s at 2 kHz written in "
              f"{time.perf_counter() - start:.1f} s")
        start = time.perf_counter()
        records = [load_record(p) for p in paths]
        read = time.perf_counter() - start
        result = identify(records)
        total = time.perf_counter() - start
    truth = {"Jm": 0.44, "Bm": 17.9, "Ks": 1180.0, "Jj": 0.29, "delay": 1e-4}
    worst = max(abs(result.estimates[k] / v - 1) for k, v in truth.items())
    print(f"identify: {repeats} repeats x 2 kinds: read {read:.2f} s, read + identify "
          f"{total:.2f} s (target < 5 s); largest relative error {worst:.3%}")


if __name__ == "__main__":
    main()
