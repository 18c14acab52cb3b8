"""`FrankaInterface`: a Franka FR3 or Panda through pylibfranka's torque control.

pylibfranka is imported when the interface connects, not when this module is imported: it is
the optional extra `smc-pin[franka]`.

Errors are reported so that a person can act on them: libfranka's exception (a
`ControlException` for a reflex or a communication error, a `NetworkException`, a
`RealtimeException`), the robot's own error flags (`last_motion_errors`, `current_errors`) and
the next step to take (`franka_advice`).
"""

from __future__ import annotations

import dataclasses
import math
import os
from types import TracebackType
from typing import Any

import numpy as np
import numpy.typing as npt

from smc_pin.errors import ConfigurationError
from smc_pin.hardware.interface import HardwareError, JointState
from smc_pin.hardware.safety import TORQUE_RATE_MARGIN
from smc_pin.sensing import ActuatorModel, SensorModel

__all__ = ["FRANKA_DOF", "FrankaInterface", "franka_advice"]

FRANKA_DOF = 7

_REALTIME = ("ignore", "enforce")

_ADVICE = {
    "realtime": (
        "install a PREEMPT_RT kernel for a real arm, or use --realtime ignore for a simulator "
        "(franky-sim)"
    ),
    "communication_constraints_violation": (
        "the loop answered the robot too late: use a PREEMPT_RT kernel, a wired link straight "
        "to the controller, no other load on the machine (docs/hardware.md, real-time); run "
        "again with --recover"
    ),
    "controller_torque_discontinuity": (
        "the command changed faster than the robot accepts (1000 N·m/s): keep --torque-rate "
        "below it and check the gains (smc-pin run --dry-run); run again with --recover"
    ),
    "reflex": (
        "a reflex stopped the arm (a collision, a limit or a torque threshold): clear the "
        "workspace, check the plan with --dry-run, then run again with --recover"
    ),
    "limits": (
        "the arm reached a joint or Cartesian limit: start from another pose or lower the "
        "amplitude (--dry-run shows the plan); run again with --recover"
    ),
    "network": (
        "the robot cannot be reached: check the address (the FCI address of the controller), "
        "the cable, that FCI is enabled in Desk and the brakes are open"
    ),
    "other": "read the robot's error flags above in Desk; run again with --recover",
}


def franka_advice(message: str, flags: list[str]) -> str:
    """The next step to take for a libfranka error `message` and the robot's error `flags`."""
    text = message.lower()
    if "realtime" in text:
        return _ADVICE["realtime"]
    for flag in ("communication_constraints_violation", "controller_torque_discontinuity"):
        if flag in flags or flag in text:
            return _ADVICE[flag]
    if any("reflex" in f for f in flags) or "reflex" in text:
        return _ADVICE["reflex"]
    if any("limit" in f for f in flags):
        return _ADVICE["limits"]
    if "network" in text or "connect" in text or "udp" in text or "tcp" in text:
        return _ADVICE["network"]
    return _ADVICE["other"]


def _scheduling() -> tuple[int, Any] | None:
    """The calling thread's scheduling policy and parameters (None where not available)."""
    try:
        return os.sched_getscheduler(0), os.sched_getparam(0)
    except (AttributeError, OSError):
        return None


def _restore_scheduling(policy: tuple[int, Any] | None) -> None:
    if policy is None:
        return
    try:
        os.sched_setscheduler(0, policy[0], policy[1])
    except (AttributeError, OSError):
        pass  # not permitted: the policy stays as libfranka left it


def _error_flags(errors: Any) -> list[str]:
    """The names of the flags set in a libfranka `Errors` object."""
    names: list[str] = []
    if errors is None:
        return names
    for name in dir(errors):
        if name.startswith("_"):
            continue
        try:
            value = getattr(errors, name)
        except Exception:  # an accessor that fails: not a flag
            continue
        if isinstance(value, bool) and value:
            names.append(name)
    return names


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
        recover: run libfranka's `automatic_error_recovery()` after connecting, before the
            start (clears a reflex left by an earlier run).

    Raises:
        ConfigurationError: on an empty address or an unknown realtime mode.
    """

    control_period = 1e-3
    compensates_gravity = True
    torque_rate_limit = 1000.0

    def __init__(self, ip: str, realtime: str = "enforce", recover: bool = False) -> None:
        if not isinstance(ip, str) or not ip.strip():
            raise ConfigurationError(f"ip must be a non-empty host address, got {ip!r}")
        if realtime not in _REALTIME:
            raise ConfigurationError(f"realtime must be one of {_REALTIME}, got {realtime!r}")
        self.ip = ip.strip()
        self.realtime = realtime
        self.recover = bool(recover)
        self._lib: Any = None
        self._policy: tuple[int, Any] | None = None
        self._robot: Any = None
        self._control: Any = None
        self._torques: Any = None

    @property
    def connected(self) -> bool:
        """True between `__enter__` and `stop()`."""
        return self._robot is not None

    def sensor_model(self) -> SensorModel:
        """Franka's measurement: `q` and `dq` as measured, the torque one period late."""
        return SensorModel(velocity="measured", delay_periods=1)

    def actuator_model(self) -> ActuatorModel:
        """Franka's drives as the controller may use them.

        `ActuatorModel.franka()` (87/12 N·m) with the rate the safety layer lets through,
        1000 − `TORQUE_RATE_MARGIN` N·m/s.
        """
        return dataclasses.replace(
            ActuatorModel.franka(), torque_rate_limit=self.torque_rate_limit - TORQUE_RATE_MARGIN
        )

    def _error(self, what: str, exc: BaseException) -> HardwareError:
        """A `HardwareError` with libfranka's message, the robot's flags and the next step."""
        flags: list[str] = []
        robot = self._robot
        if robot is not None:
            try:
                state = robot.read_once()
                flags = sorted(
                    set(_error_flags(state.last_motion_errors))
                    | set(_error_flags(state.current_errors))
                )
            except Exception:  # the robot may be unreachable: report what we have
                flags = []
        kind = type(exc).__name__
        shown = ", ".join(flags) if flags else "none reported"
        return HardwareError(
            f"{what} on {self.ip}: libfranka {kind}: {exc}. The robot's error flags: {shown}. "
            f"Next step: {franka_advice(str(exc), flags)}"
        )

    def __enter__(self) -> FrankaInterface:
        """Connect (and recover, if asked); torque control starts at the first `read()`.

        Raises:
            HardwareError: pylibfranka is missing, or the robot refused the connection (the
                message carries libfranka's, the robot's error flags and what to do).
        """
        lib = self._lib = _import_pylibfranka()
        # libfranka raises the calling thread to SCHED_FIFO 99 when it may (even with
        # kIgnore) and never lowers it: stop() gives the thread back its policy
        self._policy = _scheduling()
        config = (
            lib.RealtimeConfig.kEnforce
            if self.realtime == "enforce"
            else (lib.RealtimeConfig.kIgnore)
        )
        try:
            self._robot = lib.Robot(self.ip, config)
        except Exception as exc:  # libfranka raises its own exception types
            self._robot = None
            _restore_scheduling(self._policy)
            raise self._error("cannot connect", exc) from exc
        if self.recover:
            try:
                self._robot.automatic_error_recovery()
            except Exception as exc:
                error = self._error("automatic error recovery failed", exc)
                self._robot = None
                _restore_scheduling(self._policy)  # libfranka raised it: give it back
                raise error from exc
        self._torques = lib.Torques
        return self

    def start_state(self) -> JointState:
        """The state before torque control starts (libfranka `Robot.read_once`)."""
        if self._robot is None:
            raise HardwareError("FrankaInterface.start_state before connecting (use a with block)")
        try:
            return self._state(self._robot.read_once())
        except Exception as exc:
            raise self._error("cannot read the robot's state", exc) from exc

    @staticmethod
    def _state(state: Any) -> JointState:
        rate = float(state.control_command_success_rate)
        return JointState(
            np.array(state.q, dtype=float),
            np.array(state.dq, dtype=float),
            float(state.time.to_sec()),
            rate if math.isfinite(rate) else math.nan,
            np.array(
                state.tau_J, dtype=float
            ),  # the measured joint torque (docs/identification.md)
        )

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.stop()

    def read(self) -> JointState:
        """Block until the next 1 kHz tick; the measured state (libfranka `readOnce`).

        The first call starts torque control (`start_torque_control`).
        """
        if self._robot is None:
            raise HardwareError("FrankaInterface.read before connecting (use it in a with block)")
        if self._control is None:
            try:
                self._control = self._robot.start_torque_control()
            except Exception as exc:
                raise self._error("cannot start torque control", exc) from exc
        try:
            state, _ = self._control.readOnce()
        except Exception as exc:
            raise self._error("the robot stopped the motion", exc) from exc
        return self._state(state)

    def write(self, tau: npt.ArrayLike) -> None:
        """Send the torque `(7,)` [N·m], gravity excluded (libfranka `writeOnce`)."""
        if self._control is None:
            raise HardwareError("FrankaInterface.write before read (use it in a with block)")
        try:
            self._control.writeOnce(self._torques([float(x) for x in np.asarray(tau).reshape(-1)]))
        except Exception as exc:
            raise self._error("the robot refused the command", exc) from exc

    def stop(self) -> None:
        """End the torque control (idempotent): libfranka `Robot.stop()`, then disconnect."""
        robot, self._robot, self._control = self._robot, None, None
        if robot is not None:
            try:
                robot.stop()
            except Exception as exc:
                raise HardwareError(f"stopping {self.ip} failed: {exc}") from exc
            finally:
                _restore_scheduling(self._policy)
