"""The front door: ``synth.optimize`` and friends are the library's own functions (real
signatures, loaded on first use), and :class:`synth.Case` assembles a problem with its
overrides exactly as the command line does."""

import dataclasses
import importlib
import inspect
import subprocess
import sys

import pytest

import synth
from synth.case import OVERRIDES, Case
from synth.cli import build_parser
from synth.cli_args import case_from, environment_from, resolve, resolve_box, resolve_sampled
from synth.core.errors import InputError

FRONT = ["Case", "export", "optimize", "verify", "verify_digital", "verify_robust", "sweep",
         "simulate", "contact"]


@pytest.mark.parametrize("name", FRONT)
def test_each_front_door_name_is_the_library_function_itself(name):
    module, attribute = synth._LAZY[name]
    assert getattr(synth, name) is getattr(importlib.import_module(module), attribute)
    assert name in dir(synth) and name in synth.__all__


def test_help_shows_the_real_signature():
    done = subprocess.run([sys.executable, "-c", "import synth; help(synth.optimize)"],
                          capture_output=True, text=True, check=True,
                          env={"PAGER": "cat", "PATH": "/usr/bin:/bin"})
    assert "optimize(plant: 'Plant', design: 'DesignModel'" in done.stdout
    assert "(*args, **kwargs)" not in done.stdout
    parameters = inspect.signature(synth.verify).parameters
    assert list(parameters)[:4] == ["plant", "gains", "design", "requirements"]


def test_import_synth_stays_light():
    """The front door loads nothing heavy until a function is used."""
    code = ("import sys, synth\n"
            "print(' '.join(sorted(m for m in sys.modules if m.split('.')[0] in "
            "('casadi', 'scipy', 'matplotlib', 'control', 'flint') or m.startswith("
            "('synth.synthesis', 'synth.analysis', 'synth.outputs')))))\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          check=True)
    assert done.stdout.strip() == ""


def test_an_unknown_attribute_is_an_attribute_error():
    with pytest.raises(AttributeError, match="no attribute 'optimise'"):
        synth.optimise  # noqa: B018


def test_the_version_comes_from_the_package_metadata():
    from importlib import metadata

    assert synth.__version__ == metadata.version("synth-sea")


# ---------------------------------------------------------------------------- Case


ARGUMENTS = [
    ["verify"],
    ["verify", "--delay", "1ms", "--psi", "17deg", "--phase-margin", "35deg"],
    ["verify", "--filter", "200Hz", "--certificate", "theorem3", "--joint-margin", "0.1"],
    ["optimize", "--delay", "0.5ms", "--efficiency", "0.5", "--uncertain", "Jj=±10%",
     "--uncertain", "Ks=1000:1300"],
    ["optimize", "--delay", "1ms", "--sample-rate", "2kHz", "--compute-delay", "0.5",
     "--velocity", "tustin"],
    ["verify", "--filter", "300Hz", "--sample-rate", "4kHz",
     "--environment", "stiffness=5000,damping=2"],
]


@pytest.mark.parametrize("argv", ARGUMENTS)
def test_the_case_is_what_the_command_line_assembles(argv):
    args = build_parser().parse_args(argv)
    case = case_from(args)
    problem, design, requirements = resolve(args)
    assert (case.problem, case.design, case.requirements) == (problem, design, requirements)
    assert case.box == resolve_box(args, problem, design)
    assert case.sampled == resolve_sampled(args, problem, design)
    assert case.environment == environment_from(args, problem)


def test_a_number_is_the_si_value_of_the_flag():
    text = Case.load(delay="1ms", filter="200Hz", psi="0.3rad", sample_rate="1kHz")
    numbers = Case.load(delay=1e-3, filter=text.design.filter_cutoff_rad_s, psi=0.3,
                        sample_rate=1000)
    assert (numbers.design, numbers.requirements, numbers.sampled) == (
        text.design, text.requirements, text.sampled)


def test_a_case_is_immutable_and_refuses_unknown_overrides():
    case = Case.load(delay="1ms")
    with pytest.raises(dataclasses.FrozenInstanceError):
        case.design = None
    with pytest.raises(TypeError, match="unknown override 'dealy'"):
        Case.load(dealy="1ms")
    assert set(dict(case.overrides)) == {"delay"} and set(dict(case.overrides)) <= set(OVERRIDES)


@pytest.mark.parametrize("overrides, message", [
    ({"compute_delay": 1}, "--compute-delay and --velocity need --sample-rate"),
    ({"psi": "0.3", "efficiency": 0.5}, "give --psi or --efficiency, not both"),
    ({"delay": "1 parsec"}, "--delay"),
    ({"joint_margin": "wide"}, "--joint-margin 'wide': not a number"),
])
def test_bad_overrides_are_one_line_input_errors(overrides, message):
    with pytest.raises(InputError, match=message):
        Case.load(**overrides)
