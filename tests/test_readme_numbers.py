"""The documentation's numbers stay true: each number the README and the documentation
pages (docs/) quote from a command is found on its page by its sentence and recomputed
here, or found in the sample output the page shows (which tests/test_docs.py checks is
what synth prints today), to the digits it shows.

Fast: the Table I design, the three readiness designs (gains stored in
tests/test_readiness.py), the friction describing function and the numbers quoted from
sample outputs. Slow: everything that needs an optimisation (the headline optimum
optimised afresh, the digital optima, the sample-rate sweep), a robust verification or a
long simulation (so that a change of the optimiser, such as the polish, cannot leave them
stale). Timings are not asserted (no timing assertions in tests).
"""

import contextlib
import io
import json
import math
import re
from pathlib import Path

import pytest
from test_readiness import DESIGN, JOINT, NOMINAL, PLANT, SMALL_BOX, WIDE_BOX

from synth.analysis.checks import CheckKey
from synth.analysis.contact import lossless_limit
from synth.analysis.digital import sampled_design, verify_digital
from synth.analysis.readiness import readiness_of
from synth.analysis.theory import efficiency
from synth.analysis.verdict_margins import of_verdict
from synth.analysis.verify import verify
from synth.core.model import DesignModel, stiffness_ratio
from synth.core.problem import Requirements, load_problem

ROOT = Path(__file__).parent.parent
DOCS = ROOT / "docs"
SAMPLES = DOCS / "samples"
NUMBER = r"([−+-]?\d+(?:\.\d+)?(?:e-?\d+)?)"


def page(name: str) -> str:
    """A page's text, whitespace collapsed (``README`` or a path under docs/)."""
    path = ROOT / "README.md" if name == "README" else DOCS / name
    return " ".join(path.read_text(encoding="utf-8").split())


def quoted(pattern: str, where: str) -> tuple[str, ...]:
    """The numbers a passage of page ``where`` quotes (``NUM`` marks each), failing if the
    passage is gone."""
    regex = re.escape(pattern).replace("NUM", NUMBER).replace(r"\ ", r"\s+")
    match = re.search(regex, page(where))
    assert match, f"{where} no longer says: {pattern}"
    return match.groups()


def agrees(shown: str, actual: float, scale: float = 1.0) -> None:
    """``actual * scale`` rounds to ``shown`` (to the last digit shown)."""
    value = float(shown.replace("−", "-"))
    mantissa = shown.replace("−", "-").split("e")[0]
    decimals = len(mantissa.split(".")[1]) if "." in mantissa else 0
    exponent = int(shown.split("e")[1]) if "e" in shown else 0
    tolerance = 0.5 * 10.0 ** (exponent - decimals) * (1 + 1e-9) + 1e-12 * abs(value)
    assert abs(actual * scale - value) <= tolerance, (shown, actual * scale)


def test_efficiency_bound():
    for where in ("README", "concepts.md"):
        (eta,) = quoted("eta(0.3) = NUM", where) if where == "README" else quoted(
            r"\qquad \eta(0.3) = NUM", where)
        agrees(eta, efficiency(0.3))


def test_table_one_contact_limit():
    ke, ratio, crossing = quoted(
        "undamped springs up to NUM N m/rad (NUM × Ks), the boundary crossing at NUM rad/s",
        "commands/contact.md")
    problem = load_problem()
    limit = lossless_limit(problem.plant, problem.gains, problem.design, 0.0,
                           100 * problem.plant.Ks)
    agrees(ke, limit.stiffness_nm_per_rad)
    agrees(ratio, limit.stiffness_nm_per_rad / problem.plant.Ks)
    agrees(crossing, limit.crossing_rad_s)


def _readiness_row(command: str):
    text = page("readiness.md")
    start = text.index(f"| {command}")
    return [c.strip() for c in text[start:].split("|")[1:8]]


READINESS_ROWS = [
    ("`synth optimize --psi 0.3 --delay 1ms`", NOMINAL, Requirements(), None),
    ("`… --joint-margin 0.1 --uncertain Jj=±10% --uncertain Ks=±5%`", SMALL_BOX, JOINT,
     ["Jj=±10%", "Ks=±5%"]),
    ("`… --uncertain Jm=±5% --uncertain Bm=±20% --uncertain delay=0.9ms:1.1ms` added",
     WIDE_BOX, JOINT, ["Jj=±10%", "Ks=±5%", "Jm=±5%", "Bm=±20%", "delay=0.9ms:1.1ms"])]


@pytest.mark.parametrize("command, gains, requirements, box", READINESS_ROWS)
def test_readiness_table(command, gains, requirements, box):
    _, ratio, smallest, zeta, contact, box_verdict, grade = _readiness_row(command)
    verdict = verify(PLANT, gains, DESIGN, requirements)
    r = readiness_of(verdict)
    assert r.grade == grade or box is not None  # a box row: graded with its box (slow test)
    assert (box_verdict == "no box") == (box is None)
    agrees(ratio, stiffness_ratio(PLANT, gains))
    agrees(zeta, r.joint_damping_ratio)
    agrees(contact.split()[0], r.contact_ratio)
    for name, shown in re.findall(r"(Jm|Jj|delay) ([−+]\d+(?:\.\d+)?) %", smallest):
        margin = r.margins[name]
        agrees(shown, margin.high if not shown.startswith("−") else margin.low, 100)
    for name, low, high in re.findall(r"(Jm|Jj) ([−+]?\d+(?:\.\d+)?) … ([−+]\d+(?:\.\d+)?) %",
                                      smallest):
        agrees(low, r.margins[name].low, 100)
        agrees(high, r.margins[name].high, 100)


@pytest.mark.slow
@pytest.mark.parametrize("command, gains, requirements, box", READINESS_ROWS[1:])
def test_readiness_table_box_verdict_and_grade(command, gains, requirements, box):
    """The box rows: the robust verdict over the box the gains were made for, and the
    grade graded with it (as synth verify --uncertain grades them)."""
    from synth.analysis.robust import verify_robust
    from synth.core.uncertainty import box_from_arguments

    *_, box_verdict, grade = _readiness_row(command)
    uncertainty = box_from_arguments(box, PLANT, DESIGN)
    robust = verify_robust(PLANT, gains, DESIGN, requirements, uncertainty)
    assert robust.status == box_verdict == "verified"
    verdict = verify(PLANT, gains, DESIGN, requirements)
    r = readiness_of(verdict, uncertainty=uncertainty, robust=robust.to_dict())
    assert r.grade == grade


def test_the_joint_rings_by_the_rule_of_thumb():
    """'ζ ≈ 0.65 R' against the R table (to the rule's own ±15 %)."""
    (factor,) = quoted("damped with ζ ≈ NUM R", "readiness.md")
    header, _ratios, zetas = _joint_margin_rows()
    for radius, zeta in zip(header[2:], zetas[2:], strict=True):
        assert abs(float(zeta) / float(radius) / float(factor) - 1) < 0.15, (radius, zeta)


def _joint_margin_rows():
    lines = (DOCS / "readiness.md").read_text().splitlines()
    at = next(i for i, line in enumerate(lines) if line.startswith("| R | 0 (not required)"))

    def cells(line):
        return [c.strip() for c in line.strip().strip("|").split("|")]

    header, ratio_cells, zeta_cells = cells(lines[at]), cells(lines[at + 2]), cells(lines[at + 3])
    assert ratio_cells[0] == "k / Ks" and zeta_cells[0] == "joint ζ"
    return header, ratio_cells, zeta_cells


def test_friction_describing_function():
    """simulate.md's describing-function figures (synth.analysis.friction), Table I."""
    from synth.analysis.friction import coulomb_limit_cycles

    frequency, amplitude = quoted("predicts it by the describing function (NUM Hz, NUM rad per "
                                  "N m", "commands/simulate.md")
    problem = load_problem()
    (cycle,) = coulomb_limit_cycles(problem.plant, problem.gains, problem.design)
    agrees(frequency, cycle.frequency_hz)
    agrees(amplitude, cycle.joint_amplitude_rad_per_nm)
    (theory,) = quoted("for Table I at 0.1 ms NUM Hz, simulated", "theory.md")
    agrees(theory, cycle.frequency_hz)


@pytest.mark.slow
def test_friction_limit_cycle_in_time():
    """'synth simulate --scenario weight --friction 1.5Nm: ≈ 18 Hz, 1.5e-5 rad per N m'."""
    from synth.cli import main

    frequency, per_nm = quoted("--scenario weight --friction 1.5Nm`: ≈ NUM Hz, NUM rad per N m",
                               "commands/simulate.md")
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main(["simulate", "--scenario", "weight", "--friction", "1.5Nm", "--json"]) == 0
    data = json.loads(out.getvalue())
    assert data["sustained_oscillation"]
    agrees(frequency, data["oscillation_frequency_hz"])
    agrees(per_nm, data["oscillation_amplitude_rad"] / 1.5)
    (simulated,) = quoted("simulated NUM Hz; the paper", "theory.md")
    agrees(simulated, data["oscillation_frequency_hz"])


# numbers a page quotes from the sample output it shows: (page, passage, sample)
FROM_SAMPLES = [
    ("getting-started.md", "stiffness it buys: NUM N m/rad, **NUM times the physical spring",
     "optimize"),
    ("getting-started.md", "for a delay up to +NUM %, the joint mode rings (ζ = NUM), and it is "
     "unstable against a lossless spring stiffer than NUM × Ks", "optimize"),
    ("getting-started.md", "(`--joint-margin 0.1`: NUM × Ks)", "optimize"),
    ("getting-started.md", "the passive phase band ends at NUM rad/s", "optimize"),
    ("getting-started.md", "needs only ψ ≥ NUM rad", "optimize"),
    ("getting-started.md", "would need ψ ≥ NUM rad", "optimize"),
    ("getting-started.md", "Note the joint's **NUM**", "optimize"),
    ("getting-started.md", "NUM is the disk that guarantees a 30° phase margin", "optimize"),
    ("getting-started.md", "$\\min|1 + L_3|$ for the loop the joint inertia closes; NUM",
     "optimize"),
    ("getting-started.md", "needs ψ ≥ NUM rad at NUM rad/s", "optimize"),
    ("getting-started.md", "L1 tolerates NUM ms more delay", "optimize"),
    ("commands/optimize.md", "the L1 disk (NUM at NUM rad/s)", "optimize"),
    ("commands/optimize.md", "(exactly 0.3 rad at NUM rad/s)", "optimize"),
    ("index.md", "renders **NUM × Ks** at a 1 ms delay", "optimize"),
    ("README", "It renders NUM × Ks at a 1 ms delay", "optimize"),
    ("concepts.md", "synth's 1 ms optimum renders **NUM × Ks**", "optimize"),
    ("concepts.md", "the paper's gains render **NUM × Ks** and need only ψ = NUM rad", "verify"),
    ("commands/verify.md", "the nominal joint port needs ψ ≥ NUM rad, the corrected Theorem 3 "
     "certifies only NUM rad, the design model at 0.1 ms needs NUM rad", "verify"),
    ("commands/verify.md", "counterexample at $J_j = NUM$, and the box may be scaled only to "
     "NUM %", "verify_robust"),
    ("commands/contact.md", "give the environment damping (NUM N m s/rad at 10 × Ks here)",
     "contact_headline"),
    ("commands/simulate.md", "compare with the expected $k$ (NUM N m/rad)", "simulate"),
    ("commands/simulate.md", "The NUM Hz ringing with a decay rate of only NUM 1/s", "simulate"),
    ("commands/export.md", "`joint_least_damping_ratio` (NUM here)", "export_yaml"),
    ("commands/schedule.md", "at 2800 N m/rad only NUM°", "schedule"),
    ("tutorial.md", "Verified at **NUM × Ks**: the joint renders NUM N m/rad",
     "tutorial_optimize"),
    ("tutorial.md", "the joint port needs ψ = NUM rad and the joint-loop disk drops to NUM",
     "tutorial_verify_box"),
    ("tutorial.md", "**NUM × Ks**, robust verified over the box", "tutorial_robust"),
    ("tutorial.md", "**NUM × Ks** (graded fragile too", "tutorial_digital"),
    ("tutorial.md", "$J_m$ may grow only NUM % before", "tutorial_digital"),
    ("tutorial.md", "(the *equivalent delay* NUM ms in the output)", "tutorial_digital"),
    ("tutorial.md", "(NUM against NUM N m/rad) and the joint mode (NUM Hz) dies out at NUM 1/s",
     "tutorial_simulate"),
]


def _sample_numbers(name: str) -> list[float]:
    text = (SAMPLES / f"{name}.txt").read_text(encoding="utf-8")
    return [float(x) for x in re.findall(r"[-+]?\d+(?:\.\d+)?(?:e[-+]?\d+)?", text)]


@pytest.mark.parametrize("where, passage, sample", FROM_SAMPLES)
def test_numbers_quoted_from_a_sample_output(where, passage, sample):
    """Each number of the passage is one the sample prints, to the digits the page shows
    (the sample is synth's output today: tests/test_docs.py)."""
    printed = _sample_numbers(sample)
    for shown in quoted(passage, where):
        value = float(shown.replace("−", "-"))
        decimals = len(shown.split(".")[1]) if "." in shown else 0
        tolerance = 0.5 * 10.0 ** -decimals * (1 + 1e-9)
        assert any(abs(abs(p) - abs(value)) <= tolerance for p in printed), (where, shown)


@pytest.fixture(scope="module")
def headline():
    """``synth optimize --psi 0.3 --delay 1ms``, optimised now."""
    from synth.synthesis.optimize import optimize

    problem = load_problem()
    result = optimize(problem.plant, DesignModel(1e-3), Requirements())
    assert result.success
    return problem.plant, result


@pytest.mark.slow
def test_the_stored_headline_gains_are_the_optimum(headline):
    """tests/test_readiness.py's NOMINAL, which the fast tests use, is what optimize gives."""
    _, result = headline
    for name, value in NOMINAL.as_dict().items():
        assert math.isclose(result.gains.as_dict()[name], value, rel_tol=1e-4), name


@pytest.mark.slow
def test_headline_parameter_margins(headline):
    plant, result = headline
    margins = of_verdict(result.verdict)
    jj, ks, jm, design_jj, design_rel = quoted(
        "nominal joint polynomial fails at Jj NUM %, Ks NUM %, Jm NUM %, and its design-model "
        "joint at Jj NUM (NUM %)", "commands/verify.md")
    agrees(jj, margins["Jj"].checks["nominal joint"].low / plant.Jj - 1, 100)
    agrees(ks, margins["Ks"].checks["nominal joint"].high / plant.Ks - 1, 100)
    agrees(jm, margins["Jm"].checks["nominal joint"].high / plant.Jm - 1, 100)
    agrees(design_jj, margins["Jj"].checks["design joint"].low)
    agrees(design_rel, margins["Jj"].checks["design joint"].low / plant.Jj - 1, 100)
    (again,) = quoted("fails its nominal joint check at NUM % of $J_j$", "concepts.md")
    agrees(again, margins["Jj"].checks["nominal joint"].low / plant.Jj - 1, 100)
    jj, jm_low, jm_high, delay = quoted(
        "every required check holds only for Jj NUM % (design ψ), Jm NUM % (L1 margin) to "
        "NUM % (design ψ), and delays up to NUM % (L1 margin)", "commands/verify.md")
    fast = {name: m.all_checks for name, m in margins.items()}
    agrees(jj, fast["Jj"].low.value / plant.Jj - 1, 100)
    agrees(jm_low, fast["Jm"].low.value / plant.Jm - 1, 100)
    agrees(jm_high, fast["Jm"].high.value / plant.Jm - 1, 100)
    agrees(delay, fast["delay"].high.value / 1e-3 - 1, 100)
    assert fast["Jj"].low.check == CheckKey.DESIGN_PSI
    assert fast["Jm"].low.check == CheckKey.MARGIN_L1
    assert fast["Jm"].high.check == CheckKey.DESIGN_PSI
    assert fast["delay"].high.check == CheckKey.MARGIN_L1


@pytest.mark.slow
def test_headline_joint_damping_and_contact(headline):
    plant, result = headline
    (zeta,) = quoted("optimum at 1 ms has a joint mode with ζ ≈ NUM,", "readiness.md")
    agrees(zeta, result.verdict.data["stability"]["joint"]["least_damping_ratio"])
    limit = lossless_limit(plant, result.gains, DesignModel(1e-3), 0.0, 100 * plant.Ks)
    ke, ratio = quoted("tolerates lossless springs only up to NUM N m/rad (NUM × Ks)",
                       "commands/contact.md")
    agrees(ke, limit.stiffness_nm_per_rad)
    agrees(ratio, limit.stiffness_nm_per_rad / plant.Ks)


@pytest.mark.slow
def test_headline_digital_margins(headline):
    plant, result = headline
    l1, pm, l2, l1_2k, l2_2k, disk = quoted(
        "no transport delay has `min|1+L1| = NUM` (PM NUM°) and `min|1+L2| = NUM`; at 2 kHz "
        "NUM / NUM (the 30° disk is NUM)", "commands/verify.md")
    at = {rate: verify_digital(plant, result.gains, sampled_design(rate, 1.0, None,
                                                                   DesignModel(0.0)),
                               Requirements()).data["margins"] for rate in (1000, 2000)}
    agrees(l1, at[1000]["L1"]["disk"])
    agrees(pm, at[1000]["L1"]["phase_deg"])
    agrees(l2, at[1000]["L2"]["disk"])
    agrees(l1_2k, at[2000]["L1"]["disk"])
    agrees(l2_2k, at[2000]["L2"]["disk"])
    agrees(disk, 2 * math.sin(math.radians(15)))
    theory = " ".join((DOCS / "theory.md").read_text().split())
    assert f"$\\min|1 + L_1| = {l1}$ (PM {pm}°), $\\min|1 + L_2| = {l2}$; at 2 kHz " \
           f"{l1_2k} / {l2_2k}" in theory
    assert "With the 1 ms as transport on top of that, L1 at 1 kHz is unstable" in page(
        "commands/verify.md")
    late = verify_digital(plant, result.gains, sampled_design(1000, 1.0, None, DesignModel(1e-3)),
                          Requirements())
    assert any(c.key == CheckKey.DIGITAL_DENOMINATOR and c.status == "fail"
               for c in late.checks)


@pytest.mark.slow
def test_psi_cross_check_numbers():
    """verify.md's cross-check in time of the headline optimum (NOMINAL, the optimum the
    previous test re-derives), d = 1, no transport delay, at 1 and 2 kHz."""
    import numpy as np

    from synth.outputs.psi_cross_check import cross_check_psi

    shown = quoted(
        "at 1 kHz measured NUM rad against the approximation's NUM (stated error NUM), largest "
        "phase difference NUM rad; at 2 kHz NUM against NUM (NUM), NUM rad. The measured "
        "phases agree with the closed form to NUM rad", "commands/verify.md")
    worst_agreement = 0.0
    for rate, (measured, approximation, error, difference) in zip(
            (1000, 2000), (shown[0:4], shown[4:8]), strict=True):
        sampled = sampled_design(rate, 1.0)
        data = verify_digital(PLANT, NOMINAL, sampled).data
        check = cross_check_psi(PLANT, NOMINAL, sampled, data)
        agrees(measured, check.psi_measured)
        agrees(approximation, check.psi_approximation)
        agrees(error, data["design_equivalent"]["approximation_error_rad"])
        agrees(difference, check.largest_difference[0])
        worst_agreement = max(worst_agreement, float(np.max(np.abs(np.angle(np.exp(1j * (
            check.measured_phase_rad - check.closed_form_phase_rad)))))))
    assert worst_agreement <= float(shown[8])


@pytest.fixture(scope="module")
def digital_optima():
    """``synth optimize --psi 0.3 --sample-rate 2kHz`` (the bundled 0.1 ms as transport),
    without and with ``--joint-margin 0.1``."""
    from synth.synthesis.optimize import optimize

    problem = load_problem()
    sampled = sampled_design(2000, 1.0, None, problem.design)
    results = {margin: optimize(problem.plant, problem.design,
                                Requirements(joint_margin=margin), sampled=sampled)
               for margin in (0.0, 0.1)}
    assert all(r.success for r in results.values())
    return problem, sampled, results


@pytest.mark.slow
def test_digital_synthesis_numbers(digital_optima):
    from synth.outputs.psi_cross_check import cross_check_psi

    problem, sampled, results = digital_optima
    (plain,) = quoted("--out digital.json # k = NUM Ks, verified, polished",
                      "commands/optimize.md")
    (joint,) = quoted("--joint-margin 0.1 # k = NUM Ks, digital |1+L3| >= 0.1",
                      "commands/optimize.md")
    agrees(plain, results[0.0].stiffness_ratio)
    agrees(joint, results[0.1].stiffness_ratio)
    ratio, psi = quoted("`--psi 0.3 --sample-rate 2kHz` optimum is NUM × Ks and needs NUM rad, "
                        "measured in time too", "commands/verify.md")
    agrees(ratio, results[0.0].stiffness_ratio)
    agrees(psi, cross_check_psi(problem.plant, results[0.0].gains, sampled).psi_measured)


@pytest.mark.slow
def test_continuous_optimum_at_the_equivalent_delay_fails_digitally(digital_optima):
    from synth.synthesis.optimize import optimize

    problem, sampled, _ = digital_optima
    equivalent, l1, l2 = quoted("The continuous optimum at the equivalent delay (NUM ms for "
                                "2 kHz, d = 1, 0.1 ms transport) fails digitally (L1 NUM, L2 NUM)",
                                "commands/verify.md")
    design = sampled.continuous_equivalent()
    agrees(equivalent, design.delay_s, 1e3)
    continuous = optimize(problem.plant, design, Requirements())
    assert continuous.success
    digital = verify_digital(problem.plant, continuous.gains, sampled, Requirements())
    assert not digital.verified
    agrees(l1, digital.data["margins"]["L1"]["disk"])
    agrees(l2, digital.data["margins"]["L2"]["disk"])


@pytest.mark.slow
def test_sample_rate_sweep_range():
    """'synth sweep sample-rate --from 500Hz --to 10kHz --steps 5  # 0.98 .. 6.26 x Ks': the
    frontier rises with the rate, so its ends are the two end points (solved here alone)."""
    from synth.cli import main

    low, high = quoted("--to 10kHz --steps 5 # NUM .. NUM x Ks", "commands/optimize.md")
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main(["sweep", "sample-rate", "--from", "500Hz", "--to", "10kHz", "--steps", "2",
                     "--workers", "1", "--json"]) == 0
    rows = json.loads(out.getvalue())["points"]
    assert all(r["verified"] for r in rows)
    agrees(low, rows[0]["stiffness_ratio"])
    agrees(high, rows[1]["stiffness_ratio"])


@pytest.mark.slow
def test_joint_margin_table(headline):
    """The R table of docs/readiness.md."""
    from synth.synthesis.optimize import optimize

    header, ratio_cells, zeta_cells = _joint_margin_rows()
    radii = [0.0] + [float(x) for x in header[2:]]
    _, result0 = headline
    for radius, ratio, zeta in zip(radii, ratio_cells[1:], zeta_cells[1:], strict=True):
        result = result0 if radius == 0 else optimize(
            PLANT, DesignModel(1e-3), Requirements(joint_margin=radius))
        assert result.success
        agrees(ratio, result.stiffness_ratio)
        agrees(zeta, result.verdict.data["stability"]["joint"]["least_damping_ratio"])
    assert math.isclose(radii[-1], 0.2)
