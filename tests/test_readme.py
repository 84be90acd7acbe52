"""The README's Python section is a script that runs: it optimises, verifies at a
perturbed plant and exports, as the README says it does."""

import re
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

README = Path(__file__).parent.parent / "README.md"


def python_section() -> str:
    text = README.read_text(encoding="utf-8")
    section = text.split("\n## Python\n", 1)[1].split("\n## ", 1)[0]
    blocks = re.findall(r"```python\n(.*?)```", section, flags=re.S)
    assert len(blocks) == 1, "one script in the README's Python section"
    return blocks[0]


def test_the_script_is_short():
    lines = [line for line in python_section().splitlines() if line.strip()]
    assert len(lines) <= 12


@pytest.mark.slow
def test_the_readme_script_runs_and_does_what_it_says(tmp_path):
    done = subprocess.run([sys.executable, "-c", python_section()], cwd=tmp_path,
                          capture_output=True, text=True, timeout=600, check=False)
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith("not verified"), done.stdout  # as the README says
    assert "design joint stable" in done.stdout
    table = yaml.safe_load((tmp_path / "gains.yaml").read_text(encoding="utf-8"))
    (design,) = table["designs"]
    assert design["verified"] is True and design["delay_s"] == 0.001
    assert design["stiffness_ratio"] > 1  # stiffer than the spring
