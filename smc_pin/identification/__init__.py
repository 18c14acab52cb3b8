"""Identification of the arm and its payload with the controller's own regressor."""

from smc_pin.identification.identification import (
    DEFAULT_CUTOFF,
    METHODS,
    Identification,
    identification_regressor,
    identify,
)

__all__ = [
    "DEFAULT_CUTOFF",
    "METHODS",
    "Identification",
    "identification_regressor",
    "identify",
]
