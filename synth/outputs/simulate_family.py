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

Speed: members of a linear run (a ``weight`` or ``step`` scenario, no wall, no Coulomb
friction, torque limit or encoder) are stepped together, :func:`simulate_batch`: the same
method as :func:`synth.outputs.simulate.simulate` (its matrices, exact step maps and
energy weights, the firmware's difference equation) with the members' states stacked, so
one pass of the step loop serves them all; a test holds it to the member-by-member
simulation. Any other run, and any member that diverges, is simulated member by member.
"""

from __future__ import annotations

import math

import numpy as np

from ..core import budget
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
    from dataclasses import replace

    from ..analysis.robust_digital import member_sampled

    points, models = family_points(box, samples), []
    for point in points:
        at_plant, at_design = box.model_at(point, plant, design)
        at_hardware = hardware
        if hardware is not None and hardware.digital is not None:
            at_hardware = replace(hardware, digital=member_sampled(hardware.digital, at_design))
        models.append((at_plant, at_design, at_hardware))
    results = simulate_batch(models, gains, scenario)
    if results is None:  # not a linear run, or a member diverged: one by one
        results = [simulate(p, gains, d, scenario, h) for p, d, h in models]
    return [(point, result, summarise(result))
            for point, result in zip(points, results, strict=True)]


def _batchable(models, scenario) -> bool:
    """A run :func:`simulate_batch` steps exactly as :func:`simulate` would."""
    if scenario.kind not in ("weight", "step") or scenario.wall is not None:
        return False
    return all(h.is_ideal for _, _, h in models)


def simulate_batch(models, gains, scenario):
    """The members ``models = [(plant, design, hardware)]`` of a linear run stepped together
    (module docstring): a list of :class:`~synth.outputs.simulate.Simulation`, each what
    :func:`~synth.outputs.simulate.simulate` returns for that member, or None when the run
    is not one this handles (then, and when a member diverges, the caller simulates the
    members one by one, which also raises the first member's error)."""
    from ..analysis.digital import velocity_estimator
    from .simulate import (
        DIVERGED_STATE,
        ENERGY_NAMES,
        SIGNALS,
        Hardware,
        Simulation,
        _energy_weights,
        _matrices,
        _method_text,
        _step_maps,
        resolve_step,
    )

    models = [(p, d, h or Hardware()) for p, d, h in models]
    if not models or not _batchable(models, scenario):
        return None
    h = scenario.step_s
    steps = math.floor(scenario.duration_s / h + 1e-9)
    members = []
    for plant, design, hardware in models:
        digital = hardware.digital
        rate = hardware.controller_rate_hz
        T = design.delay_s if digital is None else (
            digital.delay_s + digital.compute_delay_samples * digital.sample_period_s)
        continuous = T == 0 and rate is None
        ticks = 1
        if rate is not None:
            ticks = round(1.0 / (rate * h))
            if ticks < 1 or abs(ticks * h * rate - 1) > 1e-6:
                return None  # simulate refuses it, with its message
        fastest = resolve_step(plant, gains, design, scenario, hardware, continuous,
                               sampled_every_step=rate is None)
        whole = math.floor(T / h + 1e-9)
        fraction = T / h - whole
        if fraction < 1e-9:
            fraction = 0.0
        A, B, K = _matrices(plant, gains, design, scenario, hardware, False)
        if continuous:
            A = A + np.outer(B[:, 0], K)
        Q = _energy_weights(plant, scenario, hardware, A, B, False)
        if continuous:
            lift = np.eye(A.shape[0] + B.shape[1])
            lift[A.shape[0], :A.shape[0]] = K
            Q = np.array([lift.T @ q @ lift for q in Q])
        n, size = A.shape[0], A.shape[0] + B.shape[1]
        if fraction:  # the command switches within the step: two held pieces
            early = _step_maps(A, B, Q, fraction * h)
            late = _step_maps(A, B, Q, (1 - fraction) * h)
        else:  # one piece; the first is the identity over no time (exactly)
            early = (np.eye(n, size), np.zeros((len(Q), size, size)))
            late = _step_maps(A, B, Q, h)
        estimator = None if digital is None else velocity_estimator(digital)
        members.append({"continuous": continuous, "ticks": ticks, "fastest": fastest,
                        "whole": whole, "fraction": fraction, "K": K, "early": early,
                        "late": late, "estimator": estimator, "n": n})
    first = members[0]
    same = ("continuous", "ticks", "n")
    if any(m[key] != first[key] for m in members for key in same):
        return None
    if any((m["estimator"] is None) != (first["estimator"] is None)
           or (m["estimator"] is not None
               and (len(m["estimator"].a), len(m["estimator"].b))
               != (len(first["estimator"].a), len(first["estimator"].b))) for m in members):
        return None
    count, n = len(members), first["n"]
    continuous, ticks = first["continuous"], first["ticks"]
    K = np.array([m["K"] for m in members])
    Phi = [np.array([m[piece][0] for m in members]) for piece in ("early", "late")]
    W = [np.array([m[piece][1] for m in members]).reshape(len(members), -1, first["n"] + 4)
         for piece in ("early", "late")]  # (members, energies x size, size)
    whole = np.array([m["whole"] for m in members])
    lagged = whole + np.array([1 if m["fraction"] else 0 for m in members])
    rows = np.arange(count)
    Ks = np.array([p.Ks for p, _, _ in models])
    Jj = np.array([p.Jj for p, _, _ in models])
    env = scenario.environment
    inertia = Jj + env.mass_kg_m2
    firmware = first["estimator"] is not None
    if firmware:
        b = np.array([m["estimator"].b for m in members])  # (members, taps)
        a = np.array([m["estimator"].a for m in members])
        angles = np.zeros((count, 2, b.shape[1]))  # th_m, th_s histories, newest first
        velocities = np.zeros((count, 2, a.shape[1] - 1))
        g = gains
    x = np.zeros((count, n))
    x[:, 3] = scenario.initial_velocity_rad_s
    out = np.zeros((steps + 1, count, len(SIGNALS)))
    energies = np.zeros((count, len(ENERGY_NAMES)))
    buffer = np.zeros((count, int(whole.max()) + 2))  # commands, newest first
    command = np.zeros(count)
    zeta = np.zeros((count, n + 4))
    zeta[:, n + 3] = 1.0
    for k in range(steps + 1):
        t = k * h
        if not continuous and k % ticks == 0:
            if firmware:
                sampled = np.stack([x[:, 0], x[:, 2] - x[:, 0]], axis=1)  # th_m, th_s
                angles[:, :, 1:] = angles[:, :, :-1]
                angles[:, :, 0] = sampled
                v = (np.einsum("mi,mji->mj", b, angles)
                     - np.einsum("mi,mji->mj", a[:, 1:], velocities)) / a[:, :1]
                if velocities.shape[2]:
                    velocities[:, :, 1:] = velocities[:, :, :-1]
                    velocities[:, :, 0] = v
                command = (-(g.K1 * sampled[:, 0] + g.B1 * v[:, 0]) + g.K2 * sampled[:, 1]
                           + g.B2 * v[:, 1])
            else:
                command = np.einsum("mi,mi->m", K, x)
        buffer[:, 1:] = buffer[:, :-1]
        buffer[:, 0] = command
        applied = (np.einsum("mi,mi->m", K, x) if continuous else buffer[rows, lagged])
        spring = Ks * (x[:, 2] - x[:, 0])
        load = scenario.load(t)
        external = load - env.stiffness_nm_per_rad * x[:, 2] - env.damping_nm_s_per_rad * x[:, 3]
        port = Jj * ((external - spring) / inertia) + spring
        row = out[k]
        row[:, 1:5] = x[:, [2, 0, 3, 1]]
        row[:, 5], row[:, 6], row[:, 8] = spring, applied, load  # column 7: no friction
        row[:, 9], row[:, 10], row[:, 11] = port, port * x[:, 3], energies[:, 0]
        if k == steps:
            break
        for piece, lag in ((0, 1), (1, 0)):
            zeta[:, :n] = x
            zeta[:, n] = 0.0 if continuous else buffer[rows, whole + lag]
            zeta[:, n + 2] = load
            column = zeta[:, :, None]
            quadratic = np.matmul(W[piece], column).reshape(count, -1, n + 4)
            energies += (quadratic * zeta[:, None, :]).sum(axis=2)
            x = np.matmul(Phi[piece], column)[..., 0]
        if not np.all(np.abs(x) < DIVERGED_STATE):
            return None  # the one-by-one simulation says which member, and when
        if k % 1000 == 999:
            budget.check("synth simulate")
    out[:, :, 0] = (np.arange(steps + 1) * h)[:, None]
    results = []
    for index, ((_plant, design, hardware), m) in enumerate(zip(models, members, strict=True)):
        method = _method_text(design, hardware, h, continuous)
        if m["fastest"] > 0:
            method += (f"; the step resolves the fastest mode ({m['fastest']:.3g} rad/s, "
                       f"{m['fastest'] * h:.2g} rad per step)")
        signals = {name: out[:, index, i].copy() for i, name in enumerate(SIGNALS)}
        results.append(Simulation(signals, dict(zip(ENERGY_NAMES, energies[index].tolist(),
                                                    strict=True)),
                                  scenario, hardware, method, continuous, m["fastest"]))
    return results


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
