"""Joint tracking on any arm with `JointSMC.auto` and a payload the controller does not know.

The scenario behind `JointSMC.auto`'s target: per-joint sinusoids of 0.4 rad at 0.25 Hz about
the middle of the joint ranges, from a 0.1 rad initial error on every joint, control at 1 kHz,
the plant integrated at 10 kHz (RK4) and carrying an unknown 2 kg point mass 5 cm past the last
joint.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from smc_pin.controllers import JointSMC
from smc_pin.regressor import SlotineLiRegressor
from smc_pin.robot import Robot
from smc_pin.simulation.metrics import TrackingMetrics, tracking_metrics
from smc_pin.simulation.result import SimulationResult
from smc_pin.simulation.simulator import simulate
from smc_pin.trajectories import SinusoidTrajectory

__all__ = [
    "JointTrackingRun",
    "payload_past_last_joint",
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


def payload_past_last_joint(robot: Robot, mass: float, distance: float = 0.05) -> Robot:
    """A plant carrying a point mass `distance` [m] past the last joint.

    "Past" is along the direction from the last joint to the robot's tool frame
    (`end_effector_frame`) when that frame is away from the joint, else along the joint
    frame's z axis.
    """
    last = robot.model.njoints - 1
    frame = robot.model.frames[robot.frame_id(robot.end_effector_frame)]
    offset = frame.placement.translation if frame.parentJoint == last else np.zeros(3)
    norm = float(np.linalg.norm(offset))
    direction = offset / norm if norm > 1e-3 else np.array([0.0, 0.0, 1.0])
    return robot.with_payload(mass, distance * direction, joint=robot.joint_names[-1])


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
    """
    center = robot.range_center()
    plant = payload_past_last_joint(robot, payload_kg) if payload_kg else robot
    reference = SinusoidTrajectory(center, amplitude, frequency, model=robot.model)
    controller = JointSMC.auto(SlotineLiRegressor(robot, "base"), control_dt, q_ref=center)
    q0 = np.asarray(pin.integrate(robot.model, center, np.full(robot.nv, initial_error)))
    result = simulate(
        plant,
        controller,
        reference,
        duration,
        control_dt=control_dt,
        q0=q0,
        progress=progress,
        info={"robot": robot.name, "payload_kg": payload_kg, "controller": "JointSMC.auto"},
    )
    return JointTrackingRun(result, tracking_metrics(result, t_start=t_after), controller)
