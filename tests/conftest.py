"""Shared fixtures: the paper's Table I plant and gains (docs/theory.md §10)."""

import pytest

from synth.core.model import Gains, Plant


@pytest.fixture
def plant() -> Plant:
    return Plant(Jm=0.44, Bm=17.9, Ks=1180.0, Jj=0.29)


@pytest.fixture
def table1() -> Gains:
    return Gains(K1=69480.0, B1=1387.0, K2=-41690.0, B2=-1183.0)
