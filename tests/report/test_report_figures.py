"""The report's figures say what their axes mean and keep every label on the figure, and the
heading is judged against the commanded heading with a deliberate bow offset shown apart."""

import math

import matplotlib.pyplot as plt
import numpy as np
import pytest

import netpen
from netpen.metric_info import BY_KEY
from netpen.report.figures import FIGURE_NAMES, make_figures
from netpen.sim.build import build_net
from netpen.sim.metrics import commanded_heading_metrics

SCENARIO = netpen.default_scenario().with_changes(duration_s=40.0, **{"metrics.settle_s": 0.0})


@pytest.fixture(scope="module")
def run():
    return netpen.simulate(SCENARIO)


@pytest.fixture(scope="module")
def figures(run):
    figs = make_figures(run.columns, build_net(SCENARIO), SCENARIO)
    for fig in figs.values():
        fig.canvas.draw()
    yield figs
    for fig in figs.values():
        plt.close(fig)


def _heading_log(offset_deg: float, n: int = 4000) -> tuple[dict, np.ndarray]:
    """A synthetic log: the vehicle follows a net whose normal turns through +-pi, the brain
    commands a bow offset, and the heading wobbles about the command by a known sine."""
    t = np.linspace(0.0, 400.0, n, endpoint=False)
    psi_true = np.pi - 0.01 * t  # wraps through +-pi: the metric must wrap the difference
    wobble = np.radians(2.0) * np.sin(2 * np.pi * t / 20.0)  # whole periods: RMS 2/sqrt(2) deg
    psi_n_est = psi_true + np.radians(0.5)  # the brain's normal, 0.5 deg off the truth
    psi_d = psi_n_est + np.radians(offset_deg)
    yaw = psi_d + wobble

    def wrap(a):
        return np.arctan2(np.sin(a), np.cos(a))

    cols = {"yaw_rad": wrap(yaw), "psi_d_rad": wrap(psi_d), "psi_n_est_rad": wrap(psi_n_est),
            "psi_true_rad": wrap(psi_true)}  # fmt: skip
    return cols, np.ones(n, bool)


@pytest.mark.parametrize("offset_deg", [10.0, -10.0, 0.0])
def test_heading_error_against_the_command_leaves_the_offset_out(offset_deg):
    cols, mask = _heading_log(offset_deg)
    m = commanded_heading_metrics(cols, mask)
    assert m["heading_error_commanded_rms_deg"] == pytest.approx(2.0 / math.sqrt(2.0), rel=1e-6)
    assert m["heading_offset_commanded_deg"] == pytest.approx(abs(offset_deg), abs=1e-9)
    # against the true normal the offset (and the normal's error) is all there
    true_err = np.degrees(np.arctan2(np.sin(cols["yaw_rad"] - cols["psi_true_rad"]),
                                     np.cos(cols["yaw_rad"] - cols["psi_true_rad"])))  # fmt: skip
    assert math.sqrt(np.mean(true_err**2)) == pytest.approx(
        math.hypot(offset_deg + 0.5, math.sqrt(2.0)), rel=1e-6
    )


def test_heading_metrics_skip_rows_outside_the_mask_and_without_a_normal():
    cols, mask = _heading_log(10.0)
    cols["psi_n_est_rad"][:100] = np.nan  # no net normal (e.g. before the net is found)
    m = commanded_heading_metrics(cols, mask)
    assert m["heading_offset_commanded_deg"] == pytest.approx(10.0)
    none = commanded_heading_metrics(cols, np.zeros_like(mask))
    assert math.isnan(none["heading_error_commanded_rms_deg"]) and math.isnan(
        none["heading_offset_commanded_deg"]
    )


def test_heading_metrics_are_in_the_run_and_described(run):
    for key in ("heading_error_commanded_rms_deg", "heading_offset_commanded_deg"):
        assert key in run.metrics and key in BY_KEY
        assert BY_KEY[key].unit == "deg"
    # the default net following commands no bow offset: the two errors differ by the normal's error only
    assert run.metrics["heading_offset_commanded_deg"] == pytest.approx(0.0, abs=1e-6)
    assert "offset" in BY_KEY["heading_error_rms_deg"].means


def test_every_figure_is_made(figures):
    assert tuple(figures) == FIGURE_NAMES


def test_no_label_is_cut_off(figures):
    for name, fig in figures.items():
        drawn = fig.get_tightbbox(fig.canvas.get_renderer())  # what is drawn, in inches
        box = fig.bbox_inches
        assert drawn.x0 >= box.x0 - 0.01 and drawn.y0 >= box.y0 - 0.01, name
        assert drawn.x1 <= box.x1 + 0.01 and drawn.y1 <= box.y1 + 0.01, name


def test_colour_bar_labels_fit_their_bars(figures):
    # a label longer than its bar reaches past the bar's ends, toward the figure's edge
    for name in ("track_ne", "track_3d"):
        fig = figures[name]
        renderer = fig.canvas.get_renderer()
        bar = next(ax for ax in fig.axes if ax.get_label() == "<colorbar>")
        label = bar.yaxis.label.get_window_extent(renderer)
        extent = bar.get_window_extent(renderer)
        assert label.y0 >= extent.y0 - 1 and label.y1 <= extent.y1 + 1, name
        assert "crosstrack" in bar.get_ylabel()


def test_every_axis_says_its_unit_and_which_way_it_grows(figures):
    for name, fig in figures.items():
        for ax in fig.axes:
            if ax.get_label() == "<colorbar>":
                continue
            labels = [ax.get_xlabel(), ax.get_ylabel()] + (
                [ax.get_zlabel()] if hasattr(ax, "get_zlabel") else []
            )
            for label in filter(None, labels):
                assert "[" in label and "]" in label, (name, label)  # a unit in brackets
            # an axis drawn growing downward says so
            if ax.yaxis_inverted():
                assert "down" in ax.get_ylabel(), (name, ax.get_ylabel())
            if hasattr(ax, "zaxis_inverted") and ax.zaxis_inverted():
                assert "down" in ax.get_zlabel(), (name, ax.get_zlabel())
    depth_error = figures["depth"].axes[1]
    assert depth_error.yaxis_inverted() and "too deep" in depth_error.get_ylabel()


def test_heading_figure_shows_the_error_against_the_command(figures):
    labels = [line.get_label() for line in figures["heading"].axes[1].get_lines()]
    assert any("commanded" in label for label in labels)
    assert any("true normal" in label for label in labels)
