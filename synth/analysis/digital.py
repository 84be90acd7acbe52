"""Sampled-data design model and its exact verification (issue 9; docs/theory.md §2-3 in ``z``).

The firmware samples ``th_m`` and ``th_s`` at ``t = k Ts``, estimates both velocities
with a difference equation, computes
``u[k] = -(K1 th_m[k] + B1 v_m[k]) + K2 th_s[k] + B2 v_s[k]`` (eq. 2) and applies it
through a zero-order hold ``tau = d Ts + T`` later (``d`` samples of computation, any
real ``d >= 0``, plus the transport delay ``T`` of ``--delay``).

Plant: each of the three loops of docs/theory.md §2 (joint free = denominator, joint
clamped = numerator, joint free with the inertia ``Jj`` = joint) is a continuous
state-space model discretised *exactly* with a zero-order hold and the delay ``tau``
(matrix exponentials, ``scipy.linalg.expm``). A delay that is not a whole number of
samples is handled exactly, not refused: with ``tau = n Ts + delta``,
``0 <= delta < Ts``, the held input is ``u[k-n-1]`` for the first ``delta`` of each
period and ``u[k-n]`` after it (the modified z-transform; Åström & Wittenmark,
*Computer-Controlled Systems*, §2.3):

    x[k+1] = Phi x[k] + Gamma0 u[k-n] + Gamma1 u[k-n-1],   Phi = e^{A Ts},
    Gamma0 = int_0^{Ts-delta} e^{A s} ds B,   Gamma1 = e^{A (Ts-delta)} int_0^delta e^{A s} ds B,

so ``G(z) = C (zI - Phi)^{-1} (Gamma0 z + Gamma1) / z^{n+1}`` with no approximation.
The characteristic polynomials in ``z`` are built in rational arithmetic from these
(float) coefficients; Schur stability is then decided exactly (``exact.schur_cohn``),
and the margins of ``L1``, ``L2`` on the unit circle exactly (``|p(e^{jθ})|^2`` and
``Im L`` are polynomials in ``x = cos θ``: the extremes and crossovers are real roots on
``[-1, 1]``, isolated by FLINT/Arb). Nothing is gridded, nothing lies above Nyquist.

The ψ condition concerns the continuous joint port. It is checked on the sampled-data
loop's fundamental (:func:`fundamental_forms`: the steady-state response at the drive
frequency of the joint port driven by a sinusoid, in closed form, cross-checked in time by
``synth verify --cross-check``): a resolved grid up to a proven tail
(:func:`fundamental_tail_frequency`).
Beside it, for comparison, the equivalent-delay approximation: the design model with the hold and
computation replaced by the equivalent delay ``T + (d + 1/2) Ts`` (the ZOH is
``e^{-s Ts/2} sinc(w Ts/2)``: exact in phase, magnitude error ``1 - sinc(w Ts/2)``,
aliasing ignored), with its error against the fundamental.
"""

from __future__ import annotations

import functools
import math
import time
from dataclasses import dataclass

import flint
import numpy as np

from ..core import exact
from ..core.model import DesignModel, Gains, Plant
from ..core.requirements import Requirements
from ..core.sampling import (  # noqa: F401  (re-exported: the sampled design's old home)
    MAX_DELAY_SAMPLES,
    MAX_SAMPLE_RATE_HZ,
    MIN_SAMPLE_RATE_HZ,
    VELOCITY_ESTIMATORS,
    Estimator,
    SampledDesign,
    VelocityEstimator,
    sampled_design,
    velocity_estimator,
)
from .checks import (
    INCONCLUSIVE,
    SUPERSEDED,
    Check,
    CheckedVerdict,
    CheckKey,
    digital_stability_key,
    json_safe,
    margin_key,
    status_of,
)
from .margins import LoopMargins, required_disk_radius

LOOPS = ("denominator", "numerator", "joint")


class DigitalController:
    """The firmware's controller, one sample at a time: the one source of truth for the
    controller step (the verifier's loops, the exported C code and ``synth simulate
    --sample-rate`` all run this difference equation).

    ``step(th_m, th_s)`` takes the samples ``th_m[k]``, ``th_s[k]`` [rad], updates both
    velocity estimates ``v[k] = sum_i b[i] th[k-i] - sum_{i>=1} a[i] v[k-i]`` (zero
    initial state) and returns ``u[k] = -(K1 th_m[k] + B1 v_m[k]) + K2 th_s[k] + B2 v_s[k]``
    [Nm] (eq. 2). When ``u[k]`` reaches the motor (``d Ts + T`` later, held) is the
    caller's: :class:`SampledDesign`.
    """

    def __init__(self, gains: Gains, estimator: Estimator):
        self.gains, self.estimator = gains, estimator
        self._angles = [[0.0] * len(estimator.b) for _ in range(2)]  # newest first
        self._velocities = [[0.0] * (len(estimator.a) - 1) for _ in range(2)]

    def _estimate(self, index: int, angle: float) -> float:
        b, a = self.estimator.b, self.estimator.a
        angles, velocities = self._angles[index], self._velocities[index]
        angles.insert(0, angle)
        angles.pop()
        velocity = (sum(bi * th for bi, th in zip(b, angles, strict=True))
                    - sum(ai * v for ai, v in zip(a[1:], velocities, strict=True))) / a[0]
        if velocities:
            velocities.insert(0, velocity)
            velocities.pop()
        return velocity

    def step(self, theta_m: float, theta_s: float) -> float:
        g = self.gains
        v_m, v_s = self._estimate(0, float(theta_m)), self._estimate(1, float(theta_s))
        return -(g.K1 * theta_m + g.B1 * v_m) + g.K2 * theta_s + g.B2 * v_s


def controller_step(gains: Gains, estimator: Estimator, theta_m, theta_s):
    """The firmware's torque sequence ``u[k]`` for recorded samples ``th_m[k]``, ``th_s[k]``
    (zero initial state; :class:`DigitalController`): the reference the exported C code is
    tested against."""
    controller = DigitalController(gains, estimator)
    return np.array([controller.step(m, s) for m, s in zip(
        np.asarray(theta_m, float), np.asarray(theta_s, float), strict=True)])


# ---------------------------------------------------------------- plant, exact ZOH


def loop_matrices(Jm, Bm, Ks, Jj, loop: str):
    """``(A, B, C_m, C_s, det(sI - A) Jm [Jj])`` of one loop (:data:`LOOPS`) as nested lists,
    in whatever arithmetic the parameters carry (floats here, Arb balls for the certified
    enclosures of :mod:`synth.analysis.robust_digital`); see :func:`plant_model`."""
    if loop == "denominator":  # Jm th_m'' = u - Bm th_m' (+ tau_s, exogenous)
        return ([[0.0, 1.0], [0.0, -Bm / Jm]], [0.0, 1 / Jm], [1.0, 0.0], [0.0, 0.0],
                [Jm, Bm, 0.0])
    if loop == "numerator":  # joint clamped: th_s = -th_m
        return ([[0.0, 1.0], [-Ks / Jm, -Bm / Jm]], [0.0, 1 / Jm], [1.0, 0.0], [-1.0, 0.0],
                [Jm, Bm, Ks])
    # joint free with inertia Jj: states th_m, th_m', th_j, th_j'; th_s = th_j - th_m
    A = [[0.0, 1.0, 0.0, 0.0],
         [-Ks / Jm, -Bm / Jm, Ks / Jm, 0.0],
         [0.0, 0.0, 0.0, 1.0],
         [Ks / Jj, 0.0, -Ks / Jj, 0.0]]
    characteristic = [Jm * Jj, Bm * Jj, Ks * (Jm + Jj), Bm * Ks, 0.0]
    return A, [0.0, 1 / Jm, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0], [-1.0, 0.0, 1.0, 0.0], characteristic


def plant_model(plant: Plant, loop: str):
    """Continuous ``(A, B, C_m, C_s, det(sI - A))`` of one loop (:data:`LOOPS`).

    Input: the motor torque [Nm]; outputs ``th_m = C_m x`` and ``th_s = C_s x`` [rad];
    ``C_s = 0`` when ``th_s`` is an input (joint free, no inertia: the spring torque
    enters from outside); ``det(sI - A)`` times ``Jm`` (or ``Jm Jj``), highest power first.
    """
    A, B, C_m, C_s, characteristic = loop_matrices(plant.Jm, plant.Bm, plant.Ks, plant.Jj, loop)
    return (np.array(A, float), np.array(B, float), np.array(C_m, float), np.array(C_s, float),
            characteristic)


def _held_input(A: np.ndarray, B: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """``(e^{A h}, int_0^h e^{A s} ds B)`` from one matrix exponential (Van Loan)."""
    from scipy.linalg import expm

    n = len(A)
    block = np.zeros((n + 1, n + 1))
    block[:n, :n], block[:n, n] = A * h, B * h
    result = expm(block)
    return result[:n, :n], result[:n, n]


def split_delay(samples: float, Ts: float) -> tuple[int, float]:
    """``tau = n Ts + delta`` with ``0 <= delta < Ts`` for a delay of ``samples`` sample
    periods ``Ts`` [s] (a whole number within 1e-9 relative snaps to ``delta = 0``)."""
    whole = round(samples)
    n = whole if abs(samples - whole) <= 1e-9 * max(1.0, samples) else math.floor(samples)
    return n, max(samples - n, 0.0) * Ts


def _split_delay(sampled: SampledDesign) -> tuple[int, float]:
    """:func:`split_delay` of the controller's total delay ``d Ts + T``."""
    return split_delay(sampled.delay_samples, sampled.sample_period_s)


def held_pair(A: np.ndarray, B: np.ndarray, Ts: float, delta: float
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(Phi, Gamma, Gamma0, Gamma1)``: the exact zero-order hold over one period ``Ts``
    of a held command that reaches the plant ``delta`` (``0 <= delta < Ts``) into the
    period, i.e. ``x[k+1] = Phi x[k] + Gamma0 u[k] + Gamma1 u[k-1]`` (the modified
    z-transform; ``Gamma0 = int_0^{Ts-delta} e^{As} ds B``, ``Gamma1 = e^{A (Ts-delta)}
    int_0^delta e^{As} ds B``) and ``Gamma = int_0^Ts e^{As} ds B`` (``delta = 0``:
    ``Gamma0 = Gamma``, ``Gamma1 = 0``). The one implementation of the fractional-delay ZOH:
    :func:`pulse_transfer`, the identification model and the test bench's records."""
    Phi, full = _held_input(A, B, Ts)
    if delta <= 0:
        return Phi, full, full, np.zeros_like(full)
    late, gamma0 = _held_input(A, B, Ts - delta)
    _, early = _held_input(A, B, delta)
    return Phi, full, gamma0, late @ early


@dataclass(frozen=True)
class PulseTransfer:
    """ZOH pulse transfer functions of one loop, ``G_m = num_m / den``, ``G_s = num_s / den``,
    polynomials in ``z`` (highest power first) with
    ``den = (z - 1)^integrators * stable_part * z^(delay_order)``."""

    num_m: np.ndarray
    num_s: np.ndarray
    stable_part: np.ndarray
    integrators: int
    delay_order: int

    def denominator(self) -> flint.fmpq_poly:
        """``den`` in rationals, the integrators exactly on ``z = 1``."""
        return (flint.fmpq_poly([-1, 1]) ** self.integrators
                * exact.rational_poly(list(self.stable_part))
                * flint.fmpq_poly([0] * self.delay_order + [1]))


def _markov_numerator(Phi, gamma, C, den_phi) -> np.ndarray:
    """Numerator of ``C (zI - Phi)^{-1} gamma`` over ``det(zI - Phi)`` from Markov parameters."""
    m = len(den_phi) - 1
    markov, power = [], gamma.copy()
    for _ in range(m):
        markov.append(float(C @ power))
        power = Phi @ power
    return np.array([sum(den_phi[i] * markov[j - i - 1] for i in range(j))
                     for j in range(1, m + 1)])


@functools.lru_cache(maxsize=256)  # frozen arguments; the fundamental asks once per frequency
def pulse_transfer(plant: Plant, sampled: SampledDesign, loop: str) -> PulseTransfer:
    """Exact ZOH discretisation with the delay ``tau = d Ts + T`` (module docstring).

    ``det(zI - Phi)`` has the roots ``e^{lambda Ts}`` of the continuous poles, with
    ``(z - 1)^k`` exact for the ``k`` poles at ``s = 0`` (the integrators stay on ``z = 1``).
    """
    A, B, C_m, C_s, characteristic = plant_model(plant, loop)
    Ts = sampled.sample_period_s
    n, delta = _split_delay(sampled)
    Phi, _, gamma0, gamma1 = held_pair(A, B, Ts, delta)
    characteristic = np.trim_zeros(np.asarray(characteristic, float), "b")
    integrators = len(A) - (len(characteristic) - 1)
    stable_part = np.atleast_1d(np.real(np.poly(np.exp(np.roots(characteristic) * Ts))))
    den_phi = np.polymul(stable_part, np.poly(np.ones(integrators)))

    def numerator(C):
        high = _markov_numerator(Phi, gamma0, C, den_phi)
        low = _markov_numerator(Phi, gamma1, C, den_phi)
        return np.polyadd(np.polymul(high, [1.0, 0.0]), low)

    return PulseTransfer(numerator(C_m), numerator(C_s), stable_part, integrators, n + 1)


# ---------------------------------------------------------------- loops and polynomials


@dataclass(frozen=True)
class DiscreteLoop:
    """``L(z) = num(z) / den(z)`` broken at the motor torque; ``1 + L = 0`` is
    ``characteristic = den + num = 0``; rational polynomials in ``z``."""

    name: str
    num: flint.fmpq_poly
    den: flint.fmpq_poly
    sample_period_s: float

    @property
    def characteristic(self) -> flint.fmpq_poly:
        return self.den + self.num

    def __call__(self, z):
        z = np.asarray(z, dtype=complex)
        return _evaluate(self.num, z) / _evaluate(self.den, z)


def _evaluate(poly: flint.fmpq_poly, z):
    return np.polyval([exact.to_float(c) for c in reversed(poly.coeffs())] or [0.0], z)


def _rational_poly_z(coefficients) -> flint.fmpq_poly:
    return exact.rational_poly(list(coefficients))


def discrete_loops(plant: Plant, gains: Gains, sampled: SampledDesign,
                   names: tuple[str, ...] = LOOPS) -> dict[str, DiscreteLoop]:
    """The digital loops: ``L = [(K1 a + B1 b) G_m - (K2 a + B2 b) G_s]`` with ``E = b/a``.

    ``denominator`` (joint free, ``th_s`` exogenous) is the digital ``L1`` (eq. 17),
    ``numerator`` (joint clamped, ``th_s = -th_m``) the digital ``L2``, ``joint`` the whole
    loop with the modelled joint inertia; their characteristic polynomials are the
    ``z``-domain counterparts of ``D_d``, ``N_d`` and ``Ks D_d + Jj s^2 N_d`` (docs/theory.md §2).
    """
    estimator = velocity_estimator(sampled)
    width = max(len(estimator.a), len(estimator.b))
    a = _rational_poly_z(list(estimator.a) + [0.0] * (width - len(estimator.a)))
    b = _rational_poly_z(list(estimator.b) + [0.0] * (width - len(estimator.b)))
    K1, B1, K2, B2 = exact.to_rational([gains.K1, gains.B1, gains.K2, gains.B2])
    loops = {}
    for name in names:  # all three unless the caller needs fewer
        pulse = pulse_transfer(plant, sampled, name)
        num_m, num_s = _rational_poly_z(pulse.num_m), _rational_poly_z(pulse.num_s)
        num = (K1 * a + B1 * b) * num_m - (K2 * a + B2 * b) * num_s
        loops[name] = DiscreteLoop(name, num, a * pulse.denominator(), sampled.sample_period_s)
    return loops


def digital_loop_forms(plant: Plant, sampled: SampledDesign, omega) -> dict[str, np.ndarray]:
    """``A`` with ``L = A @ [K1, B1, K2, B2]`` at each ``omega`` [rad/s] on the unit circle
    (``z = e^{j omega Ts}``): ``L1 = (K1 + B1 E(z)) G_den(z)``,
    ``L2 = (K1 + K2 + (B1 + B2) E(z)) G_num(z)``, ``G`` the exact ZOH pulse transfer
    functions with the delays, ``E`` the velocity estimator (the optimiser's digital rows and
    the stiffness bound's digital disks)."""
    omega = np.asarray(omega, dtype=float)
    z = np.exp(1j * omega * sampled.sample_period_s)
    estimator = velocity_estimator(sampled)
    b, a = estimator.b, estimator.a
    E = (b[0] + b[1] / z) / (a[0] + (a[1] / z if len(a) > 1 else 0.0))

    def transfer(name: str) -> np.ndarray:
        pulse = pulse_transfer(plant, sampled, name)
        den = np.polyval(pulse.stable_part, z) * (z - 1) ** pulse.integrators * (
            z ** pulse.delay_order)
        return np.polyval(pulse.num_m, z) / den

    g_den, g_num = transfer("denominator"), transfer("numerator")
    zero = np.zeros_like(z)
    return {"L1": np.stack([g_den, E * g_den, zero, zero], axis=1),
            "L2": np.stack([g_num, E * g_num, g_num, E * g_num], axis=1)}


def joint_loop_scale(plant: Plant, sampled: SampledDesign) -> flint.fmpq:
    """``c = num_m,joint(1) / num_m,denominator(1)`` (exact rational): the ratio of the joint
    and denominator characteristic polynomials at ``z = 1`` (both are ``K1 a(1)`` times
    their ``th_m`` numerators there: the estimators differentiate, ``b(1) = 0``, and with
    the joint free ``th_s`` settles, ``num_s,joint(1) = 0``). Depends on the plant and the
    sampling, not on the gains."""
    values = []
    for loop in ("joint", "denominator"):
        num = exact.rational_poly(list(pulse_transfer(plant, sampled, loop).num_m))
        values.append(sum(num.coeffs(), flint.fmpq(0)))
    if values[1] == 0:
        raise ArithmeticError("the motor loop's pulse transfer vanishes at z = 1")
    return values[0] / values[1]


def digital_joint_loop(loops: dict[str, DiscreteLoop], scale: flint.fmpq) -> DiscreteLoop:
    """The digital joint loop ``L3`` (the discrete mirror of ``margins.joint_loop_margin``).

    Continuous: ``1 + L3 = J_d / (Ks D_d)``, the joint characteristic over the denominator
    one (``L3 = Jj s^2 A_d``, ``L3(0) = 0``). Digital: ``1 + L3(z) = chi_J(z) / (c z^2
    chi_D(z))`` with ``chi_J``, ``chi_D`` the joint and denominator characteristic polynomials
    in ``z`` (:func:`discrete_loops`), ``z^2`` for the two degrees the joint inertia adds
    (it leaves ``|1 + L3|`` on ``|z| = 1`` unchanged), and ``c`` (:func:`joint_loop_scale`)
    so that ``L3(1) = 0``. Its disk margin ``min |1 + L3(e^{jθ})| = min |chi_J| / (c
    |chi_D|)`` is the joint characteristic's distance from zero relative to the motor loop's,
    exact on the unit circle (:func:`discrete_margins`); it tends to the continuous one as
    ``fs -> infinity`` with ``d = 0``.
    """
    joint, motor = loops["joint"].characteristic, loops["denominator"].characteristic
    den = scale * flint.fmpq_poly([0, 0, 1]) * motor
    return DiscreteLoop("joint loop", joint - den, den, loops["joint"].sample_period_s)


# ---------------------------------------------------------------- exact unit-circle margins


def _chebyshev(kind: int, degree: int) -> list[flint.fmpq_poly]:
    """``T_0..T_degree`` (kind 1) or ``U_0..U_degree`` (kind 2) as polynomials in ``x``."""
    x = flint.fmpq_poly([0, 1])
    polys = [flint.fmpq_poly([1]), kind * x]
    while len(polys) <= degree:
        polys.append(2 * x * polys[-1] - polys[-2])
    return polys[:degree + 1]


def squared_magnitude(poly: flint.fmpq_poly) -> flint.fmpq_poly:
    """``R(x)`` with ``R(cos θ) = |poly(e^{jθ})|^2``, exactly (autocorrelation in ``T_k``)."""
    c = poly.coeffs()
    m = len(c)
    T = _chebyshev(1, max(m - 1, 1))
    result = flint.fmpq_poly([0])
    for k in range(m):
        r = sum((c[i] * c[i + k] for i in range(m - k)), flint.fmpq(0))
        result += (r if k == 0 else 2 * r) * T[k]
    return result


def cross_imaginary(num: flint.fmpq_poly, den: flint.fmpq_poly) -> flint.fmpq_poly:
    """``S(x)`` with ``Im(num(e^{jθ}) conj den(e^{jθ})) = sin θ S(cos θ)``, exactly."""
    n, d = num.coeffs(), den.coeffs()
    top = len(n) + len(d)
    U = _chebyshev(2, max(top, 1))
    result = flint.fmpq_poly([0])
    for i, ni in enumerate(n):
        for j, dj in enumerate(d):
            k = i - j  # e^{j k θ}: Im = sin(k θ) = sin θ U_{k-1}(cos θ)
            if k > 0:
                result += ni * dj * U[k - 1]
            elif k < 0:
                result -= ni * dj * U[-k - 1]
    return result


def _roots_in_unit_interval(poly: flint.fmpq_poly) -> list[flint.arb]:
    """Certified enclosures of the distinct real roots of ``poly`` in ``(-1, 1)``."""
    if poly.is_zero() or poly.degree() < 1:
        return []
    squarefree = poly / poly.gcd(poly.derivative())
    integer = flint.fmpz_poly([int(c * squarefree.denom()) for c in squarefree.coeffs()])
    roots = []
    for root, _multiplicity in integer.complex_roots():
        if not root.imag == 0:
            continue  # non-real (Arb returns real roots with an exactly zero imaginary part)
        x = root.real
        if x > -1 and x < 1:
            roots.append(x)
        elif not (x > 1 or x < -1 or x == 1 or x == -1):
            raise ArithmeticError("a root could not be separated from x = +-1")
    return roots


def _arb_value(poly: flint.fmpq_poly, x) -> flint.arb:
    value = flint.arb(0)
    for c in reversed(poly.coeffs()):
        value = value * x + flint.arb(c)
    return value


def discrete_margins(loop: DiscreteLoop) -> LoopMargins:
    """Disk ``min_θ |1 + L(e^{jθ})|``, PM, GM and delay margin of ``loop``, exactly in ``cos θ``.

    ``|1 + L|^2 = R_p / R_a`` (``p`` the characteristic polynomial, ``a`` the loop's
    denominator); its extremes on ``[0, π]`` are at ``θ = 0, π`` or at roots of
    ``R_p' R_a - R_p R_a'`` in ``(-1, 1)``. Gain crossovers are roots of ``R_n - R_a``,
    phase crossovers roots of ``S`` (:func:`cross_imaginary`) and ``θ = 0, π``.
    The delay margin ``min_c PM_c / w_c`` is exact for an extra delay of whole samples.
    """
    return exact.with_rising_precision(lambda: _discrete_margins(loop))


def _discrete_margins(loop: DiscreteLoop) -> LoopMargins:
    Ts = loop.sample_period_s
    R_p, R_a, R_n = (squared_magnitude(p) for p in (loop.characteristic, loop.den, loop.num))
    stationary = R_p.derivative() * R_a - R_p * R_a.derivative()
    candidates = [*_roots_in_unit_interval(stationary), flint.arb(1), flint.arb(-1)]
    disk_sq, disk_x = math.inf, math.nan
    for x in candidates:
        denominator = _arb_value(R_a, x)
        if denominator.overlaps(flint.arb(0)):
            if _arb_value(R_p, x) > 0 and not denominator < 0:
                continue  # a pole of L on the circle, |1 + L| -> infinity there
            raise ArithmeticError("|1 + L| undecided at a pole of L on the unit circle")
        ratio = _arb_value(R_p, x) / denominator
        if not ratio.rad() <= 1e-9 * abs(ratio.mid()) + 1e-300:
            raise ArithmeticError("|1 + L|^2 not resolved at this precision")
        value = float(ratio.mid())
        if value < disk_sq:
            disk_sq, disk_x = value, float(x.mid())

    def frequency(x: float) -> float:
        return math.acos(min(1.0, max(-1.0, x))) / Ts

    phase_margins = []
    for x in _roots_in_unit_interval(R_n - R_a):
        w = frequency(float(x.mid()))
        value = complex(loop(np.exp(1j * w * Ts)))
        phase_margins.append((float(np.angle(-value)), w))
    if phase_margins:
        pm, w_c = min(phase_margins)
        delay_margin = min(max(p, 0.0) / w for p, w in phase_margins)
    else:
        pm, w_c, delay_margin = math.inf, math.nan, math.inf
    gain_margins = []
    for x in [*_roots_in_unit_interval(cross_imaginary(loop.num, loop.den)), flint.arb(1),
              flint.arb(-1)]:
        if _arb_value(R_a, x).overlaps(flint.arb(0)):
            continue
        w = frequency(float(x.mid()))
        value = complex(loop(np.exp(1j * w * Ts)))
        if value.real < 0 and abs(value) < 1:
            gain_margins.append((-20 * math.log10(abs(value)), w))
    gm, w_p = min(gain_margins) if gain_margins else (math.inf, math.nan)
    return LoopMargins(math.sqrt(max(disk_sq, 0.0)), frequency(disk_x), math.degrees(pm),
                           w_c, gm, w_p, delay_margin)


# ---------------------------------------------------------------- the joint port's fundamental


def fundamental_forms(plant: Plant, sampled: SampledDesign, omega
                      ) -> tuple[tuple[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]:
    """The sampled-data joint port's fundamental ``Y = (n0 + N g) / (d0 + D g)`` at each
    ``omega`` [rad/s], affine in the gains ``g = [K1, B1, K2, B2]``: ``((n0, N), (d0, D))``.

    Drive the joint with ``th_j = e^{jwt}``. In steady state the samples are
    ``th_m[k] = M z^k``, ``u[k] = U z^k`` (``z = e^{jw Ts}``); the motor
    ``(Jm s^2 + Bm s + Ks) th_m = Ks th_j + u_h`` (``u_h`` the held, delayed torque) gives
    ``M = Ks G(jw) + U G_d(z)`` with ``G = 1/(Jm s^2 + Bm s + Ks)`` and ``G_d`` the exact ZOH
    pulse transfer with the delay (the ``numerator`` loop's), and the controller
    ``U = c2 (1 - M) - c1 M`` with ``c1 = K1 + B1 E(z)``, ``c2 = K2 + B2 E(z)``, so
    ``U = (c2 - c Ks G) / (1 + c G_d)``, ``c = c1 + c2``. The fundamental of the held torque is
    ``U h`` with ``h = e^{-jw tau} (1 - e^{-jw Ts}) / (jw Ts)``, that of ``th_m`` is
    ``Ks G + U h G``, and the port torque's is ``-Jj w^2 + Ks (1 - th_m)``; ``Y`` is its
    inverse:

    ``Y = (1 + c G_d) / (a (1 + c G_d) - Ks h G (c2 - c Ks G))``, ``a = Ks - Jj w^2 - Ks^2 G``.

    The aliased components of the response (at ``w + k 2 pi / Ts``) are in ``G_d`` (they
    reach the samples) but not in ``Y``: the ψ condition speaks about the fundamental.
    """
    w = np.asarray(omega, dtype=float)
    Ts = sampled.sample_period_s
    s, z = 1j * w, np.exp(1j * w * Ts)
    pulse = pulse_transfer(plant, sampled, "numerator")
    den = [exact.to_float(c) for c in reversed(pulse.denominator().coeffs())]
    G_d = np.polyval(pulse.num_m, z) / np.polyval(den, z)
    estimator = velocity_estimator(sampled)
    E = np.polyval(estimator.b[::-1], 1 / z) / np.polyval(estimator.a[::-1], 1 / z)
    G = 1 / (plant.Jm * s**2 + plant.Bm * s + plant.Ks)
    hold = (1 - np.exp(-s * Ts)) / (s * Ts) * np.exp(-s * sampled.delay_samples * Ts)
    a = plant.Ks - plant.Jj * w**2 - plant.Ks**2 * G
    # d/dc of the denominator (c = (K1 + K2) + (B1 + B2) E), and d/dc2 (c2 = K2 + B2 E)
    per_c, per_c2 = a * G_d + plant.Ks**2 * hold * G**2, -plant.Ks * hold * G
    one = np.ones_like(z)
    N = np.stack([G_d, G_d * E, G_d, G_d * E], axis=-1)
    D = np.stack([per_c, per_c * E, per_c + per_c2, (per_c + per_c2) * E], axis=-1)
    return (one, N), (a * one, D)


def fundamental_joint_admittance(plant: Plant, gains: Gains, sampled: SampledDesign, omega
                                 ) -> np.ndarray:
    """Sampled-data joint-port admittance at the fundamental, ``Y(jw)`` [rad/Nm], closed
    form (:func:`fundamental_forms`)."""
    (n0, N), (d0, D) = fundamental_forms(plant, sampled, omega)
    g = np.array([gains.K1, gains.B1, gains.K2, gains.B2])
    return (n0 + N @ g) / (d0 + D @ g)


def psi_needed(phase_rad) -> np.ndarray:
    """ψ [rad] a phase ``angle(Y)`` in ``(-pi, pi]`` needs: 0 inside ``[-pi, 0]``, else
    ``pi - phase`` (docs/theory.md §6: the phase left ``[-pi - psi, 0]`` through ``-pi``)."""
    phase = np.asarray(phase_rad, dtype=float)
    return np.where((phase > 0) & (phase < math.pi), math.pi - phase, 0.0)


@dataclass(frozen=True)
class FundamentalPsi:
    """ψ the sampled-data fundamental needs: a resolved grid up to ``tail_from_rad_s``,
    beyond it at most ``tail_psi`` (proven, :func:`fundamental_tail_frequency`).
    ``tail_from_rad_s`` None: no tail could be proven; ``resolved`` False: the grid did
    not resolve the phase within its rounds (either makes the check inconclusive)."""

    psi_required: float
    worst_rad_s: float
    w_high_rad_s: float
    tail_from_rad_s: float | None
    tail_psi: float
    resolved: bool


def fundamental_tail_frequency(plant: Plant, gains: Gains, sampled: SampledDesign,
                               l2_disk: float, tail_psi: float) -> float | None:
    """A frequency beyond which the fundamental needs at most ``tail_psi`` (None: none).

    With ``1 + c G_d = 1 + L2(z)`` (the digital L2, its exact disk ``l2_disk = min|1 + L2|``
    on the unit circle) the fundamental is ``Y = 1 / (a (1 - eps))``,
    ``eps = Ks h G (c2 - c Ks G) / (a (1 + L2))`` (:func:`fundamental_forms`), so its phase
    is ``-pi`` within ``atan(|Im a| / Re(-a)) + asin|eps|``. For ``w`` beyond the root of
    ``Jm w^2 - Bm w - Ks``: ``|G| <= 1 / (Jm w^2 - Bm w - Ks)``, ``|h| <= min(1, 2/(w Ts))``,
    ``|E| <= (|b0| + |b1|) / (|a0| - |a1|)`` on the circle, ``|Im a| <= Ks^2 |G|``,
    ``Re(-a) >= Jj w^2 - Ks - Ks^2 |G|``; every bound decreases with ``w``, so the first
    doubling where the sum is below ``tail_psi`` holds for every higher frequency.
    """
    estimator = velocity_estimator(sampled)
    a = np.abs(estimator.a)
    spare = a[0] - (a[1] if a.size > 1 else 0.0)
    if not (spare > 0 and l2_disk > 0 and math.isfinite(l2_disk)):
        return None
    e_max = float(np.abs(estimator.b).sum()) / spare
    c_max = abs(gains.K1 + gains.K2) + abs(gains.B1 + gains.B2) * e_max
    c2_max = abs(gains.K2) + abs(gains.B2) * e_max
    Jm, Bm, Ks, Jj, Ts = plant.Jm, plant.Bm, plant.Ks, plant.Jj, sampled.sample_period_s
    w = (Bm + math.sqrt(Bm**2 + 4 * Jm * Ks)) / (2 * Jm)  # the root of Jm w^2 - Bm w - Ks
    for _ in range(80):
        w *= 2
        g = 1 / (Jm * w**2 - Bm * w - Ks)
        real = Jj * w**2 - Ks - Ks**2 * g
        if real <= 0:
            continue
        eps = Ks * min(1.0, 2 / (w * Ts)) * g * (c2_max + c_max * Ks * g) / (real * l2_disk)
        if eps < 1 and math.atan(Ks**2 * g / real) + math.asin(eps) <= tail_psi:
            return w
    return None


def fundamental_psi_required(plant: Plant, gains: Gains, sampled: SampledDesign,
                             l2_disk: float, tail_psi: float = 1e-3, points: int = 600
                             ) -> FundamentalPsi:
    """Largest :func:`psi_needed` of :func:`fundamental_joint_admittance`, found as the
    design model's is (:func:`synth.analysis.relaxed_phase.design_psi_required`): a log
    grid up to the proven tail (:func:`fundamental_tail_frequency`) refined until the phase
    moves at most 0.05 rad between neighbours, the five largest local maxima polished by a
    bounded scalar search; beyond the tail at most ``tail_psi``."""
    from .grids import polish_worst, refine_where_turning

    def need(w):
        return psi_needed(np.angle(fundamental_joint_admittance(plant, gains, sampled, w)))

    tail = fundamental_tail_frequency(plant, gains, sampled, l2_disk, tail_psi)
    w_low = 1e-3 * math.sqrt(plant.Ks / (plant.Jm + plant.Jj))
    nyquist = math.pi / sampled.sample_period_s
    w_high = tail if tail is not None else 10 * nyquist  # searched only, without a tail
    grid, resolved = refine_where_turning(
        lambda w: fundamental_joint_admittance(plant, gains, sampled, w),
        np.geomspace(w_low, max(w_high, 10 * w_low), points),
        what="the sampled-data fundamental's phase grid", rounds=12, phase_step_rad=0.05)
    values = need(grid)
    inner = np.r_[True, values[1:] >= values[:-1]] & np.r_[values[:-1] >= values[1:], True]
    value, worst = polish_worst(lambda w: float(need(w)), grid, values, k=5, largest=True,
                                candidates=np.nonzero(inner & (values > 0))[0])
    if tail is not None and value < tail_psi:  # the proven tail bound is the larger term
        worst, value = tail, tail_psi
    return FundamentalPsi(value, worst, float(grid[-1]), tail, tail_psi, resolved)


# ---------------------------------------------------------------- the digital verdict


@dataclass
class DigitalVerdict(CheckedVerdict):
    """The digital verifier's answer (see :func:`verify_digital`)."""

    sampled: SampledDesign
    checks: list[Check]
    data: dict
    seconds: float = 0.0

    def to_dict(self) -> dict:
        s = self.sampled
        return json_safe({
            "verified": self.verified, "status": self.status,
            "sampled_design": {"sample_rate_hz": s.sample_rate_hz,
                               "sample_period_s": s.sample_period_s,
                               "compute_delay_samples": s.compute_delay_samples,
                               "velocity": s.velocity, "delay_s": s.delay_s,
                               "filter_cutoff_rad_s": s.filter_cutoff_rad_s,
                               "equivalent_delay_s": s.equivalent_delay_s},
            **self.data,
            "checks": [c.to_dict() for c in self.checks],
            "verify_seconds": self.seconds,
        })


_status = status_of


def hold_magnitude_error(omega_rad_s: float, sample_period_s: float) -> float:
    """``1 - sinc(w Ts / 2)``: the ZOH's gain error left out by the equivalent delay."""
    half = omega_rad_s * sample_period_s / 2
    return 0.0 if half == 0 or not math.isfinite(half) else 1 - math.sin(half) / half


def verify_digital(plant: Plant, gains: Gains, sampled: SampledDesign,
                   requirements: Requirements | None = None) -> DigitalVerdict:
    """Verify a gain set as the firmware runs it (module docstring; docs/theory.md §12).

    Checks: the three characteristic polynomials in ``z`` Schur stable (exact
    Schur–Cohn), and the velocity estimator's own poles (a hidden mode of the
    two-estimator firmware; the Tustin differentiator's pole at ``z = -1`` fails it);
    ``min|1 + L|`` of the digital ``L1``, ``L2`` against the phase-margin
    disk (exact on the unit circle); the joint-port ψ of the sampled-data fundamental
    (:func:`fundamental_psi_required`: resolved grid + proven tail; required with the
    ``design`` certificate); informational: the design-model ψ at the equivalent delay
    (the equivalent-delay approximation) and its error against the fundamental, the continuous
    margins at the equivalent delay and their distance from the exact digital ones, the
    hold's gain error at the crossovers; the digital joint loop's disk margin
    (:func:`digital_joint_loop`, exact on the unit circle), required with
    ``--joint-margin``.

    Parameters
    ----------
    plant : Plant
        The SEA: ``Jm`` [kg m^2], ``Bm`` [Nm s/rad], ``Ks`` [Nm/rad], ``Jj`` [kg m^2].
    gains : Gains
        ``K1``, ``K2`` [Nm/rad], ``B1``, ``B2`` [Nm s/rad] of eq. (2).
    sampled : SampledDesign
        The firmware: sample rate [Hz], computation delay [samples, fractional allowed],
        velocity estimator, transport delay [s] and filter cutoff [rad/s]
        (:func:`sampled_design`).
    requirements : Requirements, optional
        ψ [rad], phase margin [deg], certificate, joint margin (dimensionless); default
        as :func:`synth.analysis.verify.verify`.

    Returns
    -------
    DigitalVerdict
        ``verified``, ``status`` and the digital checks, with the digital margins (disk
        dimensionless, PM [deg], crossovers [rad/s]) under ``data["margins"]``.

    Examples
    --------
    >>> import synth
    >>> from synth.analysis.digital import sampled_design
    >>> case = synth.Case.load(delay="0.1ms")
    >>> sampled = sampled_design(2000, 1.0, None, case.design)  # 2 kHz, one sample late
    >>> synth.verify_digital(case.plant, case.gains, sampled).status  # doctest: +SKIP
    """
    from ..core.model import margin_loops
    from .margins import loop_margins
    from .relaxed_phase import design_psi_required

    requirements = requirements or Requirements()
    start = time.perf_counter()
    checks: list[Check] = []
    data: dict = {}
    loops = discrete_loops(plant, gains, sampled)
    Ts = sampled.sample_period_s

    stability = {}
    for name, loop in loops.items():
        coefficients = list(reversed(loop.characteristic.coeffs()))
        result = exact.schur_cohn(coefficients)
        outside = result.outside_roots
        roots = np.roots([exact.to_float(c) for c in coefficients])
        radius = float(np.max(np.abs(roots))) if roots.size else 0.0
        s_roots = np.log(roots[np.abs(roots) > 0].astype(complex)) / Ts
        nonzero = s_roots[np.abs(s_roots) > 0]
        zeta = float(np.min(-nonzero.real / np.abs(nonzero))) if nonzero.size else math.nan
        stability[name] = {"degree": len(coefficients) - 1, "roots_outside": outside,
                           "schur": result.schur, "spectral_radius": radius,
                           "least_damping_ratio": zeta}
        checks.append(Check.of(
            digital_stability_key(name), _status(result.schur), True, "exact Schur–Cohn",
            f"{outside if outside is not None else 'some on or'} outside |z| = 1, max |z| "
            f"{radius:.6f}, min zeta {zeta:.3g}", "0"))
    # The firmware runs one estimator per encoder; only -B1 v_m + B2 v_s reaches the motor,
    # so the other combination is a hidden mode of the closed loop with the estimator's
    # poles (Tustin: z = -1, a velocity estimate ringing at fs/2 that never decays).
    estimator = velocity_estimator(sampled)
    poles = exact.schur_cohn(list(estimator.a) + [0.0] * (2 - len(estimator.a)))
    stability["velocity_estimator"] = {"schur": poles.schur, "a": list(estimator.a)}
    checks.append(Check.of(
        CheckKey.ESTIMATOR_POLES, _status(poles.schur), True,
        "exact Schur–Cohn",
        "pole " + ", ".join(f"{0.0 - c:.6g}" for c in estimator.a[1:] or (0.0,))
        + ("" if poles.schur else " on or outside |z| = 1: never decays"), "|z| < 1"))
    data["stability"] = stability

    alpha = required_disk_radius(math.radians(requirements.phase_margin_deg))
    margins, equivalent = {}, {}
    continuous = margin_loops(plant, gains, sampled.continuous_equivalent())
    for label, name in (("L1", "denominator"), ("L2", "numerator")):
        try:
            m = discrete_margins(loops[name])
        except ArithmeticError:  # root enclosures did not separate at 3392 bits
            checks.append(Check.of(margin_key(label, digital=True), INCONCLUSIVE, True,
                                   "exact on |z| = 1", "roots not separated", f">= {alpha:.4f}"))
            nan = math.nan
            m = LoopMargins(nan, nan, nan, nan, nan, nan, nan)
        c = loop_margins(continuous[label])
        margins[label] = {"disk": m.disk, "disk_at_rad_s": m.disk_at_rad_s,
                          "phase_deg": m.phase_deg, "gain_db": m.gain_db,
                          "crossover_rad_s": m.crossover_rad_s,
                          "phase_crossover_rad_s": m.phase_crossover_rad_s,
                          "delay_margin_s": m.delay_margin_s}
        equivalent[label] = {"disk": c.disk, "phase_deg": c.phase_deg,
                             "disk_error": c.disk - m.disk,
                             "hold_gain_error_at_crossover": hold_magnitude_error(
                                 m.crossover_rad_s, Ts)}
        if math.isnan(m.disk):
            continue
        stable = stability[name]["schur"]
        checks.append(Check.of(
            margin_key(label, digital=True),
            _status(m.disk >= alpha and stable), True, "exact on |z| = 1",
            f"{m.disk:.4f} at {m.disk_at_rad_s:.5g} rad/s"
            + ("" if stable else " (closed loop not stable: no margin)"),
            f">= {alpha:.4f} (PM {requirements.phase_margin_deg:g} deg)"))
    data["margins"] = margins
    data["equivalent_delay"] = {"delay_s": sampled.equivalent_delay_s, "loops": equivalent}

    required_joint = requirements.joint_margin
    key = CheckKey.DIGITAL_JOINT_MARGIN
    limit = f">= {required_joint:.4f}" if required_joint > 0 else "not required"
    try:
        joint_loop = discrete_margins(digital_joint_loop(loops,
                                                         joint_loop_scale(plant, sampled)))
    except ArithmeticError as err:  # K1 = 0, or roots not separated at 3392 bits
        data["joint_loop"] = {"disk": None, "reason": str(err)}
        checks.append(Check.of(key, INCONCLUSIVE, required_joint > 0, "exact on |z| = 1",
                               f"n/a ({err})", limit))
    else:
        stable = stability["joint"]["schur"] and stability["denominator"]["schur"]
        data["joint_loop"] = {"disk": joint_loop.disk, "disk_at_rad_s": joint_loop.disk_at_rad_s,
                              "definition": "1 + L3(z) = chi_joint(z) / (c z^2 chi_den(z)), "
                                            "L3(1) = 0"}
        checks.append(Check.of(
            key, _status(joint_loop.disk >= required_joint and stable), required_joint > 0,
            "exact on |z| = 1", f"{joint_loop.disk:.4f} at {joint_loop.disk_at_rad_s:.5g} rad/s"
            + ("" if stable else " (joint or motor loop not stable: no margin)"), limit))

    dphase = design_psi_required(plant, gains, sampled.continuous_equivalent())
    psi = requirements.psi_rad
    tolerance = 1e-9
    ok = (True if dphase.psi_required <= psi - tolerance else
          False if dphase.psi_required > psi + tolerance else None)
    fundamental = fundamental_psi_required(plant, gains, sampled, margins["L2"]["disk"])
    error = fundamental.psi_required - dphase.psi_required
    data["design_equivalent"] = {"psi_required": dphase.psi_required,
                                 "worst_rad_s": dphase.worst_rad_s,
                                 "approximation": "ZOH + computation as the delay "
                                                  "T + (d + 1/2) Ts",
                                 "fundamental_psi_required": fundamental.psi_required,
                                 "fundamental_worst_rad_s": fundamental.worst_rad_s,
                                 "fundamental_tail_from_rad_s": fundamental.tail_from_rad_s,
                                 "fundamental_method": "closed form of the sampled-data "
                                                       "fundamental: resolved grid + proven "
                                                       "tail",
                                 "approximation_error_rad": error}
    checks.append(Check.of(  # informational: the equivalent-delay approximation
        CheckKey.EQUIVALENT_PSI, _status(ok), False,
        "approximation: grid+tail",
        f"needs ψ >= {dphase.psi_required:.4g} rad at {dphase.worst_rad_s:.5g} rad/s "
        f"(T_eq {sampled.equivalent_delay_s * 1e3:.4g} ms); the sampled-data fundamental "
        f"needs {error:+.2g} rad more", f"ψ = {psi:.4g} rad"))
    need = fundamental.psi_required
    if fundamental.tail_from_rad_s is None or not fundamental.resolved:
        fundamental_ok, why = None, (" (no tail proven: digital L2 disk 0 or estimator pole on "
                                     "|z| = 1)" if fundamental.tail_from_rad_s is None
                                     else " (grid did not resolve the phase)")
    else:
        fundamental_ok, why = (True if need <= psi - tolerance else False
                               if need > psi + tolerance else None), ""
    checks.append(Check.of(  # required with the design certificate
        CheckKey.FUNDAMENTAL_PSI, _status(fundamental_ok),
        requirements.certificate == "design", "closed form: grid+tail",
        f"needs ψ >= {need:.4g} rad at {fundamental.worst_rad_s:.5g} rad/s (grid to "
        f"{fundamental.w_high_rad_s:.4g} rad/s, beyond <= {fundamental.tail_psi:g} rad)" + why,
        f"ψ = {psi:.4g} rad"))
    return DigitalVerdict(sampled, checks, data, time.perf_counter() - start)


def sampled_verdict(continuous, digital: DigitalVerdict, design: DesignModel):
    """One :class:`~synth.analysis.verify.Verdict` for a digital controller: the continuous verdict
    at the equivalent delay keeps its sampling-independent checks (nominal Routh, nominal
    ψ, Theorems 1 and 3) as required; its design-model checks become informational
    (suffix ``[continuous, T_eq]``), superseded by the exact digital ones, which are
    appended. ``margins``, ``stability`` and ``joint_loop`` are the digital loops' (the
    continuous ones at ``T_eq`` stay as ``continuous_equivalent_*``); ``design`` is the
    user's (transport delay ``T``), ``digital`` the full digital verdict."""
    from dataclasses import replace

    from .verify import Verdict

    checks = [replace(c, name=f"{c.name} [continuous, T_eq]", required=False)
              if c.key in SUPERSEDED else c for c in continuous.checks]
    data = {**continuous.data, "margins": digital.data["margins"],
            "stability": digital.data["stability"],
            "continuous_equivalent_margins": continuous.data["margins"],
            "continuous_equivalent_stability": continuous.data["stability"],
            "joint_loop": digital.data["joint_loop"],
            "continuous_equivalent_joint_loop": continuous.data["joint_loop"],
            "digital": digital.to_dict()}
    return Verdict(continuous.plant, continuous.gains, design, continuous.requirements,
                   [*checks, *digital.checks], data, continuous.seconds + digital.seconds)
