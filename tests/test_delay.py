"""Delay stability: argument principle and rightmost roots (docs/theory.md §8, §10)."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from synth.analysis.delay import nyquist_rhp_count, rightmost_roots
from synth.core.model import DesignModel, QuasiPolynomial, characteristic_quasipolynomials


@pytest.mark.parametrize(("gain", "rhp", "rightmost"), [
    (1.0, 0, -0.037251 + 0.819938j),
    (3.0, 2, 0.343635 + 1.151956j),
])
def test_closed_form_cases(gain, rhp, rightmost):
    """s^2 + s + k exp(-s): both methods, and the root itself."""
    quasi = QuasiPolynomial(np.array([1.0, 1.0, 0.0]), np.array([gain]), 1.0)
    assert nyquist_rhp_count(quasi).rhp_roots == rhp
    roots = rightmost_roots(quasi)
    assert roots.rhp_roots == rhp
    top = roots.roots[np.argmax(roots.roots.imag * (roots.roots.real == roots.rightmost_real))]
    assert_allclose(roots.rightmost_real, rightmost.real, atol=1e-6)
    assert_allclose(abs(top.imag), rightmost.imag, atol=1e-6)
    assert abs(quasi(top)) < 1e-9


def test_table1_stable_at_0_1ms(plant, table1):
    for name, quasi in characteristic_quasipolynomials(plant, table1, DesignModel(1e-4)).items():
        assert nyquist_rhp_count(quasi).rhp_roots == 0, name
        assert rightmost_roots(quasi).rhp_roots == 0, name


def test_table1_denominator_unstable_at_0_5ms(plant, table1):
    quasi = characteristic_quasipolynomials(plant, table1, DesignModel(5e-4))
    assert nyquist_rhp_count(quasi["denominator"]).rhp_roots == 2
    roots = rightmost_roots(quasi["denominator"])
    assert roots.rhp_roots == 2
    assert_allclose(roots.rightmost_real, 7.61, atol=0.01)
    for name in ("numerator", "joint"):
        assert nyquist_rhp_count(quasi[name]).rhp_roots == 0
        assert rightmost_roots(quasi[name]).rhp_roots == 0


def test_no_delay_matches_polynomial_roots(plant, table1):
    for quasi in characteristic_quasipolynomials(plant, table1, DesignModel()).values():
        expected = int(np.sum(np.roots(quasi.nominal()).real > 0))
        assert nyquist_rhp_count(quasi).rhp_roots == expected


@pytest.mark.slow
def test_filter_quasi_polynomials_reduce_to_nominal(plant, table1):
    """With F = wf/(s+wf), wf -> large, the roots approach the unfiltered ones."""
    plain = characteristic_quasipolynomials(plant, table1, DesignModel(1e-4))
    filtered = characteristic_quasipolynomials(plant, table1, DesignModel(1e-4, 1e7))
    for name in plain:
        assert_allclose(rightmost_roots(filtered[name]).rightmost_real,
                        rightmost_roots(plain[name]).rightmost_real, rtol=1e-3)


def test_high_frequency_delay_winding_is_counted():
    """A lightly damped high-frequency pair destabilised only by the delay's phase:
    s^2 + 0.02 s + 1e4 + 0.05 s exp(-s T) crosses at w = 100 where the delay must add
    between pi/2 and 3pi/2 of lag."""
    for T, expected in ((0.0, 0), (np.pi / 100, 2)):
        quasi = QuasiPolynomial(np.array([1.0, 0.02, 1e4]), np.array([0.05, 0.0]), T)
        assert nyquist_rhp_count(quasi).rhp_roots == expected
        assert rightmost_roots(quasi).rhp_roots == expected


def test_root_on_the_axis_is_inconclusive_not_a_guess():
    """s^2 + 4 + 0 exp(-s): roots at +-2j. No certified grid step can pass over them."""
    quasi = QuasiPolynomial(np.array([1.0, 0.0, 4.0]), np.array([0.0]), 0.1)
    count = nyquist_rhp_count(quasi, max_points=20_000)
    assert count.rhp_roots is None and "imaginary axis" in count.reason


@pytest.mark.slow
def test_nyquist_count_ends_on_a_root_on_the_axis():
    """At the delay where the headline optimum's design denominator has a root on the
    imaginary axis (its D-decomposition crossing, 2.1350406873662815 ms), the certified
    steps shrink to float resolution: the count must end "inconclusive" on its own (it
    once refined forever), well inside a 30 s deadline that would otherwise end it."""
    from synth.analysis.parameter_margins import delay_crossings
    from synth.core import budget
    from synth.core.model import Gains, Plant

    plant = Plant(0.44, 17.9, 1180.0, 0.29)
    gains = Gains(57901.93161500674, 236.64813205372292, -36653.03538768733,
                  -172.64301900392195)
    quasi = characteristic_quasipolynomials(plant, gains, DesignModel(1e-3))["denominator"]
    delay = min(T for T, _ in delay_crossings(quasi) if T > 1e-3)  # the exact crossing
    assert delay == pytest.approx(2.1350406873662815e-3, rel=1e-9)
    on_axis = characteristic_quasipolynomials(plant, gains, DesignModel(delay))["denominator"]
    with budget.time_limit(30.0):
        count = nyquist_rhp_count(on_axis)
    assert count.rhp_roots is None and "imaginary axis" in count.reason
