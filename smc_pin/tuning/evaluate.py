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
from smc_pin.controllers import CartesianSMC, Controller, JointSMC, StateEstimator, StateObserver
from smc_pin.controllers.cartesian_smc import task_space_gains
from smc_pin.controllers.gains import auto_joint_gains, auto_regressor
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


def posture_gain(control_dt: float) -> float:
    """`CartesianSMC.auto`'s null-space gain `min(5, 0.005 / T)` [1/s]."""
    return min(5.0, 0.005 / float(control_dt))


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
) -> dict[str, Any]:
    """`auto`'s constructor arguments scaled by `factors` (missing factors are 1).

    With an `actuator` the gains are `auto`'s rate-aware ones (per-joint Λ and K_d, the torque
    state; in task space `task_space_gains`), and `torque_bandwidth` and
    `max_reaching_velocity` may be scaled too.

    `nominal` (an identification, `EpisodeSetup.nominal`) gives θ₀ as in
    `JointSMC.auto(..., nominal=...)`.

    Returns:
        The arguments of `JointSMC` (with `cartesian`, of `CartesianSMC` less frame and mode),
        the `estimator` included (its bandwidth scaled by `observer_bandwidth`).
    """
    f = {k: float(v) for k, v in factors.items()}
    theta0 = auto_regressor(regressor, nominal)[1]  # an identification's θ₀, or None
    gains = auto_joint_gains(
        regressor, control_dt, q_ref=q_ref, sensor=sensor, actuator=actuator, nominal=theta0
    )
    for knob in ("torque_bandwidth", "max_reaching_velocity"):
        if gains.get(knob) is not None:
            gains[knob] = gains[knob] * f.get(knob, 1.0)
    gains["Lambda"] = gains["Lambda"] * f.get("Lambda", 1.0)
    gains["Kd"] = gains["Kd"] * f.get("Kd_scale", 1.0)
    gains["boundary_layer"] = gains["boundary_layer"] * f.get("boundary_layer", 1.0)
    gains["layer_bandwidth"] = gains["layer_bandwidth"] * f.get("layer_bandwidth", 1.0)
    gains["Gamma"] = np.asarray(gains["Gamma"]) * f.get("Gamma_scale", 1.0)
    gains["eta0"] = np.asarray(gains["eta0"]) * f.get("eta0_scale", 1.0)
    observer = gains.get("estimator")
    factor = f.get("observer_bandwidth", 1.0)
    if isinstance(observer, StateObserver) and factor != 1.0:
        gains["estimator"] = StateObserver(
            regressor.robot, observer.control_dt, observer.bandwidth * factor,
            observer.delay_periods,
        )  # fmt: skip
    if cartesian:
        gains = task_space_gains(gains, regressor.robot, actuator)
        gains["posture_gain"] = posture_gain(control_dt) * f.get("posture_gain", 1.0)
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
            return CartesianSMC(setup.regressor, frame, "pose", **gains), None
        return JointSMC(setup.regressor, **gains), None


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
