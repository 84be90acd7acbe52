"""`synth verify`: exit codes, JSON keys, one-line errors for bad input."""

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest
from numpy.testing import assert_allclose

from synth.analysis.verify import verify
from synth.cli import main
from synth.core.problem import bundled_problem_path, load_problem

GOOD = bundled_problem_path().read_text()


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_default_problem_verifies(capsys):
    code, out, err = run(capsys, "verify")
    assert code == 0, out
    assert "VERIFIED" in out and "2.3983 x Ks" in out
    assert err == ""


def test_json_keys_and_values(capsys):
    code, out, _ = run(capsys, "verify", "--json")
    data = json.loads(out)
    assert code == 0 and data["verified"] is True
    assert set(data["gains"]) == {"K1", "B1", "K2", "B2"}
    assert_allclose(data["stiffness_nm_per_rad"], 2830.04, rtol=1e-5)
    assert_allclose(data["stiffness_ratio"], 2.3983, rtol=1e-4)
    assert data["theorem1_passive"] is False
    assert_allclose(data["nominal"]["actuator_passive_band_rad_s"][0][1], 220.389, rtol=1e-6)
    assert_allclose(data["nominal"]["psi_required"], 0.0887, atol=5e-5)
    assert_allclose(data["design"]["psi_required"], 0.092, atol=5e-4)
    for name in ("denominator", "numerator", "joint"):
        assert data["stability"][name]["rhp_roots"] == 0
        assert data["stability"][name]["rightmost_real"] < 0
    for loop in ("L1", "L2"):
        m = data["margins"][loop]
        for key in ("disk", "phase_deg", "gain_db", "crossover_rad_s", "delay_margin_s"):
            assert isinstance(m[key], float), (loop, key)


def test_unstable_delay_exits_1(capsys):
    code, out, _ = run(capsys, "verify", "--delay", "0.5ms", "--json")
    data = json.loads(out)
    assert code == 1 and data["verified"] is False
    assert data["stability"]["denominator"]["rhp_roots"] == 2
    assert_allclose(data["stability"]["denominator"]["rightmost_real"], 7.61, atol=0.01)


def test_psi_below_need_fails_exactly(capsys):
    code, out, _ = run(capsys, "verify", "--psi", "0.08", "--json")
    data = json.loads(out)
    assert code == 1
    check = next(c for c in data["checks"] if c["name"] == "nominal joint port ψ-relaxed phase")
    assert check["status"] == "fail" and check["witness_rad_s"] > 0


def test_units_on_the_command_line(capsys):
    _code, out, _ = run(capsys, "verify", "--delay", "100us", "--psi", "17.1887deg",
                       "--phase-margin", "0.5236rad", "--filter", "2kHz", "--json")
    data = json.loads(out)
    assert_allclose(data["design_model"]["delay_s"], 1e-4)
    assert_allclose(data["requirements"]["psi_rad"], 0.3, atol=1e-5)
    assert_allclose(data["requirements"]["phase_margin_deg"], 30.0, atol=1e-3)
    assert_allclose(data["design_model"]["filter_cutoff_rad_s"], 2 * math.pi * 2000)


def test_verdict_matches_library(plant, table1):
    problem = load_problem()
    verdict = verify(plant, table1, problem.design, problem.requirements)
    assert verdict.verified
    names = [c.name for c in verdict.checks]
    assert len(names) == len(set(names)) == 13


BAD_FILES = {
    "unknown key with hint": (GOOD.replace("Jm_kg_m2", "Jm_kgm2"), "did you mean 'Jm_kg_m2'"),
    "missing key": (GOOD.replace("Bm_nm_s_per_rad = 17.9", ""), "missing key [plant] Bm"),
    "zero inertia": (GOOD.replace("Jm_kg_m2 = 0.44", "Jm_kg_m2 = 0"), "Jm_kg_m2 = 0.0"),
    "negative stiffness": (GOOD.replace("= 1180.0", "= -1180.0"), "stiffness must be positive"),
    "negative joint inertia": (GOOD.replace("Jj_kg_m2 = 0.29", "Jj_kg_m2 = -0.29"), "Jj_kg_m2"),
    "negative damping": (GOOD.replace("= 17.9", "= -17.9"), "damping must be non-negative"),
    "negative delay": (GOOD.replace("delay_s = 1.0e-4", "delay_s = -1.0e-4"), "delay_s"),
    "psi too large": (GOOD.replace("psi_rad = 0.3", "psi_rad = 2.0"), "psi_rad = 2.0"),
    "psi negative": (GOOD.replace("psi_rad = 0.3", "psi_rad = -0.1"), "[0, pi/2]"),
    "not a number": (GOOD.replace("psi_rad = 0.3", 'psi_rad = "x"'), "must be a number"),
    "bad toml": (GOOD.replace("[plant]", "[plant"), "not valid TOML"),
    "bad certificate": (GOOD.replace('"design"    #', '"desing"    #'), "certificate"),
    "unknown table": (GOOD + "\n[extra]\nx = 1\n", "unknown key 'extra'"),
    "joint margin range": (GOOD.replace('certificate = "design"',
                                        'certificate = "design"\njoint_margin = 1.5'),
                           "joint_margin = 1.5"),
    "zero filter": (GOOD.replace("delay_s = 1.0e-4", "delay_s = 1.0e-4\nfilter_cutoff_hz = 0"),
                    "filter_cutoff_hz"),
}


@pytest.mark.parametrize("case", sorted(BAD_FILES))
def test_bad_problem_files_exit_2_with_one_line(case, tmp_path, capsys):
    text, expected = BAD_FILES[case]
    path = tmp_path / "bad.toml"
    path.write_text(text)
    code, out, err = run(capsys, "verify", str(path))
    assert code == 2
    assert out == ""
    assert err.count("\n") == 1, err
    assert str(path) in err and expected in err, err


BAD_ARGS = {
    "unit": (["--delay", "1xs"], "unknown unit 'xs'"),
    "negative delay": (["--delay=-1ms"], "non-negative"),
    "not a number": (["--psi", "abc"], "cannot read --psi"),
    "psi range": (["--psi", "2"], "[0, pi/2]"),
    "gain syntax": (["--gains", "K1:5"], "NAME=VALUE"),
    "gain name": (["--gains", "K3=5"], "unknown gain 'K3'"),
    "gain value": (["--gains", "K1=five"], "not a number"),
    "filter": (["--filter=-200Hz"], "positive"),
    "margin unit": (["--phase-margin", "30Hz"], "unknown unit 'Hz'"),
    "flag": (["--frobnicate"], "unrecognized arguments"),
    "missing file": (["/nonexistent/problem.toml"], "no such problem file"),
    "certificate": (["--certificate", "lyapunov"], "invalid choice"),
    "joint margin number": (["--joint-margin", "big"], "--joint-margin 'big': not a number"),
    "joint margin range": (["--joint-margin", "1"], "[0, 0.9]"),
}


@pytest.mark.parametrize("case", sorted(BAD_ARGS))
def test_bad_arguments_exit_2_with_one_line(case, capsys):
    argv, expected = BAD_ARGS[case]
    code, _out, err = run(capsys, "verify", *argv)
    assert code == 2
    assert err.count("\n") == 1 and expected in err, err


@pytest.mark.slow
def test_console_script_has_no_traceback(tmp_path):
    """The installed entry point, in a fresh process."""
    bad = tmp_path / "bad.toml"
    bad.write_bytes(b"\xff\xfe")
    result = subprocess.run([sys.executable, "-m", "synth.cli", "verify", str(bad)],
                            capture_output=True, text=True, check=False)
    assert result.returncode == 2
    assert "Traceback" not in result.stderr and result.stderr.count("\n") == 1


@pytest.mark.slow
def test_result_file_round_trip(tmp_path, capsys):
    code, out, _ = run(capsys, "verify", "--json", "--psi", "0.25")
    path = Path(tmp_path / "result.json")
    path.write_text(out)
    code_back, out_back, _ = run(capsys, "verify", str(path), "--json")
    back = json.loads(out_back)
    assert code_back == code == 0
    assert back["gains"] == json.loads(out)["gains"]
    assert back["requirements"]["psi_rad"] == 0.25
