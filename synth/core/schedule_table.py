"""A gain schedule as the firmware runs it: gains tabulated at breakpoints of one plant
parameter and interpolated between them (docs/theory.md §15).

The table is the exchange format between the schedule synthesis
(:mod:`synth.synthesis.pose_schedule`), its verification
(:mod:`synth.analysis.scheduled`) and the exports (C header, ROS 2 parameters, JSON).

Interpolation ``"linear"`` (the only one defined)
-------------------------------------------------
With breakpoints ``x_0 < x_1 < ... < x_{n-1}`` of the parameter (e.g. the joint inertia
``Jj`` [kg m^2]) and gain sets ``G_0 ... G_{n-1}`` (each of K1, B1, K2, B2 separately):

* ``x <= x_0``: ``G_0``; ``x >= x_{n-1}``: ``G_{n-1}`` (clamped outside the range);
* otherwise take the cell ``i`` with ``x_i <= x < x_{i+1}`` (the last cell for
  ``x = x_{n-1}`` is covered by the clamp), ``t = (x - x_i) / (x_{i+1} - x_i)`` and
  ``G(x) = (1 - t) * G_i + t * G_{i+1}``, evaluated in IEEE double exactly in that
  order of operations (so a C implementation reproduces it to rounding).

The meaning of ``"linear"`` never changes; another interpolation variable would be a new
``interpolation`` value.

JSON (``to_dict``/``from_dict``), all SI::

    {"parameter": "Jj", "unit": "kg m^2", "interpolation": "linear",
     "breakpoints": [0.15, 0.5, 1.2],
     "gains": [{"K1": ..., "B1": ..., "K2": ..., "B2": ...}, ...]}
"""

from __future__ import annotations

import bisect
import itertools
import math
from dataclasses import dataclass
from typing import Any

from .errors import InputError
from .model import Gains

INTERPOLATIONS = ("linear",)
PARAMETER_UNITS = {"Jm": "kg m^2", "Bm": "Nm s/rad", "Ks": "Nm/rad", "Jj": "kg m^2"}
GAIN_NAMES = ("K1", "B1", "K2", "B2")
KEYS = ("parameter", "unit", "interpolation", "breakpoints", "gains")
MAX_BREAKPOINTS = 4096  # bounded input


@dataclass(frozen=True)
class ScheduleTable:
    """Gains tabulated against one plant parameter (docs/theory.md §15).

    Parameters
    ----------
    parameter : str
        The scheduling parameter, a plant parameter name (``"Jj"``, ...).
    unit : str
        Its unit (``"kg m^2"`` for ``Jj``); must match the parameter.
    breakpoints : tuple of float
        Strictly increasing, finite, at least two.
    gains : tuple of Gains
        One gain set per breakpoint.
    interpolation : str, default "linear"
        ``"linear"``: gains linear in the parameter between breakpoints, clamped outside.

    Raises
    ------
    InputError
        Any inconsistency (one line).
    """

    parameter: str
    unit: str
    breakpoints: tuple[float, ...]
    gains: tuple[Gains, ...]
    interpolation: str = "linear"

    def __post_init__(self):
        if self.parameter not in PARAMETER_UNITS:
            raise InputError(f"schedule parameter {self.parameter!r} is not one of "
                             f"{', '.join(PARAMETER_UNITS)}")
        if self.unit != PARAMETER_UNITS[self.parameter]:
            raise InputError(f"schedule unit {self.unit!r} for {self.parameter} must be "
                             f"{PARAMETER_UNITS[self.parameter]!r}")
        if self.interpolation not in INTERPOLATIONS:
            raise InputError(f"schedule interpolation {self.interpolation!r} is not one of "
                             f"{', '.join(INTERPOLATIONS)}")
        object.__setattr__(self, "breakpoints", tuple(float(x) for x in self.breakpoints))
        object.__setattr__(self, "gains", tuple(self.gains))
        xs = self.breakpoints
        if not 2 <= len(xs) <= MAX_BREAKPOINTS:
            raise InputError(f"a schedule needs 2 to {MAX_BREAKPOINTS} breakpoints, "
                             f"got {len(xs)}")
        if len(self.gains) != len(xs):
            raise InputError(f"schedule has {len(xs)} breakpoints but {len(self.gains)} "
                             "gain sets")
        if not all(isinstance(g, Gains) for g in self.gains):
            raise InputError("schedule gains must be Gains")
        if not all(math.isfinite(x) for x in xs):
            raise InputError("schedule breakpoints must be finite")
        if any(b <= a for a, b in itertools.pairwise(xs)):
            raise InputError("schedule breakpoints must be strictly increasing")

    @property
    def low(self) -> float:
        return self.breakpoints[0]

    @property
    def high(self) -> float:
        return self.breakpoints[-1]

    def cell_index(self, value: float) -> int:
        """The cell ``i`` (``x_i <= value <= x_{i+1}``) holding ``value``, clamped."""
        i = bisect.bisect_right(self.breakpoints, value) - 1
        return min(max(i, 0), len(self.breakpoints) - 2)

    def gains_at(self, value: float) -> Gains:
        """The gains the firmware runs at ``value`` (the module's formula, exactly)."""
        value = float(value)
        if not math.isfinite(value):
            raise InputError(f"schedule lookup at {value!r} {self.unit} must be finite")
        xs = self.breakpoints
        if value <= xs[0]:
            return self.gains[0]
        if value >= xs[-1]:
            return self.gains[-1]
        i = self.cell_index(value)
        t = (value - xs[i]) / (xs[i + 1] - xs[i])
        a, b = self.gains[i], self.gains[i + 1]
        return Gains(*((1.0 - t) * getattr(a, k) + t * getattr(b, k) for k in GAIN_NAMES))

    def to_dict(self) -> dict[str, Any]:
        return {"parameter": self.parameter, "unit": self.unit,
                "interpolation": self.interpolation,
                "breakpoints": list(self.breakpoints),
                "gains": [g.as_dict() for g in self.gains]}

    @classmethod
    def from_dict(cls, data: Any) -> ScheduleTable:
        """Inverse of :meth:`to_dict`; every malformation is one :class:`InputError` line."""
        if not isinstance(data, dict):
            raise InputError("schedule table must be a JSON object")
        unknown = sorted(set(data) - set(KEYS))
        if unknown:
            raise InputError(f"schedule table: unknown key {unknown[0]!r} "
                             f"(expected {', '.join(KEYS)})")
        missing = [k for k in KEYS if k not in data]
        if missing:
            raise InputError(f"schedule table: missing key {missing[0]!r}")
        for key in ("parameter", "unit", "interpolation"):
            if not isinstance(data[key], str):
                raise InputError(f"schedule table: {key} must be a string")
        xs, gs = data["breakpoints"], data["gains"]
        if not isinstance(xs, list) or not isinstance(gs, list):
            raise InputError("schedule table: breakpoints and gains must be lists")
        if len(xs) > MAX_BREAKPOINTS or len(gs) > MAX_BREAKPOINTS:
            raise InputError(f"schedule table: more than {MAX_BREAKPOINTS} breakpoints")
        if not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in xs):
            raise InputError("schedule table: breakpoints must be numbers")
        gains = []
        for g in gs:
            if not isinstance(g, dict) or sorted(g) != sorted(GAIN_NAMES):
                raise InputError("schedule table: each gain set needs exactly "
                                 "K1, B1, K2, B2")
            if not all(isinstance(g[k], (int, float)) and not isinstance(g[k], bool)
                       for k in GAIN_NAMES):
                raise InputError("schedule table: gains must be numbers")
            gains.append(Gains(*(float(g[k]) for k in GAIN_NAMES)))
        return cls(parameter=data["parameter"], unit=data["unit"],
                   breakpoints=tuple(float(x) for x in xs), gains=tuple(gains),
                   interpolation=data["interpolation"])
