"""The price of a box for a digital controller (issue 17 item 4): wall time of a short
``synth sweep sample-rate --uncertain …`` and ``synth sweep uncertainty … --sample-rate …``
(one process, warm starts along one chain) and the stiffness each point buys.

Valkyrie (paper Table I, 0.1 ms transport delay), ψ 0.3 rad, one sample of computation
delay, backward-difference velocity; the box ``Jj ±BOX %`` (default 5 %).

Run: python benchmarks/bench_robust_digital_sweep.py [--box 5] [--rates 1000,2000,4000]
     [--widths 0,2,5] [--rate 2000]
"""

import argparse
import time
from dataclasses import replace

from synth.core.problem import load_problem
from synth.core.sampling import sampled_design
from synth.core.uncertainty import UncertaintyBox, box_from_arguments, nominal_values
from synth.synthesis.robust_sweep import sweep_sample_rate_box, sweep_uncertainty


def report(title: str, points, unit: str, scale: float, seconds: float) -> None:
    print(title)
    for point in points:
        data = point.result
        ratio = f"{data['stiffness_ratio']:.4f}" if data.get("success") else "not verified"
        both = (f"continuous {'yes' if (data.get('robust') or {}).get('verified') else 'no'}, "
                f"digital {'yes' if (data.get('robust_digital') or {}).get('verified') else 'no'}")
        print(f"  {point.value * scale:8.4g} {unit:<3}  k/Ks {ratio:>12}  ({both})")
    print(f"  wall time {seconds:.1f} s for {len(points)} points")


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--box", type=float, default=5.0, help="Jj half-width [%%]")
    parser.add_argument("--rates", default="1000,2000,4000", help="sample rates [Hz]")
    parser.add_argument("--widths", default="", help="Jj half-widths [%%] (empty: skip)")
    parser.add_argument("--rate", type=float, default=2000.0, help="rate of the width sweep")
    args = parser.parse_args()
    problem = load_problem()
    plant, design = problem.plant, problem.design
    requirements = replace(problem.requirements, psi_rad=0.3)
    sampled = sampled_design(1000.0, 1.0, None, design)
    box = box_from_arguments([f"Jj=±{args.box:g}%"], plant, design)
    rates = [float(r) for r in args.rates.split(",")]
    start = time.perf_counter()
    points = sweep_sample_rate_box(plant, design, requirements, box, rates, sampled)
    report(f"sweep sample-rate over {box.describe()}", points, "Hz", 1.0,
           time.perf_counter() - start)
    if args.widths:
        widths = [float(w) / 100 for w in args.widths.split(",")]
        base = UncertaintyBox({}, nominal_values(plant, design))
        start = time.perf_counter()
        points = sweep_uncertainty(plant, design, requirements, base, "Jj", widths,
                                   sampled=sampled_design(args.rate, 1.0, None, design))
        report(f"sweep uncertainty Jj at {args.rate:g} Hz", points, "%", 100.0,
               time.perf_counter() - start)


if __name__ == "__main__":
    main()
