"""The price of a box for a digital controller (issue 17 item 4): ``synth sweep sample-rate
--uncertain …`` (the robust digital optimum at each rate) and ``synth sweep uncertainty …
--sample-rate …`` (the robust digital optimum as the box widens at one rate). Every
verified point's gains are checked again, independently of the sweep, by the robust
digital verifier (and the continuous robust verifier) on its own box and rate; the plot,
the table, the ``--out`` files, checkpoint and ``--resume``, exit 1 for a point that does
not verify, and bad input (one line, exit 2)."""

from __future__ import annotations

import csv
import json
from dataclasses import replace

import pytest

from synth.analysis.robust import verify_robust
from synth.analysis.robust_digital import verify_robust_digital
from synth.cli import main
from synth.core.model import Gains
from synth.core.problem import load_problem
from synth.core.sampling import sampled_design
from synth.core.uncertainty import box_from_arguments
from synth.outputs.plots import sweep_plot
from synth.synthesis import robust_sweep
from synth.synthesis.checkpoint import checkpoint_path
from synth.synthesis.sweep import SweepPoint

PROBLEM = load_problem()  # valkyrie (paper Table I), 0.1 ms transport delay
REQUIREMENTS = replace(PROBLEM.requirements, psi_rad=0.3)
TINY = ["Jj=±2%"]  # a tiny box: each robust digital point in well under a minute


def independently_verified(gains: dict, box_items: list[str], rate_hz: float,
                           base=None) -> tuple[bool, bool]:
    """(continuous robust, robust digital) verdicts of ``gains`` over the box of
    ``box_items`` (or ``base``) at ``rate_hz`` (one sample of computation delay, the
    default estimator), computed here, not read from the sweep's file."""
    box = base if base is not None else box_from_arguments(box_items, PROBLEM.plant,
                                                           PROBLEM.design)
    gains = Gains(**gains)
    sampled = sampled_design(rate_hz, 1.0, None, PROBLEM.design)
    robust = verify_robust(PROBLEM.plant, gains, PROBLEM.design, REQUIREMENTS, box)
    digital = verify_robust_digital(PROBLEM.plant, gains, PROBLEM.design, REQUIREMENTS, box,
                                    sampled)
    return robust.verified, digital.verified


@pytest.fixture(scope="module")
def rate_sweep(tmp_path_factory):
    """``synth sweep sample-rate --from 2kHz --to 4kHz --steps 2 --uncertain Jj=±2%``."""
    folder = tmp_path_factory.mktemp("rate_box")
    out, figure = folder / "rates.json", folder / "rates.png"
    argv = ["sweep", "sample-rate", "--from", "2kHz", "--to", "4kHz", "--steps", "2",
            "--psi", "0.3", "--workers", "1", "--out", str(out), "--plot", str(figure)]
    for item in TINY:
        argv += ["--uncertain", item]
    return main(argv), out, figure


@pytest.mark.slow
def test_rate_sweep_over_a_box_verifies_each_rate_independently(rate_sweep):
    """Each rate's point is the robust digital optimum of the box; its gains pass the
    continuous robust and the robust digital verifiers run here on the box at that rate;
    the plot is written and the checkpoint removed."""
    code, out, figure = rate_sweep
    assert code == 0
    document = json.loads(out.read_text())
    assert document["complete"] and document["parameter"] == "sample_rate"
    assert document["uncertainty"] == {"Jj_kg_m2": pytest.approx([0.2842, 0.2958])}
    assert [p["sample_rate"] for p in document["points"]] == [2000.0, 4000.0]
    for point in document["points"]:
        assert point["success"] and point["robust"]["verified"]
        assert point["robust_digital"]["verified"]
        assert point["robust_digital"]["sampled_design"]["sample_rate_hz"] == (
            point["sample_rate"])
        assert independently_verified(point["gains"], TINY, point["sample_rate"]) == (
            True, True)
        assert 1 < point["stiffness_ratio"] < 10
    assert figure.stat().st_size > 0
    assert not checkpoint_path(out).exists()


@pytest.mark.slow
def test_rate_sweep_file_exports_with_both_box_verdicts_reverified(rate_sweep, tmp_path,
                                                                   capsys):
    """``synth export`` of the sweep's ``--out`` file re-verifies every point from its
    gains (never copies the file's verdicts): each row keeps both box verdicts and its
    own sample rate."""
    code, out, _ = rate_sweep
    assert code == 0
    table = tmp_path / "gains.csv"
    assert main(["export", str(out), "--format", "csv", "--out", str(table)]) == 0
    capsys.readouterr()
    rows = list(csv.DictReader(line for line in table.read_text().splitlines()
                               if not line.startswith("#")))
    assert [float(r["digital_sample_rate_hz"]) for r in rows] == [2000.0, 4000.0]
    assert {(r["robust_verified"], r["robust_digital_verified"]) for r in rows} == {
        ("True", "True")}


@pytest.fixture(scope="module")
def width_sweep(tmp_path_factory):
    """``synth sweep uncertainty --param Jj --from 1% --to 2% --steps 2 --sample-rate
    2kHz``, the narrower point's own solves made to fail (as a solve ending in a poor
    local optimum would): the monotone repair must verify the wider box's gains over the
    narrower box at the same rate and take them."""
    folder = tmp_path_factory.mktemp("width_box")
    out, figure = folder / "widths.json", folder / "widths.svg"
    solve = robust_sweep._solve_robust_point
    failed = []

    def flaky(task):
        box, sampled = task[3], task[4]
        assert sampled is not None and sampled.sample_rate_hz == 2000
        if box.ranges["Jj"][0] > 0.29 * 0.985:  # the narrower box: ±1 %
            failed.append(True)
            return {"success": False, "diagnosis": "made to fail by the test"}
        return solve(task)

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(robust_sweep, "_solve_robust_point", flaky)
        code = main(["sweep", "uncertainty", "--param", "Jj", "--from", "1%", "--to", "2%",
                     "--steps", "2", "--sample-rate", "2kHz", "--psi", "0.3", "--workers",
                     "1", "--out", str(out), "--plot", str(figure)])
    return code, out, figure, failed


@pytest.mark.slow
def test_uncertainty_sweep_at_a_rate_repairs_and_verifies_each_box(width_sweep):
    code, out, figure, failed = width_sweep
    assert code == 0 and len(failed) == 2  # the first solve and the re-solve
    document = json.loads(out.read_text())
    assert document["sampled_design"]["sample_rate_hz"] == 2000
    narrow, wide = document["points"]
    assert narrow["Jj_halfwidth_fraction"] == 0.01 and wide["Jj_halfwidth_fraction"] == 0.02
    assert narrow["repaired_from_halfwidth"] == 0.02
    assert narrow["gains"] == wide["gains"]
    assert narrow["stiffness_ratio"] >= wide["stiffness_ratio"] * (1 - 1e-9)
    for point, items in ((narrow, ["Jj=±1%"]), (wide, ["Jj=±2%"])):
        assert point["success"] and point["robust"]["verified"]
        assert point["robust_digital"]["verified"]
        assert point["robust_digital"]["uncertainty"]["Jj_kg_m2"] == pytest.approx(
            box_from_arguments(items, PROBLEM.plant, PROBLEM.design).to_dict()["Jj_kg_m2"])
        assert independently_verified(point["gains"], items, 2000) == (True, True)
    assert figure.read_text().count("<svg") == 1


def test_rate_sweep_table_and_csv(capsys, tmp_path):
    """The printed table (both box verdicts, at most 100 columns) and the CSV rows of a
    rate sweep over a box, its points given by a stand-in solver (the layout, not the
    numbers): each rate solved once, with its own controller."""
    out = tmp_path / "rates.csv"
    argv = ["sweep", "sample-rate", "--from", "2kHz", "--to", "4kHz", "--steps", "2",
            "--psi", "0.3", "--workers", "1", "--uncertain", "Jj=±2%", "--out", str(out)]
    solved = []

    def fake(task):
        solved.append(task[4].sample_rate_hz)
        return {"success": True, "verified": True, "stiffness_ratio": 2.0 + len(solved),
                "stiffness_nm_per_rad": 1180.0 * (2.0 + len(solved)),
                "gains": {"K1": 1.0, "B1": 1.0, "K2": 1.0, "B2": 1.0},
                "robust": {"verified": True, "uncertainty": {"Jj_kg_m2": [0.2842, 0.2958]}},
                "robust_digital": {"verified": True}, "diagnosis": ""}

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(robust_sweep, "_solve_robust_point", fake)
        code = main(argv)
    text = capsys.readouterr().out
    assert code == 0 and solved == [2000.0, 4000.0]
    assert "robust digital optimum at each sample rate over Jj" in text
    assert "robust (continuous)  robust digital  verified" in text
    assert max(len(line) for line in text.splitlines()) <= 100
    rows = list(csv.DictReader(out.read_text().splitlines()))
    assert [r["sample_rate_Hz"] for r in rows] == ["2000.0", "4000.0"]
    assert [r["stiffness_ratio"] for r in rows] == ["3.0", "4.0"]
    assert {r["robust_digital_verified"] for r in rows} == {"True"}
    assert "uncertainty" not in rows[0]  # one box for all points (the JSON header has it)
    assert not checkpoint_path(out).exists()


def test_a_point_that_does_not_verify_exits_1(capsys):
    """A point without a verified result: exit 1, and its row says which box verdict
    failed (the continuous one passed, the digital one did not)."""
    def fake(task):  # at 4 kHz the continuous box verdict passes, the digital one fails
        rate = task[4].sample_rate_hz
        if rate > 3000:
            return {"success": False, "diagnosis": "no robust gains: made to fail",
                    "verified": True, "robust": {"verified": True},
                    "robust_digital": {"verified": False}}
        return {"success": True, "verified": True, "stiffness_ratio": 2.0,
                "stiffness_nm_per_rad": 2360.0,
                "gains": {"K1": 1.0, "B1": 1.0, "K2": 1.0, "B2": 1.0},
                "robust": {"verified": True}, "robust_digital": {"verified": True}}

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(robust_sweep, "_solve_robust_point", fake)
        code = main(["sweep", "sample-rate", "--from", "2kHz", "--to", "4kHz", "--steps",
                     "2", "--uncertain", "Jj=±2%", "--workers", "1", "--json"])
    rows = json.loads(capsys.readouterr().out)["points"]
    assert code == 1 and [r["verified"] for r in rows] == [True, False]
    assert [r["robust_verified"] for r in rows] == [True, True]
    assert [r["robust_digital_verified"] for r in rows] == [True, False]


@pytest.mark.slow
def test_a_point_that_does_not_verify_is_an_x_in_the_plot(tmp_path):
    """No stiffness drawn for a point without a verified result: an ``x`` at its rate;
    the robust digital curve's label, and no Table I line (not a robust design)."""
    points = [SweepPoint(2000.0, {"success": True, "stiffness_ratio": 2.0}),
              SweepPoint(4000.0, {"success": False})]
    drawn = sweep_plot("sample_rate", points, PROBLEM, PROBLEM.design, REQUIREMENTS,
                       str(tmp_path / "r.png"), robust_digital=True)
    assert "not verified (no result)" in drawn["labels"]
    assert "synth, robust digital optimum (verified over the box)" in drawn["labels"]
    assert not any("gains (file's delay" in label for label in drawn["labels"])
    assert list(drawn["x"]) == [2.0, 4.0] and drawn["ratio"][0] == 2.0
    assert drawn["ratio"][1] != drawn["ratio"][1]  # NaN: no stiffness for the failed point


def test_interrupted_uncertainty_sweep_resumes_from_its_checkpoint(capsys, tmp_path):
    """``sweep uncertainty --sample-rate`` with ``--out``: interrupted after its first
    (widest) point, the checkpoint and a partial file hold it; ``--resume`` solves only
    the other point and removes the checkpoint; a resume with another rate is refused."""
    out = tmp_path / "widths.json"
    argv = ["sweep", "uncertainty", "--param", "Jj", "--from", "1%", "--to", "2%", "--steps",
            "2", "--sample-rate", "2kHz", "--workers", "1", "--out", str(out)]
    solved = []

    def fake(task, stop_after=None):
        if stop_after is not None and len(solved) == stop_after:
            raise KeyboardInterrupt
        solved.append(task[3].ranges["Jj"])
        return {"success": True, "verified": True, "stiffness_ratio": 1.0 + len(solved),
                "stiffness_nm_per_rad": 1180.0 * (1.0 + len(solved)),
                "gains": {"K1": 1.0, "B1": 1.0, "K2": 1.0, "B2": 1.0},
                "robust": {"verified": True}, "robust_digital": {"verified": True}}

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(robust_sweep, "_solve_robust_point", lambda t: fake(t, stop_after=1))
        assert main(argv) == 130
        assert "1 of 2 points finished" in capsys.readouterr().err
        partial = json.loads(out.read_text())
        assert not partial["complete"] and len(partial["points"]) == 1
        assert partial["points"][0]["Jj_halfwidth_fraction"] == 0.02  # widest first
        assert checkpoint_path(out).exists()
        assert main([*argv[:-2], "--sample-rate", "4kHz", "--out", str(out), "--resume"]
                    ) == 2
        assert "belongs to another sweep" in capsys.readouterr().err
        patch.setattr(robust_sweep, "_solve_robust_point", fake)
        assert main([*argv, "--resume"]) == 0
    assert len(solved) == 2 and solved[0][0] < solved[1][0]  # the wide box, then the narrow
    document = json.loads(out.read_text())
    assert document["complete"] and not checkpoint_path(out).exists()
    assert [p["Jj_halfwidth_fraction"] for p in document["points"]] == [0.01, 0.02]
    text = capsys.readouterr().out
    assert "robust digital optimum at 2000 Hz" in text and text.count("yes (yes/yes)") == 2


def test_digital_uncertainty_csv_from_half_width_0(capsys, tmp_path):
    """From 0 %: the first point has nothing uncertain (its result has no robust digital
    verdict: the nominal sampled-data one stands for the box); every row still has both
    box-verdict columns, and the table prints them."""
    out = tmp_path / "widths.csv"

    def fake(task):
        box = task[3]
        result = {"success": True, "verified": True, "stiffness_ratio": 2.0,
                  "stiffness_nm_per_rad": 2360.0,
                  "gains": {"K1": 1.0, "B1": 1.0, "K2": 1.0, "B2": 1.0},
                  "robust": {"verified": True, "uncertainty": box.to_dict()}}
        if box:
            result["robust_digital"] = {"verified": False}
            result["success"] = False
            result["diagnosis"] = "no robust gains: made to fail"
        return result

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(robust_sweep, "_solve_robust_point", fake)
        patch.setattr(robust_sweep, "verified_on", lambda *a: {"success": False})
        code = main(["sweep", "uncertainty", "--param", "Jj", "--from", "0%", "--to", "2%",
                     "--steps", "2", "--sample-rate", "2kHz", "--workers", "1", "--out",
                     str(out)])
    text = capsys.readouterr().out
    assert code == 1 and "yes (yes/yes)" in text and "no (yes/no)" in text
    assert "Jj ±2 %: not verified: no robust gains: made to fail" in text
    rows = list(csv.DictReader(out.read_text().splitlines()))
    assert [(r["robust_verified"], r["robust_continuous_verified"],
             r["robust_digital_verified"]) for r in rows] == [
        ("True", "True", "True"), ("False", "True", "False")]


@pytest.mark.parametrize("argv, message", [
    (["sweep", "sample-rate", "--from", "1kHz", "--to", "2kHz", "--sample-rate", "2kHz",
      "--uncertain", "Jj=±2%"], "not --sample-rate"),
    (["sweep", "sample-rate", "--from", "1kHz", "--to", "2kHz", "--steps", "1",
      "--uncertain", "Jj=±2%"], "at least 2 points"),
    (["sweep", "uncertainty", "--param", "Jj", "--from", "0%", "--to", "2%", "--steps", "1",
      "--sample-rate", "2kHz"], "at least 2 points"),
    (["sweep", "sample-rate", "--from", "1kHz", "--to", "2kHz", "--uncertain", "Jj=±2%",
      "--bound"], "leave out --bound"),
    (["sweep", "delay", "--from", "0.1ms", "--to", "1ms", "--uncertain", "Jj=±2%"],
     "sweeps one plant"),
    # a member the firmware cannot run (filter cutoff at or above fs/2): before any solve
    (["sweep", "sample-rate", "--from", "1kHz", "--to", "2kHz", "--filter", "450Hz",
      "--uncertain", "filter=±20%"], "uncertainty box member"),
    (["sweep", "uncertainty", "--param", "filter", "--from", "0%", "--to", "20%",
      "--filter", "900Hz", "--sample-rate", "2kHz"], "uncertainty box member"),
    (["sweep", "uncertainty", "--param", "Jj", "--from", "0%", "--to", "2%",
      "--sample-rate", "2kHz", "--resume"], "--resume needs the --out file"),
])
def test_bad_input_is_one_line_exit_2(argv, message, capsys):
    assert main([*argv, "--workers", "1"]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and err.startswith("synth: ")
