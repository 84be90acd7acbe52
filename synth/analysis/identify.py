"""Plant identification from bench records (paper Sec. VI-A, Fig. 5; docs/theory.md §13).

1. **Empirical frequency responses** per record by the local polynomial method
   (:func:`local_polynomial`, docs/theory.md §13): full-record DFTs; in non-overlapping
   windows of ``2R + 1`` bins the output is ``G X + T`` with ``G`` and the transient
   (leakage) term ``T`` local polynomials, solved by least squares; the residuals give
   each window's noise (co)variance, independent of its estimate. With an excitation
   column ``r`` the indirect estimate ``G = G_ry / G_ru`` (unbiased under feedback),
   else the direct one against ``u``. Pairs: ``th_m/tau_m`` and ``th_s/tau_m`` (clamped,
   free), ``tau_j/th_s = Ks`` (clamped and output-driven, when a load cell is logged: the
   paper's spring test). A window's coherence is the fraction of its estimate's power that
   is not noise; excited windows below :data:`COHERENCE_MIN` are dropped (and reported).
   Windows do not overlap: their estimates are independent. (Welch's averaged Hann
   segments, used before, carry a resolution and leakage error of the same order as the
   noise at 8-20 s records: it biased Bm by about one standard error.)
2. **Model**: eq. (1) with the delay of eq. (4), ``(Jm s² + Bm s) th_m = Ks th_s +
   e^{-sT} tau_m``, clamped (``th_j = 0``) or free (``tau_j = 0``, inertia ``Jj``). The
   logged command is held between samples: the model is the exact zero-order-hold pulse
   transfer function at the record's own sample period with the fractional delay ``T``
   (the modified z-transform of :mod:`synth.analysis.digital`), not a continuous model
   with the hold folded into ``T`` (which biases ``T`` by ``Ts/2``).
   The fit compares each window's estimate with the model *through the same estimator*
   (``P0 @ (G U) / G_u``, :func:`model_values`), so the polynomial's approximation of a
   resonance is modelled rather than left as a bias.
3. **Fit**: weighted complex least squares (``scipy.optimize.least_squares``) on
   ``(log Jm, log Bm, log Ks, log Jj, T)`` over every record at once (repeats pooled),
   from a start found by linear least squares on ``1/G`` (``Jm s² + Bm s + Ks``, with
   ``Ks Jj s²/(Jj s² + Ks)`` from the free ``th_s/th_m`` ratio) and the residual phase
   slope for ``T``.
4. **Confidence**: ``cov = s² (Jᵀ J)^{-1}`` (``s²`` from the weighted residuals), and with
   three or more repeats the spread of per-repeat fits (standard error of the mean,
   Student-t quantile); the larger is used per parameter. The box is
   ``estimate ± q SE`` at the requested confidence.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..core import budget
from ..core.errors import InputError
from ..core.model import Plant
from ..core.records import Record

PARAMETERS = ("Jm", "Bm", "Ks", "Jj", "delay")
UNITS = {"Jm": "kg m^2", "Bm": "Nm s/rad", "Ks": "Nm/rad", "Jj": "kg m^2", "delay": "s"}
COHERENCE_MIN = 0.8  # bins below are dropped
EXCITED_FRACTION = 1e-4  # input PSD below this fraction of its peak: not excited
MIN_SEGMENTS = 4
MAX_DELAY_SAMPLES = 20  # the delay's upper bound in the fit
VARIANCE_FLOOR = 1e-5  # (1 - γ²)/γ² never below: keeps weights finite where γ² -> 1
MIN_REPEATS_FOR_SPREAD = 3
UNDETERMINED_RELATIVE_SE = 0.2  # relative standard error above: "not determined"
STRUCTURE_LAG1 = 0.5  # lag-1 correlation of residuals along frequency above: structured
SEARCH_DECADES_SPAN = 1e3  # the fit keeps Jm, Bm, Ks, Jj within this factor of the start


@dataclass
class Response:
    """One empirical frequency response of one record."""

    source: str
    kind: str
    pair: str  # "th_m/tau_m", "th_s/tau_m" or "tau_j/th_s"
    freqs_hz: np.ndarray
    values: np.ndarray  # complex
    coherence: np.ndarray
    segments: int  # the noise estimate's complex degrees of freedom per window
    sample_rate_hz: float
    repeat: int
    used: np.ndarray = field(default=None)  # bins entering the fit
    dropped: list[tuple[float, float]] = field(default_factory=list)
    _sigma: np.ndarray | None = field(default=None, repr=False)
    rows: np.ndarray | None = field(default=None, repr=False)  # full-record bins per window
    operator: np.ndarray | None = field(default=None, repr=False)  # the estimate's operator
    bin_hz: float = 0.0  # the full-record DFT's resolution [Hz]

    @property
    def sigma(self) -> np.ndarray:
        """Standard deviation of each complex bin (real and imaginary parts each):
        :func:`frequency_responses` sets it from the local polynomial's residuals; a
        response built otherwise gets it from ``|G|`` and ``γ²`` smoothed over neighbouring
        bins with ``segments`` averages."""
        if self._sigma is None:
            g = np.clip(_smoothed(self.coherence), 1e-6, 1.0)
            relative = np.maximum((1 - g) / g, VARIANCE_FLOOR) / (2 * self.segments)
            magnitude = np.exp(_smoothed(np.log(np.maximum(np.abs(self.values), 1e-300))))
            self._sigma = np.sqrt(relative) * magnitude
        return self._sigma


SMOOTHING_BINS = 7  # the weights' running median


def _smoothed(values: np.ndarray) -> np.ndarray:
    from scipy.ndimage import median_filter

    return median_filter(values, size=SMOOTHING_BINS, mode="nearest")


def _segment_length(n: int) -> int:
    """``n / MIN_SEGMENTS`` rounded to the nearest power of two (longer segments leak less;
    at least ``MIN_SEGMENTS - 1`` half-overlapping segments remain)."""
    return 2 ** round(math.log2(max(n // MIN_SEGMENTS, 8)))


def _bands(freqs: np.ndarray, mask: np.ndarray) -> list[tuple[float, float]]:
    """Contiguous runs of ``mask`` as (low, high) frequency pairs."""
    runs, start = [], None
    for i, flag in enumerate(mask):
        if flag and start is None:
            start = i
        if (not flag or i == len(mask) - 1) and start is not None:
            end = i if flag else i - 1
            runs.append((float(freqs[start]), float(freqs[end])))
            start = None
    return runs


def _pairs(record: Record) -> list[tuple[str, str, str]]:
    """(pair name, input column, output column)."""
    pairs = []
    if record.kind in ("clamped", "free"):
        pairs += [("th_m/tau_m", "tau_m_nm", "th_m_rad"), ("th_s/tau_m", "tau_m_nm", "th_s_rad")]
    if record.kind in ("clamped", "output-driven") and record.has("tau_j_nm"):
        pairs.append(("tau_j/th_s", "th_s_rad", "tau_j_nm"))
    return pairs


def _excitation_check(record: Record, name: str, signal: np.ndarray) -> None:
    scale = float(np.max(np.abs(signal))) or 1.0
    if float(np.std(signal)) <= 1e-12 * scale or np.ptp(signal) == 0:
        raise InputError(f"{record.source}: not identifiable: the excitation {name!r} is "
                         "constant (no input to estimate a response from)")


def segment_spectra(signals: dict[str, np.ndarray], fs: float, nperseg: int
                    ) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Welch's segments, once per signal: Hann-windowed, linearly detrended, 50 % overlap;
    returns the frequencies [Hz] and each signal's DFT per segment (``segments x bins``).
    Cross-spectra are ``mean(conj(X) Y)`` over segments (common scale factors cancel in
    every ratio and coherence used here)."""
    step = nperseg // 2
    n = len(next(iter(signals.values())))
    starts = np.arange(0, n - nperseg + 1, step)
    index = starts[:, None] + np.arange(nperseg)[None, :]
    t = np.arange(nperseg) - (nperseg - 1) / 2
    window = np.hanning(nperseg + 1)[:-1] if nperseg > 1 else np.ones(1)
    out = {}
    for name, x in signals.items():
        seg = x[index]
        seg = seg - seg.mean(axis=1, keepdims=True)
        seg = seg - (seg @ t / (t @ t))[:, None] * t[None, :]
        out[name] = np.fft.rfft(seg * window, axis=1)
    return np.fft.rfftfreq(nperseg, 1 / fs), out


def cross(spectra: dict[str, np.ndarray], a: str, b: str) -> np.ndarray:
    """``S_ab`` averaged over the segments (unnormalised)."""
    return np.mean(np.conj(spectra[a]) * spectra[b], axis=0)


LPM_HALF_WIDTH = 4  # R: each local window is 2R + 1 full-record bins
LPM_DEGREE = 2  # degree of the local polynomials of G and of the transient
LPM_DOF = 2 * LPM_HALF_WIDTH + 1 - 2 * (LPM_DEGREE + 1)  # complex residual dof per window


def local_polynomial(x: np.ndarray, outputs: list[np.ndarray], fs: float):
    """The local polynomial method (docs/theory.md §13): full-record DFTs ``X, Y``; in
    non-overlapping windows of ``2R + 1`` bins, ``Y(k + r) = G(r) X(k + r) + T(r) + V`` with
    ``G`` and the transient/leakage term ``T`` polynomials of degree :data:`LPM_DEGREE` in
    ``r``, solved by least squares. Returns ``(freqs, rows, P0, estimates, covariance,
    power)``: the window centres [Hz], each window's bin indices, the estimator row ``P0``
    (``G(k) = P0 @ Y[rows]``, the operator the fit applies to the model), each output's
    ``G(k)``, the residual covariance between the outputs per window (per unit of
    ``sum |P0|^2``, i.e. the variance of ``G(k)`` is ``cov * sum |P0|^2``) and the mean
    input power per window."""
    n = len(x)
    X = np.fft.rfft(x - np.mean(x))
    R, width = LPM_HALF_WIDTH, 2 * LPM_HALF_WIDTH + 1
    bins = len(X)
    centres = np.arange(R + 1, bins - R, width)
    rows = centres[:, None] + np.arange(-R, R + 1)[None, :]
    Xw = X[rows]
    scale = np.sqrt(np.mean(np.abs(Xw) ** 2, axis=1))
    power = scale**2
    live = power >= EXCITED_FRACTION * power.max() if power.size else power > 0
    live &= power > 0
    centres, rows, Xw, scale, power = (a[live] for a in (centres, rows, Xw, scale, power))
    offsets = (np.arange(-R, R + 1) / R)[None, :, None] ** np.arange(LPM_DEGREE + 1)[None, None]
    K = np.concatenate([(Xw / scale[:, None])[..., None] * offsets,
                        np.broadcast_to(offsets, (len(centres), width, LPM_DEGREE + 1))], axis=2)
    P = np.linalg.pinv(K)
    P0 = P[:, 0, :] / scale[:, None]
    estimates, residuals = [], []
    for y in outputs:
        Yw = np.fft.rfft(y - np.mean(y))[rows]
        theta = np.einsum("mpw,mw->mp", P, Yw)
        estimates.append(theta[:, 0] / scale)
        residuals.append(Yw - np.einsum("mwp,mp->mw", K, theta))
    cov = np.empty((len(centres), len(outputs), len(outputs)), complex)
    for a in range(len(outputs)):
        for b in range(len(outputs)):
            cov[:, a, b] = np.sum(np.conj(residuals[a]) * residuals[b], axis=1) / LPM_DOF
    freqs = centres * fs / n
    return freqs, rows, P0, estimates, cov, power


def _median_of_chi2_mean() -> float:
    """Median of a chi-square with ``2 LPM_DOF`` degrees of freedom over its mean: a median
    of residual variances reads low by this factor."""
    from scipy.stats import chi2

    return float(chi2.median(2 * LPM_DOF) / (2 * LPM_DOF))


def frequency_responses(record: Record, repeat: int = 0) -> list[Response]:
    """The empirical frequency responses of one record (module docstring, step 1)."""
    fs = record.sample_rate_hz
    n = len(record["t_s"])
    reference = record["r"] if record.has("r") else None
    if reference is not None:
        _excitation_check(record, "r", reference)
    out = []
    nperseg = _segment_length(n)
    lowest = (LPM_HALF_WIDTH + 1) * fs / n
    pairs = _pairs(record)
    estimates: dict[str, tuple] = {}
    for pair, u_name, y_name in pairs:
        u, y = record[u_name], record[y_name]
        if reference is None:
            _excitation_check(record, u_name, u)
        if np.ptp(y) == 0:
            raise InputError(f"{record.source}: not identifiable: {y_name!r} is constant "
                             f"(no response to {u_name!r})")
        x_name = "r" if reference is not None else u_name
        if x_name not in estimates:  # one solve per input for every output it explains
            names = list(dict.fromkeys(c for _, a, b in pairs for c in (a, b)))
            estimates[x_name] = (names, local_polynomial(record[x_name],
                                                         [record[c] for c in names], fs))
        names, (f, rows, P0, values, covariance, power) = estimates[x_name]
        x = record[x_name]
        iu, iy = names.index(u_name), names.index(y_name)
        Gu, Gy = values[iu], values[iy]
        cov = covariance[:, [iu, iy]][:, :, [iu, iy]]
        with np.errstate(divide="ignore", invalid="ignore"):
            G = Gy / Gu
            # the ratio's variance to first order: d(Gy/Gu) = (dGy - G dGu) / Gu
            var = (cov[:, 1, 1].real + np.abs(G) ** 2 * cov[:, 0, 0].real
                   - 2 * np.real(np.conj(G) * cov[:, 0, 1])) * np.sum(
                       np.abs(P0) ** 2, axis=1) / np.abs(Gu) ** 2
            G = np.nan_to_num(G, nan=0.0, posinf=0.0, neginf=0.0)
            var = np.nan_to_num(np.maximum(var, 0.0), nan=np.inf, posinf=np.inf)
        excited = (power >= EXCITED_FRACTION * power.max()) & (f >= lowest)
        if not excited.any():
            raise InputError(f"{record.source}: record too short for its lowest frequency: "
                             f"the excitation lies below {lowest:.3g} Hz, the lowest "
                             f"frequency {n / fs:.3g} s resolves; record at least "
                             f"{(LPM_HALF_WIDTH + 1) / max(f[0], 1e-9):.3g} s")
        _too_short(record, x, fs, nperseg)
        floor = np.min(var[excited & (var > 0)], initial=np.inf)
        smooth = np.exp(_smoothed(np.log(np.where(var > 0, var, floor if np.isfinite(floor)
                                                  else 1e-300))))
        smooth = smooth / _median_of_chi2_mean()
        magnitude = np.exp(_smoothed(np.log(np.maximum(np.abs(G), 1e-300))))
        # coherence of one window: the fraction of the estimate's power that is not noise
        gamma = magnitude**2 / (magnitude**2 + smooth * (2 * LPM_HALF_WIDTH + 1))
        used = excited & (gamma >= COHERENCE_MIN) & (np.abs(G) > 0) & np.isfinite(smooth)
        # the operator of the estimate on the model: G_est = (P0 @ (G U)) / Gu
        U = np.fft.rfft(u - np.mean(u))
        with np.errstate(divide="ignore", invalid="ignore"):
            operator = np.nan_to_num(P0 * U[rows] / Gu[:, None])
        response = Response(record.source, record.kind, pair, f, G, gamma, LPM_DOF, fs,
                            repeat, used, _bands(f, excited & ~used))
        response._sigma = np.sqrt(smooth / 2)
        response.rows, response.operator, response.bin_hz = rows, operator, fs / n
        out.append(response)
    return out


def _too_short(record: Record, x: np.ndarray, fs: float, nperseg: int) -> None:
    """Most of the excitation's power below the lowest resolved frequency: refused."""
    spectrum = np.abs(np.fft.rfft(x - np.mean(x))) ** 2
    freqs = np.fft.rfftfreq(len(x), 1 / fs)
    lowest = 2 * fs / nperseg
    below = spectrum[freqs < lowest].sum()
    if below > 0.5 * spectrum.sum():
        peak = freqs[int(np.argmax(spectrum))]
        needed = MIN_SEGMENTS * 2 / max(peak, fs / len(x))
        raise InputError(f"{record.source}: record too short for its lowest frequency: "
                         f"{below / spectrum.sum():.0%} of the excitation lies below "
                         f"{lowest:.3g} Hz (its peak near {peak:.3g} Hz needs a record of at "
                         f"least {needed:.3g} s, this one is {len(x) / fs:.3g} s)")


# ---------------------------------------------------------------- the exact sampled model


MODAL_CONDITION_MAX = 1e6  # eigenvector condition number above: the direct solve


def pulse_response(plant: Plant, kind: str, delay_s: float, sample_rate_hz: float,
                   freqs_hz: np.ndarray, modal: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """``(th_m/tau_m, th_s/tau_m)`` of the exact ZOH pulse transfer function with the
    fractional delay at ``freqs_hz`` (docs/theory.md §13; ``clamped`` or ``free``):
    in the modal form of the transition matrix (one eigendecomposition, then a sum over
    the modes per frequency), or with ``modal=False`` (and for nearly repeated modes) a
    linear solve per frequency."""
    from .digital import held_pair, plant_model

    loop = "numerator" if kind == "clamped" else "joint"
    A, B, C_m, C_s, _ = plant_model(plant, loop)
    Ts = 1.0 / sample_rate_hz
    whole = math.floor(delay_s / Ts + 1e-12)
    delta = delay_s - whole * Ts
    Phi, _, new, old = held_pair(A, B, Ts, delta if delta > 1e-15 else 0.0)
    phase = 2 * np.pi * Ts * np.asarray(freqs_hz, dtype=float)
    z = np.exp(1j * phase)
    shift = np.exp(-1j * whole * phase)  # z^-whole
    if not modal:
        eye = np.eye(len(A))
        M = z[:, None, None] * eye - Phi[None]
        rhs = (new[None, :] + old[None, :] / z[:, None]) * shift[:, None]
        X = np.linalg.solve(M, rhs[..., None])[..., 0]
        return X @ C_m, X @ C_s
    # modal form Phi = V diag(lam) V^-1: C (zI - Phi)^-1 v = sum_i (C V)_i (V^-1 v)_i / (z - lam_i)
    lam, V = np.linalg.eig(Phi)
    if np.linalg.cond(V) > MODAL_CONDITION_MAX:  # (nearly) repeated modes: solve instead
        return pulse_response(plant, kind, delay_s, sample_rate_hz, freqs_hz, modal=False)
    a, b = np.linalg.solve(V, new), np.linalg.solve(V, old)
    poles = 1.0 / (z[:, None] - lam[None, :])
    X = poles * (a[None, :] + b[None, :] * np.conj(z)[:, None]) * shift[:, None]  # 1/z = z*
    return X @ (C_m @ V), X @ (C_s @ V)


def _plant(values) -> Plant:
    return Plant(*(float(v) for v in values[:4]))


def model_values(params: np.ndarray, group: list[Response], cache=None, layout=None
                 ) -> list[np.ndarray]:
    """Model of each response in ``group`` at ``params = [Jm, Bm, Ks, Jj, T]``, as its
    estimate sees it: the exact pulse response on the full-record bins of each window,
    through the window's estimator (``P0 @ (G U) / Gu``, :func:`local_polynomial`), so the
    local polynomial's approximation of ``G`` is modelled, not an error (docs/theory.md
    §13). Windows a response does not use read 0. ``layout``: :func:`model_layout` of the
    group (computed here if not given)."""
    plant = _plant(params)
    out = []
    memo = {} if cache is None else cache
    bins_of, where_of = model_layout(group) if layout is None else layout
    for index, response in enumerate(group):
        if response.pair == "tau_j/th_s":
            out.append(np.full(len(response.freqs_hz), params[2], complex))
            continue
        key = _grid_key(response)
        if key not in memo:
            bins = bins_of[key]
            m = s = np.zeros(0, complex)
            if bins.size:
                m, s = pulse_response(plant, response.kind, float(params[4]),
                                      response.sample_rate_hz, bins * response.bin_hz)
            memo[key] = (m, s)
        m, s = memo[key]
        g = m if response.pair == "th_m/tau_m" else s
        value = np.zeros(len(response.freqs_hz), complex)
        used = response.used
        if used.any():
            value[used] = np.sum(response.operator[used] * g[where_of[index]], axis=1)
        out.append(value)
    return out


def model_layout(group: list[Response]) -> tuple[dict, dict]:
    """The full-record bins the model is needed at, per grid, and each response's windows
    as indices into them (what :func:`model_values` evaluates; fixed during a fit)."""
    needed: dict[tuple, list[np.ndarray]] = {}
    for response in group:
        if response.pair != "tau_j/th_s":
            needed.setdefault(_grid_key(response), []).append(
                response.rows[response.used].ravel())
    bins_of = {key: np.unique(np.concatenate(parts)) for key, parts in needed.items()}
    where_of = {i: np.searchsorted(bins_of[_grid_key(r)], r.rows[r.used])
                for i, r in enumerate(group) if r.pair != "tau_j/th_s"}
    return bins_of, where_of


def _grid_key(response: Response) -> tuple:
    return (response.kind, response.sample_rate_hz, response.bin_hz)


# ---------------------------------------------------------------- start and fit


def _start(responses: list[Response]) -> np.ndarray:
    """Linear least squares on ``1/G`` (module docstring, step 3); no user input."""
    ratio = []
    for r in responses:
        if r.kind == "free" and r.pair == "th_s/tau_m":
            partner = next((p for p in responses if p.source == r.source
                            and p.pair == "th_m/tau_m"), None)
            if partner is None:
                continue
            mask = r.used & partner.used
            w2 = (2 * np.pi * r.freqs_hz[mask]) ** 2
            values = np.real(w2 * (partner.values[mask] / r.values[mask] + 1))  # Ks/Jj
            ratio.extend(values[np.isfinite(values) & (values > 0)])
    ks_over_jj = float(np.median(ratio)) if ratio else None
    rows, rhs, weights = [], [], []
    for r in responses:
        if r.pair != "th_m/tau_m":
            continue
        mask = r.used & (r.freqs_hz <= r.sample_rate_hz / 20)
        if mask.sum() < 3:
            mask = r.used
        s = 2j * np.pi * r.freqs_hz[mask]
        inverse = 1 / r.values[mask]
        if r.kind == "clamped":
            third = np.ones_like(s)
        else:
            if ks_over_jj is None:
                continue
            third = s**2 / (s**2 + ks_over_jj)
        rows.append(np.stack([s**2, s, third], axis=1))
        rhs.append(inverse)
        weights.append(np.abs(r.values[mask]) * np.sqrt(np.clip(r.coherence[mask], 0, 1)))
    ks_rows = [r for r in responses if r.pair == "tau_j/th_s"]
    if not rows:
        raise InputError("not identifiable: Jm and Bm need a 'clamped' or 'free' experiment "
                         "excited through the motor command (tau_m_nm)")
    X, y, w = np.concatenate(rows), np.concatenate(rhs), np.concatenate(weights)
    Xr = np.concatenate([X.real, X.imag]) * np.concatenate([w, w])[:, None]
    yr = np.concatenate([y.real, y.imag]) * np.concatenate([w, w])
    solution, *_ = np.linalg.lstsq(Xr, yr, rcond=None)
    Jm, Bm, Ks = (float(v) for v in solution)
    if ks_rows and not (Ks > 0):
        Ks = float(np.median(np.concatenate([np.real(r.values[r.used]) for r in ks_rows])))
    Jm, Bm, Ks = abs(Jm) or 1e-3, abs(Bm) or 1e-3, abs(Ks) or 1.0
    Jj = Ks / ks_over_jj if ks_over_jj else 0.1 * Jm
    # delay from the phase of the data against the delay-free sampled model
    num, den = 0.0, 0.0
    params = np.array([Jm, Bm, Ks, Jj, 0.0])
    for r, model in zip(responses, model_values(params, responses), strict=True):
        if r.pair == "tau_j/th_s":
            continue
        phase = np.angle(r.values[r.used] / model[r.used])
        w = 2 * np.pi * r.freqs_hz[r.used]
        num += float(np.sum(-phase * w))
        den += float(np.sum(w * w))
    fs = min(r.sample_rate_hz for r in responses)
    T = min(max(num / den if den else 0.0, 0.0), 0.5 * MAX_DELAY_SAMPLES / fs)
    return np.array([Jm, Bm, Ks, Jj, T])


def _residuals(theta: np.ndarray, group: list[Response], has_jj: bool, layout=None
               ) -> np.ndarray:
    params = _params(theta, has_jj)
    parts = []
    try:
        models = model_values(params, group, layout=layout)
    except (InputError, np.linalg.LinAlgError):  # outside the handled plant range
        return np.full(sum(2 * int(r.used.sum()) for r in group), 1e6)
    for response, model in zip(group, models, strict=True):
        mask = response.used
        e = (response.values[mask] - model[mask]) / response.sigma[mask]
        parts.extend([e.real, e.imag])
    return np.concatenate(parts)


def _params(theta: np.ndarray, has_jj: bool) -> np.ndarray:
    Jm, Bm, Ks = np.exp(theta[:3])
    Jj = math.exp(theta[3]) if has_jj else 1.0
    return np.array([Jm, Bm, Ks, Jj, theta[-1]])


@dataclass
class Fit:
    params: np.ndarray  # Jm, Bm, Ks, Jj, T
    theta: np.ndarray
    jacobian: np.ndarray
    residuals: np.ndarray
    at_bound: bool


def fit_group(group: list[Response], start: np.ndarray | None = None) -> Fit:
    """Least-squares fit of the exact sampled model to ``group`` (module docstring)."""
    from scipy.optimize import least_squares

    has_jj = any(r.kind == "free" for r in group)
    start = _start(group) if start is None else start
    fs = min(r.sample_rate_hz for r in group)
    upper = MAX_DELAY_SAMPLES / fs
    theta0 = [math.log(start[0]), math.log(max(start[1], 1e-9)), math.log(start[2])]
    if has_jj:
        theta0.append(math.log(start[3]))
    theta0.append(min(max(start[4], 0.0), upper * 0.999))
    span = math.log(SEARCH_DECADES_SPAN)  # each parameter within a factor of the start
    lower_b = [v - span for v in theta0[:-1]] + [0.0]
    upper_b = [v + span for v in theta0[:-1]] + [upper]
    theta0[-1] = min(max(theta0[-1], 1e-9 * upper), upper * 0.999)
    layout = model_layout(group)
    result = least_squares(_residuals, theta0, args=(group, has_jj, layout),
                           bounds=(lower_b, upper_b),
                           x_scale="jac", method="trf", xtol=1e-12, ftol=1e-12, gtol=1e-12,
                           max_nfev=400)
    T = float(result.x[-1])
    at_bound = T <= 1e-6 * upper or T >= upper * (1 - 1e-6)
    return Fit(_params(result.x, has_jj), result.x, result.jac, result.fun, at_bound)


# ---------------------------------------------------------------- the identification


@dataclass
class Identification:
    """Estimates, standard errors, correlations, the box, warnings, and the data."""

    estimates: dict[str, float]
    standard_errors: dict[str, float]
    jacobian_se: dict[str, float]
    repeat_se: dict[str, float | None]
    correlation: dict[str, dict[str, float]]
    box: dict[str, tuple[float, float]]
    confidence: float
    quantile: float
    repeats: int
    per_repeat: list[dict[str, float]]
    warnings: list[str]
    responses: list[Response]
    sample_rate_hz: float
    records: int
    reduced_chi2: float
    kinds: dict[str, int]

    def plant(self) -> Plant:
        e = self.estimates
        return Plant(e["Jm"], e["Bm"], e["Ks"], e["Jj"])

    def to_dict(self) -> dict:
        return {"estimates": self.estimates, "standard_errors": self.standard_errors,
                "jacobian_standard_errors": self.jacobian_se,
                "repeat_standard_errors": self.repeat_se, "correlation": self.correlation,
                "box": {k: list(v) for k, v in self.box.items()}, "confidence": self.confidence,
                "quantile": self.quantile, "repeats": self.repeats,
                "per_repeat": self.per_repeat, "warnings": self.warnings,
                "sample_rate_hz": self.sample_rate_hz, "records": self.records,
                "kinds": self.kinds, "reduced_chi2": self.reduced_chi2, "units": UNITS}


def _check_kinds(records: list[Record]) -> dict[str, int]:
    kinds = {k: sum(r.kind == k for r in records) for k in ("clamped", "free", "output-driven")}
    given = ", ".join(f"{k} ({n})" for k, n in kinds.items() if n) or "none"
    if not kinds["free"]:
        raise InputError(f"Jj is not determined by these experiments (given: {given}): add a "
                         "'free' experiment (joint inertia attached, output free, excited "
                         "through the motor command)")
    rates = {round(r.sample_rate_hz, 6) for r in records}
    if len(rates) > 1:
        listed = ", ".join(f"{r:g} Hz" for r in sorted(rates))
        raise InputError(f"records at different sample rates ({listed}): "
                         "the hold is modelled at one rate; resample or identify them separately")
    return kinds


def identify(records: list[Record], confidence: float = 0.95) -> Identification:
    """Identify Jm, Bm, Ks, Jj and the delay from bench records (module docstring)."""
    from scipy.stats import norm
    from scipy.stats import t as student

    if not 0.5 <= confidence < 1:
        raise InputError(f"--confidence {confidence!r}: must lie in [0.5, 1), e.g. 0.95")
    if not records:
        raise InputError("no records given")
    kinds = _check_kinds(records)
    index = {k: 0 for k in kinds}
    responses: list[Response] = []
    for record in records:
        budget.check("synth identify (frequency responses)")
        responses += frequency_responses(record, repeat=index[record.kind])
        index[record.kind] += 1
    warnings = []
    for r in responses:
        if r.used.sum() < 5:
            raise InputError(f"{r.source}: not identifiable: {r.pair} has {int(r.used.sum())} "
                             f"bins with coherence >= {COHERENCE_MIN} (the response is buried "
                             "in noise, or nothing was excited)")
    warnings += _dropped_warnings(responses)
    for record in records:
        if record.closed_loop and not record.has("r"):
            warnings.append(f"{_short(record.source)}: feedback ran without an 'r' column: the "
                            "direct estimate is biased where sensor noise feeds back")
    fit = fit_group(responses)
    params = fit.params
    m, p = len(fit.residuals), len(fit.theta)
    chi2 = float(fit.residuals @ fit.residuals) / max(m - p, 1)
    J = fit.jacobian
    try:
        cov_theta = np.linalg.inv(J.T @ J) * chi2
    except np.linalg.LinAlgError:
        cov_theta = np.full((p, p), np.inf)
    names = ["Jm", "Bm", "Ks", "Jj", "delay"]
    # theta: logs for Jm, Bm, Ks, Jj; T linear
    scale = np.array([params[0], params[1], params[2], params[3], 1.0])
    se_j = np.sqrt(np.abs(np.diag(cov_theta))) * scale
    with np.errstate(invalid="ignore", divide="ignore"):
        d = np.sqrt(np.abs(np.diag(cov_theta)))
        corr = cov_theta / np.outer(d, d)
    repeats = max(kinds.values())
    per_repeat = []
    se_r = [None] * 5
    dof = None
    if repeats >= MIN_REPEATS_FOR_SPREAD:
        for i in range(repeats):
            budget.check("synth identify (per-repeat fits)")
            group = _repeat_group(responses, i)
            try:
                per_repeat.append(dict(zip(names, (float(v) for v in fit_group(
                    group, params).params), strict=True)))
            except (InputError, ValueError, np.linalg.LinAlgError):
                continue
        if len(per_repeat) >= MIN_REPEATS_FOR_SPREAD:
            values = np.array([[e[n] for n in names] for e in per_repeat])
            se_r = list(np.std(values, axis=0, ddof=1) / math.sqrt(len(per_repeat)))
            dof = len(per_repeat) - 1
    se = []
    for k in range(5):
        se.append(max(se_j[k], se_r[k]) if se_r[k] is not None else se_j[k])
    q_normal = float(norm.ppf(0.5 + confidence / 2))
    q_t = float(student.ppf(0.5 + confidence / 2, dof)) if dof else q_normal
    estimates = dict(zip(names, (float(v) for v in params), strict=True))
    box = {}
    for k, name in enumerate(names):
        q = q_t if se_r[k] is not None and se_r[k] >= se_j[k] else q_normal
        low, high = params[k] - q * se[k], params[k] + q * se[k]
        floor = 0.0 if name == "delay" else params[k] * 1e-3
        box[name] = (max(float(low), floor), float(high))
    for k, name in enumerate(names):
        relative = se[k] / abs(params[k]) if params[k] else math.inf
        if name != "delay" and relative > UNDETERMINED_RELATIVE_SE:
            warnings.append(f"{name} is not determined by the data: relative standard error "
                            f"{relative:.0%} (near-singular Jacobian); excite where it acts")
    upper = MAX_DELAY_SAMPLES / records[0].sample_rate_hz
    if fit.at_bound or min(params[4], upper - params[4]) < 3 * se[4]:
        warnings.append(f"delay estimate {params[4] * 1e3:.4g} ms (± {se[4] * 1e3:.2g} ms) is "
                        f"at, or within 3 standard errors of, a bound of the search [0, "
                        f"{upper * 1e3:.4g} ms]: check the logged command's timing")
    warnings += _structure_warnings(responses, params)
    friction = coulomb_estimate(records, params)
    if friction is not None:
        Fc, t_stat, Bm_with = friction
        warnings.append(f"Coulomb friction: the time-domain torque balance finds Fc = "
                        f"{Fc:.3g} Nm (t = {t_stat:.0f}; Bm {Bm_with:.4g} Nm s/rad beside it): the "
                        f"linear model absorbs it into Bm ({params[1]:.4g} Nm s/rad) and the box "
                        "may not contain the true parameters (cf. Fig. 5 b: excite harder, or "
                        "compensate friction)")
    correlation = {a: {b: float(corr[i, j]) for j, b in enumerate(names)}
                   for i, a in enumerate(names)}
    return Identification(estimates, dict(zip(names, map(float, se), strict=True)),
                          dict(zip(names, map(float, se_j), strict=True)),
                          dict(zip(names, (None if v is None else float(v) for v in se_r),
                                   strict=True)),
                          correlation, box, confidence, q_normal, repeats, per_repeat, warnings,
                          responses, records[0].sample_rate_hz, len(records), chi2, kinds)


def _dropped_warnings(responses: list[Response]) -> list[str]:
    """One line per measured pair: the excited bands dropped for low coherence, merged over
    the repeats (with how many records dropped them)."""
    out = []
    for key in sorted({(r.kind, r.pair) for r in responses}):
        rows = [r for r in responses if (r.kind, r.pair) == key]
        bands = sorted(b for r in rows for b in r.dropped)
        if not bands:
            continue
        step = float(rows[0].freqs_hz[1])
        merged: list[list[float]] = []
        for low, high in bands:
            if merged and low <= merged[-1][1] + 1.5 * step:
                merged[-1][1] = max(merged[-1][1], high)
            else:
                merged.append([low, high])
        hit = sum(1 for r in rows if r.dropped)
        text = ", ".join(f"{lo:.4g} Hz" if hi - lo < step / 2 else f"{lo:.4g}-{hi:.4g} Hz"
                         for lo, hi in merged[:5])
        more = f" and {len(merged) - 5} more bands" if len(merged) > 5 else ""
        out.append(f"{key[0]} {key[1]}: low-coherence bins (< {COHERENCE_MIN}) dropped in "
                   f"{hit} of {len(rows)} records: {text}{more}")
    return out


def _count(responses, kind) -> int:
    return len({r.source for r in responses if r.kind == kind})


def _repeat_group(responses: list[Response], i: int) -> list[Response]:
    """Repeat ``i``: the ``i``-th record of each kind (cycling through shorter kinds)."""
    group = []
    for kind in ("clamped", "free", "output-driven"):
        count = _count(responses, kind)
        if count:
            group += [r for r in responses if r.kind == kind and r.repeat == i % count]
    return group


def _short(source: str) -> str:
    return source.rsplit("/", 1)[-1]


FRICTION_T_MIN = 8.0  # t-statistic of the sign(velocity) term above: friction reported
FRICTION_FRACTION_MIN = 0.01  # and Fc above this fraction of the command's rms


def coulomb_estimate(records: list[Record], params: np.ndarray
                     ) -> tuple[float, float, float] | None:
    """Coulomb friction in the motor's torque balance, ``Jm th_m'' - Ks th_s - tau(t - T -
    Ts/2) = -Bm th_m' - Fc sign(th_m') + c`` (eq. 1 in time; signals low-passed with one
    zero-phase filter, which keeps the linear relation), regressed over the clamped and free
    records: ``(Fc, t-statistic, Bm)`` when Fc is significant, else None."""
    from scipy.signal import butter, filtfilt

    Jm, _, Ks, _, T = params
    rows, rhs, scale = [], [], []
    for record in records:
        if record.kind not in ("clamped", "free"):
            continue
        fs = record.sample_rate_hz
        b, a = butter(4, min(0.1, 200.0 / (fs / 2)))
        th_m = filtfilt(b, a, record["th_m_rad"])
        th_s = filtfilt(b, a, record["th_s_rad"])
        tau = filtfilt(b, a, record["tau_m_nm"])
        t = np.arange(len(th_m)) / fs
        v = np.gradient(th_m) * fs
        acc = np.gradient(v) * fs
        delayed = np.interp(t - T - 0.5 / fs, t, tau, left=0.0)
        keep = slice(len(t) // 20, len(t) - len(t) // 20)
        y = Jm * acc - Ks * th_s - delayed
        rows.append(np.column_stack([v[keep], np.sign(v[keep]), np.ones_like(v[keep])]))
        rhs.append(y[keep])
        scale.append(float(np.std(record["tau_m_nm"])))
    if not rows:
        return None
    X, y = np.concatenate(rows), np.concatenate(rhs)
    coef, *_ = np.linalg.lstsq(X, y, rcond=None)
    resid = y - X @ coef
    dof = max(len(y) - 3, 1)
    cov = np.linalg.pinv(X.T @ X) * float(resid @ resid) / dof
    Fc, se = -float(coef[1]), math.sqrt(max(float(cov[1, 1]), 1e-300))
    # neighbouring samples of filtered signals are correlated: count one per filter length
    t_stat = Fc / se / math.sqrt(10.0)
    if t_stat > FRICTION_T_MIN and Fc > FRICTION_FRACTION_MIN * max(scale):
        return Fc, t_stat, -float(coef[0])
    return None


def _structure_warnings(responses: list[Response], params: np.ndarray) -> list[str]:
    """Residual structure the linear model does not explain (lag-1 correlation along
    frequency of the normalised residuals, pooled over the repeats of each pair)."""
    warnings = []
    by_pair: dict[tuple[str, str], list[float]] = {}
    chi: dict[tuple[str, str], list[float]] = {}
    for r, model in zip(responses, model_values(params, responses), strict=True):
        mask = r.used
        e = (r.values[mask] - model[mask]) / r.sigma[mask]
        key = (r.kind, r.pair)
        if len(e) > 10:
            x = np.concatenate([e.real, e.imag])
            a, b = e.real, e.imag
            lag = (np.sum(a[1:] * a[:-1]) + np.sum(b[1:] * b[:-1])) / max(np.sum(a * a)
                                                                          + np.sum(b * b), 1e-300)
            by_pair.setdefault(key, []).append(float(lag))
            chi.setdefault(key, []).append(float(np.mean(x * x)))
    for (kind, pair), lags in by_pair.items():
        lag = float(np.median(lags))
        c = float(np.median(chi[(kind, pair)]))
        if lag > STRUCTURE_LAG1 and c > 2.0:
            warnings.append(f"{kind} {pair}: residuals are structured (lag-1 correlation "
                            f"{lag:.2f} along frequency, mean squared normalised residual "
                            f"{c:.3g}): the linear model does not explain the data (Coulomb "
                            "friction or another nonlinearity, cf. Fig. 5 b); the box may not "
                            "contain the true parameters")
    return warnings
