"""Shared fixtures: the paper's Table I plant and gains (docs/theory.md §10).

``--renamed-checks`` runs any test with every check's display text reworded
(:func:`rename_every_check`): code that decides on keys passes unchanged; a test that
asserts a display text fails there, as it should.
"""

import pytest

from synth.analysis.checks import DISPLAY
from synth.core.model import Gains, Plant


def pytest_addoption(parser):
    parser.addoption("--renamed-checks", action="store_true",
                     help="reword every check's display text (the code must read keys only)")


def rename_every_check(monkeypatch) -> dict:
    """Give every check a new display text (unique, sharing no words with the old one)."""
    renamed = {key: f"renamed check #{i} ({key.value.upper()[::-1]})"
               for i, key in enumerate(DISPLAY)}
    for key, text in renamed.items():
        monkeypatch.setitem(DISPLAY, key, text)
    return renamed


@pytest.fixture(autouse=True)
def _renamed_checks(request, monkeypatch):
    if request.config.getoption("--renamed-checks"):
        rename_every_check(monkeypatch)


# the headline optimum (synth optimize --delay 1ms --psi 0.3 on the bundled problem), the one
# copy of its digits: tests import HEADLINE where a decorator needs it, else the fixture
HEADLINE = Gains(57901.93161500674, 236.64813205372292, -36653.03538768733, -172.64301900392195)
HEADLINE_TEXT = ",".join(f"{k}={v!r}" for k, v in HEADLINE.as_dict().items())  # for --gains


@pytest.fixture
def headline() -> Gains:
    return HEADLINE


@pytest.fixture
def plant() -> Plant:
    return Plant(Jm=0.44, Bm=17.9, Ks=1180.0, Jj=0.29)


@pytest.fixture
def table1() -> Gains:
    return Gains(K1=69480.0, B1=1387.0, K2=-41690.0, B2=-1183.0)
