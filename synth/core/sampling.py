"""The sampled-data controller's timing and its velocity estimator (paper Sec. V;
docs/theory.md §3): the loop rate, the computation and transport delay and the difference
equation that estimates both velocities. The digital verifier, the digital NLP rows, the
simulator, the C emitter and the problem-file parser all read these, so they live in the
core.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .errors import InputError
from .model import DesignModel

VELOCITY_ESTIMATORS = ("backward", "tustin", "filtered")
MAX_SAMPLE_RATE_HZ = 1e6  # beyond a real-time loop; also keeps z-polynomials well conditioned
MIN_SAMPLE_RATE_HZ = 1.0
MAX_DELAY_SAMPLES = 50  # d + T fs: the z-polynomials' degree grows with it (exact tests)


@dataclass(frozen=True)
class SampledDesign:
    """The digital controller's timing and velocity estimator.

    sample_rate_hz : loop rate fs [Hz].
    compute_delay_samples : d, samples from sampling to the torque update (real, >= 0).
    velocity : ``backward`` ``(1 - z^-1)/Ts``, ``tustin`` ``(2/Ts)(z - 1)/(z + 1)``, or
        ``filtered`` (Tustin of ``wf s / (s + wf)``, the design model's filtered derivative).
    delay_s : transport delay T [s] on top of the computation delay.
    filter_cutoff_rad_s : wf [rad/s] for ``filtered`` (required there, refused otherwise).
    """

    sample_rate_hz: float
    compute_delay_samples: float = 1.0
    velocity: str = "backward"
    delay_s: float = 0.0
    filter_cutoff_rad_s: float | None = None

    def __post_init__(self):
        fs, d = self.sample_rate_hz, self.compute_delay_samples
        if not (math.isfinite(fs) and MIN_SAMPLE_RATE_HZ <= fs <= MAX_SAMPLE_RATE_HZ):
            raise InputError(f"sample rate {fs!r} Hz must lie in [{MIN_SAMPLE_RATE_HZ:g} Hz, "
                             f"{MAX_SAMPLE_RATE_HZ:g} Hz]")
        if not (math.isfinite(d) and d >= 0):
            raise InputError(f"computation delay {d!r} samples must be non-negative and finite")
        if not (math.isfinite(self.delay_s) and self.delay_s >= 0):
            raise InputError(f"delay {self.delay_s!r} s must be non-negative and finite")
        if self.delay_samples > MAX_DELAY_SAMPLES:
            raise InputError(f"computation plus transport delay is {self.delay_samples:.4g} "
                             f"samples at {fs:g} Hz; at most {MAX_DELAY_SAMPLES} are supported")
        if self.velocity not in VELOCITY_ESTIMATORS:
            raise InputError(f"unknown velocity estimator {self.velocity!r}: use one of "
                             f"{', '.join(VELOCITY_ESTIMATORS)}")
        wf = self.filter_cutoff_rad_s
        if self.velocity == "filtered":
            if wf is None:
                raise InputError("velocity estimator 'filtered' needs a filter cutoff "
                                 "(--filter 200Hz)")
            if not (math.isfinite(wf) and wf > 0):
                raise InputError(f"filter cutoff {wf!r} rad/s must be positive")
            if wf / (2 * math.pi) >= fs / 2:
                raise InputError(f"sample rate {fs:g} Hz must exceed twice the filter cutoff "
                                 f"{wf / (2 * math.pi):.6g} Hz")
        elif wf is not None:
            raise InputError(f"velocity estimator {self.velocity!r} has no filter; a filter "
                             "cutoff needs --velocity filtered")

    @property
    def sample_period_s(self) -> float:
        return 1.0 / self.sample_rate_hz

    @property
    def delay_samples(self) -> float:
        """Total delay ``d + T fs`` from sampling to the torque update [samples]."""
        return self.compute_delay_samples + self.delay_s * self.sample_rate_hz

    @property
    def equivalent_delay_s(self) -> float:
        """Continuous equivalent of hold and computation, ``T + (d + 1/2) Ts`` [s]."""
        return self.delay_s + (self.compute_delay_samples + 0.5) * self.sample_period_s

    @property
    def estimator(self) -> Estimator:
        """The velocity estimator's difference equation (:func:`velocity_estimator`)."""
        return velocity_estimator(self)

    def continuous_equivalent(self) -> DesignModel:
        """The design model (eqs. 4-6) with the equivalent delay: an approximation."""
        return DesignModel(self.equivalent_delay_s, self.filter_cutoff_rad_s)


def sampled_design(sample_rate_hz: float, compute_delay_samples: float = 1.0,
                   velocity: str | None = None, design: DesignModel | None = None
                   ) -> SampledDesign:
    """A :class:`SampledDesign` on top of a continuous design model (its delay and filter).

    ``velocity`` defaults to ``filtered`` when the design model has a filter cutoff,
    else ``backward``.
    """
    design = design or DesignModel()
    wf = design.filter_cutoff_rad_s
    if velocity is None:
        velocity = "backward" if wf is None else "filtered"
    return SampledDesign(sample_rate_hz, compute_delay_samples, velocity, design.delay_s, wf)


@dataclass(frozen=True)
class Estimator:
    """``v[k] = sum_i b[i] th[k-i] - sum_{i>=1} a[i] v[k-i]`` (``a[0] = 1``).

    That is ``E(z) = b(z) / a(z)`` in powers of ``z^-1``; ``b`` in 1/s.
    """

    b: tuple[float, ...]
    a: tuple[float, ...]


def velocity_estimator(sampled: SampledDesign) -> Estimator:
    """Difference-equation coefficients of the velocity estimator the firmware runs: the one
    place an estimator is defined (the verifier, the NLP rows, the simulator and the C
    emitter all read it)."""
    Ts = sampled.sample_period_s
    if sampled.velocity == "backward":
        return Estimator((1 / Ts, -1 / Ts), (1.0,))
    if sampled.velocity == "tustin":
        return Estimator((2 / Ts, -2 / Ts), (1.0, 1.0))
    from scipy.signal import bilinear

    wf = sampled.filter_cutoff_rad_s
    b, a = bilinear([wf, 0.0], [1.0, wf], fs=sampled.sample_rate_hz)
    return Estimator((float(b[0] / a[0]), float(b[1] / a[0])), (1.0, float(a[1] / a[0])))


VelocityEstimator = Estimator  # the former name
