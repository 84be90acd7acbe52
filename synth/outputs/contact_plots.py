"""Figures for contact and simulation: the contact map and a Fig. 4-style time plot.

matplotlib is imported only inside :func:`synth.outputs.plots._figure`. Each function returns the
plotted data so that tests can compare it with the library's numbers.
"""

from __future__ import annotations

import numpy as np

from .plots import _figure, _save, _title

PREFIXES = ((1e3, 1e-3, "k"), (1.0, 1.0, ""), (1e-3, 1e3, "m"), (1e-6, 1e6, "µ"),
            (1e-9, 1e9, "n"))  # (from magnitude, factor, prefix)


def scaled_unit(values, unit: str) -> tuple[float, str]:
    """``(factor, label)`` so that ``values * factor`` in ``label`` reads 1 ... 1000 (SI
    prefix chosen by the largest magnitude; ``rad`` stays ``rad`` from 1 rad up)."""
    peak = float(np.nanmax(np.abs(values))) if np.size(values) else 0.0
    if not np.isfinite(peak) or peak == 0:
        return 1.0, unit
    for size, factor, prefix in PREFIXES:
        if peak >= size or size == PREFIXES[-1][0]:
            if unit == "rad" and size > 1:
                return 1.0, unit
            return factor, prefix + unit
    return 1.0, unit


FILL_CELLS = (480, 360)  # raster of the region fill (x, y) in the axes' scale coordinates
CURVE_STEP = 0.5 / FILL_CELLS[0]  # the drawn boundary's longest step, fraction of an axis


def _scale_coordinates(axis, ke, be):
    """Points in the axes' scale coordinates (log ke, asinh be) as fractions of the view."""
    x = axis.xaxis.get_transform().transform(np.asarray(ke, float))
    y = axis.yaxis.get_transform().transform(np.asarray(be, float))
    (x0, x1), (y0, y1) = (axis.xaxis.get_transform().transform(np.array(axis.get_xlim())),
                          axis.yaxis.get_transform().transform(np.array(axis.get_ylim())))
    return (x - x0) / (x1 - x0), (y - y0) / (y1 - y0)


def _dense_curve(axis, omega, ke, be, evaluate):
    """The boundary refined in frequency until no drawn step is longer than CURVE_STEP of
    the view (``evaluate(w) -> (ke, be)`` on the exact curve; None: linear in the view),
    so that the symlog switch and fast turns show no kink."""
    for _ in range(12):
        with np.errstate(invalid="ignore", divide="ignore"):
            x, y = _scale_coordinates(axis, np.where(ke > 0, ke, np.nan), be)
        step = np.hypot(np.diff(x), np.diff(y))
        near = ((np.abs(x[:-1] - 0.5) < 1) | (np.abs(x[1:] - 0.5) < 1)) & (
            (np.abs(y[:-1] - 0.5) < 1) | (np.abs(y[1:] - 0.5) < 1))
        long = np.flatnonzero(near & (step > CURVE_STEP) & np.isfinite(step))
        if not long.size:
            break
        parts = np.ceil(step[long] / CURVE_STEP).astype(int).clip(2, 64)
        new = np.concatenate([np.geomspace(omega[i], omega[i + 1], p + 1)[1:-1]
                              for i, p in zip(long, parts, strict=True)])
        if evaluate is None:
            extra_ke = np.interp(new, omega, ke)
            extra_be = np.interp(new, omega, be)
        else:
            extra_ke, extra_be = evaluate(new)
        order = np.argsort(np.concatenate([omega, new]), kind="stable")
        omega = np.concatenate([omega, new])[order]
        ke = np.concatenate([ke, extra_ke])[order]
        be = np.concatenate([be, extra_be])[order]
    return omega, ke, be


def region_fill(axis, ke, be, grid):
    """The region shading computed on the boundary itself: the view rasterised at
    :data:`FILL_CELLS`, the cells the (dense) boundary passes through form a barrier, and
    each connected part of the rest takes the certified RHP count of the map's grid points
    inside it (the majority; none inside: left blank). Returns ``(x_edges, y_edges,
    counts)`` in data coordinates (``nan``: barrier or no count)."""
    from scipy import ndimage

    nx, ny = FILL_CELLS
    barrier = np.zeros((ny, nx), dtype=bool)
    with np.errstate(invalid="ignore", divide="ignore"):
        x, y = _scale_coordinates(axis, np.where(ke > 0, ke, np.nan), be)
    inside = np.isfinite(x) & np.isfinite(y) & (x >= 0) & (x < 1) & (y >= 0) & (y < 1)
    barrier[(y[inside] * ny).astype(int), (x[inside] * nx).astype(int)] = True
    labels, number = ndimage.label(~barrier)
    ke_grid, be_grid, counts = grid
    gx, gy = _scale_coordinates(axis, ke_grid.ravel(), be_grid.ravel())
    ok = (gx >= 0) & (gx < 1) & (gy >= 0) & (gy < 1) & (counts.ravel() >= 0)
    at = labels[(gy[ok] * ny).astype(int), (gx[ok] * nx).astype(int)]
    values = counts.ravel()[ok]
    shade = np.full(number + 1, np.nan)
    for label in np.unique(at[at > 0]):
        found, times = np.unique(values[at == label], return_counts=True)
        shade[label] = found[np.argmax(times)]
    filled = shade[labels]
    filled[barrier] = np.nan
    forward = axis.xaxis.get_transform(), axis.yaxis.get_transform()
    (x0, x1), (y0, y1) = (forward[0].transform(np.array(axis.get_xlim())),
                          forward[1].transform(np.array(axis.get_ylim())))
    x_edges = forward[0].inverted().transform(np.linspace(x0, x1, nx + 1))
    y_edges = forward[1].inverted().transform(np.linspace(y0, y1, ny + 1))
    return x_edges, y_edges, filled


def _view(result, mass) -> tuple[tuple[float, float], tuple[float, float]]:
    """Axis ranges: the searched ranges, widened until ke*, the boundary's crossings of
    be = 0 and its turning point (largest be) are inside, and its be over that ke range
    (up to 100 times the searched be)."""
    ke_low, ke_high = result.stiffness_range
    be_low, be_high = result.damping_range
    limit = result.limits[mass].stiffness_nm_per_rad
    marks = [k for k in (limit, *result.limits[mass].scan.crossings) if k and k > 0]
    _, ke, be = result.curves[mass]
    hump = (ke > 0) & (ke <= 100 * ke_high) & (be > 0) & np.isfinite(be)
    if np.any(hump):  # the boundary's largest damping (where it turns back)
        marks.append(float(ke[hump][np.argmax(be[hump])]))
    if marks:
        ke_low, ke_high = min(ke_low, min(marks) / 3), max(ke_high, max(marks) * 3)
    shown = (ke >= ke_low) & (ke <= ke_high) & np.isfinite(be)
    if np.any(shown):
        be_high = min(max(be_high, 1.1 * float(np.max(be[shown]))), 100 * be_high)
    return (ke_low, ke_high), (be_low, be_high)


def contact_map_plot(result, path: str, force: bool = False, title: str | None = None,
                     model=None) -> dict:
    """The ``(ke, be)`` plane per environment inertia: the exact D-decomposition boundary,
    regions shaded (:func:`region_fill`, on the boundary itself) and labelled with their
    certified RHP root counts, the stiffest lossless spring marked (log ``ke`` axis; ``be``
    on an asinh scale so ``be = 0`` shows). ``model`` = ``(plant, gains, design)`` refines the
    drawn boundary on the exact curve (else linearly)."""
    plt, figure, _ = _figure()
    plt.close(figure)
    masses = result.masses_kg_m2
    figure, axes = plt.subplots(1, len(masses), figsize=(4.2 * len(masses), 3.8),
                                sharey=False, squeeze=False)
    be_high_searched = result.damping_range[1]
    threshold = max(be_high_searched * 1e-3, 1e-6)
    data = {}
    for axis, mass in zip(axes[0], masses, strict=True):
        (ke_low, ke_high), (be_low, be_high) = _view(result, mass)
        axis.set_xscale("log")
        # asinh: linear near be = 0, logarithmic beyond, and smooth in between (symlog's
        # switch from linear to log bends every curve that crosses it)
        axis.set_yscale("asinh", linear_width=threshold)
        axis.set_xlim(ke_low, ke_high)
        axis.set_ylim(be_low, be_high)
        omega, ke, be = result.curves[mass]
        evaluate = None
        if model is not None:
            from ..analysis.contact import boundary_curve

            def evaluate(w, mass=mass):
                return boundary_curve(*model, mass, w)
        omega, ke, be = _dense_curve(axis, omega, ke, be, evaluate)
        x_edges, y_edges, filled = region_fill(axis, ke, be, result.grids[mass])
        shade = np.where(filled == 0, 0.0, np.where(filled > 0, 1.0, np.nan))
        axis.pcolormesh(x_edges, y_edges, np.ma.masked_invalid(shade), cmap="RdYlGn_r",
                        vmin=0, vmax=1, alpha=0.25, shading="flat")
        visible = ke > 0
        axis.plot(np.where(visible, ke, np.nan), be, "k-", linewidth=1.2,
                  label="boundary (exact)")
        for region in result.regions[mass]:
            count = region["rhp_roots"]
            axis.annotate(f"{'?' if count is None else count} RHP",
                          (region["stiffness_nm_per_rad"], region["damping_nm_s_per_rad"]),
                          ha="center", va="center", fontsize=9,
                          bbox={"boxstyle": "round", "fc": "white", "alpha": 0.8})
        limit = result.limits[mass]
        if limit.stiffness_nm_per_rad is not None:
            axis.plot([limit.stiffness_nm_per_rad], [0.0], "rv", markersize=8,
                      clip_on=False, label=f"ke* = {limit.stiffness_nm_per_rad:.5g} Nm/rad")
        axis.axvline(result.joint_stiffness_nm_per_rad, color="tab:blue", linestyle=":",
                     label=f"joint k = {result.joint_stiffness_nm_per_rad:.4g} Nm/rad")
        axis.set_xlabel("environment stiffness ke [Nm/rad]")
        axis.set_title(f"me = {mass:g} kg m²", fontsize=10)
        axis.grid(True, which="both", alpha=0.3)
        axis.legend(fontsize=7, loc="upper left")
        data[mass] = {"omega_rad_s": omega, "stiffness_nm_per_rad": ke,
                      "damping_nm_s_per_rad": be,
                      "fill": (x_edges, y_edges, filled),
                      "xlim": axis.get_xlim(), "ylim": axis.get_ylim()}
    axes[0][0].set_ylabel("environment damping be [Nm s/rad]")
    _title(figure, title)
    data["layout"] = _save(plt, figure, path, force)
    return data


def contact_intervals(time_s, joint_angle_rad, position_rad: float) -> list[tuple[float, float]]:
    """``[(start, end)]`` [s] of the samples where the joint is past the wall."""
    touching = np.asarray(joint_angle_rad) > position_rad
    edges = np.flatnonzero(np.diff(np.concatenate([[0], touching.astype(int), [0]])))
    t = np.asarray(time_s)
    return [(float(t[a]), float(t[min(b, len(t)) - 1])) for a, b in zip(edges[::2],
                                                                         edges[1::2],
                                                                         strict=True)]


def simulation_plot(result, joint_stiffness_nm_per_rad: float, path: str,
                    force: bool = False, underlay=None, title: str | None = None) -> dict:
    """Fig. 4 style: joint angle; load torque against ``k th_j`` and the spring torque;
    motor torque; port power. A wall is drawn at its position and the contact intervals
    are shaded on every panel; each panel's unit is chosen by its signals' magnitude.
    ``underlay(axes, angle_factor)`` draws behind, the joint angle scaled by
    ``angle_factor`` (an uncertainty box's members: :mod:`synth.outputs.simulate_family`)."""
    plt, figure, axes = _figure(4)
    s = result.signals
    t = s["time_s"]
    angles = [s["joint_angle_rad"]] + ([s["desired_joint_angle_rad"]]
                                       if "desired_joint_angle_rad" in s else [])
    wall = result.scenario.wall
    if wall is not None:
        angles.append(np.array([wall.position_rad]))
    factor, unit = scaled_unit(np.concatenate(angles), "rad")
    if underlay is not None:
        underlay(axes, factor)
    axes[0].plot(t, factor * s["joint_angle_rad"], label="joint angle θj")
    if "desired_joint_angle_rad" in s:  # track: eq. (7) feed-forward
        axes[0].plot(t, factor * s["desired_joint_angle_rad"], "k--", linewidth=1.0,
                     label="desired θj^d")
    intervals = []
    if wall is not None:
        axes[0].axhline(factor * wall.position_rad, color="tab:brown", linewidth=1.5,
                        label=f"wall (ke = {wall.stiffness_nm_per_rad:.4g} Nm/rad)")
        intervals = contact_intervals(t, s["joint_angle_rad"], wall.position_rad)
    axes[0].set_ylabel(f"θj [{unit}]")
    torques = [s["load_torque_nm"], s["spring_torque_nm"]]
    if "desired_joint_angle_rad" not in s:  # k th_j against the load: a load scenario's
        torques.append(joint_stiffness_nm_per_rad * s["joint_angle_rad"])
    factor1, unit1 = scaled_unit(np.concatenate(torques), "Nm")
    axes[1].plot(t, factor1 * s["load_torque_nm"], "k--", label="load torque")
    if "desired_joint_angle_rad" not in s:
        axes[1].plot(t, factor1 * joint_stiffness_nm_per_rad * s["joint_angle_rad"],
                     label=f"k θj (k = {joint_stiffness_nm_per_rad:.4g} Nm/rad)")
    axes[1].plot(t, factor1 * s["spring_torque_nm"], alpha=0.7, label="spring torque Ks θs")
    axes[1].set_ylabel(f"torque [{unit1}]")
    factor2, unit2 = scaled_unit(np.concatenate([s["motor_torque_nm"],
                                                 s["friction_torque_nm"]]), "Nm")
    axes[2].plot(t, factor2 * s["motor_torque_nm"], label="motor torque τm (applied)")
    if np.any(s["friction_torque_nm"]):
        axes[2].plot(t, factor2 * s["friction_torque_nm"], alpha=0.7, label="friction τf")
    axes[2].set_ylabel(f"torque [{unit2}]")
    factor3, unit3 = scaled_unit(s["port_power_w"], "W")
    axes[3].plot(t, factor3 * s["port_power_w"], label="port power τ ωj (into the actuator)")
    axes[3].set_ylabel(f"power [{unit3}]")
    axes[3].set_xlabel("time [s]")
    for axis in axes:
        for index, (start, end) in enumerate(intervals):
            axis.axvspan(start, end, color="tab:brown", alpha=0.12,
                         label="in contact" if index == 0 else None)
        axis.grid(True, alpha=0.3)
        axis.legend(fontsize=8, loc="upper right")
    _title(figure, title)
    labels = [line.get_label() for line in axes[0].get_lines()]
    drawn = _save(plt, figure, path, force)
    return {"time_s": t, "joint_angle_rad": s["joint_angle_rad"],
            "desired_joint_angle_rad": s.get("desired_joint_angle_rad"),
            "angle_labels": labels, "contact_intervals_s": intervals, "layout": drawn,
            "units": [unit, unit1, unit2, unit3]}
