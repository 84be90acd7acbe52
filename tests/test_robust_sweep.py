"""The price of robustness (issue 8 item 5): ``synth sweep uncertainty`` — widening a box
never raises the robust optimum, repaired from the wider neighbour when a solve falls
short; bad input exits 2 with one line."""

import json

import pytest

from synth.analysis.verify import verify
from synth.cli import main
from synth.core.model import DesignModel, Gains
from synth.core.problem import Requirements
from synth.core.uncertainty import UncertaintyBox, nominal_values
from synth.outputs.sweep_table import uncertainty_sweep_rows
from synth.synthesis import robust_sweep
from synth.synthesis.sweep import SweepPoint

DELAY = DesignModel(1e-3)
REQUIREMENTS = Requirements(0.3, 30.0)


def test_box_at_widens_about_the_nominal_value(plant):
    base = UncertaintyBox({"Ks": (1100.0, 1250.0)}, nominal_values(plant, DELAY))
    box = robust_sweep.box_at(base, "Jj", 0.2)
    assert box.ranges == {"Ks": (1100.0, 1250.0), "Jj": pytest.approx((0.232, 0.348))}
    assert robust_sweep.box_at(base, "Jj", 0.0).ranges == base.ranges


@pytest.mark.slow
def test_widening_never_raises_the_optimum_and_repair_takes_the_wider_gains(
        plant, monkeypatch, tmp_path, capsys):
    """``synth sweep uncertainty --param Jj`` at half-widths 5 % and 25 %. The narrower
    point's first solve is made to fail (as a solve ending in a poor local optimum
    would); the repair must give it at least the wider point's robust-verified stiffness,
    and the wider box's gains must pass the plain verifier at the narrower box's vertices
    (a wider box holds the narrower one)."""
    solve = robust_sweep._solve_robust_point
    failed_once = []

    def flaky(task):
        box = task[3]
        if box.ranges["Jj"][0] > 0.26 and not failed_once:  # the narrower box, first time
            failed_once.append(True)
            return {"success": False, "diagnosis": "made to fail by the test"}
        return solve(task)

    monkeypatch.setattr(robust_sweep, "_solve_robust_point", flaky)
    out, figure = tmp_path / "price.json", tmp_path / "price.png"
    assert main(["sweep", "uncertainty", "--param", "Jj", "--from", "5%", "--to", "25%",
                 "--steps", "2", "--workers", "1", "--delay", "1ms", "--psi", "0.3",
                 "--out", str(out), "--plot", str(figure)]) == 0
    assert failed_once and figure.stat().st_size > 0
    text = capsys.readouterr().out
    assert "price of robustness: Jj" in text and text.count(" yes") == 2
    document = json.loads(out.read_text())
    narrow, wide = document["points"]
    assert narrow["Jj_halfwidth_fraction"] == 0.05 and wide["Jj_halfwidth_fraction"] == 0.25
    assert narrow["success"] and wide["success"]
    assert narrow["robust"]["verified"] and wide["robust"]["verified"]
    assert narrow["robust"]["uncertainty"]["Jj_kg_m2"] == pytest.approx([0.2755, 0.3045])
    assert narrow["stiffness_ratio"] >= wide["stiffness_ratio"] * (1 - 1e-9)
    base = UncertaintyBox({}, nominal_values(plant, DELAY))
    narrow_box = robust_sweep.box_at(base, "Jj", 0.05)
    for vertex in narrow_box.vertices():
        point_plant, design = narrow_box.model_at(vertex, plant, DELAY)
        assert verify(point_plant, Gains(**wide["gains"]), design, REQUIREMENTS).verified
    rows = uncertainty_sweep_rows("Jj", [SweepPoint(p["Jj_halfwidth_fraction"], p)
                                         for p in document["points"]])
    assert rows[1]["Jj_low_kg_m2"] == pytest.approx(0.29 * 0.75)
    assert all(r["robust_verified"] for r in rows)


@pytest.mark.parametrize("argv, message", [
    (["sweep", "uncertainty", "--from", "0", "--to", "50%"], "give --param"),
    (["sweep", "uncertainty", "--param", "Jjj", "--from", "0", "--to", "50%"],
     "did you mean 'Jj'"),
    (["sweep", "uncertainty", "--param", "Jj", "--uncertain", "Jj=0.2:0.4", "--from", "0",
      "--to", "50%"], "no --uncertain range for it"),
    (["sweep", "uncertainty", "--param", "Ks", "--from", "0", "--to", "100%"],
     "stay under 100%"),
    (["sweep", "uncertainty", "--param", "Ks", "--from=-5%", "--to", "10%"], "0 or more"),
    (["sweep", "uncertainty", "--param", "Ks", "--from", "0", "--to", "lots"],
     "half-width such as 20%"),
    (["sweep", "uncertainty", "--param", "filter", "--from", "0", "--to", "10%"],
     "no filter"),
    (["sweep", "psi", "--param", "Jj", "--from", "0.1", "--to", "0.3"], "--param is for"),
    (["sweep", "psi", "--uncertain", "Jj=±10%", "--from", "0.1", "--to", "0.3"],
     "sweeps one plant"),
])
def test_bad_sweep_input_exits_2_with_one_line(argv, message, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1
