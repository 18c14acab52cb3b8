"""`TaskSpace`: the kinematics every task-space controller needs, in one place.

Frame convention: LOCAL_WORLD_ALIGNED throughout. Positions and linear velocities are those of
the frame origin in world coordinates; angular velocities are in world coordinates; the pose
error is `(p − p_d, log3(R R_dᵀ))` and its rate `(ṗ − ṗ_d, ω − ω_d)` (the first-order rate of
the SO(3) log, exact at zero error). `J` and `J̇` are Pinocchio's frame Jacobian and its time
variation in LOCAL_WORLD_ALIGNED (`J̇` is the time derivative of that `J`, so `J q̈ + J̇ q̇` is
the classical acceleration).

`J⁺`: from the SVD `J = U Σ Vᵀ` (one-sided Jacobi, `_svd`: singular values to full relative
accuracy, so an exact singularity reads as σ_min ≈ 1e-16, not the 1e-8 of an eigen-solver
on `J Jᵀ`), `J⁺ = V diag(σ_i / (σ_i² + λ²)) Uᵀ` with the damping
`λ² = λ_max² (1 − (σ_min / ε)²)` when `σ_min < ε`, else 0. Away from singularities this is the
exact inverse (square `J`) or the pseudo-inverse (redundant arms); near one, the gain
`σ / (σ² + λ²)` stays below `1 / ε` when `λ_max ≥ ε / √2` (the default `λ_max = ε`), and below
`1 / (2 λ_max √(1 − λ_max² / ε²))` otherwise (`TaskSpace.inverse_gain_bound`): the joint
reference stays bounded. On a redundant arm
(nv > task dimension) `N = I − V Vᵀ` projects onto the null space of `J`, where a posture
`q_p` is held by `−k_n N (q ⊖ q_p)` (velocity) and `−k_n N q̇` (acceleration).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from smc_pin._jit import jit
from smc_pin._validation import as_vector
from smc_pin.errors import ConfigurationError, InputError
from smc_pin.robot import Robot

__all__ = ["TASK_MODES", "TaskOptions", "TaskSpace", "as_pose", "log3"]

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
    bad = _check_target(np.ascontiguousarray(mat), True)  # the rule the kernels apply
    if bad == 1:
        raise InputError(f"{name} must be finite")
    if bad == 2:
        raise InputError(f"the rotation of {name} is not a rotation matrix")
    return x if isinstance(x, pin.SE3) else pin.SE3(mat[:3, :3].copy(), mat[:3, 3].copy())


@dataclass(frozen=True)
class TaskOptions:
    """How a task-space law inverts the Jacobian and holds its null space.

    Attributes:
        axes: position mode only: the world axes controlled, e.g. `(0, 2)`; None: all three.
        singular_threshold: ε: damping starts when the smallest singular value is below it.
        max_damping: λ_max, the damping at a singularity.
        posture: the posture `(nq,)` held in the null space of redundant arms; default the
            configuration at the first step after construction or `reset`.
        posture_gain: k_n > 0 [1/s].

    Raises:
        ConfigurationError: axes that are not distinct indices among 0, 1, 2, or a constant
            that is not finite and > 0.
    """

    axes: tuple[int, ...] | None = None
    singular_threshold: float = 0.02
    max_damping: float = 0.02
    posture: tuple[float, ...] | None = None
    posture_gain: float = 5.0

    def __post_init__(self) -> None:
        if self.axes is not None:
            chosen = tuple(int(a) for a in self.axes)
            if not chosen or len(set(chosen)) != len(chosen) or not set(chosen) <= {0, 1, 2}:
                raise ConfigurationError(
                    f"axes must be distinct indices among 0, 1, 2, got {self.axes}"
                )
            object.__setattr__(self, "axes", chosen)
        for name in ("singular_threshold", "max_damping", "posture_gain"):
            value = getattr(self, name)
            if not np.isfinite(value) or value <= 0:
                raise ConfigurationError(f"{name} must be finite and > 0, got {value!r}")
            object.__setattr__(self, name, float(value))
        if self.posture is not None:
            posture = np.asarray(self.posture, dtype=float).reshape(-1)
            object.__setattr__(self, "posture", tuple(float(x) for x in posture))


class TaskSpace:
    """A frame's task (position, chosen axes, or pose) on a robot, with its damped inverse.

    Args:
        robot: the controller's model.
        frame: the controlled frame (an unknown name raises `InputError` listing the frames).
        mode: `"position"` or `"pose"`.
        options: the axes, the damped inverse's constants and the posture (`TaskOptions`).

    Raises:
        ConfigurationError: on an unknown mode, or axes in pose mode.
        InputError: on an unknown frame or a posture of the wrong shape.
    """

    def __init__(
        self, robot: Robot, frame: str, mode: str = "position", options: TaskOptions | None = None
    ) -> None:
        if mode not in TASK_MODES:
            raise ConfigurationError(f"mode must be one of {TASK_MODES}, got {mode!r}")
        opts = TaskOptions() if options is None else options
        self.robot = robot
        self.mode = mode
        self.frame = frame
        self.frame_id = robot.frame_id(frame)
        if mode == "pose":
            if opts.axes is not None:
                raise ConfigurationError("axes are for mode='position'; pose mode uses all six")
            rows = np.arange(6)
        else:
            rows = np.array((0, 1, 2) if opts.axes is None else opts.axes)
        self.rows = np.ascontiguousarray(rows, dtype=np.int64)
        self.dim = int(rows.size)
        self.options = opts
        self.singular_threshold = opts.singular_threshold
        self.max_damping = opts.max_damping
        self.posture_gain = opts.posture_gain
        self.redundant = robot.nv > self.dim
        self._posture_given = (
            None if opts.posture is None else np.array(as_vector(opts.posture, robot.nq, "posture"))
        )
        self.posture: np.ndarray | None = None
        self._model = robot.model
        self._data = robot.model.createData()
        self._fk_data = robot.model.createData()
        self.error = np.zeros(self.dim)
        self.posture_error = np.zeros(robot.nv)
        nv, k = robot.nv, self.dim
        self._pinv = np.zeros((nv, k))
        self._null = np.zeros((nv, nv))
        self._svd_work = svd_work(k, nv)
        self.info = np.array([np.inf, 0.0])  # (σ_min, λ) of the last inverse
        self._zero_twist = np.zeros(6)
        self.reset()

    def reset(self) -> None:
        """Forget the posture taken at the first step (a given posture is kept)."""
        self.posture = None if self._posture_given is None else self._posture_given.copy()
        self.error[:] = 0.0
        self.posture_error[:] = 0.0

    # --- references ------------------------------------------------------------------------
    def reference(
        self, x_d: Any, xdot_d: npt.ArrayLike, xddot_d: npt.ArrayLike, *, finite: bool = True
    ) -> tuple[pin.SE3 | np.ndarray, np.ndarray, np.ndarray]:
        """Check and convert the desired pose or point, velocity and acceleration.

        Position mode takes a point `(3,)` / `(k,)` [m] or a pose (its translation), and
        `(k,)`, `(3,)` or `(6,)` rates (linear part used); pose mode takes a `pin.SE3` or a
        4×4 matrix and `(6,)` rates (linear, angular), LOCAL_WORLD_ALIGNED.

        `finite=False` checks shapes only and gives the target as the kernels take it (a pose
        as its 4×4 matrix, a point as `(1, k)`): for a caller whose kernel checks the values
        (finite, rotation) itself before any state changes.

        Raises:
            InputError: on a wrong shape, a NaN or Inf, or a non-rotation.
        """
        if self.mode == "pose":
            rates = as_vector(xdot_d, 6, "xdot_d", finite=finite)
            accel = as_vector(xddot_d, 6, "xddot_d", finite=finite)
            if finite:
                return as_pose(x_d), rates, accel
            if isinstance(x_d, pin.SE3):
                return np.ascontiguousarray(x_d.homogeneous), rates, accel
            if type(x_d) is np.ndarray and x_d.shape == (4, 4) and x_d.dtype == np.float64:
                return np.ascontiguousarray(x_d), rates, accel
            return self.target_array(as_pose(x_d)), rates, accel
        if isinstance(x_d, pin.SE3) or np.shape(x_d) == (4, 4):
            point = np.asarray(as_pose(x_d).translation)[self.rows]
        else:
            point = self._vector(x_d, "x_d", twist=False, finite=finite)
        rates = self._vector(xdot_d, "xdot_d", finite=finite)
        if not finite:
            point = point.reshape(1, -1)
        return point, rates, self._vector(xddot_d, "xddot_d", finite=finite)

    def _vector(
        self, value: Any, name: str, *, twist: bool = True, finite: bool = True
    ) -> np.ndarray:
        """A task-space vector `(k,)`; a `(3,)` point or `(6,)` twist is reduced to the rows."""
        try:
            arr = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise InputError(f"{name} must be numeric with shape ({self.dim},)") from None
        full = ((3,), (6,)) if twist else ((3,),)
        if arr.shape in full and arr.shape != (self.dim,):
            arr = arr[self.rows]
        return as_vector(arr, self.dim, name, finite=finite)

    @property
    def sigma_min(self) -> float:
        """The smallest singular value of `J` at the last inverse."""
        return float(self.info[0])

    @property
    def damping(self) -> float:
        """The damping λ of `J⁺` at the last inverse (0 away from singularities)."""
        return float(self.info[1])

    # --- kinematics ------------------------------------------------------------------------
    def target_array(self, target: pin.SE3 | np.ndarray) -> np.ndarray:
        """The target as the kernels take it: a 4×4 homogeneous matrix (pose) or `(1, k)`."""
        if isinstance(target, pin.SE3):
            return np.ascontiguousarray(target.homogeneous)
        return target.reshape(1, -1) if target.ndim == 1 else target

    def jacobians(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """`J (k, nv)`, `J̇ (k, nv)` (LOCAL_WORLD_ALIGNED) and the frame's 4×4 placement."""
        model, data, fid = self._model, self._data, self.frame_id
        pin.computeJointJacobiansTimeVariation(model, data, q, v)
        pin.updateFramePlacement(model, data, fid)
        J = pin.getFrameJacobian(model, data, fid, _WORLD)
        dJ = pin.getFrameJacobianTimeVariation(model, data, fid, _WORLD)
        if J.ndim == 1:  # Pinocchio's bindings return a one-column matrix as a vector (nv = 1)
            J, dJ = J.reshape(-1, 1), dJ.reshape(-1, 1)
        if self.mode == "position":
            J, dJ = J[self.rows], dJ[self.rows]
        return J, dJ, data.oMf[fid].homogeneous

    def kinematics(
        self, q: np.ndarray, v: np.ndarray, target: pin.SE3 | np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """`J (k, nv)` and `J̇ (k, nv)` at `(q, q̇)`, LOCAL_WORLD_ALIGNED; sets `error = x − x_d`."""
        J, dJ, placement = self.jacobians(q, v)
        _task_error(
            placement, self.target_array(target), self.rows, self.mode == "pose", self.error
        )
        return J, dJ

    def error_at(self, q: npt.ArrayLike, x_d: Any) -> np.ndarray:
        """The task error `(k,)` at configuration `q` against `x_d`, leaving the state alone."""
        qa = as_vector(q, self.robot.nq, "q")
        pose = self.mode == "pose"
        target = self.reference(x_d, self._zero_twist, self._zero_twist, finite=False)[0]
        bad = _check_target(target, pose)
        if bad:
            raise InputError("x_d must be finite" if bad == 1 else _NOT_ROTATION)
        pin.framesForwardKinematics(self._model, self._fk_data, qa)
        out = np.empty(self.dim)
        _task_error(self._fk_data.oMf[self.frame_id].homogeneous, target, self.rows, pose, out)
        return out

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
        """The damped inverse `J⁺ (nv, k)` and, on a redundant task, the projector `N`.

        The returned arrays are reused by the next call.
        """
        J = np.ascontiguousarray(J, dtype=float)
        self.info[:] = _damped_inverse(
            J, self.singular_threshold, self.max_damping, self._pinv, self._null, self._svd_work
        )
        return self._pinv, (self._null if self.redundant else None)

    def posture_error_into(self, q: np.ndarray) -> np.ndarray:
        """`q ⊖ q_p` into `posture_error` (the posture is taken from `q` when unset)."""
        if self.posture is None:
            self.posture = q.copy()
        if self.robot.vector_space:
            np.subtract(q, self.posture, out=self.posture_error)
        else:
            self.posture_error[:] = pin.difference(self._model, self.posture, q)
        return self.posture_error

    def posture_terms(
        self, q: np.ndarray, v: np.ndarray, null: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """The null-space posture terms `(−k_n N (q ⊖ q_p), −k_n N q̇)`, each `(nv,)`."""
        error = self.posture_error_into(q)
        gain = self.posture_gain
        return -gain * (null @ error), -gain * (null @ v)


# --- kernels -------------------------------------------------------------------------------
_NOT_ROTATION = "the rotation of x_d is not a rotation matrix"


@jit
def _check_target(target: np.ndarray, pose: bool) -> int:
    """0 for a usable target; 1 if not finite; 2 if a pose's rotation is not one.

    A rotation: columns orthonormal to 1e-6 and det > 0 (`as_pose` applies it too). `target` is
    a 4×4 pose or a `(1, k)` point, as `TaskSpace.reference(..., finite=False)` gives it.
    """
    for x in target.ravel():
        if not np.isfinite(x):
            return 1
    if not pose:
        return 0
    for i in range(3):
        for j in range(3):
            dot = 0.0
            for c in range(3):
                dot += target[c, i] * target[c, j]
            if abs(dot - (1.0 if i == j else 0.0)) > 1e-6:
                return 2
    det = (
        target[0, 0] * (target[1, 1] * target[2, 2] - target[1, 2] * target[2, 1])
        - target[0, 1] * (target[1, 0] * target[2, 2] - target[1, 2] * target[2, 0])
        + target[0, 2] * (target[1, 0] * target[2, 1] - target[1, 1] * target[2, 0])
    )
    return 2 if det < 0.0 else 0


@jit
def log3(R: np.ndarray, out: np.ndarray) -> None:
    """The SO(3) logarithm `(3,)` [rad] of the rotation `R` `(3, 3)`, into `out`.

    `θ = atan2(‖w‖, (tr R − 1)/2)` with `w = vee(R − Rᵀ)/2 = sin θ · axis` is accurate over
    `[0, π]`; the axis is `w / ‖w‖`, except near π (where `w` vanishes) from the symmetric
    part `(R + Rᵀ)/2 − cos θ I = (1 − cos θ) a aᵀ`, its sign taken from `w`.
    """
    wx = 0.5 * (R[2, 1] - R[1, 2])
    wy = 0.5 * (R[0, 2] - R[2, 0])
    wz = 0.5 * (R[1, 0] - R[0, 1])
    sin_t = np.sqrt(wx * wx + wy * wy + wz * wz)
    cos_t = 0.5 * (R[0, 0] + R[1, 1] + R[2, 2] - 1.0)
    theta = np.arctan2(sin_t, cos_t)
    if cos_t > -0.9:  # θ < 154°: w / sin θ is accurate (θ / sin θ → 1 as θ → 0)
        scale = 1.0 + theta * theta / 6.0 if sin_t < 1e-8 else theta / sin_t
        out[0], out[1], out[2] = scale * wx, scale * wy, scale * wz
        return
    one_minus = 1.0 - cos_t
    best = 0
    for i in range(1, 3):
        if R[i, i] > R[best, best]:
            best = i
    axis = np.empty(3)
    for i in range(3):
        axis[i] = 0.5 * (R[i, best] + R[best, i]) / one_minus
    axis[best] = (R[best, best] - cos_t) / one_minus
    norm = np.sqrt(axis[0] ** 2 + axis[1] ** 2 + axis[2] ** 2)
    if axis[0] * wx + axis[1] * wy + axis[2] * wz < 0.0:
        norm = -norm
    for i in range(3):
        out[i] = theta * axis[i] / norm


@jit
def _task_error(
    placement: np.ndarray, target: np.ndarray, rows: np.ndarray, pose: bool, out: np.ndarray
) -> None:
    """`x − x_d`: `(p − p_d, log3(R R_dᵀ))` (pose, target 4×4) or `p[rows] − p_d` (`(1, k)`)."""
    if not pose:
        for i in range(rows.shape[0]):
            out[i] = placement[rows[i], 3] - target[0, i]
        return
    rel = np.empty((3, 3))
    for i in range(3):
        out[i] = placement[i, 3] - target[i, 3]
        for j in range(3):
            acc = 0.0
            for k in range(3):
                acc += placement[i, k] * target[j, k]
            rel[i, j] = acc
    log3(rel, out[3:])


def svd_work(k: int, nv: int) -> np.ndarray:
    """The scratch `_damped_inverse` needs for a `(k, nv)` Jacobian."""
    r = min(k, nv)
    return np.zeros((2 * r + 1, max(k, nv)))


@jit
def _svd(J: np.ndarray, vecs: np.ndarray, rot: np.ndarray, sv: np.ndarray) -> None:
    """One-sided (Hestenes) Jacobi SVD of `J (k, nv)`, r = min(k, nv) singular values.

    With `A = Jᵀ` (k ≤ nv) or `A = J` (k > nv), the rows of `vecs (r, ·)` end as the columns
    of `A W`, mutually orthogonal, each `σ_i · (a unit vector)`, and the rows of `rot (r, r)`
    as the columns of `W`; `sv (r,)` receives the σ_i. Rows, not columns, so that the inner
    loops run over contiguous memory. Rotations stop when every pair is orthogonal to 1e-15
    of their norms.
    """
    k, nv = J.shape
    r = min(k, nv)
    length = vecs.shape[1]
    for b in range(r):
        for a in range(length):
            vecs[b, a] = J[b, a] if k <= nv else J[a, b]
    rot[:] = 0.0
    for b in range(r):
        rot[b, b] = 1.0
    norms = sv  # squared norms while rotating (recomputed at each sweep)
    for _sweep in range(60):
        for b in range(r):
            acc = 0.0
            for a in range(length):
                acc += vecs[b, a] * vecs[b, a]
            norms[b] = acc
        rotated = False
        for p in range(r - 1):
            for q in range(p + 1, r):
                alpha, beta = norms[p], norms[q]
                gamma = 0.0
                for a in range(length):
                    gamma += vecs[p, a] * vecs[q, a]
                if abs(gamma) <= 1e-15 * np.sqrt(alpha * beta) or gamma == 0.0:
                    continue
                rotated = True
                zeta = (beta - alpha) / (2.0 * gamma)
                t = (1.0 if zeta >= 0.0 else -1.0) / (abs(zeta) + np.sqrt(1.0 + zeta * zeta))
                c = 1.0 / np.sqrt(1.0 + t * t)
                s = c * t
                for a in range(length):
                    x, y = vecs[p, a], vecs[q, a]
                    vecs[p, a] = c * x - s * y
                    vecs[q, a] = s * x + c * y
                for a in range(r):
                    x, y = rot[p, a], rot[q, a]
                    rot[p, a] = c * x - s * y
                    rot[q, a] = s * x + c * y
                norms[p], norms[q] = alpha - t * gamma, beta + t * gamma
        if not rotated:
            break
    for b in range(r):
        sv[b] = np.sqrt(norms[b])  # fresh norms of the last sweep, which rotated nothing


@jit
def _damped_inverse(
    J: np.ndarray,
    eps: float,
    lam_max: float,
    pinv: np.ndarray,
    null: np.ndarray,
    work: np.ndarray,
) -> tuple[float, float]:
    """`J⁺ = V diag(σ/(σ² + λ²)) Uᵀ` into `pinv (nv, k)` and `N = I − V Vᵀ` into `null`.

    `λ² = λ_max² (1 − (σ_min/ε)²)` when `σ_min < ε`, else 0. `work` is `svd_work(k, nv)`.
    Returns `(σ_min, λ)`. `N` is filled only when nv > k (redundant task).
    """
    k, nv = J.shape
    r = min(k, nv)
    vecs = work[:r]
    rot = work[r : 2 * r, :r]
    sv = work[2 * r, :r]
    _svd(J, vecs, rot, sv)
    smallest = sv[0]
    for b in range(1, r):
        smallest = min(smallest, sv[b])
    damping_sq = lam_max * lam_max * (1.0 - (smallest / eps) ** 2) if smallest < eps else 0.0
    # J⁺ = Σ_i v_i u_iᵀ σ_i / (σ_i² + λ²): vecs hold σ_i v_iᵀ (k ≤ nv) or σ_i u_iᵀ
    pinv[:] = 0.0
    for b in range(r):
        weight = 1.0 / (sv[b] * sv[b] + damping_sq)
        for a in range(nv):
            for c in range(k):
                if k <= nv:
                    pinv[a, c] += weight * vecs[b, a] * rot[b, c]
                else:
                    pinv[a, c] += weight * rot[b, a] * vecs[b, c]
    if nv > k:  # N = I − Σ v_i v_iᵀ, v_i = vecs_i / σ_i (an exactly zero one is skipped)
        null[:] = 0.0
        for a in range(nv):
            null[a, a] = 1.0
        for b in range(r):
            if sv[b] == 0.0:
                continue
            inv_sq = 1.0 / (sv[b] * sv[b])
            for a in range(nv):
                for c in range(nv):
                    null[a, c] -= inv_sq * vecs[b, a] * vecs[b, c]
    return smallest, np.sqrt(damping_sq)
