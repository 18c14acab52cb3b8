"""Benchmarks: tracking quality against baselines, and the cost of a control step."""

from smc_pin.benchmarks.quality import CONTROLLER_GAINS, QualityRow, control_energy, run_quality
from smc_pin.benchmarks.report import machine_description, run_bench
from smc_pin.benchmarks.timing import TimingRow, serial_chain, time_robot

__all__ = [
    "CONTROLLER_GAINS",
    "QualityRow",
    "TimingRow",
    "control_energy",
    "machine_description",
    "run_bench",
    "run_quality",
    "serial_chain",
    "time_robot",
]
