"""Controllers: the joint-space SMC with bound estimation and the law it shares."""

from smc_pin.controllers.base import JointController
from smc_pin.controllers.inertia import ModelInertia
from smc_pin.controllers.joint_smc import JointSMC
from smc_pin.controllers.law import BoundEstimationLaw, RobustGains, sat

__all__ = [
    "BoundEstimationLaw",
    "JointController",
    "JointSMC",
    "ModelInertia",
    "RobustGains",
    "sat",
]
