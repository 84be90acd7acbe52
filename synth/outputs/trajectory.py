"""Desired joint trajectories and the feed-forward of eq. (7) (paper Sec. II-C).

Eq. (7) inverts the nominal closed loop: with the FSF of eq. (2) plus

    tau_ff = a(s) th_j^d - b(s) tau_j^d,   a = (Ks D + Jj s^2 N) / Ks,   b = N / Ks

(:func:`synth.analysis.theory.feedforward_polynomials`), the nominal model (eq. 1) follows
any four times differentiable ``th_j^d(t)`` exactly while the joint carries the external
torque ``tau_j^d(t)`` (twice differentiable). Here ``tau_j^d`` is ``tau_j`` of eq. (1),
the torque the load or environment applies at the joint (``Jj th_j'' = tau_j - tau_s``);
eq. (7) prints ``+b(s) tau_j^d``, which holds for the opposite sign (the torque the joint
exerts on its environment). The sign here is the one the simulation confirms (exact
tracking with a load, tests/test_tracking.py).

Trajectories (exact derivatives of every order the feed-forward needs):

* ``move``: ``th_0 + A p(u)``, ``u = (t - start) / duration`` clipped to [0, 1], with the
  degree-9 polynomial ``p = 126 u^5 - 420 u^6 + 540 u^7 - 315 u^8 + 70 u^9`` whose first
  four derivatives vanish at both ends (C^4: a smooth point-to-point move at rest at both ends).
* ``sine``: ``A sin(w (t - start))`` from ``t = start`` (C^inf; the joint starts on it).

Both are the output of a linear generator ``g' = S g`` (:meth:`Trajectory.generator`), so
the simulation integrates the feed-forward exactly (no hold error) when the controller
runs in continuous time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..core.errors import InputError

KINDS = ("move", "sine")
MOVE = np.array([70.0, -315.0, 540.0, -420.0, 126.0, 0.0, 0.0, 0.0, 0.0, 0.0])  # p(u)
DERIVATIVES = 5  # th, th', th'', th''', th'''': what eq. (7) uses
MOVE_DERIVATIVES = [np.polyder(MOVE, k) if k else MOVE for k in range(len(MOVE))]


def _horner(coefficients, u: float) -> float:
    value = 0.0
    for c in coefficients:
        value = value * u + float(c)
    return value


@dataclass(frozen=True)
class Trajectory:
    """A desired joint angle [rad] (module docstring); ``rate`` is the move's duration [s]
    for ``move`` and the angular frequency [rad/s] for ``sine``."""

    kind: str
    amplitude_rad: float
    rate: float
    start_s: float = 0.0

    def __post_init__(self):
        if self.kind not in KINDS:
            raise InputError(f"unknown trajectory {self.kind!r}: use move or sine")
        for name in ("amplitude_rad", "rate", "start_s"):
            if not math.isfinite(getattr(self, name)):
                raise InputError(f"trajectory {name} {getattr(self, name)!r} must be finite")
        if self.rate <= 0:
            what = "duration" if self.kind == "move" else "frequency"
            raise InputError(f"trajectory {what} {self.rate!r} must be positive")
        if self.start_s < 0:
            raise InputError(f"trajectory start {self.start_s!r} s must be non-negative")

    @property
    def end_s(self) -> float:
        """When the move is at rest again (``inf`` for a sine)."""
        return self.start_s + self.rate if self.kind == "move" else math.inf

    def derivatives(self, t: float) -> np.ndarray:
        """``[th, th', th'', th''', th'''']`` of the desired angle at ``t`` [rad, rad/s^k]."""
        out = np.zeros(DERIVATIVES)
        tau = t - self.start_s
        if self.kind == "sine":
            if tau < 0:
                return out
            w = self.rate
            phase = w * tau
            cycle = (math.sin(phase), math.cos(phase), -math.sin(phase), -math.cos(phase))
            for k in range(DERIVATIVES):
                out[k] = self.amplitude_rad * w**k * cycle[k % 4]
            return out
        u = min(max(tau / self.rate, 0.0), 1.0)
        out[0] = self.amplitude_rad * _horner(MOVE, u)
        if 0.0 < u < 1.0:
            for k in range(1, DERIVATIVES):
                out[k] = self.amplitude_rad * _horner(MOVE_DERIVATIVES[k], u) / self.rate**k
        return out

    def generator(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(g, S, G)``: the generator state at ``t``, ``g' = S g`` (valid until the next
        switch: the move's start or end) and ``derivatives = G g``."""
        tau = t - self.start_s
        if self.kind == "sine":
            w = self.rate
            if tau < 0:
                return np.zeros(2), np.zeros((2, 2)), np.zeros((DERIVATIVES, 2))
            g = self.derivatives(t)[:2]
            S = np.array([[0.0, 1.0], [-w * w, 0.0]])
            G = np.array([[1.0, 0.0], [0.0, 1.0], [-w * w, 0.0], [0.0, -w * w],
                          [w**4, 0.0]])
            return g, S, G
        size = len(MOVE)
        S = np.diag(np.ones(size - 1), 1)
        G = np.eye(DERIVATIVES, size)
        if not 0.0 <= tau < self.rate:  # at rest
            g = np.zeros(size)
            g[0] = self.derivatives(t)[0]
            return g, np.zeros((size, size)), G
        u = tau / self.rate
        g = np.array([self.amplitude_rad * _horner(MOVE_DERIVATIVES[k], u) / self.rate**k
                      for k in range(size)])
        return g, S, G

    def switches(self) -> tuple[float, ...]:
        """Times where the generator's dynamics change."""
        return (self.start_s, self.end_s) if self.kind == "move" else (self.start_s,)


def parse_trajectory(text: str) -> Trajectory:
    """``move,amplitude=0.5rad,duration=1s[,start=0.2s]`` or
    ``sine,amplitude=0.05rad,frequency=2Hz[,start=0s]``."""
    from ..core.units import parse_angle, parse_frequency, parse_time

    kind, *items = [item.strip() for item in str(text).split(",")]
    kind = kind.lower()
    if kind not in KINDS:
        raise InputError(f"--trajectory {text!r}: start with move or sine, e.g. "
                         "move,amplitude=0.5rad,duration=1s or sine,amplitude=0.05rad,"
                         "frequency=2Hz")
    values = {}
    allowed = {"move": ("amplitude", "duration", "start"),
               "sine": ("amplitude", "frequency", "start")}[kind]
    for item in items:
        name, sep, value = item.partition("=")
        name = name.strip().lower()
        if not sep or name not in allowed:
            raise InputError(f"--trajectory item {item!r}: expected one of "
                             f"{', '.join(n + '=…' for n in allowed)}")
        if name == "amplitude":
            values[name] = parse_angle(value, "--trajectory amplitude")
        elif name == "frequency":
            values[name] = parse_frequency(value, "--trajectory frequency")
        else:
            values[name] = parse_time(value, f"--trajectory {name}")
    if "amplitude" not in values:
        raise InputError(f"--trajectory {text!r}: give its amplitude, e.g. amplitude=0.5rad")
    rate_name = allowed[1]
    if rate_name not in values:
        raise InputError(f"--trajectory {text!r}: give its {rate_name}")
    return Trajectory(kind, values["amplitude"], values[rate_name], values.get("start", 0.0))


def feedforward_coefficients(plant, gains) -> tuple[np.ndarray, np.ndarray]:
    """``(a, b)`` of eq. (7), lowest power first: ``tau_ff = sum a_k th^(k) - sum b_k
    tau_j^(k)`` (module docstring for the sign)."""
    from ..analysis.theory import feedforward_polynomials

    a, b = feedforward_polynomials(plant, gains)
    return np.asarray(a, float)[::-1], np.asarray(b, float)[::-1]


def feedforward_torque(plant, gains, angle_derivatives, torque_derivatives=(0.0,)) -> float:
    """Eq. (7)'s feed-forward motor torque [Nm] from the desired angle's derivatives
    ``[th, th', th'', th''', th'''']`` and the external torque's ``[tau, tau', tau'']``."""
    a, b = feedforward_coefficients(plant, gains)
    angle = np.zeros(len(a))
    angle[:len(angle_derivatives)] = angle_derivatives
    torque = np.zeros(len(b))
    torque[:len(torque_derivatives)] = torque_derivatives
    return float(a @ angle - b @ torque)


def initial_state(plant, derivatives: np.ndarray, torque: float) -> np.ndarray:
    """``[th_m, w_m, th_j, w_j]`` on the trajectory (eq. 1 inverted, constant ``tau_j``):
    ``tau_s = tau_j - Jj th''``, ``th_m = th - tau_s / Ks``."""
    th, w, acc, jerk = derivatives[:4]
    spring = torque - plant.Jj * acc
    return np.array([th - spring / plant.Ks, w + plant.Jj * jerk / plant.Ks, th, w])
