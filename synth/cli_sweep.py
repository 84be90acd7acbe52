"""``synth sweep``: the verified frontier against one parameter (:mod:`synth.synthesis.
sweep`), the price of robustness (``sweep uncertainty``, :mod:`synth.synthesis.
robust_sweep`, continuous or at one sample rate) and the stiffness a faster loop buys
for an uncertain plant (``sweep sample-rate --uncertain``, docs/theory.md §12); their
tables, ``--out`` files, checkpoints (``--resume``) and plots.
"""

from __future__ import annotations

import math
import sys

from .cli_args import (
    _check_out,
    _digital_timing,
    _parse_joint_margin,
    _print_json,
    _sha256,
    resolve,
    resolve_box,
    resolve_sampled,
    workers_of,
)
from .core.errors import InputError


def cmd_sweep(args) -> int:
    from .core.units import parse_angle, parse_frequency, parse_rate_hz, parse_time
    from .outputs.sweep_table import sweep_rows as to_rows
    from .synthesis.sweep import chains_for, sweep

    problem, design, requirements = resolve(args)
    parameter = args.parameter.replace("-", "_")
    if parameter == "uncertainty":
        return _sweep_uncertainty(args, problem, design, requirements)
    if args.param is not None:
        raise InputError(f"--param is for 'synth sweep uncertainty', not '{args.parameter}'")
    box = resolve_box(args, problem, design) if args.uncertain or problem.uncertainty else None
    if box is not None and parameter != "sample_rate":
        raise InputError(f"synth sweep {args.parameter}: sweeps one plant; for a box use "
                         "'synth sweep uncertainty --param NAME', 'synth sweep sample-rate "
                         "--uncertain ...' or 'synth optimize --uncertain'")
    box = box or None  # a box of zero-width ranges only: one plant
    if box is not None and getattr(args, "bound", False):
        raise InputError("--bound with --uncertain: the robust digital upper bound is not "
                         "computed yet; leave out --bound")

    def parse_cutoff(text, what):
        return parse_frequency(text, what, bare=False)

    parse = {"psi": parse_angle, "delay": parse_time, "filter": parse_cutoff,
             "joint_margin": _parse_joint_margin, "sample_rate": parse_rate_hz}[parameter]
    sampled = resolve_sampled(args, problem, design) if parameter != "sample_rate" else None
    if parameter == "sample_rate":
        from .core.sampling import sampled_design

        if args.sample_rate is not None:
            raise InputError("sweep sample-rate: give the rates with --from/--to, not "
                             "--sample-rate")
        sampled = sampled_design(parse(args.start, "--from"), *_digital_timing(args, problem),
                                 design)
    low, high = parse(args.start, "--from"), parse(args.stop, "--to")
    _check_steps(args.steps)
    if parameter == "filter" and min(low, high) <= 0:
        raise InputError("filter sweep: cutoffs must be positive")
    workers = workers_of(args)
    if args.resume and not args.out:
        raise InputError("--resume needs the --out file of the interrupted sweep")
    import numpy as np

    values = [float(v) for v in np.linspace(low, high, args.steps)]
    checkpoint = _sweep_checkpoint(args, problem, design, requirements, parameter, values,
                                   chains_for(len(values), workers), sampled,
                                   {"uncertainty": box.to_dict()} if box else None)
    _check_out(args.plot, args.force, (".png", ".svg", ".pdf"), "--plot")

    def on_result(index: int, result: dict) -> None:  # checkpoint, and a valid partial file
        checkpoint.finished[index] = result
        checkpoint.save()
        finished = sorted(checkpoint.finished)
        _write_sweep_table(args.out, problem, parameter, [values[i] for i in finished],
                           [checkpoint.finished[i] for i in finished], complete=False,
                           box=box)

    common = {"progress": sys.stderr.isatty(),
              "finished": checkpoint.finished if checkpoint else None,
              "on_result": on_result if checkpoint else None,
              "chains": checkpoint.chains if checkpoint else None}
    if box is not None:
        from .synthesis.robust_sweep import sweep_sample_rate_box

        def run():
            return sweep_sample_rate_box(problem.plant, design, requirements, box, values,
                                         sampled, workers, args.scheduler, **common)
    else:
        def run():
            return sweep(problem.plant, design, requirements, parameter, values, workers,
                         args.scheduler, sampled=sampled, **common)
    points = _checkpointed(run, checkpoint, args.out, len(values))
    if isinstance(points, int):
        return points
    if getattr(args, "bound", False):
        from .cli_bound import sweep_bounds

        sweep_bounds(points, problem.plant, parameter, design, requirements, sampled)
    rows = to_rows(parameter, points)
    if args.out:
        _write_sweep_table(args.out, problem, parameter, values, [p.result for p in points],
                           complete=True, box=box)
        checkpoint.remove()
    if args.plot:
        from .outputs.plots import sweep_plot

        sweep_plot(parameter, points, problem, design, requirements, args.plot, args.force,
                   title=_sweep_title(problem, design, requirements, parameter, box),
                   robust_digital=box is not None)
    if args.json:
        _print_json({"points": rows, **({"uncertainty": box.to_dict()} if box else {})})
    elif box is not None:
        _print_rate_box_table(rows, points, box, sampled)
    else:
        _print_sweep_table(parameter, rows)
    return 0 if all(r["verified"] for r in rows) else 1


def _check_steps(steps: int) -> None:
    if steps < 2:
        raise InputError(f"--steps {steps}: a sweep needs at least 2 points")
    if steps > 10_000:
        raise InputError(f"--steps {steps}: at most 10000 points")


def _checkpointed(run, checkpoint, out: str | None, total: int):
    """``run()``'s points; on an interrupt or a time limit with a checkpoint, the one line
    saying what was saved and the exit code (130 or 1) instead."""
    from .core.budget import BudgetExceeded

    try:
        return run()
    except (KeyboardInterrupt, BudgetExceeded) as err:
        stopped = "interrupted" if isinstance(err, KeyboardInterrupt) else str(err)
        if checkpoint is None:
            raise
        print(f"synth: {stopped}: {len(checkpoint.finished)} of {total} points finished and "
              f"saved in {out}; run the same command with --resume to continue",
              file=sys.stderr)
        return 130 if isinstance(err, KeyboardInterrupt) else 1


def _print_sweep_table(parameter: str, rows: list[dict]) -> None:
    from .synthesis.sweep import UNITS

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


def _timing(sampled) -> str:
    d = sampled.compute_delay_samples
    return (f"computation delay {d:g} sample{'' if d == 1 else 's'}, "
            f"{sampled.velocity} velocity estimator")


def _print_rate_box_table(rows: list[dict], points, box, sampled) -> None:
    """``sweep sample-rate --uncertain``: each rate's robust digital optimum, its two box
    verdicts (continuous robust, robust digital) and why a point did not verify."""
    from .outputs.report import fill

    print(fill(f"robust digital optimum at each sample rate over {box.describe()}; "
               f"{_timing(sampled)}"))
    print("sample rate [Hz]  stiffness ratio  stiffness [Nm/rad]  robust (continuous)  "
          "robust digital  verified")
    for row in rows:
        ok = row["verified"]
        print(f"{row['sample_rate_Hz']:<16.6g}  "
              f"{row['stiffness_ratio'] if ok else math.nan:15.4f}  "
              f"{row['stiffness_nm_per_rad'] if ok else math.nan:18.1f}  "
              f"{_yes(row.get('robust_verified')):>19}  "
              f"{_yes(row.get('robust_digital_verified')):>14}  {_yes(ok):>8}")
    _print_diagnoses([(f"{p.value:g} Hz", p.result) for p in points])


def _yes(flag) -> str:
    return "yes" if flag else "no"


def _print_diagnoses(labelled) -> None:
    from .outputs.report import fill

    for label, result in labelled:
        if not result.get("success"):
            print(fill(f"{label}: not verified: {result.get('diagnosis') or 'no diagnosis'}"))


def _sweep_title(problem, design, requirements, parameter: str, box=None) -> str:
    """A sweep figure's title: the problem and the settings held fixed."""
    from .outputs.plots import design_caption

    over = f" over {box.describe()}" if box else ""
    return design_caption(f"synth sweep {parameter}{over}: {problem.source}", None,
                          None if parameter == "delay" else design,
                          None if parameter == "psi" else requirements.psi_rad)


def _sweep_checkpoint(args, problem, design, requirements, parameter, values, chains,
                      sampled=None, extra: dict | None = None):
    """The checkpoint of ``--out`` (None without one): read back with ``--resume``, else
    a new one; refuses to overwrite an interrupted sweep's files without --force.
    ``extra``: more of what identifies the sweep (the box, the widened parameter)."""
    if not args.out:
        return None
    from pathlib import Path

    from .synthesis.checkpoint import SweepCheckpoint, checkpoint_path

    identity = {"problem_sha256": _sha256(problem.text), "parameter": parameter,
                "values": values, "plant": problem.plant.__dict__,
                "design": design.__dict__, "requirements": requirements.__dict__,
                "sampled_design": sampled.__dict__ if sampled else None, **(extra or {})}
    path = checkpoint_path(args.out)
    if args.resume:
        _check_out(args.out, True, (".csv", ".json"), "--out")
        return SweepCheckpoint.load(path, identity)
    if path.exists() and not args.force:
        raise InputError(f"{args.out}: an interrupted sweep's checkpoint {path} exists; add "
                         "--resume to continue it, or --force to start over")
    _check_out(args.out, args.force, (".csv", ".json"), "--out")
    if Path(args.out).exists() and args.force:
        Path(args.out).unlink()
    return SweepCheckpoint(path, identity, chains)


def _write_rows(path: str, rows: list[dict]) -> None:
    """``rows`` as CSV at ``path``, atomically (replacing the file)."""
    import csv
    import io

    from .outputs.files import write_atomic

    buffer = io.StringIO()
    if rows:  # every row's columns (a point that failed early may lack some: left empty)
        names = list(dict.fromkeys(key for row in rows for key in row))
        writer = csv.DictWriter(buffer, fieldnames=names, lineterminator="\n")
        writer.writeheader()
        writer.writerows(rows)
    write_atomic(path, buffer.getvalue(), force=True)


def _write_sweep_table(path: str, problem, parameter: str, values: list[float],
                       results: list[dict], complete: bool, box=None) -> None:
    """The sweep's ``--out`` file (.json or .csv) with the given points, atomically."""
    from .analysis.verify import json_safe
    from .outputs.files import json_text, write_atomic
    from .outputs.sweep_table import sweep_rows as to_rows
    from .synthesis.sweep import UNITS, SweepPoint

    points = [SweepPoint(v, r) for v, r in zip(values, results, strict=True)]
    if path.endswith(".json"):
        document = {"problem": problem.name, "problem_sha256": _sha256(problem.text),
                    "parameter": parameter, "unit": UNITS[parameter], "complete": complete,
                    **({"uncertainty": box.to_dict()} if box else {}),
                    "points": [{parameter: p.value, **p.result} for p in points]}
        write_atomic(path, json_text(json_safe(document)), force=True)
        return
    _write_rows(path, to_rows(parameter, points))


def _write_uncertainty_table(path: str, problem, name: str, box, points,
                             complete: bool, sampled=None) -> None:
    """``sweep uncertainty``'s ``--out`` file (.json or .csv), atomically."""
    from .analysis.verify import json_safe
    from .outputs.files import json_text, write_atomic
    from .outputs.sweep_table import uncertainty_sweep_rows as to_rows

    if path.endswith(".json"):
        key = f"{name}_halfwidth_fraction"
        document = {"problem": problem.name, "problem_sha256": _sha256(problem.text),
                    "parameter": key, "unit": "fraction of the nominal value",
                    "complete": complete, "uncertainty": box.to_dict(),
                    **({"sampled_design": sampled.__dict__} if sampled else {}),
                    "points": [{key: p.value, **p.result} for p in points]}
        write_atomic(path, json_text(json_safe(document)), force=True)
        return
    _write_rows(path, to_rows(name, points, digital=sampled is not None))


def _parse_halfwidth(text: str, flag: str) -> float:
    """``P%`` or a bare fraction (0.5 = 50 %) of the nominal value."""
    stripped = text.strip()
    try:
        value = (float(stripped[:-1]) / 100 if stripped.endswith("%") else float(stripped))
    except ValueError:
        raise InputError(f"{flag} {text!r}: expected a half-width such as 20% or 0.2 (a "
                         "fraction of the nominal value)") from None
    if not math.isfinite(value) or value < 0:
        raise InputError(f"{flag} {text!r}: the half-width must be 0 or more")
    return value


def _sweep_uncertainty(args, problem, design, requirements) -> int:
    """``synth sweep uncertainty --param NAME --from P% --to P% [--sample-rate FS]``: the
    price of robustness (with a sample rate: of the robust digital optimum at that rate)."""
    from .core.uncertainty import PARAMETERS, UNITS, canonical_name

    if args.param is None:
        raise InputError(f"synth sweep uncertainty: give --param, one of {', '.join(PARAMETERS)}")
    name = canonical_name(args.param, "--param")
    box = resolve_box(args, problem, design)
    if name in {canonical_name(item.partition("=")[0].strip()) for item in args.uncertain}:
        raise InputError(f"--param {name}: swept, so give no --uncertain range for it")
    low, high = _parse_halfwidth(args.start, "--from"), _parse_halfwidth(args.stop, "--to")
    limit = 1.0 if name == "delay" else 1.0 - 1e-9
    if max(low, high) > limit:
        raise InputError(f"--from/--to: a half-width of {max(low, high):.4g} takes {name} to "
                         f"{'below 0' if name == 'delay' else '0 or below'}; stay under 100%")
    if box.nominal.get(name) is None:
        raise InputError(f"--param {name}: the design has no {name} (give --filter first)")
    _check_steps(args.steps)
    if getattr(args, "bound", False):
        raise InputError("--bound: not computed for an uncertainty sweep; leave out --bound")
    sampled = resolve_sampled(args, problem, design)
    workers = workers_of(args)
    if args.resume and not args.out:
        raise InputError("--resume needs the --out file of the interrupted sweep")
    import numpy as np

    from .outputs.sweep_table import uncertainty_sweep_rows as to_rows
    from .synthesis.robust_sweep import sweep_uncertainty, uncertainty_tasks
    from .synthesis.sweep import SweepPoint, chains_for

    widths = [float(w) for w in np.linspace(low, high, args.steps)]
    _, order = uncertainty_tasks(problem.plant, design, requirements, box, name, widths)
    checkpoint = _sweep_checkpoint(args, problem, design, requirements, "uncertainty", widths,
                                   chains_for(len(widths), workers), sampled,
                                   {"param": name, "uncertainty": box.to_dict()})
    _check_out(args.plot, args.force, (".png", ".svg", ".pdf"), "--plot")

    def on_result(index: int, result: dict) -> None:  # index in the solving order
        checkpoint.finished[index] = result
        checkpoint.save()
        finished = sorted(checkpoint.finished, key=lambda k: order[k])
        _write_uncertainty_table(args.out, problem, name, box,
                                 [SweepPoint(widths[order[k]], checkpoint.finished[k])
                                  for k in finished], complete=False, sampled=sampled)

    def run():
        return sweep_uncertainty(problem.plant, design, requirements, box, name, widths,
                                 workers, args.scheduler, progress=sys.stderr.isatty(),
                                 sampled=sampled,
                                 finished=checkpoint.finished if checkpoint else None,
                                 on_result=on_result if checkpoint else None,
                                 chains=checkpoint.chains if checkpoint else None)

    points = _checkpointed(run, checkpoint, args.out, len(widths))
    if isinstance(points, int):
        return points
    rows = to_rows(name, points, digital=sampled is not None)
    if args.out:
        _write_uncertainty_table(args.out, problem, name, box, points, complete=True,
                                 sampled=sampled)
        checkpoint.remove()
    if args.plot:
        from .outputs.plots import design_caption, sweep_plot

        title = None if sampled is None else design_caption(
            f"synth sweep uncertainty, robust digital: {problem.source}", None, None,
            requirements.psi_rad, sampled.sample_rate_hz)
        sweep_plot("uncertainty", points, problem, design, requirements, args.plot, args.force,
                   swept=name, title=title, robust_digital=sampled is not None)
    if args.json:
        _print_json({"points": rows})
        return 0 if all(r["robust_verified"] for r in rows) else 1
    others = box.describe()
    print(f"price of robustness: {name} ± half-width around {box.nominal[name]:g}; "
          f"held: {others}")
    if sampled is not None:
        from .outputs.report import fill

        print(fill(f"robust digital optimum at {sampled.sample_rate_hz:g} Hz, "
                   f"{_timing(sampled)}"))
    print(f"{name} ± [%]  {name + ' range [' + UNITS[name] + ']':<24}  stiffness ratio  "
          "stiffness [Nm/rad]  " + ("robust verified" if sampled is None
                                    else "verified (cont./dig.)"))
    for row, point in zip(rows, points, strict=True):
        ok = row["robust_verified"]
        low_v, high_v = list(row.values())[1:3]
        shown = row["stiffness_ratio"] if ok else math.nan
        stiff = row["stiffness_nm_per_rad"] if ok else math.nan
        verdict = (f"{_yes(ok)} ({_yes(row.get('robust_continuous_verified'))}/"
                   f"{_yes(row.get('robust_digital_verified'))})" if sampled is not None
                   else "yes" if ok else "no: " + point.result.get("diagnosis", ""))
        print(f"{100 * point.value:9.3g}  [{low_v:9.4g}, {high_v:9.4g}]  {shown:15.4f}  "
              f"{stiff:18.1f}  {verdict}")
    if sampled is not None:
        _print_diagnoses([(f"{name} ±{100 * p.value:.3g} %", p.result) for p in points])
    return 0 if all(r["robust_verified"] for r in rows) else 1
