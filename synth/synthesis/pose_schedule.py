"""Pose scheduling: gains tabulated against the joint inertia, verified between the
breakpoints (issue 19 item 2; docs/theory.md §15).

Pipeline
--------
1. **Cells.** The range ``[low, high]`` of the scheduling parameter (``Jj`` [kg m^2]) is
   cut into ``cells`` geometrically spaced cells (the optimum stiffness grows roughly as
   a power of ``Jj``, so equal ratios cost about equal loss).
2. **Breakpoint gains.** The gains at breakpoint ``x_i`` are the robust optimum
   (:func:`synth.synthesis.robust_optimize.optimize_robust`) at the plant with
   ``Jj = x_i`` over ``Jj in [x_i - overlap (x_i - x_{i-1}), x_{i+1}]`` and the rest of
   the uncertainty box, meeting tightened requirements (phase margin
   ``+ backoff_deg``, ψ needed at most ``psi - backoff_psi_rad``, a required joint margin
   ``+ 0.01``). Gains on a constraint boundary at both ends of a cell interpolate to
   gains just beyond it (the feasible set is not convex; measured on Valkyrie without
   the back-off, both ends robust over the whole cell 0.3-0.6 kg m^2: L2 disk 0.5153 <
   0.5176 inside it), and only the real requirements are verified. The default
   ``overlap = 0`` designs each breakpoint over its right-hand cell only (a larger
   inertia costs the optimum nothing measurable: robust over Jj 0.15-0.3 gave the
   optimum at 0.15 to 1e-6) and lets the back-off carry it into the left-hand cell;
   ``overlap = 1`` (both neighbouring cells) costs the stiffness of a whole cell (22 %
   at 3 cells over 0.15-1.2 kg m^2, measured) and is not needed when the cells verify.
   A breakpoint with no gains at the tightened requirements (the back-off made it
   infeasible) is designed at the requirements themselves; its cells' verification then
   decides. Past the command's time limit no cell is split: undecided cells stay
   inconclusive.
3. **Verification of each cell** (:func:`synth.analysis.scheduled.verify_cell`): for every
   ``Jj`` of the cell, the interpolated gains the firmware runs there, and every member
   of the rest of the box — stability certified, margins and ψ searched.
4. **Loss.** The pointwise optimum ``k*(x)`` (the optimum at the plant with ``Jj = x``,
   robust over the rest of the box if there is one) is solved at every breakpoint and
   at ``loss_samples`` geometrically spaced interior points of each cell; the loss there is
   ``1 - k(G(x)) / k*(x)`` with ``k = K1 Ks / (Ks + K1 + K2)``. The worst loss is the
   largest over these samples (sampled, not bounded between them).
5. **Split.** For at most ``split_rounds`` rounds, each cell that is not verified (or,
   with ``target_loss``, whose sampled loss exceeds it) is halved (geometric midpoint)
   and the breakpoints whose neighbourhoods changed are designed again. A cell that
   still fails, or whose breakpoint gains cannot be designed at all, is reported with
   its reason. With ``cells`` given and no ``target_loss``, ``split_rounds`` defaults to
   0: the schedule has exactly the cells asked for, and a failing cell is reported.

The schedule is ``verified`` only when every cell is; only a verified schedule is
exportable (:meth:`PoseSchedule.exportable_table`).

**Digital** (``sampled``, a :class:`~synth.core.sampling.SampledDesign`): the same
pipeline with robust digital synthesis at every design step
(:func:`~synth.synthesis.robust_optimize.optimize_robust` with ``sampled``: the sampled
loops of every scenario, the box judged by the robust digital and the continuous robust
verifier together), and each cell judged as that synthesis judges a box: verified only
when the digital cell verdict (:func:`synth.analysis.scheduled.verify_digital_cell`,
docs/theory.md §15) and the continuous one (:func:`~synth.analysis.scheduled.verify_cell`)
both are; not verified when either is not.
"""

from __future__ import annotations

import itertools
import math
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field, replace
from typing import Any

from ..core import budget
from ..core.errors import InputError
from ..core.model import DesignModel, Gains, Plant, stiffness
from ..core.requirements import Requirements
from ..core.schedule_table import PARAMETER_UNITS, ScheduleTable
from ..core.uncertainty import UncertaintyBox, nominal_values

VERIFIED, NOT_VERIFIED, INCONCLUSIVE = "verified", "not verified", "inconclusive"
DEFAULT_CELLS = 4  # starting cells with --target-loss alone
SPLIT_ROUNDS = 4  # rounds of splitting failing cells (target-loss mode)
MAX_CELLS = 64
BACKOFF_DEG = 0.5  # breakpoint designs: phase margin this much above the requirement
BACKOFF_PSI_RAD = 0.005  # ... and the ψ needed this much below the allowance
OVERLAP = 0.0  # breakpoint designs: robust over this fraction of the left cell (step 2)
MIN_RATIO = 1.001  # a cell narrower than x_{i+1} / x_i = this is not split further


@dataclass
class Cell:
    """One cell's verdict: ``status`` verified / not verified / inconclusive."""

    low: float
    high: float
    status: str
    reason: str = ""
    worst_loss: float | None = None  # over the loss samples in [low, high]
    verdict: dict | None = None  # the robust verdict's JSON (RobustVerdict.to_dict)

    def to_dict(self) -> dict:
        return {"low": self.low, "high": self.high, "status": self.status,
                "reason": self.reason, "worst_loss": self.worst_loss,
                "verdict": self.verdict}

    @classmethod
    def from_dict(cls, data: dict) -> Cell:
        return cls(float(data["low"]), float(data["high"]), str(data["status"]),
                   str(data.get("reason", "")), data.get("worst_loss"), data.get("verdict"))


@dataclass
class Sample:
    """The pointwise optimum and the schedule's stiffness at one value of the parameter."""

    value: float
    optimum_nm_per_rad: float | None  # None: no verified pointwise optimum there
    schedule_nm_per_rad: float | None

    @property
    def loss(self) -> float | None:
        if self.optimum_nm_per_rad is None or self.schedule_nm_per_rad is None:
            return None
        return 1.0 - self.schedule_nm_per_rad / self.optimum_nm_per_rad

    def to_dict(self) -> dict:
        return {"value": self.value, "optimum_nm_per_rad": self.optimum_nm_per_rad,
                "schedule_nm_per_rad": self.schedule_nm_per_rad, "loss": self.loss}


@dataclass
class PoseSchedule:
    """A pose schedule and its verification (module docstring)."""

    parameter: str
    low: float
    high: float
    table: ScheduleTable | None  # None: some breakpoint's gains could not be designed
    cells: list[Cell]
    samples: list[Sample]
    robust: dict  # the single robust gain set over the whole range: gains, stiffness
    plant: Plant | None = None  # the problem's plant (the scheduled parameter varies)
    uncertainty: dict = field(default_factory=dict)  # the rest of the box (JSON form)
    loss_sampling: str = ""
    settings: dict = field(default_factory=dict)

    @property
    def unit(self) -> str:
        return PARAMETER_UNITS[self.parameter]

    @property
    def verified(self) -> bool:
        return self.table is not None and all(c.status == VERIFIED for c in self.cells)

    @property
    def status(self) -> str:
        if self.verified:
            return VERIFIED
        statuses = {c.status for c in self.cells}
        return NOT_VERIFIED if NOT_VERIFIED in statuses else INCONCLUSIVE

    @property
    def worst_loss(self) -> float | None:
        losses = [s.loss for s in self.samples if s.loss is not None]
        return max(losses) if losses else None

    def stiffness_at(self, value: float) -> float | None:
        """The schedule's low-frequency stiffness [Nm/rad] at ``value`` of the parameter."""
        if self.table is None or self.plant is None:
            return None
        return stiffness(replace(self.plant, **{self.parameter: value}),
                         self.table.gains_at(value))

    def failing_cells(self) -> list[Cell]:
        return [c for c in self.cells if c.status != VERIFIED]

    def exportable_table(self) -> ScheduleTable:
        """The table, only when every cell is verified (else one-line InputError)."""
        if not self.verified:
            bad = self.failing_cells()
            where = (f"cell {bad[0].low:.4g}-{bad[0].high:.4g} {self.unit} {bad[0].status}"
                     f": {bad[0].reason}" if bad else "no table")
            raise InputError(f"the schedule is not verified ({where}); nothing to export")
        return self.table

    @property
    def sampled(self):
        """The digital controller the schedule was designed and verified for (None:
        continuous), from :attr:`settings`."""
        data = self.settings.get("sampled_design")
        if not data:
            return None
        from ..core.model import DesignModel
        from ..core.sampling import sampled_design

        return sampled_design(data["sample_rate_hz"], data["compute_delay_samples"],
                              data["velocity"], DesignModel(data["delay_s"],
                                                            data["filter_cutoff_rad_s"]))

    def to_dict(self) -> dict[str, Any]:
        return {"kind": "pose_schedule", "verified": self.verified, "status": self.status,
                "parameter": self.parameter, "unit": self.unit,
                "range": [self.low, self.high],
                "worst_loss": self.worst_loss, "loss_sampling": self.loss_sampling,
                "table": self.table.to_dict() if self.table else None,
                "cells": [c.to_dict() for c in self.cells],
                "samples": [s.to_dict() for s in self.samples],
                "robust": self.robust, "uncertainty": self.uncertainty,
                "plant": vars(self.plant) if self.plant else None,
                "settings": self.settings}

    @classmethod
    def from_dict(cls, data: Any) -> PoseSchedule:
        """Inverse of :meth:`to_dict`; a malformed file is one :class:`InputError` line."""
        try:
            if not isinstance(data, dict) or data.get("kind") != "pose_schedule":
                raise InputError("not a pose schedule (expected \"kind\": \"pose_schedule\")")
            table = ScheduleTable.from_dict(data["table"]) if data["table"] else None
            low, high = (float(v) for v in data["range"])
            schedule = cls(str(data["parameter"]), low, high, table,
                           [Cell.from_dict(c) for c in data["cells"]],
                           [Sample(float(s["value"]), s["optimum_nm_per_rad"],
                                   s["schedule_nm_per_rad"]) for s in data["samples"]],
                           dict(data["robust"]),
                           Plant(**data["plant"]) if data.get("plant") else None,
                           dict(data.get("uncertainty", {})),
                           str(data.get("loss_sampling", "")), dict(data.get("settings", {})))
        except InputError:
            raise
        except (KeyError, TypeError, ValueError, AttributeError) as err:
            raise InputError(f"pose schedule file: malformed ({type(err).__name__}: {err})"
                             ) from None
        if bool(data.get("verified")) != schedule.verified:
            raise InputError("pose schedule file: its \"verified\" disagrees with its cells")
        return schedule


# ------------------------------------------------------------------ design tasks


def _solve(task) -> tuple[Gains | None, str]:
    """``(plant, design, requirements, box, deadline[, sampled])`` -> (robust optimum or
    None, why); with ``sampled`` robust digital synthesis."""
    plant, design, requirements, box, (deadline, limit), *rest = task
    from .robust_optimize import optimize_robust

    with budget.time_limit_until(deadline, limit):
        try:
            result = optimize_robust(plant, design, requirements, box,
                                     sampled=rest[0] if rest else None)
        except budget.BudgetExceeded as err:
            return None, f"{INCONCLUSIVE} ({err.kind}: {err})"
    return (result.gains if result.success else None), result.diagnosis or ""


def _map(tasks: list, workers: int) -> list:
    if workers > 1 and len(tasks) > 1:
        with ProcessPoolExecutor(max_workers=min(workers, len(tasks))) as pool:
            return list(pool.map(_solve, tasks))
    return [_solve(t) for t in tasks]


def _verify(task):
    """``(plant, design, requirements, box, table, cell, deadline[, sampled])`` -> (status,
    reason, verdict JSON) of one cell; with ``sampled`` the digital and the continuous cell
    verdicts together (module docstring, "Digital")."""
    plant, design, requirements, box, table, cell, (deadline, limit), *rest = task
    sampled = rest[0] if rest else None
    from ..analysis.scheduled import verify_cell, verify_digital_cell

    with budget.time_limit_until(deadline, limit):
        try:
            verdict = verify_cell(plant, design, requirements, box, table, cell)
            digital = (verify_digital_cell(plant, design, requirements, box, table, cell,
                                           sampled) if sampled is not None else None)
        except budget.BudgetExceeded as err:
            return INCONCLUSIVE, f"{err.kind}: {err}", None
    lines = verdict.failures()
    if not verdict.nominal_verified:
        lines.insert(0, "the plain verifier fails at the cell's midpoint with its "
                        "interpolated gains")
    if digital is None:
        return verdict.status, "; ".join(lines), verdict.to_dict()
    digital_lines = digital.failures()
    if not digital.nominal_verified:
        digital_lines.insert(0, "the plain digital verdict fails at the cell's midpoint "
                                "with its interpolated gains")
    statuses = {verdict.status, digital.status}
    status = (VERIFIED if statuses == {VERIFIED} else
              NOT_VERIFIED if NOT_VERIFIED in statuses else INCONCLUSIVE)
    reason = "; ".join([*(f"continuous: {line}" for line in lines),
                        *(f"digital {sampled.sample_rate_hz:g} Hz: {line}"
                          for line in digital_lines)])
    return status, reason, {**verdict.to_dict(), "status": status,
                            "verified": status == VERIFIED, "continuous": verdict.status,
                            "robust_digital": digital.to_dict()}


def _map_verify(tasks: list, workers: int) -> list:
    if workers > 1 and len(tasks) > 1:
        with ProcessPoolExecutor(max_workers=min(workers, len(tasks))) as pool:
            return list(pool.map(_verify, tasks))
    return [_verify(t) for t in tasks]


def geometric_breakpoints(low: float, high: float, cells: int) -> list[float]:
    """``cells + 1`` breakpoints with equal ratios, the ends exact."""
    ratio = (high / low) ** (1.0 / cells)
    return [low, *(low * ratio ** k for k in range(1, cells)), high]


def _box_for(plant: Plant, design: DesignModel, rest: UncertaintyBox, parameter: str,
             value: float, low: float | None, high: float | None
             ) -> tuple[Plant, UncertaintyBox]:
    at = replace(plant, **{parameter: value})
    ranges = dict(rest.ranges)
    if low is not None and high is not None and high > low:
        ranges[parameter] = (low, high)
    return at, UncertaintyBox(ranges, nominal_values(at, design))


def pose_schedule(plant: Plant, design: DesignModel, requirements: Requirements,
                  box: UncertaintyBox | None = None,
                  over: tuple[str, float, float] = ("Jj", 0.15, 1.2),
                  cells: int | None = None, target_loss: float | None = None,
                  workers: int = 1, overlap: float = OVERLAP, loss_samples: int = 1,
                  split_rounds: int | None = None, backoff_deg: float = BACKOFF_DEG,
                  backoff_psi_rad: float = BACKOFF_PSI_RAD, progress=None,
                  sampled=None) -> PoseSchedule:
    """A verified pose schedule over ``over = (parameter, low, high)`` (module docstring).

    Parameters
    ----------
    plant, design, requirements : the problem (its ``Jj`` is replaced along the range).
    box : the other uncertain parameters (a range of the scheduled parameter is replaced).
    cells : the starting number of cells (default :data:`DEFAULT_CELLS`).
    target_loss : split cells until the sampled loss is at most this fraction (0.02: 2 %).
    workers : processes for the designs and the cell verifications.
    overlap : fraction of the left neighbouring cell each breakpoint's gains are robust over.
    loss_samples : interior samples of the pointwise optimum per cell.
    split_rounds : rounds of splitting (module docstring for the default).
    backoff_deg, backoff_psi_rad : the breakpoint designs' tightened requirements
        (module docstring, step 2).
    progress : optional callable taking one line of progress text.
    sampled : a digital controller (:class:`synth.core.sampling.SampledDesign`): robust
        digital synthesis and digital cell verification (module docstring, "Digital").
    """
    parameter, low, high = over
    if parameter not in PARAMETER_UNITS:
        raise InputError(f"--over {parameter}: can only schedule over a plant parameter "
                         f"({', '.join(PARAMETER_UNITS)})")
    if not (math.isfinite(low) and math.isfinite(high) and 0 < low < high):
        raise InputError(f"--over {parameter}={low:g}:{high:g}: need 0 < LO < HI")
    if cells is not None and not 1 <= cells <= MAX_CELLS:
        raise InputError(f"--cells {cells}: must be 1 to {MAX_CELLS}")
    if target_loss is not None and not 0 < target_loss < 1:
        raise InputError(f"--target-loss {target_loss:g}: must be between 0 and 100 %")
    if not 0 <= overlap <= 1:
        raise InputError(f"overlap {overlap:g} must be in [0, 1]")
    if split_rounds is None:
        split_rounds = SPLIT_ROUNDS if (target_loss is not None or cells is None) else 0
    say = progress or (lambda line: None)
    base = box or UncertaintyBox.empty(plant, design)
    if sampled is not None:  # a member the firmware cannot run: one line, exit 2
        from ..analysis.robust_digital import check_box

        check_box(base.with_range(parameter, low, high).with_width(), sampled, plant, design)
    rest = UncertaintyBox({n: r for n, r in base.ranges.items() if n != parameter},
                          base.nominal)
    deadline = budget.deadline_at()
    digital = (sampled,) if sampled is not None else ()  # the tasks' optional last item
    tight = replace(requirements, phase_margin_deg=min(requirements.phase_margin_deg
                                                       + backoff_deg, 179.0),
                    psi_rad=max(requirements.psi_rad - backoff_psi_rad, 0.0),
                    joint_margin=requirements.joint_margin + (0.01 if requirements.joint_margin
                                                              else 0.0))
    xs = geometric_breakpoints(low, high, cells or DEFAULT_CELLS)
    designed: dict[tuple, tuple[Gains | None, str]] = {}
    optimum: dict[float, tuple[Gains | None, str]] = {}
    verified: dict[tuple, tuple] = {}

    def neighbourhood(k: int) -> tuple[float, float, float]:
        left = xs[k] - overlap * (xs[k] - xs[k - 1]) if k > 0 else xs[k]
        right = xs[k + 1] if k + 1 < len(xs) else xs[k]
        return xs[k], left, right

    def design_all() -> list[tuple[Gains | None, str]]:
        wanted = [neighbourhood(k) for k in range(len(xs))]
        todo = [w for w in dict.fromkeys(wanted) if w not in designed]
        if todo:
            say(f"designing {len(todo)} breakpoint gain sets")
            boxes = [_box_for(plant, design, rest, parameter, *w) for w in todo]
            tasks = [(p, design, tight, b, deadline, *digital) for p, b in boxes]
            for w, result in zip(todo, _map(tasks, workers), strict=True):
                designed[w] = result
            # no gains at the backed-off requirements (the back-off made the breakpoint
            # infeasible, not the time limit): designed at the requirements themselves;
            # the cells' verification decides whether the interpolation holds
            again = [(w, box) for w, box in zip(todo, boxes, strict=True)
                     if designed[w][0] is None
                     and not designed[w][1].startswith(INCONCLUSIVE) and tight != requirements]
            if again and budget.remaining_s() > 0:
                say(f"designing {len(again)} breakpoint gain sets without the back-off")
                tasks = [(p, design, requirements, b, deadline, *digital)
                         for _, (p, b) in again]
                for (w, _), result in zip(again, _map(tasks, workers), strict=True):
                    if result[0] is not None:
                        designed[w] = result
        return [designed[w] for w in wanted]

    def sample_points() -> list[float]:
        points = list(xs)
        for a, b in itertools.pairwise(xs):
            points += [a * (b / a) ** ((j + 1) / (loss_samples + 1))
                       for j in range(loss_samples)]
        return sorted(set(points))

    def solve_optima() -> None:
        todo = [x for x in sample_points() if x not in optimum]
        if todo:
            say(f"solving the pointwise optimum at {len(todo)} values of {parameter}")
            boxes = [_box_for(plant, design, rest, parameter, x, None, None) for x in todo]
            tasks = [(p, design, requirements, b, deadline, *digital) for p, b in boxes]
            for x, result in zip(todo, _map(tasks, workers), strict=True):
                optimum[x] = result

    for round_ in range(split_rounds + 1):
        gains = design_all()
        missing = [(k, why) for k, (g, why) in enumerate(gains) if g is None]
        table = (None if missing else
                 ScheduleTable(parameter, PARAMETER_UNITS[parameter], tuple(xs),
                               tuple(g for g, _ in gains)))
        cell_list: list[Cell] = []
        if table is not None:
            keys = [(xs[i], xs[i + 1], table.gains[i], table.gains[i + 1])
                    for i in range(len(xs) - 1)]
            todo = [i for i, key in enumerate(keys) if key not in verified]
            if todo:
                say(f"verifying {len(todo)} cells")
                tasks = [(plant, design, requirements, rest, table, i, deadline, *digital)
                         for i in todo]
                for i, result in zip(todo, _map_verify(tasks, workers), strict=True):
                    verified[keys[i]] = result
            for i, key in enumerate(keys):
                status, reason, verdict = verified[key]
                cell_list.append(Cell(xs[i], xs[i + 1], status, reason, None, verdict))
        else:
            bad = {k for k, _ in missing}
            for i in range(len(xs) - 1):
                why = next((w for k, w in missing if k in (i, i + 1)), "")
                status = (NOT_VERIFIED if bad & {i, i + 1} and not why.startswith(INCONCLUSIVE)
                          else INCONCLUSIVE)
                cell_list.append(Cell(xs[i], xs[i + 1], status,
                                      f"no robust gains at a breakpoint: {why}"
                                      if bad & {i, i + 1} else "a breakpoint elsewhere "
                                      "has no gains"))
        solve_optima()
        samples = [Sample(x, _stiffness(plant, parameter, x, optimum[x][0]),
                          _stiffness(plant, parameter, x, table.gains_at(x)) if table else None)
                   for x in sample_points()]
        for cell in cell_list:
            losses = [s.loss for s in samples if cell.low <= s.value <= cell.high
                      and s.loss is not None]
            cell.worst_loss = max(losses) if losses else None
        split = [c for c in cell_list if c.status != VERIFIED
                 or (target_loss is not None and c.worst_loss is not None
                     and c.worst_loss > target_loss)]
        splittable = [c for c in split if c.high / c.low > MIN_RATIO]
        if not split or round_ == split_rounds or not splittable or \
                len(xs) - 1 + len(splittable) > MAX_CELLS or budget.remaining_s() <= 0:
            break  # (past the time limit: the undecided cells stay inconclusive)
        say(f"splitting {len(splittable)} of {len(cell_list) } cells")
        xs = sorted({*xs, *(math.sqrt(c.low * c.high) for c in splittable)})
    single = _single_robust(plant, design, requirements, rest, parameter, low, high, deadline,
                            sampled)
    return PoseSchedule(parameter, low, high, table, cell_list, samples, single, plant,
                        rest.to_dict(),
                        f"pointwise optimum at the {len(xs)} breakpoints and "
                        f"{loss_samples} geometrically spaced interior point(s) per cell "
                        f"({len(samples)} values of {parameter}); loss between samples "
                        "not bounded",
                        {"cells_requested": cells, "target_loss": target_loss,
                         "overlap": overlap, "split_rounds": split_rounds,
                         "backoff_deg": backoff_deg, "backoff_psi_rad": backoff_psi_rad,
                         "loss_samples": loss_samples,
                         "sampled_design": _sampled_dict(sampled)})


def _sampled_dict(sampled) -> dict | None:
    """The digital controller's timing as the digital verdicts write it (None:
    continuous)."""
    if sampled is None:
        return None
    return {"sample_rate_hz": sampled.sample_rate_hz,
            "compute_delay_samples": sampled.compute_delay_samples,
            "velocity": sampled.velocity, "delay_s": sampled.delay_s,
            "filter_cutoff_rad_s": sampled.filter_cutoff_rad_s}


def _stiffness(plant: Plant, parameter: str, value: float, gains: Gains | None
               ) -> float | None:
    if gains is None:
        return None
    return stiffness(replace(plant, **{parameter: value}), gains)


def _single_robust(plant, design, requirements, rest, parameter, low, high, deadline,
                   sampled=None) -> dict:
    """The one robust gain set over the whole range (the comparison)."""
    value = min(max(getattr(plant, parameter), low), high)
    at, box = _box_for(plant, design, rest, parameter, value, low, high)
    digital = (sampled,) if sampled is not None else ()
    gains, why = _solve((at, design, requirements, box, deadline, *digital))
    if gains is None:
        return {"success": False, "diagnosis": why}
    return {"success": True, "gains": gains.as_dict(),
            "stiffness_nm_per_rad": stiffness(at, gains),
            "method": f"synth optimize over {parameter} {low:g}-{high:g} "
                      f"{PARAMETER_UNITS[parameter]} and the rest of the box"}
