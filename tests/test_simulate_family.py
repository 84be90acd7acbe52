"""``synth simulate --uncertain`` (issue 17, item 3): the family of the box's members,
checked member by member against plain simulations, a growing oscillation traced to the
plant that the robust digital verdict names, and the CLI contract."""

import json

import numpy as np
import pytest

from synth.analysis.digital import sampled_design
from synth.cli import main
from synth.core.model import DesignModel, Gains, Plant
from synth.core.uncertainty import box_from_arguments
from synth.outputs.simulate import Hardware, Scenario, simulate, summarise
from synth.outputs.simulate_family import family_points, family_summary, simulate_family

PLANT = Plant(0.44, 17.9, 1180.0, 0.29)
DESIGN = DesignModel(1e-4)
JOINT_MARGIN_2K = Gains(45821.95275384042, 220.3361524435552, -26630.321919013128,
                        -166.63312714306997)
OPTIMUM_2K = "K1=49693.36105910574,B1=207.64623016383644,K2=-30581.194123882553," \
             "B2=-149.5293675685988"


def test_members_are_vertices_then_sobol_points():
    box = box_from_arguments(["Jj=±10%", "Ks=±5%"], PLANT, DESIGN)
    points = family_points(box, 6)
    assert points[:4] == box.vertices() and len(points) == 6
    assert all(0.261 <= p["Jj"] <= 0.319 for p in points)
    assert len(family_points(box, 3)) == 3  # fewer than the vertices: Sobol points only


@pytest.mark.slow
def test_family_summary_matches_plain_simulations_of_its_members():
    box = box_from_arguments(["Jj=±10%", "delay=0:0.2ms"], PLANT, DESIGN)
    scenario = Scenario("weight", duration_s=1.0, on_s=0.2, off_s=0.8)
    hardware = Hardware(digital=sampled_design(2000, 1.0, None, DESIGN))
    members = simulate_family(PLANT, JOINT_MARGIN_2K, DESIGN, scenario, hardware, box, 4)
    summary = family_summary(box, members)
    stiffness = []
    for point in box.vertices():  # independently: each corner simulated on its own
        at_plant, at_design = box.model_at(point, PLANT, DESIGN)
        digital = sampled_design(2000, 1.0, None, at_design)
        alone = summarise(simulate(at_plant, JOINT_MARGIN_2K, at_design, scenario,
                                   Hardware(digital=digital)))
        stiffness.append((alone["rendered_stiffness_nm_per_rad"], point))
    rendered = summary["rendered_stiffness_range_nm_per_rad"]
    assert rendered["low"] == pytest.approx(min(stiffness, key=lambda v: v[0])[0], rel=1e-12)
    assert rendered["high"] == pytest.approx(max(stiffness, key=lambda v: v[0])[0], rel=1e-12)
    assert rendered["high_at"] == max(stiffness, key=lambda v: v[0])[1]
    assert summary["growing_oscillation"] == [] and summary["members"] == 4


@pytest.mark.slow
def test_growing_oscillation_names_the_plant_the_digital_verdict_names(capsys):
    code = main(["simulate", "--gains", OPTIMUM_2K, "--sample-rate", "2kHz", "--uncertain",
                 "Jj=±10%", "--samples", "2", "--duration", "4s", "--off", "3.5s", "--json"])
    family = json.loads(capsys.readouterr().out)["family"]
    assert code == 0
    growing = family["growing_oscillation"]
    # the robust digital verdict's counterexample (tests/test_robust_digital.py): Jj 0.261
    assert [g["point"] for g in growing] == [{"Jj": pytest.approx(0.261)}]
    assert growing[0]["growth_per_s"] > 0


@pytest.mark.parametrize("arguments, words", [
    (["--uncertain", "Jj=±10%", "--samples", "0"], "--samples"),
    (["--uncertain", "Jj=±10%", "--sample-rate", "2kHz", "--filter", "300Hz",
      "--uncertain", "filter=200Hz:1.5kHz"], "twice the filter cutoff"),
    (["--uncertain", "delay=-1ms:1ms"], "non-negative"),
])
def test_bad_family_input_is_one_line(capsys, arguments, words):
    code = main(["simulate", "--gains", OPTIMUM_2K, *arguments])
    out, err = capsys.readouterr()
    assert code == 2 and out == "" and err.count("\n") == 1 and words in err


@pytest.mark.parametrize("case", ["digital", "sampled", "continuous", "filtered"])
def test_batch_is_the_member_by_member_simulation(case):
    """simulate_batch (the family's members stepped together) returns, member by member,
    what simulate returns: every signal, the energies, the method text. Members differ in
    plant and in transport delay (whole samples and fractions of a step, and none)."""
    from synth.outputs.simulate import Hardware
    from synth.outputs.simulate_family import simulate_batch

    scenario = Scenario("weight", duration_s=0.3, on_s=0.05, off_s=0.2)
    models = []
    for Jj, Ks, delay in ((0.29, 1180.0, 1e-4), (0.261, 1239.0, 0.0), (0.319, 1121.0, 2.5e-4),
                          (0.3, 1150.0, 5e-4)):
        plant = Plant(0.44, 17.9, Ks, Jj)
        if case == "continuous":
            design, hardware = DesignModel(0.0), Hardware()
            if delay:
                design = DesignModel(delay)
        elif case == "filtered":
            design, hardware = DesignModel(delay or 5e-5, 2 * 3.14159 * 150.0), Hardware()
        elif case == "sampled":
            design, hardware = DesignModel(delay), Hardware(sample_rate_hz=2000.0)
        else:
            design = DesignModel(delay)
            hardware = Hardware(digital=sampled_design(2000, 1.0, None, design))
        models.append((plant, design, hardware))
    if case == "continuous":  # one member continuous, others delayed: not one batch
        assert simulate_batch(models, JOINT_MARGIN_2K, scenario) is None
        models = [m for m in models if m[1].delay_s == 0] * 2
    batch = simulate_batch(models, JOINT_MARGIN_2K, scenario)
    assert batch is not None and len(batch) == len(models)
    for (plant, design, hardware), ours in zip(models, batch, strict=True):
        alone = simulate(plant, JOINT_MARGIN_2K, design, scenario, hardware)
        assert ours.method == alone.method
        assert ours.controller_continuous == alone.controller_continuous
        assert set(ours.signals) == set(alone.signals)
        for name, values in alone.signals.items():
            scale = max(float(np.max(np.abs(values))), 1e-300)
            assert np.max(np.abs(ours.signals[name] - values)) <= 1e-9 * scale, name
        for name, value in alone.energies_j.items():
            assert ours.energies_j[name] == pytest.approx(value, rel=1e-9, abs=1e-12), name


def test_runs_the_batch_does_not_take_are_simulated_one_by_one():
    from synth.outputs.simulate import Hardware, Wall
    from synth.outputs.simulate_family import simulate_batch

    model = (PLANT, DESIGN, Hardware(coulomb_friction_nm=1.0))
    assert simulate_batch([model], JOINT_MARGIN_2K, Scenario("weight", duration_s=0.1)) is None
    wall = Scenario("contact", duration_s=0.1, wall=Wall(1e4), initial_velocity_rad_s=0.1)
    assert simulate_batch([(PLANT, DESIGN, Hardware())], JOINT_MARGIN_2K, wall) is None
