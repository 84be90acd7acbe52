"""``synth bound``: an upper bound on the stiffness any gains can reach, and the optimum's
gap to it (docs/theory.md §14); *searched*: it rests on stability regions found on a
sampled arc (synth.analysis.bound.LoopRegion). Also the ``--bound`` helpers of ``synth optimize``
and ``synth sweep``."""

from __future__ import annotations

import math
import sys

from .core.errors import InputError

BOUND_TIME_S = 120.0  # the bound's own time limit when --time-limit gives none


def _bound_time_s() -> float:
    """What is left of --time-limit (less half a second for the report), else BOUND_TIME_S."""
    from .core import budget

    left = budget.remaining_s()
    return BOUND_TIME_S if math.isinf(left) else max(left - 0.5, 0.0)


def add_commands(commands, add_common, add_digital) -> None:
    """Register ``bound`` on the top-level subparsers."""
    bound = commands.add_parser("bound", help="upper bound (searched) on the stiffness any "
                                "gains can reach, and the optimum's gap to it")
    add_common(bound)
    bound.add_argument("--gap", default="0.5%", help="relative gap at which the branch and "
                       "bound stops, e.g. 0.5%% or 0.005 (default 0.5%%)")
    add_digital(bound)
    bound.set_defaults(handler=cmd_bound)


def _parse_gap(text: str) -> float:
    stripped = text.strip()
    try:
        value = float(stripped[:-1]) / 100 if stripped.endswith("%") else float(stripped)
    except ValueError:
        raise InputError(f"--gap {text!r}: expected a fraction such as 0.5% or 0.005") from None
    if not (math.isfinite(value) and 1e-6 <= value <= 0.5):
        raise InputError(f"--gap {text!r}: use 0.0001% to 50%")
    return value


def _robust(plant, design, requirements, box) -> dict:
    """The robust bound's scenarios (the box's vertices: each one's requirements are
    necessary) and its checks: a maximiser is robust-verified by the robust verifier, after
    every scenario's own verdict (a failing one gives the frequencies to add)."""
    from .analysis.robust import verify_robust
    from .analysis.verify import verify

    points = [p for p in box.with_width().vertices() if p != box.nominal_point()]
    scenarios = [box.model_at(p, plant, design) for p in points]

    def verify_point(gains):
        for at_plant, at_design in [(plant, design), *scenarios]:
            verdict = verify(at_plant, gains, at_design, requirements)
            if not verdict.verified:
                return False, verdict
        return verify_robust(plant, gains, design, requirements, box).verified, verdict

    return {"points": points, "scenarios": scenarios, "verify_point": verify_point,
            "verify": lambda gains: verify_point(gains)[0]}


def robust_bound_inputs(plant, design, requirements, box) -> dict:
    """``scenarios`` and ``verify_point`` of :func:`compute_bound` for a box (none without)."""
    if not box:
        return {}
    robust = _robust(plant, design, requirements, box)
    return {"scenarios": robust["scenarios"], "verify_point": robust["verify_point"]}


def compute_bound(plant, design, requirements, optimum=None, gap: float | None = None,
                  scenarios=None, verify_point=None, sampled=None):
    """The bound (:func:`synth.analysis.bound.stiffness_bound`) within the time left;
    ``scenarios`` and ``verify_point``: the robust bound (:func:`_robust`)."""
    from .analysis.bound import DEFAULT_GAP, stiffness_bound
    from .core.errors import SynthError

    if design.is_nominal:
        raise InputError("synth bound needs a delay or a derivative filter: the nominal model "
                         "alone puts no upper bound on the gains (give --delay or --filter)")
    try:
        return stiffness_bound(plant, design, requirements, optimum=optimum,
                               gap=DEFAULT_GAP if gap is None else gap,
                               time_limit_s=_bound_time_s(), scenarios=scenarios,
                               verify_point=verify_point, sampled=sampled)
    except ValueError as err:  # the structure the bound needs does not hold here (exit 1)
        raise SynthError(f"no bound: {err}") from err


def bound_lines(result, returned: bool = True) -> list[str]:
    """The terminal report of a bound (lines <= 100 columns); ``returned``: an improved
    optimum is the command's result (synth bound), else only reported (synth optimize)."""
    from .analysis.bound import CLAIM

    lines = [f"upper bound ({CLAIM}): k/Ks <= {result.bound:.5g} "
             f"({result.bound * result.plant.Ks:.6g} Nm/rad) for every gain set meeting the "
             "requirements"]
    if result.optimum is not None:
        gap = result.gap
        lines.append(f"optimum / bound = {result.optimum:.5g} / {result.bound:.5g} = "
                     f"{result.optimum / result.bound:.5f} (gap {100 * gap:.3g} %)")
    if not result.closed:
        lines.append(f"not closed to the target gap {100 * result.target_gap:.3g} % "
                     f"({result.reason}): this is the best bound reached, no tighter claim")
    shown = ", ".join(f"{w:.4g}" for w in result.frequencies)
    wrapped = _wrap(f"frequencies [rad/s] ({len(result.frequencies)}): {shown}")
    lines += [wrapped[0], *("  " + line for line in wrapped[1:])]
    if result.maximiser is not None:
        g = result.maximiser
        lines.append(f"bound's maximiser: K1 {g.K1:.6g}, B1 {g.B1:.6g}, K2 {g.K2:.6g}, "
                     f"B2 {g.B2:.6g} (k/Ks {result.maximiser_ratio:.5g}): "
                     + ("verified" if result.maximiser_verified else "not verified"))
    if result.improved:
        lines.append(f"the maximiser verifies and beats the given optimum "
                     f"({result.given_optimum:.6g}): "
                     + (f"it is the optimum returned ({result.optimum:.6g})" if returned else
                        f"k/Ks {result.optimum:.6g}, gains in JSON bound.optimum_gains"))
    lines.append(f"time {result.seconds:.1f} s, {len(result.rounds)} rounds")
    for name, region in result.regions.items():
        gain = "K1" if name == "L1" else "K1 + K2"
        lines.append(f"{name} stability region: {gain} <= {region.k_max:.6g} Nm/rad (searched "
                     f"on the sampled arc to {region.return_rad_s:.5g} rad/s, not proven)")
    lines.append("rests on: " + result.rests_on)
    folded = []
    for line in lines:  # terminal lines stay within 100 columns
        wrapped = _wrap(line)
        folded += [wrapped[0], *("  " + part for part in wrapped[1:])]
    return folded


def _wrap(text: str, width: int = 96) -> list[str]:
    import textwrap

    return textwrap.wrap(text, width)


def cmd_bound(args) -> int:
    from .analysis.verify import verify
    from .cli_args import _print_json, resolve, resolve_box, resolve_sampled
    from .core.budget import BudgetExceeded

    problem, design, requirements = resolve(args)
    gap = _parse_gap(args.gap)
    box = resolve_box(args, problem, design)
    sampled = resolve_sampled(args, problem, design)
    if sampled is not None and box:
        raise InputError("synth bound: --uncertain with --sample-rate is not supported yet; "
                         "bound one or the other")
    if design.is_nominal:
        raise InputError("synth bound needs a delay or a derivative filter: the nominal model "
                         "alone puts no upper bound on the gains (give --delay or --filter)")
    robust = _robust(problem.plant, design, requirements, box) if box else None
    optimum, source = None, "none"
    def check(gains) -> bool:
        if robust:
            return robust["verify"](gains)
        if sampled is not None:
            from .analysis.digital import sampled_verdict, verify_digital

            return sampled_verdict(
                verify(problem.plant, gains, sampled.continuous_equivalent(), requirements),
                verify_digital(problem.plant, gains, sampled, requirements), design).verified
        return verify(problem.plant, gains, design, requirements).verified

    if problem.gains is not None and check(problem.gains) is True:
        optimum, source = problem.gains, "the problem's gains (verified)"
    else:
        try:
            if box:
                from .synthesis.robust_optimize import optimize_robust

                found = optimize_robust(problem.plant, design, requirements, box)
            else:
                from .synthesis.optimize import optimize

                found = optimize(problem.plant, design, requirements, sampled=sampled)
            if found.success:
                optimum = found.gains
                source = "synth optimize" + (" --uncertain (robust-verified)" if box
                                             else " (verified)")
        except BudgetExceeded:
            source = "none (the optimiser ran out of time)"
    result = compute_bound(problem.plant, design, requirements, optimum, gap,
                           robust["scenarios"] if robust else None,
                           robust["verify_point"] if robust else None, sampled)
    data = {"problem": problem.name, "optimum_source": source, **result.to_dict()}
    if sampled is not None:
        data["sampled_design"] = {"sample_rate_hz": sampled.sample_rate_hz,
                                  "compute_delay_samples": sampled.compute_delay_samples,
                                  "velocity": sampled.velocity}
    if box:
        data["uncertainty"] = box.to_dict()
        data["scenarios"] = robust["points"]
    if args.json:
        _print_json(data)
    else:
        print(f"synth bound: {problem.source}")
        print(f"optimum from {source}")
        if sampled is not None:
            print(f"digital: {sampled.sample_rate_hz:g} Hz, the discrete loops on the unit "
                  "circle and the sampled-data fundamental's ψ")
        if box:
            print(f"robust: the requirements at the nominal plant and the box's "
                  f"{len(robust['points'])} vertices,\n  {box.describe()}")
        print("\n".join(bound_lines(result)))
    return 0 if result.closed and result.optimum is not None else 1


def sweep_bounds(points, plant, parameter, design, requirements, sampled=None) -> None:
    """``synth sweep --bound``: each verified point's bound into its result (keys
    ``bound_stiffness_ratio``, ``bound_gap``, ``bound``), for the table and the band."""
    from .core.model import Gains
    from .synthesis.sweep import settings_at

    for point in points:
        result = point.result
        if not result.get("success"):
            continue
        point_design, point_requirements, point_sampled = settings_at(
            parameter, point.value, design, requirements, sampled)
        gains = Gains(**result["gains"])
        bound = compute_bound(plant, point_design, point_requirements, gains,
                              sampled=point_sampled)
        result["bound"] = bound.to_dict()
        result["bound_stiffness_ratio"] = bound.bound
        result["bound_gap"] = bound.gap
        print(f"bound at {parameter} = {point.value:.6g}: {bound.bound:.5g} "
              f"(gap {100 * (bound.gap or math.nan):.3g} %)", file=sys.stderr)
