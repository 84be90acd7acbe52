"""Robust digital optimisation (issue 17, item 2) side by side with the continuous robust
optimisation on the same 3-parameter box, one run each.

Problem: valkyrie.toml (paper Table I, 0.1 ms transport delay), ψ = 0.3 rad, PM 30 deg.
Box: Jj 0.15-0.6 kg m^2, Ks ±10 %, delay 0-0.2 ms (the acceptance box of issue 17).

1. ``synth optimize --psi 0.3 --uncertain ...``: :func:`synth.synthesis.robust_optimize.
   optimize_robust` on the continuous design model.
2. ``synth optimize --psi 0.3 --sample-rate 2kHz --uncertain ... --workers 1``: the same
   with the digital controller at 2 kHz, one sample of computation delay,
   backward-difference velocity (robust digital synthesis, both box verdicts required), the
   box certificate's cells in this process.
3. The same with ``--workers 2`` (the CLI's default on this 2-core machine): the
   certificate's cells in two processes (the same certificate: its cells and arcs are
   printed for both).

Prints status, stiffness ratio, the robust digital certificate's cells, scenarios and
rounds, wall and process time, and the load average before and after each run. The target
for (2) and (3) is under 60 s; the figure depends on the machine's load (process time is
the less load-dependent one; with workers it counts this process only). The scenario
round defers the digital box certificate to the polish, which screens its steps (the
scenarios' verdicts, the plain digital verdict at the box verdict's searched worst
points) and certifies the box only on the step it keeps: one box certificate in all when
that step verifies.

Run: python benchmarks/bench_robust_digital_optimize.py
"""

import os
import time

from synth.analysis.digital import sampled_design
from synth.core.problem import Requirements, load_problem
from synth.core.uncertainty import box_from_arguments
from synth.synthesis.robust_optimize import optimize_robust

BOX = ["Jj=0.15:0.6", "Ks=±10%", "delay=0:0.2ms"]


def timed(function):
    wall, cpu = time.perf_counter(), time.process_time()
    result = function()
    return result, time.perf_counter() - wall, time.process_time() - cpu


def main() -> None:
    problem = load_problem()
    plant, design = problem.plant, problem.design
    box = box_from_arguments(BOX, plant, design)
    requirements = Requirements(0.3, 30.0, "design")
    sampled = sampled_design(2000, 1.0, None, design)
    print(f"box {box.describe()}; psi 0.3 rad, PM 30 deg")
    print(f"{'path':<40}{'status':<14}{'x Ks':>8}{'scen.':>6}{'rounds':>7}"
          f"{'wall [s]':>10}{'cpu [s]':>10}  load")
    for label, kwargs in (("continuous robust optimisation", {}),
                          ("robust digital (2 kHz), 1 worker", {"sampled": sampled}),
                          ("robust digital (2 kHz), 2 workers", {"sampled": sampled,
                                                                 "workers": 2})):
        before = os.getloadavg()[0]
        result, wall, cpu = timed(lambda kwargs=kwargs: optimize_robust(
            plant, design, requirements, box, **kwargs))
        ratio = f"{result.stiffness_ratio:.4f}" if result.success else "-"
        status = "verified" if result.success else "not verified"
        print(f"{label:<40}{status:<14}{ratio:>8}{result.stats.scenarios:>6}"
              f"{result.stats.scenario_rounds:>7}{wall:>10.1f}{cpu:>10.1f}"
              f"  {before:.1f}-{os.getloadavg()[0]:.1f}")
        if result.success:
            stiffness = result.stiffness_ratio * plant.Ks
            cells = (", robust digital certificate "
                     + ", ".join(f"{c.name} {c.boxes} cells/{c.grid_points} arcs"
                                 for c in result.robust_digital.stability)
                     if result.robust_digital is not None else "")
            print(f"  {stiffness:.1f} Nm/rad, polish {result.stats.polish_steps} steps"
                  f"{cells}")
        if not result.success:
            print(f"  {result.diagnosis[:200]}")


if __name__ == "__main__":
    main()
