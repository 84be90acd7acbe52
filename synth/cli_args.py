"""Command-line arguments to library objects: the problem file plus overrides, the box, the
digital controller, the environment, the gains; shared by every command module (``cli``,
``cli_contact``), so none of them imports another's private helpers.
"""

from __future__ import annotations

import difflib
import json
import os

from .core.errors import InputError


def _parse_gains(text: str, base):
    from .core.model import Gains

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
    given = [name for name in ("K1", "B1", "K2", "B2")
             if name in {i.partition("=")[0].strip() for i in text.split(",")}]
    missing = [k for k in ("K1", "B1", "K2", "B2") if k not in given]
    if missing and base is None:
        raise InputError(f"--gains: missing {', '.join(missing)} (the problem file has no gains)")
    if missing:  # never mix typed gains with the file's silently
        stored = ",".join(f"{k}={values[k]:.10g}" for k in missing)
        raise InputError(f"--gains gives {', '.join(given)} only: give all four; the file's "
                         f"others are {stored}")
    return Gains(**values)


def resolve(args):
    """Problem file plus command-line overrides: (problem, design, requirements)."""
    from .case import design_with, requirements_with
    from .core.problem import load_problem

    problem = load_problem(args.problem)
    design = design_with(problem.design, args.delay, args.filter)
    requirements = requirements_with(problem.requirements, args.psi,
                                     getattr(args, "efficiency", None), args.phase_margin,
                                     args.certificate, args.joint_margin)
    return problem, design, requirements


def case_from(args):
    """The :class:`synth.case.Case` of a command's arguments (the flags it has)."""
    from .case import OVERRIDES, Case

    return Case.load(args.problem, **{k: getattr(args, k, None) for k in OVERRIDES})


def resolve_box(args, problem, design):
    """The uncertainty box: the problem file's ``[uncertainty]`` plus ``--uncertain`` items,
    around the nominal values in force (after ``--delay`` and ``--filter``)."""
    from .case import box_for

    return box_for(problem, design, getattr(args, "uncertain", []) or [])


def _parse_joint_margin(text: str, flag: str) -> float:
    from .case import parse_joint_margin

    return parse_joint_margin(text, flag)


def resolve_sampled(args, problem, design):
    """The digital controller (``--sample-rate`` etc. over ``[design]``), or None."""
    from .case import sampled_for

    return sampled_for(problem, design, args.sample_rate, args.compute_delay, args.velocity,
                       getattr(args, "filter", None) is not None)


def _digital_timing(args, problem) -> tuple[float, str | None]:
    """(computation delay [samples], velocity estimator or None for the default)."""
    from .case import digital_timing

    return digital_timing(problem, args.compute_delay, args.velocity,
                          getattr(args, "filter", None) is not None)


def workers_of(args) -> int:
    """``--workers``, checked (1 to 1024), 0 resolved to the number of cores."""
    if not 0 <= args.workers <= 1024:
        raise InputError(f"--workers {args.workers}: use 1 to 1024 (0: the number of cores)")
    return args.workers or os.cpu_count() or 1


def _sha256(text: str) -> str:
    import hashlib

    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def _print_json(data: dict) -> None:
    from .analysis.verify import json_safe

    print(json.dumps(json_safe(data), indent=2, allow_nan=False))


def _check_out(path: str | None, force: bool, suffixes: tuple[str, ...], what: str) -> None:
    if path is None:
        return
    from .outputs.files import check_writable

    if not path.endswith(suffixes):
        raise InputError(f"{what} {path}: use a name ending in {' or '.join(suffixes)}")
    check_writable(path, force)


def refuse_uncertain(args, command: str, instead: str) -> None:
    """One line (exit 2) instead of silently ignoring ``--uncertain`` in a command that
    works on the nominal plant (a problem file's ``[uncertainty]`` is for the commands that
    use it: verify, optimize, sweep uncertainty, plot)."""
    if getattr(args, "uncertain", None):
        raise InputError(f"synth {command} works on the nominal plant, not on a box: drop "
                         f"--uncertain; {instead}")


def environment_from(args, problem):
    """``--environment`` if given, else the problem file's ``[environment]`` (or None)."""
    from .case import environment_for

    return environment_for(problem, getattr(args, "environment", None))
