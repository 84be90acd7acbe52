"""Fig. 5-style plots: measured frequency responses (dots, one colour per repeat) against the
identified model (lines), magnitude and phase, residuals below (paper Fig. 5;
docs/theory.md §13); and the measured ψ overlay of ``synth verify --measured``."""

from __future__ import annotations

import numpy as np

from ..analysis.identify import Identification, model_values, pulse_response


def fit_plot(result: Identification, path: str, force: bool = False) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .files import check_writable

    check_writable(path, force)
    params = np.array([result.estimates[k] for k in ("Jm", "Bm", "Ks", "Jj", "delay")])
    keys = sorted({(r.kind, r.pair) for r in result.responses})
    fig, axes = plt.subplots(3, len(keys), figsize=(4.2 * len(keys), 8), sharex="col",
                             squeeze=False, gridspec_kw={"height_ratios": [2, 1.4, 1]})
    models = model_values(params, result.responses)
    cmap = plt.get_cmap("viridis")
    for col, key in enumerate(keys):
        mag, phase, resid = axes[0, col], axes[1, col], axes[2, col]
        rows = [(r, m) for r, m in zip(result.responses, models, strict=True)
                if (r.kind, r.pair) == key]
        count = max(len(rows), 1)
        for i, (r, m) in enumerate(rows):
            keep = r.used
            f = r.freqs_hz[keep]
            color = cmap(i / count)
            mag.loglog(f, np.abs(r.values[keep]), ".", ms=2, color=color, alpha=0.6)
            phase.semilogx(f, np.degrees(np.angle(r.values[keep])), ".", ms=2, color=color,
                           alpha=0.6)
            resid.semilogx(f, np.abs(r.values[keep] - m[keep]) / np.abs(m[keep]), ".", ms=2,
                           color=color, alpha=0.6)
        r = rows[0][0]
        used = np.concatenate([row.freqs_hz[row.used] for row, _ in rows])
        f = np.geomspace(max(used.min() / 1.5, r.freqs_hz[1]), min(used.max() * 1.5,
                                                                    0.5 * r.sample_rate_hz), 400)
        if r.pair == "tau_j/th_s":
            line = np.full(len(f), params[2], complex)
        else:
            m_line, s_line = pulse_response(result.plant(), r.kind, float(params[4]),
                                            r.sample_rate_hz, f)
            line = m_line if r.pair == "th_m/tau_m" else s_line
        mag.loglog(f, np.abs(line), "r-", lw=1.2, label="identified model")
        phase.semilogx(f, np.degrees(np.angle(line)), "r-", lw=1.2)
        mag.set_title(f"{key[0]}: {key[1]}", fontsize=9)
        mag.legend(fontsize=7)
        mag.set_ylabel("magnitude (SI)")
        phase.set_ylabel("phase [deg]")
        resid.set_ylabel("|data - model| / |model|")
        resid.set_yscale("log")
        resid.set_xlabel("frequency [Hz]")
        for ax in (mag, phase, resid):
            ax.grid(True, which="both", alpha=0.3)
    fig.suptitle(f"synth identify: {result.records} records, dots per repeat, model at the "
                 "estimates", fontsize=10)
    fig.tight_layout()
    _save(fig, path, force)


def measured_plot(measured, model_freqs_hz, model_actuator, model_joint, spring_compliance,
                  psi: float, path: str, force: bool = False) -> None:
    """Bode plot of the model's actuator and joint ports with the ψ band and the spring's
    compliance, and the measured ports as dots (Fig. 5 c, d)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .files import check_writable

    check_writable(path, force)
    fig, (mag, phase) = plt.subplots(2, 1, figsize=(7, 7), sharex=True)
    f = model_freqs_hz
    mag.loglog(f, np.abs(model_actuator), "b-", label="actuator port (model)")
    mag.loglog(f, np.abs(model_joint), "g-", label="joint port (model)")
    mag.loglog(f, np.full_like(f, spring_compliance), "k:", label="spring compliance 1/Ks")
    phase.semilogx(f, np.degrees(np.angle(model_actuator)), "b-")
    phase.semilogx(f, np.degrees(np.angle(model_joint)), "g-")
    phase.axhspan(-180 - np.degrees(psi), 0, color="g", alpha=0.08,
                  label=f"ψ-relaxed band (ψ = {psi:.3g} rad)")
    for i, rep in enumerate(measured.repeats):
        keep = rep.used
        label = "measured" if i == 0 else None
        mag.loglog(rep.freqs_hz[keep], np.abs(rep.actuator[keep]), "b.", ms=2, alpha=0.4,
                   label=label and "actuator port (measured)")
        mag.loglog(rep.freqs_hz[keep], np.abs(rep.joint[keep]), "g.", ms=2, alpha=0.4,
                   label=label and "joint port (measured, inferred with Jj)")
        phase.semilogx(rep.freqs_hz[keep], np.degrees(np.angle(rep.actuator[keep])), "b.",
                       ms=2, alpha=0.4)
        phase.semilogx(rep.freqs_hz[keep], np.degrees(np.angle(rep.joint[keep])), "g.", ms=2,
                       alpha=0.4)
    mag.set_ylabel("integral admittance [rad/Nm]")
    phase.set_ylabel("phase [deg]")
    phase.set_xlabel("frequency [Hz]")
    mag.legend(fontsize=7)
    phase.legend(fontsize=7)
    for ax in (mag, phase):
        ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    _save(fig, path, force)


def _save(fig, path: str, force: bool) -> None:
    import io

    import matplotlib.pyplot as plt

    from .files import write_atomic

    buffer = io.BytesIO()
    fig.savefig(buffer, format=path.rsplit(".", 1)[-1].lower(), dpi=130)
    plt.close(fig)
    write_atomic(path, buffer.getvalue(), force)
