"""`synth optimize --sample-rate` and `synth sweep sample-rate`: results verified by the
exact digital checks, run afresh; the continuous optimum at the equivalent delay is
checked digitally and compared."""

import json

import pytest
from conftest import HEADLINE

from synth.analysis.digital import sampled_design, verify_digital
from synth.cli import main
from synth.core.model import DesignModel, Gains
from synth.core.problem import Requirements, load_problem
from synth.synthesis.optimize import optimize

PROBLEM = load_problem()  # valkyrie, 0.1 ms transport delay on top of the digital loop
REQUIREMENTS = Requirements(0.3, 30.0, "design")


@pytest.fixture(scope="module")
def digital_optimum():
    sampled = sampled_design(2000, 1.0, None, PROBLEM.design)
    return sampled, optimize(PROBLEM.plant, PROBLEM.design, REQUIREMENTS, sampled=sampled)


@pytest.mark.slow
def test_digital_optimum_passes_the_digital_verification(digital_optimum):
    sampled, result = digital_optimum
    assert result.success
    again = verify_digital(PROBLEM.plant, result.gains, sampled, REQUIREMENTS)
    assert again.verified
    assert again.data["margins"]["L1"]["disk"] >= 0.5176
    assert result.stiffness_ratio > 1  # stiffer than the spring
    data = result.to_dict()
    assert data["digital"]["verified"] and data["design_model"]["delay_s"] == 1e-4


@pytest.mark.slow
def test_digital_optimum_meets_psi_measured_in_time(digital_optimum):
    """The NLP's ψ rows are the sampled-data fundamental's: the optimum's joint port,
    driven by sinusoids in the time-domain simulation (module psi_cross_check), needs no
    more than the required ψ (to the measurement's 1e-6 rad), while the equivalent-delay
    approximation alone would not have seen the sampled loop's extra phase."""
    from synth.outputs.psi_cross_check import cross_check_psi

    sampled, result = digital_optimum
    measured = cross_check_psi(PROBLEM.plant, result.gains, sampled)
    assert measured.psi_measured <= REQUIREMENTS.psi_rad + 1e-6
    assert measured.psi_measured > REQUIREMENTS.psi_rad - 0.01  # the constraint is active
    verdict = verify_digital(PROBLEM.plant, result.gains, sampled, REQUIREMENTS)
    required = {c.name: c.required for c in verdict.checks}
    assert required["joint port ψ of the sampled-data fundamental (closed form)"]
    assert not required["joint port ψ at the equivalent delay (approximation)"]


@pytest.mark.slow
def test_continuous_optimum_at_the_equivalent_delay_checked_digitally(digital_optimum):
    """Reported, pass or fail; if it passes it cannot be stiffer than the digital optimum."""
    sampled, result = digital_optimum
    continuous = optimize(PROBLEM.plant, sampled.continuous_equivalent(), REQUIREMENTS)
    assert continuous.success
    check = verify_digital(PROBLEM.plant, continuous.gains, sampled, REQUIREMENTS)
    if check.verified:
        assert continuous.stiffness_ratio <= result.stiffness_ratio * (1 + 1e-6)
    else:
        assert any(c.name.startswith("digital margin") for c in check.failed())


@pytest.mark.slow
def test_cli_optimize_sample_rate_and_its_result_reverifies(tmp_path, capsys):
    out = tmp_path / "digital.json"
    assert main(["optimize", "--psi", "0.3", "--sample-rate", "2kHz", "--out", str(out)]) == 0
    capsys.readouterr()
    stored = json.loads(out.read_text())
    assert stored["digital"]["sampled_design"]["sample_rate_hz"] == 2000.0
    # synth verify reads the digital settings back from the result file
    assert main(["verify", str(out), "--json"]) == 0
    reverified = json.loads(capsys.readouterr().out)
    assert reverified["digital"]["verified"]
    gains = Gains(**stored["gains"])
    fresh = verify_digital(PROBLEM.plant, gains, sampled_design(2000, 1.0, None,
                                                                DesignModel(1e-4)))
    assert fresh.verified


@pytest.mark.slow
def test_sample_rate_sweep_buys_stiffness(capsys):
    assert main(["sweep", "sample-rate", "--from", "500Hz", "--to", "2kHz", "--steps", "2",
                 "--workers", "1", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)["points"]
    assert [r["sample_rate_Hz"] for r in rows] == [500.0, 2000.0]
    assert all(r["verified"] for r in rows)
    assert rows[0]["stiffness_ratio"] < rows[1]["stiffness_ratio"]


@pytest.mark.parametrize("arguments", [
    ["--from", "0", "--to", "1kHz"], ["--from", "500Hz", "--to", "1kHz", "--sample-rate", "1kHz"],
    ["--from", "300Hz", "--to", "1kHz", "--filter", "200Hz"],
])
def test_bad_sample_rate_sweeps_exit_2(arguments, capsys):
    assert main(["sweep", "sample-rate", *arguments, "--steps", "2", "--workers", "1"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("synth: error: ") and err.count("\n") == 1


def test_swept_delay_and_filter_reach_the_digital_controller():
    from synth.synthesis.sweep import settings_at

    base = sampled_design(2000, 0.5, None, DesignModel(1e-4))
    _, _, delayed = settings_at("delay", 3e-4, DesignModel(1e-4), REQUIREMENTS, base)
    assert (delayed.delay_s, delayed.compute_delay_samples, delayed.sample_rate_hz) == (
        3e-4, 0.5, 2000)
    _, _, filtered = settings_at("filter", 1000.0, DesignModel(1e-4), REQUIREMENTS, base)
    assert filtered.velocity == "filtered" and filtered.filter_cutoff_rad_s == 1000.0
    _, _, faster = settings_at("sample_rate", 8000.0, DesignModel(1e-4), REQUIREMENTS, base)
    assert faster.sample_rate_hz == 8000.0 and faster.compute_delay_samples == 0.5


def test_nlp_schur_rows_agree_with_the_exact_test():
    """The NLP's discrete-stability rows (1 - k^2 of the Schur–Cohn recursion, in CasADi)
    are all positive exactly when the exact test finds the characteristic Schur stable."""
    import casadi as ca
    import numpy as np

    from synth.analysis.digital import discrete_loops
    from synth.core import exact
    from synth.synthesis.digital_synthesis import DigitalLoops
    from synth.synthesis.formulation import schur_constraints

    sampled = sampled_design(1000, 1.0, None, DesignModel(1e-4))
    loops = DigitalLoops(PROBLEM.plant, PROBLEM.design, REQUIREMENTS, sampled)
    x = ca.SX.sym("g", 4)
    rows = [ca.Function("rows", [x], [schur_constraints(c0, C, x)])
            for c0, C in loops.schur_forms]
    rng = np.random.default_rng(5)
    headline = np.array(list(HEADLINE.as_dict().values()))
    seen = set()
    for scale in rng.uniform(0.3, 1.6, size=(25, 4)):
        gains = Gains(*(headline * scale))
        for form_rows, loop in zip(rows, discrete_loops(PROBLEM.plant, gains, sampled).values(),
                                   strict=True):
            stable = exact.schur_cohn(list(reversed(loop.characteristic.coeffs()))).schur
            values = np.array(form_rows(headline * scale)).ravel()
            assert (values.min() > 0) == stable
            seen.add(stable)
    assert seen == {True, False}  # both outcomes exercised


@pytest.mark.slow
def test_digital_optimum_is_polished_with_the_digital_verdict(digital_optimum):
    """The polish shrinks the back-off on the digital NLP; every kept step is re-verified
    by the sampled-data verdict, so the result verifies afresh and is no less stiff than
    the unpolished optimum (the same starts and exchange rounds, back-off TIGHTEN)."""
    from synth.synthesis.optimize import TIGHTEN

    sampled, result = digital_optimum
    plain = optimize(PROBLEM.plant, PROBLEM.design, REQUIREMENTS, sampled=sampled,
                     polished=False)
    assert plain.success and plain.stats.backoff == TIGHTEN and plain.stats.polish_steps == 0
    assert result.stats.polish_steps >= 1 and result.stats.backoff < TIGHTEN
    assert result.stiffness_ratio >= plain.stiffness_ratio
    assert result.verdict.data["digital"]["verified"]
    again = verify_digital(PROBLEM.plant, result.gains, sampled, REQUIREMENTS)
    assert again.verified
