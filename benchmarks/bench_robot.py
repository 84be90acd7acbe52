"""Wall time of `synth robot` on the six-joint example (problems/robot_example.toml):
each joint's schedule timed on one process, then the whole robot on 2 local workers
(each joint one task), and the speed-up.

Run: python benchmarks/bench_robot.py [ROBOT.toml]   (about 10 to 30 minutes on 2 cores)
"""

import sys
import tempfile
import time

from synth.core.robot import load_robot
from synth.synthesis.robot import schedule_joint, schedule_robot


def main() -> None:
    robot = load_robot(sys.argv[1] if len(sys.argv) > 1 else "robot_example")
    print(f"robot {robot.name}: {len(robot.joints)} joints")
    per_joint = {}
    for joint in robot.joints:  # one process, one joint at a time
        start = time.perf_counter()
        record = schedule_joint((joint, None, (None, None)))
        per_joint[joint.name] = time.perf_counter() - start
        summary = record["summary"]
        print(f"  {joint.name:<12} {per_joint[joint.name]:7.1f} s  {summary['status']:<13} "
              f"cells {summary['cells']}  worst loss "
              f"{100 * (summary['worst_loss'] or 0):.2f} %")
    serial = sum(per_joint.values())
    print(f"1 worker: {serial:.1f} s (sum over joints), "
          f"{serial / len(robot.joints):.1f} s per joint")
    with tempfile.TemporaryDirectory() as folder:
        start = time.perf_counter()
        records = schedule_robot(robot, folder, workers=2)
        parallel = time.perf_counter() - start
    verified = sum(r["summary"]["verified"] for r in records)
    print(f"2 workers: {parallel:.1f} s wall, {verified}/{len(records)} joints verified")
    print(f"speed-up with 2 workers: {serial / parallel:.2f}x")


if __name__ == "__main__":
    main()
