"""The ros2_control parameter layout: per-joint nested parameters and their schema.

A ros2_control controller reads its parameters from ``<controller>: ros__parameters:``
with a ``joints`` list and one map per joint (as ``joint_trajectory_controller`` reads
``gains: <joint>: {p, i, d, ...}``). ``synth export --format ros2`` writes::

    sea_joint_controller:
      ros__parameters:
        joints: [sea_joint]
        tool: synth 0.1.0
        problem_sha256: ...
        gains:
          sea_joint: {k1: ..., b1: ..., k2: ..., b2: ..., filter_cutoff_rad_s: ...,
                      sample_rate_hz: ..., velocity_estimator: ..., estimator_b0: ..., ...}
        verification:
          sea_joint: {verified: true, stiffness_nm_per_rad: ..., l1_disk: ..., ...}

and ``--format ros2-schema`` the same parameters declared in the generate_parameter_library
YAML style (``type``, ``default_value``, ``description`` with the unit, ``validation``;
``__map_joints`` for the per-joint maps), so that a C++ controller generated from it
validates what it loads. Conventions: SI units; ``.nan`` means "none" or "not available"
(no filter, as in every ROS 2 export; a margin not computed, a delay margin that is
infinite); a sample rate of ``0.0`` means a controller verified in continuous time only.
The gains are the FSF gains of eq. (2), ``tau_m = -(K1 + B1 s) th_m + (K2 + B2 s) th_s``
(paper Sec. II-A).
"""

from __future__ import annotations

import math

from ..core.errors import InputError
from ..core.robot import JOINT_NAME

# (name, type, row key or None, description, validation)
GAIN_FIELDS = (
    ("k1", "double", "K1_nm_per_rad", "FSF gain K1 on the motor angle th_m [Nm/rad] (eq. 2)",
     None),
    ("b1", "double", "B1_nm_s_per_rad", "FSF gain B1 on the motor velocity [Nm s/rad] (eq. 2)",
     None),
    ("k2", "double", "K2_nm_per_rad", "FSF gain K2 on the spring deflection th_s [Nm/rad] "
     "(eq. 2)", None),
    ("b2", "double", "B2_nm_s_per_rad", "FSF gain B2 on the spring deflection rate "
     "[Nm s/rad] (eq. 2)", None),
    ("filter_cutoff_rad_s", "double", "filter_cutoff_rad_s", "derivative-filter cutoff wf of "
     "F = wf/(s + wf) [rad/s] (eq. 5); .nan: no filter", None),
    ("sample_rate_hz", "double", None, "verified controller rate fs [Hz]; 0.0: verified in "
     "continuous time only (no discrete controller)", {"gt_eq<>": [0.0]}),
    ("compute_delay_samples", "double", None, "verified computation delay d [samples] from "
     "sampling to the torque update", {"gt_eq<>": [0.0]}),
    ("transport_delay_s", "double", None, "verified transport delay T [s] on top of the "
     "computation delay", {"gt_eq<>": [0.0]}),
    ("velocity_estimator", "string", None, "velocity estimator the verdict holds for; '': "
     "continuous only", {"one_of<>": [["", "backward", "tustin", "filtered"]]}),
    ("estimator_b0", "double", None, "estimator v[k] = b0 th[k] + b1 th[k-1] - a1 v[k-1]: "
     "b0 [1/s]", None),
    ("estimator_b1", "double", None, "estimator coefficient b1 [1/s]", None),
    ("estimator_a1", "double", None, "estimator coefficient a1 [-]", None),
)
VERIFICATION_FIELDS = (
    ("verified", "bool", "verified", "every required check of synth verify held", None),
    ("readiness_grade", "string", "readiness_grade", "hardware readiness: robust, marginal or "
     "fragile (synth's documented thresholds)",
     {"one_of<>": [["robust", "marginal", "fragile", ""]]}),
    ("stiffness_nm_per_rad", "double", "stiffness_nm_per_rad", "low-frequency stiffness "
     "k = K1 Ks / (Ks + K1 + K2) [Nm/rad]", None),
    ("stiffness_ratio", "double", "stiffness_ratio", "k / Ks [-]", None),
    ("psi_rad", "double", "psi_rad", "phase allowance psi of the certificate [rad]",
     {"bounds<>": [0.0, math.pi / 2]}),
    ("delay_s", "double", "delay_s", "design-model input delay T [s] (eq. 4)",
     {"gt_eq<>": [0.0]}),
    ("l1_disk", "double", "L1_disk", "min |1 + L1| (disk margin of the motor loop) [-]", None),
    ("l2_disk", "double", "L2_disk", "min |1 + L2| [-]", None),
    ("l1_phase_margin_deg", "double", "L1_phase_margin_deg", "phase margin of L1 [deg]", None),
    ("l2_phase_margin_deg", "double", "L2_phase_margin_deg", "phase margin of L2 [deg]", None),
    ("l1_delay_margin_s", "double", "L1_delay_margin_s", "delay margin of L1 [s]; .nan: "
     "infinite or not computed", None),
    ("l3_disk", "double", "L3_disk", "min |1 + L3| of the joint loop [-]; .nan: not "
     "computed", None),
    ("joint_least_damping_ratio", "double", "joint_least_damping_ratio", "least damping "
     "ratio of the joint-port poles [-]", None),
    ("digitally_verified", "bool", None, "the sampled-data verdict at sample_rate_hz held",
     None),
)
DIGITAL_KEYS = {"sample_rate_hz": "sample_rate_hz",
                "compute_delay_samples": "compute_delay_samples",
                "transport_delay_s": "transport_delay_s", "velocity_estimator": "velocity",
                "estimator_b0": "estimator_b0", "estimator_b1": "estimator_b1",
                "estimator_a1": "estimator_a1", "digitally_verified": "digitally_verified"}
REQUIRED = ("k1", "b1", "k2", "b2")
ROW_KEYS = {name: key for name, _, key, _, _ in (*GAIN_FIELDS, *VERIFICATION_FIELDS) if key}


def joint_names(text: str | None, designs: int) -> list[str]:
    """One ROS joint name per design: ``--joint a,b,...`` or ``sea_joint`` (``sea_joint_<i>``
    for several designs, e.g. a sweep's points)."""
    if text is None:
        return ["sea_joint"] if designs == 1 else [f"sea_joint_{i}" for i in range(designs)]
    names = [n.strip() for n in text.split(",")]
    bad = [n for n in names if not JOINT_NAME.match(n)]
    if bad:
        raise InputError(f"--joint {bad[0]!r}: a ROS parameter name (letters, digits, _; "
                         "starting with a letter)")
    if len(set(names)) != len(names):
        raise InputError(f"--joint {text!r}: the names must differ")
    if len(names) != designs:
        raise InputError(f"--joint {text!r}: {len(names)} name(s) for {designs} design(s)")
    return names


def _value(kind: str, value):
    if kind == "bool":
        return bool(value)
    if kind == "string":
        return "" if value is None else str(value)
    return math.nan if value is None else float(value)


def _joint_maps(row: dict) -> tuple[dict, dict]:
    digital = row.get("digital_controller") or {}
    maps = []
    for fields in (GAIN_FIELDS, VERIFICATION_FIELDS):
        values = {}
        for name, kind, key, _, _ in fields:
            raw = None
            if key is not None:
                raw = row.get(key)
            elif name in DIGITAL_KEYS:
                raw = digital.get(DIGITAL_KEYS[name])
            if name in ("sample_rate_hz", "compute_delay_samples",
                        "transport_delay_s") and raw is None:
                raw = 0.0  # none / continuous only
            if name.startswith("estimator_") and raw is None:
                raw = 0.0
            values[name] = _value(kind, raw)
        maps.append(values)
    return maps[0], maps[1]


def ros2_control_parameters(metadata: dict, rows: list[dict], node: str,
                            joints: list[str]) -> dict:
    """The nested ros2_control parameter tree (module docstring), one joint per row."""
    if len(joints) != len(rows):
        raise InputError(f"{len(joints)} joint name(s) for {len(rows)} design(s)")
    gains, verification = {}, {}
    for joint, row in zip(joints, rows, strict=True):
        gains[joint], verification[joint] = _joint_maps(row)
    params = {"joints": list(joints), "tool": metadata["tool"],
              "problem_sha256": metadata["problem_sha256"] or "",
              "gains": gains, "verification": verification}
    if "uncertainty" in metadata:
        params["robust_verified"] = bool(metadata["robust_verified"])
    return {node: {"ros__parameters": params}}


def parameter_schema(node: str) -> dict:
    """The parameters of :func:`ros2_control_parameters` in the generate_parameter_library
    YAML style: ``type``, ``default_value``, ``description``, ``read_only``, ``validation``."""

    def entry(name, kind, description, validation):
        item = {"type": kind, "description": description, "read_only": True}
        if name not in REQUIRED:  # the gains have no default: a file without them is refused
            item["default_value"] = {"double": math.nan, "bool": False, "string": ""}[kind]
        if validation:
            item["validation"] = validation
        return item

    def group(fields):
        return {"__map_joints": {name: entry(name, kind, text, validation)
                                 for name, kind, _, text, validation in fields}}

    schema = {
        "joints": {"type": "string_array", "default_value": [], "read_only": True,
                   "description": "SEA joints, one synth design each",
                   "validation": {"unique<>": None, "not_empty<>": None}},
        "tool": {"type": "string", "default_value": "", "read_only": True,
                 "description": "the synth version that wrote the file"},
        "problem_sha256": {"type": "string", "default_value": "", "read_only": True,
                           "description": "SHA-256 of the problem file the designs come from"},
        "robust_verified": {"type": "bool", "default_value": False, "read_only": True,
                            "description": "every design holds over its uncertainty box "
                            "(written only for robust results)"},
        "gains": group(GAIN_FIELDS),
        "verification": group(VERIFICATION_FIELDS),
    }
    return {node: schema}


# the schedule's verification summary per joint (synth robot): (parameter, summary key)
SCHEDULE_VERIFICATION = (
    ("verified", "verified"), ("cells", "cells"), ("worst_loss", "worst_loss"),
    ("stiffness_low_nm_per_rad", "stiffness_low_nm_per_rad"),
    ("stiffness_high_nm_per_rad", "stiffness_high_nm_per_rad"),
    ("psi_rad", "psi_rad"), ("phase_margin_deg", "phase_margin_deg"),
    ("delay_s", "delay_s"), ("uncertainty", "uncertainty"),
    ("digitally_verified", None))  # None: from the joint's digital controller (below)


def ros2_schedule_parameters(metadata: dict, schedules: list[tuple[str, object, dict]],
                             node: str) -> dict:
    """The ros2_control tree of pose-scheduled joints (``synth robot``): per joint, under
    ``gains: <joint>:``, the breakpoints of the scheduling parameter
    (``jj_breakpoints_kg_m2``) and ``k1``, ``b1``, ``k2``, ``b2`` with one element per
    breakpoint, interpolated as :class:`~synth.core.schedule_table.ScheduleTable` says
    (``interpolation: linear``: linear between breakpoints, clamped outside; verified only
    inside the range). ``schedules`` holds ``(joint, table, summary)``; the summary's
    keys of :data:`SCHEDULE_VERIFICATION` go under ``verification: <joint>:``. A digital
    joint (its summary's ``sampled_design``) carries its rate, delays and estimator
    coefficients as the plain digital export does (:data:`DIGITAL_KEYS`; ``sample_rate_hz:
    0.0``: continuous), and ``digitally_verified``."""
    from .firmware import schedule_controller

    gains, verification = {}, {}
    for joint, table, summary in schedules:
        if not JOINT_NAME.match(joint):
            raise InputError(f"joint {joint!r}: a ROS parameter name (letters, digits, _; "
                             "starting with a letter)")
        key = f"{table.parameter.lower()}_breakpoints_{_unit_suffix(table.unit)}"
        gains[joint] = {"interpolation": table.interpolation, key: list(table.breakpoints),
                        **{name.lower(): [float(getattr(g, name)) for g in table.gains]
                           for name in ("K1", "B1", "K2", "B2")},
                        "filter_cutoff_rad_s": _value("double",
                                                      summary.get("filter_cutoff_rad_s"))}
        controller = schedule_controller(summary)
        gains[joint]["sample_rate_hz"] = 0.0  # continuous, unless:
        for name, kind, _, _, _ in GAIN_FIELDS if controller else ():
            if name in DIGITAL_KEYS:
                gains[joint][name] = _value(kind, controller[DIGITAL_KEYS[name]])
        controller = controller or {}
        verification[joint] = {name: _value(
            "bool" if name == "verified" else "string" if name == "uncertainty" else "double",
            summary.get(field)) for name, field in SCHEDULE_VERIFICATION if field}
        verification[joint]["cells"] = int(summary["cells"])
        verification[joint]["digitally_verified"] = bool(controller.get("digitally_verified"))
    params = {"joints": [joint for joint, _, _ in schedules], "tool": metadata["tool"],
              "robot": metadata["robot"], "robot_sha256": metadata["robot_sha256"],
              "gains": gains, "verification": verification}
    return {node: {"ros__parameters": params}}


# the scheduled verification map's types (the rest are doubles)
SCHEDULE_TYPES = {"verified": "bool", "cells": "int", "uncertainty": "string",
                  "digitally_verified": "bool"}
SCHEDULE_DESCRIPTIONS = {
    "verified": "every cell of the schedule verified (interpolated gains, docs/theory.md §15)",
    "cells": "cells of the schedule (breakpoints - 1)",
    "worst_loss": "worst stiffness loss against the pointwise optimum, sampled at the "
                  "breakpoints and the cells' midpoints [-]",
    "stiffness_low_nm_per_rad": "stiffness at the low end of the range [Nm/rad]",
    "stiffness_high_nm_per_rad": "stiffness at the high end of the range [Nm/rad]",
    "psi_rad": "phase allowance psi the schedule was verified for [rad]",
    "phase_margin_deg": "required phase margin [deg]",
    "delay_s": "design-model input delay T [s] (eq. 4)",
    "uncertainty": "the other uncertain parameters the cells were verified over",
    "digitally_verified": "every cell verified for the digital controller at sample_rate_hz "
                          "too (docs/theory.md §15); false: continuous time only",
}


def schedule_schema(node: str, parameter: str = "jj", unit: str = "kg m^2") -> dict:
    """The parameters of :func:`ros2_schedule_parameters` in the generate_parameter_library
    YAML style (as :func:`parameter_schema` for one gain set): per joint, the breakpoints
    and the four gain arrays (``double_array``, required: a file without them is refused),
    and the controller settings of :data:`GAIN_FIELDS` with their defaults. The gain
    arrays must have as many elements as the breakpoints; generate_parameter_library has
    no validator across two parameters, so the descriptions say it and the controller
    checks it."""
    breakpoints = f"{parameter.lower()}_breakpoints_{_unit_suffix(unit)}"

    def array(text, validation):
        return {"type": "double_array", "description": text, "read_only": True,
                "validation": validation}

    gains = {
        "interpolation": {"type": "string", "default_value": "linear", "read_only": True,
                          "description": "linear between breakpoints, clamped outside "
                                         "(verified only inside the range)",
                          "validation": {"one_of<>": [["linear"]]}},
        breakpoints: array(f"scheduling parameter {parameter} at the breakpoints, "
                           f"increasing [{unit}]",
                           {"not_empty<>": None, "unique<>": None,
                            "lower_element_bounds<>": [0.0]}),
        **{name: array(f"{text}; one element per breakpoint", {"not_empty<>": None})
           for name, _, _, text, _ in GAIN_FIELDS if name in REQUIRED},
    }
    for name, kind, _, text, validation in GAIN_FIELDS:
        if name not in REQUIRED:
            gains[name] = {"type": kind, "read_only": True, "description": text,
                           "default_value": {"double": math.nan, "string": ""}[kind],
                           **({"validation": validation} if validation else {})}
    verification = {}
    for name, _ in SCHEDULE_VERIFICATION:
        kind = SCHEDULE_TYPES.get(name, "double")
        verification[name] = {"type": kind, "read_only": True,
                              "description": SCHEDULE_DESCRIPTIONS[name],
                              "default_value": {"double": math.nan, "bool": False,
                                                "int": 0, "string": ""}[kind]}
    schema = {
        "joints": {"type": "string_array", "default_value": [], "read_only": True,
                   "description": "SEA joints, one pose schedule each",
                   "validation": {"unique<>": None, "not_empty<>": None}},
        "tool": {"type": "string", "default_value": "", "read_only": True,
                 "description": "the synth version that wrote the file"},
        "robot": {"type": "string", "default_value": "", "read_only": True,
                  "description": "the robot file's name"},
        "robot_sha256": {"type": "string", "default_value": "", "read_only": True,
                         "description": "SHA-256 of the robot file the schedules come from"},
        "gains": {"__map_joints": gains},
        "verification": {"__map_joints": verification},
    }
    return {node: schema}


def _unit_suffix(unit: str) -> str:
    """A unit as the suffix of a parameter name (``kg m^2`` -> ``kg_m2``)."""
    return {"kg m^2": "kg_m2", "Nm s/rad": "nm_s_per_rad", "Nm/rad": "nm_per_rad"}[unit]
