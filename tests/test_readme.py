"""The README's Python example ("From Python", included in docs/getting-started.md) is a
script that runs: it optimises, verifies at a perturbed plant and exports, as the page says
it does; and the README, a landing page, keeps the two commands and links to the pages."""

import re
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).parent.parent
README = ROOT / "README.md"
PAGE = ROOT / "docs" / "getting-started.md"


def python_section() -> str:
    text = README.read_text(encoding="utf-8")
    section = text.split("\n## From Python\n", 1)[1].split("\n## ", 1)[0]
    blocks = re.findall(r"```python\n(.*?)```", section, flags=re.S)
    assert len(blocks) == 1, "one script in the README's Python section"
    return blocks[0]


def test_the_readme_is_a_landing_page():
    """The two commands (install + the headline command; install + the tests, which
    .ci/run runs as written), one figure that exists, and links into the site that land
    on its pages."""
    text = README.read_text(encoding="utf-8")
    commands = re.findall(r"```sh\n(.*?)```", text, flags=re.S)
    assert [c.strip() for c in commands] == [
        "python3 -m venv .venv && . .venv/bin/activate && pip install . && "
        "synth optimize --psi 0.3 --delay 1ms",
        'python3 -m venv .venv && . .venv/bin/activate && pip install -e ".[test]" && '
        "python -m pytest"]
    assert commands[1].strip() in (ROOT / ".ci" / "run").read_text()
    figures = re.findall(r"!\[[^]]*\]\(([^)]+)\)", text)
    assert len(figures) == 1 and (ROOT / figures[0]).is_file()
    links = re.findall(r"\]\((docs/[^)#]+)(?:#[^)]*)?\)", text)
    assert len(set(links)) >= 15
    for link in links:
        assert (ROOT / link).is_file(), link
    assert len(text.split()) < 900  # a landing page, not the reference


def test_the_script_is_short():
    lines = [line for line in python_section().splitlines() if line.strip()]
    assert len(lines) <= 12


@pytest.mark.slow
def test_the_readme_script_runs_and_does_what_it_says(tmp_path):
    done = subprocess.run([sys.executable, "-c", python_section()], cwd=tmp_path,
                          capture_output=True, text=True, timeout=600, check=False)
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith("not verified"), done.stdout  # as the page says
    assert "design joint stable" in done.stdout
    table = yaml.safe_load((tmp_path / "gains.yaml").read_text(encoding="utf-8"))
    (design,) = table["designs"]
    assert design["verified"] is True and design["delay_s"] == 0.001
    assert design["stiffness_ratio"] > 1  # stiffer than the spring
