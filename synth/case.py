"""One design question, assembled once: a problem file, the overrides in force, the
uncertainty box, the digital controller and the environment.

The command line, the notebook and the benchmarks all build their inputs here (``synth
verify --delay 1ms`` is ``Case.load(delay="1ms")``), so the rules live in one place: an
override replaces the file's value; a new derivative filter resets the velocity estimator
to its default; the box is the file's ``[uncertainty]`` (percentages around the values in
force, after the overrides) plus the ``uncertain`` items; the digital controller is the
file's ``[design]`` timing under the overrides, or None.

An override is a string with its unit, read exactly as the command-line flag of the same
name (``delay="1ms"``, ``psi="17deg"``, ``sample_rate="2kHz"``), or a number in SI units
(s, rad/s, rad, Hz; the phase margin in rad as on the command line). Errors name the flag.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from .core.environment import Environment
from .core.errors import InputError
from .core.model import DesignModel, Gains, Plant
from .core.problem import Problem, load_problem
from .core.requirements import Requirements
from .core.sampling import SampledDesign
from .core.uncertainty import UncertaintyBox

OVERRIDES = ("delay", "filter", "psi", "efficiency", "phase_margin", "certificate",
             "joint_margin", "uncertain", "sample_rate", "compute_delay", "velocity",
             "environment")


def _text(value) -> str | None:
    """An override as the text of its flag (a number as its exact repr, SI)."""
    if value is None or isinstance(value, str):
        return value
    return repr(float(value))


def design_with(design: DesignModel, delay=None, filter=None) -> DesignModel:
    """``design`` with ``--delay`` and ``--filter`` (``none`` or ``off``: no filter)."""
    from .core.units import parse_frequency, parse_time

    typed = isinstance(filter, str)  # a typed bare number is refused, a Python number is SI
    delay, filter = _text(delay), _text(filter)
    if delay is not None:
        design = DesignModel(parse_time(delay, "--delay"), design.filter_cutoff_rad_s)
    if filter is not None:
        cutoff = (None if filter.strip().lower() in ("none", "off")
                  else parse_frequency(filter, "--filter", bare=not typed))
        design = DesignModel(design.delay_s, cutoff)
    return design


def parse_joint_margin(text, flag: str = "--joint-margin") -> float:
    """A joint-loop disk radius, range-checked as :class:`Requirements` does."""
    try:
        value = float(text)
    except ValueError:
        raise InputError(f"{flag} {text!r}: not a number (a disk radius around -1, e.g. "
                         "0.1)") from None
    return Requirements(joint_margin=value).joint_margin  # the range check


def requirements_with(base: Requirements, psi=None, efficiency=None, phase_margin=None,
                      certificate: str | None = None, joint_margin=None) -> Requirements:
    """``base`` with ``--psi`` (or ``--efficiency``, Prop. 3), ``--phase-margin``,
    ``--certificate`` and ``--joint-margin``."""
    from .core.units import parse_angle

    typed = isinstance(phase_margin, str)  # a typed bare number is refused (see units)
    psi_text, margin_text = _text(psi), _text(phase_margin)
    value = base.psi_rad if psi_text is None else parse_angle(psi_text, "--psi")
    if efficiency is not None:
        if psi_text is not None:
            raise InputError("give --psi or --efficiency, not both")
        from .analysis.theory import psi_from_efficiency

        try:
            value = psi_from_efficiency(float(efficiency))
        except ValueError:
            raise InputError(f"--efficiency {efficiency!r}: not a number in [-1, 1]") from None
    margin = (base.phase_margin_deg if margin_text is None
              else math.degrees(parse_angle(margin_text, "--phase-margin", bare=not typed)))
    joint = base.joint_margin if joint_margin is None else parse_joint_margin(joint_margin)
    return Requirements(value, margin, certificate or base.certificate, joint)


def box_for(problem: Problem, design: DesignModel, uncertain=()) -> UncertaintyBox:
    """The problem file's ``[uncertainty]`` plus ``--uncertain`` items, around the nominal
    values in force (after ``--delay`` and ``--filter``); an empty box when neither."""
    from .core.uncertainty import box_from_arguments, box_from_table, nominal_values

    base = None
    if problem.uncertainty_table is not None:  # percentages around the values in force
        base = box_from_table(problem.uncertainty_table, problem.source, problem.plant, design)
    elif problem.uncertainty:  # a result file's stored box
        base = UncertaintyBox(problem.uncertainty.ranges,
                              nominal_values(problem.plant, design)).checked()
    return box_from_arguments(list(uncertain or []), problem.plant, design, base)


def digital_timing(problem: Problem, compute_delay=None, velocity: str | None = None,
                   filter_overridden: bool = False) -> tuple[float, str | None]:
    """(computation delay [samples], velocity estimator or None for the default): the
    file's ``[design]`` timing under ``--compute-delay`` and ``--velocity``; a new filter
    resets the estimator to its default."""
    stored = problem.digital or {}
    samples = stored.get("compute_delay_samples", 1.0)
    if compute_delay is not None:
        try:
            samples = float(compute_delay)
        except ValueError:
            raise InputError(f"--compute-delay {compute_delay!r}: not a number of samples "
                             "(e.g. 1 or 0.5)") from None
    return samples, velocity or (None if filter_overridden else stored.get("velocity"))


def sampled_for(problem: Problem, design: DesignModel, sample_rate=None, compute_delay=None,
                velocity: str | None = None, filter_overridden: bool = False
                ) -> SampledDesign | None:
    """The digital controller (``--sample-rate`` etc. over the file's ``[design]``), or None
    (continuous)."""
    from .core.sampling import sampled_design
    from .core.units import parse_rate_hz

    stored = problem.digital or {}
    rate = stored.get("sample_rate_hz")
    if sample_rate is not None:
        rate = parse_rate_hz(_text(sample_rate), "--sample-rate")
    if rate is None:
        if compute_delay is not None or velocity is not None:
            raise InputError("--compute-delay and --velocity need --sample-rate (e.g. 1kHz)")
        return None
    return sampled_design(rate, *digital_timing(problem, compute_delay, velocity,
                                                filter_overridden), design)


def environment_for(problem: Problem, environment=None) -> Environment | None:
    """``--environment`` (text or an :class:`Environment`) if given, else the file's."""
    if environment is None:
        return problem.environment
    if isinstance(environment, Environment):
        return environment
    from .core.environment import parse_environment

    return parse_environment(environment)


@dataclass(frozen=True)
class Case:
    """A problem with the overrides in force (immutable; build it with :meth:`load`).

    Parameters
    ----------
    problem : Problem
        The problem (or result) file as read.
    design : DesignModel
        The design model in force: delay [s], filter cutoff [rad/s].
    requirements : Requirements
        The requirements in force: ψ [rad], phase margin [deg], certificate, joint margin
        (dimensionless).
    box : UncertaintyBox
        The uncertainty box (empty: none), ranges in SI units (``Jj`` [kg m^2], ``Ks``
        [Nm/rad], ``delay`` [s], ...).
    sampled : SampledDesign, optional
        The digital controller: rate [Hz], computation delay [samples], estimator (None:
        continuous).
    environment : Environment, optional
        What the joint touches: stiffness [Nm/rad], damping [Nm s/rad], inertia [kg m^2]
        (None: free).
    overrides : tuple of (str, object)
        The overrides given, as ``(name, value)`` pairs.

    Examples
    --------
    >>> import synth
    >>> case = synth.Case.load(delay="1ms", psi="0.3rad")
    >>> case.design.delay_s
    0.001
    """

    problem: Problem
    design: DesignModel
    requirements: Requirements
    box: UncertaintyBox
    sampled: SampledDesign | None = None
    environment: Environment | None = None
    overrides: tuple[tuple[str, object], ...] = ()

    @classmethod
    def load(cls, problem: str | Path | Problem | None = None, **overrides) -> Case:
        """A problem with its overrides, named as the command-line flags.

        Parameters
        ----------
        problem : str or Path or Problem, optional
            A problem or result file (path), a bundled problem's name, a
            :class:`~synth.core.problem.Problem`, or None for the bundled ``valkyrie`` problem
            (the paper's Table I).
        **overrides : str or float or list of str
            As the flags, values with units as strings (module docstring): ``delay`` [s, e.g.
            ``"1ms"``], ``filter`` [``"200Hz"``, ``"200rad/s"``], ``psi`` [rad], ``efficiency``
            (dimensionless), ``phase_margin`` [``"30deg"``], ``certificate``, ``joint_margin``
            (dimensionless), ``uncertain`` (a list of ``NAME=RANGE``), ``sample_rate`` [Hz],
            ``compute_delay`` [samples], ``velocity``, ``environment``.

        Returns
        -------
        Case

        Raises
        ------
        TypeError
            An unknown override name.
        InputError
            A value that does not parse or is out of range (the command line's message).
        """
        unknown = sorted(set(overrides) - set(OVERRIDES))
        if unknown:
            raise TypeError(f"unknown override {unknown[0]!r}: use {', '.join(OVERRIDES)}")
        given = {k: v for k, v in overrides.items() if v is not None and v != []}
        read = problem if isinstance(problem, Problem) else load_problem(problem)
        design = design_with(read.design, given.get("delay"), given.get("filter"))
        requirements = requirements_with(
            read.requirements, given.get("psi"), given.get("efficiency"),
            given.get("phase_margin"), given.get("certificate"), given.get("joint_margin"))
        return cls(read, design, requirements, box_for(read, design, given.get("uncertain")),
                   sampled_for(read, design, given.get("sample_rate"),
                               given.get("compute_delay"), given.get("velocity"),
                               given.get("filter") is not None),
                   environment_for(read, given.get("environment")),
                   tuple(sorted((k, tuple(v) if isinstance(v, list) else v)
                                for k, v in given.items())))

    @property
    def plant(self) -> Plant:
        return self.problem.plant

    @property
    def gains(self) -> Gains | None:
        """The problem file's gains (None when it gives none)."""
        return self.problem.gains

    def document(self, result) -> dict:
        """The result file of ``result`` for this case (:func:`result_document`)."""
        return result_document(self.problem, result)


def result_document(problem: Problem, result) -> dict:
    """The result file ``synth optimize --out`` writes for ``result`` (an optimisation
    result): the problem's name and hash, then the result, with the wall times left out so
    the same inputs give the same bytes (:func:`synth.core.files.json_text` writes it)."""
    import hashlib

    from .analysis.checks import json_safe

    data = {"problem": problem.name,
            "problem_sha256": hashlib.sha256(problem.text.encode("utf-8")).hexdigest(),
            **result.to_dict()}
    stored = {k: v for k, v in data.items() if k != "verify_seconds"}
    stored["solver"] = {k: v for k, v in data["solver"].items() if k != "seconds"}
    for key in ("robust", "robust_digital"):
        if key in data:
            stored[key] = {k: v for k, v in data[key].items() if k != "robust_seconds"}
    return json_safe(stored)


def export_table(document: dict, label: str = "result", sampled_for=None
                 ) -> tuple[dict, list[dict]]:
    """(metadata, rows) of :func:`export_text`: every design re-verified from its gains
    (:func:`synth.outputs.export.reverified`: a stale or edited result that says verified
    and does not verify is refused, exit 1) and graded again, its verified digital
    controller in each row."""
    from .outputs.export import verified_table
    from .outputs.firmware import verified_controllers

    metadata, rows, results = verified_table(document, label)
    for row, controller in zip(rows, verified_controllers(results, label, sampled_for),
                               strict=True):
        row["digital_controller"] = controller
    return metadata, rows


def export_text(document: dict, fmt: str = "json", label: str = "result",
                sampled_for=None, joints: list[str] | None = None) -> str:
    """A gain table in ``fmt`` from a result document, as ``synth export`` writes it.

    Every design is re-verified from its gains, never trusted from the file
    (:func:`export_table`); a verified digital controller rides along in each row
    (:func:`synth.outputs.firmware.verified_controllers`).

    Parameters
    ----------
    document : dict
        A result document (:meth:`Case.document`, :func:`result_document`, or a result file
        as read); gains in [Nm/rad] and [Nm s/rad].
    fmt : str
        One of :data:`synth.outputs.export.FORMATS`: ``csv``, ``json``, ``yaml``,
        ``c-header``, ``ros2`` (the ros2_control layout), ``ros2-schema``, ``ros2-flat``.
    label : str
        The source named in the file's header (a file name).
    sampled_for : callable, optional
        ``sampled_for(problem)`` re-times the digital controller (as ``--sample-rate``
        does), returning a :class:`SampledDesign` (rate [Hz]).
    joints : list of str, optional
        The ros2_control joint names, one per design (default ``sea_joint``).

    Returns
    -------
    str
        The file's text: gains, stiffness [Nm/rad], margins (dimensionless disks, [deg],
        [rad/s]), the readiness grade and, for a digital result, the discrete controller.

    Raises
    ------
    InputError
        A document that holds no design with gains to export.
    SynthError
        A design the file says verified whose gains do not verify now (exit 1 in the CLI).

    Examples
    --------
    >>> import synth
    >>> case = synth.Case.load(delay="1ms", psi="0.3rad")
    >>> result = synth.optimize(case.plant, case.design, case.requirements)  # doctest: +SKIP
    >>> text = synth.export(case.document(result), "yaml")  # doctest: +SKIP
    """
    from .outputs.export import render

    metadata, rows = export_table(document, label, sampled_for)
    return render(fmt, metadata, rows, joints=joints)  # joints: names for --format ros2
