"""Figures of simulation results (matplotlib, headless)."""

from smc_pin.plots.campaign import CAMPAIGN_FIGURES, campaign_figures
from smc_pin.plots.cartesian import desired_positions, plot_task_run
from smc_pin.plots.joint import (
    PAPER_FIGURES,
    envelope,
    paper_figures,
    plot_comparison,
    plot_joint_signal,
    plot_run,
)
from smc_pin.plots.tuning import TUNING_FIGURES, tuning_figures

__all__ = [
    "CAMPAIGN_FIGURES",
    "PAPER_FIGURES",
    "TUNING_FIGURES",
    "campaign_figures",
    "desired_positions",
    "envelope",
    "paper_figures",
    "plot_comparison",
    "plot_joint_signal",
    "plot_run",
    "plot_task_run",
    "tuning_figures",
]
