"""Controllers: the sliding mode controllers with bound estimation, and baselines.

The SMCs share one law; the baselines are computed torque, Slotine–Li adaptive control,
classic SMC with fixed bounds and task-space computed torque. The estimators a controller may
carry between the measurement and the law (`StateObserver`, `VelocityFilter`) are here too.
"""

from smc_pin.controllers.adaptive import SlotineLiAdaptive
from smc_pin.controllers.base import Controller, JointController, TaskController
from smc_pin.controllers.cartesian_smc import CartesianSMC
from smc_pin.controllers.classic_smc import ClassicSMC
from smc_pin.controllers.computed_torque import ComputedTorque
from smc_pin.controllers.estimator import StateEstimator
from smc_pin.controllers.factory import (
    ARM_CLASSIC_SIZED_KG,
    ARM_CONTROLLERS,
    arm_controller,
    arm_controllers,
    arm_estimator,
)
from smc_pin.controllers.gains import AutoGains, ObserverGains
from smc_pin.controllers.inertia import ModelInertia
from smc_pin.controllers.joint_reference import JointReference
from smc_pin.controllers.joint_smc import JointSMC
from smc_pin.controllers.law import BoundEstimationLaw, sat
from smc_pin.controllers.law_gains import LawGains, LawOptions, LayerSpec, RobustGains
from smc_pin.controllers.reaching import ReachingSpec
from smc_pin.controllers.smc_base import SlidingModeController
from smc_pin.controllers.state_observer import StateObserver
from smc_pin.controllers.task_computed_torque import TaskComputedTorque
from smc_pin.controllers.task_space import TASK_MODES, TaskOptions, TaskSpace, as_pose, log3
from smc_pin.controllers.torque_state import DriveSpec, TorqueState
from smc_pin.controllers.velocity_filter import VelocityFilter

__all__ = [
    "ARM_CLASSIC_SIZED_KG",
    "ARM_CONTROLLERS",
    "TASK_MODES",
    "AutoGains",
    "BoundEstimationLaw",
    "CartesianSMC",
    "ClassicSMC",
    "ComputedTorque",
    "Controller",
    "DriveSpec",
    "JointController",
    "JointReference",
    "JointSMC",
    "LawGains",
    "LawOptions",
    "LayerSpec",
    "ModelInertia",
    "ObserverGains",
    "ReachingSpec",
    "RobustGains",
    "SlidingModeController",
    "SlotineLiAdaptive",
    "StateEstimator",
    "StateObserver",
    "TaskComputedTorque",
    "TaskController",
    "TaskOptions",
    "TaskSpace",
    "TorqueState",
    "VelocityFilter",
    "arm_controller",
    "arm_controllers",
    "arm_estimator",
    "as_pose",
    "log3",
    "sat",
]
