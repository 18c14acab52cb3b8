"""`ComputedTorque`: PD plus inverse dynamics from the controller's nominal model (a baseline)."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from smc_pin._validation import as_gain_matrix, check_dt
from smc_pin.controllers.base import JointController
from smc_pin.controllers.joint_reference import JointReference
from smc_pin.controllers.smc_base import resolve_torque_limit
from smc_pin.robot import Robot

__all__ = ["ComputedTorque", "scale_to_limit"]


def scale_to_limit(tau: np.ndarray, limit: np.ndarray | None) -> bool:
    """Scale `tau` in place, as a whole vector, so that `abs(tau) <= limit`; True if it was."""
    if limit is None:
        return False
    excess = float(np.max(np.abs(tau) / limit))
    if excess > 1.0:
        tau /= excess
        return True
    return False


class ComputedTorque(JointController):
    """Computed torque: `u = M₀(q)(q̈_d − K_d q̃̇ − K_p q̃) + C₀(q, q̇) q̇ + g₀(q)` (`pin.rnea`).

    The model (M₀, C₀, g₀) is the controller's robot, i.e. its nominal URDF: an unknown payload
    shows up as a tracking error, which only the PD gains reduce.

    Args:
        robot: the controller's nominal model.
        Kp: K_p, positive definite: scalar, `(nv,)` or `(nv, nv)` [1/s²].
        Kd: K_d, positive definite [1/s].
        torque_limit: None, `"urdf"` or `(nv,)` [N·m]: the torque is scaled down to fit.

    Raises:
        ConfigurationError: on a gain that is not positive definite.
    """

    def __init__(
        self,
        robot: Robot,
        Kp: npt.ArrayLike,
        Kd: npt.ArrayLike,
        torque_limit: str | npt.ArrayLike | None = None,
    ) -> None:
        self.robot = robot
        self.Kp = as_gain_matrix(Kp, robot.nv, "Kp")
        self.Kd = as_gain_matrix(Kd, robot.nv, "Kd")
        self.torque_limit = resolve_torque_limit(robot, torque_limit)
        self._ref = JointReference(robot, 1.0)
        self._data = robot.model.createData()
        self._a = np.zeros(robot.nv)
        self.saturated = False

    @property
    def q_error(self) -> np.ndarray:
        """q̃ = q ⊖ q_d `(nv,)` [rad] of the last step."""
        return np.array(self._ref.q_error)

    def reset(self) -> None:
        """Nothing to forget but the last errors."""
        self._ref.reset()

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
        self.saturated = scale_to_limit(tau, self.torque_limit)
        return tau
