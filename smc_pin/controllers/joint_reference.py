"""`JointReference`: the joint-space reference of eq. (6), shared by the joint controllers.

`q̃ = q ⊖ q_d` (`pin.difference(q_d, q)`, so continuous joints work), `q̃̇ = q̇ − q̇_d`,
`q̇_r = q̇_d − Λ q̃`, `q̈_r = q̈_d − Λ q̃̇`, so that `s = q̇ − q̇_r = q̃̇ + Λ q̃` (eq. 4).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from smc_pin._validation import as_gain_matrix, as_vector
from smc_pin.robot import Robot

__all__ = ["JointReference"]


class JointReference:
    """Checks the joint inputs and computes q̃, q̃̇, q̇_r and q̈_r into preallocated arrays.

    Args:
        robot: the controller's model.
        Lambda: Λ, positive definite: scalar, `(nv,)` or `(nv, nv)` [1/s].

    Raises:
        ConfigurationError: if Λ is not positive definite or has the wrong shape.
    """

    def __init__(self, robot: Robot, Lambda: npt.ArrayLike) -> None:
        self.robot = robot
        self._model = robot.model
        self.Lambda = as_gain_matrix(Lambda, robot.nv, "Lambda")
        nv = robot.nv
        self.q_error = np.zeros(nv)
        self.v_error = np.zeros(nv)
        self.v_r = np.zeros(nv)
        self.a_r = np.zeros(nv)

    def check(
        self,
        q: npt.ArrayLike,
        v: npt.ArrayLike,
        q_d: npt.ArrayLike,
        v_d: npt.ArrayLike,
        a_d: npt.ArrayLike,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The inputs as finite float vectors, or an `InputError` with the expected shape."""
        nq, nv = self.robot.nq, self.robot.nv
        return (
            as_vector(q, nq, "q"),
            as_vector(v, nv, "v"),
            as_vector(q_d, nq, "q_d"),
            as_vector(v_d, nv, "v_d"),
            as_vector(a_d, nv, "a_d"),
        )

    def update(
        self, q: np.ndarray, v: np.ndarray, q_d: np.ndarray, v_d: np.ndarray, a_d: np.ndarray
    ) -> None:
        """Compute `q_error`, `v_error`, `v_r` and `a_r` for checked inputs. Implements eq. (6)."""
        self.q_error[:] = pin.difference(self._model, q_d, q)  # q̃ = q ⊖ q_d
        np.subtract(v, v_d, out=self.v_error)  # q̃̇
        np.dot(self.Lambda, self.q_error, out=self.v_r)
        np.subtract(v_d, self.v_r, out=self.v_r)  # q̇_r = q̇_d − Λ q̃
        np.dot(self.Lambda, self.v_error, out=self.a_r)
        np.subtract(a_d, self.a_r, out=self.a_r)  # q̈_r = q̈_d − Λ q̃̇

    def reset(self) -> None:
        """Zero the errors and references."""
        for arr in (self.q_error, self.v_error, self.v_r, self.a_r):
            arr[:] = 0.0
