"""Figures: PNG files that decode, with the curves, labels (units), legends and titles asked for."""
from __future__ import annotations

import numpy as np
import pytest
from matplotlib.image import imread

from vuf_bringup.analysis.figures import (
    Run, compare_figure, plot_compare, plot_force, plot_impedance, plot_position, run_figures,
)


def series(f_r=5.0, scale=1.0, n=2001):
    t = np.linspace(0.0, 4.0, n)
    f = np.where(t > 0.5, f_r * (1 - np.exp(-(t - 0.5) / (0.3 * scale))), 0.0)
    return {
        "t": t, "force": f,
        "ee_t": t, "ee_x": 0.38 + 0.03 * np.minimum(t, 1.0),
        "surface_t": t, "x_e": np.full_like(t, 0.4),
        "reference_t": t, "reference_x": np.full_like(t, 0.41),
        "state_t": t, "d": 40.0 + 5 * np.sin(t), "k": np.zeros_like(t),
    }


def lines(ax):
    return {line.get_label(): line for line in ax.get_lines()}


def test_force_plot_content():
    s = series()
    fig = plot_force(s, 5.0, "incline", "vuf_mraic")
    (ax,) = fig.axes
    assert "incline" in ax.get_title() and "vuf_mraic" in ax.get_title()
    assert "[s]" in ax.get_xlabel() and "[N]" in ax.get_ylabel()
    curves = lines(ax)
    np.testing.assert_array_equal(curves["f (measured)"].get_ydata(), s["force"])
    np.testing.assert_array_equal(curves["f_r (desired)"].get_ydata(), np.full_like(s["t"], 5.0))
    assert ax.get_legend() is not None
    assert "f (true contact)" not in curves  # a bag from before issue 18: the reading only


def test_force_plot_shows_the_true_and_the_measured_force_and_overlays_take_the_true():
    s = series()
    s["contact_t"], s["force_true"] = s["t"], s["force"] - 0.5  # a sensor biased by +0.5 N
    curves = lines(plot_force(s, 5.0, "plane", "vuf_mraic").axes[0])
    np.testing.assert_array_equal(curves["f (true contact)"].get_ydata(), s["force_true"])
    np.testing.assert_array_equal(curves["f (measured)"].get_ydata(), s["force"])
    overlay = lines(plot_compare([Run(s, 5.0, "plane", "vuf_mraic")]).axes[0])
    np.testing.assert_array_equal(overlay["f, vuf_mraic"].get_ydata(), s["force_true"])


def test_position_and_impedance_plots():
    s = series()
    (ax,) = plot_position(s, "plane", "constant").axes
    assert "[m]" in ax.get_ylabel() and "plane" in ax.get_title()
    assert {"x (tool)", "x_e (surface)", "x_r (reference)"} <= set(lines(ax))
    ax_d, ax_k = plot_impedance(s, "plane", "constant").axes
    np.testing.assert_array_equal(lines(ax_d)["d(t)"].get_ydata(), s["d"])
    assert "N·s/m" in ax_d.get_ylabel() and "N/m" in ax_k.get_ylabel() and "[s]" in ax_k.get_xlabel()


def test_missing_data_says_so():
    fig = plot_impedance({"t": np.arange(3.0), "force": np.zeros(3)}, "plane", "constant")
    texts = [t.get_text() for ax in fig.axes for t in ax.texts]
    assert any("no damping d" in t for t in texts) and any("no stiffness k" in t for t in texts)


def test_run_figures_write_pngs(tmp_path):
    paths = run_figures(series(), 5.0, "sine", "ftsmc", tmp_path / "figs")
    assert set(paths) == {"force", "position", "impedance"}
    for path in paths.values():
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        image = imread(path)
        assert image.shape[0] > 300 and image.shape[1] > 800
        assert image[..., :3].std() > 0.05  # not a blank canvas


def test_compare_one_axis_per_scenario(tmp_path):
    runs = [Run(series(scale=s), 5.0, scenario, strategy)
            for scenario in ("plane", "incline") for strategy, s in (("constant", 2.0), ("vuf_mraic", 1.0))]
    fig = plot_compare(runs, by="scenario")
    assert len(fig.axes) == 2
    for ax, scenario in zip(fig.axes, ("plane", "incline")):
        assert scenario in ax.get_title()
        assert {"f, constant", "f, vuf_mraic", "f_r"} <= set(lines(ax))
    by_strategy = plot_compare(runs, by="strategy")
    assert [("constant" in a.get_title(), "vuf_mraic" in a.get_title()) for a in by_strategy.axes] == [
        (True, False), (False, True)]
    path = compare_figure(runs, tmp_path / "compare.png")
    assert imread(path).shape[0] > 500
    with pytest.raises(ValueError, match="by='surface'"):
        plot_compare(runs, by="surface")
