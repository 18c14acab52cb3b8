"""Regressors Φ of Property 1 (eq. 7): Pinocchio-based for any arm, and the paper's own."""

from smc_pin.regressor.base import Regressor
from smc_pin.regressor.base_parameters import BaseParameters, identify_base_parameters
from smc_pin.regressor.paper import PaperRegressor
from smc_pin.regressor.slotine_li import EXTRAS, SlotineLiRegressor

__all__ = [
    "EXTRAS",
    "BaseParameters",
    "PaperRegressor",
    "Regressor",
    "SlotineLiRegressor",
    "identify_base_parameters",
]
