"""The optimiser: every result is judged by the verifier (certificates, not stored numbers)."""

import itertools
import json

import pytest

from synth.analysis.verify import verify
from synth.cli import main
from synth.core.model import DesignModel, stiffness_ratio
from synth.core.problem import Requirements, load_problem
from synth.synthesis.optimize import optimize

PROBLEM = load_problem()
PAPER_RATIO = 2.3983


def optimized(delay_s: float, psi: float, certificate: str = "design", filter_rad_s=None):
    design = DesignModel(delay_s, filter_rad_s)
    requirements = Requirements(psi, 30.0, certificate)
    result = optimize(PROBLEM.plant, design, requirements)
    assert result.success, result.diagnosis
    # the certificate: an independent verification of the returned gains
    again = verify(PROBLEM.plant, result.gains, design, requirements,
                   certificate_frequency=result.certificate_frequency)
    assert again.verified
    return result


@pytest.mark.slow
def test_beats_the_paper_at_0_1ms():
    result = optimized(1e-4, 0.3)
    assert stiffness_ratio(PROBLEM.plant, result.gains) >= PAPER_RATIO


@pytest.mark.slow
@pytest.mark.parametrize("delay_s", [1e-4, 1e-3])
def test_passive_never_exceeds_the_spring(delay_s):
    result = optimized(delay_s, 0.3, "passive")
    assert result.stiffness_ratio <= 1.0 + 1e-9
    assert result.verdict.data["theorem1_passive"] is True


@pytest.mark.slow
def test_larger_psi_never_gives_a_lower_optimum():
    ratios = [optimized(1e-3, psi).stiffness_ratio for psi in (0.1, 0.2, 0.3, 0.45)]
    for lower, higher in itertools.pairwise(ratios):
        assert higher >= lower * (1 - 1e-3), ratios


@pytest.mark.slow
def test_theorem3_certificate_is_verified_and_conservative():
    t3 = optimized(1e-3, 0.3, "theorem3")
    design = optimized(1e-3, 0.3, "design")
    assert t3.verdict.data["theorem3"]["passed"] is True
    assert t3.stiffness_ratio <= design.stiffness_ratio * (1 + 1e-3)


@pytest.mark.slow
def test_joint_margin_trades_stiffness_for_a_damped_joint():
    design, free = DesignModel(1e-3), optimized(1e-3, 0.3)
    requirements = Requirements(0.3, 30.0, "design", joint_margin=0.1)
    result = optimize(PROBLEM.plant, design, requirements)
    assert result.success, result.diagnosis
    again = verify(PROBLEM.plant, result.gains, design, requirements)
    assert again.verified and again.data["joint_loop"]["disk"] >= 0.1
    assert result.stiffness_ratio <= free.stiffness_ratio * (1 + 1e-6)
    damping = again.data["stability"]["joint"]["least_damping_ratio"]
    assert damping > free.verdict.data["stability"]["joint"]["least_damping_ratio"]


@pytest.mark.slow
def test_with_a_derivative_filter():
    result = optimized(1e-3, 0.3, filter_rad_s=2 * 3.141592653589793 * 200)
    assert result.stiffness_ratio > 1.0


@pytest.mark.slow
def test_cli_optimize_json_round_trip(tmp_path, capsys):
    out = tmp_path / "result.json"
    code = main(["optimize", "--psi", "0.3", "--delay", "1ms", "--json", "--out", str(out)])
    printed = json.loads(capsys.readouterr().out)
    assert code == 0 and printed["verified"] is True
    for key in ("gains", "stiffness_nm_per_rad", "stiffness_ratio", "stability", "margins",
                "nominal", "design", "theorem1_passive", "solver"):
        assert key in printed
    assert printed["solver"]["status"] in ("optimal", "acceptable")
    code_back = main(["verify", str(out), "--json"])
    back = json.loads(capsys.readouterr().out)
    assert code_back == 0
    assert back["gains"] == printed["gains"]
    assert main(["optimize", "--delay", "1ms", "--out", str(out)]) == 2  # no overwrite
    assert "exists" in capsys.readouterr().err


@pytest.mark.slow
def test_impossible_settings_exit_1_with_a_diagnosis(capsys):
    code = main(["optimize", "--psi", "0", "--delay", "1ms"])
    err = capsys.readouterr().err
    assert code == 1
    assert err.count("\n") == 1 and "no verified result" in err and "Theorem 2" in err


def test_nominal_model_is_refused(capsys):
    assert main(["optimize", "--delay", "0"]) == 2
    assert "needs a delay or a derivative filter" in capsys.readouterr().err


@pytest.mark.slow
def test_efficiency_sets_psi(capsys):
    code = main(["optimize", "--efficiency", "0.35", "--delay", "1ms", "--json"])
    data = json.loads(capsys.readouterr().out)
    assert code == 0
    assert abs(data["requirements"]["psi_rad"] - 0.2974) < 1e-3
    assert main(["optimize", "--efficiency", "0.35", "--psi", "0.3"]) == 2


def test_phase_margin_of_60_degrees_or_more_is_diagnosed_without_solving(capsys):
    code = main(["optimize", "--psi", "0.3", "--delay", "1ms", "--phase-margin", "60deg",
                 "--json"])
    captured = capsys.readouterr()
    data = json.loads(captured.out)
    assert code == 1 and data["success"] is False and data["solver"]["solves"] == 0
    assert "less than 60 deg" in data["diagnosis"] and captured.err.count("\n") == 1


def test_an_exchange_adds_only_frequencies_its_forms_can_hold():
    """The verifier may place a failing check's worst point far beyond any bandwidth (a
    degenerate ψ put the design ψ's at 8.8e193 rad/s, and s^4 overflowed in the NLP's
    forms): the exchange gets only frequencies up to MAX_EXCHANGE_FREQUENCY_RAD_S."""
    from synth.analysis.verify import MAX_EXCHANGE_FREQUENCY_RAD_S, violation_frequencies
    from synth.core.model import Gains, Plant

    headline = Gains(K1=58026.84333418287, B1=237.3812713125247, K2=-36764.59769526024,
                     B2=-173.30871318140285)  # the 1 ms optimum, 5 % past its delay
    verdict = verify(Plant(0.44, 17.9, 1180.0, 0.29), headline, DesignModel(1.05e-3))
    found = violation_frequencies(verdict)
    assert len(found) == 2 and all(0 < w <= MAX_EXCHANGE_FREQUENCY_RAD_S for w in found)
    verdict.data["design"]["worst_rad_s"] = 8.8e193
    assert violation_frequencies(verdict) == found[:1]  # L1's is kept, ψ's dropped
