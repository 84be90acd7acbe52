"""An upper bound on the stiffness any gains can reach (docs/theory.md §14): *searched*,
since the loops' stability regions it rests on are found on a sampled arc.

Every requirement imposed at one frequency is a necessary condition, so the largest
stiffness ratio ``r = K1 / (Ks + K1 + K2)`` (paper eq. 3 at s = 0) over the gains that
meet the requirements at a *finite* set of frequencies bounds from above what any gains
meeting them at every frequency can reach. In the variables
``x = (K1, B1, Kp2, Bp2)`` with ``Kp2 = K1 + K2``, ``Bp2 = B1 + B2``:

* the L1 disk ``|1 + L1(jw)| >= alpha`` (docs/theory.md §3, §8) asks ``(K1, B1)`` to lie
  outside an ellipse (a disc in ``(K1, w B1)`` without a filter); a box of gains is
  infeasible for it iff its four ``(K1, B1)`` corners lie inside (the ellipse is convex):
  an exact box test. Likewise the L2 disk in ``(Kp2, Bp2)``;
* the ψ cone of the design-model joint port and of the nominal one (docs/theory.md §6):
  ``W = N conj(J)`` is a product of two affine forms in ``x``, so ``Im W`` and
  ``G = Re W sin psi + Im W cos psi`` are real quadratics; the requirement is the
  disjunction ``Im W <= 0 or G <= 0``, and a box where both are positive throughout (a
  lower bound of each quadratic over the box, by its centred form) is infeasible;
* the joint-loop disk ``|J_d|^2 >= R^2 |Ks D_d|^2`` when one is required (a quadratic);
* the nominal polynomials' Hurwitz conditions: ``K1 > 0``, ``Bm + B1 > 0``,
  ``Bm + Bp2 > 0``, ``Ks + Kp2 > 0`` and the quartic joint polynomial's Routh
  determinants (interval arithmetic);
* ``w = 0``: ``|1 + L2(0)| = (Ks + Kp2) / Ks >= alpha``;
* stability of the design-model loops (D-decomposition, docs/theory.md §11): a root
  crosses the imaginary axis exactly where ``(K1, B1)`` lies on the curve
  ``1 + L1(jw) = 0``; the stable gains are those inside its first arc (and right of
  ``K1 = 0``, the crossing at ``w = 0``). This ingredient is the one the bound *rests on*
  rather than proves: the region is checked by the verifier's root count at a point inside
  it (and tests count roots outside it), not proven to be the only stable one, and its
  extent (``K_max``, the branches' pads) is searched on a sampled arc, not padded by a
  proven bound (:class:`LoopRegion`).

The global maximum over a bounded box of gains is found by branch and bound: best-first,
boxes split in halves, each discarded when a test above proves it infeasible or when its
objective bound ``K1_hi / (Ks + Kp2_lo)`` falls below the best known value. The bound is
``max(best known value, largest objective bound of a box still open)``, valid whatever
the best known value is. Floats with a relative safety margin of ``SAFETY`` (far beyond
the rounding error of the frequency data) decide each test.

Digital controllers (``sampled``): the digital loops ``L1(z)``, ``L2(z)`` are affine in
the gains on the unit circle (:func:`synth.analysis.digital.digital_loop_forms`), so their
disks and D-decomposition regions take the same form, and the sampled-data joint port's
fundamental (:func:`synth.analysis.digital.fundamental_forms`) gives the ψ cone; the
nominal checks stay continuous, as in the sampled-data verdict. Robust (``scenarios``):
each further plant's requirements are necessary too (the box's vertices), the objective
stays the nominal plant's (docs/theory.md §11, robust synthesis).

The frequencies are chosen adaptively: the active ones of a given (verified) optimum
first, then the frequencies where the bound's maximiser violates the continuous
requirements (the verifier's worst points), until the gap stops shrinking or the budget
ends. A bound not closed to the target gap is reported as what it is: the bound reached
and its gap. This module never imports the optimiser.
"""

from __future__ import annotations

import heapq
import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..core import budget
from ..core.model import DesignModel, Gains, Plant, characteristic_quasipolynomials
from ..core.requirements import Requirements
from .margins import required_disk_radius

REGION_METHOD = ("searched: the arc sampled at 6000 frequencies, K_max refined by a local "
                 "search between the samples, the B branches padded by twice their largest "
                 "chord deviation; no proven bound between the samples")
SAFETY = 1e-9  # relative margin of every infeasibility test (rounding is ~1e-15)
ARC_POINTS = 6000  # samples of the first D-decomposition arc of each loop
BATCH = 256  # boxes split per step of the branch and bound (vectorised tests)
DEFAULT_GAP = 0.005  # the relative gap at which one branch and bound stops
INITIAL_GRID = 10  # log-spaced frequencies added to the optimum's active ones
MAX_BOXES = 400_000  # open boxes at most (memory), else the bound reached is reported


# ------------------------------------------------------------------ frequency data


def _basis_forms(plant: Plant, design: DesignModel, w: np.ndarray) -> dict[str, tuple]:
    """Complex affine forms ``(a0, A)`` with value ``a0 + A @ x`` at each frequency, for
    ``x = (K1, B1, Kp2, Bp2)``: the design-model denominator ``D_d`` (times its filter
    factor), numerator ``N_d`` and joint ``J_d`` quasi-polynomials of docs/theory.md §2,
    evaluated with :func:`~synth.core.model.characteristic_quasipolynomials` at unit gains."""
    s = 1j * np.asarray(w, dtype=float)
    basis = [Gains(1.0, 0.0, -1.0, 0.0), Gains(0.0, 1.0, 0.0, -1.0),
             Gains(0.0, 0.0, 1.0, 0.0), Gains(0.0, 0.0, 0.0, 1.0)]
    zero = characteristic_quasipolynomials(plant, Gains(0.0, 0.0, 0.0, 0.0), design)
    forms = {}
    for name in ("denominator", "numerator", "joint"):
        a0 = zero[name](s)
        columns = [characteristic_quasipolynomials(plant, g, design)[name](s) - a0
                   for g in basis]
        forms[name] = (a0, np.stack(columns, axis=-1))
    return forms


@dataclass
class _Quadratic:
    """Real quadratics ``c + g @ x + x @ Q @ x`` at F frequencies: c (F,), g (F,4), Q (F,4,4)."""

    c: np.ndarray
    g: np.ndarray
    Q: np.ndarray

    def at(self, x: np.ndarray) -> np.ndarray:
        """Values at points x (N,4): (N, F)."""
        return (self.c[None] + x @ self.g.T + np.einsum("ni,fij,nj->nf", x, self.Q, x))

    def lower(self, mid: np.ndarray, half: np.ndarray) -> np.ndarray:
        """A lower bound over each box ``mid ± half`` (N,4): (N, F). Centred form:
        ``q(m + d) = q(m) + grad(m) d + d Q d`` with ``|d_i| <= h_i``."""
        value = self.at(mid)
        grad = self.g[None] + 2 * np.einsum("fij,nj->nfi", self.Q, mid)
        linear = np.einsum("nfi,ni->nf", np.abs(grad), half)
        diagonal = np.einsum("fi,ni->nf", np.minimum(np.diagonal(self.Q, axis1=1, axis2=2), 0),
                             half**2)
        off = np.abs(self.Q) * (1 - np.eye(4))[None]
        cross = np.einsum("ni,fij,nj->nf", half, off, half)
        return value - linear + diagonal - cross

    def upper(self, mid: np.ndarray, half: np.ndarray) -> np.ndarray:
        return -_Quadratic(-self.c, -self.g, -self.Q).lower(mid, half)

    def magnitude(self, mid: np.ndarray, half: np.ndarray) -> np.ndarray:
        """(N, F) the sum of the terms' absolute values over each box: the scale of the
        rounding errors in the bounds above (their tests ask SAFETY times this)."""
        a = np.abs(mid) + half
        return (np.abs(self.c)[None] + a @ np.abs(self.g).T
                + np.einsum("ni,fij,nj->nf", a, np.abs(self.Q), a))


def _product(a: tuple, b: tuple) -> tuple[_Quadratic, _Quadratic]:
    """Re and Im of ``(a0 + A x) conj(b0 + B x)`` as real quadratics."""
    a0, A = a
    b0, B = b
    c = a0 * np.conj(b0)
    g = A * np.conj(b0)[:, None] + a0[:, None] * np.conj(B)
    M = np.einsum("fi,fj->fij", A, np.conj(B))
    M = 0.5 * (M + np.transpose(M, (0, 2, 1)))
    return (_Quadratic(c.real, g.real, M.real), _Quadratic(c.imag, g.imag, M.imag))


def _scaled(q: _Quadratic, scale: np.ndarray) -> _Quadratic:
    return _Quadratic(q.c / scale, q.g / scale[:, None], q.Q / scale[:, None, None])


@dataclass
class _Disks:
    """``|p0 + p @ y|^2 >= alpha^2 |p0|^2`` for y in a 2-D plane of x, at F frequencies."""

    p0: np.ndarray  # (F,) complex
    p: np.ndarray  # (F, 2) complex
    radius2: np.ndarray  # (F,) alpha^2 |p0|^2 (1 - SAFETY)

    def all_corners_inside(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """(N,) True where some frequency's ellipse holds the whole box ``[lo, hi]`` (N,2)."""
        inside = np.ones((lo.shape[0], self.p0.size), dtype=bool)
        for a in (lo[:, 0], hi[:, 0]):
            for b in (lo[:, 1], hi[:, 1]):
                value = self.p0[None] + a[:, None] * self.p[None, :, 0] + b[:, None] * self.p[
                    None, :, 1]
                inside &= (value.real**2 + value.imag**2) < self.radius2[None]
        return inside.any(axis=1)

    def violated(self, y: np.ndarray) -> np.ndarray:
        value = self.p0[None] + y @ self.p.T
        return ((value.real**2 + value.imag**2) < self.radius2[None]).any(axis=1)


@dataclass
class Scenario:
    """The finite-frequency requirements of one plant and design model."""

    plant: Plant
    design: DesignModel
    frequencies: np.ndarray
    disks: tuple  # L1 on (K1, B1), L2 on (Kp2, Bp2)
    cones: list  # (Im W, G) quadratic pairs: design model, nominal
    joint_disk: _Quadratic | None
    regions: tuple  # LoopRegion of L1, L2


TO_GAINS = np.array([[1.0, 0, 0, 0], [0, 1.0, 0, 0], [-1.0, 0, 1.0, 0], [0, -1.0, 0, 1.0]])
# (K1, B1, K2, B2) = TO_GAINS @ (K1, B1, Kp2, Bp2)


def _scenario(plant: Plant, design: DesignModel, requirements: Requirements,
              frequencies: np.ndarray, regions: tuple, sampled=None) -> Scenario:
    """The sampled requirements of one plant; with ``sampled`` (a digital controller) the
    digital loops' unit-circle disks and the sampled-data fundamental's ψ cone replace the
    design model's (:mod:`synth.analysis.digital`; no joint disk), the nominal checks stay."""
    w = np.asarray(frequencies, dtype=float)
    alpha = required_disk_radius(math.radians(requirements.phase_margin_deg))
    forms = _basis_forms(plant, design, w)
    nominal = _basis_forms(plant, DesignModel(), w)
    disks = []
    for loop in ("L1", "L2"):
        p0, p = _plane_forms(plant, design, loop, sampled)(w)
        disks.append(_Disks(p0, p, alpha**2 * np.abs(p0)**2 * (1 - SAFETY)))
    disks = tuple(disks)
    if sampled is not None:
        from .digital import fundamental_forms

        (n0, N), (d0, D) = fundamental_forms(plant, sampled, w)
        forms = {"numerator": (n0, N @ TO_GAINS), "joint": (d0, D @ TO_GAINS)}
    psi = requirements.psi_rad
    cones = []  # the design-model cone is required by the design certificate only
    for family in ((forms, nominal) if requirements.certificate == "design" else (nominal,)):
        n, j = family["numerator"], family["joint"]
        scale = (np.abs(n[0]) + np.abs(n[1]).sum(axis=1)) * (np.abs(j[0]) + np.abs(j[1]).sum(
            axis=1))
        re_w, im_w = (_scaled(q, scale) for q in _product(n, j))
        g = _Quadratic(re_w.c * math.sin(psi) + im_w.c * math.cos(psi),
                       re_w.g * math.sin(psi) + im_w.g * math.cos(psi),
                       re_w.Q * math.sin(psi) + im_w.Q * math.cos(psi))
        cones.append((im_w, g))
    joint_disk = None
    if requirements.joint_margin > 0 and sampled is None:
        j, d = forms["joint"], forms["denominator"]
        d = (plant.Ks * d[0], plant.Ks * d[1])
        jj, dd = _product(j, j)[0], _product(d, d)[0]
        r2 = requirements.joint_margin**2
        scale = (np.abs(d[0]) + np.abs(d[1]).sum(axis=1)) ** 2
        joint_disk = _scaled(_Quadratic(jj.c - r2 * dd.c, jj.g - r2 * dd.g, jj.Q - r2 * dd.Q),
                             scale)
    return Scenario(plant, design, w, disks, cones, joint_disk, regions)


# ------------------------------------------------------------------ stability regions


def _range_table(values: np.ndarray, op) -> list[np.ndarray]:
    """Sparse table for O(1) range ``op`` (``np.maximum``/``np.minimum``) queries."""
    table = [values]
    step = 1
    while 2 * step <= values.size:
        previous = table[-1]
        table.append(op(previous[:-step], previous[step:]))
        step *= 2
    return table


def _range_query(table: list[np.ndarray], op, a: np.ndarray, b: np.ndarray, empty: float
                 ) -> np.ndarray:
    """``op`` over ``values[a:b]`` for each pair (``empty`` where ``a >= b``)."""
    length = np.maximum(b - a, 1)
    level = np.floor(np.log2(length)).astype(int)
    result = np.full(a.shape, empty)
    for k in np.unique(level):
        sel = (level == k) & (b > a)
        if sel.any():
            row = table[k]
            result[sel] = op(row[a[sel]], row[b[sel] - (1 << k)])
    return result


@dataclass(frozen=True)
class LoopRegion:
    """The region of one motor loop's gain plane inside its first D-decomposition arc.

    The arc ``1 + L(jw) = 0``, solved for the loop's gain pair ``(K, B)`` from ``w = 0+``
    to its return to the ``w = 0`` line ``K = k0`` (L1: ``k0 = 0``; L2: ``k0 = -Ks``),
    has ``K`` rising then falling (checked), so the region is
    ``{k0 <= K <= K_max, lower(K) <= B <= upper(K)}`` with the two branches sampled at
    ``k_lower``/``b_lower`` and ``k_upper``/``b_upper`` (K increasing); ``pad`` estimates
    the branches' deviation from their chords (twice the largest seen at the samples).
    ``K_max`` is *searched*: the largest sample of the arc refined by a local search
    between its neighbours, with no proven bound on what lies between the samples; so is
    ``pad``. The bound therefore rests on the region, as :data:`RESTS_ON` says.
    """

    k_lower: np.ndarray
    b_lower: np.ndarray
    k_upper: np.ndarray
    b_upper: np.ndarray
    k0: float
    return_rad_s: float
    pad: float

    @property
    def lo(self) -> np.ndarray:
        return np.array([self.k0, min(self.b_lower.min(), self.b_upper.min()) - self.pad])

    @property
    def hi(self) -> np.ndarray:
        return np.array([self.k_lower[-1], max(self.b_lower.max(), self.b_upper.max())
                         + self.pad])

    @property
    def k_max(self) -> float:
        """The largest K on the arc (searched: see the class docstring)."""
        return float(self.k_lower[-1])

    def to_dict(self) -> dict:
        return {"k_max": self.k_max, "k0": self.k0, "return_rad_s": self.return_rad_s,
                "b_pad": self.pad, "method": REGION_METHOD}

    def path(self) -> LoopRegion:  # the tests below take the region itself
        return self

    def contains(self, y: np.ndarray) -> np.ndarray:
        """(N,) points y (N,2) inside the region."""
        k, b = y[:, 0], y[:, 1]
        inside = (k > self.k0) & (k < self.k_lower[-1])
        return (inside & (b >= np.interp(k, self.k_lower, self.b_lower) - self.pad)
                & (b <= np.interp(k, self.k_upper, self.b_upper) + self.pad))

    def outside(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """(N,) True where the box ``[lo, hi]`` (N,2) does not meet the region."""
        k_lo = np.maximum(lo[:, 0], self.k0)
        k_hi = np.minimum(hi[:, 0], self.k_lower[-1])
        empty = k_lo > k_hi
        k_lo, k_hi = np.minimum(k_lo, k_hi), k_hi
        tables = _tables(self)
        top = self._extreme(self.k_upper, self.b_upper, tables[0], np.maximum, k_lo, k_hi,
                            -np.inf)
        bottom = self._extreme(self.k_lower, self.b_lower, tables[1], np.minimum, k_lo, k_hi,
                               np.inf)
        return empty | (lo[:, 1] > top + self.pad) | (hi[:, 1] < bottom - self.pad)

    @staticmethod
    def _extreme(k, b, table, op, k_lo, k_hi, empty):
        a = np.searchsorted(k, k_lo, side="right")
        z = np.searchsorted(k, k_hi, side="left")
        inner = _range_query(table, op, a, z, empty)
        return op(op(inner, np.interp(k_lo, k, b)), np.interp(k_hi, k, b))


_TABLES: dict[int, tuple] = {}


def _tables(region: LoopRegion) -> tuple:
    key = id(region)
    if key not in _TABLES:
        _TABLES[key] = (_range_table(region.b_upper, np.maximum),
                        _range_table(region.b_lower, np.minimum), region)
    return _TABLES[key]


def _plane_forms(plant: Plant, design: DesignModel, loop: str, sampled=None):
    """``forms(w) -> (a0, A)``: the loop's characteristic value ``a0 + A @ (K, B)`` in its
    gain plane (L1: ``(K1, B1)``, L2: ``(Kp2, Bp2)``); with ``sampled`` the digital loop's
    ``1 + L(e^{jw Ts})`` (:func:`synth.analysis.digital.digital_loop_forms`)."""
    columns = slice(0, 2) if loop == "L1" else slice(2, 4)
    if sampled is not None:
        from .digital import digital_loop_forms

        def forms(w):
            A = digital_loop_forms(plant, sampled, w)[loop][:, columns]
            return np.ones(A.shape[0], dtype=complex), A
        return forms
    name = "denominator" if loop == "L1" else "numerator"

    def forms(w):
        a0, A = _basis_forms(plant, design, w)[name]
        return a0, A[:, columns]
    return forms


def loop_region(plant: Plant, design: DesignModel, loop: str, sampled=None) -> LoopRegion:
    """The first D-decomposition arc of L1 (``loop = "L1"``, gains ``(K1, B1)``) or L2
    (``(Kp2, Bp2)``), docs/theory.md §11: at each ``w`` the gain pair with
    ``1 + L(jw) = 0`` solves two real linear equations (with ``sampled``: the digital loop
    on the unit circle, ``w`` up to the Nyquist frequency)."""
    k0 = 0.0 if loop == "L1" else -plant.Ks
    plane = _plane_forms(plant, design, loop, sampled)

    def arc(w):
        a0, A = plane(w)
        matrix = np.stack([np.stack([A[:, 0].real, A[:, 1].real], -1),
                           np.stack([A[:, 0].imag, A[:, 1].imag], -1)], axis=1)
        rhs = np.stack([-a0.real, -a0.imag], -1)
        return np.linalg.solve(matrix, rhs[..., None])[..., 0]

    scale = math.sqrt(plant.Ks / plant.Jm)
    top = 1e3 * scale if design.delay_s == 0 else max(40 / design.delay_s, 10 * scale)
    if sampled is not None:
        top = math.pi / sampled.sample_period_s * (1 - 1e-9)
    w = np.geomspace(1e-6 * scale, top, 20_000)
    points = arc(w)
    below = points[:, 0] - k0
    crossing = np.nonzero((below[1:] <= 0) & (below[:-1] > 0) & (w[1:] > 1e-3 * scale))[0]
    if crossing.size == 0:
        raise ValueError(f"the D-decomposition arc of {loop} does not return to K = {k0:g}")
    w_return = float(w[crossing[0] + 1])
    w = np.concatenate([np.geomspace(1e-6 * scale, 0.05 * w_return, ARC_POINTS // 4),
                        np.linspace(0.05 * w_return, w_return, ARC_POINTS)[1:]])
    points = arc(w)
    k, b = points[:, 0], points[:, 1]
    peak = int(k.argmax())
    if not (np.all(np.diff(k[:peak + 1]) > 0) and np.all(np.diff(k[peak:]) < 0)):
        raise ValueError(f"the D-decomposition arc of {loop} is not single-peaked in K")
    if 0 < peak < k.size - 1:  # K_max between the samples: a local search (not proven)
        from scipy.optimize import minimize_scalar

        found = minimize_scalar(lambda x: -arc(np.array([x]))[0, 0], method="bounded",
                                bounds=(w[peak - 1], w[peak + 1]),
                                options={"xatol": 1e-12 * w[peak]})
        top_point = arc(np.array([found.x]))[0]
        if top_point[0] > k[peak]:
            k, b = k.copy(), b.copy()
            k[peak], b[peak] = top_point
    chord = np.abs(b[1:-1] - 0.5 * (b[:-2] + b[2:]))
    pad = 2 * float(chord.max()) + SAFETY * float(np.abs(b).max())
    return LoopRegion(k[:peak + 1], b[:peak + 1], k[peak:][::-1], b[peak:][::-1], k0,
                      w_return, pad)


def _outside(region: LoopRegion, path, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """(N,) True where the box ``[lo, hi]`` (N,2) does not meet the region."""
    return region.outside(lo, hi)


# ------------------------------------------------------------------ the branch and bound


@dataclass
class BranchAndBound:
    """One branch and bound on a finite frequency set."""

    bound: float  # upper bound on the stiffness ratio (valid)
    best: float  # the best value known (the incumbent given, or a relaxation point)
    maximiser: np.ndarray | None  # x = (K1, B1, Kp2, Bp2) of the best relaxation point
    boxes: int  # boxes processed
    open_boxes: int
    closed: bool  # stopped at the target gap
    seconds: float
    stopped: str = "gap"  # gap | time | boxes
    open: tuple | None = None  # (lo, hi, domain width) of the boxes left open


def _domain(scenarios: list[Scenario], alpha: float) -> tuple[np.ndarray, np.ndarray]:
    """The box of ``x`` every scenario's stability regions and linear conditions allow."""
    lo = np.full(4, -np.inf)
    hi = np.full(4, np.inf)
    for sc in scenarios:
        r1, r2 = sc.regions
        lo[:2], hi[:2] = np.maximum(lo[:2], r1.lo), np.minimum(hi[:2], r1.hi)
        lo[2:], hi[2:] = np.maximum(lo[2:], r2.lo), np.minimum(hi[2:], r2.hi)
        p = sc.plant
        lo[0] = max(lo[0], 0.0)
        lo[1] = max(lo[1], -p.Bm)
        lo[2] = max(lo[2], -p.Ks * (1 - alpha))  # w = 0: (Ks + Kp2) / Ks >= alpha
        lo[3] = max(lo[3], -p.Bm)
    return lo, hi


def _tighten_plane(disks: _Disks, region: LoopRegion, lo: np.ndarray, hi: np.ndarray,
                   depth: int = 9) -> tuple[np.ndarray, np.ndarray]:
    """The bounding box of the cells of ``[lo, hi]`` (one loop's gain plane) that survive
    the disk and region tests after ``depth`` rounds of quartering: every feasible pair
    lies in a surviving cell, so the box is a valid (smaller) domain."""
    cells_lo, cells_hi = lo[None].copy(), hi[None].copy()
    for _ in range(depth):
        mid = 0.5 * (cells_lo + cells_hi)
        parts_lo, parts_hi = [], []
        for a in (0, 1):
            for b in (0, 1):
                low = np.stack([np.where(a, mid[:, 0], cells_lo[:, 0]),
                              np.where(b, mid[:, 1], cells_lo[:, 1])], -1)
                h = np.stack([np.where(a, cells_hi[:, 0], mid[:, 0]),
                              np.where(b, cells_hi[:, 1], mid[:, 1])], -1)
                parts_lo.append(low)
                parts_hi.append(h)
        cells_lo, cells_hi = np.concatenate(parts_lo), np.concatenate(parts_hi)
        bad = disks.all_corners_inside(cells_lo, cells_hi) | region.outside(cells_lo, cells_hi)
        cells_lo, cells_hi = cells_lo[~bad], cells_hi[~bad]
        if not cells_lo.size:
            return lo, lo  # nothing feasible
        if cells_lo.shape[0] > 200_000:
            break
    return cells_lo.min(axis=0), cells_hi.max(axis=0)


def _routh_infeasible(sc: Scenario, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """(N,) True where the nominal joint quartic cannot be Hurwitz on the box (intervals)."""
    p = sc.plant

    def mul(a, b):
        products = np.stack([a[0] * b[0], a[0] * b[1], a[1] * b[0], a[1] * b[1]])
        return products.min(axis=0), products.max(axis=0)

    def lin(c, k, index):  # c + k x_index, k >= 0
        return c + k * lo[:, index], c + k * hi[:, index]

    a4 = p.Jj * p.Jm
    a3 = lin(p.Jj * p.Bm, p.Jj, 3)
    a2 = lin(p.Ks * p.Jm + p.Jj * p.Ks, p.Jj, 2)
    a1 = lin(p.Ks * p.Bm, p.Ks, 1)
    a0 = lin(0.0, p.Ks, 0)
    first = mul(a3, a2)
    h2 = (first[0] - a4 * a1[1], first[1] - a4 * a1[0])
    h3a = mul(a1, h2)
    h3b = mul(mul(a3, a3), a0)
    h3_hi = h3a[1] - h3b[0]
    tol = SAFETY * (np.abs(first[1]) + a4 * np.abs(a1[1]))
    return (h2[1] <= -tol) | (h3_hi <= -SAFETY * (np.abs(h3a[1]) + np.abs(h3b[1])))


def _infeasible(scenarios: list[Scenario], paths: list, lo: np.ndarray, hi: np.ndarray
                ) -> np.ndarray:
    """(N,) True where a test proves the box ``[lo, hi]`` (N,4) holds no feasible gains."""
    mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    out = np.zeros(lo.shape[0], dtype=bool)
    for sc, (path1, path2) in zip(scenarios, paths, strict=True):
        d1, d2 = sc.disks
        out |= d1.all_corners_inside(lo[:, :2], hi[:, :2])
        out |= d2.all_corners_inside(lo[:, 2:], hi[:, 2:])
        out |= _routh_infeasible(sc, lo, hi)
        for im_w, g in sc.cones:
            todo = ~out
            if todo.any():
                m, h = mid[todo], half[todo]
                both = ((im_w.lower(m, h) > SAFETY * im_w.magnitude(m, h))
                        & (g.lower(m, h) > SAFETY * g.magnitude(m, h))).any(axis=1)
                out[np.nonzero(todo)[0][both]] = True
        if sc.joint_disk is not None:
            todo = ~out
            if todo.any():
                m, h = mid[todo], half[todo]
                bad = (sc.joint_disk.upper(m, h)
                       < -SAFETY * sc.joint_disk.magnitude(m, h)).any(axis=1)
                out[np.nonzero(todo)[0][bad]] = True
        for region, path, cols in ((sc.regions[0], path1, slice(0, 2)),
                                   (sc.regions[1], path2, slice(2, 4))):
            todo = ~out
            if todo.any():
                outside = _outside(region, path, lo[todo][:, cols], hi[todo][:, cols])
                out[np.nonzero(todo)[0][outside]] = True
    return out


def _point_feasible(scenarios: list[Scenario], paths: list, x: np.ndarray) -> np.ndarray:
    """(N,) whether points x (N,4) meet every sampled requirement (a relaxation point)."""
    ok = (x[:, 0] > 0)
    for sc, (path1, path2) in zip(scenarios, paths, strict=True):
        p = sc.plant
        ok &= (p.Bm + x[:, 1] > 0) & (p.Bm + x[:, 3] > 0) & (p.Ks + x[:, 2] > 0)
        ok &= ~sc.disks[0].violated(x[:, :2]) & ~sc.disks[1].violated(x[:, 2:])
        for im_w, g in sc.cones:
            ok &= ~((im_w.at(x) > 0) & (g.at(x) > 0)).any(axis=1)
        if sc.joint_disk is not None:
            ok &= (sc.joint_disk.at(x) >= 0).all(axis=1)
        ok &= path1.contains(x[:, :2]) & path2.contains(x[:, 2:])
        ok &= ~_routh_infeasible(sc, x, x)
    return ok


def _ratio(plant: Plant, x: np.ndarray) -> np.ndarray:
    return x[:, 0] / (plant.Ks + x[:, 2])


def branch_and_bound(scenarios: list[Scenario], alpha: float, incumbent: float = 0.0,
                     gap: float = DEFAULT_GAP, time_limit_s: float = math.inf,
                     boxes: tuple | None = None) -> BranchAndBound:
    """The largest ``K1 / (Ks + Kp2)`` of the first scenario's plant over the gains meeting
    every scenario's sampled requirements, bounded from above (see module doc).

    Boxes are discarded by their objective bound only below ``incumbent`` (a verified
    design, feasible for every frequency set), so the boxes left open (``open``) remain a
    valid cover of the feasible gains when frequencies are added: ``boxes`` continues
    from them (a further round). The search stops when the best open box is within ``gap``
    of the best point meeting the sampled requirements (or of the incumbent)."""
    start = time.perf_counter()
    plant = scenarios[0].plant
    paths = [(sc.regions[0].path(), sc.regions[1].path()) for sc in scenarios]
    if boxes is None:
        lo, hi = _domain(scenarios, alpha)
        for sc in scenarios:
            lo[:2], hi[:2] = _tighten_plane(sc.disks[0], sc.regions[0], lo[:2], hi[:2])
            lo[2:], hi[2:] = _tighten_plane(sc.disks[1], sc.regions[1], lo[2:], hi[2:])
        if np.any(hi <= lo):
            return BranchAndBound(incumbent, incumbent, None, 0, 0, True,
                                  time.perf_counter() - start)
        width = np.maximum(hi - lo, 1e-300)
        start_lo, start_hi = lo[None], hi[None]
    else:
        start_lo, start_hi, width = boxes
    best, maximiser, point_best = incumbent, None, -math.inf

    def upper(low, high):
        return high[:, 0] / (plant.Ks + low[:, 2])

    heap: list = []
    counter = 0
    processed = 0

    def push(low, high, ub):
        nonlocal counter
        for i in range(low.shape[0]):
            heapq.heappush(heap, (-ub[i], counter, low[i], high[i]))
            counter += 1

    if start_lo.shape[0]:
        bad = _infeasible(scenarios, paths, start_lo, start_hi)
        start_lo, start_hi = start_lo[~bad], start_hi[~bad]
    push(start_lo, start_hi, upper(start_lo, start_hi))
    closed, stopped = False, "gap"
    while heap:
        top = -heap[0][0]
        if top <= best * (1 + gap):
            closed = True
            break
        if time.perf_counter() - start > time_limit_s or budget.remaining_s() < 0.2:
            stopped = "time"  # the caller's limit or deadline: report the bound reached
            break
        if len(heap) > MAX_BOXES:
            stopped = "boxes"
            break
        taken = [heapq.heappop(heap) for _ in range(min(BATCH, len(heap)))]
        lows = np.array([t[2] for t in taken])
        h = np.array([t[3] for t in taken])
        # split each box in the dimension widest relative to the domain; K1 and Kp2
        # decide the objective, so they weigh double
        rel = (h - lows) / width * np.array([2.0, 1.0, 2.0, 1.0])
        dim = rel.argmax(axis=1)
        cut = 0.5 * (lows[np.arange(len(lows)), dim] + h[np.arange(len(lows)), dim])
        h1, l2 = h.copy(), lows.copy()
        h1[np.arange(len(lows)), dim] = cut
        l2[np.arange(len(lows)), dim] = cut
        cl, ch = np.concatenate([lows, l2]), np.concatenate([h1, h])
        processed += cl.shape[0]
        ub = upper(cl, ch)
        keep = ub > incumbent
        cl, ch, ub = cl[keep], ch[keep], ub[keep]
        if cl.size:
            bad = _infeasible(scenarios, paths, cl, ch)
            cl, ch, ub = cl[~bad], ch[~bad], ub[~bad]
        if cl.size:
            mid = 0.5 * (cl + ch)
            feasible = _point_feasible(scenarios, paths, mid)
            if feasible.any():
                values = _ratio(plant, mid[feasible])
                k = int(values.argmax())
                if values[k] > point_best:
                    point_best, maximiser = float(values[k]), mid[feasible][k]
                    best = max(best, point_best)
            push(cl, ch, ub)
    bound = max(incumbent, -heap[0][0]) if heap else incumbent
    open_boxes = (np.array([t[2] for t in heap]).reshape(-1, 4),
                  np.array([t[3] for t in heap]).reshape(-1, 4), width)
    return BranchAndBound(float(bound), best, maximiser, processed, len(heap), closed,
                          time.perf_counter() - start, stopped, open_boxes)


# ------------------------------------------------------------------ the adaptive bound


@dataclass
class StiffnessBound:
    """The upper bound and how it was reached (``synth bound``). It is *searched*, not
    certified: it holds if the loops' stability regions are as found (:data:`RESTS_ON`;
    their ``K_max`` and branch pads are searched on a sampled arc, :class:`LoopRegion`)."""

    bound: float  # upper bound on k / Ks over every gain set meeting the requirements
    optimum: float | None  # the verified stiffness ratio it is compared with
    optimum_gains: Gains | None
    closed: bool  # the gap to the verified optimum is within the target gap
    frequencies: list[float]  # rad/s, the finite set the bound holds on
    maximiser: Gains | None  # the bound's own maximiser (last round)
    maximiser_ratio: float | None
    maximiser_verified: bool
    improved: bool  # the maximiser verified and beats the given optimum
    given_optimum: float | None = None  # the stiffness ratio of the optimum given
    rounds: list[dict] = field(default_factory=list)
    seconds: float = 0.0
    time_limited: bool = False
    rests_on: str = ""
    plant: Plant | None = None
    target_gap: float = DEFAULT_GAP
    reason: str = ""  # why the rounds ended
    regions: dict = field(default_factory=dict)  # the nominal plant's LoopRegion per loop

    @property
    def gap(self) -> float | None:
        """``1 - optimum / bound`` (None without a verified optimum)."""
        if self.optimum is None or not math.isfinite(self.bound) or self.bound <= 0:
            return None
        return 1 - self.optimum / self.bound

    def to_dict(self) -> dict:
        ks = self.plant.Ks if self.plant else math.nan
        return {
            "bound_stiffness_ratio": self.bound,
            "bound_stiffness_nm_per_rad": self.bound * ks,
            "optimum_stiffness_ratio": self.optimum,
            "optimum_gains": self.optimum_gains.as_dict() if self.optimum_gains else None,
            "gap": self.gap,
            "closed": self.closed,
            "target_gap": self.target_gap,
            "stopped_because": self.reason,
            "time_limited": self.time_limited,
            "frequencies_rad_s": self.frequencies,
            "maximiser_gains": self.maximiser.as_dict() if self.maximiser else None,
            "maximiser_stiffness_ratio": self.maximiser_ratio,
            "maximiser_verified": self.maximiser_verified,
            "improved_optimum": self.improved,
            "given_optimum_stiffness_ratio": self.given_optimum,
            "rounds": self.rounds,
            "bound_seconds": self.seconds,
            "rests_on": self.rests_on,
            "claim": CLAIM,
            "stability_regions": {name: r.to_dict() for name, r in self.regions.items()},
        }


CLAIM = "searched"  # the bound's standing: it rests on searched stability regions
RESTS_ON = ("the requirements at the listed frequencies (L1, L2 disks; design and nominal "
            "ψ cones; joint disk if required), w = 0, the nominal Routh conditions, and "
            "stability of L1 and L2 as the region inside each loop's first D-decomposition "
            "arc (docs/theory.md §11; searched on a sampled arc: its K_max and B pads have "
            "no proven bound between the samples); floating-point tests with a relative "
            "margin of 1e-9")


def active_frequencies(plant: Plant, gains: Gains, design: DesignModel,
                       requirements: Requirements, count: int = 3, sampled=None) -> list[float]:
    """Frequencies [rad/s] where ``gains`` sit closest to each sampled requirement: the
    local minima of the normalised slack of the L1, L2 disks and the design ψ cone on a
    fine grid (the optimum's active frequencies)."""
    scale = math.sqrt(plant.Ks / (plant.Jm + plant.Jj))
    top = 20 / design.delay_s if design.delay_s > 0 else 1e3 * scale
    if sampled is not None:
        top = min(top, math.pi / sampled.sample_period_s * (1 - 1e-9))
    w = np.geomspace(0.05 * scale, top, 4000)
    sc = _scenario(plant, design, requirements, w, (None, None), sampled)
    x = np.array([[gains.K1, gains.B1, gains.K1 + gains.K2, gains.B1 + gains.B2]])
    found = []
    for disk, cols in ((sc.disks[0], slice(0, 2)), (sc.disks[1], slice(2, 4))):
        value = disk.p0 + x[:, cols] @ disk.p.T
        slack = np.abs(value[0]) ** 2 / np.maximum(disk.radius2, 1e-300) - 1
        found += _minima(w, slack, count)
    im_w, g = sc.cones[0]
    slack = -np.minimum(im_w.at(x)[0], g.at(x)[0])
    found += _minima(w, slack, count)
    return sorted(set(found))


def _minima(w: np.ndarray, slack: np.ndarray, count: int) -> list[float]:
    index = np.nonzero((slack[1:-1] <= slack[:-2]) & (slack[1:-1] <= slack[2:]))[0] + 1
    index = index[np.argsort(slack[index])[:count]]
    return [float(w[i]) for i in index]


def _gains(x: np.ndarray) -> Gains:
    return Gains(float(x[0]), float(x[1]), float(x[2] - x[0]), float(x[3] - x[1]))


def stiffness_bound(plant: Plant, design: DesignModel, requirements: Requirements,
                    optimum: Gains | None = None, frequencies: list[float] | None = None,
                    gap: float = DEFAULT_GAP, time_limit_s: float | None = None,
                    max_rounds: int = 8, scenarios: list[tuple[Plant, DesignModel]] | None = None,
                    verify_point=None, sampled=None) -> StiffnessBound:
    """An upper bound on ``k / Ks`` over every gain set meeting ``requirements`` on
    ``design`` (see module doc).

    ``optimum``: a verified design (its active frequencies start the set, its stiffness
    ratio is the incumbent and the gap is measured against it). ``scenarios``: further
    plants and design models whose requirements must hold too (robust: the box's vertices
    and scenario points, all necessary); the objective is the first plant's.
    ``verify_point(gains) -> (verified, verdict)`` checks a maximiser (default: the
    verifier on ``plant, design``). Rounds add the maximiser's violation frequencies until
    the gap is within ``gap``, no frequency is new, the gap stops shrinking, or the time
    is up; the smallest bound of all rounds is returned (each is valid). ``sampled`` (a
    :class:`~synth.analysis.digital.SampledDesign`): the digital controller's bound (its
    loops on the unit circle, the sampled-data fundamental's ψ; checked by the sampled-data
    verdict); not with ``scenarios``.
    """
    from .verify import verify, violation_frequencies

    if design.is_nominal:
        raise ValueError("the nominal model puts no upper bound on the gains: give a delay "
                         "or a derivative filter")
    start = time.perf_counter()
    limit = math.inf if time_limit_s is None else time_limit_s
    limit = min(limit, budget.remaining_s())
    alpha = required_disk_radius(math.radians(requirements.phase_margin_deg))
    models = [(plant, design), *(scenarios or [])]
    if sampled is not None and scenarios:
        raise ValueError("a digital bound over an uncertainty box is not supported")
    regions = [(loop_region(p, d, "L1", sampled), loop_region(p, d, "L2", sampled))
               for p, d in models]

    def check(gains: Gains):
        if verify_point is not None:
            return verify_point(gains)
        if sampled is not None:
            from .digital import sampled_verdict, verify_digital

            verdict = sampled_verdict(
                verify(plant, gains, sampled.continuous_equivalent(), requirements),
                verify_digital(plant, gains, sampled, requirements), design)
            return verdict.verified, verdict
        verdict = verify(plant, gains, design, requirements)
        return verdict.verified, verdict

    incumbent, best_gains = 0.0, optimum
    if optimum is not None:
        incumbent = optimum.K1 / (plant.Ks + optimum.K1 + optimum.K2)
    original = incumbent if optimum is not None else None
    rests_on = RESTS_ON
    if sampled is not None:
        rests_on = rests_on.replace("(L1, L2 disks; design and nominal ψ cones; joint disk "
                                    "if required)", "(the digital L1, L2 disks on the unit "
                                    "circle; the sampled-data fundamental's and the nominal ψ "
                                    "cones)")
    if scenarios:
        rests_on = f"at the nominal plant and {len(scenarios)} scenario plants: " + rests_on
    w = set(frequencies or [])
    if optimum is not None:
        w |= set(active_frequencies(plant, optimum, design, requirements, sampled=sampled))
    if not frequencies:
        scale = math.sqrt(plant.Ks / plant.Jm)
        top = 2 / design.delay_s if design.delay_s > 0 else 30 * scale
        if sampled is not None:
            top = min(top, 0.9 * math.pi / sampled.sample_period_s)
        w |= set(np.geomspace(0.2 * scale, top, INITIAL_GRID).tolist())
    bound, rounds = math.inf, []
    maximiser = maximiser_ratio = None
    maximiser_verified = improved = False
    time_limited = tight = False
    used, reason, carried = [], f"{max_rounds} rounds", None
    for _ in range(max_rounds):
        remaining = limit - (time.perf_counter() - start)
        if remaining <= 0 and rounds:
            time_limited, reason = True, "time limit"
            break  # (a first round always runs: its first box alone gives a valid bound)
        grid = np.array(sorted(w))
        scs = [_scenario(p, d, requirements, grid, r, sampled)
               for (p, d), r in zip(models, regions, strict=True)]
        # while the bound is far from the incumbent, a coarse closure finds the maximiser
        # whose violations add frequencies; the gap asked tightens as the bound falls
        far = bound / incumbent - 1 if incumbent > 0 and math.isfinite(bound) else 0.2
        round_gap = gap if tight else max(gap, min(0.05, far / 4))
        result = branch_and_bound(scs, alpha, incumbent, round_gap, remaining, carried)
        carried = result.open
        if result.stopped == "time":
            time_limited = True
        if result.bound < bound:
            bound, used = result.bound, grid.tolist()
        rounds.append({"frequencies": len(grid), "bound_stiffness_ratio": result.bound,
                       "boxes": result.boxes, "open_boxes": result.open_boxes,
                       "closed": result.closed, "seconds": result.seconds})
        new: list[float] = []
        if result.maximiser is not None:
            candidate = _gains(result.maximiser)
            ratio = float(_ratio(plant, result.maximiser[None])[0])
            ok, verdict = check(candidate)
            maximiser, maximiser_ratio, maximiser_verified = candidate, ratio, ok
            if ok and ratio > incumbent:
                incumbent, best_gains, improved = ratio, candidate, original is not None
            elif not ok:
                new = [f for f in violation_frequencies(verdict) if f not in w]
        if best_gains is not None and bound <= incumbent * (1 + gap):
            reason = "gap reached"
            break
        if time_limited:
            reason = "time limit"
            break
        if result.stopped == "boxes":
            reason = f"more than {MAX_BOXES} open boxes"
            break
        if not new:
            if round_gap > gap:  # closed loosely: the same frequencies, the gap asked
                tight = True
                continue
            reason = ("no verified optimum to compare with" if best_gains is None else
                      "the bound's maximiser gives no new frequency" if not maximiser_verified
                      else "the relaxation's gap on these frequencies")
            break
        if len(rounds) >= 3 and rounds[-1]["bound_stiffness_ratio"] >= (
                rounds[-3]["bound_stiffness_ratio"] * (1 - 1e-4)):
            reason = "the bound stopped shrinking"
            break
        for f in new:
            w |= {f * k for k in (0.98, 1.0, 1.02)}
    optimum_ratio = incumbent if best_gains is not None else None
    closed = bool(best_gains is not None and bound <= incumbent * (1 + gap))
    return StiffnessBound(bound, optimum_ratio, best_gains,
                          closed, sorted(float(f) for f in used), maximiser,
                          maximiser_ratio, maximiser_verified, improved,
                          given_optimum=original, rounds=rounds,
                          seconds=time.perf_counter() - start, time_limited=time_limited,
                          rests_on=rests_on, plant=plant, target_gap=gap,
                          reason=reason, regions=dict(zip(("L1", "L2"), regions[0],
                                                          strict=True)))
