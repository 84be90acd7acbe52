"""Digital pose schedules (issue 19 item 2, last sentence; docs/theory.md §15, "The digital
controller"): the gain-ball enclosure of a schedule cell against point enclosures and the
exact digital polynomial, the tied Jj derivative against finite differences, a digital
cell's verdict against the plain digital verdict at random Jj, a failing cell reported
(exit 1, nothing written), the exports carrying the rate and bad input (one line, exit 2).
"""

from __future__ import annotations

import json
import math
import random
import shutil
import subprocess
from dataclasses import replace

import flint
import numpy as np
import pytest
import yaml
from test_ros2_control import schema_errors

from synth.analysis.digital import LOOPS, discrete_loops, sampled_design, verify_digital
from synth.analysis.robust_digital import (
    _arc,
    delay_pieces,
    enclose,
    gain_balls,
    mean_value_form,
    member_sampled,
)
from synth.analysis.scheduled import CellGains, cell_box, verify_digital_cell
from synth.cli import main
from synth.core.model import DesignModel, Gains, Plant
from synth.core.problem import Requirements, load_problem
from synth.core.schedule_table import ScheduleTable
from synth.core.uncertainty import UncertaintyBox
from synth.outputs.export import render_schedule
from synth.synthesis import pose_schedule as pose_module

PROBLEM = load_problem("problems/valkyrie.toml")
PLANT = Plant(0.44, 17.9, 1180.0, 0.29)
DESIGN = DesignModel(1e-4)  # the bundled problem's transport delay
SAMPLED = sampled_design(2000, 1.0, None, DESIGN)
EMPTY = UncertaintyBox.empty(PLANT, DESIGN)
# synth optimize --psi 0.3 --sample-rate 2kHz --joint-margin 0.1 (2.249 x Ks at Jj 0.29)
G = Gains(45821.95275384042, 220.3361524435552, -26630.321919013128, -166.63312714306997)
# a table over Jj 0.26-0.32 whose gains move by 3 % across the cell (not a design: the
# enclosure and its derivative are checked, and the verdict against the plain one)
TABLE = ScheduleTable("Jj", "kg m^2", (0.26, 0.32),
                      (Gains(*(0.97 * v for v in (G.K1, G.B1, G.K2, G.B2))), G))
LOOSE = Requirements(0.45)  # the fundamental's ψ of these gains at Jj 0.26 is 0.37 rad


def point_cell(box: UncertaintyBox, jj: float) -> UncertaintyBox:
    return box.with_range("Jj", jj, jj)


ZS = [_arc(t, t) for t in (1e-4, 0.01, 0.1, 0.5, 1.0, 2.0, 3.0)]


def test_gain_balls_hold_the_interpolated_gains_of_every_jj_of_the_cell():
    piece = cell_box(EMPTY, TABLE, 0)
    balls = gain_balls(CellGains(TABLE, 0), piece)
    for jj in np.linspace(0.26, 0.32, 41):
        g = TABLE.gains_at(float(jj))
        for ball, value in zip(balls, (g.K1, g.B1, g.K2, g.B2), strict=True):
            assert ball.contains(flint.arb(value)), (jj, ball, value)
    # a sub-cell's balls hold only its own slice: the end gains of the cell are outside
    sub = piece.with_range("Jj", 0.27, 0.28)
    assert not gain_balls(CellGains(TABLE, 0), sub)[0].contains(flint.arb(TABLE.gains[1].K1))


@pytest.mark.parametrize("loop", LOOPS)
def test_the_cell_enclosure_holds_the_point_enclosures_and_the_exact_polynomial(loop):
    """For Jj samples (λ tied), the fixed-gain point enclosure of the member lies inside the
    cell's gain-ball enclosure at every z tried; and the point enclosure is the member's
    digital characteristic (discrete_loops, another construction) up to a constant."""
    piece = cell_box(EMPTY, TABLE, 0)
    (_, n), = delay_pieces(piece, SAMPLED)
    cell = enclose(loop, piece, CellGains(TABLE, 0), SAMPLED, n)
    for jj in (0.26, 0.2677, 0.29, 0.3111, 0.32):
        member = point_cell(piece, jj)
        point = enclose(loop, member, TABLE.gains_at(jj), SAMPLED, n)
        poly = discrete_loops(replace(PLANT, Jj=jj), TABLE.gains_at(jj), SAMPLED,
                              (loop,))[loop].characteristic
        coeffs = [float(c) for c in poly.coeffs()]  # lowest power first
        ratios = []
        for z in ZS:
            assert cell.chi(z).contains(point.chi(z)), (loop, jj, z)
            value = point.chi(z)
            zc = complex(float(z.real.mid()), float(z.imag.mid()))
            exact = sum(c * zc ** k for k, c in enumerate(coeffs))
            ratios.append(complex(float(value.real.mid()), float(value.imag.mid())) / exact)
        assert max(abs(r / ratios[0] - 1) for r in ratios) < 1e-6, (loop, jj, ratios)


def test_the_tied_jj_derivative_holds_the_finite_difference_and_needs_the_gain_term():
    """The mean-value form's Jj slope of a narrow cell encloses the finite difference of
    chi(Jj, G(Jj)) (gains tied to Jj); the slope with the gains held fixed does not: the
    gain term dG/dJj is what the interpolated gains add."""
    piece = cell_box(EMPTY, TABLE, 0).with_range("Jj", 0.2899, 0.2901)
    (_, n), = delay_pieces(piece, SAMPLED)
    loop = "joint"
    tied = mean_value_form(enclose(loop, piece, CellGains(TABLE, 0), SAMPLED, n), loop, piece,
                           CellGains(TABLE, 0), SAMPLED, n)
    fixed_gains = TABLE.gains_at(0.29)
    fixed = mean_value_form(enclose(loop, piece, fixed_gains, SAMPLED, n), loop, piece,
                            fixed_gains, SAMPLED, n)
    h = 1e-7
    missed = 0
    for z in ZS[1:]:
        def chi(jj, z=z):
            value = enclose(loop, point_cell(piece, jj), TABLE.gains_at(jj), SAMPLED, n).chi(z)
            return complex(float(value.real.mid()), float(value.imag.mid()))

        fd = (chi(0.29 + h) - chi(0.29 - h)) / (2 * h)
        slope = tied.gradient(z)[0]
        assert slope.contains(flint.acb(fd.real, fd.imag)), (z, slope, fd)
        other = fixed.gradient(z)[0]
        missed += not other.contains(flint.acb(fd.real, fd.imag))
    assert missed >= 3  # the fixed-gain slope misses the tied derivative


@pytest.mark.slow
def test_a_digital_cell_verifies_and_random_jj_pass_the_plain_digital_verdict():
    verdict = verify_digital_cell(PLANT, DESIGN, LOOSE, EMPTY, TABLE, 0, SAMPLED)
    assert verdict.verified, verdict.failures()
    assert {c.status for c in verdict.stability} == {"certified"}
    assert verdict.worst["digital L2 disk"].point is not None  # searched along (Jj, λ(Jj))
    rng = random.Random(5)
    for _ in range(200):
        jj = rng.uniform(0.26, 0.32)
        plain = verify_digital(replace(PLANT, Jj=jj), TABLE.gains_at(jj), SAMPLED, LOOSE)
        assert plain.verified, (jj, [c.name for c in plain.failed()])


# breakpoint gains `synth schedule --over Jj=0.15:0.25 --cells 2 --sample-rate 2kHz` designed
# for Valkyrie (problems/valkyrie.toml: ψ 0.3 rad, PM 30°, 0.1 ms): fixed data here, so the
# test runs the verifiers, not the optimiser (the run: verified, worst sampled loss 1.73 %)
DESIGNED = ScheduleTable("Jj", "kg m^2", (0.15, 0.19364916731037082, 0.25), (
    Gains(48796.27486280484, 200.69286789329004, -24517.037791770763, -125.62513278248802),
    Gains(48672.02210431222, 201.28600179243054, -26588.743165038195, -133.2692766193976),
    Gains(48297.09176967158, 202.9872241462836, -28378.798004882214, -141.39467899762687)))


@pytest.mark.slow
@pytest.mark.parametrize("cell", [0, 1])
def test_a_designed_digital_schedule_verifies_and_200_random_jj_pass_the_plain_verdict(cell):
    """Each cell of the designed schedule is verified as the schedule judges it (digital
    and continuous cell verdicts), and 200 random Jj of the cell with the interpolated
    gains pass the plain digital verdict (the exact sampled-data check, independent of the
    cell certificate)."""
    sampled = sampled_design(2000, 1.0, None, PROBLEM.design)
    empty = UncertaintyBox.empty(PROBLEM.plant, PROBLEM.design)
    status, reason, verdict = pose_module._verify(
        (PROBLEM.plant, PROBLEM.design, PROBLEM.requirements, empty, DESIGNED, cell,
         (None, None), sampled))
    assert status == "verified", reason
    assert verdict["continuous"] == "verified" and verdict["robust_digital"]["verified"]
    low, high = DESIGNED.breakpoints[cell], DESIGNED.breakpoints[cell + 1]
    rng = random.Random(11 + cell)
    for _ in range(200):
        jj = rng.uniform(low, high)
        plain = verify_digital(replace(PROBLEM.plant, Jj=jj), DESIGNED.gains_at(jj), sampled,
                               PROBLEM.requirements)
        assert plain.verified, (jj, [c.name for c in plain.failed()])


@pytest.mark.slow
def test_a_cell_with_a_bad_end_is_not_verified_and_names_a_member():
    """Gains 1.6 x at Jj 0.32: the cell's digital joint loop has an unstable member, found
    as a counterexample the plain digital verdict confirms."""
    bad = ScheduleTable("Jj", "kg m^2", (0.26, 0.32),
                        (G, Gains(*(1.6 * v for v in (G.K1, G.B1, G.K2, G.B2)))))
    verdict = verify_digital_cell(PLANT, DESIGN, LOOSE, EMPTY, bad, 0, SAMPLED)
    assert verdict.status == "not verified"
    assert verdict.failures()
    if verdict.confirmed is not None:
        assert verdict.confirmed["confirms"] and not verdict.confirmed["verified"]


def fake_solve(gains_of):
    """A stand-in for the breakpoint designs (``pose_schedule._solve``): the given gains at
    each plant's Jj, no optimiser (the cell verification under test is real)."""
    def solve(task):
        plant, _design, _requirements, _box, _deadline, *rest = task
        assert rest and rest[0] is not None  # the designs are asked for the digital loop
        return gains_of(plant.Jj), ""
    return solve


@pytest.mark.slow
def test_a_schedule_with_a_failing_cell_reports_it_exits_1_and_writes_nothing(
        tmp_path, monkeypatch, capsys):
    """Forced bad gains at the upper breakpoint: the second cell fails, is reported on
    stderr with the digital verdict's reason, exit 1, --out not written."""
    def gains_of(jj):
        return G if jj < 0.3 else Gains(*(1.6 * v for v in (G.K1, G.B1, G.K2, G.B2)))

    monkeypatch.setattr(pose_module, "_solve", fake_solve(gains_of))
    out = tmp_path / "s.json"
    code = main(["schedule", "--over", "Jj=0.26:0.34", "--cells", "2", "--sample-rate",
                 "2kHz", "--psi", "0.45", "--workers", "1", "--out", str(out)])
    captured = capsys.readouterr()
    assert code == 1
    assert not out.exists()
    assert "digital controller: 2000 Hz" in captured.out
    lines = [ln for ln in captured.err.splitlines() if ln.startswith("synth: cell Jj")]
    assert lines and all("0.26-" not in ln for ln in lines), captured.err
    assert "not verified" in lines[0] and "digital 2000 Hz" in captured.err
    assert "not written" in captured.err


@pytest.mark.parametrize("argv, words", [
    (["--over", "Jj=0.15:0.25", "--sample-rate", "0Hz"], "sample rate"),
    (["--over", "Jj=0.15:0.25", "--sample-rate", "100Hz", "--filter", "100Hz"], "filter"),
    (["--over", "Jj=0.15:0.25", "--compute-delay", "1"], "--sample-rate"),
    (["--stiffness", "1000:2000", "--sample-rate", "2kHz"], "pose schedule"),
    (["--over", "Jj=0.25:0.15", "--sample-rate", "2kHz"], "LO < HI"),
])
def test_bad_digital_schedule_input_is_one_line_exit_2(argv, words, capsys):
    code = main(["schedule", *argv])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1 and err[0].startswith("synth: ") and words in err[0], err


# --------------------------------------------------------------------------- exports

TIMING = {"sample_rate_hz": 2000.0, "compute_delay_samples": 1.0, "velocity": "backward",
          "delay_s": 1e-4, "filter_cutoff_rad_s": None}
SUMMARY = {"verified": True, "cells": 1, "worst_loss": 0.01,
           "stiffness_low_nm_per_rad": 2.0e3, "stiffness_high_nm_per_rad": 2.1e3,
           "psi_rad": 0.3, "phase_margin_deg": 30.0, "delay_s": 1e-4,
           "filter_cutoff_rad_s": None, "uncertainty": ""}
METADATA = {"tool": "synth test", "robot": "leg", "robot_sha256": "ab" * 32}


def schedules():
    return [("knee", TABLE, {**SUMMARY, "sampled_design": TIMING}),
            ("hip", TABLE, {**SUMMARY, "sampled_design": None})]


def test_the_ros2_schedule_file_carries_the_rate_and_the_estimator_of_a_digital_joint():
    params = yaml.safe_load(render_schedule("ros2", METADATA, schedules(), "leg_controller",
                                            []))["leg_controller"]["ros__parameters"]
    knee, hip = params["gains"]["knee"], params["gains"]["hip"]
    estimator = SAMPLED.sample_rate_hz  # backward difference: b0 = fs, b1 = -fs, a1 = 0
    assert knee["sample_rate_hz"] == 2000.0 and knee["velocity_estimator"] == "backward"
    assert knee["compute_delay_samples"] == 1.0 and knee["transport_delay_s"] == 1e-4
    assert knee["estimator_b0"] == estimator and knee["estimator_b1"] == -estimator
    assert params["verification"]["knee"]["digitally_verified"] is True
    assert hip["sample_rate_hz"] == 0.0 and "velocity_estimator" not in hip
    assert params["verification"]["hip"]["digitally_verified"] is False
    schema = yaml.safe_load(render_schedule("ros2-schema", METADATA, schedules(),
                                            "leg_controller"))["leg_controller"]
    assert schema_errors(schema, params) == []  # the digital keys are declared


def test_the_c_schedule_header_compiles_and_carries_each_joints_timing(tmp_path):
    compiler = shutil.which("gcc") or shutil.which("cc")
    if compiler is None:
        pytest.skip("no C compiler (gcc/cc) on this machine")
    (tmp_path / "synth_schedule.h").write_text(render_schedule("c-header", METADATA,
                                                               schedules()))
    (tmp_path / "main.c").write_text(
        '#include <stdio.h>\n#include "synth_schedule.h"\nint main(void)\n{\n'
        "    const synth_schedule_timing_t *t = synth_schedule(0)->timing;\n"
        '    printf("%.17g %.17g %.17g %s %.17g\\n", t->sample_rate_hz, t->estimator_b0,\n'
        "           t->compute_delay_samples, t->velocity, synth_schedule(1)->timing->"
        "sample_rate_hz);\n    return 0;\n}\n")
    program = tmp_path / "main"
    subprocess.run([compiler, "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-o",
                    str(program), str(tmp_path / "main.c")], check=True, capture_output=True,
                   timeout=60)
    rate, b0, delay, velocity, other = subprocess.run(
        [str(program)], check=True, capture_output=True, text=True, timeout=60).stdout.split()
    assert (float(rate), float(b0), float(delay), velocity, float(other)) == (
        2000.0, 2000.0, 1.0, "backward", 0.0)


ROBOT = """
name = "r"
controller = "c"
[design]
delay_s = 1.0e-4
sample_rate_hz = 2000.0

[[joint]]
name = "knee"
problem = "valkyrie"
jj_range_kg_m2 = [0.26, 0.32]

[[joint]]
name = "hip"
problem = "valkyrie"
jj_range_kg_m2 = [0.26, 0.32]
[joint.design]
sample_rate_hz = 4000.0
velocity = "tustin"
"""


def test_a_robot_joint_with_a_rate_is_scheduled_digitally(tmp_path):
    from synth.core.robot import load_robot
    from synth.synthesis.robot import joint_sampled

    path = tmp_path / "r.toml"
    path.write_text(ROBOT, encoding="utf-8")
    knee, hip = load_robot(str(path)).joints
    assert joint_sampled(knee) == sampled_design(2000.0, 1.0, None, knee.problem.design)
    assert joint_sampled(hip).sample_rate_hz == 4000.0 and joint_sampled(hip).velocity == "tustin"
    assert knee.identity != hip.identity
    assert math.isclose(joint_sampled(knee).delay_s, 1e-4)
    assert member_sampled(joint_sampled(knee), knee.problem.design) == joint_sampled(knee)


def test_a_digital_schedule_document_reads_back_with_its_rate():
    schedule = pose_module.PoseSchedule("Jj", 0.26, 0.32, TABLE, [
        pose_module.Cell(0.26, 0.32, "verified")], [], {"success": False}, PLANT, {}, "",
        {"sampled_design": TIMING})
    again = pose_module.PoseSchedule.from_dict(json.loads(json.dumps(schedule.to_dict())))
    assert again.sampled == SAMPLED


@pytest.mark.slow
def test_a_robot_joint_with_a_rate_is_verified_digitally_and_exported_with_its_rate(
        tmp_path, monkeypatch, capsys):
    """``synth robot`` on a one-joint robot with a 2 kHz rate: the breakpoint designs stand
    in (fixed gains; the digital loop is what they are asked for), the cell verification is
    real; the ros2_control file and the C header carry the rate and the estimator."""
    monkeypatch.setattr(pose_module, "_solve", fake_solve(TABLE.gains_at))
    robot = tmp_path / "r.toml"
    robot.write_text('name = "r"\ncontroller = "c"\ncells = 1\n[design]\ndelay_s = 1.0e-4\n'
                     "sample_rate_hz = 2000.0\n[requirements]\npsi_rad = 0.45\n"
                     'phase_margin_deg = 30.0\n[[joint]]\nname = "knee"\n'
                     'problem = "valkyrie"\njj_range_kg_m2 = [0.26, 0.32]\n', encoding="utf-8")
    code = main(["robot", str(robot), "--out", str(tmp_path / "build"), "--workers", "1"])
    printed = capsys.readouterr()
    assert code == 0, printed
    assert "digital joints (each cell verified at the rate and in continuous time): knee " \
           "2000 Hz" in printed.out
    record = json.loads((tmp_path / "build" / "joints" / "knee.json").read_text())
    assert record["summary"]["sampled_design"]["sample_rate_hz"] == 2000.0
    cell = record["schedule"]["cells"][0]
    assert cell["status"] == "verified" and cell["verdict"]["robust_digital"]["verified"]
    params = yaml.safe_load((tmp_path / "build" / "ros2_control.yaml").read_text())
    knee = params["c"]["ros__parameters"]["gains"]["knee"]
    assert knee["sample_rate_hz"] == 2000.0 and knee["velocity_estimator"] == "backward"
    schema = yaml.safe_load((tmp_path / "build" / "ros2_control_schema.yaml").read_text())
    assert schema_errors(schema["c"], params["c"]["ros__parameters"]) == []
    header = (tmp_path / "build" / "synth_schedule.h").read_text()
    assert "synth_knee_timing = {2000.0," in header and "digital 2000 Hz" in header
