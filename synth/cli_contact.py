"""Command line for ``synth contact`` and ``synth simulate`` (parse, call the library, print)."""

from __future__ import annotations

import math
import sys

from .cli_args import (
    _check_out,
    _parse_gains,
    _print_json,
    environment_from,
    refuse_uncertain,
    resolve,
    resolve_box,
    resolve_sampled,
)
from .core.errors import InputError
from .core.units import parse_quantity


def parse_torque(text: str, what: str) -> float:
    """Torque in Nm from ``'1.5Nm'``, ``'500mNm'`` or ``'1.5'`` (:mod:`synth.core.units`)."""
    return parse_quantity(text, "torque", what)


def parse_velocity(text: str, what: str) -> float:
    """Angular velocity in rad/s from ``'1rad/s'``, ``'30deg/s'``, ``'10rpm'`` or ``'1'``."""
    return parse_quantity(text, "angular velocity", what)


def _range(text: str, kind: str, what: str) -> tuple[float, float]:
    from .analysis.contact import parse_quantity

    low, sep, high = str(text).partition(":")
    first = parse_quantity(low, kind, what)
    return (first, parse_quantity(high, kind, what) if sep else first)


def _gains(args, problem):
    if args.gains is None and problem.gains is None:
        raise InputError(f"{problem.source}: has no [gains]; give --gains K1=...,B1=...,K2=...,"
                         "B2=...")
    return problem.gains if args.gains is None else _parse_gains(args.gains, problem.gains)


# -------------------------------------------------------------------- synth contact


def cmd_contact(args) -> int:
    import numpy as np

    from .analysis.contact import PROPOSITION4_NOTE, contact_map, format_contact_map

    problem, design, _ = resolve(args)
    refuse_uncertain(args, "contact", "for the box's stability use 'synth verify "
                     "--uncertain ... --environment ...'")
    gains = _gains(args, problem)
    low, high = _range(args.mass, "mass", "--mass")
    if high < low:
        raise InputError(f"--mass {args.mass!r}: need LOW <= HIGH (kg m^2)")
    if not 1 <= args.masses <= 6:
        raise InputError(f"--masses {args.masses}: between 1 and 6 panels")
    masses = [low] if high == low else list(np.linspace(low, high, args.masses))
    ks = problem.plant.Ks
    stiffness_range = (_range(args.stiffness_range, "stiffness", "--stiffness-range")
                       if args.stiffness_range else (ks / 100, ks * 100))
    if not 0 < stiffness_range[0] < stiffness_range[1]:
        raise InputError("--stiffness-range: need 0 < LOW < HIGH (Nm/rad), log axis")
    damping_range = (_range(args.damping_range, "damping", "--damping-range")
                     if args.damping_range else None)
    if damping_range is not None and not damping_range[0] < damping_range[1]:
        raise InputError("--damping-range: need 0 <= LOW < HIGH (Nm s/rad)")
    queries = ([_range(q, "stiffness", "--at-stiffness")[0] for q in args.at_stiffness.split(",")]
               if args.at_stiffness else [10 * ks])
    outs = args.out or []
    for out in outs:
        _check_out(out, args.force, (".png", ".svg", ".pdf", ".json", ".csv"), "--out")
    result = contact_map(problem.plant, gains, design, masses, stiffness_range, damping_range,
                         queries)
    for out in outs:
        _write_map(result, out, args.force, problem, gains, design)
    summary = _map_summary(result)
    if args.json:
        _print_json({"problem": problem.name, **summary, "complete": result.complete,
                     "note": PROPOSITION4_NOTE})
    else:
        print(format_contact_map(result, f"synth contact: {problem.source}, delay "
                                 f"{design.delay_s * 1e3:g} ms"))
    if not result.complete:
        print(f"synth: the contact map is partly inconclusive ({len(result.not_counted())} "
              "parts not counted: budget, time limit or an undecided count); see the lines "
              "'inconclusive:'", file=sys.stderr)
    return 0 if result.complete else 1


def _map_summary(result) -> dict:
    from .analysis.contact import least_damping

    return {
        "joint_stiffness_nm_per_rad": result.joint_stiffness_nm_per_rad,
        "lossless": [{"mass_kg_m2": m, "max_stiffness_nm_per_rad": lim.stiffness_nm_per_rad,
                      "crossing_rad_s": lim.crossing_rad_s,
                      "rhp_roots_beyond": lim.rhp_roots_beyond,
                      "intervals": [vars(i) for i in lim.scan.intervals]}
                     for m, lim in result.limits.items()],
        "damping_needed": [{"mass_kg_m2": m, "stiffness_nm_per_rad": k,
                            "least_damping_nm_s_per_rad": least_damping(scan),
                            "intervals": [vars(i) for i in scan.intervals]}
                           for m, queries in result.damping.items() for k, scan in queries],
        "regions": [{"mass_kg_m2": m, **r} for m, regions in result.regions.items()
                    for r in regions],
        "inconclusive": result.not_counted(),
    }


def _write_map(result, out: str, force: bool, problem, gains=None, design=None) -> None:
    from .analysis.verify import json_safe
    from .outputs.files import json_text, write_atomic

    if out.endswith((".png", ".svg", ".pdf")):
        from .outputs.contact_plots import contact_map_plot
        from .outputs.plots import design_caption

        contact_map_plot(result, out, force, title=design_caption(
            f"synth contact: {problem.source}", gains, design),
            model=None if gains is None else (problem.plant, gains, design))
    elif out.endswith(".json"):
        write_atomic(out, json_text(json_safe({"problem": problem.name, **_map_summary(result),
                                               "boundary": result.rows()})), force)
    else:
        write_atomic(out, _csv(result.rows()), force)


def _csv(rows: list[dict]) -> str:
    import csv
    import io

    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=list(rows[0]), lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    return buffer.getvalue()


# ------------------------------------------------------------------- synth simulate


def cmd_simulate(args) -> int:
    from dataclasses import replace

    from .core.model import stiffness
    from .core.units import parse_angle, parse_time
    from .outputs.simulate import (
        DEFAULT_STEP_S,
        Hardware,
        Scenario,
        SimulationDiverged,
        Wall,
        format_summary,
        grows,
        simulate,
        step_dividing,
        summarise,
    )

    if args.velocity is not None and args.velocity.strip()[:1] in set("+-.0123456789"):
        raise InputError(f"--velocity {args.velocity!r}: --velocity is the velocity estimator "
                         "in every command (backward | tustin | filtered); the initial joint "
                         f"velocity is --initial-velocity {args.velocity}")
    problem, design, _ = resolve(args)
    # the family runs with --uncertain (on top of the file's [uncertainty]); without it, the
    # nominal plant only
    box = resolve_box(args, problem, design).with_width() if args.uncertain else None
    if not 1 <= args.samples <= 4096:
        raise InputError(f"--samples {args.samples}: give 1 to 4096 members of the box")
    gains = _gains(args, problem)
    _check_out(args.out, args.force, (".csv",), "--out")
    _check_out(args.plot, args.force, (".png", ".svg", ".pdf"), "--plot")
    environment = environment_from(args, problem)
    wall = None
    if args.wall is not None:
        wall = _parse_wall(args.wall, parse_angle)
    elif args.scenario == "contact":
        wall = Wall(10 * problem.plant.Ks, 0.0, 0.0)
    scenario_options = {"kind": args.scenario,
                        "duration_s": parse_time(args.duration, "--duration"),
                        "step_s": (DEFAULT_STEP_S if args.step is None
                                   else parse_time(args.step, "--step")),
                        "load_torque_nm": parse_torque(
                            args.load or ("0" if args.scenario == "track" else "10Nm"),
                            "--load"),
                        "on_s": parse_time(args.on, "--on"), "off_s": parse_time(args.off, "--off"),
                        "ramp_s": parse_time(args.ramp, "--ramp"), "wall": wall,
                        "initial_velocity_rad_s": parse_velocity(
                            args.initial_velocity or ("0.5" if args.scenario == "contact"
                                                      else "0"), "--initial-velocity")}
    if environment is not None:
        scenario_options["environment"] = environment
    if args.trajectory is not None:
        from .outputs.trajectory import parse_trajectory

        if args.scenario != "track":
            raise InputError("--trajectory needs --scenario track")
        scenario_options["trajectory"] = parse_trajectory(args.trajectory)
    scenario = Scenario(**scenario_options)
    hardware = Hardware(
        coulomb_friction_nm=parse_torque(args.friction, "--friction"),
        viscous_friction_nm_s_per_rad=parse_quantity(args.viscous_friction, "damping",
                                                "--viscous-friction"),
        torque_limit_nm=None if args.torque_limit is None
        else parse_torque(args.torque_limit, "--torque-limit"),
        encoder_resolution_rad=None if args.encoder is None
        else parse_angle(args.encoder, "--encoder"),
        digital=_firmware(args, problem, design))
    if args.step is None and hardware.controller_rate_hz is not None:  # whole steps per Ts
        scenario = replace(scenario, step_s=step_dividing(hardware.controller_rate_hz,
                                                          DEFAULT_STEP_S))
    if box and hardware.digital is not None:  # a member the firmware cannot run: exit 2
        from .analysis.robust_digital import check_box

        check_box(box, hardware.digital, problem.plant, design)
    try:
        result = simulate(problem.plant, gains, design, scenario, hardware,
                          progress=sys.stderr.isatty() and not args.json)
    except SimulationDiverged as err:  # no figures to report, no files written
        print(f"synth: {err}", file=sys.stderr)
        return 1
    summary = summarise(result)
    for key in ("port_energy_j", "peak_motor_torque_nm", "peak_spring_torque_nm"):
        if not math.isfinite(summary[key]):  # never a summary of n/a with exit 0
            print(f"synth: the run's {key.replace('_', ' ')} could not be computed "
                  f"({summary[key]}): the run left the floating-point range", file=sys.stderr)
            return 1
    k = stiffness(problem.plant, gains)
    summary["expected_stiffness_nm_per_rad"] = k
    members = family = None
    if box:
        from .outputs.simulate_family import family_summary, simulate_family

        members = simulate_family(problem.plant, gains, design, scenario, hardware, box,
                                  args.samples)
        family = family_summary(box, members)
        summary["family"] = family
    if args.out:
        from .outputs.files import write_atomic

        header = ",".join(result.signals)
        body = "\n".join(",".join(f"{v:.10g}" for v in row) for row in result.rows())
        write_atomic(args.out, header + "\n" + body + "\n", args.force)
    if args.plot:
        from .outputs.plots import design_caption

        rate = hardware.controller_rate_hz
        title = design_caption(f"synth simulate {args.scenario}: {problem.source}", gains,
                               design if hardware.digital is None else None, None, rate)
    if args.plot and members:
        from .outputs.simulate_family import family_plot

        family_plot(result, members, k, args.plot, args.force, title=title)
    elif args.plot:
        from .outputs.contact_plots import simulation_plot

        simulation_plot(result, k, args.plot, args.force, title=title)
    if args.json:
        _print_json({"problem": problem.name, **summary, "energies_j": result.energies_j})
    else:
        print(format_summary({k_: v for k_, v in summary.items() if k_ != "family"},
                             f"synth simulate {args.scenario}: {problem.source}, "
                             f"expected stiffness {k:.6g} Nm/rad"))
        if family is not None:
            from .outputs.simulate_family import format_family

            print()
            print(format_family(family))
    if grows(summary):
        print(f"synth: the run grows at {summary['growth_per_s']:.3g} 1/s at its end "
              f"(amplitude {summary['oscillation_amplitude_rad']:.3g} rad, peak motor torque "
              f"{summary['peak_motor_torque_nm']:.3g} Nm): unstable", file=sys.stderr)
        return 1
    return 0


def _firmware(args, problem, design):
    """The digital controller ``synth verify --sample-rate`` checks: ``--sample-rate``,
    ``--compute-delay`` and ``--estimator`` over a problem or result file's stored digital
    settings (:func:`synth.cli_args.resolve_sampled`), or None (continuous)."""
    from types import SimpleNamespace

    return resolve_sampled(SimpleNamespace(
        sample_rate=args.sample_rate, compute_delay=args.compute_delay,
        velocity=args.velocity, filter=args.filter), problem, design)


def _parse_wall(text: str, parse_angle):
    from .analysis.contact import parse_quantity
    from .outputs.simulate import Wall

    values = {}
    for item in text.split(","):
        name, sep, value = item.partition("=")
        name = name.strip().lower()
        if not sep or name not in ("stiffness", "damping", "position"):
            raise InputError(f"--wall item {item.strip()!r}: expected stiffness=…, damping=…, "
                             "position=… (e.g. stiffness=5000Nm/rad,damping=2,position=0.01rad)")
        values[name] = (parse_angle(value, "--wall position") if name == "position"
                        else parse_quantity(value, name, f"--wall {name}"))
    if "stiffness" not in values:
        raise InputError("--wall: give its stiffness, e.g. stiffness=5000Nm/rad")
    return Wall(values["stiffness"], values.get("damping", 0.0), values.get("position", 0.0))


# ------------------------------------------------------------------------ parsers

# the scenarios synth simulate runs from the command line (the library's ``motion``
# scenario, a prescribed joint angle, is what synth verify --cross-check runs)
CLI_SCENARIOS = ("weight", "step", "contact", "track")


def add_commands(commands, add_common) -> None:
    """Register ``contact`` and ``simulate`` on the top-level subparsers."""
    contact = commands.add_parser("contact", help="contact map: which environments (ke, be, me) "
                                  "the joint can touch stably")
    add_common(contact)
    contact.add_argument("--gains", help="K1=...,B1=...,K2=...,B2=... (default: the file's)")
    contact.add_argument("--mass", default="0", help="environment inertia me [kg m^2], one "
                         "value or LOW:HIGH (default 0)")
    contact.add_argument("--masses", type=int, default=3,
                         help="panels for a LOW:HIGH mass range (default 3)")
    contact.add_argument("--stiffness-range", help="ke axis LOW:HIGH [Nm/rad] (default "
                         "Ks/100:100 Ks)")
    contact.add_argument("--damping-range", help="be axis LOW:HIGH [Nm s/rad]")
    contact.add_argument("--at-stiffness", help="report the damping needed at these ke "
                         "[Nm/rad], comma-separated (default 10 Ks)")
    contact.add_argument("--out", action="append", help="map figure (.png/.svg/.pdf) or the "
                         "boundary (.json/.csv); may repeat")
    contact.add_argument("--force", action="store_true", help="replace existing files")
    contact.set_defaults(handler=cmd_contact)

    simulate = commands.add_parser("simulate", help="the design model in time: weight, step, "
                                   "contact with a wall")
    add_common(simulate)
    simulate.add_argument("--gains", help="K1=...,B1=...,K2=...,B2=... (default: the file's)")
    simulate.add_argument("--samples", type=int, default=32,
                          help="with --uncertain: members of the box simulated (vertices, "
                               "then Sobol points; default 32)")
    simulate.add_argument("--scenario", default="weight", choices=CLI_SCENARIOS,
                          help="weight: a load torque placed at --on and removed at --off "
                          "(Fig. 4); step: placed at --on and held; contact: the joint, moving "
                          "at --initial-velocity, meets --wall; track: follow --trajectory "
                          "with eq. 7's feed-forward (default weight)")
    simulate.add_argument("--trajectory", help="track: move,amplitude=0.5rad,duration=1s"
                          "[,start=0.1s] (C^4 point-to-point) or sine,amplitude=0.05rad,"
                          "frequency=2Hz; --load is then the constant external torque tau_j^d "
                          "(default 0)")
    simulate.add_argument("--duration", default="2s", help="run length (default 2s)")
    simulate.add_argument("--step", help="fixed step (default 100us; with a digital "
                          "controller the largest step up to 100us that divides its sample "
                          "period, e.g. 83.3us at 4kHz)")
    simulate.add_argument("--load", help="weight/step torque at the joint (default 10Nm; "
                          "track: 0)")
    simulate.add_argument("--on", default="0.5s", help="load placed at (default 0.5s)")
    simulate.add_argument("--off", default="1.5s", help="weight removed at (default 1.5s)")
    simulate.add_argument("--ramp", default="0s", help="load ramp time (default 0s)")
    simulate.add_argument("--wall", help="contact wall stiffness=…,damping=…,position=… "
                          "(default stiffness 10 Ks at 0 rad)")
    simulate.add_argument("--initial-velocity", help="initial joint velocity, e.g. 0.5rad/s "
                          "(default 0.5rad/s for contact, else 0)")
    simulate.add_argument("--environment", help="bilateral environment stiffness=…,damping=…,"
                          "mass=… attached throughout (default: the problem file's "
                          "[environment], if any)")
    simulate.add_argument("--friction", default="0", help="Coulomb motor friction, e.g. 1.5Nm")
    simulate.add_argument("--viscous-friction", default="0",
                          help="extra viscous motor friction [Nm s/rad]")
    simulate.add_argument("--torque-limit", help="motor torque limit, e.g. 50Nm")
    simulate.add_argument("--encoder", help="encoder resolution, e.g. 0.0001rad or 0.01deg")
    simulate.add_argument("--sample-rate", help="digital controller rate, e.g. 2kHz: runs the "
                          "firmware synth verify --sample-rate checks (ZOH, backward-"
                          "difference or filtered velocity, computation delay)")
    simulate.add_argument("--velocity", "--estimator", dest="velocity",
                          help="the firmware's velocity estimator, as in synth verify: "
                          "backward | tustin | filtered (default: the result file's, else as "
                          "synth verify; needs --sample-rate)")
    simulate.add_argument("--compute-delay", help="samples from sampling to the torque update "
                          "(default 1; needs --sample-rate)")
    simulate.add_argument("--out", help="signals CSV")
    simulate.add_argument("--plot", help="figure (.png/.svg/.pdf): angle, torques, port power")
    simulate.add_argument("--force", action="store_true", help="replace existing files")
    simulate.set_defaults(handler=cmd_simulate)
