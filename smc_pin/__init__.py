"""smc_pin: sliding mode control with bound estimation (Su & Leung, 1993) for any URDF arm.

Layers, each importing only from those before it: robot loading → regressor → controllers →
trajectories → simulation → viz / plots → cli.
"""

from smc_pin._version import __version__
from smc_pin.errors import (
    ConfigurationError,
    InputError,
    RobotLoadError,
    SimulationError,
    SmcPinError,
)
from smc_pin.regressor import (
    BaseParameters,
    PaperRegressor,
    Regressor,
    SlotineLiRegressor,
    identify_base_parameters,
)
from smc_pin.robot import Robot, known_robots, load_robot, write_payload_urdf

__all__ = [
    "BaseParameters",
    "ConfigurationError",
    "InputError",
    "PaperRegressor",
    "Regressor",
    "Robot",
    "RobotLoadError",
    "SimulationError",
    "SlotineLiRegressor",
    "SmcPinError",
    "__version__",
    "identify_base_parameters",
    "known_robots",
    "load_robot",
    "write_payload_urdf",
]
