"""`Plant`: the arm being controlled, behind one interface whatever engine integrates it.

A plant is reset to `(q0, v0)`, then advanced one control period at a time under a torque held
over that period (zero-order hold); in between, its true state and time can be read. Every
engine speaks Pinocchio's conventions: `q (nq,)` in Pinocchio's joint order (continuous joints
as `(cos θ, sin θ)`), `v (nv,)` [rad/s or m/s], torques `(nv,)` [N·m or N].
"""

from __future__ import annotations

import abc

import numpy as np
import numpy.typing as npt

from smc_pin._validation import as_vector, check_dt
from smc_pin.errors import ConfigurationError, RobotLoadError
from smc_pin.robot import Robot

__all__ = ["Plant"]


class Plant(abc.ABC):
    """A simulated arm: reset, advance under a held torque, read the true state.

    Attributes:
        robot: the plant's own model of the arm (its true parameters: payload, scaled masses);
            the controller's model may differ in parameters, not in structure.
        engine: the engine's name (`"pinocchio"`, `"mujoco"`, `"pybullet"`).
    """

    robot: Robot
    engine: str = "plant"

    def __init__(self, robot: Robot, dt: float | None) -> None:
        if not isinstance(robot, Robot):
            raise ConfigurationError(f"a plant needs a smc_pin Robot, got {type(robot).__name__}")
        self.robot = robot
        self._dt = None if dt is None else check_dt(dt, "dt")
        self._t = 0.0
        self._period: tuple[float, int, float] | None = None  # the last period's substeps

    @property
    def nq(self) -> int:
        """Size of a configuration."""
        return self.robot.nq

    @property
    def nv(self) -> int:
        """Number of joints (size of a torque)."""
        return self.robot.nv

    @property
    def t(self) -> float:
        """The plant's time [s] since the last `reset`."""
        return self._t

    @property
    def dt(self) -> float | None:
        """The integration step [s]; None until the first `advance` when left to the plant."""
        return self._dt

    def _match_joints(self, engine_joints: dict[str, int], engine: str) -> list[int]:
        """The engine's index of each of the robot's joints, in Pinocchio's order, by name.

        Raises:
            RobotLoadError: the engine's movable joints are not the robot's (it lists both).
        """
        names = self.robot.joint_names
        missing = [n for n in names if n not in engine_joints]
        extra = [n for n in engine_joints if n not in names]
        if missing or extra:
            raise RobotLoadError(
                f"{engine}'s joints of {self.robot.name!r} do not match the robot's: missing "
                f"{missing}, extra {extra}; the robot's joints: {names}"
            )
        return [engine_joints[n] for n in names]

    def substeps(self, period: float) -> tuple[int, float]:
        """Integration steps per control `period` [s] and the step [s] that divides it exactly.

        The step defaults to a tenth of the period (fixed at the first call).

        Raises:
            ConfigurationError: if the plant's step does not divide `period`.
        """
        last = self._period
        if last is not None and last[0] == period:  # the same period every control step
            return last[1], last[2]
        period = check_dt(period, "control period")
        if self._dt is None:
            self._dt = period / 10.0
        n = round(period / self._dt)
        if n < 1 or abs(n * self._dt - period) > 1e-9 * period:
            raise ConfigurationError(
                f"the plant step dt={self._dt} must divide the control period {period}"
            )
        self._period = (period, n, period / n)
        return n, period / n

    def read(self) -> tuple[np.ndarray, np.ndarray]:
        """The true `(q (nq,), v (nv,))`, for the caller to read, not to modify.

        The simulator's per-period read: engines that can hand their own arrays without a
        copy do (`q` and `v` are the copying versions).
        """
        return self.q, self.v

    def reset(self, q0: npt.ArrayLike, v0: npt.ArrayLike | None = None) -> None:
        """Put the arm at `q0 (nq,)` with velocity `v0 (nv,)` [rad/s] (default zero); t = 0.

        Raises:
            InputError: on a wrong shape or a non-finite value (the state is left as it was).
        """
        q = self.robot.check_configuration(q0, "q0")
        v = np.zeros(self.nv) if v0 is None else as_vector(v0, self.nv, "v0").copy()
        self._set_state(q, v)
        self._t = 0.0

    def advance(self, u: npt.ArrayLike, period: float) -> None:
        """Advance by `period` [s] under the torque `u (nv,)` [N·m], held over the period.

        Raises:
            InputError: on a wrong shape or a non-finite torque (nothing is advanced).
            ConfigurationError: if the plant step does not divide `period`.
        """
        tau = as_vector(u, self.nv, "torque")
        n, h = self.substeps(period)
        self._advance(tau, n, h)
        self._t += n * h

    @property
    @abc.abstractmethod
    def q(self) -> np.ndarray:
        """The true configuration `(nq,)`, Pinocchio's order and convention (a copy)."""

    @property
    @abc.abstractmethod
    def v(self) -> np.ndarray:
        """The true velocity `(nv,)` [rad/s], Pinocchio's order (a copy)."""

    @abc.abstractmethod
    def mass_matrix(self, q: npt.ArrayLike) -> np.ndarray:
        """The engine's joint-space inertia `M(q)` `(nv, nv)` [kg·m²], Pinocchio's order.

        For checks against the controller's model; it may move the plant's state.
        """

    @abc.abstractmethod
    def bias_torque(self, q: npt.ArrayLike, v: npt.ArrayLike | None = None) -> np.ndarray:
        """The engine's `C(q, v) v + g(q)` `(nv,)` [N·m] (gravity alone with `v` None).

        For checks against the controller's model; it may move the plant's state.
        """

    @abc.abstractmethod
    def _set_state(self, q: np.ndarray, v: np.ndarray) -> None:
        """Set the engine's state from a checked `q (nq,)` and `v (nv,)`."""

    @abc.abstractmethod
    def _advance(self, u: np.ndarray, n: int, h: float) -> None:
        """`n` engine steps of `h` [s] under the checked torque `u (nv,)`, starting at `self.t`."""

    def close(self) -> None:  # noqa: B027 - engines without resources need nothing
        """Release the engine's resources (a PyBullet client); the plant is unusable after."""
