"""Gain tables for hardware: CSV, JSON, YAML, a C99 header and a ROS 2 parameter file.

One row per design (a sweep gives many), gains in SI units, under a metadata header
(plant, tool version, problem-file hash). The same input gives the same bytes.
"""

from __future__ import annotations

import csv
import io
import json
import math
import unicodedata

from ..core.errors import InputError
from ..core.version import version

FORMATS = ("csv", "json", "yaml", "c-header", "ros2")
COLUMNS = ("K1_nm_per_rad", "B1_nm_s_per_rad", "K2_nm_per_rad", "B2_nm_s_per_rad",
           "stiffness_nm_per_rad", "stiffness_ratio", "psi_rad", "delay_s",
           "filter_cutoff_rad_s", "L1_disk", "L2_disk", "L1_phase_margin_deg",
           "L2_phase_margin_deg", "L1_delay_margin_s", "verified")


def design_row(result: dict) -> dict:
    """One table row of a result: gains [SI], stiffness, settings, margins, verified."""
    gains, margins = result.get("gains") or {}, result.get("margins") or {}
    design, req = result.get("design_model") or {}, result.get("requirements") or {}
    L1, L2 = margins.get("L1") or {}, margins.get("L2") or {}
    return {
        "K1_nm_per_rad": gains.get("K1"), "B1_nm_s_per_rad": gains.get("B1"),
        "K2_nm_per_rad": gains.get("K2"), "B2_nm_s_per_rad": gains.get("B2"),
        "stiffness_nm_per_rad": result.get("stiffness_nm_per_rad"),
        "stiffness_ratio": result.get("stiffness_ratio"),
        "psi_rad": req.get("psi_rad"), "delay_s": design.get("delay_s"),
        "filter_cutoff_rad_s": design.get("filter_cutoff_rad_s"),
        "L1_disk": L1.get("disk"), "L2_disk": L2.get("disk"),
        "L1_phase_margin_deg": L1.get("phase_deg"), "L2_phase_margin_deg": L2.get("phase_deg"),
        "L1_delay_margin_s": L1.get("delay_margin_s"),
        "L3_disk": (result.get("joint_loop") or {}).get("disk"),
        "joint_least_damping_ratio": ((result.get("stability") or {}).get("joint") or {}).get(
            "least_damping_ratio"),
        "verified": bool(result.get("verified")),
        **_robust_columns(result),
    }


PLANT_KEYS = ("Jm_kg_m2", "Bm_nm_s_per_rad", "Ks_nm_per_rad", "Jj_kg_m2")
OBJECTS = ("gains", "margins", "design_model", "requirements", "joint_loop", "stability",
           "plant", "robust")


def _checked_result(result, label: str) -> dict:
    """A result whose tables are JSON objects (or absent), else a one-line InputError."""
    if not isinstance(result, dict):
        raise InputError(f"{label}: a design must be a JSON object, not {type(result).__name__}")
    for key in OBJECTS:
        if result.get(key) is not None and not isinstance(result[key], dict):
            raise InputError(f"{label}: {key} must be a JSON object")
    for key in ("L1", "L2"):
        if not isinstance((result.get("margins") or {}).get(key) or {}, dict):
            raise InputError(f"{label}: margins.{key} must be a JSON object")
    if not isinstance((result.get("stability") or {}).get("joint") or {}, dict):
        raise InputError(f"{label}: stability.joint must be a JSON object")
    return result


def _checked_box(box, label: str) -> dict:
    """A stored uncertainty box: parameter names to ``[lo, hi]`` finite numbers."""
    if not isinstance(box, dict) or not all(
            isinstance(k, str) and isinstance(v, list) and len(v) == 2
            and all(isinstance(b, int | float) and not isinstance(b, bool) and math.isfinite(b)
                    for b in v) for k, v in box.items()):
        raise InputError(f"{label}: robust.uncertainty must map names to [LO, HI] numbers")
    return {_encodable(k): [float(lo), float(hi)] for k, (lo, hi) in box.items()}


def _checked_row(row: dict, label: str) -> dict:
    """Every exported value a number (or absent); gains finite."""
    if "uncertainty" in row:
        row = {**row, "uncertainty": _checked_box(row["uncertainty"], label),
               "robust_verified": bool(row["robust_verified"])}
    for key, value in row.items():
        if key in ("verified", "robust_verified", "uncertainty"):
            continue
        if value is not None and (isinstance(value, bool) or not isinstance(value, int | float)):
            raise InputError(f"{label}: {key} = {value!r} must be a number")
        if key[:2] in ("K1", "B1", "K2", "B2") and (value is None or not math.isfinite(value)):
            raise InputError(f"{label}: gain {key} = {value!r} must be a finite number")
    return {k: v if k in ("verified", "robust_verified", "uncertainty") else _finite_or_none(v)
            for k, v in row.items()}


def one_line(text: str, ascii_only: bool = False) -> str:
    """Untrusted text (a problem name from a file) made safe for a comment line: line
    breaks, control and format characters, lone surrogates and (with ``ascii_only``)
    everything outside printable ASCII become ``\\uXXXX`` escapes; ``/*`` and ``*/``
    are broken up so that no C comment can end or nest early."""
    out = []
    for char in text:
        category = unicodedata.category(char)
        if (category[0] == "C" or category in ("Zl", "Zp")
                or (ascii_only and not 32 <= ord(char) < 127)):
            out.append(f"\\u{ord(char):04x}" if ord(char) < 0x10000 else f"\\U{ord(char):08x}")
        else:
            out.append(char)
    text = "".join(out).replace("*/", "* /").replace("/*", "/ *")
    return text.replace("??", "?\\?") if ascii_only else text  # no C trigraphs


def _encodable(text: str) -> str:
    """``text`` with lone surrogates (not UTF-8 encodable) escaped; all else kept."""
    return "".join(f"\\u{ord(c):04x}" if unicodedata.category(c) == "Cs" else c
                   for c in text)


def _finite_or_none(value) -> float | None:
    return None if value is None or not math.isfinite(value) else float(value)


def _robust_columns(result: dict) -> dict:
    """A robust result's box and verdict (``synth optimize --uncertain``), else nothing."""
    robust = result.get("robust")
    if not robust:
        return {}
    return {"robust_verified": bool(robust.get("verified")),
            "uncertainty": robust.get("uncertainty", {})}


def _describe_box(box: dict) -> str:
    return ", ".join(f"{k} = [{lo!r}, {hi!r}]" for k, (lo, hi) in box.items()) or "none"


def table_from_result(data: dict, label: str) -> tuple[dict, list[dict]]:
    """(metadata, rows) from a result of `synth optimize --out` or `synth sweep --out`.

    Untrusted input: every table is checked to be a JSON object and every exported value
    a number (one-line :class:`~synth.core.errors.InputError` otherwise).
    """
    results = data["points"] if "points" in data else [data]
    if not isinstance(results, list):
        raise InputError(f"{label}: points must be a JSON list")
    results = [_checked_result(r, label) for r in results]
    with_gains = [r for r in results if r.get("gains")]
    rows = [_checked_row(design_row(r), label) for r in with_gains]
    if not rows:
        raise InputError(f"{label}: holds no design with gains to export")
    first = with_gains[0]
    if not isinstance(first.get("plant"), dict):
        raise InputError(f"{label}: not a synth result file (no plant)")
    for key, value in first["plant"].items():
        if key not in PLANT_KEYS or isinstance(value, bool) or not isinstance(
                value, int | float) or not math.isfinite(value):
            raise InputError(f"{label}: plant {key!r} = {value!r}: expected one of "
                             f"{', '.join(PLANT_KEYS)} with a finite number")
    problem = data.get("problem", first.get("problem"))
    sha = data.get("problem_sha256", first.get("problem_sha256"))
    metadata = {"tool": f"synth {version()}",
                "problem": None if problem is None else _encodable(str(problem)),
                "problem_sha256": None if sha is None else _encodable(str(sha)),
                "plant": first["plant"], "designs": len(rows)}
    if "robust_verified" in rows[0]:  # gains for a box of plants: say which
        metadata["uncertainty"] = data.get("uncertainty", rows[0]["uncertainty"])
        metadata["robust_verified"] = all(r.get("robust_verified") for r in rows)
    return metadata, rows


DIGITAL_COLUMNS = ("sample_rate_hz", "compute_delay_samples", "transport_delay_s",
                   "velocity", "estimator_b0", "estimator_b1", "estimator_a1")


def _digital_columns(rows: list[dict]) -> tuple[str, ...]:
    """``digital_*`` columns when every row carries a verified digital controller."""
    if not rows or not all(r.get("digital_controller") for r in rows):
        return ()
    return tuple(f"digital_{k}" for k in DIGITAL_COLUMNS)


def _flat(rows: list[dict], digital: tuple[str, ...]) -> list[dict]:
    """Rows with the controller's fields as ``digital_*`` cells (CSV, ROS 2)."""
    if not digital:
        return rows
    return [{**r, **{f"digital_{k}": r["digital_controller"][k] for k in DIGITAL_COLUMNS}}
            for r in rows]


def render(fmt: str, metadata: dict, rows: list[dict],
           node: str = "sea_joint_controller") -> str:
    """The file's text in ``fmt`` (one of :data:`FORMATS`).

    Rows with a ``digital_controller`` (:mod:`synth.outputs.firmware`: verified digitally) also
    get its sample rate, delays and velocity-estimator coefficients (C: a step function).
    """
    digital = _digital_columns(rows)
    if fmt == "json":
        return json.dumps({"metadata": metadata, "designs": rows}, indent=2, sort_keys=True,
                          allow_nan=False) + "\n"
    if fmt == "yaml":
        import yaml

        return yaml.safe_dump({"metadata": metadata, "designs": rows}, sort_keys=True)
    if fmt == "ros2":
        import yaml

        rows = _flat(rows, digital)
        params = {c: [_number(r[c]) for r in rows] for c in COLUMNS if c != "verified"}
        params.update({c: [r[c] if isinstance(r[c], str) else _number(r[c]) for r in rows]
                       for c in digital})
        params["verified"] = [r["verified"] for r in rows]
        params["tool"] = metadata["tool"]
        params["problem_sha256"] = metadata["problem_sha256"] or ""
        if "uncertainty" in metadata:
            params["uncertainty"] = _describe_box(metadata["uncertainty"])
            params["robust_verified"] = [bool(r.get("robust_verified")) for r in rows]
        return yaml.safe_dump({node: {"ros__parameters": params}}, sort_keys=True)
    if fmt == "csv":
        out = io.StringIO()
        for key in ("tool", "problem", "problem_sha256"):
            out.write(f"# {key}: {one_line(str(metadata[key]))}\n")
        out.write("# plant: " + ", ".join(f"{k} = {v}" for k, v in metadata["plant"].items())
                  + "\n")
        if "uncertainty" in metadata:
            out.write(f"# uncertainty: {_describe_box(metadata['uncertainty'])}; robust "
                      f"verified: {metadata['robust_verified']}\n")
        writer = csv.DictWriter(out, fieldnames=[*COLUMNS, *digital], extrasaction="ignore",
                                lineterminator="\n")
        writer.writeheader()
        writer.writerows(_flat(rows, digital))
        return out.getvalue()
    if fmt == "c-header":
        return _c_header(metadata, rows, bool(digital))
    raise InputError(f"unknown format {fmt!r}: use one of {', '.join(FORMATS)}")


def _number(value) -> float:
    return math.nan if value is None else float(value)


def _c_double(value) -> str:
    if value is None or not math.isfinite(float(value)):
        return "0.0 /* none */"
    return repr(float(value))


def _c_header(metadata: dict, rows: list[dict], digital: bool) -> str:
    fields = [c for c in COLUMNS if c != "verified"]
    plant = ", ".join(f"{k} = {v}" for k, v in metadata["plant"].items())
    lines = [
        "/* Gain table generated by " + metadata["tool"] + " (do not edit).",
        f" * problem: {one_line(str(metadata['problem']), ascii_only=True)} "
        f"(sha256 {one_line(str(metadata['problem_sha256']), ascii_only=True)})",
        f" * plant: {plant}",
        *([f" * uncertainty: {_describe_box(metadata['uncertainty'])}; robust verified: "
           f"{metadata['robust_verified']}"] if "uncertainty" in metadata else []),
        " * Units: SI; K in Nm/rad, B in Nm s/rad. Controller (paper eq. 2):",
        " *   tau_m = -(K1 + B1 s) th_m + (K2 + B2 s) th_s",
        " */",
        "#ifndef SYNTH_GAINS_H", "#define SYNTH_GAINS_H", "",
        f"#define SYNTH_DESIGN_COUNT {len(rows)}", "",
        "typedef struct {",
        *[f"    double {f};" for f in fields],
        "    int verified;",
        "} synth_design_t;", "",
        "static const synth_design_t synth_designs[SYNTH_DESIGN_COUNT] = {",
    ]
    for row in rows:
        values = ", ".join(_c_double(row[f]) for f in fields)
        lines.append(f"    {{{values}, {1 if row['verified'] else 0}}},")
    lines += ["};", ""]
    if digital:
        from .firmware import c_controller

        lines += c_controller(rows, _c_double)
    lines += ["/* Accessor (keeps the tables referenced under -Wall). */",
              "static inline const synth_design_t *synth_design(int index)",
              "{", "    return (index >= 0 && index < SYNTH_DESIGN_COUNT) ? "
              "&synth_designs[index] : 0;", "}", ""]
    lines += ["#endif /* SYNTH_GAINS_H */", ""]
    return "\n".join(lines)
