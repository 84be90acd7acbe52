"""ψ-relaxed-phase tests at the joint port (Prop. 4, docs/theory.md §6).

The integral admittance ``Y`` may have phase in ``[-pi - psi, 0]``. With
``W = num * conj(den)`` (so ``angle Y = angle W``) the phase leaves that band iff it
enters the open cone ``0 < angle W < pi - psi``. Hence the smallest ψ needed is
``pi - min { angle W(w) : angle W(w) in (0, pi) }`` (0 if the cone is never entered;
a value above pi/2 means no admissible ψ, e.g. when the phase turns positive).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import flint
import numpy as np

from ..core import budget, exact
from ..core.model import (
    DesignModel,
    Gains,
    Plant,
    characteristic_quasipolynomials,
    joint_characteristic,
)
from ..core.model import numerator as numerator_polynomial
from .grids import polish_worst, refine_where_turning


@dataclass(frozen=True)
class NominalPhaseResult:
    """Exact nominal test. ``passed`` is None when ψ sits too close to the boundary to decide."""

    psi: float
    passed: bool | None
    psi_required: float
    witness_rad_s: float | None  # a frequency where the phase leaves the band, if any


def _w_polynomials(plant: Plant, gains: Gains):
    """``Re W`` and ``Im W`` of ``W = N(jw) conj(Ks D + Jj s^2 N)(jw)``, exact in ``w``."""
    n_re, n_im = exact.on_imaginary_axis(numerator_polynomial(plant, gains))
    p_re, p_im = exact.on_imaginary_axis(joint_characteristic(plant, gains))
    return n_re * p_re + n_im * p_im, n_im * p_re - n_re * p_im


def _cone_witness(re_w, im_w, tan_psi: flint.fmpq | None):
    """A rational ``w > 0`` inside the forbidden cone for ``tan psi`` (None: ψ = pi/2)."""
    cone_edge = re_w if tan_psi is None else re_w * tan_psi + im_w
    return exact.witness_where_both_positive(im_w, cone_edge)


def nominal_relaxed_phase(plant: Plant, gains: Gains, psi: float) -> NominalPhaseResult:
    """Exact nominal ψ-relaxed-phase test of the joint port by real-root isolation.

    Decides "no ``w > 0`` with ``Im W > 0`` and ``Re W sin psi + Im W cos psi > 0``" with
    rational enclosures ``t_lo <= tan psi <= t_hi``: a pass at ``t_lo`` or a failure at
    ``t_hi`` is certain; anything else is inconclusive. Stability and minimum phase
    are separate (Routh) checks.
    """
    re_w, im_w = _w_polynomials(plant, gains)
    if psi >= math.pi / 2:
        enclosure = (None, None)
    elif psi == 0:
        enclosure = (flint.fmpq(0), flint.fmpq(0))
    else:
        enclosure = exact.rational_enclosure(flint.arb(exact.to_rational([psi])[0]).tan())
    t_lo, t_hi = enclosure
    witness_lo = _cone_witness(re_w, im_w, t_lo)
    if witness_lo is None:
        passed, witness = True, None
    else:
        witness_hi = witness_lo if t_hi == t_lo else _cone_witness(re_w, im_w, t_hi)
        passed = False if witness_hi is not None else None
        witness = witness_hi
    return NominalPhaseResult(
        psi=psi,
        passed=passed,
        psi_required=_psi_required(re_w, im_w),
        witness_rad_s=None if witness is None else exact.to_float(witness),
    )


def nominal_psi_required(plant: Plant, gains: Gains) -> float:
    """Smallest ψ [rad] the nominal joint port needs, from the critical points of its phase.

    Each connected component of ``{Im W > 0}`` contributes ``pi - min angle W`` over it;
    the minimum lies at an end (angle 0 or pi, or the limit at infinity) or where
    ``Re W Im W' - Im W Re W' = 0``. All roots are isolated exactly; angles in floats.
    """
    return _psi_required(*_w_polynomials(plant, gains))


def _psi_required(re_w: flint.fmpq_poly, im_w: flint.fmpq_poly) -> float:
    critical = re_w * im_w.derivative() - im_w * re_w.derivative()

    def angle(w: float) -> float:
        return math.atan2(_eval(im_w, w), _eval(re_w, w))

    im_roots = [float(r.mid()) for r in exact.positive_real_roots(im_w)]
    crit_roots = [float(r.mid()) for r in exact.positive_real_roots(critical)]
    edges = [0.0, *im_roots, math.inf]
    needed = 0.0
    for left, right in itertools.pairwise(edges):
        probe = (left + right) / 2 if math.isfinite(right) else 2 * left + 1
        if not _eval(im_w, probe) > 0:
            continue
        values = [angle(w) for w in crit_roots if left < w < right]
        for end in (left, right):
            if math.isinf(end):
                values.append(_angle_at_infinity(re_w, im_w))
            elif _eval(re_w, end) > 0:
                return math.pi  # the phase crosses 0 upward: no ψ <= pi/2 helps
        if values:
            needed = max(needed, math.pi - min(values))
    return needed


def _eval(poly: flint.fmpq_poly, w: float) -> float:
    coefficients = [exact.to_float(c) for c in reversed(poly.coeffs())]
    return float(np.polyval(coefficients, w)) if coefficients else 0.0


def _angle_at_infinity(re_w, im_w) -> float:
    degree = max(re_w.degree(), im_w.degree())
    re_lead = exact.to_float(re_w.coeffs()[degree]) if re_w.degree() == degree else 0.0
    im_lead = exact.to_float(im_w.coeffs()[degree]) if im_w.degree() == degree else 0.0
    return math.atan2(im_lead, re_lead)


# ------------------------------------------------------------------ design model


@dataclass(frozen=True)
class DesignPhaseResult:
    """Design-model ψ needed at the joint port, from an adaptive grid and a proven tail."""

    psi_required: float
    worst_rad_s: float
    tail_from_rad_s: float
    tail_psi_bound: float
    grid_points: int


W_SQUARED = flint.fmpq_poly([0, 0, 1])


def magnitude_bound(coefficients) -> flint.fmpq_poly:
    """``sum |c_k| w^k`` exactly: an upper bound of ``|c(jw)|`` for ``w >= 0``."""
    return exact.rational_poly(np.abs(np.asarray(coefficients, dtype=float)))


def joint_inertia_dominates_beyond(quasi, plant: Plant, ratio: float) -> float:
    """A frequency [rad/s] beyond which ``Jj w^2 |N_d| >= ratio Ks |D_d|``.

    With ``|D_d| <= sum|coefficients| w^k`` and
    ``|N_d| >= |lead| w^m - sum_{k<m} |coefficients| w^k``, the difference is a polynomial
    whose coefficients change sign once; by Descartes' rule it has one positive root,
    isolated exactly.
    """
    den, num = quasi["denominator"], quasi["numerator"]
    lead = magnitude_bound(num.P[:1]) * flint.fmpq_poly([0, 1]) ** (len(num.P) - 1)
    lower_num = 2 * lead - magnitude_bound(num.P) - magnitude_bound(num.C)
    Jj, Ks, q = exact.to_rational([plant.Jj, plant.Ks, ratio])
    difference = Jj * W_SQUARED * lower_num - q * Ks * (magnitude_bound(den.P)
                                                        + magnitude_bound(den.C))
    return float(exact.positive_real_roots(difference)[-1].upper().mid()) * (1 + 1e-12)


def design_tail_frequency(quasi, plant: Plant, tail_psi: float) -> float:
    """A frequency beyond which the joint-port phase is within ``tail_psi`` of ``-pi``:
    there ``Ks |D_d| <= sin(tail_psi) Jj w^2 |N_d|``, the joint inertia dominates
    (docs/theory.md §5c)."""
    return joint_inertia_dominates_beyond(quasi, plant, 1 / math.sin(tail_psi))


def resolved_phase_grid(phase, grid: np.ndarray, what: str, rounds: int = 12,
                        step_rad: float = 0.05) -> tuple[np.ndarray, bool]:
    """``grid`` [rad/s] halved where ``phase(grid)`` [rad] moves more than ``step_rad``
    between neighbours, at most ``rounds`` times (under the caps and deadline of
    :mod:`synth.core.budget`); also whether it got there
    (:func:`synth.analysis.grids.refine_where_turning` on ``exp(j phase)``)."""
    return refine_where_turning(lambda w: np.exp(1j * phase(w)), grid, what=what,
                                rounds=rounds, phase_step_rad=step_rad)


def design_psi_required(
    plant: Plant, gains: Gains, design: DesignModel, tail_psi: float = 1e-3
) -> DesignPhaseResult:
    """Smallest ψ [rad] the design-model joint port ``Y_d`` needs over all ``w > 0``.

    Grid: logarithmic, plus steps of at most ``0.05 / T`` for the delay, refined where
    the phase moves more than 0.05 rad between neighbours; each local extreme is then
    polished with a bounded scalar search. Beyond ``tail_from_rad_s`` the deviation is
    at most ``tail_psi`` (proven, :func:`design_tail_frequency`).
    """
    quasi = characteristic_quasipolynomials(plant, gains, design)
    tail_from = design_tail_frequency(quasi, plant, tail_psi)
    w_low = 1e-4 * math.sqrt(plant.Ks / (plant.Jm + plant.Jj))

    def port(w):  # the joint port's phase is that of W = N_d conj(J_d)
        s = 1j * np.asarray(w, dtype=float)
        return quasi["numerator"](s) * np.conj(quasi["joint"](s))

    def deviation(w):
        a = np.angle(port(w))
        return np.where((a > 0) & (a < math.pi), math.pi - a, 0.0)

    grid = np.geomspace(w_low, tail_from, 600)
    if design.delay_s > 0:
        budget.cap(tail_from * design.delay_s / 0.05, budget.MAX_GRID_POINTS,
                   "the design-model phase grid")
        grid = np.union1d(grid, np.arange(0.0, tail_from, 0.05 / design.delay_s)[1:])
    grid, _ = refine_where_turning(port, grid, what="the design-model phase grid", rounds=12,
                                   phase_step_rad=0.05)
    dev = deviation(grid)
    best, where = polish_worst(lambda w: float(deviation(w)), grid, dev, k=5, largest=True,
                               candidates=np.nonzero(dev > 0)[0])
    if best < tail_psi:  # the proven tail bound is the larger term
        best, where = tail_psi, tail_from
    return DesignPhaseResult(best, where, tail_from, tail_psi, len(grid))
