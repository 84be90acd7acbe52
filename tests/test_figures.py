"""Figures for a paper (issue 15 item 6), checked on the matplotlib objects: a title naming
the design, the Nyquist figure at the Bode figure's size with its legend outside the
axes, the ψ band on the joint-port phase only, the sweep's reference line labelled with
its own delay, the wall and contact intervals on simulation plots and units chosen by
magnitude."""

from types import SimpleNamespace

import numpy as np
import pytest

from synth.core.model import DesignModel, Gains
from synth.core.problem import Requirements, load_problem
from synth.outputs import plots
from synth.outputs.contact_plots import contact_intervals, scaled_unit, simulation_plot
from synth.outputs.simulate import Scenario, Wall, simulate

PROBLEM = load_problem()


def _caption():
    return plots.design_caption(PROBLEM.source, PROBLEM.gains, PROBLEM.design, 0.3)


def _overlap(a, b) -> bool:
    return not (a.x1 <= b.x0 or b.x1 <= a.x0 or a.y1 <= b.y0 or b.y1 <= a.y0)


def test_caption_names_file_gains_delay_and_psi():
    text = _caption()
    for part in ("valkyrie.toml", "K1 = 69480", "B2 = -1183", "delay 0.1 ms", "ψ = 0.3 rad"):
        assert part in text
    digital = plots.design_caption("r.json", PROBLEM.gains, None, None, 2000.0)
    assert "sampled at 2000 Hz" in digital and "delay" not in digital


@pytest.mark.slow
def test_bode_band_on_the_joint_port_only_and_titled(tmp_path):
    data = plots.bode_plot(PROBLEM.plant, PROBLEM.gains, PROBLEM.design, 0.3,
                           str(tmp_path / "b.png"), title=_caption())
    assert data["layout"]["title"] == _caption()
    assert data["bands"]["magnitude"] == [] and data["bands"]["actuator_phase"] == []
    assert len(data["bands"]["joint_phase"]) == 1 and "ψ = 0.3" in data["bands"][
        "joint_phase"][0]
    assert data["layout"]["size_in"] == pytest.approx(plots.FIGURE_SIZE_IN)


@pytest.mark.slow
def test_nyquist_same_size_legend_outside_the_data(tmp_path):
    bode = plots.bode_plot(PROBLEM.plant, PROBLEM.gains, PROBLEM.design, 0.3,
                           str(tmp_path / "b.png"), title=_caption())
    nyquist = plots.nyquist_plot(PROBLEM.plant, PROBLEM.gains, PROBLEM.design, 0.5176,
                                 str(tmp_path / "n.png"), title=_caption())
    assert nyquist["layout"]["size_in"] == pytest.approx(bode["layout"]["size_in"])
    (axis,) = nyquist["layout"]["axes"]
    assert axis["legend"] is not None and not _overlap(axis["legend"], axis["box"])
    assert nyquist["layout"]["title"] == _caption()


def test_sweep_reference_line_names_its_own_delay(tmp_path):
    points = [SimpleNamespace(value=v, result={"success": True, "stiffness_ratio": 2.0 + v})
              for v in (0.1, 0.2, 0.3)]
    data = plots.sweep_plot("psi", points, PROBLEM, PROBLEM.design, Requirements(),
                            str(tmp_path / "s.png"), title="sweep")
    (reference,) = [label for label in data["labels"] if "gains" in label]
    assert "0.1 ms" in reference  # the bundled file's delay, not the swept value
    assert data["layout"]["title"] == "sweep"


def test_scaled_unit_chooses_by_magnitude():
    assert scaled_unit(np.array([0.0, 3e-3]), "rad") == (1e3, "mrad")
    assert scaled_unit(np.array([2e-7]), "rad") == (1e9, "nrad")
    assert scaled_unit(np.array([4e-6, -5e-5]), "rad")[1] == "µrad"
    assert scaled_unit(np.array([0.5, 2.0]), "rad") == (1.0, "rad")
    assert scaled_unit(np.array([0.0, 25e3]), "Nm") == (1e-3, "kNm")
    assert scaled_unit(np.array([0.0]), "W") == (1.0, "W")


def test_simulation_plot_draws_the_wall_and_contact_intervals(tmp_path):
    wall = Wall(10 * PROBLEM.plant.Ks, 0.0, 0.0)
    result = simulate(PROBLEM.plant, PROBLEM.gains, DesignModel(),
                      Scenario(kind="contact", duration_s=0.2, step_s=1e-4, wall=wall,
                               initial_velocity_rad_s=0.5))
    data = simulation_plot(result, 2830.0, str(tmp_path / "c.png"), title="contact")
    intervals = data["contact_intervals_s"]
    touching = result.signals["joint_angle_rad"] > 0
    assert len(intervals) == int(np.sum(np.diff(touching.astype(int)) == 1) + touching[0])
    assert len(intervals) >= 3
    t = result.signals["time_s"]
    for start, end in intervals:  # inside each interval the joint is past the wall
        inside = (t >= start) & (t <= end)
        assert np.all(result.signals["joint_angle_rad"][inside] > 0)
    assert any(label.startswith("wall") for label in data["angle_labels"])
    assert data["units"][0] == "mrad"  # a few mrad of motion
    assert data["layout"]["title"] == "contact"
    assert contact_intervals([0, 1, 2, 3], [1, -1, 1, 1], 0.0) == [(0.0, 0.0), (2.0, 3.0)]


def test_weight_plot_units_follow_the_signals(tmp_path):
    result = simulate(PROBLEM.plant, Gains(69480.0, 1387.0, -41690.0, -1183.0), DesignModel(),
                      Scenario(kind="weight", duration_s=0.3, step_s=1e-4, on_s=0.05,
                               off_s=0.2, load_torque_nm=0.01))
    data = simulation_plot(result, 2830.0, str(tmp_path / "w.png"))
    assert data["units"][0] == "µrad" and data["units"][1] == "mNm"
    assert data["contact_intervals_s"] == []


@pytest.fixture(scope="module")
def optimum_map(tmp_path_factory):
    """The contact map of the maximum-stiffness optimum at 1 ms (issue 15's example)."""
    from synth.analysis.contact import contact_map
    from synth.outputs.contact_plots import contact_map_plot

    gains = Gains(57901.93161500674, 236.64813205372292, -36653.03538768733,
                  -172.64301900392195)
    design = DesignModel(1e-3)
    result = contact_map(PROBLEM.plant, gains, design, [0.0])
    path = tmp_path_factory.mktemp("map") / "map.png"
    data = contact_map_plot(result, str(path), title="map",
                            model=(PROBLEM.plant, gains, design))
    return result, data, gains, design


def test_contact_fill_follows_the_exact_boundary(optimum_map):
    """Cells three fill cells left and right of boundary points with be < 0.15 carry the
    certified RHP count of that very point (computed afresh), on both sides."""
    from synth.analysis.contact import Environment, coupled_rhp_count

    _, data, gains, design = optimum_map
    panel = data[0.0]
    x_edges, y_edges, filled = panel["fill"]
    ke, be = panel["stiffness_nm_per_rad"], panel["damping_nm_s_per_rad"]
    low = np.flatnonzero((be > 0.01) & (be < 0.15) & (ke > 0))
    assert low.size > 10  # the dense curve resolves the region of the old coarse block
    checked = 0
    for index in low[:: max(1, low.size // 3)][:3]:
        row = np.searchsorted(y_edges, be[index]) - 1
        column = np.searchsorted(x_edges, ke[index]) - 1
        for side in (-3, 3):
            value = filled[row, column + side]
            assert np.isfinite(value)
            k = np.sqrt(x_edges[column + side] * x_edges[column + side + 1])
            b = 0.5 * (y_edges[row] + y_edges[row + 1])
            certified = coupled_rhp_count(PROBLEM.plant, gains, design, Environment(k, b, 0.0))
            assert value == certified, (k, b, value, certified)
            checked += 1
    assert checked == 6


def test_contact_curve_is_smooth_and_the_view_holds_ke_star(optimum_map):
    from synth.outputs.contact_plots import CURVE_STEP

    result, data, _, _ = optimum_map
    panel = data[0.0]
    limit = result.limits[0.0].stiffness_nm_per_rad
    assert panel["xlim"][0] < limit / 2 and panel["xlim"][1] > limit * 2
    ke, be = panel["stiffness_nm_per_rad"], panel["damping_nm_s_per_rad"]
    inside = ((ke > panel["xlim"][0]) & (ke < panel["xlim"][1]) & (be > panel["ylim"][0])
              & (be < panel["ylim"][1]))
    x = np.log10(ke[inside])
    y = np.arcsinh(be[inside] / (result.damping_range[1] * 1e-3))  # the asinh scale
    x = (x - x.min()) / np.ptp(x)
    y = (y - y.min()) / np.ptp(y)
    step = np.hypot(np.diff(x), np.diff(y))
    assert np.max(step) < 4 * CURVE_STEP  # resolved (in this curve's own box)
    turn = np.abs(np.angle(np.exp(1j * np.diff(np.arctan2(np.diff(y), np.diff(x))))))
    assert np.max(turn) < 0.3  # no kink anywhere, the linear-to-log switch included
    assert data["layout"]["title"] == "map"
