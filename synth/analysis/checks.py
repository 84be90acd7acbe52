"""Checks and verdict plumbing: the one vocabulary every verdict producer and consumer shares.

Each check has a stable identifier, a :class:`CheckKey`, separate from the text a user
reads (:data:`DISPLAY`). Code decides on keys only: the optimiser's violation frequencies
(:data:`WORST_FREQUENCY`), the digital verdict's superseded continuous checks, the
all-checks interval, the parameter margins and the robust verdict's counterexample
confirmation never read a display text, so a display text can be reworded freely
(``tests/test_check_keys.py`` rewords every one and runs the consumers).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np

PASS, FAIL, INCONCLUSIVE = "pass", "fail", "inconclusive"
CHARACTERISTICS = ("denominator", "numerator", "joint")  # docs/theory.md §2
MARGIN_LOOPS = ("L1", "L2")  # the loops whose disk margin the verifier checks (§8)


class CheckKey(StrEnum):
    """Stable identifiers of every check (never shown to a user; :data:`DISPLAY` is)."""

    # the continuous verifier (synth.analysis.verify)
    NOMINAL_DENOMINATOR = "nominal_denominator_hurwitz"
    NOMINAL_NUMERATOR = "nominal_numerator_hurwitz"
    NOMINAL_JOINT = "nominal_joint_hurwitz"
    THEOREM1 = "theorem1_passive"
    NOMINAL_PSI = "nominal_psi"
    THEOREM3 = "theorem3_certificate"
    DESIGN_DENOMINATOR = "design_denominator_stable"
    DESIGN_NUMERATOR = "design_numerator_stable"
    DESIGN_JOINT = "design_joint_stable"
    MARGIN_L1 = "margin_l1"
    MARGIN_L2 = "margin_l2"
    JOINT_MARGIN = "joint_loop_margin"
    DESIGN_PSI = "design_psi"
    # with an environment (synth.analysis.contact)
    ENVIRONMENT = "coupled_environment_stable"
    # the sampled-data verifier (synth.analysis.digital)
    DIGITAL_DENOMINATOR = "digital_denominator_schur"
    DIGITAL_NUMERATOR = "digital_numerator_schur"
    DIGITAL_JOINT = "digital_joint_schur"
    ESTIMATOR_POLES = "velocity_estimator_poles"
    DIGITAL_MARGIN_L1 = "digital_margin_l1"
    DIGITAL_MARGIN_L2 = "digital_margin_l2"
    DIGITAL_JOINT_MARGIN = "digital_joint_loop_margin"
    EQUIVALENT_PSI = "equivalent_delay_psi"
    FUNDAMENTAL_PSI = "fundamental_psi"
    # the robust verifier over a box (synth.analysis.robust)
    ROBUST_NOMINAL = "robust_nominal_verified"
    ROBUST_NOMINAL_DENOMINATOR = "robust_nominal_denominator_stable"
    ROBUST_NOMINAL_NUMERATOR = "robust_nominal_numerator_stable"
    ROBUST_NOMINAL_JOINT = "robust_nominal_joint_stable"
    ROBUST_DESIGN_DENOMINATOR = "robust_design_denominator_stable"
    ROBUST_DESIGN_NUMERATOR = "robust_design_numerator_stable"
    ROBUST_DESIGN_JOINT = "robust_design_joint_stable"
    ROBUST_L1_DISK = "robust_worst_l1_disk"
    ROBUST_L2_DISK = "robust_worst_l2_disk"
    ROBUST_JOINT_DISK = "robust_worst_joint_disk"
    ROBUST_NOMINAL_PSI = "robust_worst_nominal_psi"
    ROBUST_DESIGN_PSI = "robust_worst_design_psi"
    ROBUST_THEOREM3 = "robust_worst_theorem3_psi"
    ROBUST_THEOREM1 = "robust_worst_theorem1"
    # the robust digital verifier over a box (synth.analysis.robust_digital)
    ROBUST_DIGITAL_NOMINAL = "robust_digital_nominal_verified"
    ROBUST_DIGITAL_DENOMINATOR = "robust_digital_denominator_schur"
    ROBUST_DIGITAL_NUMERATOR = "robust_digital_numerator_schur"
    ROBUST_DIGITAL_JOINT = "robust_digital_joint_schur"
    ROBUST_DIGITAL_ESTIMATOR = "robust_digital_estimator_poles"
    ROBUST_DIGITAL_L1_DISK = "robust_digital_worst_l1_disk"
    ROBUST_DIGITAL_L2_DISK = "robust_digital_worst_l2_disk"
    ROBUST_DIGITAL_JOINT_DISK = "robust_digital_worst_joint_disk"
    ROBUST_DIGITAL_FUNDAMENTAL_PSI = "robust_digital_worst_fundamental_psi"


K = CheckKey
DISPLAY: dict[CheckKey, str] = {
    K.NOMINAL_DENOMINATOR: "nominal denominator Hurwitz",
    K.NOMINAL_NUMERATOR: "nominal numerator Hurwitz",
    K.NOMINAL_JOINT: "nominal joint Hurwitz",
    K.THEOREM1: "Theorem 1: actuator port passive",
    K.NOMINAL_PSI: "nominal joint port ψ-relaxed phase",
    K.THEOREM3: "Theorem 3 (corrected) certificate",
    K.DESIGN_DENOMINATOR: "design denominator stable",
    K.DESIGN_NUMERATOR: "design numerator stable",
    K.DESIGN_JOINT: "design joint stable",
    K.MARGIN_L1: "margin L1: min |1 + L1|",
    K.MARGIN_L2: "margin L2: min |1 + L2|",
    K.JOINT_MARGIN: "joint loop margin: min |1 + L3|",
    K.DESIGN_PSI: "design joint port ψ-relaxed phase",
    K.ENVIRONMENT: "coupled with environment stable",
    K.DIGITAL_DENOMINATOR: "digital denominator Schur stable",
    K.DIGITAL_NUMERATOR: "digital numerator Schur stable",
    K.DIGITAL_JOINT: "digital joint Schur stable",
    K.ESTIMATOR_POLES: "velocity estimator poles inside |z| = 1 (hidden mode)",
    K.DIGITAL_MARGIN_L1: "digital margin L1: min |1 + L1(z)|",
    K.DIGITAL_MARGIN_L2: "digital margin L2: min |1 + L2(z)|",
    K.DIGITAL_JOINT_MARGIN: "digital joint loop margin: min |1 + L3(z)|",
    K.EQUIVALENT_PSI: "joint port ψ at the equivalent delay (approximation)",
    K.FUNDAMENTAL_PSI: "joint port ψ of the sampled-data fundamental (closed form)",
    K.ROBUST_NOMINAL: "nominal point verified",
    K.ROBUST_NOMINAL_DENOMINATOR: "nominal denominator stable over the box",
    K.ROBUST_NOMINAL_NUMERATOR: "nominal numerator stable over the box",
    K.ROBUST_NOMINAL_JOINT: "nominal joint stable over the box",
    K.ROBUST_DESIGN_DENOMINATOR: "design denominator stable over the box",
    K.ROBUST_DESIGN_NUMERATOR: "design numerator stable over the box",
    K.ROBUST_DESIGN_JOINT: "design joint stable over the box",
    K.ROBUST_L1_DISK: "worst L1 disk over the box",
    K.ROBUST_L2_DISK: "worst L2 disk over the box",
    K.ROBUST_JOINT_DISK: "worst joint loop disk over the box",
    K.ROBUST_NOMINAL_PSI: "worst nominal ψ needed over the box",
    K.ROBUST_DESIGN_PSI: "worst design ψ needed over the box",
    K.ROBUST_THEOREM3: "worst Theorem 3 ψ needed over the box",
    K.ROBUST_THEOREM1: "Theorem 1 passive over the whole box",
    K.ROBUST_DIGITAL_NOMINAL: "nominal member verified digitally",
    K.ROBUST_DIGITAL_DENOMINATOR: "digital denominator Schur stable over the box",
    K.ROBUST_DIGITAL_NUMERATOR: "digital numerator Schur stable over the box",
    K.ROBUST_DIGITAL_JOINT: "digital joint Schur stable over the box",
    K.ROBUST_DIGITAL_ESTIMATOR: "velocity estimator poles inside |z| = 1 over the box",
    K.ROBUST_DIGITAL_L1_DISK: "worst digital L1 disk over the box",
    K.ROBUST_DIGITAL_L2_DISK: "worst digital L2 disk over the box",
    K.ROBUST_DIGITAL_JOINT_DISK: "worst digital joint loop disk over the box",
    K.ROBUST_DIGITAL_FUNDAMENTAL_PSI: "worst fundamental ψ needed over the box",
}
_NOMINAL = dict(zip(CHARACTERISTICS, (K.NOMINAL_DENOMINATOR, K.NOMINAL_NUMERATOR,
                                      K.NOMINAL_JOINT), strict=True))
_DESIGN = dict(zip(CHARACTERISTICS, (K.DESIGN_DENOMINATOR, K.DESIGN_NUMERATOR, K.DESIGN_JOINT),
                   strict=True))
_DIGITAL = dict(zip(CHARACTERISTICS, (K.DIGITAL_DENOMINATOR, K.DIGITAL_NUMERATOR,
                                      K.DIGITAL_JOINT), strict=True))
_MARGIN = {"L1": K.MARGIN_L1, "L2": K.MARGIN_L2}
_DIGITAL_MARGIN = {"L1": K.DIGITAL_MARGIN_L1, "L2": K.DIGITAL_MARGIN_L2}


SHORT: dict[CheckKey, str] = {  # for one-line summaries (the parameter-margin table)
    K.MARGIN_L1: "L1 margin", K.MARGIN_L2: "L2 margin", K.JOINT_MARGIN: "L3 margin",
    K.NOMINAL_PSI: "nominal ψ", K.DESIGN_PSI: "design ψ", K.THEOREM1: "Theorem 1",
    K.THEOREM3: "Theorem 3", K.ENVIRONMENT: "environment",
    **{key: f"nominal {name}" for name, key in _NOMINAL.items()},
    **{key: f"design {name}" for name, key in _DESIGN.items()},
    **{key: f"digital {name} Schur" for name, key in _DIGITAL.items()},
}


def short(key: CheckKey) -> str:
    """A check's name in a few words (its display text when it has no short form)."""
    return SHORT.get(key) or display(key)


_ROBUST_STABILITY = {
    (True, "denominator"): K.ROBUST_NOMINAL_DENOMINATOR,
    (True, "numerator"): K.ROBUST_NOMINAL_NUMERATOR, (True, "joint"): K.ROBUST_NOMINAL_JOINT,
    (False, "denominator"): K.ROBUST_DESIGN_DENOMINATOR,
    (False, "numerator"): K.ROBUST_DESIGN_NUMERATOR, (False, "joint"): K.ROBUST_DESIGN_JOINT}
ROBUST_KEYS = frozenset((K.ROBUST_NOMINAL, *_ROBUST_STABILITY.values(), K.ROBUST_L1_DISK,
                         K.ROBUST_L2_DISK, K.ROBUST_JOINT_DISK, K.ROBUST_NOMINAL_PSI,
                         K.ROBUST_DESIGN_PSI, K.ROBUST_THEOREM3, K.ROBUST_THEOREM1,
                         K.ROBUST_DIGITAL_NOMINAL, K.ROBUST_DIGITAL_DENOMINATOR,
                         K.ROBUST_DIGITAL_NUMERATOR, K.ROBUST_DIGITAL_JOINT,
                         K.ROBUST_DIGITAL_ESTIMATOR, K.ROBUST_DIGITAL_L1_DISK,
                         K.ROBUST_DIGITAL_L2_DISK, K.ROBUST_DIGITAL_JOINT_DISK,
                         K.ROBUST_DIGITAL_FUNDAMENTAL_PSI))


def robust_stability_key(characteristic: str, nominal: bool) -> CheckKey:
    """The key of the robust verdict's zero-exclusion check of one characteristic."""
    return _ROBUST_STABILITY[nominal, characteristic]


def stability_key(characteristic: str, nominal: bool) -> CheckKey:
    """The key of the stability check of ``characteristic`` (denominator, numerator, joint):
    exact Routh–Hurwitz of the nominal model, or the design model's argument principle."""
    return (_NOMINAL if nominal else _DESIGN)[characteristic]


def digital_stability_key(characteristic: str) -> CheckKey:
    """The key of the Schur–Cohn check of one characteristic polynomial in ``z``."""
    return _DIGITAL[characteristic]


def margin_key(loop: str, digital: bool = False) -> CheckKey:
    """The key of the disk-margin check of ``L1`` or ``L2`` (continuous or in ``z``)."""
    return (_DIGITAL_MARGIN if digital else _MARGIN)[loop]


STABILITY_KEYS = frozenset((*_NOMINAL.values(), *_DESIGN.values()))  # the continuous six
ROOT_OF_STABILITY = {key: (name, nominal) for nominal, table in ((True, _NOMINAL),
                                                                 (False, _DESIGN))
                     for name, key in table.items()}
WINDING = frozenset((K.DESIGN_DENOMINATOR, K.DESIGN_NUMERATOR, K.DIGITAL_DENOMINATOR,
                     K.DIGITAL_NUMERATOR))  # wrong winding of L1 or L2: no grid point repairs
JOINT_STABILITY = frozenset((K.DESIGN_JOINT, K.DIGITAL_JOINT))
# superseded by the exact digital checks in a sampled-data verdict (digital.sampled_verdict)
SUPERSEDED = frozenset((K.DESIGN_DENOMINATOR, K.DESIGN_NUMERATOR, K.DESIGN_JOINT, K.MARGIN_L1,
                        K.MARGIN_L2, K.DESIGN_PSI, K.JOINT_MARGIN))


def _margin_at(loop: str):
    return lambda data: data["margins"][loop]["disk_at_rad_s"]


# where in a verdict's ``data`` the worst frequency of a failing check is [rad/s]
WORST_FREQUENCY = {
    K.MARGIN_L1: _margin_at("L1"), K.MARGIN_L2: _margin_at("L2"),
    K.DIGITAL_MARGIN_L1: _margin_at("L1"), K.DIGITAL_MARGIN_L2: _margin_at("L2"),
    K.JOINT_MARGIN: lambda data: data["joint_loop"].get("disk_at_rad_s"),
    K.DIGITAL_JOINT_MARGIN: lambda data: data["joint_loop"].get("disk_at_rad_s"),
    K.FUNDAMENTAL_PSI: lambda data: data["digital"]["design_equivalent"][
        "fundamental_worst_rad_s"],
    K.DESIGN_PSI: lambda data: data["design"]["worst_rad_s"],
    K.NOMINAL_PSI: lambda data: data["nominal"].get("psi_witness_rad_s"),
}


def display(key: CheckKey) -> str:
    """The text a user reads for ``key``."""
    return DISPLAY[key]


def display_of(key):
    """The display text of a key; anything else (None, a family's name) as it is."""
    return DISPLAY[key] if isinstance(key, CheckKey) else key


@dataclass(frozen=True)
class Check:
    """One check: what was measured, against what limit, and the outcome.

    ``key`` identifies it (code decides on keys); ``name`` is its display text (by
    default :data:`DISPLAY` of the key; a variant such as the informational continuous
    check of a sampled-data verdict carries a suffix).
    """

    name: str
    status: str  # pass | fail | inconclusive
    required: bool
    method: str  # exact | certified grid | grid
    measured: str
    limit: str
    details: dict = field(default_factory=dict)
    key: CheckKey | None = None

    def __post_init__(self):
        if not isinstance(self.key, CheckKey):
            raise TypeError(f"check {self.name!r} has no CheckKey (use Check.of)")

    @classmethod
    def of(cls, key: CheckKey, status: str, required: bool, method: str, measured: str,
           limit: str, details: dict | None = None) -> Check:
        """A check named by its key, with the key's display text."""
        return cls(display(key), status, required, method, measured, limit,
                   dict(details or {}), key)

    def to_dict(self) -> dict:
        return {"name": self.name, "status": self.status, "required": self.required,
                "method": self.method, "measured": self.measured, "limit": self.limit,
                **self.details}


class CheckedVerdict:
    """What every verdict (continuous, digital) says from its ``checks``: verified only
    when every required check passes; "not verified" when one fails."""

    checks: list[Check]

    @property
    def verified(self) -> bool:
        return all(c.status == PASS for c in self.checks if c.required)

    @property
    def status(self) -> str:
        required = [c.status for c in self.checks if c.required]
        if all(s == PASS for s in required):
            return "verified"
        return "not verified" if FAIL in required else "inconclusive"

    def failed(self) -> list[Check]:
        return [c for c in self.checks if c.required and c.status != PASS]

    def failed_keys(self) -> set[CheckKey]:
        """Keys of the required checks that did not pass."""
        return {c.key for c in self.failed()}

    def check(self, key: CheckKey) -> Check | None:
        """The required check with ``key`` (else the first with it), or None."""
        found = [c for c in self.checks if c.key == key]
        return next((c for c in found if c.required), found[0] if found else None)


def status_of(ok: bool | None) -> str:
    """pass / fail / inconclusive (None) of a decided or undecided condition."""
    return INCONCLUSIVE if ok is None else (PASS if ok else FAIL)


def json_safe(value):
    """Replace inf/nan by None and numpy scalars by Python ones, recursively."""
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_safe(v) for v in value]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value
