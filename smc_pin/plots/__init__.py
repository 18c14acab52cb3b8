"""Figures of simulation results (matplotlib, headless)."""

from smc_pin.plots.joint import (
    PAPER_FIGURES,
    paper_figures,
    plot_comparison,
    plot_joint_signal,
    plot_run,
)

__all__ = ["PAPER_FIGURES", "paper_figures", "plot_comparison", "plot_joint_signal", "plot_run"]
