"""Exception types. Each subclasses a builtin so callers can catch broadly."""


class SynthError(Exception):
    """Base class of every error synth raises on purpose."""


class InputError(SynthError, ValueError):
    """Bad user input: a problem file, a unit string or a command-line value.

    The message is one line that names what was wrong and what was expected.
    """


class SolverError(SynthError, RuntimeError):
    """A numerical back end (IPOPT) failed in a way that is not the user's fault."""
