"""Closed-loop simulation: the loop shape, plant, uncertainties, results and metrics."""

from smc_pin.simulation.loop import LOOP_STAGES, ControlCycle, CycleStages
from smc_pin.simulation.metrics import (
    TaskMetrics,
    TrackingMetrics,
    chattering_index,
    command_torque_rates,
    convergence_time,
    periodic_drift,
    rate_limit_share,
    task_metrics,
    torque_rate_limit_of,
    tracking_metrics,
)
from smc_pin.simulation.result import SimulationResult
from smc_pin.simulation.setup import SimulationSetup
from smc_pin.simulation.simulator import INTEGRATORS, run_setup, simulate
from smc_pin.simulation.uncertainties import Friction, MeasurementNoise, sinusoidal_disturbance

__all__ = [
    "INTEGRATORS",
    "LOOP_STAGES",
    "ControlCycle",
    "CycleStages",
    "Friction",
    "MeasurementNoise",
    "SimulationResult",
    "SimulationSetup",
    "TaskMetrics",
    "TrackingMetrics",
    "chattering_index",
    "command_torque_rates",
    "convergence_time",
    "periodic_drift",
    "rate_limit_share",
    "run_setup",
    "simulate",
    "sinusoidal_disturbance",
    "task_metrics",
    "torque_rate_limit_of",
    "tracking_metrics",
]
