"""Defects found by a code review of the command line, each with the test that caught it.

The 4 kHz designs are ``synth optimize --psi 0.3 --sample-rate 4kHz`` on the bundled problem
(transport delay 0.1 ms), without and with ``--joint-margin 0.1``, gains as it printed them.
"""

import json
import math
from fractions import Fraction

import pytest
from conftest import HEADLINE_TEXT

from synth.analysis.checks import CheckKey, display
from synth.cli import main
from synth.core.model import Gains

# synth optimize --psi 0.3 --sample-rate 4kHz (3.7652 x Ks)
DIGITAL_4K = Gains(K1=145903.920844152, B1=397.4406995511333, K2=-108333.41558175425,
                   B2=-322.96451371550165)
# ... --joint-margin 0.1 (3.3643 x Ks); its continuous joint margin at the 0.1 ms transport
# delay alone is 0.0957 < 0.1, its digital one 0.1000
DIGITAL_4K_JOINT = Gains(K1=120370.93163063706, B1=429.93516832697316, K2=-85772.51365849224,
                         B2=-360.32753668252104)


def text(gains: Gains) -> str:
    return ",".join(f"{k}={v!r}" for k, v in gains.as_dict().items())


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


# --------------------------------------------- item 5: optimize and verify agree at 4 kHz


def test_verify_judges_a_digital_controller_by_its_sampled_data_verdict(capsys):
    """The rule of synth.analysis.digital.sampled_verdict, in verify as in optimize: the
    continuous design-model checks (at T_eq) are shown, not required; the exact digital
    checks decide. Before: verify required the continuous model at the transport delay
    alone too, and refused this design (joint margin 0.0957 < 0.1) that optimize verified."""
    code, out, err = run(capsys, "verify", "--gains", text(DIGITAL_4K_JOINT), "--psi", "0.3",
                         "--sample-rate", "4kHz", "--joint-margin", "0.1", "--json")
    data = json.loads(out)
    assert code == 0 and data["verified"] and data["digital"]["verified"], err
    checks = {c["name"]: c for c in data["checks"]}
    assert not checks[display(CheckKey.JOINT_MARGIN) + " [continuous, T_eq]"]["required"]
    assert checks[display(CheckKey.DIGITAL_JOINT_MARGIN)]["required"]
    assert checks[display(CheckKey.DIGITAL_JOINT_MARGIN)]["status"] == "pass"
    # the design-model checks are the continuous model's at T_eq = T + (d + 1/2) Ts
    assert math.isclose(data["design_model"]["delay_s"], 1e-4)
    assert data["digital"]["sampled_design"]["equivalent_delay_s"] == pytest.approx(4.75e-4)
    # a requirement the digital loop misses still fails: a wider joint disk than it has
    code, out, _ = run(capsys, "verify", "--gains", text(DIGITAL_4K_JOINT), "--psi", "0.3",
                       "--sample-rate", "4kHz", "--joint-margin", "0.2", "--json")
    data = json.loads(out)
    assert code == 1 and not data["verified"]
    assert {c["name"] for c in data["checks"] if c["required"] and c["status"] != "pass"} == {
        display(CheckKey.DIGITAL_JOINT_MARGIN)}


@pytest.mark.slow
def test_optimize_then_verify_agree_at_4khz(tmp_path, capsys):
    result = tmp_path / "r.json"
    code, out, err = run(capsys, "optimize", "--psi", "0.3", "--sample-rate", "4kHz",
                         "--joint-margin", "0.1", "--out", str(result))
    assert code == 0 and out.splitlines()[1].startswith("VERIFIED"), err
    stored = json.loads(result.read_text())
    code, out, _ = run(capsys, "verify", str(result), "--json")
    data = json.loads(out)
    assert code == 0 and data["verified"] == stored["verified"] is True
    assert ({c["name"]: (c["required"], c["status"]) for c in data["checks"]}
            == {c["name"]: (c["required"], c["status"]) for c in stored["checks"]})
    code, out, _ = run(capsys, "verify", str(result))
    assert code == 0 and out.splitlines()[1].startswith("VERIFIED")


# ------------------------------------------- item 6: simulate at 4 kHz with the default step


def test_step_dividing_the_sample_period():
    from synth.outputs.simulate import step_dividing

    step = step_dividing(4000.0, 1e-4)
    assert step <= 1e-4 and Fraction(1, 4000) / Fraction(step).limit_denominator(10**9) == 3
    assert step_dividing(4000.0, 1e-4, short=True) == 62.5e-6  # 4 steps per period
    assert step_dividing(2000.0, 1e-4) == pytest.approx(1e-4)  # 5 steps: unchanged
    assert step_dividing(None, 1e-4) == 1e-4


def test_simulate_at_4khz_picks_a_step_dividing_the_period(capsys):
    code, out, err = run(capsys, "simulate", "--gains", text(DIGITAL_4K), "--psi", "0.3",
                         "--sample-rate", "4kHz", "--duration", "0.3s", "--json")
    assert code in (0, 1) and "whole" not in err, err  # before: exit 2, "choose --step"
    data = json.loads(out)
    assert data["step_s"] == pytest.approx(2.5e-4 / 3)
    code, _, err = run(capsys, "simulate", "--gains", text(DIGITAL_4K), "--psi", "0.3",
                       "--sample-rate", "4kHz", "--step", "100us")
    assert code == 2 and "use --step 62.5us, or leave --step out" in err
    assert len(err.strip().splitlines()) == 1


# ------------------------------------------ item 7: the digital delay margin's reference


def test_digital_delay_margin_names_the_equivalent_delay(capsys):
    _code, out, _ = run(capsys, "verify", "--gains", text(DIGITAL_4K), "--psi", "0.3",
                       "--sample-rate", "4kHz", "--json")
    reasons = json.loads(out)["readiness"]["reasons"]
    delay = [r for r in reasons if r.startswith("delay")]
    assert delay and all(r.startswith("delay (relative to T_eq = 0.475 ms): ") for r in delay)
    _, out, _ = run(capsys, "verify", "--gains", text(DIGITAL_4K), "--psi", "0.3",
                    "--sample-rate", "4kHz")
    assert "- delay (relative to T_eq = 0.475 ms): every check holds only" in out


def test_digital_headline_delay_margin_names_the_equivalent_delay():
    from synth.analysis.readiness import Margin, Readiness, Thresholds
    from synth.outputs.report import format_readiness

    margins = {"delay": Margin("delay", 4.75e-4, -1.0, 0.0066, None, "design ψ")}
    r = Readiness("fragile", [], True, margins, "", 0.3, None, None, "",
                  {"sample_rate_hz": 4000.0, "status": "verified"}, Thresholds(), 3.0)
    assert "smallest margin delay (relative to T_eq = 0.475 ms) +0.66 %" in format_readiness(r)
    r.digital = None  # a continuous design: its delay is the design's own
    assert "smallest margin delay +0.66 %" in format_readiness(r)


# -------------------------------------------------- item 4: tables wrap at word boundaries


def test_digital_verify_table_wraps_at_words(capsys):
    """Every word of the wrapped table is a word of the full rows (``--wide``): no cell is
    broken inside a word (before: ``(N`` / ``yquist),``, ``Sc`` / ``hur–Cohn``), and every
    line keeps within 100 columns."""
    argv = ["verify", "--gains", HEADLINE_TEXT, "--delay", "1ms", "--sample-rate", "2kHz"]
    _, wrapped, _ = run(capsys, *argv)
    _, wide, _ = run(capsys, *argv, "--wide")
    assert max(len(line) for line in wrapped.splitlines()) <= 100
    table = wrapped[wrapped.index("status  req"):wrapped.index("\nloop ")]
    assert "Schur–Cohn" in table and "(Nyquist)," in table
    words = {word for word in table.split() if word.strip("-")}  # not the rule under the head
    assert words <= set(wide.split())


def test_column_table_breaks_a_word_only_when_words_cannot_fit(monkeypatch):
    from synth.outputs import report

    monkeypatch.setattr(report, "WIDTH", 100)
    rows = [["name", "text"], ["x" * 30, " ".join(["sampled-data"] * 12)]]
    lines = report._column_table(rows).splitlines()
    assert max(map(len, lines)) <= 100 and "x" * 30 in lines[2]
    assert all(set(line.split()) <= {"x" * 30, "sampled-data"} for line in lines[2:])
    rows = [["a", "b"], ["y" * 70, "z" * 70]]  # no fit at word boundaries: words break
    assert max(map(len, report._column_table(rows).splitlines())) <= 100


# --------------------------------------- item 3: one unit table for every quantity reader


def test_environment_and_datasheet_read_the_same_unit_tables(monkeypatch):
    """A unit added to synth.core.units reaches both readers: there is one table (before:
    synth.core.environment and synth.core.datasheet each kept their own)."""
    from synth.core import units
    from synth.core.datasheet import datasheet_problem
    from synth.core.environment import parse_environment

    monkeypatch.setitem(units.STIFFNESS, "mnm/rad", 1e-3)
    monkeypatch.setitem(units.INERTIA, "t m^2", 1e3)
    env = parse_environment("stiffness=5000mNm/rad,mass=0.001t m^2")
    assert env.stiffness_nm_per_rad == 5.0 and env.mass_kg_m2 == 1.0
    _, values = datasheet_problem("1e-6t m^2", "100", "0", "1180000mNm/rad", "0.29")
    assert values["Ks"] == 1180.0 and math.isclose(values["Jm"], 1e4 * 1e-3)


@pytest.mark.parametrize("item, field, value", [  # the environment's units, as before
    ("stiffness=5kNm/rad", "stiffness_nm_per_rad", 5000.0),
    ("stiffness=1Nm/deg", "stiffness_nm_per_rad", 180 / math.pi),
    ("damping=2Nms/rad", "damping_nm_s_per_rad", 2.0),
    ("damping=2 Nm s/rad", "damping_nm_s_per_rad", 2.0),
    ("damping=2nm*s/rad", "damping_nm_s_per_rad", 2.0),
    ("mass=0.5kgm2", "mass_kg_m2", 0.5), ("mass=0.5 kg m^2", "mass_kg_m2", 0.5),
    ("mass=3", "mass_kg_m2", 3.0),
])
def test_environment_units_unchanged(item, field, value):
    from synth.core.environment import parse_environment

    assert math.isclose(getattr(parse_environment(item), field), value)


def test_datasheet_units_unchanged():
    from synth.core.datasheet import datasheet_problem

    _, v = datasheet_problem("1200 g cm^2", "160:1", "0.5 mNm/krpm", "1.18kNm/rad",
                             "0.2:0.4 kg m^2")
    assert math.isclose(v["Jm"], 160**2 * 1200e-7)
    assert math.isclose(v["Bm"], 160**2 * 0.5e-3 * 60 / (2 * math.pi * 1000))
    assert v["Ks"] == 1180.0 and math.isclose(v["Jj"], 0.3)


@pytest.mark.parametrize("call, message", [
    (lambda: __import__("synth.core.environment", fromlist=["x"]).parse_environment(
        "stiffness=5N/m"), "unknown unit 'N/m' in --environment stiffness '5N/m': use Nm/rad"),
    (lambda: __import__("synth.core.environment", fromlist=["x"]).parse_environment(
        "damping=-2"), "must be non-negative"),
    (lambda: __import__("synth.core.datasheet", fromlist=["x"]).datasheet_problem(
        "1 lb ft^2", "100", "0", "1180", "0.29"), "--rotor-inertia '1 lb ft^2': use kg m^2"),
])
def test_unit_errors_are_one_line(call, message):
    from synth.core.errors import InputError

    with pytest.raises(InputError, match=message.replace("(", r"\(").replace(")", r"\)")
                       .replace("^", r"\^").replace("*", r"\*")):
        call()


# ------------------------------------ item 1: export re-verifies, never trusts the file


@pytest.fixture(scope="module")
def headline_result(tmp_path_factory):
    """``synth verify --gains HEADLINE --delay 1ms --json``: a verified result document."""
    import contextlib
    import io

    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main(["verify", "--gains", HEADLINE_TEXT, "--delay", "1ms", "--json"]) == 0
    return json.loads(out.getvalue())


def export(tmp_path, capsys, document, fmt="c-header", *extra):
    source, target = tmp_path / "r.json", tmp_path / ("out." + fmt)
    source.write_text(json.dumps(document))
    code = main(["export", str(source), "--format", fmt, "--out", str(target), *extra])
    out, err = capsys.readouterr()
    return code, out, err, target


def test_export_refuses_a_tampered_result(headline_result, tmp_path, capsys):
    """Gains changed by hand, ``verified: true`` kept: refused, exit 1, one line naming the
    failing check, no file (before: exported as verified with the file's margins)."""
    tampered = {**headline_result, "gains": {**headline_result["gains"],
                                             "K1": 1.5 * headline_result["gains"]["K1"]}}
    assert tampered["verified"] is True
    code, out, err, target = export(tmp_path, capsys, tampered)
    assert code == 1 and not target.exists() and out == ""
    assert len(err.strip().splitlines()) == 1
    assert "says verified, but its gains do not verify now (margin L1: min |1 + L1|" in err


def test_export_recomputes_verified_margins_and_grade(headline_result, tmp_path, capsys):
    """The file's verified flag, margins and readiness are replaced by the verifier's."""
    stale = {**headline_result, "verified": False,
             "margins": {**headline_result["margins"],
                         "L1": {**headline_result["margins"]["L1"], "disk": 0.99}},
             "readiness": {**headline_result["readiness"], "grade": "robust", "reasons": []}}
    code, _, err, target = export(tmp_path, capsys, stale, "json")
    assert code == 0, err
    design = json.loads(target.read_text())["designs"][0]
    assert design["verified"] is True
    assert design["L1_disk"] == pytest.approx(headline_result["margins"]["L1"]["disk"])
    assert design["readiness_grade"] == "fragile"  # the headline optimum is fragile


def test_export_re_verifies_a_digital_result_at_its_own_rate(tmp_path, capsys):
    """A digital result whose stored rate was edited (4 kHz design, file says 2 kHz):
    the sampled-data verdict at the file's timing fails, so nothing is exported."""
    import contextlib
    import io

    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main(["verify", "--gains", text(DIGITAL_4K), "--psi", "0.3", "--sample-rate",
                     "4kHz", "--json"]) == 0
    document = json.loads(out.getvalue())
    code, _, err, _ = export(tmp_path, capsys, document)
    assert code == 0, err
    timing = document["digital"]["sampled_design"]
    document["digital"]["sampled_design"] = {**timing, "sample_rate_hz": 2000.0,
                                             "sample_period_s": 5e-4,
                                             "equivalent_delay_s": 1.1e-3}
    code, _, err, _target = export(tmp_path, capsys, document, "c-header", "--force")
    assert code == 1, err
    assert "says verified, but its gains do not verify now (digital" in err


@pytest.mark.slow
def test_export_re_verifies_a_robust_claim(headline_result, tmp_path, capsys):
    """A box added by hand with ``verified: true``: the robust verdict is run again."""
    claimed = {**headline_result, "robust": {"verified": True,
                                             "uncertainty": {"Jj_kg_m2": [0.2, 0.4]}}}
    code, _, err, target = export(tmp_path, capsys, claimed)
    assert code == 1 and not target.exists()
    assert "says robust verified, but its gains do not robust verify now" in err


# ------------------------------------------ item 2: the bound's stability region is searched


@pytest.mark.parametrize("loop", ["L1", "L2"])
def test_loop_region_k_max_is_the_arc_maximum(loop):
    """K_max of the region is the arc's maximum found between the samples (a 600,000-point
    grid finds nothing above it to 1e-10; before, the 6000-sample maximum was 1.7e-8 low
    on L1 at 1 ms, above the bound's 1e-9 safety margin), and it is labelled searched."""
    import numpy as np

    from synth.analysis import bound as b
    from synth.core.model import DesignModel, Plant

    plant, design = Plant(0.44, 17.9, 1180.0, 0.29), DesignModel(1e-3)
    region = b.loop_region(plant, design, loop)
    a0, A = b._plane_forms(plant, design, loop)(
        np.linspace(0.05 * region.return_rad_s, region.return_rad_s, 600_000))
    matrix = np.stack([np.stack([A[:, 0].real, A[:, 1].real], -1),
                       np.stack([A[:, 0].imag, A[:, 1].imag], -1)], axis=1)
    dense = np.linalg.solve(matrix, np.stack([-a0.real, -a0.imag], -1)[..., None])[..., 0, 0]
    assert region.k_max >= dense.max() * (1 - 1e-10)
    assert region.to_dict()["method"].startswith("searched")


def test_bound_report_says_searched_not_certified():
    from synth.analysis import bound as b
    from synth.cli_bound import bound_lines
    from synth.core.model import DesignModel, Plant

    plant, design = Plant(0.44, 17.9, 1180.0, 0.29), DesignModel(1e-3)
    regions = {loop: b.loop_region(plant, design, loop) for loop in ("L1", "L2")}
    result = b.StiffnessBound(2.7, 2.6, None, False, [100.0], None, None, False, False,
                              rests_on=b.RESTS_ON, plant=plant, regions=regions)
    data = result.to_dict()
    assert data["claim"] == "searched" and "searched" in data["rests_on"]
    assert data["stability_regions"]["L1"]["k_max"] == regions["L1"].k_max
    text = "\n".join(bound_lines(result))
    assert text.startswith("upper bound (searched): k/Ks <= 2.7 ")
    assert "L1 stability region: K1 <= " in text and "certified" not in text
    assert max(map(len, text.splitlines())) <= 100


@pytest.mark.slow
def test_export_re_verifies_a_robust_digital_claim(tmp_path, capsys):
    """A digital result with a box claimed robust: the robust digital verdict is run too
    (the 4 kHz optimum sits on its ψ limit, so even Jj ±0.03 % breaks it)."""
    import contextlib
    import io

    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main(["verify", "--gains", text(DIGITAL_4K), "--psi", "0.3", "--sample-rate",
                     "4kHz", "--json"]) == 0
    document = json.loads(out.getvalue())
    document["robust"] = {"verified": True, "uncertainty": {"Jj_kg_m2": [0.2899, 0.2901]}}
    code, _, err, target = export(tmp_path, capsys, document)
    assert code == 1 and not target.exists()
    assert "says robust digital verified, but its gains do not robust digital verify" in err
