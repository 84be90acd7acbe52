"""``synth robot``: every joint of a robot file pose-scheduled, one summary table, and the
exports for the whole robot (a ros2_control parameter file and a C header).

See ``docs/commands/robot.md``: the robot file (:mod:`synth.core.robot`), the build
folder (``joints/<joint>.json`` per finished joint: a rerun resumes), the exit codes.
"""

from __future__ import annotations

import math
import sys
import textwrap
from pathlib import Path

from .cli_args import workers_of
from .core.errors import InputError

ROS2_FILE = "ros2_control.yaml"
SCHEMA_FILE = "ros2_control_schema.yaml"
HEADER_FILE = "synth_schedule.h"
SUMMARY_FILE = "robot.json"
WIDTH = 100  # terminal columns


def add_commands(commands, add_time_limit) -> None:
    """Register ``robot`` on the top-level subparsers."""
    robot = commands.add_parser("robot", help="a whole robot: every joint pose-scheduled over "
                                "its inertia range, verified, exported for ROS 2 and C")
    robot.add_argument("robot", help="the robot file (TOML, see docs/commands/robot.md)")
    robot.add_argument("--out", required=True, help="build folder: joints/<joint>.json per "
                       "finished joint (a rerun resumes), ros2_control.yaml, "
                       "ros2_control_schema.yaml, "
                       "synth_schedule.h, robot.json, plots/<joint>.png")
    robot.add_argument("--workers", type=int, default=0,
                       help="processes, one joint each (default: the number of cores)")
    robot.add_argument("--scheduler", help="Dask distributed scheduler address (each joint "
                       "one task)")
    robot.add_argument("--json", action="store_true", help="print one JSON object")
    add_time_limit(robot)
    robot.set_defaults(handler=cmd_robot)


def cmd_robot(args) -> int:
    from .core.robot import load_robot

    robot = load_robot(args.robot)
    workers = workers_of(args)
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {args.out}: not a folder")
    if not out.parent.exists():
        raise InputError(f"--out {args.out}: folder {out.parent} does not exist")
    from .synthesis.robot import finished_records, schedule_robot

    _, stale = finished_records(robot, out)
    for name in stale:
        print(f"synth: note: {out / 'joints' / (name + '.json')} is of another robot file or "
              "settings: joint scheduled again", file=sys.stderr)
    progress = sys.stderr.isatty()

    def on_record(index: int, record: dict) -> None:
        if progress:
            verdict = record["summary"]["status"]
            sys.stderr.write(f"synth robot: {record['joint']}: {verdict}\n")

    from concurrent.futures.process import BrokenProcessPool

    try:
        records = schedule_robot(robot, out, workers,
                                 args.scheduler, on_record=on_record)
    except BrokenProcessPool:  # a worker killed (OOM killer, kill -9): not a bug of synth
        done, _ = finished_records(robot, out)
        print(f"synth: a worker process died (killed?) before every joint was scheduled; "
              f"{len(done)} of {len(robot.joints)} joint(s) are kept in {out / 'joints'}: run "
              "the same command again to resume", file=sys.stderr)
        return 1
    written = write_exports(robot, records, out)
    if args.json:
        from .cli_args import _print_json

        _print_json({"robot": robot.name, "joints": [{"joint": r["joint"], **r["summary"]}
                                                     for r in records],
                     "written": [str(p) for p in written]})
    else:
        for line in summary_lines(robot, records):
            print(line)
        for path in written:
            print(f"wrote {path}")
    return 0 if all(r["summary"]["verified"] for r in records) else 1


def write_exports(robot, records: list[dict], out: Path) -> list[Path]:
    """``robot.json`` (every joint's summary and table), and for the verified joints the
    ros2_control parameter file, its generate_parameter_library schema and the C header
    (none when no joint is verified)."""
    from .core.files import json_text, write_atomic
    from .core.schedule_table import ScheduleTable
    from .core.version import version
    from .outputs.export import render_schedule

    metadata = {"tool": f"synth {version()}", "robot": robot.name,
                "robot_sha256": robot.sha256}
    document = {"format": "synth robot 1", **metadata, "controller": robot.controller,
                "joints": [{"joint": r["joint"], "summary": r["summary"], "table": r["table"]}
                           for r in records]}
    written = [write_atomic(out / SUMMARY_FILE, json_text(document), force=True)]
    written += joint_plots(records, out)
    verified = [(r["joint"], ScheduleTable.from_dict(r["table"]), r["summary"])
                for r in records if r["summary"]["verified"]]
    # never leave an export of an earlier run behind
    for name in (ROS2_FILE, SCHEMA_FILE, HEADER_FILE):
        (out / name).unlink(missing_ok=True)
    if not verified:
        return written
    left_out = [r["joint"] for r in records if not r["summary"]["verified"]]
    for fmt, name in (("ros2", ROS2_FILE), ("ros2-schema", SCHEMA_FILE),
                      ("c-header", HEADER_FILE)):
        text = render_schedule(fmt, metadata, verified, robot.controller, left_out)
        written.append(write_atomic(out / name, text, force=True))
    return written


def joint_plots(records: list[dict], out: Path) -> list[Path]:
    """``plots/<joint>.png`` per joint: stiffness against Jj for the schedule and the
    sampled pointwise optimum, cells marked (a cell not verified shaded red)."""
    from .outputs.plots import pose_schedule_plot
    from .synthesis.pose_schedule import PoseSchedule

    folder = out / "plots"
    folder.mkdir(exist_ok=True)
    paths = []
    for record in records:
        path = folder / f"{record['joint']}.png"
        pose_schedule_plot(PoseSchedule.from_dict(record["schedule"]), str(path), force=True,
                           title=f"{record['joint']}: gains scheduled over Jj")
        paths.append(path)
    return paths


def summary_lines(robot, records: list[dict]) -> list[str]:
    """The summary table (at most :data:`WIDTH` columns) and, below it, why each joint
    that is not verified failed."""
    from .outputs.export import one_line

    width = max(5, *(len(r["joint"]) for r in records))
    lines = [*textwrap.wrap(f"robot {one_line(robot.name)}: {len(records)} joint(s); gains "
                            "linear in Jj between breakpoints, verified in between", WIDTH),
             f"{'joint':<{width}}  {'Jj range [kg m^2]':<17}  {'k at low Jj [Nm/rad]':>20}  "
             f"{'k at high Jj [Nm/rad]':>21}  cells  loss %  verdict"]
    reasons = []
    for record in records:
        s = record["summary"]
        low, high = s["jj_range_kg_m2"]
        Ks = s["Ks_nm_per_rad"]
        ok = s["verified"]
        lines.append(f"{record['joint']:<{width}}  {f'{low:.4g} - {high:.4g}':<17}  "
                     f"{_stiff(s['stiffness_low_nm_per_rad'], Ks, ok):>20}  "
                     f"{_stiff(s['stiffness_high_nm_per_rad'], Ks, ok):>21}  "
                     f"{s['cells']:>5}  {_loss(s['worst_loss'], ok):>6}  "
                     f"{'verified' if ok else s['status'].upper()}")
        if not ok:
            reasons += textwrap.wrap(f"{record['joint']}: {s['status']}, not exported: "
                                     f"{s['reason']}", WIDTH, subsequent_indent="  ",
                                     break_on_hyphens=False)
    digital = [f"{r['joint']} {r['summary']['sampled_design']['sample_rate_hz']:g} Hz"
               for r in records if (r["summary"].get("sampled_design") or {}).get(
                   "sample_rate_hz")]
    if digital:  # docs/theory.md §15: each cell verified digitally and continuously
        lines += textwrap.wrap("digital joints (each cell verified at the rate and in "
                               f"continuous time): {', '.join(digital)}", WIDTH,
                               subsequent_indent="  ")
    return lines + reasons


def _stiff(value, Ks: float, ok: bool) -> str:
    if not ok or value is None or not math.isfinite(value):
        return "-"
    return f"{value:.0f} ({value / Ks:5.2f} x Ks)"


def _loss(value, ok: bool) -> str:
    return "-" if not ok or value is None else f"{100 * value:.2f}"
