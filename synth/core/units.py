"""Parse values with units once, at the edge.

The rule for bare numbers (one rule, stated in ``synth --help`` and docs/commands/index.md): a bare
number is in the SI unit of its quantity (s, rad, rad/s, Nm, Nm/rad, a rate in Hz = 1/s),
except where the field habitually writes another unit for that quantity, and a bare
number would be read differently by different people: a phase margin (written in
degrees) and a filter cutoff (written in Hz or in rad/s). There a bare number is refused
with a hint naming both readings. :data:`UNIT_TABLE` is the table the help prints.
"""

from __future__ import annotations

import math
import re

from .errors import InputError

_NUMBER = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
_PATTERN = re.compile(rf"^\s*({_NUMBER})\s*([A-Za-zµ°/%]*)\s*$")

TIME = {"": 1.0, "s": 1.0, "ms": 1e-3, "us": 1e-6, "µs": 1e-6, "ns": 1e-9}
FREQUENCY = {"": 1.0, "rad/s": 1.0, "krad/s": 1e3, "hz": 2 * math.pi, "khz": 2e3 * math.pi,
             "mhz": 2e6 * math.pi}
ANGLE = {"": 1.0, "rad": 1.0, "mrad": 1e-3, "urad": 1e-6, "µrad": 1e-6, "deg": math.pi / 180,
         "°": math.pi / 180}
# Hz and its multiples are read without case (``200hz``, ``1KHZ``, ``1mhz``), except
# ``mHz`` exactly, which is refused (millihertz, or a mistyped MHz: it says so).
_CASELESS = ("hz", "khz", "mhz")

# (quantity, units accepted, a bare number means, options); printed by ``synth --help``
UNIT_TABLE = (
    ("time", "s ms us µs ns", "s", "--delay --step ..."),
    ("phase allowance ψ", "rad mrad deg", "rad (ψ = 0.3)", "--psi"),
    ("phase margin", "deg rad mrad", "refused: write 30deg", "--phase-margin"),
    ("filter cutoff", "Hz kHz MHz rad/s krad/s", "refused: 200Hz, 200rad/s", "--filter"),
    ("sample rate", "Hz kHz MHz rad/s", "Hz (a rate, 1/s)", "--sample-rate"),
    ("angle", "rad mrad urad deg", "rad", "--encoder, wall position"),
    ("angular velocity", "rad/s deg/s rpm", "rad/s", "--initial-velocity"),
    ("torque", "Nm mNm", "Nm", "--load --friction ..."),
    ("stiffness", "Nm/rad kNm/rad Nm/deg", "Nm/rad", "ke, --stiffness-range"),
    ("damping", "Nm s/rad (Nms/rad)", "Nm s/rad", "be, --damping-range"),
    ("inertia", "kg m^2 (kgm2)", "kg m^2", "me, --mass"),
)


def unit_table() -> str:
    """The one unit table of the help (also in docs/commands/index.md): the rule for bare
    numbers."""
    rows = [("quantity", "units", "a bare number is", "options"), *UNIT_TABLE]
    widths = [max(len(r[i]) for r in rows) for i in range(3)]
    lines = ["units: write them, no space needed (1ms, 200Hz, 30deg). A bare number is SI",
             "(a rate: Hz), except where the field writes another unit: there it is refused."]
    for row in rows:
        lines.append("  " + "  ".join(f"{c:<{w}}" for c, w in zip(row[:3], widths,
                                                                   strict=True))
                     + "  " + row[3])
    return "\n".join(lines)


def _split(text: str, what: str) -> tuple[float, str]:
    match = _PATTERN.match(str(text))
    if not match:
        raise InputError(f"cannot read {what} {text!r}: expected a number with an optional unit")
    value = float(match.group(1))
    if not math.isfinite(value):
        raise InputError(f"{what} {text!r} is not finite")
    return value, match.group(2)


def _scaled(text: str, what: str, table: dict[str, float], shown: str,
            bare: str | None = None) -> float:
    """``text``'s value in the table's SI unit; ``bare`` (a hint) refuses a bare number."""
    value, unit = _split(text, what)
    if unit == "mHz":
        raise InputError(f"{what} {text!r}: mHz is millihertz; for megahertz write MHz")
    key = unit.lower() if unit.lower() in _CASELESS else unit
    if key not in table:
        raise InputError(f"unknown unit {unit!r} in {what} {text!r}: use one of {shown}")
    if bare is not None and unit == "":
        raise InputError(f"{what} {text!r}: a bare number is ambiguous here; write the unit, "
                         + bare.format(value=f"{value:g}"))
    scaled = value * table[key]
    if not math.isfinite(scaled):
        raise InputError(f"{what} {text!r} is not finite")
    return scaled


_ANY_UNIT = re.compile(rf"^\s*({_NUMBER})\s*(.*?)\s*$")


def parse_with_unit(text: str, what: str, table: dict[str, float], shown: str) -> float:
    """A finite number with a unit from ``table`` (lower-case keys, ``""`` for SI), for the
    quantities whose units hold spaces or digits (``Nm s/rad``, ``kg m^2``, ``kNm/rad``)."""
    match = _ANY_UNIT.match(str(text))
    if not match:
        raise InputError(f"cannot read {what} {text!r}: expected a number with an optional "
                         f"unit ({shown})")
    unit = match.group(2).lower()
    if unit not in table:
        raise InputError(f"unknown unit {match.group(2)!r} in {what} {text!r}: use {shown}")
    value = float(match.group(1)) * table[unit]
    if not math.isfinite(value):
        raise InputError(f"{what} {text!r} is not finite")
    return value


# The quantities whose units hold spaces or digits, one table each (lower-case keys, ""
# for SI), read by parse_quantity: the environment, the wall, the datasheet of synth new,
# the simulator's hardware. A unit a table accepts is accepted everywhere it is read.
STIFFNESS = {"": 1.0, "nm/rad": 1.0, "knm/rad": 1e3, "nm/deg": 180 / math.pi}
DAMPING = {"": 1.0, "nm s/rad": 1.0, "nms/rad": 1.0, "nm*s/rad": 1.0, "mnm s/rad": 1e-3,
           "mnms/rad": 1e-3, "nm/(rad/s)": 1.0, "mnm/(rad/s)": 1e-3,
           "nm/krpm": 60 / (2 * math.pi * 1000), "mnm/krpm": 60e-3 / (2 * math.pi * 1000)}
INERTIA = {"": 1.0, "kg m^2": 1.0, "kgm^2": 1.0, "kg*m^2": 1.0, "kg m2": 1.0, "kgm2": 1.0,
           "g cm^2": 1e-7, "gcm^2": 1e-7, "g*cm^2": 1e-7, "g cm2": 1e-7, "gcm2": 1e-7,
           "kg cm^2": 1e-4, "kgcm^2": 1e-4, "kg*cm^2": 1e-4}
TORQUE = {"": 1.0, "nm": 1.0, "mnm": 1e-3}
ANGULAR_VELOCITY = {"": 1.0, "rad/s": 1.0, "mrad/s": 1e-3, "deg/s": math.pi / 180,
                    "rpm": math.pi / 30}
QUANTITIES = {  # kind: (the units shown in a message, the table)
    "stiffness": ("Nm/rad, kNm/rad, Nm/deg", STIFFNESS),
    "damping": ("Nm s/rad, mNm s/rad, Nm/krpm, mNm/krpm", DAMPING),
    "inertia": ("kg m^2, g cm^2, kg cm^2", INERTIA),
    "torque": ("Nm, mNm", TORQUE),
    "angular velocity": ("rad/s, mrad/s, deg/s, rpm", ANGULAR_VELOCITY),
}


def parse_quantity(text: str, kind: str, what: str) -> float:
    """A value of ``kind`` (a key of :data:`QUANTITIES`) in SI from a number with an
    optional unit of its table (SI when bare)."""
    shown, table = QUANTITIES[kind]
    return parse_with_unit(text, what, table, shown)


def parse_time(text: str, what: str = "time") -> float:
    """Seconds from ``'1ms'``, ``'100us'`` (or ``µs``), ``'50ns'``, ``'0.001s'`` or ``'0.001'``."""
    return _scaled(text, what, TIME, "s, ms, us, ns")


def parse_frequency(text: str, what: str = "frequency", bare: bool = True) -> float:
    """Angular frequency in rad/s from ``'200Hz'``, ``'1kHz'``, ``'1MHz'``, ``'1250rad/s'``
    or (``bare``) ``'1250'``; without ``bare`` a bare number is refused (a filter cutoff:
    Hz or rad/s would both be natural readings)."""
    return _scaled(text, what, FREQUENCY, "Hz, kHz, MHz, rad/s, krad/s",
                   None if bare else "e.g. {value}Hz or {value}rad/s")


def parse_angle(text: str, what: str = "angle", bare: bool = True) -> float:
    """Radians from ``'30deg'``, ``'0.3rad'``, ``'5mrad'`` or (``bare``) ``'0.3'``; without
    ``bare`` a bare number is refused (a phase margin: the field writes degrees)."""
    return _scaled(text, what, ANGLE, "deg, rad, mrad, urad",
                   None if bare else "e.g. {value}deg (phase margins are usually in degrees)")


RATE_HZ = {"": 1.0, "hz": 1.0, "khz": 1e3, "mhz": 1e6, "rad/s": 1 / (2 * math.pi),
           "krad/s": 1e3 / (2 * math.pi)}


def parse_rate_hz(text: str, what: str = "sample rate") -> float:
    """A sample rate in Hz from ``'1kHz'``, ``'500Hz'``, ``'6283rad/s'`` or ``'1000'``.

    A bare number is Hz here (the SI unit of a rate, 1/s), not rad/s; ``1kHz`` gives
    exactly 1000.0.
    """
    return _scaled(text, what, RATE_HZ, "Hz, kHz, MHz, rad/s")
