"""The input ranges synth handles (RELIABILITY.md), checked where the values enter.

Values outside these ranges are refused with a one-line
:class:`~synth.core.errors.InputError` naming the value and the range. Inside them, a
computation that would need more than its cap (:mod:`synth.core.budget`) is reported as
"inconclusive (budget)" rather than run. The fuzz campaign (``tests/test_fuzz.py``)
covers plant values and gains of magnitude 1e-6 ... 1e9, delays 0 ... 10 s and
cutoffs 1 ... 1e5 rad/s; the outer decades allowed here are accepted but less exercised.
"""

from __future__ import annotations

import math

from .errors import InputError

PLANT_RANGE = (1e-9, 1e12)  # Jm [kg m^2], Ks [Nm/rad], Jj [kg m^2]; Bm in [0, 1e12]
GAIN_LIMIT = 1e12  # |K1|, |K2| [Nm/rad], |B1|, |B2| [Nm s/rad]
DELAY_RANGE = (1e-12, 1e3)  # T [s], or exactly 0
CUTOFF_RANGE = (1e-9, 1e12)  # wf [rad/s]


def _shown(bounds: tuple[float, float]) -> str:
    return f"[{bounds[0]:g}, {bounds[1]:g}]"


def check_magnitude(what: str, value: float, unit: str, bounds: tuple[float, float],
                    zero_allowed: bool = False) -> None:
    """Refuse ``value`` unless it is finite and ``bounds[0] <= value <= bounds[1]``
    (or exactly 0 when ``zero_allowed``)."""
    if not math.isfinite(value):
        raise InputError(f"{what} = {value!r} {unit} must be finite")
    if zero_allowed and value == 0:
        return
    if not bounds[0] <= value <= bounds[1]:
        zero = "0 or " if zero_allowed else ""
        raise InputError(f"{what} = {value!r} {unit} is outside the handled range "
                         f"{zero}{_shown(bounds)} {unit} (see RELIABILITY.md)")


def check_gain(name: str, value: float) -> None:
    """Refuse a gain that is not finite or has ``|value| > GAIN_LIMIT``."""
    unit = "Nm/rad" if name.startswith("K") else "Nm s/rad"
    if not math.isfinite(value):
        raise InputError(f"gain {name} = {value!r} must be finite")
    if abs(value) > GAIN_LIMIT:
        raise InputError(f"gain {name} = {value!r} {unit} is outside the handled range "
                         f"|{name}| <= {GAIN_LIMIT:g} {unit} (see RELIABILITY.md)")
