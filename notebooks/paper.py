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
# below comes from the library the CLI uses; docs/theory.md §10 lists the expected values.

# %%
import itertools
import tempfile
from pathlib import Path

import numpy as np

import synth
from synth.analysis import theory
from synth.analysis.relaxed_phase import nominal_psi_required
from synth.core.model import actuator_admittance, stiffness, stiffness_ratio

table1 = synth.Case.load()  # the bundled Valkyrie problem: Table I's plant, gains, 0.1 ms
headline_case = synth.Case.load(delay="1ms", psi=0.3)  # synth optimize --psi 0.3 --delay 1ms
plant, gains = table1.plant, table1.gains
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
# The exact nominal test (docs/theory.md §6) against the corrected Theorem 3 (docs/theory.md §5).

# %%
t3 = theory.theorem3(plant, gains, psi=0.3)
print(f"nominal joint port needs psi >= {nominal_psi_required(plant, gains):.4f} rad")
print(f"corrected Theorem 3 at wc = {t3.wc:.3f} rad/s needs psi >= {t3.psi_required:.3f} rad")
print(f"eta(0.3) = {theory.efficiency(0.3):.4f} (regenerative-efficiency bound, Prop. 3)")

# %% [markdown]
# ## The verifier on the design model (0.1 ms delay)

# %%
verdict = synth.verify(plant, gains, table1.design, table1.requirements)
for check in verdict.checks:
    print(f"{check.status:5} {'*' if check.required else ' '} {check.name}: {check.measured}")
print("verified:", verdict.verified)

# %% [markdown]
# ## Fig. 3-style Bode plot

# %%
from IPython.display import Image, display

from synth.outputs import plots

figure = Path(tempfile.mkdtemp()) / "bode.png"
data = plots.bode_plot(plant, gains, table1.design, 0.3, str(figure))
display(Image(filename=str(figure)))

# %% [markdown]
# ## The ψ-frontier at 1 ms delay: verified optimum stiffness against ψ

# %%
psi_values = [0.1, 0.2, 0.3, 0.45]
c = headline_case
points = synth.sweep(c.plant, c.design, c.requirements, "psi", psi_values)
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
points = synth.sweep(c.plant, c.design, c.requirements, "joint_margin", [0.0, 0.1, 0.2])
for point in points:
    r = point.result
    zeta = r["stability"]["joint"]["least_damping_ratio"]
    print(f"joint margin {point.value:.2f}: {r['stiffness_ratio']:.3f} x Ks, joint zeta "
          f"{zeta:.3f}, min|1 + L3| {r['joint_loop']['disk']:.3f}, verified {r['verified']}")

# %% [markdown]
# ## Robustness: the headline optimum's parameter margins
# The maximum-stiffness optimum sits on its constraints. How far may each plant parameter
# move, one at a time, before a characteristic loses stability? D-decomposition
# (docs/theory.md §11) gives the exact crossings; `synth verify` prints this table every time,
# with the searched interval on which *every* required check still passes (margins and ψ
# in closed form per grid frequency, then refined) and the check that ends each side.

# %%
from synth.analysis.verdict_margins import of_verdict
from synth.outputs.report import format_parameter_margins

headline = synth.optimize(c.plant, c.design, c.requirements)
margins = of_verdict(headline.verdict)
print(f"headline optimum: {headline.stiffness_ratio:.3f} x Ks")
print(format_parameter_margins(margins))

# %% [markdown]
# The nominal (delay-free) joint polynomial fails within 1 % of Jj, Ks and Jm; the
# design-model joint at 8.8 % less joint inertia. Every required check holds over an even
# narrower range (the last columns): the design-model ψ and the L1 margin fail within a
# few tenths of a per cent of Jj and Jm, and the L1 margin just above 1 ms delay. A required joint-loop margin buys room;
# over a box the robust verifier certifies stability and searches the worst margins:

# %%
d = synth.Case.load(delay="1ms", psi=0.3, joint_margin=0.1, uncertain=["Jj=0.232:0.435"])
damped = synth.optimize(d.plant, d.design, d.requirements)
robust = synth.verify_robust(d.plant, damped.gains, d.design, d.requirements, d.box,
                             margin_steps=2)
print(f"joint-margin 0.1 optimum: {damped.stiffness_ratio:.3f} x Ks over {d.box.describe()}")
print(f"stability over the box: {robust.stability_status}")
for line in robust.failures():
    print("  fails:", line)

# %% [markdown]
# ## Contact: a weight in time (Fig. 4 style)
# `synth simulate` runs the design model (0.1 ms delay) in time: a 20 Nm weight is placed
# on the joint and removed. The joint deflection times the expected stiffness
# `k = K1 Ks / (Ks + K1 + K2)` should lie on the load torque, as in the paper's Fig. 4.

# %%
from synth.outputs.contact_plots import contact_map_plot, simulation_plot
from synth.outputs.simulate import Hardware, Scenario, summarise

weight = Scenario("weight", duration_s=2.0, step_s=1e-4, load_torque_nm=20.0, on_s=0.3,
                  off_s=1.5, ramp_s=0.05)
run = synth.simulate(plant, gains, table1.design, weight)
summary = summarise(run)
figure = Path(tempfile.mkdtemp()) / "weight.png"
simulation_plot(run, stiffness(plant, gains), str(figure))
display(Image(filename=str(figure)))
print(f"rendered stiffness {summary['rendered_stiffness_nm_per_rad']:.1f} Nm/rad = "
      f"{summary['rendered_stiffness_nm_per_rad'] / plant.Ks:.2f} x Ks (expected "
      f"{stiffness_ratio(plant, gains):.4f} x Ks); overshoot {summary['overshoot_percent']:.1f} %, "
      f"settling {summary['settling_time_s']:.3f} s")

# %% [markdown]
# ## Contact maps: which springs and dampers the joint can touch
# D-decomposition in the environment's `(ke, be)` plane (exact boundary, each region's
# root count certified). Table I at 0.1 ms, and the headline optimum of
# `synth optimize --psi 0.3 --delay 1ms`. A viscously damped spring is never
# ψ-restricted-phase near ω = 0, so Proposition 4 says nothing about it: the map does.

# %%
maps = {"Table I, 0.1 ms": (gains, table1.design),
        "optimum psi 0.3, 1 ms": (headline.gains, headline_case.design)}
for label, (design_gains, design) in maps.items():
    result = synth.contact(plant, design_gains, design, [0.0, 1.0])
    figure = Path(tempfile.mkdtemp()) / "contact.png"
    contact_map_plot(result, str(figure))
    display(Image(filename=str(figure)))
    for mass, limit in result.limits.items():
        print(f"{label}: me {mass:g} kg m^2: stiffest lossless spring "
              f"{limit.stiffness_nm_per_rad:.1f} Nm/rad "
              f"({limit.stiffness_nm_per_rad / plant.Ks:.2f} x Ks), "
              f"crossing at {limit.crossing_rad_s:.1f} rad/s, "
              f"{limit.rhp_roots_beyond} RHP roots beyond")

# %% [markdown]
# The maximum-stiffness optimum pays for its stiffness at contact: with no environment
# inertia it stays stable only against lossless springs below about a third of `Ks`,
# crossing at the frequency where docs/theory.md §11 finds its joint-inertia margin (a lossless
# spring `ke` at `ω` acts like removing `ke/ω²` of joint inertia). Damping or inertia in
# the environment restores stability over most of the plane.
#
# ## The paper's Coulomb-friction hypothesis
# The paper attributes a small ≈15 Hz oscillation in Fig. 4 to Coulomb friction. Below:
# the Table I joint holding the weight, with motor Coulomb friction from 0 to 4 Nm; the
# oscillation over the last quarter of the hold, and the describing-function prediction
# (`synth.analysis.friction`: a limit cycle where `jω θm/τf` is real and negative, amplitude
# proportional to the friction level).

# %%
from synth.analysis.friction import coulomb_limit_cycles

(cycle,) = coulomb_limit_cycles(plant, gains, table1.design)
print(f"describing function: {cycle.frequency_hz:.2f} Hz, joint amplitude "
      f"{cycle.joint_amplitude_rad_per_nm:.3g} rad per Nm of friction")
hold = Scenario("weight", duration_s=2.5, step_s=1e-4, load_torque_nm=20.0, on_s=0.2,
                off_s=2.5, ramp_s=0.05)
levels = [0.0, 0.5, 1.0, 2.0, 4.0]
amplitudes = []
for level in levels:
    s = summarise(synth.simulate(plant, gains, table1.design, hold,
                                 Hardware(coulomb_friction_nm=level)))
    amplitudes.append(s["oscillation_amplitude_rad"])
    print(f"Coulomb friction {level:3.1f} Nm: oscillation {s['oscillation_amplitude_rad']:.3g} rad"
          f" ({stiffness(plant, gains) * s['oscillation_amplitude_rad']:.3g} Nm of k th_j) at "
          f"{s['oscillation_frequency_hz']:.2f} Hz, growth {s['growth_per_s']:.2g} 1/s, "
          f"sustained: {s['sustained_oscillation']}")
slope = np.polyfit(levels[1:], amplitudes[1:], 1)
print(f"amplitude per Nm of friction (fit): {slope[0]:.3g} rad/Nm, offset {slope[1]:.2g} rad")

# %% [markdown]
# What the simulation shows: without friction the joint mode (≈25 Hz, ζ ≈ 0.13) decays and
# nothing is left. With Coulomb friction the joint sustains a small oscillation whose
# amplitude grows in proportion to the friction level and whose frequency does not
# depend on it: the signature of a relay in a linear loop, as the describing function
# predicts. That supports the paper's hypothesis in kind: friction alone sustains the
# ringing. The frequency comes out near 18 Hz rather than the paper's ≈15 Hz; the model
# has no other free parameter here (the paper does not give its delay or filter), so the
# difference is left unexplained.

# %% [markdown]
# ## Beyond the paper: the controller as the firmware runs it
# The 1 ms optimum's gains run at a fixed rate with a zero-order hold, a backward-difference
# velocity and one sample of computation delay (no transport delay on top), verified exactly
# in `z` (`synth verify --sample-rate`): Schur–Cohn stability and the unit-circle disk margins.

# %%
for rate in ("1kHz", "2kHz", "4kHz"):  # --sample-rate RATE --delay 0: one sample late only
    firmware = synth.Case.load(sample_rate=rate, delay="0")
    digital = synth.verify_digital(plant, headline.gains, firmware.sampled)
    rate_hz = firmware.sampled.sample_rate_hz
    m = digital.data["margins"]
    print(f"{rate_hz / 1e3:g} kHz: min|1+L1| {m['L1']['disk']:.3f} (PM {m['L1']['phase_deg']:.1f} "
          f"deg), min|1+L2| {m['L2']['disk']:.3f}, digital verdict {digital.status}")

# %% [markdown]
# ## Beyond the paper: robust gains for a box of plants and delays
# Joint inertia changes with payload and pose, spring rates are known to a few per cent
# and delays jitter. `synth optimize --uncertain` constrains the nominal point and the
# box's vertices, then lets the robust verifier's worst points become new scenarios
# until it verifies the whole box (docs/theory.md §11, robust synthesis). A realistic box:
# Jj ±20 %, Ks ±5 %, delay 0.8–1.2 ms.

# %%
from synth.synthesis.robust_optimize import optimize_robust

r = synth.Case.load(delay="1ms", psi=0.3, uncertain=["Jj=±20%", "Ks=±5%", "delay=0.8ms:1.2ms"])
robust = optimize_robust(r.plant, r.design, r.requirements, r.box)
print(f"robust optimum over {r.box.describe()}: {robust.stiffness_ratio:.3f} x Ks, "
      f"robust verdict {robust.robust.status} ({robust.stats.scenarios} scenarios, "
      f"{robust.stats.scenario_rounds} scenario rounds)")
print("gains:", {k: round(float(v), 1) for k, v in robust.gains.as_dict().items()})

# %% [markdown]
# ## The price of robustness
# The robust-verified optimum as the joint-inertia range widens about its nominal value
# (`synth sweep uncertainty --param Jj --from 0 --to 50%`); a wider box never raises it.

# %%
from synth.core.uncertainty import UncertaintyBox
from synth.synthesis.robust_sweep import sweep_uncertainty

nothing_else = UncertaintyBox.empty(c.plant, c.design)  # only Jj uncertain
price = sweep_uncertainty(c.plant, c.design, c.requirements, nothing_else, "Jj",
                          [0.0, 0.25, 0.5])
for point in price:
    r = point.result
    print(f"Jj ±{100 * point.value:.0f} %: {r['stiffness_ratio']:.3f} x Ks, "
          f"robust verified {r['robust']['verified']}")
price_ratios = [p.result["stiffness_ratio"] for p in price]
if not all(b <= a * (1 + 1e-9) for a, b in itertools.pairwise(price_ratios)):
    raise AssertionError(f"widening the box raised the optimum: {price_ratios}")

# %% [markdown]
# ## Beyond the paper: the digital ψ approximation, measured in time
# The approximation checks ψ on the design model with the hold and computation
# as the equivalent delay `T + (d + 1/2) Ts`. The digital verdict requires instead the ψ of
# the sampled-data fundamental, in closed form, and states the approximation's error
# against it. `synth verify --sample-rate 2kHz --cross-check` measures it: `synth
# simulate` runs the verified firmware with the joint angle driven sinusoidally, and the
# port torque's fundamental is projected over whole periods (the aliased components drop
# out). The approximation is optimistic, by 0.022 rad at 1 kHz and 0.0015 rad at 2 kHz.

# %%
from synth.outputs.psi_cross_check import cross_check_psi

for rate in ("1kHz", "2kHz"):
    firmware = synth.Case.load(sample_rate=rate, delay="0")
    check = cross_check_psi(plant, headline.gains, firmware.sampled)
    rate_hz = firmware.sampled.sample_rate_hz
    largest, where = check.largest_difference
    print(f"{rate_hz / 1e3:g} kHz: measured ψ {check.psi_measured:.4f} rad, approximation "
          f"{check.psi_approximation:.4f} (stated error {check.stated_error_rad:+.4f}), largest "
          f"phase difference {largest:.4f} rad at {where:.0f} rad/s, bounded {check.bounded}")
