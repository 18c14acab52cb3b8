"""Benchmarks: tracking quality against baselines, and the cost of a control step."""

from smc_pin.benchmarks.conditions import QUIET_LOAD_SHARE, RunConditions, check_quiet
from smc_pin.benchmarks.headline import Figure, headline
from smc_pin.benchmarks.quality import CONTROLLER_GAINS, QualityRow, control_energy, run_quality
from smc_pin.benchmarks.report import machine_description, run_bench, write_headline
from smc_pin.benchmarks.simulate_overhead import OverheadRow, simulate_overhead
from smc_pin.benchmarks.timing import (
    TIMING_TARGETS,
    TimingRow,
    serial_chain,
    time_robot,
    timing_targets,
)

__all__ = [
    "CONTROLLER_GAINS",
    "QUIET_LOAD_SHARE",
    "TIMING_TARGETS",
    "Figure",
    "OverheadRow",
    "QualityRow",
    "RunConditions",
    "TimingRow",
    "check_quiet",
    "control_energy",
    "headline",
    "machine_description",
    "run_bench",
    "run_quality",
    "serial_chain",
    "simulate_overhead",
    "time_robot",
    "timing_targets",
    "write_headline",
]
