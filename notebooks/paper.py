# ---
# jupyter:
#   jupytext:
#     formats: ipynb,py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#       format_version: '1.3'
#       jupytext_version: 1.19.8
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # Reproducing Thomas et al., *Phase-Relaxed-Passive FSF Gain Limits for SEAs*, with synth
#
# Table I facts, a Fig. 3-style Bode plot, and the ψ-frontier at 1 ms delay. Every number
# below comes from the library the CLI uses; THEORY.md §10 lists the expected values.

# %%
import itertools
import tempfile
from pathlib import Path

import numpy as np

from synth import theory
from synth.model import DesignModel, actuator_admittance, stiffness, stiffness_ratio
from synth.problem import Requirements, load_problem
from synth.relaxed_phase import nominal_psi_required
from synth.verify import verify

problem = load_problem()
plant, gains = problem.plant, problem.gains
print(plant)
print(gains)

# %% [markdown]
# ## Table I: stiffness beyond the spring, and not passive (Theorem 1)

# %%
print(f"stiffness {stiffness(plant, gains):.2f} Nm/rad = {stiffness_ratio(plant, gains):.4f} x Ks")
print("Theorem 1 (passive):", theory.theorem1_passive(plant, gains))
A = actuator_admittance(plant, gains)
print("actuator-port poles [rad/s]:", np.round(A.poles(), 3))
print("actuator-port zeros [rad/s]:", np.round(A.zeros(), 3))
print("passive band [rad/s]:", theory.passive_band(plant, gains))

# %% [markdown]
# ## How much phase relaxation does Table I need?
# The exact nominal test (THEORY.md §6) against the corrected Theorem 3 (THEORY.md §5).

# %%
t3 = theory.theorem3(plant, gains, psi=0.3)
print(f"nominal joint port needs psi >= {nominal_psi_required(plant, gains):.4f} rad")
print(f"corrected Theorem 3 at wc = {t3.wc:.3f} rad/s needs psi >= {t3.psi_required:.3f} rad")
print(f"eta(0.3) = {theory.efficiency(0.3):.4f} (regenerative-efficiency bound, Prop. 3)")

# %% [markdown]
# ## The verifier on the design model (0.1 ms delay)

# %%
verdict = verify(plant, gains, problem.design, problem.requirements)
for check in verdict.checks:
    print(f"{check.status:5} {'*' if check.required else ' '} {check.name}: {check.measured}")
print("verified:", verdict.verified)

# %% [markdown]
# ## Fig. 3-style Bode plot

# %%
from IPython.display import Image, display

from synth import plots

figure = Path(tempfile.mkdtemp()) / "bode.png"
data = plots.bode_plot(plant, gains, problem.design, 0.3, str(figure))
display(Image(filename=str(figure)))

# %% [markdown]
# ## The ψ-frontier at 1 ms delay: verified optimum stiffness against ψ

# %%
from synth.sweep import sweep

psi_values = [0.1, 0.2, 0.3, 0.45]
points = sweep(plant, DesignModel(1e-3), Requirements(0.3, 30.0, "design"), "psi", psi_values)
for point in points:
    r = point.result
    print(f"psi {point.value:.2f} rad: {r['stiffness_ratio']:.3f} x Ks, verified {r['verified']}")
ratios = [p.result["stiffness_ratio"] for p in points]
if not all(b >= a * (1 - 1e-3) for a, b in itertools.pairwise(ratios)):
    raise AssertionError(f"the ψ frontier is not monotone: {ratios}")
print(f"Table I ratio for comparison: {stiffness_ratio(plant, gains):.3f} (hand-chosen gains)")

# %% [markdown]
# ## Beyond the paper: a damped joint
# The paper saw 15 Hz ringing on hardware. Maximum-stiffness optima leave the joint mode
# lightly damped; a required joint-loop margin `min|1 + L3| >= R` trades stiffness for
# damping (`synth sweep joint-margin`).

# %%
points = sweep(plant, DesignModel(1e-3), Requirements(0.3, 30.0, "design"), "joint_margin",
               [0.0, 0.1, 0.2])
for point in points:
    r = point.result
    zeta = r["stability"]["joint"]["least_damping_ratio"]
    print(f"joint margin {point.value:.2f}: {r['stiffness_ratio']:.3f} x Ks, joint zeta "
          f"{zeta:.3f}, min|1 + L3| {r['joint_loop']['disk']:.3f}, verified {r['verified']}")

# %% [markdown]
# ## Beyond the paper: the controller as the firmware runs it
# The 1 ms optimum's gains run at a fixed rate with a zero-order hold, a backward-difference
# velocity and one sample of computation delay (no transport delay on top), verified exactly
# in `z` (`synth verify --sample-rate`): Schur–Cohn stability and the unit-circle disk margins.

# %%
from synth.digital import sampled_design, verify_digital
from synth.model import Gains

headline = Gains(57901.93161500674, 236.64813205372292, -36653.03538768733,
                 -172.64301900392195)
for rate_hz in (1000, 2000, 4000):
    digital = verify_digital(plant, headline, sampled_design(rate_hz, 1.0))
    m = digital.data["margins"]
    print(f"{rate_hz / 1e3:g} kHz: min|1+L1| {m['L1']['disk']:.3f} (PM {m['L1']['phase_deg']:.1f} "
          f"deg), min|1+L2| {m['L2']['disk']:.3f}, digital verdict {digital.status}")
