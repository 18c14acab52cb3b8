"""One trial's gains on a campaign's episodes: the gains from factors of `auto`, and the runs.

A trial is a set of factors, one per parameter of `TuningSpec.parameters`; the gains are
`auto`'s for the episode's robot, control period and sensor, each multiplied by its factor
(`Lambda`, `Kd_scale`, `boundary_layer`, `layer_bandwidth`: scalars; `Gamma_scale`,
`eta0_scale`: the vectors Γ and η̂(0); `posture_gain`: the Cartesian null-space gain). All
factors 1 is exactly `auto(..., sensor=...)`. The episodes are the campaign's (scenario,
perturbations, sensing, observer): see `smc_pin.campaign.episode`.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Mapping, Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from smc_pin.campaign.episode import Episode, _nominal, _plant_robot, _regressor
from smc_pin.controllers.gains import auto_joint_gains
from smc_pin.errors import SmcPinError
from smc_pin.regressor import Regressor

__all__ = ["TRIAL_COLUMNS", "run_trial_batch", "run_trial_episode", "trial_gains"]

#: the fields of a trial episode's row
TRIAL_COLUMNS = ("key", "draw", "status", "message", "rms", "max", "chattering", "saturation")


def trial_gains(
    regressor: Regressor,
    control_dt: float,
    factors: Mapping[str, float],
    *,
    q_ref: np.ndarray,
    sensor: Any,
    cartesian: bool,
) -> dict[str, Any]:
    """`auto`'s constructor arguments scaled by `factors` (missing factors are 1).

    Returns:
        The arguments of `JointSMC` (with `cartesian`, of `CartesianSMC` less frame and mode),
        the `estimator` included.
    """
    f = {k: float(v) for k, v in factors.items()}
    gains = auto_joint_gains(regressor, control_dt, q_ref=q_ref, sensor=sensor)
    gains["Lambda"] = gains["Lambda"] * f.get("Lambda", 1.0)
    gains["Kd"] = gains["Kd"] * f.get("Kd_scale", 1.0)
    gains["boundary_layer"] = gains["boundary_layer"] * f.get("boundary_layer", 1.0)
    gains["layer_bandwidth"] = gains["layer_bandwidth"] * f.get("layer_bandwidth", 1.0)
    gains["Gamma"] = np.asarray(gains["Gamma"]) * f.get("Gamma_scale", 1.0)
    gains["eta0"] = np.asarray(gains["eta0"]) * f.get("eta0_scale", 1.0)
    if cartesian:
        gains["posture_gain"] = min(5.0, 0.005 / control_dt) * f.get("posture_gain", 1.0)
    return gains


def _saturation(u: np.ndarray, limit: np.ndarray | None) -> float:
    """The share of samples where some joint's torque is at its limit (0.1 % of it)."""
    if limit is None or u.size == 0:
        return 0.0
    at = np.any(np.abs(u) >= 0.999 * np.asarray(limit), axis=1)
    return float(np.mean(at))


def run_trial_episode(ep: Episode, factors: Mapping[str, float]) -> dict[str, Any]:
    """One episode with the trial's gains; a failing run is a recorded outcome.

    Returns:
        `TRIAL_COLUMNS`: status `"ok"`, `"diverged"` or `"failed"`; `rms`, `max` over the
        second half [deg] (Cartesian [mm]); `chattering` [N·m/s] summed over joints;
        `saturation`, the share of the second half with a torque at its limit.
    """
    import pinocchio as pin

    from smc_pin.controllers import CartesianSMC, JointSMC
    from smc_pin.plants import Friction, make_plant
    from smc_pin.sensing import SensorModel
    from smc_pin.simulation import simulate, task_metrics, tracking_metrics
    from smc_pin.trajectories import CircleTrajectory, SinusoidTrajectory, frame_pose

    row: dict[str, Any] = {"key": ep.key, "draw": ep.draw, "status": "ok", "message": ""}
    row.update(rms=math.nan, max=math.nan, chattering=math.nan, saturation=math.nan)
    cartesian = ep.space == "cartesian"
    start = time.perf_counter()
    try:
        robot = _nominal(ep.robot)
        base = SensorModel.realistic() if ep.sensing == "realistic" else SensorModel()
        sensor = replace(base, delay_periods=base.delay_periods + ep.delay_periods)
        q_ref = robot.home()
        reg = _regressor(ep.robot, threading.get_ident())
        gains = trial_gains(
            reg, ep.control_dt, factors, q_ref=q_ref, sensor=sensor, cartesian=cartesian
        )
        if cartesian:
            frame = robot.end_effector_frame
            controller: Any = CartesianSMC(reg, frame, "pose", **gains)
            pose = frame_pose(robot, q_ref, frame)
            reference: Any = CircleTrajectory.from_pose(pose, 0.05, 0.5, plane="xy")
        else:
            controller = JointSMC(reg, **gains)
            reference = SinusoidTrajectory(q_ref, 0.4, 0.25, model=robot.model)
        q0 = np.asarray(pin.integrate(robot.model, q_ref, np.full(robot.nv, ep.initial_error_rad)))
        friction = Friction(ep.viscous, ep.coulomb) if ep.viscous or ep.coulomb else None
        plant = make_plant(_plant_robot(ep, robot), ep.plant, friction=friction)
        try:
            result = simulate(
                plant, controller, reference, ep.duration, control_dt=ep.control_dt, q0=q0,
                sensor=sensor, seed=ep.seed, progress=False,
            )  # fmt: skip
        finally:
            plant.close()
        t_after = ep.duration / 2
        if cartesian:
            tm = task_metrics(result, t_after)
            row.update(rms=1e3 * tm.position_rms, max=1e3 * tm.position_max)
            row["chattering"] = float(np.sum(tm.torque_variation_per_s))
        else:
            jm = tracking_metrics(result, t_after)
            row.update(rms=math.degrees(float(np.max(jm.rms_error))))
            row.update(max=math.degrees(float(np.max(jm.max_error))))
            row["chattering"] = float(np.sum(jm.torque_variation_per_s))
        window = result.t >= t_after - 1e-12
        row["saturation"] = _saturation(result.u[window], gains.get("torque_limit"))
    except SmcPinError as exc:
        diverged = type(exc).__name__ == "SimulationError"
        row.update(status="diverged" if diverged else "failed", message=str(exc)[:300])
    except Exception as exc:  # a failing episode makes the trial infeasible, not the study fail
        row.update(status="failed", message=f"{type(exc).__name__}: {str(exc)[:300]}")
    row["wall_s"] = time.perf_counter() - start
    return row


def run_trial_batch(
    episodes: Sequence[Episode], factors: Mapping[str, float]
) -> list[dict[str, Any]]:
    """Run episodes one after the other with the same factors (one Dask task)."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return [run_trial_episode(ep, factors) for ep in episodes]
