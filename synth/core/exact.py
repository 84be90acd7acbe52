"""Exact polynomial sign questions in rational arithmetic (python-flint).

Floats convert to rationals exactly, so a verdict here is about the very numbers the
user gave. Real roots are isolated by FLINT/Arb (``fmpz_poly.complex_roots``, which
returns real roots with an exactly zero imaginary part and certified enclosures).
"""

from __future__ import annotations

import functools
import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from fractions import Fraction

import flint

from . import budget


def to_rational(coefficients: Sequence[float]) -> list[flint.fmpq]:
    """Exact rationals of float coefficients (highest power first)."""
    result = []
    for value in coefficients:
        fraction = Fraction(value)  # exact for a float
        result.append(flint.fmpq(fraction.numerator, fraction.denominator))
    return result


def to_float(value: flint.fmpq) -> float:
    """Nearest float of a rational of any size (``±inf`` beyond the float range)."""
    fraction = Fraction(int(value.p), int(value.q))
    try:
        return float(fraction)
    except OverflowError:
        return math.inf if fraction > 0 else -math.inf


def rational_poly(coefficients: Sequence) -> flint.fmpq_poly:
    """An ``fmpq_poly`` from coefficients, highest power first (floats or rationals)."""
    values = [c if isinstance(c, flint.fmpq) else to_rational([c])[0] for c in coefficients]
    return flint.fmpq_poly(list(reversed(values)))


@dataclass(frozen=True)
class RouthResult:
    """Routh array first column and the verdict it gives."""

    first_column: tuple[flint.fmpq, ...]
    hurwitz: bool
    rhp_roots: int | None  # None when a zero in the first column leaves the count open

    @property
    def first_column_float(self) -> list[float]:
        return [to_float(c) for c in self.first_column]


def routh_hurwitz(coefficients: Sequence[float]) -> RouthResult:
    """Exact Routh–Hurwitz test of a real polynomial (highest power first).

    Hurwitz (all roots in the open left half-plane) iff every first-column entry has
    the sign of the leading coefficient. A zero entry means a root on or right of the
    imaginary axis; the right-half-plane count is then left open (``None``).
    """
    coeffs = to_rational(coefficients)
    while coeffs and coeffs[0] == 0:
        coeffs.pop(0)
    if len(coeffs) < 2:
        raise ValueError("Routh test needs a polynomial of degree at least one")
    rows = [coeffs[0::2], coeffs[1::2]]
    width = len(rows[0])
    rows[1] = rows[1] + [flint.fmpq(0)] * (width - len(rows[1]))
    first = [rows[0][0], rows[1][0]]
    degree = len(coeffs) - 1
    zero_found = first[1] == 0
    while len(first) < degree + 1 and not zero_found:
        above, current = rows[-2], rows[-1]
        nxt = [(current[0] * above[i + 1] - above[0] * current[i + 1]) / current[0]
               for i in range(width - 1)] + [flint.fmpq(0)]
        rows.append(nxt)
        first.append(nxt[0])
        zero_found = nxt[0] == 0
    if zero_found:
        return RouthResult(tuple(first), False, None)
    signs = [1 if c > 0 else -1 for c in first]
    changes = sum(1 for a, b in itertools.pairwise(signs) if a != b)
    return RouthResult(tuple(first), changes == 0, changes)


def positive_real_roots(poly: flint.fmpq_poly) -> list[flint.arb]:
    """Certified enclosures of the distinct real roots > 0, ascending."""
    if poly.degree() < 1:
        return []
    integer = flint.fmpz_poly([int(c * poly.denom()) for c in poly.coeffs()])
    roots = []
    for root, _multiplicity in integer.complex_roots():
        if not root.imag == 0 or root.real < 0 or root.real == 0:
            continue  # non-real (Arb returns real roots with an exact zero imaginary part)
        if not root.real > 0:
            raise ArithmeticError("a real root could not be separated from zero")
        roots.append(root.real)
    return sorted_disjoint(roots)


def _compare(left: flint.arb, right: flint.arb) -> int:
    if left < right:
        return -1
    if right < left:
        return 1
    raise ArithmeticError("root enclosures overlap at this precision")


def sorted_disjoint(roots: list[flint.arb]) -> list[flint.arb]:
    """Enclosures sorted by certified comparison; overlap raises ``ArithmeticError``."""
    return sorted(roots, key=functools.cmp_to_key(_compare))


def sample_points_between(roots: list[flint.arb]) -> list[flint.fmpq]:
    """One rational point in each open interval cut out of ``(0, inf)`` by ``roots``."""
    edges = [flint.arb(0), *roots]
    points = []
    for left, right in itertools.pairwise(edges):
        mid = _rational_between(left, right)
        points.append(mid)
    points.append(_rational_beyond(roots[-1] if roots else flint.arb(0)))
    return points


def _rational_beyond(ball: flint.arb) -> flint.fmpq:
    """A rational above ``ball`` (exact: no float, so any size works)."""
    return 2 * abs(rational_enclosure(ball)[1]) + 1


def rational_enclosure(value: flint.arb) -> tuple[flint.fmpq, flint.fmpq]:
    """Rationals ``lo <= value <= hi`` from an Arb ball (its exact dyadic end points)."""
    def to_fmpq(ball: flint.arb) -> flint.fmpq:
        mantissa, exponent = ball.man_exp()
        return flint.fmpq(mantissa) * flint.fmpq(2) ** int(exponent)

    return to_fmpq(value.lower()), to_fmpq(value.upper())


def _rational_between(left: flint.arb, right: flint.arb) -> flint.fmpq:
    """A rational strictly between two disjoint balls (exact end points, any closeness)."""
    _, left_top = rational_enclosure(left)
    right_bottom, _ = rational_enclosure(right)
    if not left_top < right_bottom:
        raise ArithmeticError("two real-root enclosures overlap")
    return (left_top + right_bottom) / 2


def with_rising_precision(decide):
    """Run ``decide()`` at 53, 212, 848 and then 3392 bits until root enclosures separate.

    The answer never depends on the precision, only whether it can be reached; at the
    last one an ``ArithmeticError`` propagates (the caller reports "inconclusive").
    """
    saved = flint.ctx.prec
    try:
        for bits in (53, 212, 848):
            budget.check("exact root isolation")
            flint.ctx.prec = bits
            try:
                return decide()
            except ArithmeticError:
                pass
        flint.ctx.prec = 3392
        return decide()
    finally:
        flint.ctx.prec = saved


def witness_where_both_positive(
    first: flint.fmpq_poly, second: flint.fmpq_poly
) -> flint.fmpq | None:
    """A rational ``w > 0`` with ``first(w) > 0`` and ``second(w) > 0``, or None if none exists.

    Exact: the real roots of ``first`` and ``second`` cut ``(0, inf)`` into intervals of
    constant signs; one sample point per interval decides.
    """
    return with_rising_precision(lambda: _witness(first, second))


def _squarefree(poly: flint.fmpq_poly) -> flint.fmpq_poly:
    return poly if poly.degree() < 1 else poly / poly.gcd(poly.derivative())


def joint_positive_roots(first: flint.fmpq_poly, second: flint.fmpq_poly) -> list[flint.arb]:
    """Disjoint enclosures of the distinct roots > 0 of ``first * second``, ascending.

    The product's roots are those of three pairwise coprime factors (the squarefree
    parts' gcd and cofactors), isolated one factor at a time: nearly shared roots of
    ``first`` and ``second`` then cost precision, never a badly clustered product.
    """
    sf1, sf2 = _squarefree(first), _squarefree(second)
    common = sf1.gcd(sf2)
    roots = []
    for factor in (common, sf1 / common, sf2 / common):
        roots.extend(positive_real_roots(factor))
    return sorted_disjoint(roots)


def _witness(first: flint.fmpq_poly, second: flint.fmpq_poly) -> flint.fmpq | None:
    if first.is_zero() or second.is_zero():
        return None
    for point in sample_points_between(joint_positive_roots(first, second)):
        if first(point) > 0 and second(point) > 0:
            return point
    return None


def nonnegative_beyond(poly: flint.fmpq_poly, start: flint.fmpq) -> bool:
    """Exactly: ``poly(u) >= 0`` for every ``u >= start``."""
    return with_rising_precision(lambda: _nonnegative_beyond(poly, start))


def _nonnegative_beyond(poly: flint.fmpq_poly, start: flint.fmpq) -> bool:
    if poly.is_zero():
        return True
    if poly(start) < 0:
        return False
    roots = [r for r in positive_real_roots(poly) if not r < flint.arb(start)]
    edges = [flint.arb(start), *roots]
    for left, right in itertools.pairwise(edges):
        if left.overlaps(right):
            continue
        if poly(_rational_between(left, right)) < 0:
            return False
    beyond = _rational_beyond(edges[-1])
    return bool(poly(beyond) >= 0)


def on_imaginary_axis(coefficients: Sequence) -> tuple[flint.fmpq_poly, flint.fmpq_poly]:
    """Real polynomials ``(R, I)`` in ``w`` with ``a(jw) = R(w) + j I(w)``, exactly."""
    values = [c if isinstance(c, flint.fmpq) else to_rational([c])[0] for c in coefficients]
    lowest_first = list(reversed(values))
    real = [flint.fmpq(0)] * len(lowest_first)
    imag = [flint.fmpq(0)] * len(lowest_first)
    for power, c in enumerate(lowest_first):
        sign = -1 if (power // 2) % 2 else 1  # j^power = sign * (1 or j)
        (imag if power % 2 else real)[power] = sign * c
    return flint.fmpq_poly(real), flint.fmpq_poly(imag)


@dataclass(frozen=True)
class SchurResult:
    """Schur–Cohn (Jury) recursion: reflection coefficients and the verdict they give."""

    reflection: tuple[flint.fmpq, ...]
    schur: bool
    outside_roots: int | None  # None when a step is singular (|a_0| = |a_n|): count left open

    @property
    def reflection_float(self) -> list[float]:
        return [to_float(k) for k in self.reflection]


def schur_cohn(coefficients: Sequence) -> SchurResult:
    """Exact Schur–Cohn (Jury) test of a real polynomial in ``z`` (highest power first).

    Schur stable (every root strictly inside the unit circle) iff each step of the
    recursion ``p -> (a_n p(z) - a_0 p*(z)) / z`` (``p*(z) = z^n p(1/z)``, ``a_0`` the
    constant and ``a_n`` the leading coefficient) has ``|a_0| < |a_n|``: the discrete
    counterpart of :func:`routh_hurwitz`. By Rouché's theorem each step keeps the number
    of roots inside (``|a_0| < |a_n|``) or maps it to ``n - 1 -`` that of the next
    polynomial (``|a_0| > |a_n|``), which counts the roots outside exactly; a root on the
    unit circle forces ``|a_0| = |a_n|`` at some step (both ``p`` and ``p*`` keep it).
    Such a step polynomial cannot be Schur (its roots' product has modulus one), so
    ``schur`` is then False, exactly; only the count is left open (``None``). Rational arithmetic:
    floats convert exactly, each step is normalised to a monic polynomial.
    """
    coeffs = [c if isinstance(c, flint.fmpq) else to_rational([c])[0] for c in coefficients]
    while coeffs and coeffs[0] == 0:
        coeffs.pop(0)
    if len(coeffs) < 2:
        raise ValueError("Schur–Cohn test needs a polynomial of degree at least one")
    poly = [c / coeffs[0] for c in coeffs]  # monic, highest power first
    reflection: list[flint.fmpq] = []
    flips: list[bool] = []  # per step: was |a_0| > |a_n| (1 = leading after normalising)
    while len(poly) > 1:
        k = poly[-1]
        reflection.append(k)
        if abs(k) == 1:
            return SchurResult(tuple(reflection), False, None)
        flips.append(abs(k) > 1)
        # (p - k p*) / z, p* = reversed coefficients; the constant term cancels exactly
        # and the leading one is 1 - k^2 != 0
        reduced = [a - k * b for a, b in zip(poly, reversed(poly), strict=True)][:-1]
        poly = [c / reduced[0] for c in reduced]
    inside = 0  # roots inside the unit circle of the final constant polynomial
    for degree, flipped in zip(range(1, len(flips) + 1), reversed(flips), strict=True):
        inside = degree - 1 - inside if flipped else inside + 1
    outside = len(coeffs) - 1 - inside
    return SchurResult(tuple(reflection), outside == 0, outside)
