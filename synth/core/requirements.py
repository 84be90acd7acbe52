"""What a design must meet: the ψ allowance, the phase margin, the certificate and the
joint-loop margin (paper Sec. III-IV; docs/theory.md §4, §8). Read by the verifier, the
optimiser and the problem-file parser alike, so it lives in the core.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .errors import InputError

CERTIFICATES = ("design", "theorem3", "passive")
MAX_JOINT_MARGIN = 0.9  # below the proven 0.99 bound outside the joint loop's grid


@dataclass(frozen=True)
class Requirements:
    """What a design must meet (docs/theory.md §3, §5, §6).

    Parameters
    ----------
    psi_rad : float, default 0.3
        Phase allowance ψ of Prop. 4, in ``[0, pi/2]`` [rad]; ``eta(0.3) = 0.346``.
    phase_margin_deg : float, default 30
        Phase margin of L1 and L2 [deg], enforced as the disk ``|1 + L| >= 2 sin(PM/2)``.
    certificate : {"design", "theorem3", "passive"}, default "design"
        Which ψ certificate is required: the design-model joint port (exact delay),
        the corrected Theorem 3 (nominal) or Theorem 1 (passivity).
    joint_margin : float, default 0
        Required ``min |1 + L3|`` of the joint loop ``L3 = Jj s^2 A_d``, in ``[0, 0.9]``
        (0: not required); it keeps the joint mode damped (ζ ≈ 0.65 R).

    Raises
    ------
    InputError
        A value outside its range, or an unknown certificate.
    """

    psi_rad: float = 0.3
    phase_margin_deg: float = 30.0
    certificate: str = "design"
    joint_margin: float = 0.0

    def __post_init__(self):
        if not (0.0 <= self.psi_rad <= math.pi / 2):
            raise InputError(f"psi = {self.psi_rad!r} rad must lie in [0, pi/2]")
        if not (0.0 < self.phase_margin_deg < 180.0):
            raise InputError(f"phase margin {self.phase_margin_deg!r} deg must lie in (0, 180)")
        if self.certificate not in CERTIFICATES:
            raise InputError(f"certificate {self.certificate!r} is not one of "
                             f"{', '.join(CERTIFICATES)}")
        if not (0.0 <= self.joint_margin <= MAX_JOINT_MARGIN):
            raise InputError(f"joint margin {self.joint_margin!r} must lie in "
                             f"[0, {MAX_JOINT_MARGIN}] (a disk radius around -1; 0: none)")
