"""``synth simulate --uncertain``: the scenario over an uncertainty box (issue 17, item 3;
docs/theory.md §11-12).

The members are the box's vertices and scrambled Sobol points (``samples`` in all: the
vertices first while they fit, then Sobol points), each simulated exactly as the nominal
plant (:func:`synth.outputs.simulate.simulate`: the same scenario and hardware, the
digital controller at the member's transport delay and filter cutoff) and summarised by
:func:`synth.outputs.simulate.summarise`. The family summary gives the worst overshoot,
the worst settling time, the range of the rendered stiffness and every member whose
oscillation grows, each with the plant that produced it: *searched* over these members,
not proven for the box (the certified statements are ``synth verify --uncertain``'s).
"""

from __future__ import annotations

import math

from ..core.uncertainty import UncertaintyBox
from .simulate import SUSTAINED_AMPLITUDE_RAD, SUSTAINED_DECAY_PER_S, simulate, summarise


def family_points(box: UncertaintyBox, samples: int) -> list[dict[str, float]]:
    """``samples`` members: the vertices while they fit, then Sobol points."""
    vertices = box.vertices() if 2 ** len(box.names) <= samples else []
    missing = samples - len(vertices)
    if missing <= 0:
        return vertices
    drawn = box.sample(2 ** math.ceil(math.log2(missing)), seed=1)  # Sobol: a power of 2
    return [*vertices, *drawn[:missing]]


def simulate_family(plant, gains, design, scenario, hardware, box: UncertaintyBox,
                    samples: int = 32) -> list[tuple[dict, object, dict]]:
    """``(point, Simulation, summary)`` of each member (module docstring)."""
    from ..analysis.robust_digital import member_sampled

    members = []
    for point in family_points(box, samples):
        at_plant, at_design = box.model_at(point, plant, design)
        at_hardware = hardware
        if hardware is not None and hardware.digital is not None:
            from dataclasses import replace

            at_hardware = replace(hardware, digital=member_sampled(hardware.digital, at_design))
        result = simulate(at_plant, gains, at_design, scenario, at_hardware)
        members.append((point, result, summarise(result)))
    return members


def growing(summary: dict) -> bool:
    """An oscillation that grows at the end of the run (as the nominal summary's warning)."""
    growth = summary.get("growth_per_s")
    return bool(growth is not None and math.isfinite(growth) and growth > SUSTAINED_DECAY_PER_S
                and summary.get("oscillation_amplitude_rad", 0.0) > SUSTAINED_AMPLITUDE_RAD)


def family_summary(box: UncertaintyBox, members) -> dict:
    """Worst overshoot and settling, rendered stiffness range, growing oscillations."""
    def extreme(key, pick):
        values = [(s[key], p) for p, _, s in members
                  if isinstance(s.get(key), float) and not math.isnan(s[key])]
        if not values:
            return None
        value, point = pick(values, key=lambda v: v[0])
        return {"value": value, "point": point}

    out = {"members": len(members), "uncertainty": box.to_dict(),
           "method": "the box's vertices and Sobol points, each simulated; searched, not "
                     "proven (synth verify --uncertain certifies stability)"}
    worst = extreme("overshoot_percent", max)
    out["worst_overshoot_percent"] = worst
    out["worst_settling_time_s"] = extreme("settling_time_s", max)
    low, high = (extreme("rendered_stiffness_nm_per_rad", f) for f in (min, max))
    out["rendered_stiffness_range_nm_per_rad"] = (
        None if low is None else {"low": low["value"], "low_at": low["point"],
                                  "high": high["value"], "high_at": high["point"]})
    out["growing_oscillation"] = [
        {"point": p, "growth_per_s": s["growth_per_s"],
         "frequency_hz": s.get("oscillation_frequency_hz"),
         "amplitude_rad": s.get("oscillation_amplitude_rad")}
        for p, _, s in members if growing(s)]
    return out


def format_family(summary: dict) -> str:
    """The family summary in a few lines with units."""
    from ..analysis.robust import describe_point

    lines = [f"over the box: {summary['members']} members (vertices + Sobol points; "
             "searched, not proven)"]
    for key, label, unit, spec in (("worst_overshoot_percent", "worst overshoot", "%", ".3g"),
                                   ("worst_settling_time_s", "worst settling time (2 %)", "s",
                                    ".4g")):
        entry = summary.get(key)
        if entry is not None:
            lines.append(f"  {label:<28}{entry['value']:{spec}} {unit} at "
                         f"{describe_point(entry['point'])}")
    stiffness = summary.get("rendered_stiffness_range_nm_per_rad")
    if stiffness is not None:
        lines.append(f"  {'rendered stiffness':<28}{stiffness['low']:.6g} to "
                     f"{stiffness['high']:.6g} Nm/rad")
        lines.append(f"    lowest at {describe_point(stiffness['low_at'])}")
        lines.append(f"    highest at {describe_point(stiffness['high_at'])}")
    for entry in summary["growing_oscillation"]:
        lines.append(f"  WARNING: growing oscillation ({entry['growth_per_s']:.3g} 1/s, "
                     f"{entry['frequency_hz']:.4g} Hz) at {describe_point(entry['point'])}")
    if not summary["growing_oscillation"]:
        lines.append("  no member's oscillation grows at the end of the run")
    return "\n".join(lines)


def family_plot(nominal, members, joint_stiffness_nm_per_rad: float, path: str,
                force: bool = False, title: str | None = None) -> dict:
    """The nominal simulation's figure with the members' joint angles drawn as thin grey
    lines behind the nominal one (as ``synth plot --uncertain`` draws a box)."""
    from .contact_plots import simulation_plot

    def underlay(axes, angle_factor):
        for index, (_, result, _) in enumerate(members):
            label = {"label": f"θj, {len(members)} plants of the box"} if not index else {}
            axes[0].plot(result.signals["time_s"],
                         angle_factor * result.signals["joint_angle_rad"],
                         color="0.6", linewidth=0.5, zorder=0, **label)

    return simulation_plot(nominal, joint_stiffness_nm_per_rad, path, force, underlay,
                           title=title)
