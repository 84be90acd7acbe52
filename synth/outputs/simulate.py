"""The design model in time (paper eqs. 1, 2, 4-6): a weight, a wall, a torque step.

Method (fixed step ``h``, stated in every summary): between steps the plant — motor
``Jm w_m' = Ks th_s - (Bm + Bv) w_m + tau_m(t - T) + tau_f``, joint
``(Jj + me) w_j' = tau_load - Ks th_s - ke th_j - be w_j`` (plus the wall while in
contact), ``th_s = th_j - th_m`` (eq. 1), and the analog derivative filter
``F = wf / (s + wf)`` (eq. 5) — is discretised exactly with the matrix exponential
(``scipy.linalg.expm``), the motor torque, friction and load held over the step
(zero-order hold). The controller (eq. 6) samples every step, or at ``sample_rate_hz``
when one is given (the exact state sampled, zero-order hold), and its command reaches
the motor after the delay ``T`` through a buffer; a delay that is not a whole number
of steps splits the step in two held pieces, which is exact for held commands. With
``Hardware.digital`` (a :class:`~synth.analysis.digital.SampledDesign`) the controller is
the firmware the digital verifier checks, step for step: the sampled ``th_m``, ``th_s``
(quantised when an encoder is given) go through
:class:`~synth.analysis.digital.DigitalController` (the velocity estimator's difference
equation and eq. 2), and the command is held and applied ``d Ts + T`` later. The
``motion`` scenario prescribes the joint angle ``th_j = a sin(w t)`` (the joint states
follow the oscillator ``th_j'' = -w^2 th_j`` exactly) and records the torque that
motion takes at the port, ``Jj th_j'' + Ks th_s``. With
``T = 0``, no sample rate, no torque limit and no encoder the controller is closed in
continuous time, so the linear response is exact at the samples. Energies (port,
dampers, motor work) are integrated exactly over each step by Van Loan's block
exponential. Coulomb friction (level ``Fc``) is evaluated at each step's start and held: the motor
sticks when a friction torque within ``+-Fc`` can stop it over the step (the torque that
does so, ``-(tau_net + Jm w_m / h)``), else slips against ``-Fc sign(w_m)`` (a discrete
Karnopp model).
"""

from __future__ import annotations

import itertools
import math
import sys
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from ..analysis.digital import DigitalController
from ..core import budget
from ..core.environment import Environment
from ..core.errors import InputError, SynthError
from ..core.model import DesignModel, Gains, Plant
from ..core.sampling import SampledDesign, velocity_estimator
from .trajectory import Trajectory

SCENARIOS = ("weight", "step", "contact", "motion", "track")
MAX_STEPS = 1_000_000  # 1e6 rows x 12 signals x 8 bytes ~ 96 MB (and its CSV): the bound
MAX_STEP_PHASE_RAD = 0.2  # h |lambda| of the fastest mode the step must resolve (31 steps/cycle)
DIVERGED_STATE = 1e100  # a state this large has left any physical range: the run diverged
SUSTAINED_AMPLITUDE_RAD = 1e-9  # below: numerical noise of a settled response
SUSTAINED_DECAY_PER_S = 0.05  # slower decay than this over the window: sustained
SIGNALS = ("time_s", "joint_angle_rad", "motor_angle_rad", "joint_velocity_rad_s",
           "motor_velocity_rad_s", "spring_torque_nm", "motor_torque_nm", "friction_torque_nm",
           "load_torque_nm", "port_torque_nm", "port_power_w", "port_energy_j")


@dataclass(frozen=True)
class Wall:
    """A unilateral wall at ``position_rad``: pushes back (``th_j > position``) only."""

    stiffness_nm_per_rad: float
    damping_nm_s_per_rad: float = 0.0
    position_rad: float = 0.0

    def __post_init__(self):
        for name in ("stiffness_nm_per_rad", "damping_nm_s_per_rad"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise InputError(f"wall {name.split('_')[0]} = {value!r} must be non-negative "
                                 "and finite")
        if not math.isfinite(self.position_rad):
            raise InputError(f"wall position {self.position_rad!r} rad must be finite")


@dataclass(frozen=True)
class Scenario:
    """What happens to the joint.

    kind : ``weight`` (load torque placed at ``on_s``, removed at ``off_s``, paper Fig. 4),
        ``step`` (load torque from ``on_s`` on), ``contact`` (the joint, moving at
        ``initial_velocity_rad_s``, meets a :class:`Wall`) or ``motion`` (the joint angle
        prescribed, ``motion_amplitude_rad sin(motion_frequency_rad_s t)``).
    load_torque_nm : the weight's (or step's) torque at the joint [Nm], ramped over ``ramp_s``.
    environment : a bilateral environment attached throughout (inertia adds to ``Jj``).
    """

    kind: str = "weight"
    duration_s: float = 2.0
    step_s: float = 1e-4
    load_torque_nm: float = 10.0
    on_s: float = 0.5
    off_s: float = 1.5
    ramp_s: float = 0.0
    wall: Wall | None = None
    initial_velocity_rad_s: float = 0.0
    environment: Environment = field(default_factory=Environment)
    motion_frequency_rad_s: float = 0.0
    motion_amplitude_rad: float = 1e-3
    trajectory: Trajectory | None = None  # ``track``: the desired joint angle (eq. 7)

    def __post_init__(self):
        if self.kind not in SCENARIOS:
            raise InputError(f"unknown scenario {self.kind!r}: use one of {', '.join(SCENARIOS)}")
        for name in ("duration_s", "step_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise InputError(f"{name.split('_')[0]} {value!r} s must be positive and finite")
        steps = self.duration_s / self.step_s
        if steps > MAX_STEPS:
            raise InputError(f"duration {self.duration_s:g} s at step {self.step_s:g} s is "
                             f"{steps:.3g} steps, above the {MAX_STEPS:,} the memory allows; "
                             "use a longer step or a shorter run")
        if steps < 10:
            raise InputError(f"duration {self.duration_s:g} s is under 10 steps of "
                             f"{self.step_s:g} s")
        for name in ("load_torque_nm", "on_s", "off_s", "ramp_s", "initial_velocity_rad_s"):
            if not math.isfinite(getattr(self, name)):
                raise InputError(f"{name} = {getattr(self, name)!r} must be finite")
        if self.ramp_s < 0 or self.on_s < 0:
            raise InputError("load on-time and ramp must be non-negative")
        if self.kind == "weight" and self.off_s < self.on_s + self.ramp_s:
            raise InputError(f"weight removed at {self.off_s:g} s before it is placed "
                             f"({self.on_s:g} s + ramp {self.ramp_s:g} s)")
        if self.kind == "contact" and self.wall is None:
            raise InputError("the contact scenario needs a wall (stiffness, damping, position)")
        if self.kind == "track":
            if self.trajectory is None:
                raise InputError("the track scenario needs a trajectory (e.g. --trajectory "
                                 "move,amplitude=0.5rad,duration=1s)")
            if self.wall is not None:
                raise InputError("the track scenario has no wall (use contact)")
        if self.kind == "motion":
            w, a = self.motion_frequency_rad_s, self.motion_amplitude_rad
            if not (math.isfinite(w) and w > 0 and math.isfinite(a) and a != 0):
                raise InputError(f"the motion scenario needs a positive frequency ({w!r} rad/s)"
                                 f" and a non-zero amplitude ({a!r} rad)")
            if self.wall is not None or self.environment != Environment():
                raise InputError("the motion scenario prescribes the joint angle: no wall or "
                                 "environment")

    def load(self, t: float) -> float:
        """Load torque at the joint [Nm] at time ``t`` [s] (0 for ``contact``, ``motion``;
        ``track``: the constant external torque ``tau_j^d`` from ``t = 0``)."""
        if self.kind in ("contact", "motion"):
            return 0.0
        if self.kind == "track":
            return self.load_torque_nm

        def rise(start):
            if t < start:
                return 0.0
            return 1.0 if self.ramp_s == 0 else min(1.0, (t - start) / self.ramp_s)

        level = rise(self.on_s)
        if self.kind == "weight":
            level -= rise(self.off_s)
        return self.load_torque_nm * level


@dataclass(frozen=True)
class Hardware:
    """Non-ideal hardware: motor friction, torque limit, encoders, a digital controller.

    coulomb_friction_nm : Coulomb level at the motor (output side) [Nm].
    viscous_friction_nm_s_per_rad : extra viscous friction, added to ``Bm`` [Nm s/rad].
    torque_limit_nm : motor torque saturation [Nm] (None: none).
    encoder_resolution_rad : quantum of the motor and joint angle sensors [rad] (None:
        exact); velocities are then backward differences of the quantised angles.
    sample_rate_hz : controller rate [Hz] (None: every step), sampling the exact state.
    digital : the digital controller (:class:`~synth.analysis.digital.SampledDesign`: rate,
        velocity estimator, computation and transport delay) the digital verifier checks;
        its delay replaces the design model's, ``sample_rate_hz`` must be None or its rate.
    """

    coulomb_friction_nm: float = 0.0
    viscous_friction_nm_s_per_rad: float = 0.0
    torque_limit_nm: float | None = None
    encoder_resolution_rad: float | None = None
    sample_rate_hz: float | None = None
    digital: SampledDesign | None = None

    def __post_init__(self):
        for name in ("coulomb_friction_nm", "viscous_friction_nm_s_per_rad"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise InputError(f"{name} = {value!r} must be non-negative and finite")
        for name in ("torque_limit_nm", "encoder_resolution_rad", "sample_rate_hz"):
            value = getattr(self, name)
            if value is not None and not (math.isfinite(value) and value > 0):
                raise InputError(f"{name} = {value!r} must be positive and finite")
        if (self.digital is not None and self.sample_rate_hz is not None
                and self.sample_rate_hz != self.digital.sample_rate_hz):
            raise InputError(f"sample rate {self.sample_rate_hz:g} Hz differs from the digital "
                             f"controller's {self.digital.sample_rate_hz:g} Hz")

    @property
    def controller_rate_hz(self) -> float | None:
        """The rate the controller runs at [Hz] (None: every step)."""
        return self.digital.sample_rate_hz if self.digital else self.sample_rate_hz

    @property
    def is_ideal(self) -> bool:
        return (self.coulomb_friction_nm == 0 and self.torque_limit_nm is None
                and self.encoder_resolution_rad is None)


class SimulationDiverged(SynthError):
    """The state grew without bound (or past :data:`DIVERGED_STATE`): an unstable run."""


@dataclass
class Simulation:
    """Signals (one row per step, columns :data:`SIGNALS`) and the exact energy integrals."""

    signals: dict[str, np.ndarray]
    energies_j: dict[str, float]  # port, environment damper, wall, motor damping, motor work
    scenario: Scenario
    hardware: Hardware
    method: str
    controller_continuous: bool
    fastest_mode_rad_s: float = 0.0  # the fastest mode the step resolves (see resolve_step)

    def rows(self):
        columns = list(self.signals.values())  # SIGNALS, then a scenario's own (track)
        return zip(*columns, strict=True)


# ------------------------------------------------------------------------ the model


def _matrices(plant, gains, design, scenario, hardware, in_contact: bool):
    """Continuous ``x' = A x + B z`` with ``x = [th_m, w_m, th_j, w_j (, v_m, v_s)]`` and
    held inputs ``z = [tau_m, tau_f, tau_load, 1]``; also the controller row ``K``
    (``tau_m = K x`` with analog filter states, or on measured signals)."""
    env = scenario.environment
    analog_filter = (design.filter_cutoff_rad_s is not None
                     and hardware.encoder_resolution_rad is None and hardware.digital is None)
    n = 6 if analog_filter else 4
    A = np.zeros((n, n))
    B = np.zeros((n, 4))
    Jm, Bm, Ks = plant.Jm, plant.Bm + hardware.viscous_friction_nm_s_per_rad, plant.Ks
    inertia = plant.Jj + env.mass_kg_m2
    ke, be = env.stiffness_nm_per_rad, env.damping_nm_s_per_rad
    if in_contact:
        ke, be = ke + scenario.wall.stiffness_nm_per_rad, be + scenario.wall.damping_nm_s_per_rad
    A[0, 1] = 1.0
    A[1, :4] = [-Ks / Jm, -Bm / Jm, Ks / Jm, 0.0]
    B[1, :2] = 1.0 / Jm
    A[2, 3] = 1.0
    if scenario.kind == "motion":  # th_j'' = -w^2 th_j: the prescribed sinusoid
        A[3, 2] = -scenario.motion_frequency_rad_s ** 2
    else:
        A[3, :4] = [Ks / inertia, 0.0, -(Ks + ke) / inertia, -be / inertia]
        B[3, 2] = 1.0 / inertia
    if in_contact:
        B[3, 3] = scenario.wall.stiffness_nm_per_rad * scenario.wall.position_rad / inertia
    K = np.zeros(n)  # tau_m = -(K1 th_m + B1 v_m) + K2 th_s + B2 v_s, th_s = th_j - th_m
    K[0], K[2] = -gains.K1 - gains.K2, gains.K2
    if analog_filter:
        wf = design.filter_cutoff_rad_s
        A[4, 1], A[4, 4] = wf, -wf
        A[5, 1], A[5, 3], A[5, 5] = -wf, wf, -wf
        K[4], K[5] = -gains.B1, gains.B2
    else:
        K[1], K[3] = -gains.B1 - gains.B2, gains.B2
    return A, B, K


def fastest_mode(plant, gains, design, scenario, hardware, continuous: bool,
                 sampled_every_step: bool) -> tuple[float, str]:
    """(|lambda| [rad/s], what) of the fastest mode the fixed step has to resolve.

    The plant's linear pieces are integrated exactly (expm), so what the step must
    resolve is what happens only at the steps: a wall's contact switches (the in-contact
    modes of the plant with its environment and wall), and a controller sampled every
    step as the stand-in of a continuous one (the closed-loop modes ``A + B K`` without
    the delay). A digital controller runs at its own rate and needs nothing more.
    """
    fastest, what = 0.0, ""
    contacts = (False, True) if scenario.wall else (False,)
    for contact in contacts:
        A, B, K = _matrices(plant, gains, design, scenario, hardware, contact)
        candidates = []
        if contact:
            candidates.append((A, "the plant in contact with the wall"))
        if sampled_every_step and not continuous:
            candidates.append((A + np.outer(B[:, 0], K), "the closed loop"
                               + (" in contact" if contact else "")))
        for matrix, label in candidates:
            with np.errstate(all="ignore"):
                eig = np.linalg.eigvals(matrix)
            size = float(np.max(np.abs(eig))) if np.all(np.isfinite(eig)) else math.inf
            if size > fastest:
                fastest, what = size, label
    return fastest, what


def resolve_step(plant, gains, design, scenario, hardware, continuous, sampled_every_step):
    """Refuse (one line, exit 2) a step that cannot resolve the fastest mode, naming the
    step that would (and the duration that fits :data:`MAX_STEPS` at that step)."""
    fastest, what = fastest_mode(plant, gains, design, scenario, hardware, continuous,
                                 sampled_every_step)
    h = scenario.step_s
    if fastest * h <= MAX_STEP_PHASE_RAD:
        return fastest
    needed = MAX_STEP_PHASE_RAD / fastest
    shown = _nice_step(needed)
    fits = MAX_STEPS * shown
    advice = (f"--step {_time_text(shown)}" if scenario.duration_s <= fits
              else f"--step {_time_text(shown)} with --duration {_time_text(fits)} or less "
                   f"(at most {MAX_STEPS:,} steps)")
    if scenario.wall is not None and what.startswith("the plant in contact"):
        advice += " or a softer --wall"
    raise InputError(f"--step {_time_text(h)} does not resolve the fastest mode of {what} "
                     f"({fastest:.3g} rad/s, {fastest * h:.2g} rad per step, at most "
                     f"{MAX_STEP_PHASE_RAD:g}): use {advice}")


DEFAULT_STEP_S = 1e-4  # synth simulate's step without --step (or the largest below that
# divides a digital controller's sample period: step_dividing)


def step_dividing(rate_hz: float | None, step_s: float, short: bool = False) -> float:
    """The largest step not above ``step_s`` that divides the sample period ``1 / rate_hz``
    into whole steps (``Ts / n``, ``n = ceil(Ts / step_s)``); ``step_s`` itself without a
    rate. ``short``: the largest such ``Ts / n`` written exactly in 3 significant digits
    (a step a user can type, e.g. 62.5 us for a 250 us period)."""
    if rate_hz is None:
        return step_s
    period = 1.0 / rate_hz
    first = max(1, math.ceil(period / step_s * (1 - 1e-12)))
    if not short:
        return period / first
    for n in range(first, 1000 * first + 1):
        typed = float(f"{period / n:.3g}")
        if abs(typed * n * rate_hz - 1) <= 1e-9:
            return typed
    return period / first


def _nice_step(seconds: float) -> float:
    """The largest 1, 2 or 5 times a power of ten not above ``seconds``."""
    power = 10.0 ** math.floor(math.log10(seconds))
    return max(m * power for m in (1, 2, 5) if m * power <= seconds * (1 + 1e-12))


def _time_text(seconds: float) -> str:
    for unit, scale in (("s", 1.0), ("ms", 1e-3), ("us", 1e-6), ("ns", 1e-9)):
        if seconds >= scale or unit == "ns":
            return f"{seconds / scale:.3g}{unit}"
    return f"{seconds:g}s"


def _energy_weights(plant, scenario, hardware, A, B, in_contact: bool) -> np.ndarray:
    """Quadratic forms ``Q_i`` on ``[x; z]`` whose integrals are the tracked energies.

    port power ``tau_port w_j`` with ``tau_port = Jj w_j' + Ks th_s`` (Newton on the
    modelled joint inertia: what the environment and load apply), environment damper
    ``be w_j^2``, wall damper, motor damping ``(Bm + Bv) w_m^2``, motor work
    ``(tau_m + tau_f) w_m``.
    """
    n, m = A.shape[0], B.shape[1]
    size = n + m
    joint_accel = np.concatenate([A[3], B[3]])
    port = plant.Jj * joint_accel
    port[2] += plant.Ks
    port[0] -= plant.Ks
    w_j = np.zeros(size)
    w_j[3] = 1.0
    w_m = np.zeros(size)
    w_m[1] = 1.0
    motor = np.zeros(size)
    motor[n], motor[n + 1] = 1.0, 1.0
    wall_damping = scenario.wall.damping_nm_s_per_rad if (in_contact and scenario.wall) else 0.0
    pairs = [(port, w_j), (scenario.environment.damping_nm_s_per_rad * w_j, w_j),
             (wall_damping * w_j, w_j),
             ((plant.Bm + hardware.viscous_friction_nm_s_per_rad) * w_m, w_m), (motor, w_m)]
    return np.array([0.5 * (np.outer(a, b) + np.outer(b, a)) for a, b in pairs])


ENERGY_NAMES = ("port", "environment_damper", "wall_damper", "motor_damping", "motor_work")


def _step_maps(A, B, Q, tau, S=None):
    """Exact maps over a held interval ``tau``: ``x+ = Phi [x; z]`` and energies
    ``zeta' W_i zeta`` (Van Loan, 1978); ``S``: the inputs' own dynamics ``z' = S z``
    (the ``track`` scenario's trajectory generator; None: held)."""
    from scipy.linalg import expm

    n, m = A.shape[0], B.shape[1]
    size = n + m
    M = np.zeros((size, size))
    M[:n, :n], M[:n, n:] = A, B
    if S is not None:
        M[n:, n:] = S
    weights = []
    for q in Q:
        block = np.zeros((2 * size, 2 * size))
        block[:size, :size], block[:size, size:], block[size:, size:] = -M.T, q, M
        F = expm(block * tau)
        W = F[size:, size:].T @ F[:size, size:]
        weights.append(0.5 * (W + W.T))
    return expm(M * tau)[:n], np.array(weights)


# ------------------------------------------------------------------------ simulation


def simulate(plant: Plant, gains: Gains, design: DesignModel, scenario: Scenario,
             hardware: Hardware | None = None, progress: bool = False) -> Simulation:
    """Simulate the design model in time (see the module docstring for the method).

    A fixed step ``h``: the plant discretised exactly (matrix exponential), the controller
    closed every step or sampled as the firmware (``hardware.digital``), the delay through a
    buffer; Coulomb friction, a torque limit and encoder quantisation as given.

    Parameters
    ----------
    plant : Plant
        The SEA (``Jm`` [kg m^2], ``Bm`` [Nm s/rad], ``Ks`` [Nm/rad], ``Jj`` [kg m^2]).
    gains : Gains
        ``K1``, ``K2`` [Nm/rad], ``B1``, ``B2`` [Nm s/rad] of eq. (2).
    design : DesignModel
        Transport delay [s] and derivative-filter cutoff [rad/s].
    scenario : Scenario
        What happens: ``weight``, ``step``, ``contact``, ``motion`` or ``track``, with its
        duration and step ``step_s`` [s], load torque [Nm] and times [s], wall, initial
        velocity [rad/s] or trajectory.
    hardware : Hardware, optional
        Coulomb friction [Nm], extra viscous friction [Nm s/rad], torque limit [Nm],
        encoder resolution [rad], controller rate [Hz] or the digital controller; default:
        ideal.
    progress : bool
        Draw a progress bar on stderr.

    Returns
    -------
    Simulation
        Every signal at the step times ``t_k = k h`` (angles [rad], velocities [rad/s],
        torques [Nm]) and the exact energy integrals [J] over the run; ``port`` is the
        energy delivered into the actuator at its joint port (negative: the actuator
        delivered energy to the environment or load).

    Raises
    ------
    InputError
        A step that cannot resolve the fastest mode (0.2 rad per step), or a sample period
        that is not a whole number of steps.
    SimulationDiverged
        The state grew without bound: an unstable run.
    """
    hardware = hardware or Hardware()
    h = scenario.step_s
    steps = math.floor(scenario.duration_s / h + 1e-9)
    digital = hardware.digital
    rate = hardware.controller_rate_hz
    T = design.delay_s if digital is None else (
        digital.delay_s + digital.compute_delay_samples * digital.sample_period_s)
    continuous = (T == 0 and rate is None and hardware.torque_limit_nm is None
                  and hardware.encoder_resolution_rad is None)
    ticks = 1
    if rate is not None:
        ticks = round(1.0 / (rate * h))
        if ticks < 1 or abs(ticks * h * rate - 1) > 1e-6:
            typed = _time_text(step_dividing(rate, h, short=True))
            raise InputError(f"--step {_time_text(h)} does not divide the controller's sample "
                             f"period {_time_text(1 / rate)} ({rate:g} Hz) into a whole "
                             f"number of steps: use --step {typed}, or leave --step out "
                             f"(then the step is "
                             f"{_time_text(step_dividing(rate, DEFAULT_STEP_S))})")
    fastest = resolve_step(plant, gains, design, scenario, hardware, continuous,
                           sampled_every_step=rate is None)
    firmware = (None if digital is None
                else DigitalController(gains, velocity_estimator(digital)))
    whole = math.floor(T / h + 1e-9)
    fraction = T / h - whole
    if fraction < 1e-9:
        fraction = 0.0
    track = _Tracking(plant, gains, scenario) if scenario.kind == "track" else None
    modes = {}
    pieces = ([(fraction * h, 1), ((1 - fraction) * h, 0)] if fraction else [(h, 0)])
    for contact in ((False, True) if scenario.wall else (False,)):
        A, B, K = _matrices(plant, gains, design, scenario, hardware, contact)
        if track is not None:  # the generator's state joins the inputs (exact feed-forward)
            B = track.widened(B, continuous)
        if continuous:
            A = A + np.outer(B[:, 0], K)
        Q = _energy_weights(plant, scenario, hardware, A, B, contact)
        if continuous:  # motor work is K x w_m then: fold the command into the weights
            lift = np.eye(A.shape[0] + B.shape[1])
            lift[A.shape[0], :A.shape[0]] = K
            if track is not None:
                lift[A.shape[0], A.shape[0] + 3:] = track.input_row(continuous)
            Q = np.array([lift.T @ q @ lift for q in Q])
        modes[contact] = (K, A, B, Q)
    cache = {}

    def maps(contact: bool, S, tau: float):
        """``(Phi, W)`` over ``tau`` (cached: the pieces of a step repeat)."""
        key = (contact, None if S is None else S.tobytes(), tau)
        if key not in cache:
            _, A, B, Q = modes[contact]
            cache[key] = _step_maps(A, B, Q, tau, S)
        return cache[key]

    n = modes[False][0].size
    x = np.zeros(n)
    x[3] = (scenario.motion_amplitude_rad * scenario.motion_frequency_rad_s
            if scenario.kind == "motion" else scenario.initial_velocity_rad_s)
    if track is not None:
        x[:4] = track.initial_state()
        if n == 6:  # filtered velocities at their values
            x[4], x[5] = x[1], x[3] - x[1]
        extra = np.zeros((steps + 1, 2))
    out = np.zeros((steps + 1, len(SIGNALS)))
    energies = np.zeros(len(ENERGY_NAMES))
    buffer = deque([0.0] * (whole + 2), maxlen=whole + 2)  # commands, newest first
    command = 0.0
    resolution = hardware.encoder_resolution_rad
    previous_angles = None
    filtered = np.zeros(2)
    wf = design.filter_cutoff_rad_s
    coulomb = hardware.coulomb_friction_nm
    damping = plant.Bm + hardware.viscous_friction_nm_s_per_rad
    report_every = max(1, steps // 20)
    for k in range(steps + 1):
        t = k * h
        wall = scenario.wall
        contact = bool(wall and x[2] > wall.position_rad and (wall.stiffness_nm_per_rad * (
            x[2] - wall.position_rad) + wall.damping_nm_s_per_rad * x[3]) > 0)
        K = modes[contact][0]
        feedforward = 0.0 if track is None else track.feedforward(t)
        if not continuous and k % ticks == 0:
            limit = hardware.torque_limit_nm
            if firmware is not None:
                command = _firmware_command(firmware, x, resolution, None)
            else:
                command = _control(gains, K, x, resolution, previous_angles, filtered, wf,
                                   ticks * h, None)
            command += feedforward  # eq. (7), sampled with the measurements
            if limit is not None:
                command = float(np.clip(command, -limit, limit))
            if resolution is not None:
                previous_angles = np.round(x[[0, 2]] / resolution) * resolution
        buffer.appendleft(command)
        applied = (float(K @ x) + feedforward if continuous
                   else buffer[whole + (1 if fraction else 0)])
        spring = plant.Ks * (x[2] - x[0])
        friction = 0.0
        if coulomb > 0:  # stick if friction within +-Fc can stop the motor over the step
            net = spring - damping * x[1] + applied
            friction = -net - plant.Jm * x[1] / h
            if abs(friction) > coulomb:
                friction = -coulomb * math.copysign(1.0, x[1] if x[1] != 0 else net)
        load = scenario.load(t)
        port = _port_torque(plant, scenario, x, load, contact)
        out[k, 1:11] = [x[2], x[0], x[3], x[1], spring, applied, friction, load, port,
                        port * x[3]]
        out[k, 11] = energies[0]
        if track is not None:
            extra[k] = [track.trajectory.derivatives(t)[0], feedforward]
        if k == steps:
            break
        start = t
        for tau, lag in pieces:
            motor = 0.0 if continuous else buffer[whole + lag]
            for begin, span in ([(start, tau)] if track is None
                                else track.segments(start, tau)):
                generator, S = (None, None) if track is None else track.generator(begin)
                Phi, W = maps(contact, S, span)
                zeta = np.concatenate([x, [motor, friction, load, 1.0],
                                       [] if generator is None else generator])
                energies += np.einsum("i,kij,j->k", zeta, W, zeta)
                x = Phi @ zeta
            start += tau
        if not np.all(np.abs(x) < DIVERGED_STATE):  # also catches inf and nan
            raise SimulationDiverged(
                f"the run diverged: the state passed {DIVERGED_STATE:.0e} at t = "
                f"{(k + 1) * h:.4g} s of {scenario.duration_s:g} s (unstable; peak motor "
                f"torque {float(np.max(np.abs(out[:k + 1, 6]))):.3g} Nm until then)")
        if k % 1000 == 999:
            try:
                budget.check("synth simulate")
            except budget.TimeLimitExceeded as err:
                done = (k + 1) / steps
                raise budget.TimeLimitExceeded(
                    f"{err} after {100 * done:.0f} % of the run (t = {(k + 1) * h:.3g} s of "
                    f"{scenario.duration_s:g} s); it needs about "
                    f"{(budget.elapsed_s() or 0) / done:.3g} s: raise --time-limit, or use a "
                    "longer --step or a shorter --duration") from None
        if progress and k % report_every == 0:
            print(f"\rsimulating {100 * k / steps:3.0f} %", end="", file=sys.stderr, flush=True)
    if progress:
        print("\rsimulating 100 %", file=sys.stderr)
    out[:, 0] = np.arange(steps + 1) * h
    method = _method_text(design, hardware, h, continuous)
    if fastest > 0:
        method += (f"; the step resolves the fastest mode ({fastest:.3g} rad/s, "
                   f"{fastest * h:.2g} rad per step)")
    signals = {name: out[:, i] for i, name in enumerate(SIGNALS)}
    if track is not None:
        signals["desired_joint_angle_rad"] = extra[:, 0]
        signals["feedforward_torque_nm"] = extra[:, 1]
        method += ("; eq. (7) feed-forward " + ("integrated exactly (trajectory generator)"
                                                if continuous else "sampled with the controller"))
    return Simulation(signals,
                      dict(zip(ENERGY_NAMES, energies.tolist(), strict=True)), scenario,
                      hardware, method, continuous, fastest)


class _Tracking:
    """The ``track`` scenario: eq. (7)'s feed-forward of a :class:`Trajectory` with the
    constant external torque ``tau_j^d = load_torque_nm`` (module
    :mod:`synth.outputs.trajectory`). The generator's state ``g`` (``g' = S g``) is appended
    to the inputs; in continuous time the feed-forward ``a . G g - b0 tau_j^d`` drives the
    motor through ``B``, exactly."""

    def __init__(self, plant, gains, scenario):
        from .trajectory import feedforward_coefficients, initial_state

        self.trajectory = scenario.trajectory
        self.plant, self.torque = plant, scenario.load_torque_nm
        a, b = feedforward_coefficients(plant, gains)
        self.a, self.constant = a, -float(b[0]) * self.torque
        self._initial_state = initial_state
        _, _, G = self.trajectory.generator(self.trajectory.start_s)
        self.row = a @ G  # feed-forward per generator state

    def widened(self, B, continuous: bool):
        B = np.hstack([B, np.zeros((B.shape[0], self.row.size))])
        if continuous:
            B[:, 4:] += np.outer(B[:, 0], self.row)
            B[:, 3] += B[:, 0] * self.constant
        return B

    def input_row(self, continuous: bool) -> np.ndarray:
        """Motor-torque weights on ``[1, g]`` (the energy lift in continuous time)."""
        return np.concatenate([[self.constant], self.row])

    def feedforward(self, t: float) -> float:
        return float(self.a @ self.trajectory.derivatives(t)) + self.constant

    def segments(self, start: float, span: float) -> list[tuple[float, float]]:
        """``[(begin, span)]`` of one held piece, split where the generator switches (the
        move's start and end), so that each segment is integrated exactly."""
        cuts = [c for c in self.trajectory.switches() if start < c < start + span]
        edges = [start, *cuts, start + span]
        return [(a, b - a) for a, b in itertools.pairwise(edges)]

    def generator(self, t: float):
        g, S, _ = self.trajectory.generator(t)
        size = 4 + g.size
        full = np.zeros((size, size))
        full[4:, 4:] = S
        return g, full

    def initial_state(self) -> np.ndarray:
        return self._initial_state(self.plant, self.trajectory.derivatives(0.0), self.torque)


def _firmware_command(firmware: DigitalController, x, resolution, limit) -> float:
    """The digital verifier's controller step on the sampled (quantised) encoders."""
    angles = x[[0, 2]] if resolution is None else np.round(x[[0, 2]] / resolution) * resolution
    command = firmware.step(angles[0], angles[1] - angles[0])  # th_m, th_s = th_j - th_m
    return command if limit is None else float(np.clip(command, -limit, limit))


def _control(gains, K, x, resolution, previous_angles, filtered, wf, period, limit) -> float:
    """The FSF command of eq. (6) from the (possibly quantised) measurements."""
    if resolution is None:
        command = float(K @ x)
    else:
        angles = np.round(x[[0, 2]] / resolution) * resolution  # th_m, th_j encoders
        rates = (np.zeros(2) if previous_angles is None
                 else (angles - previous_angles) / period)
        velocity = np.array([rates[0], rates[1] - rates[0]])  # motor, spring
        if wf is not None:  # F = wf/(s + wf), exact for a held input
            a = math.exp(-wf * period)
            filtered[:] = a * filtered + (1 - a) * velocity
            velocity = filtered.copy()
        th_s = angles[1] - angles[0]
        command = (-(gains.K1 * angles[0] + gains.B1 * velocity[0])
                   + gains.K2 * th_s + gains.B2 * velocity[1])
    if limit is not None:
        command = float(np.clip(command, -limit, limit))
    return command


def _port_torque(plant, scenario, x, load, contact) -> float:
    """Torque the load and the environment apply to the modelled joint [Nm] (``motion``:
    the torque the prescribed motion takes, ``Jj th_j'' + Ks th_s``)."""
    if scenario.kind == "motion":
        return (-plant.Jj * scenario.motion_frequency_rad_s ** 2 * x[2]
                + plant.Ks * (x[2] - x[0]))
    env = scenario.environment
    inertia = plant.Jj + env.mass_kg_m2
    spring = plant.Ks * (x[2] - x[0])
    external = load - env.stiffness_nm_per_rad * x[2] - env.damping_nm_s_per_rad * x[3]
    if contact:
        wall = scenario.wall
        external -= (wall.stiffness_nm_per_rad * (x[2] - wall.position_rad)
                     + wall.damping_nm_s_per_rad * x[3])
    accel = (external - spring) / inertia
    return plant.Jj * accel + spring


def _method_text(design, hardware, h, continuous) -> str:
    digital = hardware.digital
    if continuous:
        control = "controller closed in continuous time (T = 0): exact at the samples"
    elif digital is not None:
        control = (f"digital controller at {digital.sample_rate_hz:g} Hz as verified (ZOH, "
                   f"{digital.velocity} velocity estimate, {digital.compute_delay_samples:g} "
                   f"sample(s) computation + {digital.delay_s * 1e3:g} ms transport delay)")
    else:
        rate = (f"digital controller at {hardware.sample_rate_hz:g} Hz (zero-order hold)"
                if hardware.sample_rate_hz else f"controller sampled every step ({h:g} s)")
        control = f"{rate}, delay {design.delay_s * 1e3:g} ms through a buffer"
    return (f"fixed step {h:g} s, plant discretised exactly (expm, held inputs); {control}; "
            "energies exact per step (Van Loan)")


# ------------------------------------------------------------------------ summary


def summarise(result: Simulation) -> dict:
    """Rendered stiffness, overshoot, settling, sustained oscillation, port energy.

    Rendered stiffness: load torque over the mean joint deflection in the last quarter of
    the load's hold (``k = tau / th_j``, the inverse of ``Y_d(0)``). Overshoot and 2 %
    settling time of ``th_j`` after the load is placed. With a wall: the number of
    contacts, the time in contact and the peak contact torque. Sustained oscillation: over the
    last quarter of the run (or of the hold, for a weight), the half peak-to-peak of
    ``th_j`` about its mean and the dominant frequency (zero-padded FFT);
    ``growth_per_s`` is the log-ratio of the amplitudes in the two halves of that window
    over their distance (positive: growing); the oscillation counts as sustained when its
    amplitude exceeds ``SUSTAINED_AMPLITUDE_RAD`` and it decays slower than
    ``SUSTAINED_DECAY_PER_S``.
    """
    s, sc = result.signals, result.scenario
    t, angle = s["time_s"], s["joint_angle_rad"]
    h = sc.step_s
    summary = {"scenario": sc.kind, "duration_s": sc.duration_s, "step_s": h,
               "method": result.method,
               "port_energy_j": result.energies_j["port"],
               "energy_delivered_to_environment_j": -result.energies_j["port"],
               "peak_motor_torque_nm": float(np.max(np.abs(s["motor_torque_nm"]))),
               "peak_spring_torque_nm": float(np.max(np.abs(s["spring_torque_nm"])))}
    if sc.kind == "track":  # the error from the desired angle is what should settle
        error = angle - s["desired_joint_angle_rad"]
        summary["tracking_error_max_rad"] = float(np.max(np.abs(error)))
        summary["tracking_error_rms_rad"] = float(np.sqrt(np.mean(error**2)))
        summary["tracking_error_final_rad"] = float(error[-1])
        summary["desired_peak_rad"] = float(np.max(np.abs(s["desired_joint_angle_rad"])))
        summary["peak_feedforward_torque_nm"] = float(np.max(np.abs(
            s["feedforward_torque_nm"])))
        angle = error
    if sc.wall is not None:
        touching = angle > sc.wall.position_rad
        summary["wall_contacts"] = int(np.sum(np.diff(touching.astype(int)) == 1)
                                       + touching[0])
        summary["time_in_contact_s"] = float(np.sum(touching) * h)
        summary["peak_contact_torque_nm"] = float(np.max(-s["port_torque_nm"], initial=0.0))
    loaded = sc.kind in ("weight", "step")
    warnings = []
    if loaded and sc.on_s >= sc.duration_s:
        warnings.append(f"the load is placed at {sc.on_s:g} s, after the run ends "
                        f"({sc.duration_s:g} s): it never acts; use --on below --duration")
    elif loaded and sc.on_s + sc.ramp_s >= sc.duration_s:
        warnings.append(f"the load's ramp ends at {sc.on_s + sc.ramp_s:g} s, after the run "
                        f"({sc.duration_s:g} s): it never acts in full")
    elif sc.kind == "weight" and sc.off_s >= sc.duration_s:
        warnings.append(f"the weight is removed at {sc.off_s:g} s, after the run "
                        f"({sc.duration_s:g} s): its removal is not simulated")
    if sc.kind == "contact" and sc.wall is not None and not np.any(
            angle > sc.wall.position_rad):
        warnings.append(f"the joint never reaches the wall at {sc.wall.position_rad:g} rad "
                        "within the run: no contact was simulated")
    summary["warnings"] = warnings
    start = sc.on_s + sc.ramp_s if loaded else 0.0
    end = sc.off_s if sc.kind == "weight" else sc.duration_s
    end = min(end, sc.duration_s)
    hold = (t >= start + 0.75 * (end - start)) & (t < end)
    if loaded and hold.sum() > 4 and sc.load_torque_nm != 0:
        steady = float(np.mean(angle[hold]))
        summary["rendered_stiffness_nm_per_rad"] = (sc.load_torque_nm / steady
                                                    if steady != 0 else math.nan)
        window = (t >= sc.on_s) & (t < end)
        excursion = angle[window]
        peak = float(excursion[np.argmax(np.abs(excursion))])
        summary["overshoot_percent"] = 100 * max(0.0, (peak - steady) / steady)
        outside = np.flatnonzero(np.abs(excursion - steady) > 0.02 * abs(steady))
        summary["settling_time_s"] = (float(t[window][outside[-1]] - sc.on_s)
                                      if outside.size else 0.0)
        if outside.size and outside[-1] >= excursion.size - 2:
            summary["settling_time_s"] = math.inf
    elif loaded:
        summary["rendered_stiffness_nm_per_rad"] = math.nan
    span = end - start
    tail = (t >= start + 0.75 * span) & (t <= end)
    if tail.sum() > 8:
        detrended = angle[tail] - np.mean(angle[tail])
        amplitude = 0.5 * float(np.ptp(detrended))
        size = 16 * detrended.size  # zero-padded spectrum (numpy.fft; scipy.signal's
        power = np.abs(np.fft.rfft(detrended, size)) ** 2  # import alone costs ~1 s)
        frequencies = np.fft.rfftfreq(size, d=h)
        summary["oscillation_amplitude_rad"] = amplitude
        summary["oscillation_frequency_hz"] = (float(frequencies[np.argmax(power[1:]) + 1])
                                               if amplitude > 0 else math.nan)
        halves = [(t >= start + a * span) & (t < start + b * span)
                  for a, b in ((0.75, 0.875), (0.875, 1.0))]
        first, last = (0.5 * float(np.ptp(angle[w] - np.mean(angle[w]))) for w in halves)
        growth = (math.log(last / first) / (0.125 * span)
                  if first > 0 and last > 0 else math.nan)
        summary["growth_per_s"] = growth
        summary["sustained_oscillation"] = bool(amplitude > SUSTAINED_AMPLITUDE_RAD
                                                and growth > -SUSTAINED_DECAY_PER_S)
    return summary


def format_summary(summary: dict, title: str) -> str:
    """The summary as a two-column table with units."""
    labels = [("desired_peak_rad", "desired angle, peak", "rad", ".4g"),
              ("tracking_error_max_rad", "tracking error, max", "rad", ".3g"),
              ("tracking_error_rms_rad", "tracking error, RMS", "rad", ".3g"),
              ("tracking_error_final_rad", "tracking error at the end", "rad", ".3g"),
              ("peak_feedforward_torque_nm", "peak feed-forward torque (eq. 7)", "Nm", ".4g"),
              ("rendered_stiffness_nm_per_rad", "rendered stiffness", "Nm/rad", ".6g"),
              ("overshoot_percent", "overshoot", "%", ".3g"),
              ("settling_time_s", "settling time (2 %)", "s", ".4g"),
              ("oscillation_amplitude_rad", "sustained oscillation amplitude", "rad", ".3g"),
              ("oscillation_frequency_hz", "sustained oscillation frequency", "Hz", ".4g"),
              ("growth_per_s", "oscillation growth rate", "1/s", ".3g"),
              ("sustained_oscillation", "sustained oscillation", "", ""),
              ("energy_delivered_to_environment_j", "energy out of the port (to load, env.)",
               "J", ".4g"),
              ("wall_contacts", "wall contacts (bounces + 1)", "", "d"),
              ("time_in_contact_s", "time in contact", "s", ".4g"),
              ("peak_contact_torque_nm", "peak contact torque", "Nm", ".4g"),
              ("peak_motor_torque_nm", "peak motor torque", "Nm", ".4g"),
              ("peak_spring_torque_nm", "peak spring torque", "Nm", ".4g")]
    lines = [title, ""]
    for key, label, unit, spec in labels:
        if key in summary:
            value = summary[key]
            if isinstance(value, bool):
                shown = "yes" if value else "no"
            elif value is None or (isinstance(value, float) and math.isnan(value)):
                shown = "n/a"
            else:
                shown = format(value, spec)
            lines.append(f"{label:<40}{shown:>12} {unit}".rstrip())
    growth = summary.get("growth_per_s")
    if grows(summary):
        lines += ["", f"WARNING: the oscillation grows at {growth:.3g} 1/s at the end of the "
                  "run: unstable (or a limit cycle still building up)"]
    lines += [f"WARNING: {w}" for w in summary.get("warnings", [])]
    lines += ["", f"method: {summary['method']}"]
    return "\n".join(lines)


def grows(summary: dict) -> bool:
    """The run's oscillation grows at the end (``growth_per_s`` above
    :data:`SUSTAINED_DECAY_PER_S` with an amplitude above noise): unstable, exit 1."""
    growth = summary.get("growth_per_s")
    return bool(growth is not None and math.isfinite(growth) and growth > SUSTAINED_DECAY_PER_S
                and summary.get("oscillation_amplitude_rad", 0) > SUSTAINED_AMPLITUDE_RAD)
