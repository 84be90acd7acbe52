"""`synth export` of the verified discrete controller: a C harness compiled against the
header runs a recorded input sequence and matches the Python discrete model to 1e-12;
results verified only in continuous time are refused a controller (exit 2, one line)."""

import csv
import json
import shutil
import subprocess

import numpy as np
import pytest
import yaml
from conftest import HEADLINE as GAINS
from conftest import HEADLINE_TEXT as HEADLINE
from numpy.testing import assert_allclose

from synth.analysis.digital import controller_step, sampled_design, velocity_estimator
from synth.cli import main
from synth.core.model import DesignModel
from synth.core.problem import load_problem
from synth.core.sampling import VELOCITY_ESTIMATORS

MATCH = 1e-12
PLANT = load_problem().plant

HARNESS = r"""
#include <stdio.h>
#include "gains.h"
int main(void)
{
    synth_controller_state_t state = {0.0, 0.0, 0.0, 0.0};
    const synth_controller_t *c = synth_controller(0);
    double th_m, th_s;
    if (!c || !synth_design(0)) return 1;
    while (scanf("%lf %lf", &th_m, &th_s) == 2)
        printf("%.17g\n", synth_controller_step(c, &state, th_m, th_s));
    return 0;
}
"""


def _compiler():
    compiler = shutil.which("cc") or shutil.which("gcc")
    if compiler is None:
        pytest.skip("no C compiler (cc/gcc) on this machine: install gcc to run this test")
    return compiler


def _result(tmp_path, capsys, name, *argv):
    assert main(["verify", "--gains", HEADLINE, *argv, "--json"]) in (0, 1)
    path = tmp_path / name
    path.write_text(capsys.readouterr().out)
    return path


@pytest.fixture
def digital_result(tmp_path, capsys):
    """Continuous (no delay) and digital (4 kHz, one sample late, backward) verified."""
    path = _result(tmp_path, capsys, "digital.json", "--delay", "0", "--sample-rate", "4kHz")
    data = json.loads(path.read_text())
    assert data["verified"] and data["digital"]["verified"]
    return path


@pytest.fixture
def continuous_result(tmp_path, capsys):
    path = _result(tmp_path, capsys, "continuous.json", "--delay", "1ms")
    assert json.loads(path.read_text())["verified"]
    return path


@pytest.mark.parametrize(("velocity", "cutoff_hz"), [("backward", None), ("filtered", 1000.0)])
def test_c_header_controller_matches_the_python_model(velocity, cutoff_hz, tmp_path, capsys):
    compiler = _compiler()
    extra = [] if cutoff_hz is None else ["--filter", f"{cutoff_hz}Hz"]
    result = _result(tmp_path, capsys, "r.json", "--delay", "0", "--sample-rate", "4kHz",
                     "--velocity", velocity, *extra)
    header = tmp_path / "gains.h"
    assert main(["export", str(result), "--format", "c-header", "--out", str(header)]) == 0
    source = tmp_path / "harness.c"
    source.write_text(HARNESS)
    binary = tmp_path / "harness"
    build = subprocess.run([compiler, "-std=c99", "-Wall", "-Wextra", "-Werror",
                            "-ffp-contract=off", "-O2", "-I", str(tmp_path), str(source),
                            "-o", str(binary)], capture_output=True, text=True, check=False)
    assert build.returncode == 0, build.stderr
    rng = np.random.default_rng(9)  # a recorded encoder sequence: drift, steps and noise
    k = np.arange(400)
    theta_m = 0.2 * np.sin(2 * np.pi * 3 * k / 4000) + 1e-4 * rng.normal(size=k.size)
    theta_s = 1e-3 * (k > 150) + 2e-5 * rng.normal(size=k.size)
    stdin = "".join(f"{float(a)!r} {float(b)!r}\n"
                    for a, b in zip(theta_m, theta_s, strict=True))
    run = subprocess.run([str(binary)], input=stdin, capture_output=True, text=True,
                         check=True)
    torque_c = np.array([float(line) for line in run.stdout.split()])
    cutoff = None if cutoff_hz is None else 2 * np.pi * cutoff_hz
    estimator = velocity_estimator(sampled_design(4000, 1.0, velocity,
                                                  DesignModel(0.0, cutoff)))
    assert (len(estimator.a) > 1) == (velocity == "filtered")  # the recursion is exercised
    torque_python = controller_step(GAINS, estimator, theta_m, theta_s)
    assert torque_c.size == k.size
    assert_allclose(torque_c, torque_python, rtol=MATCH, atol=MATCH * np.abs(torque_python).max())


def _compiled_torque(tmp_path, header_text: str, theta_m, theta_s) -> np.ndarray:
    compiler = _compiler()
    (tmp_path / "gains.h").write_text(header_text)
    source = tmp_path / "harness.c"
    source.write_text(HARNESS)
    binary = tmp_path / "harness"
    build = subprocess.run([compiler, "-std=c99", "-Wall", "-Wextra", "-Werror",
                            "-ffp-contract=off", "-O2", "-I", str(tmp_path), str(source),
                            "-o", str(binary)], capture_output=True, text=True, check=False)
    assert build.returncode == 0, build.stderr
    stdin = "".join(f"{float(a)!r} {float(b)!r}\n"
                    for a, b in zip(theta_m, theta_s, strict=True))
    run = subprocess.run([str(binary)], input=stdin, capture_output=True, text=True,
                         check=True)
    return np.array([float(line) for line in run.stdout.split()])


@pytest.mark.parametrize("velocity", VELOCITY_ESTIMATORS)
def test_the_c_emitter_runs_every_velocity_estimator_as_the_python_model(velocity, tmp_path):
    """Every estimator of :data:`synth.core.sampling.VELOCITY_ESTIMATORS` (a new one joins
    here by itself), emitted directly (the export refuses an unverified controller, and
    Tustin's hidden mode never verifies): the compiled step equals the Python model's."""
    from synth.analysis.digital import verify_digital
    from synth.analysis.verify import verify
    from synth.outputs.export import render, table_from_result
    from synth.outputs.firmware import controller_from_verdict

    design = DesignModel(0.0, 2 * np.pi * 1000.0 if velocity == "filtered" else None)
    sampled = sampled_design(4000, 1.0, velocity, design)
    metadata, rows = table_from_result(verify(PLANT, GAINS, design).to_dict(), "test")
    rows[0]["digital_controller"] = controller_from_verdict(
        verify_digital(PLANT, GAINS, sampled).to_dict())
    rng = np.random.default_rng(3)
    theta_m, theta_s = 1e-3 * rng.normal(size=(2, 300)).cumsum(axis=1)
    torque_c = _compiled_torque(tmp_path, render("c-header", metadata, rows), theta_m, theta_s)
    torque_python = controller_step(GAINS, velocity_estimator(sampled), theta_m, theta_s)
    assert_allclose(torque_c, torque_python, rtol=MATCH, atol=MATCH * np.abs(torque_python).max())


BUFFERED = r"""
#include <stdio.h>
#include "gains.h"
int main(void)
{
    synth_controller_state_t state = {0.0, 0.0, 0.0, 0.0};
    synth_torque_buffer_t buffer = {{0.0}, 0};
    const synth_controller_t *c = synth_controller(0);
    double th_m, th_s;
    if (!c) return 1;
    while (scanf("%lf %lf", &th_m, &th_s) == 2) {
        printf("%.17g\n", synth_torque_due(c, &buffer));  /* written at the period's start */
        synth_torque_push(c, &buffer, synth_controller_step(c, &state, th_m, th_s));
    }
    return 0;
}
"""


@pytest.mark.parametrize("compute_delay", [1.0, 2.0, 1.5])
def test_c_torque_buffer_realises_the_whole_samples_of_the_computation_delay(
        compute_delay, tmp_path, capsys):
    """Written at the start of period k, the buffered torque is u[k - floor(d)] of the
    Python model (zeros before), to 1e-12; a fractional part is left to the timing."""
    compiler = _compiler()
    result = _result(tmp_path, capsys, "r.json", "--delay", "0", "--sample-rate", "4kHz",
                     "--compute-delay", f"{compute_delay:g}")
    header = tmp_path / "gains.h"
    assert main(["export", str(result), "--format", "c-header", "--out", str(header)]) == 0
    source, binary = tmp_path / "buffered.c", tmp_path / "buffered"
    source.write_text(BUFFERED)
    build = subprocess.run([compiler, "-std=c99", "-Wall", "-Wextra", "-Werror",
                            "-ffp-contract=off", "-O2", "-I", str(tmp_path), str(source),
                            "-o", str(binary)], capture_output=True, text=True, check=False)
    assert build.returncode == 0, build.stderr
    rng = np.random.default_rng(3)
    theta_m, theta_s = 1e-2 * rng.normal(size=(2, 50))
    stdin = "".join(f"{float(a)!r} {float(b)!r}\n" for a, b in zip(theta_m, theta_s,
                                                                   strict=True))
    run = subprocess.run([str(binary)], input=stdin, capture_output=True, text=True,
                         check=True)
    written = np.array([float(line) for line in run.stdout.split()])
    torque = controller_step(GAINS, velocity_estimator(sampled_design(4000, compute_delay)),
                             theta_m, theta_s)
    n = int(compute_delay)
    expected = np.concatenate([np.zeros(n), torque[:-n]])
    assert_allclose(written, expected, rtol=MATCH, atol=MATCH * np.abs(torque).max())


def test_no_torque_buffer_below_one_sample(tmp_path, capsys):
    result = _result(tmp_path, capsys, "r.json", "--delay", "0", "--sample-rate", "4kHz",
                     "--compute-delay", "0.5")
    header = tmp_path / "gains.h"
    assert main(["export", str(result), "--format", "c-header", "--out", str(header)]) == 0
    text = header.read_text()
    assert "synth_controller_step" in text and "synth_torque_buffer_t" not in text
    assert "no torque buffer is needed" in text


@pytest.mark.parametrize("fmt", ["json", "yaml", "csv", "ros2-flat"])
def test_other_formats_carry_the_controller(fmt, digital_result, tmp_path):
    out = tmp_path / f"gains.{fmt}"
    assert main(["export", str(digital_result), "--format", fmt, "--out", str(out)]) == 0
    text = out.read_text()
    expected = velocity_estimator(sampled_design(4000, 1.0))
    if fmt in ("json", "yaml"):
        designs = (json.loads(text) if fmt == "json" else yaml.safe_load(text))["designs"]
        controller = designs[0]["digital_controller"]
        b0, rate = controller["estimator_b0"], controller["sample_rate_hz"]
    elif fmt == "csv":
        row = next(csv.DictReader(line for line in text.splitlines() if not line.startswith("#")))
        b0, rate = float(row["digital_estimator_b0"]), float(row["digital_sample_rate_hz"])
    else:
        params = yaml.safe_load(text)["sea_joint_controller"]["ros__parameters"]
        b0, rate = params["digital_estimator_b0"][0], params["digital_sample_rate_hz"][0]
    assert b0 == expected.b[0] and rate == 4000.0


@pytest.mark.slow
def test_continuous_only_result_gets_no_controller(continuous_result, tmp_path):
    header = tmp_path / "gains.h"
    assert main(["export", str(continuous_result), "--format", "c-header", "--out",
                 str(header)]) == 0
    assert "synth_controller_step" not in header.read_text()


@pytest.mark.slow
def test_refuses_a_controller_that_fails_at_the_given_rate(continuous_result, tmp_path,
                                                           capsys):
    """The 1 ms optimum's gains at 1 kHz, one sample late, 1 ms transport on top: refused."""
    header = tmp_path / "gains.h"
    code = main(["export", str(continuous_result), "--format", "c-header", "--out",
                 str(header), "--sample-rate", "1kHz"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "no digital controller exported" in err
    assert not header.exists()


@pytest.mark.slow
def test_verifies_at_the_given_rate_then_exports(continuous_result, tmp_path):
    header = tmp_path / "gains.h"
    assert main(["export", str(continuous_result), "--format", "c-header", "--out",
                 str(header), "--sample-rate", "4kHz", "--delay", "0"]) == 0
    text = header.read_text()
    assert "synth_controller_step" in text and "4000.0" in text


def test_refuses_a_stored_failed_digital_verdict(tmp_path, capsys):
    result = _result(tmp_path, capsys, "failed.json", "--delay", "0", "--sample-rate", "1kHz")
    assert json.loads(result.read_text())["digital"]["verified"] is False
    code = main(["export", str(result), "--format", "json", "--out", str(tmp_path / "x.json")])
    assert code == 2 and "digital verdict is not verified" in capsys.readouterr().err


@pytest.mark.slow
def test_digital_options_need_a_sample_rate(continuous_result, tmp_path, capsys):
    code = main(["export", str(continuous_result), "--format", "json", "--out",
                 str(tmp_path / "x.json"), "--compute-delay", "1"])
    assert code == 2 and "need --sample-rate" in capsys.readouterr().err


def test_equivalent_delay_design_model_is_what_the_header_states(digital_result, tmp_path):
    header = tmp_path / "gains.h"
    assert main(["export", str(digital_result), "--format", "c-header", "--out",
                 str(header)]) == 0
    equivalent = sampled_design(4000, 1.0, None, DesignModel(0.0)).equivalent_delay_s
    assert repr(equivalent) in header.read_text()


INIT = r"""
#include <stdio.h>
#include "gains.h"
int main(void)
{
    synth_controller_state_t started, zeroed = {0.0, 0.0, 0.0, 0.0};
    const synth_controller_t *c = synth_controller(0);
    double th_m = 0.3, th_s = 0.31;  /* the joint is not at 0 rad when the loop starts */
    if (!c) return 1;
    synth_controller_init(c, &started, th_m, th_s);
    printf("%.17g\n", synth_controller_step(c, &started, th_m, th_s));
    printf("%.17g\n", synth_controller_step(c, &zeroed, th_m, th_s));
    return 0;
}
"""


@pytest.mark.slow
@pytest.mark.parametrize(("velocity", "cutoff_hz"), [("backward", None), ("tustin", None),
                                                     ("filtered", 1000.0)])
def test_c_init_starts_the_estimator_without_a_velocity_kick(velocity, cutoff_hz, tmp_path,
                                                              capsys):
    """After synth_controller_init at the current readings, the first torque is the
    stiffness part alone (zero estimated velocity); a zeroed state instead puts the kick
    B * b0 * th on the motor."""
    compiler = _compiler()
    extra = [] if cutoff_hz is None else ["--filter", f"{cutoff_hz}Hz"]
    result = _result(tmp_path, capsys, "r.json", "--delay", "0", "--sample-rate", "4kHz",
                     "--velocity", velocity, *extra)
    if not json.loads(result.read_text())["digital"]["verified"]:
        pytest.skip(f"{velocity}: not verified digitally at 4 kHz")
    header = tmp_path / "gains.h"
    assert main(["export", str(result), "--format", "c-header", "--out", str(header)]) == 0
    source = tmp_path / "init.c"
    source.write_text(INIT)
    binary = tmp_path / "init"
    build = subprocess.run([compiler, "-std=c99", "-Wall", "-Wextra", "-Werror",
                            "-ffp-contract=off", "-I", str(tmp_path), str(source), "-o",
                            str(binary)], capture_output=True, text=True, check=False)
    assert build.returncode == 0, build.stderr
    started, zeroed = (float(x) for x in subprocess.run(
        [str(binary)], capture_output=True, text=True, check=True).stdout.split())
    stiffness_only = -GAINS.K1 * 0.3 + GAINS.K2 * 0.31
    assert started == pytest.approx(stiffness_only, rel=1e-12)
    cutoff = None if cutoff_hz is None else 2 * np.pi * cutoff_hz
    b0 = velocity_estimator(sampled_design(4000, 1.0, velocity, DesignModel(0.0, cutoff))).b[0]
    kick = -GAINS.B1 * b0 * 0.3 + GAINS.B2 * b0 * 0.31
    assert zeroed == pytest.approx(stiffness_only + kick, rel=1e-9)
    assert abs(kick) > 100 * abs(stiffness_only) * 1e-3  # the kick the init removes is real
