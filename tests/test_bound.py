"""The certified stiffness bound (synth.analysis.bound, docs/theory.md §14).

Independent checks: each box test against dense sampling of the box, the stability region
against the verifier's root count, the bound against verified designs (the optimiser's,
random starts, random feasible gains), and the CLI's honesty under a time limit.
"""

import json
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from synth.analysis import bound as b
from synth.analysis.delay import nyquist_rhp_count
from synth.analysis.verify import verify
from synth.cli import main as synth_main
from synth.core.model import DesignModel, Gains, Plant, characteristic_quasipolynomials
from synth.core.problem import Requirements

VALKYRIE = Plant(0.44, 17.9, 1180.0, 0.29)
MS = DesignModel(1e-3)
PSI03 = Requirements(0.3)
# verified optima of synth optimize at 1 ms (psi 0.3 and psi 0.1)
OPT_03 = Gains(58026.84333418287, 237.3812713125247, -36764.59769526024, -173.30871318140285)
OPT_01 = Gains(54431.566080986304, 247.40143074189257, -28981.81881219965, -146.38795457904197)


def ratio(plant, g):
    return g.K1 / (plant.Ks + g.K1 + g.K2)


def scenario(frequencies, plant=VALKYRIE, design=MS, requirements=PSI03):
    regions = (b.loop_region(plant, design, "L1"), b.loop_region(plant, design, "L2"))
    return b._scenario(plant, design, requirements, np.asarray(frequencies), regions)


def random_boxes(rng, lo, hi, count, size):
    centre = rng.uniform(lo, hi, (count, 4))
    half = size * (hi - lo) * rng.uniform(0.01, 1.0, (count, 4))
    return centre - half, centre + half


def samples_in(lo, hi, rng, count=200):
    return lo + (hi - lo) * rng.uniform(0, 1, (count, 4))


def test_box_tests_agree_with_dense_sampling():
    """A box the disk, cone, Routh or region tests call infeasible holds no sampled point
    meeting that requirement; the cone lower bound is below every sampled value."""
    rng = np.random.default_rng(1)
    sc = scenario([150.0, 218.6, 273.3, 900.0])
    lo_d = np.array([0.0, -17.9, -1180 * 0.5, -17.9])
    hi_d = np.array([1.2e5, 600.0, 1.2e5, 600.0])
    lo, hi = random_boxes(rng, lo_d, hi_d, 150, 0.05)
    flagged = 0
    for i in range(lo.shape[0]):
        x = samples_in(lo[i], hi[i], rng)
        for disk, cols in ((sc.disks[0], slice(0, 2)), (sc.disks[1], slice(2, 4))):
            if disk.all_corners_inside(lo[i:i + 1, cols], hi[i:i + 1, cols])[0]:
                flagged += 1
                value = disk.p0[None] + x[:, cols] @ disk.p.T
                inside = np.abs(value) ** 2 < disk.radius2[None]
                assert inside.any(axis=1).all()
        mid, half = 0.5 * (lo[i:i + 1] + hi[i:i + 1]), 0.5 * (hi[i:i + 1] - lo[i:i + 1])
        for quadratic in (*sc.cones[0], *sc.cones[1]):
            low = quadratic.lower(mid, half)[0]
            assert np.all(quadratic.at(x).min(axis=0) >= low - 1e-9 * (1 + np.abs(low)))
            up = quadratic.upper(mid, half)[0]
            assert np.all(quadratic.at(x).max(axis=0) <= up + 1e-9 * (1 + np.abs(up)))
        if b._routh_infeasible(sc, lo[i:i + 1], hi[i:i + 1])[0]:
            flagged += 1
            assert b._routh_infeasible(sc, x, x).all()
        for region, cols in ((sc.regions[0], slice(0, 2)), (sc.regions[1], slice(2, 4))):
            if region.outside(lo[i:i + 1, cols], hi[i:i + 1, cols])[0]:
                flagged += 1
                assert not region.contains(x[:, cols]).any()
    assert flagged > 20  # the tests did fire


@pytest.mark.slow
def test_stability_region_matches_root_counts():
    """Inside the first D-decomposition arc the design-model loop quasi-polynomial is
    stable; outside (in a box around it) it has right-half-plane roots (the verifier's
    certified Nyquist count): what the bound rests on, checked at random points."""
    rng = np.random.default_rng(2)
    for loop, name in (("L1", "denominator"), ("L2", "numerator")):
        region = b.loop_region(VALKYRIE, MS, loop)
        lo, hi = region.lo, region.hi
        span = hi - lo
        points = rng.uniform(lo - 0.3 * span, hi + 0.3 * span, (60, 2))
        points[:, 1] = np.clip(points[:, 1], -17.0, None)  # B above -Bm: nominal Hurwitz
        inside = region.contains(points)
        assert 5 < inside.sum() < 55
        for (k, bb), stable in zip(points, inside, strict=True):
            gains = (Gains(k, bb, 0.0, 0.0) if loop == "L1"
                     else Gains(1.0, 0.0, k - 1.0, bb))
            count = nyquist_rhp_count(characteristic_quasipolynomials(VALKYRIE, gains, MS)[name])
            if count.rhp_roots is None:
                continue
            assert (count.rhp_roots == 0) == bool(stable), (loop, k, bb, count.rhp_roots)


@pytest.mark.slow
def test_bound_without_incumbent_is_above_the_optimum():
    """No incumbent given (nothing to lean on): the bound of the 1 ms, ψ 0.3 problem lies
    above synth's verified optimum and within 1 % of it."""
    result = b.stiffness_bound(VALKYRIE, MS, PSI03, gap=0.005, time_limit_s=300)
    assert result.bound >= ratio(VALKYRIE, OPT_03)
    assert result.bound <= 1.01 * ratio(VALKYRIE, OPT_03)
    assert result.maximiser is not None


@pytest.mark.slow
def test_maximiser_that_verifies_is_returned_as_the_optimum():
    """Given a verified but poor design (the ψ = 0.1 optimum, verified at ψ = 0.3: what a
    local search stuck at another optimum returns), the bound's maximiser verifies, is
    stiffer, and is returned as the optimum."""
    weak = ratio(VALKYRIE, OPT_01)
    assert verify(VALKYRIE, OPT_01, MS, PSI03).verified
    result = b.stiffness_bound(VALKYRIE, MS, PSI03, optimum=OPT_01, time_limit_s=300)
    assert result.improved and result.maximiser_verified
    assert result.optimum > weak * 1.2
    assert verify(VALKYRIE, result.optimum_gains, MS, PSI03).verified
    assert result.optimum == pytest.approx(ratio(VALKYRIE, result.optimum_gains))
    assert result.bound >= result.optimum
    assert result.gap < 0.01


@pytest.mark.slow
@settings(max_examples=3, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.floats(0.7, 1.4), st.floats(0.7, 1.4), st.floats(0.6, 1.5), st.floats(0.15, 0.5),
       st.integers(0, 2**31))
def test_bound_is_never_below_a_verified_design(jm, ks, delay, psi, seed):
    """Random plants and ψ: verified designs (random starts of the optimiser, random
    perturbations of its optimum that still verify) never exceed a bound computed without
    any incumbent (loose gap: the bound is valid at any gap)."""
    from synth.synthesis.optimize import optimize, pole_placement_gains

    plant = Plant(0.44 * jm, 17.9, 1180.0 * ks, 0.29)
    design = DesignModel(1e-3 * delay)
    requirements = Requirements(psi)
    bound = b.stiffness_bound(plant, design, requirements, gap=0.05, time_limit_s=120,
                              max_rounds=3)
    rng = np.random.default_rng(seed)
    designs = []
    start = pole_placement_gains(plant, rng.uniform(30, 150), rng.uniform(1, 4))
    found = optimize(plant, design, requirements, initial=[start], polished=False)
    if found.success:
        designs.append(found.gains)
        base = np.array(list(found.gains.as_dict().values()))
        for _ in range(6):
            g = Gains(*(base * (1 + rng.uniform(-0.05, 0.02, 4))))
            if verify(plant, g, design, requirements).verified:
                designs.append(g)
    for g in designs:
        assert ratio(plant, g) <= bound.bound * (1 + 1e-9)


@pytest.mark.slow
def test_time_limit_reports_the_bound_reached_not_a_claim():
    """A budget too small to close: the best bound reached, its gap, closed False."""
    result = b.stiffness_bound(VALKYRIE, MS, PSI03, optimum=OPT_03, gap=1e-4, time_limit_s=2.0)
    assert not result.closed
    assert result.time_limited
    assert result.bound >= ratio(VALKYRIE, OPT_03)
    data = result.to_dict()
    assert data["closed"] is False and data["gap"] is not None and data["gap"] >= 0


@pytest.mark.slow
def test_cli_bound_time_limit_and_bad_input(tmp_path, capsys):
    """synth bound: a time limit that cannot close exits 1 with the bound reached and
    closed false in JSON; bad input is one line and exit 2."""
    problem = tmp_path / "p.toml"
    problem.write_text(
        "[plant]\nJm_kg_m2 = 0.44\nBm_nm_s_per_rad = 17.9\nKs_nm_per_rad = 1180.0\n"
        "Jj_kg_m2 = 0.29\n[gains]\n"
        + "".join(f"{k}_nm{'_s' if k[0] == 'B' else ''}_per_rad = {v!r}\n"
                  for k, v in OPT_03.as_dict().items())
        + "[design]\ndelay_s = 1e-3\n[requirements]\npsi_rad = 0.3\nphase_margin_deg = 30.0\n")
    code = bound_cli([str(problem), "--json", "--time-limit", "3s", "--gap", "0.0001%"])
    data = json.loads(capsys.readouterr().out)
    assert code == 1
    assert data["closed"] is False
    assert data["optimum_source"].startswith("the problem's gains")
    assert data["bound_stiffness_ratio"] >= data["optimum_stiffness_ratio"]
    assert data["gap"] >= 0
    assert bound_cli([str(problem), "--delay", "0"]) == 2
    assert bound_cli([str(problem), "--gap", "lots"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 2 and "Traceback" not in err


def test_sweep_plot_draws_the_band(tmp_path):
    """A sweep's points with bounds: the plot draws the band between them."""
    import matplotlib

    matplotlib.use("Agg")
    from synth.core.problem import load_problem
    from synth.outputs.plots import sweep_plot
    from synth.synthesis.sweep import SweepPoint

    points = [SweepPoint(0.1, {"success": True, "stiffness_ratio": 2.044,
                               "bound_stiffness_ratio": 2.0535}),
              SweepPoint(0.3, {"success": True, "stiffness_ratio": 2.5856,
                               "bound_stiffness_ratio": 2.598})]
    problem = load_problem()
    data = sweep_plot("psi", points, problem, MS, PSI03, str(tmp_path / "band.png"))
    assert (tmp_path / "band.png").stat().st_size > 0
    assert np.allclose(data["bound"], [2.0535, 2.598])
    assert np.all(data["bound"] >= data["ratio"])


def bound_cli(argv):
    return synth_main(["bound", *argv])


def test_nominal_model_is_refused():
    with pytest.raises(ValueError):
        b.stiffness_bound(VALKYRIE, DesignModel(), PSI03)
    assert math.isfinite(ratio(VALKYRIE, OPT_03))


@pytest.mark.slow
def test_sweep_with_bound_writes_the_band(tmp_path, capsys):
    """synth sweep psi --bound: every verified point carries its bound (the table and the
    JSON rows), the bound lies above the point's optimum, and the plot is written."""
    plot, table = tmp_path / "s.png", tmp_path / "s.csv"
    args = ["sweep", "psi", "--from", "0.3", "--to", "0.4", "--steps", "2", "--delay", "1ms",
            "--workers", "1", "--bound", "--json", "--out", str(table), "--plot", str(plot)]
    assert synth_main(args) == 0
    rows = json.loads(capsys.readouterr().out)["points"]
    assert len(rows) == 2
    for row in rows:
        assert row["bound_stiffness_ratio"] >= row["stiffness_ratio"]
        assert 0 <= row["bound_gap"] < 0.01
    assert plot.stat().st_size > 0
    header = table.read_text().splitlines()[0]
    assert "bound_stiffness_ratio" in header and "bound_gap" in header


def test_digital_stability_region_matches_schur_counts():
    """The digital loops' regions (first D-decomposition arc on the unit circle) against
    the exact Schur–Cohn test of each loop's characteristic polynomial in z."""
    from synth.analysis.digital import discrete_loops, sampled_design
    from synth.core import exact

    sampled = sampled_design(2000.0, 1.0, None, MS)
    rng = np.random.default_rng(3)
    for loop, name in (("L1", "denominator"), ("L2", "numerator")):
        region = b.loop_region(VALKYRIE, MS, loop, sampled)
        lo, hi = region.lo, region.hi
        span = hi - lo
        points = rng.uniform(lo - 0.3 * span, hi + 0.3 * span, (40, 2))
        inside = region.contains(points)
        assert 3 < inside.sum() < 37
        for (k, bb), stable in zip(points, inside, strict=True):
            gains = (Gains(k, bb, 0.0, 0.0) if loop == "L1" else Gains(1.0, 0.0, k - 1.0, bb))
            poly = discrete_loops(VALKYRIE, gains, sampled)[name].characteristic
            coefficients = [exact.to_float(c) for c in reversed(poly.coeffs())]
            result = exact.schur_cohn(coefficients)
            if result.outside_roots is None:
                continue
            assert result.schur == bool(stable), (loop, k, bb, result.outside_roots)


@pytest.mark.slow
def test_digital_bound_is_above_the_digital_optimum():
    """--sample-rate 2kHz at 1 ms: the digital bound lies above synth's verified digital
    optimum (or the bound's own verified maximiser), within 1 %."""
    from synth.analysis.digital import sampled_design
    from synth.synthesis.optimize import optimize

    sampled = sampled_design(2000.0, 1.0, None, MS)
    found = optimize(VALKYRIE, MS, PSI03, sampled=sampled)
    assert found.success
    result = b.stiffness_bound(VALKYRIE, MS, PSI03, optimum=found.gains, sampled=sampled,
                               time_limit_s=300)
    assert result.bound >= ratio(VALKYRIE, found.gains)
    assert result.optimum >= ratio(VALKYRIE, found.gains)
    assert result.gap < 0.01
    # the bound without the digital structure (continuous, 1 ms) is a different problem:
    # the digital one must not exceed what a 2 kHz loop allows (sampling only costs)
    assert result.bound < ratio(VALKYRIE, OPT_03)


@pytest.mark.slow
def test_robust_bound_is_at_most_the_nominal_bound_on_the_same_frequencies():
    """With the box's vertices as scenarios (Jj 0.15-0.6, Ks ±10 %) every requirement of
    the nominal problem is still imposed, so on the same frequencies the robust bound
    cannot exceed the nominal one (beyond the branch and bound's own gap); and it is a
    bound: above its own maximiser."""
    from synth.core.uncertainty import box_from_arguments

    box = box_from_arguments(["Jj=0.15:0.6", "Ks=±10%"], VALKYRIE, MS)
    points = [p for p in box.vertices() if p != box.nominal_point()]
    scenarios = [box.model_at(p, VALKYRIE, MS) for p in points]
    nominal = b.stiffness_bound(VALKYRIE, MS, PSI03, optimum=OPT_03, gap=0.005,
                                time_limit_s=120)
    robust = b.stiffness_bound(VALKYRIE, MS, PSI03, frequencies=nominal.frequencies,
                               scenarios=scenarios, gap=0.005, time_limit_s=120, max_rounds=1)
    assert robust.rounds[-1]["closed"]  # the branch and bound reached its gap
    assert robust.bound <= nominal.bound * (1 + 0.005) + 1e-12
    assert robust.bound < ratio(VALKYRIE, OPT_03)  # the box costs stiffness
    if robust.maximiser_ratio is not None:
        assert robust.maximiser_ratio <= robust.bound


@pytest.mark.slow
def test_optimize_with_bound_reports_optimum_over_bound(capsys):
    """synth optimize --bound: JSON key bound with the gap; the text says optimum / bound."""
    assert synth_main(["optimize", "--delay", "1ms", "--psi", "0.3", "--bound", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    bound = data["bound"]
    assert bound["bound_stiffness_ratio"] >= data["stiffness_ratio"]
    assert bound["optimum_stiffness_ratio"] >= data["stiffness_ratio"]
    assert 0 <= bound["gap"] < 0.01
    assert bound["frequencies_rad_s"] and bound["rests_on"]
