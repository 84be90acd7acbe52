"""Table I facts of docs/theory.md §10 and the theorems against brute force."""

import math

import numpy as np
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from synth.analysis import theory
from synth.analysis.relaxed_phase import nominal_psi_required
from synth.core.model import (
    Gains,
    Plant,
    actuator_admittance,
    denominator,
    joint_admittance,
    joint_characteristic,
    numerator,
    stiffness,
    stiffness_ratio,
)

RTOL = 1e-4


def test_table1_stiffness(plant, table1):
    assert_allclose(stiffness_ratio(plant, table1), 2.3983, rtol=RTOL)
    assert_allclose(stiffness(plant, table1), 2830.04, rtol=RTOL)


def test_table1_fails_theorem1_and_theorem2(plant, table1):
    assert not theory.theorem1_passive(plant, table1)
    assert not theory.theorem2_necessary(plant, table1)


def test_table1_poles_zeros_and_band(plant, table1):
    A = actuator_admittance(plant, table1)
    assert_allclose(sorted(A.poles().real), [-3142.71, -50.246], rtol=RTOL)
    zeros = A.zeros()
    assert_allclose(zeros.real, [-252.159, -252.159], rtol=RTOL)
    assert_allclose(sorted(zeros.imag), [-47.505, 47.505], rtol=RTOL)
    band = theory.passive_band(plant, table1)
    assert len(band) == 1
    assert band[0][0] == 0.0
    assert_allclose(band[0][1], 220.389, rtol=1e-6)


def test_table1_joint_roots(plant, table1):
    poles = np.sort_complex(joint_admittance(plant, table1).poles())
    expected = np.sort_complex(np.array([-400.79, -62.04, -20.75 + 159.41j, -20.75 - 159.41j]))
    assert_allclose(poles, expected, rtol=RTOL)


def test_table1_psi_needed(plant, table1):
    assert_allclose(nominal_psi_required(plant, table1), 0.0887, atol=5e-5)
    t3 = theory.theorem3(plant, table1, psi=0.3)
    assert_allclose(t3.wc, 220.389, rtol=1e-6)
    assert_allclose(t3.psi_required, 0.559, atol=5e-4)
    assert not t3.passed
    assert theory.theorem3(plant, table1, psi=0.56).passed
    assert not theory.theorem3(plant, table1, psi=0.558).passed


def test_theorem3_printed_division_gives_the_wrong_answer(plant, table1):
    """Erratum (a): the printed bound B2 >= -(Bm+B1)(Ks+K2)/(Jm wc^2 - K1) fails for
    Table I at wc = 200 although g(wc) >= 0 (the true condition) holds."""
    wc = 200.0
    printed = table1.B2 >= -(plant.Bm + table1.B1) * (plant.Ks + table1.K2) / (
        plant.Jm * wc**2 - table1.K1)
    assert not printed
    assert theory.phase_polynomial_g(plant, table1, wc) >= 0
    assert theory.theorem3(plant, table1, psi=0.6, wc=wc).conditions["g(wc) >= 0"]


def test_efficiency():
    assert_allclose(theory.efficiency(0.3), 0.34598, atol=1e-5)
    assert_allclose(theory.efficiency(math.atan(2 / math.pi)), 0.0, atol=1e-12)
    for psi in (0.0, 0.1, 0.3, 0.5669, 1.0, 1.5):
        assert_allclose(theory.psi_from_efficiency(theory.efficiency(psi)), psi, atol=1e-10)


def test_feedforward_and_friction(plant, table1):
    a, b = theory.feedforward_polynomials(plant, table1)
    assert_allclose(a * plant.Ks, joint_characteristic(plant, table1))
    assert_allclose(b * plant.Ks, numerator(plant, table1))
    # eq. (7) coefficients written out
    expected = [plant.Jm * plant.Jj / plant.Ks,
                (plant.Bm + table1.B1 + table1.B2) * plant.Jj / plant.Ks,
                (plant.Ks + table1.K1 + table1.K2) * plant.Jj / plant.Ks + plant.Jm,
                plant.Bm + table1.B1, table1.K1]
    assert_allclose(a, expected)
    sensitivity = theory.friction_sensitivity(plant, table1)
    dc = -plant.Ks / (plant.Ks + table1.K1 + table1.K2)
    assert_allclose(sensitivity(0), dc)
    assert abs(dc) < 1  # K1 + K2 > 0: friction attenuated (Remark 1)


# ---------------------------------------------------------------- Theorem 1 "iff"

FREQUENCIES = np.logspace(-3, 7, 4000)


def _brute_force_passive(plant: Plant, gains: Gains) -> bool:
    """Passive iff stable, minimum phase and phase in [-pi, 0] on a dense grid."""
    N, D = numerator(plant, gains), denominator(plant, gains)
    if np.any(np.roots(N).real >= 0) or np.any(np.roots(D).real >= 0):
        return False
    s = 1j * FREQUENCIES
    phase = np.angle(np.polyval(N, s) / np.polyval(D, s))
    return bool(np.all(phase <= 0) and np.all(phase >= -np.pi))


@settings(max_examples=300, deadline=None)
@given(K1=st.floats(1.0, 1e5), B1=st.floats(-17.0, 2e3), K2=st.floats(-5e4, 5e4),
       B2=st.floats(-2e3, 2e3))
def test_theorem1_iff_against_brute_force(K1, B1, K2, B2):
    plant = Plant(0.44, 17.9, 1180.0, 0.29)
    gains = Gains(K1, B1, K2, B2)
    # stay away from the boundary, where a finite grid cannot decide
    g0 = float(theory.phase_polynomial_g(plant, gains, 0.0))
    assume(abs(B2) > 1e-2 and abs(g0) > 1e-3 * (plant.Bm + B1) * (plant.Ks + abs(K2)))
    assume(plant.Ks + K1 + K2 > 1.0 and plant.Bm + B1 + B2 > 0.1)
    if B2 < 0:  # the violation starts at sqrt(g0 / (-B2 Jm)); keep it on the grid
        assume(g0 < 0 or math.sqrt(g0 / (-B2 * plant.Jm)) < 1e6)
    assert theory.theorem1_passive(plant, gains) == _brute_force_passive(plant, gains)
