"""Robot files (synth.core.robot) and the exports of `synth robot`: every bad input is one
line and exit 2; the ros2_control file parses and has the per-joint layout; the C header
compiles and its interpolation equals ScheduleTable.gains_at."""

from __future__ import annotations

import random
import shutil
import subprocess
import textwrap

import pytest
import yaml
from test_ros2_control import schema_errors

from synth.cli import main
from synth.core.errors import InputError
from synth.core.model import Gains
from synth.core.robot import load_robot
from synth.core.schedule_table import ScheduleTable
from synth.outputs.export import render_schedule

PLANT = """
[joint.plant]
Jm_kg_m2 = 0.44
Bm_nm_s_per_rad = 17.9
Ks_nm_per_rad = 1500.0
"""
GOOD = f"""
name = "two"
controller = "leg_controller"
cells = 2
[design]
delay_s = 1.0e-4
[requirements]
psi_rad = 0.3
phase_margin_deg = 30.0

[[joint]]
name = "knee"
problem = "valkyrie"
jj_range_kg_m2 = [0.25, 0.35]

[[joint]]
name = "hip"
jj_range_kg_m2 = [0.2, 0.3]
target_loss = "2%"
{PLANT}
[joint.uncertainty]
Ks_nm_per_rad = "±5%"
[joint.requirements]
psi_rad = 0.25
"""


def write(tmp_path, text: str, name: str = "robot.toml"):
    path = tmp_path / name
    path.write_text(textwrap.dedent(text), encoding="utf-8")
    return path


def test_robot_file_merges_problem_file_robot_wide_and_joint_values(tmp_path):
    robot = load_robot(write(tmp_path, GOOD))
    assert robot.name == "two" and robot.controller == "leg_controller"
    knee, hip = robot.joints
    # the bundled valkyrie actuator, Jj replaced by the range, robot-wide design
    assert (knee.problem.plant.Jm, knee.problem.plant.Ks) == (0.44, 1180.0)
    assert knee.jj_range == (0.25, 0.35) and 0.25 <= knee.problem.plant.Jj <= 0.35
    assert knee.problem.design.delay_s == 1e-4 and knee.cells == 2
    assert knee.target_loss is None and not knee.box
    # inline plant; the joint's psi over the robot's, the robot's phase margin kept
    assert hip.problem.plant.Ks == 1500.0
    assert hip.problem.requirements.psi_rad == 0.25
    assert hip.problem.requirements.phase_margin_deg == 30.0
    assert hip.target_loss == pytest.approx(0.02)
    assert hip.box.ranges == {"Ks": pytest.approx((1425.0, 1575.0))}
    # the identity follows what defines the schedule, not the file's layout
    again = load_robot(write(tmp_path, GOOD.replace("cells = 2", "cells = 2 # same"), "b.toml"))
    assert [j.identity for j in again.joints] == [j.identity for j in robot.joints]
    other = load_robot(write(tmp_path, GOOD.replace("[0.25, 0.35]", "[0.25, 0.36]"), "c.toml"))
    assert other.joints[0].identity != knee.identity
    assert other.joints[1].identity == hip.identity


def test_robot_wide_values_beat_the_actuator_file_and_joint_values_beat_both(tmp_path):
    text = GOOD.replace("[0.25, 0.35]\n", "[0.25, 0.35]\n[joint.design]\ndelay_s = 2.0e-4\n")
    knee = load_robot(write(tmp_path, text)).joints[0]
    assert knee.problem.design.delay_s == 2e-4  # valkyrie.toml says 1e-4, the robot 1e-4
    wide = load_robot(write(tmp_path, GOOD.replace("delay_s = 1.0e-4", "delay_s = 3.0e-4"),
                            "w.toml")).joints[0]
    assert wide.problem.design.delay_s == 3e-4


def test_a_problem_path_is_relative_to_the_robot_file(tmp_path):
    folder = tmp_path / "actuators"
    folder.mkdir()
    from synth.core.problem import bundled_problem_path

    (folder / "knee.toml").write_text(bundled_problem_path().read_text().replace(
        "1180.0", "2222.0"), encoding="utf-8")
    robot = load_robot(write(tmp_path, GOOD.replace('"valkyrie"', '"actuators/knee.toml"')))
    assert robot.joints[0].problem.plant.Ks == 2222.0
    # an actuator file with a link-inertia range (synth new --link-inertia LO:HI writes one)
    (folder / "knee.toml").write_text(bundled_problem_path().read_text() + "\n[uncertainty]\n"
                                      "Jj_kg_m2 = [0.2, 0.6]\n", encoding="utf-8")
    with pytest.raises(InputError, match=r"overlaps \S*actuators/knee.toml's \[uncertainty\]"):
        load_robot(write(tmp_path, GOOD.replace('"valkyrie"', '"actuators/knee.toml"')))
    robot = load_robot(write(tmp_path, GOOD.replace('"valkyrie"', '"actuators/knee.toml"')
                             .replace("jj_range_kg_m2 = [0.25, 0.35]\n", "")))
    assert robot.joints[0].jj_range == (0.2, 0.6) and not robot.joints[0].box


def test_an_uncertainty_jj_range_of_the_actuator_becomes_the_schedule_range(tmp_path):
    text = GOOD.replace('jj_range_kg_m2 = [0.2, 0.3]\n', '').replace(
        'Ks_nm_per_rad = "±5%"', 'Ks_nm_per_rad = "±5%"\nJj_kg_m2 = [0.2, 0.45]')
    hip = load_robot(write(tmp_path, text)).joints[1]
    assert hip.jj_range == (0.2, 0.45) and set(hip.box.ranges) == {"Ks"}


BAD = {
    "reversed range": (GOOD.replace("[0.25, 0.35]", "[0.35, 0.25]"), "is reversed"),
    "empty range": (GOOD.replace("[0.25, 0.35]", "[0.3, 0.3]"), "is empty"),
    "negative range": (GOOD.replace("[0.25, 0.35]", "[-0.1, 0.3]"), "must be positive"),
    "range of one number": (GOOD.replace("[0.25, 0.35]", "[0.3]"), "expected [LOW, HIGH]"),
    "range of text": (GOOD.replace("[0.25, 0.35]", '["a", "b"]'), "expected [LOW, HIGH]"),
    "overlap with [uncertainty] Jj": (GOOD.replace('Ks_nm_per_rad = "±5%"',
                                                   'Jj_kg_m2 = "±10%"'), "overlaps"),
    "overlap with robot-wide [uncertainty] Jj": (
        GOOD.replace("[requirements]\npsi", "[uncertainty]\nJj_kg_m2 = [0.1, 0.5]\n"
                     "[requirements]\npsi"), "overlaps"),
    "Jj in the joint's plant": (GOOD.replace("Ks_nm_per_rad = 1500.0",
                                             "Ks_nm_per_rad = 1500.0\nJj_kg_m2 = 0.3"),
                                "give Jj twice"),
    "no range": (GOOD.replace("jj_range_kg_m2 = [0.2, 0.3]\n", ""), "missing jj_range"),
    "duplicate names": (GOOD.replace('name = "hip"', 'name = "knee"'), "named twice"),
    "unknown joint key": (GOOD.replace("jj_range_kg_m2 = [0.2", "jj_rang_kg_m2 = [0.2"),
                          "did you mean 'jj_range_kg_m2'"),
    "unknown plant key": (GOOD.replace("Ks_nm_per_rad = 1500.0", "Ks_nm_per_ra = 1500.0"),
                          "did you mean 'Ks_nm_per_rad'"),
    "unknown top-level key": (GOOD.replace("cells = 2", "cell = 2"), "did you mean 'cells'"),
    "unknown requirement": (GOOD.replace("psi_rad = 0.25", "psi_ra = 0.25"),
                            "did you mean 'psi_rad'"),
    "missing problem file": (GOOD.replace('"valkyrie"', '"nowhere.toml"'),
                             "no such problem file"),
    "a result file as actuator": (GOOD.replace('"valkyrie"', '"r.json"'), "not a result"),
    "no actuator": (GOOD.replace(PLANT, ""), "no actuator"),
    "bad joint name": (GOOD.replace('name = "hip"', 'name = "hip joint"'), "a ROS joint name"),
    "bad controller": (GOOD.replace('"leg_controller"', '"leg-controller"'), "ROS node name"),
    "no joints": ("name = 'x'\n", "no joints"),
    "joint not a table": ("joint = 3\n", "array of tables"),
    "bad cells": (GOOD.replace("cells = 2", "cells = 0"), "integer from 1"),
    "bad target loss": (GOOD.replace('"2%"', "1.5"), "target_loss"),
    "nominal outside a box range": (GOOD.replace('"±5%"', "[1600.0, 1700.0]"),
                                    "excludes the nominal"),
    "not TOML": ("[[joint]\n", "not valid TOML"),
    "a bad psi": (GOOD.replace("psi_rad = 0.25", "psi_rad = 7.0"), "psi_rad"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_robot_files_are_one_line_and_exit_2(case, tmp_path, capsys):
    text, expected = BAD[case]
    path = write(tmp_path, text)
    with pytest.raises(InputError, match=expected.replace("[", r"\[").replace("(", r"\(")):
        load_robot(path)
    assert main(["robot", str(path), "--out", str(tmp_path / "build")]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert len(captured.err.strip().splitlines()) == 1, captured.err
    assert captured.err.startswith("synth: ") and expected in captured.err
    assert not (tmp_path / "build").exists()  # nothing written before the input is good


def test_a_missing_robot_file_and_a_bad_out_folder_are_one_line(tmp_path, capsys):
    assert main(["robot", str(tmp_path / "none.toml"), "--out", str(tmp_path / "b")]) == 2
    assert "no such robot file" in capsys.readouterr().err
    path = write(tmp_path, GOOD)
    (tmp_path / "file").write_text("x")
    assert main(["robot", str(path), "--out", str(tmp_path / "file")]) == 2
    assert "not a folder" in capsys.readouterr().err
    assert main(["robot", str(path), "--out", str(tmp_path / "a" / "b")]) == 2
    assert "does not exist" in capsys.readouterr().err


# --------------------------------------------------------------------------- exports


def tables(seed: int = 1) -> list[tuple[str, ScheduleTable, dict]]:
    """Tables of three joints with awkward numbers (the format, not a design: the
    exports are checked against ScheduleTable itself)."""
    rng = random.Random(seed)
    out = []
    for name, count in (("hip_yaw", 2), ("knee", 5), ("ankle_roll", 3)):
        xs = sorted(rng.uniform(0.05, 2.0) for _ in range(count))
        gains = [Gains(rng.uniform(1e4, 9e4) / 3, rng.uniform(100, 2000) / 7,
                       -rng.uniform(1e4, 5e4) / 11, -rng.uniform(10, 2000) / 13)
                 for _ in range(count)]
        summary = {"verified": True, "cells": count - 1, "worst_loss": 0.0123,
                   "stiffness_low_nm_per_rad": 1.0e4, "stiffness_high_nm_per_rad": 1.1e4,
                   "psi_rad": 0.3, "phase_margin_deg": 30.0, "delay_s": 1e-4,
                   "filter_cutoff_rad_s": None, "uncertainty": "Ks 1425-1575 Nm/rad"}
        out.append((name, ScheduleTable("Jj", "kg m^2", tuple(xs), tuple(gains)), summary))
    return out


METADATA = {"tool": "synth test", "robot": "leg */ /* ??=", "robot_sha256": "ab" * 32}


def test_ros2_file_parses_and_has_the_per_joint_layout():
    schedules = tables()
    text = render_schedule("ros2", METADATA, schedules, "leg_controller", ["hip_pitch"])
    assert "# NOT exported (not verified): hip_pitch" in text
    tree = yaml.safe_load(text)
    assert list(tree) == ["leg_controller"]
    params = tree["leg_controller"]["ros__parameters"]
    assert params["joints"] == ["hip_yaw", "knee", "ankle_roll"]
    assert set(params["gains"]) == set(params["verification"]) == set(params["joints"])
    for name, table, _ in schedules:
        joint = params["gains"][name]
        assert joint["interpolation"] == "linear"
        assert joint["jj_breakpoints_kg_m2"] == list(table.breakpoints)
        for key in ("k1", "b1", "k2", "b2"):  # one element per breakpoint, exact
            assert joint[key] == [getattr(g, key.upper()) for g in table.gains]
        assert all(isinstance(v, float) for v in joint["k1"] + joint["jj_breakpoints_kg_m2"])
        check = params["verification"][name]
        assert check["verified"] is True and check["cells"] == len(table.breakpoints) - 1
        assert check["worst_loss"] == 0.0123 and check["uncertainty"].startswith("Ks")


def _compiler():
    compiler = shutil.which("gcc") or shutil.which("cc")
    if compiler is None:
        pytest.skip("no C compiler (gcc/cc) on this machine: install gcc to run this test")
    return compiler


MAIN = r"""
#include <stdio.h>
#include <stdlib.h>
#include "synth_schedule.h"
int main(int argc, char **argv)
{
    int index = atoi(argv[1]), i;
    const synth_schedule_t *s = synth_schedule(index);
    for (i = 2; i < argc; ++i) {
        synth_gains_t g;
        int code = synth_schedule_gains_at(s, strtod(argv[i], 0), &g);
        printf("%d %.17g %.17g %.17g %.17g\n", code, g.K1, g.B1, g.K2, g.B2);
    }
    if (synth_knee_gains_at(0.0, &(synth_gains_t){0}) != 1) return 3;
    return synth_schedule(SYNTH_JOINT_COUNT) == 0 ? 0 : 4;
}
"""


def test_c_header_compiles_and_interpolates_as_the_python_table(tmp_path):
    compiler = _compiler()
    schedules = tables(seed=7)
    (tmp_path / "synth_schedule.h").write_text(render_schedule("c-header", METADATA, schedules))
    (tmp_path / "main.c").write_text(MAIN)
    program = tmp_path / "main"
    subprocess.run([compiler, "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-O2",
                    "-o", str(program), str(tmp_path / "main.c")], check=True,
                   capture_output=True, timeout=60)
    rng = random.Random(3)
    worst = 0.0
    for index, (_, table, _) in enumerate(schedules):
        low, high = table.low, table.high
        values = [rng.uniform(low, high) for _ in range(300)]
        values += [*table.breakpoints, low - 0.1, high + 0.1, low * (1 - 1e-15), high]
        printed = subprocess.run([str(program), str(index), *map(repr, values)], check=True,
                                 capture_output=True, text=True, timeout=60).stdout.split("\n")
        for value, line in zip(values, printed, strict=False):
            code, *numbers = line.split()
            expected = table.gains_at(value)
            assert int(code) == (0 if low <= value <= high else 1)
            for got, want in zip(map(float, numbers), (expected.K1, expected.B1, expected.K2,
                                                       expected.B2), strict=True):
                worst = max(worst, abs(got - want) / max(abs(want), 1.0))
    assert worst <= 1e-12, worst


# --------------------------------------------------------------------------- real runs

TINY = """
name = "tiny"
controller = "tiny_controller"
cells = 1
[design]
delay_s = 1.0e-4
[requirements]
psi_rad = 0.3
phase_margin_deg = 30.0

[[joint]]
name = "knee"
problem = "valkyrie"
jj_range_kg_m2 = [0.25, 0.3]

[[joint]]
name = "ankle"
jj_range_kg_m2 = [0.1, 0.12]
[joint.plant]
Jm_kg_m2 = 0.3
Bm_nm_s_per_rad = 12.0
Ks_nm_per_rad = 800.0
"""
# no gains meet it: with a delay, |1 + L| >= 2 sin(PM/2) >= 1 cannot hold at every frequency
FAILING = """
[[joint]]
name = "wrist"
problem = "valkyrie"
jj_range_kg_m2 = [0.25, 0.3]
[joint.requirements]
phase_margin_deg = 65.0
"""


def files_of(folder) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*"))
            if p.is_file()}


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """The tiny robot and a joint that cannot be verified, on 2 local processes."""
    import contextlib
    import io

    folder = tmp_path_factory.mktemp("robot")
    robot = folder / "tiny.toml"
    robot.write_text(TINY + FAILING, encoding="utf-8")
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        code = main(["robot", str(robot), "--out", str(folder / "build"), "--workers", "2"])
    return {"robot": robot, "build": folder / "build", "code": code, "stdout": out.getvalue(),
            "files": files_of(folder / "build")}


@pytest.mark.slow
def test_a_robot_run_schedules_verifies_and_exports_the_verified_joints(built):
    assert built["code"] == 1  # the wrist's cell cannot be verified
    lines = built["stdout"].splitlines()
    assert all(len(line) <= 100 for line in lines)
    rows = {line.split()[0]: line for line in lines[2:5]}
    assert rows["knee"].endswith("verified") and rows["ankle"].endswith("verified")
    assert "x Ks" in rows["knee"] and rows["wrist"].endswith("NOT VERIFIED")
    assert any(line.startswith("wrist: not verified, not exported: ") for line in lines)
    assert "60 deg" in built["stdout"]  # the reason, in the failing cell's own words
    assert set(built["files"]) == {"joints/knee.json", "joints/ankle.json", "joints/wrist.json",
                                   "robot.json", "ros2_control.yaml",
                                   "ros2_control_schema.yaml", "synth_schedule.h",
                                   "plots/knee.png", "plots/ankle.png", "plots/wrist.png"}
    params = yaml.safe_load(built["files"]["ros2_control.yaml"])["tiny_controller"][
        "ros__parameters"]
    assert params["joints"] == ["knee", "ankle"]  # the wrist is not exported
    schema = yaml.safe_load(built["files"]["ros2_control_schema.yaml"])["tiny_controller"]
    assert schema_errors(schema, params) == []
    broken = yaml.safe_load(built["files"]["ros2_control.yaml"])["tiny_controller"][
        "ros__parameters"]
    del broken["gains"]["ankle"]["b2"]
    broken["gains"]["knee"]["jj_breakpoints_kg_m2"][0] = -0.1
    broken["verification"]["knee"]["cells"] = 2.0
    errors = schema_errors(schema, broken)
    assert any("b2: required" in e for e in errors)
    assert any("lower_element_bounds" in e for e in errors)
    assert any("cells: 2.0 is not int" in e for e in errors)
    header = built["files"]["synth_schedule.h"].decode()
    assert "synth_knee_gains_at" in header and "wrist" not in header.split("*/", 1)[1]
    for joint in ("knee", "ankle"):
        import json

        record = json.loads(built["files"][f"joints/{joint}.json"])
        table = ScheduleTable.from_dict(record["table"])
        assert record["summary"]["verified"] and record["schedule"]["verified"]
        assert params["gains"][joint]["jj_breakpoints_kg_m2"] == list(table.breakpoints)
        assert params["gains"][joint]["k1"] == [g.K1 for g in table.gains]
        assert table.low == record["summary"]["jj_range_kg_m2"][0]
        assert table.high == record["summary"]["jj_range_kg_m2"][1]


@pytest.mark.slow
def test_a_rerun_reuses_every_finished_joint_and_writes_the_same_files(built, monkeypatch,
                                                                        capsys):
    import synth.synthesis.robot as runner

    def refuse(task):
        raise AssertionError(f"joint {task[0].name} scheduled again")

    monkeypatch.setattr(runner, "schedule_joint", refuse)
    assert main(["robot", str(built["robot"]), "--out", str(built["build"])]) == 1
    assert capsys.readouterr().out == built["stdout"]
    assert files_of(built["build"]) == built["files"]
    # the same joints without the failing one: their files are reused, every joint verified
    fine = built["robot"].with_name("fine.toml")
    fine.write_text(TINY, encoding="utf-8")
    other = built["build"].with_name("fine_build")
    other.mkdir()
    (other / "joints").mkdir()
    for joint in ("knee", "ankle"):
        (other / "joints" / f"{joint}.json").write_bytes(built["files"][f"joints/{joint}.json"])
    assert main(["robot", str(fine), "--out", str(other), "--json"]) == 0
    import json

    summary = json.loads(capsys.readouterr().out)
    assert [j["joint"] for j in summary["joints"]] == ["knee", "ankle"]
    assert all(j["verified"] for j in summary["joints"])


@pytest.mark.slow
def test_an_interrupted_run_resumes_on_dask_with_a_killed_worker_and_loses_nothing(
        built, tmp_path, capsys):
    """The run interrupted after two joints (the knee's file is missing), resumed on a Dask
    LocalCluster whose busy worker is SIGKILLed while it schedules the knee: the scheduler
    runs the knee again, the finished joints are not redone, and every file equals the
    uninterrupted local run's."""
    import os
    import signal
    import threading
    import time

    distributed = pytest.importorskip("dask.distributed")
    build = tmp_path / "build"
    for name, data in built["files"].items():
        if name not in ("joints/knee.json", "ros2_control.yaml", "ros2_control_schema.yaml",
                        "synth_schedule.h"):
            (build / name).parent.mkdir(parents=True, exist_ok=True)
            (build / name).write_bytes(data)
    kept = {n: (build / n).stat().st_mtime_ns for n in ("joints/ankle.json",
                                                        "joints/wrist.json")}
    killed = []
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster.scheduler_address) as observer:
        def kill_the_busy_worker():
            deadline = time.time() + 300
            while time.time() < deadline and not killed:
                busy = [w for w, keys in observer.processing().items() if keys]
                if busy:
                    time.sleep(2.0)  # inside the knee's schedule
                    pid = observer.run(os.getpid, workers=[busy[0]])[busy[0]]
                    os.kill(pid, signal.SIGKILL)
                    killed.append(busy[0])
                time.sleep(0.2)

        killer = threading.Thread(target=kill_the_busy_worker, daemon=True)
        killer.start()
        code = main(["robot", str(built["robot"]), "--out", str(build),
                     "--scheduler", cluster.scheduler_address])
        killer.join(timeout=5)
    assert killed, "no worker was busy"
    assert code == 1
    assert capsys.readouterr().out == built["stdout"].replace(str(built["build"]), str(build))
    assert files_of(build) == built["files"]
    assert {n: (build / n).stat().st_mtime_ns for n in kept} == kept


def test_a_killed_local_worker_is_one_line_exit_1_and_keeps_the_finished_joints(
        tmp_path, monkeypatch, capsys):
    """A local worker process killed mid-run (the pool breaks): the joints finished so far
    stay in build/joints/ (each was written when it finished) and the line says to rerun."""
    from concurrent.futures.process import BrokenProcessPool

    import synth.synthesis.sweep as sweep

    def broken(tasks, solve, workers, scheduler, progress, finished, on_result):
        raise BrokenProcessPool("A process in the process pool was terminated abruptly")

    monkeypatch.setattr(sweep, "run_tasks", broken)
    path = write(tmp_path, GOOD)
    assert main(["robot", str(path), "--out", str(tmp_path / "build")]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "a worker process died" in err and "0 of 2" in err
    assert "run the same command again to resume" in err
