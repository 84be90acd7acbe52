"""Robust digital synthesis (`synth optimize --sample-rate … --uncertain …`): the result
verifies robustly on the digital loops and on the continuous model, every member drawn
from the box passes the plain digital verdict, the result file and exports carry the
box, the timing and the robust digital verdict; bad boxes are one line, exit 2."""

from __future__ import annotations

import json
import time

import numpy as np
import pytest

from synth.analysis.digital import sampled_design, verify_digital
from synth.analysis.robust_digital import member_sampled
from synth.cli import main
from synth.core.model import DesignModel, Gains, Plant
from synth.core.problem import Requirements, load_problem
from synth.core.uncertainty import box_from_arguments
from synth.synthesis import formulation

PROBLEM = load_problem()  # valkyrie (paper Table I), 0.1 ms transport delay
ACCEPTANCE = ["Jj=0.15:0.6", "Ks=±10%", "delay=0:0.2ms"]


def test_each_scenario_has_its_own_digital_rows_in_the_parameter_layout():
    """Two scenarios with digital joint blocks: the formulation places each scenario's
    forms (continuous families and digital joint rows) in disjoint slices, and with_forms
    writes only the named scenario's."""
    plants = (Plant(0.25, 0.0, 2000.0, 0.3), Plant(0.25, 0.0, 2200.0, 0.5))
    design = DesignModel(1e-3)
    form = formulation.build_scenarios(tuple((p, design) for p in plants), "design", 16,
                                       digital_joint=2)
    slices = [form.form_slice(f, digital, s) for s in (0, 1)
              for f, digital in (("L1", False), ("num", False), ("joint", True),
                                 ("den", True))]
    covered = np.zeros(form.parameters([np.ones(16)] * 2, 0.3, 0.5).size, dtype=int)
    for part in slices:
        covered[part] += 1
    assert covered.max() == 1  # disjoint
    parameters = form.parameters([np.geomspace(1, 100, 16)] * 2, 0.3, 0.5)
    a0, A = np.full(16, 2.0 + 1j), np.full((16, 4), 3.0)
    written = form.with_forms(parameters, {"L1": (a0, A)}, {"joint": (a0, A)}, scenario=1)
    changed = np.flatnonzero(written != parameters)
    inside = np.zeros(written.size, dtype=bool)
    inside[form.form_slice("L1", False, 1)] = True
    inside[form.form_slice("joint", True, 1)] = True
    assert changed.size and inside[changed].all()
    with pytest.raises(KeyError):
        form.form_slice("joint", True, 2)


@pytest.mark.parametrize("box, message", [
    (["delay=-0.1ms:0.2ms"], "non-negative"),
    (["Jj=0:0.6"], ""),
])
def test_bad_box_is_one_line_exit_2(box, message, capsys):
    argv = ["optimize", "--psi", "0.3", "--sample-rate", "2kHz"]
    for item in box:
        argv += ["--uncertain", item]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("synth: ") and "\n" not in err and message in err


SMALL = ["Jj=±5%"]  # a narrow box (the acceptance box is ACCEPTANCE)


def run(box: list[str], out) -> int:
    argv = ["optimize", "--psi", "0.3", "--sample-rate", "2kHz", "--out", str(out)]
    for item in box:
        argv += ["--uncertain", item]
    return main(argv)


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    out = tmp_path_factory.mktemp("robust_digital") / "r.json"
    return run(SMALL, out), out


@pytest.fixture(scope="module")
def acceptance(tmp_path_factory):
    out = tmp_path_factory.mktemp("robust_digital_acceptance") / "r.json"
    return run(ACCEPTANCE, out), out


def box_members_failing(box_args: list[str], gains: Gains, count: int = 500,
                        seed: int = 17) -> list:
    """Random plants and delays of the box, each checked by the exact plain digital verdict
    (verify_digital): independent of the certificate."""
    requirements = Requirements(0.3, 30.0, "design")
    box = box_from_arguments(box_args, PROBLEM.plant, PROBLEM.design)
    sampled = sampled_design(2000, 1.0, None, PROBLEM.design)
    rng = np.random.default_rng(seed)
    failed = []
    for u in rng.uniform(size=(count, len(box.names))):
        point = box.from_unit(u)
        plant, design = box.model_at(point, PROBLEM.plant, PROBLEM.design)
        verdict = verify_digital(plant, gains, member_sampled(sampled, design), requirements)
        if not verdict.verified:
            failed.append((point, [c.name for c in verdict.failed()]))
    return failed


@pytest.mark.slow
def test_acceptance_command_succeeds(acceptance):
    """Issue 17's acceptance box: both box verdicts verify, the digital joint's Schur
    certificate among them (it needs several hundred cells: Jj spans a factor 4)."""
    code, out = acceptance
    assert code == 0
    data = json.loads(out.read_text())
    assert data["success"] and data["robust"]["verified"]
    digital = data["robust_digital"]
    assert digital["verified"]
    assert digital["uncertainty"] == {"Ks_nm_per_rad": [1062.0, 1298.0],
                                      "Jj_kg_m2": [0.15, 0.6], "delay_s": [0.0, 0.0002]}
    stability = digital["stability"]
    assert {c["status"] for c in stability.values()} == {"certified"}, stability
    assert stability["digital joint"]["sub_boxes"] > 1  # the certificate needed splitting


@pytest.mark.slow
def test_500_members_of_the_acceptance_box_each_pass_the_plain_digital_verdict(acceptance):
    code, out = acceptance
    assert code == 0
    failed = box_members_failing(ACCEPTANCE, Gains(**json.loads(out.read_text())["gains"]))
    assert not failed, failed[:3]


@pytest.mark.slow
def test_robust_digital_optimum_carries_both_box_verdicts(small):
    code, out = small
    assert code == 0
    data = json.loads(out.read_text())
    assert data["success"] and data["robust"]["verified"]
    digital = data["robust_digital"]
    assert digital["verified"] and digital["domain"] == "digital"
    assert "robust_seconds" not in digital  # the same inputs give the same bytes
    timing = digital["sampled_design"]
    assert timing["sample_rate_hz"] == 2000 and timing["compute_delay_samples"] == 1
    assert timing["velocity"] and "delay_s" in timing
    assert digital["uncertainty"] == data["robust"]["uncertainty"]
    assert data["digital"]["verified"]  # the nominal member's sampled-data verdict
    nominal = 2.4488937636742927  # synth optimize --psi 0.3 --sample-rate 2kHz
    assert 1 < data["stiffness_ratio"] < nominal  # the box costs stiffness


@pytest.mark.slow
def test_500_members_of_the_box_each_pass_the_plain_digital_verdict(small):
    """Independent of the certificate: random plants of the box, each checked by the exact
    plain digital verdict (verify_digital)."""
    code, out = small
    assert code == 0
    failed = box_members_failing(SMALL, Gains(**json.loads(out.read_text())["gains"]))
    assert not failed, failed[:3]


@pytest.mark.slow
def test_exports_carry_the_robust_digital_verdict_and_c_header_only_when_verified(
        small, tmp_path, capsys):
    code, out = small
    assert code == 0
    csv_out = tmp_path / "g.csv"
    assert main(["export", str(out), "--format", "csv", "--out", str(csv_out)]) == 0
    text = csv_out.read_text()
    assert "robust digital verified: True" in text and "robust_digital_verified" in text
    assert "digital_sample_rate_hz" in text  # the controller's timing and estimator ride along
    header = tmp_path / "g.h"
    assert main(["export", str(out), "--format", "c-header", "--out", str(header)]) == 0
    assert "robust digital verified: True" in header.read_text()
    # export re-verifies from the gains: over a box four times as wide in Jj (not claimed
    # verified) the robust digital verdict does not verify, so no C header
    data = json.loads(out.read_text())
    data["robust"]["uncertainty"] = {"Jj_kg_m2": [0.15, 0.6]}
    data["robust"]["verified"] = False
    data["robust_digital"]["verified"] = False
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(data))
    capsys.readouterr()
    assert main(["export", str(bad), "--format", "c-header", "--out",
                 str(tmp_path / "bad.h")]) == 2
    err = capsys.readouterr().err.strip()
    assert "robust digital verdict" in err and "\n" not in err
    assert main(["export", str(bad), "--format", "csv", "--out", str(tmp_path / "b.csv")]) == 0
    assert "robust digital verified: False" in (tmp_path / "b.csv").read_text()


class _Rounds:
    """A stub synthesis for the scenario rounds' control flow (no NLP, no verdicts): each
    box verdict is ``verify(round, certify)``, the polish keeps no step and certifies the
    start (as :func:`synth.synthesis.polish.polish` does with a screened start)."""

    def __init__(self, verify):
        from types import SimpleNamespace

        self.calls, self.verify, self.round = [], verify, 0
        self.with_wc, self.status = False, "optimal"
        gains = Gains(1.0, 0.1, 0.0, 0.0)
        verdict = SimpleNamespace(gains=gains, verified=True)
        self.solution = SimpleNamespace(gains=gains, verdicts=[verdict], x=np.zeros(4))
        self.loops = SimpleNamespace(digital=True, box_verdict=self.box_verdict)

    def solve(self, points):
        self.round += 1
        return self.solution

    def box_verdict(self, gains, verdicts, certify=True):
        from types import SimpleNamespace

        self.calls.append((self.round, certify))
        verified, screened = self.verify(self.round, certify)
        return SimpleNamespace(verified=verified, screened=screened, verdicts=verdicts,
                               robust=None, robust_digital=None, status="stub",
                               worst_points=[{"Jj": 0.16 + 0.01 * self.round}])

    def polish(self, points, solution, judged):
        from types import SimpleNamespace

        verdict = (judged if judged.verified else
                   self.box_verdict(solution.gains, solution.verdicts))  # the start, last
        return SimpleNamespace(verdict=verdict, x=solution.x, steps=0, backoff=2e-3)

    def stats(self, status, start, points, rounds):
        from synth.synthesis.robust_optimize import RobustSolverStats

        return RobustSolverStats(status, 0, 0.0, 0, 0, 0, 0, scenarios=len(points),
                                 scenario_rounds=rounds)

    def joint_disk_at(self, backoff):
        return 0.0


def test_the_scenario_round_defers_the_certificate_unless_a_deadline_is_near():
    from synth.core import budget
    from synth.synthesis.robust_optimize import _scenario_rounds

    box = box_from_arguments(["Jj=0.15:0.6"], PROBLEM.plant, PROBLEM.design)

    def first_fails(round_, certify):  # round 1: screened, its certificate fails; then all
        if not certify:
            return False, True
        return round_ > 1, False

    stub = _Rounds(first_fails)
    result = _scenario_rounds(stub, box, 6, 40, True, time.perf_counter())
    # deferred: a cheap round verdict, then the start's certificate (failing: a new round)
    assert stub.calls == [(1, False), (1, True), (2, False), (2, True)]
    assert result.success and result.stats.scenario_rounds == 2
    # the nominal, Jj's two vertices, and the failing certificate's worst point
    assert result.scenario_points == [{"Jj": 0.29}, {"Jj": 0.15}, {"Jj": 0.6}, {"Jj": 0.17}]
    # near the deadline: the round certifies at once (a polish cut short keeps it)
    stub = _Rounds(lambda round_, certify: (certify, False))
    with budget.time_limit(60.0):
        result = _scenario_rounds(stub, box, 6, 40, True, time.perf_counter() - 30.0)
    assert stub.calls == [(1, True)] and result.success
    # and never without the polish (nothing would certify the round's point later)
    stub = _Rounds(lambda round_, certify: (certify, False))
    assert _scenario_rounds(stub, box, 6, 40, False, time.perf_counter()).success
    assert stub.calls == [(1, True)]
