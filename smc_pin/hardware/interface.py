"""`RobotInterface`: what a control loop needs from a robot, and `JointState`, what it reads.

A robot interface gives the clock: `read()` blocks until the robot's next control tick and
returns the measured state; `write(tau)` sends the torque to hold until the tick after. The
loop calls `start_state()` once after connecting (torque control has not started: the
pre-flight runs then), then `read`, `write`, `read`, `write`, ... strictly in turn (the first
`read` starts torque control), and `stop()` once at the end.

Each interface declares what the controller must know about it: whether the robot adds
gravity to the command itself (`compensates_gravity`), its torque-rate limit, what its
measurements are (`sensor_model()`, a `smc_pin.sensing.SensorModel`: the controller built with
`auto(sensor=...)` from it is the one the simulation validates), and what its drives do to a
command (`actuator_model()`, a `smc_pin.sensing.ActuatorModel`).
"""

from __future__ import annotations

import math
from types import TracebackType
from typing import NamedTuple, Protocol, runtime_checkable

import numpy as np
import numpy.typing as npt

from smc_pin.errors import SmcPinError
from smc_pin.sensing import ActuatorModel, SensorModel

__all__ = ["HardwareError", "JointState", "RobotInterface"]


class HardwareError(SmcPinError, RuntimeError):
    """A robot could not be reached, or its client library is missing or failed."""


class JointState(NamedTuple):
    """One measured state of the arm.

    Attributes:
        q: measured configuration `(nq,)` [rad].
        v: measured velocity `(nv,)` [rad/s].
        t: the robot's time stamp of the sample [s] (its own clock, not the wall clock).
        success_rate: the robot's share of commands that arrived in time over its last
            window (libfranka's `control_command_success_rate`, 1.0 is perfect); NaN when the
            robot does not report one.
        tau: the measured joint torque `(nv,)` [N·m] when the robot reports one (Franka:
            libfranka's `tau_J`, its link-side joint torque sensors; a `SimInterface`: the
            torque that acted on the joints over the period just ended), else None.
    """

    q: np.ndarray
    v: np.ndarray
    t: float
    success_rate: float = math.nan
    tau: np.ndarray | None = None


@runtime_checkable
class RobotInterface(Protocol):
    """A torque-controlled arm driven one control period at a time.

    Use it as a context manager: `__enter__` connects and starts torque control, `__exit__`
    calls `stop()` if the loop did not.

    Attributes:
        control_period: the robot's control period [s] (Franka: 1e-3).
        compensates_gravity: True when the robot adds `g(q)` to the commanded torque itself
            (Franka does), so the command must exclude it.
        torque_rate_limit: the largest torque rate the robot accepts [N·m/s] (Franka: 1000),
            or `math.inf`; the safety layer keeps `TORQUE_RATE_MARGIN` below it.
    """

    control_period: float
    compensates_gravity: bool
    torque_rate_limit: float

    def start_state(self) -> JointState:
        """The measured state before torque control starts (the arm held by the robot)."""
        ...

    def read(self) -> JointState:
        """Block until the next control tick; the measured state (the first starts control)."""
        ...

    def sensor_model(self) -> SensorModel:
        """What `read()` delivers and when a written torque lands, as a `SensorModel`."""
        ...

    def actuator_model(self) -> ActuatorModel:
        """What the robot's drives do to a command (effort clip, rate limit), or ideal."""
        ...

    def write(self, tau: npt.ArrayLike) -> None:
        """Send the joint torque `(nv,)` [N·m] to hold until the next tick."""
        ...

    def stop(self) -> None:
        """End torque control (idempotent); the robot's own controller takes over."""
        ...

    def __enter__(self) -> RobotInterface: ...

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None: ...
