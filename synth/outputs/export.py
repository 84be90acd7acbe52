"""Gain tables for hardware: CSV, JSON, YAML, a C99 header and a ROS 2 parameter file.

One row per design (a sweep gives many), gains in SI units, under a metadata header
(plant, tool version, problem-file hash). The same input gives the same bytes.
"""

from __future__ import annotations

import csv
import io
import json
import math
import textwrap
import unicodedata

from ..core.errors import InputError
from ..core.version import version

FORMATS = ("csv", "json", "yaml", "c-header", "ros2", "ros2-flat", "ros2-schema")
COLUMNS = ("K1_nm_per_rad", "B1_nm_s_per_rad", "K2_nm_per_rad", "B2_nm_s_per_rad",
           "stiffness_nm_per_rad", "stiffness_ratio", "psi_rad", "delay_s",
           "filter_cutoff_rad_s", "L1_disk", "L2_disk", "L1_phase_margin_deg",
           "L2_phase_margin_deg", "L1_delay_margin_s", "L3_disk", "joint_least_damping_ratio",
           "verified")
FULL_PRECISION = ("K1_nm_per_rad", "B1_nm_s_per_rad", "K2_nm_per_rad", "B2_nm_s_per_rad")
CSV_DIGITS = 6  # significant digits of the CSV's derived numbers (the gains stay exact)
NO_FILTER = {  # the one representation of "no derivative filter" (and of any absent number)
    "csv": "an empty cell", "json": "null", "yaml": "null", "ros2": ".nan", "ros2-flat": ".nan",
    "c-header": "0.0 (commented: none)"}
COMMENT_WIDTH = 96  # columns of the readiness lines in a header comment
GRADE = "readiness_grade"  # per design: robust | marginal | fragile (synth.analysis.readiness)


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
        GRADE: _grade_of(result),
        **_robust_columns(result),
    }


def _grade_of(result: dict) -> str | None:
    readiness = result.get("readiness")
    grade = readiness.get("grade") if isinstance(readiness, dict) else None
    return grade if grade in ("robust", "marginal", "fragile") else None


def reverified(result: dict, label: str) -> dict:
    """``result`` with every verdict-derived field recomputed from its gains, never copied
    from the file (a hand-edited or stale result keeps ``verified: true`` after its gains
    changed): the verdict of the result's kind — the plain verifier
    (:func:`synth.analysis.verify.verify`), for a digital result the sampled-data verdict
    (:func:`synth.analysis.digital.sampled_verdict`, the rule ``synth optimize
    --sample-rate`` and ``synth verify`` use), for a robust one also the robust verdict over
    its stored box (:func:`synth.analysis.robust.verify_robust`; a digital one's also
    :func:`synth.analysis.robust_digital.verify_robust_digital`) — then its margins,
    stability, checks and the readiness grade (:func:`synth.analysis.readiness.readiness_of`).

    A result the file calls verified whose gains no longer verify is refused: a one-line
    :class:`~synth.core.errors.SynthError` (exit 1) naming the failing check; nothing is
    exported. The input is not changed.
    """
    from ..analysis.readiness import readiness_of
    from ..analysis.verify import verify
    from ..core.problem import problem_from_result

    problem = problem_from_result(result, label)
    plant, gains, design, req = (problem.plant, problem.gains, problem.design,
                                 problem.requirements)
    digital = sampled = None
    if problem.digital is not None:  # a digital controller: its sampled-data verdict
        from ..analysis.digital import sampled_verdict, verify_digital
        from ..core.sampling import sampled_design

        timing = problem.digital
        sampled = sampled_design(timing["sample_rate_hz"],
                                 _samples(timing.get("compute_delay_samples"), label),
                                 _velocity(timing.get("velocity"), label), design)
        exact = verify_digital(plant, gains, sampled, req)
        verdict = sampled_verdict(verify(plant, gains, sampled.continuous_equivalent(), req),
                                  exact, design)
        digital = exact.to_dict()
    else:
        verdict = verify(plant, gains, design, req)
    _refuse_stale(result.get("verified"), verdict, label, "")
    fresh = {**result, **{k: v for k, v in verdict.to_dict().items() if k != "verify_seconds"}}
    robust = None
    if problem.uncertainty:  # gains made robust for a box: that verdict too (a digital
        # controller's: the robust digital one as well, as synth optimize requires both)
        from ..analysis.robust import verify_robust

        found = verify_robust(plant, gains, design, req, problem.uncertainty)
        _refuse_stale((result.get("robust") or {}).get("verified"), found, label, "robust ")
        robust, verified = found.to_dict(), found.verified
        if sampled is not None:
            from ..analysis.robust_digital import verify_robust_digital

            box_digital = verify_robust_digital(plant, gains, design, req, problem.uncertainty,
                                                sampled)
            _refuse_stale((result.get("robust") or {}).get("verified"), box_digital, label,
                          "robust digital ")
            fresh["robust_digital"] = box_digital.to_dict()
            verified = verified and box_digital.verified
            if not box_digital.verified:  # the box verdict the grade reads
                robust = fresh["robust_digital"]
        fresh["robust"] = {**result["robust"], "verified": verified, "status": found.status}
    fresh["readiness"] = readiness_of(verdict, problem.readiness, digital,
                                      problem.uncertainty or None, robust=robust).to_dict()
    return fresh


def _refuse_stale(claimed, verdict, label: str, kind: str) -> None:
    """A one-line refusal when the file says ``verified`` and the gains do not verify now."""
    if claimed is True and not verdict.verified:
        from ..core.errors import SynthError

        failed = verdict.failed()
        check = (f"{failed[0].name}: {one_line(str(failed[0].measured))}" if failed
                 else verdict.status)
        raise SynthError(f"{label}: says {kind}verified, but its gains do not {kind}verify "
                         f"now ({check}); nothing exported (a stale or edited result: "
                         "run synth verify on it)")


def _samples(value, label: str) -> float:
    if value is None:
        return 1.0
    if not _finite_number(value) or value < 0:
        raise InputError(f"{label}: digital.sampled_design.compute_delay_samples must be a "
                         "non-negative number")
    return float(value)


def _velocity(value, label: str) -> str | None:
    if value is not None and not isinstance(value, str):
        raise InputError(f"{label}: digital.sampled_design.velocity must be a string")
    return value


PLANT_KEYS = ("Jm_kg_m2", "Bm_nm_s_per_rad", "Ks_nm_per_rad", "Jj_kg_m2")
OBJECTS = ("gains", "margins", "design_model", "requirements", "joint_loop", "stability",
           "plant", "robust", "robust_digital")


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
    digital = result.get("digital")
    if digital is not None:  # read by the readiness grade: its timing must be whole
        timing = digital.get("sampled_design") if isinstance(digital, dict) else None
        if not isinstance(timing, dict) or not all(
                _finite_number(timing.get(key)) for key in ("sample_rate_hz",
                                                            "equivalent_delay_s")) or not (
                timing.get("filter_cutoff_rad_s") is None
                or _finite_number(timing.get("filter_cutoff_rad_s"))):
            raise InputError(f"{label}: digital.sampled_design must give sample_rate_hz, "
                             "equivalent_delay_s and filter_cutoff_rad_s (null: none) as "
                             "numbers; write the result again with synth optimize or verify")
    return result


def _finite_number(value) -> bool:
    return (isinstance(value, int | float) and not isinstance(value, bool)
            and math.isfinite(value))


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
        if key in ("verified", "robust_verified", ROBUST_DIGITAL, "uncertainty", GRADE):
            continue
        if value is not None and (isinstance(value, bool) or not isinstance(value, int | float)):
            raise InputError(f"{label}: {key} = {value!r} must be a number")
        if key[:2] in ("K1", "B1", "K2", "B2") and (value is None or not math.isfinite(value)):
            raise InputError(f"{label}: gain {key} = {value!r} must be a finite number")
    return {k: v if k in ("verified", "robust_verified", ROBUST_DIGITAL, "uncertainty", GRADE)
            else _finite_or_none(v) for k, v in row.items()}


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
    columns = {"robust_verified": bool(robust.get("verified")),
               "uncertainty": robust.get("uncertainty", {})}
    if isinstance(result.get("robust_digital"), dict):  # a digital design over the box
        columns[ROBUST_DIGITAL] = bool(result["robust_digital"].get("verified"))
    return columns


ROBUST_DIGITAL = "robust_digital_verified"  # synth optimize --uncertain --sample-rate


def _describe_box(box: dict) -> str:
    return ", ".join(f"{k} = [{lo!r}, {hi!r}]" for k, (lo, hi) in box.items()) or "none"


def table_from_result(data: dict, label: str) -> tuple[dict, list[dict]]:
    """(metadata, rows) from a result of `synth optimize --out` or `synth sweep --out`.

    Untrusted input: every table is checked to be a JSON object and every exported value
    a number (one-line :class:`~synth.core.errors.InputError` otherwise); every design is
    re-verified from its gains and graded again (:func:`reverified`): its ``verified``, margins
    and readiness are the verifier's now, never the file's.
    """
    return verified_table(data, label)[:2]


def verified_table(data: dict, label: str) -> tuple[dict, list[dict], list[dict]]:
    """(metadata, rows, results): :func:`table_from_result` with the results re-verified
    (:func:`reverified`), which the rows are made from."""
    results = data["points"] if "points" in data else [data]
    if not isinstance(results, list):
        raise InputError(f"{label}: points must be a JSON list")
    results = [_checked_result(r, label) for r in results]
    with_gains = [r for r in results if r.get("gains")]
    for r in with_gains:  # every exported value a number before anything is computed
        _checked_row(design_row(r), label)
    if not with_gains:
        raise InputError(f"{label}: holds no design with gains to export")
    _checked_plant(with_gains[0], label)
    where = [label + (f" design {i}" if len(with_gains) > 1 else "")
             for i in range(len(with_gains))]
    with_gains = [reverified(r, at) for r, at in zip(with_gains, where, strict=True)]
    rows = [_checked_row(design_row(r), label) for r in with_gains]
    readiness = [_checked_readiness(r["readiness"]) for r in with_gains]
    for row, graded in zip(rows, readiness, strict=True):
        row[GRADE] = graded["grade"]
    first = with_gains[0]
    problem = data.get("problem", first.get("problem"))
    sha = data.get("problem_sha256", first.get("problem_sha256"))
    metadata = {"tool": f"synth {version()}",
                "problem": None if problem is None else _encodable(str(problem)),
                "problem_sha256": None if sha is None else _encodable(str(sha)),
                "plant": first["plant"], "designs": len(rows), "readiness": readiness,
                "no_filter": NO_FILTER}
    fragile = fragile_designs(metadata)
    if fragile:
        metadata["warning"] = (f"design(s) {', '.join(map(str, fragile))} graded fragile: "
                               "close to failing on the real actuator (see readiness)")
    if "robust_verified" in rows[0]:  # gains for a box of plants: say which
        metadata["uncertainty"] = data.get("uncertainty", rows[0]["uncertainty"])
        metadata["robust_verified"] = all(r.get("robust_verified") for r in rows)
    if any(ROBUST_DIGITAL in r for r in rows):
        metadata[ROBUST_DIGITAL] = all(r.get(ROBUST_DIGITAL) for r in rows)
    return metadata, rows, with_gains


def _checked_plant(result: dict, label: str) -> None:
    if not isinstance(result.get("plant"), dict):
        raise InputError(f"{label}: not a synth result file (no plant)")
    for key, value in result["plant"].items():
        if key not in PLANT_KEYS or isinstance(value, bool) or not isinstance(
                value, int | float) or not math.isfinite(value):
            raise InputError(f"{label}: plant {key!r} = {value!r}: expected one of "
                             f"{', '.join(PLANT_KEYS)} with a finite number")


def _box_line(metadata: dict) -> str:
    """The box and its verdicts, for a header comment."""
    line = (f"uncertainty: {_describe_box(metadata['uncertainty'])}; robust verified: "
            f"{metadata['robust_verified']}")
    if ROBUST_DIGITAL in metadata:
        line += f"; robust digital verified: {metadata[ROBUST_DIGITAL]}"
    return line


def _checked_readiness(readiness: dict) -> dict:
    """Grade and reasons of a readiness summary, as untrusted text (a result file's)."""
    grade = readiness.get("grade")
    reasons = readiness.get("reasons")
    if grade not in ("robust", "marginal", "fragile") or not isinstance(reasons, list):
        raise InputError("readiness: expected a grade robust/marginal/fragile and reasons")
    return {"grade": grade, "reasons": [_encodable(str(r)) for r in reasons]}


def readiness_lines(metadata: dict, ascii_only: bool = False) -> list[str]:
    """The header's readiness lines: each design's grade and reasons, and a warning when
    one is ``fragile`` (comment text: untrusted reasons made safe by :func:`one_line`)."""
    lines = []
    for index, graded in enumerate(metadata["readiness"]):
        reasons = "; ".join(graded["reasons"]) or "every metric at its robust threshold"
        text = one_line(f"readiness of design {index}: {graded['grade']}: {reasons}",
                        ascii_only)
        lines += textwrap.wrap(text, COMMENT_WIDTH, subsequent_indent="  ")
    fragile = fragile_designs(metadata)
    if fragile:
        lines += textwrap.wrap(f"WARNING: design(s) {', '.join(map(str, fragile))} graded "
                               "fragile: close to failing on the real actuator (see the "
                               "reasons; synth optimize --joint-margin / --uncertain buy "
                               "robustness)", COMMENT_WIDTH, subsequent_indent="  ")
    return lines


def fragile_designs(metadata: dict) -> list[int]:
    return [i for i, graded in enumerate(metadata["readiness"]) if graded["grade"] == "fragile"]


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
           node: str = "sea_joint_controller", joints: list[str] | None = None) -> str:
    """The file's text in ``fmt`` (one of :data:`FORMATS`).

    ``ros2`` is the ros2_control layout (per-joint maps, ``joints`` names them; see
    :mod:`synth.outputs.ros2_control`), ``ros2-schema`` its generate_parameter_library
    declaration, ``ros2-flat`` one array per column (one element per design).

    Rows with a ``digital_controller`` (:mod:`synth.outputs.firmware`: verified digitally) also
    get its sample rate, delays and velocity-estimator coefficients (C: a step function).
    """
    digital = _digital_columns(rows)
    if fmt == "json":
        return json.dumps({"metadata": metadata, "designs": rows}, indent=2, sort_keys=True,
                          allow_nan=False) + "\n"
    if fmt == "yaml":
        import yaml

        return ("".join(f"# {line}\n" for line in readiness_lines(metadata))
                + yaml.safe_dump({"metadata": metadata, "designs": rows}, sort_keys=True))
    if fmt in ("ros2", "ros2-schema"):
        import yaml

        from .ros2_control import joint_names, parameter_schema, ros2_control_parameters

        tree = (parameter_schema(node) if fmt == "ros2-schema" else ros2_control_parameters(
            metadata, rows, node, joints or joint_names(None, len(rows))))
        comments = [*readiness_lines(metadata), f"no filter: filter_cutoff_rad_s = "
                    f"{NO_FILTER['ros2']} (as every absent number)"]
        return ("".join(f"# {line}\n" for line in comments)
                + yaml.safe_dump(tree, sort_keys=False))
    if fmt == "ros2-flat":
        import yaml

        rows = _flat(rows, digital)
        params = {c: [_number(r[c]) for r in rows] for c in COLUMNS if c != "verified"}
        params.update({c: [r[c] if isinstance(r[c], str) else _number(r[c]) for r in rows]
                       for c in digital})
        params["verified"] = [r["verified"] for r in rows]
        params[GRADE] = [r[GRADE] for r in rows]
        params["tool"] = metadata["tool"]
        params["problem_sha256"] = metadata["problem_sha256"] or ""
        if "uncertainty" in metadata:
            params["uncertainty"] = _describe_box(metadata["uncertainty"])
            params["robust_verified"] = [bool(r.get("robust_verified")) for r in rows]
            if ROBUST_DIGITAL in metadata:
                params[ROBUST_DIGITAL] = [bool(r.get(ROBUST_DIGITAL)) for r in rows]
        comments = [*readiness_lines(metadata), f"no filter: filter_cutoff_rad_s = "
                    f"{NO_FILTER['ros2']} (as every absent number)"]
        return ("".join(f"# {line}\n" for line in comments)
                + yaml.safe_dump({node: {"ros__parameters": params}}, sort_keys=True))
    if fmt == "csv":
        out = io.StringIO()
        for key in ("tool", "problem", "problem_sha256"):
            out.write(f"# {key}: {one_line(str(metadata[key]))}\n")
        out.write("# plant: " + ", ".join(f"{k} = {v}" for k, v in metadata["plant"].items())
                  + "\n")
        if "uncertainty" in metadata:
            out.write(f"# {_box_line(metadata)}\n")
        for line in readiness_lines(metadata):
            out.write(f"# {line}\n")
        for line in textwrap.wrap(f"no filter: filter_cutoff_rad_s is {NO_FILTER['csv']} (as "
                                  "every absent number); gains and estimator coefficients at "
                                  f"full precision, other numbers rounded to {CSV_DIGITS} "
                                  "significant digits", COMMENT_WIDTH, subsequent_indent="  "):
            out.write(f"# {line}\n")
        robust = ["robust_verified"] if "uncertainty" in metadata else []
        robust += [ROBUST_DIGITAL] if ROBUST_DIGITAL in metadata else []
        writer = csv.DictWriter(out, fieldnames=[*COLUMNS, GRADE, *robust, *digital],
                                extrasaction="ignore", lineterminator="\n")
        writer.writeheader()
        writer.writerows(_rounded(r) for r in _flat(rows, digital))
        return out.getvalue()
    if fmt == "c-header":
        if metadata.get(ROBUST_DIGITAL) is False:
            raise InputError("the robust digital verdict of this result is not verified: no C "
                             "header (firmware) for it; export json/csv to inspect it")
        return _c_header(metadata, rows, bool(digital))
    raise InputError(f"unknown format {fmt!r}: use one of {', '.join(FORMATS)}")


def _rounded(row: dict) -> dict:
    """A CSV row for people: derived numbers to :data:`CSV_DIGITS` significant digits; the
    gains and the digital controller's coefficients (what firmware loads) unchanged."""
    def shown(key, value):
        if (key in FULL_PRECISION or key.startswith("digital_") or isinstance(value, bool)
                or not isinstance(value, float)):
            return value
        return float(f"{value:.{CSV_DIGITS}g}")

    return {k: shown(k, v) for k, v in row.items()}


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
        *([f" * {_box_line(metadata)}"] if "uncertainty" in metadata else []),
        " * Units: SI; K in Nm/rad, B in Nm s/rad. Controller (paper eq. 2):",
        " *   tau_m = -(K1 + B1 s) th_m + (K2 + B2 s) th_s",
        f" * No filter: filter_cutoff_rad_s = {NO_FILTER['c-header']}, as every absent number.",
        *[f" * {line}" for line in readiness_lines(metadata, ascii_only=True)],
        " */",
        "#ifndef SYNTH_GAINS_H", "#define SYNTH_GAINS_H", "",
        f"#define SYNTH_DESIGN_COUNT {len(rows)}", "",
        "typedef struct {",
        *[f"    double {f};" for f in fields],
        "    int verified;",
        "    const char *readiness_grade; /* robust | marginal | fragile */",
        "} synth_design_t;", "",
        "static const synth_design_t synth_designs[SYNTH_DESIGN_COUNT] = {",
    ]
    for row in rows:
        values = ", ".join(_c_double(row[f]) for f in fields)
        lines.append(f"    {{{values}, {1 if row['verified'] else 0}, \"{row[GRADE]}\"}},")
    lines += ["};", ""]
    if digital:
        from .firmware import c_controller

        lines += c_controller(rows, _c_double)
    from .firmware import c_feedforward

    lines += c_feedforward(metadata, rows, _c_double)
    lines += ["/* Accessor (keeps the tables referenced under -Wall). */",
              "static inline const synth_design_t *synth_design(int index)",
              "{", "    return (index >= 0 && index < SYNTH_DESIGN_COUNT) ? "
              "&synth_designs[index] : 0;", "}", ""]
    lines += ["#endif /* SYNTH_GAINS_H */", ""]
    return "\n".join(lines)


def render_schedule(fmt: str, metadata: dict, schedules: list[tuple[str, object, dict]],
                    node: str = "sea_joint_controller", left_out: list[str] = ()) -> str:
    """A pose-scheduled robot's export (``synth robot``): ``ros2`` (the ros2_control layout
    with per-joint breakpoints, :func:`synth.outputs.ros2_control.ros2_schedule_parameters`),
    ``ros2-schema`` (its generate_parameter_library definition,
    :func:`synth.outputs.ros2_control.schedule_schema`) or ``c-header`` (a table and an
    interpolation function per joint, :func:`synth.outputs.firmware.c_schedule_header`).
    ``schedules`` holds ``(joint, ScheduleTable, summary)`` of the verified joints;
    ``left_out`` names the joints that are not (said in the file's comments)."""
    if fmt == "c-header":
        from .firmware import c_schedule_header

        return c_schedule_header(metadata, schedules, _c_double, one_line)
    if fmt not in ("ros2", "ros2-schema"):
        raise InputError(f"unknown schedule format {fmt!r}: use ros2, ros2-schema or c-header")
    import yaml

    from .ros2_control import ros2_schedule_parameters, schedule_schema

    if fmt == "ros2-schema":
        return ("# generate_parameter_library definition of the pose-scheduled gains "
                "(ros2_control.yaml)\n" + yaml.safe_dump(schedule_schema(node), sort_keys=False))

    comments = ["pose-scheduled gains per joint: linear in Jj between jj_breakpoints_kg_m2,",
                "clamped outside (verified only inside); .nan: none",
                *textwrap.wrap(one_line("NOT exported (not verified): " + ", ".join(left_out))
                               if left_out else "", COMMENT_WIDTH)]
    return ("".join(f"# {line}\n" for line in comments)
            + yaml.safe_dump(ros2_schedule_parameters(metadata, schedules, node),
                             sort_keys=False))
