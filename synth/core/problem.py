"""Problem files: plant, gains, design model and requirements from TOML (stdlib ``tomllib``).

Keys carry their units. The bundled ``valkyrie`` problem (paper Table I) ships with
the package and is read through ``importlib.resources``.
"""

from __future__ import annotations

import difflib
import json
import math
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING

from .errors import InputError
from .model import DesignModel, Gains, Plant
from .requirements import CERTIFICATES, MAX_JOINT_MARGIN, Requirements
from .uncertainty import UncertaintyBox, box_from_json, box_from_table

if TYPE_CHECKING:
    from .environment import Environment

__all__ = ["CERTIFICATES", "MAX_JOINT_MARGIN", "Problem", "Requirements", "bundled_problem_path",
           "load_problem", "problem_from_result"]


SCHEMA: dict[str, dict[str, str]] = {
    "plant": {"Jm_kg_m2": "motor inertia", "Bm_nm_s_per_rad": "motor damping",
              "Ks_nm_per_rad": "spring stiffness", "Jj_kg_m2": "joint inertia"},
    "gains": {"K1_nm_per_rad": "K1", "B1_nm_s_per_rad": "B1", "K2_nm_per_rad": "K2",
              "B2_nm_s_per_rad": "B2"},
    "design": {"delay_s": "delay", "filter_cutoff_hz": "derivative-filter cutoff",
               "sample_rate_hz": "digital loop rate", "compute_delay_samples":
               "computation delay in samples", "velocity": "velocity estimator"},
    "requirements": {"psi_rad": "phase allowance psi", "phase_margin_deg": "phase margin",
                     "certificate": "certificate", "joint_margin": "joint-loop disk margin"},
    "environment": {"stiffness_nm_per_rad": "environment stiffness ke",
                    "damping_nm_s_per_rad": "environment damping be",
                    "mass_kg_m2": "environment inertia me"},
}
OPTIONAL = {("design", "filter_cutoff_hz"), ("design", "sample_rate_hz"),
            ("design", "compute_delay_samples"), ("design", "velocity"),
            ("requirements", "certificate"), ("requirements", "joint_margin"), ("gains", None),
            ("environment", None), *(("environment", key) for key in SCHEMA["environment"])}
TOP_LEVEL = {"name", "description", "uncertainty", "readiness", *SCHEMA}


@dataclass(frozen=True)
class Problem:
    """A problem file's content. ``gains`` is None when the file gives none."""

    name: str
    plant: Plant
    gains: Gains | None
    design: DesignModel
    requirements: Requirements
    source: str
    text: str  # the file's bytes as text, for provenance hashes
    digital: dict | None = None  # sample_rate_hz, compute_delay_samples, velocity (or None)
    uncertainty: UncertaintyBox | None = None  # the [uncertainty] box, if the file has one
    uncertainty_table: dict | None = None  # its text, re-read around the values in force
    environment: Environment | None = None  # from [environment]; None when absent
    readiness: object = None  # [readiness] grade thresholds (synth.analysis.readiness.Thresholds)


def bundled_problem_path(name: str = "valkyrie"):
    """The bundled problem file ``name`` (a Traversable usable as a path)."""
    return resources.files("synth.problems") / f"{name}.toml"


def load_problem(path: str | Path | None = None) -> Problem:
    """Read and validate a problem file; None gives the bundled valkyrie problem.

    A ``.json`` path is read as a result file of ``synth optimize --out`` instead.

    Raises :class:`~synth.core.errors.InputError` with a one-line message naming file, key
    and value on any unknown key (with a did-you-mean), missing key or bad value.
    """
    if path is None:
        source = bundled_problem_path()
        label = "valkyrie.toml (bundled)"
    else:
        source = Path(path)
        label = str(path)
        if not source.is_file():
            bundled = bundled_problem_path(str(path))
            if bundled.is_file():
                source, label = bundled, f"{path}.toml (bundled)"
            else:
                raise InputError(f"{label}: no such problem file")
    try:
        text = source.read_text(encoding="utf-8")
        if str(source).endswith(".json"):
            data = json.loads(text)
            if not isinstance(data, dict):
                raise InputError(f"{label}: a result file holds one JSON object")
            return problem_from_result(data, label, text)
        data = tomllib.loads(text)
    except UnicodeDecodeError as err:
        raise InputError(f"{label}: not a UTF-8 text file ({err.reason})") from err
    except json.JSONDecodeError as err:
        raise InputError(f"{label}: not valid JSON: {err}") from err
    except tomllib.TOMLDecodeError as err:
        raise InputError(f"{label}: not valid TOML: {err}") from err
    return parse_problem(data, label, text)


def _unknown(label: str, where: str, key: str, known) -> InputError:
    hint = difflib.get_close_matches(key, list(known), n=1)
    suggestion = f"; did you mean {hint[0]!r}?" if hint else f"; expected one of {sorted(known)}"
    return InputError(f"{label}: unknown key {where}{key!r}{suggestion}")


def _number(label: str, table: str, key: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise InputError(f"{label}: [{table}] {key} = {value!r} must be a number")
    if not math.isfinite(value):
        raise InputError(f"{label}: [{table}] {key} = {value!r} must be finite")
    return float(value)


def parse_problem(data: dict, label: str = "<problem>", text: str = "") -> Problem:
    """Validate a problem already parsed from TOML (see :func:`load_problem`)."""
    for key in data:
        if key not in TOP_LEVEL:
            raise _unknown(label, "", key, TOP_LEVEL)
    tables: dict[str, dict[str, object]] = {}
    for table, keys in SCHEMA.items():
        content = data.get(table)
        if content is None:
            if (table, None) in OPTIONAL:
                continue
            raise InputError(f"{label}: missing table [{table}]")
        if not isinstance(content, dict):
            raise InputError(f"{label}: {table} must be a table [{table}]")
        for key in content:
            if key not in keys:
                raise _unknown(label, f"in [{table}] ", key, keys)
        for key in keys:
            if key not in content and (table, key) not in OPTIONAL:
                raise InputError(f"{label}: missing key [{table}] {key} ({keys[key]})")
        tables[table] = content

    def value(table: str, key: str) -> float:
        return _number(label, table, key, tables[table][key])

    def checked(table: str, key: str, build):
        try:
            return build()
        except InputError as err:
            raise InputError(f"{label}: [{table}] {key} = {tables[table][key]!r}: {err}") from err

    plant_keys = SCHEMA["plant"]
    numbers = {k: value("plant", k) for k in plant_keys}
    for key, what in (("Jm_kg_m2", "inertia"), ("Ks_nm_per_rad", "stiffness"),
                      ("Jj_kg_m2", "inertia")):
        if numbers[key] <= 0:
            raise InputError(f"{label}: [plant] {key} = {numbers[key]!r}: {what} must be positive")
    if numbers["Bm_nm_s_per_rad"] < 0:
        raise InputError(f"{label}: [plant] Bm_nm_s_per_rad = {numbers['Bm_nm_s_per_rad']!r}: "
                         "damping must be non-negative")
    plant = Plant(numbers["Jm_kg_m2"], numbers["Bm_nm_s_per_rad"], numbers["Ks_nm_per_rad"],
                  numbers["Jj_kg_m2"])
    gains = None
    if "gains" in tables:
        gains = Gains(*(value("gains", k) for k in SCHEMA["gains"]))
    delay = value("design", "delay_s")
    if delay < 0:
        raise InputError(f"{label}: [design] delay_s = {delay!r}: delay must be non-negative")
    cutoff = None
    if "filter_cutoff_hz" in tables["design"]:
        cutoff_hz = value("design", "filter_cutoff_hz")
        if cutoff_hz <= 0:
            raise InputError(f"{label}: [design] filter_cutoff_hz = {cutoff_hz!r}: cutoff must "
                             "be positive (leave the key out for no filter)")
        cutoff = 2 * math.pi * cutoff_hz
    design = DesignModel(delay, cutoff)
    psi = checked("requirements", "psi_rad",
                  lambda: Requirements(psi_rad=value("requirements", "psi_rad")))
    margin = checked("requirements", "phase_margin_deg",
                     lambda: Requirements(phase_margin_deg=value("requirements",
                                                                 "phase_margin_deg")))
    certificate = tables["requirements"].get("certificate", "design")
    checked("requirements", "certificate", lambda: Requirements(certificate=str(certificate)))
    joint = 0.0
    if "joint_margin" in tables["requirements"]:
        joint = checked("requirements", "joint_margin", lambda: Requirements(
            joint_margin=value("requirements", "joint_margin"))).joint_margin
    requirements = Requirements(psi.psi_rad, margin.phase_margin_deg, str(certificate), joint)
    name = str(data.get("name", Path(label.split(" ")[0]).stem))
    table = data.get("uncertainty")
    box = box_from_table(table, label, plant, design, check=False) if table is not None else None
    environment = None
    if "environment" in tables:
        from .environment import Environment  # loaded when a file has the table

        numbers = {k: value("environment", k) for k in tables["environment"]}
        try:
            environment = Environment(**numbers)
        except InputError as err:
            raise InputError(f"{label}: [environment]: {err}") from err
    thresholds = None
    if "readiness" in data:  # grade thresholds of synth.analysis.readiness
        from .thresholds import Thresholds

        thresholds = Thresholds.from_table(data["readiness"], label)
    return Problem(name, plant, gains, design, requirements, label, text,
                   _digital_settings(label, tables["design"], design), uncertainty=box,
                   uncertainty_table=table,
                   environment=environment, readiness=thresholds)


def _digital_settings(label: str, table: dict, design: DesignModel) -> dict | None:
    """``[design] sample_rate_hz`` etc., validated by building the sampled design."""
    from .sampling import sampled_design  # loaded when a file has a digital loop

    keys = ("compute_delay_samples", "velocity")
    if "sample_rate_hz" not in table:
        if any(key in table for key in keys):
            raise InputError(f"{label}: [design] {' and '.join(k for k in keys if k in table)} "
                             "needs sample_rate_hz")
        return None
    rate = _number(label, "design", "sample_rate_hz", table["sample_rate_hz"])
    samples = (_number(label, "design", "compute_delay_samples", table["compute_delay_samples"])
               if "compute_delay_samples" in table else 1.0)
    velocity = table.get("velocity")
    if velocity is not None and not isinstance(velocity, str):
        raise InputError(f"{label}: [design] velocity = {velocity!r} must be a string")
    try:
        sampled = sampled_design(rate, samples, velocity, design)
    except InputError as err:
        raise InputError(f"{label}: [design]: {err}") from err
    return {"sample_rate_hz": sampled.sample_rate_hz,
            "compute_delay_samples": sampled.compute_delay_samples,
            "velocity": sampled.velocity}


def problem_from_result(data: dict, label: str, text: str = "") -> Problem:
    """A Problem from a result JSON (``synth optimize --out``, ``synth verify --json``).

    Every table must be a JSON object and every value a finite number of the right kind
    (one-line :class:`~synth.core.errors.InputError` otherwise).
    """
    def table(key: str) -> dict:
        if key not in data:
            raise InputError(f"{label}: result file lacks key {key!r}")
        if not isinstance(data[key], dict):
            raise InputError(f"{label}: result file: {key} must be a JSON object")
        return data[key]

    def number(where: str, content: dict, key: str, optional: bool = False):
        if key not in content:
            if optional:
                return None
            raise InputError(f"{label}: result file lacks key {key!r}")
        if optional and content[key] is None:
            return None
        return _number(label, where, key, content[key])

    plant_data, gains_data = table("plant"), table("gains")
    design_data, req = table("design_model"), table("requirements")
    certificate = req.get("certificate")
    if not isinstance(certificate, str):
        raise InputError(f"{label}: result file: requirements.certificate must be a string")
    try:
        plant = Plant(*(number("plant", plant_data, k) for k in SCHEMA["plant"]))
        gains = Gains(*(number("gains", gains_data, k) for k in ("K1", "B1", "K2", "B2")))
        design = DesignModel(number("design_model", design_data, "delay_s"),
                             number("design_model", design_data, "filter_cutoff_rad_s", True))
        joint = number("requirements", req, "joint_margin", True)
        requirements = Requirements(number("requirements", req, "psi_rad"),
                                    number("requirements", req, "phase_margin_deg"),
                                    certificate, 0.0 if joint is None else joint)
        stored_box = (data.get("robust") or {}).get("uncertainty")
        box = box_from_json(stored_box, plant, design) if stored_box else None
    except InputError as err:
        if str(err).startswith(label):
            raise
        raise InputError(f"{label}: {err}") from err
    except (AttributeError, ValueError) as err:
        raise InputError(f"{label}: result file has a malformed entry ({err})") from err
    name = str(data.get("problem", Path(label).stem))
    sampled = (data.get("digital") or {}).get("sampled_design")
    digital = None if not sampled else {key: sampled.get(key) for key in (
        "sample_rate_hz", "compute_delay_samples", "velocity")}
    thresholds = None
    stored = (data.get("readiness") or {}).get("thresholds") if isinstance(
        data.get("readiness"), dict) else None
    if stored is not None:  # the grade thresholds the result was graded with
        from .thresholds import Thresholds

        thresholds = Thresholds.from_table(stored, f"{label}: readiness.thresholds")
    return Problem(name, plant, gains, design, requirements, label, text, digital,
                   uncertainty=box, readiness=thresholds)
