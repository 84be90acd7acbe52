"""One verdict contract: the plain, digital, sampled-data and robust verdicts all answer
``verified``, ``status``, ``checks``, ``failed()`` and ``to_dict()`` the same way, so a
caller (the optimiser, the CLI, a script) reads any of them alike."""

import json

import pytest
from conftest import HEADLINE

from synth.analysis.checks import FAIL, INCONCLUSIVE, PASS, Check, CheckedVerdict, CheckKey
from synth.analysis.digital import sampled_design, sampled_verdict, verify_digital
from synth.analysis.robust import CERTIFIED, COUNTEREXAMPLE, verify_robust
from synth.analysis.verify import verify
from synth.core import budget
from synth.core.model import DesignModel
from synth.core.problem import Requirements, load_problem
from synth.core.uncertainty import box_from_arguments

PLANT = load_problem().plant
MS = DesignModel(1e-3)
SAMPLED = sampled_design(2000.0, 1.0, None, MS)


def _robust(items, margin_steps=0):
    return verify_robust(PLANT, HEADLINE, MS, Requirements(),
                         box_from_arguments(items, PLANT, MS), margin_steps=margin_steps)


def _starved():
    with budget.time_limit(1e-6):  # the deadline passes at once: the long parts give up
        return verify(PLANT, HEADLINE, MS)


PRODUCERS = {
    "plain, verified": lambda: verify(PLANT, HEADLINE, MS),
    "plain, not verified": lambda: verify(PLANT, HEADLINE, DesignModel(1.2e-3)),
    "plain, inconclusive (a budget)": _starved,
    "digital": lambda: verify_digital(PLANT, HEADLINE, SAMPLED),
    "digital, tustin (hidden mode)": lambda: verify_digital(
        PLANT, HEADLINE, sampled_design(4000.0, 1.0, "tustin")),
    "sampled-data": lambda: sampled_verdict(
        verify(PLANT, HEADLINE, SAMPLED.continuous_equivalent()),
        verify_digital(PLANT, HEADLINE, SAMPLED), MS),
    "robust, verified": lambda: _robust(["Ks=±0.5%"]),
    "robust, counterexample": lambda: _robust(["Jj=±10%"]),
}
SLOW = {"robust, verified", "robust, counterexample"}


@pytest.fixture(scope="module", params=[pytest.param(name, marks=pytest.mark.slow)
                                        if name in SLOW else name for name in PRODUCERS])
def verdict(request):
    return request.param, PRODUCERS[request.param]()


def test_every_verdict_keeps_the_contract(verdict):
    _, v = verdict
    assert isinstance(v, CheckedVerdict)
    assert v.checks and all(isinstance(c, Check) and isinstance(c.key, CheckKey)
                            for c in v.checks)
    assert all(c.status in (PASS, FAIL, INCONCLUSIVE) for c in v.checks)
    required = [c for c in v.checks if c.required]
    assert v.failed() == [c for c in required if c.status != PASS]
    assert v.verified is (not v.failed())
    expected = ("verified" if v.verified else
                "not verified" if any(c.status == FAIL for c in required) else "inconclusive")
    assert v.status == expected
    data = v.to_dict()
    json.dumps(data, allow_nan=False)  # JSON-ready: no inf or nan
    assert data["verified"] is v.verified and data["status"] == v.status


def test_the_producers_cover_every_outcome():
    """The cases above reach each status (otherwise the contract is not exercised)."""
    statuses = {PRODUCERS[name]().status for name in PRODUCERS if name not in SLOW}
    assert statuses == {"verified", "not verified", "inconclusive"}


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(SLOW))
def test_the_robust_verdict_through_its_checks_says_what_it_said_before(name):
    """``verified`` and ``status`` from the checks equal the robust verifier's own rule
    (nominal verified, every characteristic certified, every worst case within its limit
    and searched to the end)."""
    v = PRODUCERS[name]()
    stability = {c.status for c in v.stability}
    verified = (v.nominal_verified and stability <= {CERTIFIED}
                and all(w.passes and not w.stopped for w in v.worst.values()))
    broken = (not v.nominal_verified or COUNTEREXAMPLE in stability
              or any(w.fails for w in v.worst.values()))
    assert v.verified is verified
    assert v.status == ("verified" if verified else "not verified" if broken
                        else "inconclusive")
