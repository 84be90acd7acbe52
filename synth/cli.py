"""Command line: parse, call the library, print. Heavy packages load only when used.

Exit codes (RELIABILITY.md): 0 verified, 1 not verified (or inconclusive, or no verified
result, or a time limit reached), 2 bad input, 3 internal error (a bug: please report
it), 130 interrupted.
"""

from __future__ import annotations

import argparse
import difflib
import json
import math
import os
import sys

from .cli_args import (
    _check_out,
    _parse_gains,
    _print_json,
    _sha256,
    environment_from,
    refuse_uncertain,
    resolve,
    resolve_box,
    resolve_sampled,
    workers_of,
)
from .core.errors import InputError, SynthError

VERIFY_TIME_LIMIT_S = 8.0  # default --time-limit of synth verify: answers within 10 s
ROBUST_TIME_LIMIT_S = 120.0  # the same with --uncertain (robust verification searches a box)
# default --time-limit of each command [s] (RELIABILITY.md); with --uncertain, ROBUST_LIMITS
TIME_LIMITS_S = {"verify": VERIFY_TIME_LIMIT_S, "contact": 7.0, "simulate": 20.0, "plot": 30.0,
                 "export": 60.0, "optimize": 600.0, "schedule": 900.0, "sweep": 3600.0,
                 "bound": 300.0, "bench": 600.0, "identify": 300.0, "new": 10.0,
                 "robot": 7200.0}
ROBUST_LIMITS_S = {"verify": ROBUST_TIME_LIMIT_S, "optimize": 1800.0, "plot": 60.0,
                   "bound": 900.0, "export": ROBUST_TIME_LIMIT_S}
POSE_SCHEDULE_LIMIT_S = 3600.0  # synth schedule --over: many robust designs
EXIT_INTERNAL_ERROR = 3

EXAMPLES = {
    "verify": ["synth verify", "synth verify r.json --sample-rate 2kHz",
               "synth verify --gains K1=69480,B1=239,K2=-1180,B2=1.5 --delay 1ms",
               "synth verify r.json --uncertain Jj=±10% --uncertain delay=0.9ms:1.1ms"],
    "optimize": ["synth optimize --psi 0.3 --delay 1ms --out r.json",
                 "synth optimize --psi 0.3 --delay 1ms --joint-margin 0.1",
                 "synth optimize --sample-rate 2kHz --delay 1ms"],
    "sweep": ["synth sweep delay --from 0.1ms --to 2ms --steps 10 --out s.csv",
              "synth sweep filter --from 50Hz --to 500Hz --steps 8",
              "synth sweep uncertainty --param Jj --from 0% --to 50% --steps 6",
              "synth sweep sample-rate --from 1kHz --to 4kHz --steps 4 --uncertain Jj=±5%"],
    "export": ["synth export r.json --format c-header --out gains.h",
               "synth export r.json --format ros2 --out gains.yaml --sample-rate 2kHz"],
    "schedule": ["synth schedule --stiffness 1200:2800 --steps 5 --out sched.json",
                 "synth schedule --over Jj=0.15:1.2 --target-loss 5% --out pose.json "
                 "--plot pose.png"],
    "plot": ["synth plot bode r.json --out bode.png",
             "synth plot nyquist r.json --out nyquist.svg --uncertain Ks=±10%"],
    "contact": ["synth contact r.json --out map.png",
                "synth contact r.json --mass 0:0.5 --at-stiffness 5000,20000"],
    "simulate": ["synth simulate r.json --scenario weight --load 10Nm",
                 "synth simulate r.json --scenario contact --wall stiffness=5000,damping=2",
                 "synth simulate r.json --sample-rate 2kHz --friction 1.5Nm --encoder 1e-4rad"],
    "bound": ["synth bound --psi 0.3 --delay 1ms",
              "synth bound --psi 0.3 --delay 1ms --sample-rate 2kHz --json"],
    "bench": ["synth bench --experiment clamped,free --repeats 3 --out records/"],
    "identify": ["synth identify records/*.csv --out actuator.toml --plot fit.png"],
    "robot": ["synth robot problems/robot_example.toml --out build/",
              "synth robot leg.toml --out build/ --scheduler tcp://10.0.0.5:8786"],
    "new": ["synth new --rotor-inertia 3.2e-6 --gear-ratio 160 --motor-damping 7e-4 \\",
            "    --spring-rate 1180 --link-inertia 0.15:0.6 --controller-rate 2kHz --out a.toml"],
}


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (exit code 2, no usage dump) and did-you-mean hints
    for mistyped options and commands."""

    argv: list[str] | None = None  # the command line being parsed (for the hints)
    commands: dict[str, argparse.ArgumentParser] | None = None

    def error(self, message: str):
        raise InputError(f"{message}{self._hint(message)} (see '{self._help_for()} --help')")

    def _help_for(self) -> str:
        sub = self._subcommand()
        return sub.prog if sub is not None else self.prog

    def _subcommand(self) -> argparse.ArgumentParser | None:
        if not self.commands:
            return None
        return next((self.commands[a] for a in self.argv or [] if a in self.commands), None)

    def _hint(self, message: str) -> str:
        import re

        choice = re.search(r"invalid choice: '([^']*)' \(choose from (.*)\)", message)
        if choice:
            options = re.findall(r"'([^']*)'", choice.group(2))
            close = difflib.get_close_matches(choice.group(1), options, n=1, cutoff=0.6)
            return f"; did you mean {close[0]!r}?" if close else ""
        unknown = re.match(r"unrecognized arguments: (.*)", message)
        if unknown:
            parser = self._subcommand() or self
            known = [o for action in parser._actions for o in action.option_strings]
            for word in unknown.group(1).split():
                if word.startswith("-"):
                    close = difflib.get_close_matches(word.partition("=")[0], known, n=1,
                                                      cutoff=0.6)
                    if close:
                        return f"; did you mean {close[0]!r}?"
        return ""


def _no_empty_values(args, command_parser) -> None:
    """argparse reads ``--joint-margin=--`` as an empty list (and ``--uncertain=--`` as a
    list in the list): one line instead of a crash. An option whose default is a list
    (``--uncertain``) may be empty."""
    for name, value in vars(args).items():
        items = value if isinstance(value, list) else [value]
        empty = (isinstance(value, list) and not value
                 and not isinstance(command_parser.get_default(name), list))
        if empty or any(isinstance(item, list) for item in items):
            raise InputError(f"--{name.replace('_', '-')}: '--' is not a value (write the "
                             "value after the option, e.g. --delay=1ms)")


def _space_before_unit(argv: list[str]) -> None:
    """Refuse ``--delay 1 ms`` (argparse would take ``ms`` as a stray argument): one line
    saying ``write 1ms``."""
    import re

    from .core.units import UNIT_TABLE

    units = {u.lower() for row in UNIT_TABLE for u in row[1].replace("(", " ").replace(
        ")", " ").split()} | {"nms/rad", "s/rad", "m^2", "kg"}
    number = re.compile(r"^[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?$")
    for i in range(1, len(argv)):
        word, before = argv[i], argv[i - 1]
        if word.lower() not in units:
            continue
        flag, value = (before.partition("=")[0], before.partition("=")[2]) if (
            before.startswith("--") and "=" in before) else (argv[i - 2] if i >= 2 else "",
                                                             before)
        if flag.startswith("-") and number.match(value):
            raise InputError(f"{flag} {value} {word}: write {value}{word} (no space between "
                             "the number and its unit)")


def _add_digital(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--sample-rate", help="digital loop rate, e.g. 1kHz (a bare number is "
                                              "Hz): adds the exact sampled-data verdict")
    parser.add_argument("--compute-delay", help="samples from sampling to the torque update "
                                                "(fractional allowed; default 1)")
    parser.add_argument("--velocity", help="velocity estimator: backward | tustin | filtered "
                                           "(default backward, filtered with --filter)")


def _add_common(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("problem", nargs="?", default=None,
                        help="problem file (.toml) or result file (.json); default: the "
                             "bundled valkyrie problem (paper Table I)")
    parser.add_argument("--delay", help="input delay T, e.g. 1ms, 100us, 0.001 (s)")
    parser.add_argument("--filter", help="derivative-filter cutoff, e.g. 200Hz, 1256rad/s, none "
                                         "(write the unit: a bare number is refused)")
    parser.add_argument("--psi", help="phase allowance ψ, e.g. 0.3 (rad) or 17deg")
    parser.add_argument("--phase-margin", help="phase margin of L1 and L2, e.g. 30deg (write "
                                               "the unit: a bare number is refused)")
    parser.add_argument("--certificate", choices=("design", "theorem3", "passive"),
                        help="which ψ certificate must hold (default: the problem file's)")
    parser.add_argument("--joint-margin",
                        help="required min |1 + L3| of the joint loop, e.g. 0.1 (default: "
                             "the problem file's, else not required); keeps the joint damped")
    parser.add_argument("--uncertain", action="append", default=[], metavar="NAME=RANGE",
                        help="an uncertain parameter, repeatable: NAME=LO:HI or NAME=±P%% with "
                             "NAME one of Jm Bm Ks Jj delay filter, e.g. Jj=0.15:0.6, "
                             "Ks=±10%%, delay=0.5ms:1.2ms (adds to the file's [uncertainty])")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--wide", action="store_true",
                        help="print tables with their full rows (default: wrapped to 100 columns)")
    _add_time_limit(parser)


def _add_time_limit(parser: argparse.ArgumentParser) -> None:
    command = parser.prog.split()[-1]
    default = f"{TIME_LIMITS_S[command]:g} s"
    if command in ROBUST_LIMITS_S:
        default += f", {ROBUST_LIMITS_S[command]:g} s with --uncertain"
    parser.add_argument("--time-limit", default=None,
                        help=f"wall-clock limit, e.g. 30s, 2.5 (s) or none (default: {default}); "
                             "what could not finish is reported as inconclusive or one line, "
                             "exit 1")


def _file_has_box(path: str | None) -> bool:
    """Whether a problem file has an ``[uncertainty]`` table or a result file a stored box
    (robust verification then gets the robust default time limit); any unreadable file is
    left to the loader's one-line error."""
    if not path:
        return False
    try:
        import json
        import tomllib
        from pathlib import Path

        text = Path(path).read_text(encoding="utf-8")
        data = json.loads(text) if str(path).endswith(".json") else tomllib.loads(text)
        return isinstance(data, dict) and bool(
            data.get("uncertainty") or (data.get("robust") or {}).get("uncertainty"))
    except (OSError, ValueError, UnicodeDecodeError, AttributeError):
        return False


def _time_limit_s(args) -> float | None:
    """Seconds of ``--time-limit`` (None: no limit); the default is the command's
    :data:`TIME_LIMITS_S` (:data:`ROBUST_LIMITS_S` with ``--uncertain``)."""
    text = getattr(args, "time_limit", None)
    if text is None:
        robust = getattr(args, "uncertain", None) or (
            args.command == "verify" and _file_has_box(getattr(args, "problem", None))) or (
            args.command == "export" and _file_has_box(getattr(args, "result", None)))
        if robust and args.command in ROBUST_LIMITS_S:
            return ROBUST_LIMITS_S[args.command]
        if args.command == "schedule" and getattr(args, "over", None) is not None:
            return POSE_SCHEDULE_LIMIT_S
        return TIME_LIMITS_S.get(args.command)
    if text.strip().lower() in ("none", "off", "inf"):
        return None
    from .core.units import parse_time

    seconds = parse_time(text, "--time-limit")
    if not seconds > 0:
        raise InputError(f"--time-limit {text!r}: must be positive (or none)")
    return seconds


def _readiness(problem, verdict, design, requirements, digital=None, sampled=None, box=None,
               environment=None, margins=None, robust=None, result_file=None,
               estimate_box=True):
    """The hardware-readiness summary of a verdict (synth.analysis.readiness), with the price
    of the remedies of a ``fragile`` one estimated (synth.synthesis.readiness_price; the box
    remedy's estimate, a few seconds, only where ``estimate_box``: not in ``verify``)."""
    from .analysis.readiness import readiness_of

    result = readiness_of(verdict, problem.readiness, digital, box or None, environment,
                          margins, robust)
    if result_file:
        result.result_file = str(result_file)
    if result.remedies:
        from .synthesis.readiness_price import price_remedies

        price_remedies(result, problem.plant, design, requirements, sampled, box or None,
                       estimate_box)
    return result


def _wide(args) -> None:
    """``--wide`` for this command's tables (each command sets it: main() may run again)."""
    from .outputs.report import set_wide

    set_wide(bool(getattr(args, "wide", False)))


def cmd_verify(args) -> int:
    from .analysis.verify import verify
    from .core.budget import BudgetExceeded
    from .outputs.report import format_verdict

    workers = workers_of(args)
    problem, design, requirements = resolve(args)
    if args.gains is None and problem.gains is None:
        raise InputError(f"{problem.source}: has no [gains]; give --gains K1=...,B1=...,K2=...,"
                         "B2=...")
    gains = problem.gains if args.gains is None else _parse_gains(args.gains, problem.gains)
    box = resolve_box(args, problem, design)
    sampled = resolve_sampled(args, problem, design)
    if box and sampled is not None:  # a member the firmware cannot run: exit 2 up front
        from .analysis.robust_digital import check_box

        check_box(box.with_width(), sampled, problem.plant, design)
    if args.cross_check and sampled is None:
        raise InputError("--cross-check needs --sample-rate (e.g. 2kHz)")

    environment = environment_from(args, problem)
    # a digital controller is judged as synth optimize --sample-rate judges it (the rule of
    # synth.analysis.digital.sampled_verdict): the continuous model at the equivalent delay
    # T_eq keeps its sampling-independent checks, its design-model checks are shown but
    # superseded by the exact sampled-data checks
    verdict = verify(problem.plant, gains,
                     design if sampled is None else sampled.continuous_equivalent(),
                     requirements, environment=environment)
    from .analysis.parameter_margins import MARGIN_NAMES
    from .analysis.verdict_margins import of_verdict
    from .outputs.report import format_parameter_margins, format_robust

    margins = of_verdict(verdict, search=MARGIN_NAMES if args.search_margins else (),
                         environment=environment)
    robust = digital = None
    continuous = verdict
    if box:
        from .analysis.robust import verify_robust

        robust = verify_robust(problem.plant, gains, design, requirements, box,
                               environment=environment_from(args, problem))
    robust_digital = None
    if sampled is not None:
        from .analysis.digital import sampled_verdict, verify_digital

        digital = verify_digital(problem.plant, gains, sampled, requirements)
        verdict = sampled_verdict(continuous, digital, design)
        if box:
            from .analysis.robust_digital import verify_robust_digital

            robust_digital = verify_robust_digital(problem.plant, gains, design, requirements,
                                                   box, sampled, workers=workers)
    cross_check = skipped = None
    if args.cross_check:
        from .outputs.psi_cross_check import cross_check_psi

        try:
            cross_check = cross_check_psi(problem.plant, gains, sampled, digital.data)
            digital.data["psi_cross_check"] = cross_check.to_dict()
        except (InputError, BudgetExceeded) as err:  # nothing to measure, or no time left:
            # the verdict still stands
            skipped = f"ψ cross-check skipped: {err}"
            digital.data["psi_cross_check"] = {"skipped": str(err)}
    measured = None
    if getattr(args, "measured", None):
        from .cli_identify import measured_check

        measured = measured_check(args, problem, gains, design, requirements, sampled, verdict,
                                  digital)
    # the box's verdict the grade reads: the digital one where it is run and fails
    box_verdict = robust_digital if robust_digital is not None and not (
        robust_digital.verified) else robust
    readiness = _readiness(problem, verdict, design, requirements,
                           digital.to_dict() if digital else None, sampled, box, environment,
                           margins, box_verdict.to_dict() if box_verdict else None,
                           result_file=args.problem if str(args.problem or "").endswith(
                               ".json") else None, estimate_box=False)
    if args.json:
        _print_json({"problem": problem.name, **verdict.to_dict(),
                     "readiness": readiness.to_dict(),
                     "parameter_margins": {k: m.to_dict() for k, m in margins.items()},
                     **({"robust": robust.to_dict()} if robust else {}),
                     **({"digital": digital.to_dict()} if digital else {}),
                     **({"robust_digital": robust_digital.to_dict()} if robust_digital
                        else {}),
                     **({"measured": measured[0].to_dict()} if measured else {})})
    else:
        _wide(args)
        print(format_verdict(verdict, f"synth verify: {problem.source}", readiness, digital))
        if digital is not None:
            from .outputs.report import format_digital

            print("\n" + format_digital(continuous, digital, checks=False))
        if cross_check is not None:
            from .outputs.psi_cross_check import format_cross_check
            from .outputs.report import fit

            print("\n" + fit(format_cross_check(cross_check)))
        if skipped:
            from .outputs.report import fill

            print("\n" + fill(f"note: {skipped}"))
        print()
        print(format_parameter_margins(margins))
        if robust:
            print()
            print(format_robust(robust))
        if robust_digital:
            from .outputs.report import format_robust_side_by_side

            print()
            print(format_robust(robust_digital))
            print()
            print(format_robust_side_by_side(robust, robust_digital))
        if measured:
            print("\n" + measured[1])
    passed = verdict.verified and (robust is None or robust.verified)
    passed = passed and (robust_digital is None or robust_digital.verified)
    if measured and measured[0].psi_pooled_rad > requirements.psi_rad:
        return 1  # the data need more ψ than allowed
    return 0 if passed else 1


def cmd_optimize(args) -> int:
    workers = workers_of(args)
    problem, design, requirements = resolve(args)
    if args.out:
        from .outputs.files import check_writable

        if not args.out.endswith(".json"):
            raise InputError(f"--out {args.out}: result files are JSON; use a .json name")
        check_writable(args.out, args.force)
    from .outputs.report import format_verdict

    sampled = resolve_sampled(args, problem, design)
    box = resolve_box(args, problem, design)
    if box and sampled is not None and getattr(args, "bound", False):
        raise InputError("--bound with --uncertain and --sample-rate: the robust digital "
                         "upper bound is not computed yet; leave out --bound")
    if box:
        from .synthesis.robust_optimize import optimize_robust

        result = optimize_robust(problem.plant, design, requirements, box, verbose=args.verbose,
                                 sampled=sampled, workers=workers)
    else:
        from .synthesis.optimize import optimize

        result = optimize(problem.plant, design, requirements, verbose=args.verbose,
                          sampled=sampled)
    data = {"problem": problem.name, "problem_sha256": _sha256(problem.text),
            **result.to_dict()}
    readiness = None
    if result.success:
        robust_data = result.robust.to_dict() if box and result.robust is not None else None
        readiness = _readiness(problem, result.verdict, design, requirements,
                               result.verdict.data.get("digital"), sampled, box,
                               robust=robust_data, result_file=getattr(args, "out", None))
        data["readiness"] = readiness.to_dict()
    bound = None
    if getattr(args, "bound", False) and result.success:
        from .cli_bound import compute_bound, robust_bound_inputs

        bound = compute_bound(problem.plant, design, requirements, result.gains,
                              **robust_bound_inputs(problem.plant, design, requirements, box),
                              sampled=sampled)
        data["bound"] = bound.to_dict()
    if args.out and result.verdict is not None:
        from .case import result_document
        from .outputs.files import json_text, write_atomic

        # wall times stay out of the file: the same inputs give the same bytes
        write_atomic(args.out, json_text(result_document(problem, result)), args.force)
    if args.json:
        _print_json(data)
    elif result.success:
        s = result.stats
        _wide(args)
        print(format_verdict(result.verdict, f"synth optimize: {problem.source}", readiness))
        from .outputs.report import fill

        print(fill(f"solver: IPOPT {s.status}, {s.iterations} iterations over {s.solves} solves "
                   f"({s.starts} starts available), grid {s.grid_points} frequencies, "
                   f"{s.exchange_rounds} exchange rounds, {s.seconds:.2f} s"))
        if s.backoff is not None:  # polished (continuous, digital or robust optimisation)
            print(fill(polish_line(s)))
        if result.certificate_frequency is not None:
            print(f"Theorem 3 certificate frequency wc = {result.certificate_frequency:.6g} rad/s")
        if box:
            from .outputs.report import format_robust

            print(format_robust(result.robust))
            if result.robust_digital is not None:
                from .outputs.report import format_robust_side_by_side

                print()
                print(format_robust(result.robust_digital))
                print()
                print(format_robust_side_by_side(result.robust, result.robust_digital))
            print(fill(f"robust synthesis: {result.robust.status} over {box.describe()}; "
                       f"{s.scenarios} scenarios, {s.scenario_rounds} scenario rounds"))
        if bound is not None:
            from .cli_bound import bound_lines

            print("\n".join(bound_lines(bound, returned=False)))
    elif box and result.robust is not None:  # which parameter corner breaks what
        from .outputs.report import format_robust

        print(format_robust(result.robust))
        if getattr(result, "robust_digital", None) is not None:
            print()
            print(format_robust(result.robust_digital))
    if not result.success:
        print(f"synth: no verified result: {result.diagnosis}", file=sys.stderr)
        return 1
    return 0


def polish_line(stats) -> str:
    """The polish's part of ``synth optimize``'s solver report (module polish)."""
    from .synthesis.optimize import TIGHTEN

    line = (f"polish: back-off of alpha and psi on the grid {100 * TIGHTEN:g} % -> "
            f"{100 * stats.backoff:.2g} % ({stats.polish_steps} steps kept)")
    if stats.joint_disk:
        line += f", joint disk |1 + L3| >= {stats.joint_disk:.3g} on the grid"
    return line


def cmd_sweep(args) -> int:
    from .cli_sweep import cmd_sweep as run  # module cli_sweep: the sweeps' orchestration

    return run(args)


def cmd_export(args) -> int:
    from .case import export_table
    from .outputs.export import render
    from .outputs.files import write_atomic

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
    if args.joint is not None and args.format != "ros2":
        raise InputError("--joint names the joints of --format ros2 only")
    sampled_for = None
    if args.sample_rate is not None:
        from .core.model import DesignModel
        from .core.units import parse_time

        transport = None if args.delay is None else parse_time(args.delay, "--delay")

        def sampled_for(problem):
            design = problem.design if transport is None else DesignModel(
                transport, problem.design.filter_cutoff_rad_s)
            return resolve_sampled(args, problem, design)
    elif args.compute_delay is not None or args.velocity is not None or args.delay is not None:
        raise InputError("--compute-delay, --velocity and --delay need --sample-rate")
    # every design re-verified from its gains (a stale or edited file is refused, exit 1)
    metadata, rows = export_table(data, args.result, sampled_for)
    joints = None
    if args.format == "ros2":
        from .outputs.ros2_control import joint_names

        joints = joint_names(args.joint, metadata["designs"])
    write_atomic(args.out, render(args.format, metadata, rows, joints=joints), args.force)
    from .outputs.export import fragile_designs

    grades = ", ".join(g["grade"] for g in metadata["readiness"])
    print(f"synth export: wrote {args.out} ({args.format}: {len(metadata['readiness'])} "
          f"design(s), readiness {grades})")
    fragile = fragile_designs(metadata)
    if fragile:
        print(f"synth: warning: {args.out}: design(s) {', '.join(map(str, fragile))} graded "
              "fragile (close to failing on the actuator); its header says why",
              file=sys.stderr)
    return 0


def cmd_schedule(args) -> int:

    import numpy as np

    from .synthesis.schedule import MAXIMUM_NOTE, schedule

    if args.over is not None:
        if args.stiffness is not None:
            raise InputError("--over (pose schedule) and --stiffness (stiffness schedule) "
                             "are two kinds of schedule: give one")
        return cmd_pose_schedule(args)
    if args.cells is not None or args.target_loss is not None or args.plot is not None:
        raise InputError("--cells, --target-loss and --plot belong to the pose schedule: "
                         "give --over Jj=LO:HI")
    if (args.sample_rate, args.compute_delay, args.velocity) != (None, None, None):
        raise InputError("--sample-rate belongs to the pose schedule (--over Jj=LO:HI); the "
                         "stiffness schedule is continuous: verify a point at a rate with "
                         "'synth verify --sample-rate'")
    if args.stiffness is None:
        raise InputError("synth schedule needs --stiffness LOW:HIGH (a stiffness schedule) or "
                         "--over Jj=LO:HI (a pose schedule)")
    problem, design, requirements = resolve(args)
    refuse_uncertain(args, "schedule", "for one gain set robust over a box use "
                     "'synth optimize --uncertain'")
    low, sep, high = args.stiffness.partition(":")
    try:
        low_value, high_value = float(low), float(high if sep else low)
    except ValueError:
        raise InputError(f"--stiffness {args.stiffness!r}: expected LOW:HIGH in Nm/rad, "
                         "e.g. 1200:2800") from None
    if not 0 < low_value <= high_value < math.inf:
        raise InputError(f"--stiffness {args.stiffness!r}: need 0 < LOW <= HIGH (Nm/rad), "
                         "finite")
    workers = workers_of(args)
    if args.steps < 1:
        raise InputError(f"--steps {args.steps}: at least 1")
    _check_out(args.out, args.force, (".json",), "--out")
    targets = list(np.linspace(low_value, high_value, args.steps)) if sep else [low_value]
    best, results = schedule(problem.plant, design, requirements, targets, workers)
    if not results:
        print(f"synth: no verified result: {best.get('diagnosis')}", file=sys.stderr)
        return 1
    points = [{"target_stiffness_nm_per_rad": t, **r} for t, r in zip(targets, results,
                                                                        strict=True)]
    if args.out:
        from .analysis.verify import json_safe
        from .outputs.files import json_text, write_atomic

        document = {"problem": problem.name, "problem_sha256": _sha256(problem.text),
                    "parameter": "stiffness", "unit": "Nm/rad",
                    "maximum_stiffness_nm_per_rad": best["stiffness_nm_per_rad"],
                    "maximum_note": MAXIMUM_NOTE, "points": points}
        write_atomic(args.out, json_text(json_safe(document)), args.force)
    if args.json:
        _print_json({"maximum_stiffness_nm_per_rad": best["stiffness_nm_per_rad"],
                     "maximum_note": MAXIMUM_NOTE, "points": points})
    else:
        print(f"maximum verified stiffness {best['stiffness_nm_per_rad']:.6g} Nm/rad "
              f"({best['stiffness_ratio']:.4f} x Ks)")
        import textwrap

        print(textwrap.fill(f"note: {MAXIMUM_NOTE}", 100, break_on_hyphens=False))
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


def parse_over(text: str, plant, design) -> tuple[str, float, float]:
    """``--over NAME=LO:HI`` (a plant parameter; LO:HI or ±P% of its nominal value)."""
    from .core.schedule_table import PARAMETER_UNITS
    from .core.uncertainty import canonical_name, nominal_values, parse_range

    raw, sep, rest = str(text).partition("=")
    if not sep:
        raise InputError(f"--over {text!r}: expected NAME=LO:HI, e.g. Jj=0.15:1.2 (kg m^2)")
    name = canonical_name(raw.strip(), "--over")
    if name not in PARAMETER_UNITS:
        raise InputError(f"--over {name}: a schedule runs over a plant parameter "
                         f"({', '.join(PARAMETER_UNITS)}), not {name}")
    low, high = parse_range(name, rest, nominal_values(plant, design)[name], f"--over {text}")
    if not 0 < low < high:
        raise InputError(f"--over {text}: need 0 < LO < HI ({PARAMETER_UNITS[name]}), "
                         "a non-empty range")
    return name, low, high


def parse_loss(text: str) -> float:
    """``--target-loss 2%`` or ``0.02``: a fraction in (0, 1)."""
    raw = str(text).strip()
    try:
        value = float(raw[:-1]) / 100 if raw.endswith("%") else float(raw)
    except ValueError:
        raise InputError(f"--target-loss {text!r}: expected a percentage, e.g. 2%") from None
    if not 0 < value < 1:
        raise InputError(f"--target-loss {text!r}: must be between 0 and 100 %")
    return value


def cmd_pose_schedule(args) -> int:
    """``synth schedule --over Jj=LO:HI``: the pose schedule (docs/theory.md §15)."""

    problem, design, requirements = resolve(args)
    over = parse_over(args.over, problem.plant, design)
    target = parse_loss(args.target_loss) if args.target_loss is not None else None
    if args.cells is not None and not 1 <= args.cells <= 64:
        raise InputError(f"--cells {args.cells}: use 1 to 64")
    workers = workers_of(args)
    _check_out(args.out, args.force, (".json",), "--out")
    _check_out(args.plot, args.force, (".png", ".svg", ".pdf"), "--plot")
    if design.is_nominal:
        raise InputError("synth schedule --over needs a delay or a derivative filter: the "
                         "nominal model alone puts no upper bound on the gains; give --delay "
                         "or --filter")
    box = resolve_box(args, problem, design)
    sampled = resolve_sampled(args, problem, design)
    from .synthesis.pose_schedule import pose_schedule

    def progress(line):
        if sys.stderr.isatty():
            print(f"synth schedule: {line}", file=sys.stderr)

    result = pose_schedule(problem.plant, design, requirements, box, over, cells=args.cells,
                           target_loss=target, workers=workers,
                           progress=progress, sampled=sampled)
    name, unit = result.parameter, result.unit
    document = {"problem": problem.name, "problem_sha256": _sha256(problem.text),
                **result.to_dict()}
    if args.plot:
        from .outputs.plots import pose_schedule_plot

        pose_schedule_plot(result, args.plot, args.force)
    if args.out and result.verified:
        from .analysis.verify import json_safe
        from .outputs.files import json_text, write_atomic

        write_atomic(args.out, json_text(json_safe(document)), args.force)
    if args.json:
        _print_json(document)
    else:
        _print_pose_schedule(result)
    import textwrap

    for cell in result.failing_cells():
        line = (f"synth: cell {name} {cell.low:.4g}-{cell.high:.4g} {unit} {cell.status}: "
                f"{cell.reason or 'no reason recorded'}")
        print(textwrap.fill(line[:600], 100, subsequent_indent="  ", break_on_hyphens=False),
              file=sys.stderr)
    if args.out and not result.verified:
        print(f"synth: {args.out} not written: the schedule is {result.status} (only a "
              "verified schedule is exportable)", file=sys.stderr)
    return 0 if result.verified else 1


def _print_pose_schedule(result) -> None:
    name, unit = result.parameter, result.unit
    rest = ", ".join(f"{k} {v[0]:g}-{v[1]:g}" for k, v in result.uncertainty.items()) or "none"
    print(f"pose schedule over {name} {result.low:g}-{result.high:g} {unit} "
          f"({len(result.cells)} cell{'s' * (len(result.cells) != 1)}; other uncertainty: "
          f"{rest}): {result.status}")
    sampled = result.sampled
    if sampled is not None:
        import textwrap

        print(textwrap.fill(f"digital controller: {sampled.sample_rate_hz:g} Hz, compute "
                            f"delay {sampled.compute_delay_samples:g} sample(s), transport "
                            f"delay {sampled.delay_s * 1e3:g} ms, velocity {sampled.velocity}"
                            "; each cell verified digitally and continuously", 100,
                            subsequent_indent="  "))
    print(f"{'cell [' + unit + ']':<22}  {'status':<13}  {'stiffness at ends [Nm/rad]':<28}  "
          "worst loss")
    table = result.table
    for cell in result.cells:
        ends = "-"
        if table is not None:
            ends = f"{result.stiffness_at(cell.low):.6g} .. {result.stiffness_at(cell.high):.6g}"
        loss = f"{100 * cell.worst_loss:.2f} %" if cell.worst_loss is not None else "-"
        print(f"{cell.low:.4g}-{cell.high:.4g}".ljust(22) + f"  {cell.status:<13}  "
              f"{ends:<28}  {loss}")
    loss = result.worst_loss
    print("worst-case stiffness loss against the pointwise optimum: "
          + (f"{100 * loss:.2f} %" if loss is not None else "not available")
          + ("" if result.verified else " (the schedule is not verified)"))
    import textwrap

    print(textwrap.fill(f"  sampled: {result.loss_sampling}", 100, subsequent_indent="  "))
    robust = result.robust
    if robust.get("success"):
        print(f"single robust gain set over {name} {result.low:g}-{result.high:g} {unit}: "
              f"{robust['stiffness_nm_per_rad']:.6g} Nm/rad at every {name}")
    else:
        print(f"single robust gain set over the range: none verified "
              f"({robust.get('diagnosis', '')})"[:100])


def cmd_plot(args) -> int:
    problem, design, requirements = resolve(args)
    if args.gains is None and problem.gains is None:
        raise InputError(f"{problem.source}: has no [gains]; give --gains")
    gains = problem.gains if args.gains is None else _parse_gains(args.gains, problem.gains)
    _check_out(args.out, args.force, (".png", ".svg", ".pdf"), "--out")
    box = resolve_box(args, problem, design)
    family = [box.model_at(point, problem.plant, design) for point in plot_family(box)]
    from .outputs import plots

    title = plots.design_caption(problem.source, gains, design, requirements.psi_rad)
    if args.kind == "bode":
        plots.bode_plot(problem.plant, gains, design, requirements.psi_rad, args.out, args.force,
                        family, title=title)
    else:
        from .analysis.margins import required_disk_radius

        alpha = required_disk_radius(math.radians(requirements.phase_margin_deg))
        plots.nyquist_plot(problem.plant, gains, design, alpha, args.out, args.force, family,
                           title=title)
    return 0


PLOT_SAMPLES = 16  # Sobol points (a power of 2) of a box drawn by synth plot, besides its vertices


def plot_family(box) -> list[dict[str, float]]:
    """The box's points ``synth plot --uncertain`` draws: every vertex (at most 64, six
    parameters) and :data:`PLOT_SAMPLES` space-filling points (none for an empty box)."""
    return [*box.vertices(), *box.sample(PLOT_SAMPLES)] if box else []


def _version() -> str:
    from .core.version import version  # the package metadata, read once

    return version()


class _Version(argparse.Action):
    """``--version``: reads the package metadata only when asked (start-up stays light)."""

    def __init__(self, option_strings, dest=argparse.SUPPRESS, default=argparse.SUPPRESS,
                 help="show the version and exit"):
        super().__init__(option_strings, dest=dest, default=default, nargs=0, help=help)

    def __call__(self, parser, namespace, values, option_string=None):
        print(f"synth {_version()}")  # on stdout, as argparse's own version action
        parser.exit()


class _Commands(argparse._SubParsersAction):
    """Sub-commands with their examples as the help epilog (text kept as written)."""

    def add_parser(self, name, **kwargs):
        examples = "\n".join(f"  {line}" for line in EXAMPLES.get(name, []))
        kwargs.setdefault("epilog", "examples:\n" + examples + "\n\nunits and the rule for "
                          "bare numbers: synth --help" if examples else None)
        kwargs.setdefault("formatter_class", argparse.RawDescriptionHelpFormatter)
        return super().add_parser(name, **kwargs)


def build_parser() -> argparse.ArgumentParser:
    from .core.units import unit_table

    parser = _Parser(prog="synth", description="Verified FSF gain synthesis for series "
                     "elastic actuators (phase-relaxed passivity, Thomas et al.).",
                     formatter_class=argparse.RawDescriptionHelpFormatter,
                     epilog=unit_table() + "\n\nexamples:\n  synth optimize --psi 0.3 "
                     "--delay 1ms --out r.json\n  synth verify r.json\n  synth export r.json "
                     "--format c-header --out gains.h\n\nexit codes: 0 verified, 1 not "
                     "verified / inconclusive / time limit, 2 bad input, 3 a bug in synth")
    parser.add_argument("--version", action=_Version)
    parser.register("action", "parsers", _Commands)
    commands = parser.add_subparsers(dest="command", required=True, parser_class=_Parser,
                                     metavar="COMMAND")  # listed below: fits 100 columns
    parser.commands = commands.choices
    verify = commands.add_parser("verify", help="verify a gain set (exact and certified checks)")
    _add_common(verify)
    verify.add_argument("--gains", help="K1=...,B1=...,K2=...,B2=... in Nm/rad and Nm s/rad "
                                        "(default: the problem file's)")
    verify.add_argument("--search-margins", action="store_true",
                        help="also bisect each parameter's interval on which every required "
                             "check passes on the whole verifier (an independent confirmation "
                             "of the fast search shown by default; about 1 s per parameter)")
    verify.add_argument("--environment", help="check coupled stability with stiffness=…,"
                        "damping=…,mass=… (e.g. stiffness=5000Nm/rad,damping=2,mass=0.5)")
    _add_digital(verify)
    verify.add_argument("--cross-check", action="store_true",
                        help="with --sample-rate: measure the joint-port phase of the "
                             "sampled-data loop in time (synth simulate, about 1 s) against "
                             "the verdict's closed form and the equivalent-delay approximation")
    verify.add_argument("--workers", type=int, default=0,
                        help="with --uncertain and --sample-rate: processes for the box "
                             "certificate's cells (default: the number of cores)")
    verify.set_defaults(handler=cmd_verify)

    optimize = commands.add_parser("optimize", help="maximise the stiffness, verified")
    _add_common(optimize)
    optimize.add_argument("--efficiency", help="set ψ from Prop. 3's efficiency bound eta, "
                                               "e.g. 0.35 (instead of --psi)")
    optimize.add_argument("--out", help="write the result (JSON; synth verify reads it back)")
    optimize.add_argument("--force", action="store_true", help="replace an existing --out file")
    optimize.add_argument("--verbose", action="store_true", help="show IPOPT's iterations")
    _add_digital(optimize)
    optimize.add_argument("--workers", type=int, default=0,
                          help="with --uncertain and --sample-rate: processes for the box "
                               "certificate's cells and the scenarios' verdicts (default: "
                               "the number of cores)")
    optimize.set_defaults(handler=cmd_optimize)

    sweep = commands.add_parser("sweep", help="stiffness frontier against psi, delay, filter, "
                                "the joint-loop margin, the sample rate or an uncertainty range")
    sweep.add_argument("parameter", choices=("psi", "delay", "filter", "joint-margin",
                                             "sample-rate", "uncertainty"))
    _add_common(sweep)
    _add_digital(sweep)
    sweep.add_argument("--param", help="uncertainty sweep: the parameter whose range widens "
                                       "about its nominal value (Jm Bm Ks Jj delay filter); "
                                       "--from/--to are half-widths, e.g. 0 and 50%%")
    sweep.add_argument("--from", dest="start", required=True, help="first value (with units)")
    sweep.add_argument("--to", dest="stop", required=True, help="last value (with units)")
    sweep.add_argument("--steps", type=int, default=30, help="number of points (default 30)")
    sweep.add_argument("--workers", type=int, default=0,
                       help="processes (default: the number of cores)")
    sweep.add_argument("--scheduler", help="Dask distributed scheduler address")
    sweep.add_argument("--out", help="write the table (.csv or .json)")
    sweep.add_argument("--plot", help="plot the frontier (.png, .svg or .pdf)")
    sweep.add_argument("--force", action="store_true", help="replace existing files")
    sweep.add_argument("--resume", action="store_true",
                       help="continue the interrupted sweep whose --out file and checkpoint "
                            "(OUT.checkpoint.json) are given")
    sweep.set_defaults(handler=cmd_sweep)

    export = commands.add_parser("export", help="gain table for hardware from a result file")
    export.add_argument("result", help="a .json from synth optimize --out or synth sweep --out")
    export.add_argument("--format", required=True,
                        choices=("csv", "json", "yaml", "c-header", "ros2", "ros2-flat",
                                 "ros2-schema"),
                        help="ros2: the ros2_control layout (joints, gains: <joint>: {k1, "
                             "b1, k2, b2, ...}); ros2-schema: its generate_parameter_library "
                             "declaration; ros2-flat: one array per column")
    export.add_argument("--joint", help="ROS joint name(s) for --format ros2, one per design, "
                                        "comma-separated (default sea_joint)")
    export.add_argument("--out", required=True, help="file to write")
    _add_digital(export)
    export.add_argument("--delay", help="transport delay on top of the computation delay "
                                        "(default: the result's design delay), e.g. 0")
    export.add_argument("--force", action="store_true", help="replace an existing file")
    _add_time_limit(export)
    export.set_defaults(handler=cmd_export)

    sched = commands.add_parser("schedule", help="gain schedule: largest margin per stiffness "
                                "(--stiffness), or gains over the pose (--over Jj=LO:HI)")
    _add_common(sched)
    sched.add_argument("--stiffness", help="LOW:HIGH target stiffness in Nm/rad")
    sched.add_argument("--over", metavar="Jj=LO:HI",
                       help="pose schedule: gains tabulated against the joint inertia over "
                            "LO:HI kg m^2, verified between the breakpoints (e.g. Jj=0.15:1.2; "
                            "default time limit 3600 s)")
    sched.add_argument("--cells", type=int, help="pose schedule: exactly this many cells "
                                                 "(a failing cell is reported, exit 1)")
    sched.add_argument("--target-loss", help="pose schedule: split cells until the sampled "
                                             "stiffness loss is at most this, e.g. 2%%")
    sched.add_argument("--plot", help="pose schedule: stiffness against Jj (.png/.svg/.pdf)")
    sched.add_argument("--steps", type=int, default=9, help="number of targets (default 9)")
    sched.add_argument("--workers", type=int, default=0,
                       help="processes (default: the number of cores)")
    _add_digital(sched)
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

    from .cli_contact import add_commands

    add_commands(commands, _add_common)
    from . import cli_bound

    cli_bound.add_commands(commands, _add_common, _add_digital)
    optimize.add_argument("--bound", action="store_true", help="also compute the upper "
                          "bound (searched) and report optimum / bound (synth bound)")
    sweep.add_argument("--bound", action="store_true", help="also bound each point: the "
                       "band between the verified frontier and the upper bound (searched)")
    from . import cli_identify

    cli_identify.add_verify_measured(verify)
    cli_identify.add_commands(commands, _add_time_limit)
    from . import cli_robot

    cli_robot.add_commands(commands, _add_time_limit)
    return parser


def main(argv: list[str] | None = None) -> int:
    import warnings

    with warnings.catch_warnings():  # no numpy warning reaches the user: inside synth a
        warnings.simplefilter("error", RuntimeWarning)  # RuntimeWarning is an error
        return _main(argv)


def _main(argv: list[str] | None) -> int:
    from .core.budget import BudgetExceeded, time_limit

    try:
        parser = build_parser()
        parser.argv = list(sys.argv[1:] if argv is None else argv)
        for sub in parser.commands.values():
            sub.argv = parser.argv
        _space_before_unit(parser.argv)
        args = parser.parse_args(parser.argv)
        _no_empty_values(args, parser.commands.get(args.command, parser))
        if "synth.outputs.report" in sys.modules:  # main() may run again: no --wide left over
            _wide(args)
        with time_limit(_time_limit_s(args)):
            return args.handler(args)
    except BudgetExceeded as err:  # outside verify, which reports it as inconclusive
        hint = "" if "--time-limit" in str(err) else " (raise --time-limit, or see RELIABILITY.md)"
        print(f"synth: {err}; no result{hint}", file=sys.stderr)
        return 1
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
    except Exception as err:  # last resort: a bug in synth, never a traceback
        if os.environ.get("SYNTH_TRACEBACK"):
            raise
        return internal_error(err)


def internal_error(err: BaseException) -> int:
    """One line naming the failure and asking for a report; exit code 3."""
    text = " ".join(str(err).split())[:300]
    print(f"synth: internal error: {type(err).__name__}: {text} -- this is a bug in synth; "
          "please report it with the command line and input files (SYNTH_TRACEBACK=1 shows "
          "the traceback)", file=sys.stderr)
    return EXIT_INTERNAL_ERROR


if __name__ == "__main__":
    sys.exit(main())
