"""Pose schedules (issue 19 item 2; docs/theory.md §15): the cell verifier against the
plain verifier, the multilinearity it rests on, and the CLI's verdicts and exit codes.

The gain sets below are breakpoint gains an earlier ``pose_schedule`` run designed for
Valkyrie (problems/valkyrie.toml) with 3 cells over Jj 0.15-1.2 kg m^2 and no back-off:
the cell 0.15-0.3 verifies, the cell 0.3-0.6 does not (L2 disk 0.5153 < 0.5176 between
its nodes). They are fixed data here, so these tests do not run the optimiser.
"""

from __future__ import annotations

import json
import os
import random
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import synth
from synth.analysis.robust import _family
from synth.analysis.scheduled import CellGains, cell_box, verify_cell
from synth.cli import main, parse_over
from synth.core.errors import InputError
from synth.core.model import Gains, characteristic_quasipolynomials
from synth.core.problem import load_problem
from synth.core.schedule_table import ScheduleTable
from synth.core.uncertainty import UncertaintyBox

PROBLEM = load_problem("problems/valkyrie.toml")
G015 = Gains(2836595.416014044, 2736.210919011668, -2577077.3915387182, -2541.403084883981)
G030 = Gains(2836595.403323874, 2736.21092039073, -2577077.379757094, -2541.4030860680873)
G060 = Gains(2422668.358005329, 2778.5933529227045, -2251137.875190412, -2628.6142437915623)
TABLE = ScheduleTable("Jj", "kg m^2", (0.15, 0.3, 0.6), (G015, G030, G060))
EMPTY = UncertaintyBox.empty(PROBLEM.plant, PROBLEM.design)
# draws per cell for the between-nodes test (the acceptance asks 2,000; the plain verifier
# takes about 1-2 s per call on a loaded 2-core machine: SYNTH_SCHEDULE_DRAWS=2000 runs it)
DRAWS = int(os.environ.get("SYNTH_SCHEDULE_DRAWS", "25"))


def test_gain_map_family_is_the_vertex_product_and_multilinear():
    """The family over a sub-box holds the characteristics at its Jj ends with the gains
    at those ends; at an interior Jj with the interpolated gains the coefficients are the
    bilinear interpolation of those rows (multilinear in (Jj, λ): the hull argument)."""
    gains = CellGains(TABLE, 1)
    piece = cell_box(EMPTY, TABLE, 1).with_range("Jj", 0.35, 0.5)
    plant, design = PROBLEM.plant, PROBLEM.design
    family = _family("joint", False, piece, gains, plant, design)
    rows = [(a, ga) for a in (0.35, 0.5) for ga in (TABLE.gains_at(0.35), TABLE.gains_at(0.5))]
    assert family.P.shape[0] == 4
    for row, (jj, g) in enumerate(rows):
        quasi = characteristic_quasipolynomials(replace(plant, Jj=jj), g, design)["joint"]
        assert np.allclose(family.P[row], quasi.P, rtol=1e-14)
        assert np.allclose(family.C[row, -len(quasi.C):], quasi.C, rtol=1e-14)
    rng = random.Random(3)
    for _ in range(20):
        u, lam = rng.random(), rng.random()  # λ free: the rectangle, not only the diagonal
        jj = 0.35 + u * 0.15
        g = Gains(*((1 - lam) * getattr(TABLE.gains_at(0.35), k)
                    + lam * getattr(TABLE.gains_at(0.5), k) for k in ("K1", "B1", "K2", "B2")))
        quasi = characteristic_quasipolynomials(replace(plant, Jj=jj), g, design)["joint"]
        weights = [(1 - u) * (1 - lam), (1 - u) * lam, u * (1 - lam), u * lam]
        assert np.allclose(np.dot(weights, family.C)[-len(quasi.C):], quasi.C, rtol=1e-9)
        assert np.allclose(np.dot(weights, family.P), quasi.P, rtol=1e-9)


@pytest.mark.slow
def test_cell_verdicts_and_the_plain_verifier_between_nodes():
    """Cell 0.15-0.3 verified; random Jj drawn in it, the interpolated gains pass the plain
    verifier (0 fail); cell 0.3-0.6 not verified, its reason confirmed by the plain
    verifier at the reported point."""
    plant, design, req = PROBLEM.plant, PROBLEM.design, PROBLEM.requirements
    good = verify_cell(plant, design, req, EMPTY, TABLE, 0)
    assert good.verified, good.failures()
    rng = random.Random(19)
    draws = [rng.uniform(0.15, 0.3) for _ in range(DRAWS)]
    failed = [jj for jj in draws
              if not synth.verify(replace(plant, Jj=jj), TABLE.gains_at(jj), design,
                                  req).verified]
    assert failed == []
    bad = verify_cell(plant, design, req, EMPTY, TABLE, 1)
    assert bad.status == "not verified"
    worst = bad.worst["L2 disk"]
    assert worst.fails and 0.3 <= worst.point["Jj"] <= 0.6
    jj = worst.point["Jj"]
    plain = synth.verify(replace(plant, Jj=jj), TABLE.gains_at(jj), design, req)
    assert not plain.verified


def _fake_solve(table):
    """``pose_schedule``'s design step replaced by the table's gains at the plant's Jj."""
    def solve(task):
        plant = task[0]
        return table.gains_at(plant.Jj), ""
    return solve


@pytest.mark.slow
def test_cli_too_few_cells_is_caught_and_not_written(tmp_path, monkeypatch, capsys):
    """A one-cell schedule whose interpolation fails: the cell is reported on stderr,
    exit 1, no --out file (nothing exportable); the plot is still drawn, the cell shaded."""
    from synth.synthesis import pose_schedule as module

    monkeypatch.setattr(module, "_solve", _fake_solve(TABLE))
    out, plot = tmp_path / "s.json", tmp_path / "s.png"
    code = main(["schedule", "problems/valkyrie.toml", "--over", "Jj=0.3:0.6", "--cells", "1",
                 "--workers", "1", "--out", str(out), "--plot", str(plot)])
    err = capsys.readouterr().err
    assert code == 1
    assert "cell Jj 0.3-0.6 kg m^2 not verified" in err and "L2 disk" in err
    assert "not written" in err and not out.exists() and plot.exists()


@pytest.mark.slow
def test_cli_verified_schedule_round_trips(tmp_path, monkeypatch, capsys):
    from synth.synthesis import pose_schedule as module
    from synth.synthesis.pose_schedule import PoseSchedule

    monkeypatch.setattr(module, "_solve", _fake_solve(TABLE))
    out = tmp_path / "s.json"
    code = main(["schedule", "problems/valkyrie.toml", "--over", "Jj=0.15:0.3", "--cells",
                 "1", "--workers", "1", "--out", str(out)])
    text = capsys.readouterr().out
    assert code == 0, text
    assert "verified" in text and "worst-case stiffness loss" in text
    assert all(len(line) <= 100 for line in text.splitlines())
    data = json.loads(out.read_text())
    schedule = PoseSchedule.from_dict(data)
    assert schedule.verified and schedule.exportable_table() == ScheduleTable(
        "Jj", "kg m^2", (0.15, 0.3), (G015, G030))
    assert PoseSchedule.from_dict(json.loads(json.dumps(schedule.to_dict()))).to_dict() == \
        schedule.to_dict()
    data["cells"][0]["status"] = "not verified"  # a tampered file no longer claims verified
    with pytest.raises(InputError, match="disagrees"):
        PoseSchedule.from_dict(data)
    assert main(["schedule", "problems/valkyrie.toml", "--over", "Jj=0.15:0.3", "--cells",
                 "1", "--workers", "1", "--json"]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert printed["verified"] and printed["table"] == json.loads(out.read_text())["table"]


@pytest.mark.slow
def test_cli_real_one_cell_schedule(tmp_path, capsys):
    """The whole pipeline, no stand-ins (a few minutes): one cell over Jj 0.15-0.3 kg m^2
    verifies, its loss and the single robust gain set are stated."""
    out = tmp_path / "pose.json"
    code = main(["schedule", "problems/valkyrie.toml", "--over", "Jj=0.15:0.3", "--cells",
                 "1", "--workers", "1", "--out", str(out)])
    text = capsys.readouterr().out
    assert code == 0, text
    assert "worst-case stiffness loss against the pointwise optimum" in text
    assert "single robust gain set over Jj 0.15-0.3 kg m^2" in text
    data = json.loads(out.read_text())
    assert data["verified"] and data["worst_loss"] is not None and 0 <= data["worst_loss"] < 1


def test_unverified_schedule_is_not_exportable():
    from synth.synthesis.pose_schedule import Cell, PoseSchedule

    schedule = PoseSchedule("Jj", 0.3, 0.6, ScheduleTable("Jj", "kg m^2", (0.3, 0.6),
                                                          (G030, G060)),
                            [Cell(0.3, 0.6, "not verified", "L2 disk 0.5153 beyond 0.5176")],
                            [], {"success": False})
    with pytest.raises(InputError, match=r"not verified.*nothing to export"):
        schedule.exportable_table()


@pytest.mark.parametrize("text, expected", [
    ("Jj=0.15:1.2", ("Jj", 0.15, 1.2)), ("jj=0.2:0.4", ("Jj", 0.2, 0.4)),
    ("Ks=1000:1300", ("Ks", 1000.0, 1300.0))])
def test_parse_over(text, expected):
    assert parse_over(text, PROBLEM.plant, PROBLEM.design) == pytest.approx(expected)


@pytest.mark.parametrize("text, words", [
    ("Jj", "NAME=LO:HI"), ("Jj=0.3:0.3", "non-empty"), ("Jj=-1:2", "0 < LO"),
    ("Jjj=1:2", "did you mean"), ("delay=1ms:2ms", "plant parameter"),
    ("Jj=a:b", "not a number"), ("Jj=0.1:inf", "finite")])
def test_parse_over_refuses(text, words):
    with pytest.raises(InputError, match=words):
        parse_over(text, PROBLEM.plant, PROBLEM.design)


ACCEPTANCE = Path(__file__).parent / "data" / "valkyrie_pose_schedule.json"


def acceptance_table() -> ScheduleTable:
    """The table of the acceptance run (benchmarks/bench_pose_schedule.py --cells 6:
    Valkyrie over Jj 0.15-1.2 kg m^2), stored so the test needs no optimiser."""
    return ScheduleTable.from_dict(json.loads(ACCEPTANCE.read_text())["table"])


@pytest.mark.slow
def test_acceptance_schedule_between_nodes_with_the_plain_verifier():
    """Every cell of the acceptance schedule: DRAWS random Jj (uniform in the cell), the
    gains ``ScheduleTable.gains_at`` gives there, the plain verifier: 0 fail. (The
    acceptance asks 2,000 per cell: SYNTH_SCHEDULE_DRAWS=2000, or
    benchmarks/bench_pose_schedule_draws.py on 2 processes, which found 0 fail in 12,000;
    the default here is fewer: each plain verification takes 0.2-2 s on a shared machine.)"""
    from synth.synthesis.pose_schedule import PoseSchedule

    stored = PoseSchedule.from_dict(json.loads(ACCEPTANCE.read_text()))
    table = acceptance_table()
    assert stored.verified and stored.worst_loss < 0.05 and len(table.breakpoints) == 7
    plant, design, req = PROBLEM.plant, PROBLEM.design, PROBLEM.requirements
    for cell in range(len(table.breakpoints) - 1):  # the cell verifier again, on the file
        assert verify_cell(plant, design, req, EMPTY, table, cell).verified
    rng = random.Random(2000)
    failed = []
    for cell in range(len(table.breakpoints) - 1):
        low, high = table.breakpoints[cell], table.breakpoints[cell + 1]
        for _ in range(DRAWS):
            jj = rng.uniform(low, high)
            if not synth.verify(replace(plant, Jj=jj), table.gains_at(jj), design,
                                req).verified:
                failed.append(jj)
    assert failed == []


def test_pose_schedule_plot_marks_cells_and_units(tmp_path):
    from synth.outputs.plots import pose_schedule_plot
    from synth.synthesis.pose_schedule import Cell, PoseSchedule, Sample

    table = ScheduleTable("Jj", "kg m^2", (0.15, 0.3, 0.6), (G015, G030, G060))
    schedule = PoseSchedule("Jj", 0.15, 0.6, table,
                            [Cell(0.15, 0.3, "verified"), Cell(0.3, 0.6, "not verified")],
                            [Sample(0.15, 12839.3, 12839.3), Sample(0.6, 21278.7, 16552.3)],
                            {"success": True, "stiffness_nm_per_rad": 12839.27},
                            PROBLEM.plant)
    drawn = pose_schedule_plot(schedule, str(tmp_path / "p.png"))
    assert (tmp_path / "p.png").stat().st_size > 0
    assert drawn["edges"] == [0.15, 0.3, 0.6]
    assert {"schedule (interpolated gains)", "pointwise optimum (sampled)",
            "single robust gain set over the range"} <= set(drawn["labels"])
    assert drawn["layout"]["axes"][0]["ylabel"] == "stiffness k [Nm/rad]"
    # the curve is the table's stiffness: at a node, K1 Ks / (Ks + K1 + K2)
    k = G030.K1 * 1180.0 / (1180.0 + G030.K1 + G030.K2)
    assert schedule.stiffness_at(0.3) == pytest.approx(k, rel=1e-12)


@pytest.mark.slow
def test_cell_over_the_rest_of_a_box_agrees_with_the_plain_verifier():
    """With another uncertain parameter (Bm ±20 %): the cell verdict over (Jj, Bm) and
    random members drawn in it, checked by the plain verifier, agree — verified means
    0 fail; not verified means the reported worst point fails."""
    table = acceptance_table()
    plant, design, req = PROBLEM.plant, PROBLEM.design, PROBLEM.requirements
    box = UncertaintyBox({"Bm": (0.8 * plant.Bm, 1.2 * plant.Bm)}, EMPTY.nominal)
    verdict = verify_cell(plant, design, req, box, table, 0)
    assert "Bm" in verdict.box.names and "Jj" in verdict.box.names
    rng = random.Random(5)
    low, high = table.breakpoints[:2]
    members = [(rng.uniform(low, high), rng.uniform(*box.ranges["Bm"])) for _ in range(DRAWS)]
    failed = [(jj, bm) for jj, bm in members
              if not synth.verify(replace(plant, Jj=jj, Bm=bm), table.gains_at(jj), design,
                                  req).verified]
    if verdict.verified:
        assert failed == []
    else:
        assert verdict.status == "not verified", verdict.failures()
        point = verdict.worst_points[0]
        assert not synth.verify(replace(plant, Jj=point["Jj"], Bm=point["Bm"]),
                                table.gains_at(point["Jj"]), design, req).verified


@pytest.mark.slow
def test_failing_cells_are_split_in_bounded_rounds_and_reported(monkeypatch):
    """The interpolation of the fixed table fails inside 0.3-0.6 kg m^2 whatever the cells
    (a new breakpoint gets the same interpolated gains): two rounds of splitting, the
    failing cell still reported with its reason, nothing exportable."""
    from synth.synthesis import pose_schedule as module

    monkeypatch.setattr(module, "_solve", _fake_solve(TABLE))
    result = module.pose_schedule(PROBLEM.plant, PROBLEM.design, PROBLEM.requirements, None,
                                  ("Jj", 0.3, 0.6), cells=1, split_rounds=2)
    assert not result.verified and result.status == "not verified"
    assert 2 <= len(result.cells) <= 4
    assert any("L2 disk" in c.reason for c in result.failing_cells())
    with pytest.raises(InputError, match="nothing to export"):
        result.exportable_table()


def test_a_breakpoint_infeasible_with_the_back_off_is_designed_without_it(monkeypatch):
    """The back-off is a margin for interpolation, not a requirement: a breakpoint with no
    gains at the tightened requirements gets the optimum at the real ones (the design
    step stands in; the cell's verification is the real one)."""
    from synth.synthesis import pose_schedule as module

    asked = []

    def design(task):
        plant, _design, requirements, _box, _deadline = task
        asked.append(requirements.phase_margin_deg)
        if requirements.phase_margin_deg > PROBLEM.requirements.phase_margin_deg:
            return None, "no feasible gains"  # as the two hip actuators of the example
        return {0.15: G015, 0.3: G030}.get(round(plant.Jj, 6)), ""

    monkeypatch.setattr(module, "_solve", design)
    schedule = module.pose_schedule(PROBLEM.plant, PROBLEM.design, PROBLEM.requirements, None,
                                    over=("Jj", 0.15, 0.3), cells=1, workers=1)
    assert schedule.table is not None and schedule.table.gains == (G015, G030)
    assert PROBLEM.requirements.phase_margin_deg + module.BACKOFF_DEG in asked
    assert schedule.cells[0].status == "verified", schedule.cells[0].reason
