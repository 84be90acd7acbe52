"""Uncertainty boxes: parsing (CLI and problem files), validation, geometry."""

import math

import pytest
from numpy.testing import assert_allclose

from synth.cli import main
from synth.core.errors import InputError
from synth.core.model import DesignModel
from synth.core.problem import load_problem
from synth.core.uncertainty import UncertaintyBox, box_from_arguments, box_from_table

PROBLEM = load_problem()
DESIGN = DesignModel(1e-3)


def box(*items, design=DESIGN):
    return box_from_arguments(list(items), PROBLEM.plant, design)


def test_ranges_with_units_and_percent():
    b = box("Jj=0.15:0.6", "Ks=±10%", "delay=0.5ms:1.2ms", "Jm=+-5%")
    assert b.names == ("Jm", "Ks", "Jj", "delay")
    assert_allclose(b.ranges["Ks"], (1062.0, 1298.0))
    assert_allclose(b.ranges["Jm"], (0.418, 0.462))
    assert_allclose(b.ranges["delay"], (5e-4, 1.2e-3))
    assert len(b.vertices()) == 16
    assert b.to_dict()["Jj_kg_m2"] == [0.15, 0.6]
    filtered = box("filter=150Hz:250Hz", design=DesignModel(1e-3, 2 * math.pi * 200))
    assert_allclose(filtered.ranges["filter"], (2 * math.pi * 150, 2 * math.pi * 250))


def test_geometry_scaling_and_sampling():
    b = box("Jj=0.15:0.6", "Ks=±10%")
    doubled = b.scaled(2.0)
    assert_allclose(doubled.ranges["Ks"], (944.0, 1416.0))
    assert doubled.ranges["Jj"][0] > 0  # kept positive
    points = b.sample(64)
    assert len(points) == 64
    for p in points:
        assert 0.15 <= p["Jj"] <= 0.6 and 1062 <= p["Ks"] <= 1298
    low, high = b.split("Jj")
    assert low.ranges["Jj"][1] == high.ranges["Jj"][0] == pytest.approx(0.375)
    assert b.widest() == "Jj"


@pytest.mark.parametrize("item, words", [
    ("Jjj=0.2:0.3", "did you mean 'Jj'"),
    ("Jj=0.3:0.6", "excludes the nominal value 0.29"),
    ("Jj=0:0.6", "must be positive"),
    ("Jj=-0.1:0.6", "must be positive"),
    ("Jj=0.5:0.2", "LO 0.5 > HI 0.2"),
    ("delay=2ms:3ms", "excludes the nominal"),
    ("filter=±10%", "needs a nominal filter"),
    ("Ks=10", "expected LO:HI"),
    ("Ks=±120%", "below 100 %"),
    ("delay=1xs:2ms", "unknown unit"),
])
def test_bad_ranges_are_one_line_errors(item, words, capsys):
    with pytest.raises(InputError, match=words.replace("(", r"\(")):
        box(item)
    assert main(["verify", "--delay", "1ms", "--uncertain", item]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and words in err


def test_range_given_twice_is_refused():
    with pytest.raises(InputError, match="given twice"):
        box("Jj=±5%", "Jj=±6%")


def test_problem_file_table():
    table = {"Jj_kg_m2": [0.15, 0.6], "Ks_nm_per_rad": "±10%", "delay_s": [5e-4, 1.2e-3]}
    b = box_from_table(table, "p.toml", PROBLEM.plant, DESIGN)
    assert b.names == ("Ks", "Jj", "delay")
    with pytest.raises(InputError, match="did you mean 'Jj_kg_m2'"):
        box_from_table({"Jj_kg_m": [0.1, 0.5]}, "p.toml", PROBLEM.plant, DESIGN)
    with pytest.raises(InputError, match=r"expected \[LO, HI\]"):
        box_from_table({"Jj_kg_m2": [0.1, 0.2, 0.3]}, "p.toml", PROBLEM.plant, DESIGN)


def test_problem_file_round_trip(tmp_path):
    text = PROBLEM.text.replace("delay_s = 1.0e-4", "delay_s = 1.0e-3") + (
        "\n[uncertainty]\nJj_kg_m2 = [0.15, 0.6]\nKs_nm_per_rad = \"±10%\"\n")
    path = tmp_path / "p.toml"
    path.write_text(text)
    problem = load_problem(path)
    assert isinstance(problem.uncertainty, UncertaintyBox)
    assert problem.uncertainty.names == ("Ks", "Jj")


def test_file_percentages_follow_the_command_line_values(tmp_path, capsys):
    """[uncertainty] percentages are taken around the values in force (after --delay), and a
    bare number under filter_cutoff_hz is Hz."""
    text = PROBLEM.text.replace("delay_s = 1.0e-4", "delay_s = 1.0e-4\nfilter_cutoff_hz = 200.0")
    path = tmp_path / "p.toml"
    path.write_text(text + '\n[uncertainty]\ndelay_s = "±10%"\nfilter_cutoff_hz = "150:250"\n')
    from synth.cli import build_parser, resolve, resolve_box

    args = build_parser().parse_args(["verify", str(path), "--delay", "1ms"])
    problem, design, _ = resolve(args)
    b = resolve_box(args, problem, design)
    assert_allclose(b.ranges["delay"], (0.9e-3, 1.1e-3))
    assert_allclose(b.ranges["filter"], (2 * math.pi * 150, 2 * math.pi * 250))
