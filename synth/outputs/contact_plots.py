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


def contact_map_plot(result, path: str, force: bool = False, title: str | None = None) -> dict:
    """The ``(ke, be)`` plane per environment inertia: the exact D-decomposition boundary,
    regions shaded and labelled with their certified RHP root counts, the stiffest
    lossless spring marked (log ``ke`` axis; ``be`` symmetric-log so ``be = 0`` shows)."""
    plt, figure, _ = _figure()
    plt.close(figure)
    masses = result.masses_kg_m2
    figure, axes = plt.subplots(1, len(masses), figsize=(4.2 * len(masses), 3.8),
                                sharey=True, squeeze=False)
    ke_low, ke_high = result.stiffness_range
    be_low, be_high = result.damping_range
    threshold = max(be_high * 1e-3, 1e-6)
    data = {}
    for axis, mass in zip(axes[0], masses, strict=True):
        ke_grid, be_grid, counts = result.grids[mass]
        shade = np.where(counts == 0, 0.0, np.where(counts > 0, 1.0, 0.5))
        axis.pcolormesh(ke_grid, be_grid, shade, cmap="RdYlGn_r", vmin=0, vmax=1,
                        alpha=0.25, shading="nearest")
        omega, ke, be = result.curves[mass]
        visible = (ke > 0) & (ke <= ke_high * 1.5)
        ke_shown = np.where(visible, ke, np.nan)
        axis.plot(ke_shown, be, "k-", linewidth=1.2, label="boundary (exact)")
        for region in result.regions[mass]:
            count = region["rhp_roots"]
            axis.annotate(f"{'?' if count is None else count} RHP",
                          (region["stiffness_nm_per_rad"], region["damping_nm_s_per_rad"]),
                          ha="center", va="center", fontsize=9,
                          bbox={"boxstyle": "round", "fc": "white", "alpha": 0.8})
        limit = result.limits[mass]
        if limit.stiffness_nm_per_rad is not None:
            axis.plot([limit.stiffness_nm_per_rad], [0.0], "rv", markersize=8,
                      label=f"ke* = {limit.stiffness_nm_per_rad:.5g} Nm/rad")
        axis.axvline(result.joint_stiffness_nm_per_rad, color="tab:blue", linestyle=":",
                     label=f"joint k = {result.joint_stiffness_nm_per_rad:.4g} Nm/rad")
        axis.set_xscale("log")
        axis.set_yscale("symlog", linthresh=threshold)
        axis.set_xlim(ke_low, ke_high)
        axis.set_ylim(be_low, be_high)
        axis.set_xlabel("environment stiffness ke [Nm/rad]")
        axis.set_title(f"me = {mass:g} kg m²", fontsize=10)
        axis.grid(True, which="both", alpha=0.3)
        axis.legend(fontsize=7, loc="upper left")
        data[mass] = {"omega_rad_s": omega, "stiffness_nm_per_rad": ke,
                      "damping_nm_s_per_rad": be}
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
                    force: bool = False, title: str | None = None) -> dict:
    """Fig. 4 style: joint angle; load torque against ``k th_j`` and the spring torque;
    motor torque; port power. A wall is drawn at its position and the contact intervals
    are shaded on every panel; each panel's unit is chosen by its signals' magnitude."""
    plt, figure, axes = _figure(4)
    s = result.signals
    t = s["time_s"]
    angles = [s["joint_angle_rad"]] + ([s["desired_joint_angle_rad"]]
                                       if "desired_joint_angle_rad" in s else [])
    wall = result.scenario.wall
    if wall is not None:
        angles.append(np.array([wall.position_rad]))
    factor, unit = scaled_unit(np.concatenate(angles), "rad")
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
