"""Plain-text tables for the terminal: gains with units, the checks one row each."""

from __future__ import annotations

import math
import textwrap

from ..analysis.checks import display, display_of
from ..analysis.theory import efficiency
from ..core.model import stiffness, stiffness_ratio

WIDTH = 100  # columns of terminal output; None (``--wide``): tables keep their full rows
MIN_COLUMN = 8  # a wrapped column keeps at least this many characters


def set_wide(wide: bool) -> None:
    """``--wide``: tables print their full rows instead of wrapping to :data:`WIDTH`."""
    global WIDTH
    WIDTH = None if wide else 100


def fill(text: str, indent: str = "") -> str:
    """Prose wrapped to :data:`WIDTH` columns (unchanged with ``--wide``)."""
    if WIDTH is None:
        return indent + text
    return textwrap.fill(text, WIDTH, initial_indent=indent,
                         subsequent_indent=indent + "  ", break_on_hyphens=False)


def fit(text: str) -> str:
    """Text whose lines longer than :data:`WIDTH` are wrapped (tables are fitted already)."""
    if WIDTH is None:
        return text
    return "\n".join(fill(line) if len(line) > WIDTH else line for line in text.split("\n"))


def _longest_word(cells) -> int:
    return max((len(word) for cell in cells for word in cell.split()), default=0)


def _column_table(rows: list[list[str]], keep: tuple[int, ...] = ()) -> str:
    """Aligned columns under a rule; with :data:`WIDTH` set, the widest columns wrap at
    word boundaries (continuation lines under the cell) until a line fits: first the other
    columns, then the columns ``keep``, none narrower than its longest word (nor than
    :data:`MIN_COLUMN` if its text is longer); a word is split only when the longest words
    alone cannot fit the width."""
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    words = [min(widths[i], max(MIN_COLUMN, _longest_word(r[i] for r in rows)))
             for i in range(len(widths))]
    split = False
    if WIDTH is not None:
        def total():
            return sum(widths) + 2 * (len(widths) - 1)

        for floor, columns in ((words, [i for i in range(len(widths)) if i not in keep]),
                               (words, list(keep)),
                               ([min(w, MIN_COLUMN) for w in widths], range(len(widths)))):
            while total() > WIDTH:
                free = [i for i in columns if widths[i] > floor[i]]
                if not free:
                    break
                widths[max(free, key=lambda i: widths[i])] -= 1
            if total() <= WIDTH:
                break
            split = True  # the longest words alone are wider than WIDTH: they break
    lines = []
    for index, row in enumerate(rows):
        cells = [textwrap.wrap(cell, w, break_on_hyphens=False, break_long_words=split)
                 or [""] if len(cell) > w else [cell]
                 for cell, w in zip(row, widths, strict=True)]
        for k in range(max(len(c) for c in cells)):
            lines.append("  ".join((c[k] if k < len(c) else "").ljust(w)
                                   for c, w in zip(cells, widths, strict=True)).rstrip())
        if index == 0:
            lines.append("  ".join("-" * w for w in widths))
    return "\n".join(lines)


def digital_setup(s: dict) -> str:
    """The digital controller in one line: rate, hold, computation delay, estimator,
    transport delay (a verdict's ``sampled_design``)."""
    delay = f" + transport {s['delay_s'] * 1e3:g} ms" if s.get("delay_s") else ""
    return (f"digital  {s['sample_rate_hz']:g} Hz (Ts {s['sample_period_s'] * 1e3:g} ms), ZOH, "
            f"{s['compute_delay_samples']:g} sample(s) computation delay{delay}, velocity "
            f"estimator {s['velocity']}; equivalent delay T + (d + 1/2) Ts = "
            f"{s['equivalent_delay_s'] * 1e3:.4g} ms")


def format_setup(verdict, digital: dict | None = None) -> str:
    """Plant, gains, design model (and the digital controller), requirements and the
    stiffness, with units."""
    p, g, d, r = verdict.plant, verdict.gains, verdict.design, verdict.requirements
    delay = f"delay {d.delay_s * 1e3:g} ms" if d.delay_s else "no delay"
    wf = d.filter_cutoff_rad_s
    filt = (f"derivative filter {wf:.6g} rad/s ({wf / (2 * math.pi):.6g} Hz)"
            if wf else "no derivative filter")
    digital = digital or verdict.data.get("digital")
    gains = _column_table([
        ["gain", "value", "unit"],
        ["K1", f"{g.K1:.6g}", "Nm/rad"], ["B1", f"{g.B1:.6g}", "Nm s/rad"],
        ["K2", f"{g.K2:.6g}", "Nm/rad"], ["B2", f"{g.B2:.6g}", "Nm s/rad"],
    ])
    return "\n".join([
        f"plant    Jm {p.Jm:g} kg m^2, Bm {p.Bm:g} Nm s/rad, Ks {p.Ks:g} Nm/rad, "
        f"Jj {p.Jj:g} kg m^2",
        f"design   {delay}, {filt}",
        *([fill(digital_setup(digital["sampled_design"]))] if digital else []),
        fill(f"require  psi {r.psi_rad:g} rad (efficiency <= {efficiency(r.psi_rad):.3f}), "
             f"phase margin {r.phase_margin_deg:g} deg, certificate {r.certificate}"
             + (f", joint margin {r.joint_margin:g}" if r.joint_margin else "")),
        "",
        gains,
        "",
        f"stiffness {stiffness(p, g):.6g} Nm/rad = {stiffness_ratio(p, g):.4f} x Ks",
    ])


def verdict_line(verdict) -> str:
    """The headline: status, required checks passed, and the stiffness."""
    required = [c for c in verdict.checks if c.required]
    passed = sum(c.status == "pass" for c in required)
    return fill(f"{verdict.status.upper()}: {passed} of {len(required)} required checks pass "
                f"({len(verdict.checks)} checks, {verdict.seconds:.2f} s); stiffness "
                f"{stiffness(verdict.plant, verdict.gains):.5g} Nm/rad = "
                f"{stiffness_ratio(verdict.plant, verdict.gains):.4f} x Ks")


def format_checks(verdict) -> str:
    """One row per check, then the margins of L1 and L2."""
    rows = [["status", "req", "check", "measured", "limit", "method"]]
    for c in verdict.checks:
        rows.append([c.status.upper() if c.required and c.status != "pass" else c.status,
                     "yes" if c.required else "-", c.name, c.measured, c.limit, c.method])
    checks = _column_table(rows, keep=(0, 1, 2))
    margins = [["loop", "min|1+L|", "PM [deg]", "at [rad/s]", "GM [dB]", "at [rad/s]",
                "delay margin [ms]"]]
    for name, m in verdict.data["margins"].items():
        margins.append([name, f"{m['disk']:.4f}", _num(m["phase_deg"], ".1f"),
                        _num(m["crossover_rad_s"], ".5g"), _num(m["gain_db"], ".1f"),
                        _num(m["phase_crossover_rad_s"], ".5g"),
                        _num(m["delay_margin_s"] * 1e3, ".4g")])
    return checks + "\n\n" + _column_table(margins)


def _num(value: float, spec: str) -> str:
    if value is None or math.isnan(value):
        return "-"
    return "inf" if math.isinf(value) else format(value, spec)


def format_verdict(verdict, title: str, readiness=None, digital=None) -> str:
    """The verdict (and the digital one) and the readiness summary first, then the setup
    and the tables."""
    head = [title, verdict_line(verdict)]
    if digital is not None:
        required = [c for c in digital.checks if c.required]
        passed = sum(c.status == "pass" for c in required)
        head.append(f"digital {digital.sampled.sample_rate_hz:g} Hz: {digital.status.upper()}: "
                    f"{passed} of {len(required)} required digital checks pass")
    if readiness is not None:
        head.append(format_readiness(readiness))
    setup = format_setup(verdict, digital.to_dict() if digital is not None else None)
    return "\n".join(head) + f"\n\n{setup}\n\n{format_checks(verdict)}"


def format_readiness(readiness) -> str:
    """The hardware-readiness grade, its findings and, for ``fragile``, the remedies with
    their estimated price (synth.analysis.readiness)."""
    from ..analysis.readiness import delay_label, percent

    r = readiness
    weakest = r.weakest
    facts = []
    if weakest is not None:
        name, value, side, check = weakest
        if name == "delay" and r.digital is not None:  # margins at T_eq (digital)
            name = delay_label(r.margins["delay"].nominal)
        if value == 0:  # a required check does not pass (fails or is inconclusive) as it is
            facts.append("no parameter margin" + (f": {check} does not pass at the values"
                                                  if check else ""))
        else:
            facts.append(f"smallest margin {name} {percent(value if side == 'high' else -value)}"
                         + (f" ({check})" if check else ""))
    if r.joint_damping_ratio is not None:
        facts.append(f"joint zeta {r.joint_damping_ratio:.2g}")
    if r.contact_ratio is not None:
        facts.append("lossless contact stable at every stiffness searched"
                     if math.isinf(r.contact_ratio) else
                     f"lossless contact up to {r.contact_stiffness_nm_per_rad:.4g} Nm/rad "
                     f"({r.contact_ratio:.3g} x Ks)")
    if r.digital is not None:
        facts.append(f"digital {r.digital['sample_rate_hz']:g} Hz {r.digital['status']}")
    lines = [fill(f"readiness: {r.grade.upper()}: " + "; ".join(facts))]
    lines += [fill(f"- {reason}", "  ") for reason in r.reasons]
    for remedy in r.remedies:
        price = remedy.price_note
        if remedy.stiffness_ratio is not None and r.stiffness_ratio:
            change = remedy.stiffness_ratio / r.stiffness_ratio - 1
            price = (f"-> {remedy.stiffness_ratio:.4g} x Ks ({100 * change:+.3g} % stiffness), "
                     + remedy.price_note)
        lines.append(fill(f"to buy robustness: synth optimize ... {' '.join(remedy.flags)} "
                          f"({remedy.why}); {price}", "  "))
    if r.grade != "robust":
        lines.append(fill("grade thresholds: docs/readiness.md; a problem file "
                          "sets them in [readiness]; scope of the margins: " + r.margin_scope,
                          "  "))
    from ..analysis.readiness import NOT_CHECKED

    lines.append(fill(f"not checked: {', '.join(NOT_CHECKED)} (nonlinear); check in time with "
                      f"your drive's values: {r.nonlinear_command()}", "  "))
    return "\n".join(lines)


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
    return fill(note) + "\n" + _column_table(rows)


def format_robust(robust) -> str:
    """The robust verdict: certified stability per characteristic, searched worst cases,
    the robust stability margin, and which parameter corner breaks what."""
    from ..analysis.robust import describe_point

    sampled = getattr(robust, "sampled", None)  # a robust digital verdict
    if sampled is None:
        lines = [f"robust verification over the box: {robust.box.describe()}"]
        rows = [["characteristic", "stability over the box", "hull distance", "sub-boxes",
                 "frequencies", "tail [rad/s]", "note"]]
    else:
        lines = [f"robust digital verification ({sampled.sample_rate_hz:g} Hz, "
                 f"{sampled.compute_delay_samples:g} sample(s) computation delay, velocity "
                 f"{sampled.velocity})", f"over the box: {robust.box.describe()}"]
        rows = [["characteristic", "Schur stable over the box", "cells", "arcs", "note"]]
    for c in robust.stability:
        note = c.reason
        if c.counterexample:
            where = "RHP roots" if sampled is None else "roots |z| >= 1"
            count = "some" if c.counterexample_rhp_roots is None else c.counterexample_rhp_roots
            note = (f"{count} {where} at {describe_point(c.counterexample)}"
                    + ((" (confirmed by the plain verifier)" if sampled is None
                        else " (confirmed, plain digital)")
                       if robust.confirmed and robust.confirmed.get("confirms") else ""))
        if sampled is not None:
            rows.append([c.name, c.status, str(c.boxes), str(c.grid_points), note])
            continue
        distance = ("-" if c.hull_distance is None else
                    f"{c.hull_distance:.3g} at {c.hull_distance_at_rad_s:.5g} rad/s")
        rows.append([c.name, c.status, distance, str(c.boxes), str(c.grid_points),
                     _num(c.tail_from_rad_s, ".5g"), note])
    if robust.stability and sampled is not None:
        lines += ["stability: zero exclusion on |z| = 1 (Arb enclosures of the characteristic",
                  "  over parameter cells and arcs: interval ZOH exponentials, mean-value form;",
                  "  delay range split at whole samples; one exact Schur-stable member each)",
                  _column_table(rows)]
    elif robust.stability:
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
    hidden = getattr(robust, "hidden", None)
    if hidden:
        lines.append(f"velocity estimator hidden mode: largest pole modulus "
                     f"{hidden['largest_pole_modulus']:.6g} over the box "
                     f"({'inside' if hidden['schur'] else 'ON OR OUTSIDE'} |z| = 1, exact)")
    status = robust.status.upper()
    failures = robust.failures()
    lines.append(f"ROBUST {'DIGITAL ' if sampled is not None else ''}{status} "
                 f"({robust.seconds:.2f} s)"
                 + (": " + "; ".join(failures) if failures else ""))
    return "\n".join(line if "\n" in line else fill(line) for line in lines)


def format_robust_side_by_side(continuous, digital) -> str:
    """The continuous (design model) and the digital robust verdicts over one box, side by
    side: stability per characteristic, each searched worst case, the margin, the verdict."""
    def stability(verdict):
        if verdict is None:
            return "-"
        return verdict.stability_status if verdict.stability else "not examined"

    def margin(verdict):
        m = verdict.margin if verdict is not None else None
        if m is None:
            return "-"
        return f"k >= {m.lower:.3g}" + (f", unstable at {m.upper:.3g}" if m.upper else "")

    s = digital.sampled
    rows = [["over the box", "continuous design model", f"digital {s.sample_rate_hz:g} Hz"],
            ["stability", stability(continuous), stability(digital)]]
    pairs = (("L1 disk", "digital L1 disk", "L1 disk"), ("L2 disk", "digital L2 disk", "L2 disk"),
             ("joint loop disk", "digital joint loop disk", "joint loop disk"),
             ("design psi needed", "fundamental psi needed", "ψ needed (design / fundamental)"))
    for left, right, label in pairs:
        a = continuous.worst.get(left) if continuous else None
        b = digital.worst.get(right)
        if a is None and b is None:
            continue
        rows.append([f"{label}, searched",
                     "-" if a is None else f"{a.value:.4g} ({'pass' if a.passes else 'FAIL'})",
                     "-" if b is None else f"{b.value:.4g} ({'pass' if b.passes else 'FAIL'})"])
    rows.append(["robust stability margin", margin(continuous), margin(digital)])
    rows.append(["verdict", continuous.status.upper() if continuous else "-",
                 digital.status.upper()])
    both = (continuous is None or continuous.verified) and digital.verified
    return ("robust verdicts side by side (exit 0 only when both verify)\n"
            + _column_table(rows) + "\n"
            + ("both robust verdicts VERIFIED" if both else "NOT both robust verdicts verified"))


def format_digital(continuous, digital, checks: bool = True) -> str:
    """The digital verdict beside the continuous one (``continuous``: the verdict at the
    equivalent delay T_eq): setup, checks (``checks``: else they are in the verdict's table
    already), margins side by side."""
    setup = fill(digital_setup(digital.to_dict()["sampled_design"]))
    rows = [["status", "req", "check", "measured", "limit", "method"]]
    for c in digital.checks:
        rows.append([c.status.upper() if c.required and c.status != "pass" else c.status,
                     "yes" if c.required else "-", c.name, c.measured, c.limit, c.method])
    side = [["loop", "min|1+L| cont. T_eq", "min|1+L| digital", "PM cont. T_eq [deg]",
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
    summary = (f"digital {digital.status.upper()}: {passed} of {len(required)} required "
               f"digital checks pass ({digital.seconds:.2f} s); the continuous model at T_eq: "
               f"{continuous.status} (shown, not required: the exact digital checks supersede "
               "its design-model ones). ψ is required of the sampled-data fundamental "
               "(closed form: resolved grid + proven tail; --cross-check measures it in time); the "
               "equivalent-delay ψ (hold and computation as a pure delay T_eq) is an "
               "approximation, shown for comparison; the equivalent-delay disk error is "
               "(continuous at T_eq) - (exact digital).")
    return "\n\n".join([setup, *([_column_table(rows, keep=(0, 1, 2))] if checks else []),
                        _column_table(side), fill(summary)])
