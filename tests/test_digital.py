"""The sampled-data model and its exact verification (issue 9), checked independently:
python-control's discrete margins and c2d, a finer-rate simulation for fractional
delays, numpy roots, the continuous verifier as fs -> infinity."""

import math
import warnings

import numpy as np
import pytest
from conftest import HEADLINE
from numpy.testing import assert_allclose

from synth.analysis.digital import (
    SampledDesign,
    discrete_loops,
    discrete_margins,
    pulse_transfer,
    sampled_design,
    velocity_estimator,
    verify_digital,
)
from synth.analysis.verify import verify
from synth.core import exact
from synth.core.errors import InputError
from synth.core.model import DesignModel, Gains, Plant

# the headline optimum: synth optimize --psi 0.3 --delay 1ms (issue 9)
ISSUE_DIGITS = 5e-4  # the issue quotes three decimals
MARGIN_RTOL = 1e-7


@pytest.fixture
def valkyrie() -> Plant:
    return Plant(Jm=0.44, Bm=17.9, Ks=1180.0, Jj=0.29)


def _float_coefficients(poly):
    return [exact.to_float(c) for c in reversed(poly.coeffs())]


@pytest.mark.parametrize(("rate_hz", "L1", "L2"), [(1000, 0.055, 0.366), (2000, 0.515, 0.574)])
def test_issue_numbers_one_sample_late_backward_difference(valkyrie, rate_hz, L1, L2):
    """The issue's acceptance numbers: ZOH, backward difference, d = 1, and no transport
    delay on top (the design's 1 ms stood for the digital implementation)."""
    verdict = verify_digital(valkyrie, HEADLINE, sampled_design(rate_hz, 1.0))
    assert_allclose(verdict.data["margins"]["L1"]["disk"], L1, atol=ISSUE_DIGITS)
    assert_allclose(verdict.data["margins"]["L2"]["disk"], L2, atol=ISSUE_DIGITS)
    assert all(verdict.data["stability"][name]["roots_outside"] == 0
               for name in ("denominator", "numerator", "joint"))
    assert not verdict.verified  # L1 breaks the 30 deg disk (0.5176) at both rates


def test_issue_numbers_are_not_with_the_transport_delay_on_top(valkyrie):
    """With the 1 ms as transport delay on top, L1 at 1 kHz is unstable (two roots out)."""
    verdict = verify_digital(valkyrie, HEADLINE, sampled_design(1000, 1.0, None,
                                                                DesignModel(1e-3)))
    assert verdict.data["stability"]["denominator"]["roots_outside"] == 2
    assert verdict.data["stability"]["denominator"]["spectral_radius"] > 1


@pytest.mark.slow
@pytest.mark.parametrize(("rate_hz", "velocity", "cutoff_hz"), [
    (1000, "backward", None), (2000, "tustin", None), (4000, "backward", None),
    (2000, "filtered", 300.0)])
def test_margins_agree_with_python_control(valkyrie, rate_hz, velocity, cutoff_hz):
    import control

    design = DesignModel(0.0, None if cutoff_hz is None else 2 * math.pi * cutoff_hz)
    loops = discrete_loops(valkyrie, HEADLINE, sampled_design(rate_hz, 0.0, velocity, design))
    for name in ("denominator", "numerator"):
        loop = loops[name]
        system = control.tf(_float_coefficients(loop.num), _float_coefficients(loop.den),
                            1 / rate_hz)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # python-control's own method notices
            gm, pm, sm, _wpc, wgc, _wms = control.stability_margins(system)
        ours = discrete_margins(loop)
        assert_allclose(ours.disk, sm, rtol=MARGIN_RTOL)
        assert_allclose(ours.phase_deg, pm, rtol=MARGIN_RTOL)
        assert_allclose(ours.crossover_rad_s, wgc, rtol=MARGIN_RTOL)
        if math.isfinite(ours.gain_db):
            assert_allclose(ours.gain_db, 20 * math.log10(gm), rtol=MARGIN_RTOL)


def test_disk_margin_is_the_minimum_on_a_dense_circle(valkyrie):
    """The exact minimum is no larger than any sampled |1 + L| and is attained there."""
    loop = discrete_loops(valkyrie, HEADLINE, sampled_design(1000, 1.0))["denominator"]
    margins = discrete_margins(loop)
    theta = np.linspace(1e-4, math.pi, 200_001)
    sampled = np.abs(1 + loop(np.exp(1j * theta)))
    assert margins.disk <= sampled.min() * (1 + 1e-12)
    assert_allclose(margins.disk, sampled.min(), rtol=1e-6)
    assert_allclose(margins.disk_at_rad_s, theta[sampled.argmin()] * 1000, rtol=1e-3)


def test_integer_delay_zoh_matches_c2d(valkyrie):
    import control

    sampled = sampled_design(1000, 2.0)
    pulse = pulse_transfer(valkyrie, sampled, "numerator")
    reference = control.c2d(control.tf([1.0], [valkyrie.Jm, valkyrie.Bm, valkyrie.Ks]),
                            1e-3, "zoh") * control.tf([1.0], [1.0, 0.0, 0.0], 1e-3)
    z = np.exp(1j * np.linspace(0.01, 3.1, 7))
    ours = np.polyval(pulse.num_m, z) / np.polyval(_float_coefficients(pulse.denominator()), z)
    expected = reference(z)
    assert_allclose(ours, expected, rtol=1e-9, atol=1e-9 * np.abs(expected).max())


@pytest.mark.parametrize("delta_fraction", [0.0, 0.3, 0.999])
def test_held_pair_is_the_quadrature_and_its_three_callers_agree(valkyrie, delta_fraction):
    """One fractional-delay ZOH (``held_pair``): its Gamma0, Gamma1 against quadrature of
    ``e^{As} B`` (independent of the Van Loan block); the identification model's frequency
    response and the test bench's step matrices are the same numbers."""
    from scipy.integrate import quad_vec
    from scipy.linalg import expm

    from synth.analysis.digital import held_pair, plant_model
    from synth.analysis.identify import pulse_response
    from synth.outputs.bench import _discrete

    Ts = 1e-3
    delta = delta_fraction * Ts
    A, B, _C_m, _C_s, _ = plant_model(valkyrie, "joint")
    Phi, full, gamma0, gamma1 = held_pair(A, B, Ts, delta)

    def integral(h):
        return quad_vec(lambda s: expm(A * s) @ B, 0.0, h, epsabs=1e-14, epsrel=1e-12)[0]

    assert_allclose(Phi, expm(A * Ts), rtol=1e-12, atol=1e-12)
    assert_allclose(full, integral(Ts), rtol=1e-9, atol=1e-14)
    assert_allclose(gamma0, integral(Ts - delta), rtol=1e-9, atol=1e-14)
    assert_allclose(gamma1, expm(A * (Ts - delta)) @ integral(delta), rtol=1e-9, atol=1e-14)
    assert_allclose(gamma0 + gamma1, full, rtol=1e-9, atol=1e-14)  # the hold splits Ts
    # the test bench's step matrices are held_pair's
    bench = _discrete(A, B, Ts, delta)
    for ours, theirs in zip((Phi, gamma1, gamma0, full), bench, strict=True):
        assert np.array_equal(ours, theirs)
    # the identification model (2 samples + delta of delay) is pulse_transfer's G_m, G_s
    freqs = np.array([1.0, 30.0, 200.0])
    delay_s = 2 * Ts + delta
    m, s_ = pulse_response(valkyrie, "free", delay_s, 1 / Ts, freqs)
    pulse = pulse_transfer(valkyrie, SampledDesign(1 / Ts, 0.0, "backward", delay_s),
                           "joint")
    z = np.exp(2j * np.pi * freqs * Ts)
    den = np.polyval(_float_coefficients(pulse.denominator()), z)
    assert_allclose(m, np.polyval(pulse.num_m, z) / den, rtol=1e-7)
    assert_allclose(s_, np.polyval(pulse.num_s, z) / den, rtol=1e-7)


@pytest.mark.parametrize("loop", ["denominator", "numerator", "joint"])
def test_fractional_delay_matches_a_twice_faster_zoh(valkyrie, loop):
    """Half a sample of delay at Ts is one whole sample at Ts/2 with each input held for
    two sub-steps: simulate that with python-control's c2d and compare the samples."""
    import control

    from synth.analysis.digital import plant_model

    A, B, C_m, C_s, _ = plant_model(valkyrie, loop)
    rate = 1000.0
    fine = control.c2d(control.ss(A, B.reshape(-1, 1), np.vstack([C_m, C_s]),
                                  np.zeros((2, 1))), 0.5 / rate, "zoh")
    u = np.random.default_rng(3).normal(size=40)
    u_fine = np.r_[0.0, np.repeat(u, 2)][:-1]  # one fine sample late, held two sub-steps
    response = control.forced_response(fine, U=u_fine)
    expected = response.outputs[:, ::2]
    pulse = pulse_transfer(valkyrie, sampled_design(rate, 0.5), loop)
    den = _float_coefficients(pulse.denominator())
    from scipy.signal import lfilter

    for row, num in enumerate((pulse.num_m, pulse.num_s)):
        padded = np.r_[np.zeros(len(den) - len(num)), num]
        assert_allclose(lfilter(padded, den, u), expected[row], rtol=1e-7,
                        atol=1e-9 * np.abs(expected[row]).max() + 1e-300)


@pytest.mark.slow
def test_converges_to_the_continuous_verdict(valkyrie):
    """d = 0, fs -> infinity: the digital disk margins approach the continuous ones at the
    O(Ts) rate of hold and backward difference (error halves per doubling), Richardson
    extrapolation lands on them, and stability agrees at every rate."""
    design = DesignModel(1e-3)
    continuous = verify(valkyrie, HEADLINE, design)
    rates = (4000, 8000, 16000)
    verdicts = [verify_digital(valkyrie, HEADLINE, sampled_design(fs, 0.0, None, design))
                for fs in rates]
    for label in ("L1", "L2"):
        target = continuous.data["margins"][label]["disk"]
        disks = [v.data["margins"][label]["disk"] for v in verdicts]
        errors = [target - d for d in disks]
        assert all(e > 0 for e in errors)
        assert_allclose(errors[1] / errors[0], 0.5, atol=0.05)
        assert_allclose(errors[2] / errors[1], 0.5, atol=0.05)
        assert_allclose(2 * disks[2] - disks[1], target, atol=2e-3)
    for verdict in verdicts:
        for name in ("denominator", "numerator", "joint"):
            assert verdict.data["stability"][name]["schur"] == (
                continuous.data["stability"][name]["rhp_roots"] == 0)


def test_verdict_converges_with_slack():
    """Gains with slack (Table I at 0.1 ms): at high rates every digital check's status
    equals the continuous counterpart's."""
    plant = Plant(Jm=0.44, Bm=17.9, Ks=1180.0, Jj=0.29)
    gains = Gains(69480.0, 1387.0, -41690.0, -1183.0)
    design = DesignModel(1e-4)
    continuous = verify(plant, gains, design)
    digital = verify_digital(plant, gains, sampled_design(40000, 0.0, None, design))
    by_name = {c.name: c.status for c in continuous.checks}
    pairs = {"digital denominator Schur stable": "design denominator stable",
             "digital numerator Schur stable": "design numerator stable",
             "digital joint Schur stable": "design joint stable",
             "digital margin L1: min |1 + L1(z)|": "margin L1: min |1 + L1|",
             "digital margin L2: min |1 + L2(z)|": "margin L2: min |1 + L2|",
             "joint port ψ at the equivalent delay (approximation)":
                 "design joint port ψ-relaxed phase"}
    for check in digital.checks:
        if check.name in pairs:
            assert check.status == by_name[pairs[check.name]], check.name
    slower = verify_digital(plant, gains, sampled_design(20000, 0.0, None, design))
    for label in ("L1", "L2"):
        target = continuous.data["margins"][label]["disk"]
        error_fast = abs(digital.data["margins"][label]["disk"] - target)
        error_slow = abs(slower.data["margins"][label]["disk"] - target)
        assert error_fast < 0.6 * error_slow


def test_estimators_are_the_textbook_difference_equations():
    Ts = 1e-3
    assert velocity_estimator(sampled_design(1000)).b == (1 / Ts, -1 / Ts)
    tustin = velocity_estimator(sampled_design(1000, 1.0, "tustin"))
    assert tustin.b == (2 / Ts, -2 / Ts) and tustin.a == (1.0, 1.0)
    wf = 2 * math.pi * 100
    filtered = velocity_estimator(sampled_design(1000, 1.0, None, DesignModel(0.0, wf)))
    # E(z) at z = e^{jw Ts} equals wf s/(s + wf) at the Tustin-warped s
    w = 300.0
    z = np.exp(1j * w * Ts)
    s = 2 / Ts * (z - 1) / (z + 1)
    value = (filtered.b[0] + filtered.b[1] / z) / (1 + filtered.a[1] / z)
    assert_allclose(value, wf * s / (s + wf), rtol=1e-12)


def test_equivalent_delay_is_stated(valkyrie):
    sampled = sampled_design(1000, 1.0, None, DesignModel(2e-4))
    assert_allclose(sampled.equivalent_delay_s, 2e-4 + 1.5e-3, rtol=1e-15)
    verdict = verify_digital(valkyrie, HEADLINE, sampled_design(2000, 1.0))
    loops = verdict.data["equivalent_delay"]["loops"]
    for label in ("L1", "L2"):
        assert 0 < loops[label]["hold_gain_error_at_crossover"] < 0.01
        assert math.isfinite(loops[label]["disk_error"])
    names = [c.name for c in verdict.checks]
    assert "joint port ψ at the equivalent delay (approximation)" in names


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"sample_rate_hz": 0.0}, "sample rate"),
    ({"sample_rate_hz": -1000.0}, "sample rate"),
    ({"sample_rate_hz": 1e9}, "sample rate"),
    ({"sample_rate_hz": math.inf}, "sample rate"),
    ({"sample_rate_hz": 1000.0, "compute_delay_samples": -1.0}, "computation delay"),
    ({"sample_rate_hz": 1000.0, "compute_delay_samples": 1e6}, "samples"),
    ({"sample_rate_hz": 1000.0, "delay_s": -1e-3}, "delay"),
    ({"sample_rate_hz": 1000.0, "delay_s": 10.0}, "samples"),
    ({"sample_rate_hz": 1000.0, "velocity": "central"}, "unknown velocity"),
    ({"sample_rate_hz": 1000.0, "velocity": "filtered"}, "needs a filter"),
    ({"sample_rate_hz": 400.0, "velocity": "filtered",
      "filter_cutoff_rad_s": 2 * math.pi * 200}, "twice the filter cutoff"),
    ({"sample_rate_hz": 1000.0, "velocity": "backward",
      "filter_cutoff_rad_s": 100.0}, "has no filter"),
])
def test_bad_sampled_designs_are_refused(kwargs, message):
    with pytest.raises(InputError, match=message):
        SampledDesign(**kwargs)


def test_tustin_estimator_hidden_mode_fails_exactly(valkyrie):
    """Two Tustin differentiators (one per encoder) leave a mode at z = -1 that the motor
    torque never sees: not asymptotically stable, whatever the margins."""
    tustin = verify_digital(valkyrie, HEADLINE, sampled_design(4000, 1.0, "tustin"))
    backward = verify_digital(valkyrie, HEADLINE, sampled_design(4000, 1.0, "backward"))
    name = "velocity estimator poles inside |z| = 1 (hidden mode)"
    status = {v: {c.name: c.status for c in verdict.checks}[name]
              for v, verdict in (("tustin", tustin), ("backward", backward))}
    assert status == {"tustin": "fail", "backward": "pass"}
    assert not tustin.verified and backward.verified


def _simulated_angles(plant, gains, loop, rate_hz, delay_samples, samples=60):
    """Motor angle samples of one loop simulated in continuous time by scipy's ODE solver
    with the firmware's sampling of th_m and th_s, backward differences and the held,
    delayed torque (zero before the first): independent of the expm discretisation."""
    from scipy.integrate import solve_ivp

    from synth.analysis.digital import plant_model

    A, B, C_m, C_s, _ = plant_model(plant, loop)
    Ts = 1 / rate_hz
    whole, delta = divmod(delay_samples * Ts, Ts)
    n = int(whole)
    x = np.zeros(len(A))
    x[0] = 1e-3
    torques, angles, previous, t = [], [], np.zeros(2), 0.0
    for k in range(samples):
        measured = np.array([C_m @ x, C_s @ x])  # th_m, th_s (0 when th_s is exogenous)
        angles.append(measured[0])
        v_m, v_s = (measured - previous) * rate_hz
        previous = measured
        torques.append(-(gains.K1 * measured[0] + gains.B1 * v_m) + gains.K2 * measured[1]
                       + gains.B2 * v_s)
        # over [k Ts, (k+1) Ts) the held torque is u[k-n-1] until k Ts + delta, then u[k-n]
        early = torques[k - n - 1] if k - n - 1 >= 0 else 0.0
        late = torques[k - n] if k - n >= 0 else 0.0
        for u, span in ((early, delta), (late, Ts - delta)):
            if span > 0:
                x = solve_ivp(lambda _t, state, u=u: A @ state + B * u, (t, t + span), x,
                              method="DOP853", rtol=1e-12, atol=1e-18).y[:, -1]
                t += span
    return np.array(angles)


@pytest.mark.parametrize(("loop", "rate_hz", "compute_delay", "transport_s"), [
    ("denominator", 1000, 1.5, 1e-3), ("denominator", 1000, 0.3, 1e-3),
    ("denominator", 2000, 2.7, 0.0), ("numerator", 1000, 1.0, 0.0),
    ("numerator", 2000, 0.4, 1e-4), ("joint", 1000, 1.0, 0.0), ("joint", 2000, 1.7, 1e-4)])
def test_characteristic_polynomial_matches_a_continuous_time_simulation(
        valkyrie, loop, rate_hz, compute_delay, transport_s):
    """The simulated free response obeys the recurrence of the loop's characteristic
    polynomial in z (fractional delays included), to the ODE solver's accuracy."""
    sampled = sampled_design(rate_hz, compute_delay, None, DesignModel(transport_s))
    c = np.array(_float_coefficients(
        discrete_loops(valkyrie, HEADLINE, sampled)[loop].characteristic))
    angles = _simulated_angles(valkyrie, HEADLINE, loop, rate_hz, sampled.delay_samples)
    order = len(c) - 1
    windows = np.lib.stride_tricks.sliding_window_view(angles, order + 1)[:, ::-1]
    residual = np.abs(windows @ c) / (np.abs(windows) @ np.abs(c))
    assert residual.max() < 1e-8
