"""What ``synth identify`` writes and prints: the problem file with its box, and a summary
(paper Sec. VI-A; docs/theory.md §13)."""

from __future__ import annotations

from ..analysis.identify import Identification
from ..core.uncertainty import JSON_KEYS

DESIGNS = ("digital", "continuous")


def problem_text(result: Identification, design: str = "digital", name: str = "identified"
                 ) -> str:
    """The problem file: ``[plant]`` at the estimates, ``[design]`` (``digital``: the
    identified transport delay and the records' sample rate, the hold modelled exactly;
    ``continuous``: the equivalent delay ``T + Ts/2`` of the hold, for designs on the
    continuous design model), ``[requirements]`` (defaults), ``[uncertainty]`` the box."""
    e, se, box = result.estimates, result.standard_errors, result.box
    fs = result.sample_rate_hz
    half = 0.5 / fs
    kinds = ", ".join(f"{k} ({n})" for k, n in result.kinds.items() if n)
    pct = f"{result.confidence:.0%}"
    top = sorted(((abs(result.correlation[a][b]), a, b) for i, a in enumerate(e)
                  for b in list(e)[i + 1:]), reverse=True)[:3]
    shift = half if design == "continuous" else 0.0
    lines = [
        f"# Identified by synth identify from {result.records} records: {kinds}; "
        f"{fs:g} Hz.",
        "# Model: eq. (1) with the delay of eq. (4), the logged command held between samples",
        "# (exact zero-order-hold pulse transfer function, docs/theory.md §13).",
        f'name = "{name}"',
        'description = "identified from bench experiments (synth identify)"',
        "",
        "[plant]                   # estimate, and its standard error",
        f"Jm_kg_m2 = {float(e['Jm'])!r}  # ± {se['Jm']:.3g}",
        f"Bm_nm_s_per_rad = {float(e['Bm'])!r}  # ± {se['Bm']:.3g}",
        f"Ks_nm_per_rad = {float(e['Ks'])!r}  # ± {se['Ks']:.3g}",
        f"Jj_kg_m2 = {float(e['Jj'])!r}  # ± {se['Jj']:.3g}",
        "",
        "[design]",
    ]
    if design == "digital":
        lines += [f"delay_s = {float(e['delay'])!r}  # transport delay, logged command -> torque "
                  f"(± {se['delay']:.3g} s)",
                  f"sample_rate_hz = {float(fs)!r}  # the records' rate: the hold is modelled here",
                  "compute_delay_samples = 0.0  # the logged command is the one applied: "
                  "delay_s holds it all"]
    else:
        lines += [f"delay_s = {float(e['delay'] + half)!r}  # equivalent delay: identified "
                  "transport "
                  f"delay {e['delay']:.6g} s + the hold's Ts/2 = {half:.6g} s"]
    lines += ["", "[requirements]             # defaults: set your own", "psi_rad = 0.3",
              "phase_margin_deg = 30.0", 'certificate = "design"', "",
              "[uncertainty]",
              f"# {pct} box: each parameter's interval is estimate ± q SE (q = "
              f"{result.quantile:.3g}, Student-t",
              "# where the repeats' spread set the SE); SE = the larger of the Jacobian's",
              f"# (residual-scaled) and the spread of {len(result.per_repeat)} per-repeat "
              "fits (standard error of the mean).",
              "# Marginal intervals: the box is their product, not the joint ellipsoid: each",
              f"# interval holds its parameter with {pct}; all five at once hold with less",
              f"# (about {result.confidence ** 5:.0%} if independent; ask --confidence "
              f"{1 - (1 - result.confidence) / 5:.3g} for a {pct} joint box by Bonferroni).",
              "# Largest correlations:",
              "# " + ", ".join(f"{a}-{b} {result.correlation[a][b]:+.2f}" for _, a, b in top)]
    for warning in result.warnings:
        if "may not contain" in warning or "not determined" in warning:
            lines.append(f"# WARNING: {warning}")
    for name_ in ("Jm", "Bm", "Ks", "Jj", "delay"):
        low, high = box[name_]
        if name_ == "delay":
            low, high = low + shift, high + shift
        lines.append(f"{JSON_KEYS[name_]} = [{float(low)!r}, {float(high)!r}]")
    return "\n".join(lines) + "\n"


def format_summary(result: Identification, title: str) -> str:
    """The terminal report (lines within 100 columns)."""
    from ..analysis.identify import UNITS

    kinds = ", ".join(f"{k} {n}" for k, n in result.kinds.items() if n)
    out = [title, f"{result.records} records ({kinds}),"
           f" {result.sample_rate_hz:g} Hz; reduced chi^2 {result.reduced_chi2:.3g}",
           f"{'parameter':10} {'estimate':>13} {'std error':>11} {'rel':>7}  "
           f"{result.confidence:.0%} interval"]
    for name, value in result.estimates.items():
        se = result.standard_errors[name]
        low, high = result.box[name]
        unit = UNITS[name]
        if name == "delay":
            value, se, low, high, unit = value * 1e3, se * 1e3, low * 1e3, high * 1e3, "ms"
        rel = se / abs(value) if value else float("inf")
        out.append(f"{name:10} {value:13.6g} {se:11.3g} {rel:7.2%}  [{low:.6g}, {high:.6g}] "
                   f"{unit}")
    for warning in result.warnings:
        out.append(_wrapped(f"warning: {warning}"))
    return "\n".join(out)


def _wrapped(text: str, width: int = 100) -> str:
    import textwrap

    return "\n".join(textwrap.wrap(text, width, subsequent_indent="  "))
