"""Command line for ``synth bench``, ``synth identify``, ``synth new`` and
``synth verify --measured`` (parse, call the library, print; paper Sec. VI-A, Fig. 5)."""

from __future__ import annotations

import math

from .core.errors import InputError


def _records(paths: list[str]):
    from .core import budget
    from .core.records import load_record

    records = []
    for path in paths:
        budget.check("reading the records")
        records.append(load_record(path))
    return records


# -------------------------------------------------------------------- synth bench


def cmd_bench(args) -> int:
    from .cli_args import _parse_gains
    from .core.problem import load_problem
    from .core.records import KINDS
    from .core.units import parse_time

    problem = load_problem(args.problem)
    kinds = [k.strip() for k in args.experiment.split(",") if k.strip()]
    for kind in kinds:
        if kind not in KINDS:
            import difflib

            hint = difflib.get_close_matches(kind, KINDS, n=1)
            raise InputError(f"--experiment {kind!r}: not one of {', '.join(KINDS)}"
                             + (f"; did you mean {hint[0]!r}?" if hint else ""))
    low, _sep, high = args.band.partition(":")
    try:
        band = (float(low.lower().removesuffix("hz")), float(high.lower().removesuffix("hz")))
    except ValueError:
        raise InputError(f"--band {args.band!r}: expected LOW:HIGH in Hz, e.g. 0.5:100") from None
    snr = None if args.snr.strip().lower() in ("none", "inf") else _float(args.snr, "--snr")
    delay = problem.design.delay_s if args.delay is None else parse_time(args.delay, "--delay")
    gains = None
    if "output-driven" in kinds:
        if args.gains is None and problem.gains is None:
            raise InputError("output-driven experiments run the gains under test: give --gains")
        gains = problem.gains if args.gains is None else _parse_gains(args.gains, problem.gains)
    elif args.gains is not None:
        gains = _parse_gains(args.gains, None)
    repeats = args.repeats
    if not 1 <= repeats <= MAX_RECORDS:
        raise InputError(f"--repeats {repeats}: use 1 to {MAX_RECORDS} records per kind")
    from pathlib import Path

    folder = Path(args.out)
    existed = folder.exists()
    if not args.force:  # refuse before the first record is written, not half-way
        for kind in kinds:
            for index in range(repeats):
                target = folder / f"{kind}-{index + 1:02d}.csv"
                if target.exists():
                    raise InputError(f"{target} exists; use --force to replace it")
    written: list = []
    try:
        _write_bench(args, problem, kinds, band, snr, delay, gains, written)
    except BaseException:  # nothing written on failure: remove this call's records
        _remove_new(written, args.out, existed)
        raise
    for path in written:
        print(path)
    return 0


MAX_RECORDS = 1000  # records per kind in one synth bench call
MAX_TOTAL_SAMPLES = 20_000_000  # all records of one call (about 2 GB of CSV)


def _remove_new(written: list, folder: str, existed: bool) -> None:
    """Remove the records a failed ``synth bench`` wrote (and its folder if it made it)."""
    from pathlib import Path

    for path in written:
        Path(path).unlink(missing_ok=True)
    if not existed:
        try:
            Path(folder).rmdir()
        except OSError:  # not empty or not there: leave it
            pass


def _write_bench(args, problem, kinds, band, snr, delay, gains, written: list) -> None:
    from .cli_contact import parse_torque
    from .core.units import parse_rate_hz, parse_time
    from .outputs.bench import BenchSettings, write_experiments

    rate = parse_rate_hz(args.sample_rate, "--sample-rate")
    duration = parse_time(args.duration, "--duration")
    total = len(kinds) * args.repeats * duration * rate
    if total > MAX_TOTAL_SAMPLES:
        raise InputError(f"synth bench: {len(kinds)} kinds x {args.repeats} repeats x "
                         f"{duration:g} s at {rate:g} Hz is {total:.3g} samples; at most "
                         f"{MAX_TOTAL_SAMPLES:.3g} per call (fewer repeats or a shorter "
                         "--duration)")
    for kind in kinds:
        settings = BenchSettings(
            sample_rate_hz=parse_rate_hz(args.sample_rate, "--sample-rate"),
            duration_s=parse_time(args.duration, "--duration"), delay_s=delay, snr_db=snr,
            coulomb_nm=parse_torque(args.coulomb, "--coulomb"), band_hz=band,
            gains=gains if (kind == "output-driven" or args.gains is not None) else None,
            seed=args.seed)
        write_experiments(problem.plant, kind, args.out, args.repeats, settings, args.force,
                          written=written)


def _float(text: str, flag: str) -> float:
    try:
        value = float(text.lower().removesuffix("db"))
    except ValueError:
        raise InputError(f"{flag} {text!r}: not a number") from None
    if not math.isfinite(value):
        raise InputError(f"{flag} {text!r}: must be finite (or none)")
    return value


# -------------------------------------------------------------------- synth identify


def cmd_identify(args) -> int:
    from .analysis.identify import identify
    from .outputs.files import check_writable, write_atomic
    from .outputs.identified import format_summary, problem_text

    if args.out:
        if not args.out.endswith(".toml"):
            raise InputError(f"--out {args.out}: problem files are TOML; use a .toml name")
        check_writable(args.out, args.force)
    if args.plot:
        if not args.plot.lower().endswith((".png", ".svg", ".pdf")):
            raise InputError(f"--plot {args.plot}: use a .png, .svg or .pdf name")
        check_writable(args.plot, args.force)
    try:
        confidence = float(args.confidence)
    except ValueError:
        raise InputError(f"--confidence {args.confidence!r}: a probability, e.g. 0.95") from None
    result = identify(_records(args.files), confidence)
    if args.out:
        from pathlib import Path

        text = problem_text(result, args.design, Path(args.out).stem)
        import tomllib

        from .core.problem import parse_problem

        parse_problem(tomllib.loads(text), args.out, text)  # it must load: checked first
        write_atomic(args.out, text, args.force)
    if args.plot:
        from .outputs.identify_plots import fit_plot

        fit_plot(result, args.plot, args.force)
    if args.json:
        from .cli_args import _print_json

        _print_json({**result.to_dict(), "out": args.out, "plot": args.plot})
    else:
        print(format_summary(result, f"synth identify: {len(args.files)} records"))
        if args.out:
            print(f"wrote {args.out} ([plant] at the estimates, [uncertainty] the "
                  f"{result.confidence:.0%} box)")
    return 0


# -------------------------------------------------------------------- synth new


def cmd_new(args) -> int:
    from .core.datasheet import datasheet_problem
    from .outputs.files import check_writable, write_atomic

    if not args.out.endswith(".toml"):
        raise InputError(f"--out {args.out}: problem files are TOML; use a .toml name")
    check_writable(args.out, args.force)
    from pathlib import Path

    text, values = datasheet_problem(args.rotor_inertia, args.gear_ratio, args.motor_damping,
                                     args.spring_rate, args.link_inertia, args.controller_rate,
                                     args.delay, Path(args.out).stem)
    import tomllib

    from .core.problem import parse_problem

    parse_problem(tomllib.loads(text), args.out, text)
    write_atomic(args.out, text, args.force)
    print(f"wrote {args.out}: Jm {values['Jm']:.6g} kg m^2, Bm {values['Bm']:.6g} Nm s/rad, "
          f"Ks {values['Ks']:.6g} Nm/rad, Jj {values['Jj']:.6g} kg m^2 (output side)")
    return 0


# -------------------------------------------------------------------- verify --measured


def add_verify_measured(verify) -> None:
    verify.add_argument("--measured", nargs="+", metavar="FILE",
                        help="output-driven records with these gains running: the measured "
                             "actuator and joint ports (Jj from the model) and the ψ the data "
                             "need, beside the model's (paper Fig. 5)")
    verify.add_argument("--measured-plot", help="with --measured: Bode overlay (.png/.svg/.pdf)")


def measured_check(args, problem, gains, design, requirements, sampled, verdict, digital):
    """``(MeasuredPsi, text)`` for ``synth verify --measured``."""
    import numpy as np

    from .analysis.digital import fundamental_joint_admittance, sampled_design
    from .analysis.measured_psi import format_measured, measured_psi
    from .core.model import actuator_response, joint_response

    records = _records(args.measured)
    plant = problem.plant
    rate = records[0].sample_rate_hz
    if sampled is None:  # the firmware that ran: the records' rate and header
        header = records[0].header
        sampled = sampled_design(rate, float(header.get("compute_delay_samples", 1.0)),
                                 header.get("velocity"), design)
        source = (f"digital model at the records' {rate:g} Hz (velocity {sampled.velocity}, "
                  f"{sampled.compute_delay_samples:g} samples computation)")
    else:
        source = f"digital model at {sampled.sample_rate_hz:g} Hz"

    def model(w):
        return fundamental_joint_admittance(plant, gains, sampled, w)

    result = measured_psi(records, plant, gains, model)
    model_psi = None
    if digital is not None:
        model_psi = digital.data.get("design_equivalent", {}).get("fundamental_psi_required")
    else:
        model_psi = (verdict.data.get("design") or {}).get("psi_required")
    text = format_measured(result, model_psi, requirements.psi_rad) + f"\n  model: {source}"
    if args.measured_plot:
        from .outputs.identify_plots import measured_plot

        f = np.geomspace(0.1, 0.45 * rate, 400)
        w = 2 * np.pi * f
        measured_plot(result, f, actuator_response(plant, gains, design, w),
                      joint_response(plant, gains, design, w), 1 / plant.Ks,
                      requirements.psi_rad, args.measured_plot, getattr(args, "force", False))
    return result, text


def add_commands(commands, add_time_limit) -> None:
    """Register ``bench``, ``identify`` and ``new`` on the top-level subparsers
    (``add_time_limit(parser)`` adds each command's ``--time-limit``)."""
    bench = commands.add_parser("bench", help="synthetic identification experiments (exact "
                                "plant, noise, quantisation, friction, delay) as records")
    bench.add_argument("problem", nargs="?", default=None,
                       help="problem file giving the true plant (default: bundled valkyrie)")
    bench.add_argument("--experiment", default="clamped,free",
                       help="comma list of clamped, free, output-driven (default clamped,free)")
    bench.add_argument("--repeats", type=int, default=1, help="records per kind (default 1)")
    bench.add_argument("--duration", default="20s", help="record length (default 20s)")
    bench.add_argument("--sample-rate", default="2kHz", help="logging/controller rate "
                       "(default 2kHz)")
    bench.add_argument("--delay", help="transport delay (default: the problem's delay_s)")
    bench.add_argument("--snr", default="40", help="sensor SNR in dB, or none (default 40)")
    bench.add_argument("--coulomb", default="0", help="Coulomb friction on the motor, e.g. 2Nm")
    bench.add_argument("--band", default="0.5:100", help="excitation band LOW:HIGH Hz")
    bench.add_argument("--gains", help="gains running (output-driven default: the file's)")
    bench.add_argument("--seed", type=int, default=0, help="noise and excitation seed")
    bench.add_argument("--out", required=True, help="folder for KIND-NN.csv")
    bench.add_argument("--force", action="store_true", help="replace existing records")
    add_time_limit(bench)
    bench.set_defaults(handler=cmd_bench)

    ident = commands.add_parser("identify", help="Jm, Bm, Ks, Jj and the delay from bench "
                                "records, with a confidence box (paper Sec. VI-A)")
    ident.add_argument("files", nargs="+", help="record files (CSV, see docs/commands/identify.md)")
    ident.add_argument("--out", help="problem file to write (.toml)")
    ident.add_argument("--confidence", default="0.95", help="box confidence (default 0.95)")
    ident.add_argument("--design", choices=("digital", "continuous"), default="digital",
                       help="[design] written: digital (default; delay_s + sample_rate_hz: "
                            "the hold modelled, optimize gives a robust digital design) or "
                            "continuous (delay_s = T + Ts/2, no sample rate)")
    ident.add_argument("--plot", help="Fig. 5-style fit plot (.png, .svg or .pdf)")
    ident.add_argument("--json", action="store_true", help="print one JSON object")
    ident.add_argument("--force", action="store_true", help="replace existing files")
    add_time_limit(ident)
    ident.set_defaults(handler=cmd_identify)

    new = commands.add_parser("new", help="a problem file from datasheet values")
    new.add_argument("--rotor-inertia", required=True, help="motor rotor inertia, e.g. "
                     "3.2e-5kg m^2 or 320g cm^2 (motor side)")
    new.add_argument("--gear-ratio", required=True, help="motor turns per output turn, e.g. 160")
    new.add_argument("--motor-damping", required=True, help="viscous damping at the motor, "
                     "e.g. 1e-4Nm s/rad (motor side)")
    new.add_argument("--spring-rate", required=True, help="series spring, e.g. 1180Nm/rad")
    new.add_argument("--link-inertia", required=True, help="link inertia at the output, or "
                     "its range LOW:HIGH over the workspace, e.g. 0.15:0.6kg m^2")
    new.add_argument("--controller-rate", help="controller rate, e.g. 2kHz")
    new.add_argument("--delay", help="loop delay if known, e.g. 100us")
    new.add_argument("--out", required=True, help="problem file to write (.toml)")
    new.add_argument("--force", action="store_true", help="replace an existing file")
    add_time_limit(new)
    new.set_defaults(handler=cmd_new)
