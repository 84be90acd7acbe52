"""Parameter margins (D-decomposition, docs/theory.md §11): check values, and the interval ends
against a bisection on the plain verifier for random plants, gains and delays; the fast
all-checks interval against the plain verifier (just inside passes, just outside the named
check fails) and against the bisection on the whole verifier; its closed-form kernels
against brute force."""

import dataclasses
import json
import math

import numpy as np
import pytest
from conftest import HEADLINE
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from synth.analysis.all_checks_interval import (
    nearest_quadratic_failure,
    nearest_trigonometric_failure,
)
from synth.analysis.checks import STABILITY_KEYS, CheckKey
from synth.analysis.parameter_margins import MARGIN_NAMES, VERIFIER_BISECTION_TOLERANCE
from synth.analysis.verdict_margins import of_verdict
from synth.analysis.verify import verify
from synth.cli import main
from synth.core.model import DesignModel, Gains, Plant
from synth.core.problem import Requirements, load_problem
from synth.synthesis.optimize import pole_placement_gains

PLANT = load_problem().plant
TOLERANCE = VERIFIER_BISECTION_TOLERANCE  # of the bisection on the whole verifier


def stability_holds(plant, gains, design) -> bool | None:
    """The plain verifier's stability checks: True (all pass), False (one fails), None."""
    statuses = [c.status for c in verify(plant, gains, design).checks
                if c.key in STABILITY_KEYS]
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


@pytest.mark.slow
def test_json_and_table(capsys):
    gains = ",".join(f"{k}={v!r}" for k, v in HEADLINE.as_dict().items())
    assert main(["verify", "--gains", gains, "--delay", "1ms", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)["parameter_margins"]
    assert set(data) == {"Jm", "Bm", "Ks", "Jj", "delay"}
    assert_allclose(data["Jj"]["checks"]["design joint"]["low"], 0.26457, rtol=2e-5)
    assert data["delay"]["unit"] == "s"
    searched = data["Jj"]["all_checks_interval"]
    assert searched["method"] == "searched (frequency grid + local refinement), not proven"
    assert searched["limited_by"][0] == "design joint port ψ-relaxed phase"
    assert 200 < searched["at_rad_s"][0] < 240 and searched["low"] < 0.29
    assert data["Jj"]["all_checks_bisection"] is None  # only with --search-margins
    assert main(["verify", "--gains", gains, "--delay", "1ms", "--wide"]) == 0
    out = capsys.readouterr().out  # --wide: the full rows, cells unwrapped
    assert "parameter margins" in out and "nominal joint" in out
    assert "all checks pass from" in out and "design ψ at 218" in out


@pytest.mark.slow
def test_bisected_all_checks_interval_lies_inside_and_passes():
    verdict = verify(PLANT, HEADLINE, DesignModel(1e-3))
    margins = of_verdict(verdict, search=("Jj", "delay"))
    for name in ("Jj", "delay"):
        low, high = margins[name].bisected_all
        stable = margins[name].stable
        assert stable[0] <= low <= margins[name].nominal <= high <= stable[1]
    low, high = margins["delay"].bisected_all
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


@st.composite
def designs(draw):
    """Random plants, gains and delays that are stable: pole placement with a stiffness
    ratio below 1 on random plants (whose joint stays stable; above 1 it never does), or
    the headline optimum's gains scaled by up to ±3 % each at delays 0.5-1.2 ms (ψ and the
    margins active); with or without a derivative filter (100-400 Hz). An unstable draw is
    rejected (``assume``)."""
    from hypothesis import assume

    if draw(st.booleans()):
        plant = Plant(0.44, 17.9, draw(st.floats(600, 2000)), draw(st.floats(0.1, 0.8)))
        gains = pole_placement_gains(plant, draw(st.floats(20, 150)), draw(st.floats(0.2, 1.0)),
                                     draw(st.floats(0.3, 0.9)))
        design = DesignModel(draw(st.floats(1e-4, 1.5e-3)))
    else:
        scale = [draw(st.floats(0.97, 1.03)) for _ in range(4)]
        plant = PLANT
        gains = Gains(*(v * f for v, f in zip(HEADLINE.as_dict().values(), scale, strict=True)))
        design = DesignModel(draw(st.floats(0.5e-3, 1.2e-3)))
    filter_hz = draw(st.one_of(st.none(), st.floats(100, 400)))
    if filter_hz is not None:
        design = DesignModel(design.delay_s, 2 * math.pi * filter_hz)
    assume(stability_holds(plant, gains, design) is True)
    return plant, gains, design


@pytest.mark.slow
@settings(max_examples=6, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(case=designs(), name=st.sampled_from(MARGIN_NAMES))
def test_interval_ends_match_bisection_on_the_verifier(case, name):
    """The exact stability interval's ends (the drawn parameter) against a bisection on the
    plain verifier's stability checks."""
    plant, gains, design = case
    margin = of_verdict(verify(plant, gains, design))[name]
    for side, end in enumerate(margin.stable):
        if margin.limited_by[side] is None:
            continue  # a physical or searched limit, not a crossing

        def holds(q):
            if name == "delay":
                return stability_holds(plant, gains, dataclasses.replace(design, delay_s=q)
                                       ) is True
            return stability_holds(dataclasses.replace(plant, **{name: q}), gains,
                                   design) is True

        # an asymmetric bracket: no bisection point lands on the crossing itself (where
        # the verifier's Nyquist count does not terminate: a root on the axis)
        width = 0.02 * abs(end - margin.nominal) + 1e-12
        inside = end - width if side else end + width
        outside = end + 1.5 * width if side else end - 1.5 * width
        assert holds(inside), (name, side, end)
        assert not holds(outside), (name, side, end)
        found = bisect_transition(inside, outside, holds)
        assert abs(found - end) <= 2.5 * width / 2**9 + 1e-9 * abs(end), (name, end, found)


# ------------------------------------------------------------ the fast all-checks interval


def outside_fails_with(verdict, name: str, q: float) -> set[str]:
    """The required checks the plain verifier fails with ``name`` moved to ``q``."""
    if name == "delay":
        plant, design = verdict.plant, DesignModel(q, verdict.design.filter_cutoff_rad_s)
    else:
        plant, design = dataclasses.replace(verdict.plant, **{name: q}), verdict.design
    at = verify(plant, verdict.gains, design, verdict.requirements)
    return at.failed_keys()


def assert_ends_agree_with_the_verifier(verdict, margins, names=MARGIN_NAMES,
                                        relative: float = 1e-4) -> None:
    """Each end of the fast interval: the verifier passes ``relative * |q0|`` inside it,
    and fails ``relative * |q0|`` beyond it with the check that the search names (a
    limit end: the verifier passes there)."""
    for name in names:
        fast = margins[name].all_checks
        nominal = margins[name].nominal
        step = relative * abs(nominal) if nominal else relative * 1e-3
        for side, end in ((-1, fast.low), (1, fast.high)):
            if end.value == nominal:
                continue  # the interval ends at the value on this side (the delay 0)
            assert outside_fails_with(verdict, name, end.value - side * step) == set(), (
                name, side, end)
            if end.check is None:
                continue  # the physical or searched limit, no failure beyond it is claimed
            assert end.check in outside_fails_with(verdict, name, end.value + side * step), (
                name, side, end)


@pytest.mark.slow
def test_fast_interval_on_the_headline_optimum_matches_the_verifier():
    """Headline optimum (synth optimize --psi 0.3 --delay 1ms): every end agrees with the
    verifier at 1e-4 relative, and with the bisection on the whole verifier within its
    resolution (1e-3 of the value); a margin ends Jm below and the delay above, ψ ends Jj
    below and Jm above."""
    verdict = verify(PLANT, HEADLINE, DesignModel(1e-3))
    margins = of_verdict(verdict, search=MARGIN_NAMES)
    assert_ends_agree_with_the_verifier(verdict, margins)
    for margin in margins.values():
        for fast, slow in zip(margin.all_checks.bounds, margin.bisected_all, strict=True):
            assert abs(fast - slow) <= TOLERANCE * margin.nominal * (1 + 1e-9) + 1e-12
    ends = {name: (m.all_checks.low, m.all_checks.high) for name, m in margins.items()}
    assert ends["Jm"][0].check == CheckKey.MARGIN_L1
    assert ends["delay"][1].check == CheckKey.MARGIN_L1
    assert ends["Jj"][0].check == CheckKey.DESIGN_PSI
    assert ends["Jm"][1].check == CheckKey.DESIGN_PSI
    assert ends["Bm"][1].check == CheckKey.NOMINAL_JOINT  # stability ends Bm above
    assert ends["Bm"][1].value == margins["Bm"].stable[1]
    # 1.1 ms breaks both margins (issue 8): the delay's all-checks end lies below it
    assert 1e-3 < ends["delay"][1].value < 1.01e-3


def test_theorem1_ends_the_interval_where_its_closed_form_says():
    """With the passive certificate, Theorem 1's last condition
    (Bm + B1)(Ks + K2) >= B2 K1 ends Bm below at B2 K1 / Ks - B1 and Ks below at
    B2 K1 / (Bm + B1): bisected on the check itself (relative tolerance 1e-4)."""
    gains = Gains(20000.0, 50.0, 0.0, 3.54)
    verdict = verify(PLANT, gains, DesignModel(1e-4), Requirements(certificate="passive"))
    assert verdict.verified
    margins = of_verdict(verdict)
    bm, ks = margins["Bm"].all_checks.low, margins["Ks"].all_checks.low
    assert bm.check == ks.check == CheckKey.THEOREM1
    assert bm.method == "bisection on the check"
    exact_bm = gains.B2 * gains.K1 / PLANT.Ks - gains.B1
    exact_ks = gains.B2 * gains.K1 / (PLANT.Bm + gains.B1)
    assert exact_bm <= bm.value <= exact_bm + 2e-4 * margins["Bm"].stable[1]
    assert exact_ks <= ks.value <= exact_ks + 2e-4 * margins["Ks"].stable[1]


def test_theorem3_bisected_on_its_own_check_agrees_with_the_verifier():
    """With the Theorem 3 certificate required (ψ 1.2 rad), Theorem 3 ends Ks below: the
    verifier passes just inside and fails Theorem 3 just beyond (1e-4 relative)."""
    gains = pole_placement_gains(PLANT, 80.0, 0.6, 0.7)
    requirements = Requirements(psi_rad=1.2, certificate="theorem3")
    verdict = verify(PLANT, gains, DesignModel(1e-3), requirements)
    assert verdict.verified
    margins = of_verdict(verdict)
    low = margins["Ks"].all_checks.low
    assert low.check == CheckKey.THEOREM3
    assert low.method == "bisection on the check"
    assert_ends_agree_with_the_verifier(verdict, margins, ("Ks",))


def test_a_failing_verdict_gives_an_empty_interval_named_by_the_failing_check():
    verdict = verify(PLANT, HEADLINE, DesignModel(1.2e-3))  # 1.2 ms breaks the margins
    assert not verdict.verified
    fast = of_verdict(verdict)["Jj"].all_checks
    assert fast.bounds == (PLANT.Jj, PLANT.Jj)
    assert set(fast.fails_at_value) == verdict.failed_keys()


@pytest.mark.slow
@settings(max_examples=12, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(case=designs(), slack=st.floats(0.9, 0.99), psi_slack=st.floats(1.005, 1.05),
       joint=st.booleans(), parameter=st.sampled_from(MARGIN_NAMES))
def test_fast_ends_match_the_verifier_for_random_designs(case, slack, psi_slack, joint,
                                                         parameter):
    """Random stable designs (:func:`designs`), with the requirements set just below what
    each achieves (phase margin from ``slack`` times its smaller disk margin, ψ
    ``psi_slack`` times the design-model ψ it needs, with ``joint`` a joint-loop margin
    ``slack`` times its own), so margins and ψ, not only stability, end the intervals.
    The drawn parameter's fast ends against the verifier (1e-4 relative) and against the
    bisection on the whole verifier (its resolution, 1e-3 of the value)."""
    from hypothesis import assume

    plant, gains, design = case
    first = verify(plant, gains, design, Requirements(psi_rad=math.pi / 2, phase_margin_deg=1))
    disk = min(m["disk"] for m in first.data["margins"].values())
    psi = max(first.data["design"]["psi_required"], 0.01)
    assume(psi * psi_slack < math.pi / 2)  # else no ψ can be required
    joint_disk = first.data["joint_loop"]["disk"] if joint else None
    requirements = Requirements(psi_rad=min(psi_slack * psi, math.pi / 2),
                                phase_margin_deg=math.degrees(2 * math.asin(slack * disk / 2)),
                                joint_margin=min(slack * joint_disk, 0.9) if joint_disk else 0.0)
    verdict = verify(plant, gains, design, requirements)
    assert verdict.verified, [c.name for c in verdict.failed()]
    margins = of_verdict(verdict, search=(parameter,))
    assert_ends_agree_with_the_verifier(verdict, margins, (parameter,))
    margin = margins[parameter]
    for end in (margin.all_checks.low, margin.all_checks.high):
        event(f"an end by {end.check}")  # which checks the examples exercise
    for fast, slow in zip(margin.all_checks.bounds, margin.bisected_all, strict=True):
        assert abs(fast - slow) <= TOLERANCE * margin.nominal * (1 + 1e-9) + 1e-12


# ------------------------------------------------------------ the closed-form kernels


def brute_force_nearest(failing, limit: float, points: int = 200_001) -> float:
    u = np.linspace(0.0, limit, points)[1:]
    hits = u[failing(u)]
    return float(hits[0]) if hits.size else math.inf


@pytest.mark.parametrize("seed", range(4))
def test_nearest_quadratic_failure_matches_brute_force(seed):
    """Nearest u > 0 where every quadratic of a pair is positive, against a dense scan;
    some rows affine (A = 0), some never failing."""
    rng = np.random.default_rng(seed)
    rows = 40
    conditions = [tuple(rng.normal(size=rows) for _ in range(3)) for _ in range(2)]
    conditions[0][0][:5] = 0.0
    found = nearest_quadratic_failure(conditions)
    step = 10.0 / 200_000
    for i in range(rows):
        def failing(u, i=i):
            return np.all([A[i] * u * u + B[i] * u + C[i] > 0 for A, B, C in conditions],
                          axis=0)

        expected = brute_force_nearest(failing, 10.0)
        if math.isinf(expected):
            assert found[i] > 10.0 - step, i
        else:
            assert abs(found[i] - expected) <= step * 1.01 or (found[i] == 0 and expected <= step)


@pytest.mark.parametrize("seed", range(4))
def test_nearest_trigonometric_failure_matches_brute_force(seed):
    """Nearest u > 0 where every ``a + rho cos(u - phi)`` of a pair is positive."""
    rng = np.random.default_rng(seed)
    rows = 40
    conditions = [(rng.normal(size=rows), np.abs(rng.normal(size=rows)),
                   rng.uniform(-10, 10, size=rows)) for _ in range(2)]
    found = nearest_trigonometric_failure(conditions)
    step = 4 * math.pi / 200_000
    for i in range(rows):
        def failing(u, i=i):
            return np.all([a[i] + rho[i] * np.cos(u - phi[i]) > 0
                           for a, rho, phi in conditions], axis=0)

        expected = brute_force_nearest(failing, 4 * math.pi)
        if math.isinf(expected):
            assert math.isinf(found[i]), i
        else:
            assert abs(found[i] - expected) <= step * 1.01 or (found[i] == 0 and expected <= step)


def test_a_search_ended_by_a_budget_is_inconclusive_never_an_interval(monkeypatch):
    from synth.analysis import all_checks_interval
    from synth.core import budget

    def over_budget(*args):
        budget.cap(10**9, 1, "the all-checks interval grid")

    monkeypatch.setattr(all_checks_interval, "_grid", over_budget)
    margins = of_verdict(verify(PLANT, HEADLINE, DesignModel(1e-3)))
    for margin in margins.values():
        assert margin.all_checks.unknown and "BudgetExceeded" in margin.all_checks.unknown
        assert margin.to_dict()["all_checks_interval"]["inconclusive"]
    from synth.outputs.report import format_parameter_margins, set_wide

    set_wide(True)  # the full rows, cells unwrapped
    try:
        assert "inconclusive" in format_parameter_margins(margins)
    finally:
        set_wide(False)
