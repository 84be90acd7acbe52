"""Robot files: every joint of a robot in one TOML file, for ``synth robot``.

A robot file names each joint's actuator (a problem file, or inline ``[joint.plant]``
values as in a problem file), the range of joint inertia ``Jj`` the joint sees over the
workspace (``jj_range_kg_m2 = [low, high]``), and the requirements, delay and rate; robot-wide
``[design]``, ``[requirements]`` and ``[uncertainty]`` tables apply to every joint. Each
joint is read by the problem-file parser (:func:`synth.core.problem.parse_problem`) from one
merged table, so every key, unit and did-you-mean message is the problem file's::

    name = "leg"
    controller = "leg_sea_controller"   # the ros2_control controller's name
    cells = 3                            # default cells per joint (synth schedule --cells)

    [design]                             # robot-wide: every joint, unless it says otherwise
    delay_s = 1.0e-4
    [requirements]
    psi_rad = 0.3
    phase_margin_deg = 30.0

    [[joint]]
    name = "knee"
    problem = "knee_actuator.toml"       # relative to the robot file; or a bundled name
    jj_range_kg_m2 = [0.3, 0.9]
    [joint.plant]                        # overrides of the actuator's values
    Ks_nm_per_rad = 1500.0
    [joint.uncertainty]
    Ks_nm_per_rad = "±5%"

Precedence, key by key: the joint's own tables, then the robot-wide tables, then the
actuator's problem file. A problem file's ``[gains]`` (the bench's hand-chosen gains) are
not used: the schedule designs the gains.

``Jj`` is the scheduled parameter, so it is given once: by ``jj_range_kg_m2``, or (when the
joint has no ``jj_range_kg_m2``) by an ``[uncertainty] Jj_kg_m2`` range of the actuator
file, robot or joint (as ``synth new --link-inertia LO:HI`` writes one), which then becomes
the schedule's range. Both at once *overlap* (the same parameter scheduled and uncertain):
refused. The modelled ``[plant] Jj_kg_m2`` of an actuator file (its test-bench load) is
replaced by the range; a joint's inline ``[joint.plant] Jj_kg_m2`` is refused for the
same reason as the overlap. Empty (``low == high``) and reversed ranges, duplicate joint
names, unknown keys (with a did-you-mean) and missing problem files are refused with one
line (:class:`~synth.core.errors.InputError`). See ``docs/commands/robot.md``.
"""

from __future__ import annotations

import hashlib
import json
import math
import re
import tomllib
from dataclasses import dataclass
from pathlib import Path

from .errors import InputError
from .problem import Problem, _unknown, load_problem, parse_problem

__all__ = ["JOINT_NAME", "Robot", "RobotJoint", "load_robot", "parse_robot"]

FORMAT = "synth robot 1"  # the version of a joint file's identity (see RobotJoint.identity)
JOINT_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")  # a ROS parameter name and a C identifier
TABLES = ("plant", "design", "requirements", "uncertainty")  # mergeable problem-file tables
ROBOT_TABLES = ("design", "requirements", "uncertainty")  # robot-wide ones
SCHEDULE_KEYS = ("cells", "target_loss")
TOP_LEVEL = {"name", "description", "controller", "joint", *ROBOT_TABLES, *SCHEDULE_KEYS}
JOINT_KEYS = {"name", "problem", "jj_range_kg_m2", *TABLES, *SCHEDULE_KEYS}
MAX_CELLS = 64  # per joint: a schedule of more cells than this is a configuration error
MAX_JOINTS = 64


@dataclass(frozen=True)
class RobotJoint:
    """One joint: its merged problem (plant ``Jj`` inside the range), the scheduled
    range of ``Jj`` [kg m^2] and the schedule's cell settings."""

    name: str
    problem: Problem
    jj_range: tuple[float, float]
    cells: int | None
    target_loss: float | None  # a fraction (0.02 is 2 %)
    spec: dict  # the merged table and settings: what identifies the joint's schedule

    @property
    def identity(self) -> str:
        """SHA-256 of :attr:`spec`: a finished joint file is reused only for this value."""
        text = json.dumps({"format": FORMAT, **self.spec}, sort_keys=True, default=str)
        return hashlib.sha256(text.encode("utf-8")).hexdigest()

    @property
    def box(self):
        """The other uncertain parameters (an :class:`~synth.core.uncertainty.UncertaintyBox`,
        empty when none), checked to hold their nominal values."""
        from .uncertainty import UncertaintyBox

        box = self.problem.uncertainty or UncertaintyBox.empty(self.problem.plant,
                                                               self.problem.design)
        try:
            return box.checked()
        except InputError as err:
            raise InputError(f"{self.problem.source}: {err}") from err


@dataclass(frozen=True)
class Robot:
    name: str
    description: str
    controller: str
    joints: tuple[RobotJoint, ...]
    source: str
    text: str

    @property
    def sha256(self) -> str:
        return hashlib.sha256(self.text.encode("utf-8")).hexdigest()


def load_robot(path: str | Path) -> Robot:
    """Read and validate a robot file (module doc); one-line InputError on bad input.
    A bare name that is no file is a robot file shipped with synth (``robot_example``)."""
    source = Path(path)
    label = str(path)
    if not source.is_file():
        from .problem import bundled_problem_path

        bundled = bundled_problem_path(str(path))  # e.g. robot_example, shipped with synth
        if "/" in str(path) or str(path).endswith(".toml") or not bundled.is_file():
            raise InputError(f"{label}: no such robot file")
        source, label = Path(str(bundled)), f"{path}.toml (bundled)"
    try:
        text = source.read_text(encoding="utf-8")
        data = tomllib.loads(text)
    except UnicodeDecodeError as err:
        raise InputError(f"{label}: not a UTF-8 text file ({err.reason})") from err
    except tomllib.TOMLDecodeError as err:
        raise InputError(f"{label}: not valid TOML: {err}") from err
    except OSError as err:
        raise InputError(f"{label}: cannot read ({err.strerror})") from err
    return parse_robot(data, label, text, source.parent)


def parse_robot(data: dict, label: str = "<robot>", text: str = "",
                folder: Path | None = None) -> Robot:
    """Validate a robot file already parsed from TOML; ``folder`` resolves the joints'
    ``problem`` paths (see :func:`load_robot`)."""
    folder = folder or Path(".")
    for key in data:
        if key not in TOP_LEVEL:
            raise _unknown(label, "", key, TOP_LEVEL)
    name = _text(label, "name", data.get("name", Path(label).stem))
    description = _text(label, "description", data.get("description", ""))
    controller = _text(label, "controller", data.get("controller", "sea_joint_controller"))
    if not JOINT_NAME.match(controller):
        raise InputError(f"{label}: controller = {controller!r}: a ROS node name (letters, "
                         "digits, _; starting with a letter)")
    wide = {}
    for table in ROBOT_TABLES:
        if table in data:
            if not isinstance(data[table], dict):
                raise InputError(f"{label}: {table} must be a table [{table}]")
            wide[table] = data[table]
    defaults = _schedule_settings(label, "", data, {})
    entries = data.get("joint")
    if entries is None:
        raise InputError(f"{label}: no joints: add [[joint]] entries (name, problem or "
                         "[joint.plant], jj_range_kg_m2)")
    if not isinstance(entries, list) or not all(isinstance(e, dict) for e in entries):
        raise InputError(f"{label}: joint must be an array of tables [[joint]]")
    if not entries:
        raise InputError(f"{label}: no joints: add [[joint]] entries")
    if len(entries) > MAX_JOINTS:
        raise InputError(f"{label}: {len(entries)} joints; at most {MAX_JOINTS} per file")
    joints, seen = [], {}
    for index, entry in enumerate(entries):
        joint = _parse_joint(label, index, entry, wide, defaults, folder)
        if joint.name in seen:
            raise InputError(f"{label}: joint {joint.name!r} is named twice (joints "
                             f"{seen[joint.name] + 1} and {index + 1}); joint names must differ")
        seen[joint.name] = index
        joints.append(joint)
    return Robot(name, description, controller, tuple(joints), label, text)


def _text(label: str, key: str, value) -> str:
    if not isinstance(value, str):
        raise InputError(f"{label}: {key} = {value!r} must be a string")
    return value


def _schedule_settings(label: str, where: str, table: dict, defaults: dict) -> dict:
    """``cells`` (an integer 1..MAX_CELLS) and ``target_loss`` (a fraction in (0, 1), or a
    string such as ``"2%"``) of a table, over ``defaults``."""
    settings = dict(defaults)
    if "cells" in table:
        cells = table["cells"]
        if isinstance(cells, bool) or not isinstance(cells, int) or not 1 <= cells <= MAX_CELLS:
            raise InputError(f"{label}: {where}cells = {cells!r} must be an integer from 1 to "
                             f"{MAX_CELLS}")
        settings["cells"] = cells
    if "target_loss" in table:
        raw = table["target_loss"]
        value = raw
        if isinstance(raw, str) and raw.strip().endswith("%"):
            try:
                value = float(raw.strip()[:-1]) / 100
            except ValueError:
                value = None
        if (isinstance(value, bool) or not isinstance(value, int | float)
                or not 0 < value < 1):
            raise InputError(f"{label}: {where}target_loss = {raw!r} must be a fraction in "
                             "(0, 1) or a percentage such as \"2%\"")
        settings["target_loss"] = float(value)
    return settings


def _actuator_table(label: str, where: str, value, folder: Path) -> tuple[dict, str]:
    """The problem file of a joint's ``problem`` key, as a table, and its label. Read by
    :func:`~synth.core.problem.load_problem` first (its one-line errors, bundled names)."""
    if not isinstance(value, str) or not value.strip():
        raise InputError(f"{label}: {where}problem = {value!r} must be a problem file path")
    if value.endswith(".json"):
        raise InputError(f"{label}: {where}problem = {value!r}: a joint's actuator is a "
                         "problem file (.toml), not a result")
    candidate = folder / value
    bare = "/" not in value and not value.endswith(".toml")
    path = value if bare and not candidate.is_file() else candidate
    try:
        problem = load_problem(path)
    except InputError as err:
        raise InputError(f"{label}: {where}{err}") from err
    return tomllib.loads(problem.text), problem.source


def _parse_joint(label: str, index: int, entry: dict, wide: dict, defaults: dict,
                 folder: Path) -> RobotJoint:
    raw_name = entry.get("name")
    if raw_name is None:
        raise InputError(f"{label}: joint {index + 1} has no name")
    if not isinstance(raw_name, str) or not JOINT_NAME.match(raw_name):
        raise InputError(f"{label}: joint {index + 1}: name = {raw_name!r}: a ROS joint name "
                         "(letters, digits, _; starting with a letter)")
    where = f"joint {raw_name!r}: "
    for key in entry:
        if key not in JOINT_KEYS:
            raise _unknown(label, f"in {where[:-2]} ", key, JOINT_KEYS)
    for table in TABLES:
        if table in entry and not isinstance(entry[table], dict):
            raise InputError(f"{label}: {where}{table} must be a table [joint.{table}]")
    base, actuator = ({}, None)
    if "problem" in entry:
        base, actuator = _actuator_table(label, where, entry["problem"], folder)
    elif "plant" not in entry:
        raise InputError(f"{label}: {where}no actuator: give problem = \"file.toml\" or a "
                         "[joint.plant] table")
    merged: dict = {}
    for table in TABLES:
        parts = [base.get(table), wide.get(table), entry.get(table)]
        if any(p is not None for p in parts):
            merged[table] = {k: v for part in parts if isinstance(part, dict)
                             for k, v in part.items()}
    for key in ("environment", "readiness"):  # kept from the actuator file, as it says them
        if key in base:
            merged[key] = base[key]
    origins = [name for name, part in (("the joint's", entry), ("the robot-wide", wide),
                                       (f"{actuator}'s", base))
               if "Jj_kg_m2" in (part.get("uncertainty") or {})]
    jj_range = _jj_range(label, where, entry, merged, origins[0] if origins else "")
    merged.setdefault("plant", {})["Jj_kg_m2"] = 0.5 * (jj_range[0] + jj_range[1])
    merged["name"] = raw_name
    joint_label = f"{label}: joint {raw_name!r}"
    problem = parse_problem(merged, joint_label, json.dumps(merged, sort_keys=True, default=str))
    settings = _schedule_settings(label, where, entry, defaults)
    spec = {"joint": raw_name, "problem": merged, "jj_range_kg_m2": list(jj_range),
            "cells": settings.get("cells"), "target_loss": settings.get("target_loss"),
            "actuator": actuator}
    joint = RobotJoint(raw_name, problem, jj_range, settings.get("cells"),
                       settings.get("target_loss"), spec)
    joint.box  # noqa: B018 -- the other ranges must hold their nominal values: refused now
    return joint


def _jj_range(label: str, where: str, entry: dict, merged: dict, origin: str
              ) -> tuple[float, float]:
    """The scheduled ``Jj`` range: ``jj_range_kg_m2``, else an ``[uncertainty] Jj_kg_m2``
    (removed from the merged table: Jj is scheduled, not uncertain); module doc."""
    uncertain = (merged.get("uncertainty") or {}).get("Jj_kg_m2")
    if isinstance(entry.get("plant"), dict) and "Jj_kg_m2" in entry["plant"]:
        raise InputError(f"{label}: {where}[joint.plant] Jj_kg_m2 and the scheduled Jj range "
                         "give Jj twice; give only jj_range_kg_m2 = [LOW, HIGH]")
    if "jj_range_kg_m2" in entry:
        if uncertain is not None:
            raise InputError(f"{label}: {where}jj_range_kg_m2 overlaps {origin} [uncertainty] "
                             f"Jj_kg_m2 = {uncertain!r} (Jj scheduled and uncertain at once); "
                             "remove one (without jj_range_kg_m2 that range is scheduled)")
        value = entry["jj_range_kg_m2"]
        if (not isinstance(value, list) or len(value) != 2
                or any(isinstance(v, bool) or not isinstance(v, int | float) for v in value)):
            raise InputError(f"{label}: {where}jj_range_kg_m2 = {value!r}: expected [LOW, HIGH] "
                             "in kg m^2")
        low, high = float(value[0]), float(value[1])
    elif uncertain is not None:
        from .uncertainty import parse_range

        if isinstance(uncertain, str):
            text = f"{where}[uncertainty] Jj_kg_m2"
            low, high = parse_range("Jj", uncertain, (merged.get("plant") or {}).get(
                "Jj_kg_m2"), f"{label}: {text}")
        elif (isinstance(uncertain, list) and len(uncertain) == 2 and all(
                isinstance(v, int | float) and not isinstance(v, bool) for v in uncertain)):
            low, high = float(uncertain[0]), float(uncertain[1])
        else:
            raise InputError(f"{label}: {where}[uncertainty] Jj_kg_m2 = {uncertain!r}: "
                             "expected [LOW, HIGH]")
        merged["uncertainty"] = {k: v for k, v in merged["uncertainty"].items()
                                 if k != "Jj_kg_m2"}
        if not merged["uncertainty"]:
            del merged["uncertainty"]
    else:
        raise InputError(f"{label}: {where}missing jj_range_kg_m2 = [LOW, HIGH] (the joint "
                         "inertia over the workspace, kg m^2)")
    shown = f"{where}jj_range_kg_m2 = [{low!r}, {high!r}]"
    if not (math.isfinite(low) and math.isfinite(high)):
        raise InputError(f"{label}: {shown}: bounds must be finite")
    if low <= 0:
        raise InputError(f"{label}: {shown}: inertias must be positive")
    if low > high:
        raise InputError(f"{label}: {shown} is reversed; give [LOW, HIGH] with LOW < HIGH")
    if not high > low * (1 + 1e-9):
        raise InputError(f"{label}: {shown} is empty (LOW = HIGH): one inertia needs no "
                         "schedule (synth optimize); give LOW < HIGH")
    return low, high

