"""The first hour has no traps (issue 15, items 3-5): the rule for bare numbers, units
people write, ``--delay 1 ms``, partial ``--gains``, one meaning of ``--velocity``, files
that honour the umask, ``--version``, ``python -m synth``, one ``synth:`` per error line,
did-you-mean hints and examples in every command's help."""

from __future__ import annotations

import json
import math
import os
import stat
import subprocess
import sys

import pytest

from synth.cli import EXAMPLES, TIME_LIMITS_S, build_parser, main
from synth.core.errors import InputError
from synth.core.units import (
    UNIT_TABLE,
    parse_angle,
    parse_frequency,
    parse_rate_hz,
    unit_table,
)


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def one_error_line(err: str) -> str:
    assert err.count("\n") == 1 and err.startswith("synth: error: "), err
    assert err.count("synth:") == 1 and "error: synth" not in err, err
    return err


# ------------------------------------------------------------------ item 3: units


def test_units_people_write():
    assert parse_rate_hz("1MHz") == 1e6 and parse_rate_hz("1mhz") == 1e6
    assert math.isclose(parse_frequency("1MHz"), 2e6 * math.pi)
    assert math.isclose(parse_frequency("2krad/s"), 2000.0)
    assert math.isclose(parse_angle("5mrad"), 5e-3)
    assert math.isclose(parse_angle("90deg"), math.pi / 2)
    assert math.isclose(parse_angle("90°"), math.pi / 2)
    with pytest.raises(InputError, match="millihertz"):
        parse_rate_hz("1mHz")


def test_velocity_torque_and_stiffness_units():
    from synth.analysis.contact import parse_quantity
    from synth.cli_contact import parse_torque, parse_velocity

    assert math.isclose(parse_velocity("30deg/s", "v"), math.pi / 6)
    assert math.isclose(parse_velocity("60rpm", "v"), 2 * math.pi)
    assert math.isclose(parse_torque("500mNm", "t"), 0.5)
    assert math.isclose(parse_quantity("1Nm/deg", "stiffness", "ke"), 180 / math.pi)


@pytest.mark.parametrize("argv, hint", [
    (["--phase-margin", "30"], "e.g. 30deg"),
    (["--filter", "200"], "e.g. 200Hz or 200rad/s"),
    (["--uncertain", "filter=100:300"], "e.g. 100Hz or 100rad/s"),
])
def test_a_bare_number_where_the_field_writes_another_unit_is_refused(capsys, argv, hint):
    code, out, err = run(capsys, "verify", *argv)
    assert code == 2 and out == "" and hint in one_error_line(err)


def test_the_bare_numbers_that_stay_si(capsys):
    """ψ bare is rad (the paper's ψ = 0.3), a sample rate bare is Hz, a delay bare is s:
    the same verdict as with the unit written."""
    import json

    bare = run(capsys, "verify", "--psi", "0.3", "--delay", "0.001", "--json",
               "--sample-rate", "2000")
    written = run(capsys, "verify", "--psi", "0.3rad", "--delay", "1ms", "--json",
                  "--sample-rate", "2kHz")
    assert bare[0] == written[0] and bare[0] in (0, 1)
    first, second = json.loads(bare[1]), json.loads(written[1])
    assert first["requirements"] == second["requirements"]
    assert first["digital"]["sampled_design"] == second["digital"]["sampled_design"]
    assert first["digital"]["sampled_design"]["sample_rate_hz"] == 2000


def test_the_unit_table_is_in_the_help_and_fits(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    out = capsys.readouterr().out
    assert unit_table() in out
    for quantity, *_ in UNIT_TABLE:
        assert quantity in out
    assert max(len(line) for line in out.splitlines()) <= 100


@pytest.mark.parametrize("argv, written", [
    (["--delay", "1", "ms"], "write 1ms"),
    (["--delay=1", "ms"], "write 1ms"),
    (["--filter", "200", "Hz"], "write 200Hz"),
    (["--psi", "17", "deg"], "write 17deg"),
])
def test_a_space_before_the_unit_is_answered(capsys, argv, written):
    code, out, err = run(capsys, "verify", *argv)
    assert code == 2 and out == "" and written in one_error_line(err)


# ---------------------------------------------------------- item 4: no silent surprises


def test_partial_gains_are_refused_and_name_the_files_values(capsys):
    code, _, err = run(capsys, "verify", "--gains", "K1=5,B2=3")
    assert code == 2
    line = one_error_line(err)
    assert "gives K1, B2 only" in line and "B1=" in line and "K2=" in line


def test_velocity_is_the_estimator_in_every_command(capsys):
    for command in ("verify", "optimize", "sweep", "export", "simulate"):
        sub = build_parser()._subparsers._group_actions[0].choices[command]
        helps = {o: a.help for a in sub._actions for o in a.option_strings}
        assert "backward" in helps["--velocity"], command
    code, _, err = run(capsys, "simulate", "--velocity", "0.5rad/s")
    assert code == 2 and "--initial-velocity 0.5rad/s" in one_error_line(err)


def test_every_cli_scenario_is_documented():
    from synth.cli_contact import CLI_SCENARIOS
    from synth.outputs.simulate import SCENARIOS

    sub = build_parser()._subparsers._group_actions[0].choices["simulate"]
    action = next(a for a in sub._actions if "--scenario" in a.option_strings)
    assert tuple(action.choices) == CLI_SCENARIOS
    assert set(CLI_SCENARIOS) <= set(SCENARIOS)
    for name in CLI_SCENARIOS:
        assert f"{name}:" in action.help


def test_written_files_honour_the_umask(tmp_path):
    from synth.outputs.files import write_atomic

    old = os.umask(0o022)
    try:
        path = write_atomic(tmp_path / "a.json", "{}\n")
        assert stat.S_IMODE(path.stat().st_mode) == 0o644
        os.umask(0o077)
        path = write_atomic(tmp_path / "b.json", "{}\n")
        assert stat.S_IMODE(path.stat().st_mode) == 0o600
    finally:
        os.umask(old)


def test_no_internal_wording_in_the_output():
    import pathlib

    import synth

    for path in pathlib.Path(synth.__file__).parent.rglob("*.py"):
        assert "issue's" not in path.read_text(encoding="utf-8"), path


# ------------------------------------------------------------ item 5: small habits


def test_version_from_the_package_metadata(capsys):
    from importlib import metadata

    with pytest.raises(SystemExit) as stop:
        main(["--version"])
    assert stop.value.code == 0
    assert capsys.readouterr().out.strip() == f"synth {metadata.version('synth-sea')}"


def test_python_dash_m_synth():
    done = subprocess.run([sys.executable, "-m", "synth", "--version"], capture_output=True,
                          text=True, timeout=60, check=False)
    assert done.returncode == 0 and done.stdout.startswith("synth ")


@pytest.mark.parametrize("argv, suggestion", [
    (["optimise"], "did you mean 'optimize'?"),
    (["optimize", "--psy", "0.3"], "did you mean '--psi'?"),
    (["verify", "--gians", "K1=1"], "did you mean '--gains'?"),
    (["simulate", "--scenario", "contcat"], "did you mean 'contact'?"),
])
def test_did_you_mean(capsys, argv, suggestion):
    code, out, err = run(capsys, *argv)
    line = one_error_line(err)
    assert code == 2 and out == "" and suggestion in line
    assert line.count("synth:") == 1


def test_every_command_has_examples_and_its_default_time_limit_in_the_help(capsys):
    for command, limit in TIME_LIMITS_S.items():
        with pytest.raises(SystemExit):
            main([command, "--help"])
        out = capsys.readouterr().out
        assert "examples:" in out and EXAMPLES[command][0] in out, command
        assert f"default: {limit:g} s" in " ".join(out.split()), command
        assert max(len(line) for line in out.splitlines()) <= 100, command


def test_the_commands_page_has_the_same_unit_table():
    """The unit table of ``synth --help`` is the one the documentation shows (docs/commands/
    index.md, linked from the README)."""
    import pathlib

    root = pathlib.Path(__file__).parent.parent
    page = (root / "docs" / "commands" / "index.md").read_text(encoding="utf-8")
    for line in unit_table().splitlines()[2:]:
        assert line in page, line
    assert "docs/commands/index.md" in (root / "README.md").read_text(encoding="utf-8")


def test_schedule_says_why_its_maximum_is_not_optimizes(capsys, monkeypatch):
    """The schedule's maximum is the unpolished optimum its targets start from: it says
    so (terminal and JSON) rather than silently disagreeing with synth optimize."""
    import synth.synthesis.schedule as schedule_module

    best = {"stiffness_nm_per_rad": 3046.26, "stiffness_ratio": 2.5816}
    point = {"verified": True, "requirements": {"phase_margin_deg": 40.0},
             "margins": {"L1": {"disk": 0.7}, "L2": {"disk": 0.7}}}
    monkeypatch.setattr(schedule_module, "schedule", lambda *a, **k: (best, [point]))
    assert main(["schedule", "--stiffness", "1500"]) == 0
    out = capsys.readouterr().out
    assert "unpolished optimum" in " ".join(out.split()) and "synth optimize" in out
    assert max(len(line) for line in out.splitlines()) <= 100
    assert main(["schedule", "--stiffness", "1500", "--json"]) == 0
    assert "polishes" in json.loads(capsys.readouterr().out)["maximum_note"]


@pytest.mark.parametrize("argv", [["verify", "--joint-margin=--"],
                                  ["contact", "--out=--"], ["verify", "--uncertain=--"]])
def test_a_double_dash_value_is_one_line(capsys, argv):
    """argparse reads ``--name=--`` as an empty list (found by the campaign: exit 3)."""
    code, out, err = run(capsys, *argv)
    assert code == 2 and out == "" and "'--' is not a value" in one_error_line(err)
