"""Fault-tolerant sweeps (issue 11): checkpoints, --resume, Ctrl-C, a killed Dask worker.

Small and cheap on purpose: three ψ points at 1 ms delay.
"""

from __future__ import annotations

import json
import os
import signal

import pytest
from numpy.testing import assert_allclose

import synth.synthesis.sweep
from synth.cli import main
from synth.core.model import DesignModel
from synth.core.problem import Requirements, load_problem
from synth.synthesis.checkpoint import checkpoint_path

SWEEP = ["sweep", "psi", "--from", "0.2", "--to", "0.4", "--steps", "3", "--delay", "1ms",
         "--workers", "1"]


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """An uninterrupted run: the file every resumed run must reproduce byte for byte."""
    out = tmp_path_factory.mktemp("reference") / "sweep.json"
    assert main([*SWEEP, "--out", str(out)]) == 0
    assert not checkpoint_path(out).exists()
    return out


@pytest.mark.slow
def test_interrupt_leaves_a_valid_partial_file_and_resume_completes_it(
        reference, tmp_path, capsys, monkeypatch):
    out = tmp_path / "sweep.json"
    solve = synth.synthesis.sweep._solve_point
    calls = []

    def interrupted(task):
        calls.append(task)
        if len(calls) == 2:  # Ctrl-C while the second point is being solved
            raise KeyboardInterrupt
        return solve(task)

    monkeypatch.setattr(synth.synthesis.sweep, "_solve_point", interrupted)
    capsys.readouterr()
    assert main([*SWEEP, "--out", str(out)]) == 130
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "1 of 3 points" in err and "--resume" in err, err
    partial = json.loads(out.read_text())  # valid JSON, the finished point only
    assert partial["complete"] is False and len(partial["points"]) == 1
    assert partial["points"][0]["psi"] == 0.2 and partial["points"][0]["verified"]
    assert checkpoint_path(out).exists()

    assert main([*SWEEP, "--out", str(out)]) == 2  # refuses to start over silently
    assert "--resume" in capsys.readouterr().err
    resumed = []
    monkeypatch.setattr(synth.synthesis.sweep, "_solve_point",
                        lambda task: resumed.append(task) or solve(task))
    assert main([*SWEEP, "--out", str(out), "--resume"]) == 0
    assert len(resumed) >= 2 and all(t[2].psi_rad != 0.2 for t in resumed[:2])
    assert out.read_bytes() == reference.read_bytes()
    assert not checkpoint_path(out).exists()


@pytest.mark.slow
def test_resume_refuses_another_sweep_and_a_missing_checkpoint(reference, tmp_path, capsys):
    out = tmp_path / "s.json"
    assert main([*SWEEP, "--out", str(out), "--resume"]) == 2
    assert "no checkpoint" in capsys.readouterr().err
    checkpoint = checkpoint_path(out)
    checkpoint.write_text(json.dumps({"format": "synth sweep checkpoint 1", "identity": {},
                                      "chains": [[0, 3]], "finished": {}}))
    out.write_text("{}")
    assert main([*SWEEP, "--out", str(out), "--resume"]) == 2
    assert "another sweep" in capsys.readouterr().err
    checkpoint.write_text("{ truncated")
    assert main([*SWEEP, "--out", str(out), "--resume"]) == 2
    assert "not a sweep checkpoint" in capsys.readouterr().err


@pytest.mark.slow
def test_killed_dask_worker_costs_only_its_point(reference):
    """SIGKILL a worker while it solves a point: the scheduler reruns that task alone, and
    the sweep finishes with the same verified frontier."""
    distributed = pytest.importorskip("dask.distributed")
    problem = load_problem()
    expected = [p["stiffness_ratio"] for p in json.loads(reference.read_text())["points"]]
    recorded, killed = [], []
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster.scheduler_address) as observer:
        def kill_a_busy_worker(index, result):
            recorded.append(index)
            busy = [w for w, keys in observer.processing().items() if keys]
            if busy and not killed:
                pid = observer.run(os.getpid, workers=[busy[0]])[busy[0]]
                os.kill(pid, signal.SIGKILL)
                killed.append(busy[0])

        points = synth.synthesis.sweep.sweep(
            problem.plant, DesignModel(1e-3), Requirements(0.3, 30.0), "psi", [0.2, 0.3, 0.4],
            workers=2, scheduler=cluster.scheduler_address, on_result=kill_a_busy_worker)
    assert killed, "no worker was busy when a point finished"
    assert sorted(recorded) == [0, 1, 2]  # each point recorded once: none lost, none redone
    assert all(p.result["verified"] for p in points)
    assert_allclose([p.result["stiffness_ratio"] for p in points], expected, rtol=1e-5)
