"""Stability margins of the test loops L1, L2 with the exact delay (THEORY.md §3, §8).

Reported the usual way: disk margin ``alpha = min_w |1 + L(jw)|`` (which guarantees
``PM >= 2 asin(alpha/2)`` and ``GM >= 1/(1 - alpha)``), phase margin at the worst gain
crossover [deg], gain margin at the worst phase crossover [dB], the crossover
frequency [rad/s] and the delay margin ``min_c PM(w_c) / w_c`` [s].
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq, minimize_scalar

from .delay import tail_frequency
from .model import QuasiPolynomial, loop_response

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
    grid = np.geomspace(1e-6 * w_high, w_high, points)
    if loop.delay_s > 0:
        grid = np.union1d(grid, np.arange(0.0, w_high, 0.1 / loop.delay_s)[1:])
    for _ in range(10):
        values = 1 + loop_response(loop, grid)
        jumps = (np.abs(np.angle(values[1:] / values[:-1])) > 0.1) | (
            np.abs(np.diff(np.log(np.abs(values)))) > 0.1)
        if not jumps.any():
            break
        grid = np.union1d(grid, 0.5 * (grid[:-1] + grid[1:])[jumps])
    return grid


def loop_margins(loop: QuasiPolynomial) -> LoopMargins:
    """Margins of ``L = exp(-sT) C / P`` (see module docstring)."""
    grid = loop_grid(loop)
    L = loop_response(loop, grid)

    def distance(w: float) -> float:
        return float(abs(1 + loop_response(loop, w)))

    distances = np.abs(1 + L)
    disk, disk_at = float(distances.min()), float(grid[int(distances.argmin())])
    for index in np.argsort(distances)[:5]:
        lo, hi = grid[max(index - 1, 0)], grid[min(index + 1, len(grid) - 1)]
        found = minimize_scalar(distance, bounds=(lo, hi), method="bounded",
                                options={"xatol": 1e-10 * hi})
        if found.fun < disk:
            disk, disk_at = float(found.fun), float(found.x)

    def log_gain(w: float) -> float:
        return float(np.log(np.abs(loop_response(loop, w))))

    phase_margins = []
    log_magnitude = np.log(np.abs(L))
    for index in np.nonzero(np.sign(log_magnitude[:-1]) != np.sign(log_magnitude[1:]))[0]:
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
    for index in np.nonzero(np.sign(L.imag[:-1]) != np.sign(L.imag[1:]))[0]:
        if L.real[index] >= 0 and L.real[index + 1] >= 0:
            continue
        w_p = brentq(imaginary, grid[index], grid[index + 1], xtol=1e-12 * grid[index + 1])
        value = loop_response(loop, w_p)
        if value.real < 0 and abs(value) < 1:
            gain_margins.append((-20 * math.log10(abs(value)), w_p))
    gm, w_p = min(gain_margins) if gain_margins else (math.inf, math.nan)
    return LoopMargins(disk, disk_at, math.degrees(pm), w_c, gm, w_p, delay_margin)
