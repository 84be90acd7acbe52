"""Figures for contact and simulation: the contact map and a Fig. 4-style time plot.

matplotlib is imported only inside :func:`synth.outputs.plots._figure`. Each function returns the
plotted data so that tests can compare it with the library's numbers.
"""

from __future__ import annotations

import numpy as np

from .plots import _figure, _save


def contact_map_plot(result, path: str, force: bool = False) -> dict:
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
    _save(plt, figure, path, force)
    return data


def simulation_plot(result, joint_stiffness_nm_per_rad: float, path: str,
                    force: bool = False) -> dict:
    """Fig. 4 style: joint angle; load torque against ``k th_j`` and the spring torque;
    motor torque; port power."""
    plt, figure, axes = _figure(4)
    s = result.signals
    t = s["time_s"]
    axes[0].plot(t, 1e3 * s["joint_angle_rad"], label="joint angle θj")
    if "desired_joint_angle_rad" in s:  # track: eq. (7) feed-forward
        axes[0].plot(t, 1e3 * s["desired_joint_angle_rad"], "k--", linewidth=1.0,
                     label="desired θj^d")
    axes[0].set_ylabel("θj [mrad]")
    axes[1].plot(t, s["load_torque_nm"], "k--", label="load torque")
    if "desired_joint_angle_rad" not in s:  # k th_j against the load: a load scenario's
        axes[1].plot(t, joint_stiffness_nm_per_rad * s["joint_angle_rad"],
                     label=f"k θj (k = {joint_stiffness_nm_per_rad:.4g} Nm/rad)")
    axes[1].plot(t, s["spring_torque_nm"], alpha=0.7, label="spring torque Ks θs")
    axes[1].set_ylabel("torque [Nm]")
    axes[2].plot(t, s["motor_torque_nm"], label="motor torque τm (applied)")
    if np.any(s["friction_torque_nm"]):
        axes[2].plot(t, s["friction_torque_nm"], alpha=0.7, label="friction τf")
    axes[2].set_ylabel("torque [Nm]")
    axes[3].plot(t, s["port_power_w"], label="port power τ ωj (into the actuator)")
    axes[3].set_ylabel("power [W]")
    axes[3].set_xlabel("time [s]")
    for axis in axes:
        axis.grid(True, alpha=0.3)
        axis.legend(fontsize=8, loc="upper right")
    labels = [line.get_label() for line in axes[0].get_lines()]
    _save(plt, figure, path, force)
    return {"time_s": t, "joint_angle_rad": s["joint_angle_rad"],
            "desired_joint_angle_rad": s.get("desired_joint_angle_rad"),
            "angle_labels": labels}
