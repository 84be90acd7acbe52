"""The paper's theorems and formulas as small functions (docs/theory.md §4, §5, §7, §9).

Theorem 3 is implemented in the corrected form of docs/theory.md §5: the division-free
``g(wc) >= 0`` (erratum a), strict (11)-(12) (b), the magnitude condition with
``sin psi`` (c) on every ``w >= wc`` (d), and the joint-port Hurwitz check (e).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import flint
import numpy as np
from scipy.optimize import brentq

from ..core import exact
from ..core.model import Gains, Plant, denominator, joint_characteristic, numerator


def phase_polynomial_g(plant: Plant, gains: Gains, omega) -> np.ndarray:
    """``g(w) = (Bm + B1)(Ks + K2) - B2 K1 + B2 Jm w^2`` (docs/theory.md §5).

    ``Im[N(jw) conj D(jw)] = -w g(w)``: the actuator-port phase is in ``[-pi, 0]`` iff g >= 0.
    """
    w = np.asarray(omega, dtype=float)
    return ((plant.Bm + gains.B1) * (plant.Ks + gains.K2) - gains.B2 * gains.K1
            + gains.B2 * plant.Jm * w**2)


def theorem1_passive(plant: Plant, gains: Gains) -> bool:
    """Theorem 1 (eq. 10): the nominal actuator port is passive iff
    ``K1 >= 0, B1 >= -Bm, B2 >= 0, K2 >= -Ks + B2 K1 / (Bm + B1)``.

    The last condition is used division-free, ``(Bm + B1)(Ks + K2) - B2 K1 >= 0``, which
    also covers the paper's special case ``Bm + B1 = 0``.
    """
    return bool(gains.K1 >= 0 and gains.B1 >= -plant.Bm and gains.B2 >= 0
                and phase_polynomial_g(plant, gains, 0.0) >= 0)


def theorem2_necessary(plant: Plant, gains: Gains) -> bool:
    """Theorem 2 (eq. 13): with any delay, actuator-port passivity needs
    ``B2 = 0, K2 = 0, |B1| <= Bm``."""
    return bool(gains.B2 == 0 and gains.K2 == 0 and abs(gains.B1) <= plant.Bm)


def passive_band(plant: Plant, gains: Gains) -> list[tuple[float, float]]:
    """Frequency intervals [rad/s] on which the nominal actuator-port phase is in
    ``[-pi, 0]`` (where ``g(w) >= 0``). ``g`` is linear in ``w^2``, so there is at most one edge.
    """
    g0 = float(phase_polynomial_g(plant, gains, 0.0))
    slope = gains.B2 * plant.Jm
    if slope == 0:
        return [(0.0, math.inf)] if g0 >= 0 else []
    edge_squared = -g0 / slope
    edge = math.sqrt(edge_squared) if edge_squared > 0 else 0.0
    if slope < 0:
        return [(0.0, edge)] if g0 >= 0 else []
    return [(0.0, math.inf)] if g0 >= 0 else [(edge, math.inf)]


def strict_conditions(plant: Plant, gains: Gains) -> dict[str, float]:
    """The four quantities of (11) and (12), which Theorem 3 needs strictly positive."""
    return {
        "Bm + B1": plant.Bm + gains.B1,
        "K1": gains.K1,
        "Bm + B1 + B2": plant.Bm + gains.B1 + gains.B2,
        "Ks + K1 + K2": plant.Ks + gains.K1 + gains.K2,
    }


def _squared_magnitude_in_u(coefficients: np.ndarray) -> list:
    """``|a(jw)|^2`` of a quadratic ``a`` as exact coefficients in ``u = w^2`` (highest first)."""
    a, b, c = exact.to_rational(coefficients)
    return [a * a, b * b - 2 * a * c, c * c]


def _q_polynomial(plant: Plant, gains: Gains, sin_psi: flint.fmpq) -> flint.fmpq_poly:
    """``q(u) = (Jj sin psi)^2 u^2 |N|^2 - Ks^2 |D|^2`` of docs/theory.md §5(c), exactly."""
    n2 = exact.rational_poly(_squared_magnitude_in_u(numerator(plant, gains)))
    d2 = exact.rational_poly(_squared_magnitude_in_u(denominator(plant, gains)))
    jj, ks = exact.to_rational([plant.Jj, plant.Ks])
    u2 = flint.fmpq_poly([0, 0, 1])
    return (jj * sin_psi) ** 2 * u2 * n2 - ks**2 * d2


def theorem3_psi_required(plant: Plant, gains: Gains, wc: float) -> float:
    """Smallest ψ [rad] for which condition (19), corrected, holds on all ``w >= wc``.

    ``sin psi >= max_{w >= wc} Ks |D(jw)| / (Jj w^2 |N(jw)|)``; ``inf`` when the max exceeds 1.
    """
    if math.isinf(wc):
        return 0.0
    if wc <= 0:
        return math.inf  # at w = 0 the inertia term vanishes: (19) cannot hold
    n2 = np.poly1d([float(c) for c in _squared_magnitude_in_u(numerator(plant, gains))])
    d2 = np.poly1d([float(c) for c in _squared_magnitude_in_u(denominator(plant, gains))])
    u2n2 = np.poly1d([1.0, 0.0, 0.0]) * n2
    ratio_derivative = d2.deriv() * u2n2 - d2 * u2n2.deriv()
    candidates = [wc**2] + [r.real for r in ratio_derivative.roots
                            if abs(r.imag) <= 1e-9 * abs(r) and r.real > wc**2]
    worst = max(plant.Ks**2 * d2(u) / (plant.Jj**2 * u2n2(u)) for u in candidates)
    worst = math.sqrt(worst)
    return math.asin(worst) if worst <= 1 else math.inf


@dataclass
class Theorem3Result:
    """Outcome of the corrected Theorem 3 at certificate frequency ``wc`` [rad/s]."""

    wc: float
    psi: float
    conditions: dict[str, bool] = field(default_factory=dict)
    psi_required: float = math.inf

    @property
    def passed(self) -> bool:
        return all(self.conditions.values())


def default_certificate_frequency(plant: Plant, gains: Gains) -> float:
    """The best ``wc``: the passive-band edge (the largest ``wc`` with ``g(wc) >= 0``)."""
    band = passive_band(plant, gains)
    if not band or band[0][0] > 0:
        return 0.0
    return band[0][1]


def theorem3(plant: Plant, gains: Gains, psi: float, wc: float | None = None) -> Theorem3Result:
    """Corrected Theorem 3 (docs/theory.md §5): sufficient for nominal ψ-relaxed-phase
    passivity at the joint port. Each condition is decided in exact arithmetic.
    """
    if wc is None:
        wc = default_certificate_frequency(plant, gains)
    result = Theorem3Result(wc=wc, psi=psi)
    strict = strict_conditions(plant, gains)
    for name, value in strict.items():
        result.conditions[f"{name} > 0 (11, 12)"] = value > 0
    result.conditions["g(0) >= 0"] = bool(phase_polynomial_g(plant, gains, 0.0) >= 0)
    if math.isinf(wc):
        result.conditions["g(wc) >= 0"] = gains.B2 >= 0
        result.conditions["q(w) >= 0 for w >= wc (19, corrected)"] = True
    else:
        wc_exact = exact.to_rational([wc])[0]
        g = exact.rational_poly(_g_coefficients(plant, gains))
        result.conditions["g(wc) >= 0"] = bool(g(wc_exact * wc_exact) >= 0)
        sin_lo, _ = exact.rational_enclosure(flint.arb(exact.to_rational([psi])[0]).sin())
        q = _q_polynomial(plant, gains, sin_lo)
        result.conditions["q(w) >= 0 for w >= wc (19, corrected)"] = exact.nonnegative_beyond(
            q, wc_exact * wc_exact)
    result.conditions["joint port Hurwitz"] = exact.routh_hurwitz(
        joint_characteristic(plant, gains)).hurwitz
    result.psi_required = theorem3_psi_required(plant, gains, wc)
    return result


def _g_coefficients(plant: Plant, gains: Gains) -> list:
    """``g`` as exact coefficients in ``u = w^2``: ``B2 Jm u + (Bm+B1)(Ks+K2) - B2 K1``."""
    jm, bm, ks = exact.to_rational([plant.Jm, plant.Bm, plant.Ks])
    k1, b1, k2, b2 = exact.to_rational([gains.K1, gains.B1, gains.K2, gains.B2])
    return [b2 * jm, (bm + b1) * (ks + k2) - b2 * k1]


def efficiency(psi: float) -> float:
    """Proposition 3 (eq. 18): bound on the spring-mode regenerative efficiency
    ``eta(psi) = (2 cos psi - pi sin psi) / |2 cos psi + pi sin psi|``."""
    return (2 * math.cos(psi) - math.pi * math.sin(psi)) / abs(
        2 * math.cos(psi) + math.pi * math.sin(psi))


def psi_from_efficiency(eta: float) -> float:
    """Inverse of :func:`efficiency` on ``psi in [0, pi/2]`` (eta from 1 down to -1)."""
    from ..core.errors import InputError

    if not (-1.0 <= eta <= 1.0):
        raise InputError(f"efficiency {eta!r} must lie in [-1, 1] (Proposition 3)")
    if eta == 1.0:
        return 0.0
    if eta == -1.0:
        return math.pi / 2
    return brentq(lambda psi: efficiency(psi) - eta, 0.0, math.pi / 2, xtol=1e-15)


def friction_sensitivity(plant: Plant, gains: Gains):
    """Remark 1 (eq. 8): ``e_tau / tau_f = -Ks / N(s)`` (no delay, no filter), a
    python-control ``TransferFunction``; friction is attenuated when ``K1 + K2 > 0``."""
    import control

    return control.tf([-plant.Ks], numerator(plant, gains))


def feedforward_polynomials(plant: Plant, gains: Gains) -> tuple[np.ndarray, np.ndarray]:
    """Eq. (7): feed-forward motor torque ``tau_ff = a(s) th_j^d + b(s) tau_j^d`` with
    ``a = (Ks D + Jj s^2 N) / Ks`` and ``b = N / Ks`` (highest power first)."""
    return (joint_characteristic(plant, gains) / plant.Ks, numerator(plant, gains) / plant.Ks)
