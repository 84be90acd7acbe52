"""Coverage of `synth identify`'s 95 % intervals (issue 18 acceptance: >= 90 % per
parameter): the loop of tests/test_identify.py::test_coverage_of_the_95_percent_intervals
(Table I plant, delay 0.6 ms, 3 clamped + 3 free bench records of 8 s at 40 dB per run,
seeded), printing per parameter the runs whose interval holds the truth, the mean error
(± its standard error), the spread of the estimates and the mean standard error.

Run: python benchmarks/identify_coverage.py [RUNS]   (default 50; about 2 s per run)
"""

import math
import sys

import numpy as np

from synth.analysis.identify import PARAMETERS, identify
from synth.core.model import Plant
from synth.core.records import parse_record, record_text
from synth.outputs.bench import BenchSettings, experiment

TABLE1 = Plant(0.44, 17.9, 1180.0, 0.29)
DELAY = 6e-4


def main(runs: int = 50) -> None:
    truth = {"Jm": TABLE1.Jm, "Bm": TABLE1.Bm, "Ks": TABLE1.Ks, "Jj": TABLE1.Jj,
             "delay": DELAY}
    hits = dict.fromkeys(PARAMETERS, 0)
    errors = {k: [] for k in PARAMETERS}
    ses = {k: [] for k in PARAMETERS}
    for seed in range(runs):
        records = []
        for kind in ("clamped", "free"):
            for i in range(3):
                s = BenchSettings(seed=1000 * seed + 10 * i + len(kind), duration_s=8.0,
                                  delay_s=DELAY)
                records.append(parse_record(record_text(experiment(TABLE1, kind, s), kind),
                                            f"{kind}-{i}.csv"))
        result = identify(records)
        for name in PARAMETERS:
            low, high = result.box[name]
            hits[name] += low <= truth[name] <= high
            errors[name].append(result.estimates[name] / truth[name] - 1)
            ses[name].append(result.standard_errors[name] / truth[name])
    print(f"95 % intervals holding the truth, {runs} runs:")
    for name in PARAMETERS:
        e = np.array(errors[name])
        print(f"  {name:6} {hits[name]:3d}/{runs}  mean error {100 * e.mean():+.4f} % "
              f"± {100 * e.std(ddof=1) / math.sqrt(runs):.4f} %, spread "
              f"{100 * e.std(ddof=1):.4f} %, mean standard error {100 * np.mean(ses[name]):.4f} %")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 50)
