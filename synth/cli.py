"""Command line: parse, call the library, print. Heavy packages load only when used.

Exit codes: 0 verified, 1 not verified (or no verified result), 2 bad input.
"""

from __future__ import annotations

import argparse
import difflib
import json
import math
import os
import sys

from .errors import InputError, SynthError


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (exit code 2, no usage dump)."""

    def error(self, message: str):
        raise InputError(f"{self.prog}: {message} (see '{self.prog} --help')")


def _parse_gains(text: str, base):
    from .model import Gains

    values = dict(base.as_dict()) if base is not None else {}
    for item in text.split(","):
        name, sep, value = item.partition("=")
        name = name.strip()
        if not sep:
            raise InputError(f"--gains item {item!r}: expected NAME=VALUE, e.g. K1=69480")
        if name not in ("K1", "B1", "K2", "B2"):
            hint = difflib.get_close_matches(name.upper(), ["K1", "B1", "K2", "B2"], n=1)
            raise InputError(f"--gains: unknown gain {name!r}"
                             + (f"; did you mean {hint[0]!r}?" if hint else
                                "; use K1, B1, K2, B2"))
        try:
            values[name] = float(value)
        except ValueError:
            raise InputError(f"--gains {name}={value!r}: not a number (SI: Nm/rad, Nm s/rad)"
                             ) from None
    missing = [k for k in ("K1", "B1", "K2", "B2") if k not in values]
    if missing:
        raise InputError(f"--gains: missing {', '.join(missing)} (the problem file has no gains)")
    return Gains(**values)


def resolve(args):
    """Problem file plus command-line overrides: (problem, design, requirements)."""
    from .model import DesignModel
    from .problem import Requirements, load_problem
    from .units import parse_angle, parse_frequency, parse_time

    problem = load_problem(args.problem)
    design = problem.design
    if args.delay is not None:
        design = DesignModel(parse_time(args.delay, "--delay"), design.filter_cutoff_rad_s)
    if args.filter is not None:
        cutoff = (None if args.filter.strip().lower() in ("none", "off")
                  else parse_frequency(args.filter, "--filter"))
        design = DesignModel(design.delay_s, cutoff)
    req = problem.requirements
    psi = req.psi_rad if args.psi is None else parse_angle(args.psi, "--psi")
    if getattr(args, "efficiency", None) is not None:
        if args.psi is not None:
            raise InputError("give --psi or --efficiency, not both")
        from .theory import psi_from_efficiency

        try:
            psi = psi_from_efficiency(float(args.efficiency))
        except ValueError:
            raise InputError(f"--efficiency {args.efficiency!r}: not a number in [-1, 1]"
                             ) from None
    margin = (req.phase_margin_deg if args.phase_margin is None
              else math.degrees(parse_angle(args.phase_margin, "--phase-margin")))
    certificate = args.certificate or req.certificate
    joint = (req.joint_margin if args.joint_margin is None
             else _parse_joint_margin(args.joint_margin, "--joint-margin"))
    requirements = Requirements(psi, margin, certificate, joint)
    return problem, design, requirements


def _parse_joint_margin(text: str, flag: str) -> float:
    from .problem import Requirements

    try:
        value = float(text)
    except ValueError:
        raise InputError(f"{flag} {text!r}: not a number (a disk radius around -1, e.g. "
                         "0.1)") from None
    return Requirements(joint_margin=value).joint_margin  # the range check


def _add_common(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("problem", nargs="?", default=None,
                        help="problem file (.toml) or result file (.json); default: the "
                             "bundled valkyrie problem (paper Table I)")
    parser.add_argument("--delay", help="input delay T, e.g. 1ms, 100us, 0.001 (s)")
    parser.add_argument("--filter", help="derivative-filter cutoff, e.g. 200Hz, 1256rad/s, none")
    parser.add_argument("--psi", help="phase allowance ψ, e.g. 0.3 (rad) or 17deg")
    parser.add_argument("--phase-margin", help="phase margin of L1 and L2, e.g. 30deg")
    parser.add_argument("--certificate", choices=("design", "theorem3", "passive"),
                        help="which ψ certificate must hold (default: the problem file's)")
    parser.add_argument("--joint-margin",
                        help="required min |1 + L3| of the joint loop, e.g. 0.1 (default: "
                             "the problem file's, else not required); keeps the joint damped")
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def _print_json(data: dict) -> None:
    from .verify import json_safe

    print(json.dumps(json_safe(data), indent=2, allow_nan=False))


def cmd_verify(args) -> int:
    from .report import format_verdict
    from .verify import verify

    problem, design, requirements = resolve(args)
    if args.gains is None and problem.gains is None:
        raise InputError(f"{problem.source}: has no [gains]; give --gains K1=...,B1=...,K2=...,"
                         "B2=...")
    gains = problem.gains if args.gains is None else _parse_gains(args.gains, problem.gains)
    verdict = verify(problem.plant, gains, design, requirements)
    if args.json:
        _print_json({"problem": problem.name, **verdict.to_dict()})
    else:
        print(format_verdict(verdict, f"synth verify: {problem.source}"))
    return 0 if verdict.verified else 1


def cmd_optimize(args) -> int:
    problem, design, requirements = resolve(args)
    if args.out:
        from .files import check_writable

        if not args.out.endswith(".json"):
            raise InputError(f"--out {args.out}: result files are JSON; use a .json name")
        check_writable(args.out, args.force)
    from .optimize import optimize
    from .report import format_verdict

    result = optimize(problem.plant, design, requirements, verbose=args.verbose)
    data = {"problem": problem.name, "problem_sha256": _sha256(problem.text),
            **result.to_dict()}
    if args.out and result.verdict is not None:
        from .files import json_text, write_atomic
        from .verify import json_safe

        # wall times stay out of the file: the same inputs give the same bytes
        stored = {k: v for k, v in data.items() if k != "verify_seconds"}
        stored["solver"] = {k: v for k, v in data["solver"].items() if k != "seconds"}
        write_atomic(args.out, json_text(json_safe(stored)), args.force)
    if args.json:
        _print_json(data)
    elif result.success:
        s = result.stats
        print(format_verdict(result.verdict, f"synth optimize: {problem.source}"))
        print(f"solver: IPOPT {s.status}, {s.iterations} iterations over {s.solves} solves "
              f"({s.starts} starts available), grid {s.grid_points} frequencies, "
              f"{s.exchange_rounds} exchange rounds, {s.seconds:.2f} s")
        print(polish_line(s))
        if result.certificate_frequency is not None:
            print(f"Theorem 3 certificate frequency wc = {result.certificate_frequency:.6g} rad/s")
    if not result.success:
        print(f"synth: no verified result: {result.diagnosis}", file=sys.stderr)
        return 1
    return 0


def polish_line(stats) -> str:
    """The polish's part of ``synth optimize``'s solver report (module polish)."""
    from .optimize import TIGHTEN

    line = (f"polish: back-off of alpha and psi on the grid {100 * TIGHTEN:g} % -> "
            f"{100 * stats.backoff:.2g} % ({stats.polish_steps} steps kept)")
    if stats.joint_disk:
        line += f", joint disk |1 + L3| >= {stats.joint_disk:.3g} on the grid"
    return line


def _sha256(text: str) -> str:
    import hashlib

    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def _check_out(path: str | None, force: bool, suffixes: tuple[str, ...], what: str) -> None:
    if path is None:
        return
    from .files import check_writable

    if not path.endswith(suffixes):
        raise InputError(f"{what} {path}: use a name ending in {' or '.join(suffixes)}")
    check_writable(path, force)


def cmd_sweep(args) -> int:
    import os

    from .sweep import UNITS, sweep, to_rows
    from .units import parse_angle, parse_frequency, parse_time

    problem, design, requirements = resolve(args)
    parameter = args.parameter.replace("-", "_")
    parse = {"psi": parse_angle, "delay": parse_time, "filter": parse_frequency,
             "joint_margin": _parse_joint_margin}[parameter]
    low, high = parse(args.start, "--from"), parse(args.stop, "--to")
    if args.steps < 2:
        raise InputError(f"--steps {args.steps}: a sweep needs at least 2 points")
    if parameter == "filter" and min(low, high) <= 0:
        raise InputError("filter sweep: cutoffs must be positive")
    _check_out(args.out, args.force, (".csv", ".json"), "--out")
    _check_out(args.plot, args.force, (".png", ".svg", ".pdf"), "--plot")
    import numpy as np

    values = np.linspace(low, high, args.steps)
    workers = args.workers or os.cpu_count() or 1
    points = sweep(problem.plant, design, requirements, parameter, values, workers,
                   args.scheduler, progress=sys.stderr.isatty())
    from .files import json_text, write_atomic
    from .verify import json_safe

    rows = to_rows(parameter, points)
    if args.out and args.out.endswith(".json"):
        key = parameter
        document = {"problem": problem.name, "problem_sha256": _sha256(problem.text),
                    "parameter": key, "unit": UNITS[key],
                    "points": [{key: p.value, **p.result} for p in points]}
        write_atomic(args.out, json_text(json_safe(document)), args.force)
    elif args.out:
        import csv
        import io

        buffer = io.StringIO()
        writer = csv.DictWriter(buffer, fieldnames=list(rows[0]), lineterminator="\n")
        writer.writeheader()
        writer.writerows(rows)
        write_atomic(args.out, buffer.getvalue(), args.force)
    if args.plot:
        from .plots import sweep_plot

        sweep_plot(parameter, points, problem, design, requirements, args.plot, args.force)
    if args.json:
        _print_json({"points": rows})
    else:
        label = f"{parameter} [{UNITS[parameter] or '-'}]"
        print(f"{label:<18}  stiffness ratio  stiffness [Nm/rad]  joint zeta  verified")
        for row in rows:
            shown = {key: row[key] if row["verified"] else math.nan
                     for key in ("stiffness_ratio", "stiffness_nm_per_rad",
                                 "joint_least_damping_ratio")}
            print(f"{next(iter(row.values())):<18.6g}  {shown['stiffness_ratio']:15.4f}  "
                  f"{shown['stiffness_nm_per_rad']:18.1f}  "
                  f"{shown['joint_least_damping_ratio'] or math.nan:10.4f}  "
                  f"{'yes' if row['verified'] else 'no'}")
    return 0 if all(r["verified"] for r in rows) else 1


def cmd_export(args) -> int:
    from .export import render, table_from_result
    from .files import write_atomic
    from .units import parse_frequency

    _check_out(args.out, args.force, ("",), "--out")
    try:
        with open(args.result, encoding="utf-8") as stream:
            data = json.load(stream)
    except FileNotFoundError:
        raise InputError(f"{args.result}: no such result file") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise InputError(f"{args.result}: not a JSON result file ({err})") from None
    if not isinstance(data, dict):
        raise InputError(f"{args.result}: not a synth result file")
    metadata, rows = table_from_result(data, args.result)
    rate = None
    if args.sample_rate is not None:
        rate = parse_frequency(args.sample_rate, "--sample-rate") / (2 * math.pi)
        if rate <= 0:
            raise InputError("--sample-rate must be positive, e.g. 1kHz")
    write_atomic(args.out, render(args.format, metadata, rows, rate), args.force)
    return 0


def cmd_schedule(args) -> int:
    import os

    import numpy as np

    from .schedule import schedule

    problem, design, requirements = resolve(args)
    low, sep, high = args.stiffness.partition(":")
    try:
        low_value, high_value = float(low), float(high if sep else low)
    except ValueError:
        raise InputError(f"--stiffness {args.stiffness!r}: expected LOW:HIGH in Nm/rad, "
                         "e.g. 1200:2800") from None
    if not 0 < low_value <= high_value:
        raise InputError(f"--stiffness {args.stiffness!r}: need 0 < LOW <= HIGH (Nm/rad)")
    if args.steps < 1:
        raise InputError(f"--steps {args.steps}: at least 1")
    _check_out(args.out, args.force, (".json",), "--out")
    targets = list(np.linspace(low_value, high_value, args.steps)) if sep else [low_value]
    best, results = schedule(problem.plant, design, requirements, targets,
                             args.workers or os.cpu_count() or 1)
    if not results:
        print(f"synth: no verified result: {best.get('diagnosis')}", file=sys.stderr)
        return 1
    points = [{"target_stiffness_nm_per_rad": t, **r} for t, r in zip(targets, results,
                                                                        strict=True)]
    if args.out:
        from .files import json_text, write_atomic
        from .verify import json_safe

        document = {"problem": problem.name, "problem_sha256": _sha256(problem.text),
                    "parameter": "stiffness", "unit": "Nm/rad",
                    "maximum_stiffness_nm_per_rad": best["stiffness_nm_per_rad"],
                    "points": points}
        write_atomic(args.out, json_text(json_safe(document)), args.force)
    if args.json:
        _print_json({"maximum_stiffness_nm_per_rad": best["stiffness_nm_per_rad"],
                     "points": points})
    else:
        print(f"maximum verified stiffness {best['stiffness_nm_per_rad']:.6g} Nm/rad "
              f"({best['stiffness_ratio']:.4f} x Ks)")
        print("target [Nm/rad]  guaranteed PM [deg]  min|1+L1|  min|1+L2|  verified")
        for point in points:
            ok = point.get("verified")
            pm = point["requirements"]["phase_margin_deg"] if ok else math.nan
            m = point.get("margins") or {}
            d1 = m.get("L1", {}).get("disk", math.nan) if ok else math.nan
            d2 = m.get("L2", {}).get("disk", math.nan) if ok else math.nan
            print(f"{point['target_stiffness_nm_per_rad']:15.6g}  {pm:19.1f}  {d1:9.4f}  "
                  f"{d2:9.4f}  {'yes' if ok else 'no: ' + point.get('diagnosis', '')}")
    return 0 if all(p.get("verified") for p in points) else 1


def cmd_plot(args) -> int:
    problem, design, requirements = resolve(args)
    if args.gains is None and problem.gains is None:
        raise InputError(f"{problem.source}: has no [gains]; give --gains")
    gains = problem.gains if args.gains is None else _parse_gains(args.gains, problem.gains)
    _check_out(args.out, args.force, (".png", ".svg", ".pdf"), "--out")
    from . import plots

    if args.kind == "bode":
        plots.bode_plot(problem.plant, gains, design, requirements.psi_rad, args.out, args.force)
    else:
        from .margins import required_disk_radius

        alpha = required_disk_radius(math.radians(requirements.phase_margin_deg))
        plots.nyquist_plot(problem.plant, gains, design, alpha, args.out, args.force)
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="synth", description="Verified FSF gain synthesis for series "
                     "elastic actuators (phase-relaxed passivity, Thomas et al.).")
    commands = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    verify = commands.add_parser("verify", help="verify a gain set (exact and certified checks)")
    _add_common(verify)
    verify.add_argument("--gains", help="K1=...,B1=...,K2=...,B2=... in Nm/rad and Nm s/rad "
                                        "(default: the problem file's)")
    verify.set_defaults(handler=cmd_verify)

    optimize = commands.add_parser("optimize", help="maximise the stiffness, verified")
    _add_common(optimize)
    optimize.add_argument("--efficiency", help="set ψ from Prop. 3's efficiency bound eta, "
                                               "e.g. 0.35 (instead of --psi)")
    optimize.add_argument("--out", help="write the result (JSON; synth verify reads it back)")
    optimize.add_argument("--force", action="store_true", help="replace an existing --out file")
    optimize.add_argument("--verbose", action="store_true", help="show IPOPT's iterations")
    optimize.set_defaults(handler=cmd_optimize)

    sweep = commands.add_parser("sweep", help="stiffness frontier against psi, delay, filter "
                                "or the joint-loop margin")
    sweep.add_argument("parameter", choices=("psi", "delay", "filter", "joint-margin"))
    _add_common(sweep)
    sweep.add_argument("--from", dest="start", required=True, help="first value (with units)")
    sweep.add_argument("--to", dest="stop", required=True, help="last value (with units)")
    sweep.add_argument("--steps", type=int, default=30, help="number of points (default 30)")
    sweep.add_argument("--workers", type=int, default=0,
                       help="processes (default: the number of cores)")
    sweep.add_argument("--scheduler", help="Dask distributed scheduler address")
    sweep.add_argument("--out", help="write the table (.csv or .json)")
    sweep.add_argument("--plot", help="plot the frontier (.png, .svg or .pdf)")
    sweep.add_argument("--force", action="store_true", help="replace existing files")
    sweep.set_defaults(handler=cmd_sweep)

    export = commands.add_parser("export", help="gain table for hardware from a result file")
    export.add_argument("result", help="a .json from synth optimize --out or synth sweep --out")
    export.add_argument("--format", required=True,
                        choices=("csv", "json", "yaml", "c-header", "ros2"))
    export.add_argument("--out", required=True, help="file to write")
    export.add_argument("--sample-rate", help="add Tustin derivative-filter coefficients, "
                                              "e.g. 1kHz")
    export.add_argument("--force", action="store_true", help="replace an existing file")
    export.set_defaults(handler=cmd_export)

    sched = commands.add_parser("schedule", help="gain schedule: largest margin per stiffness")
    _add_common(sched)
    sched.add_argument("--stiffness", required=True, help="LOW:HIGH target stiffness in Nm/rad")
    sched.add_argument("--steps", type=int, default=9, help="number of targets (default 9)")
    sched.add_argument("--workers", type=int, default=0,
                       help="processes (default: the number of cores)")
    sched.add_argument("--out", help="write the schedule (JSON; synth export reads it)")
    sched.add_argument("--force", action="store_true", help="replace an existing file")
    sched.set_defaults(handler=cmd_schedule)

    plot = commands.add_parser("plot", help="Bode (Fig. 3 style) or Nyquist plot of a design")
    plot.add_argument("kind", choices=("bode", "nyquist"))
    _add_common(plot)
    plot.add_argument("--gains", help="K1=...,B1=...,K2=...,B2=... (default: the file's)")
    plot.add_argument("--out", required=True, help="figure file (.png, .svg or .pdf)")
    plot.add_argument("--force", action="store_true", help="replace an existing file")
    plot.set_defaults(handler=cmd_plot)
    return parser


def main(argv: list[str] | None = None) -> int:
    try:
        args = build_parser().parse_args(argv)
        return args.handler(args)
    except (InputError, SynthError) as err:
        code = 2 if isinstance(err, InputError) else 1
        print(f"synth: error: {err}", file=sys.stderr)
        return code
    except KeyboardInterrupt:
        print("synth: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # the reader left (synth ... --json | head): not an error of ours
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0


if __name__ == "__main__":
    sys.exit(main())
