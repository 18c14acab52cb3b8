"""The exception tree of smc_pin: every error the package raises derives from `SmcPinError`."""

from __future__ import annotations

__all__ = [
    "ConfigurationError",
    "InputError",
    "RobotLoadError",
    "SimulationError",
    "SmcPinError",
]


class SmcPinError(Exception):
    """Root of every error raised by smc_pin."""


class RobotLoadError(SmcPinError):
    """A robot could not be found, parsed or turned into a Pinocchio model."""


class ConfigurationError(SmcPinError, ValueError):
    """A constructor argument (gain, basis, option) is not allowed."""


class InputError(SmcPinError, ValueError):
    """A run-time input (state, reference, time step) has a wrong shape or value."""


class SimulationError(SmcPinError, RuntimeError):
    """A simulation diverged or could not proceed."""
