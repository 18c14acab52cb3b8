"""smc_pin: sliding mode control with bound estimation (Su & Leung, 1993) for any URDF arm.

Layers, each importing only from those before it: robot loading → regressor → controllers →
trajectories → plants and sensing → simulation → benchmarks → campaigns → viz / plots → cli.
"""

from smc_pin._version import __version__
from smc_pin.controllers import CartesianSMC, JointSMC, RobustGains
from smc_pin.errors import (
    ConfigurationError,
    InputError,
    RobotLoadError,
    SimulationError,
    SmcPinError,
)
from smc_pin.plants import MujocoPlant, PinocchioPlant, Plant, PyBulletPlant, make_plant
from smc_pin.regressor import (
    BaseParameters,
    PaperRegressor,
    Regressor,
    SlotineLiRegressor,
    identify_base_parameters,
)
from smc_pin.robot import Robot, known_robots, load_robot, write_payload_urdf
from smc_pin.sensing import ActuatorModel, SensorModel, StateObserver, VelocityFilter
from smc_pin.simulation import (
    Friction,
    MeasurementNoise,
    SimulationResult,
    simulate,
    task_metrics,
    tracking_metrics,
)
from smc_pin.trajectories import (
    CircleTrajectory,
    FigureEightTrajectory,
    LineTrajectory,
    PaperTrajectory,
    QuinticTrajectory,
    SinusoidTrajectory,
    WaypointTrajectory,
    start_at_frame,
)

__all__ = [
    "ActuatorModel",
    "BaseParameters",
    "CartesianSMC",
    "CircleTrajectory",
    "ConfigurationError",
    "FigureEightTrajectory",
    "Friction",
    "InputError",
    "JointSMC",
    "LineTrajectory",
    "MeasurementNoise",
    "MujocoPlant",
    "PaperRegressor",
    "PaperTrajectory",
    "PinocchioPlant",
    "Plant",
    "PyBulletPlant",
    "QuinticTrajectory",
    "Regressor",
    "Robot",
    "RobotLoadError",
    "RobustGains",
    "SensorModel",
    "SimulationError",
    "SimulationResult",
    "SinusoidTrajectory",
    "SlotineLiRegressor",
    "SmcPinError",
    "StateObserver",
    "VelocityFilter",
    "WaypointTrajectory",
    "__version__",
    "identify_base_parameters",
    "known_robots",
    "load_robot",
    "make_plant",
    "simulate",
    "start_at_frame",
    "task_metrics",
    "tracking_metrics",
    "write_payload_urdf",
]
