"""Robust synthesis (issue 8 item 4): the multi-scenario NLP, the scenario exchange, and
the acceptance run on valkyrie: ``synth optimize --uncertain ...`` succeeds and 500
random plants of the box pass the plain verifier."""

import json
import math
import multiprocessing
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass

import numpy as np
import pytest

from synth.analysis.verify import verify
from synth.cli import main
from synth.core.model import DesignModel, Gains, Plant, stiffness_ratio
from synth.core.problem import Requirements
from synth.core.uncertainty import box_from_arguments
from synth.synthesis import formulation, robust_optimize
from synth.synthesis.optimize import TIGHTEN, optimize

DELAY = DesignModel(1e-3)
REQUIREMENTS = Requirements(0.3, 30.0)
ACCEPTANCE_BOX = ["Jj=0.15:0.6", "Ks=±10%", "delay=0.5ms:1.2ms"]
RANDOM_PLANTS = 500


def test_scenario_blocks_are_the_single_plant_constraints(plant):
    """Each scenario's block of a two-scenario NLP is that plant's one-scenario NLP at the
    same gains (its numbers land in its own slice of the parameter vector)."""
    other = (Plant(0.5, 15.0, 1300.0, 0.2), DesignModel(0.7e-3, 2 * math.pi * 200))
    both = formulation.build_scenarios(((plant, DELAY), other), "design", slots=64)
    gains = np.array([30000.0, 150.0, -10000.0, -50.0])
    grid_a = formulation.initial_grid(plant, DELAY)[:64]
    grid_b = formulation.initial_grid(*other)[:64]
    g_both = np.array(both.constraint_function(
        both.scaling.to_z(gains), both.parameters([grid_a, grid_b], 0.3, 0.5, 0.1))).ravel()
    parts = []
    for (p, d), grid in (((plant, DELAY), grid_a), (other, grid_b)):
        single = formulation.build(p, d, "design", slots=64)
        parts.append(np.array(single.constraint_function(
            single.scaling.to_z(gains), single.parameters(grid, 0.3, 0.5, 0.1))).ravel())
    np.testing.assert_allclose(g_both, np.concatenate(parts), rtol=1e-12, atol=1e-12)
    assert both.objective_function(both.scaling.to_z(gains)) == pytest.approx(
        (plant.Ks + gains[0] + gains[2]) / gains[0], rel=1e-12)  # the nominal ratio


def test_initial_scenarios_nominal_vertices_or_axes_and_sobol(plant):
    three = box_from_arguments(ACCEPTANCE_BOX, plant, DELAY)
    points = robust_optimize.initial_scenarios(three)
    assert points[0] == three.nominal_point()
    assert len(points) == 1 + 8 and all(p in points for p in three.vertices())
    six = box_from_arguments([*ACCEPTANCE_BOX, "Jm=±5%", "Bm=±20%", "filter=150Hz:250Hz"],
                             plant, DesignModel(1e-3, 2 * math.pi * 200))
    points = robust_optimize.initial_scenarios(six)
    extremes = [p for p in points[1:] if sum(p[n] != six.nominal[n] for n in six.names) == 1]
    assert len(extremes) == 12 and len(points) == 1 + 12 + robust_optimize.SOBOL_SCENARIOS


@dataclass
class _Oracle:
    """A robust verifier whose answer the test controls: ``point`` is the worst point of
    the first ``failing_calls`` calls; later calls verify."""

    point: dict
    failing_calls: float = 1
    calls: int = 0

    def __call__(self, plant, gains, design, requirements, box):
        self.calls += 1
        ok = self.calls > self.failing_calls
        return _Answer(ok, [] if ok else [self.point])


@dataclass
class _Answer:
    verified: bool
    worst_points: list

    @property
    def status(self):
        return "verified" if self.verified else "not verified"

    def to_dict(self):
        return {"verified": self.verified, "status": self.status}


@pytest.mark.slow
def test_worst_points_become_scenarios_and_only_a_robust_verdict_succeeds(plant, monkeypatch):
    import synth.analysis.robust

    box = box_from_arguments(["Jj=0.25:0.35"], plant, DELAY)
    oracle = _Oracle({"Jj": 0.27})
    monkeypatch.setattr(synth.analysis.robust, "verify_robust", oracle)
    # unpolished: the oracle counts the scenario exchange's robust verifications only
    result = robust_optimize.optimize_robust(plant, DELAY, REQUIREMENTS, box, polished=False)
    assert result.success and oracle.calls == 2
    assert result.stats.scenario_rounds == 2 and result.stats.scenarios == 4
    assert {"Jj": 0.27} in result.scenario_points
    for point in result.scenario_points:  # every scenario passes the plain verifier
        point_plant, design = box.model_at(point, plant, DELAY)
        assert verify(point_plant, result.gains, design, REQUIREMENTS).verified
    never = _Oracle({"Jj": 0.29}, math.inf)  # the nominal point again: nothing new to add
    monkeypatch.setattr(synth.analysis.robust, "verify_robust", never)
    failed = robust_optimize.optimize_robust(plant, DELAY, REQUIREMENTS, box, polished=False)
    assert not failed.success and failed.gains is None
    assert "already scenarios" in failed.diagnosis and "\n" not in failed.diagnosis


@pytest.mark.slow
def test_robust_polish_keeps_only_robust_verified_points_and_never_loses(plant):
    """Issue 8 item 6 for robust synthesis: the polished result is robust-verified (checked
    again by a fresh run of the robust verifier), no less stiff than the unpolished one, and
    solved with a smaller back-off; the steps it kept are counted."""
    from synth.analysis.robust import verify_robust

    box = box_from_arguments(["Jj=0.25:0.35", "Ks=±3%"], plant, DELAY)
    rough = robust_optimize.optimize_robust(plant, DELAY, REQUIREMENTS, box, polished=False)
    fine = robust_optimize.optimize_robust(plant, DELAY, REQUIREMENTS, box)
    assert rough.success and fine.success
    assert rough.stats.backoff == TIGHTEN and rough.stats.polish_steps == 0
    assert fine.stats.polish_steps >= 1 and fine.stats.backoff < TIGHTEN
    assert fine.stiffness_ratio >= rough.stiffness_ratio
    assert fine.stiffness_ratio < rough.stiffness_ratio * (1 + 2 * TIGHTEN)  # only the back-off
    assert verify_robust(plant, fine.gains, DELAY, REQUIREMENTS, box).verified
    assert fine.robust.verified and fine.verdict.gains == fine.gains


@pytest.mark.slow
def test_robust_polish_step_failing_only_over_the_box_keeps_the_robust_verified_point(
        plant, monkeypatch):
    """The robust verifier passes the scenario exchange's gains and fails every polish step
    (the scenarios all pass the plain verifier: no grid point to add): the result is the
    unpolished, robust-verified point, with its own robust verdict."""
    import synth.analysis.robust

    box = box_from_arguments(["Jj=0.25:0.35"], plant, DELAY)
    unpolished = robust_optimize.optimize_robust(plant, DELAY, REQUIREMENTS, box,
                                                 polished=False)
    answers = []

    def oracle(plant_, gains, design, requirements, box_):
        answers.append(_Answer(not answers, [box_.nominal_point()]))  # the first passes
        return answers[-1]

    monkeypatch.setattr(synth.analysis.robust, "verify_robust", oracle)
    result = robust_optimize.optimize_robust(plant, DELAY, REQUIREMENTS, box)
    assert result.success and len(answers) == 2  # the exchange's, then the first step's
    assert result.robust is answers[0] and result.gains == unpolished.gains
    assert result.stats.polish_steps == 0 and result.stats.backoff == TIGHTEN


@pytest.mark.slow
def test_acceptance_robust_optimum_on_valkyrie(tmp_path, capsys, monkeypatch):
    """``synth optimize --uncertain Jj=0.15:0.6 --uncertain Ks=±10% --uncertain
    delay=0.5ms:1.2ms`` at 1 ms, ψ 0.3 succeeds, carries the box, and 500 random plants
    of the box (uniform, independent of the Sobol points the verifiers use) pass the
    plain verifier; the plain optimum fails somewhere in the same box."""
    out = tmp_path / "robust.json"
    argv = ["optimize", "--psi", "0.3", "--delay", "1ms", "--out", str(out)]
    for item in ACCEPTANCE_BOX:
        argv += ["--uncertain", item]
    assert main(argv) == 0
    assert "robust synthesis: verified" in capsys.readouterr().out
    data = json.loads(out.read_text())
    assert data["success"] and data["robust"]["verified"]
    assert data["robust"]["uncertainty"] == {"Jj_kg_m2": [0.15, 0.6],
                                             "Ks_nm_per_rad": [1062.0, 1298.0],
                                             "delay_s": [0.0005, 0.0012]}
    assert data["solver"]["scenarios"] >= 9 and data["solver"]["scenario_rounds"] >= 1
    nominal = Plant(0.44, 17.9, 1180.0, 0.29)
    gains = Gains(**data["gains"])
    plain = optimize(nominal, DELAY, REQUIREMENTS)
    # robustness costs stiffness, and the PD pair of the issue (0.94 x Ks) is beaten
    assert 0.94 < stiffness_ratio(nominal, gains) < plain.stiffness_ratio
    box = box_from_arguments(ACCEPTANCE_BOX, nominal, DELAY)
    assert not all(verify(*_at(box, v, nominal, plain.gains)).verified
                   for v in box.vertices())
    rng = np.random.default_rng(20261214)
    points = [box.from_unit(u) for u in rng.random((RANDOM_PLANTS, len(box.names)))]
    arguments = list(zip(*(_at(box, p, nominal, gains) for p in points), strict=True))
    # two processes, one BLAS thread each: the verifier's small eigenproblems run faster
    # that way on a shared machine than with threaded BLAS
    monkeypatch.setenv("OPENBLAS_NUM_THREADS", "1")
    with ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("spawn")) as pool:
        verdicts = list(pool.map(verify, *arguments, chunksize=25))
    failures = [(p, [c.name for c in v.failed()]) for p, v in zip(points, verdicts, strict=True)
                if not v.verified]
    assert len(verdicts) == RANDOM_PLANTS and not failures, failures[:3]
    header = tmp_path / "gains.h"
    assert main(["export", str(out), "--format", "c-header", "--out", str(header)]) == 0
    assert "uncertainty: Jj_kg_m2 = [0.15, 0.6]" in header.read_text()


def _at(box, point, nominal, gains):
    """verify()'s arguments at a point of the box."""
    point_plant, design = box.model_at(point, nominal, DELAY)
    return point_plant, gains, design, REQUIREMENTS
