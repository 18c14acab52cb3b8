"""`SimInterface`: any simulated arm (a `Plant`) behind `RobotInterface`, on a wall clock.

`smc-pin run --interface sim --robot NAME` drives it with the same `ControlLoop` as a real arm:
pre-flight, safety layer, stop at rest, ramp-down, logs. Its clock is the wall clock: `read()`
integrates the plant over the ticks that have passed since the last one and sleeps until the
next tick is due, so the loop meets the same deadline as on a robot; when the loop is late by
a period or more, the ticks it missed pass with the torque held, as a robot's would.

`pace="free"` is for tests and batch rehearsal only: no sleeping, every `read()` is exactly one
tick later (as fast as the machine runs; never a missed tick). It says nothing about timing.

What the controller gets is what the `SensorModel` delivers (exact, or
`SensorModel.realistic()`: 18-bit encoders, differenced velocity through a 60 Hz filter,
the torque one period late); what the plant gets passes the `ActuatorModel` (default: each
joint's effort limit from the URDF). The interface adds gravity itself only if
`compensates_gravity` (as Franka does); by default it does not: the command is the joint torque.
"""

from __future__ import annotations

import math
import time
from types import TracebackType

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from smc_pin._validation import as_vector, check_dt
from smc_pin.errors import ConfigurationError
from smc_pin.hardware.interface import HardwareError, JointState
from smc_pin.plants import Plant
from smc_pin.sensing import ActuatorModel, SensorModel

__all__ = ["PACES", "SimInterface"]

PACES = ("wall", "free")
"""`"wall"`: one tick per control period of wall time; `"free"`: as fast as it runs (tests)."""


class SimInterface:
    """A `Plant` as a torque-controlled robot (`RobotInterface`).

    Args:
        plant: the simulated arm (`PinocchioPlant`, `MujocoPlant`, `PyBulletPlant`).
        q0: the arm's start `(nq,)` (default: the robot's home), at rest.
        control_period: the tick [s] (1 kHz by default).
        sensor: what `read()` delivers (default exact).
        actuator: what the drives do to the torque (default: clip at the URDF's effort
            limits); its torque-rate limit, if any, is the interface's `torque_rate_limit`.
        compensates_gravity: add the model's `g(q)` to every command, as Franka does.
        pace: `"wall"` or `"free"` (`PACES`).
        seed: the sensor's noise seed.

    Raises:
        ConfigurationError: an unknown pace, a wrong `q0`, or a sensor / actuator of the
            wrong type.
    """

    def __init__(
        self,
        plant: Plant,
        q0: npt.ArrayLike | None = None,
        *,
        control_period: float = 1e-3,
        sensor: SensorModel | None = None,
        actuator: ActuatorModel | None = None,
        compensates_gravity: bool = False,
        pace: str = "wall",
        seed: int = 0,
    ) -> None:
        if not isinstance(plant, Plant):
            raise ConfigurationError(f"plant must be a Plant, got {type(plant).__name__}")
        if pace not in PACES:
            raise ConfigurationError(f"pace must be one of {PACES}, got {pace!r}")
        if sensor is not None and not isinstance(sensor, SensorModel):
            raise ConfigurationError(f"sensor must be a SensorModel, got {type(sensor).__name__}")
        robot = plant.robot
        if actuator is None:
            effort = robot.effort_limit
            ok = bool(np.all(np.isfinite(effort)) and np.all(effort > 0))
            actuator = ActuatorModel(effort_limit=tuple(effort) if ok else None)
        if not isinstance(actuator, ActuatorModel):
            raise ConfigurationError(
                f"actuator must be an ActuatorModel, got {type(actuator).__name__}"
            )
        self.plant, self.robot = plant, robot
        self.control_period = check_dt(control_period, "control_period")
        self.compensates_gravity = bool(compensates_gravity)
        rates = actuator.rate_vector(robot.nv)
        self.torque_rate_limit = float(np.min(rates)) if rates is not None else math.inf
        self.pace = pace
        self.seed = int(seed)
        self._sensor_model = sensor if sensor is not None else SensorModel()
        self._actuator_model = actuator
        self.q0 = robot.home() if q0 is None else as_vector(q0, robot.nq, "q0").copy()
        self._data = robot.model.createData()
        self._open = False
        self._started = False
        self._tau = np.zeros(robot.nv)
        self._landed = np.zeros(robot.nv)  # the torque on the joints over the last period
        self._held = np.zeros(robot.nv)
        self.ticks = 0
        self.missed_ticks = 0

    def sensor_model(self) -> SensorModel:
        """The sensor the controller is fed (what `auto(sensor=...)` must be told)."""
        return self._sensor_model

    def actuator_model(self) -> ActuatorModel:
        """The drives between the command and the plant."""
        return self._actuator_model

    def __enter__(self) -> SimInterface:
        """Put the arm at `q0`, at rest, held (nothing integrates before the first `read`)."""
        robot, dt = self.robot, self.control_period
        v0 = np.zeros(robot.nv)
        try:
            self.plant.reset(self.q0, v0)
        except Exception as exc:  # a plant closed by an earlier stop() (a PyBullet client)
            raise HardwareError(
                f"the plant cannot be reset ({type(exc).__name__}: {exc}); stop() closed it: "
                "give this SimInterface a new plant"
            ) from exc
        # the drive, the sensor's torque pipeline and the command all start from the torque
        # that holds the arm at q0: the first ticks apply it, never zero
        bias = self.plant.bias_torque(self.q0, v0)
        self._sense = self._sensor_model.make(robot, dt, self.seed)
        self._sense.reset(bias)
        self._drive = self._actuator_model.make(robot.nv, dt)
        self._drive.reset(bias)
        self._q, self._v = self.q0.copy(), v0
        self._t = 0.0
        self._tau[:] = 0.0 if self.compensates_gravity else bias
        self._held = self._tau.copy()
        self._landed[:] = bias  # held at rest before the start
        self._open, self._started = True, False
        self.ticks = self.missed_ticks = 0
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.stop()

    def _measure(self) -> JointState:
        q, v = self._sense.measure(self._q, self._v)
        return JointState(
            np.array(q, dtype=float), np.array(v, dtype=float), self._t, 1.0, self._landed.copy()
        )

    def held_torque(self) -> np.ndarray:
        """The command the arm is held with before the first `write` `(nv,)` [N·m].

        What its drive holds (the plant's bias torque at `q0`), as `write` takes it: zero
        when the interface adds gravity itself. `ControlLoop` starts the law from it.
        """
        if not self._open:
            raise HardwareError("SimInterface.held_torque before entering (use a with block)")
        return self._held.copy()

    def start_state(self) -> JointState:
        """The arm at rest where it starts, before torque control."""
        if not self._open:
            raise HardwareError("SimInterface.start_state before entering (use a with block)")
        q = np.array(self._sense.quantize(self._q), dtype=float)
        return JointState(q, np.zeros(self.robot.nv), 0.0, 1.0)

    def _advance(self) -> None:
        tau = self._tau
        if self.compensates_gravity:
            g = pin.computeGeneralizedGravity(self.robot.model, self._data, self._q)
            tau = tau + np.asarray(g)
        landed = self._drive.apply(self._sense.actuate(tau))
        self._landed[:] = landed
        self.plant.advance(landed, self.control_period)
        q, v = self.plant.read()
        self._q, self._v = np.array(q, dtype=float), np.array(v, dtype=float)
        self._t += self.control_period
        self.ticks += 1

    def read(self) -> JointState:
        """The next tick's measured state: the plant integrated over the ticks that passed.

        Raises:
            HardwareError: before entering, or when the plant's state is not finite.
        """
        if not self._open:
            raise HardwareError("SimInterface.read before entering (use it in a with block)")
        if not self._started:
            self._started = True
            self._wall = time.perf_counter()
            return self._measure()
        ticks = 1
        if self.pace == "wall":
            due = self._wall + self.control_period
            now = time.perf_counter()
            if now > due + self.control_period:  # late: the ticks in between pass, torque held
                ticks = int((now - self._wall) / self.control_period)
            else:
                while (now := time.perf_counter()) < due:
                    if due - now > 2e-4:
                        time.sleep(due - now - 1.5e-4)
            self._wall += ticks * self.control_period
        for _ in range(ticks):
            self._advance()
        self.missed_ticks += ticks - 1
        if not (np.all(np.isfinite(self._q)) and np.all(np.isfinite(self._v))):
            raise HardwareError(f"the simulated arm diverged at t = {self._t:.4f} s")
        return self._measure()

    def write(self, tau: npt.ArrayLike) -> None:
        """The command `(nv,)` [N·m] to hold from this tick on (gravity excluded if compensated)."""
        if not self._open:
            raise HardwareError("SimInterface.write before entering (use it in a with block)")
        self._tau = as_vector(tau, self.robot.nv, "tau").copy()

    def stop(self) -> None:
        """End the run and close the plant (idempotent).

        A plant with resources (a PyBullet client) is released here; Pinocchio and MuJoCo
        plants can run again (`__enter__`), a closed PyBullet one cannot.
        """
        self._open = False
        self.plant.close()
