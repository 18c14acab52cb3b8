"""Controllers: the sliding mode controllers with bound estimation and the law they share."""

from smc_pin.controllers.base import Controller, JointController
from smc_pin.controllers.inertia import ModelInertia
from smc_pin.controllers.joint_smc import JointSMC
from smc_pin.controllers.law import BoundEstimationLaw, RobustGains, sat
from smc_pin.controllers.smc_base import SlidingModeController

__all__ = [
    "BoundEstimationLaw",
    "Controller",
    "JointController",
    "JointSMC",
    "ModelInertia",
    "RobustGains",
    "SlidingModeController",
    "sat",
]
