"""Robots: `RobotInterface`, Franka, a simulated arm, the pre-flight, safety, `ControlLoop`.

This layer sits after controllers, trajectories, plants and the simulation (whose loop shape,
`smc_pin.simulation.loop`, `ControlLoop` runs), before viz, plots and the command line.
`FrankaInterface` imports pylibfranka only when it connects (the optional extra
`smc-pin[franka]`).
"""

from smc_pin.hardware.franka import FRANKA_DOF, FrankaInterface, franka_advice
from smc_pin.hardware.interface import HardwareError, JointState, RobotInterface
from smc_pin.hardware.loop import (
    HISTOGRAM_EDGES_US,
    STOP_KINDS,
    ControlLoop,
    LoopRun,
    LoopTiming,
    StopReport,
)
from smc_pin.hardware.phases import RobotIO
from smc_pin.hardware.preflight import PlanCheck, PreflightError, check_plan
from smc_pin.hardware.reference import MoveTo, StartedReference, TabulatedReference, time_warp
from smc_pin.hardware.safety import (
    TORQUE_RATE_MARGIN,
    SafetyLayer,
    SafetyLimits,
    SafetyViolationError,
)
from smc_pin.hardware.settings import PreflightSpec, RealtimeSpec, RunPhases
from smc_pin.hardware.sim import PACES, SimInterface

__all__ = [
    "FRANKA_DOF",
    "HISTOGRAM_EDGES_US",
    "PACES",
    "STOP_KINDS",
    "TORQUE_RATE_MARGIN",
    "ControlLoop",
    "FrankaInterface",
    "HardwareError",
    "JointState",
    "LoopRun",
    "LoopTiming",
    "MoveTo",
    "PlanCheck",
    "PreflightError",
    "PreflightSpec",
    "RealtimeSpec",
    "RobotIO",
    "RobotInterface",
    "RunPhases",
    "SafetyLayer",
    "SafetyLimits",
    "SafetyViolationError",
    "SimInterface",
    "StartedReference",
    "StopReport",
    "TabulatedReference",
    "check_plan",
    "franka_advice",
    "time_warp",
]
