"""The polish (issue 8, item 6): the back-off shrinks only while the verifier verifies.

Every optimiser result is checked by an independent run of the verifier; the polish's
own logic is checked on toy problems whose answer follows from their construction.
"""

import json
import math
from types import SimpleNamespace

import numpy as np
import pytest

from synth.analysis.margins import required_disk_radius
from synth.analysis.verify import verify
from synth.cli import main
from synth.core.model import DesignModel, Gains
from synth.core.problem import Requirements, load_problem
from synth.synthesis import formulation
from synth.synthesis.optimize import TIGHTEN, formulation_for, optimize
from synth.synthesis.polish import MIN_BACKOFF, polish

PLANT = load_problem().plant
HEADLINE = (DesignModel(1e-3), Requirements(0.3, 30.0, "design"))
FILTERED = (DesignModel(1e-3, 2 * math.pi * 200), Requirements(0.3, 30.0, "design"))


@pytest.mark.slow
@pytest.mark.parametrize(("design", "requirements"), [HEADLINE, FILTERED],
                         ids=["1 ms", "1 ms + 200 Hz filter"])
def test_polished_optimum_is_verified_and_no_lower(design, requirements):
    plain = optimize(PLANT, design, requirements, polished=False)
    polished = optimize(PLANT, design, requirements)
    assert plain.success and polished.success
    again = verify(PLANT, polished.gains, design, requirements)
    assert again.verified, [c.name for c in again.failed()]
    assert polished.stiffness_ratio >= plain.stiffness_ratio
    assert plain.stats.polish_steps == 0 and plain.stats.backoff == TIGHTEN
    assert polished.stats.polish_steps >= 1
    assert MIN_BACKOFF <= polished.stats.backoff < TIGHTEN
    # the gain is of the order of the back-off given up, not a different optimum
    gain = polished.stiffness_ratio / plain.stiffness_ratio - 1
    assert 0 < gain
    if polished.stats.joint_disk == plain.stats.joint_disk:
        assert gain < 3 * TIGHTEN


def _headline_pieces(grid):
    """solve(z, b) and verify(z) of the headline problem on ``grid``, as the optimiser
    builds them, with a record of every verdict."""
    design, requirements = HEADLINE
    form = formulation_for(PLANT, design, requirements.certificate, grid.size)
    radius = required_disk_radius(math.radians(requirements.phase_margin_deg))
    judged = []

    def solve(z, backoff):
        parameters = form.parameters(grid, requirements.psi_rad * (1 - backoff),
                                     radius * (1 + backoff))
        x, raw, iterations = form.solve(z, parameters, warm=True)
        return (x if raw == "Solve_Succeeded" else None), iterations

    def verify_candidate(z):
        verdict = verify(PLANT, Gains(*form.scaling.to_gains(z)), design, requirements)
        judged.append((np.array(z), verdict))
        return verdict

    return form, solve, verify_candidate, judged


@pytest.mark.slow
def test_a_step_that_fails_verification_is_not_kept():
    # on the coarse first grid and without exchange rounds, the continuum between grid
    # points is tight: once the back-off is small, the L1 margin or the ψ needed fails
    design, requirements = HEADLINE
    start = optimize(PLANT, design, requirements, polished=False)
    grid = formulation.initial_grid(PLANT, design)
    form, solve, verify_candidate, judged = _headline_pieces(grid)
    x0 = form.scaling.to_z(list(start.gains.as_dict().values()))
    done = polish(solve, verify_candidate, lambda z: float(form.objective_function(z)), x0,
                  start.verdict, TIGHTEN)
    failed = [(z, v) for z, v in judged if not v.verified]
    assert done.stopped == "not verified" and len(failed) == 1
    assert not np.array_equal(done.x, failed[0][0])
    assert done.verdict.verified
    assert verify(PLANT, done.verdict.gains, design, requirements).verified
    # the rejected point was stiffer: it was refused for failing, not for its objective
    assert float(form.objective_function(failed[0][0])) < float(form.objective_function(done.x))
    assert done.steps == done.tried - 1 and MIN_BACKOFF <= done.backoff <= TIGHTEN


def _toy(passes, gain=lambda b: b, refinable=()):
    """A one-variable toy: the solution at back-off b is b itself, objective ``gain(b)``
    (minimised), verified iff ``passes(b, refined)``, ``refined`` counting the refines
    (each granted when the failing solution is in ``refinable``)."""
    state = {"refined": 0}

    def solve(_, backoff):
        return np.array([backoff]), 1

    def verify_candidate(x):
        return SimpleNamespace(verified=passes(x[0], state["refined"]), x=x[0])

    def refine(verdict):
        if verdict.x in refinable:
            state["refined"] += 1
            return True
        return False

    return solve, verify_candidate, lambda x: gain(x[0]), refine


def test_toy_polish_stops_at_the_first_failing_step():
    solve, verify_candidate, objective, refine = _toy(lambda b, _: b >= 3e-4)
    start = SimpleNamespace(verified=True)
    done = polish(solve, verify_candidate, objective, np.array([2e-3]), start, 2e-3, refine,
                  shrink=0.5)
    assert done.backoff == 5e-4 and done.steps == 2 and done.tried == 3  # 1e-3, 5e-4 kept
    assert done.stopped == "not verified" and done.x[0] == 5e-4
    down = polish(solve, verify_candidate, objective, np.array([2e-3]), start, 2e-3,
                  floor=4e-4, shrink=0.5)
    assert down.backoff == 4e-4 and down.stopped == "floor"  # the last step lands on floor


def test_toy_polish_exchange_round_rescues_a_step_and_worse_steps_are_skipped():
    # 2.5e-4 fails until one refine; a finer grid makes 1.25e-4 no better than 2.5e-4
    solve, verify_candidate, objective, refine = _toy(
        lambda b, refined: b >= 5e-4 or refined > 0,
        gain=lambda b: 1.0 if b == 1.25e-4 else -1.0 / b, refinable=(2.5e-4,))
    start = SimpleNamespace(verified=True)
    done = polish(solve, verify_candidate, objective, np.array([2e-3]), start, 2e-3, refine,
                  floor=6.25e-5, shrink=0.5)
    assert done.stopped == "floor" and done.backoff == 6.25e-5
    assert done.steps == 4 and done.tried == 5 and done.solves == 6


def test_toy_polish_refuses_an_unverified_start():
    solve, verify_candidate, objective, _ = _toy(lambda b, _: True)
    with pytest.raises(ValueError, match="verified point"):
        polish(solve, verify_candidate, objective, np.array([1.0]),
               SimpleNamespace(verified=False), 2e-3)


@pytest.mark.slow
def test_cli_reports_the_polish(capsys):
    assert main(["optimize", "--psi", "0.3", "--delay", "1ms"]) == 0
    out = capsys.readouterr().out
    assert "polish: back-off of alpha and psi on the grid 0.2 % ->" in out
    assert main(["optimize", "--psi", "0.3", "--delay", "1ms", "--json"]) == 0
    solver = json.loads(capsys.readouterr().out)["solver"]
    assert solver["polish_steps"] >= 1 and solver["backoff"] < TIGHTEN
    assert solver["joint_disk"] == 0.0


def _screen_toy(verifies):
    """A toy polish: ``solve(z, b)`` returns ``[b]`` (the objective is the back-off: each
    step gains), ``verifies(b)`` is the full verdict's answer; every call is recorded."""
    calls = {"verify": [], "screen": []}

    def solve(z, backoff):
        return np.array([backoff]), 1

    def verify_candidate(z):
        calls["verify"].append(float(z[0]))
        return SimpleNamespace(verified=verifies(float(z[0])), b=float(z[0]))

    def screen(z):
        calls["screen"].append(float(z[0]))
        return SimpleNamespace(verified=True, b=float(z[0]))

    start = SimpleNamespace(verified=True, b=TIGHTEN)
    return solve, verify_candidate, screen, start, calls


def test_a_screened_polish_verifies_only_the_last_step_and_ends_where_the_plain_one_does():
    solve, verify_candidate, screen, start, calls = _screen_toy(lambda b: True)
    plain = polish(solve, verify_candidate, lambda z: float(z[0]), np.array([TIGHTEN]), start,
                   TIGHTEN)
    assert len(calls["verify"]) == plain.tried == 3  # 2e-4, 2e-5, 1e-5: each verified
    calls["verify"].clear()
    screened = polish(solve, verify_candidate, lambda z: float(z[0]), np.array([TIGHTEN]),
                      start, TIGHTEN, screen=screen)
    assert calls["verify"] == [MIN_BACKOFF] and len(calls["screen"]) == 3
    assert screened.x == pytest.approx(plain.x) and screened.backoff == plain.backoff
    assert screened.steps == plain.steps == 3 and screened.verdict.verified
    assert screened.verdict.b == MIN_BACKOFF  # the full verdict, not the screen's


def test_a_screened_polish_falls_back_to_the_last_step_the_full_verdict_verifies():
    # the full verdict fails below 1e-4: the last two kept steps fail it, 2e-4 verifies
    solve, verify_candidate, screen, start, calls = _screen_toy(lambda b: b > 1e-4)
    done = polish(solve, verify_candidate, lambda z: float(z[0]), np.array([TIGHTEN]), start,
                  TIGHTEN, screen=screen)
    assert calls["verify"] == [MIN_BACKOFF, pytest.approx(2e-5), pytest.approx(2e-4)]
    assert done.x == pytest.approx([2e-4]) and done.steps == 1 and done.verdict.verified
    assert done.backoff == pytest.approx(2e-4) and done.stopped == "not verified"
    # none verifies: the start point, no step kept
    solve, verify_candidate, screen, start, calls = _screen_toy(lambda b: False)
    done = polish(solve, verify_candidate, lambda z: float(z[0]), np.array([TIGHTEN]), start,
                  TIGHTEN, screen=screen)
    assert len(calls["verify"]) == 3 and done.steps == 0 and done.verdict is start
    assert done.x == pytest.approx([TIGHTEN]) and done.backoff == TIGHTEN


def test_a_screened_start_is_certified_only_when_no_step_verifies():
    # the start passed only a screen (the scenario round deferred the box certificate)
    screened_start = SimpleNamespace(verified=False, screened=True, b=TIGHTEN)
    # every step verifies: the last one is the only full verdict, the start is never judged
    solve, verify_candidate, screen, _, calls = _screen_toy(lambda b: True)
    done = polish(solve, verify_candidate, lambda z: float(z[0]), np.array([TIGHTEN]),
                  screened_start, TIGHTEN, screen=screen)
    assert calls["verify"] == [MIN_BACKOFF] and done.verdict.verified and done.steps == 3
    # no step verifies but the start does: the start, with its full verdict
    solve, verify_candidate, screen, _, calls = _screen_toy(lambda b: b == TIGHTEN)
    done = polish(solve, verify_candidate, lambda z: float(z[0]), np.array([TIGHTEN]),
                  screened_start, TIGHTEN, screen=screen)
    assert calls["verify"][-1] == TIGHTEN and len(calls["verify"]) == 4
    assert done.steps == 0 and done.verdict.verified and done.verdict is not screened_start
    # nothing verifies: the start's failing full verdict is returned, never the screen's
    solve, verify_candidate, screen, _, calls = _screen_toy(lambda b: False)
    done = polish(solve, verify_candidate, lambda z: float(z[0]), np.array([TIGHTEN]),
                  screened_start, TIGHTEN, screen=screen)
    assert not done.verdict.verified and done.verdict.b == TIGHTEN and done.steps == 0
    # the solver fails at once: no step kept, the start judged by the full verdict
    done = polish(lambda z, b: (None, 1), verify_candidate, lambda z: float(z[0]),
                  np.array([TIGHTEN]), screened_start, TIGHTEN, screen=screen)
    assert done.stopped == "solver" and not done.verdict.verified
    # a screened start without a screen to carry it is refused
    with pytest.raises(ValueError, match="verified point"):
        polish(solve, verify_candidate, lambda z: float(z[0]), np.array([TIGHTEN]),
               screened_start, TIGHTEN)
