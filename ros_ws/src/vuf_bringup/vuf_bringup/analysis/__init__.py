"""Runs turned into numbers (metrics.json) and pictures (PNG figures)."""
from .figures import (
    Run, compare_figure, plot_compare, plot_force, plot_impedance, plot_position, run_figures, save_png,
)
from .metrics import MetricsParams, compute_metrics

__all__ = [
    "MetricsParams", "Run", "compare_figure", "compute_metrics", "plot_compare", "plot_force", "plot_impedance",
    "plot_position", "run_figures", "save_png",
]
