"""The schedule table's interpolation formula and JSON round trip (docs/theory.md §15)."""

from __future__ import annotations

import json
import random

import pytest

from synth.core.errors import InputError
from synth.core.model import Gains
from synth.core.schedule_table import ScheduleTable

G0 = Gains(10.0, 1.0, -5.0, 0.5)
G1 = Gains(20.0, 3.0, -9.0, 0.25)
G2 = Gains(40.0, 2.0, -1.0, 1.0)
TABLE = ScheduleTable("Jj", "kg m^2", (0.15, 0.5, 1.2), (G0, G1, G2))


def test_nodes_clamp_and_midpoint():
    assert TABLE.gains_at(0.15) == G0 and TABLE.gains_at(0.5) == G1
    assert TABLE.gains_at(1.2) == G2
    assert TABLE.gains_at(0.01) == G0 and TABLE.gains_at(5.0) == G2
    mid = TABLE.gains_at(0.85)
    assert mid.K1 == pytest.approx(30.0, rel=1e-15) and mid.K2 == pytest.approx(-5.0)


def test_formula_against_independent_fraction_evaluation():
    """Each gain is (1-t) G_i + t G_{i+1}: checked against exact rational arithmetic."""
    from fractions import Fraction
    rng = random.Random(7)
    xs = TABLE.breakpoints
    for _ in range(500):
        x = rng.uniform(0.15, 1.2)
        i = 0 if x < xs[1] else 1
        t = (Fraction(x) - Fraction(xs[i])) / (Fraction(xs[i + 1]) - Fraction(xs[i]))
        got = TABLE.gains_at(x)
        for k in ("K1", "B1", "K2", "B2"):
            exact = (1 - t) * Fraction(getattr(TABLE.gains[i], k)) \
                + t * Fraction(getattr(TABLE.gains[i + 1], k))
            assert abs(getattr(got, k) - float(exact)) <= 1e-12 * max(1.0, abs(float(exact)))


def test_round_trip_json():
    data = json.loads(json.dumps(TABLE.to_dict()))
    assert set(data) == {"parameter", "unit", "interpolation", "breakpoints", "gains"}
    assert ScheduleTable.from_dict(data) == TABLE


@pytest.mark.parametrize("mutate, words", [
    (lambda d: d.update(breakpoints=[0.15, 0.15, 1.2]), "strictly increasing"),
    (lambda d: d.update(breakpoints=[0.15]), "2 to"),
    (lambda d: d.update(interpolation="cubic"), "interpolation"),
    (lambda d: d.update(unit="kg"), "unit"),
    (lambda d: d.update(parameter="Jx"), "parameter"),
    (lambda d: d.update(extra=1), "unknown key"),
    (lambda d: d.pop("gains"), "missing key"),
    (lambda d: d["gains"][0].pop("K1"), "K1, B1, K2, B2"),
    (lambda d: d["gains"][0].update(K1="x"), "numbers"),
    (lambda d: d.update(breakpoints=[0.1, float("nan"), 1.0]), "finite"),
])
def test_malformed_tables_are_one_line(mutate, words):
    data = TABLE.to_dict()
    mutate(data)
    with pytest.raises(InputError, match=words):
        ScheduleTable.from_dict(data)
