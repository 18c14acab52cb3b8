"""`payload_past_last_joint`: the unknown point mass the benchmarks and campaigns put on an arm."""

from __future__ import annotations

import numpy as np

from smc_pin.robot.robot import Robot

__all__ = ["payload_past_last_joint"]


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
