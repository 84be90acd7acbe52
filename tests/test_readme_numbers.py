"""The README's numbers stay true: each number it quotes from a command is found in the
README by its sentence and recomputed here (to the digits it shows).

Fast: the Table I design and the three readiness designs (gains stored in
tests/test_readiness.py). Slow: everything that needs the headline optimum, which is
optimised afresh (so a change of the optimiser, such as the polish, cannot leave them
stale). Timings in the README come from `benchmarks/` and are not asserted (no timing
assertions in tests).
"""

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

README = " ".join((Path(__file__).parent.parent / "README.md").read_text().split())


def quoted(pattern: str) -> tuple[str, ...]:
    """The numbers a README passage quotes (``NUM`` marks each), failing if it is gone."""
    number = r"([−+-]?\d+(?:\.\d+)?)"
    match = re.search(re.escape(pattern).replace("NUM", number).replace(r"\ ", r"\s+"), README)
    assert match, f"README no longer says: {pattern}"
    return match.groups()


def agrees(shown: str, actual: float, scale: float = 1.0) -> None:
    """``actual * scale`` rounds to ``shown`` (to the last digit shown)."""
    value = float(shown.replace("−", "-"))
    decimals = len(shown.split(".")[1]) if "." in shown else 0
    tolerance = 0.5 * 10.0 ** -decimals * (1 + 1e-9) + 1e-12
    assert abs(actual * scale - value) <= tolerance, (shown, actual * scale)


def test_efficiency_bound():
    (eta,) = quoted("`eta(0.3) = NUM`")
    agrees(eta, efficiency(0.3))


def test_table_one_contact_limit():
    ke, ratio, crossing = quoted("`ke* = NUM Nm/rad` (NUM × Ks), crossing at NUM rad/s")
    problem = load_problem()
    limit = lossless_limit(problem.plant, problem.gains, problem.design, 0.0,
                           100 * problem.plant.Ks)
    agrees(ke, limit.stiffness_nm_per_rad)
    agrees(ratio, limit.stiffness_nm_per_rad / problem.plant.Ks)
    agrees(crossing, limit.crossing_rad_s)


def _readiness_row(command: str):
    start = README.index(f"| {command}")
    cells = [c.strip() for c in README[start:].split("|")[1:7]]
    return cells


@pytest.mark.parametrize("command, gains, requirements", [
    ("`synth optimize --psi 0.3 --delay 1ms`", NOMINAL, Requirements()),
    ("`… --joint-margin 0.1 --uncertain Jj=±10% --uncertain Ks=±5%`", SMALL_BOX, JOINT),
    ("`… --uncertain Jm=±5% --uncertain Bm=±20% --uncertain delay=0.9ms:1.1ms` added",
     WIDE_BOX, JOINT)])
def test_readiness_table(command, gains, requirements):
    _, ratio, smallest, zeta, contact, grade = _readiness_row(command)
    verdict = verify(PLANT, gains, DESIGN, requirements)
    r = readiness_of(verdict)
    assert r.grade == grade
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


@pytest.fixture(scope="module")
def headline():
    """``synth optimize --psi 0.3 --delay 1ms``, optimised now."""
    from synth.synthesis.optimize import optimize

    problem = load_problem()
    result = optimize(problem.plant, DesignModel(1e-3), Requirements())
    assert result.success
    return problem.plant, result


@pytest.mark.slow
def test_headline_parameter_margins(headline):
    plant, result = headline
    margins = of_verdict(result.verdict)
    jj, ks, jm, design_jj, design_rel = quoted(
        "nominal joint polynomial fails at Jj NUM %, Ks NUM %, Jm NUM %, and its design-model "
        "joint at Jj NUM (NUM %)")
    agrees(jj, margins["Jj"].checks["nominal joint"].low / plant.Jj - 1, 100)
    agrees(ks, margins["Ks"].checks["nominal joint"].high / plant.Ks - 1, 100)
    agrees(jm, margins["Jm"].checks["nominal joint"].high / plant.Jm - 1, 100)
    agrees(design_jj, margins["Jj"].checks["design joint"].low)
    agrees(design_rel, margins["Jj"].checks["design joint"].low / plant.Jj - 1, 100)
    jj, jm_low, jm_high, delay = quoted(
        "every required check holds only for Jj NUM % (design ψ), Jm NUM % (L1 margin) to "
        "NUM % (design ψ), and delays up to NUM % (L1 margin)")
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
    (zeta,) = quoted("optimum at 1 ms has a joint mode with ζ ≈ NUM,")
    agrees(zeta, result.verdict.data["stability"]["joint"]["least_damping_ratio"])
    ke, ratio = quoted("only up to NUM Nm/rad (NUM × Ks) with no environment inertia")
    limit = lossless_limit(plant, result.gains, DesignModel(1e-3), 0.0, 100 * plant.Ks)
    agrees(ke, limit.stiffness_nm_per_rad)
    agrees(ratio, limit.stiffness_nm_per_rad / plant.Ks)


@pytest.mark.slow
def test_headline_digital_margins(headline):
    plant, result = headline
    l1, pm, l2, l1_2k, l2_2k = quoted(
        "no transport delay has `min|1+L1| = NUM` (PM NUM°) and `min|1+L2| = NUM`; at 2 kHz "
        "NUM / NUM")
    at = {rate: verify_digital(plant, result.gains, sampled_design(rate, 1.0, None,
                                                                   DesignModel(0.0)),
                               Requirements()).data["margins"] for rate in (1000, 2000)}
    agrees(l1, at[1000]["L1"]["disk"])
    agrees(pm, at[1000]["L1"]["phase_deg"])
    agrees(l2, at[1000]["L2"]["disk"])
    agrees(l1_2k, at[2000]["L1"]["disk"])
    agrees(l2_2k, at[2000]["L2"]["disk"])
    assert "With the 1 ms as transport on top of that, L1 at 1 kHz is unstable" in README
    late = verify_digital(plant, result.gains, sampled_design(1000, 1.0, None, DesignModel(1e-3)),
                          Requirements())
    assert any(c.key == CheckKey.DIGITAL_DENOMINATOR and c.status == "fail"
               for c in late.checks)


@pytest.mark.slow
def test_joint_margin_table(headline):
    """The R table of 'Read this before loading gains on hardware'."""
    from synth.synthesis.optimize import optimize

    lines = (Path(__file__).parent.parent / "README.md").read_text().splitlines()
    at = next(i for i, line in enumerate(lines) if line.startswith("| R | 0 (not required)"))

    def cells(line):
        return [c.strip() for c in line.strip().strip("|").split("|")]

    header, ratio_cells, zeta_cells = cells(lines[at]), cells(lines[at + 2]), cells(lines[at + 3])
    assert ratio_cells[0] == "k / Ks" and zeta_cells[0] == "joint ζ"
    radii = [0.0] + [float(x) for x in header[2:]]
    _, result0 = headline
    for radius, ratio, zeta in zip(radii, ratio_cells[1:], zeta_cells[1:], strict=True):
        result = result0 if radius == 0 else optimize(
            PLANT, DesignModel(1e-3), Requirements(joint_margin=radius))
        assert result.success
        agrees(ratio, result.stiffness_ratio)
        agrees(zeta, result.verdict.data["stability"]["joint"]["least_damping_ratio"])
    assert math.isclose(radii[-1], 0.2)
