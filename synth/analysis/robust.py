"""Robust verification over an uncertainty box of plants and delays (docs/theory.md §11).

* **Stability, certified.** For each characteristic (nominal and design model: the
  denominator, numerator and joint of docs/theory.md §2) and every plant in the box and
  every delay in its range: zero exclusion (Frazer–Duncan). The nominal member is
  stable (the plain verifier), and ``0`` is outside the value set ``p(jw, Q)`` at every
  ``w >= 0``. The value set is covered by the convex hull of the vertex values (mapping
  theorem: ``p`` is multilinear in Jm, Bm, Ks, Jj and affine in ``wf`` after the filter
  factor); an uncertain delay contributes the triangle that holds the arc
  ``exp(-jwT)``, ``T`` in a piece of its range, with the range cut into pieces where
  ``w dT > 0.5``. A certified step: the distance of the hull from 0 (a lower bound from a
  separating direction) exceeds the bound on ``|dp/dw|`` over the box times the step;
  beyond a proven tail ``|C| < |P|`` for every member. Where the hull reaches 0 the box
  is split (widest relative range first); a vertex or centre of a failing piece with a
  right-half-plane root is a counterexample, confirmed by the plain verifier. When the
  splitting budget runs out the answer is "inconclusive".
* **Margins and ψ, searched.** The disk margins of L1, L2 (and of the joint loop when
  required) and the ψ needed by the nominal and design-model joint port: the worst case
  over the box from the vertices, a scrambled Sobol sample and a bounded Nelder–Mead
  refinement from the worst points. Reported with the point and frequency, labelled
  "searched": no bound proves it.
* **Scheduled gains.** Wherever ``gains`` is taken, a gain map (an object with
  ``parameter``, ``vertices(box)`` and ``at(point)``, e.g.
  :class:`synth.analysis.scheduled.CellGains`) may stand instead: the gains then depend on
  one plant parameter, the characteristics over a sub-box are the coefficient arrays at
  its plant vertices times the gain map's vertex gains (affine gains: docs/theory.md
  §15), and each searched point runs the gains the map gives there.
* **Robust stability margin** (``robstab``'s sense): the factor by which the box may be
  scaled about the nominal point and stay certified stable — a certified lower bound,
  an upper bound from a counterexample, and the destabilising parameters.

This module never imports the optimiser.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import numpy as np

from ..core import budget
from ..core.model import DesignModel, Gains, Plant, characteristic_quasipolynomials, margin_loops
from ..core.requirements import Requirements
from ..core.uncertainty import UncertaintyBox, shown_value
from .checks import FAIL, PASS, Check, CheckedVerdict, CheckKey, robust_stability_key, stability_key
from .delay import nyquist_rhp_count
from .margins import joint_loop_margin, loop_margins, required_disk_radius
from .parameter_margins import family_tail_frequency
from .relaxed_phase import design_psi_required, nominal_psi_required
from .theory import theorem1_passive, theorem3

CERTIFIED, COUNTEREXAMPLE, INCONCLUSIVE = "certified", "counterexample", "inconclusive"
ARC_PIECE = 0.5  # rad: largest w dT of one delay piece (its triangle then hugs the arc)
MAX_BOXES = 400  # sub-boxes per characteristic before "inconclusive (budget)"
MAX_ARC_PIECES = 16  # delay pieces per frequency; a wider delay range is split as a box side
MAX_GRID = 60_000  # frequencies per sub-box check
DEPENDS = {"denominator": ("Jm", "Bm", "delay", "filter"),
           "numerator": ("Jm", "Bm", "Ks", "delay", "filter"),
           "joint": ("Jm", "Bm", "Ks", "Jj", "delay", "filter")}


@dataclass(frozen=True)
class Family:
    """One characteristic over a box: coefficient arrays at the box's plant vertices."""

    name: str
    nominal: bool  # the delay-free, filter-free polynomial of docs/theory.md §1
    P: np.ndarray  # (vertices, m + 1), highest power first
    C: np.ndarray  # (vertices, m + 1), padded
    delay_range: tuple[float, float]


def scheduled_parameter(gains) -> str | None:
    """The plant parameter a gain map depends on (None for fixed :class:`Gains`)."""
    return None if isinstance(gains, Gains) else gains.parameter


def gains_at(gains, point: dict[str, float]) -> Gains:
    """The gains at a box point: ``gains`` itself, or what a gain map runs there."""
    return gains if isinstance(gains, Gains) else gains.at(point)


def depends(name: str, gains) -> tuple[str, ...]:
    """The parameters characteristic ``name`` depends on (with a gain map's parameter)."""
    scheduled = scheduled_parameter(gains)
    return DEPENDS[name] + ((scheduled,) if scheduled and scheduled not in DEPENDS[name]
                            else ())


def _family(name: str, nominal: bool, box: UncertaintyBox, gains, plant: Plant,
            design: DesignModel) -> Family:
    names = [n for n in box.names if n in depends(name, gains) and n != "delay"
             and not (nominal and n == "filter")]
    sub = UncertaintyBox({n: box.ranges[n] for n in names}, box.nominal)
    # a gain map: the coefficients are affine in its vertex gains (docs/theory.md §15)
    vertex_gains = (gains,) if isinstance(gains, Gains) else gains.vertices(box)
    P_rows, C_rows = [], []
    for vertex in sub.vertices():
        at_plant, at_design = box.model_at(vertex, plant, design)
        if nominal:
            at_design = DesignModel()
        for vertex_gain in vertex_gains:
            quasi = characteristic_quasipolynomials(at_plant, vertex_gain, at_design)[name]
            P_rows.append(quasi.P)
            C_rows.append(np.pad(quasi.C, (len(quasi.P) - len(quasi.C), 0)))
    if nominal:
        delays = (0.0, 0.0)
    else:
        delays = box.ranges.get("delay", (design.delay_s, design.delay_s))
    P, C = np.array(P_rows), np.array(C_rows)
    if nominal:  # a polynomial: P + C with no delay
        P, C = P + C, np.zeros_like(C)
    return Family(name, nominal, P, C, delays)


def _values(family: Family, w: np.ndarray) -> np.ndarray:
    """Hull points ``(len(w), pieces, vertices * 3)`` of the value set at each ``w``."""
    s = 1j * w
    powers = s[:, None] ** np.arange(family.P.shape[1] - 1, -1, -1)[None, :]
    P = powers @ family.P.T  # (n, V)
    C = powers @ family.C.T
    T0, T1 = family.delay_range
    if T1 == T0:
        z = np.exp(-s * T0)[:, None, None]  # one piece, one point
    else:
        pieces = int(max(1, math.ceil(float(w.max()) * (T1 - T0) / ARC_PIECE)))
        edges = T0 + (T1 - T0) * np.arange(pieces + 1) / pieces
        a, b = edges[:-1][None, :], edges[1:][None, :]
        ww = w[:, None]
        half = ww * (b - a) / 2
        apex = np.exp(-1j * ww * (a + b) / 2) / np.cos(np.minimum(half, 1.5))
        z = np.stack([np.exp(-1j * ww * a), np.exp(-1j * ww * b), apex], axis=2)  # (n, K, 3)
    return (P[:, None, :, None] + z[:, :, None, :] * C[:, None, :, None]).reshape(
        len(w), z.shape[1], -1)


def hull_distance_lower_bound(points: np.ndarray) -> np.ndarray:
    """A lower bound of the distance from 0 to the convex hull of each row of complex
    ``points`` (last axis); ``<= 0`` when the hull may contain 0.

    The points lie in an open half-plane iff their arguments leave a gap larger than pi;
    the direction ``u`` opposite that gap's middle separates them, and
    ``min Re(conj(u) p)`` bounds every hull point's modulus from below.
    """
    angles = np.sort(np.angle(points), axis=-1)
    gaps = np.diff(angles, axis=-1, append=angles[..., :1] + 2 * np.pi)
    widest = np.argmax(gaps, axis=-1)
    gap = np.take_along_axis(gaps, widest[..., None], axis=-1)[..., 0]
    start = np.take_along_axis(angles, widest[..., None], axis=-1)[..., 0]
    centre = start + gap / 2 + np.pi  # opposite the gap's middle
    u = np.exp(1j * centre)
    bound = np.min(np.real(np.conj(u)[..., None] * points), axis=-1)
    return np.where(gap > np.pi, bound, 0.0)


def exact_hull_distance(points: np.ndarray) -> float:
    """The distance from 0 to the convex hull of complex ``points`` (one row): 0 when the
    hull holds 0, else the nearest of the segments between two points (the nearest hull
    point lies on an edge, and every edge is such a segment)."""
    if hull_distance_lower_bound(points[None, :])[0] <= 0:
        return 0.0
    a, b = points[:, None], points[None, :]
    edge = b - a
    length = np.maximum(np.abs(edge) ** 2, 1e-300)
    t = np.clip(np.real(-a * np.conj(edge)) / length, 0.0, 1.0)
    return float(np.abs(a + t * edge).min())


def _closest_approach(family: Family, grid: np.ndarray, lower: np.ndarray
                      ) -> tuple[float, float]:
    """The smallest normalised hull distance ``dist(0, hull) / max |vertex value|`` at the
    grid points where the lower bound is smallest: (distance, frequency)."""
    best = (math.inf, math.nan)
    candidates = np.argsort(lower)[:32]
    values = _values(family, grid[candidates])
    for row, index in enumerate(candidates):
        scale = float(np.abs(values[row]).max())
        distance = min(exact_hull_distance(piece) for piece in values[row]) / scale
        best = min(best, (distance, float(grid[index])))
    return best


def _derivative_bound(family: Family, w: np.ndarray) -> np.ndarray:
    """``max |d p(jw)/dw|`` over the family on ``[0, w]`` (coefficient-wise maxima)."""
    m = family.P.shape[1] - 1
    P_abs, C_abs = np.abs(family.P).max(axis=0), np.abs(family.C).max(axis=0)
    powers = np.arange(m, -1, -1)
    dP = np.polyval((P_abs * powers)[:-1], w) if m else 0 * w
    dC = np.polyval((C_abs * powers)[:-1], w) if m else 0 * w
    return dP + dC + family.delay_range[1] * np.polyval(C_abs, w)


@dataclass
class Exclusion:
    """Zero exclusion over a sub-box: failing frequency steps (empty: certified)."""

    failing: list[tuple[float, float]]
    grid_points: int
    budget_hit: bool = False
    closest: tuple[float, float] = (math.inf, math.nan)  # normalised hull distance, rad/s


def _distances(family: Family, grid: np.ndarray) -> np.ndarray:
    """The hull-distance lower bound at each frequency, in chunks (bounded memory)."""
    return np.concatenate([hull_distance_lower_bound(_values(family, chunk)).min(axis=-1)
                           for chunk in np.array_split(grid, max(1, grid.size // 2048))])


def _check(family: Family, intervals: list[tuple[float, float]], natural: float) -> Exclusion:
    failing, points, closest = [], 0, (math.inf, math.nan)
    T1 = family.delay_range[1]
    for lo, hi in intervals:
        if (hi - lo) * T1 / 0.5 > MAX_GRID:
            return Exclusion([*failing, (lo, hi)], points, True)
        grid = np.geomspace(max(lo, 1e-6 * natural), hi, 128)
        if T1 > 0:
            grid = np.union1d(grid, np.arange(lo, hi, 0.5 / T1))
        grid = np.union1d(grid, [lo, hi])
        while True:
            budget.check("robust stability")
            if grid.size > MAX_GRID:
                return Exclusion([*failing, (lo, hi)], points + grid.size, True)
            distance = _distances(family, grid)
            bound = _derivative_bound(family, grid[1:])
            steps = np.diff(grid)
            certified = distance[:-1] > bound * steps
            # the hull reaches 0, or the step is at the float resolution: split the box
            touching = ((distance[:-1] <= 0) | (distance[1:] <= 0)
                        | (steps <= 1e-9 * grid[1:]))
            refine = ~certified & ~touching
            if not refine.any():
                break
            grid = np.union1d(grid, 0.5 * (grid[:-1] + grid[1:])[refine])
        points += grid.size
        for index in np.nonzero(~certified)[0]:
            failing.append((float(grid[index]), float(grid[index + 1])))
        if not closest[0] <= 0:  # the first sub-box's closest approach (reported)
            scale = np.concatenate([np.abs(_values(family, chunk)).max(axis=(1, 2)) for chunk
                                    in np.array_split(grid, max(1, grid.size // 2048))])
            closest = min(closest, _closest_approach(family, grid, distance / scale))
    return Exclusion(merge_intervals(failing), points, closest=closest)


def worst_case_checks(worst: dict, keys: dict) -> list[Check]:
    """One searched check per worst case found over a box (``keys``: metric -> check key):
    fail beyond its limit, pass within it when the search finished, else inconclusive."""
    found = []
    for name, w in worst.items():
        status = FAIL if w.fails else PASS if w.passes and not w.stopped else INCONCLUSIVE
        found.append(Check.of(keys[name], status, True, SEARCHED,
                              f"{w.value:.4g}" + (f" (stopped: {w.stopped})" if w.stopped
                                                  else ""), f"{w.limit:.4g}",
                              {"worst_case": w.to_dict()}))
    return found


def worst_case_lines(worst: dict, undecided: bool = False) -> list[str]:
    """What the worst cases found over a box say in a verdict's summary: each failing one
    with its plant and frequency, each search stopped early; with ``undecided``, also each
    that neither passes nor fails (a member the verifier could not decide)."""
    lines = []
    for w in worst.values():
        if w.stopped and not w.fails:
            lines.append(f"{w.metric}: search stopped early ({w.stopped})")
        if w.fails:
            lines.append(f"{w.metric} {w.value:.4g} beyond its limit {w.limit:.4g} at "
                         f"{describe_point(w.point)}"
                         + (f", {w.at_rad_s:.5g} rad/s" if w.at_rad_s else ""))
        elif undecided and not w.passes and not w.stopped:
            lines.append(f"{w.metric}: undecided at some member (inconclusive)")
    return lines


def merge_intervals(intervals: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """Overlapping ``(lo, hi)`` intervals joined, sorted (frequency bands, θ arcs)."""
    merged: list[tuple[float, float]] = []
    for lo, hi in sorted(intervals):
        if merged and lo <= merged[-1][1]:
            merged[-1] = (merged[-1][0], max(hi, merged[-1][1]))
        else:
            merged.append((lo, hi))
    return merged


@dataclass
class StabilityCertificate:
    """Zero exclusion over the whole box for one characteristic."""

    name: str
    status: str  # certified | counterexample | inconclusive
    boxes: int
    grid_points: int
    tail_from_rad_s: float
    counterexample: dict | None = None  # parameter point
    counterexample_rhp_roots: int | None = None
    failing_rad_s: float | None = None
    reason: str = ""
    hull_distance: float | None = None  # normalised, of the whole box's hull (unsplit)
    hull_distance_at_rad_s: float | None = None
    key: CheckKey | None = None  # the plain verifier's check of this characteristic
    family: tuple[str, bool] = ("", False)  # (characteristic, nominal)

    def to_dict(self) -> dict:
        return {"status": self.status, "sub_boxes": self.boxes, "grid_points": self.grid_points,
                "normalised_hull_distance": self.hull_distance,
                "hull_distance_at_rad_s": self.hull_distance_at_rad_s,
                "tail_from_rad_s": self.tail_from_rad_s, "counterexample": self.counterexample,
                "counterexample_rhp_roots": self.counterexample_rhp_roots,
                "failing_rad_s": self.failing_rad_s, "reason": self.reason}


def _rhp_at(point: dict, name: str, nominal: bool, box: UncertaintyBox, plant: Plant,
            gains, design: DesignModel) -> int | None:
    at_plant, at_design = box.model_at(point, plant, design)
    if nominal:
        at_design = DesignModel()
    quasi = characteristic_quasipolynomials(at_plant, gains_at(gains, point), at_design)
    return nyquist_rhp_count(quasi[name]).rhp_roots


def certify_stability(name: str, nominal: bool, box: UncertaintyBox, plant: Plant,
                      gains, design: DesignModel, max_boxes: int = MAX_BOXES
                      ) -> StabilityCertificate:
    """Zero exclusion with box splitting (module docstring); assumes the nominal member
    of ``box`` is stable (the plain verifier checks it)."""
    return replace(_certify_stability(name, nominal, box, plant, gains, design, max_boxes),
                   key=stability_key(name, nominal), family=(name, nominal))


def _certify_stability(name, nominal, box, plant, gains, design, max_boxes):
    label = f"{'nominal' if nominal else 'design'} {name}"
    relevant = [n for n in box.names if n in depends(name, gains) and not (nominal and n in
                                                                    ("delay", "filter"))]
    box = UncertaintyBox({n: box.ranges[n] for n in relevant}, box.nominal)
    whole = _family(name, nominal, box, gains, plant, design)
    tail = family_tail_frequency(list(whole.P), list(whole.C))
    natural = math.sqrt(plant.Ks / plant.Jm)
    if not relevant:
        return StabilityCertificate(label, CERTIFIED, 0, 0, tail, reason="no uncertain "
                                    "parameter enters it (the plain verifier decides)")
    queue = [(box, [(0.0, tail)])]
    boxes = points = 0
    closest = None  # the first checked sub-box's closest approach (the whole box's hull)
    while queue:
        piece, intervals = queue.pop(0)
        boxes += 1
        if boxes > max_boxes:
            return StabilityCertificate(label, INCONCLUSIVE, boxes, points, tail,
                                        reason=f"splitting budget ({max_boxes} sub-boxes)")
        if "delay" in piece.names:  # keep the delay arc in few triangles: split it first
            low, high = piece.ranges["delay"]
            if intervals[-1][1] * (high - low) / ARC_PIECE > MAX_ARC_PIECES:
                queue.extend((half, intervals) for half in piece.split("delay"))
                continue
        try:
            result = _check(_family(name, nominal, piece, gains, plant, design), intervals,
                            natural)
        except budget.BudgetExceeded as err:
            return StabilityCertificate(label, INCONCLUSIVE, boxes, points, tail,
                                        reason=f"{err.kind}: {err}")
        points += result.grid_points
        closest = closest or result.closest
        if not result.failing:
            continue
        for point in [*piece.vertices(), {n: 0.5 * sum(piece.ranges[n]) for n in piece.names}]:
            count = _rhp_at(point, name, nominal, box, plant, gains, design)
            if count:
                return StabilityCertificate(label, COUNTEREXAMPLE, boxes, points, tail, point,
                                            count, result.failing[0][0],
                                            hull_distance=closest[0] if closest else None,
                                            hull_distance_at_rad_s=closest[1] if closest
                                            else None)
        if result.budget_hit:
            return StabilityCertificate(label, INCONCLUSIVE, boxes, points, tail,
                                        failing_rad_s=result.failing[0][0],
                                        reason="frequency budget reached")
        widest = piece.widest()
        for half in piece.split(widest):
            queue.append((half, result.failing))
    return StabilityCertificate(label, CERTIFIED, boxes, points, tail,
                                hull_distance=closest[0] if closest else None,
                                hull_distance_at_rad_s=closest[1] if closest else None)


# ------------------------------------------------------------------ searched worst cases


# each searched metric (its name is its key in ``worst_case``) and what its limit is
METRIC_KINDS = {"L1 disk": "disk", "L2 disk": "disk", "joint loop disk": "joint disk",
                "nominal psi needed": "psi", "design psi needed": "psi",
                "Theorem 3 psi needed": "psi", "Theorem 1 passive": "passive",
                # the digital robust verifier's (synth.analysis.robust_digital)
                "digital L1 disk": "disk", "digital L2 disk": "disk",
                "digital joint loop disk": "joint disk", "fundamental psi needed": "psi"}
METRIC_KEYS = {"L1 disk": CheckKey.ROBUST_L1_DISK, "L2 disk": CheckKey.ROBUST_L2_DISK,
               "joint loop disk": CheckKey.ROBUST_JOINT_DISK,
               "nominal psi needed": CheckKey.ROBUST_NOMINAL_PSI,
               "design psi needed": CheckKey.ROBUST_DESIGN_PSI,
               "Theorem 3 psi needed": CheckKey.ROBUST_THEOREM3,
               "Theorem 1 passive": CheckKey.ROBUST_THEOREM1}
SEARCHED = "searched (vertices, Sobol sample, Nelder-Mead refinement)"


def _metrics(plant: Plant, gains: Gains, design: DesignModel, requirements: Requirements,
             wanted: tuple[str, ...]) -> dict[str, tuple[float, float | None]]:
    """Slack (>= 0 meets the requirement) and the frequency of each wanted metric."""
    alpha = required_disk_radius(math.radians(requirements.phase_margin_deg))
    out = {}
    loops = margin_loops(plant, gains, design)
    for loop in ("L1", "L2"):
        if f"{loop} disk" in wanted:
            m = loop_margins(loops[loop])
            out[f"{loop} disk"] = (m.disk - alpha, m.disk_at_rad_s)
    if "joint loop disk" in wanted:
        j = joint_loop_margin(plant, gains, design)
        out["joint loop disk"] = ((j.disk - requirements.joint_margin, j.disk_at_rad_s)
                                  if j else (-math.inf, None))
    if "nominal psi needed" in wanted:
        out["nominal psi needed"] = (requirements.psi_rad - nominal_psi_required(plant, gains),
                                     None)
    if "design psi needed" in wanted:
        d = design_psi_required(plant, gains, design)
        out["design psi needed"] = (requirements.psi_rad - d.psi_required, d.worst_rad_s)
    if "Theorem 3 psi needed" in wanted:  # at the passive-band edge, as the verifier does
        t3 = theorem3(plant, gains, requirements.psi_rad)
        slack = requirements.psi_rad - t3.psi_required
        out["Theorem 3 psi needed"] = (slack if t3.passed else min(slack, -1e-12), t3.wc)
    if "Theorem 1 passive" in wanted:
        out["Theorem 1 passive"] = (0.0 if theorem1_passive(plant, gains) else -1.0, None)
    return out


@dataclass
class WorstCase:
    """The worst value of one margin or ψ over the box, as searched."""

    metric: str
    slack: float  # measured - limit (disks) or psi - needed (ψ); >= 0 passes
    value: float
    limit: float
    point: dict | None
    at_rad_s: float | None
    evaluations: int
    stopped: str = ""  # the search ended early (time limit or budget): fewer points seen

    @property
    def passes(self) -> bool:
        return self.slack >= 0

    @property
    def fails(self) -> bool:
        return self.slack < 0  # nan (nothing evaluated) neither passes nor fails

    def to_dict(self) -> dict:
        return {"worst": self.value, "limit": self.limit, "passes": self.passes,
                "point": self.point, "at_rad_s": self.at_rad_s,
                "evaluations": self.evaluations, "stopped_early": self.stopped or None,
                "method": SEARCHED}


def _as_value(metric: str, slack: float, requirements: Requirements) -> tuple[float, float]:
    kind = METRIC_KINDS[metric]
    if kind == "passive":
        return (1.0 if slack >= 0 else 0.0), 1.0
    if kind == "psi":
        return requirements.psi_rad - slack, requirements.psi_rad
    limit = (requirements.joint_margin if kind == "joint disk"
             else required_disk_radius(math.radians(requirements.phase_margin_deg)))
    return slack + limit, limit


def search_worst_cases(box: UncertaintyBox, plant: Plant, gains, design: DesignModel,
                       requirements: Requirements, samples: int = 32, refine: int = 24
                       ) -> dict[str, WorstCase]:
    """Worst case of each required margin and ψ over ``box`` (searched; module docstring)."""
    wanted = ["L1 disk", "L2 disk", "nominal psi needed"]
    if requirements.joint_margin > 0:
        wanted.append("joint loop disk")
    wanted.append({"design": "design psi needed", "theorem3": "Theorem 3 psi needed",
                   "passive": "Theorem 1 passive"}[requirements.certificate])

    def metrics(point, which):
        at_plant, at_design = box.model_at(point, plant, design)
        return _metrics(at_plant, gains_at(gains, point), at_design, requirements, which)

    return search_box(box, metrics, tuple(wanted), requirements, samples, refine)


def search_box(box: UncertaintyBox, metrics, wanted: tuple[str, ...],
               requirements: Requirements, samples: int = 32, refine: int = 24
               ) -> dict[str, WorstCase]:
    """The worst case of each ``wanted`` metric over ``box``, searched: the nominal point,
    the vertices, ``samples`` scrambled Sobol points, then a bounded Nelder–Mead refinement
    from each metric's worst point. ``metrics(point, which)`` returns ``{metric: (slack,
    frequency)}`` for the metrics in ``which`` (slack >= 0 meets the requirement); the
    continuous (:func:`search_worst_cases`) and the digital robust verifier
    (:mod:`synth.analysis.robust_digital`) share this search."""
    from scipy.optimize import minimize

    seen: list[tuple[dict, dict]] = []

    def evaluate(point, which=wanted):
        result = metrics(point, which)
        seen.append((point, result))
        return result

    stopped = ""
    try:
        for point in [box.nominal_point(), *box.vertices(), *box.sample(samples)]:
            evaluate(point)
    except budget.BudgetExceeded as err:
        stopped = f"{err.kind}: {err}"
    worst = {}
    for metric in wanted:
        if not any(metric in r for _, r in seen):
            worst[metric] = WorstCase(metric, math.nan, math.nan, math.nan, None, None, 0,
                                      stopped or "not evaluated")
            continue
        start_point = min((r[metric][0], i) for i, (_, r) in enumerate(seen)
                          if metric in r)[1]
        start_point = seen[start_point][0]
        if box.names and refine > 0 and not stopped:
            def objective(u, metric=metric):
                point = box.from_unit(np.clip(u, 0, 1))
                return evaluate(point, (metric,))[metric][0]

            try:
                minimize(objective, box.to_unit(start_point), method="Nelder-Mead",
                         bounds=[(0, 1)] * len(box.names),
                         options={"maxfev": refine, "xatol": 1e-3, "fatol": 1e-6})
            except budget.BudgetExceeded as err:
                stopped = f"{err.kind}: {err}"
        best_slack, best_point, best_w = math.inf, None, None
        count = 0
        for point, result in seen:
            if metric in result:
                count += 1
                if result[metric][0] < best_slack:
                    best_slack, best_point, best_w = result[metric][0], point, result[metric][1]
        value, limit = _as_value(metric, best_slack, requirements)
        worst[metric] = WorstCase(metric, best_slack, value, limit, best_point, best_w, count,
                                  stopped)
    return worst


# ------------------------------------------------------------------ the verdict


@dataclass
class RobustMargin:
    """``robstab``-style: the box scaled by ``k`` about the nominal point stays stable for
    ``k <= lower`` (certified); at ``upper`` a counterexample exists (None: none found)."""

    lower: float
    upper: float | None
    destabilising: dict | None
    characteristic: str | None
    at_rad_s: float | None = None  # where the hull first reached 0 at the upper bound

    def to_dict(self) -> dict:
        return {"lower_bound": self.lower, "upper_bound": self.upper,
                "destabilising_point": self.destabilising,
                "destabilised_characteristic": self.characteristic,
                "destabilising_rad_s": self.at_rad_s,
                "meaning": "the uncertainty box scaled by k about the nominal point is "
                           "certified stable for k <= lower_bound; a plant at upper_bound "
                           "is unstable"}


@dataclass
class RobustVerdict(CheckedVerdict):
    """The robust verifier's answer (see module docstring)."""

    box: UncertaintyBox
    nominal_verified: bool
    stability: list[StabilityCertificate]
    worst: dict[str, WorstCase]
    margin: RobustMargin | None
    confirmed: dict | None  # the plain verifier's verdict at a counterexample
    seconds: float

    @property
    def stability_status(self) -> str:
        statuses = {c.status for c in self.stability}
        if COUNTEREXAMPLE in statuses:
            return COUNTEREXAMPLE
        return INCONCLUSIVE if INCONCLUSIVE in statuses else CERTIFIED

    @property
    def checks(self) -> list[Check]:
        """The verdict as checks (the contract of every verdict, :class:`CheckedVerdict`):
        the nominal point, the zero exclusion of each characteristic over the box, each
        searched worst case; all required. ``verified`` only when each passes; "not
        verified" when the nominal point fails, a counterexample is found or a worst case
        is beyond its limit; else "inconclusive"."""
        found = [Check.of(CheckKey.ROBUST_NOMINAL, PASS if self.nominal_verified else FAIL,
                          True, "the verifier at the nominal point",
                          "verified" if self.nominal_verified else "not verified", "verified")]
        for c in self.stability:
            status = {CERTIFIED: PASS, COUNTEREXAMPLE: FAIL}.get(c.status, INCONCLUSIVE)
            measured = (f"{c.status}: {c.boxes} sub-boxes, {c.grid_points} frequencies"
                        + (f" ({c.reason})" if c.reason else ""))
            found.append(Check.of(robust_stability_key(*c.family), status, True,
                                  "zero exclusion over the box (certified)", measured,
                                  "no root crosses", {"certificate": c.to_dict()}))
        return found + worst_case_checks(self.worst, METRIC_KEYS)

    @property
    def worst_points(self) -> list[dict]:
        """Box points where a check is violated or worst, most violated first."""
        points = [c.counterexample for c in self.stability if c.counterexample]
        ranked = sorted(self.worst.values(), key=lambda w: w.slack)
        points += [w.point for w in ranked if w.point is not None]
        unique: list[dict] = []
        for p in points:
            if p not in unique:
                unique.append(p)
        return unique

    def failures(self) -> list[str]:
        """One line per broken requirement: which parameter corner breaks what."""
        lines = []
        for c in self.stability:
            if c.status == COUNTEREXAMPLE:
                lines.append(f"{c.name} unstable ({c.counterexample_rhp_roots} RHP roots) at "
                             f"{describe_point(c.counterexample)}")
            elif c.status == INCONCLUSIVE:
                lines.append(f"{c.name}: stability inconclusive ({c.reason})")
        return lines + worst_case_lines(self.worst)

    def to_dict(self) -> dict:
        return {"uncertainty": self.box.to_dict(), "verified": self.verified,
                "status": self.status, "nominal_verified": self.nominal_verified,
                "stability_status": self.stability_status,
                "stability": {c.name: c.to_dict() for c in self.stability},
                "worst_case": {k: w.to_dict() for k, w in self.worst.items()},
                "robust_stability_margin": self.margin.to_dict() if self.margin else None,
                "counterexample_confirmed": self.confirmed,
                "failures": self.failures(), "robust_seconds": self.seconds}


def describe_point(point: dict | None) -> str:
    """A parameter point in words with units, e.g. "Jj 0.232, delay 1.1 ms"."""
    if not point:
        return "the nominal point"
    return ", ".join(f"{name} {shown_value(name, value, unit=name in ('delay', 'filter'))}"
                     for name, value in point.items())


FAMILY_NAMES = tuple((n, nominal) for nominal in (True, False)
                     for n in ("denominator", "numerator", "joint"))


def certify_box(box: UncertaintyBox, plant: Plant, gains, design: DesignModel,
                max_boxes: int = MAX_BOXES) -> list[StabilityCertificate]:
    """Zero exclusion of all six characteristics over ``box``; stops at a counterexample."""
    found = []
    for name, nominal in FAMILY_NAMES:
        certificate = certify_stability(name, nominal, box, plant, gains, design, max_boxes)
        found.append(certificate)
        if certificate.status == COUNTEREXAMPLE:
            break
    return found


def robust_margin(box: UncertaintyBox, plant: Plant, gains: Gains, design: DesignModel,
                  first: list[StabilityCertificate], steps: int = 4,
                  max_boxes: int = 120, certify=None) -> RobustMargin:
    """Bisection on the scale factor ``k`` of the box (``robstab``'s stability margin).

    ``certify(box, max_boxes)`` certifies a scaled box (default: :func:`certify_box` on the
    continuous characteristics; the digital robust verifier passes its own)."""
    if certify is None:
        def certify(scaled, budget_boxes):
            return certify_box(scaled, plant, gains, design, budget_boxes)

    def status(certificates):
        return next((c for c in certificates if c.status != CERTIFIED), None)

    lower, upper, destabilised = 0.0, None, None
    failed = status(first)
    if failed is None:
        lower, k = 1.0, 2.0
    else:
        k = 0.5
        if failed.status == COUNTEREXAMPLE:
            upper, destabilised = 1.0, failed
    for _ in range(steps):
        if budget.remaining_s() <= 0:
            break
        failed = status(certify(box.scaled(k), max_boxes))
        if failed is None:
            lower = k
        elif failed.status == COUNTEREXAMPLE:
            upper, destabilised = k, failed
        k = 0.5 * (lower + upper) if upper is not None else 2 * k
        if upper is not None and upper - lower < 0.05 * upper:
            break
    if destabilised is None:
        return RobustMargin(lower, upper, None, None)
    return RobustMargin(lower, upper, destabilised.counterexample, destabilised.name,
                        destabilised.failing_rad_s)


def verify_robust(plant: Plant, gains: Gains, design: DesignModel,
                  requirements: Requirements, box: UncertaintyBox,
                  margin_steps: int = 4, environment=None) -> RobustVerdict:
    """Robust verification of ``gains`` over ``box`` (module docstring; docs/theory.md §11).

    Stability of the six characteristics is certified for the whole box by zero exclusion;
    the margins and ψ are searched (vertices, Sobol points, Nelder–Mead) for their worst
    case; the robust stability margin is bisected on the box's scale factor.

    Parameters
    ----------
    plant : Plant
        The nominal SEA: ``Jm`` [kg m^2], ``Bm`` [Nm s/rad], ``Ks`` [Nm/rad], ``Jj``
        [kg m^2].
    gains : Gains
        ``K1``, ``K2`` [Nm/rad], ``B1``, ``B2`` [Nm s/rad].
    design : DesignModel
        Nominal delay [s] and filter cutoff [rad/s].
    requirements : Requirements
        ψ [rad], phase margin [deg], certificate, joint margin (dimensionless).
    box : UncertaintyBox
        Ranges of ``Jm`` [kg m^2], ``Bm`` [Nm s/rad], ``Ks`` [Nm/rad], ``Jj`` [kg m^2],
        ``delay`` [s], ``filter`` [rad/s].
    margin_steps : int
        Bisection steps of the robust stability margin (the box's scale factor,
        dimensionless).
    environment : Environment, optional
        Stiffness [Nm/rad], damping [Nm s/rad] and inertia [kg m^2] the joint touches,
        checked for coupled stability at the nominal point only.

    Returns
    -------
    RobustVerdict
        ``verified`` only when the nominal point verifies, stability is certified for the
        whole box, and every searched worst case meets its requirement; the worst points
        (plants, with the check they break) and the robust stability margin (certified
        lower bound, counterexample upper bound; dimensionless scale factors).
    """
    from .verify import verify

    start = time.perf_counter()
    box = box.with_width()  # a zero-width range is no uncertainty
    nominal = verify(plant, gains, design, requirements, environment=environment)
    stability = certify_box(box, plant, gains, design) if nominal.verified else []
    confirmed = None
    counterexample = next((c for c in stability if c.status == COUNTEREXAMPLE), None)
    if counterexample is not None:
        at_plant, at_design = box.model_at(counterexample.counterexample, plant, design)
        check = verify(at_plant, gains, at_design, requirements)
        confirmed = {"point": counterexample.counterexample, "verified": check.verified,
                     "failed_checks": [c.name for c in check.failed()],
                     "confirms": counterexample.key in check.failed_keys()}
    worst = search_worst_cases(box, plant, gains, design, requirements) if box.names else {}
    margin = (robust_margin(box, plant, gains, design, stability, margin_steps)
              if nominal.verified and margin_steps > 0 and box.names else None)
    return RobustVerdict(box, nominal.verified, stability, worst, margin, confirmed,
                         time.perf_counter() - start)
