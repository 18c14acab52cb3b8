"""Robustness campaigns: thousands of randomized episodes on Dask, locally or on a cluster."""

from smc_pin.campaign.campaign import Campaign
from smc_pin.campaign.cluster import (
    INFRASTRUCTURE_ERRORS,
    TaskOutcome,
    client_for,
    is_infrastructure_error,
    run_tasks,
    worker_threads,
)
from smc_pin.campaign.episode import (
    EPISODE_COLUMNS,
    FAILURE_KINDS,
    ControllerFactory,
    Episode,
    EpisodeSetup,
    campaign_controller,
    episodes_of,
    failed_row,
    nominal_regressor,
    nominal_robot,
    plant_robot,
    run_batch,
    run_episode,
)
from smc_pin.campaign.fingerprint import code_fingerprint, robot_fingerprint, spec_fingerprint
from smc_pin.campaign.result import CampaignResult, summarize
from smc_pin.campaign.spec import CampaignSpec, Perturbations

__all__ = [
    "EPISODE_COLUMNS",
    "FAILURE_KINDS",
    "INFRASTRUCTURE_ERRORS",
    "Campaign",
    "CampaignResult",
    "CampaignSpec",
    "ControllerFactory",
    "Episode",
    "EpisodeSetup",
    "Perturbations",
    "TaskOutcome",
    "campaign_controller",
    "client_for",
    "code_fingerprint",
    "episodes_of",
    "failed_row",
    "is_infrastructure_error",
    "nominal_regressor",
    "nominal_robot",
    "plant_robot",
    "robot_fingerprint",
    "run_batch",
    "run_episode",
    "run_tasks",
    "spec_fingerprint",
    "summarize",
    "worker_threads",
]
