"""`JointReference`: the joint-space reference of eq. (6), shared by the joint controllers.

`q̃ = q ⊖ q_d` (`pin.difference(q_d, q)`, so continuous joints work; `q − q_d` when every joint
is a vector space), `q̃̇ = q̇ − q̇_d`, `q̇_r = q̇_d − Λ q̃`, `q̈_r = q̈_d − Λ q̃̇`, so that
`s = q̇ − q̇_r = q̃̇ + Λ q̃` (eq. 4). The arithmetic is one compiled kernel (`smc_pin._jit`).

Beyond the paper, a bounded reaching phase: with `max_reaching_velocity` `v̄ (nv,)` [rad/s], the
velocity `Λ q̃` asks for is saturated per joint, `q̇_r = q̇_d − sat_v̄(Λ q̃)` (and `q̈_r = q̈_d` on a
saturated joint, the derivative of a constant), so that a large error is closed at a speed the
arm has instead of with a torque `K_d Λ q̃` it has not.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from smc_pin._jit import jit
from smc_pin._validation import as_gain_matrix, as_positive_vector, as_vector
from smc_pin.errors import InputError
from smc_pin.robot import Robot

__all__ = ["JointReference"]

_NAMES = ("q", "v", "q_d", "v_d", "a_d")


class JointReference:
    """Checks the joint inputs and computes q̃, q̃̇, q̇_r, q̈_r and s into preallocated arrays.

    Args:
        robot: the controller's model.
        Lambda: Λ, positive definite: scalar, `(nv,)` or `(nv, nv)` [1/s].
        max_reaching_velocity: v̄ > 0, scalar or `(nv,)` [rad/s]: the largest `abs(Λ q̃)_j`
            the reference asks for (None: unbounded, the paper's eq. 6).

    Raises:
        ConfigurationError: if Λ is not positive definite or has the wrong shape, or v̄ is
            not > 0.
    """

    def __init__(
        self,
        robot: Robot,
        Lambda: npt.ArrayLike,
        max_reaching_velocity: npt.ArrayLike | None = None,
    ) -> None:
        self.robot = robot
        self._model = robot.model
        self._nq, self._nv = robot.nq, robot.nv
        self._vector_space = robot.vector_space
        self.Lambda = as_gain_matrix(Lambda, robot.nv, "Lambda")
        self.max_reaching_velocity: np.ndarray | None = (
            None
            if max_reaching_velocity is None
            else as_positive_vector(max_reaching_velocity, robot.nv, "max_reaching_velocity")
        )
        self._vmax = (
            np.zeros(0) if self.max_reaching_velocity is None else self.max_reaching_velocity
        )
        # the kernel's outputs, one array: q̃, q̃̇, q̇_r, q̈_r, s (the attributes are its rows)
        self._rows = np.zeros((5, robot.nv))
        self.q_error, self.v_error, self.v_r, self.a_r, self.s = self._rows
        self._no_error = np.zeros(0)

    def update(
        self,
        q: npt.ArrayLike,
        v: npt.ArrayLike,
        q_d: npt.ArrayLike,
        v_d: npt.ArrayLike,
        a_d: npt.ArrayLike,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Check the inputs, then compute `q_error`, `v_error`, `v_r`, `a_r` and `s`.

        Implements eqs. (4) and (6). Nothing is written unless every input is finite and of
        the right shape.

        Args:
            q: measured configuration `(nq,)`.
            v: measured velocity `(nv,)` [rad/s].
            q_d: desired configuration `(nq,)`.
            v_d: desired velocity `(nv,)` [rad/s].
            a_d: desired acceleration `(nv,)` [rad/s²].

        Returns:
            `(q, v, q_d, v_d, a_d)` as float vectors (no copy when they already are).

        Raises:
            InputError: on a wrong shape, a NaN or an Inf (the message names the argument).
        """
        nq, nv = self._nq, self._nv
        qa = as_vector(q, nq, "q", finite=False)
        va = as_vector(v, nv, "v", finite=False)
        qda = as_vector(q_d, nq, "q_d", finite=False)
        vda = as_vector(v_d, nv, "v_d", finite=False)
        ada = as_vector(a_d, nv, "a_d", finite=False)
        # q̃ = q ⊖ q_d: the kernel subtracts when every joint is a vector space
        diff = self._no_error if self._vector_space else pin.difference(self._model, qda, qa)
        bad = _reference_kernel(qa, va, qda, vda, ada, diff, self.Lambda, self._vmax, self._rows)
        if bad >= 0:
            raise InputError(f"{_NAMES[bad]} must be finite, got {(qa, va, qda, vda, ada)[bad]}")
        return qa, va, qda, vda, ada

    def reset(self) -> None:
        """Zero the errors, references and s."""
        self._rows[:] = 0.0


@jit
def _reference_kernel(
    q: np.ndarray,
    v: np.ndarray,
    q_d: np.ndarray,
    v_d: np.ndarray,
    a_d: np.ndarray,
    diff: np.ndarray,
    Lambda: np.ndarray,
    vmax: np.ndarray,
    rows: np.ndarray,
) -> int:
    """Eqs. (4), (6) into `rows` `(5, nv)`: q̃, q̃̇, q̇_r, q̈_r and s.

    Returns −1, or the index of the first non-finite input (nothing written then). `diff` is
    `pin.difference(q_d, q)` `(nv,)`, or empty to use `q − q_d`. `vmax` `(nv,)` saturates
    `Λ q̃` per joint (empty: no saturation).
    """
    q_error, v_error, v_r, a_r, s = rows[0], rows[1], rows[2], rows[3], rows[4]
    for k, arr in enumerate((q, v, q_d, v_d, a_d)):
        for x in arr:
            if not np.isfinite(x):
                return k
    n = v.shape[0]
    bounded = vmax.shape[0] == n
    for j in range(n):
        q_error[j] = diff[j] if diff.shape[0] == n else q[j] - q_d[j]  # q̃
        v_error[j] = v[j] - v_d[j]  # q̃̇
    for j in range(n):
        lq, lv = 0.0, 0.0
        for k in range(n):
            lq += Lambda[j, k] * q_error[k]
            lv += Lambda[j, k] * v_error[k]
        if bounded and abs(lq) > vmax[j]:  # the reaching phase: sat(Λ q̃), constant
            lq = vmax[j] if lq > 0.0 else -vmax[j]
            lv = 0.0
        v_r[j] = v_d[j] - lq  # q̇_r = q̇_d − Λ q̃
        a_r[j] = a_d[j] - lv  # q̈_r = q̈_d − Λ q̃̇
        s[j] = v[j] - v_r[j]  # s = q̇ − q̇_r = q̃̇ + Λ q̃
    return -1
