"""Wall time of `synth robot` on the six-joint example (problems/robot_example.toml): the
whole robot on 2 local workers and on 1 (each joint one task, as `synth robot` runs
them), the time of each joint's task in both runs, and the speed-up.

Run: python benchmarks/bench_robot.py [ROBOT.toml] [--workers 2,1]
(the six joints take about 5 to 10 minutes per run on an idle 2-core machine)
"""

import argparse
import time

from synth.core.robot import load_robot
from synth.synthesis.robot import schedule_joint
from synth.synthesis.sweep import run_tasks


def timed(task) -> dict:
    """One joint's record and the seconds its task took (in the worker)."""
    start = time.perf_counter()
    record = schedule_joint(task)
    return {"record": record, "seconds": time.perf_counter() - start}


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("robot", nargs="?", default="robot_example")
    parser.add_argument("--workers", default="2,1", help="worker counts to time, e.g. 2,1")
    args = parser.parse_args()
    robot = load_robot(args.robot)
    print(f"robot {robot.name}: {len(robot.joints)} joints")
    walls = {}
    for workers in (int(w) for w in args.workers.split(",")):
        start = time.perf_counter()
        results = run_tasks([(joint,) for joint in robot.joints], timed, workers)
        walls[workers] = time.perf_counter() - start
        print(f"{workers} worker(s): {walls[workers]:.1f} s wall")
        for joint, result in zip(robot.joints, results, strict=True):
            summary = result["record"]["summary"]
            loss = summary["worst_loss"]
            print(f"  {joint.name:<12} {result['seconds']:7.1f} s  {summary['status']:<13} "
                  f"cells {summary['cells']}  worst loss "
                  f"{'-' if loss is None else f'{100 * loss:.2f} %'}")
        print(f"  mean {sum(r['seconds'] for r in results) / len(results):.1f} s per joint")
    if 1 in walls and 2 in walls:
        print(f"speed-up with 2 workers: {walls[1] / walls[2]:.2f}x")


if __name__ == "__main__":
    main()
