"""Robot loading: any URDF (a path, a name in `robots/`, or an example-robot-data name)."""

from smc_pin.robot.inertia_repair import (
    INERTIA_MODES,
    InertiaRepair,
    repair_inertia,
    triangle_violation,
)
from smc_pin.robot.payload import Payload, PayloadStd, payload_past_last_joint
from smc_pin.robot.registry import RobotEntry, example_robot_data_share, known_robots
from smc_pin.robot.robot import Robot, load_robot
from smc_pin.robot.start_pose import (
    StartPose,
    joint_limit_margin,
    manipulability,
    start_configuration,
)
from smc_pin.robot.urdf_tools import check_urdf, read_urdf, write_payload_urdf

__all__ = [
    "INERTIA_MODES",
    "InertiaRepair",
    "Payload",
    "PayloadStd",
    "Robot",
    "RobotEntry",
    "StartPose",
    "check_urdf",
    "example_robot_data_share",
    "joint_limit_margin",
    "known_robots",
    "load_robot",
    "manipulability",
    "payload_past_last_joint",
    "read_urdf",
    "repair_inertia",
    "start_configuration",
    "triangle_violation",
    "write_payload_urdf",
]
