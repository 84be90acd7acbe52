"""Parameter margins: how far each plant parameter and the delay may move, one at a time,
before a stability check fails (D-decomposition, docs/theory.md §11).

Every characteristic function is affine in each plant parameter ``q`` (Jm, Bm, Ks, Jj):
``p(s, q) = f0(s) + q f1(s)``. A root crosses the imaginary axis at ``s = jw`` exactly
when ``q = -f0(jw) / f1(jw)`` is real, so the crossing values are
``q* = -Re(f0 conj f1) / |f1|^2`` at the ``w`` where ``Im(f0 conj f1) = 0`` (and at
``w = 0``); between crossings the number of right-half-plane roots is constant, so the
interval around the nominal value bounded by the nearest crossings is exactly the
interval on which the check keeps holding.

* Nominal (delay-free) polynomials: ``Im(f0 conj f1)`` is a real polynomial in ``w``;
  its positive roots are isolated exactly (FLINT/Arb) — exact up to root isolation.
* Design-model quasi-polynomials: ``Im(f0 conj f1)`` contains ``exp(-jwT)``; its sign
  changes are found on a grid refined until the phase of ``f0 conj f1`` moves less than
  0.1 rad between neighbours, beyond a proven tail (no crossing once ``|C| < |P|`` for
  every ``q`` of the searched range), then polished by ``brentq``. The searched range is
  ``[q/10, 10 q]`` (``[0, 10 q]`` for Bm): an end beyond it is reported as such.
* The delay: a root is on ``jw`` for delay ``T`` iff ``|P(jw)| = |C(jw)|`` (a polynomial
  in ``w``, isolated exactly) and ``exp(-jwT) = -P/C`` there, which gives every crossing
  delay ``T = (-arg(-P/C) + 2 pi k) / w``.

:func:`synth.analysis.verdict_margins.of_verdict` adds, per parameter, the interval on which
*every* required check passes, searched fast (:mod:`synth.analysis.all_checks_interval`:
closed form per grid frequency, local refinement); on request also by
:func:`bisect_on_verifier`, a 1-D bisection on the whole verifier (slow, independent).
Both searched, not proven.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import flint
import numpy as np
from scipy.optimize import brentq

from ..core import budget, exact
from ..core.model import DesignModel, Gains, Plant, characteristic_quasipolynomials
from ..core.uncertainty import UNITS
from .grids import refine_where_turning

PARAMETERS = ("Jm", "Bm", "Ks", "Jj")
MARGIN_NAMES = (*PARAMETERS, "delay")
VERIFIER_BISECTION_TOLERANCE = 1e-3  # relative, of the bisection on the whole verifier
BISECTION_METHOD = ("searched (bisection on the whole verifier, relative tolerance "
                    f"{VERIFIER_BISECTION_TOLERANCE:g}), not proven")
SEARCH_FACTOR = 10.0  # design-model crossings are searched for q in [q/10, 10 q]
CHARACTERISTICS = ("denominator", "numerator", "joint")


@dataclass(frozen=True)
class Interval:
    """The interval around the nominal value on which one check holds (SI units).

    ``low``/``high`` are the nearest crossings (None: no crossing in that direction up
    to ``low_limit``/``high_limit``, the physical or searched limit); ``*_rad_s`` the
    frequency at which the root crosses (0: a real root through the origin).
    """

    low: float | None
    high: float | None
    low_rad_s: float | None
    high_rad_s: float | None
    low_limit: float
    high_limit: float
    nominal_stable: bool
    reason: str = ""  # why the crossings could not be found (then the interval is unknown)

    def bounds(self) -> tuple[float, float]:
        """The interval's ends, limits standing in where no crossing was found."""
        return (self.low if self.low is not None else self.low_limit,
                self.high if self.high is not None else self.high_limit)


def derivative_parts(plant: Plant, design: DesignModel, parameter: str, name: str,
                     quasi) -> tuple[np.ndarray, np.ndarray]:
    """``(P1, C1)`` with ``p(s, q) = p(s, q0) + (q - q0) (P1 + exp(-sT) C1)``
    (docs/theory.md §11)."""
    wf = design.filter_cutoff_rad_s
    F = np.array([1.0]) if wf is None else np.array([1.0, wf])
    s1, s2 = np.array([1.0, 0.0]), np.array([1.0, 0.0, 0.0])
    zero = np.array([0.0])
    spring_plus_inertia = np.polyadd([plant.Ks], plant.Jj * s2)  # Ks + Jj s^2
    table = {
        ("denominator", "Jm"): (np.convolve(F, s2), zero),
        ("denominator", "Bm"): (np.convolve(F, s1), zero),
        ("numerator", "Jm"): (np.convolve(F, s2), zero),
        ("numerator", "Bm"): (np.convolve(F, s1), zero),
        ("numerator", "Ks"): (F, zero),
        ("joint", "Jm"): (np.convolve(np.convolve(F, s2), spring_plus_inertia), zero),
        ("joint", "Bm"): (np.convolve(np.convolve(F, s1), spring_plus_inertia), zero),
        ("joint", "Ks"): (np.convolve(F, [plant.Jm + plant.Jj, plant.Bm, 0.0]),
                          quasi["denominator"].C),
        ("joint", "Jj"): (np.convolve(s2, quasi["numerator"].P),
                          np.convolve(s2, quasi["numerator"].C)),
    }
    return table.get((name, parameter), (zero, zero))


def search_range(parameter: str, value: float, plant: Plant) -> tuple[float, float]:
    """The range searched for design-model crossings: ``[q/10, 10 q]``; Bm from 0 to ten
    times the larger of its value and the spring-motor damping scale ``sqrt(Jm Ks)``."""
    if parameter == "Bm":
        return 0.0, SEARCH_FACTOR * max(value, math.sqrt(plant.Jm * plant.Ks))
    return value / SEARCH_FACTOR, value * SEARCH_FACTOR


def _nearest(crossings: list[tuple[float, float]], value: float, low_limit: float,
             high_limit: float, stable: bool) -> Interval:
    # a crossing at q = 0 (rounded) is the physical edge of a positive parameter, not a root
    crossings = [(q, w) for q, w in crossings if q > 1e-9 * abs(value)]
    below = [(q, w) for q, w in crossings if low_limit <= q <= value]
    above = [(q, w) for q, w in crossings if value <= q <= high_limit]
    low = max(below) if below else (None, None)
    high = min(above) if above else (None, None)
    return Interval(low[0], high[0], low[1], high[1], low_limit, high_limit, stable)


# ------------------------------------------------------------------ nominal, exact


def _nominal_crossings(f0: list, f1: list) -> list[tuple[float, float]]:
    """Crossing values ``(q*, w)`` of the polynomial family ``f0 + q f1`` (rationals)."""
    a_re, a_im = exact.on_imaginary_axis(f0)
    b_re, b_im = exact.on_imaginary_axis(f1)
    found = []
    b0 = f1[-1]
    if b0 != 0:
        found.append((exact.to_float(-f0[-1] / b0), 0.0))
    if f1[0] != 0:  # the degree drops: a root through infinity
        found.append((exact.to_float(-f0[0] / f1[0]), math.inf))
    h = a_im * b_re - a_re * b_im
    if h.is_zero():
        return found
    roots = exact.with_rising_precision(lambda: exact.positive_real_roots(h))
    a_re, a_im, b_re, b_im = (_float_coefficients(p) for p in (a_re, a_im, b_re, b_im))
    for root in roots:
        w = float(root.mid())
        br, bi = np.polyval(b_re, w), np.polyval(b_im, w)
        size = br * br + bi * bi
        if size == 0:
            continue
        found.append((float(-(np.polyval(a_re, w) * br + np.polyval(a_im, w) * bi) / size), w))
    return found


def _float_coefficients(poly: flint.fmpq_poly) -> np.ndarray:
    """Highest power first, as floats (for evaluating at an isolated root)."""
    return np.array([exact.to_float(c) for c in reversed(poly.coeffs())] or [0.0])


# ------------------------------------------------------------------ design, gridded


def family_tail_frequency(P_members: list[np.ndarray], C_members: list[np.ndarray]) -> float:
    """A frequency beyond which ``|C(jw)| < |P(jw)|`` for every member of a family whose
    coefficients lie between those of the given members (coefficient-wise extremes).

    ``|P| >= min|lead| w^m - sum_{k<m} max|p_k| w^k`` and ``|C| <= sum max|c_k| w^k``:
    the difference has one sign change, so one positive root (Descartes), isolated
    exactly; beyond it no root of ``P + exp(-sT) C`` can lie on ``jw``.
    """
    m = max(len(p) for p in P_members) - 1
    P_abs = np.array([np.abs(np.pad(p, (m + 1 - len(p), 0))) for p in P_members])
    C_abs = np.array([np.abs(np.pad(c, (m + 1 - len(c), 0))) for c in C_members])
    lead = float(P_abs[:, 0].min())
    if lead <= 0:
        raise ValueError("the leading coefficient vanishes on the family")
    rest = P_abs[:, 1:].max(axis=0) + C_abs[:, 1:].max(axis=0)
    bound = exact.rational_poly([lead, *(-rest)])
    roots = exact.positive_real_roots(bound)
    return float(roots[-1].upper().mid()) * (1 + 1e-12) if roots else 0.0


def _resolved(function, w_high: float, delay_s: float, w_low: float) -> np.ndarray:
    grid = np.geomspace(w_low, w_high, 400)
    if delay_s > 0:
        budget.cap(w_high * delay_s / 0.05, budget.MAX_GRID_POINTS, "parameter-margin grid")
        grid = np.union1d(grid, np.arange(0.0, w_high, 0.05 / delay_s)[1:])
    grid, _ = refine_where_turning(function, grid, what="parameter-margin grid", rounds=14,
                                   phase_step_rad=0.1)
    return grid


def _design_crossings(quasi, P1, C1, value, q_range, natural) -> list[tuple[float, float]]:
    P, C, T = quasi.P, quasi.C, quasi.delay_s
    m = len(P)
    P1 = np.pad(P1, (m - len(P1), 0))
    C1 = np.pad(C1, (len(C) - len(C1), 0)) if len(C1) <= len(C) else C1
    C0 = np.polysub(C, value * C1)
    P0 = np.polysub(P, value * P1)
    members_P = [np.polyadd(P0, q * P1) for q in q_range]
    members_C = [np.polyadd(C0, q * C1) for q in q_range]
    w_tail = max(family_tail_frequency(members_P, members_C), 10 * natural)

    def parts(w):
        s = 1j * np.asarray(w, dtype=float)
        e = np.exp(-s * T)
        return np.polyval(P0, s) + e * np.polyval(C0, s), np.polyval(P1, s) + e * np.polyval(C1, s)

    def product(w):
        a, b = parts(w)
        return a * np.conj(b)

    def normalised_imag(w):
        v = product(w)
        return float(np.imag(v) / max(abs(v), 1e-300))

    found = []
    a0, b0 = parts(0.0)
    if abs(b0) > 0:
        found.append((float(-(a0 / b0).real), 0.0))
    grid = _resolved(product, w_tail, T, 1e-6 * natural)
    values = product(grid)
    imag = values.imag
    for i in np.nonzero(np.sign(imag[:-1]) * np.sign(imag[1:]) < 0)[0]:
        w = brentq(normalised_imag, grid[i], grid[i + 1], xtol=1e-13 * grid[i + 1])
        a, b = parts(w)
        found.append((float(-(a * np.conj(b)).real / abs(b) ** 2), w))
    return found


# ------------------------------------------------------------------ the delay


def delay_crossings(quasi) -> list[tuple[float, float]]:
    """Every delay ``T >= 0`` (up to ``SEARCH_FACTOR`` times the nominal, at least 10 ms)
    at which ``P + exp(-sT) C`` has a root on ``jw``, with that ``w``."""
    P_re, P_im = exact.on_imaginary_axis(quasi.P)
    C_re, C_im = exact.on_imaginary_axis(quasi.C)
    difference = P_re**2 + P_im**2 - C_re**2 - C_im**2
    roots = exact.with_rising_precision(lambda: exact.positive_real_roots(difference))
    T_max = max(SEARCH_FACTOR * quasi.delay_s, 1e-2)
    found = []
    for root in roots:
        w = float(root.mid())
        s = 1j * w
        C_value = np.polyval(quasi.C, s)
        if w <= 0 or abs(C_value) == 0:
            continue  # P(jw) = C(jw) = 0: a root on the axis for every delay (nominal fails)
        phi = float(np.angle(-np.polyval(quasi.P, s) / C_value))
        base = (-phi) / w
        k = math.ceil(-base * w / (2 * math.pi))
        while base + 2 * math.pi * k / w <= T_max:
            found.append((base + 2 * math.pi * k / w, w))
            k += 1
    return found


# ------------------------------------------------------------------ the table


@dataclass(frozen=True)
class ParameterMargin:
    """One parameter's intervals, per stability check and combined."""

    parameter: str
    unit: str
    nominal: float
    checks: dict[str, Interval]  # "nominal joint", "design joint", ...
    stable: tuple[float, float]  # every stability check holds strictly inside
    limited_by: tuple[str | None, str | None]
    crossing_rad_s: tuple[float | None, float | None]
    all_checks: object = None  # AllChecksInterval: every required check (searched, fast)
    bisected_all: tuple[float, float] | None = None  # the same by bisection on the verifier
    unknown: str = ""  # why the interval could not be found ("inconclusive")

    @property
    def fails_at_value(self) -> bool:
        """A stability check already fails at the nominal value (the interval is empty)."""
        return not self.checks[self.limited_by[0]].nominal_stable if self.limited_by[0] else False

    def to_dict(self) -> dict:
        return {"unit": self.unit, "nominal": self.nominal,
                "fails_at_value": self.fails_at_value,
                "stable_interval": None if self.unknown else list(self.stable),
                "inconclusive": self.unknown or None,
                "stable_interval_relative": [self.stable[0] / self.nominal - 1 if self.nominal
                                             else None,
                                             self.stable[1] / self.nominal - 1 if self.nominal
                                             else None],
                "limited_by": list(self.limited_by),
                "crossing_rad_s": list(self.crossing_rad_s),
                "method": "exact crossings (D-decomposition)",
                "all_checks_interval": (self.all_checks.to_dict() if self.all_checks
                                        else None),
                "all_checks_bisection": ({"interval": list(self.bisected_all),
                                          "method": BISECTION_METHOD}
                                         if self.bisected_all else None),
                "checks": {name: {"low": i.low, "high": i.high, "low_rad_s": i.low_rad_s,
                                  "high_rad_s": i.high_rad_s, "low_limit": i.low_limit,
                                  "high_limit": i.high_limit,
                                  "nominal_stable": i.nominal_stable}
                           for name, i in self.checks.items()}}


def _interval(stable: bool, value: float, limits: tuple[float, float], crossings
              ) -> Interval:
    """The interval of one check: empty when it fails at the value; unknown (``reason``)
    when the crossings cannot be found within the budgets."""
    if not stable:
        return Interval(value, value, None, None, *limits, False)
    try:
        return _nearest(crossings(), value, *limits, True)
    except (ArithmeticError, ValueError, np.linalg.LinAlgError, budget.BudgetExceeded) as err:
        return Interval(None, None, None, None, *limits, True,
                        reason=f"{type(err).__name__}: {err}".splitlines()[0])




def _combine(parameter: str, nominal: float, checks: dict[str, Interval]) -> ParameterMargin:
    low, high, low_by, high_by, low_w, high_w = -math.inf, math.inf, None, None, None, None
    for name, interval in checks.items():
        if not interval.nominal_stable:
            return ParameterMargin(parameter, UNITS[parameter], nominal, checks,
                                   (nominal, nominal), (name, name), (None, None))
    for name, interval in checks.items():
        if interval.reason:
            return ParameterMargin(parameter, UNITS[parameter], nominal, checks,
                                   (math.nan, math.nan), (None, None), (None, None),
                                   unknown=f"{name}: {interval.reason}")
    for name, interval in checks.items():
        lo, hi = interval.bounds()
        if lo > low or (lo == low and interval.low is not None):
            low, low_by, low_w = lo, name if interval.low is not None else None, interval.low_rad_s
        if hi < high or (hi == high and interval.high is not None):
            high, high_by = hi, name if interval.high is not None else None
            high_w = interval.high_rad_s
    return ParameterMargin(parameter, UNITS[parameter], nominal, checks, (low, high),
                           (low_by, high_by), (low_w, high_w))


def parameter_margins(plant: Plant, gains: Gains, design: DesignModel,
                      stable: dict[str, bool]) -> dict[str, ParameterMargin]:
    """Exact stability intervals of Jm, Bm, Ks, Jj and the delay around their values.

    ``stable`` says which checks hold at the nominal point (keys ``"nominal joint"``,
    ``"design joint"`` and so on: the plain verifier's answers); a check that fails
    there gives an empty interval.
    """
    design_quasi = characteristic_quasipolynomials(plant, gains, design)
    nominal_quasi = characteristic_quasipolynomials(plant, gains, DesignModel())
    values = {"Jm": plant.Jm, "Bm": plant.Bm, "Ks": plant.Ks, "Jj": plant.Jj}
    natural = math.sqrt(plant.Ks / plant.Jm)

    def nominal_crossings(parameter, name, value):
        P1, C1 = derivative_parts(plant, DesignModel(), parameter, name, nominal_quasi)
        f1 = np.polyadd(P1, C1)
        if not np.any(f1):
            return []
        p = exact.to_rational(nominal_quasi[name].nominal())
        slope = exact.to_rational(np.pad(f1, (len(p) - len(f1), 0)))
        q0 = exact.to_rational([value])[0]
        return _nominal_crossings([c - q0 * d for c, d in zip(p, slope, strict=True)], slope)

    def design_crossings(parameter, name, value, q_range):
        P1, C1 = derivative_parts(plant, design, parameter, name, design_quasi)
        if not (np.any(P1) or np.any(C1)):
            return []
        return _design_crossings(design_quasi[name], P1, C1, value, q_range, natural)

    result = {}
    for parameter in PARAMETERS:
        value = values[parameter]
        q_range = search_range(parameter, value, plant)
        checks = {}
        for name in CHARACTERISTICS:
            checks[f"nominal {name}"] = _interval(
                stable[f"nominal {name}"], value, (0.0, math.inf),
                lambda parameter=parameter, name=name, value=value:
                nominal_crossings(parameter, name, value))
            checks[f"design {name}"] = _interval(
                stable[f"design {name}"], value, q_range,
                lambda parameter=parameter, name=name, value=value, q_range=q_range:
                design_crossings(parameter, name, value, q_range))
        result[parameter] = _combine(parameter, value, checks)
    checks = {}
    T_max = max(SEARCH_FACTOR * design.delay_s, 1e-2)
    for name in CHARACTERISTICS:
        checks[f"design {name}"] = _interval(stable[f"design {name}"], design.delay_s,
                                             (0.0, T_max),
                                             lambda name=name: delay_crossings(design_quasi[name]))
    result["delay"] = _combine("delay", design.delay_s, checks)
    return result


def bisect_on_verifier(passes, value: float, stable: tuple[float, float],
                       relative_tolerance: float = VERIFIER_BISECTION_TOLERANCE
                       ) -> tuple[float, float]:
    """Bisection for the ends of the interval around ``value`` on which ``passes(q)``
    (every required check of the verifier) holds, inside the stability interval.

    Searched: it assumes one transition on each side (a check that fails and recovers
    in between is not seen); each end is a point that passed, within
    ``relative_tolerance`` of one that failed (or the stability limit).
    """
    ends = []
    for limit in stable:
        inside, outside = value, limit
        if math.isinf(outside):
            outside = value * SEARCH_FACTOR
        edge = inside + (outside - inside) * (1 - 1e-6)
        if passes(edge):
            ends.append(edge)
            continue
        while abs(outside - inside) > relative_tolerance * max(abs(value), 1e-12):
            middle = 0.5 * (inside + outside)
            if passes(middle):
                inside = middle
            else:
                outside = middle
        ends.append(inside)
    return ends[0], ends[1]

