"""Sensing and actuation as a real arm has them, and the estimators that undo their lag.

`SensorModel` (quantized encoders, differenced and filtered velocity, noise, torque delay) is
applied by `simulate(..., sensor=...)` to any plant. The estimators (`VelocityFilter`,
`StateObserver`) live with the controllers, which build them in (`JointSMC.auto(...,
sensor=...)`); they are re-exported here beside the sensor they answer.
"""

from smc_pin.controllers.estimator import StateEstimator
from smc_pin.controllers.state_observer import StateObserver, observer_gains
from smc_pin.controllers.velocity_filter import VelocityFilter
from smc_pin.sensing.sensor_model import VELOCITY_SOURCES, MeasurementNoise, Sensor, SensorModel

__all__ = [
    "VELOCITY_SOURCES",
    "MeasurementNoise",
    "Sensor",
    "SensorModel",
    "StateEstimator",
    "StateObserver",
    "VelocityFilter",
    "observer_gains",
]
