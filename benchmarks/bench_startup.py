"""Start-up of ``synth verify`` and ``synth optimize``: the CLI must stay light (heavy
packages load inside the command that needs them).

For each command, the time until argument parsing is done (``--help``, which exits before
any work) as the median wall-clock time of fresh interpreters, and from
``python -X importtime`` the import time of ``synth.cli`` and how many modules it loads.
With ``--baseline DIR`` (a checkout or an unpacked ``git archive`` of another revision)
the same figures for that tree, side by side.

Run: python benchmarks/bench_startup.py [--baseline DIR] [--runs 15]
"""

from __future__ import annotations

import argparse
import os
import re
import statistics
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent.parent


def _env(tree: Path) -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(tree)
    return env


def help_seconds(tree: Path, command: str, runs: int) -> float:
    code = ("import sys\nfrom synth.cli import main\n"
            f"try:\n    main([{command!r}, '--help'])\nexcept SystemExit:\n    pass\n")
    times = []
    for _ in range(runs):
        start = time.perf_counter()
        subprocess.run([sys.executable, "-c", code], env=_env(tree), cwd=tree, check=True,
                       stdout=subprocess.DEVNULL)
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def loaded_modules(tree: Path, command: str) -> set[str]:
    """The modules loaded once ``synth <command> --help`` has parsed its arguments."""
    code = ("import sys\nfrom synth.cli import main\n"
            f"try:\n    main([{command!r}, '--help'])\nexcept SystemExit:\n    pass\n"
            "sys.stderr.write(' '.join(sorted(sys.modules)))\n")
    done = subprocess.run([sys.executable, "-c", code], env=_env(tree), cwd=tree, check=True,
                          capture_output=True, text=True)
    return set(done.stderr.split())


def import_profile(tree: Path) -> tuple[float, int, bool]:
    """(import time of synth.cli [ms], modules imported, numpy among them)."""
    done = subprocess.run([sys.executable, "-X", "importtime", "-c", "import synth.cli"],
                          env=_env(tree), cwd=tree, check=True, capture_output=True,
                          text=True)
    rows = [re.match(r"import time:\s+(\d+) \|\s+(\d+) \|(\s*)(\S+)", line)
            for line in done.stderr.splitlines()]
    rows = [r for r in rows if r]
    total = next(int(r.group(2)) for r in rows if r.group(4) == "synth.cli")
    return total / 1e3, len(rows), any(r.group(4) == "numpy" for r in rows)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline", type=Path, help="another tree to compare with")
    parser.add_argument("--runs", type=int, default=15)
    args = parser.parse_args()
    trees = [("this tree", HERE)] + ([("baseline", args.baseline.resolve())]
                                     if args.baseline else [])
    print(f"{'tree':10} {'verify --help':>14} {'optimize --help':>16} "
          f"{'import synth.cli':>17} {'modules':>8} numpy")
    for label, tree in trees:
        verify_s = help_seconds(tree, "verify", args.runs)
        optimize_s = help_seconds(tree, "optimize", args.runs)
        ms, count, numpy = import_profile(tree)
        print(f"{label:10} {verify_s * 1e3:11.1f} ms {optimize_s * 1e3:13.1f} ms "
              f"{ms:14.1f} ms {count:8d} {'yes' if numpy else 'no'}")
    if args.baseline:  # wall times are noisy on a shared machine: which modules load is not
        for command in ("verify", "optimize"):
            mine, theirs = (loaded_modules(tree, command) for _, tree in trees)
            print(f"synth {command} --help: {len(mine)} modules here, {len(theirs)} in the "
                  f"baseline; only here: {' '.join(sorted(mine - theirs)) or '-'}; only "
                  f"there: {' '.join(sorted(theirs - mine)) or '-'}")


if __name__ == "__main__":
    main()
