"""A test bench: synthetic identification experiments from the exact plant, written as
bench records (:mod:`synth.core.records`; paper Sec. VI-A, docs/theory.md §13).

Method. The plant of eq. (1) in each experiment's configuration —

* ``clamped``: output locked, ``th_s = -th_m``, load cell ``tau_j = Ks th_s``;
* ``free``: joint inertia ``Jj`` attached, output free (``tau_j = 0``, no load cell);
* ``output-driven``: the output driven by an imposed port torque ``w`` (the excitation,
  piecewise linear between samples), the port massless: ``th_s = w / Ks``, load cell
  ``tau_j = w``, the gains running —

is discretised exactly at the record's sample period ``Ts`` (matrix exponentials,
Van Loan blocks; the state-space models of :func:`synth.analysis.digital.plant_model`).
The logged command ``tau_m[k]`` is held (zero-order hold) and acts ``T`` later (a
fractional delay split into two held pieces, exact). Each sample the controller (eq. 2,
the firmware's :class:`~synth.analysis.digital.DigitalController`, backward-difference
velocities) sees the *measured* angles — Gaussian noise at the stated SNR on every sensor,
then encoder quantisation — and adds the excitation ``r``. Coulomb friction ``Fc`` on the
motor is evaluated at each sample and held (discrete Karnopp: stick when a torque within
``±Fc`` stops the motor over the step). Noise levels are set from a noiseless run of the
same experiment: std = rms(clean signal) · 10^(-SNR/20) per sensor.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ..analysis.digital import DigitalController, plant_model, velocity_estimator
from ..core import budget
from ..core.errors import InputError
from ..core.model import Gains, Plant
from ..core.records import KINDS, record_text

MAX_SAMPLES = 2_000_000


@dataclass(frozen=True)
class BenchSettings:
    """One experiment on the bench (SI units).

    sample_rate_hz : logging and controller rate [Hz]; duration_s : record length [s].
    delay_s : transport delay from the logged command to the torque acting [s].
    snr_db : signal-to-noise ratio of every sensor [dB] (None: no noise).
    motor_quantum_rad, spring_quantum_rad : encoder resolutions, output side [rad].
    coulomb_nm : Coulomb friction on the motor, output side [Nm].
    band_hz : excitation band [Hz] (random-phase multisine, flat amplitude).
    amplitude_nm : excitation rms [Nm] (default ``0.01 Ks``, ``0.002 Ks`` at the output).
    gains : feedback running during the test (None: open loop).
    seed : noise and excitation phases.
    """

    sample_rate_hz: float = 2000.0
    duration_s: float = 20.0
    delay_s: float = 1e-4
    snr_db: float | None = 40.0
    motor_quantum_rad: float = 2 * math.pi / 2**22
    spring_quantum_rad: float = 2 * math.pi / 2**22
    coulomb_nm: float = 0.0
    band_hz: tuple[float, float] = (0.5, 100.0)
    amplitude_nm: float | None = None
    gains: Gains | None = None
    seed: int = 0
    extra: dict = field(default_factory=dict)

    def __post_init__(self):
        fs, T = self.sample_rate_hz, self.duration_s
        if not (math.isfinite(fs) and 10 <= fs <= 1e6):
            raise InputError(f"bench sample rate {fs!r} Hz must lie in [10 Hz, 1 MHz]")
        if not (math.isfinite(T) and T > 0) or T * fs > MAX_SAMPLES:
            raise InputError(f"bench duration {T!r} s must be positive with at most "
                             f"{MAX_SAMPLES} samples at {fs:g} Hz")
        if not (math.isfinite(self.delay_s) and 0 <= self.delay_s <= 40 / fs):
            raise InputError(f"bench delay {self.delay_s!r} s must lie in [0, 40 samples]")
        low, high = self.band_hz
        if not (0 < low < high <= fs / 2):
            raise InputError(f"bench band {low:g}-{high:g} Hz must lie in (0, {fs / 2:g} Hz]")
        if self.coulomb_nm < 0 or not math.isfinite(self.coulomb_nm):
            raise InputError(f"Coulomb friction {self.coulomb_nm!r} Nm must be non-negative")


def _excitation(settings: BenchSettings, n: int, rms: float, rng) -> np.ndarray:
    """Random-phase multisine on the record's DFT bins in ``band_hz``, scaled to ``rms``."""
    freqs = np.fft.rfftfreq(n, 1 / settings.sample_rate_hz)
    spectrum = np.zeros(len(freqs), complex)
    inside = (freqs >= settings.band_hz[0]) & (freqs <= settings.band_hz[1])
    if not inside.any():
        raise InputError(f"bench band {settings.band_hz[0]:g}-{settings.band_hz[1]:g} Hz holds "
                         f"no frequency of a {settings.duration_s:g} s record (resolution "
                         f"{1 / settings.duration_s:g} Hz): lengthen it or widen the band")
    spectrum[inside] = np.exp(2j * np.pi * rng.random(inside.sum()))
    signal = np.fft.irfft(spectrum, n)
    return signal * rms / np.std(signal)


def _discrete(A, B, Ts: float, delta: float):
    """(Phi, Gamma_old, Gamma_new, Gamma_full) for a command switching ``delta`` into the
    period (:func:`synth.analysis.digital.held_pair`, the modified z-transform)."""
    from ..analysis.digital import held_pair

    Phi, full, new, old = held_pair(A, B, Ts, delta)
    return Phi, old, new, full


def _ramp_input(A, B, Ts: float):
    """``(W0, W1)``: ``x+ = Phi x + W0 w_k + W1 (w_{k+1} - w_k)`` for ``w`` linear over the
    step (first-order hold, one Van Loan block)."""
    from scipy.linalg import expm

    n = len(A)
    block = np.zeros((n + 2, n + 2))
    block[:n, :n], block[:n, n], block[n, n + 1] = A, B, 1.0
    E = expm(block * Ts)
    return E[:n, n], E[:n, n + 1] / Ts  # the slope input is (w_{k+1} - w_k) / Ts


def _run(plant: Plant, kind: str, settings: BenchSettings, r: np.ndarray, gains: Gains,
         noise: dict[str, float], rng) -> dict[str, np.ndarray]:
    fs = settings.sample_rate_hz
    Ts = 1 / fs
    loop = {"clamped": "numerator", "free": "joint", "output-driven": "denominator"}[kind]
    A, B, C_m, C_s, _ = plant_model(plant, loop)
    whole = math.floor(settings.delay_s * fs + 1e-9)
    delta = settings.delay_s - whole * Ts
    if delta < 1e-12 * Ts:
        delta = 0.0
    Phi, G_old, G_new, G_full = _discrete(A, B, Ts, delta)
    # spring torque acting on the motor from an imposed port torque (output-driven): the
    # 'denominator' model's exogenous input enters like the motor torque
    W0, W1 = _ramp_input(A, B, Ts) if kind == "output-driven" else (None, None)
    Ks = plant.Ks
    closed = any(v != 0 for v in gains.as_dict().values())
    measured = False
    if not closed and not settings.coulomb_nm and kind != "output-driven":
        th_m, th_s = _linear(Phi, G_old, G_new, C_m, C_s, r, whole)
        tau, true_s = r.copy(), th_s
    else:
        measured = bool(noise) or bool(settings.motor_quantum_rad)
        th_m, th_s, tau, true_s = _loop(plant, kind, settings, r, gains, noise, rng, closed, Phi,
                                G_old, G_new, G_full, W0, W1, C_m, C_s, whole, delta)
    out = {"th_m_rad": th_m, "th_s_rad": th_s, "tau_m_nm": tau, "measured": measured}
    if kind == "clamped":
        out["tau_j_nm"] = Ks * true_s
    elif kind == "output-driven":
        out["tau_j_nm"] = r.copy()
    return out


def _linear(Phi, G_old, G_new, C_m, C_s, r, whole):
    """Open loop, no friction: the exact recursion as two IIR filters (scipy lfilter)."""
    from scipy.signal import lfilter, ss2tf

    B = np.column_stack([G_new, G_old])
    out = []
    for C in (C_m, C_s):
        if not np.any(C):
            out.append(np.zeros(len(r)))
            continue
        num, den = ss2tf(Phi, B, C[None, :], np.zeros((1, 2)), input=0)
        num_old, _ = ss2tf(Phi, B, C[None, :], np.zeros((1, 2)), input=1)
        shifted = np.concatenate([np.zeros(whole), r])[:len(r)]
        later = np.concatenate([np.zeros(1), shifted])[:len(r)]
        out.append(lfilter(num[0], den, shifted) + lfilter(num_old[0], den, later))
    return out[0], out[1]


def _loop(plant, kind, settings, r, gains, noise, rng, closed, Phi, G_old, G_new, G_full, W0,
          W1, C_m, C_s, whole, delta):
    """Sample by sample (feedback on measured, quantised angles; friction), pure floats."""
    fs = settings.sample_rate_hz
    n = len(r)
    Phi_l = Phi.tolist()
    g_old, g_new, g_full = G_old.tolist(), G_new.tolist(), G_full.tolist()
    w0 = W0.tolist() if W0 is not None else None
    w1 = W1.tolist() if W1 is not None else None
    cm, cs = C_m.tolist(), C_s.tolist()
    size = len(Phi_l)
    x = [0.0] * size
    controller = DigitalController(gains, velocity_estimator(_firmware(fs))) if closed else None
    commands = [0.0] * (n + whole + 2)  # u[k] at index k + whole + 1 (earlier: zeros)
    th_m, th_s, tau, true_s = np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n)
    qm, qs = settings.motor_quantum_rad, settings.spring_quantum_rad
    sm, ss = noise.get("th_m_rad", 0.0), noise.get("th_s_rad", 0.0)
    noise_m = (rng.standard_normal(n) * sm).tolist() if sm else [0.0] * n
    noise_s = (rng.standard_normal(n) * ss).tolist() if ss else [0.0] * n
    Fc, Jm, Bm, Ks = settings.coulomb_nm, plant.Jm, plant.Bm, plant.Ks
    driven = kind == "output-driven"
    r_list = r.tolist()
    for k in range(n):
        if not k % 4096:  # the deadline inside a long record (pure-float loop)
            budget.check("synth bench (simulating a record)")
        m_true = sum(c * v for c, v in zip(cm, x, strict=False))
        s_true = r_list[k] / Ks if driven else sum(c * v for c, v in zip(cs, x, strict=False))
        m_meas = m_true + noise_m[k]
        s_meas = s_true + noise_s[k]
        if qm:
            m_meas = qm * round(m_meas / qm)
        if qs:
            s_meas = qs * round(s_meas / qs)
        th_m[k], th_s[k], true_s[k] = m_meas, s_meas, s_true
        u = controller.step(m_meas, s_meas) if closed else 0.0
        if not driven:
            u += r_list[k]
        tau[k] = u
        commands[k + whole + 1] = u
        old, new = commands[k], commands[k + 1]  # u[k-whole-1], u[k-whole]
        step = [sum(a * v for a, v in zip(row, x, strict=False)) + go * old + gn * new
                for row, go, gn in zip(Phi_l, g_old, g_new, strict=False)]
        if driven:
            following = r_list[k + 1] if k + 1 < n else r_list[k]
            slope = following - r_list[k]
            step = [v + a * r_list[k] + b * slope for v, a, b in zip(step, w0, w1, strict=False)]
        if Fc:
            velocity = x[1]
            active = new if delta == 0 else old
            spring = r_list[k] if driven else Ks * s_true
            stick = -(active + spring - Bm * velocity + Jm * velocity * fs)
            f = min(max(stick, -Fc), Fc)
            step = [v + g * f for v, g in zip(step, g_full, strict=False)]
        x = step
        if not abs(x[0]) < 1e6:
            raise InputError(f"bench {kind} experiment diverged at t = {k / fs:.4g} s: the "
                             "gains do not hold the plant")
    return th_m, th_s, tau, true_s


def _firmware(fs: float):
    from ..analysis.digital import SampledDesign

    return SampledDesign(fs, 0.0, "backward")


def experiment(plant: Plant, kind: str, settings: BenchSettings | None = None
               ) -> dict[str, np.ndarray]:
    """The columns of one synthetic record (``t_s``, ``tau_m_nm``, ``th_m_rad``,
    ``th_s_rad``, ``tau_j_nm`` where a load cell sits, ``r``), measured: noise and
    quantisation on the sensors (the logged command and ``r`` are exact)."""
    settings = settings or BenchSettings()
    if kind not in KINDS:
        raise InputError(f"bench experiment {kind!r} is not one of {', '.join(KINDS)}")
    rng = np.random.default_rng(settings.seed)
    n = round(settings.duration_s * settings.sample_rate_hz)
    gains = settings.gains
    if gains is None:
        gains = Gains(0.0, 0.0, 0.0, 0.0)
    rms = settings.amplitude_nm
    if rms is None:
        rms = (0.002 if kind == "output-driven" else 0.01) * plant.Ks
    r = _excitation(settings, n, rms, rng)
    noise: dict[str, float] = {}
    if settings.snr_db is not None:
        clean = _run(plant, kind, replace(settings, coulomb_nm=0.0), r, gains, {}, rng)
        scale = 10 ** (-settings.snr_db / 20)
        noise = {k: float(np.std(v)) * scale for k, v in clean.items() if k != "measured"}
    columns = _run(plant, kind, settings, r, gains, noise, rng)
    if not columns.pop("measured"):  # open loop: the sensors read the clean signals
        for name in ("th_m_rad", "th_s_rad"):
            columns[name] = columns[name] + rng.standard_normal(n) * noise.get(name, 0.0)
        columns["th_m_rad"] = _quantised(columns["th_m_rad"], settings.motor_quantum_rad)
        columns["th_s_rad"] = _quantised(columns["th_s_rad"], settings.spring_quantum_rad)
    if "tau_j_nm" in columns:
        columns["tau_j_nm"] = columns["tau_j_nm"] + rng.standard_normal(n) * noise.get(
            "tau_j_nm", 0.0)
    columns["t_s"] = np.arange(n) / settings.sample_rate_hz
    columns["r"] = r
    return columns


def _quantised(values: np.ndarray, quantum: float) -> np.ndarray:
    return quantum * np.round(values / quantum) if quantum else values


def write_experiments(plant: Plant, kind: str, directory: str | Path, repeats: int = 1,
                      settings: BenchSettings | None = None, force: bool = False,
                      written: list | None = None) -> list[Path]:
    """``repeats`` records of ``kind`` (seeds ``seed``, ``seed + 1``, ...) written as
    ``DIRECTORY/KIND-NN.csv``; returns their paths (each also appended to ``written`` as
    soon as it is on disk, so a caller can remove them if a later record fails)."""
    from .files import write_atomic

    settings = settings or BenchSettings()
    if repeats < 1:
        raise InputError(f"--repeats {repeats}: at least 1")
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    paths = []
    for index in range(repeats):
        budget.check("synth bench (records)")
        run = replace(settings, seed=settings.seed + 1000 * KINDS.index(kind) + index)
        columns = experiment(plant, kind, run)
        gains = run.gains or Gains(0.0, 0.0, 0.0, 0.0)
        path = directory / f"{kind}-{index + 1:02d}.csv"
        extra = {"description": f"synth bench: {_describe(plant, run)}"}
        if gains.as_dict() != {"K1": 0.0, "B1": 0.0, "K2": 0.0, "B2": 0.0}:
            extra.update({"velocity": "backward", "compute_delay_samples": "0"})
        write_atomic(str(path), record_text(columns, kind, gains.as_dict(), extra), force)
        paths.append(path)
        if written is not None:
            written.append(path)
    return paths


def _describe(plant: Plant, s: BenchSettings) -> str:
    snr = "no noise" if s.snr_db is None else f"SNR {s.snr_db:g} dB"
    return (f"Jm {plant.Jm:g} kg m^2, Bm {plant.Bm:g} Nm s/rad, Ks {plant.Ks:g} Nm/rad, "
            f"Jj {plant.Jj:g} kg m^2, T {s.delay_s * 1e3:g} ms, {snr}, Fc {s.coulomb_nm:g} Nm, "
            f"seed {s.seed}")
