"""`synth export`: every format carries the same fields, the readiness grade in its header
(and a warning for a fragile design, on stderr too), one documented "no filter"; CSV
numbers rounded for people except the gains."""

import csv
import json
import re
import shutil
import subprocess

import pytest
import yaml
from test_readiness import NOMINAL, SMALL_BOX, WIDE_BOX, gains_text

from synth.cli import main
from synth.outputs.export import COLUMNS, GRADE, NO_FILTER

FORMATS = ("csv", "json", "yaml", "c-header", "ros2", "ros2-flat")


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    """``synth verify --json`` result files of the three acceptance designs."""
    folder = tmp_path_factory.mktemp("results")
    paths = {}
    for name, gains, extra in (("nominal", NOMINAL, []),
                               ("small_box", SMALL_BOX, ["--joint-margin", "0.1"]),
                               ("wide_box", WIDE_BOX, ["--joint-margin", "0.1"])):
        out = folder / f"{name}.json"
        code = subprocess.run(["synth", "verify", "--psi", "0.3", "--delay", "1ms", *extra,
                               "--gains", gains_text(gains), "--json"], capture_output=True,
                              text=True, check=False)
        assert code.returncode == 0, code.stderr
        out.write_text(code.stdout)
        paths[name] = out
    return paths


def export(result, fmt, tmp_path, capsys):
    out = tmp_path / f"gains.{fmt}"
    assert main(["export", str(result), "--format", fmt, "--out", str(out), "--force"]) == 0
    stdout, stderr = capsys.readouterr()
    return out.read_text(), stdout, stderr


def fields(text: str, fmt: str) -> dict:
    """The first design's fields as the file gives them."""
    if fmt == "csv":
        return next(csv.DictReader(line for line in text.splitlines() if not line.startswith("#")))
    if fmt in ("json", "yaml"):
        return (json.loads(text) if fmt == "json" else yaml.safe_load(text))["designs"][0]
    if fmt == "ros2-flat":
        params = yaml.safe_load(text)["sea_joint_controller"]["ros__parameters"]
        return {k: v[0] for k, v in params.items() if isinstance(v, list)}
    if fmt == "ros2":  # the ros2_control layout: the first joint's maps, by column name
        from synth.outputs.ros2_control import ROW_KEYS

        params = yaml.safe_load(text)["sea_joint_controller"]["ros__parameters"]
        joint = params["joints"][0]
        nested = {**params["gains"][joint], **params["verification"][joint]}
        return {ROW_KEYS[k]: v for k, v in nested.items() if k in ROW_KEYS}
    struct = text[text.index("typedef struct {"):text.index("} synth_design_t;")]
    names = re.findall(r"(?:double|int|const char \*)\s*(\w+);", struct)
    row = text[text.index("synth_designs[SYNTH_DESIGN_COUNT] = {"):].splitlines()[1]
    values = [v.strip() for v in re.sub(r"/\*[^*]*\*/", "", row).strip().strip("{},").split(", ")]
    return dict(zip(names, values, strict=True))


@pytest.mark.parametrize("design, grade, names", [
    ("nominal", "fragile", ("Jm", "delay")), ("small_box", "fragile", ("Jm", "delay")),
    ("wide_box", "marginal", ())])
@pytest.mark.parametrize("fmt", FORMATS)
def test_every_format_states_the_grade(results, design, grade, names, fmt, tmp_path, capsys):
    text, stdout, stderr = export(results[design], fmt, tmp_path, capsys)
    assert f"wrote {tmp_path / ('gains.' + fmt)}" in stdout and grade in stdout
    if grade == "fragile":
        assert "graded fragile" in stderr and stderr.count("\n") == 1
    else:
        assert stderr == ""
    if fmt == "json":  # no comments in JSON: the metadata says it
        metadata = json.loads(text)["metadata"]
        assert metadata["readiness"][0]["grade"] == grade
        header = " ".join(metadata["readiness"][0]["reasons"])
        assert ("warning" in metadata) == (grade == "fragile")
    else:
        header = text[:text.index("#ifndef")] if fmt == "c-header" else text
        header = " ".join(re.sub(r"^(#|/?\s?\*)\s*", "", line)
                          for line in header.splitlines() if line.startswith(("#", "/*", " *")))
        assert f"readiness of design 0: {grade}" in header
        assert ("WARNING: design(s) 0 graded fragile" in header) == (grade == "fragile")
    for name in names:
        assert f"{name}: every check holds only" in header
    assert fields(text, fmt)[GRADE].strip('"') == grade
    if fmt in ("json", "yaml"):
        data = json.loads(text) if fmt == "json" else yaml.safe_load(text)
        assert data["metadata"]["readiness"][0]["grade"] == grade


@pytest.mark.parametrize("fmt", FORMATS)
def test_same_fields_in_every_format(results, fmt, tmp_path, capsys):
    text, _, _ = export(results["small_box"], fmt, tmp_path, capsys)
    row = fields(text, fmt)
    for column in (*COLUMNS, GRADE):
        assert column in row, (fmt, column)
    data = json.loads(results["small_box"].read_text())
    disk = float(row["L3_disk"])
    zeta = float(row["joint_least_damping_ratio"])
    assert disk == pytest.approx(data["joint_loop"]["disk"], rel=1e-5)
    assert zeta == pytest.approx(data["stability"]["joint"]["least_damping_ratio"], rel=1e-5)
    assert float(row["K1_nm_per_rad"]) == data["gains"]["K1"]  # the gains exactly


@pytest.mark.parametrize("fmt", FORMATS)
def test_one_documented_no_filter(results, fmt, tmp_path, capsys):
    text, _, _ = export(results["nominal"], fmt, tmp_path, capsys)
    value = fields(text, fmt)["filter_cutoff_rad_s"]
    expected = {"csv": "", "json": None, "yaml": None, "c-header": "0.0"}
    if fmt in ("ros2", "ros2-flat"):
        assert value != value  # nan
        assert f"filter_cutoff_rad_s = {NO_FILTER['ros2']}" in text
    else:
        assert value == expected[fmt]
    if fmt in ("json", "yaml"):
        data = json.loads(text) if fmt == "json" else yaml.safe_load(text)
        assert data["metadata"]["no_filter"] == NO_FILTER
    elif not fmt.startswith("ros2"):
        assert NO_FILTER[fmt] in text


def test_csv_rounds_for_people_but_not_the_gains(results, tmp_path, capsys):
    text, _, _ = export(results["nominal"], "csv", tmp_path, capsys)
    row = fields(text, "csv")
    data = json.loads(results["nominal"].read_text())
    assert row["stiffness_ratio"] == f"{data['stiffness_ratio']:.6g}"
    assert len(row["stiffness_ratio"].replace(".", "")) <= 6
    for name, key in (("K1", "K1_nm_per_rad"), ("B2", "B2_nm_s_per_rad")):
        assert float(row[key]) == data["gains"][name]


def test_c_header_with_a_grade_compiles(results, tmp_path, capsys):
    if shutil.which("gcc") is None:
        pytest.skip("no C compiler")
    text, _, _ = export(results["nominal"], "c-header", tmp_path, capsys)
    check = subprocess.run(["gcc", "-std=c99", "-Wall", "-Wextra", "-Werror", "-fsyntax-only",
                            "-x", "c", "-"], input=text, capture_output=True, text=True,
                           check=False)
    assert check.returncode == 0, check.stderr
