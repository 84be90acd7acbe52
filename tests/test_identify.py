"""Identification from bench records (issue 18; paper Sec. VI-A, Fig. 5; docs/theory.md §13):
the record format, the test bench, ``synth identify``, ``synth new`` and ``verify --measured``."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from synth.analysis.identify import PARAMETERS, frequency_responses, identify, pulse_response
from synth.cli import main
from synth.core.errors import InputError
from synth.core.model import Gains, Plant
from synth.core.problem import load_problem
from synth.core.records import parse_record, record_text
from synth.outputs.bench import BenchSettings, experiment, write_experiments

TABLE1 = Plant(0.44, 17.9, 1180.0, 0.29)
SMALL = Plant(0.05, 2.0, 350.0, 0.06)
LARGE = Plant(4.0, 150.0, 15000.0, 3.0)  # a hip-sized actuator (our choice)
GAINS = Gains(69480.0, 1387.0, -41690.0, -1183.0)


def _records(plant, kinds=("clamped", "free"), repeats=2, **settings):
    out = []
    for kind in kinds:
        for i in range(repeats):
            s = BenchSettings(**{"seed": 17 * i + len(kind), **settings})
            cols = experiment(plant, kind, s)
            out.append(parse_record(record_text(cols, kind, (s.gains or Gains(0, 0, 0, 0))
                                                .as_dict()), f"{kind}-{i}.csv"))
    return out


def _truth(plant, delay):
    return {"Jm": plant.Jm, "Bm": plant.Bm, "Ks": plant.Ks, "Jj": plant.Jj, "delay": delay}


def _one_line_exit_2(capsys, argv, *fragments):
    code = main(argv)
    _, err = capsys.readouterr()
    assert code == 2, err
    assert err.count("\n") == 1 and err.startswith("synth: "), err
    for fragment in fragments:
        assert fragment in err, err
    return err


# ------------------------------------------------------------------ the sampled model


def test_pulse_response_matches_the_hold_formula_at_low_frequency():
    """docs/theory.md §13 check: below fs/10 the exact pulse transfer function is the
    continuous model times e^{-jw Ts/2} sinc(w Ts/2) (aliasing aside) to within 1 %."""
    fs, T = 2000.0, 1.3e-4
    f = np.linspace(2, 150, 40)
    m, s = pulse_response(TABLE1, "clamped", T, fs, f)
    w = 2 * np.pi * f
    sj = 1j * w
    Ts = 1 / fs
    approx = (np.exp(-sj * T) * np.exp(-sj * Ts / 2) * np.sinc(w * Ts / 2 / np.pi)
              / (TABLE1.Jm * sj**2 + TABLE1.Bm * sj + TABLE1.Ks))
    assert np.max(np.abs(m / approx - 1)) < 0.01
    assert np.max(np.abs(np.angle(m / approx))) < 2e-3
    np.testing.assert_allclose(s, -m, rtol=1e-12)  # clamped: th_s = -th_m


@pytest.mark.parametrize("kind", ["clamped", "free"])
@pytest.mark.parametrize("plant", [TABLE1, SMALL, LARGE, Plant(0.44, 45.6, 1180.0, 0.29)],
                         ids=["table1", "small", "large", "near-critical"])
def test_modal_pulse_response_matches_the_direct_solve(plant, kind):
    """The modal evaluation (one eigendecomposition) agrees with a linear solve per
    frequency, fractional delay included (near-critical: Bm near 2 sqrt(Jm Ks))."""
    f = np.geomspace(0.05, 999.0, 300)
    fast = pulse_response(plant, kind, 6.3e-4, 2000.0, f)
    slow = pulse_response(plant, kind, 6.3e-4, 2000.0, f, modal=False)
    for a, b in zip(fast, slow, strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-8, atol=1e-12 * np.max(np.abs(b)))


def test_free_ratio_is_independent_of_motor_and_delay():
    """Free joint: th_s/th_m = -Jj s^2/(Jj s^2 + Ks) sampled (docs/theory.md §13)."""
    f = np.linspace(1, 60, 30)
    m1, s1 = pulse_response(TABLE1, "free", 1e-4, 2000.0, f)
    m2, s2 = pulse_response(Plant(0.9, 40.0, 1180.0, 0.29), "free", 7e-4, 2000.0, f)
    np.testing.assert_allclose(s1 / m1, s2 / m2, rtol=1e-6)


# ------------------------------------------------------------------ round trips


@pytest.mark.slow
@pytest.mark.parametrize("plant", [TABLE1, SMALL, LARGE], ids=["table1", "small", "large"])
def test_round_trip_within_one_percent_at_40_db(plant):
    delay = 6e-4  # 1.2 samples at 2 kHz: the fractional split is exercised
    result = identify(_records(plant, delay_s=delay, snr_db=40.0))
    truth = _truth(plant, delay)
    for name in PARAMETERS:
        assert abs(result.estimates[name] / truth[name] - 1) < 0.01, (name, result.estimates)
    assert 0.5 < result.reduced_chi2 < 2.0  # the weights describe the noise


@pytest.mark.slow
def test_indirect_estimate_under_feedback():
    """Clamped and free tests with a motor position loop running on noisy, quantised
    angles: with r logged the indirect estimate identifies the plant (docs/theory.md §13)."""
    loop = Gains(0.3 * TABLE1.Ks, 5.0, 0.0, 0.0)
    records = _records(TABLE1, repeats=1, gains=loop, duration_s=10.0, snr_db=40.0)
    result = identify(records)
    for name in ("Jm", "Bm", "Ks", "Jj"):
        assert abs(result.estimates[name] / getattr(TABLE1, name) - 1) < 0.01, result.estimates
    # the same data without r: the direct estimate is flagged
    bare = [parse_record(record_text({k: v for k, v in r.columns.items() if k != "r"}, r.kind,
                                     r.gains), r.source) for r in records]
    assert any("without an 'r' column" in w for w in identify(bare).warnings)


@pytest.mark.slow
def test_friction_warns_and_the_box_holds_or_the_warning_says_so():
    records = _records(TABLE1, repeats=2, coulomb_nm=2.0, duration_s=10.0, snr_db=40.0)
    result = identify(records)
    truth = _truth(TABLE1, 1e-4)
    inside = all(lo <= truth[n] <= hi for n, (lo, hi) in result.box.items())
    flagged = [w for w in result.warnings if "Coulomb friction" in w]
    assert flagged, result.warnings
    assert inside or any("may not contain the true parameters" in w for w in flagged)
    assert not inside  # at 2 Nm the linear Bm is far off: the warning is what saves the user
    # the same bench without friction raises no such warning
    clean = identify(_records(TABLE1, repeats=2, duration_s=10.0, snr_db=40.0))
    assert not any("Coulomb" in w or "structured" in w for w in clean.warnings)


@pytest.mark.slow  # one identification of 4 records: about 1 s
def test_a_parameter_the_data_do_not_determine_is_named():
    """A joint inertia far beyond what the free test reveals (its antiresonance
    sqrt(Ks/Jj) = 0.24 Hz, below the 5-100 Hz excitation: th_s/th_m is -1 there whatever Jj
    is) gets the near-singular-Jacobian warning; the motor parameters, seen in the clamped
    test, do not."""
    records = _records(Plant(0.44, 17.9, 1180.0, 500.0), duration_s=4.0, snr_db=30.0,
                       band_hz=(5.0, 100.0))
    result = identify(records)
    flagged = [w for w in result.warnings if "is not determined by the data" in w]
    assert len(flagged) == 1 and flagged[0].startswith("Jj is not determined by the data: "
                                                       "relative standard error ")
    assert "(near-singular Jacobian)" in flagged[0]
    assert result.standard_errors["Jj"] > 0.2 * result.estimates["Jj"]
    for name in ("Jm", "Bm", "Ks"):
        assert result.standard_errors[name] < 0.05 * result.estimates[name]


@pytest.mark.slow  # one identification of 4 records: about 1 s
def test_residual_structure_the_linear_model_does_not_explain_is_flagged():
    """An unmodelled first-order 150 Hz lag on the spring encoder: the exact linear model
    cannot follow it, the residuals correlate along frequency and exceed the noise, and each
    affected pair is flagged; the same records without the lag are not."""
    from scipy.signal import butter, lfilter

    clean = _records(TABLE1, duration_s=4.0, snr_db=40.0)
    b, a = butter(1, 150.0 / 1000.0)  # 150 Hz at 2 kHz
    lagged = []
    for record in clean:
        columns = dict(record.columns)
        columns["th_s_rad"] = lfilter(b, a, columns["th_s_rad"])
        lagged.append(parse_record(record_text(columns, record.kind, record.gains),
                                   record.source))
    flagged = [w for w in identify(lagged).warnings if "residuals are structured" in w]
    assert {w.split(":")[0] for w in flagged} >= {"clamped th_s/tau_m", "free th_s/tau_m"}
    assert all("the linear model does not explain the data" in w
               and "the box may not contain the true parameters" in w for w in flagged)
    assert not any("structured" in w for w in identify(clean).warnings)


@pytest.mark.slow
def test_problem_file_loads_and_states_its_box(tmp_path):
    folder = tmp_path / "records"
    paths = []
    for kind in ("clamped", "free"):
        paths += write_experiments(TABLE1, kind, folder, 1, BenchSettings(duration_s=8.0))
    out = tmp_path / "act.toml"
    assert main(["identify", *map(str, paths), "--out", str(out), "--plot",
                 str(tmp_path / "fit.png")]) == 0
    problem = load_problem(out)
    assert problem.digital["sample_rate_hz"] == 2000.0
    assert problem.uncertainty is not None
    assert set(problem.uncertainty.names) == {"Jm", "Bm", "Ks", "Jj", "delay"}
    text = out.read_text()
    assert "95% box" in text and "Largest correlations" in text
    assert (tmp_path / "fit.png").stat().st_size > 10_000
    cont = tmp_path / "cont.toml"
    assert main(["identify", *map(str, paths), "--out", str(cont), "--design",
                 "continuous"]) == 0
    continuous = load_problem(cont)
    assert continuous.digital is None
    # the hold is Ts/2 of equivalent delay: not folded into the identified T
    assert continuous.design.delay_s == pytest.approx(problem.design.delay_s + 0.25e-3)


# ------------------------------------------------------------------ synth new


def test_new_reflects_through_the_gear_ratio(tmp_path, capsys):
    out = tmp_path / "new.toml"
    assert main(["new", "--rotor-inertia", "32g cm^2", "--gear-ratio", "160",
                 "--motor-damping", "0.7mNm s/rad", "--spring-rate", "1180Nm/rad",
                 "--link-inertia", "0.15:0.6kg m^2", "--controller-rate", "2kHz",
                 "--out", str(out)]) == 0
    problem = load_problem(out)
    # by hand: 32 g cm^2 = 3.2e-6 kg m^2; 160^2 = 25600
    assert problem.plant.Jm == pytest.approx(25600 * 3.2e-6, rel=1e-12)  # 0.08192
    assert problem.plant.Bm == pytest.approx(25600 * 0.7e-3, rel=1e-12)  # 17.92
    assert problem.plant.Ks == 1180.0
    assert problem.plant.Jj == pytest.approx(0.375)
    assert problem.uncertainty.ranges["Jj"] == (0.15, 0.6)
    assert problem.digital["sample_rate_hz"] == 2000.0
    text = out.read_text()
    assert "Jm = N^2 J_rotor" in text and "Bm = N^2 b_motor" in text
    _one_line_exit_2(capsys, ["new", "--rotor-inertia", "1kg", "--gear-ratio", "10",
                              "--motor-damping", "0", "--spring-rate", "1", "--link-inertia",
                              "1", "--out", str(tmp_path / "x.toml")], "unknown unit")


# ------------------------------------------------------------------ bad input


def _write(path: Path, text: str) -> str:
    path.write_text(text)
    return str(path)


@pytest.fixture(scope="module")
def good_text():
    cols = experiment(TABLE1, "clamped", BenchSettings(duration_s=4.0))
    return record_text(cols, "clamped")


def test_record_round_trip(good_text):
    record = parse_record(good_text, "r.csv")
    assert record.kind == "clamped" and record.sample_rate_hz == pytest.approx(2000.0)
    assert set(record.columns) == {"t_s", "tau_m_nm", "th_m_rad", "th_s_rad", "tau_j_nm", "r"}


def test_the_fast_reader_reads_what_numpy_reads(good_text):
    """pandas' reader (when installed) gives the same float64 values as numpy's, bit for
    bit, and declines (None) rows it cannot read cleanly, leaving the message to numpy's."""
    from synth.core import records

    pytest.importorskip("pandas")
    lines = good_text.splitlines()
    header = next(i for i, line in enumerate(lines) if line.startswith("t_s"))
    rows = lines[header + 1:]
    width = rows[0].count(",") + 1
    fast = records._fast_numbers("\n".join(rows) + "\n", width)
    assert fast is not None
    assert np.array_equal(fast, records._numpy_numbers(rows, width, "r.csv"))
    for bad in ("nan," + rows[3].split(",", 1)[1], rows[3] + ",1", rows[3].rsplit(",", 1)[0],
                rows[3].replace(",", ",x", 1)):
        body = "\n".join(rows[:3] + [bad] + rows[4:])
        assert records._fast_numbers(body, width) is None, bad
    assert records._fast_numbers("", width) is None


def test_bad_records_are_one_line_exit_2(tmp_path, capsys, good_text):
    lines = good_text.splitlines()
    header_index = next(i for i, line in enumerate(lines) if line.startswith("t_s"))

    def variant(name, change):
        copy = list(lines)
        change(copy)
        return _write(tmp_path / f"{name}.csv", "\n".join(copy) + "\n")

    misspelt = variant("misspelt", lambda c: c.__setitem__(
        header_index, c[header_index].replace("th_m_rad", "th_m_rads")))
    _one_line_exit_2(capsys, ["identify", misspelt], "did you mean 'th_m_rad'")
    missing = variant("missing", lambda c: c.__setitem__(
        header_index, c[header_index].replace("th_s_rad", "tau_j_nm_x")))
    _one_line_exit_2(capsys, ["identify", missing], "did you mean")

    def nan(c):
        c[header_index + 5] = "nan," + c[header_index + 5].split(",", 1)[1]
    _one_line_exit_2(capsys, ["identify", variant("nan", nan)], "must be finite")

    def inf(c):
        parts = c[header_index + 9].split(",")
        parts[2] = "inf"
        c[header_index + 9] = ",".join(parts)
    _one_line_exit_2(capsys, ["identify", variant("inf", inf)], "must be finite")

    def backwards(c):
        c[header_index + 3], c[header_index + 4] = c[header_index + 4], c[header_index + 3]
    _one_line_exit_2(capsys, ["identify", variant("back", backwards)], "time not increasing")

    def jitter(c):
        parts = c[header_index + 20].split(",")
        parts[0] = repr(float(parts[0]) + 1e-4)
        c[header_index + 20] = ",".join(parts)
    _one_line_exit_2(capsys, ["identify", variant("jitter", jitter)], "non-uniform sampling",
                     "tolerance")
    kind = variant("kind", lambda c: c.__setitem__(0, "# experiment: clampd"))
    _one_line_exit_2(capsys, ["identify", kind], "did you mean 'clamped'")


def test_identifiability_errors(tmp_path, capsys):
    n = 4000
    t = np.arange(n) / 2000.0
    flat = {"t_s": t, "tau_m_nm": np.full(n, 3.0), "th_m_rad": np.sin(t), "th_s_rad": np.cos(t)}
    lacking = {k: v for k, v in flat.items() if k != "th_s_rad"}
    _one_line_exit_2(capsys, ["identify", _write(tmp_path / "lack.csv", record_text(
        lacking, "clamped"))], "missing column 'th_s_rad'")
    path = _write(tmp_path / "flat.csv", record_text(flat, "clamped"))
    free = _write(tmp_path / "free.csv", record_text(flat, "free"))
    _one_line_exit_2(capsys, ["identify", path, free], "not identifiable", "constant")
    clamped_only = write_experiments(TABLE1, "clamped", tmp_path / "c", 1,
                                     BenchSettings(duration_s=4.0))
    _one_line_exit_2(capsys, ["identify", *map(str, clamped_only)], "Jj is not determined",
                     "add a 'free' experiment")
    slow = BenchSettings(duration_s=2.0, band_hz=(0.5, 1.0))
    short = write_experiments(TABLE1, "clamped", tmp_path / "s", 1, slow)
    short += write_experiments(TABLE1, "free", tmp_path / "s", 1, slow)
    _one_line_exit_2(capsys, ["identify", *map(str, short)], "record too short")


def test_frequency_responses_mark_the_coherent_band():
    record = _records(TABLE1, kinds=("clamped",), repeats=1, duration_s=8.0,
                      band_hz=(1.0, 60.0))[0]
    responses = frequency_responses(record)
    pair = next(r for r in responses if r.pair == "th_m/tau_m")
    used = pair.freqs_hz[pair.used]
    step = pair.freqs_hz[1]  # a bin within one resolution of the band edge leaks in
    assert used.min() >= 1.0 - 2 * step and used.max() <= 60.0 + 2 * step  # Hann main lobe
    assert math.isclose(pair.sample_rate_hz, 2000.0)
    with pytest.raises(InputError):
        identify([record])


# ------------------------------------------------------------------ slow acceptance


@pytest.mark.slow
def test_coverage_of_the_95_percent_intervals():
    """Over 50 seeded noise realisations the 95 % intervals hold the truth in >= 90 % of
    runs, for each parameter (a coverage test of the standard errors). Measured: Jm 46,
    Bm 50, Ks 50, Jj 50, delay 50 of 50 (with Welch's estimate Bm held in 44: its
    resolution and leakage error biased Bm by about one standard error, docs/theory.md
    §13)."""
    delay = 6e-4
    truth = _truth(TABLE1, delay)
    hits = dict.fromkeys(PARAMETERS, 0)
    runs = 50
    for seed in range(runs):
        records = []
        for kind in ("clamped", "free"):
            for i in range(3):
                s = BenchSettings(seed=1000 * seed + 10 * i + len(kind), duration_s=8.0,
                                  delay_s=delay)
                records.append(parse_record(record_text(experiment(TABLE1, kind, s), kind),
                                            f"{kind}-{i}.csv"))
        box = identify(records).box
        for name in PARAMETERS:
            hits[name] += box[name][0] <= truth[name] <= box[name][1]
    assert all(count >= 0.9 * runs for count in hits.values()), hits


@pytest.mark.slow
def test_measured_psi_reproduces_the_model(tmp_path, capsys):
    """Output-driven records with the Table I gains running (4 kHz firmware: at 2 kHz the
    digital denominator loop is unstable): the measured ψ matches the model's ψ needed over
    the same band within the repeats' spread (Fig. 5 d)."""
    import json

    settings = BenchSettings(sample_rate_hz=4000.0, duration_s=5.0, gains=GAINS)
    paths = write_experiments(TABLE1, "output-driven", tmp_path, 3, settings)
    code = main(["verify", "--sample-rate", "4kHz", "--compute-delay", "0", "--json",
                 "--measured", *map(str, paths), "--measured-plot",
                 str(tmp_path / "measured.png")])
    data = json.loads(capsys.readouterr().out)
    measured = data["measured"]
    assert measured["label"] == "measured"
    per_repeat = measured["per_repeat_psi_rad"]
    spread = max(measured["psi_spread_rad"], 1e-4)
    model = measured["model_psi_over_band_rad"]
    assert min(per_repeat) - 3 * spread <= model <= max(per_repeat) + 3 * spread, measured
    assert abs(measured["psi_needed_rad"] - model) <= 3 * spread, measured
    assert measured["psi_needed_rad"] < 0.3  # within the allowance: the exit code is the model's
    assert code == (0 if data["verified"] and data["digital"]["verified"] else 1)
    assert (tmp_path / "measured.png").stat().st_size > 10_000


@pytest.mark.slow
def test_pipeline_bench_identify_optimize_verify_export(tmp_path, capsys):
    """bench -> identify (its default: the firmware's sample rate in [design]) -> optimize on
    the file as written (robust digital synthesis over the written box) -> verify -> export;
    plants drawn from the box pass the plain digital verdict (verify_digital, independent of
    the box certificate). Many repeats at a high SNR keep the box small (a quick synthesis)."""
    import json

    from synth.analysis.digital import verify_digital
    from synth.analysis.robust_digital import member_sampled
    from synth.case import sampled_for

    for kind in ("clamped", "free"):
        assert main(["bench", "--experiment", kind, "--repeats", "6", "--duration", "8s",
                     "--snr", "60", "--out", str(tmp_path / "records"), "--seed", "5"]) == 0
    paths = sorted(map(str, (tmp_path / "records").glob("*.csv")))
    capsys.readouterr()
    problem_path = tmp_path / "actuator.toml"
    assert main(["identify", *paths, "--out", str(problem_path)]) == 0
    problem = load_problem(problem_path)
    assert problem.digital["sample_rate_hz"] == 2000.0
    assert problem.digital["compute_delay_samples"] == 0.0
    box = problem.uncertainty
    assert set(box.names) == {"Jm", "Bm", "Ks", "Jj", "delay"}
    truth = _truth(load_problem().plant, load_problem().design.delay_s)
    for name in ("Jm", "Bm", "Ks", "Jj"):  # the bench ran the bundled (Table I) plant
        assert abs(getattr(problem.plant, name) / truth[name] - 1) < 0.01
    result_path = tmp_path / "result.json"
    assert main(["optimize", str(problem_path), "--out", str(result_path)]) == 0
    result = json.loads(result_path.read_text())
    assert result["success"] and result["robust"]["verified"] is True
    digital = result["robust_digital"]
    assert digital["verified"] is True and digital["domain"] == "digital"
    assert digital["sampled_design"]["sample_rate_hz"] == 2000.0
    assert digital["sampled_design"]["compute_delay_samples"] == 0.0
    assert digital["uncertainty"] == result["robust"]["uncertainty"]
    assert digital["uncertainty"] == box.to_dict()  # the box identify wrote, unchanged
    capsys.readouterr()
    assert main(["verify", str(result_path), "--json", "--time-limit", "600s"]) == 0
    verdict = json.loads(capsys.readouterr().out)
    assert verdict["robust"]["verified"] is True
    assert verdict["robust_digital"]["verified"] is True
    g = result["gains"]
    gains = Gains(g["K1"], g["B1"], g["K2"], g["B2"])
    sampled = sampled_for(problem, problem.design)
    rng = np.random.default_rng(3)
    for unit in rng.random((20, len(box.names))):
        plant, design = box.model_at(box.from_unit(unit), problem.plant, problem.design)
        member = verify_digital(plant, gains, member_sampled(sampled, design),
                                problem.requirements)
        assert member.verified, (plant, design, [c.name for c in member.failed()])
    out = tmp_path / "gains.csv"
    assert main(["export", str(result_path), "--format", "csv", "--out", str(out)]) == 0
    assert out.read_text().strip()


def test_delay_at_its_bound_is_reported():
    """A plant without delay: the estimate sits at the search's lower bound, and says so."""
    result = identify(_records(TABLE1, repeats=1, duration_s=6.0, delay_s=0.0))
    assert result.estimates["delay"] < 3 * result.standard_errors["delay"]
    assert any("a bound of the search" in w for w in result.warnings), result.warnings
    low = result.estimates["delay"] - result.quantile * result.standard_errors["delay"]
    assert result.box["delay"][0] == pytest.approx(max(low, 0.0), abs=1e-12)  # never negative
