"""Robust verification of the digital controller over an uncertainty box
(docs/theory.md §12: robust × digital; the continuous counterpart is
:mod:`synth.analysis.robust`, docs/theory.md §11; the sampled-data loops are
:mod:`synth.analysis.digital`, paper eq. 2 run by the firmware, eq. 17's loops in ``z``).

**Schur stability over the box, certified (interval matrix exponential + zero exclusion
on the unit circle).** For one loop (denominator, numerator, joint: docs/theory.md §2)
and one piece of the delay range on which the total delay ``tau = d Ts + T`` keeps the
same whole number of samples ``n`` (``tau = n Ts + delta``, ``0 <= delta <= Ts``; the
range is split at every multiple of ``Ts``, where the modified z-transform changes its
structure), the characteristic polynomial of the sampled-data loop is

    chi(z; q) = det [[z I - Phi, Gamma0 z + Gamma1], [-r(z), a(z) z^(n+1)]],

``Phi = e^{A Ts}``, ``Gamma0 = int_0^{Ts-delta} e^{As} ds B``,
``Gamma1 = e^{A (Ts-delta)} int_0^delta e^{As} ds B`` (the exact ZOH with the fractional
delay, :func:`synth.analysis.digital.pulse_transfer`), the velocity estimator
``E = b(z)/a(z)`` and ``r(z) = (K1 a + B1 b) C_m - (K2 a + B2 b) C_s``. (Expanding the
bordered determinant, ``chi = a z^(n+1) det(zI - Phi) + r adj(zI - Phi)(Gamma0 z +
Gamma1)``: the polynomial :func:`synth.analysis.digital.discrete_loops` builds, without
ever forming its ill-conditioned coefficients.) Its leading coefficient is ``a0 = 1``
for every member, so its roots move continuously with ``q = (Jm, Bm, Ks, Jj, T, wf)``.

*Enclosure.* Over a sub-box ``Q`` (a cell) every parameter is an Arb ball
(python-flint); ``Phi``, ``Gamma0``, ``Gamma1`` are Arb matrix exponentials of the Van
Loan block ``[[A h, B h], [0, 0]]`` (``h`` itself a ball for an uncertain delay);
ball arithmetic guarantees that each result contains the value of every member of the
cell. For an arc ``theta in [t0, t1]`` the ball ``exp(j [t0, t1])`` contains every
``e^{j theta}`` of the arc, and the Arb determinant of the bordered matrix then
contains ``chi(e^{j theta}; q)`` for every ``theta`` of the arc and every ``q`` in
``Q``.

*Proof sketch (the discrete Frazer–Duncan argument).* Let one member of the piece be
Schur stable (decided exactly, :func:`synth.core.exact.schur_cohn`), and let the arcs
cover ``[0, pi]`` (coefficients are real: ``chi(conj z) = conj chi(z)``) with every
enclosure excluding 0 on every cell of a partition of the piece. Were a member unstable,
a path in the (connected) piece from the stable member to it would carry a root across
``|z| = 1`` (the degree never drops), i.e. some member would have ``chi(e^{j theta}) =
0``: excluded. So every member of the piece is Schur stable. Nothing is sampled:
each arc and cell is an enclosure, and an arc is certified as a whole.

*Mean-value form.* A plain enclosure wraps the value set of a cell (nearly a segment
for a small cell) in a rectangle. Where it fails, the cell's centre ``q_c`` and the
derivatives ``d chi/d q_i`` over the whole cell are enclosed (the derivative of the
bordered determinant column by column; the derivatives of ``Phi``, ``Gamma0``,
``Gamma1`` as the Fréchet derivative of the Van Loan exponential, the upper right block
of ``exp([[X, dX], [0, X]])``, the parameter derivatives of ``A`` from first-order Arb
series). For any ``u != 0`` the mean value theorem applied to ``Re(conj(u) chi)`` gives
``Re(conj(u) chi(q)) >= Re(conj(u) chi(q_c)) - sum_i r_i |Re(conj(u) d chi/d q_i)|``
(``r_i`` the half widths), so a positive right-hand side excludes 0: the separating
direction of the continuous hull test (docs/theory.md §11), here with a proven bound.
The derivative balls enclosed over an arc contain those over any of its sub-arcs, so a
halved arc (and its midpoint) tries its parent's first and encloses its own only when
they do not exclude 0.

*Splitting.* An arc whose enclosure holds 0 is halved while the enclosure at its
midpoint (a point in ``theta``, the whole cell in ``q``) excludes 0; once that
midpoint enclosure also holds 0 the parameter spread is to blame, and the cell is split
along the parameter whose halves' enclosures at the failing arcs are the smallest (each
candidate tried; the mean-value slopes of a wide cell are wrapped by the interval
exponential and no guide), an inertia at the geometric mean (it enters ``A`` as ``1/J``),
the halves re-checked on the failing arcs only. The vertices and centre of a failing
cell are checked exactly (Schur–Cohn on the member's rational polynomial): one with a
root on or outside the unit circle is a *counterexample*, confirmed by the plain digital
verdict (:func:`synth.analysis.digital.verify_digital`) at that plant. When the cell or arc
budget runs out the answer is *inconclusive*, never a pass.

**Cells in parallel.** The cells are examined a level of the splitting at a time, in the
order a first-in-first-out queue gives them (a cell's halves join the next level); each
cell's scan (enclosure, arcs, mean-value form, split choice) depends on the cell and its
arcs only, so a process pool (:func:`cell_map`, ``--workers``) may examine a level's cells
at once while the results are taken in order: the counts, the counterexample found first
and the budgets' answers are those of one process. Only the exact member checks (Schur–Cohn
at a failing cell's vertices, cached across cells) stay in the calling process.

**Margins and ψ, searched.** The digital L1, L2 disks (and the digital joint loop's when
required) and ψ of the sampled-data fundamental (with the ``design`` certificate): the
worst case over the box from the continuous verifier's search
(:func:`synth.analysis.robust.search_box`: the nominal point, the vertices, a Sobol
sample, Nelder–Mead refinement), labelled "searched". The velocity estimator's hidden
mode depends on the box only through the filter cutoff, and its pole
``(2 - wf Ts)/(2 + wf Ts)`` is monotone in ``wf``: decided exactly at the range's ends.

**Scheduled gains** (docs/theory.md §15). Wherever ``gains`` is taken, a gain map may
stand instead (:mod:`synth.analysis.robust`'s interface plus ``segment``: the breakpoints
``x_i, x_(i+1)`` and gain sets ``G_i, G_(i+1)`` of its cell,
:class:`synth.analysis.scheduled.CellGains`): the gains the firmware runs at ``Jj`` are
``G_i + lambda (G_(i+1) - G_i)``, ``lambda = (Jj - x_i)/(x_(i+1) - x_i)``. Over a cell with
``Jj`` in ``[a, b]`` each gain is the Arb ball of that affine map over ``lambda in
[lambda(a), lambda(b)]`` (widened by the firmware's floating-point rounding,
:data:`GAIN_ROUNDING`), so the enclosure holds every gain-inertia pair of the rectangle
(the firmware's, on its diagonal, among them: conservative). The mean-value form takes
the derivative along ``Jj`` with the gains tied (``d chi/d Jj`` through the plant and
through ``dG/dJj = (G_(i+1) - G_i)/(x_(i+1) - x_i)``), and the searched worst cases and
exact members run the gains the map gives there.

**Robust stability margin.** The box scale factor of :func:`synth.analysis.robust.robust_margin`
with this certificate: a certified lower bound and a counterexample upper bound.

This module never imports the optimiser.
"""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Iterator
from concurrent.futures import ProcessPoolExecutor
from contextlib import contextmanager
from dataclasses import dataclass, field

import flint
import numpy as np

from ..core import budget, exact
from ..core.errors import InputError
from ..core.model import DesignModel, Gains, Plant
from ..core.problem import Requirements
from ..core.uncertainty import UncertaintyBox
from .checks import FAIL, PASS, Check, CheckKey, digital_stability_key
from .digital import (
    LOOPS,
    MAX_DELAY_SAMPLES,
    SampledDesign,
    digital_joint_loop,
    discrete_loops,
    discrete_margins,
    fundamental_psi_required,
    joint_loop_scale,
    loop_matrices,
    velocity_estimator,
    verify_digital,
)
from .margins import required_disk_radius
from .robust import (
    CERTIFIED,
    COUNTEREXAMPLE,
    INCONCLUSIVE,
    RobustVerdict,
    StabilityCertificate,
    depends,
    describe_point,
    gains_at,
    merge_intervals,
    robust_margin,
    search_box,
    worst_case_checks,
    worst_case_lines,
)

MAX_CELLS = 1000  # parameter cells per loop (all delay pieces) before "inconclusive (budget)"
MAX_ARCS = 6000  # arc enclosures per cell
MARGIN_CELLS = 40  # cells per loop for each scaled box of the robust stability margin
MARGIN_ARCS = 300  # ... and arc enclosures per cell there (a scaled box past the margin
#   fails on a few cells; its narrow cells would otherwise refine arcs to MAX_ARCS first)
MIN_ARC = 1e-10  # rad: an arc this short that still fails is the parameter spread's fault
GAIN_ROUNDING = 1e-14  # relative: the firmware's float interpolation (1 - t) G_i + t G_(i+1)
#   is within a few ulps of the exact affine value; the gain balls are widened by this
INITIAL_ARCS = np.union1d(np.linspace(0.0, math.pi, 33), np.geomspace(1e-6, math.pi, 48))
DIGITAL_METRICS = ("digital L1 disk", "digital L2 disk", "digital joint loop disk",
                   "fundamental psi needed")
WORST_KEYS = {"digital L1 disk": CheckKey.ROBUST_DIGITAL_L1_DISK,
              "digital L2 disk": CheckKey.ROBUST_DIGITAL_L2_DISK,
              "digital joint loop disk": CheckKey.ROBUST_DIGITAL_JOINT_DISK,
              "fundamental psi needed": CheckKey.ROBUST_DIGITAL_FUNDAMENTAL_PSI}
NOT_EXAMINED = "not examined"  # a certificate verify_robust_digital(certify=False) skipped
ROBUST_SCHUR = {"denominator": CheckKey.ROBUST_DIGITAL_DENOMINATOR,
                "numerator": CheckKey.ROBUST_DIGITAL_NUMERATOR,
                "joint": CheckKey.ROBUST_DIGITAL_JOINT}


def _ball(low: float, high: float | None = None) -> flint.arb:
    """An Arb ball containing ``[low, high]`` (both floats exactly)."""
    ball = flint.arb(low)
    return ball if high is None or high == low else ball.union(flint.arb(high))


def member_sampled(sampled: SampledDesign, design: DesignModel) -> SampledDesign:
    """The digital controller at one member: its transport delay and filter cutoff."""
    wf = design.filter_cutoff_rad_s if sampled.velocity == "filtered" else None
    return SampledDesign(sampled.sample_rate_hz, sampled.compute_delay_samples,
                         sampled.velocity, design.delay_s, wf)


def check_box(box: UncertaintyBox, sampled: SampledDesign, plant: Plant,
              design: DesignModel) -> None:
    """Input errors of a digital box: a member the firmware cannot run (a filter cutoff at or
    above half the sample rate, too many samples of delay) or a filter range with an
    estimator that has none."""
    if "filter" in box.names and sampled.velocity != "filtered":
        raise InputError(f"--uncertain filter: velocity estimator {sampled.velocity!r} has no "
                         "filter (use --velocity filtered)")
    for corner in box.vertices() or [{}]:
        try:
            member_sampled(sampled, box.model_at(corner, plant, design)[1])
        except InputError as err:
            raise InputError(f"uncertainty box member {describe_point(corner)}: {err}"
                             ) from None


# ------------------------------------------------------------------ enclosures


@dataclass
class _Enclosure:
    """Arb balls of one cell's bordered matrix ``B(z) = z X1 + X0 + a(z) z^(n+1) E``
    (``E`` the corner unit matrix): ``Phi``, ``Gamma0``, ``Gamma1``, the estimator
    ``a(z) = a[0] z + a[1]``, ``b(z)`` and the gains enter ``X1``, ``X0`` (module docstring).
    ``centre`` and ``slopes`` (set by :func:`mean_value_form`): the same at the cell's
    centre, and the derivatives of ``B`` with respect to each parameter over the cell."""

    X1: flint.acb_mat
    X0: flint.acb_mat
    corner: flint.acb_mat
    a: tuple
    n: int
    centre: _Enclosure | None = None
    slopes: list = field(default_factory=list)  # (name, half-width ball, derivative of B)
    _moving: dict = field(default_factory=dict, repr=False)  # slope -> its non-zero columns

    def matrix(self, z: flint.acb) -> flint.acb_mat:
        B = self.X1 * z + self.X0
        last = B.nrows() - 1  # E is 0 but for its corner entry (_bordered): add it there
        B[last, last] += self.corner[last, last] * ((self.a[0] * z + self.a[1])
                                                   * z ** (self.n + 1))
        return B

    def chi(self, z: flint.acb) -> flint.acb:
        """An enclosure of ``chi(z; q)`` for every ``q`` of the cell and ``z`` of the ball."""
        return self.matrix(z).det()

    def excludes(self, z: flint.acb, inherited: list | None = None) -> tuple[bool, list | None]:
        """Whether 0 is outside the enclosure over ``z`` (an arc's ball) and the whole cell,
        and the derivative balls it used: the plain enclosure until the cell's mean-value
        form is built (when the plain one first fails), then the mean-value form alone (it
        is the tighter almost everywhere: the plain one excluded 0 in 24 of 172,253 calls on
        the acceptance box of issue 17, so trying both only costs). For any ``u != 0``,
        ``Re(conj(u) chi(q)) >= Re(conj(u) chi(q_c)) - sum_i r_i |Re(conj(u) d chi/d q_i)|``
        over the cell (``r_i`` the half widths about the centre ``q_c``), and 0 is excluded
        when that bound is positive for one ``u`` (:func:`_mean_value_bound`).
        ``inherited``: derivative balls enclosed over an arc that contains ``z`` (and the
        whole cell), hence valid over ``z`` too; the mean-value form tries them first and
        encloses ``z``'s own (tighter) only when they do not exclude 0."""
        if self.centre is None:  # the plain enclosure (the mean-value form not built yet)
            return inherited is None and _excludes_zero(self.chi(z)), inherited
        centre = self.centre.chi(z)
        radii = [radius for _name, radius, _slope in self.slopes]
        if inherited is not None and _mean_value_bound(centre, inherited, radii):
            return True, inherited
        slopes = self.gradient(z)
        return _mean_value_bound(centre, slopes, radii), slopes

    def _columns(self, slope: _Enclosure) -> tuple[int, ...]:
        """The columns of ``slope``'s matrix that are not exactly zero (structure only: the
        same for every ``z``), cached."""
        key = id(slope)
        if key not in self._moving:
            size = self.X1.nrows()
            corner_moves = not (slope.a[0] == 0 and slope.a[1] == 0)
            self._moving[key] = tuple(
                j for j in range(size)
                if not all(slope.X1[i, j] == 0 and slope.X0[i, j] == 0
                           and (slope.corner[i, j] == 0 or not corner_moves)
                           for i in range(size)))
        return self._moving[key]

    @staticmethod
    def _replaced(B: flint.acb_mat, dB: flint.acb_mat, columns) -> flint.acb:
        """``sum_j det(B with column j replaced by that of dB)`` over ``columns``: the
        derivative of ``det B`` along ``dB`` (the other columns of ``dB`` are exactly 0)."""
        total = flint.acb(0)
        size = B.nrows()
        for j in columns:
            M = flint.acb_mat(B)
            for i in range(size):
                M[i, j] = dB[i, j]
            total += M.det()
        return total

    def gradient(self, z: flint.acb) -> list[flint.acb]:
        """Balls of ``d chi / d q_i`` over the cell and the arc: ``d det B = sum_j det(B with
        column j replaced by that of dB)``."""
        B = self.matrix(z)
        return [self._replaced(B, slope.matrix(z), self._columns(slope))
                for _name, _radius, slope in self.slopes]


def _mean_value_bound(centre: flint.acb, slopes: list, radii: list) -> bool:
    """``Re(conj(u) centre) - sum_i r_i |Re(conj(u) slope_i)| > 0`` for one direction ``u``
    (that of the centre, or perpendicular to a slope): 0 excluded
    (:meth:`_Enclosure.excludes`). The directions are ranked by the bound at the
    balls' midpoints in floats and the bound is evaluated in ball arithmetic in that order,
    best first, which decides: the ranking only saves work. (The ball bound is never above
    the midpoints' value, so a direction left out for a float bound that is not positive
    could pass only within the floats' rounding: a lost pass at worst, never a false one.)"""
    c = complex(float(centre.real.mid()), float(centre.imag.mid()))
    if c == 0:
        return False
    scaled = []  # r_i times the slope's midpoint
    for r, d in zip(radii, slopes, strict=True):
        w = float(r.mid())
        scaled.append((w * float(d.real.mid()), w * float(d.imag.mid())))
    angles = [math.atan2(c.imag, c.real)]
    for x, y in scaled:
        if x or y:
            normal = math.atan2(y, x) + math.pi / 2
            angles += [normal, normal + math.pi]
    ranked = []
    for angle in angles:
        cos, sin = math.cos(angle), math.sin(angle)
        value = c.real * cos + c.imag * sin - sum(abs(x * cos + y * sin) for x, y in scaled)
        if value > 0:
            ranked.append((value, angle))
    ranked.sort(reverse=True)
    for _value, angle in ranked:
        u = flint.acb(math.cos(angle), -math.sin(angle))  # conj(u), exactly these floats
        bound = (u * centre).real
        for r, d in zip(radii, slopes, strict=True):
            bound -= r * abs((u * d).real)
        if bound > 0:
            return True
    return False


def gain_balls(gains, cell: UncertaintyBox) -> tuple[flint.arb, ...]:
    """Arb balls of ``(K1, B1, K2, B2)`` over ``cell``: the fixed gains exactly, or a gain
    map's affine gains over the cell's range of its parameter (module docstring,
    "Scheduled gains"), widened by :data:`GAIN_ROUNDING`."""
    if isinstance(gains, Gains):
        return tuple(flint.arb(g) for g in (gains.K1, gains.B1, gains.K2, gains.B2))
    (x0, x1), (g0, g1) = gains.segment
    name = gains.parameter
    value = cell.ranges.get(name) or (cell.nominal[name], cell.nominal[name])
    lam = (_ball(*value) - flint.arb(x0)) / (flint.arb(x1) - flint.arb(x0))
    balls = []
    for key in ("K1", "B1", "K2", "B2"):
        low, high = flint.arb(getattr(g0, key)), flint.arb(getattr(g1, key))
        pad = GAIN_ROUNDING * max(abs(getattr(g0, key)), abs(getattr(g1, key)))
        balls.append(low + lam * (high - low) + flint.arb(0, pad))
    return tuple(balls)


def gain_slopes(gains) -> tuple[flint.arb, ...]:
    """``dG/dx`` of a gain map's cell (Arb balls; :func:`gain_balls`)."""
    (x0, x1), (g0, g1) = gains.segment
    width = flint.arb(x1) - flint.arb(x0)
    return tuple((flint.arb(getattr(g1, k)) - flint.arb(getattr(g0, k))) / width
                 for k in ("K1", "B1", "K2", "B2"))


def _bordered(Phi, gamma0, gamma1, C_m, C_s, a, b, gains, identity: bool = True,
              gain_slope=None) -> tuple:
    """``(X1, X0, E)`` of ``B(z) = [[z I - Phi, Gamma0 z + Gamma1], [-r(z), a(z) z^(n+1)]]``
    with ``r(z) = (K1 a + B1 b) C_m - (K2 a + B2 b) C_s``, linear in ``z``. ``gain_slope``:
    ``(dK, a, b)``, a derivative along a parameter the gains depend on (a gain map's), adds
    ``(dK1 a + dB1 b) C_m - (dK2 a + dB2 b) C_s`` with the estimator's own ``a``, ``b``."""
    K1, B1, K2, B2 = gains
    size = len(Phi)
    r1 = [(K1 * a[0] + B1 * b[0]) * C_m[j] - (K2 * a[0] + B2 * b[0]) * C_s[j]
          for j in range(size)]
    r0 = [(K1 * a[1] + B1 * b[1]) * C_m[j] - (K2 * a[1] + B2 * b[1]) * C_s[j]
          for j in range(size)]
    if gain_slope is not None:
        (dK1, dB1, dK2, dB2), ea, eb = gain_slope
        for row, k in ((r1, 0), (r0, 1)):
            for j in range(size):
                row[j] += ((dK1 * ea[k] + dB1 * eb[k]) * C_m[j]
                           - (dK2 * ea[k] + dB2 * eb[k]) * C_s[j])
    zero = flint.arb(0)
    X1 = [[flint.arb(1 if i == j and identity else 0) for j in range(size)] + [gamma0[i]]
          for i in range(size)] + [[-v for v in r1] + [zero]]
    X0 = [[-Phi[i][j] for j in range(size)] + [gamma1[i]] for i in range(size)]
    X0.append([-v for v in r0] + [zero])
    corner = [[zero] * (size + 1) for _ in range(size + 1)]
    corner[size][size] = flint.arb(1)
    return flint.acb_mat(X1), flint.acb_mat(X0), flint.acb_mat(corner)


def _held(A: list, B: list, h: flint.arb) -> tuple[list, list]:
    """Balls of ``(e^{A h}, int_0^h e^{As} ds B)`` (Van Loan block, Arb exponential)."""
    size = len(A)
    block = [[A[i][j] * h for j in range(size)] + [B[i] * h] for i in range(size)]
    block.append([0] * (size + 1))
    E = flint.arb_mat(block).exp()
    return ([[E[i, j] for j in range(size)] for i in range(size)],
            [E[i, size] for i in range(size)])


def _parts(value) -> tuple[flint.arb, flint.arb]:
    """(value, derivative) of an entry: a float, an Arb ball or a first-order Arb series."""
    if isinstance(value, flint.arb_series):
        c = value.coeffs()
        return (c[0] if c else flint.arb(0)), (c[1] if len(c) > 1 else flint.arb(0))
    return flint.arb(value), flint.arb(0)


def _held_slope(A, dA, B, dB, h, dh) -> tuple:
    """``(e^{A h}, G, d e^{A h}, dG)`` with ``G = int_0^h e^{As} ds B`` and ``d`` the derivative
    along one parameter: the Fréchet derivative of the exponential of the Van Loan block
    ``X`` is the upper right block of ``exp([[X, dX], [0, X]])``."""
    size = len(A)
    m = size + 1
    X = [[A[i][j] * h for j in range(size)] + [B[i] * h] for i in range(size)] + [[0] * m]
    dX = ([[dA[i][j] * h + A[i][j] * dh for j in range(size)] + [dB[i] * h + B[i] * dh]
           for i in range(size)] + [[0] * m])
    # the derivative is linear in dX: scale it by a power of two to the size of X (a large
    # dX would make the exponential square many times and wrap the balls)
    size_dX = max((abs(float(flint.arb(v).mid())) + float(flint.arb(v).rad()))
                  for row in dX for v in row)
    size_X = max(1.0, max(abs(float(flint.arb(v).mid())) for row in X for v in row))
    scale = 2.0 ** -math.ceil(math.log2(size_dX / size_X)) if size_dX > size_X else 1.0
    dX = [[v * scale for v in row] for row in dX]
    E = flint.arb_mat([X[i] + dX[i] for i in range(m)] + [[0] * m + X[i] for i in range(m)]
                      ).exp()
    return ([[E[i, j] for j in range(size)] for i in range(size)],
            [E[i, size] for i in range(size)],
            [[E[i, m + j] / scale for j in range(size)] for i in range(size)],
            [E[i, m + size] / scale for i in range(size)])


def mean_value_form(enclosure: _Enclosure, loop: str, cell: UncertaintyBox, gains: Gains,
                    sampled: SampledDesign, n: int) -> _Enclosure:
    """``enclosure`` with its centre enclosure and the derivative of the bordered matrix
    along each of the cell's parameters, enclosed over the whole cell (for
    :meth:`_Enclosure.excludes`)."""
    if enclosure.centre is not None or not cell.names:
        return enclosure
    centre = {name: 0.5 * (low + high) for name, (low, high) in cell.ranges.items()}
    point = cell
    for name, value in centre.items():
        point = point.with_range(name, value, value)
    enclosure.centre = enclose(loop, point, gains, sampled, n)
    fs = flint.arb(sampled.sample_rate_hz)
    Ts = 1 / fs
    K = gain_balls(gains, cell)
    scheduled = None if isinstance(gains, Gains) else gains.parameter
    for name in cell.names:
        low, high = cell.ranges[name]
        radius = flint.arb(max(high - centre[name], centre[name] - low))
        radius = radius + radius * flint.arb(0, 1e-15)  # the float subtraction's rounding

        def value(key, name=name):
            if key in cell.ranges:
                ball = _ball(*cell.ranges[key])
                return flint.arb_series([ball, 1], prec=2) if key == name else ball
            nominal = cell.nominal[key]
            return None if nominal is None else _ball(nominal)

        A, B, C_m, C_s, _ = loop_matrices(value("Jm"), value("Bm"), value("Ks"), value("Jj"),
                                          loop)
        A0 = [[_parts(v)[0] for v in row] for row in A]
        dA = [[_parts(v)[1] for v in row] for row in A]
        B0, dB = [_parts(v)[0] for v in B], [_parts(v)[1] for v in B]
        delay = _parts(value("delay"))
        delta = (flint.arb(sampled.compute_delay_samples) + delay[0] * fs - n) * Ts
        d_delta = delay[1] * fs * Ts
        _, _, dPhi, _ = _held_slope(A0, dA, B0, dB, Ts, flint.arb(0))
        late, _, d_late, d_gamma0 = _held_slope(A0, dA, B0, dB, Ts - delta, -d_delta)
        _, early, _, d_early = _held_slope(A0, dA, B0, dB, delta, d_delta)
        size = len(A)
        d_gamma1 = [sum((d_late[i][k] * early[k] + late[i][k] * d_early[k]
                         for k in range(size)), flint.arb(0)) for i in range(size)]
        if "filter" in cell.ranges:
            a, b = _estimator_balls(sampled, value("filter"), Ts)
            da, db = tuple(_parts(v)[1] for v in a), tuple(_parts(v)[1] for v in b)
        else:
            da = db = (flint.arb(0), flint.arb(0))
        tied = None  # the gains the firmware runs move with their parameter (module doc)
        if name == scheduled:
            tied = (gain_slopes(gains), *_estimator_balls(sampled, value("filter")
                                                         if "filter" in cell.ranges else None,
                                                         Ts))
        X1, X0, corner = _bordered(dPhi, d_gamma0, d_gamma1, C_m, C_s, da, db, K,
                                   identity=False, gain_slope=tied)
        enclosure.slopes.append((name, radius, _Enclosure(X1, X0, corner, da, n)))
    return enclosure


def _estimator_balls(sampled: SampledDesign, wf: flint.arb | None, Ts: flint.arb):
    """``(a, b)`` of ``E(z) = (b0 z + b1)/(a0 z + a1)``: the firmware's float coefficients
    (:func:`velocity_estimator`), or balls of the Tustin filter over an uncertain cutoff."""
    if wf is None:
        est = velocity_estimator(sampled)
        a = list(est.a) + [0.0] * (2 - len(est.a))
        return tuple(flint.arb(x) for x in a), tuple(flint.arb(x) for x in est.b)
    x = wf * Ts  # Tustin of wf s/(s + wf): 2 wf (z - 1) / ((2 + x) z - (2 - x))
    gain = 2 * wf / (2 + x)
    return (flint.arb(1), -(2 - x) / (2 + x)), (gain, -gain)


def enclose(loop: str, cell: UncertaintyBox, gains, sampled: SampledDesign,
            n: int) -> _Enclosure:
    """The Arb enclosure of one cell (module docstring); parameters outside the cell's
    ranges at their nominal values, ``n`` the delay piece's whole samples."""
    def value(name):
        if name in cell.ranges:
            return _ball(*cell.ranges[name])
        nominal = cell.nominal[name]
        return None if nominal is None else _ball(nominal)

    fs = flint.arb(sampled.sample_rate_hz)
    Ts = 1 / fs
    A, B, C_m, C_s, _ = loop_matrices(value("Jm"), value("Bm"), value("Ks"), value("Jj"), loop)
    delta = (flint.arb(sampled.compute_delay_samples) + value("delay") * fs - n) * Ts
    Phi, _ = _held(A, B, Ts)
    late, gamma0 = _held(A, B, Ts - delta)
    _, early = _held(A, B, delta)
    size = len(A)
    gamma1 = [sum((late[i][k] * early[k] for k in range(size)), flint.arb(0))
              for i in range(size)]
    wf = value("filter") if "filter" in cell.ranges else None
    a, b = _estimator_balls(sampled, wf, Ts)
    X1, X0, corner = _bordered(Phi, gamma0, gamma1, C_m, C_s, a, b, gain_balls(gains, cell))
    return _Enclosure(X1, X0, corner, a, n)


def _arc(t0: float, t1: float) -> flint.acb:
    return (flint.acb(0, 1) * _ball(t0, t1)).exp()


def _excludes_zero(value: flint.acb) -> bool:
    return bool(value.real > 0 or value.real < 0 or value.imag > 0 or value.imag < 0)


def _scan(enclosure: _Enclosure, arcs: list[tuple[float, float]], refine=None,
          max_arcs: int = MAX_ARCS) -> tuple[list[tuple[float, float]], int, bool]:
    """Arcs of ``arcs`` not certified on this cell: ``(failing, enclosures, budget hit)``."""
    stack = [(t0, t1, None) for t0, t1 in reversed(arcs)]
    failing, count = [], 0
    while stack:
        t0, t1, inherited = stack.pop()
        count += 1
        if count > max_arcs:
            return (merge_intervals([*failing, (t0, t1), *((a, b) for a, b, _ in stack)]),
                    count, True)
        if count % 256 == 0:
            budget.check("robust digital stability")
        excluded, slopes = enclosure.excludes(_arc(t0, t1), inherited)
        if excluded:
            continue
        if enclosure.centre is None and refine is not None:
            refine(enclosure)  # the mean-value form, built once per cell when first needed
            excluded, slopes = enclosure.excludes(_arc(t0, t1))
            if excluded:
                continue
        middle = 0.5 * (t0 + t1)
        # the halves and the midpoint inherit this arc's derivative balls (over a superset)
        if t1 - t0 < MIN_ARC or not enclosure.excludes(_arc(middle, middle), slopes)[0]:
            failing.append((t0, t1))
            continue
        stack += [(middle, t1, slopes), (t0, middle, slopes)]
    return merge_intervals(failing), count, False


GEOMETRIC = ("Jm", "Jj")  # inertias enter A as 1/J: halved at the geometric mean


def split_cell(cell: UncertaintyBox, name: str) -> tuple[UncertaintyBox, UncertaintyBox]:
    """``cell`` halved along ``name``: at the geometric mean for an inertia (it enters ``A``
    through ``1/J``, so both halves spread ``1/J`` alike), else at the midpoint. The halves
    cover the cell (they share the cut), so the certificate's covering argument holds."""
    low, high = cell.ranges[name]
    if name not in GEOMETRIC or low <= 0:
        return cell.split(name)
    cut = math.sqrt(low * high)
    if not low < cut < high:
        return cell.split(name)
    return cell.with_range(name, low, cut), cell.with_range(name, cut, high)


def _split_choice(loop: str, cell: UncertaintyBox, failing: list[tuple[float, float]],
                  gains: Gains, sampled: SampledDesign, n: int) -> str:
    """The parameter whose split shrinks the enclosure most at the failing arcs: each
    candidate's halves are enclosed (plain form) at a few points of the failing arcs and the
    one with the smallest worst-half radii (summed in log) wins. (The mean-value slopes are no
    guide on a wide cell: their balls are wrapped by the interval exponential, and the
    widest parameter's can look small.) A heuristic only: any choice keeps the certificate
    sound."""
    if len(cell.names) == 1:
        return cell.names[0]
    points = [t for lo, hi in failing for t in INITIAL_ARCS if lo <= t <= hi]
    points = points or [0.5 * (lo + hi) for lo, hi in failing]
    step = max(1, len(points) // 6)
    zs = [_arc(float(t), float(t)) for t in points[::step][:8]]

    def score(name):
        halves = [enclose(loop, half, gains, sampled, n) for half in split_cell(cell, name)]
        total = 0.0
        for z in zs:
            worst = max(float(e.chi(z).rad()) for e in halves)
            total += math.log(worst) if worst > 0 and math.isfinite(worst) else (
                -745.0 if worst == 0 else math.inf)
        return total

    return min(cell.names, key=score)


# ------------------------------------------------------------------ exact members


def schur_at(point: dict, loop: str, box: UncertaintyBox, plant: Plant, gains: Gains,
             design: DesignModel, sampled: SampledDesign) -> tuple[bool, int | None]:
    """``(Schur stable, roots on or outside |z| = 1)`` of one member's digital ``loop``,
    exactly (Schur–Cohn on its rational polynomial, as the plain digital verdict)."""
    at_plant, at_design = box.model_at(point, plant, design)
    loops = discrete_loops(at_plant, gains_at(gains, point), member_sampled(sampled, at_design),
                           (loop,))
    result = exact.schur_cohn(list(reversed(loops[loop].characteristic.coeffs())))
    return result.schur, result.outside_roots


def delay_pieces(box: UncertaintyBox, sampled: SampledDesign
                 ) -> list[tuple[UncertaintyBox, int]]:
    """The box cut where ``d + T fs`` crosses a whole number, each piece with its ``n``."""
    fs, d = sampled.sample_rate_hz, sampled.compute_delay_samples
    if "delay" not in box.names:
        samples = d + box.nominal["delay"] * fs
        whole = round(samples)
        n = whole if abs(samples - whole) <= 1e-9 * max(1.0, samples) else math.floor(samples)
        return [(box, n)]
    low, high = box.ranges["delay"]
    cuts = [low] + [(k - d) / fs for k in range(math.floor(d + low * fs) + 1,
                                                  math.ceil(d + high * fs))
                    if low < (k - d) / fs < high] + [high]
    pieces = []
    for lo, hi in itertools.pairwise(cuts):
        n = math.floor(d + 0.5 * (lo + hi) * fs)
        pieces.append((box.with_range("delay", lo, hi), n))
    return pieces


@contextmanager
def cell_map(workers: int = 1, given=None) -> Iterator:
    """A ``map`` for the certificate's cells: ``given`` (a map already open), the built-in
    one (lazy: a counterexample stops the work), or with ``workers > 1`` a process pool's,
    in order (module docstring, "Cells in parallel"); the pool's pending tasks are dropped
    on exit. Its tasks carry the caller's deadline; the workers are forked under the
    deadline of the ``with`` (they keep the earlier of the two), so a pool serves the
    deadline it was opened under."""
    if given is not None or workers <= 1:
        yield given or map
        return
    pool = ProcessPoolExecutor(max_workers=workers)
    try:
        yield pool.map
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def certify_loop(loop: str, box: UncertaintyBox, plant: Plant, gains: Gains,
                 design: DesignModel, sampled: SampledDesign, max_cells: int = MAX_CELLS,
                 max_arcs: int = MAX_ARCS, cells_map=map) -> StabilityCertificate:
    """Schur stability of the digital ``loop`` for every member of ``box`` (module
    docstring): certified, a counterexample (exact) or inconclusive. ``cells_map``: how the
    cells of one level are examined (:func:`cell_map`); the answer is the same for any."""
    from dataclasses import replace

    return replace(_certify_loop(loop, box, plant, gains, design, sampled, max_cells,
                                 max_arcs, cells_map),
                   key=digital_stability_key(loop), family=(loop, False))


def _examine(task: tuple) -> tuple:
    """One cell of the certificate (a worker's task): ``(failing arcs, enclosures, arc budget
    hit, the parameter to split along or None, None)``; a budget (the deadline) that ran out
    during the scan gives ``(None, 0, False, None, reason)``, during the split choice the
    scan's answer with ``reason`` last (``task``: loop, cell, arcs, gains, sampled, n,
    max_arcs and the caller's deadline)."""
    loop, cell, arcs, gains, sampled, n, max_arcs, deadline = task
    with budget.time_limit_until(*deadline):
        try:
            budget.check("robust digital stability")
            enclosure = enclose(loop, cell, gains, sampled, n)
            failing, count, hit = _scan(enclosure, arcs, lambda e: mean_value_form(
                e, loop, cell, gains, sampled, n), max_arcs)
        except budget.BudgetExceeded as err:
            return None, 0, False, None, f"{err.kind}: {err}"
        try:  # the caller checks the cell's vertices first, then splits it
            name = (_split_choice(loop, cell, failing, gains, sampled, n)
                    if failing and not hit else None)
        except budget.BudgetExceeded as err:
            return failing, count, hit, None, f"{err.kind}: {err}"
    return failing, count, hit, name, None


def _certify_loop(loop, box, plant, gains, design, sampled, max_cells, max_arcs=MAX_ARCS,
                  cells_map=map):
    label = f"digital {loop}"
    Ts = sampled.sample_period_s
    nyquist = math.pi / Ts
    relevant = [n for n in box.names if n in depends(loop, gains)]
    if not relevant:
        return StabilityCertificate(label, CERTIFIED, 0, 0, nyquist, reason="no uncertain "
                                    "parameter enters it (plain verdict)")
    box = UncertaintyBox({n: box.ranges[n] for n in relevant}, box.nominal)
    cells = arcs_checked = 0
    pieces = delay_pieces(box, sampled)
    members: dict = {}  # the exact verdicts of the members checked (cells share vertices)

    def schur(point):
        key = tuple(sorted(point.items()))
        if key not in members:
            members[key] = schur_at(point, loop, box, plant, gains, design, sampled)
        return members[key]

    for piece, n in pieces:
        centre = {name: 0.5 * sum(piece.ranges[name]) for name in piece.names}
        stable, outside = schur(centre)
        if not stable:
            return StabilityCertificate(label, COUNTEREXAMPLE, cells, arcs_checked, nyquist,
                                        centre, outside, reason="an unstable member")
        initial = list(itertools.pairwise(INITIAL_ARCS))
        queue = [(piece, [(float(a), float(b)) for a, b in initial])]
        while queue:  # a level of the splitting at a time, in order (first in, first out)
            if cells >= max_cells:
                return StabilityCertificate(label, INCONCLUSIVE, cells + 1, arcs_checked,
                                            nyquist,
                                            reason=f"splitting budget ({max_cells} cells)")
            batch, queue = queue[:max_cells - cells], queue[max_cells - cells:]
            deadline = budget.deadline_at()
            examined = cells_map(_examine, [(loop, cell, arcs, gains, sampled, n, max_arcs,
                                             deadline) for cell, arcs in batch])
            for (cell, _arcs), result in zip(batch, examined, strict=True):
                failing, count, hit, name, stopped = result
                cells += 1
                if failing is None:  # a budget ran out during the scan
                    return StabilityCertificate(label, INCONCLUSIVE, cells, arcs_checked,
                                                nyquist, reason=stopped)
                arcs_checked += count
                if not failing:
                    continue
                for point in [*cell.vertices(),
                              {k: 0.5 * sum(cell.ranges[k]) for k in cell.names}]:
                    stable, outside = schur(point)
                    if not stable:
                        return StabilityCertificate(label, COUNTEREXAMPLE, cells,
                                                    arcs_checked, nyquist, point, outside,
                                                    failing_rad_s=failing[0][0] / Ts)
                if hit or stopped is not None:  # the arc budget, or a budget in the split
                    return StabilityCertificate(label, INCONCLUSIVE, cells, arcs_checked,
                                                nyquist, failing_rad_s=failing[0][0] / Ts,
                                                reason=stopped or
                                                f"arc budget ({max_arcs} per cell)")
                queue.extend((half, failing) for half in split_cell(cell, name))
    return StabilityCertificate(label, CERTIFIED, cells, arcs_checked, nyquist,
                                reason=f"{len(pieces)} delay piece(s)" if len(pieces) > 1
                                else "")


def certify_digital_box(box: UncertaintyBox, plant: Plant, gains: Gains, design: DesignModel,
                        sampled: SampledDesign, max_cells: int = MAX_CELLS,
                        max_arcs: int = MAX_ARCS, workers: int = 1,
                        cells_map=None) -> list[StabilityCertificate]:
    """:func:`certify_loop` for the three digital loops; stops at a counterexample.
    ``workers``: processes for the cells (:func:`cell_map`), unless ``cells_map`` is given."""
    found = []
    with cell_map(workers, cells_map) as mapped:
        for loop in LOOPS:
            certificate = certify_loop(loop, box, plant, gains, design, sampled, max_cells,
                                       max_arcs, mapped)
            found.append(certificate)
            if certificate.status == COUNTEREXAMPLE:
                break
    return found


# ------------------------------------------------------------------ searched worst cases


def digital_metrics(plant: Plant, gains: Gains, sampled: SampledDesign,
                    requirements: Requirements, which) -> dict:
    """Slack (>= 0 meets the requirement) and frequency of each wanted digital metric at one
    member (:data:`DIGITAL_METRICS`); an unstable loop has no margin (disk 0), a margin the
    root isolation could not decide is nan (neither passes nor fails)."""
    alpha = required_disk_radius(math.radians(requirements.phase_margin_deg))
    loops = discrete_loops(plant, gains, sampled)

    def schur(name):
        return exact.schur_cohn(list(reversed(loops[name].characteristic.coeffs()))).schur

    def disk(name):
        if not schur(name):
            return 0.0, None
        try:
            m = discrete_margins(loops[name])
        except ArithmeticError:
            return math.nan, None
        return m.disk, m.disk_at_rad_s

    out, l2 = {}, None
    for label, name in (("L1", "denominator"), ("L2", "numerator")):
        key = f"digital {label} disk"
        if key in which or (label == "L2" and "fundamental psi needed" in which):
            value, at = disk(name)
            if label == "L2":
                l2 = value
            if key in which:
                out[key] = (value - alpha, at)
    if "digital joint loop disk" in which:
        if not (schur("joint") and schur("denominator")):
            out["digital joint loop disk"] = (-requirements.joint_margin, None)
        else:
            try:
                j = discrete_margins(digital_joint_loop(loops, joint_loop_scale(plant, sampled)))
                out["digital joint loop disk"] = (j.disk - requirements.joint_margin,
                                                  j.disk_at_rad_s)
            except ArithmeticError:
                out["digital joint loop disk"] = (math.nan, None)
    if "fundamental psi needed" in which:
        if not (l2 is not None and l2 > 0 and math.isfinite(l2)):
            out["fundamental psi needed"] = (math.nan if l2 is None or math.isnan(l2)
                                             else -math.inf, None)
        else:
            f = fundamental_psi_required(plant, gains, sampled, l2)
            slack = requirements.psi_rad - f.psi_required
            if f.tail_from_rad_s is None or not f.resolved:
                slack = math.nan if slack >= 0 else slack
            out["fundamental psi needed"] = (slack, f.worst_rad_s)
    return out


def search_digital_worst_cases(box: UncertaintyBox, plant: Plant, gains: Gains,
                               design: DesignModel, sampled: SampledDesign,
                               requirements: Requirements, samples: int = 16,
                               refine: int = 12) -> dict:
    """The digital margins' and the fundamental's ψ worst cases over ``box`` (searched)."""
    wanted = ["digital L1 disk", "digital L2 disk"]
    if requirements.joint_margin > 0:
        wanted.append("digital joint loop disk")
    if requirements.certificate == "design":
        wanted.append("fundamental psi needed")

    def metrics(point, which):
        at_plant, at_design = box.model_at(point, plant, design)
        return digital_metrics(at_plant, gains_at(gains, point),
                               member_sampled(sampled, at_design), requirements, which)

    return search_box(box, metrics, tuple(wanted), requirements, samples, refine)


def hidden_mode(box: UncertaintyBox, plant: Plant, design: DesignModel,
                sampled: SampledDesign) -> dict:
    """The velocity estimator's poles over the box, exactly: they depend on the filter
    cutoff only, and the Tustin filter's pole ``(2 - wf Ts)/(2 + wf Ts)`` is monotone in
    ``wf``, so its extremes are at the range's ends."""
    ends = ([{"filter": v} for v in box.ranges["filter"]] if "filter" in box.names else [{}])
    poles, schur = [], True
    for point in ends:
        est = velocity_estimator(member_sampled(sampled, box.model_at(point, plant, design)[1]))
        result = exact.schur_cohn(list(est.a) + [0.0] * (2 - len(est.a)))
        schur = schur and result.schur
        poles.append(0.0 - (est.a[1] if len(est.a) > 1 else 0.0))
    return {"schur": schur, "largest_pole_modulus": max(abs(p) for p in poles),
            "poles_at_filter_ends": poles,
            "method": "exact (pole monotone in the filter cutoff)"}


# ------------------------------------------------------------------ the verdict


@dataclass
class RobustDigitalVerdict(RobustVerdict):
    """The robust digital verifier's answer (module docstring); ``nominal_verified`` is the
    plain digital verdict's at the nominal member."""

    sampled: SampledDesign | None = None
    hidden: dict = field(default_factory=dict)

    @property
    def checks(self) -> list[Check]:
        """The verdict as checks (:class:`CheckedVerdict`), all required: the nominal member's
        plain digital verdict, the certified Schur stability of each digital loop over the
        box, the estimator's hidden mode (exact) and each searched worst case."""
        found = [Check.of(CheckKey.ROBUST_DIGITAL_NOMINAL,
                          PASS if self.nominal_verified else FAIL, True,
                          "the plain digital verdict at the nominal member",
                          "verified" if self.nominal_verified else "not verified", "verified")]
        for c in self.stability:
            status = {CERTIFIED: PASS, COUNTEREXAMPLE: FAIL}.get(c.status, INCONCLUSIVE)
            measured = (f"{c.status}: {c.boxes} cells, {c.grid_points} arcs"
                        + (f" ({c.reason})" if c.reason else ""))
            found.append(Check.of(ROBUST_SCHUR.get(c.family[0], CheckKey.ROBUST_DIGITAL_JOINT),
                                  status, True, "zero exclusion on |z| = 1 (certified)",
                                  measured, "no root crosses |z| = 1",
                                  {"certificate": c.to_dict()}))
        if self.hidden:
            found.append(Check.of(CheckKey.ROBUST_DIGITAL_ESTIMATOR,
                                  PASS if self.hidden["schur"] else FAIL, True, "exact",
                                  f"largest pole modulus {self.hidden['largest_pole_modulus']:.6g}",
                                  "|z| < 1"))
        return found + worst_case_checks(self.worst, WORST_KEYS)

    @property
    def unexamined_only(self) -> bool:
        """Every check passes except the Schur certificates, which were not examined
        (``verify_robust_digital(certify=False)``): a screen's pass, not a verdict."""
        unexamined = [c for c in self.stability if c.reason == NOT_EXAMINED]
        return bool(unexamined) and len(unexamined) == len(self.stability) and all(
            check.status == PASS for check in self.checks
            if check.key not in ROBUST_SCHUR.values())

    def failures(self) -> list[str]:
        lines = []
        if not self.nominal_verified:
            lines.append("the nominal member does not verify digitally (plain digital "
                         "verdict): the box is not examined")
        for c in self.stability:
            if c.status == COUNTEREXAMPLE:
                count = ("some" if c.counterexample_rhp_roots is None
                         else c.counterexample_rhp_roots)
                lines.append(f"{c.name} not Schur stable ({count} roots on or outside |z| = 1)"
                             f" at {describe_point(c.counterexample)}")
            elif c.status == INCONCLUSIVE:
                lines.append(f"{c.name}: stability inconclusive ({c.reason})")
        if not self.hidden.get("schur", True):
            lines.append("velocity estimator pole on or outside |z| = 1 (hidden mode)")
        lines += worst_case_lines(self.worst, undecided=True)
        return lines

    def to_dict(self) -> dict:
        s = self.sampled
        return {**super().to_dict(), "domain": "digital",
                "sampled_design": {"sample_rate_hz": s.sample_rate_hz,
                                   "compute_delay_samples": s.compute_delay_samples,
                                   "velocity": s.velocity, "delay_s": s.delay_s,
                                   "filter_cutoff_rad_s": s.filter_cutoff_rad_s},
                "stability_method": "zero exclusion on |z| = 1: Arb enclosures (interval ZOH "
                                    "matrix exponentials), cells and arcs split, delay range "
                                    "split at whole samples",
                "velocity_estimator_hidden_mode": self.hidden}


def verify_robust_digital(plant: Plant, gains: Gains, design: DesignModel,
                          requirements: Requirements, box: UncertaintyBox,
                          sampled: SampledDesign, margin_steps: int = 3, samples: int = 16,
                          refine: int = 12, certify: bool = True, workers: int = 1,
                          cells_map=None) -> RobustDigitalVerdict:
    """Robust verification of the digital controller ``sampled`` over ``box`` (module
    docstring). ``verified`` only when the nominal member verifies digitally, every
    digital loop is certified Schur stable over the box, the estimator's hidden mode is
    stable at every filter cutoff of the box and every searched worst case passes.
    ``certify=False``: the Schur stability over the box is not examined (each loop's
    certificate inconclusive, "not examined"; no margin), so the verdict is never
    verified: a screen of the other checks (:attr:`RobustDigitalVerdict.unexamined_only`).
    ``workers``: processes for the certificates' cells (:func:`cell_map`; the same answer),
    unless ``cells_map`` (a pool's map already open) is given."""
    with cell_map(workers, cells_map) as mapped:
        return _verify_robust_digital(plant, gains, design, requirements, box, sampled,
                                      margin_steps, samples, refine, certify, mapped)


def _verify_robust_digital(plant, gains, design, requirements, box, sampled, margin_steps,
                           samples, refine, certify, cells_map) -> RobustDigitalVerdict:
    start = time.perf_counter()
    box = box.with_width()
    check_box(box, sampled, plant, design)
    nominal = verify_digital(plant, gains, sampled, requirements)
    if not certify:
        stability = [StabilityCertificate(f"digital {loop}", INCONCLUSIVE, 0, 0,
                                          math.pi / sampled.sample_period_s,
                                          reason=NOT_EXAMINED, key=digital_stability_key(loop),
                                          family=(loop, False)) for loop in LOOPS]
        margin_steps = 0
    else:
        stability = (certify_digital_box(box, plant, gains, design, sampled,
                                         cells_map=cells_map) if nominal.verified else [])
    confirmed = None
    counterexample = next((c for c in stability if c.status == COUNTEREXAMPLE), None)
    if counterexample is not None:
        at_plant, at_design = box.model_at(counterexample.counterexample, plant, design)
        check = verify_digital(at_plant, gains, member_sampled(sampled, at_design), requirements)
        confirmed = {"point": counterexample.counterexample, "verified": check.verified,
                     "failed_checks": [c.name for c in check.failed()],
                     "confirms": counterexample.key in check.failed_keys()}
    worst = (search_digital_worst_cases(box, plant, gains, design, sampled, requirements,
                                        samples, refine) if box.names else {})

    def certify_scaled(scaled, cells):
        try:
            check_box(scaled, sampled, plant, design)
        except InputError as err:
            return [StabilityCertificate("digital box", INCONCLUSIVE, 0, 0, math.nan,
                                         reason=str(err))]
        return certify_digital_box(scaled, plant, gains, design, sampled, cells, MARGIN_ARCS,
                                   cells_map=cells_map)

    margin = (robust_margin(box, plant, gains, design, stability, margin_steps,
                            MARGIN_CELLS, certify_scaled)
              if nominal.verified and margin_steps > 0 and box.names else None)
    return RobustDigitalVerdict(box, nominal.verified, stability, worst, margin, confirmed,
                                time.perf_counter() - start, sampled,
                                hidden_mode(box, plant, design, sampled))


__all__ = ["MAX_DELAY_SAMPLES", "RobustDigitalVerdict", "cell_map", "certify_digital_box",
           "certify_loop", "check_box", "delay_pieces", "digital_metrics", "enclose",
           "gain_balls", "gain_slopes", "hidden_mode", "member_sampled",
           "schur_at", "search_digital_worst_cases", "verify_robust_digital"]
