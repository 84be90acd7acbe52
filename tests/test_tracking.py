"""Setpoints and trajectories (paper Sec. II-C, eq. 7): the feed-forward makes the nominal
model follow a C^4 move and a sinusoid exactly (synth's exact-step simulation and an
independent ODE solve agree, to solver precision), with a constant external torque; with
delay and sampling the error is reported; the exported C function computes the same
feed-forward."""

import math
import shutil
import subprocess

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import expm

from synth.cli import main
from synth.core.errors import InputError
from synth.core.model import DesignModel, Gains, Plant
from synth.outputs.simulate import Hardware, Scenario, format_summary, simulate, summarise
from synth.outputs.trajectory import (
    Trajectory,
    feedforward_coefficients,
    feedforward_torque,
    parse_trajectory,
)

MOVE = Trajectory("move", 0.5, 0.5, 0.1)
SINE = Trajectory("sine", 0.05, 2 * math.pi * 2.0, 0.0)


def _track(plant, gains, trajectory, load=0.0, design=None, hardware=None,
           duration=0.8, step=100e-6):
    scenario = Scenario(kind="track", duration_s=duration, step_s=step, trajectory=trajectory,
                        load_torque_nm=load)
    return simulate(plant, gains, design or DesignModel(), scenario, hardware)


@pytest.mark.parametrize("trajectory", [MOVE, SINE], ids=["move", "sine"])
@pytest.mark.parametrize("load", [0.0, 10.0])
def test_nominal_tracking_is_exact(plant, table1, trajectory, load):
    """No delay, no sampling: |th_j - th_j^d| at the level of rounding (1e-12 of the move);
    step 100e-6 (not a divisor of the move's start and end: the switch is split)."""
    result = _track(plant, table1, trajectory, load)
    summary = summarise(result)
    assert summary["desired_peak_rad"] == pytest.approx(trajectory.amplitude_rad, rel=1e-12)
    assert summary["tracking_error_max_rad"] < 1e-12 * max(1.0, trajectory.amplitude_rad) * 100
    # without the feed-forward the same motion is far off (the test can fail)
    a = summary["desired_peak_rad"]
    assert a > 1e6 * summary["tracking_error_max_rad"]


@pytest.mark.slow
def test_independent_ode_solve_tracks_exactly(plant, table1):
    """scipy's Radau (the loop is stiff) on eq. (1) with eq. (2) plus the feed-forward,
    nothing of synth's simulator: the error stays at the solver's tolerance (and grows
    with eq. 7's printed sign of the tau_j^d term)."""
    load = 10.0
    Jm, Bm, Ks, Jj = plant.Jm, plant.Bm, plant.Ks, plant.Jj

    a, b = feedforward_coefficients(plant, table1)

    def run(sign):
        def rhs(t, x):
            th_m, w_m, th_j, w_j = x
            th_s, w_s = th_j - th_m, w_j - w_m
            ff = float(a @ MOVE.derivatives(t)) + sign * b[0] * load
            tau_m = -(table1.K1 * th_m + table1.B1 * w_m) + table1.K2 * th_s + table1.B2 * w_s
            tau_s = Ks * th_s
            return [w_m, (tau_s + tau_m + ff - Bm * w_m) / Jm, w_j, (load - tau_s) / Jj]

        x0 = [-load / Ks, 0.0, 0.0, 0.0]
        t = np.linspace(0, 0.8, 801)
        sol = solve_ivp(rhs, (0, 0.8), x0, method="Radau", t_eval=t, rtol=1e-11, atol=1e-13,
                        max_step=1e-2)
        return np.max(np.abs(sol.y[2] - [MOVE.derivatives(s)[0] for s in t]))

    exact = run(-1.0)
    assert exact < 1e-6  # Radau's own error at rtol 1e-11 (synth's exact steps: 1e-14)
    assert run(+1.0) > 100 * exact  # the sign printed in eq. (7) does not hold tau_j = +load


def test_static_feedforward_balances_a_load(plant, table1):
    """Independent statics: holding th_j = 0 under tau_j = tau0 needs th_s = tau0/Ks,
    th_m = -th_s, motor torque -tau0; minus the FSF part that is
    -(Ks + K1 + K2) tau0 / Ks."""
    tau0 = 7.0
    expected = -tau0 - (table1.K1 + table1.K2) * tau0 / plant.Ks
    assert feedforward_torque(plant, table1, [0.0] * 5, [tau0]) == pytest.approx(expected,
                                                                                rel=1e-12)


@pytest.mark.parametrize("design, hardware", [
    (DesignModel(1e-4), None), (DesignModel(), Hardware(sample_rate_hz=2000.0)),
    (DesignModel(5e-4), Hardware(sample_rate_hz=2000.0))], ids=["delay", "2kHz", "both"])
def test_delay_and_sampling_error_is_reported(plant, table1, design, hardware):
    result = _track(plant, table1, MOVE, 5.0, design, hardware, step=1e-4)
    summary = summarise(result)
    assert 1e-9 < summary["tracking_error_max_rad"] < 0.05 * MOVE.amplitude_rad
    text = format_summary(summary, "track")
    assert "tracking error, max" in text and "sampled with the controller" in text


def test_move_is_four_times_continuous_and_generator_exact():
    for u in (0.0, 1.0):
        t = MOVE.start_s + u * MOVE.rate
        for side in (-1e-12, 1e-12):  # the k-th derivative vanishes like |t - t0|^(5-k)
            assert np.all(np.abs(MOVE.derivatives(t + side)[1:]) < 1e-6)
    assert MOVE.derivatives(MOVE.end_s + 1)[0] == pytest.approx(MOVE.amplitude_rad)
    for trajectory, t in ((MOVE, 0.3), (SINE, 0.13)):
        g, S, G = trajectory.generator(t)
        later = expm(S * 0.05) @ g
        assert np.allclose(G @ later, trajectory.derivatives(t + 0.05), rtol=1e-10,
                           atol=1e-9)  # g holds derivatives up to 1e10 rad/s^9
        h = 1e-5  # finite differences of the closed forms
        d = trajectory.derivatives
        for k in range(4):
            numeric = (d(t + h)[k] - d(t - h)[k]) / (2 * h)
            assert numeric == pytest.approx(d(t)[k + 1], rel=1e-5, abs=1e-9)


@pytest.mark.parametrize("text, message", [
    ("move,amplitude=0.5rad", "duration"), ("jump,amplitude=1", "start with move or sine"),
    ("sine,frequency=2Hz", "amplitude"), ("move,amplitude=1,duration=-1s", "positive"),
    ("sine,amplitude=1,duration=2s", "expected one of")])
def test_trajectory_parse_errors(text, message):
    with pytest.raises(InputError, match=message):
        parse_trajectory(text)
    assert parse_trajectory("sine,amplitude=3deg,frequency=2Hz").rate == pytest.approx(
        4 * math.pi)


@pytest.mark.slow
def test_cli_track_plot_shows_desired_and_actual(tmp_path, capsys, monkeypatch):
    from synth.outputs import contact_plots

    seen = {}
    original = contact_plots.simulation_plot

    def spy(*args, **kwargs):
        seen.update(original(*args, **kwargs))
        return seen

    monkeypatch.setattr(contact_plots, "simulation_plot", spy)
    plot = tmp_path / "track.png"
    code = main(["simulate", "--scenario", "track", "--trajectory",
                 "move,amplitude=0.2rad,duration=0.3s,start=0.05s", "--duration", "0.5s",
                 "--delay", "0", "--plot", str(plot)])
    out = capsys.readouterr().out
    assert code == 0 and plot.stat().st_size > 0
    assert "joint angle θj" in seen["angle_labels"] and "desired θj^d" in seen["angle_labels"]
    assert np.max(np.abs(seen["joint_angle_rad"] - seen["desired_joint_angle_rad"])) < 1e-12
    assert "tracking error, max" in out
    assert main(["simulate", "--trajectory", "sine,amplitude=1,frequency=1Hz"]) == 2
    assert "needs --scenario track" in capsys.readouterr().err


HARNESS = r"""
#include <stdio.h>
#include "gains.h"
int main(void)
{
    double th[5], tau[3];
    const synth_feedforward_t *f = synth_feedforward_of(0);
    if (!f || !synth_design(0)) return 1;
    while (scanf("%lf %lf %lf %lf %lf %lf %lf %lf", &th[0], &th[1], &th[2], &th[3], &th[4],
                 &tau[0], &tau[1], &tau[2]) == 8)
        printf("%.17g\n", synth_feedforward(f, th, tau));
    return 0;
}
"""


@pytest.mark.slow
def test_c_feedforward_matches_python(tmp_path, capsys):
    compiler = shutil.which("cc") or shutil.which("gcc")
    if compiler is None:
        pytest.skip("no C compiler (cc/gcc) on this machine")
    gains = ("K1=57901.93161500674,B1=236.64813205372292,K2=-36653.03538768733,"
             "B2=-172.64301900392195")
    assert main(["verify", "--gains", gains, "--delay", "1ms", "--json"]) == 0
    result = tmp_path / "r.json"
    result.write_text(capsys.readouterr().out)
    header = tmp_path / "gains.h"
    assert main(["export", str(result), "--format", "c-header", "--out", str(header)]) == 0
    (tmp_path / "main.c").write_text(HARNESS)
    binary = tmp_path / "ff"
    build = subprocess.run([compiler, "-std=c99", "-Wall", "-Wextra", "-Werror", "-o",
                            str(binary), str(tmp_path / "main.c"), f"-I{tmp_path}"],
                           capture_output=True, text=True, check=False)
    assert build.returncode == 0, build.stderr
    rng = np.random.default_rng(7)
    cases = rng.normal(size=(50, 8)) * [0.5, 2, 20, 200, 2000, 10, 100, 1000]
    run = subprocess.run([str(binary)], input="\n".join(" ".join(f"{v:.17g}" for v in c)
                                                       for c in cases),
                         capture_output=True, text=True, check=True)
    plant = Plant(0.44, 17.9, 1180.0, 0.29)
    g = Gains(*(float(v.split("=")[1]) for v in gains.split(",")))
    expected = [feedforward_torque(plant, g, c[:5], c[5:]) for c in cases]
    got = [float(v) for v in run.stdout.split()]
    scale = [sum(abs(a * x) for a, x in zip(np.concatenate(feedforward_coefficients(plant, g)),
                                            c, strict=True)) for c in cases]
    assert np.all(np.abs(np.array(got) - expected) <= 1e-13 * np.array(scale))
