"""Time-domain cross-check of the digital verdict's ψ (issue 9, item 2).

The digital verifier requires ψ of the closed form of the sampled-data fundamental
(:func:`~synth.analysis.digital.fundamental_joint_admittance`) and shows, for comparison,
the equivalent-delay approximation: the design model with the hold and the computation replaced by
the equivalent delay ``T + (d + 1/2) Ts`` (:func:`synth.analysis.digital.verify_digital`),
with its error against the fundamental. Here both are checked in time:
:func:`~synth.outputs.simulate.simulate` runs the sampled-data closed loop — the plant
discretised exactly, the firmware's controller step
(:class:`~synth.analysis.digital.DigitalController`: the verified velocity estimator and
gains), the zero-order hold and the computation and transport delay — with the joint
angle prescribed, ``th_j = a sin(w t)``, and records the port torque
``Jj th_j'' + Ks th_s``.

After the transient (the clamped-joint closed loop's modes decay by ``SETTLE`` over
``log(SETTLE) / log(rho)`` samples, ``rho`` its spectral radius), the fundamentals of
``th_j`` and of the port torque are projected out over a window of whole periods that is
also a whole number of samples, ``w = 2 pi n / (M Ts)``: the aliased components of the
sampled-data response (at ``+-w + k 2 pi / Ts``) then integrate to zero, up to those at
multiples of the simulation's own rate ``STEPS_PER_SAMPLE / Ts``. Their ratio is the
phase of the sampled-data admittance at the fundamental, which is what the ψ condition
(docs/theory.md §6) speaks about; the aliased components are not part of it. The projection
over the window before gives the transient residual.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from ..analysis.digital import (
    SampledDesign,
    discrete_loops,
    fundamental_joint_admittance,
    psi_needed,
    verify_digital,
)
from ..core import exact
from ..core.errors import InputError
from ..core.model import Gains, Plant, joint_response
from .simulate import Hardware, Scenario, simulate

SPREAD = (0.8, 0.9, 1.0, 1.1, 1.25)  # measured frequencies, relative to each worst one
STEPS_PER_SAMPLE = 8  # simulation steps per controller sample
SETTLE = 1e-9  # transient left when the projection starts (relative)
MIN_WINDOW_SAMPLES = 20  # the projection window spans at least this many samples
AMPLITUDE_RAD = 1e-3  # the prescribed joint motion (linear model: any amplitude)


@dataclass
class PsiCrossCheck:
    """Measured phase of the sampled-data joint-port admittance beside the approximation's.

    ``psi_measured`` is the largest ψ needed at the measured frequencies (a lower bound of
    the continuum's); ``psi_approximation`` the verifier's at the equivalent delay (over
    all frequencies) and ``stated_error_rad`` the error the verdict states for it;
    ``bounded``: the measurement needs no more than the approximation plus its stated
    error, ``psi_measured <= psi_approximation + max(stated_error_rad, 0)``.
    """

    frequencies_rad_s: np.ndarray
    measured_phase_rad: np.ndarray
    approximation_phase_rad: np.ndarray
    closed_form_phase_rad: np.ndarray
    transient_residual: np.ndarray
    psi_measured: float
    psi_measured_at_rad_s: float
    psi_approximation: float
    stated_error_rad: float
    seconds: float

    @property
    def phase_difference_rad(self) -> np.ndarray:
        """``angle(Y_measured / Y_equivalent-delay)`` at each frequency [rad]."""
        return np.angle(np.exp(1j * (self.measured_phase_rad - self.approximation_phase_rad)))

    @property
    def largest_difference(self) -> tuple[float, float]:
        """(largest ``|phase difference|`` [rad], where [rad/s])."""
        index = int(np.argmax(np.abs(self.phase_difference_rad)))
        return float(abs(self.phase_difference_rad[index])), float(self.frequencies_rad_s[index])

    @property
    def bounded(self) -> bool:
        return self.psi_measured <= self.psi_approximation + max(self.stated_error_rad, 0.0)

    def to_dict(self) -> dict:
        largest, where = self.largest_difference
        return {"method": "time domain: synth simulate, the verified firmware, prescribed "
                          "joint motion, fundamental projected over whole periods",
                "frequencies_rad_s": self.frequencies_rad_s.tolist(),
                "measured_phase_rad": self.measured_phase_rad.tolist(),
                "approximation_phase_rad": self.approximation_phase_rad.tolist(),
                "closed_form_phase_rad": self.closed_form_phase_rad.tolist(),
                "transient_residual": self.transient_residual.tolist(),
                "psi_measured": self.psi_measured,
                "psi_measured_at_rad_s": self.psi_measured_at_rad_s,
                "psi_approximation": self.psi_approximation,
                "stated_error_rad": self.stated_error_rad,
                "largest_phase_difference_rad": largest,
                "largest_phase_difference_at_rad_s": where,
                "bounded_by_stated_error": self.bounded, "seconds": self.seconds}


def measured_admittance(plant: Plant, gains: Gains, sampled: SampledDesign,
                        omega_rad_s: float, settle_samples: int) -> tuple[float, complex, float]:
    """(the frequency used [rad/s], the measured fundamental ``Y`` [rad/Nm], the transient
    residual): one simulation with the joint driven at about ``omega_rad_s``."""
    Ts = sampled.sample_period_s
    periods = max(1, math.ceil(MIN_WINDOW_SAMPLES * Ts * omega_rad_s / (2 * math.pi)))
    samples = max(MIN_WINDOW_SAMPLES, round(2 * math.pi * periods / (omega_rad_s * Ts)))
    w = 2 * math.pi * periods / (samples * Ts)  # whole periods in whole samples
    window = samples * STEPS_PER_SAMPLE
    total = (math.ceil(settle_samples / samples) + 2) * window
    h = Ts / STEPS_PER_SAMPLE
    scenario = Scenario("motion", duration_s=total * h, step_s=h, motion_frequency_rad_s=w,
                        motion_amplitude_rad=AMPLITUDE_RAD)
    signals = simulate(plant, gains, sampled.continuous_equivalent(), scenario,
                       Hardware(digital=sampled)).signals
    t, angle, torque = (signals[k][:total] for k in ("time_s", "joint_angle_rad",
                                                      "port_torque_nm"))
    phasor = np.exp(-1j * w * t)

    def admittance(part: slice) -> complex:
        return complex(np.sum(angle[part] * phasor[part]) / np.sum(torque[part] * phasor[part]))

    last, before = admittance(slice(total - window, total)), admittance(
        slice(total - 2 * window, total - window))
    return w, last, abs(last / before - 1)


def cross_check_psi(plant: Plant, gains: Gains, sampled: SampledDesign,
                    digital_data: dict | None = None) -> PsiCrossCheck:
    """Measure the sampled-data joint-port phase near the worst frequencies of the
    approximation and of the closed form (``SPREAD`` around each; module docstring).

    ``digital_data``: the digital verdict's ``data`` (its ``design_equivalent`` entry),
    else the verifier runs here. Needs the clamped-joint closed loop Schur stable (else
    there is no steady state to measure: :class:`~synth.core.errors.InputError`).
    """
    start = time.perf_counter()
    if digital_data is None:
        digital_data = verify_digital(plant, gains, sampled).data
    stated = digital_data["design_equivalent"]
    coefficients = [exact.to_float(c) for c in reversed(
        discrete_loops(plant, gains, sampled)["numerator"].characteristic.coeffs())]
    radius = float(np.max(np.abs(np.roots(coefficients))))
    if not radius < 1:
        raise InputError(f"the clamped-joint digital loop is not Schur stable (max |z| = "
                         f"{radius:.6g}): no steady state for the ψ cross-check")
    settle = math.ceil(math.log(SETTLE) / math.log(radius)) if radius > 0 else 1
    centres = {stated["worst_rad_s"], stated["fundamental_worst_rad_s"]}
    nyquist = math.pi / sampled.sample_period_s
    targets = sorted({min(c * f, 0.95 * nyquist) for c in centres for f in SPREAD})
    measured = [measured_admittance(plant, gains, sampled, w, settle) for w in targets]
    w = np.array([m[0] for m in measured])
    Y = np.array([m[1] for m in measured])
    phase = np.angle(Y)
    need = psi_needed(phase)
    index = int(np.argmax(need))
    return PsiCrossCheck(
        w, phase, np.angle(joint_response(plant, gains, sampled.continuous_equivalent(), w)),
        np.angle(fundamental_joint_admittance(plant, gains, sampled, w)),
        np.array([m[2] for m in measured]), float(need[index]), float(w[index]),
        stated["psi_required"], stated["approximation_error_rad"],
        time.perf_counter() - start)


def format_cross_check(check: PsiCrossCheck) -> str:
    """Two lines for ``synth verify --sample-rate … --cross-check``."""
    largest, where = check.largest_difference
    verdict = ("within the stated error" if check.bounded else
               "MORE than the approximation plus its stated error")
    return (f"ψ cross-check (time domain, {check.frequencies_rad_s.size} frequencies "
            f"{check.frequencies_rad_s.min():.4g}-{check.frequencies_rad_s.max():.4g} rad/s, "
            f"{check.seconds:.2f} s): the sampled-data fundamental needs ψ >= "
            f"{check.psi_measured:.4g} rad (at {check.psi_measured_at_rad_s:.5g} rad/s); the "
            f"approximation {check.psi_approximation:.4g} rad, stated error "
            f"{check.stated_error_rad:+.2g} rad: {verdict}\n"
            f"largest phase difference measured vs. equivalent delay {largest:.3g} rad at "
            f"{where:.5g} rad/s; transient residual <= {check.transient_residual.max():.1g}")
