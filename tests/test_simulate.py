"""The design model in time (synth/outputs/simulate.py), checked against independent models.

* T = 0: the simulation equals python-control's exact step response of the rational
  joint-port admittance ``Y = N / (Ks D + Jj s^2 N)`` (tolerance 1e-9 of the peak).
* T = 2 steps: it equals python-control's discrete closed loop (``c2d`` zero-order hold,
  ``z^-2`` on the command) to 1e-9 of the peak.
* A slow weight step renders ``K1 Ks / (Ks + K1 + K2)`` to 1 %.
* Energy bookkeeping (T = 0, passive environment): the port energy equals the
  environment's stored plus dissipated energy and the actuator's, to 1e-9 relative, and
  the trapezoid integral of the sampled port power to 1e-3.
* Just inside / outside the contact boundary the oscillation decays / grows at the
  rate of the rightmost characteristic root.
"""

import json

import numpy as np
import pytest
from numpy.testing import assert_allclose

from synth.analysis.contact import Environment, coupled_quasipolynomial
from synth.analysis.delay import rightmost_roots
from synth.analysis.friction import coulomb_limit_cycles
from synth.cli import main
from synth.core.errors import InputError
from synth.core.model import DesignModel, Gains, joint_admittance, stiffness
from synth.outputs.simulate import (
    SIGNALS,
    Hardware,
    Scenario,
    Wall,
    format_summary,
    simulate,
    summarise,
)

STEP_S = 1e-4


def test_zero_delay_matches_the_rational_step_response(plant, table1):
    control = pytest.importorskip("control")
    scenario = Scenario("step", duration_s=0.6, step_s=STEP_S, load_torque_nm=10.0, on_s=0.1)
    result = simulate(plant, table1, DesignModel(), scenario)
    assert result.controller_continuous
    t = result.signals["time_s"]
    after = t >= scenario.on_s
    reference = control.step_response(joint_admittance(plant, table1),
                                      T=t[after] - scenario.on_s).outputs * 10.0
    angle = result.signals["joint_angle_rad"]
    peak = np.max(np.abs(reference))
    assert np.max(np.abs(angle[after] - reference)) < 1e-9 * peak
    assert np.all(angle[~after] == 0)


def test_sampled_delay_matches_the_discrete_model(plant, table1):
    """Delay of two steps, controller every step: python-control's c2d closed loop."""
    control = pytest.importorskip("control")
    delay_steps = 2
    design = DesignModel(delay_s=delay_steps * STEP_S)
    scenario = Scenario("weight", duration_s=0.5, step_s=STEP_S, load_torque_nm=5.0,
                        on_s=0.05, off_s=0.3)
    result = simulate(plant, table1, design, scenario)
    Jm, Bm, Ks, Jj = plant.Jm, plant.Bm, plant.Ks, plant.Jj
    A = [[0, 1, 0, 0], [-Ks / Jm, -Bm / Jm, Ks / Jm, 0], [0, 0, 0, 1], [Ks / Jj, 0, -Ks / Jj, 0]]
    B = [[0, 0], [1 / Jm, 0], [0, 0], [0, 1 / Jj]]
    plant_d = control.c2d(control.ss(A, B, np.eye(4), np.zeros((4, 2))), STEP_S, "zoh")
    g = table1  # tau_m = -(K1 th_m + B1 w_m) + K2 (th_j - th_m) + B2 (w_j - w_m)
    gain = np.array([[-g.K1 - g.K2, -g.B1 - g.B2, g.K2, g.B2], [0, 0, 0, 0]])
    delay = control.ss(control.tf([1], [1] + [0] * delay_steps, dt=STEP_S))
    controller = control.append(delay, control.ss([], [], [], [[0.0]], dt=STEP_S)) * \
        control.ss([], [], [], gain, dt=STEP_S)
    closed = control.feedback(plant_d, controller, sign=1)
    t = result.signals["time_s"]
    load = np.array([scenario.load(time) for time in t])
    reference = control.forced_response(closed, T=t, U=np.vstack([0 * load, load])).outputs[2]
    peak = np.max(np.abs(reference))
    assert np.max(np.abs(result.signals["joint_angle_rad"] - reference)) < 1e-9 * peak


def test_fractional_delay_equals_a_half_step_run(plant, table1):
    """A delay of 1.5 steps splits each step; the same as half steps with the controller
    at the original rate and a whole 3-half-step delay."""
    design = DesignModel(1.5 * STEP_S)
    options = {"kind": "weight", "duration_s": 0.3, "load_torque_nm": 5.0, "on_s": 0.05,
               "off_s": 0.2}
    coarse = simulate(plant, table1, design, Scenario(step_s=STEP_S, **options))
    fine = simulate(plant, table1, design, Scenario(step_s=STEP_S / 2, **options),
                    Hardware(sample_rate_hz=1 / STEP_S))
    angle = fine.signals["joint_angle_rad"][::2]
    assert_allclose(coarse.signals["joint_angle_rad"], angle, rtol=0,
                    atol=1e-9 * np.max(np.abs(angle)))


def test_slow_weight_renders_the_low_frequency_stiffness(plant, table1):
    scenario = Scenario("weight", duration_s=1.6, step_s=STEP_S, load_torque_nm=20.0,
                        on_s=0.2, ramp_s=0.2, off_s=1.2)
    summary = summarise(simulate(plant, table1, DesignModel(1e-4), scenario))
    k = table1.K1 * plant.Ks / (plant.Ks + table1.K1 + table1.K2)
    assert_allclose(summary["rendered_stiffness_nm_per_rad"], k, rtol=1e-2)
    assert_allclose(k / plant.Ks, 2.3983, rtol=1e-4)


@pytest.mark.parametrize("design", [DesignModel(), DesignModel(1.5e-4, 1256.0)])
def test_energy_bookkeeping_with_a_passive_environment(plant, table1, design):
    """T = 0 (continuous controller) and a fractional delay with a filter (sampled)."""
    env = Environment(3000.0, 5.0, 0.3)
    scenario = Scenario("step", duration_s=1.0, step_s=STEP_S, load_torque_nm=0.0,
                        initial_velocity_rad_s=0.5, environment=env)
    result = simulate(plant, table1, design, scenario)
    s, e = result.signals, result.energies_j
    th_j, w_j = s["joint_angle_rad"], s["joint_velocity_rad_s"]
    th_m, w_m = s["motor_angle_rad"], s["motor_velocity_rad_s"]
    stored_env = 0.5 * env.stiffness_nm_per_rad * th_j**2 + 0.5 * env.mass_kg_m2 * w_j**2
    stored_act = (0.5 * plant.Jj * w_j**2 + 0.5 * plant.Ks * (th_j - th_m)**2
                  + 0.5 * plant.Jm * w_m**2)
    scale = stored_env[0] + stored_act[0]
    environment_side = -(stored_env[-1] - stored_env[0] + e["environment_damper"])
    actuator_side = stored_act[-1] - stored_act[0] + e["motor_damping"] - e["motor_work"]
    assert abs(e["port"]) > 1e-3 * scale  # a real exchange, not zero against zero
    assert_allclose(e["port"], environment_side, rtol=0, atol=1e-9 * scale)
    assert_allclose(e["port"], actuator_side, rtol=0, atol=1e-9 * scale)
    trapezoid = np.trapezoid(s["port_power_w"], s["time_s"])
    assert_allclose(trapezoid, e["port"], rtol=0, atol=1e-3 * scale)
    assert_allclose(s["port_energy_j"][-1], e["port"], rtol=0, atol=1e-3 * scale)


@pytest.mark.slow
@pytest.mark.parametrize("factor", [0.9, 1.1])
def test_decays_inside_and_grows_outside_the_contact_boundary(plant, table1, factor):
    design = DesignModel(1e-4)
    env = Environment(6548.68 * factor)  # the contact map's ke* (test_contact.py)
    scenario = Scenario("step", duration_s=2.0, step_s=5e-5, load_torque_nm=0.0,
                        initial_velocity_rad_s=0.01, environment=env)
    summary = summarise(simulate(plant, table1, design, scenario))
    root = rightmost_roots(coupled_quasipolynomial(plant, table1, design, env)).roots[0]
    assert np.sign(summary["growth_per_s"]) == np.sign(factor - 1)
    assert ("WARNING: the oscillation grows" in format_summary(summary, "")) == (factor > 1)
    assert_allclose(summary["growth_per_s"], root.real, rtol=0.25)
    assert_allclose(summary["oscillation_frequency_hz"], abs(root.imag) / (2 * np.pi),
                    rtol=0.02)


def test_stuck_motor_renders_the_bare_spring(plant, table1):
    """Coulomb friction far above the command: the motor sticks, the joint is the spring."""
    scenario = Scenario("step", duration_s=0.8, step_s=STEP_S, load_torque_nm=1.0, on_s=0.1,
                        ramp_s=0.1)
    result = simulate(plant, table1, DesignModel(1e-4), scenario,
                      Hardware(coulomb_friction_nm=500.0))
    assert np.max(np.abs(result.signals["motor_angle_rad"])) < 1e-7
    # the stuck joint is Jj on Ks with no damping: its ringing biases the window mean
    assert_allclose(summarise(result)["rendered_stiffness_nm_per_rad"], plant.Ks, rtol=5e-3)


def test_limit_encoder_and_sample_rate(plant, table1):
    scenario = Scenario("weight", duration_s=0.6, step_s=STEP_S, load_torque_nm=10.0,
                        on_s=0.1, ramp_s=0.05, off_s=0.4)
    hardware = Hardware(torque_limit_nm=20.0, encoder_resolution_rad=1e-5, sample_rate_hz=1e3)
    result = simulate(plant, table1, DesignModel(1e-4), scenario, hardware)
    torque = result.signals["motor_torque_nm"]
    assert np.max(np.abs(torque)) <= 20.0
    assert np.sum(np.abs(torque) == 20.0) > 0  # B1 x one encoder count per ms saturates
    changes = np.flatnonzero(np.diff(torque) != 0) + 1  # held between 1 kHz ticks
    assert changes.size > 10 and np.all(changes % 10 == 1)  # shifted by the 1-step delay
    summary = summarise(result)
    assert_allclose(summary["rendered_stiffness_nm_per_rad"], stiffness(plant, table1),
                    rtol=0.01)


def test_wall_contact_is_unilateral(plant, table1):
    wall = Wall(20000.0, 10.0, 0.002)
    scenario = Scenario("contact", duration_s=0.5, step_s=STEP_S, wall=wall,
                        initial_velocity_rad_s=1.0)
    result = simulate(plant, table1, DesignModel(1e-4), scenario)
    s = result.signals
    port = s["port_torque_nm"]
    away = s["joint_angle_rad"] <= wall.position_rad
    assert np.max(s["joint_angle_rad"]) > wall.position_rad  # it reached the wall
    assert np.all(port <= 1e-9)  # a wall only pushes back
    assert_allclose(port[away], 0.0, atol=1e-9)  # free flight: nothing touches the joint
    summary = summarise(result)
    assert summary["wall_contacts"] >= 1 and summary["time_in_contact_s"] > 0
    assert_allclose(summary["peak_contact_torque_nm"], -port.min())


@pytest.mark.parametrize(("options", "message"), [
    ({"kind": "slam"}, "unknown scenario"),
    ({"duration_s": 1e3, "step_s": 1e-6}, "memory"),
    ({"step_s": -1e-4}, "positive"),
    ({"kind": "contact"}, "needs a wall"),
    ({"off_s": 0.1, "on_s": 0.5}, "before it is placed"),
])
def test_bad_scenarios(options, message):
    with pytest.raises(InputError, match=message):
        Scenario(**options)


def test_bad_hardware_and_sample_rate(plant, table1):
    with pytest.raises(InputError):
        Hardware(coulomb_friction_nm=-1.0)
    with pytest.raises(InputError):
        Wall(-5.0)
    with pytest.raises(InputError, match="whole number"):
        simulate(plant, table1, DesignModel(), Scenario(step_s=3e-4),
                 Hardware(sample_rate_hz=1e3))


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.slow
def test_cli_simulate_outputs(capsys, tmp_path):
    table, figure = tmp_path / "run.csv", tmp_path / "run.png"
    code, out, _ = run(capsys, "simulate", "--scenario", "weight", "--duration", "1s",
                       "--on", "0.2s", "--off", "0.7s", "--ramp", "50ms", "--out", str(table),
                       "--plot", str(figure), "--json")
    data = json.loads(out)
    assert code == 0 and figure.stat().st_size > 10_000
    assert table.read_text().splitlines()[0] == ",".join(SIGNALS)
    assert len(table.read_text().splitlines()) == 1 + 10001
    assert_allclose(data["rendered_stiffness_nm_per_rad"], data["expected_stiffness_nm_per_rad"],
                    rtol=1e-2)
    code, out, _ = run(capsys, "simulate", "--scenario", "contact", "--initial-velocity",
                       "0.2rad/s",
                       "--wall", "stiffness=20kNm/rad,damping=5,position=0.1deg",
                       "--duration", "0.3s", "--friction", "1.5Nm")
    assert code == 0 and "energy out of the port" in out and "method: fixed step" in out


@pytest.mark.parametrize("argv", [
    ["simulate", "--scenario", "slam"],
    ["simulate", "--duration", "1000s", "--step", "1us"],
    ["simulate", "--wall", "stiffness=-1", "--scenario", "contact"],
    ["simulate", "--environment", "mass=-0.5"],
    ["simulate", "--friction=-1Nm"],
    ["simulate", "--step", "0s"],
    ["simulate", "--out", "run.txt"],
])
def test_cli_simulate_bad_input_one_line(capsys, argv):
    code, out, err = run(capsys, *argv)
    assert code == 2 and out == "" and err.count("\n") == 1 and err.startswith("synth: error:")


@pytest.mark.slow
def test_coulomb_friction_sustains_an_oscillation_proportional_to_its_level(plant, table1):
    """A relay-like nonlinearity in a linear loop: the limit cycle's amplitude scales with
    the friction level and its frequency does not (describing-function argument)."""
    summaries = []
    for level in (0.5, 1.0):
        scenario = Scenario("weight", duration_s=2.5, step_s=STEP_S, load_torque_nm=20.0,
                            on_s=0.2, ramp_s=0.05, off_s=2.5)
        summaries.append(summarise(simulate(plant, table1, DesignModel(1e-4), scenario,
                                            Hardware(coulomb_friction_nm=level))))
    assert all(s["sustained_oscillation"] for s in summaries)
    assert_allclose(summaries[1]["oscillation_amplitude_rad"],
                    2 * summaries[0]["oscillation_amplitude_rad"], rtol=0.05)
    assert_allclose(summaries[1]["oscillation_frequency_hz"],
                    summaries[0]["oscillation_frequency_hz"], rtol=0.02)
    # the describing function (first harmonic, approximate) predicts it within 10 %
    (cycle,) = coulomb_limit_cycles(plant, table1, DesignModel(1e-4))
    assert_allclose(summaries[1]["oscillation_frequency_hz"], cycle.frequency_hz, rtol=0.1)
    assert_allclose(summaries[1]["oscillation_amplitude_rad"],
                    cycle.joint_amplitude_rad_per_nm * 1.0, rtol=0.1)


def test_a_passive_actuator_has_no_friction_limit_cycle(plant):
    """No feedback: th_m / tau_f is a passive mechanical admittance (Re G_v >= 0)."""
    assert coulomb_limit_cycles(plant, Gains(0.0, 0.0, 0.0, 0.0), DesignModel()) == []
    assert coulomb_limit_cycles(plant, Gains(500.0, 20.0, 0.0, 0.0), DesignModel()) == []


@pytest.mark.slow
def test_cli_simulate_runs_the_firmware_a_digital_result_was_verified_with(capsys, tmp_path):
    """A result verified at 4 kHz with half a sample of computation and the filtered
    estimator: ``synth simulate RESULT`` runs that firmware (its stored timing), and the
    command line can override it."""
    import json

    from synth.cli import main

    result = tmp_path / "digital.json"
    assert main(["verify", "--gains", "K1=57901.93,B1=236.648,K2=-36653.0,B2=-172.643",
                 "--delay", "0", "--filter", "1000Hz", "--sample-rate", "4kHz",
                 "--compute-delay", "0.5", "--velocity", "filtered", "--json"]) in (0, 1)
    result.write_text(capsys.readouterr().out)
    argv = ["simulate", str(result), "--duration", "50ms", "--step", "0.125ms", "--json"]
    assert main(argv) == 0
    method = json.loads(capsys.readouterr().out)["method"]
    assert "4000 Hz as verified" in method and "filtered velocity" in method
    assert "0.5 sample(s) computation" in method
    assert main([*argv, "--compute-delay", "1", "--estimator", "backward", "--filter",
                 "none"]) == 0
    method = json.loads(capsys.readouterr().out)["method"]
    assert "backward velocity" in method and "1 sample(s) computation" in method
