"""Real robots: the `RobotInterface` protocol, `FrankaInterface`, the safety layer, `ControlLoop`.

This layer sits after controllers, trajectories and the simulation results, before viz, plots
and the command line. `FrankaInterface` imports pylibfranka only when it connects (the
optional extra `smc-pin[franka]`).
"""

from smc_pin.hardware.franka import FRANKA_DOF, FrankaInterface
from smc_pin.hardware.interface import HardwareError, JointState, RobotInterface
from smc_pin.hardware.loop import STOP_KINDS, ControlLoop, LoopRun, LoopTiming, StopReport
from smc_pin.hardware.reference import MoveTo, StartedReference, TabulatedReference, time_warp
from smc_pin.hardware.safety import SafetyLayer, SafetyLimits, SafetyViolationError

__all__ = [
    "FRANKA_DOF",
    "STOP_KINDS",
    "ControlLoop",
    "FrankaInterface",
    "HardwareError",
    "JointState",
    "LoopRun",
    "LoopTiming",
    "MoveTo",
    "RobotInterface",
    "SafetyLayer",
    "SafetyLimits",
    "SafetyViolationError",
    "StartedReference",
    "StopReport",
    "TabulatedReference",
    "time_warp",
]
