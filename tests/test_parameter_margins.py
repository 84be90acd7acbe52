"""Parameter margins (D-decomposition, THEORY.md §11): check values, and the interval ends
against a bisection on the plain verifier for random plants, gains and delays."""

import dataclasses
import json

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from synth.analysis.parameter_margins import of_verdict
from synth.analysis.verify import verify
from synth.cli import main
from synth.core.model import DesignModel, Gains, Plant
from synth.core.problem import load_problem
from synth.synthesis.optimize import pole_placement_gains

PLANT = load_problem().plant
HEADLINE = Gains(57901.93161500674, 236.64813205372292, -36653.03538768733, -172.64301900392195)
STABILITY = [f"{kind} {name} {word}" for kind, word in (("nominal", "Hurwitz"),
                                                         ("design", "stable"))
             for name in ("denominator", "numerator", "joint")]


def stability_holds(plant, gains, design) -> bool | None:
    """The plain verifier's stability checks: True (all pass), False (one fails), None."""
    statuses = [c.status for c in verify(plant, gains, design).checks if c.name in STABILITY]
    if "fail" in statuses:
        return False
    return True if all(s == "pass" for s in statuses) else None


def test_check_values_of_the_1ms_optimum():
    margins = of_verdict(verify(PLANT, HEADLINE, DesignModel(1e-3)))
    joint = {p: margins[p].checks["design joint"] for p in ("Jj", "Ks", "Jm")}
    assert_allclose([joint["Jj"].low, joint["Jj"].low_rad_s], [0.26457, 120.18], rtol=5e-5)
    assert_allclose([joint["Ks"].high, joint["Ks"].high_rad_s], [1338.3, 122.24], rtol=5e-5)
    assert_allclose([joint["Jm"].high, joint["Jm"].high_rad_s], [0.48392, 114.79], rtol=5e-5)
    # the nominal joint polynomial fails within 1 % (issue: robust gains, "Why")
    for name, side in (("Jj", 0), ("Ks", 1), ("Jm", 1)):
        end = margins[name].stable[side]
        assert abs(end / margins[name].nominal - 1) < 0.01
        assert margins[name].limited_by[side] == "nominal joint"


def test_json_and_table(capsys):
    gains = ",".join(f"{k}={v!r}" for k, v in HEADLINE.as_dict().items())
    assert main(["verify", "--gains", gains, "--delay", "1ms", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)["parameter_margins"]
    assert set(data) == {"Jm", "Bm", "Ks", "Jj", "delay"}
    assert_allclose(data["Jj"]["checks"]["design joint"]["low"], 0.26457, rtol=2e-5)
    assert data["delay"]["unit"] == "s"
    assert main(["verify", "--gains", gains, "--delay", "1ms"]) == 0
    out = capsys.readouterr().out
    assert "parameter margins" in out and "nominal joint" in out


def test_searched_all_checks_interval_lies_inside_and_passes():
    verdict = verify(PLANT, HEADLINE, DesignModel(1e-3))
    margins = of_verdict(verdict, search=("Jj", "delay"))
    for name in ("Jj", "delay"):
        low, high = margins[name].searched_all
        stable = margins[name].stable
        assert stable[0] <= low <= margins[name].nominal <= high <= stable[1]
    low, high = margins["delay"].searched_all
    assert verify(PLANT, HEADLINE, DesignModel(high)).verified
    assert not verify(PLANT, HEADLINE, DesignModel(high * 1.01)).verified  # 1.1 ms breaks it


def bisect_transition(inside: float, outside: float, holds, steps: int = 9) -> float:
    for _ in range(steps):
        middle = 0.5 * (inside + outside)
        if holds(middle):
            inside = middle
        else:
            outside = middle
    return 0.5 * (inside + outside)


@settings(max_examples=6, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(bandwidth=st.floats(40, 250), ratio=st.floats(1.0, 3.0), damping=st.floats(0.3, 0.9),
       delay=st.floats(1e-4, 1.5e-3), Jj=st.floats(0.1, 0.8), Ks=st.floats(600, 2000))
def test_interval_ends_match_bisection_on_the_verifier(bandwidth, ratio, damping, delay, Jj,
                                                       Ks):
    plant = Plant(0.44, 17.9, Ks, Jj)
    gains = pole_placement_gains(plant, bandwidth, ratio, damping)
    design = DesignModel(delay)
    if stability_holds(plant, gains, design) is not True:
        return  # the margins of an unstable design are empty; nothing to compare
    margins = of_verdict(verify(plant, gains, design))
    for name, margin in margins.items():
        for side, end in enumerate(margin.stable):
            if margin.limited_by[side] is None:
                continue  # a physical or searched limit, not a crossing

            def holds(q, name=name):
                if name == "delay":
                    return stability_holds(plant, gains, DesignModel(q)) is True
                return stability_holds(dataclasses.replace(plant, **{name: q}), gains,
                                       design) is True

            width = 0.02 * abs(end - margin.nominal) + 1e-12
            inside = end - width if side else end + width
            outside = end + width if side else end - width
            assert holds(inside), (name, side, end)
            assert not holds(outside), (name, side, end)
            found = bisect_transition(inside, outside, holds)
            assert abs(found - end) <= 2 * width / 2**9 + 1e-9 * abs(end), (name, end, found)
