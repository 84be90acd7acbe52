"""The ψ approximation of the digital verdict, cross-checked in time (issue 9, item 2).

* The firmware's controller step (``DigitalController``) equals scipy's ``lfilter`` of the
  estimator's difference equation, for every estimator; ``synth simulate`` with that
  firmware and the joint free obeys the verifier's joint characteristic in z (1e-9).
* ``synth simulate`` with the digital firmware, the joint driven sinusoidally: its
  fundamental equals the closed form of the sampled-data fundamental (a frequency-domain
  derivation, independent of the time stepping) to 1e-7 rad; the closed form tends to the
  design model as fs -> infinity with d = 0.
* On the headline optimum at 1 kHz and 2 kHz the measured ψ agrees with the closed form,
  the stated error bounds the measurement, and every difference shrinks with the rate.
"""

import json
import math

import numpy as np
import pytest
from conftest import HEADLINE
from numpy.testing import assert_allclose

from synth.analysis.digital import (
    DigitalController,
    fundamental_joint_admittance,
    sampled_design,
    velocity_estimator,
    verify_digital,
)
from synth.cli import main
from synth.core.errors import InputError
from synth.core.model import DesignModel, Plant, joint_response
from synth.outputs.psi_cross_check import cross_check_psi, measured_admittance
from synth.outputs.simulate import Hardware, Scenario

GAINS_TEXT = ("K1=57901.93161500674,B1=236.64813205372292,K2=-36653.03538768733,"
              "B2=-172.64301900392195")
PHASE_MATCH = 1e-7  # rad: time-domain projection against the closed form


@pytest.fixture
def valkyrie() -> Plant:
    return Plant(Jm=0.44, Bm=17.9, Ks=1180.0, Jj=0.29)


@pytest.mark.parametrize(("velocity", "cutoff"), [("backward", None), ("tustin", None),
                                                   ("filtered", 2 * math.pi * 150)])
def test_controller_step_is_the_estimators_difference_equation(velocity, cutoff):
    from scipy.signal import lfilter

    sampled = sampled_design(2000, 1.0, velocity, DesignModel(0.0, cutoff))
    estimator = velocity_estimator(sampled)
    rng = np.random.default_rng(11)
    theta_m, theta_s = rng.normal(size=(2, 50)) * 1e-3
    controller = DigitalController(HEADLINE, estimator)
    ours = [controller.step(m, s) for m, s in zip(theta_m, theta_s, strict=True)]
    v_m, v_s = (lfilter(estimator.b, estimator.a, x) for x in (theta_m, theta_s))
    g = HEADLINE
    expected = -(g.K1 * theta_m + g.B1 * v_m) + g.K2 * theta_s + g.B2 * v_s
    assert_allclose(ours, expected, rtol=1e-12, atol=1e-12 * np.abs(expected).max())


@pytest.mark.parametrize(("rate_hz", "compute_delay", "transport_s", "omega"), [
    (1000, 1.0, 0.0, 230.0), (2000, 0.5, 1e-4, 150.0), (2000, 1.0, 0.0, 900.0)])
def test_simulated_fundamental_equals_the_closed_form(valkyrie, rate_hz, compute_delay,
                                                      transport_s, omega):
    sampled = sampled_design(rate_hz, compute_delay, None, DesignModel(transport_s))
    w, measured, residual = measured_admittance(valkyrie, HEADLINE, sampled, omega, 400)
    assert abs(w / omega - 1) < 0.05 and residual < 1e-6
    closed = fundamental_joint_admittance(valkyrie, HEADLINE, sampled, w)
    assert abs(np.angle(measured / closed)) < PHASE_MATCH
    assert abs(abs(measured / closed) - 1) < PHASE_MATCH


def test_closed_form_tends_to_the_design_model(valkyrie):
    """d = 0, fs -> infinity: the fundamental approaches Y_d at T_eq = Ts / 2, first order."""
    w = np.array([50.0, 150.0, 230.0, 500.0])
    errors = []
    for rate in (20_000, 40_000, 80_000):
        sampled = sampled_design(rate, 0.0)
        errors.append(np.max(np.abs(np.angle(
            fundamental_joint_admittance(valkyrie, HEADLINE, sampled, w)
            / joint_response(valkyrie, HEADLINE, sampled.continuous_equivalent(), w)))))
    assert errors[0] < 0.05
    assert_allclose(errors[1] / errors[0], 0.5, atol=0.1)
    assert_allclose(errors[2] / errors[1], 0.5, atol=0.1)


@pytest.fixture(scope="module")
def headline_checks():
    plant = Plant(Jm=0.44, Bm=17.9, Ks=1180.0, Jj=0.29)
    checks = {}
    for rate in (1000, 2000):
        sampled = sampled_design(rate, 1.0)
        data = verify_digital(plant, HEADLINE, sampled).data
        checks[rate] = (data, cross_check_psi(plant, HEADLINE, sampled, data))
    return checks


@pytest.mark.slow
def test_cross_check_on_the_headline_optimum(headline_checks):
    for data, check in headline_checks.values():
        stated = data["design_equivalent"]
        # the measurement confirms the closed form at every frequency ...
        assert np.max(np.abs(np.angle(np.exp(1j * (
            check.measured_phase_rad - check.closed_form_phase_rad))))) < PHASE_MATCH
        # ... and its ψ: a discrete maximum, no larger than the searched continuum's
        assert check.psi_measured <= stated["fundamental_psi_required"] + 1e-9
        assert check.psi_measured > stated["fundamental_psi_required"] - 1e-3
        assert check.bounded  # the stated error covers what was measured here
    slow, fast = (headline_checks[r][1] for r in (1000, 2000))
    assert fast.largest_difference[0] < 0.5 * slow.largest_difference[0]
    assert (abs(fast.psi_measured - fast.psi_approximation)
            < 0.5 * abs(slow.psi_measured - slow.psi_approximation))
    assert 0 < headline_checks[2000][0]["design_equivalent"]["approximation_error_rad"] < (
        headline_checks[1000][0]["design_equivalent"]["approximation_error_rad"])


@pytest.mark.slow
def test_cli_verify_cross_check(capsys):
    argv = ["verify", "--gains", GAINS_TEXT, "--delay", "0", "--sample-rate", "2kHz",
            "--cross-check", "--time-limit", "120s"]  # the check, not the speed of a loaded CI
    assert main([*argv, "--json"]) == 1  # L1's digital disk 0.5155 < 0.5176
    data = json.loads(capsys.readouterr().out)["digital"]["psi_cross_check"]
    assert data["bounded_by_stated_error"] and len(data["frequencies_rad_s"]) >= 5
    assert main(argv) == 1
    assert "ψ cross-check (time domain" in capsys.readouterr().out


def test_cli_cross_check_of_an_unstable_digital_loop_keeps_the_verdict(capsys):
    """At 500 Hz with 1 ms on top the clamped-joint loop is not Schur stable: nothing to
    measure, so the cross-check is skipped with the reason, and the verdict (not verified,
    exit 1) is printed as without the option."""
    argv = ["verify", "--gains", GAINS_TEXT, "--delay", "1ms", "--sample-rate", "500Hz"]
    assert main([*argv, "--cross-check", "--json"]) == 1
    data = json.loads(capsys.readouterr().out)["digital"]
    assert not data["verified"] and "not Schur stable" in data["psi_cross_check"]["skipped"]
    assert main([*argv, "--cross-check"]) == 1
    out = capsys.readouterr().out
    assert "note: ψ cross-check skipped" in out and "digital" in out


@pytest.mark.parametrize("argv", [["verify", "--cross-check"],
                                  ["simulate", "--compute-delay", "1"],
                                  ["simulate", "--sample-rate", "2kHz", "--compute-delay", "x"]])
def test_cross_check_and_firmware_options_need_a_sample_rate(capsys, argv):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("synth: error:") and err.count("\n") == 1


def test_motion_scenario_and_digital_hardware_refuse_bad_input():
    with pytest.raises(InputError, match="frequency"):
        Scenario("motion", motion_frequency_rad_s=0.0)
    with pytest.raises(InputError, match="differs"):
        Hardware(sample_rate_hz=1000.0, digital=sampled_design(2000))


@pytest.mark.slow
@pytest.mark.parametrize(("compute_delay", "transport_s"), [(1.0, 0.0), (1.5, 1e-4)])
def test_simulated_firmware_obeys_the_verified_joint_characteristic(valkyrie, compute_delay,
                                                                    transport_s):
    """``synth simulate`` with the digital firmware, the joint free and moving: the motor
    angle at the sample instants obeys the recurrence of the digital joint loop's
    characteristic polynomial in z (the verifier's), fractional delays included."""
    from synth.analysis.digital import discrete_loops
    from synth.core import exact
    from synth.outputs.simulate import simulate

    sampled = sampled_design(2000, compute_delay, None, DesignModel(transport_s))
    scenario = Scenario("step", duration_s=0.05, step_s=5e-5, load_torque_nm=0.0,
                        initial_velocity_rad_s=0.1)
    run = simulate(valkyrie, HEADLINE, DesignModel(transport_s), scenario,
                   Hardware(digital=sampled))
    angles = run.signals["motor_angle_rad"][::10]  # 10 steps per sample
    c = np.array([exact.to_float(v) for v in reversed(
        discrete_loops(valkyrie, HEADLINE, sampled)["joint"].characteristic.coeffs())])
    windows = np.lib.stride_tricks.sliding_window_view(angles, c.size)[:, ::-1]
    residual = np.abs(windows @ c) / (np.abs(windows) @ np.abs(c))
    assert residual.max() < 1e-9
    assert "as verified" in run.method


@pytest.mark.parametrize(("rate_hz", "compute_delay"), [(1000, 1.0), (2000, 1.0), (4000, 0.5)])
def test_fundamental_psi_search_equals_a_dense_brute_force(valkyrie, rate_hz, compute_delay):
    """The verdict's ψ of the fundamental (refined grid + polish) against the largest need
    on a dense uniform grid of 100,000 frequencies up to its proven tail: never below it,
    and within what the dense grid's spacing can hide; beyond the tail (to 30 times it)
    a dense grid never needs more than the tail bound; and the tail's premise,
    min |1 + c G_d| on the circle, is the digital L2 disk."""
    from synth.analysis.digital import fundamental_forms, fundamental_psi_required, psi_needed

    sampled = sampled_design(rate_hz, compute_delay)
    l2_disk = verify_digital(valkyrie, HEADLINE, sampled).data["margins"]["L2"]["disk"]
    found = fundamental_psi_required(valkyrie, HEADLINE, sampled, l2_disk)
    assert found.resolved and found.tail_from_rad_s == found.w_high_rad_s

    def need(w):
        return psi_needed(np.angle(fundamental_joint_admittance(valkyrie, HEADLINE, sampled,
                                                                w)))

    dense = np.linspace(1.0, found.w_high_rad_s, 100_000)
    brute = need(dense)
    assert found.psi_required >= brute.max() - 1e-12
    assert found.psi_required <= brute.max() + 1e-5
    assert abs(found.worst_rad_s - dense[brute.argmax()]) < 1.0
    beyond = np.geomspace(found.tail_from_rad_s, 30 * found.tail_from_rad_s, 100_000)
    assert need(beyond).max() <= found.tail_psi
    circle = np.linspace(0.0, 2 * math.pi / sampled.sample_period_s, 200_001)
    (n0, N), _ = fundamental_forms(valkyrie, sampled, circle[1:])
    one_plus_l2 = n0 + N @ np.array([HEADLINE.K1, HEADLINE.B1, HEADLINE.K2, HEADLINE.B2])
    assert_allclose(np.abs(one_plus_l2).min(), l2_disk, rtol=1e-6)
