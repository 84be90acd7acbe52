"""Hardware readiness (synth.analysis.readiness): the grade, its reasons, its thresholds.

The three designs of issue 15's acceptance, gains as ``synth optimize`` printed them
(``--psi 0.3 --delay 1ms``; with ``--joint-margin 0.1 --uncertain Jj=±10% --uncertain
Ks=±5%``; and with ``--uncertain Jm=±5% --uncertain Bm=±20% --uncertain
delay=0.9ms:1.1ms`` added), are graded here from their gains; the grade's findings are
confirmed by independent means (the whole verifier beyond a margin, the certified
coupled-stability count around the contact limit).
"""

import json
import math

import pytest

from synth.analysis.contact import Environment, coupled_stability_check
from synth.analysis.readiness import Thresholds, _grade, assess, readiness_of
from synth.analysis.verdict_margins import of_verdict
from synth.analysis.verify import verify
from synth.cli import main
from synth.core.errors import InputError
from synth.core.model import DesignModel, Gains, Plant
from synth.core.problem import Requirements, bundled_problem_path

PLANT = Plant(Jm=0.44, Bm=17.9, Ks=1180.0, Jj=0.29)
DESIGN = DesignModel(1e-3)
# synth optimize --psi 0.3 --delay 1ms (2.586 x Ks)
NOMINAL = Gains(K1=58026.84333418287, B1=237.3812713125247, K2=-36764.59769526024,
                B2=-173.30871318140285)
# ... --joint-margin 0.1 --uncertain Jj=±10% --uncertain Ks=±5% (2.257 x Ks)
SMALL_BOX = Gains(K1=53049.788623994726, B1=250.47823300415627, K2=-30725.832466194333,
                  B2=-186.3080395926575)
# ... --uncertain Jm=±5% --uncertain Bm=±20% --uncertain delay=0.9ms:1.1ms added (1.969 x Ks)
WIDE_BOX = Gains(K1=40165.11210137909, B1=218.42190918225646, K2=-20947.81232997556,
                 B2=-155.0287431538945)
JOINT = Requirements(0.3, 30.0, "design", 0.1)


def gains_text(gains: Gains) -> str:
    return ",".join(f"{k}={v!r}" for k, v in gains.as_dict().items())


def graded(gains, requirements=None, thresholds=None):
    verdict = verify(PLANT, gains, DESIGN, requirements or Requirements())
    assert verdict.verified
    return verdict, readiness_of(verdict, thresholds)


@pytest.fixture(scope="module")
def nominal():
    return graded(NOMINAL)


@pytest.fixture(scope="module")
def small_box():
    return graded(SMALL_BOX, JOINT)


@pytest.fixture(scope="module")
def wide_box():
    return graded(WIDE_BOX, JOINT)


def test_nominal_optimum_is_fragile_with_every_reason(nominal):
    _, r = nominal
    assert r.grade == "fragile"
    text = " ".join(r.reasons)
    for name in ("Jm", "Bm", "Ks", "Jj", "delay"):
        assert f"{name}: every check holds only" in text
    assert r.joint_damping_ratio == pytest.approx(0.0063, abs=2e-4)
    assert r.contact_stiffness_nm_per_rad == pytest.approx(368, rel=0.01)
    assert any("rings" in reason for reason in r.reasons)
    flags = [f for remedy in r.remedies for f in remedy.flags]
    assert "--joint-margin 0.1" in flags
    assert any(f.startswith("--uncertain delay=") for f in flags)


def test_smallest_margin_is_real(nominal):
    """Beyond twice the smallest margin the whole verifier fails; at half of it it passes."""
    verdict, r = nominal
    name, value, side, _ = r.weakest
    assert name == "delay" and side == "high" and value < 1e-5

    def passes(factor):
        at = DesignModel(DESIGN.delay_s * (1 + factor * value))
        return verify(PLANT, NOMINAL, at, verdict.requirements).verified

    assert passes(0.5) and not passes(2.0)


def test_contact_limit_confirmed_by_the_certified_count(nominal):
    _, r = nominal
    ke = r.contact_stiffness_nm_per_rad
    below = coupled_stability_check(PLANT, NOMINAL, DESIGN, Environment(0.97 * ke))
    above = coupled_stability_check(PLANT, NOMINAL, DESIGN, Environment(1.03 * ke))
    assert below.status == "pass" and above.status == "fail"


def test_small_box_still_fragile_names_jm_and_the_delay(small_box):
    _, r = small_box
    assert r.grade == "fragile"
    fragile = [reason for reason in r.reasons if "every check holds" in reason]
    assert any(reason.startswith("Jm:") for reason in fragile)
    assert any(reason.startswith("delay:") for reason in fragile)
    assert r.margins["Jm"].low == pytest.approx(-0.0008e-2, abs=0.0005e-2)
    assert r.margins["delay"].high == pytest.approx(0.0006e-2, abs=0.0003e-2)
    flags = [f for remedy in r.remedies for f in remedy.flags]
    assert "--joint-margin 0.1" not in flags  # it has one already
    assert "--uncertain Jm=±10%" in flags and any(f.startswith("--uncertain delay=")
                                                  for f in flags)


def test_wide_box_gets_a_better_grade(wide_box):
    _, r = wide_box
    assert r.grade == "marginal"
    assert not r.remedies
    m = r.margins
    assert m["Jm"].low == pytest.approx(-0.168, abs=0.003)
    assert m["Jm"].high == pytest.approx(0.259, abs=0.003)
    assert m["delay"].high == pytest.approx(0.155, abs=0.003)
    assert m["Jj"].low == pytest.approx(-0.25, abs=0.005)
    assert m["Jj"].high == pytest.approx(1.20, abs=0.02)
    assert r.weakest[0] == "delay"


def test_thresholds_decide_the_grade(wide_box):
    verdict, _ = wide_box
    lenient = Thresholds(robust_joint_damping_ratio=0.05, robust_contact_stiffness_ratio=2.0)
    assert readiness_of(verdict, lenient).grade == "robust"
    strict = Thresholds(fragile_parameter_margin=0.2, robust_parameter_margin=0.3)
    r = readiness_of(verdict, strict)
    assert r.grade == "fragile" and any(x.startswith("delay:") for x in r.reasons)


def test_grade_boundaries():
    assert _grade(0.0099, 0.01, 0.1) == "fragile"
    assert _grade(0.01, 0.01, 0.1) == "marginal"
    assert _grade(0.1, 0.01, 0.1) == "robust"
    assert _grade(math.inf, 1.0, 3.0) == "robust"
    assert _grade(None, 1.0, 3.0) == "fragile" and _grade(math.nan, 1, 3) == "fragile"


def test_unverified_verdict_is_fragile():
    verdict = verify(PLANT, NOMINAL, DesignModel(1.1e-3))
    assert not verdict.verified
    r = assess(verdict, of_verdict(verdict))
    assert r.grade == "fragile" and "not for hardware" in r.reasons[0] and not r.remedies


def test_digital_failure_is_fragile(nominal):
    verdict, _ = nominal
    failed = {"verified": False, "status": "not verified",
              "sampled_design": {"sample_rate_hz": 1000.0}}
    r = assess(verdict, None, digital=failed)
    assert r.grade == "fragile" and r.reasons[0] == "digital verdict at 1000 Hz: not verified"


@pytest.mark.parametrize("table, message", [
    ({"robust_parameter_margin": -1}, "non-negative"),
    ({"fragile_joint_damping_ratio": 0.5}, "exceeds robust_joint_damping_ratio"),
    ({"robust_paramter_margin": 0.2}, "did you mean 'robust_parameter_margin'"),
    ({"robust_parameter_margin": "high"}, "must be a non-negative finite number"),
    ({"robust_parameter_margin": True}, "must be a non-negative finite number"),
])
def test_threshold_table_validated(table, message):
    with pytest.raises(InputError, match=message):
        Thresholds.from_table(table, "p.toml")


def test_problem_file_readiness_table(tmp_path, capsys):
    base = bundled_problem_path().read_text()
    good = tmp_path / "good.toml"
    good.write_text(base + "\n[readiness]\nrobust_parameter_margin = 0.5\n")
    code = main(["verify", str(good), "--json"])
    data = json.loads(capsys.readouterr().out)
    assert code == 0
    assert data["readiness"]["thresholds"]["robust_parameter_margin"] == 0.5
    assert data["readiness"]["grade"] == "marginal"  # Jj -45 % < 50 %
    bad = tmp_path / "bad.toml"
    bad.write_text(base + "\n[readiness]\nrobust_joint_zeta = 0.2\n")
    code = main(["verify", str(bad)])
    out, err = capsys.readouterr()
    assert code == 2 and out == "" and err.count("\n") == 1
    assert "[readiness]" in err and "robust_joint_zeta" in err


def test_verify_json_and_text_lead_with_the_grade(capsys):
    code = main(["verify", "--psi", "0.3", "--delay", "1ms", "--joint-margin", "0.1",
                 "--gains", gains_text(SMALL_BOX), "--json"])
    data = json.loads(capsys.readouterr().out)
    assert code == 0 and data["readiness"]["grade"] == "fragile"
    assert data["readiness"]["smallest_parameter_margin"]["parameter"] in ("Jm", "delay")
    code = main(["verify", "--psi", "0.3", "--delay", "1ms", "--joint-margin", "0.1",
                 "--gains", gains_text(SMALL_BOX)])
    lines = capsys.readouterr().out.splitlines()
    assert lines[1].startswith("VERIFIED") and lines[2].startswith("readiness: FRAGILE")
    head = "\n".join(lines[:12])
    assert "Jm: every check holds only" in head and "delay: every check holds only" in head


@pytest.mark.slow
def test_optimize_shows_fragile_first_with_a_priced_remedy(capsys):
    code = main(["optimize", "--psi", "0.3", "--delay", "1ms"])
    lines = capsys.readouterr().out.splitlines()
    assert code == 0
    assert lines[1].startswith("VERIFIED") and lines[2].startswith("readiness: FRAGILE")
    assert "rings" in "\n".join(lines[:12])
    remedy = next(line for line in lines if "--joint-margin 0.1" in line)
    assert "x Ks" in remedy + lines[lines.index(remedy) + 1]  # the price, computed
    assert all(len(line) <= 100 for line in lines)
    code = main(["optimize", "--psi", "0.3", "--delay", "1ms", "--json"])
    data = json.loads(capsys.readouterr().out)
    readiness = data["readiness"]
    assert readiness["grade"] == "fragile"
    priced = [r for r in readiness["remedies"] if r["flags"] == ["--joint-margin 0.1"]]
    # the price is the verified optimum with the joint disk (independently: optimize it)
    code = main(["optimize", "--psi", "0.3", "--delay", "1ms", "--joint-margin", "0.1",
                 "--json"])
    joint = json.loads(capsys.readouterr().out)
    estimate = priced[0]["estimated_stiffness_ratio"]  # verified, not polished: a bit lower
    assert joint["stiffness_ratio"] * 0.99 <= estimate <= joint["stiffness_ratio"] * (1 + 1e-9)
    assert priced[0]["estimated_stiffness_loss_fraction"] == pytest.approx(
        1 - estimate / data["stiffness_ratio"], rel=1e-9)


@pytest.mark.slow
def test_wide_box_verify_json_grades_marginal(capsys):
    code = main(["verify", "--psi", "0.3", "--delay", "1ms", "--joint-margin", "0.1",
                 "--gains", gains_text(WIDE_BOX), "--uncertain", "Jj=±10%", "--uncertain",
                 "Ks=±5%", "--uncertain", "Jm=±5%", "--uncertain", "Bm=±20%",
                 "--uncertain", "delay=0.9ms:1.1ms", "--json"])
    data = json.loads(capsys.readouterr().out)
    assert code == 0 and data["robust"]["verified"]
    assert data["readiness"]["grade"] == "marginal"



def test_a_verdict_that_does_not_pass_shows_no_margin_not_zero_percent(capsys):
    """A required check that fails at the values leaves no margin: the summary says so and
    names the check, instead of printing a '+0 %' margin (Table I's gains at 1 ms: the
    design denominator is unstable)."""
    status = "NOT VERIFIED"
    assert main(["verify", "--delay", "1ms"]) == 1
    out = capsys.readouterr().out
    line = next(line for line in out.splitlines() if line.startswith("readiness:"))
    assert status in out and "FRAGILE: no parameter margin: " in line
    assert "Jm: no margin (" in out and "+0 %" not in out


@pytest.mark.slow
def test_a_failing_robust_digital_verdict_makes_the_grade_fragile(capsys):
    """The box is verified on the digital loops too: where that verdict fails, the grade
    says fragile and names it, whatever the continuous box's verdict."""
    code = main(["verify", "--sample-rate", "40kHz", "--delay", "0.05ms",
                 "--uncertain", "delay=0.03ms:0.19ms", "--json"])
    data = json.loads(capsys.readouterr().out)
    assert code == 1 and not data["robust_digital"]["verified"]
    assert data["readiness"]["grade"] == "fragile"
    assert "the robust digital verdict over the box is" in " ".join(data["readiness"]["reasons"])


def test_export_refuses_a_digital_table_without_its_timing(tmp_path, capsys):
    """A result whose ``digital`` table lost its timing is refused in one line (exit 2),
    not an internal error while it is graded."""
    assert main(["verify", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    result.pop("readiness")
    result["digital"] = {"verified": False}
    path = tmp_path / "r.json"
    path.write_text(json.dumps(result))
    code = main(["export", str(path), "--format", "json", "--out", str(tmp_path / "g.json")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "digital.sampled_design" in err and "\n" not in err
    assert not (tmp_path / "g.json").exists()
