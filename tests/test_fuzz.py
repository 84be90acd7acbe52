"""Fuzz campaign (issue 11): every input ends with exit 0/1/2, one line on error, in its
budget, and never reaches the last-resort handler (exit 3).

Inputs span the whole space a user can type: plants and gains of magnitude 1e-6 ... 1e9
with both signs, delays 0 ... 10 s, filters, ψ, phase and joint margins (inside and
outside their ranges), and malformed problem and result files. CI runs a bounded,
derandomised campaign; ``SYNTH_FUZZ_EXAMPLES=2000 python -m pytest tests/test_fuzz.py``
runs a longer one (random seeds; see RELIABILITY.md).
"""

from __future__ import annotations

import json
import math
import os
import time

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from synth.analysis.verify import INCONCLUSIVE, PASS, verify
from synth.cli import main
from synth.core import budget
from synth.core.errors import InputError
from synth.core.model import DesignModel, Gains, Plant
from synth.core.problem import Requirements, bundled_problem_path

LONG = int(os.environ.get("SYNTH_FUZZ_EXAMPLES", "0"))
TIME_LIMIT_S = 5.0  # per verify call in the campaign
SLACK_S = 25.0  # wall time allowed beyond the limit (start-up, a loaded CI machine)
GOOD = bundled_problem_path().read_text()


def campaign(examples: int):
    """Hypothesis settings: ``examples`` in CI (derandomised), SYNTH_FUZZ_EXAMPLES if set."""
    return settings(max_examples=LONG or examples, deadline=None, derandomize=not LONG,
                    suppress_health_check=list(HealthCheck), database=None)


def magnitude(low: float = 1e-6, high: float = 1e9):
    return st.floats(math.log10(low), math.log10(high)).map(lambda e: 10.0**e)


def signed(low: float = 1e-6, high: float = 1e9):
    return st.one_of(st.just(0.0), magnitude(low, high), magnitude(low, high).map(lambda v: -v))


plants = st.tuples(magnitude(), st.one_of(st.just(0.0), magnitude()), magnitude(), magnitude())
gains = st.tuples(signed(), signed(), signed(), signed())
delays = st.one_of(st.just(0.0), st.floats(0.0, 10.0), magnitude(1e-7, 10.0))
handled_delays = st.one_of(st.just(0.0), st.floats(1e-12, 10.0), magnitude(1e-7, 10.0))
filters = st.one_of(st.none(), magnitude(1.0, 1e5))
psis = st.one_of(st.floats(0.0, math.pi / 2), st.floats(-1.0, 3.0))
phase_margins = st.one_of(st.floats(1.0, 59.0), st.floats(-10.0, 200.0))
joint_margins = st.one_of(st.just(0.0), st.floats(0.0, 0.9), st.floats(-0.5, 1.5))


def problem_text(plant, delay_s=1e-4) -> str:
    Jm, Bm, Ks, Jj = plant
    return (f'name = "fuzz"\n[plant]\nJm_kg_m2 = {Jm!r}\nBm_nm_s_per_rad = {Bm!r}\n'
            f"Ks_nm_per_rad = {Ks!r}\nJj_kg_m2 = {Jj!r}\n[design]\ndelay_s = {delay_s!r}\n"
            "[requirements]\npsi_rad = 0.3\nphase_margin_deg = 30.0\n")


def run_cli(capsys, argv, limit_s=TIME_LIMIT_S, slack_s=SLACK_S):
    """``synth argv`` in-process: (exit code, stdout, stderr, seconds), with the contract
    of issue 11 asserted."""
    start = time.perf_counter()
    code = main(argv)
    seconds = time.perf_counter() - start
    out, err = capsys.readouterr()
    assert code in (0, 1, 2), (argv, code, err)  # 3 would be the last-resort handler
    assert "Traceback" not in err and "internal error" not in err, (argv, err)
    if code == 2:
        assert err.count("\n") == 1 and err.startswith("synth: "), (argv, err)
    assert seconds < limit_s + slack_s, (argv, seconds)
    return code, out, err, seconds


@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    return tmp_path_factory.mktemp("fuzz")


@pytest.mark.slow
@campaign(40)
@given(plant=plants, gain=gains, delay=delays, cutoff=filters, psi=psis,
       margin=phase_margins, joint=joint_margins, unit=st.sampled_from(["", "s", "ms", "us"]))
def test_verify_cli_on_the_whole_input_space(capsys, workdir, plant, gain, delay, cutoff, psi,
                                             margin, joint, unit):
    path = workdir / "problem.toml"
    path.write_text(problem_text(plant))
    scale = {"": 1.0, "s": 1.0, "ms": 1e3, "us": 1e6}[unit]
    argv = ["verify", str(path), "--json", "--time-limit", f"{TIME_LIMIT_S}s",
            "--gains", ",".join(f"{n}={v!r}" for n, v in zip(("K1", "B1", "K2", "B2"), gain,
                                                              strict=True)),
            f"--delay={delay * scale!r}{unit}", f"--psi={psi!r}", f"--phase-margin={margin!r}deg",
            f"--joint-margin={joint!r}", "--filter",
            "none" if cutoff is None else f"{cutoff!r}rad/s"]
    code, out, _err, _ = run_cli(capsys, argv)
    if code in (0, 1):
        data = json.loads(out)
        assert data["verified"] is (code == 0)
        assert data["status"] in ("verified", "not verified", "inconclusive")


@pytest.mark.slow
@campaign(30)
@given(plant=plants, gain=gains, delay=handled_delays, cutoff=filters,
       psi=st.floats(0.0, math.pi / 2), certificate=st.sampled_from(["design", "theorem3",
                                                                        "passive"]))
def test_verify_api_never_raises_inside_the_ranges(plant, gain, delay, cutoff, psi,
                                                   certificate):
    """The Python API: a Verdict for every in-range input, each check pass, fail or
    inconclusive; an inconclusive check names its reason."""
    with budget.time_limit(TIME_LIMIT_S):
        verdict = verify(Plant(*plant), Gains(*gain), DesignModel(delay, cutoff),
                         Requirements(psi, 30.0, certificate))
    assert verdict.status in ("verified", "not verified", "inconclusive")
    assert verdict.verified == all(c.status == PASS for c in verdict.checks if c.required)
    for check in verdict.checks:
        if check.status == INCONCLUSIVE and check.method == "n/a":
            assert check.details["reason"], check
    json.dumps(verdict.to_dict(), allow_nan=False)


@campaign(60)
@given(value=st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                       st.integers(-10**30, 10**30)),
       which=st.sampled_from(["Jm", "Bm", "Ks", "Jj", "K1", "B1", "K2", "B2", "delay", "wf"]))
def test_api_values_outside_the_ranges_are_one_line_input_errors(value, which):
    plant = dict(Jm=0.44, Bm=17.9, Ks=1180.0, Jj=0.29)
    gain = dict(K1=69480.0, B1=1387.0, K2=-41690.0, B2=-1183.0)
    design = dict(delay_s=1e-4, filter_cutoff_rad_s=None)
    target = plant if which in plant else gain if which in gain else design
    key = {"delay": "delay_s", "wf": "filter_cutoff_rad_s"}.get(which, which)
    target[key] = float(value)
    try:
        Plant(**plant), Gains(**gain), DesignModel(**design)
    except InputError as err:
        assert "\n" not in str(err)


@pytest.mark.slow
@campaign(6)
@given(plant=plants, delay=delays, cutoff=filters, psi=psis, margin=phase_margins,
       certificate=st.sampled_from(["design", "theorem3", "passive"]))
def test_optimize_cli_ends_within_its_time_limit(capsys, workdir, plant, delay, cutoff, psi,
                                                 margin, certificate):
    """The optimiser through the CLI (few examples: each may use its 2 s limit)."""
    path = workdir / "optimize.toml"
    path.write_text(problem_text(plant))
    argv = ["optimize", str(path), "--json", "--time-limit", "2s", f"--delay={delay!r}",
            f"--psi={psi!r}", f"--phase-margin={margin!r}deg", "--certificate", certificate,
            "--filter", "none" if cutoff is None else f"{cutoff!r}rad/s"]
    code, out, err, _ = run_cli(capsys, argv, limit_s=2.0)
    if code == 0:
        assert json.loads(out)["verified"] is True
    elif code == 1 and not out:
        assert err.count("\n") == 1, err


@campaign(6)
@given(plant=plants, delay=delays, cutoff=filters, psi=psis, margin=phase_margins,
       gap=st.one_of(st.sampled_from(["0.5%", "1e-3", "abc", "0", "-1%", "nan", "80%"]),
                     st.text(max_size=6)))
def test_bound_cli_ends_within_its_time_limit(capsys, workdir, plant, delay, cutoff, psi,
                                              margin, gap):
    """synth bound through the CLI: exit 0/1/2 in its limit; a closed bound (exit 0)
    lies above its verified optimum; an open one says closed false."""
    path = workdir / "bound.toml"
    path.write_text(problem_text(plant))
    argv = ["bound", str(path), "--json", "--time-limit", "2s", f"--delay={delay!r}",
            f"--psi={psi!r}", f"--phase-margin={margin!r}deg", f"--gap={gap}",
            "--filter", "none" if cutoff is None else f"{cutoff!r}"]
    code, out, _, _ = run_cli(capsys, argv, limit_s=2.0)
    if out:
        data = json.loads(out)
        if code == 0:
            assert data["closed"] and data["bound_stiffness_ratio"] >= data[
                "optimum_stiffness_ratio"]
        else:
            assert not data["closed"] or data["optimum_stiffness_ratio"] is None


# ------------------------------------------------------------------ malformed files

TOML_VALUES = ["nan", "+inf", "-inf", "1e400", "-1e400", "123456789012345678901234567890",
               '"0.44"', "[1, 2]", "{ a = 1 }", "true", "1979-05-27", '"ψ∞"', "0x10", "1_000",
               "-0.0", "1e-320", "'''multi'''"]


@st.composite
def malformed_problems(draw) -> str:
    kind = draw(st.sampled_from(["truncate", "value", "duplicate", "unicode", "bytes",
                                 "table", "readiness"]))
    if kind == "readiness":  # grade thresholds (synth.analysis.readiness.Thresholds)
        key = draw(st.sampled_from(["robust_parameter_margin", "fragile_parameter_margin",
                                    "robust_joint_damping_ratio", "fragile_contact_stiffness_ratio",
                                    "robust_margin", ""]))
        return GOOD + f"\n[readiness]\n{key or 'x'} = {draw(st.sampled_from(TOML_VALUES))}\n"
    if kind == "truncate":
        return GOOD[: draw(st.integers(0, len(GOOD)))]
    if kind == "value":
        lines = GOOD.splitlines()
        index = draw(st.sampled_from([i for i, line in enumerate(lines) if " = " in line
                                      and not line.startswith("#")]))
        key = lines[index].split(" = ")[0]
        lines[index] = f"{key} = {draw(st.sampled_from(TOML_VALUES))}"
        return "\n".join(lines) + "\n"
    if kind == "duplicate":
        return GOOD.replace("Ks_nm_per_rad = 1180.0", "Ks_nm_per_rad = 1180.0\nKs_nm_per_rad = 1")
    if kind == "unicode":
        text = draw(st.text(min_size=1, max_size=20))
        return GOOD.replace('name = "valkyrie"', f"name = {json.dumps(text)}").replace(
            "[plant]", f"[plant]\n# {text.replace(chr(10), ' ')}")
    if kind == "table":
        return GOOD.replace(draw(st.sampled_from(["[plant]", "[gains]", "[design]",
                                                  "[requirements]"])),
                            draw(st.sampled_from(["[[plant]]", "[plant.x]", "", "[]"])))
    return draw(st.binary(max_size=200)).decode("latin-1")


@pytest.mark.slow
@campaign(120)
@given(text=malformed_problems())
def test_malformed_problem_files(capsys, workdir, text):
    path = workdir / "bad.toml"
    path.write_bytes(text.encode("utf-8", "surrogatepass"))
    code, out, _err, _ = run_cli(capsys, ["verify", str(path), "--json", "--time-limit", "5"])
    if code in (0, 1):
        json.loads(out)


@pytest.fixture(scope="module")
def result_json():
    from synth.core.problem import load_problem

    problem = load_problem()
    verdict = verify(problem.plant, problem.gains, problem.design, problem.requirements)
    return json.dumps({"problem": problem.name, "problem_sha256": "0" * 64, "success": True,
                       **verdict.to_dict()}, allow_nan=False)


JSON_VALUES = ["NaN", "Infinity", "-Infinity", "1e999", "null", '"x"', "[]", "{}", "true",
               "-1", "0", "1e308", '"\\u2028\\u0000*/"', "123456789012345678901234567890"]


@st.composite
def malformed_results(draw, text: str) -> str:
    kind = draw(st.sampled_from(["truncate", "value", "duplicate", "unicode", "shape",
                                 "readiness"]))
    if kind == "readiness":  # a stored readiness summary: grade, reasons, thresholds
        data = json.loads(text)
        value = json.loads(draw(st.sampled_from(JSON_VALUES)).replace("NaN", '"NaN"'))
        data["readiness"] = draw(st.sampled_from([
            value, {"grade": value, "reasons": []}, {"grade": "fragile", "reasons": value},
            {"grade": "robust", "reasons": ["*/ x\u2028"], "thresholds": value},
            {"grade": "marginal", "reasons": [], "thresholds": {"robust_joint_damping_ratio":
                                                                value}}]))
        return json.dumps(data)
    if kind == "truncate":
        return text[: draw(st.integers(0, len(text)))]
    if kind == "value":
        keys = ["Jm_kg_m2", "Ks_nm_per_rad", "K1", "B2", "delay_s", "filter_cutoff_rad_s",
                "psi_rad", "phase_margin_deg", "certificate", "joint_margin", "plant", "gains",
                "requirements", "design_model", "verified", "problem", "margins"]
        key = draw(st.sampled_from(keys))
        data = json.loads(text)
        value = json.loads(draw(st.sampled_from(JSON_VALUES)).replace("NaN", '"NaN"'))
        for table in (data, data["plant"], data["gains"], data["design_model"],
                      data["requirements"]):
            if key in table:
                table[key] = value
        out = json.dumps(data)
        return out.replace('"NaN"', draw(st.sampled_from(["NaN", "Infinity", "1e999"])))
    if kind == "duplicate":
        return text.replace('"K1": ', '"K1": 1e400, "K1": ', 1)
    if kind == "unicode":
        data = json.loads(text)
        data["problem"] = draw(st.text(max_size=30))
        return json.dumps(data, ensure_ascii=draw(st.booleans()))
    return draw(st.sampled_from(["[]", "1", '"x"', "{}", '{"points": 5}', '{"points": [1]}',
                                 '{"points": [{"gains": 1}]}', '{"plant": []}']))


@pytest.mark.slow
@campaign(100)
@given(data=st.data(), fmt=st.sampled_from(["csv", "json", "yaml", "c-header", "ros2",
                                            "ros2-flat", "ros2-schema"]))
def test_malformed_result_files(capsys, workdir, result_json, data, fmt):
    text = data.draw(malformed_results(result_json))
    path = workdir / "result.json"
    path.write_text(text, encoding="utf-8", errors="surrogatepass")
    run_cli(capsys, ["verify", str(path), "--json", "--time-limit", "5"])
    out = workdir / f"out.{fmt}"
    run_cli(capsys, ["export", str(path), "--format", fmt, "--out", str(out), "--force"])


# ------------------------------------------------------------------ limits and handler


def test_time_limit_expiry_is_inconclusive(capsys):
    code, out, _, _ = run_cli(capsys, ["verify", "--json", "--time-limit", "1us"])
    data = json.loads(out)
    assert code == 1 and data["status"] == "inconclusive"
    reasons = {c.get("reason", "") for c in data["checks"] if c["status"] == "inconclusive"}
    assert any("time limit of 1e-06 s" in r for r in reasons), reasons


def test_time_limit_outside_verify_is_one_line(capsys):
    code, _, err, _ = run_cli(capsys, ["optimize", "--delay", "1ms", "--time-limit", "1us"])
    assert code == 1 and err.count("\n") == 1 and "time limit of 1e-06 s" in err, err


def test_last_resort_handler_is_one_line_exit_3(capsys, monkeypatch):
    import synth.cli

    def broken(args):
        raise RuntimeError("boom\nsecond line")

    monkeypatch.setattr(synth.cli, "cmd_verify", broken)  # main builds its parser anew
    monkeypatch.delenv("SYNTH_TRACEBACK", raising=False)
    code = main(["verify"])
    err = capsys.readouterr().err
    assert code == 3
    assert err.count("\n") == 1 and "internal error: RuntimeError: boom second line" in err
    assert "please report" in err


ISSUE_INPUTS = {
    "K1=1e300 overflow": (["--gains", "K1=1e300,B1=1,K2=0,B2=0"], {2}),
    "K1=1e-300 division": (["--gains", "K1=1e-300,B1=0,K2=-1180,B2=0"], {1}),
    "delay 1e9": (["--delay", "1e9"], {2}),
    "delay 10 s": (["--delay", "10s"], {1}),
    "delay 1 s": (["--delay", "1s"], {1}),
    "delay 1 ns": (["--delay", "1ns"], {0}),
}


@pytest.mark.slow
@pytest.mark.parametrize("case", sorted(ISSUE_INPUTS))
def test_the_five_inputs_of_issue_11(capsys, case):
    """Each a verdict, an inconclusive or a one-line error, within the default limit."""
    argv, codes = ISSUE_INPUTS[case]
    code, out, err, _ = run_cli(capsys, ["verify", *argv], limit_s=10.0)
    assert code in codes, (out, err)


# ------------------------------------------------ every command, every option (issue 22)
#
# Each case draws a few options of one command, each with a value that is typical,
# extreme, malformed or hostile, and checks the contract of RELIABILITY.md: exit 0, 1 or 2,
# no traceback, no warning (neither a line on stderr nor a Python warning), an answer
# within the command's time limit plus SLACK_S, one line on bad input, and nothing written
# when the command fails (bad input, a time limit, a diverged run).

CASE_LIMIT_S = 1.5  # the --time-limit of most cases (a few run with the command's default)
CASE_LIMITS_S = {"bound": 3.0, "identify": 5.0}  # commands that need longer to get anywhere
CASE_SLACK_S = 10.0  # beyond the limit: the last uninterruptible step (one IPOPT solve, one
# certified count), and a CI machine shared with other jobs
HOSTILE = ["", " ", "nan", "-nan", "inf", "-inf", "1e400", "-1e400", "1e-320", "0", "-0", "-1",
           "1e308", "9" * 400, "ψ", "１２", "1,5", "1 ms", "--", "-", "=", "\x00", "\u2028",
           "'; rm -rf /", "$(reboot)", "%s%n", "1e", "0x10", "1_000", "..", "/"]


def numbers(low=-12, high=12):
    """Magnitudes 10^low … 10^high of either sign, and 0, as text."""
    return st.one_of(st.just(0.0), st.floats(low, high).map(lambda e: 10.0**e),
                     st.floats(low, high).map(lambda e: -(10.0**e))).map(lambda v: f"{v:.6g}")


def with_unit(units, low=-12, high=12):
    return st.builds(lambda v, u: v + u, numbers(low, high), st.sampled_from(units))


def pick(*options):
    return st.sampled_from(options)


TIMES = with_unit(["s", "ms", "us", "µs", "ns", "", "min", "h"], -9, 4)
FREQUENCIES = st.one_of(with_unit(["Hz", "kHz", "MHz", "rad/s", "krad/s", "", "mHz", "rpm"]),
                        pick("none", "off"))
RATES = with_unit(["Hz", "kHz", "MHz", "rad/s", "", "GHz"], -3, 9)
ANGLES = with_unit(["rad", "deg", "mrad", "urad", "°", "", "grad"], -9, 4)
TORQUES = with_unit(["Nm", "mNm", "", "kNm"], -9, 9)
PLAIN = numbers()
INTEGERS = st.one_of(st.integers(-3, 12), st.integers(-10**9, 10**12)).map(str)


def pairs(values):
    return st.builds(lambda a, b, sep: f"{a}{sep}{b}", values, values, pick(":", ":", ",", "..",
                                                                              ""))


def items(names, values, joiner=","):
    """``name=value`` lists such as --environment stiffness=…,damping=…,mass=…"""
    one = st.builds(lambda n, v: f"{n}={v}", st.sampled_from(names), values)
    return st.lists(one, min_size=0, max_size=4).map(joiner.join)


QUANTITIES = with_unit(["", "Nm/rad", "kNm/rad", "Nm/deg", "Nms/rad", "kg m^2", "kgm2", "x"],
                       -9, 13)
GAINS_TEXT = items(["K1", "B1", "K2", "B2", "K1", "B1", "K2", "B2", "K3", "k1", ""], PLAIN)
ENVIRONMENTS = items(["stiffness", "damping", "mass", "Stiffness", "spring"], QUANTITIES)
WALLS = items(["stiffness", "damping", "position"], st.one_of(QUANTITIES, ANGLES))
UNCERTAIN = st.builds(lambda n, r: f"{n}={r}", pick("Jm", "Bm", "Ks", "Jj", "delay", "filter",
                                                    "jj", "K1", "x", ""),
                      st.one_of(pairs(st.one_of(PLAIN, TIMES, FREQUENCIES)),
                                st.builds(lambda p: f"±{p}%", numbers(-3, 3)),
                                st.builds(lambda p: f"+-{p}%", numbers(-3, 3))))


def value(strategy, hostile: bool):
    """A typical or extreme value of the option's kind, or (in a hostile case, one in
    three) a hostile one."""
    return st.one_of(strategy, strategy, st.sampled_from(HOSTILE)) if hostile else strategy


COMMON = {"--delay": TIMES, "--filter": FREQUENCIES, "--psi": ANGLES,
          "--phase-margin": ANGLES, "--certificate": pick("design", "theorem3", "passive", "x"),
          "--joint-margin": PLAIN, "--uncertain": UNCERTAIN, "--json": None}
DIGITAL = {"--sample-rate": RATES, "--compute-delay": PLAIN,
           "--velocity": pick("backward", "tustin", "filtered", "central", "0.5rad/s")}
OPTIONS = {
    "verify": {**COMMON, **DIGITAL, "--gains": GAINS_TEXT, "--environment": ENVIRONMENTS,
               "--search-margins": None, "--cross-check": None,
               "--workers": pick("1", "2", "0", "-5", "5000", "x")},
    "optimize": {**COMMON, **DIGITAL, "--efficiency": PLAIN, "--out": "out.json",
                 "--force": None, "--verbose": None,
                 "--workers": pick("1", "2", "-1", "2000", "x")},
    "sweep": {**COMMON, **DIGITAL, "--param": pick("Jm", "Jj", "delay", "filter", "x"),
              "--from": st.one_of(TIMES, ANGLES, FREQUENCIES, RATES),
              "--to": st.one_of(TIMES, ANGLES, FREQUENCIES, RATES),
              "--steps": st.one_of(pick("2", "3"), INTEGERS), "--workers": pick("1", "-5",
                                                                             "5000", "x"),
              "--out": pick("out.csv", "out.json", "out.txt"), "--plot": pick("s.png", "s.x"),
              "--force": None, "--resume": None},
    "export": {**DIGITAL, "--format": pick("csv", "json", "yaml", "c-header", "ros2", "xml"),
               "--delay": TIMES, "--force": None},
    "schedule": {**COMMON, **DIGITAL, "--stiffness": pairs(QUANTITIES), "--steps": st.one_of(
        pick("1", "2"), INTEGERS), "--workers": pick("1", "0", "-1"),
                 "--out": pick("sched.json", "sched.csv"), "--force": None},
    "plot": {**COMMON, "--gains": GAINS_TEXT, "--force": None},
    "contact": {**COMMON, "--gains": GAINS_TEXT, "--mass": st.one_of(QUANTITIES,
                                                                      pairs(QUANTITIES)),
                "--masses": INTEGERS, "--stiffness-range": pairs(QUANTITIES),
                "--damping-range": pairs(QUANTITIES), "--at-stiffness": st.lists(
                    QUANTITIES, min_size=1, max_size=3).map(",".join),
                "--out": pick("map.png", "map.json", "map.csv", "map.txt"), "--force": None},
    "simulate": {**COMMON, **DIGITAL, "--gains": GAINS_TEXT,
                 "--scenario": pick("weight", "step", "contact", "motion", "track", "x"),
                 "--duration": TIMES, "--step": TIMES, "--load": TORQUES, "--on": TIMES,
                 "--off": TIMES, "--ramp": TIMES, "--wall": WALLS,
                 "--initial-velocity": with_unit(["rad/s", "deg/s", "rpm", ""], -6, 6),
                 "--estimator": pick("backward", "tustin", "filtered", "x"),
                 "--environment": ENVIRONMENTS, "--friction": TORQUES,
                 "--viscous-friction": QUANTITIES, "--torque-limit": TORQUES,
                 "--encoder": ANGLES, "--out": pick("run.csv", "run.txt"),
                 "--plot": pick("run.png", "run.pdf", "run.x"), "--force": None},
    "bound": {**COMMON, **DIGITAL, "--gap": st.one_of(with_unit(["%", ""], -9, 3),
                                                        pick("0.5%", "50%", "51%", "1e-7"))},
    "bench": {"--experiment": st.lists(pick("clamped", "free", "output-driven", "clampd", ""),
                                       min_size=1, max_size=3).map(",".join),
              "--repeats": st.one_of(pick("1", "2"), INTEGERS), "--duration": TIMES,
              "--sample-rate": RATES, "--delay": TIMES, "--snr": st.one_of(
                  with_unit(["", "dB", "db"], -3, 3), pick("none", "inf", "-20")),
              "--coulomb": TORQUES, "--band": st.one_of(pairs(with_unit(["", "Hz", "kHz"],
                                                                         -3, 6))),
              "--gains": GAINS_TEXT, "--seed": INTEGERS, "--out": pick("records", "r.csv"),
              "--force": None},
    "identify": {"--out": pick("ident.toml", "ident.txt"), "--confidence": st.one_of(
        PLAIN, pick("0.5", "0.95", "0.999999", "1")), "--design": pick("digital",
                                                                        "continuous", "x"),
                 "--plot": pick("fit.png", "fit.svg", "fit.x"), "--json": None,
                 "--force": None},
    "new": {"--rotor-inertia": with_unit(["kg m^2", "g cm^2", "kgm^2", "", "kg"], -12, 6),
            "--gear-ratio": PLAIN, "--motor-damping": with_unit(["Nm s/rad", "", "Nms/rad"],
                                                                -12, 6),
            "--spring-rate": with_unit(["Nm/rad", "kNm/rad", "Nm/deg", ""], -9, 12),
            "--link-inertia": st.one_of(with_unit(["kg m^2", ""], -9, 6),
                                        pairs(with_unit(["kg m^2", ""], -9, 6))),
            "--controller-rate": RATES, "--delay": TIMES,
            "--out": pick("new.toml", "new.txt"), "--force": None},
}
TABLE1 = "K1=69480,B1=1387,K2=-41690,B2=-1183"
TYPICAL = {  # values a user would type: these cases get past the parser to the computation
    "--delay": pick("0.1ms", "1ms", "0.5ms", "0"), "--filter": pick("none", "200Hz", "1kHz"),
    "--psi": pick("0.3", "0.2", "17deg"), "--phase-margin": pick("30deg", "45deg"),
    "--certificate": pick("design", "theorem3", "passive"), "--joint-margin": pick("0", "0.1"),
    "--uncertain": pick("Jj=±10%", "Ks=±5%", "delay=0.9ms:1.1ms", "Jm=0.4:0.5"),
    "--sample-rate": pick("2kHz", "1kHz", "500Hz", "10kHz"),
    "--compute-delay": pick("1", "0.5", "0"), "--velocity": pick("backward", "tustin",
                                                                  "filtered"),
    "--gains": pick(TABLE1, "K1=57900,B1=237,K2=-36650,B2=1.5"),
    "--environment": pick("stiffness=5000,damping=2,mass=0.5", "stiffness=1e5"),
    "--efficiency": pick("0.35", "0.5"), "--param": pick("Jj", "Ks", "delay"),
    "--steps": pick("2", "3"), "--stiffness": pick("1200:2800", "1500"),
    "--mass": pick("0", "0:0.5"), "--masses": pick("2", "3"),
    "--stiffness-range": pick("100:1e5", "10:1e6"), "--damping-range": pick("0:100", "1:1e4"),
    "--at-stiffness": pick("5000", "20000,40000"),
    "--scenario": pick("weight", "step", "contact"), "--duration": pick("0.2s", "0.5s"),
    "--step": pick("100us", "50us", "1ms"), "--load": pick("10Nm", "1Nm"),
    "--on": pick("0.05s", "0.1s"), "--off": pick("0.15s", "0.3s"), "--ramp": pick("0s", "10ms"),
    "--wall": pick("stiffness=5000,damping=2,position=0.001", "stiffness=20kNm/rad"),
    "--initial-velocity": pick("0.5rad/s", "30deg/s"), "--estimator": pick("backward",
                                                                             "filtered"),
    "--friction": pick("0", "1.5Nm"), "--viscous-friction": pick("0", "0.5"),
    "--torque-limit": pick("50Nm", "5Nm"), "--encoder": pick("1e-4rad", "0.01deg"),
    "--format": pick("csv", "json", "yaml", "c-header", "ros2"),
    "--gap": pick("0.5%", "5%", "0.01"), "--experiment": pick("clamped", "free",
                                                              "clamped,free", "output-driven"),
    "--repeats": pick("1", "2"), "--snr": pick("40", "none", "20dB"),
    "--coulomb": pick("0", "0.5Nm"), "--band": pick("0.5:100", "1:50Hz"), "--seed": pick("0", "7"),
    "--confidence": pick("0.95", "0.9"), "--design": pick("digital", "continuous"),
    "--rotor-inertia": pick("3.2e-5kg m^2", "320g cm^2"), "--gear-ratio": pick("160", "50"),
    "--motor-damping": pick("1e-4Nm s/rad", "0"), "--spring-rate": pick("1180Nm/rad", "5kNm/rad"),
    "--link-inertia": pick("0.29kg m^2", "0.15:0.6kg m^2"),
    "--controller-rate": pick("2kHz", "1kHz"),
}
BENCH_DURATIONS = pick("0.5s", "0.2s", "1s")  # typical bench records: short, for CI
SWEEP_RANGES = {"psi": ("0.1", "0.3"), "delay": ("0.5ms", "1ms"), "filter": ("100Hz", "300Hz"),
                "joint-margin": ("0", "0.1"), "sample-rate": ("1kHz", "2kHz"),
                "uncertainty": ("0%", "10%")}
POSITIONALS = {"sweep": pick("psi", "delay", "filter", "joint-margin", "sample-rate",
                             "uncertainty", "x"),
               "plot": pick("bode", "nyquist", "x"),
               "identify": st.lists(pick("@clamped", "@free", "@output", "@missing", "@empty",
                                         "@problem", "@folder"), min_size=1, max_size=3,
                                    unique=True).map(" ".join)}
REQUIRED = {"sweep": ["--from", "--to"], "export": ["--format"], "schedule": ["--stiffness"],
            "bench": ["--out"], "new": ["--rotor-inertia", "--gear-ratio", "--motor-damping",
                                        "--spring-rate", "--link-inertia", "--out"]}
FILE_OPTIONS = {"--out", "--plot"}


@st.composite
def command_lines(draw, command: str):
    """``synth COMMAND …``: a few options (required ones mostly present), each written as
    ``--name value`` or ``--name=value``, and the time limit of the case."""
    table = OPTIONS[command]
    mode = draw(pick("typical", "extreme", "hostile"))
    names = draw(st.lists(st.sampled_from(sorted(table)), max_size=5, unique=True))
    for name in REQUIRED.get(command, []):
        if name not in names and draw(st.integers(0, 9)) < 9:  # mostly given
            names.append(name)
    argv = [command]
    if command in POSITIONALS:
        positional = draw(POSITIONALS[command])
        if mode == "typical" and positional == "x":
            positional = "psi" if command == "sweep" else "bode"
        if mode == "typical" and command == "identify":
            positional = "@clamped @free"
        argv += positional.split(" ")
    for name in names:
        kind = table[name]
        if kind is None:
            argv.append(name)
            continue
        if mode == "typical" and command == "sweep" and name in ("--from", "--to"):
            kind = pick(SWEEP_RANGES[argv[1]][name == "--to"])
        elif mode == "typical" and command == "bench" and name == "--duration":
            kind = BENCH_DURATIONS
        elif mode == "typical" and name in TYPICAL:
            kind = TYPICAL[name]
        text = kind if isinstance(kind, str) else draw(
            value(kind, mode == "hostile") if name not in FILE_OPTIONS else kind)
        joined = text.startswith("-") or draw(st.booleans())  # --from -1 is an option
        argv += [f"{name}={text}"] if joined else [name, text]
    default_limit = draw(st.integers(0, 11)) == 0  # one case in twelve: the default deadline
    return argv, default_limit


def run_campaign_case(capsys, tmp_path_factory, command: str, argv: list[str],
                      default_limit: bool, result_file: str | None = None,
                      records: dict | None = None) -> int:
    """Run one case in a fresh folder and assert the contract; returns the exit code."""
    import warnings

    from synth.cli import ROBUST_LIMITS_S, TIME_LIMITS_S

    folder = tmp_path_factory.mktemp("case")
    argv = [str(folder / a) if (a.endswith((".json", ".csv", ".png", ".pdf", ".txt", ".x",
                                            ".toml", ".svg")) or a == "records")
            and not a.startswith("-") else a for a in argv]
    if command == "identify":  # the records a bench call wrote once (fixture), and kin
        argv = [records[a[1:]] if a.startswith("@") else a for a in argv]
    if command == "bench" and not any(a.startswith("--duration") for a in argv):
        argv += ["--duration", "0.5s"]  # the 20 s default costs CI too much per case
    argv = [a.replace("--out=", f"--out={folder}/").replace("--plot=", f"--plot={folder}/")
            for a in argv]
    if command == "bench" and not any(a.startswith("--out") for a in argv):
        argv += ["--out", str(folder / "records")]
    if command == "export":
        argv.insert(1, result_file)
        if not any(a.startswith("--out") for a in argv):
            argv += ["--out", str(folder / "gains.out")]
    if command == "plot" and not any(a.startswith("--out") for a in argv):
        argv += ["--out", str(folder / "figure.png")]
    if command in ("sweep", "schedule") and not any(a.startswith("--workers") for a in argv):
        argv += ["--workers", "1"]
    robust = any(a.startswith("--uncertain") for a in argv)
    limit = (ROBUST_LIMITS_S.get(command) if robust else None) or TIME_LIMITS_S[command]
    if default_limit and limit <= 60:  # the default deadline, where a case can afford it
        pass
    else:
        limit = CASE_LIMITS_S.get(command, CASE_LIMIT_S)
        argv += ["--time-limit", f"{limit}s"]
    before = sorted(p.name for p in folder.iterdir())
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        warnings.filterwarnings("ignore", category=DeprecationWarning)
        warnings.filterwarnings("ignore", category=PendingDeprecationWarning)
        code, out, err, seconds = run_cli(capsys, argv, limit_s=limit, slack_s=CASE_SLACK_S)
    if os.environ.get("SYNTH_FUZZ_LOG"):  # one line per case, for a long run's statistics
        with open(os.environ["SYNTH_FUZZ_LOG"], "a", encoding="utf-8") as log:
            log.write(json.dumps({"argv": argv, "code": code, "seconds": seconds,
                                  "err": err[:200]}) + "\n")
    assert not caught, (argv, [str(w.message) for w in caught])
    assert "warning" not in err.lower() or "WARNING: the" in out, (argv, err)
    after = sorted(p.name for p in folder.iterdir())
    failed = code == 2 or any(w in err for w in ("time limit", "diverged", "no result"))
    if failed and command != "sweep":  # a sweep keeps its finished points by design
        assert after == before, (argv, code, err, after)
    return code


CAMPAIGN_EXAMPLES = {"verify": 14, "optimize": 5, "sweep": 5, "export": 10, "schedule": 4,
                     "plot": 6, "contact": 10, "simulate": 14, "bound": 5, "bench": 12,
                     "identify": 8, "new": 30}


EXTREMES = {  # always tried (hypothesis examples): issue 22's command lines and kin
    "verify": [["verify", "--sample-rate", "1MHz"], ["verify", "--delay=1", "--filter=1MHz"]],
    "contact": [["contact", "--delay=1"], ["contact", "--filter=200Hz", "--delay=10"],
                ["contact", "--damping-range", "0:1e9"],
                ["contact", "--stiffness-range", "1e-9:1e12"]],
    "simulate": [["simulate", "--scenario", "contact", "--wall",
                  "stiffness=1e12,damping=0,position=0.001"],
                 ["simulate", "--delay", "5ms"], ["simulate", "--duration", "100s"]],
    "plot": [["plot", "nyquist", "--delay=1"]],
    "sweep": [["sweep", "psi", "--joint-margin=--", "--from", "0.1", "--to", "0.3"],
              # issue 17 item 4: a box with a digital controller (the deadline inside it)
              ["sweep", "sample-rate", "--from", "1kHz", "--to", "2kHz", "--steps", "2",
               "--uncertain", "Jj=±10%", "--out", "s.json", "--plot", "s.png"],
              ["sweep", "uncertainty", "--param", "Jj", "--from", "0%", "--to", "10%",
               "--steps", "2", "--sample-rate", "2kHz", "--uncertain", "delay=0:0.2ms"]],
    "optimize": [["optimize", "--phase-margin", "6.51625e-05deg"]],
    "export": [["export", "--format", "c-header", "--sample-rate", "1MHz"]],
    "bound": [["bound", "--delay=1"], ["bound", "--filter", "1MHz", "--gap", "1e-6"],
              ["bound", "--delay", "0"]],
    "bench": [  # a long record: the deadline inside it, and nothing left behind
        ["bench", "--duration", "1000s", "--coulomb", "1Nm"],  # friction: the per-sample loop
        ["bench", "--duration", "900s", "--repeats", "20"],  # over the samples cap
        ["bench", "--repeats", "1000000000"],
        ["bench", "--experiment", "output-driven", "--gains", "K1=1e9,B1=0,K2=0,B2=0"]],
    "identify": [["identify", "@folder"], ["identify", "@clamped", "@clamped"],
                 ["identify", "@clamped", "@free", "@output", "--out", "ident.toml",
                  "--plot", "fit.png"]],
    "new": [["new", "--rotor-inertia", "1e300kg m^2", "--gear-ratio", "1e300",
             "--motor-damping", "0", "--spring-rate", "1e-300", "--link-inertia", "1:1e300",
             "--out", "new.toml"]],
}


def _campaign_test(command: str):
    from hypothesis import example

    @campaign(CAMPAIGN_EXAMPLES[command])
    @given(case=command_lines(command))
    def test(capsys, tmp_path_factory, export_result, request, case):
        argv, default_limit = case
        records = request.getfixturevalue("bench_records") if command == "identify" else None
        capsys.readouterr()  # the fixture's own bench call
        run_campaign_case(capsys, tmp_path_factory, command, argv, default_limit,
                          export_result, records)

    for argv in EXTREMES.get(command, []):
        test = example(case=(argv, False))(test)

    test.__name__ = f"test_campaign_{command}"
    test.__doc__ = f"synth {command}: every option, singly and combined, extreme values."
    # CI runs every campaign; the fast tier keeps the ones that take under a second here
    return test if command in ("new", "export") else pytest.mark.slow(test)


@pytest.fixture(scope="module")
def export_result(tmp_path_factory, result_json):
    path = tmp_path_factory.mktemp("export") / "result.json"
    path.write_text(result_json)
    return str(path)


@pytest.fixture(scope="session")
def bench_records(tmp_path_factory) -> dict:
    """Records for the identify campaign, written once by ``synth bench``: clamped and free
    (2 kHz, 2 s), output-driven with the bundled problem's gains (4 kHz, 1 s: another rate),
    and files that are not records."""
    folder = tmp_path_factory.mktemp("bench")
    assert main(["bench", "--experiment", "clamped,free", "--duration", "2s",
                 "--out", str(folder / "records")]) == 0
    assert main(["bench", "--experiment", "output-driven", "--duration", "1s",  # at 2 kHz
                 "--sample-rate", "4kHz", "--out", str(folder / "records")]) == 0  # unstable
    (folder / "empty.csv").write_text("")
    return {"clamped": str(folder / "records" / "clamped-01.csv"),
            "free": str(folder / "records" / "free-01.csv"),
            "output": str(folder / "records" / "output-driven-01.csv"),
            "missing": str(folder / "missing.csv"), "empty": str(folder / "empty.csv"),
            "problem": str(bundled_problem_path()), "folder": str(folder)}


for _command in CAMPAIGN_EXAMPLES:
    globals()[f"test_campaign_{_command}"] = _campaign_test(_command)


# ------------------------------------------------------------------ robust x digital

uncertain_items = st.lists(st.one_of(
    st.builds(lambda p: f"Jj=±{p!r}%", st.floats(-5.0, 120.0)),
    st.builds(lambda p: f"Ks=±{p!r}%", st.floats(0.0, 60.0)),
    st.builds(lambda p: f"Jm=±{p!r}%", st.floats(0.0, 30.0)),
    st.builds(lambda lo, hi: f"delay={lo!r}ms:{hi!r}ms", st.floats(-0.5, 0.2),
              st.floats(0.0, 5.0)),
    st.builds(lambda lo, hi: f"filter={lo!r}Hz:{hi!r}Hz", st.floats(1.0, 300.0),
              st.floats(300.0, 5e4))), min_size=1, max_size=3)


@pytest.mark.slow
@campaign(10)
@given(plant=plants, gain=gains, rate=st.one_of(magnitude(0.1, 1e7), st.sampled_from([1e3, 2e3])),
       compute=st.floats(0.0, 3.0), items=uncertain_items, cutoff=filters,
       velocity=st.sampled_from([None, "backward", "tustin", "filtered"]),
       workers=st.sampled_from([None, "1", "2"]))
def test_verify_uncertain_with_sample_rate(capsys, workdir, plant, gain, rate, compute, items,
                                           cutoff, velocity, workers):
    """``synth verify --uncertain ... --sample-rate ...`` (the robust digital verdict beside
    the continuous one) on the whole input space: exit 0/1 with both robust verdicts in the
    JSON and the exit code their conjunction, or one line and exit 2, within the limit."""
    path = workdir / "robust_digital.toml"
    path.write_text(problem_text(plant))
    argv = ["verify", str(path), "--json", "--time-limit", f"{TIME_LIMIT_S}s",
            "--gains", ",".join(f"{n}={v!r}" for n, v in zip(("K1", "B1", "K2", "B2"), gain,
                                                              strict=True)),
            f"--sample-rate={rate!r}Hz", f"--compute-delay={compute!r}",
            "--filter", "none" if cutoff is None else f"{cutoff!r}rad/s"]
    if velocity is not None:
        argv += ["--velocity", velocity]
    if workers is not None:  # the certificate's cells in this process or a pool (the default)
        argv += ["--workers", workers]
    for item in items:
        argv += ["--uncertain", item]
    code, out, err, _ = run_cli(capsys, argv)
    if code == 1 and not out:  # the time limit ended the run before any verdict
        assert err.count("\n") == 1 and "time limit" in err, (argv, err)
    elif code in (0, 1):
        data = json.loads(out)
        digital = data["robust_digital"]
        assert digital["status"] in ("verified", "not verified", "inconclusive")
        assert digital["domain"] == "digital"
        both = (data["verified"] and data["digital"]["verified"] and data["robust"]["verified"]
                and digital["verified"])
        assert (code == 0) is bool(both)


@campaign(40)
@given(coefficients=st.lists(st.floats(-1e6, 1e6), min_size=1, max_size=6),
       denominator=st.lists(st.floats(-1e6, 1e6), min_size=1, max_size=6),
       jj=st.one_of(st.none(), st.floats(-1.0, 10.0)))
def test_fuzz_plant_models_end_in_a_plant_or_one_line(coefficients, denominator, jj):
    """Any SISO model: a Plant whose clamped-joint response is the model's, or one-line
    InputError (python-control's own constructor may refuse first: not our input)."""
    import control
    import numpy as np

    from synth.outputs.lti import plant_from_lti

    try:
        model = control.tf(coefficients, denominator)
    except (ValueError, ZeroDivisionError, np.linalg.LinAlgError):
        return
    try:
        read = plant_from_lti(model, jj)
    except InputError as err:
        assert "\n" not in str(err)
        return
    s = 0.7j * math.sqrt(read.Ks / read.Jm)
    expected = complex(np.ravel(model(s))[0])
    assert abs(1 / (read.Jm * s * s + read.Bm * s + read.Ks) - expected) <= 1e-6 * abs(expected)


@campaign(80)
@given(text=st.one_of(
    st.text(max_size=60),
    st.builds(lambda kind, items: ",".join([kind, *items]),
              st.sampled_from(["move", "sine", "MOVE", "jump", ""]),
              st.lists(st.builds(lambda k, v: f"{k}={v}",
                                 st.sampled_from(["amplitude", "duration", "frequency",
                                                  "start", "x"]),
                                 st.sampled_from(["0.5rad", "-1", "2Hz", "1s", "nan", "1e999",
                                                  "0", "3deg", "-2s", ""])),
                       max_size=4))))
def test_fuzz_trajectories_parse_or_refuse_in_one_line(text):
    """``--trajectory`` text: a Trajectory whose derivatives are finite, or one line."""
    from synth.outputs.trajectory import parse_trajectory

    try:
        trajectory = parse_trajectory(text)
    except InputError as err:
        assert "\n" not in str(err)
        return
    for t in (0.0, trajectory.start_s + 0.3 * min(trajectory.rate, 1.0), 5.0):
        assert all(math.isfinite(v) for v in trajectory.derivatives(t))


# ------------------------------------------------------------------ bench records (issue 18)

RECORD_VALUES = ["nan", "inf", "-inf", "1e400", "", "x", "0x10", "1,2", "--1", "1e-320", "0"]


@st.composite
def malformed_records(draw) -> str:
    """A valid bench record (synth.core.records) with one thing broken."""
    import numpy as np

    n = draw(st.integers(0, 300))
    t = np.arange(n) / 1000.0
    rng = np.random.default_rng(draw(st.integers(0, 1000)))
    rows = [f"{a:.17g},{b:.17g},{c:.17g},{d:.17g}" for a, b, c, d in zip(
        t, rng.standard_normal(n), rng.standard_normal(n), rng.standard_normal(n),
        strict=True)]
    header = ["# experiment: " + draw(st.sampled_from(["clamped", "free", "output-driven",
                                                       "clampd", ""])),
              "# K1: " + draw(st.sampled_from(["0", "1e3", "nan", "x"]))]
    names = draw(st.sampled_from(["t_s,tau_m_nm,th_m_rad,th_s_rad",
                                  "t_s,tau_m_nm,th_m_rads,th_s_rad", "t_s,tau_m_nm,th_m_rad",
                                  "t_s,t_s,th_m_rad,th_s_rad", ""]))
    kind = draw(st.sampled_from(["value", "row", "swap", "none", "text"]))
    if kind == "value" and rows:
        i = draw(st.integers(0, len(rows) - 1))
        parts = rows[i].split(",")
        parts[draw(st.integers(0, 3))] = draw(st.sampled_from(RECORD_VALUES))
        rows[i] = ",".join(parts)
    elif kind == "row" and rows:
        rows.insert(draw(st.integers(0, len(rows))), draw(st.sampled_from(["1,2", "", "#", ","])))
    elif kind == "swap" and len(rows) > 2:
        rows[0], rows[1] = rows[1], rows[0]
    elif kind == "text":
        return draw(st.text(max_size=200))
    return "\n".join([*header, names, *rows]) + "\n"


@campaign(80)
@given(text=malformed_records(), second=st.sampled_from(["clamped", "free"]))
def test_malformed_bench_records(capsys, workdir, text, second):
    """synth identify on broken records: exit 2 with one line (or 0/1), never a traceback."""
    path = workdir / "bad_record.csv"
    path.write_bytes(text.encode("utf-8", "surrogatepass"))
    other = workdir / "other_record.csv"
    if not other.exists():
        from synth.core.model import Plant
        from synth.core.records import record_text
        from synth.outputs.bench import BenchSettings, experiment

        columns = experiment(Plant(0.44, 17.9, 1180.0, 0.29), "free", BenchSettings(
            duration_s=2.0))
        other.write_text(record_text(columns, "free"))
    run_cli(capsys, ["identify", str(path), str(other)], limit_s=30.0)


# ------------------------------------------------------------------ robot files (synth robot)

ROBOT = """name = "fuzz"
controller = "fuzz_controller"
cells = 1
target_loss = "5%"
[design]
delay_s = 1.0e-4
[requirements]
psi_rad = 0.3
phase_margin_deg = 30.0
[uncertainty]
delay_s = [0.9e-4, 1.1e-4]

[[joint]]
name = "knee"
problem = "valkyrie"
jj_range_kg_m2 = [0.25, 0.3]

[[joint]]
name = "ankle"
jj_range_kg_m2 = [0.1, 0.12]
cells = 2
[joint.plant]
Jm_kg_m2 = 0.3
Bm_nm_s_per_rad = 12.0
Ks_nm_per_rad = 800.0
[joint.uncertainty]
Ks_nm_per_rad = "±5%"
[joint.requirements]
psi_rad = 0.25
"""


# for the command line: no target_loss and no delay box, whose time-limit overrun belongs
# to the schedule synthesis (it keeps splitting cells after the deadline)
ROBOT_CLI = ROBOT.replace('target_loss = "5%"\n', "").replace(
    "[uncertainty]\ndelay_s = [0.9e-4, 1.1e-4]\n", "")


@st.composite
def malformed_robots(draw, base: str = ROBOT) -> str:
    ROBOT = base
    kind = draw(st.sampled_from(["truncate", "value", "duplicate", "unicode", "bytes",
                                 "table", "joint"]))
    if kind == "truncate":
        return ROBOT[: draw(st.integers(0, len(ROBOT)))]
    if kind == "value":
        lines = ROBOT.splitlines()
        index = draw(st.sampled_from([i for i, line in enumerate(lines) if " = " in line]))
        key = lines[index].split(" = ")[0]
        value = draw(st.one_of(st.sampled_from(TOML_VALUES), st.sampled_from(
            ["[0.3, 0.25]", "[0.3, 0.3]", "[-1, 1]", "[0, 0.1]", "[1e-300, 1e300]", '"±10%"',
             '"knee"', '"../x.toml"', '"valkyrie.json"', "[[1, 2]]", "0", "65", "1e-9"])))
        lines[index] = f"{key} = {value}"
        return "\n".join(lines) + "\n"
    if kind == "duplicate":
        return ROBOT.replace('name = "ankle"', draw(st.sampled_from(
            ['name = "knee"', 'name = "ankle"\nname = "x"', 'name = "Knee"'])))
    if kind == "unicode":
        text = draw(st.text(min_size=1, max_size=20))
        return ROBOT.replace('name = "fuzz"', f"name = {json.dumps(text)}").replace(
            'name = "knee"', f"name = {json.dumps(text)}")
    if kind == "table":
        return ROBOT.replace(draw(st.sampled_from(["[[joint]]", "[joint.plant]", "[design]",
                                                  "[joint.uncertainty]", "[uncertainty]"])),
                             draw(st.sampled_from(["[joint]", "[[joint.plant]]", "", "[]",
                                                   "[joint.gains]", "[[design]]"])))
    if kind == "joint":  # an extra entry
        return ROBOT + draw(st.sampled_from([
            '[[joint]]\nname = "hip"\n', '[[joint]]\nname = "hip"\nproblem = "nowhere.toml"\n'
            'jj_range_kg_m2 = [0.1, 0.2]\n', '[[joint]]\nname = "hip"\nproblem = "valkyrie"\n'
            '[joint.uncertainty]\nJj_kg_m2 = "±10%"\n', "[[joint]]\n",
            '[[joint]]\nname = "hip"\nproblem = "valkyrie"\njj_range_kg_m2 = [0.2, 0.3]\n'
            '[joint.uncertainty]\nJj_kg_m2 = [0.2, 0.4]\n']))
    return draw(st.binary(max_size=200)).decode("latin-1")


@pytest.mark.slow
@campaign(150)
@given(text=malformed_robots())
def test_malformed_robot_files_parse_or_refuse_in_one_line(workdir, text):
    """The robot-file parser on its own (fast): a Robot or one InputError line."""
    from synth.core.robot import load_robot

    path = workdir / "robot.toml"
    path.write_bytes(text.encode("utf-8", "surrogatepass"))
    try:
        robot = load_robot(path)
    except InputError as err:
        assert "\n" not in str(err) and str(err).strip()
    else:
        assert robot.joints and len({j.name for j in robot.joints}) == len(robot.joints)
        for joint in robot.joints:
            low, high = joint.jj_range
            assert 0 < low < high and low <= joint.problem.plant.Jj <= high
            assert "Jj" not in joint.box.ranges


@pytest.mark.slow
@campaign(40)
@given(text=malformed_robots(ROBOT_CLI))
def test_malformed_robot_files_on_the_command_line(capsys, workdir, text):
    """``synth robot`` on malformed robot files: exit 0/1/2, never a traceback; a file that
    parses starts scheduling and stops at the time limit (exit 1)."""
    path = workdir / "robot.toml"
    path.write_bytes(text.encode("utf-8", "surrogatepass"))
    build = workdir / "build"
    run_cli(capsys, ["robot", str(path), "--out", str(build), "--workers", "1",
                     "--time-limit", "3"])


@campaign(80)
@given(text=st.one_of(
    st.text(max_size=40),
    st.builds(lambda name, low, high: f"{name}={low}:{high}",
              st.sampled_from(["Jj", "jj", "Ks", "Jm", "Bm", "delay", "filter", "J", ""]),
              st.sampled_from(["0.15", "0", "-1", "1e-300", "1e300", "nan", "inf", "", "a",
                               "0.15kg", "1ms"]),
              st.sampled_from(["1.2", "0.15", "1e999", "-0", "", "2Hz", "±10%"])),
    st.builds(lambda name, p: f"{name}=±{p}%", st.sampled_from(["Jj", "Ks", "delay"]),
              st.sampled_from(["10", "99.9", "100", "0", "-5", "1e3"]))))
def test_fuzz_pose_schedule_over_parses_or_refuses_in_one_line(capsys, text):
    """``synth schedule --over`` text: a range 0 < LO < HI of a plant parameter, or one
    line, exit 2 (the bad --target-loss after it stops every valid range before a solve)."""
    from synth.cli import parse_over
    from synth.core.problem import load_problem

    problem = load_problem()
    try:
        name, low, high = parse_over(text, problem.plant, problem.design)
    except InputError as err:
        assert "\n" not in str(err)
    else:
        assert name in ("Jm", "Bm", "Ks", "Jj") and 0 < low < high < math.inf
    code, _, err, _ = run_cli(capsys, ["schedule", "--over", text, "--target-loss", "200%"])
    assert code == 2 and err.startswith("synth: "), (text, err)
