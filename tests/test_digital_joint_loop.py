"""The digital joint loop L3 (``1 + L3 = chi_J / (c z^2 chi_D)``, issue 9): its disk margin
exact on the unit circle, checked against a dense circle, python-control's discrete
``stability_margins``, the continuous joint-loop margin as fs -> infinity, and the NLP's
rows; ``synth optimize --sample-rate 2kHz --joint-margin 0.1`` verified digitally."""

import json
import math
import warnings

import numpy as np
import pytest
from conftest import HEADLINE
from numpy.testing import assert_allclose

from synth.analysis.digital import (
    digital_joint_loop,
    discrete_loops,
    discrete_margins,
    joint_loop_scale,
    sampled_design,
    verify_digital,
)
from synth.analysis.margins import joint_loop_margin
from synth.cli import main
from synth.core import exact
from synth.core.model import DesignModel, Gains, Plant
from synth.core.problem import Requirements

TABLE1 = Gains(69480.0, 1387.0, -41690.0, -1183.0)


@pytest.fixture
def valkyrie() -> Plant:
    return Plant(Jm=0.44, Bm=17.9, Ks=1180.0, Jj=0.29)


def _floats(poly):
    return [exact.to_float(c) for c in reversed(poly.coeffs())]


@pytest.mark.parametrize(("rate_hz", "compute_delay", "velocity"), [
    (1000, 1.0, "backward"), (2000, 0.5, "backward"), (4000, 1.0, "tustin")])
def test_disk_is_the_minimum_on_a_dense_circle(valkyrie, rate_hz, compute_delay, velocity):
    sampled = sampled_design(rate_hz, compute_delay, velocity)
    loops = discrete_loops(valkyrie, HEADLINE, sampled)
    scale = exact.to_float(joint_loop_scale(valkyrie, sampled))
    margins = discrete_margins(digital_joint_loop(loops, joint_loop_scale(valkyrie, sampled)))
    def dense(theta):
        z = np.exp(1j * theta)
        return (np.abs(np.polyval(_floats(loops["joint"].characteristic), z))
                / (scale * np.abs(np.polyval(_floats(loops["denominator"].characteristic), z))))

    theta = np.linspace(1e-5, math.pi, 400_001)
    coarse = dense(theta)
    best = theta[coarse.argmin()]
    fine_theta = np.linspace(best - 2e-5, best + 2e-5, 100_001)  # the sharp minimum, zoomed
    fine = dense(fine_theta)
    # exact, up to the float evaluation of the near-cancelling chi_J on the dense circle
    assert margins.disk <= min(coarse.min(), fine.min()) * (1 + 1e-7)
    assert_allclose(margins.disk, fine.min(), rtol=1e-6)
    assert_allclose(margins.disk_at_rad_s, fine_theta[fine.argmin()] * rate_hz, rtol=1e-4)
    assert_allclose(coarse[0], 1.0, atol=1e-6)  # L3(1) = 0, as L3(0) = 0 in continuous time


@pytest.mark.slow
def test_disk_agrees_with_python_control(valkyrie):
    import control

    sampled = sampled_design(2000, 1.0)
    loop = digital_joint_loop(discrete_loops(valkyrie, TABLE1, sampled),
                              joint_loop_scale(valkyrie, sampled))
    system = control.tf(_floats(loop.num), _floats(loop.den), 1 / 2000)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        _gm, _pm, sm, *_ = control.stability_margins(system)
    assert_allclose(discrete_margins(loop).disk, sm, rtol=1e-6)


@pytest.mark.slow
@pytest.mark.parametrize(("gains", "delay_s"), [(HEADLINE, 1e-3), (TABLE1, 1e-4)])
def test_converges_to_the_continuous_joint_loop_margin(valkyrie, gains, delay_s):
    """d = 0: the error to margins.joint_loop_margin halves per doubling of fs (O(Ts))."""
    target = joint_loop_margin(valkyrie, gains, DesignModel(delay_s)).disk
    errors = [verify_digital(valkyrie, gains, sampled_design(fs, 0.0, None, DesignModel(
        delay_s))).data["joint_loop"]["disk"] - target for fs in (8000, 16000, 32000)]
    assert abs(errors[0]) < 0.1 * target
    assert_allclose(errors[1] / errors[0], 0.5, atol=0.05)
    assert_allclose(errors[2] / errors[1], 0.5, atol=0.05)


def test_required_joint_margin_is_a_real_check(valkyrie):
    name = "digital joint loop margin: min |1 + L3(z)|"
    slow, fast = sampled_design(2000, 1.0), sampled_design(8000, 0.0)
    for gains, sampled, required, status in ((HEADLINE, slow, 0.1, "fail"),
                                             (TABLE1, fast, 0.1, "pass"),
                                             (HEADLINE, slow, 0.0, "pass")):
        verdict = verify_digital(valkyrie, gains, sampled, Requirements(joint_margin=required))
        check = {c.name: c for c in verdict.checks}[name]
        assert (check.status, check.required) == (status, required > 0)


def test_nlp_joint_rows_are_the_digital_joint_loop(valkyrie):
    from synth.synthesis.digital_synthesis import DigitalLoops

    sampled = sampled_design(2000, 1.0, None, DesignModel(1e-4))
    loops = DigitalLoops(valkyrie, DesignModel(1e-4), Requirements(), sampled)
    omega = np.geomspace(10.0, 6000.0, 25)
    forms = loops.joint_forms(omega)
    rng = np.random.default_rng(2)
    for scale in rng.uniform(0.5, 1.5, size=(5, 4)):
        g = np.array([HEADLINE.K1, HEADLINE.B1, HEADLINE.K2, HEADLINE.B2]) * scale
        joint, den = ((a0 + A @ g) for a0, A in (forms["joint"], forms["den"]))
        loop = digital_joint_loop(discrete_loops(valkyrie, Gains(*g), sampled),
                                  joint_loop_scale(valkyrie, sampled))
        expected = np.abs(1 + loop(np.exp(1j * omega / 2000)))
        assert_allclose(np.abs(joint / den), expected, rtol=1e-6)


@pytest.mark.slow
def test_cli_optimize_digital_joint_margin(tmp_path, capsys):
    out = tmp_path / "joint.json"
    assert main(["optimize", "--sample-rate", "2kHz", "--joint-margin", "0.1", "--psi", "0.3",
                 "--out", str(out)]) == 0
    capsys.readouterr()
    stored = json.loads(out.read_text())
    plant = Plant(Jm=0.44, Bm=17.9, Ks=1180.0, Jj=0.29)
    fresh = verify_digital(plant, Gains(**stored["gains"]),
                           sampled_design(2000, 1.0, None, DesignModel(1e-4)),
                           Requirements(0.3, joint_margin=0.1))
    assert fresh.verified and fresh.data["joint_loop"]["disk"] >= 0.1
