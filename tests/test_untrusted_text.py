"""Untrusted text from problem and result files must not break or inject into exported
files (issue 11): the C header compiles, YAML and CSV parse, JSON round-trips."""

from __future__ import annotations

import csv
import json
import shutil
import subprocess

import pytest
import yaml

from synth.analysis.verify import verify
from synth.cli import main
from synth.core.problem import load_problem

NAMES = [
    "evil */ int injected = 1; /*",
    "two\nlines\r\nand # a hash",
    'quotes " and \' and \\ backslash ??/',
    "unicode ψ ∞ 日本 \u2028 line separator \u0085 next line",
    "nul \x00 bell \x07 escape \x1b[31m",
    "# plant: Jm = 666\n#define SYNTH_DESIGN_COUNT 99",
    "lone surrogate \udc80 end",
]
COMPILER = shutil.which("cc") or shutil.which("gcc")


@pytest.fixture(scope="module")
def result_text():
    problem = load_problem()
    verdict = verify(problem.plant, problem.gains, problem.design, problem.requirements)
    return json.dumps({"problem_sha256": "*/ sha\n", "success": True, **verdict.to_dict()})


def _export(tmp_path, name: str, result_text: str, fmt: str) -> str:
    data = json.loads(result_text)
    data["problem"] = name
    source = tmp_path / "result.json"
    source.write_text(json.dumps(data), encoding="utf-8")
    out = tmp_path / f"gains.{fmt}"
    assert main(["export", str(source), "--format", fmt, "--out", str(out), "--force"]) == 0
    return out.read_text(encoding="utf-8")


@pytest.mark.parametrize("index", range(len(NAMES)))
def test_c_header_compiles_and_holds_one_design(tmp_path, result_text, index):
    if COMPILER is None:
        pytest.skip("no C compiler (apt-get install gcc)")
    text = _export(tmp_path, NAMES[index], result_text, "c-header")
    header = tmp_path / "gains.h"
    header.write_text(text, encoding="utf-8")
    program = tmp_path / "main.c"
    program.write_text('#include <stdio.h>\n#include "gains.h"\nint main(void) {\n'
                       '    printf("%d %d\\n", SYNTH_DESIGN_COUNT, synth_design(0)->verified);\n'
                       "    return 0;\n}\n")
    binary = tmp_path / "main"
    built = subprocess.run([COMPILER, "-std=c99", "-Wall", "-Wextra", "-pedantic", "-Werror",
                            "-o", str(binary), str(program)], capture_output=True, text=True,
                           check=False)
    assert built.returncode == 0, built.stderr
    ran = subprocess.run([str(binary)], capture_output=True, text=True, check=True)
    assert ran.stdout == "1 1\n"  # no injected definitions
    comment = text[: text.index("*/") + 2]
    assert comment.count("*/") == 1 and comment.isascii()


@pytest.mark.parametrize("index", range(len(NAMES)))
def test_csv_comment_lines_stay_comments(tmp_path, result_text, index):
    text = _export(tmp_path, NAMES[index], result_text, "csv")
    lines = text.split("\n")[:-1]
    comments = [line for line in lines if line.startswith("#")]
    # tool, problem, sha, plant, the readiness (Table I: robust, one line), the "no filter"
    # convention (two lines): nothing split or injected
    assert len(comments) == 7
    assert comments[4].startswith("# readiness of design 0: robust")
    rows = list(csv.DictReader(line for line in lines if not line.startswith("#")))
    assert len(rows) == 1 and float(rows[0]["K1_nm_per_rad"]) == 69480.0
    assert all(ch.isprintable() or ch == " " for line in lines for ch in line)


@pytest.mark.parametrize("index", range(len(NAMES)))
@pytest.mark.parametrize("fmt", ["yaml", "ros2-flat", "json"])
def test_yaml_and_json_parse_and_keep_the_name(tmp_path, result_text, index, fmt):
    text = _export(tmp_path, NAMES[index], result_text, fmt)
    data = json.loads(text) if fmt == "json" else yaml.safe_load(text)
    if fmt == "ros2-flat":
        params = data["sea_joint_controller"]["ros__parameters"]
        assert params["K1_nm_per_rad"] == [69480.0]
        return
    assert len(data["designs"]) == 1
    expected = NAMES[index].replace("\udc80", "\\udc80")  # a lone surrogate is escaped
    assert data["metadata"]["problem"] == expected


def test_problem_file_name_flows_into_a_result_and_export(tmp_path, capsys):
    """A hostile `name` in a TOML problem file, through verify --json and export."""
    from synth.core.problem import bundled_problem_path

    name = 'x */ #define BAD 1 /* \\n # ψ'
    text = bundled_problem_path().read_text().replace('name = "valkyrie"',
                                                      f"name = {json.dumps(name)}")
    problem = tmp_path / "p.toml"
    problem.write_text(text, encoding="utf-8")
    assert main(["verify", str(problem), "--json"]) == 0
    result = tmp_path / "result.json"
    result.write_text(capsys.readouterr().out, encoding="utf-8")
    assert json.loads(result.read_text())["problem"] == name
    header = tmp_path / "gains.h"
    assert main(["export", str(result), "--format", "c-header", "--out", str(header)]) == 0
    assert "#define BAD" not in header.read_text().split("*/")[1]
    if COMPILER is not None:
        built = subprocess.run([COMPILER, "-std=c99", "-Wall", "-Werror", "-fsyntax-only",
                                "-x", "c", str(header)], capture_output=True, text=True,
                               check=False)
        assert built.returncode == 0, built.stderr
