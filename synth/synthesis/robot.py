"""A whole robot: every joint of a robot file pose-scheduled over its range of joint
inertia, each joint one task (local processes or Dask), resumable (``synth robot``).

Each joint is scheduled by :func:`synth.synthesis.pose_schedule.pose_schedule` over its
``Jj`` range (gains linear in ``Jj`` between breakpoints, each cell verified for the
interpolated gains the firmware runs: docs/theory.md §15, on the robust verifier of §11),
robust over the joint's other uncertain parameters, and its record (the
schedule's document and a summary) is written atomically to ``<out>/joints/<joint>.json``
as soon as it finishes. A record is reused when its ``identity`` (a hash of everything
that defines the joint's schedule: :attr:`synth.core.robot.RobotJoint.identity`) equals
the joint's in the robot file, so a rerun after an interruption (or a killed worker)
schedules only what is missing and gives the same files as an uninterrupted run.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from ..analysis.verify import json_safe
from ..core import budget
from ..core.files import json_text, write_atomic
from ..core.robot import Robot, RobotJoint

JOINT_FORMAT = "synth robot joint 1"


def joint_path(out: str | Path, joint: str) -> Path:
    return Path(out) / "joints" / f"{joint}.json"


def _stiffness(Ks: float, gains: dict) -> float:
    """``K1 Ks / (Ks + K1 + K2)`` [Nm/rad] (paper eq. 3 at s = 0), via the model's one
    implementation."""
    from ..core.model import Gains, Plant, stiffness

    return stiffness(Plant(1.0, 0.0, Ks, 1.0), Gains(**gains))


def schedule_joint(task) -> dict:
    """One joint's record: ``(joint, warm start (unused), (deadline, limit))`` -> dict,
    normalised through JSON (a record read back from its file is identical)."""
    joint, _unused, (deadline, limit_s) = task
    from .pose_schedule import pose_schedule

    problem = joint.problem
    with budget.time_limit_until(deadline, limit_s):
        result = pose_schedule(problem.plant, problem.design, problem.requirements, joint.box,
                               over=("Jj", *joint.jj_range), cells=joint.cells,
                               target_loss=joint.target_loss, workers=1,
                               sampled=joint_sampled(joint))
    document = result.to_dict()
    _drop_timings(document)
    return json.loads(json_text(json_safe(record_of(joint, result, document))))


def joint_sampled(joint: RobotJoint):
    """The joint's digital controller (``sample_rate_hz`` etc. in its ``[design]``), or
    None (continuous)."""
    from ..core.sampling import sampled_design

    stored = joint.problem.digital or {}
    if stored.get("sample_rate_hz") is None:
        return None
    return sampled_design(stored["sample_rate_hz"], stored.get("compute_delay_samples", 1.0),
                          stored.get("velocity"), joint.problem.design)


def _drop_timings(data) -> None:
    """Remove wall-clock entries (``seconds``, ``*_seconds``): the same inputs give the same
    bytes, on one process or a cluster."""
    if isinstance(data, dict):
        for key in [k for k in data if k == "seconds" or str(k).endswith("_seconds")]:
            del data[key]
        for value in data.values():
            _drop_timings(value)
    elif isinstance(data, list):
        for value in data:
            _drop_timings(value)


def record_of(joint: RobotJoint, result, document: dict) -> dict:
    """The joint file's content: identity, summary and the schedule's document."""
    problem = joint.problem
    table = result.table
    verified = bool(result.verified)
    Ks = problem.plant.Ks
    ends = [table.gains[0].as_dict(), table.gains[-1].as_dict()] if table else []
    worst = getattr(result, "worst_loss", None)
    summary = {
        "verified": verified,
        "status": str(result.status),
        "reason": None if verified else _reason(result),
        "jj_range_kg_m2": list(joint.jj_range),
        "Ks_nm_per_rad": Ks,
        "cells": len(table.breakpoints) - 1 if table else 0,
        "breakpoints_kg_m2": list(table.breakpoints) if table else [],
        "stiffness_low_nm_per_rad": _stiffness(Ks, ends[0]) if ends else None,
        "stiffness_high_nm_per_rad": _stiffness(Ks, ends[1]) if ends else None,
        "worst_loss": None if worst is None or not math.isfinite(worst) else float(worst),
        "psi_rad": problem.requirements.psi_rad,
        "phase_margin_deg": problem.requirements.phase_margin_deg,
        "joint_margin": problem.requirements.joint_margin,
        "delay_s": problem.design.delay_s,
        "filter_cutoff_rad_s": problem.design.filter_cutoff_rad_s,
        "uncertainty": joint.box.describe() if joint.box else "",
        "sampled_design": result.settings.get("sampled_design"),  # None: continuous
    }
    return {"format": JOINT_FORMAT, "joint": joint.name, "identity": joint.identity,
            "summary": summary, "table": table.to_dict() if table else None,
            "schedule": document}


def _reason(result) -> str:
    """Why a schedule is not verified, in one line: the first failing cell's own words."""
    bad = result.failing_cells()
    if bad:
        cell = bad[0]
        more = f" (and {len(bad) - 1} more cell(s))" if len(bad) > 1 else ""
        return " ".join(f"cell {cell.low:.4g}-{cell.high:.4g} kg m^2 {cell.status}: "
                        f"{cell.reason}{more}".split())
    if result.table is None:
        return "no verified gains at some breakpoint of the range: no table"
    return str(result.status)


def finished_records(robot: Robot, out: str | Path) -> tuple[dict[int, dict], list[str]]:
    """(joint index -> record) of the joint files in ``out`` that belong to this robot
    file's joints, and the names of stale ones (another identity: scheduled again)."""
    finished, stale = {}, []
    for index, joint in enumerate(robot.joints):
        path = joint_path(out, joint.name)
        try:
            record = json.loads(path.read_text(encoding="utf-8"))
        except FileNotFoundError:
            continue
        except (OSError, ValueError, UnicodeDecodeError):
            stale.append(joint.name)  # torn or foreign: schedule it again
            continue
        if (isinstance(record, dict) and record.get("format") == JOINT_FORMAT
                and record.get("identity") == joint.identity and record.get("joint") == joint.name
                and isinstance(record.get("summary"), dict)):
            finished[index] = record
        else:
            stale.append(joint.name)
    return finished, stale


def schedule_robot(robot: Robot, out: str | Path, workers: int = 1,
                   scheduler: str | None = None, progress: bool = False,
                   on_record=None) -> list[dict]:
    """Every joint's record, in the robot file's order; finished joints are read from
    ``out/joints/`` and the others scheduled (one task each: ``workers`` processes or the
    Dask ``scheduler``), each written to its file as soon as it finishes."""
    folder = Path(out) / "joints"
    folder.mkdir(parents=True, exist_ok=True)
    finished, _ = finished_records(robot, out)

    def save(index: int, record: dict) -> None:
        write_atomic(joint_path(out, robot.joints[index].name), json_text(record), force=True)
        if on_record:
            on_record(index, record)

    from .sweep import run_tasks

    tasks = [(joint,) for joint in robot.joints]
    return run_tasks(tasks, schedule_joint, workers, scheduler, progress, finished, save)
