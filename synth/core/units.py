"""Parse values with units once, at the edge. A bare number is SI (s, rad/s, rad)."""

from __future__ import annotations

import math
import re

from .errors import InputError

_NUMBER = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
_PATTERN = re.compile(rf"^\s*({_NUMBER})\s*([A-Za-zµ/%]*)\s*$")

TIME = {"": 1.0, "s": 1.0, "ms": 1e-3, "us": 1e-6, "µs": 1e-6, "ns": 1e-9}
FREQUENCY = {"": 1.0, "rad/s": 1.0, "hz": 2 * math.pi, "khz": 2e3 * math.pi}
ANGLE = {"": 1.0, "rad": 1.0, "deg": math.pi / 180}


def _split(text: str, what: str) -> tuple[float, str]:
    match = _PATTERN.match(str(text))
    if not match:
        raise InputError(f"cannot read {what} {text!r}: expected a number with an optional unit")
    value = float(match.group(1))
    if not math.isfinite(value):
        raise InputError(f"{what} {text!r} is not finite")
    return value, match.group(2)


def _scaled(text: str, what: str, table: dict[str, float], shown: str) -> float:
    value, unit = _split(text, what)
    key = unit.lower() if unit.lower() in ("hz", "khz") else unit
    if key not in table:
        raise InputError(f"unknown unit {unit!r} in {what} {text!r}: use one of {shown}")
    return value * table[key]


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


def parse_time(text: str, what: str = "time") -> float:
    """Seconds from ``'1ms'``, ``'100us'`` (or ``µs``), ``'50ns'``, ``'0.001s'`` or ``'0.001'``."""
    return _scaled(text, what, TIME, "s, ms, us, ns")


def parse_frequency(text: str, what: str = "frequency") -> float:
    """Angular frequency in rad/s from ``'200Hz'``, ``'1kHz'``, ``'1250rad/s'`` or ``'1250'``."""
    return _scaled(text, what, FREQUENCY, "Hz, kHz, rad/s")


def parse_angle(text: str, what: str = "angle") -> float:
    """Radians from ``'30deg'``, ``'0.3rad'`` or ``'0.3'``."""
    return _scaled(text, what, ANGLE, "deg, rad")


RATE_HZ = {"": 1.0, "hz": 1.0, "khz": 1e3, "rad/s": 1 / (2 * math.pi)}


def parse_rate_hz(text: str, what: str = "sample rate") -> float:
    """A sample rate in Hz from ``'1kHz'``, ``'500Hz'``, ``'6283rad/s'`` or ``'1000'``.

    A bare number is Hz here (the SI unit of a rate, 1/s), not rad/s; ``1kHz`` gives
    exactly 1000.0.
    """
    value, unit = _split(text, what)
    key = unit.lower() if unit.lower() in ("hz", "khz") else unit
    if key not in RATE_HZ:
        raise InputError(f"unknown unit {unit!r} in {what} {text!r}: use one of Hz, kHz, rad/s")
    return value * RATE_HZ[key]
