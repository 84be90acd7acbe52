"""The gridded optimisation problem in CasADi (issue: optimiser; docs/theory.md §3, §5, §6).

Decision variables are the gains scaled to order one. Every frequency-domain
quantity is affine in the gains at a fixed frequency, ``a0 + A @ gains`` with complex
constants, written as real and imaginary parts (CasADi has no complex type); the delay
enters as the constant ``exp(-j w T)``.

Robust synthesis (docs/theory.md §11) replicates the constraint block per scenario, a plant
and design model of an uncertainty box: each scenario's frequency data has its own slice
of the parameter vector, its plant numbers (Routh, (11)-(12)) are baked in at build
time, and the objective is the first (nominal) scenario's stiffness ratio. One plant is
the one-scenario case.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..core import budget
from ..core.model import DesignModel, Plant

SMOOTHING = 1e-4  # |Im V| is replaced by sqrt(Im V^2 + d^2) - d <= |Im V| (conservative)
WARM_MU = 1e-5  # IPOPT mu_init (monotone) for a start already near the optimum (default 0.1)


@dataclass(frozen=True)
class Scaling:
    """Gains = scale * z, with z of order one. K in Nm/rad, B in Nm s/rad."""

    K: float
    B: float

    def to_gains(self, z) -> np.ndarray:
        return np.asarray(z, dtype=float) * np.array([self.K, self.B, self.K, self.B])

    def to_z(self, gains) -> np.ndarray:
        return np.asarray(gains, dtype=float) / np.array([self.K, self.B, self.K, self.B])


def bandwidth(plant: Plant, design: DesignModel) -> float:
    """A frequency scale [rad/s] the delay and filter allow for the motor loop."""
    limits = [30 * math.sqrt(plant.Ks / plant.Jm)]
    if design.delay_s > 0:
        limits.append(0.25 / design.delay_s)
    if design.filter_cutoff_rad_s:
        limits.append(0.5 * design.filter_cutoff_rad_s)
    return min(limits)


def scaling_for(plant: Plant, design: DesignModel) -> Scaling:
    w = bandwidth(plant, design)
    return Scaling(K=plant.Jm * w**2 / 10, B=plant.Jm * w)


def initial_grid(plant: Plant, design: DesignModel, points: int = 60) -> np.ndarray:
    """Log-spaced frequencies [rad/s] plus linear steps of 0.2/T that resolve the delay."""
    w_top = 10 / design.delay_s if design.delay_s > 0 else 100 * bandwidth(plant, design)
    grid = np.geomspace(0.05 * math.sqrt(plant.Ks / (plant.Jm + plant.Jj)), w_top, points)
    if design.delay_s > 0:
        grid = np.union1d(grid, np.arange(0.2, 10.0, 0.2) / design.delay_s)
    return grid


def _affine_forms(plant: Plant, design: DesignModel, w: np.ndarray) -> dict[str, tuple]:
    """Complex (a0, A) with value ``a0 + A @ [K1, B1, K2, B2]`` at each frequency."""
    s = 1j * w
    delay = np.exp(-s * design.delay_s)
    wf = design.filter_cutoff_rad_s
    factor = np.ones_like(s) if wf is None else s + wf
    c_K = factor  # (s + wf) K
    c_B = s if wf is None else wf * s  # (s + wf) B F s = B wf s
    zero = np.zeros_like(s)
    C_den = np.stack([c_K, c_B, zero, zero], axis=1)
    C_num = np.stack([c_K, c_B, c_K, c_B], axis=1)
    P_den = factor * (plant.Jm * s**2 + plant.Bm * s)
    P_num = factor * (plant.Jm * s**2 + plant.Bm * s + plant.Ks)
    P_joint = plant.Ks * P_den + plant.Jj * s**2 * P_num
    C_joint = plant.Ks * C_den + plant.Jj * (s**2)[:, None] * C_num
    e = delay[:, None]
    return {
        "L1": (np.ones_like(s), e * C_den / P_den[:, None]),
        "L2": (np.ones_like(s), e * C_num / P_num[:, None]),
        "num": (P_num, e * C_num),
        "joint": (P_joint, e * C_joint),
        "den": (plant.Ks * P_den, plant.Ks * e * C_den),
    }


FAMILIES = ("L1", "L2", "num", "joint", "den", "nominal_num", "nominal_joint")


def grid_data(plant: Plant, design: DesignModel, grid: np.ndarray, slots: int) -> np.ndarray:
    """Numeric parameter vector of the affine forms at ``grid``, padded to ``slots``."""
    if grid.size > slots:
        raise ValueError(f"grid of {grid.size} points exceeds the {slots} slots")
    padded = np.concatenate([grid, np.full(slots - grid.size, grid[-1])])
    forms = _affine_forms(plant, design, padded)
    nominal = _affine_forms(plant, DesignModel(), padded)
    forms["nominal_num"], forms["nominal_joint"] = nominal["num"], nominal["joint"]
    parts = []
    for name in FAMILIES:
        a0, A = forms[name]
        if name in ("joint", "den"):  # one scale for both: |1 + L3| = |joint| / |den|
            scale = np.maximum(np.abs(forms["den"][0]), np.abs(forms["den"][1]).max(axis=1))
        elif name.startswith("L"):
            scale = np.ones(slots)
        else:  # rows to order one; a positive factor leaves the phase unchanged
            scale = np.maximum(np.abs(a0), np.abs(A).max(axis=1))
        a0, A = a0 / scale, A / scale[:, None]
        parts += [a0.real, a0.imag, A.real.ravel(), A.imag.ravel()]
    return np.concatenate(parts)


FORM_SIZE = 10  # parameters per slot of one affine form: a0 (re, im), A (4 re, 4 im)


def packed_form(a0: np.ndarray, A: np.ndarray) -> np.ndarray:
    """One affine form ``a0 + A @ gains`` per slot as the NLP reads it
    (:func:`_symbolic_forms`): ``a0`` real and imaginary parts, then ``A``'s, row by row."""
    a0, A = np.asarray(a0, dtype=complex), np.asarray(A, dtype=complex)
    return np.concatenate([a0.real, a0.imag, A.real.ravel(), A.imag.ravel()])


def _symbolic_forms(parameters, slots: int, gains, families=FAMILIES) -> dict[str, tuple]:
    forms, offset = {}, 0
    for name in families:
        a0_re = parameters[offset:offset + slots]
        a0_im = parameters[offset + slots:offset + 2 * slots]
        offset += 2 * slots
        A_re = ca.reshape(parameters[offset:offset + 4 * slots], 4, slots).T
        A_im = ca.reshape(parameters[offset + 4 * slots:offset + 8 * slots], 4, slots).T
        offset += 8 * slots
        forms[name] = (a0_re + ca.mtimes(A_re, gains), a0_im + ca.mtimes(A_im, gains))
    return forms


def cone_constraint(num: tuple, den: tuple, rotation_cos, rotation_sin, gamma_cos, gamma_sin):
    """``sin(|phi| + gamma) >= 0`` with ``phi = angle(W e^{j(pi+psi)/2})``, ``W = num conj(den)``
    (docs/theory.md §6), normalised by ``|W|``; ``>= 0`` iff the phase of num/den lies in
    ``[-pi - psi, 0]``. Rotation ``(pi + psi)/2`` and ``gamma = (pi - psi)/2`` come in as
    cosines and sines so that ψ can be a parameter."""
    nr, ni = num
    dr, di = den
    re_w = nr * dr + ni * di
    im_w = ni * dr - nr * di
    re_v = re_w * rotation_cos - im_w * rotation_sin
    im_v = re_w * rotation_sin + im_w * rotation_cos
    size = ca.sqrt(re_w**2 + im_w**2)
    smooth = ca.sqrt(im_v**2 + (SMOOTHING * size) ** 2) - SMOOTHING * size
    return (smooth * gamma_cos + re_v * gamma_sin) / size


def psi_parameters(psi: float) -> list[float]:
    rotation, gamma = (math.pi + psi) / 2, (math.pi - psi) / 2
    return [math.cos(rotation), math.sin(rotation), math.cos(gamma), math.sin(gamma),
            math.sin(psi)]


Scenario = tuple[Plant, DesignModel]
SHARED_PARAMETERS = 8  # ψ rotation (4) and sin ψ, alpha^2, joint disk^2, target stiffness
DIGITAL_JOINT_FAMILIES = ("joint", "den")  # digital_synthesis.py: chi_J(z), c z^2 chi_D(z)


class _Deadline(ca.Callback):
    """IPOPT's iteration callback: stop the solve once the command's deadline has passed
    (:func:`synth.core.budget.remaining_s`, read at each iteration, so a cached solver
    honours each call's own deadline); IPOPT then reports ``User_Requested_Stop``."""

    def __init__(self, nx: int, ng: int, npar: int):
        ca.Callback.__init__(self)
        self.sizes = {"x": nx, "lam_x": nx, "g": ng, "lam_g": ng, "p": npar, "lam_p": npar,
                      "f": 1}
        self.construct("synth_deadline", {})

    def get_n_in(self):
        return ca.nlpsol_n_out()

    def get_n_out(self):
        return 1

    def get_name_in(self, i):
        return ca.nlpsol_out(i)

    def get_name_out(self, i):
        return "ret"

    def get_sparsity_in(self, i):
        size = self.sizes.get(ca.nlpsol_out(i), 0)
        return ca.Sparsity.dense(size, 1) if size else ca.Sparsity(0, 0)

    def eval(self, arg):
        return [1 if budget.remaining_s() <= 0 else 0]


@dataclass
class Formulation:
    """A CasADi NLP over scaled gains ``z`` (and ``log wc`` for ``theorem3``).

    The frequency grid, ψ and the disk radius are parameters: one build serves every
    start, every exchange round and every point of a ψ sweep (up to ``slots`` frequencies).
    ``scenarios`` are the plants and design models whose constraint blocks the NLP
    holds (robust synthesis, docs/theory.md §11); the first is the nominal one, whose
    stiffness ratio is the objective.
    """

    plant: Plant
    design: DesignModel
    certificate: str
    nlp: dict  # CasADi's x, p, f, g
    options: dict  # IPOPT's (the cold start's)
    lbg: np.ndarray
    ubg: np.ndarray
    lbx: np.ndarray
    ubx: np.ndarray
    scaling: Scaling
    slots: int
    constraint_function: ca.Function  # g(x, p), for diagnostics and baselines
    objective_function: ca.Function
    scenarios: tuple[Scenario, ...] = ()
    digital_joint: bool | int = False  # joint disk rows on DIGITAL_JOINT_FAMILIES (last in
    # p): the nominal scenario's (True), or the first n scenarios' (robust digital)
    deadline: object = None  # the solvers' iteration callback (kept alive with them)

    @functools.cached_property
    def solver(self):
        """IPOPT on the NLP, built on first use (building costs about a second for many
        scenarios, and a formulation often needs only one of its two solvers)."""
        return ca.nlpsol("synth", "ipopt", self.nlp, self.options)

    @functools.cached_property
    def warm_solver(self):
        """The same NLP, barrier started small: for a start near the optimum."""
        return ca.nlpsol("synth_warm", "ipopt", self.nlp,
                         {**self.options, "ipopt.mu_init": WARM_MU,
                          "ipopt.mu_strategy": "monotone"})

    def parameters(self, grid, psi: float, alpha: float,
                   joint_disk: float = 0.0, target_stiffness: float = 0.0) -> np.ndarray:
        """The parameter vector: ``grid`` [rad/s] is one array (every scenario on it) or
        a sequence of arrays, one per scenario."""
        scenarios = self.scenarios or ((self.plant, self.design),)
        grids = ([grid] * len(scenarios) if isinstance(grid, np.ndarray) else list(grid))
        if len(grids) != len(scenarios):
            raise ValueError(f"{len(grids)} grids for {len(scenarios)} scenarios")
        blocks = [grid_data(plant, design, g, self.slots)
                  for (plant, design), g in zip(scenarios, grids, strict=True)]
        digital = np.zeros(len(DIGITAL_JOINT_FAMILIES) * FORM_SIZE * self.slots
                           * int(self.digital_joint))
        return np.concatenate([*blocks, psi_parameters(psi),
                               [alpha**2, joint_disk**2, target_stiffness], digital])

    def form_slice(self, family: str, digital_joint: bool = False,
                   scenario: int = 0) -> slice:
        """Where the affine form of ``family`` lies in the parameter vector: one of
        :data:`FAMILIES` of scenario ``scenario``, or (``digital_joint``, when the NLP has
        that scenario's digital joint rows) one of :data:`DIGITAL_JOINT_FAMILIES`, after
        the shared parameters."""
        block = FORM_SIZE * self.slots
        count = len(self.scenarios or ((self.plant, self.design),))
        if not 0 <= scenario < count:
            raise KeyError(f"no scenario {scenario} in this formulation of {count}")
        if not digital_joint and family in FAMILIES:
            start = (scenario * len(FAMILIES) + FAMILIES.index(family)) * block
        elif (digital_joint and family in DIGITAL_JOINT_FAMILIES
              and scenario < int(self.digital_joint)):
            start = (count * len(FAMILIES) * block + SHARED_PARAMETERS
                     + (scenario * len(DIGITAL_JOINT_FAMILIES)
                        + DIGITAL_JOINT_FAMILIES.index(family)) * block)
        else:
            raise KeyError(f"no affine form {family!r} in this formulation")
        return slice(start, start + block)

    def with_forms(self, parameters: np.ndarray, forms: dict,
                   digital_joint_forms: dict | None = None, scenario: int = 0) -> np.ndarray:
        """A copy of ``parameters`` with the affine forms ``{family: (a0, A)}`` (one row
        per slot) of scenario ``scenario`` in their places, ``digital_joint_forms`` in
        that scenario's digital joint rows': the formulation owns its parameter layout."""
        result = parameters.copy()
        for digital, table in ((False, forms), (True, digital_joint_forms or {})):
            for family, (a0, A) in table.items():
                result[self.form_slice(family, digital, scenario)] = packed_form(a0, A)
        return result

    def solve(self, x0: np.ndarray, parameters: np.ndarray, warm: bool = False):
        """IPOPT from ``x0`` (``warm``: ``x0`` is a neighbouring problem's optimum);
        returns (x, raw return_status, iterations)."""
        solver = self.warm_solver if warm else self.solver
        solution = solver(x0=x0, p=parameters, lbx=self.lbx, ubx=self.ubx, lbg=self.lbg,
                          ubg=self.ubg)
        stats = solver.stats()
        return (np.array(solution["x"]).ravel(), stats.get("return_status", ""),
                int(stats.get("iter_count", 0)))


SCHUR_MARGIN = 1e-9  # 1 - k^2 >= this for every reflection coefficient k (Schur–Cohn)


def schur_constraints(c0, C, gains):
    """``1 - k_i^2`` of the Schur–Cohn recursion (``exact.schur_cohn``) of the polynomial in
    ``z`` with coefficients ``c0 + C @ gains`` (highest power first): all positive iff its
    roots lie strictly inside the unit circle (the discrete counterpart of the Routh rows)."""
    poly = [c0[i] + ca.mtimes(ca.DM(C[i]).T, gains) for i in range(len(c0))]
    poly = [c / poly[0] for c in poly]
    rows = []
    while len(poly) > 1:
        k = poly[-1]
        rows.append(1 - k**2)
        reduced = [a - k * b for a, b in zip(poly[:-1], reversed(poly[1:]), strict=True)]
        poly = [c / reduced[0] for c in reduced]
    return ca.vertcat(*rows)


def build(plant: Plant, design: DesignModel, certificate: str, slots: int,
          verbose: bool = False, gain_bound: float = 1e3,
          target_stiffness: bool = False, schur_forms: tuple = (),
          digital_joint: bool = False) -> Formulation:
    """Build the NLP for one plant: :func:`build_scenarios` with the one scenario
    ``(plant, design)``."""
    return build_scenarios(((plant, design),), certificate, slots, verbose, gain_bound,
                           target_stiffness, schur_forms, digital_joint)


def build_scenarios(scenarios: tuple[Scenario, ...], certificate: str, slots: int,
                    verbose: bool = False, gain_bound: float = 1e3,
                    target_stiffness: bool = False, schur_forms: tuple = (),
                    digital_joint: bool | int = False,
                    scenario_schur_forms: tuple = ()) -> Formulation:
    """Build the NLP: minimise ``(Ks + K1 + K2) / K1`` (the inverse stiffness ratio) of
    the first (nominal) scenario, subject to every scenario's constraint block.

    With ``target_stiffness`` (gain schedules) instead: maximise the disk radius ``a``
    (a last variable, at least the required one) with ``K1 Ks / (Ks + K1 + K2)`` fixed
    to a parameter.

    Constraints, for each scenario ``(plant, design)`` with its own frequency grid in the
    parameter vector (docs/theory.md §11, robust synthesis): (11), (12) strictly with margin;
    the joint quartic Hurwitz (Routh);
    ``|1 + L|^2 >= alpha^2`` for L1, L2 at every grid frequency (docs/theory.md §3) and
    ``|L| <= 1 - alpha`` at the highest; the ψ
    certificate: ``design`` the cone form on ``Y_d`` (and on the nominal ``Y``),
    ``theorem3`` corrected Theorem 3 with ``wc`` a variable (docs/theory.md §5), ``passive``
    Theorem 1 (eq. 10); on demand ``|1 + L3| >= r`` for the joint loop ``L3 = Jj s^2 A_d``;
    ``schur_forms`` (digital controllers: ``(c0, C)`` pairs, polynomials in ``z`` affine in
    the gains) kept Schur stable by :func:`schur_constraints`; ``digital_joint``: the joint
    disk row ``|joint|^2 >= r^2 |den|^2`` takes its two affine forms from the parameter
    vector's last ``DIGITAL_JOINT_FAMILIES`` block (the digital joint loop, filled by
    ``digital_synthesis``) instead of the continuous ``L3``. Robust digital synthesis:
    ``scenario_schur_forms`` (one ``schur_forms`` tuple per scenario, replacing
    ``schur_forms``) and ``digital_joint`` a count ``n``: the first ``n`` scenarios each
    take their joint disk row from their own digital joint block (in scenario order).
    """
    if not scenarios:
        raise ValueError("build_scenarios needs at least one scenario")
    plant, design = scenarios[0]
    scaling = scaling_for(plant, design)
    with_wc = certificate == "theorem3"
    x = ca.MX.sym("x", 4 + with_wc + target_stiffness)
    block = len(FAMILIES) * 10 * slots
    size = len(scenarios) * block
    digital_size = len(DIGITAL_JOINT_FAMILIES) * 10 * slots * int(digital_joint)
    if scenario_schur_forms and len(scenario_schur_forms) != len(scenarios):
        raise ValueError(f"{len(scenario_schur_forms)} Schur form sets for "
                         f"{len(scenarios)} scenarios")
    p = ca.MX.sym("p", size + SHARED_PARAMETERS + digital_size)
    rot_c, rot_s, gam_c, gam_s, sin_psi, alpha2, joint_disk2, k_target = (
        p[size + i] for i in range(SHARED_PARAMETERS))
    disk2 = x[-1] ** 2 if target_stiffness else alpha2
    gains = x[:4] * ca.DM([scaling.K, scaling.B, scaling.K, scaling.B])
    K1, B1, K2, B2 = gains[0], gains[1], gains[2], gains[3]
    g_list, lb_list, ub_list = [], [], []

    def add(expression, lower=0.0, upper=np.inf):
        g_list.append(expression)
        lb_list.append(np.full(expression.shape[0], lower))
        ub_list.append(np.full(expression.shape[0], upper))

    for index, (scenario, _) in enumerate(scenarios):
        Jm, Bm, Ks, Jj = scenario.Jm, scenario.Bm, scenario.Ks, scenario.Jj
        # (11), (12) strictly, with a margin
        eps_K, eps_B = 1e-3 * Ks, 1e-3 * max(Bm, math.sqrt(Ks * Jm))
        add(ca.vertcat((Bm + B1) / eps_B, K1 / eps_K, (Bm + B1 + B2) / eps_B,
                       (Ks + K1 + K2) / eps_K), 1.0)
        # nominal joint characteristic Ks D + Jj s^2 N = a4 s^4 + ... + a0 Hurwitz (Routh)
        a4, a3 = Jj * Jm, Jj * (Bm + B1 + B2)
        a2, a1, a0 = Ks * Jm + Jj * (Ks + K1 + K2), Ks * (Bm + B1), Ks * K1
        routh_1 = (a3 * a2 - a4 * a1) / (a3 * a2)
        routh_2 = routh_1 - a3 * a0 / (a2 * a1)
        add(ca.vertcat(routh_1, routh_2), 1e-3)

        if scenario_schur_forms:  # every scenario's digital loops (robust digital)
            for c0, C in scenario_schur_forms[index]:
                add(schur_constraints(c0, C, gains), SCHUR_MARGIN)
        elif index == 0:  # the digital loops of the nominal plant (digital_synthesis.py)
            for c0, C in schur_forms:
                add(schur_constraints(c0, C, gains), SCHUR_MARGIN)
        forms = _symbolic_forms(p[index * block:(index + 1) * block], slots, gains)
        for loop in ("L1", "L2"):
            re, im = forms[loop]
            add(re**2 + im**2 - disk2)
            # roll-off at the top of the grid, |L| <= 1 - alpha there, so that the loop
            # cannot reach -1 out of the grid's sight
            add((1 - ca.sqrt(alpha2)) ** 2 - (re[slots - 1] - 1) ** 2 - im[slots - 1] ** 2)

        cone = (rot_c, rot_s, gam_c, gam_s)
        if certificate == "design":
            add(cone_constraint(forms["num"], forms["joint"], *cone))
        if certificate in ("design", "theorem3"):
            add(cone_constraint(forms["nominal_num"], forms["nominal_joint"], *cone))
        # joint-port loop L3 = Jj s^2 N_d / (Ks D_d): keeping |1 + L3| = |joint| / |Ks D_d|
        # off a disk around -1 preserves the design-model joint stability of a stable start
        # (radius 0 leaves it inactive; the optimiser turns it on when the verifier finds
        # RHP roots)
        (jr, ji), (dr, di) = forms["joint"], forms["den"]
        if index < int(digital_joint):
            width = len(DIGITAL_JOINT_FAMILIES) * 10 * slots
            first = size + SHARED_PARAMETERS + index * width
            digital = _symbolic_forms(p[first:first + width], slots, gains,
                                      DIGITAL_JOINT_FAMILIES)
            (jr, ji), (dr, di) = digital["joint"], digital["den"]
        add(jr**2 + ji**2 - joint_disk2 * (dr**2 + di**2))
        if certificate == "passive":
            add(ca.vertcat(K1 / eps_K, B2 / eps_B,
                           ((Bm + B1) * (Ks + K2) - B2 * K1) / (eps_B * Ks)))
        if with_wc:
            wc = ca.exp(x[4])
            g_wc = ((Bm + B1) * (Ks + K2) - B2 * K1 + B2 * Jm * wc**2) / (eps_B * Ks)
            add(ca.vertcat(((Bm + B1) * (Ks + K2) - B2 * K1) / (eps_B * Ks), g_wc))
            w = wc * ca.DM(np.geomspace(1.0, 1e3, 80))  # condition (19), corrected, w >= wc
            n2 = (Ks + K1 + K2 - Jm * w**2) ** 2 + ((Bm + B1 + B2) * w) ** 2
            d2 = (K1 - Jm * w**2) ** 2 + ((Bm + B1) * w) ** 2
            add((Jj * sin_psi * w**2) ** 2 * n2 / (Ks**2 * d2) - 1.0)

    Ks = plant.Ks
    if target_stiffness:
        add(x[-1] ** 2 - alpha2)  # at least the required disk
        add((K1 * Ks - k_target * (Ks + K1 + K2)) / Ks**2, 0.0, 0.0)
    g = ca.vertcat(*g_list)
    objective = -x[-1] if target_stiffness else (Ks + K1 + K2) / K1
    nlp = {"x": x, "p": p, "f": objective, "g": g}
    # show_eval_warnings off: an Inf in a gradient at an extreme start is IPOPT's to handle
    # (it reports a failed solve); CasADi's own warning lines would break one-line stderr
    options = {"ipopt.print_level": 5 if verbose else 0, "print_time": verbose,
               "show_eval_warnings": verbose,
               "ipopt.sb": "yes", "ipopt.max_iter": 400, "ipopt.tol": 1e-9,
               "ipopt.mu_strategy": "adaptive",
               "ipopt.acceptable_tol": 1e-6}
    deadline = _Deadline(x.shape[0], g.shape[0], p.shape[0])
    options["iteration_callback"] = deadline
    lbx = np.full(x.shape[0], -gain_bound)
    ubx = np.full(x.shape[0], gain_bound)
    if with_wc:
        lbx[4], ubx[4] = math.log(1e-2), math.log(1e6)
    if target_stiffness:
        lbx[-1], ubx[-1] = 0.0, 1.9
    lbg, ubg = np.concatenate(lb_list), np.concatenate(ub_list)
    return Formulation(plant, design, certificate, nlp, options, lbg, ubg, lbx, ubx,
                       scaling, slots, ca.Function("g", [x, p], [g]),
                       ca.Function("f", [x], [objective]), tuple(scenarios), digital_joint,
                       deadline)
