"""The SEA plant, the FSF gains and the design model (paper eqs. 1-6, docs/theory.md §1-3).

Polynomials are numpy coefficient arrays, highest power first (``numpy.polyval``
order). The design model's characteristic functions are retarded quasi-polynomials
``P(s) + exp(-s T) C(s)`` with ``deg C < deg P`` (docs/theory.md §2).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from .errors import InputError
from .limits import CUTOFF_RANGE, DELAY_RANGE, PLANT_RANGE, check_gain, check_magnitude


@dataclass(frozen=True)
class Plant:
    """SEA parameters reflected to the output side (paper eq. 1, Table I).

    Parameters
    ----------
    Jm : float
        Motor inertia [kg m^2], positive.
    Bm : float
        Motor viscous damping [Nm s/rad], non-negative.
    Ks : float
        Series spring stiffness [Nm/rad], positive.
    Jj : float
        Modelled joint (load) inertia [kg m^2], positive.

    Raises
    ------
    InputError
        A value that is not finite, has the wrong sign or lies outside the supported
        range (:mod:`synth.core.limits`).
    """

    Jm: float
    Bm: float
    Ks: float
    Jj: float

    def __post_init__(self):
        for name in ("Jm", "Ks", "Jj"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise InputError(f"plant {name} = {value!r} must be positive and finite")
        if not (math.isfinite(self.Bm) and self.Bm >= 0):
            raise InputError(f"plant Bm = {self.Bm!r} must be non-negative and finite")
        for name, unit in (("Jm", "kg m^2"), ("Bm", "Nm s/rad"), ("Ks", "Nm/rad"),
                           ("Jj", "kg m^2")):
            check_magnitude(f"plant {name}", getattr(self, name), unit, PLANT_RANGE,
                            zero_allowed=name == "Bm")


@dataclass(frozen=True)
class Gains:
    """FSF gains of eq. (2): ``tau_m = -(K1 + B1 s) th_m + (K2 + B2 s) th_s``.

    Parameters
    ----------
    K1 : float
        Motor-angle stiffness gain [Nm/rad].
    B1 : float
        Motor-velocity damping gain [Nm s/rad].
    K2 : float
        Spring-deflection gain [Nm/rad] (negative in a design stiffer than the spring).
    B2 : float
        Spring-deflection-rate gain [Nm s/rad].
    """

    K1: float
    B1: float
    K2: float
    B2: float

    def __post_init__(self):
        for name in ("K1", "B1", "K2", "B2"):
            check_gain(name, getattr(self, name))

    def as_dict(self) -> dict[str, float]:
        return {"K1": self.K1, "B1": self.B1, "K2": self.K2, "B2": self.B2}


@dataclass(frozen=True)
class DesignModel:
    """Design-model additions of eqs. (4)-(6): motor-torque delay and derivative filter
    (docs/theory.md §2).

    Parameters
    ----------
    delay_s : float, default 0
        Transport delay ``T`` of the motor torque [s] (0: none).
    filter_cutoff_rad_s : float or None, default None
        Cutoff ``wf`` of the derivative filter ``F(s) = wf / (s + wf)`` on both velocity
        terms [rad/s] (None: no filter, ``F = 1``).
    """

    delay_s: float = 0.0
    filter_cutoff_rad_s: float | None = None

    def __post_init__(self):
        if not (math.isfinite(self.delay_s) and self.delay_s >= 0):
            raise InputError(f"delay {self.delay_s!r} s must be non-negative and finite")
        wf = self.filter_cutoff_rad_s
        if wf is not None and not (math.isfinite(wf) and wf > 0):
            raise InputError(f"filter cutoff {wf!r} rad/s must be positive (or no filter)")
        check_magnitude("delay", self.delay_s, "s", DELAY_RANGE, zero_allowed=True)
        if wf is not None:
            check_magnitude("filter cutoff", wf, "rad/s", CUTOFF_RANGE)

    @property
    def is_nominal(self) -> bool:
        return self.delay_s == 0 and self.filter_cutoff_rad_s is None


# ---------------------------------------------------------------- nominal model (§1)
# Coefficients that are sums are computed exactly and rounded once (math.fsum, or
# Fraction for sums of products): cancellation such as Ks + K1 + K2 = 1e-300 keeps its
# sign and value, so the exact checks decide the user's numbers rounded once.


def _rounded(value: Fraction) -> float:
    """The float nearest to an exact rational (correctly rounded)."""
    return float(value)


def numerator(plant: Plant, gains: Gains) -> np.ndarray:
    """``N(s) = Jm s^2 + (Bm + B1 + B2) s + (Ks + K1 + K2)`` (eq. 3 numerator)."""
    return np.array([plant.Jm, math.fsum([plant.Bm, gains.B1, gains.B2]),
                     math.fsum([plant.Ks, gains.K1, gains.K2])], dtype=float)


def denominator(plant: Plant, gains: Gains) -> np.ndarray:
    """``D(s) = Jm s^2 + (Bm + B1) s + K1`` (eq. 3 denominator over Ks)."""
    return np.array([plant.Jm, math.fsum([plant.Bm, gains.B1]), gains.K1], dtype=float)


def joint_characteristic(plant: Plant, gains: Gains) -> np.ndarray:
    """``Ks D(s) + Jj s^2 N(s)``: the joint-port denominator (docs/theory.md §1)."""
    Jm, Bm, Ks, Jj = (Fraction(v) for v in (plant.Jm, plant.Bm, plant.Ks, plant.Jj))
    K1, B1, K2, B2 = (Fraction(v) for v in (gains.K1, gains.B1, gains.K2, gains.B2))
    return np.array([_rounded(c) for c in (Jj * Jm, Jj * (Bm + B1 + B2),
                                           Ks * Jm + Jj * (Ks + K1 + K2), Ks * (Bm + B1),
                                           Ks * K1)], dtype=float)


def actuator_admittance(plant: Plant, gains: Gains):
    """Nominal actuator-port integral admittance ``th_j / tau_s = N / (Ks D)`` (eq. 3).

    Returns a python-control ``TransferFunction``.
    """
    import control

    return control.tf(numerator(plant, gains), plant.Ks * denominator(plant, gains))


def joint_admittance(plant: Plant, gains: Gains):
    """Nominal joint-port integral admittance ``th_j / tau_j = N / (Ks D + Jj s^2 N)``."""
    import control

    return control.tf(numerator(plant, gains), joint_characteristic(plant, gains))


def stiffness(plant: Plant, gains: Gains) -> float:
    """Low-frequency stiffness ``k = K1 Ks / (Ks + K1 + K2)`` [Nm/rad] (inverse of eq. 3 at s=0)."""
    ratio = stiffness_ratio(plant, gains)
    return ratio * plant.Ks if math.isfinite(ratio) else ratio


def stiffness_ratio(plant: Plant, gains: Gains) -> float:
    """``k / Ks = K1 / (Ks + K1 + K2)``: multiple of the physical spring's stiffness.

    ``Ks + K1 + K2 = 0`` (a root of ``N`` at ``s = 0``) gives ``±inf``, or ``nan`` if also
    ``K1 = 0``.
    """
    total = Fraction(plant.Ks) + Fraction(gains.K1) + Fraction(gains.K2)
    if total == 0:
        return math.copysign(math.inf, gains.K1) if gains.K1 else math.nan
    return _rounded(Fraction(gains.K1) / total)


# ---------------------------------------------------------------- design model (§2)


@dataclass(frozen=True)
class QuasiPolynomial:
    """``p(s) = P(s) + exp(-s T) C(s)`` with ``deg C < deg P`` (retarded)."""

    P: np.ndarray
    C: np.ndarray
    delay_s: float
    name: str = ""

    @property
    def degree(self) -> int:
        return len(self.P) - 1

    def __call__(self, s):
        s = np.asarray(s, dtype=complex)
        return np.polyval(self.P, s) + np.exp(-s * self.delay_s) * np.polyval(self.C, s)

    def derivative(self, s):
        s = np.asarray(s, dtype=complex)
        T = self.delay_s
        C_value = np.polyval(self.C, s)
        return (np.polyval(np.polyder(self.P), s)
                + np.exp(-s * T) * (np.polyval(np.polyder(self.C), s) - T * C_value))

    def nominal(self) -> np.ndarray:
        """The delay-free polynomial ``P + C``."""
        return np.polyadd(self.P, self.C)


def _filter_factor(design: DesignModel) -> np.ndarray:
    wf = design.filter_cutoff_rad_s
    return np.array([1.0]) if wf is None else np.array([1.0, wf])


def _feedback_polynomial(K: Fraction, B: Fraction, design: DesignModel) -> np.ndarray:
    """``(s + wf) (K + B F(s) s) = K (s + wf) + B wf s`` (or ``B s + K`` with no filter),
    from exact ``K`` and ``B``, each coefficient rounded once."""
    wf = design.filter_cutoff_rad_s
    if wf is None:
        return np.array([_rounded(B), _rounded(K)], dtype=float)
    return np.array([_rounded(K + B * Fraction(wf)), _rounded(K * Fraction(wf))], dtype=float)


def characteristic_quasipolynomials(
    plant: Plant, gains: Gains, design: DesignModel
) -> dict[str, QuasiPolynomial]:
    """The denominator, numerator and joint quasi-polynomials of docs/theory.md §2.

    ``D_d = 0`` is ``1 + L1 = 0`` and ``N_d = 0`` is ``1 + L2 = 0`` (Prop. 2, eq. 17);
    the joint one is the free joint with the modelled inertia.
    """
    factor = _filter_factor(design)
    T = design.delay_s
    P_den = np.polymul(factor, [plant.Jm, plant.Bm, 0.0])
    P_num = np.polymul(factor, [plant.Jm, plant.Bm, plant.Ks])
    K1, B1, K2, B2 = (Fraction(v) for v in (gains.K1, gains.B1, gains.K2, gains.B2))
    C_den = _feedback_polynomial(K1, B1, design)
    C_num = _feedback_polynomial(K1 + K2, B1 + B2, design)
    inertia = plant.Jj * np.array([1.0, 0.0, 0.0])
    P_joint = np.polyadd(plant.Ks * P_den, np.polymul(inertia, P_num))
    C_joint = np.polyadd(plant.Ks * C_den, np.polymul(inertia, C_num))
    return {
        "denominator": QuasiPolynomial(P_den, C_den, T, "denominator"),
        "numerator": QuasiPolynomial(P_num, C_num, T, "numerator"),
        "joint": QuasiPolynomial(P_joint, C_joint, T, "joint"),
    }


def margin_loops(plant: Plant, gains: Gains, design: DesignModel) -> dict[str, QuasiPolynomial]:
    """Test loops of Prop. 2 / eq. (17), corrected: ``L = exp(-sT) C(s) / P(s)``.

    ``L1`` closes to the denominator, ``L2`` to the numerator (docs/theory.md §3).
    """
    quasi = characteristic_quasipolynomials(plant, gains, design)
    return {"L1": quasi["denominator"], "L2": quasi["numerator"]}


def loop_response(loop: QuasiPolynomial, omega) -> np.ndarray:
    """``L(j w) = exp(-j w T) C(j w) / P(j w)`` with the exact delay."""
    s = 1j * np.asarray(omega, dtype=float)
    return np.exp(-s * loop.delay_s) * np.polyval(loop.C, s) / np.polyval(loop.P, s)


def actuator_response(plant: Plant, gains: Gains, design: DesignModel, omega) -> np.ndarray:
    """Design-model actuator-port integral admittance ``A_d(j w) = N_d / (Ks D_d)`` [rad/Nm]."""
    quasi = characteristic_quasipolynomials(plant, gains, design)
    s = 1j * np.asarray(omega, dtype=float)
    return quasi["numerator"](s) / (plant.Ks * quasi["denominator"](s))


def joint_response(plant: Plant, gains: Gains, design: DesignModel, omega) -> np.ndarray:
    """Design-model joint-port integral admittance ``Y_d(j w)`` [rad/Nm], exact delay."""
    quasi = characteristic_quasipolynomials(plant, gains, design)
    s = 1j * np.asarray(omega, dtype=float)
    return quasi["numerator"](s) / quasi["joint"](s)
