"""`ComputedTorque`: PD plus inverse dynamics from the controller's nominal model (a baseline)."""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from smc_pin._validation import as_gain_matrix, check_dt
from smc_pin.controllers.base import JointController
from smc_pin.controllers.joint_reference import JointReference
from smc_pin.controllers.legacy import apply_moved, sort_moved
from smc_pin.controllers.torque_state import DrivenController, DriveSpec, scale_to_limit
from smc_pin.robot import Robot

__all__ = ["ComputedTorque", "bias_torque", "scale_to_limit"]


def bias_torque(robot: Robot, data: pin.Data, q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The model's `C(q, q̇) q̇ + g(q)` `(nv,)` [N·m] (`pin.rnea` at zero acceleration)."""
    return np.array(pin.rnea(robot.model, data, q, v, np.zeros(robot.nv)))


class ComputedTorque(DrivenController, JointController):
    """Computed torque: `u = M₀(q)(q̈_d − K_d q̃̇ − K_p q̃) + C₀(q, q̇) q̇ + g₀(q)` (`pin.rnea`).

    The model (M₀, C₀, g₀) is the controller's robot, i.e. its nominal URDF: an unknown payload
    shows up as a tracking error, which only the PD gains reduce.

    Args:
        robot: the controller's nominal model.
        Kp: K_p, positive definite: scalar, `(nv,)` or `(nv, nv)` [1/s²].
        Kd: K_d, positive definite [1/s].
        drive: the torque limit and the drive (`DriveSpec`): the torque is scaled down to the
            limit; with a rate limit it is the `TorqueState` (from the torque given to `hold`,
            else the model's bias torque at the first state), as for the SMC. None: neither.
        **moved: `torque_limit=`, `actuator=`, `torque_bandwidth=` (now `drive`'s), with a
            `DeprecationWarning`.

    Raises:
        ConfigurationError: on a gain that is not positive definite.
    """

    def __init__(
        self,
        robot: Robot,
        Kp: npt.ArrayLike,
        Kd: npt.ArrayLike,
        *,
        drive: DriveSpec | None = None,
        **moved: Any,
    ) -> None:
        parts = sort_moved(type(self).__name__, moved, ("drive",))
        self.robot = robot
        self.Kp = as_gain_matrix(Kp, robot.nv, "Kp")
        self.Kd = as_gain_matrix(Kd, robot.nv, "Kd")
        self._set_drive(robot, apply_moved(drive, DriveSpec, parts["drive"]))
        self._ref = JointReference(robot, 1.0)
        self._data = robot.model.createData()
        self._a = np.zeros(robot.nv)

    @property
    def q_error(self) -> np.ndarray:
        """q̃ = q ⊖ q_d `(nv,)` [rad] of the last step."""
        return np.array(self._ref.q_error)

    def step(
        self,
        q: npt.ArrayLike,
        v: npt.ArrayLike,
        q_d: npt.ArrayLike,
        v_d: npt.ArrayLike,
        a_d: npt.ArrayLike,
        dt: float,
    ) -> np.ndarray:
        """Torque `(nv,)` [N·m]; inputs checked before use (`InputError`)."""
        check_dt(dt)
        qa, va, _, _, ada = self._ref.update(q, v, q_d, v_d, a_d)
        self._a[:] = ada - self.Kd @ self._ref.v_error - self.Kp @ self._ref.q_error
        tau = np.array(pin.rnea(self.robot.model, self._data, qa, va, self._a))
        self._drive_torque(tau, dt, lambda: bias_torque(self.robot, self._data, qa, va))
        return tau

    def reset(self) -> None:
        """Forget the last errors; back to the torque given to `hold`."""
        self._ref.reset()
        self._reset_drive()
