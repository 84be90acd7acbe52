"""Uncertain plants and delays: a box of parameter ranges around the nominal values
(issue: robust gains; docs/theory.md §11).

Parameters and their units (the names the CLI takes):

=========  =====================  ==================================
``Jm``     kg m^2                 motor inertia
``Bm``     Nm s/rad               motor damping
``Ks``     Nm/rad                 spring stiffness
``Jj``     kg m^2                 modelled joint inertia
``delay``  s                      input delay ``T``
``filter`` rad/s                  derivative-filter cutoff ``wf``
=========  =====================  ==================================

A box is written ``NAME=LO:HI`` (values with units, e.g. ``delay=0.5ms:1.2ms``,
``filter=150Hz:250Hz``) or ``NAME=±P%`` (also ``+-P%``) around the nominal value; in a
problem file, ``[uncertainty]`` with the unit-suffixed keys (``Jj_kg_m2 = [0.15, 0.6]``,
``Ks_nm_per_rad = "±10%"``, ``delay_s``, ``filter_cutoff_hz``). The nominal value must
lie in its range; bounds are positive (a delay may start at 0).
"""

from __future__ import annotations

import difflib
import itertools
import math
import re
from dataclasses import dataclass, field, replace

import numpy as np

from .errors import InputError
from .model import DesignModel, Plant

PARAMETERS = ("Jm", "Bm", "Ks", "Jj", "delay", "filter")
UNITS = {"Jm": "kg m^2", "Bm": "Nm s/rad", "Ks": "Nm/rad", "Jj": "kg m^2", "delay": "s",
         "filter": "rad/s"}
FILE_KEYS = {"Jm_kg_m2": "Jm", "Bm_nm_s_per_rad": "Bm", "Ks_nm_per_rad": "Ks",
             "Jj_kg_m2": "Jj", "delay_s": "delay", "filter_cutoff_hz": "filter"}
JSON_KEYS = {"Jm": "Jm_kg_m2", "Bm": "Bm_nm_s_per_rad", "Ks": "Ks_nm_per_rad",
             "Jj": "Jj_kg_m2", "delay": "delay_s", "filter": "filter_cutoff_rad_s"}
_PERCENT = re.compile(r"^\s*(?:±|\+-|\+/-)?\s*(\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?\s*%\s*$")


def nominal_values(plant: Plant, design: DesignModel) -> dict[str, float | None]:
    """The nominal value of every parameter (``filter`` is None without a filter)."""
    return {"Jm": plant.Jm, "Bm": plant.Bm, "Ks": plant.Ks, "Jj": plant.Jj,
            "delay": design.delay_s, "filter": design.filter_cutoff_rad_s}


def canonical_name(name: str, where: str = "--uncertain") -> str:
    """``name`` if it is a parameter, else an InputError with a did-you-mean."""
    if name in PARAMETERS:
        return name
    lowered = {p.lower(): p for p in PARAMETERS}
    if name.lower() in lowered:
        return lowered[name.lower()]
    hint = difflib.get_close_matches(name, PARAMETERS, n=1) or difflib.get_close_matches(
        name.lower(), list(lowered), n=1)
    suggestion = (f"; did you mean {lowered.get(hint[0], hint[0])!r}?" if hint
                  else f"; use one of {', '.join(PARAMETERS)}")
    raise InputError(f"{where}: unknown parameter {name!r}{suggestion}")


def _value(name: str, text: str, where: str) -> float:
    from .units import parse_frequency, parse_time

    if name == "delay":
        return parse_time(text, where)
    if name == "filter":
        return parse_frequency(text, where, bare=False)
    try:
        value = float(text)
    except ValueError:
        raise InputError(f"{where}: {text!r} is not a number ({name} in {UNITS[name]})"
                         ) from None
    if not math.isfinite(value):
        raise InputError(f"{where}: {text!r} is not finite")
    return value


def parse_range(name: str, text: str, nominal: float | None, where: str
                ) -> tuple[float, float]:
    """``LO:HI`` (with units) or ``±P%`` around ``nominal`` as SI bounds."""
    text = str(text).strip()
    match = _PERCENT.match(text)
    if match:
        if nominal is None:
            raise InputError(f"{where}: a percentage needs a nominal {name}, and there is none")
        percent = float(text.strip().lstrip("±+-/").rstrip("%").strip())
        if not 0 <= percent < 100:
            raise InputError(f"{where}: {text!r} must be below 100 % (bounds stay positive)")
        return nominal * (1 - percent / 100), nominal * (1 + percent / 100)
    low, sep, high = text.partition(":")
    if not sep:
        raise InputError(f"{where}: {text!r}: expected LO:HI (e.g. 0.15:0.6) or ±P% "
                         "(e.g. ±10%)")
    return _value(name, low, where), _value(name, high, where)


@dataclass(frozen=True)
class UncertaintyBox:
    """Ranges ``[lo, hi]`` (SI units, see the module table) of the uncertain parameters
    around ``nominal``; parameters without a range stay at their nominal values."""

    ranges: dict[str, tuple[float, float]]
    nominal: dict[str, float | None] = field(repr=False)

    def __post_init__(self):
        for name, (low, high) in self.ranges.items():
            where = f"uncertainty {name}"
            if name not in PARAMETERS:
                canonical_name(name, "uncertainty")
            if not (math.isfinite(low) and math.isfinite(high)):
                raise InputError(f"{where}: bounds [{low!r}, {high!r}] must be finite")
            if low > high:
                raise InputError(f"{where}: LO {low:g} > HI {high:g}; give LO:HI in order")
            smallest_allowed = 0.0 if name == "delay" else None
            if (low < 0) if smallest_allowed == 0.0 else (low <= 0):
                what = "non-negative" if name == "delay" else "positive"
                raise InputError(f"{where}: bounds [{low:g}, {high:g}] {UNITS[name]} must be "
                                 f"{what}")
            if self.nominal.get(name) is None:
                raise InputError(f"{where}: the design has no {name} (give --filter first)")

    def checked(self) -> UncertaintyBox:
        """This box, after checking that it holds the nominal point (user input must;
        the pieces of a split box need not)."""
        from .limits import DELAY_RANGE, check_magnitude

        for name, (low, high) in self.ranges.items():
            value = self.nominal[name]
            if name == "delay":  # every member's delay must be one the model handles
                for end in (low, high):
                    check_magnitude("uncertainty delay: bound", end, "s", DELAY_RANGE,
                                    zero_allowed=True)
            if not low <= value <= high:
                raise InputError(f"uncertainty {name}: range [{low:g}, {high:g}] {UNITS[name]} "
                                 f"excludes the nominal value {value:g}")
        return self

    @classmethod
    def empty(cls, plant: Plant, design: DesignModel) -> UncertaintyBox:
        return cls({}, nominal_values(plant, design))

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(p for p in PARAMETERS if p in self.ranges)

    def __bool__(self) -> bool:
        return bool(self.ranges)

    def with_range(self, name: str, low: float, high: float) -> UncertaintyBox:
        return replace(self, ranges={**self.ranges, name: (low, high)})

    def with_width(self) -> UncertaintyBox:
        """This box without its zero-width ranges (``LO == HI`` is no uncertainty)."""
        return replace(self, ranges={n: r for n, r in self.ranges.items() if r[1] > r[0]})

    def nominal_point(self) -> dict[str, float]:
        return {n: self.nominal[n] for n in self.names}

    def vertices(self) -> list[dict[str, float]]:
        """The ``2^n`` corners of the box."""
        corners = itertools.product(*(self.ranges[n] for n in self.names))
        return [dict(zip(self.names, c, strict=True)) for c in corners]

    def sample(self, count: int, seed: int = 0) -> list[dict[str, float]]:
        """``count`` space-filling points (scrambled Sobol, fixed seed)."""
        from scipy.stats import qmc

        if not self.names or count <= 0:
            return []
        unit = qmc.Sobol(len(self.names), scramble=True, seed=seed).random(count)
        return [self.from_unit(u) for u in unit]

    def from_unit(self, u) -> dict[str, float]:
        """The point with normalised coordinates ``u`` in ``[0, 1]^n``."""
        return {n: lo + float(t) * (hi - lo)
                for n, t, (lo, hi) in zip(self.names, u, (self.ranges[n] for n in self.names),
                                          strict=True)}

    def to_unit(self, point: dict[str, float]) -> np.ndarray:
        return np.array([(point[n] - self.ranges[n][0]) / (self.ranges[n][1] - self.ranges[n][0])
                         if self.ranges[n][1] > self.ranges[n][0] else 0.5 for n in self.names])

    def scaled(self, factor: float) -> UncertaintyBox:
        """The box scaled by ``factor`` about the nominal point (``robstab``'s margin),
        kept inside the positive values where a scaled bound would not be."""
        ranges = {}
        for name, (low, high) in self.ranges.items():
            value = self.nominal[name]
            new_low = value - factor * (value - low)
            floor = 0.0 if name == "delay" else value * 1e-6
            ranges[name] = (max(new_low, floor), value + factor * (high - value))
        return replace(self, ranges=ranges)

    def split(self, name: str) -> tuple[UncertaintyBox, UncertaintyBox]:
        low, high = self.ranges[name]
        middle = 0.5 * (low + high)
        return (replace(self, ranges={**self.ranges, name: (low, middle)}),
                replace(self, ranges={**self.ranges, name: (middle, high)}))

    def widest(self) -> str:
        """The parameter with the largest range relative to the range's midpoint."""
        def width(name):
            low, high = self.ranges[name]
            return (high - low) / max(abs(low + high) / 2, 1e-300)
        return max(self.names, key=width)

    def model_at(self, point: dict[str, float], plant: Plant, design: DesignModel
                 ) -> tuple[Plant, DesignModel]:
        """The plant and design model at ``point`` (missing parameters stay as given)."""
        values = {**nominal_values(plant, design), **point}
        return (Plant(values["Jm"], values["Bm"], values["Ks"], values["Jj"]),
                DesignModel(values["delay"], values["filter"]))

    def to_dict(self) -> dict:
        """JSON form: ``{"Jj_kg_m2": [lo, hi], ...}`` (filter in rad/s)."""
        return {JSON_KEYS[n]: list(self.ranges[n]) for n in self.names}

    def describe(self) -> str:
        return ", ".join(f"{name} {shown_value(name, low, 'g', False)}-"
                         f"{shown_value(name, high, 'g')}"
                         for name, (low, high) in ((n, self.ranges[n]) for n in self.names)
                         ) or "none"


def shown_value(name: str, value: float, spec: str = ".5g", unit: bool = True) -> str:
    """A parameter's value in the units users read: the delay in ms, the filter in Hz."""
    if name == "delay":
        return f"{value * 1e3:{spec}}" + (" ms" if unit else "")
    if name == "filter":
        return f"{value / (2 * math.pi):{spec}}" + (" Hz" if unit else "")
    return f"{value:{spec}}" + (f" {UNITS[name]}" if unit else "")


def box_from_arguments(items: list[str], plant: Plant, design: DesignModel,
                       base: UncertaintyBox | None = None) -> UncertaintyBox:
    """``--uncertain NAME=LO:HI`` / ``NAME=±P%`` items (repeatable) on top of ``base``."""
    nominal = nominal_values(plant, design)
    ranges = dict(base.ranges) if base else {}
    given: set[str] = set()
    for item in items:
        raw_name, sep, text = item.partition("=")
        if not sep:
            raise InputError(f"--uncertain {item!r}: expected NAME=LO:HI or NAME=±P%, e.g. "
                             "Jj=0.15:0.6 or Ks=±10%")
        name = canonical_name(raw_name.strip())
        if name in given:
            raise InputError(f"--uncertain: {name} is given twice; give each range once")
        given.add(name)
        ranges[name] = parse_range(name, text, nominal[name], f"--uncertain {item}")
    return UncertaintyBox(ranges, nominal).checked()


def box_from_table(table: dict, label: str, plant: Plant, design: DesignModel,
                   check: bool = True) -> UncertaintyBox:
    """A problem file's ``[uncertainty]`` table around the nominal values of ``plant`` and
    ``design`` (``check``: they must lie in the ranges). ``filter_cutoff_hz`` is in Hz,
    bare numbers in its strings too."""
    if not isinstance(table, dict):
        raise InputError(f"{label}: uncertainty must be a table [uncertainty]")
    nominal = nominal_values(plant, design)
    ranges = {}
    for key, value in table.items():
        if key not in FILE_KEYS:
            hint = difflib.get_close_matches(key, list(FILE_KEYS), n=1)
            raise InputError(f"{label}: unknown key in [uncertainty] {key!r}"
                             + (f"; did you mean {hint[0]!r}?" if hint
                                else f"; expected one of {sorted(FILE_KEYS)}"))
        name = FILE_KEYS[key]
        where = f"{label}: [uncertainty] {key}"
        if isinstance(value, str):
            if name == "filter":  # the key says Hz: a bare number is Hz here
                value = ":".join(f"{part.strip()}Hz" if _is_bare_number(part) else part
                                 for part in value.split(":"))
            ranges[name] = parse_range(name, value, nominal[name], where)
        elif (isinstance(value, list) and len(value) == 2
              and all(isinstance(v, int | float) and not isinstance(v, bool) for v in value)):
            scale = 2 * math.pi if key == "filter_cutoff_hz" else 1.0
            ranges[name] = (float(value[0]) * scale, float(value[1]) * scale)
        else:
            raise InputError(f"{where} = {value!r}: expected [LO, HI] or \"±P%\"")
    try:
        box = UncertaintyBox(ranges, nominal)
        return box.checked() if check else box
    except InputError as err:
        raise InputError(f"{label}: {err}") from err


def _is_bare_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def box_from_json(data: dict, plant: Plant, design: DesignModel) -> UncertaintyBox:
    """The box stored in a result file (:meth:`UncertaintyBox.to_dict`)."""
    names = {v: k for k, v in JSON_KEYS.items()}
    ranges = {}
    for key, value in data.items():
        if key not in names or not isinstance(value, list) or len(value) != 2:
            raise InputError(f"result file: bad uncertainty entry {key!r}: {value!r}")
        ranges[names[key]] = (float(value[0]), float(value[1]))
    return UncertaintyBox(ranges, nominal_values(plant, design)).checked()
