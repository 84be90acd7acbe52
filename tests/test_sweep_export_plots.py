"""Sweeps, exports for hardware and plots: round trips and data checked against the verifier."""

import json
import math
import shutil
import subprocess

import numpy as np
import pytest
import yaml
from numpy.testing import assert_allclose

from synth.analysis.margins import loop_margins
from synth.analysis.verify import verify
from synth.cli import main
from synth.core.model import DesignModel, margin_loops
from synth.core.problem import Requirements, load_problem
from synth.outputs import plots
from synth.synthesis.sweep import sweep

PROBLEM = load_problem()
DESIGN = DesignModel(1e-3)
REQUIREMENTS = Requirements(0.3, 30.0, "design")


def _ratios(points):
    return [p.result["stiffness_ratio"] if p.result["success"] else -math.inf for p in points]


@pytest.mark.slow
def test_psi_sweep_is_monotone_and_verified():
    points = sweep(PROBLEM.plant, DESIGN, REQUIREMENTS, "psi", [0.15, 0.3, 0.45], workers=2)
    ratios = _ratios(points)
    assert all(p.result["verified"] for p in points)
    assert ratios == sorted(ratios)


@pytest.mark.slow
def test_delay_sweep_is_monotone():
    points = sweep(PROBLEM.plant, DESIGN, REQUIREMENTS, "delay", [5e-4, 1e-3, 2e-3])
    ratios = _ratios(points)
    assert ratios == sorted(ratios, reverse=True)


@pytest.mark.slow
def test_joint_margin_sweep_trades_stiffness_for_damping(capsys):
    margins = [0.0, 0.1, 0.2]
    points = sweep(PROBLEM.plant, DESIGN, REQUIREMENTS, "joint_margin", margins)
    ratios = _ratios(points)
    assert all(p.result["verified"] for p in points)
    assert ratios == sorted(ratios, reverse=True)
    for required, point in zip(margins, points, strict=True):
        assert point.result["joint_loop"]["disk"] >= required
    damping = [p.result["stability"]["joint"]["least_damping_ratio"] for p in points]
    assert damping == sorted(damping)
    assert main(["sweep", "joint-margin", "--from", "0", "--to", "2", "--steps", "2"]) == 2
    assert "[0, 0.9]" in capsys.readouterr().err


@pytest.mark.slow
def test_dask_local_cluster_equals_process_pool():
    distributed = pytest.importorskip("dask.distributed")
    values = [0.2, 0.4]
    pool = sweep(PROBLEM.plant, DESIGN, REQUIREMENTS, "psi", values, workers=2)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        dask = sweep(PROBLEM.plant, DESIGN, REQUIREMENTS, "psi", values, workers=2,
                     scheduler=cluster.scheduler_address)
    for a, b in zip(pool, dask, strict=True):
        assert a.result["gains"] == b.result["gains"]
        assert a.result["verified"] == b.result["verified"]


@pytest.fixture(scope="module")
def result_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("result") / "result.json"
    assert main(["optimize", "--delay", "1ms", "--filter", "200Hz", "--out", str(path)]) == 0
    return path


@pytest.mark.slow
@pytest.mark.parametrize("fmt", ["csv", "json", "yaml", "c-header", "ros2-flat"])
def test_export_formats(fmt, result_file, tmp_path):
    out = tmp_path / f"gains.{fmt}"
    assert main(["export", str(result_file), "--format", fmt, "--out", str(out)]) == 0
    gains = json.loads(result_file.read_text())["gains"]
    text = out.read_text()
    if fmt == "json":
        row = json.loads(text)["designs"][0]
    elif fmt == "yaml":
        row = yaml.safe_load(text)["designs"][0]
    elif fmt == "ros2-flat":
        params = yaml.safe_load(text)["sea_joint_controller"]["ros__parameters"]
        row = {k: v[0] for k, v in params.items() if isinstance(v, list)}
    elif fmt == "csv":
        import csv

        row = next(csv.DictReader(line for line in text.splitlines() if not line.startswith("#")))
        row = {k: float(v) for k, v in row.items() if k not in ("verified", "readiness_grade")}
    else:
        if shutil.which("gcc") is None:
            pytest.skip("no C compiler")
        check = subprocess.run(["gcc", "-std=c99", "-Wall", "-Werror", "-fsyntax-only", "-x",
                                "c", str(out)], capture_output=True, text=True, check=False)
        assert check.returncode == 0, check.stderr
        assert repr(gains["K1"]) in text
        return
    for name, key in (("K1", "K1_nm_per_rad"), ("B1", "B1_nm_s_per_rad"),
                      ("K2", "K2_nm_per_rad"), ("B2", "B2_nm_s_per_rad")):
        assert row[key] == gains[name]  # same gains, exactly


@pytest.mark.slow
def test_export_is_deterministic_and_refuses_overwrite(result_file, tmp_path, capsys):
    first, second = tmp_path / "a.yaml", tmp_path / "b.yaml"
    for out in (first, second):
        assert main(["export", str(result_file), "--format", "yaml", "--out", str(out)]) == 0
    assert first.read_bytes() == second.read_bytes()
    assert main(["export", str(result_file), "--format", "yaml", "--out", str(first)]) == 2
    assert "exists" in capsys.readouterr().err


@pytest.mark.slow
@pytest.mark.parametrize("suffix", ["png", "svg", "pdf"])
def test_bode_plot_data_equals_the_verifier(suffix, tmp_path):
    out = tmp_path / f"bode.{suffix}"
    data = plots.bode_plot(PROBLEM.plant, PROBLEM.gains, PROBLEM.design, 0.3, str(out))
    assert out.stat().st_size > 1000
    verdict = verify(PROBLEM.plant, PROBLEM.gains, PROBLEM.design, PROBLEM.requirements)
    w = data["omega_rad_s"]
    deviation = np.where(np.angle(data["joint"]) > 0, math.pi - np.angle(data["joint"]), 0)
    assert deviation.max() <= verdict.data["design"]["psi_required"] + 1e-9
    assert_allclose(deviation.max(), verdict.data["design"]["psi_required"], atol=2e-3)
    assert_allclose(np.abs(data["joint"][0]), 1 / 2830.04, rtol=1e-3)  # low-freq stiffness
    assert w[0] < 220.389 < w[-1]


def test_nyquist_plot_data_equals_the_verifier(tmp_path):
    out = tmp_path / "nyquist.png"
    data = plots.nyquist_plot(PROBLEM.plant, PROBLEM.gains, PROBLEM.design, 0.5176, str(out))
    for name, loop in margin_loops(PROBLEM.plant, PROBLEM.gains, PROBLEM.design).items():
        plotted = np.abs(1 + data[name]["L"]).min()
        assert_allclose(plotted, loop_margins(loop).disk, rtol=1e-3)


@pytest.mark.slow
def test_plots_of_a_box_draw_every_vertex_and_match_the_verifier_there(tmp_path, capsys):
    """``synth plot --uncertain``: the family is the box's vertices and 16 Sobol points;
    each member's curves are that plant's (low-frequency joint stiffness
    K1 Ks / (Ks + K1 + K2) at its Ks; min |1 + L| equal to the verifier's disk there)."""
    from synth.cli import plot_family
    from synth.core.model import stiffness
    from synth.core.uncertainty import box_from_arguments

    box = box_from_arguments(["Jj=0.15:0.6", "Ks=±10%", "delay=0.5ms:1.2ms"], PROBLEM.plant,
                             DESIGN)
    points = plot_family(box)
    assert len(points) == 8 + 16 and all(v in points for v in box.vertices())
    assert all(0 <= u <= 1 for p in points for u in box.to_unit(p))
    family = [box.model_at(p, PROBLEM.plant, DESIGN) for p in points[:8]]
    gains = PROBLEM.gains
    bode = plots.bode_plot(PROBLEM.plant, gains, DESIGN, 0.3, str(tmp_path / "b.png"),
                           family=family)
    nyquist = plots.nyquist_plot(PROBLEM.plant, gains, DESIGN, 0.5176, str(tmp_path / "n.png"),
                                 family=family)
    for (plant, design), drawn, loops in zip(family, bode["family"], nyquist["family"],
                                             strict=True):
        assert_allclose(1 / np.abs(drawn["joint"][0]), stiffness(plant, gains), rtol=1e-3)
        for name, loop in margin_loops(plant, gains, design).items():
            assert_allclose(np.abs(1 + loops[name]["L"]).min(), loop_margins(loop).disk,
                            rtol=1e-3)
    assert main(["plot", "nyquist", "--uncertain", "Jj=±20%", "--out",
                 str(tmp_path / "cli.svg")]) == 0
    assert (tmp_path / "cli.svg").stat().st_size > 1000


@pytest.mark.parametrize("command", [["schedule", "--stiffness", "1200:2000"], ["contact"]])
def test_commands_on_the_nominal_plant_refuse_uncertain(command, capsys):
    assert main([*command, "--delay", "1ms", "--uncertain", "Jj=±10%"]) == 2
    err = capsys.readouterr().err.strip()
    assert "works on the nominal plant" in err and "\n" not in err


@pytest.mark.slow
def test_cli_sweep_writes_json_csv_and_plot(tmp_path, capsys):
    out, table, figure = tmp_path / "s.json", tmp_path / "s.csv", tmp_path / "s.png"
    argv = ["sweep", "psi", "--from", "0.2", "--to", "0.4", "--steps", "2", "--delay", "1ms",
            "--workers", "1"]
    assert main([*argv, "--out", str(out), "--plot", str(figure)]) == 0
    document = json.loads(out.read_text())
    assert [p["psi"] for p in document["points"]] == [0.2, 0.4]
    assert all(p["verified"] for p in document["points"])
    assert figure.stat().st_size > 1000
    assert main([*argv, "--out", str(table)]) == 0
    assert table.read_text().splitlines()[0].startswith("psi_rad,verified")
    assert main(["export", str(out), "--format", "csv", "--out", str(tmp_path / "g.csv")]) == 0
    capsys.readouterr()


@pytest.mark.slow
def test_schedule_reaches_each_target_with_a_verified_margin(tmp_path, capsys):
    out = tmp_path / "schedule.json"
    code = main(["schedule", "--stiffness", "1500:2500", "--steps", "2", "--delay", "1ms",
                 "--workers", "1", "--out", str(out)])
    assert code == 0
    document = json.loads(out.read_text())
    margins = []
    for point in document["points"]:
        assert point["verified"] is True
        assert_allclose(point["stiffness_nm_per_rad"], point["target_stiffness_nm_per_rad"],
                        rtol=1e-6)
        margins.append(point["requirements"]["phase_margin_deg"])
    assert margins[0] >= margins[1] >= 30.0  # softer targets afford more margin
    assert main(["export", str(out), "--format", "json", "--out", str(tmp_path / "s.json")]) == 0
    assert len(json.loads((tmp_path / "s.json").read_text())["designs"]) == 2
    capsys.readouterr()


@pytest.mark.slow
@pytest.mark.parametrize("suffix", ["png", "svg", "pdf"])
def test_plots_are_byte_reproducible(suffix, tmp_path):
    first, second = tmp_path / f"a.{suffix}", tmp_path / f"b.{suffix}"
    for out in (first, second):
        plots.bode_plot(PROBLEM.plant, PROBLEM.gains, PROBLEM.design, 0.3, str(out))
    assert first.read_bytes() == second.read_bytes()


@pytest.mark.slow
def test_optimize_out_is_byte_reproducible(tmp_path, capsys):
    first, second = tmp_path / "a.json", tmp_path / "b.json"
    for out in (first, second):
        assert main(["optimize", "--delay", "1ms", "--out", str(out)]) == 0
    assert first.read_bytes() == second.read_bytes()
    capsys.readouterr()
