"""synth: verified full-state-feedback gains for series elastic actuators.

Pipeline: problem file -> Plant + Requirements -> formulation -> solve -> verify ->
result. The verifier (:func:`synth.analysis.verify`) never imports the optimiser.
"""

from .core.errors import InputError, SolverError, SynthError
from .core.model import DesignModel, Gains, Plant
from .core.problem import Problem, Requirements, load_problem

__version__ = "0.1.0"

__all__ = ["DesignModel", "Gains", "InputError", "Plant", "Problem", "Requirements",
           "SolverError", "SynthError", "__version__", "load_problem", "verify"]


def verify(*args, **kwargs):
    """Verify a gain set; see :func:`synth.analysis.verify.verify`."""
    from .analysis.verify import verify as _verify

    return _verify(*args, **kwargs)
