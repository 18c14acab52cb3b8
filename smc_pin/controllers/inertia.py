"""`ModelInertia`: the controller model's joint-space inertia at a configuration."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from smc_pin.robot import Robot

__all__ = ["ModelInertia"]


class ModelInertia:
    """The controller model's joint-space inertia `M(q)` `(nv, nv)` [kg·m²], full and symmetric.

    `pin.crba` fills the upper triangle; this mirrors it into a preallocated matrix.
    """

    def __init__(self, robot: Robot) -> None:
        self._model = robot.model
        self._data = robot.model.createData()
        self._M = np.zeros((robot.nv, robot.nv))
        self._lower = np.tril_indices(robot.nv, -1)

    def __call__(self, q: np.ndarray) -> np.ndarray:
        """`M(q)`; the returned array is reused by the next call."""
        M = self._M
        M[:] = self.upper(q)
        M[self._lower] = M.T[self._lower]
        return M

    def upper(self, q: np.ndarray) -> np.ndarray:
        """`M(q)` with only its upper triangle filled (what `pin.crba` gives), a new array.

        The control kernels read the upper triangle only; this saves mirroring every step.
        """
        M: np.ndarray = pin.crba(self._model, self._data, q)
        return M
