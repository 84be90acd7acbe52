"""Does the convex path (cvxpy + clarabel) help the NLP? Measured, side by side.

With K1, B1 fixed, minimising (Ks + K1 + K2)/K1 is minimising K2, and the L2 margin has
the convex inner approximation (issue 3)
    Re{(d + n e) conj(d + n_k e)} >= alpha |d| |d + n_k e|   =>   |d + n e| >= alpha |d|,
d = P_num(jw), n = C_num(jw) affine in (K2, B2), n_k at the current point. The ψ cone
constraint is linearised (first order) inside a trust region. Sequential convex
programming from (a) the IPOPT optimum and (b) each pole-placement start; every end
point goes to the verifier.

Run: pip install -e ".[bench]" && python benchmarks/bench_convex_path.py (cvxpy and clarabel
are a benchmark extra: synth itself never imports them, tests/test_layout.py checks it)
"""

import math
import time

import cvxpy as cp
import numpy as np

from synth.analysis.margins import required_disk_radius
from synth.analysis.verify import verify
from synth.core.model import DesignModel, Gains, stiffness_ratio
from synth.core.problem import Requirements, load_problem
from synth.synthesis import formulation
from synth.synthesis.optimize import TIGHTEN, optimize, starting_points


def cone_value_and_gradient(form, grid, gains, psi):
    """Design cone constraint values and their gradient in (K2, B2), by central differences
    of the same CasADi expressions the NLP uses."""
    alpha = 0.0  # margins are handled separately here
    parameters = form.parameters(grid, psi, alpha)
    z = form.scaling.to_z(gains)
    g = np.array(form.constraint_function(z, parameters)).ravel()
    jac = []
    for i in (2, 3):
        step = np.zeros(4)
        step[i] = 1e-6 * max(1.0, abs(z[i]))
        plus = np.array(form.constraint_function(z + step, parameters)).ravel()
        minus = np.array(form.constraint_function(z - step, parameters)).ravel()
        jac.append((plus - minus) / (2 * step[i]) / [form.scaling.K, form.scaling.B][i - 2])
    return g, np.stack(jac, axis=1)


def convex_path(plant, design, requirements, gains: Gains, rounds: int = 15):
    grid = formulation.initial_grid(plant, design)
    form = formulation.build(plant, design, requirements.certificate, slots=grid.size)
    alpha = required_disk_radius(math.radians(requirements.phase_margin_deg)) * (1 + TIGHTEN)
    psi = requirements.psi_rad * (1 - TIGHTEN)
    s = 1j * grid
    e = np.exp(-s * design.delay_s)
    wf = design.filter_cutoff_rad_s
    factor = np.ones_like(s) if wf is None else s + wf
    d = factor * (plant.Jm * s**2 + plant.Bm * s + plant.Ks)
    c_K, c_B = factor, (s if wf is None else wf * s)
    K1, B1 = gains.K1, gains.B1
    K2, B2 = gains.K2, gains.B2
    lower = form.lbg
    start = time.perf_counter()
    for _ in range(rounds):
        n_k = (K1 + K2) * c_K + (B1 + B2) * c_B
        x = cp.Variable(2)  # K2, B2
        n = (K1 + x[0]) * c_K + (B1 + x[1]) * c_B
        ref = d + n_k * e
        weight = np.conj(ref) / (np.abs(d) * np.abs(ref))  # each row to order one
        margin = cp.real(cp.multiply(d + cp.multiply(n, e), weight)) >= alpha
        g, jac = cone_value_and_gradient(form, grid, [K1, B1, K2, B2], psi)
        scale = np.array([plant.Ks, plant.Bm + abs(B2)])
        linear = g + (jac * scale) @ ((x - np.array([K2, B2])) / scale) >= lower
        radius = 0.05 * np.array([abs(K2) + plant.Ks, abs(B2) + plant.Bm])
        region = cp.abs(x - np.array([K2, B2])) <= radius
        problem = cp.Problem(cp.Minimize(x[0] / plant.Ks), [margin, linear, region])
        try:
            problem.solve(solver=cp.CLARABEL)
        except cp.error.SolverError:
            break  # clarabel gave up on this linearisation: keep the last point
        if problem.status not in ("optimal", "optimal_inaccurate"):
            break
        if abs(x.value[0] - K2) <= 1e-6 * abs(K2):
            K2, B2 = float(x.value[0]), float(x.value[1])
            break
        K2, B2 = float(x.value[0]), float(x.value[1])
    return Gains(K1, B1, K2, B2), time.perf_counter() - start


def main() -> None:
    plant = load_problem().plant
    for design in (DesignModel(1e-4), DesignModel(1e-3)):
        requirements = Requirements(0.3, 30.0, "design")
        start = time.perf_counter()
        result = optimize(plant, design, requirements)
        nlp_seconds = time.perf_counter() - start
        label = f"delay {design.delay_s * 1e3:g} ms"
        print(f"{label}: IPOPT verified ratio {result.stiffness_ratio:.4f} in {nlp_seconds:.2f} s")
        for name, gains in [("from the IPOPT optimum", result.gains)] + [
                (f"from start {i}", g) for i, g in enumerate(starting_points(plant, design))]:
            improved, seconds = convex_path(plant, design, requirements, gains)
            verdict = verify(plant, improved, design, requirements)
            print(f"  convex path {name:24}: ratio {stiffness_ratio(plant, improved):8.4f} "
                  f"({'verified' if verdict.verified else 'NOT verified'}), {seconds:.2f} s")


if __name__ == "__main__":
    main()
