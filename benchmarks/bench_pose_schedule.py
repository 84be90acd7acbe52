"""Pose schedule acceptance run (issue 19): Valkyrie (problems/valkyrie.toml) over
Jj 0.15-1.2 kg m^2. Prints the cells, the verified schedule's worst sampled stiffness loss
against the pointwise optimum, the single robust gain set beside it, and the wall time.

    python benchmarks/bench_pose_schedule.py [--cells 6] [--workers 2] [--out pose.json]
"""

from __future__ import annotations

import argparse
import json
import time

from synth.core.problem import load_problem
from synth.synthesis.pose_schedule import pose_schedule


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--cells", type=int, default=6)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--target-loss", type=float, default=0.05)
    parser.add_argument("--split-rounds", type=int, default=1)
    parser.add_argument("--out")
    args = parser.parse_args()
    problem = load_problem("problems/valkyrie.toml")
    start = time.perf_counter()
    result = pose_schedule(problem.plant, problem.design, problem.requirements, None,
                           ("Jj", 0.15, 1.2), cells=args.cells, target_loss=args.target_loss,
                           workers=args.workers, split_rounds=args.split_rounds,
                           progress=lambda line: print(f"  {line}", flush=True))
    seconds = time.perf_counter() - start
    print(f"pose schedule, Valkyrie, Jj 0.15-1.2 kg m^2: {len(result.cells)} cells, "
          f"{result.status}, {seconds:.0f} s wall ({args.workers} workers)")
    for cell in result.cells:
        print(f"  cell {cell.low:.4g}-{cell.high:.4g} kg m^2: {cell.status}, worst sampled "
              f"loss {100 * cell.worst_loss:.2f} %" if cell.worst_loss is not None else
              f"  cell {cell.low:.4g}-{cell.high:.4g} kg m^2: {cell.status}")
    for sample in result.samples:
        print(f"  Jj {sample.value:.4g} kg m^2: optimum {sample.optimum_nm_per_rad:.6g} Nm/rad, "
              f"schedule {sample.schedule_nm_per_rad:.6g} Nm/rad, loss "
              f"{100 * sample.loss:.2f} %")
    print(f"worst-case loss against the pointwise optimum: {100 * result.worst_loss:.2f} % "
          f"({result.loss_sampling})")
    robust = result.robust
    if robust.get("success"):
        k = robust["stiffness_nm_per_rad"]
        print(f"single robust gain set over Jj 0.15-1.2 kg m^2: {k:.6g} Nm/rad at every Jj; "
              f"its loss against the pointwise optimum at 1.2 kg m^2: "
              f"{100 * (1 - k / result.samples[-1].optimum_nm_per_rad):.1f} %")
    if args.out:
        with open(args.out, "w", encoding="utf-8") as stream:
            json.dump(result.to_dict(), stream, indent=1)


if __name__ == "__main__":
    main()
