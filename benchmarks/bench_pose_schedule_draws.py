"""Between the nodes of a pose schedule (issue 19 acceptance): draws random Jj uniformly
in each cell, applies ``ScheduleTable.gains_at`` and checks each with the plain verifier
(``synth.verify``); prints the failures per cell and the time.

    python benchmarks/bench_pose_schedule_draws.py SCHEDULE.json --draws 2000 --workers 2
"""

from __future__ import annotations

import argparse
import json
import random
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace

import synth
from synth.core.problem import load_problem
from synth.core.schedule_table import ScheduleTable

PROBLEM = load_problem("problems/valkyrie.toml")


def _check(task) -> list[float]:
    table, values = task
    p = PROBLEM
    return [jj for jj in values if not synth.verify(replace(p.plant, Jj=jj), table.gains_at(jj),
                                                    p.design, p.requirements).verified]


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("schedule")
    parser.add_argument("--draws", type=int, default=2000)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--seed", type=int, default=2000)
    args = parser.parse_args()
    table = ScheduleTable.from_dict(json.load(open(args.schedule, encoding="utf-8"))["table"])
    rng = random.Random(args.seed)
    start = time.perf_counter()
    with ProcessPoolExecutor(args.workers) as pool:
        for cell in range(len(table.breakpoints) - 1):
            low, high = table.breakpoints[cell], table.breakpoints[cell + 1]
            values = [rng.uniform(low, high) for _ in range(args.draws)]
            chunks = [(table, values[k::args.workers]) for k in range(args.workers)]
            failed = [jj for part in pool.map(_check, chunks) for jj in part]
            print(f"cell {low:.4g}-{high:.4g} kg m^2: {args.draws} draws, {len(failed)} fail "
                  f"({time.perf_counter() - start:.0f} s so far)", flush=True)


if __name__ == "__main__":
    main()
