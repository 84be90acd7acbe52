"""The verifier: every claim about a gain set, checked independently of the optimiser.

Exact (rational arithmetic) where the mathematics allows: Routh–Hurwitz of the
nominal polynomials, the nominal ψ-relaxed-phase test, Theorems 1 and 3. Certified
grids with proven tails where the delay makes a grid unavoidable: the argument
principle, cross-checked by rightmost roots (disagreement is "inconclusive"), the
margins of L1 and L2, the design-model joint-port phase. ``verified`` is true only
when every required check passes. This module never imports the optimiser.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np

from ..core import budget, exact
from ..core.model import (
    DesignModel,
    Gains,
    Plant,
    characteristic_quasipolynomials,
    denominator,
    joint_characteristic,
    margin_loops,
    numerator,
    stiffness,
    stiffness_ratio,
)
from ..core.requirements import Requirements
from . import theory
from .checks import (  # noqa: F401  (Check, CheckedVerdict, json_safe: re-exported)
    FAIL,
    INCONCLUSIVE,
    PASS,
    WORST_FREQUENCY,
    Check,
    CheckedVerdict,
    CheckKey,
    json_safe,
    margin_key,
    stability_key,
    status_of,
)
from .delay import nyquist_rhp_count, rightmost_roots
from .margins import (
    JOINT_TAIL_BOUND,
    LoopMargins,
    joint_loop_margin,
    loop_margins,
    required_disk_radius,
)
from .relaxed_phase import design_psi_required, nominal_relaxed_phase


@dataclass
class Verdict(CheckedVerdict):
    """The verifier's structured answer (see :func:`verify`)."""

    plant: Plant
    gains: Gains
    design: DesignModel
    requirements: Requirements
    checks: list[Check]
    data: dict
    seconds: float

    def to_dict(self) -> dict:
        """JSON-ready: plain floats, ``None`` where a value is infinite or undefined."""
        result = {
            "gains": self.gains.as_dict(),
            "stiffness_nm_per_rad": stiffness(self.plant, self.gains),
            "stiffness_ratio": stiffness_ratio(self.plant, self.gains),
            "verified": self.verified,
            "status": self.status,
            "plant": {"Jm_kg_m2": self.plant.Jm, "Bm_nm_s_per_rad": self.plant.Bm,
                      "Ks_nm_per_rad": self.plant.Ks, "Jj_kg_m2": self.plant.Jj},
            "design_model": {"delay_s": self.design.delay_s,
                             "filter_cutoff_rad_s": self.design.filter_cutoff_rad_s},
            "requirements": {"psi_rad": self.requirements.psi_rad,
                             "phase_margin_deg": self.requirements.phase_margin_deg,
                             "certificate": self.requirements.certificate,
                             "joint_margin": self.requirements.joint_margin},
            **self.data,
            "checks": [c.to_dict() for c in self.checks],
            "verify_seconds": self.seconds,
        }
        return json_safe(result)


_status = status_of


def _fmt(value: float, unit: str = "", digits: int = 4) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "n/a"
    if math.isinf(value):
        return "inf"
    return f"{value:.{digits}g}{(' ' + unit) if unit else ''}"


# what may end one part of the verifier without ending the others: a cap or the deadline
# (synth.core.budget), root enclosures that would not separate (ArithmeticError, which also
# covers ZeroDivisionError, OverflowError and FloatingPointError), a singular matrix
_RECOVERABLE = (budget.BudgetExceeded, ArithmeticError, np.linalg.LinAlgError, MemoryError)
NO_MARGINS = {"disk": math.nan, "disk_at_rad_s": math.nan, "phase_deg": math.nan,
              "gain_db": math.nan, "crossover_rad_s": math.nan,
              "phase_crossover_rad_s": math.nan, "delay_margin_s": math.nan}


def _reason(err: BaseException) -> str:
    if isinstance(err, budget.BudgetExceeded):
        text = str(err)
        return text if isinstance(err, budget.TimeLimitExceeded) else f"budget: {text}"
    return f"numerical: {type(err).__name__}: {err}".replace("\n", " ")


@contextmanager
def _guarded(checks: list[Check], planned: list[tuple[CheckKey, bool]]) -> Iterator[None]:
    """Run one part of the verifier. If it hits a budget, the deadline or a numerical
    failure, its checks not yet recorded are "inconclusive" with the reason (never pass)
    and the other parts still run. Floating-point division by zero, overflow and invalid
    operations raise (``FloatingPointError``) inside a part, unless it expects them."""
    before = len(checks)
    try:
        # a division by zero, an overflow or an invalid value is a numerical failure of
        # this part (as under pytest's warnings-as-errors), never a silent inf or nan
        with np.errstate(divide="raise", over="raise", invalid="raise"):
            yield
    except _RECOVERABLE as err:
        reason = _reason(err)
        done = {c.key for c in checks[before:]}
        kind = "time limit" if isinstance(err, budget.TimeLimitExceeded) else (
            "budget" if isinstance(err, budget.BudgetExceeded) else "numerical")
        for key, required in planned:
            if key not in done:
                checks.append(Check.of(key, INCONCLUSIVE, required, "n/a",
                                       f"inconclusive ({kind})", "-", {"reason": reason}))


def _least_damping(roots: np.ndarray) -> float:
    """Smallest damping ratio ``-Re s / |s|`` among the found roots (hardware ringing)."""
    nonzero = roots[np.abs(roots) > 0]
    return float(np.min(-nonzero.real / np.abs(nonzero))) if nonzero.size else math.nan


def verify(plant: Plant, gains: Gains, design: DesignModel | None = None,
           requirements: Requirements | None = None, certificate_frequency: float | None = None,
           environment=None) -> Verdict:
    """Verify a gain set on the nominal and the design model.

    Every check of docs/theory.md: exact Routh–Hurwitz and root isolation on the nominal
    model (§3, §5, §6), the certified argument principle with a proven tail on the delayed
    quasi-polynomials (§8), the loop margins with the exact delay ``e^{-jwT}`` (§7) and the
    joint port's ψ (paper Prop. 4). A Padé approximation never enters the verdict.

    Parameters
    ----------
    plant : Plant
        The SEA: ``Jm`` [kg m^2], ``Bm`` [Nm s/rad], ``Ks`` [Nm/rad], ``Jj`` [kg m^2].
    gains : Gains
        The FSF gains of eq. (2): ``K1``, ``K2`` [Nm/rad], ``B1``, ``B2`` [Nm s/rad].
    design : DesignModel, optional
        Transport delay ``delay_s`` [s] and derivative-filter cutoff
        ``filter_cutoff_rad_s`` [rad/s] (default: none).
    requirements : Requirements, optional
        ψ [rad], phase margin [deg], the ψ certificate that must hold, the joint margin
        (dimensionless ``min|1 + L3|``); default: ψ = 0.3 rad, 30°, ``design``.
    certificate_frequency : float, optional
        ``wc`` [rad/s] for Theorem 3 (default: the passive-band edge).
    environment : Environment, optional
        The spring [Nm/rad], damper [Nm s/rad] and inertia [kg m^2] the joint touches
        (:class:`synth.core.environment.Environment`); adds the required check "coupled
        with environment stable".

    Returns
    -------
    Verdict
        ``verified`` (every required check passed), ``status`` (``verified``, ``not
        verified`` or ``inconclusive``), every check with its value, limit and method, the
        loop margins (disk dimensionless, PM [deg], crossover [rad/s], delay margin [s]) and
        the least damping ratio of each characteristic (dimensionless).

    Raises
    ------
    InputError
        Non-finite gains (one line naming the gain).

    Notes
    -----
    Each part runs under the caps and deadline of :mod:`synth.core.budget`; a part that
    exceeds them (or fails numerically) gives "inconclusive" checks with the reason.

    Examples
    --------
    >>> import synth
    >>> case = synth.Case.load(delay="0.1ms")  # Table I's gains at 0.1 ms
    >>> synth.verify(case.plant, case.gains, case.design, case.requirements).status
    'verified'
    """
    design = design or DesignModel()
    requirements = requirements or Requirements()
    start = time.perf_counter()
    psi = requirements.psi_rad
    certificate = requirements.certificate
    checks: list[Check] = []
    data: dict = {"stability": {}, "margins": {}, "joint_loop": {"disk": None},
                  "design": {"psi_required": math.nan, "worst_rad_s": math.nan},
                  "theorem3": {"passed": None}}
    nominal: dict = {}

    # (a) exact Routh–Hurwitz of the nominal polynomials
    nominal_polynomials = {"numerator": numerator(plant, gains),
                           "denominator": denominator(plant, gains),
                           "joint": joint_characteristic(plant, gains)}
    for name, coefficients in nominal_polynomials.items():
        key = stability_key(name, nominal=True)
        with _guarded(checks, [(key, True)]):
            routh = exact.routh_hurwitz(coefficients)
            roots = np.roots(coefficients)
            nominal[name] = {"hurwitz": routh.hurwitz, "rhp_roots": routh.rhp_roots,
                             "roots": [[r.real, r.imag] for r in roots]}
            checks.append(Check.of(
                key, _status(routh.hurwitz), True, "exact Routh",
                f"{routh.rhp_roots if routh.rhp_roots is not None else 'some'} RHP",
                "0", {"routh_first_column": routh.first_column_float}))

    # Theorem 1 and the passive band (eq. 10)
    passive = None
    with _guarded(checks, [(CheckKey.THEOREM1, certificate == "passive")]):
        passive = theory.theorem1_passive(plant, gains)
        band = theory.passive_band(plant, gains)
        nominal["actuator_passive_band_rad_s"] = [list(b) for b in band]
        checks.append(Check.of(CheckKey.THEOREM1, _status(passive),
                            certificate == "passive", "exact",
                            "passive band " + (", ".join(f"[{_fmt(lo)}, {_fmt(hi)}]"
                                                         for lo, hi in band) or "empty")
                            + " rad/s", "eq. (10)"))

    # (b) exact nominal ψ-relaxed phase at the joint port
    with _guarded(checks, [(CheckKey.NOMINAL_PSI, True)]):
        phase = nominal_relaxed_phase(plant, gains, psi)
        nominal["psi_required"] = phase.psi_required
        nominal["psi_witness_rad_s"] = phase.witness_rad_s
        checks.append(Check.of(CheckKey.NOMINAL_PSI, _status(phase.passed), True,
                               "exact roots", f"needs ψ >= {_fmt(phase.psi_required, 'rad')}",
                               f"ψ = {_fmt(psi, 'rad')}",
                               {"witness_rad_s": phase.witness_rad_s}))

    # Theorem 3, corrected
    with _guarded(checks, [(CheckKey.THEOREM3, certificate == "theorem3")]):
        t3 = theory.theorem3(plant, gains, psi, certificate_frequency)
        data["theorem3"] = {"passed": t3.passed, "wc_rad_s": t3.wc,
                            "psi_required": t3.psi_required, "conditions": t3.conditions}
        checks.append(Check.of(CheckKey.THEOREM3, _status(t3.passed),
                            certificate == "theorem3", "exact",
                            f"needs ψ >= {_fmt(t3.psi_required, 'rad')} at wc "
                            f"{_fmt(t3.wc, 'rad/s')}", f"ψ = {_fmt(psi, 'rad')}"))

    # (c), (d) design-model stability: argument principle vs rightmost roots
    stability = data["stability"]
    for name, quasi in characteristic_quasipolynomials(plant, gains, design).items():
        key = stability_key(name, nominal=False)
        with _guarded(checks, [(key, True)]):
            count = nyquist_rhp_count(quasi)
            roots = rightmost_roots(quasi)
            if count.rhp_roots is not None and count.rhp_roots == roots.rhp_roots:
                status = _status(count.rhp_roots == 0)
            elif count.rhp_roots and roots.rhp_roots:
                status = FAIL  # both find right-half-plane roots (the root finder only
                # the rightmost few, e.g. with a long delay): unstable either way
            else:
                status = INCONCLUSIVE
            stability[name] = {"rhp_roots": count.rhp_roots, "rhp_roots_by_root_finder":
                               roots.rhp_roots, "rightmost_real": roots.rightmost_real,
                               "rightmost_roots": [[r.real, r.imag] for r in roots.roots[:4]],
                               "least_damping_ratio": _least_damping(roots.roots),
                               "nyquist_grid_points": count.grid_points,
                               "nyquist_tail_from_rad_s": count.tail_from_rad_s}
            measured = (f"{count.rhp_roots if count.rhp_roots is not None else '?'} RHP "
                        f"(Nyquist), {roots.rhp_roots} (roots), max Re "
                        f"{_fmt(roots.rightmost_real, '1/s')}, "
                        f"min zeta {_fmt(_least_damping(roots.roots), digits=3)}")
            checks.append(Check.of(key, status, True, "Nyquist+roots", measured,
                                   "0, methods agree", {"reason": count.reason}))

    # (e) margins of L1 and L2
    alpha = required_disk_radius(math.radians(requirements.phase_margin_deg))
    margins = data["margins"]
    for name, loop in margin_loops(plant, gains, design).items():
        margins[name] = dict(NO_MARGINS)
        with _guarded(checks, [(margin_key(name), True)]):
            m: LoopMargins = loop_margins(loop)
            margins[name] = {"disk": m.disk, "disk_at_rad_s": m.disk_at_rad_s,
                             "phase_deg": m.phase_deg, "gain_db": m.gain_db,
                             "crossover_rad_s": m.crossover_rad_s,
                             "phase_crossover_rad_s": m.phase_crossover_rad_s,
                             "delay_margin_s": m.delay_margin_s}
            checks.append(Check.of(
                margin_key(name), _status(m.disk >= alpha), True, "grid",
                f"{m.disk:.4f} at {_fmt(m.disk_at_rad_s, 'rad/s')}",
                f">= {alpha:.4f} (PM {requirements.phase_margin_deg:g} deg)"))

    # joint loop L3 = Jj s^2 A_d: disk margin, a requirement only when one is given
    required_joint = requirements.joint_margin
    with _guarded(checks, [(CheckKey.JOINT_MARGIN, required_joint > 0)]):
        joint_loop = joint_loop_margin(plant, gains, design)
        if joint_loop is None:
            data["joint_loop"] = {"disk": None, "reason": "D_d(0) = 0 (K1 = 0): no low tail"}
            joint_ok, measured = None, "n/a (D_d(0) = 0)"
        else:
            data["joint_loop"] = {"disk": joint_loop.disk,
                                  "disk_at_rad_s": joint_loop.disk_at_rad_s,
                                  "grid_from_rad_s": joint_loop.w_low,
                                  "grid_to_rad_s": joint_loop.w_high,
                                  "tail_bound": JOINT_TAIL_BOUND}
            joint_ok = joint_loop.disk >= required_joint
            measured = f"{joint_loop.disk:.4f} at {_fmt(joint_loop.disk_at_rad_s, 'rad/s')}"
        checks.append(Check.of(CheckKey.JOINT_MARGIN, _status(joint_ok),
                               required_joint > 0, "grid+tail", measured,
                               f">= {required_joint:.4f}" if required_joint > 0
                               else "not required"))

    # (f) design-model ψ-relaxed phase at the joint port
    with _guarded(checks, [(CheckKey.DESIGN_PSI, certificate == "design")]):
        dphase = design_psi_required(plant, gains, design)
        data["design"] = {"psi_required": dphase.psi_required,
                          "worst_rad_s": dphase.worst_rad_s,
                          "tail_from_rad_s": dphase.tail_from_rad_s,
                          "tail_psi_bound": dphase.tail_psi_bound,
                          "grid_points": dphase.grid_points}
        tolerance = 1e-9
        if dphase.psi_required <= psi - tolerance:
            design_ok: bool | None = True
        elif dphase.psi_required > psi + tolerance:
            design_ok = False
        else:
            design_ok = None
        checks.append(Check.of(CheckKey.DESIGN_PSI, _status(design_ok),
                               certificate == "design", "grid+tail",
                               f"needs ψ >= {_fmt(dphase.psi_required, 'rad')} at "
                               f"{_fmt(dphase.worst_rad_s, 'rad/s')}",
                               f"ψ = {_fmt(psi, 'rad')}"))

    if environment is not None:  # coupled stability with the given environment (contact.py)
        from .contact import coupled_stability_check

        checks.append(coupled_stability_check(plant, gains, design, environment))
    data["theorem1_passive"] = passive
    data["nominal"] = nominal
    return Verdict(plant, gains, design, requirements, checks, data,
                   time.perf_counter() - start)


MAX_EXCHANGE_FREQUENCY_RAD_S = 1e12  # beyond it s^4 times a coefficient can overflow floats


def violation_frequencies(verdict: Verdict) -> list[float]:
    """Where the verifier saw the worst point of each failing check (by its key): the
    frequencies an exchange method adds (the optimiser's, and the stiffness bound's,
    synth.analysis.bound). Only finite ones in ``(0, MAX_EXCHANGE_FREQUENCY_RAD_S]``: a
    violation further out (a degenerate ψ puts one at 1e194 rad/s) is not repaired by a
    grid point there, and its polynomial forms would overflow; the exchange then ends and
    the check stays failed."""
    found = [WORST_FREQUENCY[check.key](verdict.data) for check in verdict.failed()
             if check.key in WORST_FREQUENCY]
    return [w for w in found if w is not None and math.isfinite(w)
            and 0 < w <= MAX_EXCHANGE_FREQUENCY_RAD_S]
