"""Figures (matplotlib, headless): the sweep frontier, Fig. 3-style Bode plot, Nyquist.

matplotlib is imported only here. Each function returns the plotted data so that
tests can compare it with the verifier's numbers.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..core.model import (
    DesignModel,
    Gains,
    Plant,
    actuator_response,
    denominator,
    joint_response,
    loop_response,
    margin_loops,
    numerator,
    stiffness_ratio,
)
from .files import write_atomic


def _figure(rows: int = 1):
    import matplotlib

    matplotlib.use("Agg")
    matplotlib.rcParams["svg.hashsalt"] = "synth"  # reproducible SVG ids: same inputs, same bytes
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(rows, 1, figsize=(7, 3.2 * rows), sharex=rows > 1)
    return plt, figure, axes


FIGURE_SIZE_IN = (7.0, 6.4)  # the two- and three-panel figures and the Nyquist plot


def design_caption(source: str, gains: Gains | None, design: DesignModel | None = None,
                   psi: float | None = None, sample_rate_hz: float | None = None) -> str:
    """The design a figure shows, for its title: the file, the gains, the delay (or the
    sample rate) and ψ."""
    parts = [str(source)]
    if gains is not None:
        parts.append(", ".join(f"{n} = {v:.5g}" for n, v in gains.as_dict().items()))
    timing = []
    if design is not None:
        timing.append(f"delay {design.delay_s * 1e3:g} ms")
        if design.filter_cutoff_rad_s is not None:
            timing.append(f"filter {design.filter_cutoff_rad_s / (2 * math.pi):.4g} Hz")
    if sample_rate_hz is not None:
        timing.append(f"sampled at {sample_rate_hz:g} Hz")
    if psi is not None:
        timing.append(f"ψ = {psi:g} rad")
    lines = [": ".join(parts[:1] + parts[1:2])]
    if timing:
        lines.append(", ".join(timing))
    return "\n".join(lines)


def _title(figure, title: str | None) -> None:
    """The design's caption above the panels (the layout engine keeps it close)."""
    if title:
        figure.set_layout_engine("constrained")
        figure.suptitle(title, fontsize=9)


def layout(figure) -> dict:
    """What a test inspects of a drawn figure: its size [in], title, and per axes its title
    and the display boxes of the axes and its legend."""
    figure.canvas.draw()
    renderer = figure.canvas.get_renderer()
    title = figure._suptitle.get_text() if figure._suptitle is not None else ""
    axes = []
    for axis in figure.axes:
        legend = axis.get_legend()
        axes.append({"title": axis.get_title(), "box": axis.get_window_extent(renderer),
                     "legend": None if legend is None else legend.get_window_extent(renderer),
                     "ylabel": axis.get_ylabel()})
    legends = [legend.get_window_extent(renderer) for legend in figure.legends]
    return {"size_in": tuple(figure.get_size_inches()), "title": title, "axes": axes,
            "figure_legends": legends}


def _save(plt, figure, path: str, force: bool) -> dict:
    import io

    drawn = layout(figure)
    suffix = Path(path).suffix.lower().lstrip(".")
    buffer = io.BytesIO()
    metadata = {"png": {"Software": None}, "svg": {"Date": None},
                "pdf": {"Creator": None, "Producer": None, "CreationDate": None}}[suffix]
    figure.savefig(buffer, format=suffix, metadata=metadata, bbox_inches="tight")
    plt.close(figure)
    write_atomic(path, buffer.getvalue(), force)
    return drawn


def sweep_plot(parameter: str, points, problem, design, requirements, path: str,
               force: bool = False, swept: str | None = None, title: str | None = None,
               robust_digital: bool = False) -> dict:
    """Verified stiffness ratio against the swept value, passive limit and Table I marked
    (``parameter`` ``uncertainty``: the robust-verified optimum against the half-width of
    ``swept``'s range, in % of its nominal value; ``robust_digital``: each point the
    robust digital optimum of a box, verified by the continuous robust and the robust
    digital verdicts, issue 17 item 4). A point without a verified result has no
    stiffness: it is marked ``x`` on the axis at its value, never interpolated."""
    plt, figure, axes = _figure()
    scale, unit = {"psi": (1.0, "rad"), "delay": (1e3, "ms"),
                   "filter": (1 / (2 * math.pi), "Hz"), "joint_margin": (1.0, "-"),
                   "sample_rate": (1e-3, "kHz"), "uncertainty": (100.0, "% of nominal")}[parameter]
    x = np.array([p.value * scale for p in points])
    y = np.array([p.result["stiffness_ratio"] if p.result.get("success") else np.nan
                  for p in points])
    label = ("synth, robust digital optimum (verified over the box)"
             if robust_digital else "synth, robust-verified optimum" if swept
             else "synth, verified optimum")
    axes.plot(x, y, "o-", label=label)
    if np.isnan(y).any():  # the points that did not verify, shown as such
        axes.plot(x[np.isnan(y)], np.full(int(np.isnan(y).sum()), 0.03), "x",
                  color="tab:red", markersize=8, linestyle="none", clip_on=False,
                  transform=axes.get_xaxis_transform(), label="not verified (no result)")
    bound = np.array([p.result.get("bound_stiffness_ratio") or np.nan for p in points],
                     dtype=float)
    if np.isfinite(bound).any():  # synth sweep --bound: the band to the bound (searched, §14)
        axes.plot(x, bound, "v--", color="tab:green", label="upper bound (any gains)")
        worst = np.nanmax(1 - y / bound) if np.isfinite(y / bound).any() else np.nan
        axes.fill_between(x, y, bound, color="tab:green", alpha=0.2,
                          label=f"band: optimum to bound (searched; gap <= {100 * worst:.2g} %)")
    axes.axhline(1.0, color="k", linestyle="--", label="passive limit (k = Ks)")
    if problem.gains is not None and not swept and not robust_digital:  # not robust designs
        axes.axhline(stiffness_ratio(problem.plant, problem.gains), color="tab:red",
                     linestyle=":", label=f"{problem.name} gains (file's delay "
                     f"{problem.design.delay_s * 1e3:g} ms)")
    names = {"psi": "phase allowance ψ", "delay": "delay T", "filter": "filter cutoff",
             "joint_margin": "joint-loop margin min|1 + L3|", "sample_rate": "sample rate fs",
             "uncertainty": f"{swept} range half-width ±"}
    axes.set_xlabel(f"{names[parameter]} [{unit}]")
    axes.set_ylabel("stiffness k / Ks [-]")
    axes.grid(True, which="both", alpha=0.3)
    axes.legend(fontsize=8)
    _title(figure, title)
    drawn = _save(plt, figure, path, force)
    return {"x": x, "ratio": y, "layout": drawn,
            "labels": [line.get_label() for line in axes.get_lines()], "bound": bound}


def bode_data(plant: Plant, gains: Gains, design: DesignModel, omega=None) -> dict:
    """Design-model actuator- and joint-port integral admittance [rad/Nm] with the exact delay."""
    w = np.geomspace(1.0, 1e4, 2000) if omega is None else np.asarray(omega)
    A = actuator_response(plant, gains, design, w)
    Y = joint_response(plant, gains, design, w)
    return {"omega_rad_s": w, "actuator": A, "joint": Y,
            "actuator_phase_rad": np.unwrap(np.angle(A)), "joint_phase_rad": np.unwrap(np.angle(Y)),
            "poles": np.roots(denominator(plant, gains)),
            "zeros": np.roots(numerator(plant, gains))}


PLOT_POINTS = 20_000  # at most this many points of one curve are drawn (the grid is thinned)


def _thin(w: np.ndarray, L: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """At most :data:`PLOT_POINTS` of a curve, evenly by index (a drawing, not a check)."""
    if w.size <= PLOT_POINTS:
        return w, L
    keep = np.unique(np.linspace(0, w.size - 1, PLOT_POINTS).astype(int))
    return w[keep], L[keep]


FAMILY_STYLE = {"color": "0.55", "linewidth": 0.6, "alpha": 0.6}  # the box's plants, thin grey


def bode_plot(plant: Plant, gains: Gains, design: DesignModel, psi: float, path: str,
              force: bool = False, family: list[tuple[Plant, DesignModel]] = (),
              title: str | None = None) -> dict:
    """Fig. 3 style: magnitude of A_d and Y_d with the spring compliance 1/Ks and the nominal
    poles (x) and zeros (o) of A; the phase of each port in its own panel: the actuator
    port against the passive band [-pi, 0], the joint port with the ψ-relaxed band
    [-pi - psi, 0] shaded (ψ constrains the joint port only, Sec. III).

    ``family``: plants and design models of an uncertainty box (``synth plot --uncertain``,
    as Robust Control Toolbox's ``bode`` of a sampled uncertain model), drawn behind the
    nominal curves as thin grey joint-port ``Y_d`` lines; their data is under ``family``."""
    data = bode_data(plant, gains, design)
    plt, figure, (magnitude, phase, joint_phase) = _figure(3)
    figure.set_size_inches(*FIGURE_SIZE_IN)
    w = data["omega_rad_s"]
    data["family"] = [bode_data(member, gains, member_design, w)
                      for member, member_design in family]
    for index, member in enumerate(data["family"]):
        label = {"label": f"joint port Y_d, {len(family)} plants of the box"} if not index else {}
        magnitude.loglog(w, np.abs(member["joint"]), **FAMILY_STYLE, **label)
        joint_phase.semilogx(w, np.degrees(member["joint_phase_rad"]), **FAMILY_STYLE,
                             **label)
    magnitude.loglog(w, np.abs(data["actuator"]), label="actuator port A_d")
    magnitude.loglog(w, np.abs(data["joint"]), "--", label="joint port Y_d")
    magnitude.axhline(1 / plant.Ks, color="k", linestyle=":", label="spring 1/Ks")
    for roots, marker, name in ((data["poles"], "x", "nominal poles"),
                                (data["zeros"], "o", "nominal zeros")):
        at = np.abs(roots)
        magnitude.plot(at, np.abs(actuator_response(plant, gains, design, at)), marker,
                       color="k", fillstyle="none", linestyle="none", label=name)
    magnitude.set_ylabel("|integral admittance| [rad/Nm]")
    magnitude.legend(fontsize=8)
    magnitude.grid(True, which="both", alpha=0.3)
    phase.semilogx(w, np.degrees(data["actuator_phase_rad"]), label="actuator port A_d")
    for edge in (0.0, -180.0):
        phase.axhline(edge, color="k", linewidth=0.6, linestyle=":")
    phase.set_ylabel("A_d phase [deg]")
    phase.legend(fontsize=8, loc="lower left")
    phase.grid(True, which="both", alpha=0.3)
    joint_phase.semilogx(w, np.degrees(data["joint_phase_rad"]), "--", color="tab:orange",
                         label="joint port Y_d")
    joint_phase.axhspan(-180 - math.degrees(psi), 0, color="tab:green", alpha=0.12,
                        label=f"allowed [-180° - ψ, 0°], ψ = {psi:g} rad")
    joint_phase.set_ylabel("Y_d phase [deg]")
    joint_phase.set_xlabel("frequency ω [rad/s]")
    joint_phase.legend(fontsize=8, loc="lower left")
    joint_phase.grid(True, which="both", alpha=0.3)
    _title(figure, title)
    data["bands"] = {name: [p.get_label() for p in axis.patches]
                     for name, axis in (("magnitude", magnitude), ("actuator_phase", phase),
                                        ("joint_phase", joint_phase))}
    data["layout"] = _save(plt, figure, path, force)
    return data


def _loop_curve(loop):
    from ..analysis.margins import loop_grid

    w = loop_grid(loop)  # capped (synth/core/budget.py): BudgetExceeded beyond
    return w, loop_response(loop, w)


def nyquist_plot(plant: Plant, gains: Gains, design: DesignModel, alpha: float, path: str,
                 force: bool = False, family: list[tuple[Plant, DesignModel]] = (),
                 title: str | None = None) -> dict:
    """Both test loops L1, L2 (eq. 17, exact delay) with the margin disk |1 + L| < alpha;
    ``family`` (an uncertainty box's plants) adds their L1 and L2 as thin grey lines, data
    under ``family``."""
    plt, figure, axes = _figure()
    figure.set_size_inches(*FIGURE_SIZE_IN)  # the Bode plot's size
    data = {"family": []}
    for index, (member, member_design) in enumerate(family):
        loops = {}
        for name, loop in margin_loops(member, gains, member_design).items():
            w, L = _thin(*_loop_curve(loop))
            loops[name] = {"omega_rad_s": w, "L": L}
            visible = np.abs(L) < 5
            label = ({"label": f"L1, L2 at {len(family)} plants of the box"}
                     if not index and name == "L1" else {})
            axes.plot(L.real[visible], L.imag[visible], **FAMILY_STYLE, **label)
        data["family"].append(loops)
    for name, loop in margin_loops(plant, gains, design).items():
        w, L = _thin(*_loop_curve(loop))
        data[name] = {"omega_rad_s": w, "L": L}
        visible = np.abs(L) < 5
        axes.plot(L.real[visible], L.imag[visible], label=name)
        axes.plot(L.real[visible], -L.imag[visible], color=axes.lines[-1].get_color(),
                  alpha=0.3)
    circle = np.exp(1j * np.linspace(0, 2 * math.pi, 200))
    axes.fill(-1 + alpha * circle.real, alpha * circle.imag, color="tab:red", alpha=0.2,
              label=f"margin disk |1 + L| < {alpha:.3f}")
    axes.plot([-1], [0], "k+", markersize=12)
    axes.set_xlabel("Re L(jω) [-]")
    axes.set_ylabel("Im L(jω) [-]")
    axes.set_xlim(-3.0, 1.5)
    axes.set_ylim(-2.5, 2.5)
    axes.set_aspect("equal")
    axes.grid(True, alpha=0.3)
    # the legend below the axes, outside the data
    axes.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.12), ncol=3)
    _title(figure, title)
    data["layout"] = _save(plt, figure, path, force)
    return data


def pose_schedule_plot(schedule, path: str, force: bool = False,
                       title: str | None = None) -> dict:
    """Stiffness against the scheduling parameter (issue 19 item 4): the schedule's
    interpolated gains (a fine grid), the pointwise optimum at its samples, the single
    robust gain set, the cell edges (red shading: a cell not verified)."""
    plt, figure, axes = _figure()
    name, unit = schedule.parameter, schedule.unit
    x = np.geomspace(schedule.low, schedule.high, 400)
    table = schedule.table
    y = (np.array([schedule.stiffness_at(v) for v in x])
         if table is not None else np.full_like(x, np.nan))
    axes.plot(x, y, "-", color="tab:blue", label="schedule (interpolated gains)")
    samples = [s for s in schedule.samples if s.optimum_nm_per_rad is not None]
    axes.plot([s.value for s in samples], [s.optimum_nm_per_rad for s in samples], "o",
              color="tab:orange", label="pointwise optimum (sampled)")
    robust = schedule.robust.get("stiffness_nm_per_rad") if schedule.robust.get(
        "success") else None
    if robust is not None:
        axes.axhline(robust, color="tab:gray", linestyle="--",
                     label="single robust gain set over the range")
    failing = [c for c in schedule.cells if c.status != "verified"]
    for k, cell in enumerate(failing):
        axes.axvspan(cell.low, cell.high, color="tab:red", alpha=0.15,
                     label=f"cell {cell.status}" if k == 0 else None)
    edges = sorted({c.low for c in schedule.cells} | {c.high for c in schedule.cells})
    for edge in edges:
        axes.axvline(edge, color="k", linewidth=0.6, alpha=0.4)
    axes.plot([], [], color="k", linewidth=0.6, alpha=0.4, label="cell edges")
    axes.set_xscale("log")
    from matplotlib.ticker import FuncFormatter

    for axis_ticks in (axes.xaxis.set_major_formatter, axes.xaxis.set_minor_formatter):
        axis_ticks(FuncFormatter(lambda value, _: f"{value:g}"))
    axes.set_xlabel(f"joint inertia {name} [{unit}]" if name == "Jj" else f"{name} [{unit}]")
    axes.set_ylabel("stiffness k [Nm/rad]")
    axes.grid(True, which="both", alpha=0.3)
    axes.legend(fontsize=8)
    loss = schedule.worst_loss
    count = len(schedule.cells)
    _title(figure, title or (f"pose schedule: {count} cell{'s' * (count != 1)}, "
                             f"{schedule.status}"
                             + (f", worst sampled loss {100 * loss:.2f} %"
                                if loss is not None else "")))
    drawn = _save(plt, figure, path, force)
    return {"x": x, "stiffness": y, "layout": drawn, "edges": edges,
            "labels": [line.get_label() for line in axes.get_lines()]}
