"""The public API's docstrings are numpydoc with units (what the documentation site's API
reference renders, mkdocstrings with ``docstring_style: numpy``): every function of the
front door has a Parameters section naming each parameter of its signature, with a type,
and a unit (``[Nm/rad]``, ...) or "dimensionless" wherever the value is a number or holds
physical quantities; and a Returns section."""

import inspect
import re

import pytest

import synth

PUBLIC = ["optimize", "sweep", "simulate", "contact", "verify", "verify_digital",
          "verify_robust", "export", "Case", "Case.load"]
# types whose values carry units: the entry must say which
PHYSICAL = re.compile(r"\b(float|Plant|Gains|DesignModel|Requirements|SampledDesign|"
                      r"UncertaintyBox|Environment|Scenario|Hardware)\b")
UNIT = re.compile(r"\[[^\]]*(s|rad|Nm|kg|Hz|deg|J|samples)[^\]]*\]|dimensionless")


def sections(doc: str) -> dict[str, list[str]]:
    """``{title: lines}`` of a numpydoc docstring's underlined sections."""
    lines = inspect.cleandoc(doc).splitlines()
    found, title = {}, None
    for i, line in enumerate(lines):
        if i + 1 < len(lines) and re.fullmatch(r"-{3,}", lines[i + 1].strip()) and line.strip():
            title = line.strip()
            found[title] = []
        elif title is not None and not re.fullmatch(r"-{3,}", line.strip()):
            found[title].append(line)
    return found


def entries(lines: list[str]) -> dict[str, tuple[str, str]]:
    """``{name: (type, description)}`` of a Parameters section."""
    result, name = {}, None
    for line in lines:
        head = re.fullmatch(r"(\*{0,2}\w+) : (.+)", line)
        if head and not line.startswith(" "):
            name = head.group(1)
            result[name] = [head.group(2), ""]
        elif name is not None:
            result[name][1] += " " + line.strip()
    return {k: (t, d) for k, (t, d) in result.items()}


def target(name: str):
    value = synth
    for part in name.split("."):
        value = getattr(value, part)
    return value


def parameters(obj) -> list[str]:
    names = []
    for p in inspect.signature(obj).parameters.values():
        if p.name in ("self", "cls"):
            continue
        names.append("**" + p.name if p.kind is p.VAR_KEYWORD else p.name)
    return names


@pytest.mark.parametrize("name", PUBLIC)
def test_every_parameter_is_documented_with_a_type_and_its_unit(name):
    obj = target(name)
    doc = sections(obj.__doc__ or "")
    assert "Parameters" in doc, f"synth.{name}: no Parameters section"
    documented = entries(doc["Parameters"])
    assert list(documented) == parameters(obj), f"synth.{name}: parameters in signature order"
    for parameter, (kind, description) in documented.items():
        assert kind.strip(), (name, parameter)
        assert description.strip(), (name, parameter)
        if PHYSICAL.search(kind):
            assert UNIT.search(description), f"synth.{name}({parameter}): no unit"


@pytest.mark.parametrize("name", [n for n in PUBLIC if n != "Case"])
def test_every_function_says_what_it_returns(name):
    doc = sections(target(name).__doc__ or "")
    assert "Returns" in doc and any(line.strip() for line in doc["Returns"]), name


def test_the_parser_finds_a_missing_parameter_and_a_missing_unit():
    """The test above can fail: a docstring with a gap is caught."""
    def bad(plant, delay_s):
        """Bad.

        Parameters
        ----------
        plant : Plant
            The SEA.
        """

    documented = entries(sections(bad.__doc__)["Parameters"])
    assert list(documented) != parameters(bad)
    kind, description = documented["plant"]
    assert PHYSICAL.search(kind) and not UNIT.search(description)


def test_the_api_reference_renders_them_in_numpy_style():
    """mkdocs.yml's mkdocstrings handler reads numpy-style sections, and docs/api.md has an
    entry (``::: module.name``) for each of these functions."""
    from pathlib import Path

    root = Path(__file__).parent.parent
    assert "docstring_style: numpy" in (root / "mkdocs.yml").read_text()
    api = (root / "docs" / "api.md").read_text()
    for name in PUBLIC:
        if "." in name:
            continue
        obj = target(name)
        assert f"::: {obj.__module__}.{obj.__qualname__}" in api, name
