"""Coupled stability with an environment and the contact map (synth/analysis/contact.py).

Checks: the issue's check value (Table I, 0.1 ms, lossless spring: ke* = 6549 Nm/rad at
220.3 rad/s, 2 RHP roots beyond), counts just inside/outside by the certified Nyquist
count and by the independent root finder, the D-decomposition formula against the
coupled quasi-polynomial, a brute-force bisection of ke* by rightmost roots, and the
CLI (verify --environment, [environment], synth contact, bad input).
"""

import json

import numpy as np
import pytest
from numpy.testing import assert_allclose

from synth.analysis.contact import (
    PROPOSITION4_NOTE,
    Environment,
    boundary_curve,
    contact_map,
    coupled_quasipolynomial,
    coupled_rhp_count,
    damping_needed,
    least_damping,
    lossless_limit,
    parse_environment,
)
from synth.analysis.delay import rightmost_roots
from synth.analysis.verify import verify
from synth.cli import main
from synth.core.errors import InputError
from synth.core.model import (
    DesignModel,
    characteristic_quasipolynomials,
    denominator,
    numerator,
)
from synth.core.problem import bundled_problem_path, load_problem

T01 = DesignModel(delay_s=1e-4)
CHECK_STIFFNESS = 6549.0  # Nm/rad (issue 10)
CHECK_FREQUENCY = 220.3  # rad/s


@pytest.fixture(scope="module")
def limit():
    problem = load_problem()
    return lossless_limit(problem.plant, problem.gains, T01, 0.0, 1e5)


def test_check_value_stiffest_lossless_spring(limit):
    assert_allclose(limit.stiffness_nm_per_rad, CHECK_STIFFNESS, rtol=1e-4)
    assert_allclose(limit.crossing_rad_s, CHECK_FREQUENCY, rtol=5e-4)
    assert limit.rhp_roots_at_zero == 0 and limit.rhp_roots_beyond == 2


@pytest.mark.parametrize(("factor", "expected"), [(0.999, 0), (1.001, 2)])
def test_just_inside_and_outside(plant, table1, limit, factor, expected):
    env = Environment(limit.stiffness_nm_per_rad * factor, 0.0, 0.0)
    assert coupled_rhp_count(plant, table1, T01, env) == expected
    roots = rightmost_roots(coupled_quasipolynomial(plant, table1, T01, env))
    assert roots.rhp_roots == expected  # second, independent method


@pytest.mark.slow
def test_check_value_by_bisection_on_rightmost_roots(plant, table1, limit):
    """Brute force, no D-decomposition: bisect ke where the rightmost root crosses 0."""
    low, high = 5000.0, 8000.0
    for _ in range(30):
        middle = 0.5 * (low + high)
        quasi = coupled_quasipolynomial(plant, table1, T01, Environment(middle))
        if rightmost_roots(quasi).rightmost_real < 0:
            low = middle
        else:
            high = middle
    assert_allclose(0.5 * (low + high), limit.stiffness_nm_per_rad, rtol=1e-7)


@pytest.mark.parametrize("design", [T01, DesignModel(1e-3, 2 * np.pi * 200)])
@pytest.mark.parametrize("mass", [0.0, 0.7])
def test_boundary_points_are_roots_on_the_axis(plant, table1, design, mass):
    """Every boundary point (ke(w), be(w)) puts a root of the coupled system at s = jw."""
    omega = np.array([3.0, 50.0, 220.0, 900.0, 4000.0])
    ke, be = boundary_curve(plant, table1, design, mass, omega)
    for w, k, b in zip(omega, ke, be, strict=True):
        quasi = coupled_quasipolynomial(plant, table1, design, Environment(abs(k), abs(b), mass))
        # the coupled form is affine in (ke, be): use the signed values directly
        value = (quasi(1j * w) + (k - abs(k) + 1j * w * (b - abs(b)))
                 * characteristic_quasipolynomials(plant, table1, design)["numerator"](1j * w))
        scale = np.polyval(np.abs(quasi.P), w) + np.polyval(np.abs(quasi.C), w)
        assert abs(value) < 1e-10 * scale


def test_no_environment_is_the_free_joint(plant, table1):
    for design in (T01, DesignModel(1e-3, 1256.0)):
        joint = characteristic_quasipolynomials(plant, table1, design)["joint"]
        coupled = coupled_quasipolynomial(plant, table1, design, Environment())
        assert_allclose(coupled.P, joint.P, rtol=1e-14)
        assert_allclose(coupled.C, joint.C, rtol=1e-14)


def test_nominal_coupled_polynomial_from_the_nominal_model(plant, table1):
    """At T = 0, no filter: Ks D + (Jj s^2 + me s^2 + be s + ke) N from model.py's N, D."""
    env = Environment(4000.0, 3.0, 0.4)
    impedance = [plant.Jj + env.mass_kg_m2, env.damping_nm_s_per_rad, env.stiffness_nm_per_rad]
    expected = np.polyadd(plant.Ks * denominator(plant, table1),
                          np.polymul(impedance, numerator(plant, table1)))
    nominal = coupled_quasipolynomial(plant, table1, DesignModel(), env).nominal()
    assert_allclose(nominal, expected, rtol=1e-14)


def test_damping_needed_at_a_stiff_spring(plant, table1):
    stiff = 20000.0
    scan = damping_needed(plant, table1, T01, 0.0, stiff, 300.0)
    least = least_damping(scan)
    assert least is not None and least > 0
    assert coupled_rhp_count(plant, table1, T01, Environment(stiff, least * 0.99)) == 2
    assert coupled_rhp_count(plant, table1, T01, Environment(stiff, least * 1.01)) == 0
    ke, be = boundary_curve(plant, table1, T01, 0.0, [scan.crossing_rad_s[0]])
    assert_allclose([ke[0], be[0]], [stiff, least], rtol=1e-8)


def test_contact_map_regions_are_certified(plant, table1):
    result = contact_map(plant, table1, T01, [0.0, 1.0], grid=24)
    for mass in (0.0, 1.0):
        counts = {r["rhp_roots"] for r in result.regions[mass]}
        assert counts == {0, 2}
        assert all(r["grouping_agrees"] for r in result.regions[mass])
    # more environment inertia lowers the crossing's ke: ke* grows by me w*^2
    lim0, lim1 = result.limits[0.0], result.limits[1.0]
    assert_allclose(lim1.stiffness_nm_per_rad - lim0.stiffness_nm_per_rad,
                    lim0.crossing_rad_s**2, rtol=1e-6)


def test_parse_environment_units():
    env = parse_environment("stiffness=5kNm/rad, damping=2Nms/rad, mass=0.5kgm2")
    assert env == Environment(5000.0, 2.0, 0.5)
    assert parse_environment("stiffness=5000") == Environment(5000.0)
    for bad in ("stiffness=-1", "mass=-0.5", "stiffness=5000psi", "springs=3", "stiffness"):
        with pytest.raises(InputError):
            parse_environment(bad)


@pytest.mark.slow
def test_verify_adds_a_required_coupled_check(plant, table1, limit):
    inside = verify(plant, table1, T01, environment=Environment(5000.0, 2.0, 0.5))
    check = inside.checks[-1]
    assert check.name == "coupled with environment stable" and check.required
    assert check.status == "pass" and inside.verified
    outside = verify(plant, table1, T01,
                     environment=Environment(limit.stiffness_nm_per_rad * 1.05))
    assert outside.checks[-1].status == "fail" and not outside.verified
    assert outside.checks[-1].details["rhp_roots"] == 2


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.slow
def test_cli_verify_environment_and_problem_table(capsys, tmp_path):
    code, out, _ = run(capsys, "verify", "--environment", "stiffness=8000Nm/rad", "--json")
    data = json.loads(out)
    assert code == 1 and data["checks"][-1]["rhp_roots"] == 2
    problem = tmp_path / "wall.toml"
    problem.write_text(bundled_problem_path().read_text()
                       + "\n[environment]\nstiffness_nm_per_rad = 5000.0\n"
                       "damping_nm_s_per_rad = 2.0\nmass_kg_m2 = 0.5\n")
    code, out, _ = run(capsys, "verify", str(problem))
    assert code == 0 and "coupled with environment stable" in out
    problem.write_text(bundled_problem_path().read_text()
                       + "\n[environment]\nstiffness_nm_per_rad = -5.0\n")
    code, _, err = run(capsys, "verify", str(problem))
    assert code == 2 and err.count("\n") == 1 and "non-negative" in err
    problem.write_text(bundled_problem_path().read_text()
                       + "\n[environment]\nstiffness = 5.0\n")
    code, _, err = run(capsys, "verify", str(problem))
    assert code == 2 and "did you mean 'stiffness_nm_per_rad'" in err


@pytest.mark.slow
def test_cli_contact_outputs(capsys, tmp_path):
    figure, table, data = tmp_path / "map.png", tmp_path / "map.csv", tmp_path / "map.json"
    code, out, _ = run(capsys, "contact", "--mass", "0:1", "--masses", "2", "--out", str(figure),
                       "--out", str(table), "--out", str(data))
    assert code == 0 and figure.stat().st_size > 10_000
    assert "6548.68" in out and "220.319" in out and PROPOSITION4_NOTE in out
    header = table.read_text().splitlines()[0]
    assert header == "mass_kg_m2,omega_rad_s,stiffness_nm_per_rad,damping_nm_s_per_rad"
    document = json.loads(data.read_text())
    assert_allclose(document["lossless"][0]["max_stiffness_nm_per_rad"], CHECK_STIFFNESS,
                    rtol=1e-4)
    assert document["lossless"][0]["rhp_roots_beyond"] == 2


@pytest.mark.parametrize("argv", [["contact", "--mass=-1"], ["contact", "--mass", "2:1"],
                                  ["contact", "--stiffness-range", "0:10"],
                                  ["contact", "--masses", "40", "--mass", "0:1"],
                                  ["contact", "--out", "map.txt"],
                                  ["verify", "--environment", "mass=-0.5"]])
def test_cli_bad_input_one_line(capsys, argv):
    code, out, err = run(capsys, *argv)
    assert code == 2 and out == "" and err.count("\n") == 1 and err.startswith("synth: error:")


