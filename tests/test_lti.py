"""python-control in and out (synth.outputs.lti): margins agree with python-control's own
``stability_margins`` and ``disk_margins`` where those are exact (no delay; digital loops),
the exact-delay FRD of the joint admittance matches synth's, and a plant read from a
python-control model round-trips (other structures refused in one line)."""

import json
import math

import control
import numpy as np
import pytest

from synth.analysis.digital import discrete_loops, discrete_margins, sampled_design
from synth.analysis.margins import joint_loop_margin, loop_margins
from synth.cli import main
from synth.core.errors import InputError
from synth.core.model import (
    DesignModel,
    Gains,
    Plant,
    actuator_response,
    joint_admittance,
    joint_response,
    margin_loops,
)
from synth.outputs.lti import digital_loops, lti_objects, plant_from_lti, plant_lti, result_lti

HEADLINE = Gains(57901.93161500674, 236.64813205372292, -36653.03538768733, -172.64301900392195)
DESIGNS = [DesignModel(), DesignModel(0.0, 2 * math.pi * 200), DesignModel(0.0, 300.0)]


def _relative(a, b):
    return abs(a - b) / max(abs(b), 1e-300)


@pytest.mark.parametrize("design", DESIGNS)
@pytest.mark.parametrize("which", ["table1", "headline"])
def test_margins_match_stability_margins_without_delay(plant, table1, design, which):
    """No delay: python-control's stability_margins is exact on a rational loop; its phase
    margin, gain margin and stability margin (min |1 + L|) equal synth's to 1e-6."""
    gains = table1 if which == "table1" else HEADLINE
    objects = lti_objects(plant, gains, design)
    for name, loop in margin_loops(plant, gains, design).items():
        ours = loop_margins(loop)
        gm, pm, sm, _wpc, wgc, _wms = control.stability_margins(objects[name].system)
        if math.isfinite(sm):
            assert _relative(sm, ours.disk) < 1e-6, (name, sm, ours.disk)
        else:  # python-control found no minimum of |1 + L| below its limit 1 at w -> inf
            assert ours.disk >= 1 - 1e-9, (name, ours.disk)
        if math.isfinite(ours.phase_deg):
            # python-control reports the crossover with the smallest margin
            assert _relative(pm, ours.phase_deg) < 1e-6, (name, pm, ours.phase_deg)
            assert _relative(wgc, ours.crossover_rad_s) < 1e-6
        else:
            assert not math.isfinite(pm)
        if math.isfinite(ours.gain_db):
            assert abs(20 * math.log10(gm) - ours.gain_db) < 1e-6
        else:
            assert not (math.isfinite(gm) and gm > 1)


def test_disk_margin_matches_control_disk_margins(plant):
    """control.disk_margins with skew 1 is 1/max|S| = min |1 + L| on its grid: at synth's
    minimiser it equals synth's disk, and no grid point goes below it (loops whose disk is
    below 0.99, where synth's minimum is proven global; above, |1 + L| -> 1 as w -> inf)."""
    for gains in (HEADLINE, Gains(69480.0, 1387.0, -41690.0, -1183.0)):
        for design in DESIGNS:
            for name, loop in margin_loops(plant, gains, design).items():
                ours = loop_margins(loop)
                if ours.disk >= 0.99:
                    continue
                system = lti_objects(plant, gains, design)[name].system
                _check_disk(system, ours)


def _check_disk(system, ours):
    at, _, _ = control.disk_margins(system, np.array([ours.disk_at_rad_s]), skew=1.0)
    assert _relative(float(at), ours.disk) < 1e-9
    grid = np.geomspace(1e-2, 1e7, 3000)
    dm, _dgm, dpm = control.disk_margins(system, grid, skew=1.0)
    assert ours.disk * (1 - 1e-9) <= float(dm) < ours.disk * (1 + 1e-3)
    # the disk radius alpha guarantees PM >= 2 asin(alpha/2) (synth's requirement)
    assert float(dpm) >= math.degrees(2 * math.asin(min(1.0, float(dm) / 2))) - 1e-6


@pytest.mark.parametrize("design", [DesignModel(1e-4), DesignModel(1e-3, 2 * math.pi * 200),
                                    DesignModel(5e-4, 400.0)])
def test_exact_delay_frd_matches_synth_at_1000_frequencies(plant, table1, design):
    """The FRD of the internal-delay joint admittance (LFT closed with e^{-jwT}) is synth's
    joint_response (quotient of quasi-polynomials): two formulas, 1000 frequencies."""
    omega = np.geomspace(0.1, 1e5, 1000)
    objects = lti_objects(plant, table1, design)
    frd = objects["joint"].frd(omega)
    assert isinstance(frd, control.FRD)
    values = np.asarray(frd.frdata).reshape(-1)
    assert np.max(np.abs(values / joint_response(plant, table1, design, omega) - 1)) < 1e-9
    actuator = objects["actuator"].response(omega)
    assert np.max(np.abs(actuator / actuator_response(plant, table1, design, omega) - 1)) < 1e-9
    loops = margin_loops(plant, table1, design)
    L1 = np.asarray(objects["L1"].frd(omega).frdata).reshape(-1)
    assert np.max(np.abs(L1 - np.exp(-1j * omega * design.delay_s)
                         * objects["L1"].system(1j * omega))) < 1e-12
    joint = joint_loop_margin(plant, table1, design)
    L3 = objects["L3"].response([joint.disk_at_rad_s])
    assert _relative(float(np.abs(1 + L3[0])), joint.disk) < 1e-9
    assert objects["joint"].delay_s == design.delay_s and loops["L1"].delay_s == design.delay_s


def test_delay_free_objects_are_the_nominal_transfer_functions(plant, table1):
    objects = lti_objects(plant, table1, DesignModel(1e-3))
    omega = np.geomspace(1, 1e4, 50)
    nominal = np.ravel(joint_admittance(plant, table1)(1j * omega))
    assert np.max(np.abs(np.ravel(objects["joint"].delay_free()(1j * omega)) / nominal - 1)
                  ) < 1e-12
    # a Pade model is labelled an approximation; of order 6 at 1 ms it is close below 1 krad/s
    low = omega[omega < 1e3]
    pade = np.ravel(objects["joint"].pade(6)(1j * low))
    assert np.max(np.abs(pade / objects["joint"].response(low) - 1)) < 1e-4


def test_frd_margins_with_delay_agree_with_synth(plant, table1):
    """With a delay python-control only works on the FRD grid: its phase margin there
    agrees with synth's exact-delay one to the grid's resolution."""
    design = DesignModel(1e-4)
    ours = loop_margins(margin_loops(plant, table1, design)["L1"])
    omega = np.geomspace(1, 1e6, 3000)
    _gm, pm, sm, *_ = control.stability_margins(lti_objects(plant, table1, design)["L1"].frd(
        omega))
    assert abs(pm - ours.phase_deg) < 1e-2
    assert abs(sm - ours.disk) < 1e-2 and sm >= ours.disk * (1 - 1e-9)


@pytest.mark.parametrize("rate, velocity", [(10000, "backward"), (4000, "tustin")])
def test_digital_loops_are_discrete_with_dt(plant, rate, velocity):
    """Digital loops: dt = Ts, and python-control's margins on them (exact on a rational
    discrete loop) equal synth's exact unit-circle margins."""
    sampled = sampled_design(rate, 1.0, velocity, DesignModel())
    ours = discrete_loops(plant, HEADLINE, sampled)
    objects = digital_loops(plant, HEADLINE, sampled)
    for name, key in (("L1", "denominator"), ("L2", "numerator")):
        system = objects[name]
        assert system.dt == pytest.approx(1 / rate, rel=1e-15) and system.isdtime()
        exact = discrete_margins(ours[key])
        _gm, pms, sms, _wpc, wgcs, _wms = control.stability_margins(system, method="poly",
                                                                     returnall=True)
        assert _relative(min(sms), exact.disk) < 1e-6
        # every gain crossover (python-control's default picks the smallest |PM|; synth the
        # smallest PM: a Tustin loop crosses again near the Nyquist frequency)
        if math.isfinite(exact.phase_deg):
            assert _relative(min(pms), exact.phase_deg) < 1e-6
            assert _relative(wgcs[int(np.argmin(pms))], exact.crossover_rad_s) < 1e-6
        z = np.exp(1j * 0.3)
        assert abs(complex(system(z)) - complex(ours[key](z))) < 1e-9 * abs(complex(ours[key](z)))


@pytest.mark.slow
def test_result_file_round_trip(tmp_path, capsys):
    assert main(["verify", "--gains", "K1=57901.93161500674,B1=236.64813205372292,"
                 "K2=-36653.03538768733,B2=-172.64301900392195", "--delay", "1ms",
                 "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    objects = result_lti(data, "r.json")
    assert objects["L1"].delay_s == pytest.approx(1e-3)
    ours = loop_margins(margin_loops(Plant(0.44, 17.9, 1180.0, 0.29), HEADLINE,
                                     DesignModel(1e-3))["L1"])
    assert _relative(data["margins"]["L1"]["disk"], ours.disk) < 1e-9


def test_plant_round_trip(plant):
    read = plant_from_lti(plant_lti(plant))
    for name in ("Jm", "Bm", "Ks", "Jj"):
        assert _relative(getattr(read, name), getattr(plant, name)) < 1e-9
    clamped = control.tf([1.0], [plant.Jm, plant.Bm, plant.Ks])
    read = plant_from_lti(clamped, joint_inertia_kg_m2=plant.Jj)
    for name in ("Jm", "Bm", "Ks", "Jj"):
        assert _relative(getattr(read, name), getattr(plant, name)) < 1e-12
    # the same model as a state space, scaled (th_m in rad, tau_m in Nm: the gain matters)
    assert _relative(plant_from_lti(control.ss(clamped), plant.Jj).Ks, plant.Ks) < 1e-9


@pytest.mark.parametrize("model, message", [
    (control.tf([1.0], [0.44, 17.9, 1180.0], 1e-3), "continuous-time"),
    (control.tf([1.0, 2.0], [0.44, 17.9, 1180.0]), "degree 1 over 2"),
    (control.tf([1.0], [1.0, 0.44, 17.9, 1180.0]), "degree 0 over 3"),
    (control.tf([1.0], [0.44, -17.9, 1180.0]), "Bm"),
    (control.tf([[[1.0]], [[1.0]], [[1.0]]], [[[1, 1]], [[1, 2]], [[1, 3]]]), "outputs"),
    ("not a model", "python-control model"),
])
def test_other_structures_are_refused_in_one_line(model, message):
    with pytest.raises(InputError, match=message) as err:
        plant_from_lti(model, joint_inertia_kg_m2=0.29)
    assert "\n" not in str(err.value)


def test_free_joint_model_with_a_damped_joint_is_refused(plant):
    """A joint damper adds an s term to th_m/tau_m's numerator: not the SEA of eq. (1)."""
    sys = plant_lti(plant)
    A = np.array(sys.A)
    A[3, 3] = -5.0
    with pytest.raises(InputError, match="not the SEA structure"):
        plant_from_lti(control.ss(A, sys.B, sys.C, sys.D))
    with pytest.raises(InputError, match="needs joint_inertia"):
        plant_from_lti(control.tf([1.0], [0.44, 17.9, 1180.0]))
