"""The environment the joint touches, ``S_e(s) = me s^2 + be s + ke`` (docs/theory.md §11):
its type and its parser. The verifier (coupled stability), the contact map, the simulator
and the problem-file parser all read it, so it lives in the core.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .errors import InputError
from .units import parse_quantity as _parse_unit

_KINDS = {"stiffness": "stiffness", "damping": "damping", "mass": "inertia"}  # item: quantity


@dataclass(frozen=True)
class Environment:
    """What the joint touches: ``S_e = me s^2 + be s + ke`` (a passive derivative impedance).

    stiffness_nm_per_rad : ke [Nm/rad]; damping_nm_s_per_rad : be [Nm s/rad];
    mass_kg_m2 : me, the environment's inertia about the joint axis [kg m^2].
    """

    stiffness_nm_per_rad: float = 0.0
    damping_nm_s_per_rad: float = 0.0
    mass_kg_m2: float = 0.0

    def __post_init__(self):
        for name, what in (("stiffness_nm_per_rad", "stiffness"),
                           ("damping_nm_s_per_rad", "damping"), ("mass_kg_m2", "mass")):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise InputError(f"environment {what} = {value!r} must be non-negative and "
                                 "finite (a passive environment)")

    def describe(self) -> str:
        return (f"ke {self.stiffness_nm_per_rad:g} Nm/rad, be {self.damping_nm_s_per_rad:g} "
                f"Nm s/rad, me {self.mass_kg_m2:g} kg m^2")

    def as_dict(self) -> dict[str, float]:
        return {"stiffness_nm_per_rad": self.stiffness_nm_per_rad,
                "damping_nm_s_per_rad": self.damping_nm_s_per_rad,
                "mass_kg_m2": self.mass_kg_m2}


def parse_environment(text: str, what: str = "--environment") -> Environment:
    """``'stiffness=5000Nm/rad,damping=2,mass=0.5'`` (bare numbers are SI) to an Environment."""
    values = {}
    for item in str(text).split(","):
        name, sep, value = item.partition("=")
        name = name.strip().lower()
        if not sep or name not in _KINDS:
            raise InputError(f"{what} item {item.strip()!r}: expected stiffness=…, damping=…, "
                             "mass=… (e.g. stiffness=5000Nm/rad,damping=2,mass=0.5)")
        values[name] = parse_quantity(value, name, f"{what} {name}")
    return Environment(values.get("stiffness", 0.0), values.get("damping", 0.0),
                       values.get("mass", 0.0))


def parse_quantity(text: str, kind: str, what: str) -> float:
    """A stiffness, damping or mass (``kind``) with an optional unit (SI when bare; the
    tables of :mod:`synth.core.units`), non-negative."""
    value = _parse_unit(text, _KINDS[kind], what)
    if value < 0:
        raise InputError(f"{what} {text!r} must be non-negative and finite")
    return value
