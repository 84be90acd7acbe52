"""Gain tables for hardware: CSV, JSON, YAML, a C99 header and a ROS 2 parameter file.

One row per design (a sweep gives many), gains in SI units, under a metadata header
(plant, tool version, problem-file hash). The same input gives the same bytes.
"""

from __future__ import annotations

import csv
import io
import json
import math

from . import __version__
from .errors import InputError

FORMATS = ("csv", "json", "yaml", "c-header", "ros2")
COLUMNS = ("K1_nm_per_rad", "B1_nm_s_per_rad", "K2_nm_per_rad", "B2_nm_s_per_rad",
           "stiffness_nm_per_rad", "stiffness_ratio", "psi_rad", "delay_s",
           "filter_cutoff_rad_s", "L1_disk", "L2_disk", "L1_phase_margin_deg",
           "L2_phase_margin_deg", "L1_delay_margin_s", "verified")


def design_row(result: dict) -> dict:
    """One table row of a result: gains [SI], stiffness, settings, margins, verified."""
    gains, margins = result.get("gains") or {}, result.get("margins") or {}
    design, req = result.get("design_model", {}), result.get("requirements", {})
    return {
        "K1_nm_per_rad": gains.get("K1"), "B1_nm_s_per_rad": gains.get("B1"),
        "K2_nm_per_rad": gains.get("K2"), "B2_nm_s_per_rad": gains.get("B2"),
        "stiffness_nm_per_rad": result.get("stiffness_nm_per_rad"),
        "stiffness_ratio": result.get("stiffness_ratio"),
        "psi_rad": req.get("psi_rad"), "delay_s": design.get("delay_s"),
        "filter_cutoff_rad_s": design.get("filter_cutoff_rad_s"),
        "L1_disk": margins.get("L1", {}).get("disk"), "L2_disk": margins.get("L2", {}).get("disk"),
        "L1_phase_margin_deg": margins.get("L1", {}).get("phase_deg"),
        "L2_phase_margin_deg": margins.get("L2", {}).get("phase_deg"),
        "L1_delay_margin_s": margins.get("L1", {}).get("delay_margin_s"),
        "L3_disk": (result.get("joint_loop") or {}).get("disk"),
        "joint_least_damping_ratio": (result.get("stability") or {}).get("joint", {}).get(
            "least_damping_ratio"),
        "verified": bool(result.get("verified")),
        **_robust_columns(result),
    }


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
    """(metadata, rows) from a result of `synth optimize --out` or `synth sweep --out`."""
    results = [p for p in data["points"]] if "points" in data else [data]
    rows = [design_row(r) for r in results if r.get("gains")]
    if not rows:
        raise InputError(f"{label}: holds no design with gains to export")
    first = next(r for r in results if r.get("gains"))
    if "plant" not in first:
        raise InputError(f"{label}: not a synth result file (no plant)")
    metadata = {"tool": f"synth {__version__}", "problem": data.get("problem", first.get(
        "problem")), "problem_sha256": data.get("problem_sha256", first.get("problem_sha256")),
        "plant": first["plant"], "designs": len(rows)}
    if "robust_verified" in rows[0]:  # gains for a box of plants: say which
        metadata["uncertainty"] = data.get("uncertainty", rows[0]["uncertainty"])
        metadata["robust_verified"] = all(r.get("robust_verified") for r in rows)
    return metadata, rows


def tustin_filter(cutoff_rad_s: float | None, sample_rate_hz: float) -> dict | None:
    """Discrete (Tustin) coefficients of the filtered derivative ``wf s / (s + wf)``:
    ``y[k] = b0 u[k] + b1 u[k-1] - a1 y[k-1]``. None without a filter."""
    if cutoff_rad_s is None:
        return None
    from scipy.signal import bilinear

    b, a = bilinear([cutoff_rad_s, 0.0], [1.0, cutoff_rad_s], fs=sample_rate_hz)
    return {"sample_rate_hz": sample_rate_hz, "b0": float(b[0] / a[0]), "b1": float(b[1] / a[0]),
            "a1": float(a[1] / a[0])}


def render(fmt: str, metadata: dict, rows: list[dict], sample_rate_hz: float | None = None,
           node: str = "sea_joint_controller") -> str:
    """The file's text in ``fmt`` (one of :data:`FORMATS`)."""
    if sample_rate_hz is not None:
        for row in rows:
            row["derivative_filter_tustin"] = tustin_filter(row["filter_cutoff_rad_s"],
                                                            sample_rate_hz)
    if fmt == "json":
        return json.dumps({"metadata": metadata, "designs": rows}, indent=2, sort_keys=True,
                          allow_nan=False) + "\n"
    if fmt == "yaml":
        import yaml

        return yaml.safe_dump({"metadata": metadata, "designs": rows}, sort_keys=True)
    if fmt == "ros2":
        import yaml

        params = {c: [_number(r[c]) for r in rows] for c in COLUMNS if c != "verified"}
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
            out.write(f"# {key}: {metadata[key]}\n")
        out.write("# plant: " + ", ".join(f"{k} = {v}" for k, v in metadata["plant"].items())
                  + "\n")
        if "uncertainty" in metadata:
            out.write(f"# uncertainty: {_describe_box(metadata['uncertainty'])}; robust "
                      f"verified: {metadata['robust_verified']}\n")
        writer = csv.DictWriter(out, fieldnames=list(COLUMNS), extrasaction="ignore",
                                lineterminator="\n")
        writer.writeheader()
        writer.writerows(rows)
        return out.getvalue()
    if fmt == "c-header":
        return _c_header(metadata, rows)
    raise InputError(f"unknown format {fmt!r}: use one of {', '.join(FORMATS)}")


def _number(value) -> float:
    return math.nan if value is None else float(value)


def _c_double(value) -> str:
    if value is None or not math.isfinite(float(value)):
        return "0.0 /* none */"
    return repr(float(value))


def _c_header(metadata: dict, rows: list[dict]) -> str:
    fields = [c for c in COLUMNS if c != "verified"]
    plant = ", ".join(f"{k} = {v}" for k, v in metadata["plant"].items())
    lines = [
        "/* Gain table generated by " + metadata["tool"] + " (do not edit).",
        f" * problem: {metadata['problem']} (sha256 {metadata['problem_sha256']})",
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
    tustin = [r.get("derivative_filter_tustin") for r in rows]
    if any(tustin):
        lines.append("/* Derivative filter wf s/(s + wf), Tustin: "
                     "y[k] = b[0] u[k] + b[1] u[k-1] - a1 y[k-1] */")
        lines.append("static const double synth_filter_b[SYNTH_DESIGN_COUNT][2] = {")
        lines += [f"    {{{_c_double(t and t['b0'])}, {_c_double(t and t['b1'])}}},"
                  for t in tustin]
        lines.append("};")
        lines.append("static const double synth_filter_a1[SYNTH_DESIGN_COUNT] = {")
        lines += [f"    {_c_double(t and t['a1'])}," for t in tustin]
        lines += ["};", ""]
    lines += ["/* Accessor (keeps the tables referenced under -Wall). */",
              "static inline const synth_design_t *synth_design(int index)",
              "{", "    return (index >= 0 && index < SYNTH_DESIGN_COUNT) ? "
              "&synth_designs[index] : 0;", "}", ""]
    if any(tustin):
        lines += ["static inline double synth_filter_step(int index, double u, double u_prev,"
                  " double y_prev)", "{",
                  "    return synth_filter_b[index][0] * u + synth_filter_b[index][1] * u_prev"
                  " - synth_filter_a1[index] * y_prev;", "}", ""]
    lines += ["#endif /* SYNTH_GAINS_H */", ""]
    return "\n".join(lines)
