"""`FrankaInterface`: a Franka FR3 or Panda through pylibfranka's torque control.

pylibfranka is imported when the interface connects, not when this module is imported: it is
the optional extra `smc-pin[franka]`.
"""

from __future__ import annotations

import math
from types import TracebackType
from typing import Any

import numpy as np
import numpy.typing as npt

from smc_pin.errors import ConfigurationError
from smc_pin.hardware.interface import HardwareError, JointState

__all__ = ["FRANKA_DOF", "FrankaInterface"]

FRANKA_DOF = 7

_REALTIME = ("ignore", "enforce")


def _import_pylibfranka() -> Any:
    try:
        import pylibfranka
    except ImportError as exc:
        raise HardwareError(
            "FrankaInterface needs pylibfranka: pip install 'smc-pin[franka]'"
        ) from exc
    return pylibfranka


class FrankaInterface:
    """A Franka arm in torque control at its 1 kHz clock (`RobotInterface`).

    `read()` is libfranka's `readOnce()`, which blocks until the robot's next tick, so the robot
    paces the loop. The robot adds gravity compensation to the commanded torque itself
    (`compensates_gravity = True`) and its documented limit on the torque rate is 1000 N·m/s.

    Args:
        ip: the robot's address (the FCI address of the controller; `127.0.0.1` for
            franky-sim).
        realtime: `"enforce"` (a real robot: needs a realtime kernel, libfranka refuses to run
            otherwise) or `"ignore"` (a simulator, or a test bench without one).

    Raises:
        ConfigurationError: on an empty address or an unknown realtime mode.
    """

    control_period = 1e-3
    compensates_gravity = True
    torque_rate_limit = 1000.0

    def __init__(self, ip: str, realtime: str = "enforce") -> None:
        if not isinstance(ip, str) or not ip.strip():
            raise ConfigurationError(f"ip must be a non-empty host address, got {ip!r}")
        if realtime not in _REALTIME:
            raise ConfigurationError(f"realtime must be one of {_REALTIME}, got {realtime!r}")
        self.ip = ip.strip()
        self.realtime = realtime
        self._robot: Any = None
        self._control: Any = None
        self._torques: Any = None

    @property
    def connected(self) -> bool:
        """True between `__enter__` and `stop()`."""
        return self._control is not None

    def __enter__(self) -> FrankaInterface:
        """Connect and start torque control.

        Raises:
            HardwareError: pylibfranka is missing, or the robot refused the connection or the
                control mode (the message carries libfranka's).
        """
        lib = _import_pylibfranka()
        config = (
            lib.RealtimeConfig.kEnforce
            if self.realtime == "enforce"
            else (lib.RealtimeConfig.kIgnore)
        )
        try:
            self._robot = lib.Robot(self.ip, config)
            self._control = self._robot.start_torque_control()
        except Exception as exc:  # libfranka raises its own exception types
            self._robot = self._control = None
            raise HardwareError(f"cannot start torque control on {self.ip}: {exc}") from exc
        self._torques = lib.Torques
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.stop()

    def read(self) -> JointState:
        """Block until the next 1 kHz tick; the measured state (libfranka `readOnce`)."""
        if self._control is None:
            raise HardwareError("FrankaInterface.read before connecting (use it in a with block)")
        state, _ = self._control.readOnce()
        rate = float(state.control_command_success_rate)
        return JointState(
            np.array(state.q, dtype=float),
            np.array(state.dq, dtype=float),
            float(state.time.to_sec()),
            rate if math.isfinite(rate) else math.nan,
        )

    def write(self, tau: npt.ArrayLike) -> None:
        """Send the torque `(7,)` [N·m], gravity excluded (libfranka `writeOnce`)."""
        if self._control is None:
            raise HardwareError("FrankaInterface.write before connecting (use it in a with block)")
        self._control.writeOnce(self._torques([float(x) for x in np.asarray(tau).reshape(-1)]))

    def stop(self) -> None:
        """End the torque control (idempotent): libfranka `Robot.stop()`, then disconnect."""
        robot, self._robot, self._control = self._robot, None, None
        if robot is not None:
            try:
                robot.stop()
            except Exception as exc:
                raise HardwareError(f"stopping {self.ip} failed: {exc}") from exc
