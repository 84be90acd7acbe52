"""Synthesis for the digital loop (issue 9, item 3): the optimiser of ``optimize.py`` with
the margins of the *discrete* loops ``L1(z)``, ``L2(z)`` on the unit circle and the
sampled-data verdict in its exchange method.

At a fixed ``z = e^{jωTs}`` the digital loops are affine in the gains,
``L1 = (K1 + B1 E(z)) G_den(z)`` and ``L2 = (K1 + K2 + (B1 + B2) E(z)) G_num(z)``
(``G`` the exact ZOH pulse transfer functions with the delays, ``E`` the velocity
estimator; :mod:`synth.analysis.digital`), so they replace the continuous ``L1``, ``L2`` rows of
the CasADi NLP unchanged in form. The characteristic polynomials in ``z`` of the three
loops are affine in the gains too; their Schur–Cohn reflection coefficients ``k`` enter
the NLP as ``1 - k^2 > 0`` (discrete stability, as the Routh rows do for the nominal joint
quartic). The joint disk ``|1 + L3| >= r`` (a required ``--joint-margin``, or the
optimiser's own guard of the joint's stability) is the digital joint loop's
(:func:`synth.analysis.digital.digital_joint_loop`): ``|chi_J(z)|^2 >= r^2 |c z^2 chi_D(z)|^2``
on the grid, both affine in the gains. The design ψ certificate's rows are the
sampled-data joint port's fundamental (:func:`synth.analysis.digital.fundamental_forms`,
affine in the gains over affine in the gains, like the design model's), as the digital
verdict checks ψ; the nominal checks and Theorem 3 stay on the continuous model at the
equivalent delay ``T + (d + 1/2) Ts``. Every candidate is checked by the exact digital
verdict; only a verified one is reported.
"""

from __future__ import annotations

import numpy as np

from ..analysis.digital import (
    LOOPS,
    SampledDesign,
    digital_loop_forms,
    fundamental_forms,
    joint_loop_scale,
    pulse_transfer,
    sampled_verdict,
    velocity_estimator,
    verify_digital,
)
from ..analysis.verify import verify
from ..core import exact
from ..core.model import DesignModel, Gains, Plant
from ..core.requirements import Requirements
from . import formulation
from .exchange import formulation_for
from .formulation import Formulation


class DigitalLoops:
    """The digital ``L1``, ``L2`` rows of the NLP and the sampled-data verifier: the
    engine's (:class:`synth.synthesis.exchange.Loops`) one-plant digital implementation.
    The NLP's plant is the continuous model at the equivalent delay (its scaling, starts,
    nominal rows and Theorem 3), with one slot more than the grid (the roll-off row off)."""

    def __init__(self, plant: Plant, design: DesignModel, requirements: Requirements,
                 sampled: SampledDesign, verbose: bool = False):
        self.plant, self.design, self.requirements, self.sampled = (plant, design,
                                                                     requirements, sampled)
        self.equivalent = sampled.continuous_equivalent()
        self.pulses = {name: pulse_transfer(plant, sampled, name) for name in LOOPS}
        self.estimator = velocity_estimator(sampled)
        self.schur_forms = tuple(self._characteristic_form(name) for name in LOOPS)
        self.joint_scale = float(joint_loop_scale(plant, sampled))
        self.verbose = verbose
        self.with_wc = requirements.certificate == "theorem3"

    # the engine's interface (synth.synthesis.exchange.Loops)
    def initial_grids(self) -> list[np.ndarray]:
        return [formulation.initial_grid(self.plant, self.equivalent)]

    def formulation(self, grids: list[np.ndarray]) -> Formulation:
        return formulation_for(self.plant, self.equivalent, self.requirements.certificate,
                               grids[0].size + 1, self.verbose, False, self.schur_forms, True)

    def parameters(self, form: Formulation, grids: list[np.ndarray], psi: float,
                   alpha: float, joint_disk: float, target: float) -> np.ndarray:
        grid = grids[0]
        return self.digital_parameters(form, grid,
                                       form.parameters(grid, psi, alpha, joint_disk, target))

    def verdicts(self, gains: Gains, wc: float | None, x: np.ndarray) -> list:
        return [self.verify(gains, wc)]

    def judge(self, gains: Gains, wc: float | None):
        return self.verify(gains, wc)

    def scenario_verdicts(self, judged) -> list:
        return [judged]

    def _characteristic_form(self, name: str) -> tuple:
        """``(c0, C)``: the loop's characteristic polynomial in ``z`` is
        ``c0 + C @ [K1, B1, K2, B2]`` (highest power first; hashable for the build cache)."""
        pulse = self.pulses[name]
        width = max(len(self.estimator.a), len(self.estimator.b))
        a = np.r_[self.estimator.a, np.zeros(width - len(self.estimator.a))]
        b = np.r_[self.estimator.b, np.zeros(width - len(self.estimator.b))]
        den = [exact.to_float(c) for c in reversed(pulse.denominator().coeffs())]
        columns = [np.polymul(a, pulse.num_m), np.polymul(b, pulse.num_m),
                   -np.polymul(a, pulse.num_s), -np.polymul(b, pulse.num_s)]
        c0 = np.polymul(a, den)
        C = np.zeros((len(c0), 4))
        for g, column in enumerate(columns):
            C[len(c0) - len(column):, g] = column
        return tuple(c0), tuple(map(tuple, C))

    def forms(self, omega: np.ndarray) -> dict[str, np.ndarray]:
        """``A`` with ``L = A @ [K1, B1, K2, B2]`` at each ``omega`` [rad/s]
        (:func:`synth.analysis.digital.digital_loop_forms`)."""
        return digital_loop_forms(self.plant, self.sampled, omega)

    def joint_forms(self, omega: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """``(a0, A)`` of ``chi_J(z)`` and ``c z^2 chi_D(z)`` at each ``omega`` [rad/s], each
        ``a0 + A @ [K1, B1, K2, B2]``, scaled alike per frequency (``|1 + L3|`` unchanged)."""
        z = np.exp(1j * omega * self.sampled.sample_period_s)
        forms = {}
        for family, name, factor in (("joint", "joint", np.ones_like(z)),
                                     ("den", "denominator", self.joint_scale * z**2)):
            c0, C = self.schur_forms[LOOPS.index(name)]
            columns = np.array(C).T  # one polynomial in z per gain
            forms[family] = (factor * np.polyval(c0, z),
                             factor[:, None] * np.stack([np.polyval(c, z) for c in columns],
                                                        axis=1))
        a0, A = forms["den"]
        scale = np.maximum(np.abs(a0), np.abs(A).max(axis=1))
        return {k: (a0 / scale, A / scale[:, None]) for k, (a0, A) in forms.items()}

    def digital_parameters(self, form: Formulation, grid: np.ndarray,
                           parameters: np.ndarray, scenario: int = 0) -> np.ndarray:
        """``parameters`` with the L1, L2 rows replaced by the digital loops' (slots past
        the grid hold ``L = 0``, so the top-of-grid roll-off row is inactive) and the
        digital joint loop's forms in the last block (slots past the grid repeat its last
        frequency); ``scenario``: the formulation's scenario these loops are (robust
        digital synthesis)."""
        slots, forms, joint = form.slots, {}, {}
        padded = np.concatenate([grid, np.full(slots - grid.size, grid[-1])])
        if form.digital_joint:
            joint = self.joint_forms(padded)
        if self.requirements.certificate == "design":  # ψ of the sampled-data fundamental
            for family, (a0, A) in zip(("num", "joint"),
                                       fundamental_forms(self.plant, self.sampled, padded),
                                       strict=True):
                scale = np.maximum(np.abs(a0), np.abs(A).max(axis=1))  # phase unchanged
                forms[family] = (a0 / scale, A / scale[:, None])
        loops = self.forms(grid)
        for name in ("L1", "L2"):  # 1 + L with L = A @ gains: a0 = 1
            A = np.zeros((slots, 4), dtype=complex)
            A[:grid.size] = loops[name]
            forms[name] = (np.ones(slots), A)
        return form.with_forms(parameters, forms, joint, scenario)

    def verify(self, gains: Gains, certificate_frequency: float | None = None):
        return member_verdict(self.plant, self.design, self.sampled, self.requirements, gains,
                              certificate_frequency)


def member_verdict(plant: Plant, design: DesignModel, sampled: SampledDesign,
                   requirements: Requirements, gains: Gains,
                   certificate_frequency: float | None = None):
    """The sampled-data verdict (:func:`synth.analysis.digital.sampled_verdict`) of the digital
    controller ``sampled`` on ``plant``: the continuous model at the equivalent delay beside
    the exact digital verdict. Picklable arguments: a process pool's task too."""
    continuous = verify(plant, gains, sampled.continuous_equivalent(), requirements,
                        certificate_frequency)
    digital = verify_digital(plant, gains, sampled, requirements)
    return sampled_verdict(continuous, digital, design)
