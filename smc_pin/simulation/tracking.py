"""Tracking scenarios on any arm with `auto` gains and a payload the controller does not know.

Joint space (`run_joint_tracking`), the scenario behind `JointSMC.auto`'s target: per-joint
sinusoids of 0.4 rad at 0.25 Hz about the middle of the joint ranges, from a 0.1 rad initial
error on every joint, control at 1 kHz, the plant integrated at 10 kHz (RK4) and carrying an
unknown 2 kg point mass 5 cm past the last joint.

Cartesian space (`run_cartesian_tracking`): a circle, figure-eight or line starting at the
frame's current pose, tracked by `CartesianSMC.auto` in position or pose mode.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from smc_pin.controllers import CartesianSMC, JointSMC
from smc_pin.errors import ConfigurationError
from smc_pin.plants import make_plant
from smc_pin.regressor import SlotineLiRegressor
from smc_pin.robot import Robot, payload_past_last_joint, start_configuration
from smc_pin.sensing import ActuatorModel, SensorModel
from smc_pin.simulation.metrics import (
    TaskMetrics,
    TrackingMetrics,
    periodic_drift,
    task_metrics,
    tracking_metrics,
)
from smc_pin.simulation.result import SimulationResult
from smc_pin.simulation.simulator import simulate
from smc_pin.trajectories import (
    CartesianTrajectory,
    CircleTrajectory,
    FigureEightTrajectory,
    LineTrajectory,
    SinusoidTrajectory,
    frame_pose,
)

__all__ = [
    "CARTESIAN_TRAJECTORIES",
    "CartesianTrackingRun",
    "JointTrackingRun",
    "payload_past_last_joint",
    "run_cartesian_tracking",
    "run_joint_tracking",
]


def joint_range_center(robot: Robot) -> np.ndarray:
    """The middle of each joint's range, limits clipped to [−π, π] `(nq,)` [rad]."""
    return (
        robot.copy()
        .__class__(  # the home rule without a named home
            model=robot.model, data=robot.data, name=robot.name
        )
        .home()
    )


@dataclass(frozen=True)
class JointTrackingRun:
    """A joint tracking run and its metrics after the transient.

    Attributes:
        result: the simulation.
        metrics: metrics over `t ≥ t_after`.
        controller: the controller used (with its gains).
    """

    result: SimulationResult
    metrics: TrackingMetrics
    controller: JointSMC


def run_joint_tracking(
    robot: Robot,
    *,
    payload_kg: float = 2.0,
    duration: float = 7.0,
    t_after: float = 3.0,
    amplitude: float = 0.4,
    frequency: float = 0.25,
    initial_error: float = 0.1,
    control_dt: float = 1e-3,
    progress: bool = False,
    plant: str = "pinocchio",
    sensor: SensorModel | None = None,
    actuator: ActuatorModel | None = None,
) -> JointTrackingRun:
    """Track per-joint sinusoids with `JointSMC.auto` (base basis) on a plant with a payload.

    Args:
        robot: the controller's model; the plant is it plus the payload.
        payload_kg: the unknown payload [kg], `payload_past_last_joint` (5 cm).
        duration: simulated time [s].
        t_after: metrics are taken over `t ≥ t_after` [s].
        amplitude: sinusoid amplitude [rad].
        frequency: sinusoid frequency [Hz].
        initial_error: initial error on every joint [rad].
        control_dt: control period [s]; the plant step is a tenth of it.
        progress: show a progress bar.
        plant: the engine, `"pinocchio"`, `"mujoco"` or `"pybullet"`.
        sensor: what the controller reads (default exact); `auto` is told it
            (`JointSMC.auto(..., sensor=...)`).
        actuator: the drive (`ActuatorModel`), on the plant's side and told to `auto`
            (the rate-aware gains); the controller starts from the torque that holds the
            plant at q0. None: none.
    """
    center = robot.range_center()
    loaded = payload_past_last_joint(robot, payload_kg) if payload_kg else robot
    reference = SinusoidTrajectory(center, amplitude, frequency, model=robot.model)
    controller = JointSMC.auto(
        SlotineLiRegressor(robot, "base"),
        control_dt,
        q_ref=center,
        sensor=sensor,
        actuator=actuator,
    )
    q0 = np.asarray(pin.integrate(robot.model, center, np.full(robot.nv, initial_error)))
    result = _on_plant(
        loaded, plant, controller, reference, duration, control_dt=control_dt, q0=q0,
        sensor=sensor, actuator=actuator, progress=progress,
        info={"robot": robot.name, "payload_kg": payload_kg, "controller": "JointSMC.auto"},
    )  # fmt: skip
    return JointTrackingRun(result, tracking_metrics(result, t_start=t_after), controller)


def _on_plant(
    loaded: Robot, plant: str, controller: Any, reference: Any, duration: float, **kwargs: Any
) -> SimulationResult:
    """`simulate` on a new `plant` engine of `loaded`, closed after.

    With an actuator, `simulate` starts the law, the drive and the sensor from the torque
    that holds the plant at q0.
    """
    engine = make_plant(loaded, plant)
    try:
        return simulate(engine, controller, reference, duration, **kwargs)
    finally:
        engine.close()


def _cartesian_path(
    trajectory: str, pose: pin.SE3, radius: float, frequency: float, plane: str
) -> CartesianTrajectory:
    """The path of `run_cartesian_tracking`, starting at `pose`."""
    if trajectory == "circle":
        return CircleTrajectory.from_pose(pose, radius, frequency, plane=plane)
    if trajectory == "figure8":
        return FigureEightTrajectory.from_pose(pose, radius, frequency, plane=plane)
    first_axis = np.eye(3)["xyz".index(plane[0])]
    return LineTrajectory.from_pose(pose, 2.0 * radius * first_axis, 1.0 / frequency)


CARTESIAN_TRAJECTORIES = ("circle", "figure8", "line")


@dataclass(frozen=True)
class CartesianTrackingRun:
    """A Cartesian tracking run and its metrics after the transient.

    Attributes:
        result: the simulation (`x_error`, `x` filled).
        metrics: task-space metrics over `t ≥ t_after`.
        joint_drift: `periodic_drift` over the last period [rad] for periodic paths on a
            redundant arm, else None.
        controller: the controller used.
    """

    result: SimulationResult
    metrics: TaskMetrics
    joint_drift: float | None
    controller: CartesianSMC


def run_cartesian_tracking(
    robot: Robot,
    *,
    frame: str | None = None,
    mode: str = "pose",
    trajectory: str = "circle",
    axes: tuple[int, ...] | None = None,
    plane: str = "xy",
    radius: float = 0.05,
    frequency: float = 0.5,
    payload_kg: float = 1.0,
    duration: float = 6.0,
    t_after: float = 2.0,
    q0: npt.ArrayLike | None = None,
    control_dt: float = 1e-3,
    progress: bool = False,
    plant: str = "pinocchio",
    sensor: SensorModel | None = None,
    actuator: ActuatorModel | None = None,
) -> CartesianTrackingRun:
    """Track a path that starts at the frame's current pose with `CartesianSMC.auto`.

    Args:
        robot: the controller's model; the plant carries `payload_kg` past the last joint.
        frame: the controlled frame; default `robot.end_effector_frame`.
        mode: `"position"` or `"pose"`.
        trajectory: `"circle"` (radius, frequency), `"figure8"` (size = radius) or `"line"`
            (2·radius along the plane's first axis in 1/frequency seconds, then held).
        axes: position mode: the world axes controlled (e.g. `(0, 2)`).
        plane: the world plane of the path, `"xy"`, `"xz"` or `"yz"`.
        radius: [m].
        frequency: [Hz].
        payload_kg: the unknown payload [kg].
        duration: simulated time [s].
        t_after: metrics over `t ≥ t_after` [s].
        q0: initial configuration `(nq,)`; default `start_configuration(robot, frame)`: the
            name's home, else a seeded search for a pose of large manipulability away from
            the joint limits and torque saturation.
        control_dt: control period [s]; the plant step is a tenth of it.
        progress: show a progress bar.
        plant: the engine, `"pinocchio"`, `"mujoco"` or `"pybullet"`.
        sensor: what the controller reads (default exact); `auto` is told it.
        actuator: the drive, as for `run_joint_tracking`.

    Raises:
        ConfigurationError: on an unknown trajectory kind.
    """
    if trajectory not in CARTESIAN_TRAJECTORIES:
        raise ConfigurationError(
            f"trajectory must be one of {CARTESIAN_TRAJECTORIES}, got {trajectory!r}"
        )
    frame = robot.end_effector_frame if frame is None else frame
    rows = "pose" if mode == "pose" else ("position" if axes is None else tuple(axes))
    start = start_configuration(robot, frame, rows).q if q0 is None else np.asarray(q0, float)
    path = _cartesian_path(trajectory, frame_pose(robot, start, frame), radius, frequency, plane)
    loaded = payload_past_last_joint(robot, payload_kg) if payload_kg else robot
    controller = CartesianSMC.auto(
        SlotineLiRegressor(robot, "base"),
        frame,
        mode,
        control_dt,
        q_ref=start,
        axes=axes,
        sensor=sensor,
        actuator=actuator,
    )
    info = {"robot": robot.name, "frame": frame, "mode": mode, "trajectory": trajectory,
            "axes": None if axes is None else list(axes), "payload_kg": payload_kg,
            "controller": "CartesianSMC.auto"}  # fmt: skip
    result = _on_plant(
        loaded, plant, controller, path, duration, control_dt=control_dt, q0=start,
        sensor=sensor, actuator=actuator, progress=progress, info=info,
    )  # fmt: skip
    drift = None
    if controller.redundant and trajectory != "line" and duration >= 2.0 / frequency:
        drift = periodic_drift(result, 1.0 / frequency)
    return CartesianTrackingRun(result, task_metrics(result, t_start=t_after), drift, controller)
