"""What the readiness summary adds to `synth optimize --psi 0.3 --delay 1ms`: the price of
its remedies (a plain optimisation with `--joint-margin 0.1`, not polished; the box
remedy's weak-corner estimate, synth.synthesis.readiness_price), beside the optimisation
itself; and the cost of the `synth simulate` command the summary prints for the nonlinear
effects it does not check (run on the 2 kHz digital design of the issue). Prints the
figures (seconds of wall clock, one run each).

Run: python benchmarks/bench_readiness_price.py
"""

import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import synth
from synth.analysis.readiness import readiness_of
from synth.synthesis.readiness_price import price_remedies

DIGITAL_2K = "K1=17402.51124974055,B1=110.5058651910164,K2=-8093.466902907463,B2=-66.0542427843276"


def main() -> None:
    case = synth.Case.load(delay="1ms", psi="0.3rad")
    start = time.perf_counter()
    result = synth.optimize(case.plant, case.design, case.requirements)
    optimise_s = time.perf_counter() - start
    readiness = readiness_of(result.verdict)
    print(f"synth optimize --psi 0.3 --delay 1ms: {optimise_s:.2f} s "
          f"({result.stiffness_ratio:.4f} x Ks), grade {readiness.grade}")
    for remedy in readiness.remedies:
        one = readiness_of(result.verdict)
        one.remedies = [remedy]
        start = time.perf_counter()
        price_remedies(one, case.plant, case.design, case.requirements)
        priced = one.remedies[0]
        shown = "-" if priced.stiffness_ratio is None else f"{priced.stiffness_ratio:.4f} x Ks"
        print(f"  price of {remedy.flags[0]}{' ...' if len(remedy.flags) > 1 else ''}: "
              f"{time.perf_counter() - start:.2f} s -> {shown} ({priced.price_note})")
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "digital.json"
        done = subprocess.run(["synth", "verify", "--psi", "0.3", "--delay", "1ms",
                               "--sample-rate", "2kHz", "--gains", DIGITAL_2K, "--json"],
                              capture_output=True, text=True, check=False)
        path.write_text(done.stdout)
        command = json.loads(done.stdout)["readiness"]["not_checked"]["check_command"]
        command = command.replace("RESULT.json", str(path))
        start = time.perf_counter()
        run = subprocess.run([*command.split(), "--json"], capture_output=True, text=True,
                             check=False)
        elapsed = time.perf_counter() - start
        summary = json.loads(run.stdout)
        print(f"the printed nonlinear check (synth simulate, 2 s at 10 kHz) on the 2 kHz design: "
              f"{elapsed:.2f} s, exit {run.returncode}, oscillation "
              f"{summary['oscillation_frequency_hz']:.2f} Hz, sustained "
              f"{summary['sustained_oscillation']}")
    sys.stdout.flush()


if __name__ == "__main__":
    main()
