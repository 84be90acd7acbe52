"""The CSV rows of a sweep (``synth sweep``, also ``sample-rate`` over a box) and of an
uncertainty sweep (``synth sweep uncertainty``): the swept value first, then the export
columns of each point's result (:func:`synth.outputs.export.design_row`).
"""

from __future__ import annotations

import math

from ..core.uncertainty import JSON_KEYS, UNITS
from ..synthesis.sweep import UNITS as SWEPT_UNITS
from ..synthesis.sweep import SweepPoint
from .export import ROBUST_DIGITAL, design_row


def sweep_rows(parameter: str, points: list[SweepPoint]) -> list[dict]:
    """Flat rows for CSV: the swept value, the verified flag, then the export columns."""
    unit = SWEPT_UNITS[parameter].replace("/", "_per_")
    key = f"{parameter}_{unit}" if unit else parameter
    rows = []
    for point in points:
        row = design_row(point.result)
        if "bound_stiffness_ratio" in point.result:  # synth sweep --bound (docs/theory.md §14)
            row["bound_stiffness_ratio"] = point.result["bound_stiffness_ratio"]
            row["bound_gap"] = point.result["bound_gap"]
        if "robust" in point.result:  # over a box (sweep sample-rate --uncertain)
            row.pop("uncertainty", None)  # one box for every point: the file's header
            # the point's verdict: the nominal one, the continuous robust and (digital)
            # the robust digital verdicts, as synth optimize --uncertain judges it
            row["verified"] = bool(point.result.get("success")) and row["verified"]
            row.setdefault(ROBUST_DIGITAL, False)  # a solve that never reached the box
        rows.append({key: point.value, "verified": row["verified"], **row})
    return rows


def uncertainty_sweep_rows(name: str, points: list[SweepPoint], digital: bool = False
                           ) -> list[dict]:
    """Flat rows for CSV: the half-width, the bounds of ``name``, the point's verdict
    (``robust_verified``: the plain and robust verdicts, with a digital controller also
    the robust digital one; ``robust_continuous_verified``, ``robust_digital_verified``:
    the two box verdicts of a digital point apart; ``digital``: a digital controller's
    sweep, where a point with nothing uncertain — half-width 0 and no other range — has
    both equal to its nominal sampled-data verdict), then the export columns."""
    unit = UNITS[name].replace("/", "_per_").replace(" ", "_").replace("^", "")
    rows = []
    for point in points:
        robust = point.result.get("robust") or {}
        bounds = robust.get("uncertainty", {})
        key = JSON_KEYS[name]
        value = {**point.result.get("plant", {}), **point.result.get("design_model", {})}.get(
            key, math.nan)  # a certain parameter: its value
        low, high = bounds.get(key, (value, value))
        row = design_row(point.result)
        row.pop("uncertainty", None)  # the bounds are the columns before
        continuous = row.pop("robust_verified", None)
        success = bool(point.result.get("success"))
        boxed = bool(bounds)  # a box with a range; else the nominal verdict is the box's
        verdicts = ({"robust_continuous_verified": bool(continuous) if boxed else success,
                     "robust_digital_verified": bool(row.pop(ROBUST_DIGITAL, False))
                     if boxed else success} if digital else {})
        rows.append({f"{name}_halfwidth_fraction": point.value, f"{name}_low_{unit}": low,
                     f"{name}_high_{unit}": high, "robust_verified": success, **verdicts,
                     **row})
    return rows
