"""Coupled stability with an environment, and the contact map (docs/theory.md §2, §8, §11).

The joint port touches a derivative impedance ``S_e(s) = me s^2 + be s + ke`` (an
environment inertia ``me`` [kg m^2], damper ``be`` [Nm s/rad] and spring ``ke``
[Nm/rad]). From ``Y_d = N_d / (Ks D_d + Jj s^2 N_d)`` the coupled characteristic is

    Ks D_d + (Jj s^2 + S_e) N_d,

times the filter factor ``(s + wf)`` a retarded quasi-polynomial ``P + e^{-sT} C``
like the joint one (its leading coefficient ``Jm (Jj + me)`` never vanishes). Its
right-half-plane roots are counted by the certified argument principle
(:func:`synth.analysis.delay.nyquist_rhp_count`) and cross-checked by the rightmost roots, as
the verifier does for the free joint.

The characteristic is affine in ``ke`` and ``be``: a root crosses the imaginary axis at
``s = jw`` exactly when

    ke + j be w = -(Ks D_d + (Jj + me) s^2 N_d) / N_d   at s = jw

(D-decomposition, docs/theory.md §11), so the boundary in the ``(ke, be)`` plane is the curve
``ke(w) = Re(...)``, ``be(w) = Im(...) / w`` (and the line ``ke = -k`` from ``w = 0``).
Between boundary crossings the root count is constant; each region's count is taken
once, by the certified count.
"""

from __future__ import annotations

import functools
import itertools
import math
from dataclasses import dataclass, field

import numpy as np

from ..core import budget
from ..core.environment import Environment, parse_environment, parse_quantity  # noqa: F401
from ..core.errors import InputError
from ..core.model import (
    DesignModel,
    Gains,
    Plant,
    QuasiPolynomial,
    characteristic_quasipolynomials,
    stiffness,
)
from .checks import FAIL, INCONCLUSIVE, PASS, Check, CheckKey
from .delay import nyquist_rhp_count, rightmost_roots, tail_frequency

MAX_ROUGH_EVALUATIONS = 40_000_000  # cells x frequencies of the region grouping (work)
ROUGH_CHUNK = 2_000_000  # complex values held at once by the grouping (32 MB)
MAX_COUNTED_INTERVALS = 12  # certified counts along one line scan (the rest: not counted)
MAX_COUNTED_REGIONS = 48  # certified counts of the map's regions (the rest: not counted)
MAX_MAP_COUNT_POINTS = 100_000  # certified grid of each of the map's many counts
MAX_LINE_CROSSINGS = 4096  # sign changes refined along one line (one per pi/T with delay)

PROPOSITION4_NOTE = ("a spring with viscous damping (be > 0) is never psi-restricted-phase "
                     "near w = 0 (its phase tends to 0), so Proposition 4 does not cover it: "
                     "this map is what answers for such environments")

# ------------------------------------------------------------- coupled characteristic


@functools.lru_cache(maxsize=64)
def _pieces(plant: Plant, gains: Gains, design: DesignModel):
    """``(P, C)`` of ``Ks D_d`` and of ``N_d``, each times the filter factor (docs/theory.md §2).

    Cached (the arguments are frozen): a line scan evaluates the boundary thousands of
    times; the arrays are never modified."""
    quasi = characteristic_quasipolynomials(plant, gains, design)
    den, num = quasi["denominator"], quasi["numerator"]
    return (plant.Ks * den.P, plant.Ks * den.C), (num.P, num.C)


def coupled_quasipolynomial(plant: Plant, gains: Gains, design: DesignModel,
                            environment: Environment) -> QuasiPolynomial:
    """``Ks D_d + (Jj s^2 + me s^2 + be s + ke) N_d`` times the filter factor."""
    (dP, dC), (nP, nC) = _pieces(plant, gains, design)
    impedance = np.array([plant.Jj + environment.mass_kg_m2,
                          environment.damping_nm_s_per_rad, environment.stiffness_nm_per_rad])
    P = np.polyadd(dP, np.polymul(impedance, nP))
    C = np.polyadd(dC, np.polymul(impedance, nC))
    return QuasiPolynomial(P, C, design.delay_s, "coupled")


def coupled_rhp_count(plant: Plant, gains: Gains, design: DesignModel,
                      environment: Environment,
                      max_points: int = budget.MAX_GRID_POINTS) -> int | None:
    """Certified right-half-plane root count of the coupled system (None: inconclusive)."""
    return nyquist_rhp_count(coupled_quasipolynomial(plant, gains, design, environment),
                             max_points).rhp_roots


def coupled_stability_check(plant: Plant, gains: Gains, design: DesignModel,
                            environment: Environment):
    """The verifier's check "coupled with environment stable" (required when given).

    Nyquist count and rightmost roots must agree (else inconclusive); the least damping
    ratio ``-Re s / |s|`` of the found roots is reported.
    """
    quasi = coupled_quasipolynomial(plant, gains, design, environment)
    count = nyquist_rhp_count(quasi)
    roots = rightmost_roots(quasi)
    if count.rhp_roots is None or count.rhp_roots != roots.rhp_roots:
        status = INCONCLUSIVE
    else:
        status = PASS if count.rhp_roots == 0 else FAIL
    nonzero = roots.roots[np.abs(roots.roots) > 0]
    zeta = float(np.min(-nonzero.real / np.abs(nonzero))) if nonzero.size else math.nan
    shown = "?" if count.rhp_roots is None else count.rhp_roots
    measured = (f"{shown} RHP (Nyquist), {roots.rhp_roots} (roots), max Re "
                f"{roots.rightmost_real:.4g} 1/s, min zeta {zeta:.3g}")
    details = {"environment": environment.as_dict(), "rhp_roots": count.rhp_roots,
               "rhp_roots_by_root_finder": roots.rhp_roots,
               "rightmost_real": roots.rightmost_real,
               "rightmost_roots": [[r.real, r.imag] for r in roots.roots[:4]],
               "least_damping_ratio": zeta, "reason": count.reason}
    return Check.of(CheckKey.ENVIRONMENT, status, True, "Nyquist+roots", measured,
                    f"0 with {environment.describe()}", details)


# ---------------------------------------------------------------------- D-decomposition


def boundary_value(plant: Plant, gains: Gains, design: DesignModel, mass_kg_m2: float,
                   omega) -> np.ndarray:
    """``-(Ks D_d + (Jj + me) s^2 N_d) / N_d`` at ``s = jw``: ``ke + j be w`` on the boundary."""
    (dP, dC), (nP, nC) = _pieces(plant, gains, design)
    s = 1j * np.asarray(omega, dtype=float)
    delay = np.exp(-s * design.delay_s)
    d_value = np.polyval(dP, s) + delay * np.polyval(dC, s)
    n_value = np.polyval(nP, s) + delay * np.polyval(nC, s)
    return -(d_value / n_value + (plant.Jj + mass_kg_m2) * s**2)


def boundary_curve(plant: Plant, gains: Gains, design: DesignModel, mass_kg_m2: float,
                   omega) -> tuple[np.ndarray, np.ndarray]:
    """The exact boundary ``(ke(w) [Nm/rad], be(w) [Nm s/rad])`` at frequencies ``w > 0``."""
    omega = np.asarray(omega, dtype=float)
    value = boundary_value(plant, gains, design, mass_kg_m2, omega)
    return value.real, value.imag / omega


def boundary_frequencies(plant: Plant, gains: Gains, design: DesignModel, mass_kg_m2: float,
                         stiffness_max: float, points: int = 6000) -> np.ndarray:
    """Frequencies [rad/s] on which the boundary reaches every ``ke <= stiffness_max``.

    ``ke(w) = (Jj + me) w^2 - Ks Re(D_d/N_d)``; beyond the numerator's tail
    (:func:`synth.analysis.delay.tail_frequency`, ``|C_n| <= |P_n|/2``) ``|Ks D_d/N_d|`` is at most
    ``(|P_d| + |C_d|) / (|P_n|/2)``, whose sampled maximum gives ``w_top`` past which the
    curve has left the range (searched, not proven). The grid is log-spaced and also
    resolves the delay's rotation.
    """
    (dP, dC), (nP, nC) = _pieces(plant, gains, design)
    inertia = plant.Jj + mass_kg_m2
    # beyond w_tail, |C_n| <= |P_n|/2, so |N_d| >= |P_n|/2 and |Ks D_d| <= |dP| + |dC|
    w_tail = max(tail_frequency(nP, nC, 0.5), 1.0)
    w = np.geomspace(1e-3, 1e6, 2000)
    s = 1j * w
    ratio = ((np.abs(np.polyval(dP, s)) + np.abs(np.polyval(dC, s)))
             / (0.5 * np.abs(np.polyval(nP, s))))
    w_top = max(w_tail, math.sqrt((stiffness_max + float(np.max(ratio[w >= w_tail],
                                                                 initial=0.0)))
                                  / inertia)) * 1.5
    needed = max(points, 40 * w_top * design.delay_s)
    if needed > budget.MAX_GRID_POINTS:  # estimated before anything is allocated
        fits = design.delay_s * budget.MAX_GRID_POINTS / needed
        raise InputError(f"the contact boundary up to ke = {stiffness_max:.3g} Nm/rad with delay "
                         f"{design.delay_s:g} s needs {needed:.3g} frequencies (cap "
                         f"{budget.MAX_GRID_POINTS:,}: delay x bandwidth); a delay up to "
                         f"{fits:.3g} s would fit" + _stiffness_hint(inertia, design, ratio,
                                                                      w, w_tail))
    count = int(needed)
    return np.unique(np.concatenate([np.geomspace(1e-2, w_top, points),
                                     np.linspace(w_top / count, w_top, count)]))


def _stiffness_hint(inertia, design, ratio, w, w_tail) -> str:
    """The largest ``--stiffness-range`` top that fits the boundary grid's cap (or '')."""
    w_fit = budget.MAX_GRID_POINTS / (40 * design.delay_s * 1.5)
    if w_fit <= w_tail:
        return ""
    k_fit = w_fit**2 * inertia - float(np.max(ratio[w >= w_tail], initial=0.0))
    return f", or ke up to {k_fit:.3g} Nm/rad (--stiffness-range)" if k_fit > 0 else ""


def _crossings(values: np.ndarray, omega: np.ndarray, function) -> list[float]:
    """Roots of ``function`` bracketed by sign changes of its samples ``values``."""
    from scipy.optimize import brentq

    found = []
    changes = np.flatnonzero(np.sign(values[:-1]) * np.sign(values[1:]) < 0)
    if changes.size > MAX_LINE_CROSSINGS:
        raise budget.BudgetExceeded(f"the contact boundary crosses the line {changes.size} "
                                    f"times (cap {MAX_LINE_CROSSINGS}: one per pi/T with a "
                                    "long delay); shorten the delay or narrow the ranges")
    for n, i in enumerate(changes):
        if n % 64 == 0:
            budget.check("the contact boundary crossings")
        found.append(brentq(function, omega[i], omega[i + 1], xtol=1e-13, rtol=1e-15))
    return found


@dataclass(frozen=True)
class Interval:
    """A stretch of a line through the ``(ke, be)`` plane with one certified root count."""

    low: float
    high: float
    rhp_roots: int | None


@dataclass(frozen=True)
class LineScan:
    """Boundary crossings along ``be = const`` (or ``ke = const``) and the counts between."""

    crossings: list[float]  # the varying coordinate where the line meets the boundary
    crossing_rad_s: list[float]
    intervals: list[Interval]


def _scan(plant, gains, design, mass, omega, along: str, fixed: float, coordinate_max: float
          ) -> LineScan:
    """Crossings of the line (``along`` = ``'ke'`` at be = fixed, or ``'be'`` at ke = fixed)."""
    def residual(w):
        value = boundary_value(plant, gains, design, mass, w)
        return (value.imag / w - fixed) if along == "ke" else (value.real - fixed)

    def coordinate(w):
        value = boundary_value(plant, gains, design, mass, w)
        return value.real if along == "ke" else value.imag / w

    # refine only the sign changes whose sampled coordinate can be in range, the lowest
    # first: the scan counts at most MAX_COUNTED_INTERVALS intervals from 0 up
    values, sampled = residual(omega), coordinate(omega)
    changes = np.flatnonzero(np.sign(values[:-1]) * np.sign(values[1:]) < 0)
    slack = 0.25 * coordinate_max
    low_end = np.minimum(sampled[changes], sampled[changes + 1])
    high_end = np.maximum(sampled[changes], sampled[changes + 1])
    keep = changes[(high_end >= -slack) & (low_end <= coordinate_max + slack)]
    keep = keep[np.argsort(np.minimum(sampled[keep], sampled[keep + 1]))]
    truncated = keep.size > 2 * MAX_COUNTED_INTERVALS
    keep = np.sort(keep[:2 * MAX_COUNTED_INTERVALS])
    mask = np.zeros(values.size, dtype=bool)
    mask[keep] = True
    try:
        frequencies = _crossings(np.where(mask | np.roll(mask, 1), values, np.nan), omega,
                                 residual)
    except budget.TimeLimitExceeded:  # crossings unknown: the whole line not counted
        return LineScan([], [], [Interval(0.0, coordinate_max, None)])
    pairs = sorted((float(coordinate(w)), w) for w in frequencies)
    pairs = [(c, w) for c, w in pairs if 0 <= c <= coordinate_max]
    if truncated and pairs:  # beyond the refined crossings: not counted
        coordinate_max_counted = pairs[-1][0]
    else:
        coordinate_max_counted = coordinate_max
    edges = [0.0] + [c for c, _ in pairs] + [coordinate_max]
    intervals = []
    for low, high in itertools.pairwise(edges):
        if high <= low:
            continue
        if low >= coordinate_max_counted:  # past the refined crossings
            intervals.append(Interval(low, coordinate_max, None))
            break
        if len(intervals) == MAX_COUNTED_INTERVALS:  # the rest in one, not counted
            intervals.append(Interval(low, coordinate_max, None))
            break
        middle = math.sqrt(low * high) if low > 0 else 0.5 * high
        point = ((middle, fixed) if along == "ke" else (fixed, middle))
        try:
            budget.check("the contact line scan")
            count = coupled_rhp_count(plant, gains, design,
                                      Environment(point[0], point[1], mass),
                                      MAX_MAP_COUNT_POINTS)
        except budget.TimeLimitExceeded:  # the rest in one, not counted (time limit)
            intervals.append(Interval(low, coordinate_max, None))
            break
        intervals.append(Interval(low, high, count))
    return LineScan([c for c, _ in pairs], [w for _, w in pairs], intervals)


@dataclass(frozen=True)
class LosslessLimit:
    """The stiffest lossless spring (``be = 0``) the joint can touch, for one ``me``."""

    mass_kg_m2: float
    stiffness_nm_per_rad: float | None  # None: stable up to the searched range (or unstable)
    crossing_rad_s: float | None
    rhp_roots_beyond: int | None
    rhp_roots_at_zero: int | None
    scan: LineScan


def lossless_limit(plant: Plant, gains: Gains, design: DesignModel, mass_kg_m2: float,
                   stiffness_max: float, omega: np.ndarray | None = None) -> LosslessLimit:
    """Largest ``ke*`` with the coupled system stable for every lossless spring ``ke < ke*``.

    Crossings are the real values of the boundary (``Im = 0``), found by sign changes on
    :func:`boundary_frequencies` refined by Brent's method (searched); the root count of
    each interval between them is certified.
    """
    if omega is None:
        omega = boundary_frequencies(plant, gains, design, mass_kg_m2, stiffness_max)
    scan = _scan(plant, gains, design, mass_kg_m2, omega, "ke", 0.0, stiffness_max)
    first = scan.intervals[0]
    if first.rhp_roots != 0 or len(scan.intervals) == 1:
        return LosslessLimit(mass_kg_m2, None, None,
                             None if len(scan.intervals) == 1 else scan.intervals[1].rhp_roots,
                             first.rhp_roots, scan)
    return LosslessLimit(mass_kg_m2, scan.crossings[0], scan.crossing_rad_s[0],
                         scan.intervals[1].rhp_roots, first.rhp_roots, scan)


def damping_needed(plant: Plant, gains: Gains, design: DesignModel, mass_kg_m2: float,
                   stiffness_nm_per_rad: float, damping_max: float,
                   omega: np.ndarray | None = None) -> LineScan:
    """The stable and unstable damping intervals ``be in [0, damping_max]`` at a given ``ke``."""
    if omega is None:
        omega = boundary_frequencies(plant, gains, design, mass_kg_m2,
                                     max(stiffness_nm_per_rad, plant.Ks) * 10)
    return _scan(plant, gains, design, mass_kg_m2, omega, "be", stiffness_nm_per_rad,
                 damping_max)


def least_damping(scan: LineScan) -> float | None:
    """Smallest ``be`` [Nm s/rad] of a certified stable interval of ``scan`` (None: none)."""
    for interval in scan.intervals:
        if interval.rhp_roots == 0:
            return interval.low
    return None


# ------------------------------------------------------------------------ region map


@dataclass
class ContactMap:
    """Boundary curves and labelled regions of the ``(ke, be)`` plane for each ``me``."""

    masses_kg_m2: list[float]
    stiffness_range: tuple[float, float]
    damping_range: tuple[float, float]
    curves: dict[float, tuple[np.ndarray, np.ndarray, np.ndarray]]  # me -> (w, ke, be)
    limits: dict[float, LosslessLimit]
    regions: dict[float, list[dict]]  # me -> [{ke, be, rhp_roots, cells}]
    damping: dict[float, list[tuple[float, LineScan]]]
    joint_stiffness_nm_per_rad: float
    grids: dict[float, tuple[np.ndarray, np.ndarray, np.ndarray]] = field(default_factory=dict)
    # me -> (ke, be, certified count of the cell's region, -1 where inconclusive)
    inconclusive: dict[float, str] = field(default_factory=dict)  # me -> why regions are not

    def not_counted(self) -> list[str]:
        """What the map could not count (budget, time limit or an inconclusive certified
        count), one phrase each; empty when the map is complete."""
        out = [f"me {m:g} kg m^2: {why}" for m, why in self.inconclusive.items()]
        lines = [(f"me {m:g} kg m^2, lossless springs (be = 0)", "ke", "Nm/rad", lim.scan)
                 for m, lim in self.limits.items()]
        lines += [(f"me {m:g} kg m^2, ke {k:g} Nm/rad", "be", "Nm s/rad", scan)
                  for m, queries in self.damping.items() for k, scan in queries]
        for where, name, unit, scan in lines:
            out += [f"{where}: {name} in [{i.low:.4g}, {i.high:.4g}] {unit} not counted"
                    for i in scan.intervals if i.rhp_roots is None]
        out += [f"me {m:g} kg m^2: the region at ({r['stiffness_nm_per_rad']:.4g}, "
                f"{r['damping_nm_s_per_rad']:.3g}) not counted"
                for m, rs in self.regions.items() for r in rs if r["rhp_roots"] is None]
        return out

    @property
    def complete(self) -> bool:
        """Every line interval and region counted (else the map is partly inconclusive)."""
        return not self.not_counted()

    def rows(self, per_mass: int = 1500) -> list[dict]:
        """The boundary as rows ``{mass, omega, stiffness, damping}`` (for CSV/JSON), at
        most ``per_mass`` points of each curve with ``ke`` up to 1.5 x the searched range."""
        out = []
        for mass, (w, ke, be) in self.curves.items():
            keep = np.flatnonzero(ke <= 1.5 * self.stiffness_range[1])
            keep = keep[np.unique(np.linspace(0, keep.size - 1, min(per_mass, keep.size)
                                              ).astype(int))]
            out.extend({"mass_kg_m2": mass, "omega_rad_s": float(w[i]),
                        "stiffness_nm_per_rad": float(ke[i]),
                        "damping_nm_s_per_rad": float(be[i])} for i in keep)
        return out


def _rough_frequencies(plant, gains, design, mass, ke, be) -> np.ndarray:
    """The grouping's frequency grid: log-spaced to 100 x the largest scale, plus steps of
    ``pi / (8 T)`` wherever the delayed term can still turn the curve (below the tail of
    the corners' quasi-polynomials, ``|C| < |P| / 20``), capped before it is allocated."""
    corners = [Environment(k, b, mass) for k in (0.0, float(ke.max()))
               for b in (0.0, float(be.max()))]
    tails = [tail_frequency(q.P, q.C, 0.05) for q in
             (coupled_quasipolynomial(plant, gains, design, c) for c in corners)]
    top = max(*tails, math.sqrt(max(ke.max(), be.max() ** 2) / (plant.Jj + mass))) * 100
    linear = 8 * max(tails) * design.delay_s / math.pi
    count = 1500 + linear
    if count * ke.size > MAX_ROUGH_EVALUATIONS:
        raise budget.BudgetExceeded(f"grouping the map into regions would take "
                                    f"{count * ke.size:.3g} evaluations (cap "
                                    f"{MAX_ROUGH_EVALUATIONS:.3g}: delay x bandwidth)")
    parts = [[0.0], np.geomspace(1e-3, top, 1500)]
    if linear >= 1:
        parts.append(np.linspace(0.0, max(tails), int(linear) + 2))
    return np.unique(np.concatenate(parts))


def _rough_counts(plant, gains, design, mass, ke, be) -> np.ndarray:
    """Uncertified RHP counts on a grid (winding on :func:`_rough_frequencies`): only to
    group cells into regions; every region's count is then taken by the certified count.
    Evaluated in chunks of :data:`ROUGH_CHUNK` values (bounded memory)."""
    quasi = coupled_quasipolynomial(plant, gains, design, Environment(0.0, 0.0, mass))
    (_, _), (nP, nC) = _pieces(plant, gains, design)
    w = _rough_frequencies(plant, gains, design, mass, ke, be)
    s = 1j * w
    f0 = quasi(s)
    n_value = np.polyval(nP, s) + np.exp(-s * design.delay_s) * np.polyval(nC, s)
    ke_flat, be_flat = ke.ravel(), be.ravel()
    winding = np.empty(ke_flat.size)
    rows = max(1, ROUGH_CHUNK // w.size)
    for start in range(0, ke_flat.size, rows):
        budget.check("the contact map's region grouping")
        part = slice(start, start + rows)
        values = f0[None, :] + (ke_flat[part, None] + be_flat[part, None] * s[None, :]) * n_value
        winding[part] = np.angle(values[:, 1:] / values[:, :-1]).sum(axis=1)
    degree = quasi.degree
    return np.rint(degree / 2 - winding / math.pi).astype(int).reshape(ke.shape)


def contact_map(plant: Plant, gains: Gains, design: DesignModel, masses_kg_m2,
                stiffness_range: tuple[float, float] | None = None,
                damping_range: tuple[float, float] | None = None,
                stiffness_queries=(), grid: int = 40) -> ContactMap:
    """Boundaries, certified region counts, lossless limits and damping needs.

    The joint coupled to ``S_e = me s^2 + be s + ke`` has the characteristic
    ``Ks D_d + (Jj s^2 + S_e) N_d``, affine in ``ke`` and ``be``: its stability boundary is the
    exact D-decomposition curve (docs/theory.md §11); each region's root count is certified
    by the argument principle (paper Sec. IV: Prop. 4 does not cover such springs).

    Parameters
    ----------
    plant : Plant
        The SEA (``Jm`` [kg m^2], ``Bm`` [Nm s/rad], ``Ks`` [Nm/rad], ``Jj`` [kg m^2]).
    gains : Gains
        ``K1``, ``K2`` [Nm/rad], ``B1``, ``B2`` [Nm s/rad].
    design : DesignModel
        Transport delay [s] and derivative-filter cutoff [rad/s].
    masses_kg_m2 : sequence of float
        Environment inertias ``me`` [kg m^2], one map each.
    stiffness_range : (float, float), optional
        Plotted ``ke`` range [Nm/rad] (default ``Ks/100 .. 100 Ks`` times a margin).
    damping_range : (float, float), optional
        Plotted ``be`` range [Nm s/rad] (default ``0 .. 10 sqrt(Ks Jj)`` times a margin).
    stiffness_queries : sequence of float
        ``ke`` values [Nm/rad] at which to report the least damping needed.
    grid : int
        Cells per axis used to group the plane into regions.

    Returns
    -------
    ContactMap
        Per ``me``: the boundary curves (``w`` [rad/s], ``ke`` [Nm/rad], ``be`` [Nm s/rad]),
        the stiffest lossless spring ``ke*`` [Nm/rad] with its crossing [rad/s], labelled
        regions with certified right-half-plane root counts, and the damping needs.
    """
    ks = plant.Ks
    stiffness_range = stiffness_range or (ks / 100, ks * 100)
    damping_range = damping_range or (0.0, 20 * math.sqrt(ks * plant.Jj))
    ke_low, ke_high = stiffness_range
    be_low, be_high = damping_range
    result = ContactMap(list(masses_kg_m2), stiffness_range, damping_range, {}, {}, {}, {},
                        stiffness(plant, gains))
    ke_axis = np.geomspace(ke_low, ke_high, grid)
    be_axis = np.concatenate([[0.0], np.geomspace(max(be_high * 1e-3, 1e-6), be_high,
                                                  grid - 1)]) if be_low == 0 else \
        np.geomspace(be_low, be_high, grid)
    ke_grid, be_grid = np.meshgrid(ke_axis, be_axis)
    for mass in result.masses_kg_m2:
        omega = boundary_frequencies(plant, gains, design, mass,
                                     max([ke_high, *stiffness_queries]))
        ke, be = boundary_curve(plant, gains, design, mass, omega)
        result.curves[mass] = (omega, ke, be)
        result.limits[mass] = lossless_limit(plant, gains, design, mass, ke_high, omega)
        result.damping[mass] = [(k, damping_needed(plant, gains, design, mass, k, be_high,
                                                   omega)) for k in stiffness_queries]
        regions = []
        certified_grid = np.full(ke_grid.shape, -1)
        result.regions[mass] = regions
        result.grids[mass] = (ke_grid, be_grid, certified_grid)
        try:
            _regions(plant, gains, design, mass, ke_grid, be_grid, regions, certified_grid)
        except budget.BudgetExceeded as err:
            result.inconclusive[mass] = f"regions inconclusive ({err.kind}): {err}"
    return result


def _regions(plant, gains, design, mass, ke_grid, be_grid, regions, certified_grid):
    """Group the grid's cells by their rough count, then certify each region's count
    (at most :data:`MAX_COUNTED_REGIONS`; the rest raise :class:`BudgetExceeded`)."""
    from scipy import ndimage

    rough = _rough_counts(plant, gains, design, mass, ke_grid, be_grid)
    for value in np.unique(rough):
        labels, number = ndimage.label(rough == value)
        for label in range(1, number + 1):
            if len(regions) == MAX_COUNTED_REGIONS:
                raise budget.BudgetExceeded(f"only the first {MAX_COUNTED_REGIONS} "
                                            "regions counted")
            budget.check("the contact map's regions")
            cells = labels == label
            depth = ndimage.distance_transform_cdt(np.pad(cells, 1))[1:-1, 1:-1]
            i, j = np.unravel_index(np.argmax(depth), depth.shape)
            point = Environment(ke_grid[i, j], be_grid[i, j], mass)
            certified = coupled_rhp_count(plant, gains, design, point, MAX_MAP_COUNT_POINTS)
            certified_grid[cells] = -1 if certified is None else certified
            regions.append({"stiffness_nm_per_rad": point.stiffness_nm_per_rad,
                            "damping_nm_s_per_rad": point.damping_nm_s_per_rad,
                            "rhp_roots": certified, "cells": int(cells.sum()),
                            "grouping_agrees": certified == int(value)})


def format_contact_map(result: ContactMap, title: str) -> str:
    """Terminal summary: the stiffest lossless spring and the damping needed, per mass."""
    lines = [title, "", f"joint stiffness k = {result.joint_stiffness_nm_per_rad:.6g} Nm/rad; "
             f"searched ke in [{result.stiffness_range[0]:g}, {result.stiffness_range[1]:g}] "
             f"Nm/rad, be in [{result.damping_range[0]:g}, {result.damping_range[1]:g}] "
             "Nm s/rad", ""]
    lines.append("me [kg m^2]  stiffest lossless spring ke* [Nm/rad]  crossing [rad/s]  "
                 "RHP roots beyond")
    for mass, limit in result.limits.items():
        if limit.stiffness_nm_per_rad is None:
            shown = ("inconclusive (not counted)" if limit.rhp_roots_at_zero is None
                     else "unstable at ke -> 0" if limit.rhp_roots_at_zero
                     else f"none up to {result.stiffness_range[1]:g}")
            lines.append(f"{mass:<11g}  {shown:<37}  {'-':<16}  -")
        else:
            lines.append(f"{mass:<11g}  {limit.stiffness_nm_per_rad:<37.6g}  "
                         f"{limit.crossing_rad_s:<16.6g}  {limit.rhp_roots_beyond}")
    for mass, queries in result.damping.items():
        for ke, scan in queries:
            least = least_damping(scan)
            stable = [f"[{i.low:.4g}, {i.high:.4g}]" for i in scan.intervals if i.rhp_roots == 0]
            lines.append(f"me {mass:g} kg m^2, ke {ke:g} Nm/rad: least damping "
                         + (f"{least:.4g} Nm s/rad" if least is not None else "none found")
                         + f"; stable be intervals [Nm s/rad]: {', '.join(stable) or 'none'}")
    lines += [f"inconclusive: {what}" for what in result.not_counted()]
    for mass, regions in result.regions.items():
        if not regions:
            continue
        shown = ", ".join(f"{r['rhp_roots'] if r['rhp_roots'] is not None else '?'} RHP at "
                          f"({r['stiffness_nm_per_rad']:.4g}, {r['damping_nm_s_per_rad']:.3g})"
                          for r in regions)
        lines.append(f"regions (me {mass:g}): {shown}")
    lines += ["", "method: exact D-decomposition boundary ke + j be w = -(Ks D_d + (Jj + me) "
              "s^2 N_d)/N_d; crossings searched on a grid and refined (Brent); each region's "
              "root count certified (argument principle, proven tail)",
              "note: " + PROPOSITION4_NOTE]
    return "\n".join(lines)
