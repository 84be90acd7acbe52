"""Stable check keys: code decides on a check's :class:`CheckKey`, never on its display text.

Every display text is reworded (``conftest.rename_every_check``) and the consumers of
checks (the optimiser's violation frequencies and its exchange loop, the sampled-data
verdict's superseded checks, the all-checks interval, the parameter margins, the robust
verdict's confirmation) must give the same answers. Any other test file runs the same
way with ``pytest --renamed-checks``.
"""

import ast
from pathlib import Path

import pytest
from conftest import HEADLINE, rename_every_check

from synth.analysis import checks as checks_module
from synth.analysis.checks import DISPLAY, ROBUST_KEYS, SUPERSEDED, Check, CheckKey
from synth.analysis.contact import coupled_stability_check
from synth.analysis.digital import sampled_design, sampled_verdict, verify_digital
from synth.analysis.robust import verify_robust
from synth.analysis.verdict_margins import of_verdict
from synth.analysis.verify import verify
from synth.core.environment import Environment
from synth.core.model import DesignModel, Gains
from synth.core.problem import Requirements
from synth.core.uncertainty import box_from_arguments
from synth.synthesis.optimize import violation_frequencies

PACKAGE = Path(__file__).parent.parent / "synth"
MS = DesignModel(1e-3)


def test_every_key_has_one_distinct_display_text():
    assert set(DISPLAY) == set(CheckKey)
    assert len(set(DISPLAY.values())) == len(DISPLAY)


def test_a_check_without_a_key_is_refused():
    with pytest.raises(TypeError, match="CheckKey"):
        Check("margin L1: min |1 + L1|", "pass", True, "grid", "1", "1")


def _string_constants(tree):
    docstrings = {id(node.body[0].value) for node in ast.walk(tree)
                  if isinstance(node, ast.Module | ast.FunctionDef | ast.ClassDef)
                  and node.body and isinstance(node.body[0], ast.Expr)
                  and isinstance(node.body[0].value, ast.Constant)}
    for node in ast.walk(tree):
        if (isinstance(node, ast.Constant) and isinstance(node.value, str)
                and id(node) not in docstrings):
            yield node.value


def test_no_module_but_the_checks_module_spells_a_display_text():
    """A display text written out elsewhere is a string some code compares with."""
    texts = set(DISPLAY.values())
    found = []
    for path in sorted(PACKAGE.rglob("*.py")):
        if path.name == "checks.py":
            continue
        for value in _string_constants(ast.parse(path.read_text(encoding="utf-8"))):
            found += [(path.name, t) for t in texts if t in value]
    assert found == []


def test_the_check_in_the_planted_module_is_seen(tmp_path):
    """The scan above finds a display text in code (not in a docstring)."""
    probe = ('def f(c):\n    """margin L1: min |1 + L1|"""\n'
             '    return c.name == "design joint stable"\n')
    values = list(_string_constants(ast.parse(probe)))
    assert values == ["design joint stable"]


# ------------------------------------------------------- consumers, display texts reworded


@pytest.fixture
def renamed(monkeypatch):
    return rename_every_check(monkeypatch)


def test_every_producer_reads_the_display_text_of_its_key(renamed, plant, table1):
    requirements = Requirements(joint_margin=0.1)
    sampled = sampled_design(1000.0, 1.0, None, MS)
    continuous = verify(plant, table1, MS, requirements, environment=Environment(100.0))
    digital = verify_digital(plant, table1, sampled, requirements)
    produced = [*continuous.checks, *digital.checks,
                coupled_stability_check(plant, table1, MS, Environment(100.0))]
    assert {c.key for c in produced} == set(CheckKey) - ROBUST_KEYS  # robust: below
    assert all(c.name == renamed[c.key] for c in produced)
    combined = sampled_verdict(continuous, digital, MS)
    for check in combined.checks[:len(continuous.checks)]:
        superseded = check.key in SUPERSEDED
        assert check.name == renamed[check.key] + (" [continuous, T_eq]" if superseded else "")
        assert check.required is (False if superseded else next(
            c.required for c in continuous.checks if c.key == check.key))


def _failing_verdicts(plant):
    """Verdicts that fail the frequency-wise checks: continuous, then sampled-data."""
    stiff = Gains(200000.0, 900.0, -100000.0, -700.0)
    requirements = Requirements(psi_rad=0.05, joint_margin=0.5)
    continuous = verify(plant, stiff, MS, requirements)
    sampled = sampled_design(1000.0, 1.0, None, MS)
    digital = verify_digital(plant, stiff, sampled, requirements)
    return continuous, sampled_verdict(verify(plant, stiff, sampled.continuous_equivalent(),
                                              requirements), digital, MS)


def test_violation_frequencies_are_the_same_with_other_display_texts(monkeypatch, plant):
    before = [violation_frequencies(v) for v in _failing_verdicts(plant)]
    rename_every_check(monkeypatch)
    verdicts = _failing_verdicts(plant)
    assert all(v.failed() for v in verdicts)
    assert [violation_frequencies(v) for v in verdicts] == before
    assert all(before), before  # each failing verdict gives frequencies to add


@pytest.mark.slow
def test_parameter_margins_are_the_same_with_other_display_texts(monkeypatch, plant):
    def summary():
        margins = of_verdict(verify(plant, HEADLINE, MS))
        return {name: (m.stable, m.limited_by, m.all_checks.bounds,
                       m.all_checks.low.check, m.all_checks.high.check)
                for name, m in margins.items()}

    before = summary()
    rename_every_check(monkeypatch)
    assert summary() == before
    assert any(isinstance(v[3], CheckKey) or isinstance(v[4], CheckKey)
               for v in before.values())  # some end is set by a check, not by stability


@pytest.mark.slow
def test_a_robust_counterexample_is_confirmed_with_other_display_texts(renamed, plant):
    box = box_from_arguments(["Jj=±10%"], plant, MS)
    robust = verify_robust(plant, HEADLINE, MS, Requirements(), box, margin_steps=0)
    assert robust.confirmed["confirms"] is True
    assert all(name in renamed.values() for name in robust.confirmed["failed_checks"])
    assert robust.checks and all(c.name == renamed[c.key] for c in robust.checks)
    assert {c.key for c in robust.checks} <= ROBUST_KEYS


@pytest.mark.slow
def test_the_optimiser_gives_the_same_optimum_with_other_display_texts(monkeypatch, plant):
    from synth.synthesis.optimize import optimize

    requirements = Requirements(joint_margin=0.1)
    before = optimize(plant, MS, requirements)
    rename_every_check(monkeypatch)
    after = optimize(plant, MS, requirements)
    assert before.success and after.success
    assert after.gains == before.gains
    assert after.stats.solves == before.stats.solves


def test_the_module_names_its_tables_by_key():
    for table in (checks_module.WORST_FREQUENCY, checks_module.SHORT):
        assert all(isinstance(key, CheckKey) for key in table)
