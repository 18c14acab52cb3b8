"""Robustness campaigns: thousands of randomized episodes on Dask, locally or on a cluster."""

from smc_pin.campaign.campaign import Campaign
from smc_pin.campaign.episode import EPISODE_COLUMNS, Episode, episodes_of, run_batch, run_episode
from smc_pin.campaign.result import CampaignResult, summarize
from smc_pin.campaign.spec import CampaignSpec, Perturbations

__all__ = [
    "EPISODE_COLUMNS",
    "Campaign",
    "CampaignResult",
    "CampaignSpec",
    "Episode",
    "Perturbations",
    "episodes_of",
    "run_batch",
    "run_episode",
    "summarize",
]
