"""Near-boundary cases (issue 11): bisect a gain to a stability crossing, a margin limit
or a ψ limit with an independent oracle, step 0.1 % off to either side, and ask the
verifier. It must agree with the oracle or say "inconclusive" — never "pass" where the
oracle says the requirement fails.

Oracles, none of which shares code with the verifier: numpy's eigenvalue roots for the
nominal polynomials; for delay, a winding count of ``p`` around the boundary of a
right-half-plane box (adaptive contour, not the jω-axis count of ``synth.analysis.delay``);
brute-force dense sampling polished by ``scipy.optimize.minimize_scalar`` for the disk
margin and for the ψ the joint port needs (phase of python-control's frequency response).
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from scipy.optimize import minimize_scalar

from synth.analysis.verify import FAIL, INCONCLUSIVE, PASS, verify
from synth.core.model import DesignModel, Gains, Plant
from synth.core.problem import Requirements
from synth.synthesis.optimize import pole_placement_gains

STEP = 1e-3  # 0.1 % off the boundary
RESULTS: dict[str, list[str]] = {}  # case kind -> outcome per side, for the rate printout


def _cases(count: int, seed: int):
    """Plants near Table I and pole-placed gains (deterministic)."""
    rng = np.random.default_rng(seed)
    for _ in range(count):
        plant = Plant(*(v * rng.uniform(0.6, 1.6) for v in (0.44, 17.9, 1180.0, 0.29)))
        gains = pole_placement_gains(plant, rng.uniform(60, 300), rng.uniform(0.8, 3.0),
                                     rng.uniform(0.3, 0.9))
        yield rng, plant, gains


def _scaled(gains: Gains, which: tuple[str, ...], m: float) -> Gains:
    values = gains.as_dict()
    return Gains(**{k: v * m if k in which else v for k, v in values.items()})


def _bisect(ok, low: float, high: float, iterations: int = 60) -> float:
    """The boundary between ``low`` and ``high`` where ``ok`` changes (geometric)."""
    side = ok(low)
    assert ok(high) != side
    for _ in range(iterations):
        middle = math.sqrt(low * high)
        value = ok(middle)
        if value is None:  # the oracle cannot resolve a root this close to the axis
            return middle
        low, high = (middle, high) if value == side else (low, middle)
    return math.sqrt(low * high)


def _bracket(ok, start: float = 1.0, factor: float = 1.5, limit: int = 40):
    """A multiplier, growing (or shrinking) from ``start``, where ``ok`` changes."""
    side, m = ok(start), start
    for _ in range(limit):
        m *= factor
        if ok(m) != side:
            return m
    return None


def _record(kind: str, status: str, truth: bool | None) -> None:
    """Assert the verifier's answer against the oracle's, and count it."""
    assert truth is not None, "the oracle must decide 0.1 % off the boundary"
    assert status == (PASS if truth else FAIL) or status == INCONCLUSIVE, (kind, status, truth)
    RESULTS.setdefault(kind, []).append(status)


def _status(verdict, name: str) -> str:
    return next(c.status for c in verdict.checks if c.name == name)


# ------------------------------------------------------------------ oracles


def _numpy_stable(coefficients) -> bool:
    return bool(np.max(np.roots(coefficients).real) < 0)


def _box_winding(p, radius: float, points: int = 4096) -> int | None:
    """Zeros of ``p`` inside ``[0, radius] x [-radius, radius]``: the winding number of
    ``p`` along the box boundary, refined until no step turns by more than 0.3 rad
    (None when 40 halvings do not get there: a zero on the boundary, to this precision)."""
    corners = [0 - 1j * radius, radius - 1j * radius, radius + 1j * radius, 1j * radius,
               -1j * radius]
    path = np.concatenate([np.linspace(a, b, points, endpoint=False)
                           for a, b in itertools.pairwise(corners)]
                          + [np.array([corners[-1]])])
    for _ in range(40):
        values = p(path)
        turns = np.abs(np.angle(values[1:] / values[:-1]))
        coarse = turns > 0.3
        if not coarse.any():
            return round(float(np.sum(np.angle(values[1:] / values[:-1]))) / (2 * math.pi))
        path = np.insert(path, np.flatnonzero(coarse) + 1, 0.5 * (path[:-1] + path[1:])[coarse])
    return None


def _denominator_oracle(plant: Plant, gains: Gains, delay_s: float) -> bool | None:
    """Stable iff no zero of ``Jm s^2 + Bm s + e^{-sT}(B1 s + K1)`` in a box holding the
    whole closed right half-plane's zeros (beyond ``radius``, ``|P| > |C| >= |e^{-sT} C|``),
    the axis itself shifted by -1e-9 so that the root at 0 of ``P`` alone is not counted."""
    radius = 20 * (abs(gains.B1) + plant.Bm + math.sqrt(abs(gains.K1) * plant.Jm)) / plant.Jm

    def p(s):
        s = s - 1e-9
        return plant.Jm * s**2 + plant.Bm * s + np.exp(-s * delay_s) * (gains.B1 * s + gains.K1)

    count = _box_winding(p, radius)
    return None if count is None else count == 0


def _brute_disk(plant: Plant, gains: Gains, delay_s: float) -> float:
    """``min |1 + L1(jw)|`` by dense sampling and a polish of the best samples."""
    def distance(w):
        s = 1j * np.asarray(w)
        return np.abs(1 + np.exp(-s * delay_s) * (gains.B1 * s + gains.K1)
                      / (plant.Jm * s**2 + plant.Bm * s))

    w = np.geomspace(1.0, 1e6, 40_001)
    d = distance(w)
    best = float(d.min())
    for index in np.argsort(d)[:8]:
        found = minimize_scalar(lambda x: float(distance(x)), method="bounded",
                                bounds=(w[max(index - 1, 0)], w[min(index + 1, len(w) - 1)]),
                                options={"xatol": 1e-12 * w[index]})
        best = min(best, float(found.fun))
    return best


def _brute_psi(plant: Plant, gains: Gains) -> float:
    """ψ the nominal joint port needs, from python-control's response, densely sampled."""
    from synth.core.model import joint_admittance

    Y = joint_admittance(plant, gains)

    def need(w):
        a = np.angle(Y(1j * np.asarray(w)))
        return np.where((a > 0) & (a < math.pi), math.pi - a, 0.0)

    w = np.geomspace(1e-2, 1e6, 40_001)
    n = need(w)
    best = float(n.max())
    for index in np.argsort(n)[-8:]:
        found = minimize_scalar(lambda x: -float(need(x)), method="bounded",
                                bounds=(w[max(index - 1, 0)], w[min(index + 1, len(w) - 1)]),
                                options={"xatol": 1e-12 * w[index]})
        best = max(best, -float(found.fun))
    return best


def _brute_design_psi(plant: Plant, gains: Gains, delay_s: float) -> float:
    """ψ the design-model joint port needs (eqs. 4-6 written out here, exact delay)."""
    Jm, Bm, Ks, Jj = plant.Jm, plant.Bm, plant.Ks, plant.Jj
    K1, B1, K2, B2 = gains.K1, gains.B1, gains.K2, gains.B2

    def need(w):
        s = 1j * np.asarray(w)
        e = np.exp(-s * delay_s)
        N = Jm * s**2 + Bm * s + Ks + e * ((K1 + K2) + (B1 + B2) * s)
        D = Jm * s**2 + Bm * s + e * (K1 + B1 * s)
        a = np.angle(N / (Ks * D + Jj * s**2 * N))
        return np.where((a > 0) & (a < math.pi), math.pi - a, 0.0)

    w = np.geomspace(1e-1, 1e5, 50_001)
    n = need(w)
    best = float(n.max())
    for index in np.argsort(n)[-8:]:
        found = minimize_scalar(lambda x: -float(need(x)), method="bounded",
                                bounds=(w[max(index - 1, 0)], w[min(index + 1, len(w) - 1)]),
                                options={"xatol": 1e-12 * w[index]})
        best = max(best, -float(found.fun))
    return best


# ------------------------------------------------------------------ the cases


@pytest.mark.slow
def test_nominal_joint_stability_crossing():
    """Bisection on one gain to where the nominal joint polynomial loses stability."""
    from synth.core.model import joint_characteristic

    done = 0
    for rng, plant, gains in _cases(40, seed=11):
        which = (str(rng.choice(["K1", "B1", "K2", "B2"])),)

        def ok(m, which=which, plant=plant, gains=gains):
            return _numpy_stable(joint_characteristic(plant, _scaled(gains, which, m)))

        high = _bracket(ok) or _bracket(ok, factor=1 / 1.5)
        if high is None:
            continue
        crossing = _bisect(ok, 1.0, high)
        for side in (1 - STEP, 1 + STEP):
            m = crossing * side
            truth = ok(m)
            verdict = verify(plant, _scaled(gains, which, m))
            _record("nominal joint Hurwitz", _status(verdict, "nominal joint Hurwitz"), truth)
            if not truth:
                assert not verdict.verified
        done += 1
    assert done >= 10


@pytest.mark.slow
def test_delay_stability_crossing():
    """Bisection on the motor-loop gains (K1, B1) at 1 ms to where the design-model
    denominator (the L1 loop) loses stability, against the box-contour oracle."""
    done = 0
    for _, plant, gains in _cases(8, seed=12):
        design = DesignModel(1e-3)

        def ok(m, plant=plant, gains=gains):
            return _denominator_oracle(plant, _scaled(gains, ("K1", "B1"), m), 1e-3)

        high = _bracket(ok, start=0.1) or _bracket(ok, start=0.1, factor=1 / 1.5)
        if high is None:
            continue
        crossing = _bisect(ok, 0.1, high, iterations=30)
        for side in (1 - STEP, 1 + STEP):
            m = crossing * side
            truth = ok(m)
            verdict = verify(plant, _scaled(gains, ("K1", "B1"), m), design)
            _record("design denominator stable",
                    _status(verdict, "design denominator stable"), truth)
        done += 1
    assert done >= 4


@pytest.mark.slow
def test_margin_limit():
    """Bisection on all four gains at 0.5 ms to where min |1 + L1| equals the disk of a
    30 deg phase margin, against brute-force sampling."""
    alpha = 2 * math.sin(math.radians(30) / 2)
    done = 0
    for _, plant, gains in _cases(6, seed=13):
        design = DesignModel(5e-4)
        which = ("K1", "B1", "K2", "B2")

        def ok(m, plant=plant, gains=gains, which=which):
            return _brute_disk(plant, _scaled(gains, which, m), 5e-4) >= alpha

        high = _bracket(ok, start=0.2) or _bracket(ok, start=0.2, factor=1 / 1.5)
        if high is None:
            continue
        crossing = _bisect(ok, 0.2, high, iterations=25)
        for side in (1 - STEP, 1 + STEP):
            m = crossing * side
            verdict = verify(plant, _scaled(gains, which, m), design)
            _record("margin L1", _status(verdict, "margin L1: min |1 + L1|"), ok(m))
        done += 1
    assert done >= 3


@pytest.mark.slow
def test_psi_limit():
    """Bisection on B2 to where the nominal joint port needs exactly ψ = 0.3 rad, against
    dense sampling of python-control's frequency response."""
    psi = 0.3
    done = 0
    for _, plant, gains in _cases(8, seed=14):
        def need(m, plant=plant, gains=gains):
            return _brute_psi(plant, _scaled(gains, ("B2",), m))

        def ok(m, need=need):
            return need(m) <= psi

        high = _bracket(ok, factor=1.6) or _bracket(ok, factor=1 / 1.6)
        if high is None:
            continue
        crossing = _bisect(ok, 1.0, high, iterations=25)
        for side in (1 - STEP, 1 + STEP):
            m = crossing * side
            verdict = verify(plant, _scaled(gains, ("B2",), m), DesignModel(),
                             Requirements(psi, 30.0, "design"))
            _record("nominal ψ", _status(verdict, "nominal joint port ψ-relaxed phase"),
                    ok(m))
        done += 1
    assert done >= 3


@pytest.mark.slow
def test_design_psi_limit():
    """Bisection on K2 at 0.5 ms to where the design-model joint port needs exactly
    ψ = 0.3 rad (the grid-and-tail check), against dense sampling of eqs. (4)-(6)."""
    psi, delay_s = 0.3, 5e-4
    done = 0
    for _, plant, gains in _cases(8, seed=15):
        def ok(m, plant=plant, gains=gains):
            return _brute_design_psi(plant, _scaled(gains, ("K2",), m), delay_s) <= psi

        high = _bracket(ok, factor=1.4) or _bracket(ok, factor=1 / 1.4)
        if high is None:
            continue
        crossing = _bisect(ok, 1.0, high, iterations=25)
        for side in (1 - STEP, 1 + STEP):
            m = crossing * side
            verdict = verify(plant, _scaled(gains, ("K2",), m), DesignModel(delay_s),
                             Requirements(psi, 30.0, "design"))
            _record("design ψ", _status(verdict, "design joint port ψ-relaxed phase"), ok(m))
        done += 1
    assert done >= 3


MAX_INCONCLUSIVE = 0.1  # of the verdicts 0.1 % off a boundary, per kind (0 of 118 today)


def test_report_inconclusive_rate():
    """Over the cases above (this session's): printed with ``pytest -s``. Each was decided
    correctly or inconclusive (asserted where it was recorded); here, every kind of boundary
    was reached with verdicts on both sides, and at most a tenth of them are
    inconclusive: a verifier that answered "inconclusive" everywhere would pass the cases
    above, not this."""
    if not RESULTS:
        pytest.skip("counts the verdicts of this file's other tests: run the whole file")
    for kind, statuses in sorted(RESULTS.items()):
        rate = statuses.count(INCONCLUSIVE) / len(statuses)
        print(f"near boundary: {kind}: {len(statuses)} verdicts, "
              f"{statuses.count(INCONCLUSIVE)} inconclusive ({100 * rate:.0f} %)")
        assert len(statuses) >= 6, (kind, statuses)  # three crossings, both sides of each
        assert {PASS, FAIL} <= set(statuses), (kind, statuses)
        assert rate <= MAX_INCONCLUSIVE, (kind, statuses)
