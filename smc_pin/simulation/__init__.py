"""Closed-loop simulation: plant, uncertainties, results and metrics."""

from smc_pin.simulation.metrics import (
    TrackingMetrics,
    chattering_index,
    convergence_time,
    tracking_metrics,
)
from smc_pin.simulation.result import SimulationResult
from smc_pin.simulation.simulator import INTEGRATORS, simulate
from smc_pin.simulation.uncertainties import Friction, MeasurementNoise, sinusoidal_disturbance

__all__ = [
    "INTEGRATORS",
    "Friction",
    "MeasurementNoise",
    "SimulationResult",
    "TrackingMetrics",
    "chattering_index",
    "convergence_time",
    "simulate",
    "sinusoidal_disturbance",
    "tracking_metrics",
]
