"""The measured ψ check (paper Fig. 5 c, d; docs/theory.md §13): output-driven records with
the gains under test running give the actuator-port integral admittance
``A = th_j / tau`` (``th_j = th_m + th_s``, ``tau`` from the load cell, else the spring
torque ``Ks th_s``); the joint port is inferred with the modelled joint inertia, as the
paper does, ``Y = A / (1 + Jj s² A)`` (eq. 3); the ψ the data need is
``max psi_needed(angle Y)`` over the bins with coherence ``>=`` :data:`COHERENCE_MIN`
(docs/theory.md §6), per repeat and for the coherence-weighted mean of the repeats. It is
labelled *measured*: a statement about these data over their band, not a certificate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..core.errors import InputError
from ..core.model import Gains, Plant
from ..core.records import Record
from .digital import psi_needed
from .identify import COHERENCE_MIN, _excitation_check, _segment_length, cross, segment_spectra


@dataclass
class MeasuredRepeat:
    source: str
    freqs_hz: np.ndarray
    actuator: np.ndarray
    joint: np.ndarray
    coherence: np.ndarray
    used: np.ndarray
    psi_rad: float
    worst_hz: float


@dataclass
class MeasuredPsi:
    repeats: list[MeasuredRepeat]
    psi_pooled_rad: float
    worst_hz: float
    band_hz: tuple[float, float]
    psi_spread_rad: float  # sample standard deviation of the per-repeat ψ (0 for one)
    model_psi_band_rad: float | None = None  # the model's ψ needed over the same bins
    warnings: list[str] | None = None

    def to_dict(self) -> dict:
        return {"label": "measured", "psi_needed_rad": self.psi_pooled_rad,
                "worst_frequency_hz": self.worst_hz, "band_hz": list(self.band_hz),
                "per_repeat_psi_rad": [r.psi_rad for r in self.repeats],
                "per_repeat_sources": [r.source for r in self.repeats],
                "psi_spread_rad": self.psi_spread_rad,
                "model_psi_over_band_rad": self.model_psi_band_rad,
                "warnings": self.warnings or []}


def actuator_port(record: Record, Ks: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(freqs_hz, A, coherence)`` of one output-driven record (Welch, indirect with r)."""
    if record.kind != "output-driven":
        raise InputError(f"{record.source}: --measured takes output-driven experiments, this "
                         f"one is {record.kind!r}")
    theta = record["th_m_rad"] + record["th_s_rad"]
    tau = record["tau_j_nm"] if record.has("tau_j_nm") else Ks * record["th_s_rad"]
    x_name = "r" if record.has("r") else "tau"
    _excitation_check(record, "r" if record.has("r") else "tau_j_nm",
                      record["r"] if record.has("r") else tau)
    signals = {"theta": theta, "tau": tau, **({"r": record["r"]} if record.has("r") else {})}
    f, spectra = segment_spectra(signals, record.sample_rate_hz, _segment_length(len(theta)))
    Sxx = cross(spectra, x_name, x_name).real
    Stt = cross(spectra, "tau", "tau").real
    Syy = cross(spectra, "theta", "theta").real
    Sxt = cross(spectra, x_name, "tau")
    Sxy = cross(spectra, x_name, "theta")
    with np.errstate(divide="ignore", invalid="ignore"):
        A = Sxy / Sxt
        gamma = np.abs(Sxy) ** 2 / (Sxx * Syy)
        if record.has("r"):
            gamma = gamma * np.abs(Sxt) ** 2 / (Sxx * Stt)
    return f, np.nan_to_num(A), np.nan_to_num(gamma)


def measured_psi(records: list[Record], plant: Plant, gains: Gains | None = None,
                 model_joint=None) -> MeasuredPsi:
    """The ψ the output-driven ``records`` need (module docstring). ``model_joint(omega)``
    gives the model's joint port for the comparison over the same band."""
    if not records:
        raise InputError("--measured: no records given")
    warnings = []
    repeats = []
    for record in records:
        if gains is not None:
            header = Gains(**record.gains)
            if header != gains:
                warnings.append(f"{record.source}: ran gains {header.as_dict()}, not the gains "
                                "under test")
        f, A, gamma = actuator_port(record, plant.Ks)
        s = 2j * np.pi * f
        Y = A / (1 + plant.Jj * s**2 * A)
        used = (gamma >= COHERENCE_MIN) & (f > 0)
        if used.sum() < 3:
            raise InputError(f"{record.source}: --measured: fewer than 3 bins with coherence >= "
                             f"{COHERENCE_MIN}: the output was not excited")
        need = psi_needed(np.angle(Y))
        need = np.where(used, need, 0.0)
        k = int(np.argmax(need))
        repeats.append(MeasuredRepeat(record.source, f, A, Y, gamma, used, float(need[k]),
                                      float(f[k])))
    grid = repeats[0].freqs_hz
    if any(len(r.freqs_hz) != len(grid) or not np.allclose(r.freqs_hz, grid) for r in repeats):
        raise InputError("--measured: the records differ in length or rate; give repeats of "
                         "one experiment")
    common = np.logical_and.reduce([r.used for r in repeats])
    weights = np.array([r.coherence / np.maximum(1 - r.coherence, 1e-6) for r in repeats])
    pooled = np.sum(weights * np.array([r.joint for r in repeats]), axis=0) / np.maximum(
        weights.sum(axis=0), 1e-300)
    need = np.where(common, psi_needed(np.angle(pooled)), 0.0)
    k = int(np.argmax(need))
    band = (float(grid[common].min()), float(grid[common].max())) if common.any() else (
        math.nan, math.nan)
    spread = float(np.std([r.psi_rad for r in repeats], ddof=1)) if len(repeats) > 1 else 0.0
    model_band = None
    if model_joint is not None and common.any():
        model = model_joint(2 * np.pi * grid[common])
        model_band = float(np.max(psi_needed(np.angle(model))))
    return MeasuredPsi(repeats, float(need[k]), float(grid[k]), band, spread, model_band,
                       warnings)


def format_measured(result: MeasuredPsi, model_psi: float | None, psi_allowed: float) -> str:
    """The terminal lines of ``synth verify --measured`` (within 100 columns)."""
    lo, hi = result.band_hz
    lines = [f"measured ψ (data, not a certificate): {len(result.repeats)} output-driven "
             f"records, coherent band {lo:.3g}-{hi:.3g} Hz",
             f"  ψ the data need: {result.psi_pooled_rad:.4f} rad at {result.worst_hz:.3g} Hz "
             f"(mean of repeats); per repeat {min(r.psi_rad for r in result.repeats):.4f}-"
             f"{max(r.psi_rad for r in result.repeats):.4f} rad, spread "
             f"{result.psi_spread_rad:.2g} rad"]
    if result.model_psi_band_rad is not None:
        lines.append(f"  model's ψ needed over the same band: {result.model_psi_band_rad:.4f} rad"
                     + (f"; over all frequencies (verdict): {model_psi:.4f} rad"
                        if model_psi is not None else ""))
    verdict = "within" if result.psi_pooled_rad <= psi_allowed else "BEYOND"
    lines.append(f"  measured ψ is {verdict} the allowance ψ = {psi_allowed:.4g} rad")
    for warning in result.warnings or []:
        lines.append(f"  warning: {warning}"[:200])
    return "\n".join(lines)
