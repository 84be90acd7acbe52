"""python-control in and out: a design's loops and port admittances as LTI objects, and an
SEA plant read from a python-control model (paper eqs. 1-6, 17; docs/theory.md §1-3).

python-control's ``TransferFunction`` and ``StateSpace`` hold no delay, so every continuous
object here is a :class:`DelayedLTI`: the rational ``system`` and the delay ``delay_s`` it
is closed with, stated, never approximated (:meth:`DelayedLTI.frd` gives the exact-delay
response as a ``control.FRD``; :meth:`DelayedLTI.pade` is a labelled approximation for
tools that need a rational model). Two kinds:

* ``output`` delay (the test loops L1, L2 of eq. 17): the response is
  ``exp(-s T) system(s)``, ``system = C / P``.
* ``internal`` delay (the port admittances and the joint loop L3, where the delay sits
  inside a feedback loop): ``system`` has inputs ``(w, v)`` and outputs ``(y, u)``, and the
  response ``w -> y`` is ``system`` closed with ``v = exp(-s T) u`` (the representation of
  MATLAB's ``ss`` with ``InternalDelay``). For a ratio ``(Pa + e^{-sT} Ca) / (Pb + e^{-sT}
  Cb)`` of the quasi-polynomials of docs/theory.md §2, ``system = [[Pa/Pb, (Ca Pb - Pa
  Cb)/Pb^2], [1, -Cb/Pb]]``: ``u`` is the signal entering the motor-torque delay,
  ``-Cb/Pb`` the loop it closes (``-L1`` at the actuator port), ``y = (Pa u + Ca v)/Pb``.

Digital loops (:func:`digital_loops`) are discrete-time ``TransferFunction`` objects with
``dt`` = the sample period: their computation and transport delays are in ``z`` exactly
(whole samples as powers of ``z``, a fraction by the modified z-transform), so they carry
no separate delay.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..core.errors import InputError
from ..core.model import (
    DesignModel,
    Gains,
    Plant,
    QuasiPolynomial,
    characteristic_quasipolynomials,
)

NAMES = ("L1", "L2", "L3", "actuator", "joint")


@dataclass(frozen=True)
class DelayedLTI:
    """A python-control ``system`` and the delay ``delay_s`` [s] it is closed with.

    kind : ``output`` (response ``exp(-j w T) system(j w)``) or ``internal`` (``system`` is
        2-input 2-output, closed by ``v = exp(-s T) u``; see the module docstring).
    rational : the ``TransferFunction`` with ``T = 0`` (computed from ``P + C``).
    """

    name: str
    system: object
    delay_s: float
    kind: str
    rational: object
    unit: str = "-"

    def response(self, omega) -> np.ndarray:
        """The exact-delay frequency response at ``omega`` [rad/s]."""
        w = np.asarray(omega, dtype=float)
        delay = np.exp(-1j * w * self.delay_s)
        if self.kind == "output":
            return delay * _siso_response(self.system, w)
        h = self.system(1j * w)  # (outputs, inputs, frequencies)
        return h[0, 0] + h[0, 1] * delay * h[1, 0] / (1 - delay * h[1, 1])

    def frd(self, omega):
        """``control.FRD`` of the exact-delay response on the grid ``omega`` [rad/s]."""
        import control

        w = np.asarray(omega, dtype=float)
        return control.FRD(self.response(w), w, name=self.name)

    def delay_free(self):
        """The object with ``T = 0`` (a ``TransferFunction``): exact only without delay."""
        return self.rational

    def pade(self, order: int = 6):
        """A rational approximation with ``control.pade(T, order)`` in place of the delay.

        An approximation for tools that need one (never used in a verdict)."""
        import control

        if self.delay_s == 0:
            return self.delay_free()
        num, den = control.pade(self.delay_s, order)
        delay = control.tf(num, den)
        if self.kind == "output":
            return control.tf(self.system) * delay
        return _closed(control.tf(self.system), delay)


def _siso_response(system, w: np.ndarray) -> np.ndarray:
    return np.asarray(system(1j * w)).reshape(-1)


def _closed(sys, delay):
    """``w -> y`` of the 2x2 ``sys`` closed with ``v = delay u`` (python-control algebra)."""
    import control

    h11, h12, h21, h22 = sys[0, 0], sys[0, 1], sys[1, 0], sys[1, 1]
    return control.minreal(h11 + h12 * delay * h21 * control.feedback(
        control.tf([1], [1]), -h22 * delay), verbose=False)


def _tf(num: np.ndarray, den: np.ndarray):
    import control

    return control.tf(np.atleast_1d(np.asarray(num, float)), np.asarray(den, float))


def _ratio(name: str, top: QuasiPolynomial, bottom: QuasiPolynomial, scale: float,
           unit: str) -> DelayedLTI:
    """``(Pa + e^{-sT} Ca) / (scale (Pb + e^{-sT} Cb))`` as an internal-delay object."""
    import control

    Pb = scale * bottom.P
    Cb = scale * bottom.C
    cross = np.polysub(np.polymul(top.C, Pb), np.polymul(top.P, Cb))
    rows = [[_tf(top.P, Pb), _tf(cross, np.polymul(Pb, Pb))],
            [_tf([1.0], [1.0]), _tf(-Cb, Pb)]]
    nums = [[np.atleast_1d(e.num[0][0]) for e in row] for row in rows]
    dens = [[np.atleast_1d(e.den[0][0]) for e in row] for row in rows]
    system = control.tf(nums, dens, inputs=["w", "v"], outputs=["y", "u"], name=name)
    rational = control.tf(top.nominal(), scale * bottom.nominal(), name=name)
    return DelayedLTI(name, system, top.delay_s, "internal", rational, unit)


def lti_objects(plant: Plant, gains: Gains, design: DesignModel | None = None
                ) -> dict[str, DelayedLTI]:
    """The continuous design model's LTI objects, exact delay stated (module docstring).

    ``L1``, ``L2`` : test loops of eq. (17), corrected (docs/theory.md §3), output delay.
    ``L3`` : the joint loop ``Jj s^2 N_d / (Ks D_d)`` (internal delay; improper, so a
        ``TransferFunction`` only).
    ``actuator`` : integral admittance ``A_d = N_d / (Ks D_d)`` [rad/Nm] (eq. 3 with eqs. 4-6).
    ``joint`` : joint-port integral admittance ``Y_d = N_d / (Ks D_d + Jj s^2 N_d)`` [rad/Nm].
    """
    import control

    design = design or DesignModel()
    quasi = characteristic_quasipolynomials(plant, gains, design)
    den, num, joint = quasi["denominator"], quasi["numerator"], quasi["joint"]
    T = design.delay_s
    objects = {
        name: DelayedLTI(name, control.tf(loop.C, loop.P, name=name), T, "output",
                         control.tf(loop.C, loop.P, name=name))
        for name, loop in (("L1", den), ("L2", num))
    }
    inertia = plant.Jj * np.array([1.0, 0.0, 0.0])
    L3_top = QuasiPolynomial(np.polymul(inertia, num.P), np.polymul(inertia, num.C), T)
    objects["L3"] = _ratio("L3", L3_top, den, plant.Ks, "-")
    objects["actuator"] = _ratio("actuator", num, den, plant.Ks, "rad/Nm")
    objects["joint"] = _ratio("joint", num, joint, 1.0, "rad/Nm")
    return objects


def result_lti(data: dict, label: str = "<result>") -> dict[str, DelayedLTI]:
    """:func:`lti_objects` of a result (``synth optimize --out``, ``synth verify --json``)."""
    from ..core.problem import problem_from_result

    problem = problem_from_result(data, label)
    return lti_objects(problem.plant, problem.gains, problem.design)


def digital_loops(plant: Plant, gains: Gains, sampled) -> dict[str, object]:
    """The digital loops ``L1``, ``L2``, ``L3`` of :mod:`synth.analysis.digital` as
    discrete-time ``control.TransferFunction`` objects, ``dt`` = the sample period [s].

    ``sampled`` is a :class:`~synth.analysis.digital.SampledDesign`; the delays are in ``z``.
    """
    import control

    from ..analysis.digital import digital_joint_loop, discrete_loops, joint_loop_scale

    loops = discrete_loops(plant, gains, sampled)
    chosen = {"L1": loops["denominator"], "L2": loops["numerator"],
              "L3": digital_joint_loop(loops, joint_loop_scale(plant, sampled))}
    return {name: control.tf(_float_poly(loop.num), _float_poly(loop.den),
                             sampled.sample_period_s, name=name)
            for name, loop in chosen.items()}


def _float_poly(poly) -> np.ndarray:
    """A flint rational polynomial (lowest power first) as floats, highest first."""
    from ..core.exact import to_float

    coefficients = [to_float(c) for c in reversed(poly.coeffs())]
    return np.array(coefficients or [0.0])


# ------------------------------------------------------------------ a plant from python-control

STRUCTURE_TOLERANCE = 1e-8  # relative mismatch of a coefficient the SEA structure fixes


def plant_from_lti(system, joint_inertia_kg_m2: float | None = None) -> Plant:
    """The SEA plant (paper eq. 1, Table I) from a continuous python-control model.

    Accepted forms (input: the motor torque ``tau_m`` [Nm], outputs in rad):

    * the joint free, 1 input, 2 outputs ``(th_m, th_j)``:
      ``th_m / tau_m = (Jj s^2 + Ks) / chi``, ``th_j / tau_m = Ks / chi`` with
      ``chi = s (Jm Jj s^3 + Bm Jj s^2 + Ks (Jm + Jj) s + Bm Ks)`` — all four parameters;
    * the joint clamped (the usual identification experiment), SISO
      ``th_m / tau_m = 1 / (Jm s^2 + Bm s + Ks)``, with ``joint_inertia_kg_m2`` given.

    A model of another structure (discrete, other orders, a zero where none belongs,
    coefficients that do not match) raises :class:`InputError` naming what differs.
    """
    import control

    if not isinstance(system, control.LTI):
        raise InputError(f"plant: expected a python-control model, not {type(system).__name__}")
    if system.dt not in (0, None):
        raise InputError(f"plant: a continuous-time model is needed (this one has dt = "
                         f"{system.dt}); convert with control.d2c or give Jm, Bm, Ks, Jj")
    if system.ninputs != 1:
        raise InputError(f"plant: one input (the motor torque) expected, not {system.ninputs}")
    tf = control.tf(system)
    if system.noutputs == 1:
        if joint_inertia_kg_m2 is None:
            raise InputError("plant: a clamped-joint model th_m/tau_m = 1/(Jm s^2 + Bm s + Ks) "
                             "needs joint_inertia_kg_m2 (Jj)")
        num, den = _monic(tf, 0, "th_m/tau_m")
        _expect(len(num) == 1 and len(den) == 3, "th_m/tau_m must be 1/(Jm s^2 + Bm s + Ks) "
                f"(degree 0 over 2), got degree {len(num) - 1} over {len(den) - 1}")
        Jm = 1.0 / num[0]
        return _plant(Jm, den[1] * Jm, den[2] * Jm, float(joint_inertia_kg_m2))
    if system.noutputs != 2:
        raise InputError(f"plant: outputs (th_m, th_j) expected, not {system.noutputs}")
    num_m, den_m = _monic(tf, 0, "th_m/tau_m")
    num_j, den_j = _monic(tf, 1, "th_j/tau_m")
    _expect(len(den_m) == 5 and len(num_m) == 3, "th_m/tau_m must be (Jj s^2 + Ks) over "
            f"a quartic with a root at 0; got degree {len(num_m) - 1} over {len(den_m) - 1}")
    _expect(len(den_j) == 5 and len(num_j) == 1, "th_j/tau_m must be Ks over the same "
            f"quartic; got degree {len(num_j) - 1} over {len(den_j) - 1}")
    _close(den_m, den_j, "the two outputs' denominators")
    _close([den_m[4]], [0.0], "the free joint's root at s = 0", scale=abs(den_m[3]))
    _close([num_m[1]], [0.0], "th_m/tau_m's s^1 coefficient (no damping at the joint)",
           scale=abs(num_m[0]) + abs(num_m[2]))
    Jm = 1.0 / num_m[0]
    ks_over_jj = num_m[2] * Jm  # Ks / (Jm Jj) times Jm
    Bm = den_m[1] * Jm
    Ks = Jm * (den_m[2] - ks_over_jj)
    Jj = Ks / ks_over_jj if ks_over_jj else math.nan
    _close([num_j[0]], [num_m[2]], "th_j/tau_m's gain Ks/(Jm Jj)")
    _close([den_m[3]], [Bm * Ks / (Jm * Jj)], "the s^1 coefficient Bm Ks / (Jm Jj)")
    return _plant(Jm, Bm, Ks, Jj)


def _monic(tf, output: int, what: str) -> tuple[np.ndarray, np.ndarray]:
    """``(num, den)`` of one output, common factors cancelled, denominator monic."""
    import control

    siso = control.minreal(tf[output, 0], verbose=False)
    num = np.atleast_1d(np.asarray(siso.num[0][0], float))
    den = np.atleast_1d(np.asarray(siso.den[0][0], float))
    if not (np.all(np.isfinite(num)) and np.all(np.isfinite(den)) and np.any(num)
            and np.any(den)):
        raise InputError(f"plant: {what} is zero or not finite")
    den = np.trim_zeros(den, "f")
    nonzero = np.abs(np.roots(den))
    scale = float(nonzero[nonzero > 0].max()) if np.any(nonzero > 0) else 1.0
    num, den = _significant(num, scale), _significant(den, scale)
    return num / den[0], den / den[0]


def _significant(coefficients: np.ndarray, scale: float) -> np.ndarray:
    """Leading coefficients dropped whose term at ``|s| = scale`` is below 1e-10 of the
    largest (the round-off a state-space to transfer-function conversion leaves)."""
    with np.errstate(divide="ignore"):  # log10 of the terms (a zero: -inf), no overflow
        terms = (np.log10(np.abs(coefficients))
                 + np.arange(len(coefficients) - 1, -1, -1.0) * math.log10(scale))
    keep = np.flatnonzero(terms > terms.max() - 10)
    return coefficients[keep[0]:]


def _expect(condition: bool, message: str) -> None:
    if not condition:
        raise InputError(f"plant: not the SEA structure: {message}")


def _close(values, expected, what: str, scale: float | None = None) -> None:
    values, expected = np.asarray(values, float), np.asarray(expected, float)
    size = scale if scale is not None else float(np.max(np.abs(expected), initial=0.0))
    if np.any(np.abs(values - expected) > STRUCTURE_TOLERANCE * max(size, 1e-300)):
        raise InputError(f"plant: not the SEA structure: {what} differ(s) ({values.tolist()} "
                         f"against {expected.tolist()})")


def _plant(Jm, Bm, Ks, Jj) -> Plant:
    if not all(math.isfinite(v) for v in (Jm, Bm, Ks, Jj)):
        raise InputError("plant: the model's coefficients give non-finite parameters")
    if abs(Bm) <= STRUCTURE_TOLERANCE * (abs(Ks) * Jm) ** 0.5:
        Bm = 0.0  # rounding of a lossless motor
    return Plant(float(Jm), float(Bm), float(Ks), float(Jj))  # validates the signs


def plant_lti(plant: Plant):
    """The free-joint SEA plant ``tau_m -> (th_m, th_j)`` as a ``control.StateSpace``
    (states ``th_m, w_m, th_j, w_j``): the form :func:`plant_from_lti` reads back."""
    import control

    from ..analysis.digital import plant_model

    A, B, C_m, C_s, _ = plant_model(plant, "joint")
    C_j = C_m + C_s  # th_j = th_m + th_s
    return control.ss(A, B.reshape(-1, 1), np.vstack([C_m, C_j]), np.zeros((2, 1)),
                      inputs=["tau_m"], outputs=["th_m", "th_j"], name="sea_plant")
