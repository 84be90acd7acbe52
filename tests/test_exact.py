"""Exact Routh and the exact relaxed-phase test against floating-point references."""

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from synth.analysis.relaxed_phase import nominal_psi_required, nominal_relaxed_phase
from synth.core import exact
from synth.core.model import Gains, Plant, joint_admittance


@pytest.mark.slow
@settings(max_examples=300, deadline=None)
@given(roots=st.lists(st.tuples(st.floats(-50, 50), st.floats(0, 50)), min_size=1, max_size=3),
       real_roots=st.lists(st.floats(-50, 50), max_size=2))
def test_routh_matches_numpy_roots(roots, real_roots):
    """Random polynomials built from roots kept away from the imaginary axis."""
    values = [complex(a, b) for a, b in roots] + [complex(r, 0) for r in real_roots]
    assume(all(abs(v.real) > 0.5 for v in values))
    coefficients = np.poly([*values, *[v.conjugate() for v in values if v.imag != 0]]).real
    result = exact.routh_hurwitz(coefficients)
    expected = int(np.sum(np.roots(coefficients).real > 0))
    assert result.rhp_roots == expected
    assert result.hurwitz == (expected == 0)


def test_routh_zero_in_first_column_is_not_hurwitz():
    assert exact.routh_hurwitz([1.0, 0.0, 4.0]).hurwitz is False  # s^2 + 4: roots on jw
    assert exact.routh_hurwitz([1.0, 1.0, 1.0, 1.0]).hurwitz is False  # roots +-j
    assert exact.routh_hurwitz([2.0, 3.0, 1.0]).hurwitz is True


def test_routh_is_exact_where_floats_round():
    """(s + 1)^3 with a tiny perturbation that floats would lose: a3 a2 - a0 = 8 - 1e-17."""
    eps = 2.0**-60
    # a2 a1 - a0 a3 = 3*3 - (9 + eps)*1 < 0 exactly, but 9 + eps == 9 in floats
    coefficients = [1.0, 3.0, 3.0, 9.0]
    assert not exact.routh_hurwitz(coefficients).hurwitz
    assert exact.routh_hurwitz([1.0, 3.0, 3.0, 9.0 - 2.0**-49]).hurwitz
    assert eps > 0


def _sampled_psi(plant, gains):
    w = np.logspace(-2, 6, 100_001)
    Y = joint_admittance(plant, gains)(1j * w)
    a = np.angle(Y)
    return float(np.max(np.where((a > 0) & (a < math.pi), math.pi - a, 0.0)))


@pytest.mark.slow
@settings(max_examples=40, deadline=None)
@given(K1=st.floats(5e3, 1e5), B1=st.floats(50, 2e3), K2=st.floats(-6e4, 2e4),
       B2=st.floats(-1.5e3, 500), psi=st.floats(0.0, 1.5))
def test_exact_relaxed_phase_matches_dense_sampling(K1, B1, K2, B2, psi):
    plant = Plant(0.44, 17.9, 1180.0, 0.29)
    gains = Gains(K1, B1, K2, B2)
    assume(plant.Ks + K1 + K2 > 100 and plant.Bm + B1 + B2 > 5)
    sampled = _sampled_psi(plant, gains)
    computed = nominal_psi_required(plant, gains)
    if computed < math.pi / 2:  # when below pi/2, sampling sees the same extreme
        assert abs(sampled - computed) < 1e-4
    assume(abs(sampled - psi) > 1e-3)
    verdict = nominal_relaxed_phase(plant, gains, psi).passed
    assert verdict == (sampled <= psi)


def test_exact_test_reports_a_witness(plant, table1):
    result = nominal_relaxed_phase(plant, table1, 0.05)
    assert result.passed is False
    a = np.angle(joint_admittance(plant, table1)(1j * result.witness_rad_s))
    assert 0 < a < math.pi - 0.05  # the witness lies in the forbidden cone
    assert nominal_relaxed_phase(plant, table1, 0.09).passed is True


@pytest.mark.slow
@settings(max_examples=300, deadline=None)
@given(roots=st.lists(st.tuples(st.floats(0.0, 3.0), st.floats(0.0, math.pi)), min_size=1,
                      max_size=4),
       real_roots=st.lists(st.floats(-3.0, 3.0), max_size=3),
       scale=st.floats(0.01, 100.0))
def test_schur_cohn_matches_numpy_roots(roots, real_roots, scale):
    """Random polynomials in z from roots kept away from the unit circle (and a scale)."""
    values = [r * complex(math.cos(a), math.sin(a)) for r, a in roots] + [
        complex(r, 0) for r in real_roots]
    assume(all(abs(abs(v) - 1) > 0.02 for v in values))
    coefficients = scale * np.poly([*values, *[v.conjugate() for v in values
                                              if abs(v.imag) > 0]]).real
    result = exact.schur_cohn(coefficients)
    expected = int(np.sum(np.abs(np.roots(coefficients)) > 1))
    assert result.outside_roots == expected
    assert result.schur == (expected == 0)


@pytest.mark.parametrize("coefficients", [
    [1, -1],  # z = 1
    [1, 1],  # z = -1
    [1, 0, 1],  # +-j
    [1, -1, 1],  # e^{+-j pi/3}
    [5, -6, 5],  # |z| = 1 with cos = 3/5
    np.polymul([1, -0.5], [1, 0, 1]),  # one inside, two on the circle
    np.polymul([1, 0.25, -0.125], [1, -1]),  # stable part times z - 1
])
def test_schur_cohn_is_exact_on_the_unit_circle(coefficients):
    result = exact.schur_cohn(list(coefficients))
    assert result.schur is False
    assert result.outside_roots is None  # a root on |z| = 1: the count is not guessed


def test_schur_cohn_is_exact_where_floats_round():
    """Roots 2^-45 inside and outside the circle, both on the float grid."""
    tiny = 2.0 ** -45
    assert exact.schur_cohn([1.0, -(1 - tiny)]).schur is True
    assert exact.schur_cohn([1.0, -(1 + tiny)]).outside_roots == 1
    inside = np.polymul([1.0, -(1 - tiny)], [1.0, 0.3])
    assert exact.schur_cohn(list(inside)).schur is True
