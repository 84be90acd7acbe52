"""The interval of one parameter on which *every* required check of the verifier passes,
searched fast (issue 8 item 2, docs/theory.md §11): searched, not proven.

For ``q`` in {Jm, Bm, Ks, Jj} every quasi-polynomial is affine in ``q``
(:func:`~synth.analysis.parameter_margins.derivative_parts`), so at one frequency each
frequency-wise requirement is a quadratic inequality in ``d = q - q0``:

* margin of L1, L2 (docs/theory.md §8): ``|P + e C|^2 >= alpha^2 |P|^2`` (``1 + L = p / P``);
* joint-loop margin R (when required): ``|J_d|^2 >= R^2 |Ks D_d|^2`` (``1 + L3 = J_d / (Ks D_d)``);
* ψ-relaxed phase, nominal and design model (docs/theory.md §6): the phase leaves the band
  iff ``W = N conj(J)`` enters the open cone, ``Im W > 0`` and ``Im(W e^{j psi}) > 0``,
  each a quadratic in ``d`` (``W`` is a product of two affine factors).

For the delay ``T`` the same conditions are trigonometric of degree 1 in
``theta = w T``: ``a + b cos theta + c sin theta``. In both cases the nearest failing
value on each side follows in closed form at each grid frequency (the real roots bound
the failing set; a test point between consecutive roots says which pieces fail). The
grid is logarithmic up to a tail beyond which no check can fail (coefficient bounds over
the family), halved where a characteristic function turns fast (as the verifier's grids).
The interval end is the nearest over the grid, then the frequency is refined locally around
the worst grid point (a vectorised local grid, zoomed four times: one numpy evaluation a
round, where a scalar optimiser needs one a point). Requirements with no such structure
(Theorem 1, Theorem 3 when required, the contact environment) are bisected on their own
check function. Everything is capped to the exact stability interval of
:mod:`synth.analysis.parameter_margins`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ..core import budget
from ..core.model import DesignModel, QuasiPolynomial, characteristic_quasipolynomials
from . import theory
from .checks import CHARACTERISTICS, PASS, CheckKey, display, display_of, stability_key
from .grids import refine_where_turning
from .margins import required_disk_radius
from .parameter_margins import derivative_parts, family_tail_frequency

METHOD = "searched (frequency grid + local refinement), not proven"
GRID_POINTS = 600  # logarithmic; with a delay also steps of DELAY_STEP / T
DELAY_STEP = 1.0  # rad of w T between grid neighbours, before the refinement
RESOLVE_ROUNDS = 8  # grid halvings where a characteristic function moves fast
REFINE_ROUNDS, REFINE_POINTS = 4, 17  # local refinement around the worst grid frequency
BISECTION_TOLERANCE = 1e-4  # relative, for the checks bisected on their own function
L1, L2, L3 = CheckKey.MARGIN_L1, CheckKey.MARGIN_L2, CheckKey.JOINT_MARGIN
NOMINAL_PSI, DESIGN_PSI = CheckKey.NOMINAL_PSI, CheckKey.DESIGN_PSI
THEOREM1, THEOREM3, ENVIRONMENT = CheckKey.THEOREM1, CheckKey.THEOREM3, CheckKey.ENVIRONMENT
# parameter_margins names a stability limit "nominal joint" etc.: its check's key
STABILITY = {f"{'nominal' if nominal else 'design'} {name}": stability_key(name, nominal)
             for nominal in (True, False) for name in CHARACTERISTICS}


@dataclass(frozen=True)
class End:
    """One end of the all-checks interval (SI units).

    ``check`` is the key of the verifier's check that fails just beyond it (None: the
    physical or searched limit); ``at_rad_s`` the frequency where it fails (None when the
    check is not frequency-wise); ``method`` how this end was found.
    """

    value: float
    check: CheckKey | None
    at_rad_s: float | None
    method: str


@dataclass(frozen=True)
class AllChecksInterval:
    """The searched interval on which every required check passes (see module docstring).

    ``not_searched``: required checks this search cannot follow (named, never dropped
    silently); the interval then ignores them.
    """

    low: End
    high: End
    fails_at_value: tuple[CheckKey, ...] = ()  # keys of the checks failing at the value
    not_searched: tuple[CheckKey, ...] = ()
    unknown: str = ""  # why the search could not finish (a budget, the deadline): inconclusive

    @property
    def bounds(self) -> tuple[float, float]:
        return self.low.value, self.high.value

    def to_dict(self) -> dict:
        return {"low": self.low.value, "high": self.high.value, "method": METHOD,
                "limited_by": [display_of(self.low.check), display_of(self.high.check)],
                "at_rad_s": [self.low.at_rad_s, self.high.at_rad_s],
                "end_methods": [self.low.method, self.high.method],
                "fails_at_value": [display_of(k) for k in self.fails_at_value] or None,
                "not_searched": [display_of(k) for k in self.not_searched] or None,
                "inconclusive": self.unknown or None}


# ------------------------------------------------------------ closed-form nearest failure


def _first_failing(candidates: np.ndarray, after: np.ndarray, failing) -> np.ndarray:
    """Per row, the smallest offset ``u >= 0`` at which the open failing set starts.

    ``candidates`` (n, k), sorted: the positive roots of the conditions (inf: none), the
    only places the failing set can start; ``after`` (n, k): a test point beyond each,
    before the next root; ``failing(u)`` (n, m) -> bool. Row value 0: fails already just
    beyond the current value; inf: no failure.
    """
    first = candidates[:, :1]
    before = np.where(np.isfinite(first), 0.5 * first, 1.0)
    tests = np.concatenate([before, np.where(np.isfinite(after), after, 1.0)], axis=1)
    fails = failing(tests) & np.concatenate([np.ones_like(first, dtype=bool),
                                             np.isfinite(candidates)], axis=1)
    starts = np.concatenate([np.zeros_like(first), candidates], axis=1)
    return np.where(fails, starts, np.inf).min(axis=1)


def _quadratic_roots(A, B, C) -> np.ndarray:
    """Positive real roots of ``A u^2 + B u + C`` per row, (n, 2), inf where none
    (the cancellation-free form, which also covers ``A = 0``)."""
    disc = B * B - 4 * A * C
    t = -0.5 * (B + np.copysign(np.sqrt(np.maximum(disc, 0.0)), B))
    with np.errstate(divide="ignore", invalid="ignore"):
        roots = np.stack([t / A, C / t], axis=1)
    roots[disc < 0] = np.inf
    return np.where(roots > 0, roots, np.inf)  # nan (0/0) compares False: inf


def nearest_quadratic_failure(conditions: list[tuple[np.ndarray, ...]]) -> np.ndarray:
    """Nearest ``u > 0`` at which all ``A u^2 + B u + C > 0`` (per row; inf: never)."""
    candidates = np.concatenate([_quadratic_roots(*c) for c in conditions], axis=1)
    order = np.sort(candidates, axis=1)
    following = np.concatenate([order[:, 1:], np.full_like(order[:, :1], np.inf)], axis=1)
    # a point between each root and the next (beyond the last: twice as far)
    mid = np.where(np.isfinite(following), 0.5 * (order + following), 2 * order + 1e-300)

    def failing(u):
        return np.all([A[:, None] * u * u + B[:, None] * u + C[:, None] > 0
                       for A, B, C in conditions], axis=0)

    return _first_failing(order, mid, failing)


def nearest_trigonometric_failure(conditions: list[tuple[np.ndarray, ...]]) -> np.ndarray:
    """Nearest ``u > 0`` at which all ``a + rho cos(u - phi) > 0`` (per row; inf: never).

    Each condition has at most two roots per period ``2 pi``; the failing set repeats
    with that period, so the roots in ``(0, 2 pi]`` are the only candidates.
    """
    roots = []
    for a, rho, phi in conditions:
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = -a / rho
        beta = np.arccos(np.clip(ratio, -1.0, 1.0))
        pair = np.stack([phi + beta, phi - beta], axis=1)
        pair = 2 * math.pi - np.mod(-pair, 2 * math.pi)  # into (0, 2 pi]
        pair[~(np.abs(ratio) <= 1)] = np.inf
        roots.append(pair)
    order = np.sort(np.concatenate(roots, axis=1), axis=1)
    following = np.concatenate([order[:, 1:], order[:, :1] + 2 * math.pi], axis=1)
    following = np.where(np.isfinite(following), following, order[:, :1] + 2 * math.pi)

    def failing(u):
        return np.all([a[:, None] + rho[:, None] * np.cos(u - phi[:, None]) > 0
                       for a, rho, phi in conditions], axis=0)

    return _first_failing(order, 0.5 * (order + following), failing)


# ------------------------------------------------------------ the conditions per frequency


def _squared(z):
    return z.real * z.real + z.imag * z.imag


def _real_product(x, y):
    """``Re(x conj y)``."""
    return x.real * y.real + x.imag * y.imag


def _disk(value, slope, reference, reference_slope, radius):
    """Failing ``radius^2 |ref + d ref'|^2 - |v + d v'|^2 > 0`` as ``(A, B, C)`` in ``d``."""
    r2 = radius * radius
    return (r2 * _squared(reference_slope) - _squared(slope),
            2 * (r2 * _real_product(reference, reference_slope) - _real_product(value, slope)),
            r2 * _squared(reference) - _squared(value))


def _cone(n, n1, j, j1, psi):
    """Failing ``Im W > 0`` and ``Im(W e^{j psi}) > 0``, ``W = (n + d n') conj(j + d j')``."""
    w0, w1, w2 = n * np.conj(j), n1 * np.conj(j) + n * np.conj(j1), n1 * np.conj(j1)
    turn = complex(math.cos(psi), math.sin(psi))
    return [(w2.imag, w1.imag, w0.imag),
            ((w2 * turn).imag, (w1 * turn).imag, (w0 * turn).imag)]


def _mirrored(conditions):
    """The conditions for ``d = -u`` (searching downwards)."""
    return [(A, -B, C) for A, B, C in conditions]


def _trigonometric(constant, rotating_re, rotating_im):
    """``a + b cos theta + c sin theta`` as ``(a, rho, phi)``: ``a + rho cos(theta - phi)``."""
    return constant, np.hypot(rotating_re, rotating_im), np.arctan2(rotating_im, rotating_re)


# ------------------------------------------------------------ the search


def _shifted(quasi, slopes, change):
    """The quasi-polynomials with the parameter moved by ``change`` (affine in it)."""
    result = {}
    for name, q in quasi.items():
        P1, C1 = slopes[name]
        result[name] = QuasiPolynomial(np.polyadd(q.P, change * P1), np.polyadd(q.C, change * C1),
                                       q.delay_s, name)
    return result


def _parameter_family(plant, gains, models, quasi, requirements, parameter, required, stable):
    """Conditions in ``d = q - q0`` for a plant parameter, nominal and design model; and
    the family at the ends of ``stable`` (for the tail)."""
    slopes = {kind: {name: derivative_parts(plant, models[kind], parameter, name, quasi[kind])
                     for name in quasi[kind]} for kind in models}
    alpha = required_disk_radius(math.radians(requirements.phase_margin_deg))
    checks = [c for c in (L1, L2, L3, NOMINAL_PSI, DESIGN_PSI) if c in required]
    moves = {L1: np.any(slopes["design"]["denominator"][0]),
             L2: np.any(slopes["design"]["numerator"][0])}
    checks = [c for c in checks if moves.get(c, True)]
    value = getattr(plant, parameter)
    members = [(replace(plant, **{parameter: end}),
                {kind: _shifted(quasi[kind], slopes[kind], end - value) for kind in models})
               for end in (value, *stable)]

    def offsets(w, only=None, direction=None):
        s = 1j * np.asarray(w, dtype=float)
        cache = {}

        def values(kind, name):  # (P, P + e C, P', P' + e C') at s
            if (kind, name) not in cache:
                q, (P1, C1) = quasi[kind][name], slopes[kind][name]
                e = np.exp(-s * models[kind].delay_s)
                P0, P1v = np.polyval(q.P, s), np.polyval(P1, s)
                cache[kind, name] = (P0, P0 + e * np.polyval(q.C, s), P1v,
                                     P1v + e * np.polyval(C1, s))
            return cache[kind, name]

        result = {}
        for check in checks if only is None else (only,):
            if check in (L1, L2):
                P0, p0, P1, p1 = values("design", "denominator" if check == L1 else "numerator")
                conditions = [_disk(p0, p1, P0, P1, alpha)]
            elif check == L3:
                _, j0, _, j1 = values("design", "joint")
                _, d0, _, d1 = values("design", "denominator")
                k0, k1 = plant.Ks * d0, (d0 if parameter == "Ks" else plant.Ks * d1)
                conditions = [_disk(j0, j1, k0, k1, requirements.joint_margin)]
            else:
                kind = "nominal" if check == NOMINAL_PSI else "design"
                _, n0, _, n1 = values(kind, "numerator")
                _, j0, _, j1 = values(kind, "joint")
                conditions = _cone(n0, n1, j0, j1, requirements.psi_rad)
            result[check] = (
                None if direction == 1 else nearest_quadratic_failure(conditions),
                None if direction == 0 else nearest_quadratic_failure(_mirrored(conditions)))
        return result

    return checks, offsets, members


def _delay_family(plant, design, quasi, requirements, required):
    """Conditions in ``theta = w T`` for the delay (design model only); the family for
    the tail is the plant itself (``|P(jw)|``, ``|C(jw)|`` do not depend on ``T``)."""
    alpha = required_disk_radius(math.radians(requirements.phase_margin_deg))
    checks = [c for c in (L1, L2, L3, DESIGN_PSI) if c in required]
    T0 = design.delay_s

    def offsets(w, only=None, direction=None):
        w = np.asarray(w, dtype=float)
        s = 1j * w
        v = {name: (np.polyval(q.P, s), np.polyval(q.C, s)) for name, q in quasi.items()}
        theta0 = w * T0
        result = {}
        for check in checks if only is None else (only,):
            if check in (L1, L2):  # fails: alpha^2 |P|^2 - |P + e C|^2 > 0
                P, C = v["denominator" if check == L1 else "numerator"]
                z = -2 * C * np.conj(P)  # the term Re(e z), e = exp(-j theta)
                condition = ((alpha**2 - 1) * _squared(P) - _squared(C), z.real, z.imag)
                conditions = [_trigonometric(*condition)]
            elif check == L3:
                (Pj, Cj), (Pd, Cd) = v["joint"], v["denominator"]
                r2 = (requirements.joint_margin * plant.Ks) ** 2
                z = 2 * (r2 * Cd * np.conj(Pd) - Cj * np.conj(Pj))
                conditions = [_trigonometric(r2 * (_squared(Pd) + _squared(Cd))
                                             - _squared(Pj) - _squared(Cj), z.real, z.imag)]
            else:  # W = X0 + e X1 + conj(e) X2, e = exp(-j theta): Im(W) and Im(W e^{j psi})
                (Pn, Cn), (Pj, Cj) = v["numerator"], v["joint"]
                X0 = Pn * np.conj(Pj) + Cn * np.conj(Cj)
                X1, X2 = Cn * np.conj(Pj), Pn * np.conj(Cj)
                conditions = []
                for turn in (1.0, complex(math.cos(requirements.psi_rad),
                                          math.sin(requirements.psi_rad))):
                    Y0, Y1, Y2 = X0 * turn, X1 * turn, X2 * turn
                    conditions.append(_trigonometric(Y0.imag, Y1.imag + Y2.imag,
                                                     Y2.real - Y1.real))
            up = [(a, rho, phi - theta0) for a, rho, phi in conditions]
            down = [(a, rho, theta0 - phi) for a, rho, phi in conditions]
            result[check] = (None if direction == 1 else nearest_trigonometric_failure(up) / w,
                             None if direction == 0 else nearest_trigonometric_failure(down) / w)
        return result

    return checks, offsets, [(plant, {"design": quasi})]


def _tail(requirements, members) -> float:
    """A frequency beyond which no frequency-wise check can fail for any plant of the
    family spanned by ``members`` (the ends of the searched range; every coefficient is
    affine in the parameter, so its extremes are there), from coefficient bounds
    (:func:`~synth.analysis.parameter_margins.family_tail_frequency`): the loops'
    ``|C| < (1 - alpha) |P|``, and the joint inertia dominating, ``Jj w^2 |N| >= r Ks |D|``
    with ``r = max(1 / sin psi, 1 + R)`` (ψ and the joint-loop margin R; docs/theory.md §5c).
    """
    alpha = required_disk_radius(math.radians(requirements.phase_margin_deg))
    ratio = max(1 / math.sin(max(requirements.psi_rad, 1e-3)), 1 + requirements.joint_margin)
    high = 1.0
    for kind in members[0][1]:
        quasis = [q[kind] for _, q in members]
        for name in ("denominator", "numerator"):
            high = max(high, family_tail_frequency([q[name].P for q in quasis],
                                                   [q[name].C / (1 - alpha) for q in quasis]))
        big, small = [], []
        for member, q in members:
            den, num = q[kind]["denominator"], q[kind]["numerator"]
            size = len(num.P) + 2
            big.append(member.Jj * np.pad(num.P, (0, 2)))
            small.append(np.abs(member.Jj * np.pad(num.C, (size - len(num.C) - 2, 2)))
                         + ratio * member.Ks * (np.abs(np.pad(den.P, (size - len(den.P), 0)))
                                                + np.abs(np.pad(den.C, (size - len(den.C), 0)))))
        high = max(high, family_tail_frequency(big, small))
    return high


def _grid(w_low: float, w_high: float, delay_s: float, functions) -> np.ndarray:
    """Logarithmic points (with a delay also steps of ``DELAY_STEP / T``), halved wherever
    ``p / P`` of one of the quasi-polynomials ``functions`` (at the value) turns or
    changes size by more than 0.1 between neighbours (as the verifier's margin grid): a
    lightly damped root makes a narrow dip or phase turn that a fixed grid steps over."""
    grid = np.geomspace(w_low, w_high, GRID_POINTS)
    if delay_s > 0:
        grid = np.union1d(grid, np.arange(w_low, w_high, DELAY_STEP / delay_s))

    def values_at(w):  # p / P = 1 + exp(-sT) C / P: tends to 1, dips near a root
        s = 1j * w
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.array([q(s) / np.polyval(q.P, s) for q in functions])

    grid, _ = refine_where_turning(values_at, grid, what="the all-checks interval grid",
                                   rounds=RESOLVE_ROUNDS, phase_step_rad=0.1,
                                   log_magnitude_step=0.1, ignore_zeros=True)
    return grid


def _refined(offset, grid: np.ndarray, values: np.ndarray) -> tuple[float, float]:
    """The grid minimum of ``offset(w)``, refined between the neighbours of the worst grid
    point by :data:`REFINE_ROUNDS` rounds of a vectorised local grid of
    :data:`REFINE_POINTS` points, each round between the neighbours of the last round's
    minimum (the bracket shrinks ~8-fold a round): (offset, frequency)."""
    index = int(values.argmin())
    best, where = float(values[index]), float(grid[index])
    if not math.isfinite(best) or best == 0:
        return best, where
    lo, hi = grid[max(index - 1, 0)], grid[min(index + 1, len(grid) - 1)]
    for _ in range(REFINE_ROUNDS):
        local = np.linspace(lo, hi, REFINE_POINTS)
        found = offset(local)
        i = int(found.argmin())
        if found[i] < best:
            best, where = float(found[i]), float(local[i])
        lo, hi = local[max(i - 1, 0)], local[min(i + 1, REFINE_POINTS - 1)]
    return best, where


SCAN_POINTS = 8  # evenly spaced points tried towards the limit before the bisection


def _bisected(passes, value: float, limit: float) -> float:
    """The last passing point from ``value`` towards ``limit``: the first failure among
    :data:`SCAN_POINTS` evenly spaced points (the last just inside ``limit``), then a
    bisection back to the last passing one (a failure between scan points that recovers
    before the next is not seen); ``limit`` when every scan point passes."""
    if limit == value:
        return limit
    inside, outside = value, None
    for k in range(1, SCAN_POINTS + 1):
        point = value + (limit - value) * (k / SCAN_POINTS) * (1 - 1e-9)
        if not passes(point):
            outside = point
            break
        inside = point
    if outside is None:
        return limit
    while abs(outside - inside) > BISECTION_TOLERANCE * max(abs(value), abs(limit)):
        middle = 0.5 * (inside + outside)
        inside, outside = (middle, outside) if passes(middle) else (inside, middle)
    return inside


def _own_check(name, plant, gains, design, requirements, environment, certificate_frequency):
    """``passes(plant, design)`` for a check without frequency-wise structure, or None."""
    if name == THEOREM1:
        return lambda p, d: theory.theorem1_passive(p, gains)
    if name == THEOREM3:
        return lambda p, d: theory.theorem3(p, gains, requirements.psi_rad,
                                            certificate_frequency).passed
    if name == ENVIRONMENT and environment is not None:
        from .contact import coupled_stability_check

        return lambda p, d: coupled_stability_check(p, gains, d, environment).status == PASS
    return None


def all_checks_intervals(verdict, margins: dict, environment=None,
                         certificate_frequency: float | None = None
                         ) -> dict[str, AllChecksInterval | None]:
    """Per parameter (Jm, Bm, Ks, Jj, delay), the searched interval on which every required
    check of ``verdict`` passes, capped to the exact stability interval in ``margins``
    (:func:`synth.analysis.parameter_margins.parameter_margins`). None where that
    stability interval is unknown; "inconclusive" (``unknown``, the reason) when a budget
    or the deadline of :mod:`synth.core.budget` ends the search. ``environment`` (and
    ``certificate_frequency``) as given to :func:`synth.analysis.verify.verify`.
    """
    try:
        return _all_checks_intervals(verdict, margins, environment, certificate_frequency)
    except (budget.BudgetExceeded, ArithmeticError, ValueError, np.linalg.LinAlgError) as err:
        reason = f"{type(err).__name__}: {err}".splitlines()[0]
        unknown = End(math.nan, None, None, "inconclusive")
        return {name: None if margin.unknown else
                AllChecksInterval(unknown, unknown, unknown=reason)
                for name, margin in margins.items()}


def _all_checks_intervals(verdict, margins, environment, certificate_frequency):
    plant, gains, design, requirements = (verdict.plant, verdict.gains, verdict.design,
                                          verdict.requirements)
    required = {c.key for c in verdict.checks if c.required}
    failing = tuple(c.key for c in verdict.checks if c.required and c.status != PASS)
    natural = math.sqrt(plant.Ks / (plant.Jm + plant.Jj))
    models = {"nominal": DesignModel(), "design": design}
    quasi = {kind: characteristic_quasipolynomials(plant, gains, m) for kind, m in models.items()}
    families = {}  # per parameter: (frequency-wise checks, offsets, the family's ends)
    for name, margin in margins.items():
        if margin.unknown or failing or margin.stable[0] >= margin.stable[1]:
            continue
        families[name] = (_delay_family(plant, design, quasi["design"], requirements, required)
                          if name == "delay" else
                          _parameter_family(plant, gains, models, quasi, requirements, name,
                                            required, margin.stable))
    searched = [family for family in families.values() if family[0]]
    if searched:  # one grid for every parameter, up to the highest tail
        w_high = max(_tail(requirements, members) for _, _, members in searched)
        grid = _grid(1e-4 * natural, 1.2 * w_high, design.delay_s,
                     [*quasi["design"].values(), quasi["nominal"]["numerator"],
                      quasi["nominal"]["joint"]])
    result = {}
    for name, margin in margins.items():
        if margin.unknown:
            result[name] = None
            continue
        nominal = margin.nominal
        if failing or margin.stable[0] >= margin.stable[1]:
            at = End(nominal, failing[0] if failing else None, None, "the verifier at the value")
            result[name] = AllChecksInterval(at, at, failing or (
                STABILITY.get(margin.limited_by[0], margin.limited_by[0]),))
            continue
        ends = [End(margin.stable[side], STABILITY.get(margin.limited_by[side]),
                    margin.crossing_rad_s[side],
                    "stability crossing (exact); the other checks searched"
                    if margin.limited_by[side] else "limit")
                for side in (0, 1)]

        def at_value(q, name=name):
            if name == "delay":  # below the handled range (1e-12 s) the delay is 0
                return plant, DesignModel(q if q >= 1e-12 else 0.0, design.filter_cutoff_rad_s)
            return replace(plant, **{name: q}), design

        checks, offsets, _ = families[name]
        if checks:
            on_grid = offsets(grid)
            for side, sign in ((1, 1.0), (0, -1.0)):
                span = abs(margin.stable[side] - nominal)
                grid_best = min(float(on_grid[c][1 - side].min()) for c in checks)
                for check in checks:
                    values = on_grid[check][1 - side]
                    if not values.min() <= min(1.1 * grid_best, span):
                        continue  # refine only the checks that may end this side

                    def offset(w, check=check, side=side, offsets=offsets):
                        return offsets(w, check, 1 - side)[check][1 - side]

                    found, where = _refined(offset, grid, values)
                    if found < abs(ends[side].value - nominal):
                        ends[side] = End(nominal + sign * found, check, where,
                                         "frequency grid + local refinement")
        not_searched = []
        structured = {*STABILITY.values(), L1, L2, L3, NOMINAL_PSI, DESIGN_PSI}
        for check in sorted(required - structured, key=display):  # the order shown
            passes = _own_check(check, plant, gains, design, requirements, environment,
                                certificate_frequency)
            if passes is None:
                not_searched.append(check)
                continue
            if name == "delay" and check != ENVIRONMENT:
                continue  # Theorems 1 and 3 are nominal: the delay does not enter them
            for side in (0, 1):
                limit = ends[side].value
                end = _bisected(lambda q, passes=passes: passes(*at_value(q)), nominal, limit)
                if end != limit:
                    ends[side] = End(end, check, None, "bisection on the check")
        result[name] = AllChecksInterval(ends[0], ends[1], (), tuple(not_searched))
    return result
