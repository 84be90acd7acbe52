"""Grade thresholds of the hardware-readiness summary (synth.analysis.readiness), read from a
problem file's ``[readiness]`` table or a result file's ``readiness.thresholds``."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from .errors import InputError


@dataclass(frozen=True)
class Thresholds:
    """Grade thresholds (dimensionless). A metric below ``fragile_*`` is fragile, from
    ``robust_*`` on robust, marginal in between.

    parameter_margin : the smallest relative change of Jm, Bm, Ks, Jj or the delay (either
        side) on which every required check still holds: 1 % / 10 % (an actuator's
        inertia and damping are rarely known better than ten percent).
    joint_damping_ratio : the joint mode's least damping ratio zeta: 0.02 / 0.1 (below
        0.02 a joint rings for tens of periods).
    contact_stiffness_ratio : the stiffest lossless spring the joint touches stably, over
        Ks: 1 / 3 (fragile when it cannot hold a spring as stiff as its own).
    """

    fragile_parameter_margin: float = 0.01
    robust_parameter_margin: float = 0.10
    fragile_joint_damping_ratio: float = 0.02
    robust_joint_damping_ratio: float = 0.10
    fragile_contact_stiffness_ratio: float = 1.0
    robust_contact_stiffness_ratio: float = 3.0

    def __post_init__(self):
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, int | float) or not (
                    math.isfinite(value) and value >= 0):
                raise InputError(f"{f.name} = {value!r} must be a non-negative finite number")
        for metric in ("parameter_margin", "joint_damping_ratio", "contact_stiffness_ratio"):
            low, high = getattr(self, f"fragile_{metric}"), getattr(self, f"robust_{metric}")
            if low > high:
                raise InputError(f"fragile_{metric} = {low!r} exceeds robust_{metric} = "
                                 f"{high!r}")

    @classmethod
    def from_table(cls, table, label: str) -> Thresholds:
        """A problem file's ``[readiness]`` table (keys as the fields; missing keys keep
        their default), validated: one-line :class:`InputError` naming file and key."""
        if not isinstance(table, dict):
            raise InputError(f"{label}: readiness must be a table [readiness]")
        known = [f.name for f in fields(cls)]
        for key in table:
            if key not in known:
                import difflib

                hint = difflib.get_close_matches(key, known, n=1)
                raise InputError(f"{label}: unknown key in [readiness] {key!r}"
                                 + (f"; did you mean {hint[0]!r}?" if hint
                                    else f"; expected one of {known}"))
        try:
            return cls(**{k: (float(v) if isinstance(v, int) and not isinstance(v, bool)
                              else v) for k, v in table.items()})
        except InputError as err:
            raise InputError(f"{label}: [readiness] {err}") from None

    def as_dict(self) -> dict[str, float]:
        return {f.name: getattr(self, f.name) for f in fields(self)}
