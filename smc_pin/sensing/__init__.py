"""Sensing and actuation as a real arm has them, and the estimators that undo their lag.

`SensorModel` (quantized encoders, differenced and filtered velocity, noise, torque delay) is
applied by `simulate(..., sensor=...)` to any plant; `ActuatorModel` (effort clip, torque-rate
limit, lag: what a drive does with a command) by `simulate(..., actuator=...)`. The estimators
(`VelocityFilter`, `StateObserver`) live with the controllers, which build them in
(`JointSMC.auto(..., sensor=...)`); they are re-exported here beside the sensor they answer.
"""

from smc_pin.controllers.estimator import StateEstimator
from smc_pin.controllers.state_observer import StateObserver, observer_gains
from smc_pin.controllers.velocity_filter import VelocityFilter
from smc_pin.sensing.actuator_model import (
    FRANKA_EFFORT_LIMIT,
    FRANKA_TORQUE_RATE_LIMIT,
    Actuator,
    ActuatorActivity,
    ActuatorModel,
)
from smc_pin.sensing.sensor_model import VELOCITY_SOURCES, MeasurementNoise, Sensor, SensorModel

__all__ = [
    "FRANKA_EFFORT_LIMIT",
    "FRANKA_TORQUE_RATE_LIMIT",
    "VELOCITY_SOURCES",
    "Actuator",
    "ActuatorActivity",
    "ActuatorModel",
    "MeasurementNoise",
    "Sensor",
    "SensorModel",
    "StateEstimator",
    "StateObserver",
    "VelocityFilter",
    "observer_gains",
]
