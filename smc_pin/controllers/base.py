"""`Controller`: the interface every controller offers the simulator, and `JointController`.

A controller is called once per control period with the measured state, a reference (joint:
`q_d, v_d, a_d`; Cartesian: `x_d, ẋ_d, ẍ_d`) and the period `dt`, and returns the torque.
"""

from __future__ import annotations

import abc
from typing import Any, Generic, TypeVar, overload

import numpy as np
import numpy.typing as npt

from smc_pin.controllers.task_space import TaskSpace
from smc_pin.robot import Robot

__all__ = ["Controller", "JointController", "TaskAttribute", "TaskController"]

T = TypeVar("T")


class Controller(abc.ABC):
    """A controller called once per control period.

    Attributes:
        robot: the controller's model of the arm (not the plant).
    """

    robot: Robot

    @property
    def nq(self) -> int:
        """Size of a configuration."""
        return self.robot.nq

    @property
    def nv(self) -> int:
        """Number of joints (size of a torque)."""
        return self.robot.nv

    @abc.abstractmethod
    def step(
        self, q: npt.ArrayLike, v: npt.ArrayLike, x_d: Any, xdot_d: Any, xddot_d: Any, dt: float
    ) -> np.ndarray:
        """One control period: the joint torque `(nv,)` [N·m] to hold for `dt` [s].

        Args:
            q: measured configuration `(nq,)`.
            v: measured velocity `(nv,)` [rad/s].
            x_d: desired position (joint: `q_d (nq,)`; Cartesian: a point or a pose).
            xdot_d: desired velocity (joint: `(nv,)` [rad/s]; Cartesian: a twist).
            xddot_d: desired acceleration (joint: `(nv,)` [rad/s²]; Cartesian: `(6,)`).
            dt: the control period [s]; adaptive controllers integrate their laws over it.
        """

    @abc.abstractmethod
    def reset(self) -> None:
        """Return to the initial state (initial estimates, zero sliding variable)."""

    def hold(self, u0: npt.ArrayLike) -> None:  # noqa: B027 - only rate-aware laws need it
        """The torque `u0 (nv,)` [N·m] the drive holds before the first period.

        A controller built for an actuator with a rate limit starts its torque from it (the
        robot's measured torque, or the plant's `bias_torque(q0)` in simulation); others
        ignore it.
        """

    def sync(self, tau: npt.ArrayLike) -> None:  # noqa: B027 - only rate-aware laws need it
        """The torque `tau (nv,)` [N·m] the joint received in the last period, mid-run.

        A rate-aware controller moves on from it (a safety layer cut its command, or the
        robot held it over a missed tick); it never changes the start torque `hold` gave,
        which `reset` restores. Others ignore it.
        """

    @property
    def s(self) -> np.ndarray:
        """The sliding variable `(nv,)` [rad/s] of the last step (zeros if none)."""
        return np.zeros(self.nv)

    @property
    def eta(self) -> np.ndarray:
        """The bound estimates η̂ `(m,)` of the last step (empty for controllers without)."""
        return np.zeros(0)

    @property
    def sigma(self) -> np.ndarray:
        """The robust gains (σ̂0, σ̂1) `(2,)` (zeros for controllers without)."""
        return np.zeros(2)


class JointController(Controller):
    """A controller tracking a joint reference: `step(q, v, q_d, v_d, a_d, dt)`."""

    @abc.abstractmethod
    def step(
        self,
        q: npt.ArrayLike,
        v: npt.ArrayLike,
        q_d: npt.ArrayLike,
        v_d: npt.ArrayLike,
        a_d: npt.ArrayLike,
        dt: float,
    ) -> np.ndarray:
        """One control period: the joint torque `(nv,)` [N·m] to hold for `dt` [s].

        Args:
            q: measured configuration `(nq,)`.
            v: measured velocity `(nv,)` [rad/s].
            q_d: desired configuration `(nq,)`.
            v_d: desired velocity `(nv,)` [rad/s].
            a_d: desired acceleration `(nv,)` [rad/s²].
            dt: the control period [s]; adaptive controllers integrate their laws over it.
        """


class TaskAttribute(Generic[T]):
    """A read-only attribute of a task controller that is its `TaskSpace`'s of the same name.

    `damping: TaskAttribute[float] = TaskAttribute("The damping λ ...")` reads
    `controller.task.damping`; the text is the attribute's documentation.
    """

    def __init__(self, doc: str) -> None:
        self.__doc__ = doc
        self.name = ""

    def __set_name__(self, owner: type, name: str) -> None:
        self.name = name

    @overload
    def __get__(self, obj: None, owner: type | None = None) -> TaskAttribute[T]: ...

    @overload
    def __get__(self, obj: TaskController, owner: type | None = None) -> T: ...

    def __get__(self, obj: TaskController | None, owner: type | None = None) -> Any:
        return self if obj is None else getattr(obj.task, self.name)


class TaskController(Controller):
    """A controller tracking a frame in task space: `step(q, v, x_d, ẋ_d, ẍ_d, dt)`.

    Its `task` (a `TaskSpace`) holds the frame, the task dimension and the kinematics; the
    frame queries below delegate to it.

    Attributes:
        task: the controlled frame's task (position, chosen axes or pose).
    """

    task: TaskSpace

    @property
    def frame(self) -> str:
        """The controlled frame's name."""
        return self.task.frame

    @property
    def task_dim(self) -> int:
        """k, the dimension of the task error."""
        return self.task.dim

    @property
    def task_error(self) -> np.ndarray:
        """Task error x̃ `(k,)` of the last step: `p − p_d` [m] (and `log3(R R_dᵀ)` [rad])."""
        return np.array(self.task.error)

    def task_error_at(self, q: npt.ArrayLike, x_d: Any) -> np.ndarray:
        """The task error `(k,)` at configuration `q` against `x_d`, leaving the state alone.

        The simulator uses it to measure the plant's true task error.
        """
        return self.task.error_at(q, x_d)

    def frame_position(self, q: npt.ArrayLike) -> np.ndarray:
        """World position `(3,)` [m] of the controlled frame at `q`."""
        return self.task.frame_position(q)
