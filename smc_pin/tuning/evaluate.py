"""One trial's gains on a campaign's episodes: the gains from factors of `auto`, and the runs.

A trial is a set of factors, one per parameter of `TuningSpec.parameters`; the gains are
`auto`'s for the episode's robot, control period and sensor, each multiplied by its factor
(`Lambda`, `Kd_scale`, `boundary_layer`, `layer_bandwidth`: scalars; `Gamma_scale`,
`eta0_scale`: the vectors Γ and η̂(0); `posture_gain`: the Cartesian null-space gain;
`observer_bandwidth`: the bandwidth of the `StateObserver` that `auto` builds for a non-exact
sensor). All factors 1 is exactly `auto(..., sensor=...)`. The episodes are the campaign's,
run by the campaigns' own runner (`smc_pin.campaign.run_episode`) with a `TrialController`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from smc_pin.campaign import Episode, EpisodeSetup, run_episode
from smc_pin.controllers import AutoGains, CartesianSMC, Controller, JointSMC, StateEstimator
from smc_pin.controllers.gains import posture_gain
from smc_pin.regressor import Regressor

__all__ = [
    "TRIAL_COLUMNS",
    "TrialController",
    "posture_gain",
    "run_trial_batch",
    "run_trial_episode",
    "trial_gains",
]

#: the fields of a trial episode's row (a subset of the campaign's `EPISODE_COLUMNS`)
TRIAL_COLUMNS = (
    "key",
    "draw",
    "status",
    "failure_kind",
    "message",
    "rms",
    "max",
    "chattering",
    "saturation",
    "max_torque_rate",
    "rate_limit_share",
    "wall_s",
)


def trial_gains(
    regressor: Regressor,
    control_dt: float,
    factors: Mapping[str, float],
    *,
    q_ref: np.ndarray,
    sensor: Any,
    cartesian: bool,
    actuator: Any = None,
    nominal: Any = None,
) -> AutoGains:
    """`auto`'s gains scaled by `factors` (missing factors are 1): `AutoGains.scaled`.

    With an `actuator` the gains are `auto`'s rate-aware ones (per-joint Λ and K_d, the torque
    state; in task space `AutoGains.for_task_space`), and `torque_bandwidth` and
    `max_reaching_velocity` may be scaled too. The trial's controller is
    `JointSMC.from_auto_gains(regressor, gains)` (`CartesianSMC.from_auto_gains`), and the
    study's best_gains.toml holds these gains exactly. `nominal` (an identification,
    `EpisodeSetup.nominal`) gives θ₀ as in `JointSMC.auto(..., nominal=...)`
    (`AutoGains.design`), the regressor being the identified arm's (`auto_regressor`).

    Returns:
        The gains, their observer included (its bandwidth scaled by `observer_bandwidth`);
        with `cartesian`, made fit for the task space, the posture gain scaled last.
    """
    design = AutoGains.design(
        regressor, control_dt, q_ref=q_ref, sensor=sensor, actuator=actuator, nominal=nominal
    )
    joint_factors = {k: v for k, v in factors.items() if k != "posture_gain"}
    gains = design.scaled(joint_factors)
    if cartesian:
        gains = gains.for_task_space().scaled({"posture_gain": factors.get("posture_gain", 1.0)})
    return gains


@dataclass(frozen=True)
class TrialController:
    """The controller factory of a trial (`smc_pin.campaign.ControllerFactory`).

    Attributes:
        factors: the trial's factors of `auto` (see `trial_gains`).
    """

    factors: Mapping[str, float] = field(default_factory=dict)

    def __call__(self, setup: EpisodeSetup) -> tuple[Controller, StateEstimator | None]:
        """The SMC with the trial's gains for the episode (its observer built in)."""
        ep = setup.episode
        cartesian = ep.space == "cartesian"
        gains = trial_gains(
            setup.regressor, ep.control_dt, self.factors, q_ref=setup.q_ref,
            sensor=setup.sensor, cartesian=cartesian, actuator=setup.actuator,
            nominal=setup.nominal,
        )  # fmt: skip
        if cartesian:
            frame = setup.robot.end_effector_frame
            return CartesianSMC.from_auto_gains(setup.regressor, frame, "pose", gains), None
        return JointSMC.from_auto_gains(setup.regressor, gains), None


def run_trial_episode(ep: Episode, factors: Mapping[str, float]) -> dict[str, Any]:
    """One episode with the trial's gains (`run_episode` with a `TrialController`).

    Returns:
        `TRIAL_COLUMNS` of the campaign's row: status `"ok"`, `"diverged"` or `"failed"`;
        `rms`, `max` over the second half [deg] (Cartesian [mm]); `chattering` [N·m/s] summed
        over joints; `saturation`, the share of the second half with a torque at its limit;
        `max_torque_rate` [N·m/s] and `rate_limit_share`, worst joint.
    """
    row = run_episode(ep, TrialController(dict(factors)))
    return {k: row[k] for k in TRIAL_COLUMNS}


def run_trial_batch(
    episodes: Sequence[Episode], factors: Mapping[str, float]
) -> list[dict[str, Any]]:
    """Run episodes one after the other with the same factors (one Dask task)."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return [run_trial_episode(ep, factors) for ep in episodes]
