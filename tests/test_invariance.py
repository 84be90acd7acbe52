"""Metamorphic tests: two exact symmetries of the SEA model (issue 11).

Torque scaling by ``c``: Jm, Bm, Ks, Jj and all four gains times ``c`` multiply every
polynomial and quasi-polynomial by ``c`` (or ``c^2``): roots, ratios, margins, ψ and
verdicts are unchanged, the stiffness scales by ``c``.

Time scaling by ``c`` (``t' = c t``): with ``s' = s / c`` we need ``p'(s') ∝ p(c s')``.
``N(c s) = Jm c^2 s^2 + B c s + K``, divided by ``c^2``: ``Jm s^2 + (B/c) s + K/c^2``. So
the inertias Jm, Jj are unchanged, every damping (Bm, B1, B2) is divided by ``c``, every
stiffness (Ks, K1, K2) by ``c^2``; the joint ``Ks D + Jj s^2 N`` becomes ``J(c s)/c^4``;
``exp(-s' T') = exp(-s T)`` needs ``T' = c T``; ``F(s') = F(c s')`` needs ``wf' = wf / c``.
Every root ``s`` maps to ``s / c``, frequencies to ``w / c``, the delay margin to
``c`` times; stiffness ratio, margins, ψ and verdicts are unchanged, the stiffness is
divided by ``c^2``.

Both are checked on the exact parts of the verifier (many cheap cases) and on the
whole verifier with delay and filter (fewer cases), and on the optimiser's optimum.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from synth.analysis import theory
from synth.analysis.relaxed_phase import nominal_relaxed_phase
from synth.analysis.verify import verify
from synth.core import exact
from synth.core.model import DesignModel, Gains, Plant, joint_characteristic, stiffness_ratio
from synth.core.problem import Requirements
from synth.synthesis.optimize import pole_placement_gains

TABLE_I = Plant(0.44, 17.9, 1180.0, 0.29)
def cases(examples: int):
    return settings(max_examples=examples, deadline=None, derandomize=True, database=None,
                    suppress_health_check=list(HealthCheck))


def torque_scaled(plant: Plant, gains: Gains, design: DesignModel, c: float):
    return (Plant(plant.Jm * c, plant.Bm * c, plant.Ks * c, plant.Jj * c),
            Gains(gains.K1 * c, gains.B1 * c, gains.K2 * c, gains.B2 * c), design)


def time_scaled(plant: Plant, gains: Gains, design: DesignModel, c: float):
    wf = design.filter_cutoff_rad_s
    return (Plant(plant.Jm, plant.Bm / c, plant.Ks / c**2, plant.Jj),
            Gains(gains.K1 / c**2, gains.B1 / c, gains.K2 / c**2, gains.B2 / c),
            DesignModel(design.delay_s * c, None if wf is None else wf / c))


@st.composite
def designs(draw, delay: bool):
    """A plant near Table I's, scaled; gains placed at a random motor bandwidth and
    stiffness ratio, then perturbed (so that some pass and some fail)."""
    plant = Plant(*(v * draw(st.floats(0.5, 2.0)) for v in (0.44, 17.9, 1180.0, 0.29)))
    T = draw(st.sampled_from([0.0, 1e-4, 5e-4, 1e-3])) if delay else 0.0
    wf = draw(st.one_of(st.none(), st.floats(300.0, 3000.0))) if delay else None
    base = pole_placement_gains(plant, draw(st.floats(40.0, 400.0)), draw(st.floats(0.5, 4)),
                                draw(st.floats(0.2, 1.0)))
    noise = [draw(st.floats(-0.3, 0.3)) for _ in range(4)]
    gains = Gains(*(v * (1 + n) for v, n in zip(base.as_dict().values(), noise, strict=True)))
    return plant, gains, DesignModel(T, wf)


scales = st.one_of(st.integers(-8, 8).map(lambda k: 2.0**k), st.floats(-2.0, 2.0).map(
    lambda e: 10.0**e))
psis = st.floats(0.0, 0.6)


def exact_summary(plant: Plant, gains: Gains, psi: float) -> dict:
    """The verifier's exact nominal parts: Routh, the ψ test, Theorems 1 and 3."""
    phase = nominal_relaxed_phase(plant, gains, psi)
    t3 = theory.theorem3(plant, gains, psi)
    return {"hurwitz": exact.routh_hurwitz(joint_characteristic(plant, gains)).rhp_roots,
            "psi_passed": phase.passed, "psi_required": phase.psi_required,
            "theorem1": theory.theorem1_passive(plant, gains), "theorem3": t3.passed,
            "theorem3_psi": t3.psi_required, "ratio": stiffness_ratio(plant, gains),
            "wc": t3.wc}


def _same_exact(a: dict, b: dict, psi: float, c_freq: float) -> None:
    assert a["hurwitz"] == b["hurwitz"] and a["theorem1"] == b["theorem1"]
    assert_allclose(b["ratio"], a["ratio"], rtol=1e-12)
    assert_allclose(b["psi_required"], a["psi_required"], rtol=1e-7, atol=1e-12)
    assert_allclose(b["theorem3_psi"], a["theorem3_psi"], rtol=1e-7, atol=1e-12)
    assert_allclose(b["wc"], a["wc"] / c_freq, rtol=1e-9)
    if abs(a["psi_required"] - psi) > 1e-6:  # not on the boundary itself
        assert a["psi_passed"] == b["psi_passed"]
    if abs(a["theorem3_psi"] - psi) > 1e-6:
        assert a["theorem3"] == b["theorem3"]


@pytest.mark.slow
@cases(220)
@given(case=designs(delay=False), c=scales, psi=psis)
def test_torque_scaling_exact_parts(case, c, psi):
    plant, gains, design = case
    _same_exact(exact_summary(plant, gains, psi),
                exact_summary(*torque_scaled(plant, gains, design, c)[:2], psi), psi, 1.0)


@pytest.mark.slow
@cases(220)
@given(case=designs(delay=False), c=scales, psi=psis)
def test_time_scaling_exact_parts(case, c, psi):
    plant, gains, design = case
    _same_exact(exact_summary(plant, gains, psi),
                exact_summary(*time_scaled(plant, gains, design, c)[:2], psi), psi, c)


def _statuses(verdict) -> dict[str, str]:
    return {check.name: check.status for check in verdict.checks}


def _compare_verdicts(a, b, c_freq: float) -> None:
    """Everything the verifier reports, mapped by the symmetry (frequencies / c_freq)."""
    assert _statuses(a) == _statuses(b)
    assert a.status == b.status
    for loop in ("L1", "L2"):
        ma, mb = a.data["margins"][loop], b.data["margins"][loop]
        assert_allclose(mb["disk"], ma["disk"], rtol=1e-6, atol=1e-9)
        assert_allclose(mb["phase_deg"], ma["phase_deg"], rtol=1e-6, atol=1e-6)
        assert_allclose(mb["crossover_rad_s"], ma["crossover_rad_s"] / c_freq, rtol=1e-6)
        assert_allclose(mb["delay_margin_s"], ma["delay_margin_s"] * c_freq, rtol=1e-6)
    for name in ("denominator", "numerator", "joint"):
        sa, sb = a.data["stability"][name], b.data["stability"][name]
        assert sa["rhp_roots"] == sb["rhp_roots"]
        assert_allclose(sb["rightmost_real"], sa["rightmost_real"] / c_freq, rtol=1e-6,
                        atol=1e-9 / c_freq)
    assert_allclose(b.data["design"]["psi_required"], a.data["design"]["psi_required"],
                    rtol=1e-6, atol=1e-9)
    assert_allclose(b.data["joint_loop"]["disk"], a.data["joint_loop"]["disk"], rtol=1e-6)


@pytest.mark.slow
@cases(12)
@given(case=designs(delay=True), k=st.integers(-6, 6), psi=psis)
def test_whole_verifier_is_invariant(case, k, psi):
    """Powers of two scale floats exactly, so every check must come out the same."""
    plant, gains, design = case
    requirements = Requirements(psi, 30.0, "design", 0.05)
    c = 2.0**k
    base = verify(plant, gains, design, requirements)
    _compare_verdicts(base, verify(*torque_scaled(plant, gains, design, c), requirements), 1.0)
    _compare_verdicts(base, verify(*time_scaled(plant, gains, design, c), requirements), c)


@pytest.mark.slow
def test_optimum_scales():
    """The optimiser's optimum maps by both symmetries (c not a power of two)."""
    from synth.synthesis.optimize import optimize

    design = DesignModel(1e-3, 2 * math.pi * 200)
    requirements = Requirements(0.3, 30.0, "design")
    base = optimize(TABLE_I, design, requirements)
    assert base.success
    for scale, c in ((torque_scaled, 3.0), (time_scaled, 0.37)):
        plant, _, scaled_design = scale(TABLE_I, base.gains, design, c)
        result = optimize(plant, scaled_design, requirements)
        assert result.success
        assert_allclose(result.stiffness_ratio, base.stiffness_ratio, rtol=1e-5)
        expected = scale(TABLE_I, base.gains, design, c)[1]
        assert_allclose(list(result.gains.as_dict().values()),
                        list(expected.as_dict().values()), rtol=1e-3)


def test_symmetries_map_roots_exactly():
    """The derivation above, checked on the polynomials themselves."""
    gains = Gains(69480.0, 1387.0, -41690.0, -1183.0)
    c = 0.25
    roots = np.roots(joint_characteristic(TABLE_I, gains))
    plant, scaled, _ = time_scaled(TABLE_I, gains, DesignModel(), c)
    assert_allclose(np.sort_complex(np.roots(joint_characteristic(plant, scaled))),
                    np.sort_complex(roots / c), rtol=1e-10)
    plant, scaled, _ = torque_scaled(TABLE_I, gains, DesignModel(), 7.0)
    assert_allclose(np.sort_complex(np.roots(joint_characteristic(plant, scaled))),
                    np.sort_complex(roots), rtol=1e-10)
