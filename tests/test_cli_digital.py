"""`synth verify --sample-rate`: both verdicts, JSON key `digital`, problem-file keys,
one-line errors (exit 2) for bad digital settings."""

import json

import pytest
from conftest import HEADLINE_TEXT as HEADLINE
from numpy.testing import assert_allclose

from synth.analysis.digital import sampled_design, verify_digital
from synth.cli import main
from synth.core.model import DesignModel, Gains, Plant
from synth.core.problem import bundled_problem_path

PLANT = Plant(0.44, 17.9, 1180.0, 0.29)
GAINS = Gains(57901.93161500674, 236.64813205372292, -36653.03538768733, -172.64301900392195)


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.slow
def test_verify_prints_both_verdicts_side_by_side(capsys):
    code, out, err = run(capsys, "verify", "--gains", HEADLINE, "--delay", "0",
                         "--sample-rate", "1kHz", "--wide")  # full rows: headers unwrapped
    assert code == 1 and err == ""  # L1 at 1 kHz, one sample late: disk 0.055
    assert "digital  1000 Hz" in out and "min|1+L| digital" in out
    assert "approximation" in out


@pytest.mark.slow
def test_verify_uncertain_with_sample_rate_verifies_the_box_digitally_too(capsys):
    code, out, _ = run(capsys, "verify", "--gains", HEADLINE, "--delay", "0",
                       "--sample-rate", "2kHz", "--uncertain", "Jj=±2%", "--json")
    data = json.loads(out)
    assert "scope" not in data["robust"]  # the box is no longer the continuous model's only
    assert data["robust_digital"]["domain"] == "digital"
    again, out, _ = run(capsys, "verify", "--gains", HEADLINE, "--delay", "0",
                        "--sample-rate", "2kHz", "--uncertain", "Jj=±2%")
    assert again == code == (0 if data["robust"]["verified"] and data["digital"]["verified"]
                             and data["robust_digital"]["verified"] and data["verified"]
                             else 1)
    assert "robust verdicts side by side" in out
    assert "continuous design model; the digital verdict" not in out


@pytest.mark.slow
def test_json_digital_key_matches_the_library(capsys):
    code, out, _ = run(capsys, "verify", "--gains", HEADLINE, "--delay", "0",
                       "--sample-rate", "2kHz", "--compute-delay", "1", "--velocity",
                       "backward", "--json")
    data = json.loads(out)
    digital = data["digital"]
    expected = verify_digital(PLANT, GAINS, sampled_design(2000, 1.0, "backward"))
    assert digital["sampled_design"]["sample_rate_hz"] == 2000.0
    assert digital["status"] == expected.status
    for loop in ("L1", "L2"):
        assert_allclose(digital["margins"][loop]["disk"],
                        expected.data["margins"][loop]["disk"], rtol=1e-12)
    assert code == (0 if data["verified"] and digital["verified"] else 1)


@pytest.mark.slow
def test_problem_file_digital_keys(tmp_path, capsys):
    text = bundled_problem_path().read_text().replace(
        "delay_s = 1.0e-4", "delay_s = 0.0\nsample_rate_hz = 2000.0\n"
        "compute_delay_samples = 0.5\nvelocity = \"tustin\"")
    path = tmp_path / "digital.toml"
    path.write_text(text)
    code, out, _ = run(capsys, "verify", str(path), "--json")
    digital = json.loads(out)["digital"]
    assert digital["sampled_design"]["compute_delay_samples"] == 0.5
    assert digital["sampled_design"]["velocity"] == "tustin"
    expected = verify_digital(PLANT, Gains(69480.0, 1387.0, -41690.0, -1183.0),
                              sampled_design(2000, 0.5, "tustin", DesignModel(0.0)))
    assert_allclose(digital["margins"]["L1"]["disk"], expected.data["margins"]["L1"]["disk"],
                    rtol=1e-12)
    assert code in (0, 1)


@pytest.mark.parametrize("arguments", [
    ["--sample-rate", "0"], ["--sample-rate=-1kHz"], ["--sample-rate", "1e12Hz"],
    ["--sample-rate", "abc"], ["--sample-rate", "1kHz", "--velocity", "central"],
    ["--sample-rate", "400Hz", "--filter", "200Hz"],
    ["--sample-rate", "1kHz", "--compute-delay=-1"],
    ["--sample-rate", "1kHz", "--compute-delay", "1e6"],
    ["--sample-rate", "1kHz", "--compute-delay", "one"],
    ["--sample-rate", "1kHz", "--delay", "1s"], ["--compute-delay", "1"],
    ["--sample-rate", "1kHz", "--filter", "100Hz", "--velocity", "backward"],
])
def test_bad_digital_arguments_exit_2_with_one_line(arguments, capsys):
    code, out, err = run(capsys, "verify", *arguments)
    assert code == 2 and out == ""
    assert err.startswith("synth: error: ") and err.count("\n") == 1


@pytest.mark.parametrize(("addition", "message"), [
    ("sample_rate_hz = -5.0", "sample rate"),
    ("sample_rate_hz = 1000.0\nvelocity = \"central\"", "unknown velocity"),
    ("compute_delay_samples = 1.0", "needs sample_rate_hz"),
    ("sample_rate_hz = 1000.0\nvelocity = 3", "must be a string"),
])
def test_bad_problem_file_digital_keys(addition, message, tmp_path, capsys):
    path = tmp_path / "bad.toml"
    path.write_text(bundled_problem_path().read_text().replace(
        "delay_s = 1.0e-4", "delay_s = 1.0e-4\n" + addition))
    code, _, err = run(capsys, "verify", str(path))
    assert code == 2 and message in err and err.count("\n") == 1
