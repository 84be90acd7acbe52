"""Robust verification (docs/theory.md §11): certified stability checked by brute force through
the verifier's stability tests, confirmed counterexamples, the issue's acceptance case."""

import json

import numpy as np
import pytest
from conftest import HEADLINE
from numpy.testing import assert_allclose

from synth.analysis.delay import nyquist_rhp_count
from synth.analysis.robust import (
    CERTIFIED,
    COUNTEREXAMPLE,
    certify_box,
    certify_stability,
    exact_hull_distance,
    hull_distance_lower_bound,
    verify_robust,
)
from synth.analysis.verify import verify
from synth.cli import main
from synth.core import exact
from synth.core.model import DesignModel, Gains, characteristic_quasipolynomials
from synth.core.problem import Requirements, load_problem
from synth.core.uncertainty import box_from_arguments

PROBLEM = load_problem()
PLANT = PROBLEM.plant
DAMPED = Gains(52148.62837567912, 251.37065282069634, -31306.381879212215, -191.36496751254558)
TABLE1 = PROBLEM.gains
MS = DesignModel(1e-3)


def box(design, *items):
    return box_from_arguments(list(items), PLANT, design)


def unstable_plants(gains, design, b, count: int, nominal=True, seed: int = 1) -> int:
    """How many of ``count`` random plants of the box fail a stability test of the plain
    verifier (exact Routh of the nominal polynomials, certified Nyquist count of the design
    quasi-polynomials)."""
    rng = np.random.default_rng(seed)
    bad = 0
    for u in rng.random((count, len(b.names))):
        plant, at_design = b.model_at(b.from_unit(u), PLANT, design)
        if nominal:
            for quasi in characteristic_quasipolynomials(plant, gains, DesignModel()).values():
                bad += not exact.routh_hurwitz(quasi.nominal()).hurwitz
        for quasi in characteristic_quasipolynomials(plant, gains, at_design).values():
            bad += nyquist_rhp_count(quasi).rhp_roots != 0
    return bad


@pytest.mark.slow
@pytest.mark.parametrize("gains, design, items", [
    (DAMPED, MS, ("Jj=0.232:0.435",)),
    (DAMPED, MS, ("Jj=±10%", "Ks=±5%")),
    (TABLE1, DesignModel(1e-4), ("Jm=±10%", "Bm=±20%", "delay=0.05ms:0.2ms")),
])
def test_certified_boxes_have_no_unstable_plant(gains, design, items):
    b = box(design, *items)
    certificates = certify_box(b, PLANT, gains, design)
    assert all(c.status == CERTIFIED for c in certificates), certificates
    assert unstable_plants(gains, design, b, 2000) == 0


@pytest.mark.slow
def test_design_model_certified_where_the_nominal_joint_is_not():
    """The 1 ms optimum on Jj ±5 %: the design model is robustly stable (docs/theory.md §11),
    while the delay-free joint polynomial already fails at -0.64 % (a counterexample)."""
    b = box(MS, "Jj=±5%")
    design_joint = certify_stability("joint", False, b, PLANT, HEADLINE, MS)
    assert design_joint.status == CERTIFIED
    assert unstable_plants(HEADLINE, MS, b, 2000, nominal=False) == 0
    nominal_joint = certify_stability("joint", True, b, PLANT, HEADLINE, MS)
    assert nominal_joint.status == COUNTEREXAMPLE
    plant, _ = b.model_at(nominal_joint.counterexample, PLANT, MS)
    assert not verify(plant, HEADLINE, MS).verified


@pytest.mark.slow
def test_a_box_with_a_crossing_gives_a_confirmed_counterexample():
    b = box(MS, "Jj=±10%")
    robust = verify_robust(PLANT, HEADLINE, MS, Requirements(), b, margin_steps=2)
    assert robust.stability_status == COUNTEREXAMPLE and not robust.verified
    point = next(c.counterexample for c in robust.stability if c.counterexample)
    assert robust.confirmed["confirms"] is True
    plant, design = b.model_at(point, PLANT, MS)
    assert not verify(plant, HEADLINE, design).verified
    assert any("unstable" in line for line in robust.failures())
    # the parameter margins put the crossing inside the box: Jj* = 0.26457 > 0.261
    assert point["Jj"] < 0.26457
    assert robust.margin.upper is not None and robust.margin.upper <= 1.0


@pytest.mark.slow
def test_joint_margin_optimum_acceptance(capsys):
    """Issue acceptance: stability certified on Jj in [0.8, 1.5] x 0.29, the design-model ψ
    needed rises to about 0.419 at the low corner (0.2995 at the nominal value)."""
    requirements = Requirements(0.3, 30.0, "design", 0.1)
    b = box(MS, "Jj=0.232:0.435")
    robust = verify_robust(PLANT, DAMPED, MS, requirements, b, margin_steps=0)
    assert robust.stability_status == CERTIFIED
    worst = robust.worst["design psi needed"]
    assert_allclose(worst.value, 0.419, atol=1e-3)
    assert_allclose(worst.point["Jj"], 0.232)
    nominal = verify(PLANT, DAMPED, MS, requirements).data["design"]["psi_required"]
    assert_allclose(nominal, 0.2995, atol=5e-4)
    assert robust.verified is False and robust.status == "not verified"
    gains = ",".join(f"{k}={v!r}" for k, v in DAMPED.as_dict().items())
    code = main(["verify", "--gains", gains, "--delay", "1ms", "--joint-margin", "0.1",
                 "--uncertain", "Jj=0.232:0.435", "--json"])
    data = json.loads(capsys.readouterr().out)["robust"]
    assert code == 1 and data["verified"] is False
    assert data["uncertainty"] == {"Jj_kg_m2": [0.232, 0.435]}
    assert any("design psi needed" in line and "Jj 0.232" in line for line in data["failures"])


def test_hull_distance_is_a_lower_bound():
    rng = np.random.default_rng(3)
    for _ in range(200):
        points = rng.normal(size=5) + 1j * rng.normal(size=5) + (rng.normal() + 1j)
        bound = hull_distance_lower_bound(points[None, :])[0]
        exact_distance = exact_hull_distance(points)
        weights = rng.dirichlet(np.ones(5), size=2000)
        hull = np.concatenate([weights @ points, points])
        assert bound <= exact_distance + 1e-12
        assert exact_distance <= np.abs(hull).min() + 1e-12
        if bound > 0:  # separated: every hull point lies beyond the bound
            assert np.all(np.abs(hull) >= bound - 1e-12)


@pytest.mark.parametrize("gains, items, distance, at_rad_s", [
    (HEADLINE, ("Jj=±5%",), 0.045, None),
    (HEADLINE, ("Jj=±10%",), 0.0, 120.2),
    (DAMPED, ("Jj=0.232:0.435",), 0.087, None),
    (DAMPED, ("Jj=±10%", "Ks=±5%"), 0.26, None),
])
def test_hull_distance_check_values(gains, items, distance, at_rad_s):
    """docs/theory.md §11: the design-model joint's normalised hull distance over the box."""
    certificate = certify_stability("joint", False, box(MS, *items), PLANT, gains, MS)
    assert certificate.status == (CERTIFIED if distance else COUNTEREXAMPLE)
    assert_allclose(certificate.hull_distance, distance, atol=5e-4 if distance < 0.1 else 5e-3)
    if at_rad_s:
        assert_allclose(certificate.hull_distance_at_rad_s, at_rad_s, atol=0.5)
