"""Command line: parse, call the library, print. Heavy packages load only when used.

Exit codes: 0 verified, 1 not verified (or no verified result), 2 bad input.
"""

from __future__ import annotations

import argparse
import difflib
import json
import math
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
    requirements = Requirements(psi, margin, certificate)
    return problem, design, requirements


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
    data = {"problem": problem.name, **result.to_dict()}
    if args.out and result.verdict is not None:
        from .files import json_text, write_atomic
        from .verify import json_safe

        write_atomic(args.out, json_text(json_safe({k: v for k, v in data.items()
                                                    if k != "verify_seconds"})), args.force)
    if args.json:
        _print_json(data)
    elif result.success:
        s = result.stats
        print(format_verdict(result.verdict, f"synth optimize: {problem.source}"))
        print(f"solver: IPOPT {s.status}, {s.iterations} iterations over {s.solves} solves "
              f"({s.starts} starts available), grid {s.grid_points} frequencies, "
              f"{s.exchange_rounds} exchange rounds, {s.seconds:.2f} s")
        if result.certificate_frequency is not None:
            print(f"Theorem 3 certificate frequency wc = {result.certificate_frequency:.6g} rad/s")
    if not result.success:
        print(f"synth: no verified result: {result.diagnosis}", file=sys.stderr)
        return 1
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


if __name__ == "__main__":
    sys.exit(main())
