"""Plain-text tables for the terminal: gains with units, the checks one row each."""

from __future__ import annotations

import math

from ..analysis.checks import display, display_of
from ..analysis.theory import efficiency
from ..core.model import stiffness, stiffness_ratio


def _column_table(rows: list[list[str]]) -> str:
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    lines = ["  ".join(cell.ljust(w) for cell, w in zip(row, widths, strict=True)).rstrip()
             for row in rows]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


def format_setup(verdict) -> str:
    """Plant, gains, design model, requirements and the stiffness, with units."""
    p, g, d, r = verdict.plant, verdict.gains, verdict.design, verdict.requirements
    delay = f"delay {d.delay_s * 1e3:g} ms" if d.delay_s else "no delay"
    wf = d.filter_cutoff_rad_s
    filt = (f"derivative filter {wf:.6g} rad/s ({wf / (2 * math.pi):.6g} Hz)"
            if wf else "no derivative filter")
    gains = _column_table([
        ["gain", "value", "unit"],
        ["K1", f"{g.K1:.6g}", "Nm/rad"], ["B1", f"{g.B1:.6g}", "Nm s/rad"],
        ["K2", f"{g.K2:.6g}", "Nm/rad"], ["B2", f"{g.B2:.6g}", "Nm s/rad"],
    ])
    return "\n".join([
        f"plant    Jm {p.Jm:g} kg m^2, Bm {p.Bm:g} Nm s/rad, Ks {p.Ks:g} Nm/rad, "
        f"Jj {p.Jj:g} kg m^2",
        f"design   {delay}, {filt}",
        f"require  psi {r.psi_rad:g} rad (efficiency <= {efficiency(r.psi_rad):.3f}), "
        f"phase margin {r.phase_margin_deg:g} deg, certificate {r.certificate}",
        "",
        gains,
        "",
        f"stiffness {stiffness(p, g):.6g} Nm/rad = {stiffness_ratio(p, g):.4f} x Ks",
    ])


def format_checks(verdict) -> str:
    """One row per check, then the summary line."""
    rows = [["status", "req", "check", "measured", "limit", "method"]]
    for c in verdict.checks:
        rows.append([c.status.upper() if c.required and c.status != "pass" else c.status,
                     "yes" if c.required else "-", c.name, c.measured, c.limit, c.method])
    margins = [["loop", "min|1+L|", "PM [deg]", "at [rad/s]", "GM [dB]", "at [rad/s]",
                "delay margin [ms]"]]
    for name, m in verdict.data["margins"].items():
        margins.append([name, f"{m['disk']:.4f}", _num(m["phase_deg"], ".1f"),
                        _num(m["crossover_rad_s"], ".5g"), _num(m["gain_db"], ".1f"),
                        _num(m["phase_crossover_rad_s"], ".5g"),
                        _num(m["delay_margin_s"] * 1e3, ".4g")])
    required = [c for c in verdict.checks if c.required]
    passed = sum(c.status == "pass" for c in required)
    summary = (f"{verdict.status.upper()}: {passed} of {len(required)} required checks pass "
               f"({len(verdict.checks)} checks, {verdict.seconds:.2f} s)")
    return _column_table(rows) + "\n\n" + _column_table(margins) + "\n\n" + summary


def _num(value: float, spec: str) -> str:
    if value is None or math.isnan(value):
        return "-"
    return "inf" if math.isinf(value) else format(value, spec)


def format_verdict(verdict, title: str) -> str:
    return f"{title}\n\n{format_setup(verdict)}\n\n{format_checks(verdict)}"


def _relative(value: float, nominal: float) -> str:
    if not nominal or not math.isfinite(value):
        return ""
    return f" ({100 * (value / nominal - 1):+.3g} %)"


def _end_name(end) -> str:
    from ..analysis.checks import short

    if end.check is None:
        return "limit"
    name = short(end.check)
    return name + (f" at {end.at_rad_s:.5g}" if end.at_rad_s else "")


def format_parameter_margins(margins: dict) -> str:
    """One row per parameter: the interval on which every stability check holds (exact
    crossings), what limits each end and at which frequency; the interval on which every
    required check passes (searched fast), which check ends each side and where; and,
    when asked for, the same interval by bisection on the whole verifier."""
    bisected = any(m.bisected_all for m in margins.values())
    rows = [["parameter", "nominal", "stable from", "to", "limited by (low / high)",
             "crossing [rad/s]", "all checks pass from", "to", "ended by (low / high) [rad/s]",
             *(["bisection on the verifier"] if bisected else [])]]
    not_searched = set()
    for name, m in margins.items():
        if m.unknown:
            rows.append([name, f"{m.nominal:.5g}", "inconclusive", "", m.unknown[:60], "", "",
                         "", "", *([""] if bisected else [])])
            continue
        if m.fails_at_value:
            rows.append([name, f"{m.nominal:.5g}", "none: fails at the value", "",
                         m.limited_by[0], "", "", "", "", *([""] if bisected else [])])
            continue
        unit = m.unit
        shown = (lambda v: f"{v * 1e3:.5g} ms") if name == "delay" else (
            lambda v: f"{v:.5g}")
        low, high = m.stable
        low_by, high_by = (by or "limit" for by in m.limited_by)
        w_low, w_high = (_num(w, ".5g") if w is not None else "-" for w in m.crossing_rad_s)
        fast = ["-", "", ""]
        if m.all_checks is not None:
            a, b = m.all_checks.bounds
            not_searched |= {display(k) for k in m.all_checks.not_searched}
            if m.all_checks.unknown:
                fast = ["inconclusive", "", m.all_checks.unknown[:60]]
            elif m.all_checks.fails_at_value:
                fast = ["none: fails at the value", "", display_of(m.all_checks.fails_at_value[0])]
            else:
                fast = [f"{shown(a)}{_relative(a, m.nominal)}",
                        f"{shown(b)}{_relative(b, m.nominal)}",
                        f"{_end_name(m.all_checks.low)} / {_end_name(m.all_checks.high)}"]
        searched = []
        if bisected:
            searched = ["-"]
            if m.bisected_all:
                a, b = m.bisected_all
                searched = [f"{shown(a)}{_relative(a, m.nominal)} to "
                            f"{shown(b)}{_relative(b, m.nominal)}"]
        rows.append([name, f"{shown(m.nominal)} {'' if name == 'delay' else unit}".strip(),
                     f"{shown(low)}{_relative(low, m.nominal)}",
                     f"{shown(high)}{_relative(high, m.nominal)}",
                     f"{low_by} / {high_by}", f"{w_low} / {w_high}", *fast, *searched])
    note = ("parameter margins, one parameter at a time (others at their values): stability "
            "exact by D-decomposition (docs/theory.md §11); 'limit' = no crossing up to the "
            "physical or searched limit (x10). All checks: searched (frequency grid + local "
            "refinement), not proven; the Theorems and the environment bisected on their own "
            "check" + (", the last column by bisection on the whole verifier (relative "
                       "tolerance 1e-3)" if bisected else ""))
    if not_searched:
        note += "; not followed by the search: " + ", ".join(sorted(not_searched))
    return note + "\n" + _column_table(rows)


def format_robust(robust) -> str:
    """The robust verdict: certified stability per characteristic, searched worst cases,
    the robust stability margin, and which parameter corner breaks what."""
    from ..analysis.robust import describe_point

    lines = [f"robust verification over the box: {robust.box.describe()}"]
    rows = [["characteristic", "stability over the box", "hull distance", "sub-boxes",
             "frequencies", "tail [rad/s]", "note"]]
    for c in robust.stability:
        note = c.reason
        if c.counterexample:
            note = (f"{c.counterexample_rhp_roots} RHP roots at {describe_point(c.counterexample)}"
                    + (" (confirmed by the plain verifier)" if robust.confirmed
                       and robust.confirmed.get("confirms") else ""))
        distance = ("-" if c.hull_distance is None else
                    f"{c.hull_distance:.3g} at {c.hull_distance_at_rad_s:.5g} rad/s")
        rows.append([c.name, c.status, distance, str(c.boxes), str(c.grid_points),
                     _num(c.tail_from_rad_s, ".5g"), note])
    if robust.stability:
        lines += ["stability: zero exclusion (mapping theorem, box splitting, certified "
                  "frequency steps, proven tail); hull distance = min over w of dist(0, hull "
                  "of the whole box's vertex values) / largest vertex value", _column_table(rows)]
    elif not robust.nominal_verified:
        lines.append("stability over the box: not examined (the nominal point does not verify)")
    rows = [["requirement", "worst found", "limit", "passes", "at", "frequency [rad/s]"]]
    for w in robust.worst.values():
        rows.append([w.metric, f"{w.value:.4g}", f"{w.limit:.4g}", "yes" if w.passes else "NO",
                     describe_point(w.point), _num(w.at_rad_s, ".5g") if w.at_rad_s else "-"])
    if robust.worst:
        evaluations = max(w.evaluations for w in robust.worst.values())
        lines += [f"worst cases: searched, not proven (vertices, Sobol sample, Nelder-Mead; "
                  f"up to {evaluations} plants per requirement)", _column_table(rows)]
    m = robust.margin
    if m is not None:
        upper = (f"unstable at k = {m.upper:.4g}: {describe_point(m.destabilising)} "
                 f"({m.characteristic}, near {m.at_rad_s:.5g} rad/s)" if m.upper is not None
                 else "no counterexample found above it")
        lower = (f"certified stable for k <= {m.lower:.4g}, i.e. {100 * m.lower:.3g} % of the "
                 "modelled uncertainty" if m.lower > 0 else "not certified for any k tried")
        lines.append(f"robust stability margin (box scaled by k about the nominal point): "
                     f"{lower}; {upper}")
    status = robust.status.upper()
    failures = robust.failures()
    lines.append(f"ROBUST {status} ({robust.seconds:.2f} s)"
                 + (": " + "; ".join(failures) if failures else ""))
    return "\n".join(lines)


def format_digital(continuous, digital) -> str:
    """The digital verdict beside the continuous one: setup, checks, margins side by side."""
    s = digital.sampled
    delay = f" + transport {s.delay_s * 1e3:g} ms" if s.delay_s else ""
    setup = (f"digital  {s.sample_rate_hz:g} Hz (Ts {s.sample_period_s * 1e3:g} ms), ZOH, "
             f"{s.compute_delay_samples:g} sample(s) computation delay{delay}, velocity "
             f"{s.velocity}; equivalent delay T + (d + 1/2) Ts = "
             f"{s.equivalent_delay_s * 1e3:.4g} ms")
    rows = [["status", "req", "check", "measured", "limit", "method"]]
    for c in digital.checks:
        rows.append([c.status.upper() if c.required and c.status != "pass" else c.status,
                     "yes" if c.required else "-", c.name, c.measured, c.limit, c.method])
    side = [["loop", "min|1+L| cont.", "min|1+L| digital", "PM cont. [deg]",
             "PM digital [deg]", "GM digital [dB]", "crossover digital [rad/s]",
             "eq.-delay disk error"]]
    for name, m in digital.data["margins"].items():
        c = continuous.data["margins"][name]
        eq = digital.data["equivalent_delay"]["loops"][name]
        side.append([name, f"{c['disk']:.4f}", f"{m['disk']:.4f}", _num(c["phase_deg"], ".1f"),
                     _num(m["phase_deg"], ".1f"), _num(m["gain_db"], ".1f"),
                     _num(m["crossover_rad_s"], ".5g"), f"{eq['disk_error']:+.4f}"])
    required = [c for c in digital.checks if c.required]
    passed = sum(c.status == "pass" for c in required)
    summary = (f"continuous {continuous.status.upper()}, digital {digital.status.upper()}: "
               f"{passed} of {len(required)} required digital checks pass "
               f"({digital.seconds:.2f} s). ψ is required of the sampled-data fundamental "
               "(closed form: resolved grid + proven tail; --cross-check measures it in time); the "
               "equivalent-delay ψ (hold and computation as a pure delay T_eq) is an "
               "approximation, shown for comparison; the equivalent-delay disk error is "
               "(continuous at T_eq) - (exact digital).")
    return "\n\n".join([setup, _column_table(rows), _column_table(side), summary])
