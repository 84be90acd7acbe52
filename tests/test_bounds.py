"""Bounded and honest at the extremes in every command (issue 22): each command line of
the issue's list answers with exit 0, 1 or 2, one line on error, no internal error and no
warning; the wall too stiff for the step says which step it needs; an unstable run exits
1 with its growth; the contact map's grids are capped before they are allocated.

How long each line takes is measured by ``benchmarks/bench_bounds.py`` (no timing
assertions here)."""

from __future__ import annotations

import json
import math

import pytest

from synth.cli import TIME_LIMITS_S, main

WHY = [  # the command lines of issue 22's Why list
    ["contact", "--delay=1"],
    ["contact", "--filter=200Hz", "--delay=10"],
    ["contact", "--damping-range", "0:1e9"],
    ["contact", "--delay=0.1"],
    ["contact", "--stiffness-range", "1e-9:1e12"],
    ["simulate", "--scenario", "contact", "--wall", "stiffness=1e12,damping=0,position=0.001"],
    ["verify", "--sample-rate", "1MHz"],
]


def run(capsys, argv):
    code = main(argv)
    out, err = capsys.readouterr()
    assert code in (0, 1, 2), (argv, code, err)
    assert "internal error" not in err and "Traceback" not in err, (argv, err)
    assert "Warning" not in err and "warning" not in err.lower(), (argv, err)
    if code == 2:
        assert err.count("\n") == 1 and err.startswith("synth: error: "), err
    return code, out, err


@pytest.mark.slow
@pytest.mark.parametrize("argv", WHY, ids=[" ".join(a) for a in WHY])
def test_the_issues_command_lines_answer(capsys, argv):
    code, out, err = run(capsys, argv)
    if argv[0] == "contact":  # a map, partly inconclusive where the caps are reached
        assert code in (0, 1) and "stiffest lossless spring" in out
        if code == 1:
            assert "inconclusive:" in out and "partly inconclusive" in err


def test_the_wall_too_stiff_for_the_step_names_the_step(capsys):
    code, out, err = run(capsys, WHY[5])
    assert code == 2 and out == ""
    assert "--step 100ns" in err and "--duration 100ms" in err and "softer --wall" in err


def test_the_step_it_names_resolves_the_wall(capsys):
    """The advice works: at the step named (and a duration it allows) the run resolves
    the wall's mode and reports real figures."""
    code, out, _ = run(capsys, ["simulate", "--scenario", "contact", "--wall",
                                "stiffness=1e12,damping=0,position=0.001", "--step",
                                "100ns", "--duration", "2ms", "--json",
                                "--time-limit", "120s"])
    data = json.loads(out)
    assert code in (0, 1)
    for key in ("peak_motor_torque_nm", "peak_spring_torque_nm", "port_energy_j"):
        assert math.isfinite(data[key])
    assert "resolves the fastest mode" in data["method"]


def test_an_unstable_run_exits_1_with_its_growth(capsys):
    """Table I's gains with a 5 ms delay: the joint loop is unstable; the run grows."""
    code, _, err = run(capsys, ["simulate", "--delay", "5ms", "--duration", "1s"])
    assert code == 1
    assert ("grows at" in err and "unstable" in err) or "diverged" in err


def test_a_load_that_never_acts_is_warned_about(capsys):
    code, out, _ = run(capsys, ["simulate", "--scenario", "step", "--on", "3s"])
    assert code == 0 and "WARNING: the load is placed at 3 s, after the run ends" in out


def test_contact_grids_are_capped_before_allocation(monkeypatch):
    """The region grouping's work is estimated first: above the cap it is inconclusive
    (budget), never allocated; the boundary grid's cap names the delay that would fit."""
    from synth.analysis import contact
    from synth.core.errors import InputError
    from synth.core.model import DesignModel
    from synth.core.problem import load_problem

    problem = load_problem(None)
    allocated = []
    real = contact._rough_counts

    def spy(*args):
        allocated.append(args)
        return real(*args)

    monkeypatch.setattr(contact, "_rough_counts", spy)
    result = contact.contact_map(problem.plant, problem.gains, DesignModel(1.0, None), [0.0],
                                 stiffness_queries=[])
    assert "grouping the map into regions would take" in result.inconclusive[0.0]
    assert not result.complete
    with pytest.raises(InputError, match="a delay up to"):
        contact.boundary_frequencies(problem.plant, problem.gains, DesignModel(1000.0, None),
                                     0.0, 1e5)


def test_every_command_has_a_default_deadline():
    from synth.cli import build_parser

    commands = build_parser()._subparsers._group_actions[0].choices
    assert set(commands) == set(TIME_LIMITS_S)


def test_a_numpy_warning_inside_synth_is_an_error_not_a_line_on_stderr(capsys, monkeypatch):
    import numpy as np

    import synth.cli as cli

    def noisy(args):
        np.log(np.zeros(1))  # would print "RuntimeWarning: divide by zero" to stderr
        return 0

    monkeypatch.setattr(cli, "cmd_verify", noisy)  # main builds its parser anew
    code = main(["verify"])
    err = capsys.readouterr().err
    assert code == 3 and "RuntimeWarning: divide by zero" in err and err.count("\n") == 1
