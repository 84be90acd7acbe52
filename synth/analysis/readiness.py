"""Hardware readiness: how close a verified gain set is to failing, in one grade.

A verdict says *whether* every required check holds at the given plant; before loading
gains on a robot an engineer also needs *how far* from failing they are. This module
collects what the analysis layer already measures and grades it:

* the smallest relative parameter margin on which every required check still holds
  (:mod:`synth.analysis.all_checks_interval`, one parameter at a time, searched; capped
  by the exact D-decomposition stability interval of
  :mod:`synth.analysis.parameter_margins`, docs/theory.md §11), with the parameter and the
  check that ends it;
* the joint mode's damping ratio (the design-model joint characteristic's least damped
  root found, or the digital loop's when the design is digital);
* the stiffest lossless spring the joint can touch (:func:`synth.analysis.contact.lossless_limit`,
  docs/theory.md §11; paper Sec. IV, Prop. 4 covers only ψ-restricted environments);
* the digital verdict at the problem's sample rate when it has one.

Not in the grade, and said so on every summary (:data:`NOT_CHECKED`): the nonlinear
effects of the hardware — Coulomb friction, a motor torque limit, encoder quantisation —
that no linear verdict sees and that can turn a verified design into a sustained limit
cycle; :meth:`Readiness.nonlinear_command` is the ``synth simulate`` command that checks
them in time (synth.outputs.simulate).

The grade is the worst over these (:data:`GRADES`): each metric is ``fragile`` below its
``fragile_*`` threshold, ``robust`` from its ``robust_*`` threshold and ``marginal`` in
between (:class:`Thresholds`, overridable by a problem file's ``[readiness]`` table). An
unverified verdict, a digital verdict that is not verified or a metric that could not be
found (inconclusive) caps the grade (fragile, fragile, marginal). For a ``fragile`` result
:func:`assess` names the options that buy robustness (``--joint-margin``, ``--uncertain``);
their price is estimated by the caller (the synthesis layer), never here: this module
does not import the optimiser.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from ..core import budget
from ..core.thresholds import Thresholds

GRADES = ("robust", "marginal", "fragile")
CONTACT_SEARCH_FACTOR = 100.0  # lossless springs searched up to 100 Ks (synth contact's range)
JOINT_MARGIN_REMEDY = 0.1  # the --joint-margin suggested when the joint rings or loses contact
MARGIN_PARAMETERS = ("Jm", "Bm", "Ks", "Jj", "delay")
NOT_CHECKED = ("Coulomb friction", "torque limit", "encoder quantisation")
# the simulation that checks them: the paper's weight test (Fig. 4) with example drive values
NONLINEAR_OPTIONS = "--scenario weight --friction 1.5Nm --torque-limit 50Nm --encoder 0.0001rad"


def _grade(value: float | None, fragile: float, robust: float) -> str:
    if value is None or math.isnan(value):
        return "fragile"
    return "fragile" if value < fragile else ("robust" if value >= robust else "marginal")


def _worst(grades) -> str:
    return max(grades, key=GRADES.index, default="robust")


@dataclass(frozen=True)
class Margin:
    """One parameter's relative all-checks interval ``[low, high]`` (fractions of the
    nominal value; None: could not be found) and the checks that end each side."""

    parameter: str
    nominal: float
    low: float | None
    high: float | None
    low_check: str | None  # the short display name of the check ending each side
    high_check: str | None
    low_key: object = None  # its synth.analysis.checks.CheckKey (None: a limit)
    high_key: object = None
    inconclusive: str = ""

    @property
    def smallest(self) -> tuple[float, str, str | None] | None:
        """(margin, side 'low'/'high', check) of the nearer end; None when unknown."""
        if self.low is None or self.high is None:
            return None
        if -self.low <= self.high:
            return -self.low, "low", self.low_check
        return self.high, "high", self.high_check


def margins_from(parameter_margins: dict) -> dict[str, Margin]:
    """The relative all-checks intervals of :func:`synth.analysis.verdict_margins.of_verdict`."""
    from .checks import CheckKey, short

    def short_name(check):
        if check is None:
            return None
        return short(check) if isinstance(check, CheckKey) else str(check)

    result = {}
    for name, m in parameter_margins.items():
        a = m.all_checks
        if m.unknown or a is None or a.unknown:
            result[name] = Margin(name, m.nominal, None, None, None, None,
                                  inconclusive=m.unknown or (a.unknown if a else "not searched"))
        elif a.fails_at_value:
            result[name] = Margin(name, m.nominal, 0.0, 0.0, short_name(a.fails_at_value[0]),
                                  short_name(a.fails_at_value[0]), a.fails_at_value[0],
                                  a.fails_at_value[0])
        elif not m.nominal:  # no delay at all: no relative margin
            result[name] = Margin(name, m.nominal, None, None, None, None,
                                  inconclusive="nominal value 0: no relative margin")
        else:
            low, high = a.bounds
            result[name] = Margin(name, m.nominal, low / m.nominal - 1, high / m.nominal - 1,
                                  short_name(a.low.check), short_name(a.high.check),
                                  a.low.check, a.high.check)
    return result


@dataclass(frozen=True)
class Remedy:
    """An option of ``synth optimize`` that buys robustness, why, and (filled in by the
    caller) its price: the verified stiffness ratio it reaches, or why it is unknown."""

    flags: tuple[str, ...]
    why: str
    stiffness_ratio: float | None = None
    price_note: str = "not estimated"

    def to_dict(self, current_ratio: float | None) -> dict:
        price = None
        if self.stiffness_ratio is not None and current_ratio:
            price = 1 - self.stiffness_ratio / current_ratio
        return {"flags": list(self.flags), "why": self.why,
                "estimated_stiffness_ratio": self.stiffness_ratio,
                "estimated_stiffness_loss_fraction": price, "price_note": self.price_note}


@dataclass
class Readiness:
    """The hardware-readiness summary of one gain set (see the module docstring)."""

    grade: str
    reasons: list[str]  # the fragile (then marginal) findings, most severe first
    verified: bool
    margins: dict[str, Margin]
    margin_scope: str
    joint_damping_ratio: float | None
    contact_stiffness_nm_per_rad: float | None  # None with contact_note: beyond the search
    contact_ratio: float | None
    contact_note: str
    digital: dict | None  # {sample_rate_hz, status, ...} when the problem has a sample rate
    thresholds: Thresholds
    stiffness_ratio: float | None
    remedies: list[Remedy] = field(default_factory=list)
    result_file: str | None = None  # the result file the gains were written to, if any

    def nonlinear_command(self) -> str:
        """The ``synth simulate`` command that checks what the grade does not
        (:data:`NOT_CHECKED`) on this result (``RESULT.json``: the result file, written
        with ``--out``); a result designed digitally is simulated with its firmware."""
        return f"synth simulate {self.result_file or 'RESULT.json'} {NONLINEAR_OPTIONS}"

    @property
    def weakest(self) -> tuple[str, float, str, str | None] | None:
        """(parameter, margin, side, check) of the smallest margin; None if none is known."""
        known = [(m.smallest, name) for name, m in self.margins.items() if m.smallest]
        if not known:
            return None
        (value, side, check), name = min(known, key=lambda item: item[0][0])
        return name, value, side, check

    def to_dict(self) -> dict:
        weakest = self.weakest
        return {
            "grade": self.grade, "reasons": list(self.reasons), "verified": self.verified,
            "smallest_parameter_margin": None if weakest is None else {
                "parameter": weakest[0], "relative": weakest[1], "side": weakest[2],
                "ended_by": weakest[3]},
            "parameter_margins_relative": {
                name: {"low": m.low, "high": m.high, "ended_by": [m.low_check, m.high_check],
                       "ended_by_key": [None if k is None else str(k)
                                        for k in (m.low_key, m.high_key)],
                       "inconclusive": m.inconclusive or None}
                for name, m in self.margins.items()},
            "parameter_margins_scope": self.margin_scope,
            "joint_damping_ratio": self.joint_damping_ratio,
            "lossless_contact": {"max_stiffness_nm_per_rad": self.contact_stiffness_nm_per_rad,
                                 "max_stiffness_ratio": self.contact_ratio,
                                 "note": self.contact_note},
            "digital": self.digital,
            "thresholds": self.thresholds.as_dict(),
            "remedies": [r.to_dict(self.stiffness_ratio) for r in self.remedies],
            "not_checked": {"effects": list(NOT_CHECKED), "check_command":
                            self.nonlinear_command()},
        }


def lossless_contact(plant, gains, design) -> tuple[float | None, str]:
    """The stiffest lossless spring (``be = 0``, ``me = 0``) the joint touches stably,
    searched up to :data:`CONTACT_SEARCH_FACTOR` Ks (crossings searched, root counts
    certified: :func:`synth.analysis.contact.lossless_limit`): (stiffness or None, note)."""
    from .contact import lossless_limit

    top = CONTACT_SEARCH_FACTOR * plant.Ks
    try:
        limit = lossless_limit(plant, gains, design, 0.0, top)
    except budget.BudgetExceeded as err:
        return None, f"inconclusive ({err})"
    except (ArithmeticError, ValueError) as err:
        return None, f"inconclusive ({type(err).__name__})"
    if limit.rhp_roots_at_zero is None:  # the count at ke -> 0 undecided (budget, time)
        return None, "inconclusive (the root count against the softest spring not decided)"
    if limit.stiffness_nm_per_rad is not None:
        return limit.stiffness_nm_per_rad, "searched crossings, certified root counts"
    if limit.rhp_roots_at_zero == 0:
        return math.inf, f"stable for every lossless spring up to {top:.4g} Nm/rad (searched)"
    return 0.0, "unstable already against the softest spring"


def _side_text(m: Margin, side: str) -> str:
    value = m.low if side == "low" else m.high
    check = m.low_check if side == "low" else m.high_check
    return f"{percent(value)} ({check or 'limit'})"


def delay_label(equivalent_delay_s: float) -> str:
    """A digital design's delay margin is relative to the equivalent delay ``T_eq`` (its
    margins are measured on the continuous model at ``T_eq``), not the transport delay."""
    return f"delay (relative to T_eq = {1e3 * equivalent_delay_s:.4g} ms)"


def percent(fraction: float) -> str:
    """A relative change for people: two significant digits below 1 %, else 3, signed."""
    p = 100 * fraction
    return (f"{p:+.2g} %" if abs(p) < 1 else f"{p:+.3g} %" if abs(p) < 100 else f"{p:+.0f} %")


def assess(verdict, parameter_margins: dict | None, thresholds: Thresholds | None = None,
           digital: dict | None = None, uncertainty=None,
           margin_scope: str = "the design model, one parameter at a time",
           model=None, robust: dict | None = None, contact_search: bool = True
           ) -> Readiness:
    """Grade a verdict (:func:`synth.analysis.verify.verify`, or a digital controller's
    :func:`synth.analysis.digital.sampled_verdict`).

    parameter_margins : :func:`synth.analysis.verdict_margins.of_verdict` of the model the
        margins are measured on (None: not available; the grade is then at most marginal).
    digital : the digital verdict's ``to_dict()`` when the design has a sample rate.
    uncertainty : the :class:`~synth.core.uncertainty.UncertaintyBox` the gains were made
        robust for (remedies then widen it rather than repeat it).
    model : the design model of the lossless-contact search (default: the verdict's).
    robust : the robust verdict's ``to_dict()`` over ``uncertainty`` (fragile unless verified;
        the robust digital verdict's where it was run and failed).
    contact_search : False when ``model`` does not verify (no contact limit is meaningful).
    """
    thresholds = thresholds or Thresholds()
    plant, gains, design = verdict.plant, verdict.gains, model or verdict.design
    fragile: list[str] = []
    marginal: list[str] = []
    if not verdict.verified:
        fragile.append(f"the verdict is {verdict.status}: not for hardware")
    if robust is not None and not robust.get("verified"):
        which = "robust digital" if robust.get("domain") == "digital" else "robust"
        fragile.append(f"the {which} verdict over the box is {robust.get('status')}")
    margins = margins_from(parameter_margins) if parameter_margins is not None else {}
    if parameter_margins is None:
        marginal.append("parameter margins not available")
    low_margin = []
    for name in MARGIN_PARAMETERS:
        m = margins.get(name)
        if m is None:
            continue
        if m.smallest is None:
            if m.nominal:
                marginal.append(f"{name} margin inconclusive ({m.inconclusive})")
            continue
        grades = [_grade(value, thresholds.fragile_parameter_margin,
                         thresholds.robust_parameter_margin) for value in (-m.low, m.high)]
        grade = _worst(grades)
        if grade != "robust":
            label = name if name != "delay" or digital is None else delay_label(m.nominal)
            if m.low == 0 and m.high == 0:  # a required check does not pass at the value
                check = m.low_check or m.high_check
                text = f"{label}: no margin" + (f" ({check} does not pass)" if check else "")
            else:
                text = (f"{label}: every check holds only from {_side_text(m, 'low')} to "
                        f"{_side_text(m, 'high')}")
            (fragile if grade == "fragile" else marginal).append(text)
            low_margin.append(name)
    stability = ((digital or verdict.data).get("stability") or {}).get("joint") or {}
    zeta = stability.get("least_damping_ratio")
    zeta = None if zeta is None or not math.isfinite(zeta) else float(zeta)
    zeta_grade = "marginal" if zeta is None else _grade(
        zeta, thresholds.fragile_joint_damping_ratio, thresholds.robust_joint_damping_ratio)
    if zeta_grade != "robust":
        text = ("joint damping ratio unknown" if zeta is None else
                f"joint mode damping ratio {zeta:.2g} (rings)" if zeta_grade == "fragile"
                else f"joint mode damping ratio {zeta:.2g}")
        (fragile if zeta_grade == "fragile" else marginal).append(text)
    searched = verdict.verified and contact_search
    contact, note = lossless_contact(plant, gains, design) if searched else (None, "")
    ratio = None if contact is None else contact / plant.Ks
    if searched:
        contact_grade = "marginal" if ratio is None else _grade(
            ratio, thresholds.fragile_contact_stiffness_ratio,
            thresholds.robust_contact_stiffness_ratio)
        if contact_grade != "robust":
            text = (f"stiffest lossless contact {note}" if ratio is None else
                    f"unstable against a lossless spring stiffer than {contact:.4g} Nm/rad "
                    f"({ratio:.3g} x Ks)")
            (fragile if contact_grade == "fragile" else marginal).append(text)
    if digital is not None:
        rate = (digital.get("sampled_design") or {}).get("sample_rate_hz")
        if not digital.get("verified"):
            fragile.insert(0, f"digital verdict at {rate:g} Hz: {digital.get('status')}")
    grade = "fragile" if fragile else ("marginal" if marginal else "robust")
    stiff = verdict.to_dict().get("stiffness_ratio") if verdict.gains else None
    result = Readiness(grade, fragile + marginal, verdict.verified, margins, margin_scope, zeta,
                       contact, ratio, note, _digital_summary(digital), thresholds, stiff)
    if grade == "fragile" and verdict.verified:
        result.remedies = remedies(result, verdict.requirements, low_margin, uncertainty)
    return result


def _digital_summary(digital: dict | None) -> dict | None:
    if digital is None:
        return None
    s = digital.get("sampled_design") or {}
    return {"status": digital.get("status"), "verified": bool(digital.get("verified")),
            "sample_rate_hz": s.get("sample_rate_hz"),
            "compute_delay_samples": s.get("compute_delay_samples"),
            "velocity": s.get("velocity"), "transport_delay_s": s.get("delay_s")}


def remedies(readiness: Readiness, requirements, low_margin: list[str], box) -> list[Remedy]:
    """The ``synth optimize`` options that address a fragile result's findings: a joint-loop
    disk (damps the joint and stiffens the contact it can hold) when it rings or loses a
    contact and has less than :data:`JOINT_MARGIN_REMEDY`; an uncertainty box of the robust
    margin threshold around each parameter whose margin is short of it (on top of the
    box the gains already have)."""
    t = readiness.thresholds
    found = []
    joint_short = ((readiness.joint_damping_ratio or 0.0) < t.robust_joint_damping_ratio
                   or (readiness.contact_ratio or 0.0) < t.robust_contact_stiffness_ratio)
    if joint_short and requirements.joint_margin < JOINT_MARGIN_REMEDY:
        found.append(Remedy((f"--joint-margin {JOINT_MARGIN_REMEDY:g}",),
                            "keeps |1 + L3| >= 0.1: damps the joint mode"))
    if low_margin and readiness.digital is None:  # no robust synthesis of a digital design
        width = t.robust_parameter_margin
        flags = []
        for name in low_margin:
            nominal = readiness.margins[name].nominal
            held = (box.ranges.get(name) if box is not None else None)
            if held is not None and min(nominal - held[0], held[1] - nominal) >= width * nominal:
                continue
            if name == "delay":
                flags.append(f"--uncertain delay={1e3 * nominal * (1 - width):.4g}ms:"
                             f"{1e3 * nominal * (1 + width):.4g}ms")
            else:
                flags.append(f"--uncertain {name}=±{100 * width:g}%")
        if flags:
            found.append(Remedy(tuple(flags), f"verifies every check over ±{100 * width:g} % "
                                f"of {', '.join(low_margin)}"))
    return found


def readiness_of(verdict, thresholds: Thresholds | None = None, digital: dict | None = None,
                 uncertainty=None, environment=None, parameter_margins: dict | None = None,
                 robust: dict | None = None) -> Readiness:
    """:func:`assess` with the parameter margins computed here (about 0.5 s).

    For a digital controller (``digital``: its verdict's ``to_dict()``) the margins and the
    contact search use the continuous model at the equivalent delay
    ``T_eq = T + (d + 1/2) Ts`` (docs/theory.md §12; an approximation of the sampled loop,
    stated in ``margin_scope``); the joint damping ratio and the verdict are the digital
    loop's. ``parameter_margins`` (of ``verdict``) are reused when given.
    """
    from ..core.model import DesignModel
    from .verdict_margins import of_verdict
    from .verify import verify

    scope = "the design model, one parameter at a time, the others at their values"
    model = None
    if digital is not None:
        s = digital["sampled_design"]
        model = DesignModel(s["equivalent_delay_s"], s["filter_cutoff_rad_s"])
        base = verify(verdict.plant, verdict.gains, model, verdict.requirements,
                      environment=environment)
        scope = (f"the continuous model at the equivalent delay T_eq = "
                 f"{1e3 * s['equivalent_delay_s']:.4g} ms (approximates the sampled loop), "
                 "one parameter at a time")
        parameter_margins = of_verdict(base, environment=environment) if base.verified else None
        if not base.verified:
            scope += "; not computed: the continuous model at T_eq does not verify"
    elif parameter_margins is None:
        parameter_margins = of_verdict(verdict, environment=environment)
    searchable = digital is None or parameter_margins is not None
    return assess(verdict, parameter_margins, thresholds, digital, uncertainty, scope, model,
                  robust, searchable)
