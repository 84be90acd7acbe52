"""What the readiness summary says beyond the grade: the price of the ``--uncertain``
remedy (an estimate from the box's weak corner, synth.synthesis.readiness_price) and the
nonlinear effects the verdict does not check, with the ``synth simulate`` command that
checks them (synth.analysis.readiness.NOT_CHECKED)."""

import json
import shlex

import pytest
from test_readiness import DESIGN, JOINT, NOMINAL, PLANT, SMALL_BOX

from synth.analysis.readiness import NOT_CHECKED, Margin, readiness_of
from synth.analysis.verify import verify
from synth.cli import main
from synth.core.model import stiffness_ratio
from synth.core.problem import Requirements
from synth.core.uncertainty import box_from_arguments
from synth.outputs.report import format_readiness
from synth.synthesis.readiness_price import box_estimate, price_remedies, weak_corner

# synth optimize --psi 0.3 --delay 1ms --sample-rate 2kHz (the 1 ms as transport delay on top
# of the 2 kHz firmware): 1.659 x Ks, verified; the friction limit cycle case
DIGITAL_2K = "K1=17402.51124974055,B1=110.5058651910164,K2=-8093.466902907463,B2=-66.0542427843276"


def test_the_weak_corner_takes_each_parameter_to_its_short_side():
    box = box_from_arguments(["Jm=±10%", "delay=0.9ms:1.1ms", "Jj=±10%"], PLANT, DESIGN)
    margins = {"Jm": Margin("Jm", 0.44, -0.2, 0.001, None, None),  # short above
               "delay": Margin("delay", 1e-3, -1.0, 3e-6, None, None),  # short above
               "Jj": Margin("Jj", 0.29, -3e-5, 9.0, None, None)}  # short below
    corner = weak_corner(box, margins)
    assert corner["Jm"] == box.ranges["Jm"][1] and corner["delay"] == box.ranges["delay"][1]
    assert corner["Jj"] == box.ranges["Jj"][0]
    assert weak_corner(box, {})["Jm"] == box.ranges["Jm"][0]  # unknown: the low side


def test_verify_leaves_the_box_remedy_unpriced_and_says_where_to_get_it():
    verdict = verify(PLANT, NOMINAL, DESIGN, Requirements())
    r = readiness_of(verdict)
    r.remedies = [m for m in r.remedies if m.flags[0].startswith("--uncertain")]
    assert r.remedies
    price_remedies(r, PLANT, DESIGN, Requirements(), estimate_box=False)
    assert r.remedies[0].stiffness_ratio is None
    assert "synth optimize prints an estimate" in r.remedies[0].price_note


@pytest.mark.slow
def test_the_box_estimate_bounds_the_robust_optimum_from_above():
    """The weak-corner estimate for the box of the acceptance's second design (Jj ±10 %,
    Ks ±5 %, --joint-margin 0.1) against that design's robust-verified optimum (2.257 x Ks,
    gains of tests/test_readiness.py, found by the full robust synthesis): a robust design
    passes at the corner too, so the estimate is not below it (to the polish's 0.2 %), and
    the box costs stiffness (below the plain optimum with the joint disk)."""
    verdict = verify(PLANT, NOMINAL, DESIGN, JOINT)
    margins = readiness_of(verdict).margins
    box = box_from_arguments(["Jj=±10%", "Ks=±5%"], PLANT, DESIGN)
    ratio, note = box_estimate(PLANT, DESIGN, JOINT, box, margins)
    assert ratio is not None, note
    assert ratio >= stiffness_ratio(PLANT, SMALL_BOX) * (1 - 2e-3)
    assert ratio <= 2.372 * (1 + 1e-3)  # the joint-disk optimum without a box (readiness.md)


def test_every_summary_says_what_it_does_not_check(capsys):
    assert main(["verify", "--delay", "0.1ms", "--json"]) == 0
    readiness = json.loads(capsys.readouterr().out)["readiness"]
    assert readiness["grade"] == "robust"  # even a robust grade says it
    assert readiness["not_checked"]["effects"] == list(NOT_CHECKED)
    command = readiness["not_checked"]["check_command"]
    assert command.startswith("synth simulate RESULT.json --scenario weight --friction ")
    verdict = verify(PLANT, NOMINAL, DESIGN, Requirements())
    r = readiness_of(verdict)
    r.result_file = "headline.json"
    text = " ".join(format_readiness(r).split())
    assert "not checked: Coulomb friction, torque limit, encoder quantisation" in text
    assert "synth simulate headline.json --scenario weight" in text


@pytest.mark.slow
def test_the_printed_command_reveals_the_2khz_friction_limit_cycle(capsys, tmp_path,
                                                                   monkeypatch):
    """The issue's case: the 2 kHz digital design with the 1 ms as transport delay verifies,
    yet under 1.5 Nm of Coulomb friction, a 50 Nm torque limit and a 1e-4 rad encoder it
    settles into a sustained 14.7 Hz limit cycle. The readiness summary of its result file
    prints the command; run as printed, it finds the oscillation (and exits 1)."""
    monkeypatch.chdir(tmp_path)
    argv = ["verify", "--psi", "0.3", "--delay", "1ms", "--sample-rate", "2kHz", "--gains",
            DIGITAL_2K, "--json"]
    assert main(argv) == 0
    (tmp_path / "digital.json").write_text(capsys.readouterr().out)
    assert main(["verify", "digital.json"]) == 0
    out = " ".join(capsys.readouterr().out.split())
    command = out.split("your drive's values: ", 1)[1].split(" plant ", 1)[0]
    assert command == ("synth simulate digital.json --scenario weight --friction 1.5Nm "
                       "--torque-limit 50Nm --encoder 0.0001rad")
    code = main([*shlex.split(command)[1:], "--json"])
    captured = capsys.readouterr()
    summary = json.loads(captured.out)
    assert code == 1  # the oscillation still grows at the end of the 2 s run
    assert summary["sustained_oscillation"]
    assert summary["oscillation_frequency_hz"] == pytest.approx(14.7, abs=0.1)
    assert summary["overshoot_percent"] > 100
    assert "digital controller at 2000 Hz as verified" in summary["method"]
