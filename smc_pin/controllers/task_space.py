"""`TaskSpace`: the kinematics every task-space controller needs, in one place.

Frame convention: LOCAL_WORLD_ALIGNED throughout. Positions and linear velocities are those of
the frame origin in world coordinates; angular velocities are in world coordinates; the pose
error is `(p − p_d, log3(R R_dᵀ))` and its rate `(ṗ − ṗ_d, ω − ω_d)` (the first-order rate of
the SO(3) log, exact at zero error). `J` and `J̇` are Pinocchio's frame Jacobian and its time
variation in LOCAL_WORLD_ALIGNED (`J̇` is the time derivative of that `J`, so `J q̈ + J̇ q̇` is
the classical acceleration).

`J⁺`: from the SVD `J = U Σ Vᵀ`, `J⁺ = V diag(σ_i / (σ_i² + λ²)) Uᵀ` with the damping
`λ² = λ_max² (1 − (σ_min / ε)²)` when `σ_min < ε`, else 0. Away from singularities this is the
exact inverse (square `J`) or the pseudo-inverse (redundant arms); near one, the gain
`σ / (σ² + λ²)` stays below `1 / ε` when `λ_max ≥ ε / √2` (the default `λ_max = ε`), and below
`1 / (2 λ_max √(1 − λ_max² / ε²))` otherwise (`TaskSpace.inverse_gain_bound`): the joint
reference stays bounded. On a redundant arm
(nv > task dimension) `N = I − V Vᵀ` projects onto the null space of `J`, where a posture
`q_p` is held by `−k_n N (q ⊖ q_p)` (velocity) and `−k_n N q̇` (acceleration).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from smc_pin._validation import as_vector
from smc_pin.errors import ConfigurationError, InputError
from smc_pin.robot import Robot

__all__ = ["TASK_MODES", "TaskSpace", "as_pose"]

TASK_MODES = ("position", "pose")
_WORLD = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def as_pose(x: Any, name: str = "x_d") -> pin.SE3:
    """A `pin.SE3` from an SE3 or a 4×4 homogeneous matrix.

    Raises:
        InputError: if `x` is neither, is not finite, or its rotation is not a rotation.
    """
    if isinstance(x, pin.SE3):
        mat = np.asarray(x.homogeneous)
    else:
        try:
            mat = np.asarray(x, dtype=float)
        except (TypeError, ValueError):
            raise InputError(f"{name} must be a pin.SE3 or a 4x4 matrix, got {x!r}") from None
        if mat.shape != (4, 4):
            raise InputError(f"{name} must be a pin.SE3 or a 4x4 matrix, got shape {mat.shape}")
    if not np.all(np.isfinite(mat)):
        raise InputError(f"{name} must be finite")
    rot = mat[:3, :3]
    if not np.allclose(rot.T @ rot, np.eye(3), atol=1e-6) or np.linalg.det(rot) < 0:
        raise InputError(f"the rotation of {name} is not a rotation matrix")
    return x if isinstance(x, pin.SE3) else pin.SE3(rot.copy(), mat[:3, 3].copy())


class TaskSpace:
    """A frame's task (position, chosen axes, or pose) on a robot, with its damped inverse.

    Args:
        robot: the controller's model.
        frame: the controlled frame (an unknown name raises `InputError` listing the frames).
        mode: `"position"` or `"pose"`.
        axes: position mode only: the world axes controlled, e.g. `(0, 2)`.
        singular_threshold: ε: damping starts when the smallest singular value is below it.
        max_damping: λ_max, the damping at a singularity.
        posture: the posture `(nq,)` held in the null space of redundant arms; default the
            configuration at the first call of `posture_terms` after construction or `reset`.
        posture_gain: k_n > 0 [1/s].

    Raises:
        ConfigurationError: on an unknown mode, bad axes or non-positive constants.
        InputError: on an unknown frame or a posture of the wrong shape.
    """

    def __init__(
        self,
        robot: Robot,
        frame: str,
        mode: str = "position",
        *,
        axes: Sequence[int] | None = None,
        singular_threshold: float = 0.02,
        max_damping: float = 0.02,
        posture: npt.ArrayLike | None = None,
        posture_gain: float = 5.0,
    ) -> None:
        if mode not in TASK_MODES:
            raise ConfigurationError(f"mode must be one of {TASK_MODES}, got {mode!r}")
        self.robot = robot
        self.mode = mode
        self.frame = frame
        self.frame_id = robot.frame_id(frame)
        if mode == "pose":
            if axes is not None:
                raise ConfigurationError("axes are for mode='position'; pose mode uses all six")
            rows = np.arange(6)
        else:
            chosen = (0, 1, 2) if axes is None else tuple(int(a) for a in axes)
            if not chosen or len(set(chosen)) != len(chosen) or not set(chosen) <= {0, 1, 2}:
                raise ConfigurationError(f"axes must be distinct indices among 0, 1, 2, got {axes}")
            rows = np.array(chosen)
        self.rows = rows
        self.dim = int(rows.size)
        for name, value in (
            ("singular_threshold", singular_threshold),
            ("max_damping", max_damping),
            ("posture_gain", posture_gain),
        ):
            if not np.isfinite(value) or value <= 0:
                raise ConfigurationError(f"{name} must be finite and > 0, got {value!r}")
        self.singular_threshold = float(singular_threshold)
        self.max_damping = float(max_damping)
        self.posture_gain = float(posture_gain)
        self.redundant = robot.nv > self.dim
        self._posture_given = (
            None if posture is None else np.array(as_vector(posture, robot.nq, "posture"))
        )
        self.posture: np.ndarray | None = None
        self._model = robot.model
        self._data = robot.model.createData()
        self._fk_data = robot.model.createData()
        self.error = np.zeros(self.dim)
        self.posture_error = np.zeros(robot.nv)
        self.sigma_min = np.inf
        self.damping = 0.0
        self.reset()

    def reset(self) -> None:
        """Forget the posture taken at the first step (a given posture is kept)."""
        self.posture = None if self._posture_given is None else self._posture_given.copy()
        self.error[:] = 0.0
        self.posture_error[:] = 0.0

    # --- references ------------------------------------------------------------------------
    def reference(
        self, x_d: Any, xdot_d: npt.ArrayLike, xddot_d: npt.ArrayLike
    ) -> tuple[pin.SE3 | np.ndarray, np.ndarray, np.ndarray]:
        """Check and convert the desired pose or point, velocity and acceleration.

        Position mode takes a point `(3,)` / `(k,)` [m] or a pose (its translation), and
        `(k,)`, `(3,)` or `(6,)` rates (linear part used); pose mode takes a `pin.SE3` or a
        4×4 matrix and `(6,)` rates (linear, angular), LOCAL_WORLD_ALIGNED.

        Raises:
            InputError: on a wrong shape, a NaN or Inf, or a non-rotation.
        """
        if self.mode == "pose":
            return as_pose(x_d), as_vector(xdot_d, 6, "xdot_d"), as_vector(xddot_d, 6, "xddot_d")
        if isinstance(x_d, pin.SE3) or np.shape(x_d) == (4, 4):
            point = np.asarray(as_pose(x_d).translation)[self.rows]
        else:
            point = self._vector(x_d, "x_d", twist=False)
        return point, self._vector(xdot_d, "xdot_d"), self._vector(xddot_d, "xddot_d")

    def _vector(self, value: Any, name: str, *, twist: bool = True) -> np.ndarray:
        """A task-space vector `(k,)`; a `(3,)` point or `(6,)` twist is reduced to the rows."""
        try:
            arr = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise InputError(f"{name} must be numeric with shape ({self.dim},)") from None
        full = ((3,), (6,)) if twist else ((3,),)
        if arr.shape in full and arr.shape != (self.dim,):
            arr = arr[self.rows]
        return as_vector(arr, self.dim, name)

    # --- kinematics ------------------------------------------------------------------------
    def kinematics(
        self, q: np.ndarray, v: np.ndarray, target: pin.SE3 | np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """`J (k, nv)` and `J̇ (k, nv)` at `(q, q̇)`, LOCAL_WORLD_ALIGNED; sets `error = x − x_d`."""
        model, data, fid = self._model, self._data, self.frame_id
        pin.computeJointJacobiansTimeVariation(model, data, q, v)
        pin.updateFramePlacement(model, data, fid)
        J = pin.getFrameJacobian(model, data, fid, _WORLD)[self.rows]
        dJ = pin.getFrameJacobianTimeVariation(model, data, fid, _WORLD)[self.rows]
        self.error[:] = self._error(data.oMf[fid], target)
        return J, dJ

    def _error(self, placement: pin.SE3, target: pin.SE3 | np.ndarray) -> np.ndarray:
        if isinstance(target, pin.SE3):
            err = np.empty(6)
            err[:3] = placement.translation - target.translation
            err[3:] = pin.log3(placement.rotation @ target.rotation.T)
            return err
        return np.asarray(np.asarray(placement.translation)[self.rows] - target)

    def error_at(self, q: npt.ArrayLike, x_d: Any) -> np.ndarray:
        """The task error `(k,)` at configuration `q` against `x_d`, leaving the state alone."""
        qa = as_vector(q, self.robot.nq, "q")
        target, _, _ = self.reference(x_d, np.zeros(6), np.zeros(6))
        pin.framesForwardKinematics(self._model, self._fk_data, qa)
        return self._error(self._fk_data.oMf[self.frame_id], target)

    def frame_position(self, q: npt.ArrayLike) -> np.ndarray:
        """World position `(3,)` [m] of the frame at `q`."""
        qa = as_vector(q, self.robot.nq, "q")
        pin.framesForwardKinematics(self._model, self._fk_data, qa)
        return np.array(self._fk_data.oMf[self.frame_id].translation)

    # --- inverse and null space ------------------------------------------------------------
    def inverse_gain_bound(self) -> float:
        """The largest `‖J⁺ y‖ / ‖y‖` the damped inverse can give, over every `J`.

        `σ / (σ² + λ²(σ))` with `λ² = λ_max² (1 − σ²/ε²)` below ε peaks at
        `σ* = λ_max / √(1 − λ_max²/ε²)` when `λ_max < ε/√2`, with the value
        `1 / (2 λ_max √(1 − λ_max²/ε²))`; otherwise it is largest at σ = ε: `1 / ε`.
        """
        eps, lam = self.singular_threshold, self.max_damping
        if lam >= eps / np.sqrt(2.0):
            return 1.0 / eps
        return float(1.0 / (2.0 * lam * np.sqrt(1.0 - (lam / eps) ** 2)))

    def inverse(self, J: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        """The damped inverse `J⁺ (nv, k)` and, on a redundant task, the projector `N`."""
        u, sv, vt = np.linalg.svd(J, full_matrices=False)
        smallest = float(sv[-1])
        eps = self.singular_threshold
        damping_sq = self.max_damping**2 * (1.0 - (smallest / eps) ** 2) if smallest < eps else 0.0
        self.sigma_min = smallest
        self.damping = float(np.sqrt(damping_sq))
        pinv = (vt.T * (sv / (sv * sv + damping_sq))) @ u.T
        if not self.redundant:
            return pinv, None
        return pinv, np.eye(self.robot.nv) - vt.T @ vt

    def posture_terms(
        self, q: np.ndarray, v: np.ndarray, null: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """The null-space posture terms `(−k_n N (q ⊖ q_p), −k_n N q̇)`, each `(nv,)`."""
        if self.posture is None:
            self.posture = q.copy()
        self.posture_error[:] = pin.difference(self._model, self.posture, q)
        gain = self.posture_gain
        return -gain * (null @ self.posture_error), -gain * (null @ v)
