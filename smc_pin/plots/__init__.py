"""Figures of simulation results (matplotlib, headless)."""

from smc_pin.plots.campaign import (
    CAMPAIGN_FIGURES,
    campaign_figures,
    distribution_figure,
    metrics_against,
    paired_figure,
    perturbation_columns,
    perturbation_figure,
)
from smc_pin.plots.cartesian import desired_positions, plot_task_run
from smc_pin.plots.joint import (
    PAPER_FIGURES,
    envelope,
    paper_figures,
    plot_comparison,
    plot_joint_signal,
    plot_run,
)
from smc_pin.plots.tuning import (
    TUNING_FIGURES,
    history_figure,
    importances_figure,
    pareto_figure,
    tuning_figures,
)

__all__ = [
    "CAMPAIGN_FIGURES",
    "PAPER_FIGURES",
    "TUNING_FIGURES",
    "campaign_figures",
    "desired_positions",
    "distribution_figure",
    "envelope",
    "history_figure",
    "importances_figure",
    "metrics_against",
    "paired_figure",
    "paper_figures",
    "pareto_figure",
    "perturbation_columns",
    "perturbation_figure",
    "plot_comparison",
    "plot_joint_signal",
    "plot_run",
    "plot_task_run",
    "tuning_figures",
]
