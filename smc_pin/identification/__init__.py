"""Identification of the arm and its payload with the controller's own regressor."""

from smc_pin.identification.excitation import (
    Excitation,
    FourierTrajectory,
    excitation,
    stacked_condition_number,
)
from smc_pin.identification.identification import (
    DEFAULT_CUTOFF,
    METHODS,
    Identification,
    identification_regressor,
    identify,
    relative_error,
)
from smc_pin.identification.payload import identify_payload
from smc_pin.robot import Payload, PayloadStd

__all__ = [
    "DEFAULT_CUTOFF",
    "METHODS",
    "Excitation",
    "FourierTrajectory",
    "Identification",
    "Payload",
    "PayloadStd",
    "excitation",
    "identification_regressor",
    "identify",
    "identify_payload",
    "relative_error",
    "stacked_condition_number",
]
