"""Stability margins of the test loops L1, L2 with the exact delay (docs/theory.md §3, §8).

Reported the usual way: disk margin ``alpha = min_w |1 + L(jw)|`` (which guarantees
``PM >= 2 asin(alpha/2)`` and ``GM >= 1/(1 - alpha)``), phase margin at the worst gain
crossover [deg], gain margin at the worst phase crossover [dB], the crossover
frequency [rad/s] and the delay margin ``min_c PM(w_c) / w_c`` [s]. The joint loop
``L3`` (the modelled joint inertia closing through the actuator port) has a disk margin
of its own, a requirement only when one is asked for.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import flint
import numpy as np
from scipy.optimize import brentq

from ..core import budget, exact
from ..core.model import (
    DesignModel,
    Gains,
    Plant,
    QuasiPolynomial,
    characteristic_quasipolynomials,
    loop_response,
)
from .delay import tail_frequency
from .grids import polish_worst, refine_where_turning
from .relaxed_phase import W_SQUARED, joint_inertia_dominates_beyond, magnitude_bound

GAIN_TAIL_RATIO = 0.01  # beyond the grid |L| < 0.01: no crossover, |1 + L| > 0.99, GM > 40 dB


@dataclass(frozen=True)
class LoopMargins:
    """Margins of one test loop. Infinite values mean "no such crossover"."""

    disk: float
    disk_at_rad_s: float
    phase_deg: float
    crossover_rad_s: float
    gain_db: float
    phase_crossover_rad_s: float
    delay_margin_s: float


def required_disk_radius(phase_margin_rad: float) -> float:
    """Disk radius ``alpha = 2 sin(PM / 2)`` around -1 that guarantees the phase margin."""
    return 2 * math.sin(phase_margin_rad / 2)


def loop_grid(loop: QuasiPolynomial, points: int = 800) -> np.ndarray:
    """Frequencies [rad/s] covering every place the loop can reach -1, delay resolved."""
    w_high = max(tail_frequency(loop.P, loop.C, GAIN_TAIL_RATIO), 1.0)
    return _resolved_grid(lambda w: 1 + loop_response(loop, w), 1e-6 * w_high, w_high,
                          loop.delay_s, points)


def _resolved_grid(one_plus_loop, w_low: float, w_high: float, delay_s: float,
                   points: int = 800) -> np.ndarray:
    """Log-spaced points, linear steps of 0.1/T, then halving wherever ``1 + L`` turns or
    changes size by more than 0.1 between neighbours.

    At most :data:`~synth.core.budget.MAX_GRID_POINTS` points (``w_high T <= 1e5`` rad), else
    :class:`~synth.core.budget.BudgetExceeded`.
    """
    grid = np.geomspace(w_low, w_high, points)
    if delay_s > 0:
        budget.cap(w_high * delay_s / 0.1, budget.MAX_GRID_POINTS, "the margin grid")
        grid = np.union1d(grid, np.arange(0.0, w_high, 0.1 / delay_s)[1:])
        grid = grid[grid >= w_low]
    grid, _ = refine_where_turning(one_plus_loop, grid, what="the margin grid", rounds=10,
                                   phase_step_rad=0.1, log_magnitude_step=0.1)
    return grid


def _smallest(distance, grid: np.ndarray, distances: np.ndarray) -> tuple[float, float]:
    """``min distance`` over the grid, its five smallest points polished: (min, where)."""
    return polish_worst(distance, grid, distances, k=5, largest=False)


def loop_margins(loop: QuasiPolynomial) -> LoopMargins:
    """Margins of ``L = exp(-sT) C / P`` (see module docstring)."""
    grid = loop_grid(loop)
    L = loop_response(loop, grid)

    def distance(w: float) -> float:
        return float(abs(1 + loop_response(loop, w)))

    disk, disk_at = _smallest(distance, grid, np.abs(1 + L))

    def log_gain(w: float) -> float:
        return float(np.log(np.abs(loop_response(loop, w))))

    phase_margins = []
    with np.errstate(divide="ignore"):  # L = 0 (no feedback): log |L| = -inf, no crossover
        log_magnitude = np.log(np.abs(L))
    for index in np.nonzero(np.sign(log_magnitude[:-1]) != np.sign(log_magnitude[1:]))[0]:
        budget.check("the phase margin")
        w_c = brentq(log_gain, grid[index], grid[index + 1], xtol=1e-12 * grid[index + 1])
        pm = float(np.angle(-loop_response(loop, w_c)))  # pi + angle(L), wrapped
        phase_margins.append((pm, w_c))
    if phase_margins:
        pm, w_c = min(phase_margins)
        delay_margin = min(max(p, 0.0) / w for p, w in phase_margins)
    else:
        pm, w_c, delay_margin = math.inf, math.nan, math.inf

    def imaginary(w: float) -> float:
        return float(loop_response(loop, w).imag)

    gain_margins = []
    crossings = np.nonzero((np.sign(L.imag[:-1]) != np.sign(L.imag[1:]))
                           & ((L.real[:-1] < 0) | (L.real[1:] < 0))
                           & (np.minimum(np.abs(L[:-1]), np.abs(L[1:])) < 1.2))[0]
    # GM is set by the largest |L| < 1 at a phase crossover: polish the loudest few (with
    # delay there is one crossing per pi / T; |L| does not depend on T, and it changes
    # by under 10 % between grid points, so |L| >= 1.2 at both ends stays above 1)
    loudness = np.maximum(np.abs(L[crossings]), np.abs(L[crossings + 1]))
    crossings = crossings[np.argsort(-loudness)[:budget.MAX_CROSSINGS_POLISHED]]
    for index in crossings:
        budget.check("the gain margin")
        w_p = brentq(imaginary, grid[index], grid[index + 1], xtol=1e-12 * grid[index + 1])
        value = loop_response(loop, w_p)
        if value.real < 0 and abs(value) < 1:
            gain_margins.append((-20 * math.log10(abs(value)), w_p))
    gm, w_p = min(gain_margins) if gain_margins else (math.inf, math.nan)
    return LoopMargins(disk, disk_at, math.degrees(pm), w_c, gm, w_p, delay_margin)


JOINT_TAIL_BOUND = 0.99  # outside the joint loop's grid |1 + L3| >= 0.99 (proven)


@dataclass(frozen=True)
class JointLoopMargin:
    """Disk margin of the joint loop ``L3 = Jj s^2 N_d / (Ks D_d)``, ``1 + L3 = J_d / (Ks D_d)``.

    ``disk`` is the grid minimum over ``[w_low, w_high]``; outside, ``|1 + L3| >= 0.99``,
    so a ``disk`` below 0.99 is the minimum over all frequencies.
    """

    disk: float
    disk_at_rad_s: float
    w_low: float
    w_high: float


def joint_loop_margin(plant: Plant, gains: Gains, design: DesignModel) -> JointLoopMargin | None:
    """``min_w |1 + L3(jw)|``, with the exact delay; None when ``D_d(0) = 0`` (no low tail).

    ``L3`` is the loop the modelled joint inertia closes through the actuator-port
    admittance; avoiding the disk of radius R around -1 gives it the margins R gives
    L1 and L2 (gain ``1/(1 - R)``, phase ``2 asin(R/2)``), and keeps the joint mode damped.
    Low tail: ``|D_d| >= |D_d(0)| - wT|C(0)| - sum_{k>=1} (|p_k| + |c_k|) w^k`` and
    ``|N_d| <= sum (|p_k| + |c_k|) w^k``, so ``|L3| <= 0.01`` below the one positive root
    (Descartes) of ``0.01 Ks |D_d|_lower - Jj w^2 |N_d|_upper``. High tail: ``|L3| >= 2``
    beyond :func:`joint_inertia_dominates_beyond` with ratio 2.
    """
    quasi = characteristic_quasipolynomials(plant, gains, design)
    den, num, joint = quasi["denominator"], quasi["numerator"], quasi["joint"]
    c0, p0 = exact.to_rational([den.C[-1], den.P[-1]])
    if c0 + p0 == 0:
        return None
    rise = magnitude_bound(den.P) + magnitude_bound(den.C)  # |D_d(jw) - D_d(0)| <= rise - rise(0)
    T = exact.to_rational([design.delay_s])[0]
    lower_den = abs(c0 + p0) - (rise - rise[0]) - T * abs(c0) * flint.fmpq_poly([0, 1])
    upper_num = magnitude_bound(num.P) + magnitude_bound(num.C)
    Jj, Ks = exact.to_rational([plant.Jj, plant.Ks])
    difference = flint.fmpq(1, 100) * Ks * lower_den - Jj * W_SQUARED * upper_num
    w_low = float(exact.positive_real_roots(difference)[0].lower().mid()) * (1 - 1e-12)
    w_high = joint_inertia_dominates_beyond(quasi, plant, 2.0)

    def one_plus_loop(w):
        s = 1j * np.asarray(w, dtype=float)
        with np.errstate(divide="ignore", invalid="ignore"):
            return joint(s) / (plant.Ks * den(s))

    grid = _resolved_grid(one_plus_loop, w_low, w_high, design.delay_s)
    distances = np.abs(one_plus_loop(grid))
    disk, disk_at = _smallest(lambda w: float(np.abs(one_plus_loop(w))), grid, distances)
    return JointLoopMargin(disk, disk_at, w_low, w_high)
