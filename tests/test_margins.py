"""Margins: L1, L2 against python-control without delay; the joint loop L3 against dense
sampling of its closed form, tails included; the joint-margin requirement end to end."""

import math
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from synth.analysis.margins import JOINT_TAIL_BOUND, joint_loop_margin, loop_margins
from synth.analysis.verify import verify
from synth.core.model import DesignModel, Gains, characteristic_quasipolynomials, margin_loops
from synth.core.problem import Requirements

FILTER_200HZ = 2 * math.pi * 200
# a verified design (1 ms, 200 Hz filter, ψ 0.3) whose joint mode is all but undamped
FRAGILE = Gains(22332.85435257908, 130.31905550082737, -11410.355102608926, -83.67873104682218)


@pytest.mark.slow
@pytest.mark.parametrize("cutoff", [None, FILTER_200HZ])
def test_margins_without_delay_match_python_control(plant, table1, cutoff):
    control = pytest.importorskip("control")
    for loop in margin_loops(plant, table1, DesignModel(0.0, cutoff)).values():
        ours = loop_margins(loop)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            gm, pm, _, wpc, wgc, _ = control.stability_margins(control.tf(loop.C, loop.P))
        assert_allclose(ours.phase_deg, pm, rtol=1e-6)
        assert_allclose(ours.crossover_rad_s, wgc, rtol=1e-6)
        if math.isfinite(gm):
            assert_allclose(ours.gain_db, 20 * math.log10(gm), rtol=1e-6)
            assert_allclose(ours.phase_crossover_rad_s, wpc, rtol=1e-6)
        else:
            assert ours.gain_db == math.inf


def one_plus_joint_loop(plant, gains, design, w):
    quasi = characteristic_quasipolynomials(plant, gains, design)
    s = 1j * w
    return np.abs(quasi["joint"](s) / (plant.Ks * quasi["denominator"](s)))


@pytest.mark.slow
@pytest.mark.parametrize("case", ["table1 0.1 ms", "fragile 1 ms + 200 Hz"])
def test_joint_loop_margin_against_dense_sampling(plant, table1, case):
    gains, design = ((table1, DesignModel(1e-4)) if case.startswith("table1")
                     else (FRAGILE, DesignModel(1e-3, FILTER_200HZ)))
    margin = joint_loop_margin(plant, gains, design)
    w = np.geomspace(1e-4, 1e8, 3_000_000)
    sampled = one_plus_joint_loop(plant, gains, design, w)
    assert margin.disk <= sampled.min() * (1 + 1e-9)  # no sampled point lies lower
    near = margin.disk_at_rad_s * np.linspace(1 - 1e-3, 1 + 1e-3, 1_000_001)
    assert_allclose(margin.disk, one_plus_joint_loop(plant, gains, design, near).min(),
                    rtol=1e-6)  # and the reported minimum is where it is said to be
    outside = (w < margin.w_low) | (w > margin.w_high)
    assert outside.any() and sampled[outside].min() >= JOINT_TAIL_BOUND  # the proven tails


@pytest.mark.slow
@settings(max_examples=40, deadline=None)
@given(K1=st.floats(10.0, 1e5), B1=st.floats(-17.0, 2e3), K2=st.floats(-5e4, 5e4),
       B2=st.floats(-2e3, 2e3), delay_s=st.sampled_from([0.0, 1e-4, 1e-3]),
       cutoff=st.sampled_from([None, FILTER_200HZ]))
def test_joint_loop_tails_hold_for_any_gains(K1, B1, K2, B2, delay_s, cutoff):
    from synth.core.model import Plant

    plant = Plant(Jm=0.44, Bm=17.9, Ks=1180.0, Jj=0.29)
    gains, design = Gains(K1, B1, K2, B2), DesignModel(delay_s, cutoff)
    margin = joint_loop_margin(plant, gains, design)
    w = np.geomspace(1e-3, 1e7, 200_000)
    with np.errstate(divide="ignore", invalid="ignore"):
        sampled = one_plus_joint_loop(plant, gains, design, w)
    outside = (w < margin.w_low) | (w > margin.w_high)
    assert np.all(sampled[outside] >= JOINT_TAIL_BOUND)
    lowest = sampled[np.isfinite(sampled)].min()
    if margin.disk < JOINT_TAIL_BOUND:  # then it is the minimum over all frequencies
        assert margin.disk <= lowest * (1 + 1e-6)
    else:  # the minimum may lie in a tail, where only the bound is claimed
        assert lowest >= JOINT_TAIL_BOUND


def test_joint_margin_is_required_only_when_asked(plant, table1):
    design = DesignModel(1e-4)
    disk = joint_loop_margin(plant, table1, design).disk  # 0.2275 for Table I
    check = "joint loop margin: min |1 + L3|"
    loose = verify(plant, table1, design, Requirements(joint_margin=disk * 0.99))
    tight = verify(plant, table1, design, Requirements(joint_margin=disk * 1.01))
    free = verify(plant, table1, design, Requirements())
    assert loose.verified and not tight.verified and free.verified
    assert [c.name for c in tight.failed()] == [check]
    assert not next(c for c in free.checks if c.name == check).required
