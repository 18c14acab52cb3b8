"""`TaskComputedTorque`: task-space computed torque beside `CartesianSMC` (a baseline)."""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from smc_pin._validation import as_gain_matrix, as_vector, check_dt
from smc_pin.controllers.base import TaskController
from smc_pin.controllers.computed_torque import bias_torque
from smc_pin.controllers.legacy import apply_moved, sort_moved
from smc_pin.controllers.task_space import TaskOptions, TaskSpace
from smc_pin.controllers.torque_state import DrivenController, DriveSpec
from smc_pin.robot import Robot

__all__ = ["TaskComputedTorque"]


class TaskComputedTorque(DrivenController, TaskController):
    """`u = M₀ q̈_c + C₀ q̇ + g₀` with `q̈_c = J⁺(ẍ_d − K_d ẋ̃ − K_p x̃ − J̇ q̇)` (+ posture).

    The same `TaskSpace` as `CartesianSMC` (LOCAL_WORLD_ALIGNED, damped `J⁺`, null-space
    posture `−k_n N ((q ⊖ q_p) k_n + 2 q̇)` on redundant arms); the dynamics are the
    controller's nominal URDF (`pin.rnea`).

    Args:
        robot: the controller's nominal model.
        frame: the controlled frame.
        mode: `"position"` or `"pose"`.
        Kp: K_p in task space [1/s²], positive definite.
        Kd: K_d in task space [1/s], positive definite.
        task: as for `CartesianSMC` (`TaskOptions`).
        drive: the torque limit and the drive, as for `ComputedTorque` (`DriveSpec`).
        **moved: `axes=`, `posture_gain=`, ..., `torque_limit=`, `actuator=`,
            `torque_bandwidth=` (now the records'), with a `DeprecationWarning`.
    """

    def __init__(
        self,
        robot: Robot,
        frame: str,
        mode: str = "position",
        *,
        Kp: npt.ArrayLike,
        Kd: npt.ArrayLike,
        task: TaskOptions | None = None,
        drive: DriveSpec | None = None,
        **moved: Any,
    ) -> None:
        parts = sort_moved(type(self).__name__, moved, ("task", "drive"))
        self.robot = robot
        self.task = TaskSpace(robot, frame, mode, apply_moved(task, TaskOptions, parts["task"]))
        self.Kp = as_gain_matrix(Kp, self.task.dim, "Kp")
        self.Kd = as_gain_matrix(Kd, self.task.dim, "Kd")
        self._set_drive(robot, apply_moved(drive, DriveSpec, parts["drive"]))
        self._data = robot.model.createData()

    def reset(self) -> None:
        """Forget the posture taken at the first step; back to the torque given to `hold`."""
        self.task.reset()
        self._reset_drive()

    def step(
        self,
        q: npt.ArrayLike,
        v: npt.ArrayLike,
        x_d: Any,
        xdot_d: npt.ArrayLike,
        xddot_d: npt.ArrayLike,
        dt: float,
    ) -> np.ndarray:
        """Torque `(nv,)` [N·m]; inputs as `CartesianSMC.step`, checked before use."""
        qa = as_vector(q, self.nq, "q")
        va = as_vector(v, self.nv, "v")
        target, xd_dot, xd_ddot = self.task.reference(x_d, xdot_d, xddot_d)
        check_dt(dt)
        J, dJ = self.task.kinematics(qa, va, target)
        xdot_err = J @ va - xd_dot
        pinv, null = self.task.inverse(J)
        acc = pinv @ (xd_ddot - self.Kd @ xdot_err - self.Kp @ self.task.error - dJ @ va)
        if null is not None:
            dv, da = self.task.posture_terms(qa, va, null)
            acc += self.task.posture_gain * dv + 2.0 * da
        tau = np.array(pin.rnea(self.robot.model, self._data, qa, va, acc))
        self._drive_torque(tau, dt, lambda: bias_torque(self.robot, self._data, qa, va))
        return tau
