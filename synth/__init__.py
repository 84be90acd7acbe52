"""synth: verified full-state-feedback gains for series elastic actuators.

Pipeline: problem file -> Plant + Requirements -> formulation -> solve -> verify ->
result. The verifier (:func:`synth.verify`) never imports the optimiser.

The front door: :class:`Case` (a problem with its overrides, box, digital controller and
environment), :func:`optimize`, :func:`verify`, :func:`verify_digital`,
:func:`verify_robust`, :func:`sweep`, :func:`simulate`, :func:`contact` and
:func:`export`. Each is the library's own function (``help(synth.optimize)`` shows its
signature), loaded on first use (PEP 562) so that ``import synth`` and the command line
start light.
"""

from .core.errors import InputError, SolverError, SynthError
from .core.model import DesignModel, Gains, Plant
from .core.problem import Problem, Requirements, load_problem

# name -> (module, attribute), imported on first access
_LAZY = {
    "Case": ("synth.case", "Case"),
    "export": ("synth.case", "export_text"),
    "optimize": ("synth.synthesis.optimize", "optimize"),
    "verify": ("synth.analysis.verify", "verify"),
    "verify_digital": ("synth.analysis.digital", "verify_digital"),
    "verify_robust": ("synth.analysis.robust", "verify_robust"),
    "sweep": ("synth.synthesis.sweep", "sweep"),
    "simulate": ("synth.outputs.simulate", "simulate"),
    "contact": ("synth.analysis.contact", "contact_map"),
    "Environment": ("synth.core.environment", "Environment"),
    "SampledDesign": ("synth.core.sampling", "SampledDesign"),
    "UncertaintyBox": ("synth.core.uncertainty", "UncertaintyBox"),
}

__all__ = ["DesignModel", "Gains", "InputError", "Plant", "Problem", "Requirements",
           "SolverError", "SynthError", "__version__", "load_problem", *sorted(_LAZY)]


def __getattr__(name: str):
    if name == "__version__":  # from the package metadata, read on first use
        from .core.version import version

        return version()
    if name in _LAZY:
        import importlib

        module, attribute = _LAZY[name]
        value = getattr(importlib.import_module(module), attribute)
        globals()[name] = value  # later lookups skip this function
        return value
    raise AttributeError(f"module 'synth' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted({*globals(), *_LAZY, "__version__"})
