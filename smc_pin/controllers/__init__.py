"""Controllers: the sliding mode controllers with bound estimation and the law they share."""

from smc_pin.controllers.base import Controller, JointController, TaskController
from smc_pin.controllers.cartesian_smc import CartesianSMC
from smc_pin.controllers.inertia import ModelInertia
from smc_pin.controllers.joint_smc import JointSMC
from smc_pin.controllers.law import BoundEstimationLaw, RobustGains, sat
from smc_pin.controllers.smc_base import SlidingModeController
from smc_pin.controllers.task_space import TASK_MODES, TaskSpace, as_pose

__all__ = [
    "TASK_MODES",
    "BoundEstimationLaw",
    "CartesianSMC",
    "Controller",
    "JointController",
    "JointSMC",
    "ModelInertia",
    "RobustGains",
    "SlidingModeController",
    "TaskController",
    "TaskSpace",
    "as_pose",
    "sat",
]
