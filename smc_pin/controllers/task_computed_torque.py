"""`TaskComputedTorque`: task-space computed torque beside `CartesianSMC` (a baseline)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from smc_pin._validation import as_gain_matrix, as_vector, check_dt
from smc_pin.controllers.base import TaskController
from smc_pin.controllers.computed_torque import bias_torque, scale_to_limit
from smc_pin.controllers.smc_base import ActuatorSpec, resolve_drive
from smc_pin.controllers.task_space import TaskSpace
from smc_pin.robot import Robot

__all__ = ["TaskComputedTorque"]


class TaskComputedTorque(TaskController):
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
        axes, singular_threshold, max_damping, posture, posture_gain: as `CartesianSMC`.
        torque_limit: None, `"urdf"` or `(nv,)` [N·m].
        actuator, torque_bandwidth: the drive, as for `ComputedTorque`.
    """

    def __init__(
        self,
        robot: Robot,
        frame: str,
        mode: str = "position",
        *,
        Kp: npt.ArrayLike,
        Kd: npt.ArrayLike,
        axes: Sequence[int] | None = None,
        singular_threshold: float = 0.02,
        max_damping: float = 0.02,
        posture: npt.ArrayLike | None = None,
        posture_gain: float = 5.0,
        torque_limit: str | npt.ArrayLike | None = None,
        actuator: ActuatorSpec | None = None,
        torque_bandwidth: float | None = None,
    ) -> None:
        self.robot = robot
        self.task = TaskSpace(
            robot,
            frame,
            mode,
            axes=axes,
            singular_threshold=singular_threshold,
            max_damping=max_damping,
            posture=posture,
            posture_gain=posture_gain,
        )
        self.Kp = as_gain_matrix(Kp, self.task.dim, "Kp")
        self.Kd = as_gain_matrix(Kd, self.task.dim, "Kd")
        self.torque_limit, self.rate_limiter = resolve_drive(
            robot, torque_limit, actuator, torque_bandwidth
        )
        self._data = robot.model.createData()
        self.saturated = False

    def reset(self) -> None:
        """Forget the posture taken at the first step; back to the torque given to `hold`."""
        self.task.reset()
        if self.rate_limiter is not None:
            self.rate_limiter.reset()

    def hold(self, u0: npt.ArrayLike) -> None:
        """The torque `(nv,)` [N·m] held before the first period (with a rate limit)."""
        if self.rate_limiter is not None:
            self.rate_limiter.hold(as_vector(u0, self.nv, "u0"))

    def sync(self, tau: npt.ArrayLike) -> None:
        """The torque `(nv,)` [N·m] the joint received mid-run (with a rate limit)."""
        if self.rate_limiter is not None:
            self.rate_limiter.sync(as_vector(tau, self.nv, "tau"))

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
        self.saturated = scale_to_limit(tau, self.torque_limit)
        drive = self.rate_limiter
        if drive is not None:
            start = None if drive.known else bias_torque(self.robot, self._data, qa, va)
            drive.apply(tau, dt, start)
        return tau
