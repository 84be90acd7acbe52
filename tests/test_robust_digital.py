"""Robust digital verification (issue 17; docs/theory.md §12): the certified Schur
stability of the digital loops over a box, checked against the exact Schur–Cohn count at
random members, the plain digital verdict at counterexamples, the continuous robust
certificate as fs -> infinity, and the CLI (both verdicts side by side, bad input)."""

import json

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from synth.analysis.digital import sampled_design, verify_digital
from synth.analysis.robust import CERTIFIED, COUNTEREXAMPLE, INCONCLUSIVE, certify_stability
from synth.analysis.robust_digital import (
    NOT_EXAMINED,
    cell_map,
    certify_digital_box,
    certify_loop,
    delay_pieces,
    schur_at,
    verify_robust_digital,
)
from synth.cli import main
from synth.core.errors import InputError
from synth.core.model import DesignModel, Gains, Plant
from synth.core.problem import Requirements, bundled_problem_path
from synth.core.uncertainty import box_from_arguments

PLANT = Plant(0.44, 17.9, 1180.0, 0.29)
DESIGN = DesignModel(1e-4)  # the bundled problem's transport delay
# synth optimize --psi 0.3 --sample-rate 2kHz (2.449 x Ks, a knife-edge optimum)
OPTIMUM_2K = Gains(49693.36105910574, 207.64623016383644, -30581.194123882553,
                   -149.5293675685988)
# synth optimize --psi 0.3 --sample-rate 2kHz --joint-margin 0.1 (2.249 x Ks)
JOINT_MARGIN_2K = Gains(45821.95275384042, 220.3361524435552, -26630.321919013128,
                        -166.63312714306997)
HEADLINE_1MS = Gains(57901.93161500674, 236.64813205372292, -36653.03538768733,
                     -172.64301900392195)
SAMPLED_2K = sampled_design(2000, 1.0, None, DESIGN)


def gains_text(g: Gains) -> str:
    return f"K1={g.K1!r},B1={g.B1!r},K2={g.K2!r},B2={g.B2!r}"


def random_members_schur(box, loops, gains, sampled, count, seed=0):
    """Members of ``box`` (uniform) whose digital loop is not Schur stable (exact count)."""
    rng = np.random.default_rng(seed)
    bad = []
    for u in rng.random((count, len(box.names))):
        point = box.from_unit(u)
        for loop in loops:
            stable, _ = schur_at(point, loop, box, PLANT, gains, DESIGN, sampled)
            if not stable:
                bad.append((point, loop))
    return bad


def test_2khz_optimum_over_jj_10_percent_names_the_corner_and_the_check():
    box = box_from_arguments(["Jj=±10%"], PLANT, DESIGN)
    verdict = verify_robust_digital(PLANT, OPTIMUM_2K, DESIGN, Requirements(0.3), box,
                                    SAMPLED_2K, margin_steps=0, samples=4, refine=0)
    assert verdict.nominal_verified and not verdict.verified
    joint = next(c for c in verdict.stability if c.name == "digital joint")
    assert joint.status == COUNTEREXAMPLE
    assert joint.counterexample == pytest.approx({"Jj": 0.29 * 0.9})  # the low-Jj corner
    assert verdict.confirmed["confirms"]
    assert any("digital joint not Schur stable" in line and "Jj 0.261" in line
               for line in verdict.failures())
    # independently: the plain digital verdict at that plant fails the same check
    plain = verify_digital(Plant(0.44, 17.9, 1180.0, 0.261), OPTIMUM_2K, SAMPLED_2K,
                           Requirements(0.3))
    failed = {c.name for c in plain.checks if c.required and c.status == "fail"}
    assert "digital joint Schur stable" in failed


@pytest.mark.slow
def test_certificate_that_needs_splitting_and_members_agree():
    box = box_from_arguments(["Jj=±10%", "Ks=±5%"], PLANT, DESIGN)
    certificate = certify_loop("joint", box, PLANT, JOINT_MARGIN_2K, DESIGN, SAMPLED_2K)
    assert certificate.status == CERTIFIED and certificate.boxes > 1
    assert random_members_schur(box, ["joint"], JOINT_MARGIN_2K, SAMPLED_2K, 200) == []


def test_delay_range_crossing_a_whole_sample_is_split_and_certified():
    box = box_from_arguments(["delay=0:0.7ms"], PLANT, DESIGN)  # 1 to 2.4 samples
    pieces = delay_pieces(box, SAMPLED_2K)
    assert [n for _, n in pieces] == [1, 2]
    assert pieces[0][0].ranges["delay"][1] == pytest.approx(0.5e-3)
    certificates = certify_digital_box(box, PLANT, JOINT_MARGIN_2K, DESIGN, SAMPLED_2K)
    assert [c.status for c in certificates] == [CERTIFIED] * 3
    assert all("2 delay piece(s)" in c.reason for c in certificates)
    # members on both sides of the crossing, exactly
    assert random_members_schur(box, ["denominator", "numerator", "joint"], JOINT_MARGIN_2K,
                                SAMPLED_2K, 60) == []


def test_crossing_into_instability_is_a_counterexample():
    # 1 to 4 samples of delay (three pieces): the motor loop is lost beyond about 1.3 ms
    box = box_from_arguments(["delay=0:1.5ms"], PLANT, DESIGN)
    assert [n for _, n in delay_pieces(box, SAMPLED_2K)] == [1, 2, 3]
    certificate = certify_loop("denominator", box, PLANT, OPTIMUM_2K, DESIGN, SAMPLED_2K)
    assert certificate.status == COUNTEREXAMPLE
    assert certificate.counterexample["delay"] > 1.3e-3
    stable, _ = schur_at(certificate.counterexample, "denominator", box, PLANT, OPTIMUM_2K,
                         DESIGN, SAMPLED_2K)
    assert not stable
    # the numerator loop survives the whole range: certified across both crossings
    numerator = certify_loop("numerator", box, PLANT, OPTIMUM_2K, DESIGN, SAMPLED_2K)
    assert numerator.status == CERTIFIED and "3 delay piece(s)" in numerator.reason


@pytest.mark.slow
@pytest.mark.parametrize("rate_hz", [5000, 10000, 20000])
def test_fast_sampling_without_computation_delay_agrees_with_the_continuous_box(rate_hz):
    design = DesignModel(1e-3)
    sampled = sampled_design(rate_hz, 0.0, None, design)
    for items, expected in ((["Jj=±5%"], CERTIFIED), (["Jj=±10%"], COUNTEREXAMPLE)):
        box = box_from_arguments(items, PLANT, design)
        continuous = certify_stability("joint", False, box, PLANT, HEADLINE_1MS, design)
        digital = certify_loop("joint", box, PLANT, HEADLINE_1MS, design, sampled)
        assert continuous.status == digital.status == expected
        if expected == COUNTEREXAMPLE:
            assert digital.counterexample == pytest.approx(continuous.counterexample)


boxes = st.fixed_dictionaries({
    "Jj": st.floats(1.0, 25.0), "Ks": st.one_of(st.none(), st.floats(1.0, 10.0)),
    "delay": st.one_of(st.none(), st.tuples(st.floats(0.0, 0.3), st.floats(0.0, 0.5)))})


@pytest.mark.slow
def test_a_certified_box_has_no_unstable_member():
    """Hypothesis draws boxes and gains; every member of a certified box (2,000 uniform
    random members, each digital loop the box reaches) passes the exact Schur–Cohn count.
    The run counts what it exercised, so it cannot pass vacuously: at least three certified
    boxes, one whose certificate needed splitting (more than one cell) and one whose delay
    range crosses a whole sample (more than one delay piece), both given as examples."""
    exercised = []  # (loops certified, cells, delay pieces) of each certified box

    @settings(max_examples=3, deadline=None, derandomize=True, database=None,
              suppress_health_check=list(HealthCheck))
    @given(widths=boxes, scale=st.floats(0.6, 1.2),
           rate=st.sampled_from([1000.0, 2000.0, 4000.0]))
    @example(widths={"Jj": 10.0, "Ks": 5.0, "delay": None}, scale=1.0, rate=2000.0)  # splits
    @example(widths={"Jj": 1.0, "Ks": None, "delay": (0.0, 0.6)}, scale=1.0,
             rate=2000.0)  # 0 to 0.7 ms: 1 to 2.4 samples, crossing the second
    def check(widths, scale, rate):
        gains = Gains(*(scale * np.array([JOINT_MARGIN_2K.K1, JOINT_MARGIN_2K.B1,
                                          JOINT_MARGIN_2K.K2, JOINT_MARGIN_2K.B2])))
        items = [f"Jj=±{widths['Jj']}%"]
        if widths["Ks"] is not None:
            items.append(f"Ks=±{widths['Ks']}%")
        if widths["delay"] is not None:
            low, extra = widths["delay"]
            low = min(low, 0.1)  # the nominal 0.1 ms must lie in the range
            items.append(f"delay={low}ms:{0.1 + extra}ms")
        try:
            box = box_from_arguments(items, PLANT, DESIGN).with_width()
        except InputError as err:  # e.g. a delay bound of 1e-240 s: refused up front
            assert "outside the handled range" in str(err)
            return
        sampled = sampled_design(rate, 1.0, None, DESIGN)
        certificates = certify_digital_box(box, PLANT, gains, DESIGN, sampled, max_cells=60)
        certified = [c.name.removeprefix("digital ") for c in certificates
                     if c.status == CERTIFIED]
        nominal_stable = all(schur_at({}, loop, box, PLANT, gains, DESIGN, sampled)[0]
                             for loop in certified)
        if certified and nominal_stable:
            assert random_members_schur(box, certified, gains, sampled, 2000, seed=7) == []
            exercised.append((certified, max(c.boxes for c in certificates
                                             if c.status == CERTIFIED),
                              len(delay_pieces(box, sampled))))
        for c in certificates:
            if c.status == COUNTEREXAMPLE:
                loop = c.name.removeprefix("digital ")
                assert not schur_at(c.counterexample, loop, box, PLANT, gains, DESIGN,
                                    sampled)[0]

    check()
    assert len(exercised) >= 3, exercised
    assert any(cells > 1 for _, cells, _ in exercised), exercised  # a split certificate
    assert any(pieces > 1 for _, _, pieces in exercised), exercised  # a whole-sample crossing


# ------------------------------------------------------------------ the CLI


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.slow
def test_verify_shows_both_robust_verdicts_and_json_keys(capsys):
    argv = ["verify", "--gains", gains_text(JOINT_MARGIN_2K), "--psi", "0.3",
            "--sample-rate", "2kHz", "--uncertain", "Jj=±5%"]
    code, out, err = run(capsys, *argv, "--json")
    data = json.loads(out)
    assert err == ""
    robust, digital = data["robust"], data["robust_digital"]
    assert digital["domain"] == "digital" and "scope" not in robust
    assert digital["sampled_design"]["sample_rate_hz"] == 2000.0
    assert set(digital["stability"]) == {"digital denominator", "digital numerator",
                                         "digital joint"}
    assert digital["stability"]["digital joint"]["status"] == CERTIFIED
    assert "digital L1 disk" in digital["worst_case"]
    assert digital["robust_stability_margin"]["lower_bound"] >= 1.0
    expected = 0 if (data["verified"] and data["digital"]["verified"] and robust["verified"]
                     and digital["verified"]) else 1
    assert code == expected
    again, text, _ = run(capsys, *argv)
    assert again == code
    assert "robust verdicts side by side" in text and "digital 2000 Hz" in text
    assert "continuous design model only" not in text


@pytest.mark.slow
def test_problem_file_uncertainty_and_sample_rate(tmp_path, capsys):
    text = bundled_problem_path().read_text().replace(
        "delay_s = 1.0e-4", "delay_s = 1.0e-4\nsample_rate_hz = 2000.0")
    text += "\n[uncertainty]\nJj_kg_m2 = \"±10%\"\n"
    path = tmp_path / "box.toml"
    path.write_text(text)
    # the file's box gets the robust default time limit, as --uncertain does
    code, out, _ = run(capsys, "verify", str(path), "--gains", gains_text(OPTIMUM_2K), "--json")
    data = json.loads(out)
    assert code == 1
    joint = data["robust_digital"]["stability"]["digital joint"]
    assert joint["status"] == COUNTEREXAMPLE
    assert joint["counterexample"]["Jj"] == pytest.approx(0.261)
    assert data["robust_digital"]["counterexample_confirmed"]["confirms"]


@pytest.mark.parametrize("arguments, words", [
    (["--uncertain", "delay=-0.1ms:0.2ms"], "non-negative"),
    (["--uncertain", "delay=1e-240ms:0.2ms"], "outside the handled range"),
    (["--filter", "300Hz", "--uncertain", "filter=200Hz:1.2kHz"], "twice the filter cutoff"),
    (["--velocity", "backward", "--uncertain", "filter=200Hz:400Hz", "--filter", "300Hz"],
     "filter"),
    (["--uncertain", "Jj=±5%", "--workers", "-1"], "--workers -1"),
    (["--uncertain", "Jj=±5%", "--workers", "5000"], "use 1 to 1024"),
])
def test_bad_digital_boxes_are_one_line(capsys, arguments, words):
    """Refused before any certificate runs (a delay bound the model does not handle was
    found by the certified-box campaign: it failed at a cell's vertex)."""
    code, out, err = run(capsys, "verify", "--gains", gains_text(JOINT_MARGIN_2K),
                         "--sample-rate", "2kHz", *arguments)
    assert code == 2 and out == ""
    assert err.startswith("synth: ") and err.count("\n") == 1 and words in err


@pytest.mark.slow
def test_box_without_a_stable_member_is_not_verified_with_its_reason(capsys):
    # Tustin velocity estimates: the pole at z = -1 never decays, for every member
    code, out, _ = run(capsys, "verify", "--gains", gains_text(JOINT_MARGIN_2K),
                       "--sample-rate", "2kHz", "--velocity", "tustin",
                       "--uncertain", "Jj=±5%", "--json")
    digital = json.loads(out)["robust_digital"]
    assert code == 1 and digital["status"] == "not verified"
    assert not digital["nominal_verified"]
    assert any("nominal member does not verify" in line for line in digital["failures"])
    assert not digital["velocity_estimator_hidden_mode"]["schur"]


def test_a_file_with_a_box_gets_the_robust_time_limit(tmp_path):
    from synth.cli import ROBUST_TIME_LIMIT_S, VERIFY_TIME_LIMIT_S, _time_limit_s, build_parser

    boxed, plain, broken = (tmp_path / name for name in ("box.toml", "plain.toml", "bad.toml"))
    text = bundled_problem_path().read_text()
    boxed.write_text(text + "\n[uncertainty]\nJj_kg_m2 = \"±10%\"\n")
    plain.write_text(text)
    broken.write_text("[uncertainty\n")
    limits = [_time_limit_s(build_parser().parse_args(["verify", str(p)]))
              for p in (boxed, plain, broken)]
    assert limits == [ROBUST_TIME_LIMIT_S, VERIFY_TIME_LIMIT_S, VERIFY_TIME_LIMIT_S]


WIDTH = 100


@pytest.mark.slow
@pytest.mark.parametrize("gains, items", [
    (OPTIMUM_2K, ["Jj=±10%"]),  # a confirmed counterexample, failing worst cases, a margin
    (JOINT_MARGIN_2K, ["Jj=±10%", "Ks=±5%", "delay=0:0.7ms"]),  # split cells, two pieces
], ids=["counterexample", "three-parameter box"])
def test_robust_digital_verdict_lines_fit_100_columns(capsys, gains, items):
    argv = ["verify", "--gains", gains_text(gains), "--psi", "0.3", "--sample-rate", "2kHz",
            "--time-limit", "none"]
    for item in items:
        argv += ["--uncertain", item]
    code, out, _ = run(capsys, *argv)
    assert code == 1 and "robust digital verification (2000 Hz" in out
    assert "robust verdicts side by side" in out and "ROBUST DIGITAL NOT VERIFIED" in out
    too_wide = [line for line in out.splitlines() if len(line) > WIDTH]
    assert not too_wide, too_wide[:3]


@pytest.mark.slow
def test_inconclusive_robust_digital_verdict_lines_fit_100_columns(monkeypatch):
    """The longest notes: an inconclusive certificate's budget reason and a counterexample
    over many parameters, through :func:`format_robust` and the side-by-side table."""
    from dataclasses import replace

    from synth.outputs import report

    # the terminal width, whatever an earlier in-process ``--wide`` command left behind
    monkeypatch.setattr(report, "WIDTH", WIDTH)

    from synth.outputs.report import format_robust, format_robust_side_by_side

    box = box_from_arguments(["Jj=±10%", "Ks=±5%", "Jm=±5%", "Bm=±20%", "delay=0:0.7ms"],
                             PLANT, DESIGN)
    verdict = verify_robust_digital(PLANT, JOINT_MARGIN_2K, DESIGN, Requirements(0.3), box,
                                    SAMPLED_2K, margin_steps=0, samples=2, refine=0)
    tight = certify_digital_box(box.with_width(), PLANT, JOINT_MARGIN_2K, DESIGN, SAMPLED_2K,
                                max_cells=1)
    assert any(c.status == "inconclusive" for c in tight)
    for stability in (tight, verdict.stability):
        text = format_robust(replace(verdict, stability=stability))
        text += "\n" + format_robust_side_by_side(None, replace(verdict, stability=stability))
        too_wide = [line for line in text.splitlines() if len(line) > WIDTH]
        assert not too_wide, too_wide[:3]


def test_bordered_matrix_with_its_corner_added_in_place_is_the_same_ball_matrix():
    """``_Enclosure.matrix`` adds ``a(z) z^(n+1)`` to the corner entry only: the same balls as
    the full ``X1 z + X0 + E a(z) z^(n+1)`` (E the corner unit matrix), for the cell and its
    mean-value slopes, on arcs and points of the unit circle."""
    import flint

    from synth.analysis.robust_digital import _arc, enclose, mean_value_form

    box = box_from_arguments(["Jj=±10%", "Ks=±5%", "delay=0:0.2ms"], PLANT, DESIGN)
    (piece, n), = delay_pieces(box.with_width(), SAMPLED_2K)
    enclosure = enclose("joint", piece, JOINT_MARGIN_2K, SAMPLED_2K, n)
    mean_value_form(enclosure, "joint", piece, JOINT_MARGIN_2K, SAMPLED_2K, n)
    for e in [enclosure, enclosure.centre, *(slope for *_, slope in enclosure.slopes)]:
        for t0, t1 in ((0.0, 1e-3), (0.3, 0.31), (2.0, 2.0), (3.1, 3.14159)):
            z = _arc(t0, t1)
            full = e.X1 * z + e.X0 + e.corner * ((e.a[0] * z + e.a[1]) * z ** (e.n + 1))
            here = e.matrix(z)
            assert isinstance(here, flint.acb_mat)
            assert all(str(here[i, j]) == str(full[i, j]) and here[i, j].mid() == full[i, j].mid()
                       for i in range(full.nrows()) for j in range(full.ncols()))
            assert str(e.chi(z)) == str(full.det())


# synth optimize --psi 0.3 --sample-rate 2kHz --uncertain Jj=0.15:0.6 --uncertain Ks=±10%
# --uncertain delay=0:0.2ms (1.788 x Ks): its joint loop needs 17 cells over Jj 0.15-0.6
ROBUST_2K = Gains(43081.393525425665, 186.6347628369714, -20165.48054578811,
                  -111.27900487193105)


def _same(a, b):
    return ((a.status, a.boxes, a.grid_points, a.counterexample, a.reason)
            == (b.status, b.boxes, b.grid_points, b.counterexample, b.reason))


def test_cells_in_two_processes_give_the_one_process_certificate():
    wide = box_from_arguments(["Jj=0.15:0.6"], PLANT, DESIGN)
    cases = [(wide, ROBUST_2K, {}),  # certified after splitting
             (wide, ROBUST_2K, {"max_cells": 9}),  # the splitting budget runs out
             (box_from_arguments(["Jj=±10%"], PLANT, DESIGN), OPTIMUM_2K, {})]  # a crossing
    statuses = []
    with cell_map(2) as pooled:
        for box, gains, budget in cases:
            alone = certify_loop("joint", box, PLANT, gains, DESIGN, SAMPLED_2K, **budget)
            shared = certify_loop("joint", box, PLANT, gains, DESIGN, SAMPLED_2K, **budget,
                                  cells_map=pooled)
            assert _same(alone, shared), (alone, shared)
            statuses.append(alone.status)
    assert statuses == [CERTIFIED, INCONCLUSIVE, COUNTEREXAMPLE]
    # the three loops with workers=2 (a pool of their own)
    one = certify_digital_box(wide, PLANT, ROBUST_2K, DESIGN, SAMPLED_2K)
    two = certify_digital_box(wide, PLANT, ROBUST_2K, DESIGN, SAMPLED_2K, workers=2)
    assert len(one) == len(two) == 3 and all(map(_same, one, two))
    assert [c.status for c in two] == [CERTIFIED] * 3 and two[2].boxes > 1


def test_a_deferred_certificate_is_never_a_verified_verdict():
    box = box_from_arguments(["Jj=0.15:0.6"], PLANT, DESIGN)
    deferred = verify_robust_digital(PLANT, ROBUST_2K, DESIGN, Requirements(0.3), box,
                                     SAMPLED_2K, samples=4, refine=0, certify=False)
    assert not deferred.verified and deferred.status == "inconclusive"
    assert [c.reason for c in deferred.stability] == [NOT_EXAMINED] * 3
    assert deferred.unexamined_only and deferred.margin is None
    assert all("not examined" in line for line in deferred.failures())
    # every other check passes here; with the certificates run, the box verifies
    full = verify_robust_digital(PLANT, ROBUST_2K, DESIGN, Requirements(0.3), box,
                                 SAMPLED_2K, margin_steps=0, samples=4, refine=0)
    assert full.verified and not full.unexamined_only
    # a box where a check besides the certificates fails is no screen's pass
    knife = verify_robust_digital(PLANT, OPTIMUM_2K, DESIGN, Requirements(0.3),
                                  box_from_arguments(["Jj=±10%"], PLANT, DESIGN), SAMPLED_2K,
                                  samples=4, refine=0, certify=False)
    assert not knife.verified and not knife.unexamined_only
