"""The documentation against the code: every ``docs/theory.md §n`` reference lands on a
section of that document, the getting-started commands run and print what the pages
show, and the site's sample outputs are what synth prints today."""

import re
import shlex
from pathlib import Path

import pytest

from synth.cli import main

ROOT = Path(__file__).parent.parent
DOCS = ROOT / "docs"
THEORY = DOCS / "theory.md"
SAMPLES = DOCS / "samples"
CITATION = re.compile(r"docs/theory\.md §(\d+)([a-z])?")


def theory_sections() -> dict[int, str]:
    """``{n: text of section n}`` from the ``## n. Title`` headings of docs/theory.md."""
    text = THEORY.read_text()
    heads = list(re.finditer(r"^## (\d+)\. .*$", text, flags=re.MULTILINE))
    return {int(h.group(1)): text[h.start():(heads[i + 1].start() if i + 1 < len(heads)
                                             else len(text))]
            for i, h in enumerate(heads)}


def citing_files():
    for folder in ("synth", "tests", "benchmarks", "notebooks"):
        for path in sorted((ROOT / folder).rglob("*")):
            if path.suffix in {".py", ".ipynb", ".md"} and path.is_file():
                yield path
    yield ROOT / "README.md"


def test_theory_has_sections_1_to_15_in_order():
    assert list(theory_sections()) == list(range(1, 16))


def test_every_theory_citation_lands_on_a_section():
    sections = theory_sections()
    cited = 0
    for path in citing_files():
        for match in CITATION.finditer(path.read_text()):
            number, letter = int(match.group(1)), match.group(2)
            assert number in sections, f"{path.name} cites missing docs/theory.md §{number}"
            if letter:  # §5c: the section has an item "(c)"
                assert f"**({letter})" in sections[number], f"{path.name}: §{number}{letter}"
            cited += 1
    assert cited >= 60  # the code cites the document throughout


@pytest.mark.parametrize("number, needle", [
    (2, "characteristic_quasipolynomials"), (3, "Printing error"), (5, "(c) The high-frequency"),
    (6, "real roots of both polynomials"), (8, "Proven tail"), (10, "0.0887"),
    (11, "Robust synthesis"), (11, "D-decomposition"), (11, "Zero exclusion")])
def test_the_cited_sections_say_what_the_code_needs(number, needle):
    assert needle in theory_sections()[number]


def test_theory_check_values_match_the_tests():
    """The Table I facts of §10 are the values tests/test_theory.py asserts."""
    section = theory_sections()[10]
    tested = (ROOT / "tests" / "test_theory.py").read_text()
    for value in ["2.3983", "2830.04", "3142.71", "50.246", "252.159", "47.505", "220.389",
                  "400.79", "62.04", "159.41", "0.0887", "0.559", "0.34598"]:
        assert value in section
        assert value in tested or value.rstrip("0") in tested, value


def _sample(name: str) -> tuple[list[str], str]:
    """A sample file's command line (argv after ``synth``) and the output it shows."""
    first, _, output = (SAMPLES / f"{name}.txt").read_text().partition("\n")
    argv = shlex.split(first.removeprefix("$ "))
    assert argv[0] == "synth"
    output = output.split("\n$ ", 1)[0]  # a written file's lines may follow
    return argv[1:], output


def _normalise(text: str) -> str:
    """Wall-clock times vary from run to run; nothing else may. (Whitespace is collapsed: a
    time with one more digit can move where a 100-column line wraps.)"""
    return " ".join(re.sub(r"\b\d+(\.\d+)? s\b", "<time> s", text).split())


def _run(argv, capsys) -> tuple[int, str]:
    """``synth argv`` in process; verify's 8 s deadline lifted, so that a loaded machine does
    not turn a slow part inconclusive (the output is otherwise the same)."""
    if argv[0] == "verify":
        argv = [*argv, "--time-limit", "none"]
    code = main(argv)
    captured = capsys.readouterr()
    return code, captured.out + captured.err  # the samples hold both (2>&1)


def test_the_quick_start_is_the_readme_s():
    page = (DOCS / "getting-started.md").read_text()
    readme = (ROOT / "README.md").read_text()
    install = "python3 -m venv .venv && . .venv/bin/activate && pip install ."
    assert install in page and install in readme
    assert "synth optimize --psi 0.3 --delay 1ms" in page
    assert "synth optimize --psi 0.3 --delay 1ms" in readme


@pytest.mark.slow
@pytest.mark.parametrize("name", ["verify", "verify_env", "contact", "readiness_small_box",
                                  "readiness_wide_box"])
def test_fast_sample_outputs_are_current(name, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    argv, shown = _sample(name)
    code, out = _run(argv, capsys)
    assert code == 0
    assert _normalise(out) == _normalise(shown)


@pytest.mark.slow
def test_getting_started_runs_and_prints_what_the_page_shows(capsys, tmp_path, monkeypatch):
    """The tutorial's command, run as written: verified (exit 0), and every line the page
    shows (gains, stiffness, the check and loop tables) is what synth prints."""
    monkeypatch.chdir(tmp_path)
    page = (DOCS / "getting-started.md").read_text()
    commands = [line for block in re.findall(r"```sh\n(.*?)```", page, flags=re.DOTALL)
                for line in block.splitlines() if line.startswith("synth ")]
    assert commands == ["synth optimize --psi 0.3 --delay 1ms"]
    code, out = _run(shlex.split(commands[0])[1:], capsys)
    assert code == 0
    assert '--8<-- "docs/samples/optimize.txt"' in page  # the output the page shows
    argv, shown = _sample("optimize")
    assert argv == shlex.split(commands[0])[1:]
    assert _normalise(out) == _normalise(shown)
    assert "2.5856 x Ks" in out and "**2.5856 times the" in page


@pytest.fixture(scope="module")
def headline(tmp_path_factory):
    """The headline optimum's result file, as the sample pages made it."""
    folder = tmp_path_factory.mktemp("headline")
    assert main(["optimize", "--psi", "0.3", "--delay", "1ms", "--out",
                 str(folder / "headline.json")]) == 0
    return folder


@pytest.mark.slow
@pytest.mark.parametrize("name", ["verify_result", "contact_headline", "simulate"])
def test_sample_outputs_of_the_headline_result_are_current(name, headline, capsys,
                                                           monkeypatch):
    monkeypatch.chdir(headline)
    capsys.readouterr()
    argv, shown = _sample(name)
    code, out = _run(argv, capsys)
    assert code == 0
    assert _normalise(out) == _normalise(shown)


def test_every_sample_is_made_by_the_regeneration_script():
    script = (SAMPLES / "regenerate.sh").read_text()
    for path in sorted(SAMPLES.glob("*.txt")):
        argv, _ = _sample(path.stem)
        assert f"run {path.stem} synth {' '.join(argv)}" in script, path.name


def test_no_reference_to_a_document_outside_the_repository():
    """The theory, style and paper notes the code once cited are not in the repository;
    every reference goes to docs/ instead."""
    outside = [name + ".md" for name in ("THEORY", "STYLE", "paper")]
    for path in [*citing_files(), *sorted((ROOT / "problems").glob("*.toml")),
                 *sorted(DOCS.rglob("*.md")), ROOT / "RELIABILITY.md"]:
        text = path.read_text()
        for name in outside:
            assert name not in text.replace("docs/theory.md", ""), f"{path.name}: {name}"


TUTORIAL_SAMPLES = ["tutorial_optimize", "tutorial_verify_box", "tutorial_robust",
                    "tutorial_digital", "tutorial_export", "tutorial_simulate"]


@pytest.mark.slow
def test_the_tutorial_runs_as_written(capsys, tmp_path, monkeypatch):
    """Every command of docs/tutorial.md, in order, in a fresh folder with the page's
    problem file: the exit codes the page describes, and the outputs it shows."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "my_actuator.toml").write_text((SAMPLES / "my_actuator.toml").read_text())
    page = (DOCS / "tutorial.md").read_text()
    assert '--8<-- "docs/samples/my_actuator.toml"' in page
    commands = [line for block in re.findall(r"```sh\n(.*?)```", page, flags=re.DOTALL)
                for line in block.splitlines() if line.startswith("synth ")]
    assert len(commands) == len(TUTORIAL_SAMPLES)
    expected_exit = {"tutorial_verify_box": 1}  # the box fails before robust synthesis
    for command, name in zip(commands, TUTORIAL_SAMPLES, strict=True):
        assert (f'docs/samples/{name}.txt' in page
                or f'docs/samples/parts/{name}_part.txt' in page), name
        argv, shown = _sample(name)
        assert argv == shlex.split(command)[1:], name
        code, out = _run(argv, capsys)
        assert code == expected_exit.get(name, 0), name
        assert _normalise(out) == _normalise(shown), name
    assert (tmp_path / "knee_gains.h").exists() and (tmp_path / "weight.png").exists()


def test_the_api_reference_documents_every_public_name():
    """Each name of ``synth.__all__`` has its own entry (``### `synth.NAME` ``)."""
    import synth

    page = (DOCS / "api.md").read_text()
    for name in synth.__all__:
        if name != "__version__":
            assert f"### `synth.{name}`" in page, name


def test_the_python_example_lives_once():
    """The Python script is the README's (tests/test_readme.py runs it); getting-started.md
    includes it (a pymdownx snippet) rather than repeating it."""
    page = (DOCS / "getting-started.md").read_text()
    section = page.split("\n## From Python\n", 1)[1].split("\n## ", 1)[0]
    assert "```python" not in section and '--8<-- "README.md:python"' in section
    readme = (ROOT / "README.md").read_text()
    assert len(re.findall(r"```python\n(.*?)```", readme, flags=re.DOTALL)) == 1
    assert "[start:python]" in readme and "[end:python]" in readme


def _gallery_hook():
    import importlib.util

    spec = importlib.util.spec_from_file_location("gallery_hook", DOCS / "_hooks" / "gallery.py")
    hook = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(hook)
    return hook


def test_the_gallery_page_shows_every_figure_with_its_command():
    page = (DOCS / "gallery.md").read_text()
    for name in _gallery_hook().FIGURES:
        assert f"(gallery/{name}.png)" in page and f"{{{{ gallery-command {name} }}}}" in page


def test_a_failing_gallery_figure_stops_the_build(tmp_path, monkeypatch):
    hook = _gallery_hook()
    monkeypatch.setattr(hook, "FIGURES", {"broken": ["plot", "bode", "--psi", "9",
                                                     "--out", "{out}"]})
    monkeypatch.setattr(hook, "CACHE", tmp_path / "cache")
    with pytest.raises(RuntimeError, match="gallery figure 'broken' failed"):
        hook.on_files([], {"site_dir": str(tmp_path / "site"), "use_directory_urls": True})
    hook.on_post_build({})


def _joint_margin_table(text: str) -> list[str]:
    lines = text.splitlines()
    at = next(i for i, line in enumerate(lines) if line.startswith("| R | 0 (not required)"))
    return lines[at:at + 4]


def test_the_joint_margin_table_lives_once():
    """The R table is docs/readiness.md's (tests/test_readme_numbers.py recomputes it); the
    other pages link to it instead of repeating it."""
    assert _joint_margin_table((DOCS / "readiness.md").read_text())
    for path in [ROOT / "README.md", *sorted(DOCS.rglob("*.md"))]:
        if path.name != "readiness.md":
            assert "| R | 0 (not required)" not in path.read_text(), path.name


def test_every_page_is_in_the_navigation():
    """Each page under docs/ (not the samples) is in mkdocs.yml's nav (strict builds only
    warn about an orphan page)."""
    nav = (ROOT / "mkdocs.yml").read_text()
    for path in sorted(DOCS.rglob("*.md")):
        relative = path.relative_to(DOCS).as_posix()
        if not relative.startswith(("samples/", "_hooks/")):
            assert relative in nav, relative


def test_every_excerpt_is_a_piece_of_its_sample():
    """docs/samples/parts/*.txt are cut from the samples by parts.sh (run it after
    regenerating)."""
    script = (SAMPLES / "parts.sh").read_text()
    parts = sorted((SAMPLES / "parts").glob("*.txt"))
    assert parts
    for part in parts:
        line = next(line for line in script.splitlines()
                    if line.split()[:2] in (["from", part.stem], ["between", part.stem],
                                           ["row", part.stem]))
        sample = (SAMPLES / f"{line.split()[2]}.txt").read_text()
        assert part.read_text() in sample, part.name


def test_the_commands_overview_has_every_command():
    """docs/commands/index.md's table (the README links to it) has a row for every command
    of ``synth --help``."""
    from synth.cli import build_parser

    table = (DOCS / "commands" / "index.md").read_text().split("| command | what it does |",
                                                              1)[1].split("\n\n", 1)[0]
    for name in build_parser().commands:
        assert f"| `synth {name}" in table or f"`synth {name} " in table, name
