"""Robust digital verification and the simulation family (issue 17), side by side with the
continuous robust path on the same box, one run.

Gains: ``synth optimize --psi 0.3 --sample-rate 2kHz --joint-margin 0.1`` (2.249 x Ks,
valkyrie.toml, 0.1 ms transport delay); the digital controller at 2 kHz, one sample of
computation delay, backward-difference velocity estimates. Box: Jj ±10 %, Ks ±5 %,
delay 0-0.2 ms (three parameters).

1. Robust verification, wall and process time: :func:`synth.analysis.robust.verify_robust`
   (continuous design model) and :func:`synth.analysis.robust_digital.verify_robust_digital`
   (the digital loops), each with its certificate, searched worst cases and robust
   stability margin; then the certificates alone (``certify_box`` / ``certify_digital_box``).
2. The 32-member simulation family (``synth simulate --uncertain ... --samples 32``:
   :func:`synth.outputs.simulate_family.simulate_family`), beside one nominal simulation.

Run: python benchmarks/bench_robust_digital.py
"""

import time

from synth.analysis.digital import sampled_design
from synth.analysis.robust import certify_box, verify_robust
from synth.analysis.robust_digital import certify_digital_box, verify_robust_digital
from synth.core.model import DesignModel, Gains, Plant
from synth.core.problem import Requirements
from synth.core.uncertainty import box_from_arguments
from synth.outputs.simulate import Hardware, Scenario, simulate
from synth.outputs.simulate_family import family_summary, simulate_family

PLANT = Plant(0.44, 17.9, 1180.0, 0.29)
DESIGN = DesignModel(1e-4)
GAINS = Gains(45821.95275384042, 220.3361524435552, -26630.321919013128, -166.63312714306997)
BOX = ["Jj=±10%", "Ks=±5%", "delay=0:0.2ms"]


def timed(function):
    wall, cpu = time.perf_counter(), time.process_time()
    result = function()
    return result, time.perf_counter() - wall, time.process_time() - cpu


def main() -> None:
    box = box_from_arguments(BOX, PLANT, DESIGN)
    sampled = sampled_design(2000, 1.0, None, DESIGN)
    requirements = Requirements(0.3, joint_margin=0.1)
    print(f"box {box.describe()}; 2 kHz, 1 sample computation delay, backward velocity")
    print(f"{'path':<52}{'status':<16}{'wall [s]':>10}{'cpu [s]':>10}")
    runs = [
        ("continuous robust verification (full)",
         lambda: verify_robust(PLANT, GAINS, DESIGN, requirements, box)),
        ("digital robust verification (full)",
         lambda: verify_robust_digital(PLANT, GAINS, DESIGN, requirements, box, sampled)),
        ("continuous stability certificate only",
         lambda: certify_box(box, PLANT, GAINS, DESIGN)),
        ("digital stability certificate only",
         lambda: certify_digital_box(box, PLANT, GAINS, DESIGN, sampled)),
    ]
    for label, function in runs:
        result, wall, cpu = timed(function)
        if isinstance(result, list):
            status = ("certified" if all(c.status == "certified" for c in result)
                      else ",".join(sorted({c.status for c in result})))
            cells = sum(c.boxes for c in result)
            label = f"{label} ({cells} cells)"
        else:
            status = result.status
        print(f"{label:<52}{status:<16}{wall:>10.2f}{cpu:>10.2f}")
    scenario = Scenario("weight")
    hardware = Hardware(digital=sampled)
    _, wall, cpu = timed(lambda: simulate(PLANT, GAINS, DESIGN, scenario, hardware))
    print(f"{'one nominal simulation (2 s weight, 2 kHz)':<52}{'-':<16}{wall:>10.2f}{cpu:>10.2f}")
    members, wall, cpu = timed(lambda: simulate_family(PLANT, GAINS, DESIGN, scenario, hardware,
                                                       box, 32))
    summary = family_summary(box, members)
    stiffness = summary["rendered_stiffness_range_nm_per_rad"]
    print(f"{'32-member simulation family':<52}{'-':<16}{wall:>10.2f}{cpu:>10.2f}")
    print(f"family: rendered stiffness {stiffness['low']:.6g} to {stiffness['high']:.6g} Nm/rad, "
          f"worst overshoot {summary['worst_overshoot_percent']['value']:.3g} %, "
          f"{len(summary['growing_oscillation'])} growing oscillation(s)")


if __name__ == "__main__":
    main()
