"""Stability of retarded quasi-polynomials ``p(s) = P(s) + exp(-sT) C(s)`` (docs/theory.md §8).

Two independent methods:

* :func:`nyquist_rhp_count` — the argument principle along ``jw`` on an adaptive grid
  whose every step is certified (a derivative bound keeps ``p`` inside a disk that
  excludes 0, so the step's phase change is read exactly), closed by a proven tail.
* :func:`rightmost_roots` — spectral collocation of the delay equation
  (Breda–Maset–Vermiglio) then Newton on ``p``, accepting only residual-checked roots.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..core import budget, exact
from ..core.model import QuasiPolynomial

TAIL_RATIO = 0.5  # |C| <= TAIL_RATIO |P| beyond the grid


@dataclass(frozen=True)
class NyquistCount:
    """Right-half-plane root count by the argument principle (None: inconclusive)."""

    rhp_roots: int | None
    grid_points: int
    tail_from_rad_s: float
    winding_residual: float  # distance of the raw count from an integer
    reason: str = ""


def tail_frequency(P: np.ndarray, C: np.ndarray, ratio: float) -> float:
    """Smallest grid end ``w_max`` with ``|C(jw)| < ratio |P(jw)|`` for all ``w > w_max``.

    ``|C|^2 - ratio^2 |P|^2`` is a real polynomial in ``w`` with a negative leading
    coefficient (``deg C < deg P``); beyond its largest real root (isolated exactly)
    it is negative.
    """
    ratio_q = exact.to_rational([ratio])[0]
    c_re, c_im = exact.on_imaginary_axis(C)
    p_re, p_im = exact.on_imaginary_axis(P)
    difference = c_re**2 + c_im**2 - ratio_q**2 * (p_re**2 + p_im**2)
    roots = exact.positive_real_roots(difference)
    if not roots:
        return 0.0
    return float(roots[-1].upper().mid()) * (1 + 1e-12)


def _magnitude_bound(coefficients: np.ndarray, w: np.ndarray) -> np.ndarray:
    return np.polyval(np.abs(coefficients), w)


def nyquist_rhp_count(quasi: QuasiPolynomial,
                      max_points: int = budget.MAX_GRID_POINTS) -> NyquistCount:
    """Number of right-half-plane roots of ``quasi``: ``m/2 - Delta arg p(jw) / pi``.

    Every grid step ``[w_k, w_k+1]`` is certified: with ``L`` an upper bound of
    ``|d p(jw)/dw|`` there, ``L (w_k+1 - w_k) < |p(j w_k)|`` keeps the curve in a disk
    around ``p(j w_k)`` that excludes 0, so the step's phase change is
    ``angle(p_k+1 / p_k)``. Beyond ``w_max`` (``|C| < |P|/2``) the phase change is
    ``arg P`` in closed form plus a bounded term that cannot wind.

    A grid that would exceed ``max_points`` (a root near the axis, or ``T w_max`` too
    large) gives an inconclusive count (reason "budget: ...").
    """
    P, C, T = quasi.P, quasi.C, quasi.delay_s
    w_max = tail_frequency(P, C, TAIL_RATIO)
    p0 = quasi(0.0)
    if abs(p0) == 0:
        return NyquistCount(None, 0, w_max, math.nan, "root at s = 0")
    scale = max(w_max, _natural_frequency(P))
    grid = np.unique(np.concatenate([[0.0], np.geomspace(1e-6 * scale, max(w_max, 1e-6 * scale),
                                                         200)]))
    dP, dC = np.polyder(P), np.polyder(C) if len(C) > 1 else np.array([0.0])
    while True:
        budget.check("the Nyquist count")
        values = quasi(1j * grid)
        if np.any(values == 0):
            return NyquistCount(None, len(grid), w_max, math.nan,
                                "a root on or very near the imaginary axis")
        right = grid[1:]
        bound = (_magnitude_bound(dP, right) + _magnitude_bound(dC, right)
                 + T * _magnitude_bound(C, right))
        steps = np.diff(grid)
        magnitude = np.abs(values[:-1])
        phase_steps = np.angle(values[1:] / values[:-1])
        certified = (bound * steps < 0.9 * magnitude) & (np.abs(phase_steps) < math.pi / 8)
        if certified.all():
            break
        if len(grid) + np.count_nonzero(~certified) > max_points:
            return NyquistCount(None, len(grid), w_max, math.nan,
                                f"budget: the certified grid would exceed {max_points} points "
                                "(a root near the imaginary axis, or delay x bandwidth too "
                                "large)")
        refined = np.union1d(grid, 0.5 * (grid[:-1] + grid[1:])[~certified])
        if refined.size == grid.size:  # steps at float resolution: a root on the axis
            return NyquistCount(None, len(grid), w_max, math.nan,
                                "a root on or very near the imaginary axis (the certified "
                                "steps reached float resolution)")
        grid = refined
    winding = float(np.sum(phase_steps))
    end = grid[-1]
    if end > 0:
        for root in np.roots(P):
            winding += math.pi / 2 - math.atan2(end - root.imag, -root.real)
        z = np.exp(-1j * end * T) * np.polyval(C, 1j * end) / np.polyval(P, 1j * end)
        winding -= float(np.angle(1 + z))
    else:
        winding += quasi.degree * math.pi / 2 - float(np.angle(p0 / np.polyval(P, 1j)))
    raw = quasi.degree / 2 - winding / math.pi
    count = round(raw)
    residual = abs(raw - count)
    if residual > 0.1 or count < 0:
        return NyquistCount(None, len(grid), w_max, residual, "phase did not close")
    return NyquistCount(int(count), len(grid), w_max, residual)


def _natural_frequency(P: np.ndarray) -> float:
    roots = np.roots(P)
    nonzero = np.abs(roots[np.abs(roots) > 0])
    return float(nonzero.max()) if nonzero.size else 1.0


# ------------------------------------------------------------------ rightmost roots


@dataclass(frozen=True)
class RootsResult:
    """Residual-checked characteristic roots, rightmost first."""

    roots: np.ndarray
    rhp_roots: int
    rightmost_real: float
    discretisations: tuple[int, ...]


def _cheb(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Chebyshev points ``cos(pi j / n)`` and differentiation matrix (Trefethen, Spectral
    Methods in MATLAB, ``cheb.m``)."""
    x = np.cos(np.pi * np.arange(n + 1) / n)
    c = np.hstack([2.0, np.ones(n - 1), 2.0]) * (-1.0) ** np.arange(n + 1)
    dx = x[:, None] - x[None, :]
    D = np.outer(c, 1.0 / c) / (dx + np.eye(n + 1))
    D -= np.diag(D.sum(axis=1))
    return x, D


def _companion(quasi: QuasiPolynomial) -> tuple[np.ndarray, np.ndarray]:
    m = quasi.degree
    lead = quasi.P[0]
    a = quasi.P[1:] / lead
    c = np.zeros(m)
    c[m - len(quasi.C):] = quasi.C / lead
    A0 = np.diag(np.ones(m - 1), 1)
    A0[-1, :] = -a[::-1]
    A1 = np.zeros((m, m))
    A1[-1, :] = -c[::-1]
    return A0, A1


def _collocation_eigenvalues(quasi: QuasiPolynomial, n: int) -> np.ndarray:
    """Eigenvalues of the Chebyshev collocation of ``x' = A0 x(t) + A1 x(t - T)``."""
    A0, A1 = _companion(quasi)
    m = A0.shape[0]
    _, D = _cheb(n)
    generator = np.kron((2.0 / quasi.delay_s) * D, np.eye(m))
    generator[:m, :] = 0.0
    generator[:m, :m] = A0
    generator[:m, -m:] = A1
    from threadpoolctl import threadpool_limits

    # one BLAS thread: these matrices are small (<= 700), and on a shared machine a
    # multi-threaded eigensolver was measured 35 times slower (9.8 s against 0.26 s)
    with threadpool_limits(1):
        return np.linalg.eigvals(generator)


def _newton(quasi: QuasiPolynomial, guesses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Newton on ``p(s)`` from every guess at once; returns the roots and their relative
    residuals ``|p(s)| / (|P|(|s|) + |e^{-sT}| |C|(|s|))`` (non-finite where it diverged)."""
    s = np.asarray(guesses, dtype=complex).copy()
    active = np.ones(s.shape, dtype=bool)
    with np.errstate(all="ignore"):
        for _ in range(60):
            step = quasi(s[active]) / quasi.derivative(s[active])
            s[active] -= step
            done = ~(np.abs(step) > 1e-14 * np.maximum(1.0, np.abs(s[active])))
            active[np.flatnonzero(active)[done]] = False
            if not active.any():
                break
        terms = (np.polyval(np.abs(quasi.P), np.abs(s))
                 + np.abs(np.exp(-s * quasi.delay_s)) * np.polyval(np.abs(quasi.C), np.abs(s)))
        residuals = np.abs(quasi(s)) / terms
    return s, np.where(np.isfinite(residuals), residuals, np.inf)


def rightmost_roots(quasi: QuasiPolynomial, how_many: int = 12,
                    tolerance: float = 1e-9) -> RootsResult:
    """Rightmost characteristic roots of ``quasi`` (docs/theory.md §8).

    With no delay: the roots of the polynomial ``P + C``. With delay: collocation at
    two discretisation sizes, the rightmost eigenvalues of each refined by Newton on
    ``p(s)``; a root is kept when its relative residual is below ``tolerance`` and both
    discretisations lead to it.
    """
    if quasi.delay_s == 0:
        roots = np.roots(quasi.nominal())
        order = np.argsort(-roots.real)
        roots = roots[order]
        return RootsResult(roots, int(np.sum(roots.real > 0)), float(roots.real.max()), ())
    radius = max(tail_frequency(quasi.P, quasi.C, 1.0), _natural_frequency(quasi.P))
    base = int(min(120, max(24, math.ceil(3 * radius * quasi.delay_s) + 16)))
    sizes = (base, base + 12)
    per_size = []
    for n in sizes:
        budget.check("the rightmost roots")
        eig = _collocation_eigenvalues(quasi, n)
        eig = eig[np.argsort(-eig.real)][: how_many * 2]
        found = []
        for root, residual in zip(*_newton(quasi, eig), strict=True):
            if residual < tolerance and not any(abs(root - r) < 1e-7 * max(1, abs(r))
                                                for r in found):
                found.append(root)
        per_size.append(found)
    agreed = [r for r in per_size[0]
              if any(abs(r - q) < 1e-6 * max(1.0, abs(r)) for q in per_size[1])]
    roots = np.array(sorted(agreed, key=lambda r: -r.real)[:how_many], dtype=complex)
    rightmost = float(roots.real.max()) if roots.size else math.nan
    return RootsResult(roots, int(np.sum(roots.real > 0)), rightmost, sizes)
