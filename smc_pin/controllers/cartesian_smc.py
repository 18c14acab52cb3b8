"""`CartesianSMC`: the sliding mode controller with bound estimation in task space (Sec. IV).

The joint reference of the joint-space law is replaced (eqs. 34–35, corrected in NOTES.md) by

    q̇_r = J⁺ (ẋ_d − Λ x̃),      q̈_r = J⁺ (ẍ_d − Λ ẋ̃ − J̇ q̇_r),      s = q̇ − q̇_r,

with `x̃ = x − x_d`, and the same law (switching, bound estimation, boundary layer, robust,
nominal) is applied to `Φ(q, q̇, q̇_r, q̈_r)` and `s` — the same code as `JointSMC`
(`SlidingModeController`). On the sliding surface `s = 0`, `J s = 0` gives `ẋ̃ + Λ x̃ = 0` (38).

Frame convention: LOCAL_WORLD_ALIGNED throughout. Positions and linear velocities are those of
the frame origin in world coordinates; angular velocities are in world coordinates; the pose
error is `(p − p_d, log3(R R_dᵀ))` and its rate `(ṗ − ṗ_d, ω − ω_d)` (the first-order rate of
the SO(3) log, exact at zero error). `J` and `J̇` are Pinocchio's frame Jacobian and its time
variation in LOCAL_WORLD_ALIGNED (`J̇` is the time derivative of that `J`).

`J⁺`: from the SVD `J = U Σ Vᵀ`, `J⁺ = V diag(σ_i / (σ_i² + λ²)) Uᵀ` with the damping
`λ² = λ_max² (1 − (σ_min / ε)²)` when `σ_min < ε`, else 0. Away from singularities this is the
exact inverse (square `J`, the paper) or the pseudo-inverse (redundant arms); near one,
`‖J⁺‖ ≤ max(1 / ε, 1 / (2 λ_max))` keeps `q̇_r` and the torque bounded. On a redundant arm
(nv > task dimension) a null-space term `N (−k_n (q ⊖ q_p))`, `N = I − V Vᵀ` (the projector
onto the null space of `J`), holds the posture `q_p`, with `N (−k_n q̇)` in `q̈_r`.
"""

from __future__ import annotations

import inspect
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from smc_pin._validation import as_gain_matrix, as_vector, check_dt
from smc_pin.controllers.base import TaskController
from smc_pin.controllers.law import RobustGains
from smc_pin.controllers.smc_base import SlidingModeController
from smc_pin.errors import ConfigurationError, InputError
from smc_pin.regressor import Regressor, SlotineLiRegressor
from smc_pin.robot import Robot

__all__ = ["TASK_MODES", "CartesianSMC", "as_pose"]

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


class CartesianSMC(SlidingModeController, TaskController):
    """Sliding mode control with bound estimation in Cartesian space. Implements eqs. (34)–(38).

    Args:
        regressor: Φ of eq. (7) for the controller's model of the arm.
        frame: the controlled frame (an unknown name raises `InputError` listing the frames).
        mode: `"position"` (the frame origin, 3-D or the `axes` chosen) or `"pose"` (6-D,
            orientation error from the SO(3) log).
        Lambda: Λ in task space, positive definite: scalar, `(k,)` or `(k, k)` [1/s].
        Kd: K_d (joint space), positive definite [N·m·s/rad] (per unit inertia [1/s] with
            `inertia_scaled`).
        Gamma: adaptation rates Γ_i > 0, scalar or `(m,)`.
        eta0: initial bound estimates η̂_i(0) ≥ 0, scalar or `(m,)`.
        boundary_layer: φ_j > 0 [rad/s] on `s`, or None.
        robust: the gains of the robust law (17)–(21), or None.
        nominal: None, `"urdf"` or `(m,)`: nominal parameters α₀.
        axes: position mode only: the world axes controlled, e.g. `(0, 2)` for the x–z plane.
        singular_threshold: ε [same unit as J's singular values]: damping starts below it.
        max_damping: λ_max, the damping at a singularity.
        posture: the posture `(nq,)` held in the null space of redundant arms; default: the
            configuration at the first step after construction or `reset()`.
        posture_gain: k_n > 0 [1/s].
        layer_bandwidth, layer_inertia, inertia_scaled, torque_limit: as for `JointSMC`.

    Raises:
        ConfigurationError: on an unknown mode, bad axes, bad gains.
        InputError: on an unknown frame.
    """

    def __init__(
        self,
        regressor: Regressor,
        frame: str,
        mode: str = "position",
        *,
        Lambda: npt.ArrayLike,
        Kd: npt.ArrayLike,
        Gamma: npt.ArrayLike,
        eta0: npt.ArrayLike,
        boundary_layer: npt.ArrayLike | None = None,
        robust: RobustGains | Mapping[str, float] | None = None,
        nominal: str | npt.ArrayLike | None = None,
        axes: Sequence[int] | None = None,
        singular_threshold: float = 0.02,
        max_damping: float = 0.02,
        posture: npt.ArrayLike | None = None,
        posture_gain: float = 5.0,
        layer_bandwidth: float | None = None,
        layer_inertia: npt.ArrayLike | None = None,
        inertia_scaled: bool = False,
        torque_limit: str | npt.ArrayLike | None = None,
    ) -> None:
        super().__init__(
            regressor,
            Kd=Kd,
            Gamma=Gamma,
            eta0=eta0,
            boundary_layer=boundary_layer,
            robust=robust,
            nominal=nominal,
            layer_bandwidth=layer_bandwidth,
            layer_inertia=layer_inertia,
            inertia_scaled=inertia_scaled,
            torque_limit=torque_limit,
        )
        if mode not in TASK_MODES:
            raise ConfigurationError(f"mode must be one of {TASK_MODES}, got {mode!r}")
        self.mode = mode
        self.frame = frame
        self.frame_id = self.robot.frame_id(frame)
        if mode == "pose":
            if axes is not None:
                raise ConfigurationError("axes are for mode='position'; pose mode uses all six")
            rows = np.arange(6)
        else:
            chosen = (0, 1, 2) if axes is None else tuple(int(a) for a in axes)
            if not chosen or len(set(chosen)) != len(chosen) or not set(chosen) <= {0, 1, 2}:
                raise ConfigurationError(f"axes must be distinct indices among 0, 1, 2, got {axes}")
            rows = np.array(chosen)
        self._rows = rows
        self.task_dim = int(rows.size)
        self.Lambda = as_gain_matrix(Lambda, self.task_dim, "Lambda")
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
        self.redundant = self.nv > self.task_dim
        self._posture_given = None if posture is None else as_vector(posture, self.nq, "posture")
        self._posture: np.ndarray | None = (
            None if self._posture_given is None else self._posture_given.copy()
        )
        self._data = self._model.createData()
        self._fk_data = self._model.createData()
        k = self.task_dim
        self._x_err = np.zeros(k)
        self._xdot_err = np.zeros(k)
        self._xdot_r = np.zeros(k)
        self._xddot_r = np.zeros(k)
        self._posture_err = np.zeros(self.nv)
        self.sigma_min = np.inf
        self.damping = 0.0

    @classmethod
    def auto(
        cls,
        regressor: Regressor | Robot,
        frame: str,
        mode: str = "position",
        control_dt: float = 1e-3,
        **overrides: Any,
    ) -> CartesianSMC:
        """Gains from the model and the control period, as `JointSMC.auto` (docs/gains.md).

        Λ, K_d, Γ, η̂(0), the boundary layer and its bandwidth, the nominal parameters and the
        torque limits are those of `JointSMC.auto` (Λ applies to the task error); the posture
        gain is `min(5, 0.005 / dt)` [1/s]. Overrides win; `q_ref` sets where the regressor's
        column scales are measured.
        """
        from smc_pin.controllers.gains import auto_joint_gains

        if isinstance(regressor, Robot):
            regressor = SlotineLiRegressor(regressor, "base")
        dt = check_dt(control_dt, "control_dt")
        q_ref = overrides.pop("q_ref", None)
        gains = auto_joint_gains(regressor, dt, q_ref=q_ref)
        gains["posture_gain"] = min(5.0, 0.005 / dt)
        allowed = set(inspect.signature(cls.__init__).parameters) - {"self", "regressor"}
        unknown = set(overrides) - allowed
        if unknown:
            raise ConfigurationError(
                f"unknown overrides {sorted(unknown)}; allowed: {sorted(allowed)} and q_ref"
            )
        gains.update(overrides)
        return cls(regressor, frame, mode, **gains)

    # --- state -----------------------------------------------------------------------------
    @property
    def task_error(self) -> np.ndarray:
        """Task error x̃ `(k,)` of the last step: `p − p_d` [m] (and `log3(R R_dᵀ)` [rad])."""
        return np.array(self._x_err)

    @property
    def posture_error(self) -> np.ndarray:
        """`q ⊖ q_p` `(nv,)` [rad] of the last step (zeros on a non-redundant task)."""
        return np.array(self._posture_err)

    @property
    def posture(self) -> np.ndarray | None:
        """The posture held in the null space (None until the first step sets it)."""
        return None if self._posture is None else np.array(self._posture)

    def reset(self) -> None:
        """Restore the initial estimates; the default posture is taken again at the next step."""
        super().reset()
        self._posture = None if self._posture_given is None else self._posture_given.copy()
        self._x_err[:] = 0.0

    # --- inputs ----------------------------------------------------------------------------
    def _task_reference(
        self, x_d: Any, xdot_d: npt.ArrayLike, xddot_d: npt.ArrayLike
    ) -> tuple[pin.SE3 | np.ndarray, np.ndarray, np.ndarray]:
        """Check and convert the desired pose or point, velocity and acceleration."""
        if self.mode == "pose":
            return as_pose(x_d), as_vector(xdot_d, 6, "xdot_d"), as_vector(xddot_d, 6, "xddot_d")
        if isinstance(x_d, pin.SE3) or np.shape(x_d) == (4, 4):
            point = np.asarray(as_pose(x_d).translation)[self._rows]
        else:
            point = self._task_vector(x_d, "x_d", twist=False)
        return point, self._task_vector(xdot_d, "xdot_d"), self._task_vector(xddot_d, "xddot_d")

    def _task_vector(self, value: Any, name: str, *, twist: bool = True) -> np.ndarray:
        """A task-space vector `(k,)`.

        A `(3,)` point or a `(6,)` twist (linear part first) is reduced to the controlled rows.
        """
        try:
            arr = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise InputError(f"{name} must be numeric with shape ({self.task_dim},)") from None
        full = ((3,), (6,)) if twist else ((3,),)
        if arr.shape in full and arr.shape != (self.task_dim,):
            arr = arr[self._rows]
        return as_vector(arr, self.task_dim, name)

    def task_error_at(self, q: npt.ArrayLike, x_d: Any) -> np.ndarray:
        """The task error `(k,)` at configuration `q` against `x_d`, without touching the state.

        The simulator uses it to measure the plant's true task error.
        """
        qa = as_vector(q, self.nq, "q")
        target, _, _ = self._task_reference(x_d, np.zeros(6), np.zeros(6))
        pin.framesForwardKinematics(self._model, self._fk_data, qa)
        return self._error(self._fk_data.oMf[self.frame_id], target)

    def frame_position(self, q: npt.ArrayLike) -> np.ndarray:
        """World position `(3,)` [m] of the controlled frame at `q`."""
        qa = as_vector(q, self.nq, "q")
        pin.framesForwardKinematics(self._model, self._fk_data, qa)
        return np.array(self._fk_data.oMf[self.frame_id].translation)

    def _error(self, placement: pin.SE3, target: pin.SE3 | np.ndarray) -> np.ndarray:
        if isinstance(target, pin.SE3):
            err = np.empty(6)
            err[:3] = placement.translation - target.translation
            err[3:] = pin.log3(placement.rotation @ target.rotation.T)
            return err
        return np.asarray(np.asarray(placement.translation)[self._rows] - target)

    # --- the control period ----------------------------------------------------------------
    def step(
        self,
        q: npt.ArrayLike,
        v: npt.ArrayLike,
        x_d: Any,
        xdot_d: npt.ArrayLike,
        xddot_d: npt.ArrayLike,
        dt: float,
    ) -> np.ndarray:
        """Torque `(nv,)` [N·m] for one control period. Implements eqs. (34)–(36) and (8)–(10).

        All inputs are checked before any state changes.

        Args:
            q: measured configuration `(nq,)`.
            v: measured velocity `(nv,)` [rad/s].
            x_d: position mode: the desired point `(3,)` or `(k,)` [m] (or a pose, whose
                translation is used); pose mode: a `pin.SE3` or a 4×4 matrix.
            xdot_d: desired velocity, `(k,)`, or a twist `(6,)` (linear, angular)
                [m/s, rad/s] in LOCAL_WORLD_ALIGNED.
            xddot_d: desired acceleration, same layout [m/s², rad/s²].
            dt: the control period [s].

        Raises:
            InputError: on a wrong shape, a NaN or Inf, a non-rotation, or `dt <= 0`.
        """
        qa = as_vector(q, self.nq, "q")
        va = as_vector(v, self.nv, "v")
        target, xd_dot, xd_ddot = self._task_reference(x_d, xdot_d, xddot_d)
        h = check_dt(dt)
        model, data, rows = self._model, self._data, self._rows
        pin.computeJointJacobiansTimeVariation(model, data, qa, va)
        pin.updateFramePlacement(model, data, self.frame_id)
        J = pin.getFrameJacobian(model, data, self.frame_id, _WORLD)[rows]
        dJ = pin.getFrameJacobianTimeVariation(model, data, self.frame_id, _WORLD)[rows]
        self._x_err[:] = self._error(data.oMf[self.frame_id], target)  # x̃ = x − x_d
        np.subtract(J @ va, xd_dot, out=self._xdot_err)  # ẋ̃ = J q̇ − ẋ_d
        np.subtract(xd_dot, self.Lambda @ self._x_err, out=self._xdot_r)  # ẋ_d − Λ x̃
        np.subtract(xd_ddot, self.Lambda @ self._xdot_err, out=self._xddot_r)  # ẍ_d − Λ ẋ̃
        pinv, null = self._inverse(J)
        self._v_r[:] = pinv @ self._xdot_r  # (34)
        self._a_r[:] = pinv @ (self._xddot_r - dJ @ self._v_r)  # (35)
        if null is not None:
            if self._posture is None:
                self._posture = qa.copy()
            self._posture_err[:] = pin.difference(model, self._posture, qa)
            self._v_r -= self.posture_gain * (null @ self._posture_err)
            self._a_r -= self.posture_gain * (null @ va)
        return self._apply_law(qa, va, h)  # s = q̇ − q̇_r (36), then (8)-(10)

    def _inverse(self, J: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        """The damped inverse `J⁺` `(nv, k)` and, on a redundant task, the projector `N`."""
        u, sv, vt = np.linalg.svd(J, full_matrices=False)
        smallest = float(sv[-1])
        eps = self.singular_threshold
        damping_sq = self.max_damping**2 * (1.0 - (smallest / eps) ** 2) if smallest < eps else 0.0
        self.sigma_min = smallest
        self.damping = float(np.sqrt(damping_sq))
        pinv = (vt.T * (sv / (sv * sv + damping_sq))) @ u.T
        if not self.redundant:
            return pinv, None
        return pinv, np.eye(self.nv) - vt.T @ vt
