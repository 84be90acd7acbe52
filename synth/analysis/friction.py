"""Coulomb motor friction as a relay: the describing-function limit cycle (paper §II-D).

With friction ``tau_f = -Fc sign(w_m)`` on the motor and the joint otherwise free, the
linear design model gives (docs/theory.md §2; multiply by the filter factor ``s + wf``)

    th_m / tau_f = (Jj s^2 + Ks) / J_d,     th_j / tau_f = Ks / J_d,

with ``J_d = Ks D_d + Jj s^2 N_d`` the joint quasi-polynomial. The relay's describing
function is ``4 Fc / (pi A)`` for a velocity amplitude ``A``, so a first-harmonic limit
cycle exists where ``G_v(jw) = jw th_m / tau_f`` is real and negative; its amplitude
grows linearly with ``Fc``: joint amplitude ``(4 Fc / pi) |Ks / J_d(jw)|``. This is the
classical approximation (Gelb & Vander Velde, *Multiple-Input Describing Functions*,
1968), a prediction to compare with :mod:`synth.outputs.simulate`, not a proof.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..core.model import DesignModel, Gains, Plant, characteristic_quasipolynomials
from .delay import tail_frequency


@dataclass(frozen=True)
class LimitCycle:
    """A predicted friction limit cycle: frequency and amplitudes per Nm of friction."""

    frequency_rad_s: float
    joint_amplitude_rad_per_nm: float
    motor_velocity_amplitude_rad_s_per_nm: float

    @property
    def frequency_hz(self) -> float:
        return self.frequency_rad_s / (2 * math.pi)


def motor_velocity_response(plant: Plant, gains: Gains, design: DesignModel, omega):
    """``G_v(jw) = jw th_m / tau_f`` and ``th_j / tau_f`` [rad/Nm] with the exact delay."""
    joint = characteristic_quasipolynomials(plant, gains, design)["joint"]
    s = 1j * np.asarray(omega, dtype=float)
    wf = design.filter_cutoff_rad_s
    factor = 1.0 if wf is None else s + wf
    characteristic = joint(s)
    return (s * (plant.Jj * s**2 + plant.Ks) * factor / characteristic,
            plant.Ks * factor / characteristic)


def coulomb_limit_cycles(plant: Plant, gains: Gains, design: DesignModel,
                         points: int = 20000) -> list[LimitCycle]:
    """Frequencies where ``G_v`` crosses the negative real axis, searched on a log grid up
    to the joint characteristic's tail (beyond it the motor inertia dominates, the phase
    of ``G_v`` stays near -90 deg) and refined by Brent's method."""
    from scipy.optimize import brentq

    joint = characteristic_quasipolynomials(plant, gains, design)["joint"]
    top = 10 * max(tail_frequency(joint.P, joint.C, 0.5), 10.0)
    omega = np.geomspace(1e-2, top, max(points, int(40 * top * design.delay_s)))
    velocity, _ = motor_velocity_response(plant, gains, design, omega)
    scale = float(np.max(np.abs(velocity)))
    cycles = []
    for i in np.flatnonzero(np.sign(velocity.imag[:-1]) * np.sign(velocity.imag[1:]) < 0):
        w = brentq(lambda x: motor_velocity_response(plant, gains, design, x)[0].imag,
                   omega[i], omega[i + 1], xtol=1e-12)
        v, joint_value = motor_velocity_response(plant, gains, design, w)
        if v.real < -1e-9 * scale:
            relay = 4 / math.pi
            cycles.append(LimitCycle(float(w), float(relay * abs(joint_value)),
                                     float(relay * abs(v))))
    return cycles
