"""`CartesianSMC`: the sliding mode controller with bound estimation in task space (Sec. IV).

The joint reference of the joint-space law is replaced (eqs. 34–35, corrected in NOTES.md) by

    q̇_r = J⁺ (ẋ_d − Λ x̃),      q̈_r = J⁺ (ẍ_d − Λ ẋ̃ − J̇ q̇_r),      s = q̇ − q̇_r,

with `x̃ = x − x_d`, and the same law (switching, bound estimation, boundary layer, robust,
nominal) is applied to `Φ(q, q̇, q̇_r, q̈_r)` and `s` — the same code as `JointSMC`
(`SlidingModeController`). On the sliding surface `s = 0`, `J s = 0` gives `ẋ̃ + Λ x̃ = 0` (38).

Frame convention (LOCAL_WORLD_ALIGNED), the pose error `(p − p_d, log3(R R_dᵀ))`, the damped
inverse `J⁺` near singularities and the null-space posture of redundant arms: see
`smc_pin.controllers.task_space` and docs/cartesian.md.
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from smc_pin._jit import jit
from smc_pin._validation import as_gain_matrix, as_vector, check_dt
from smc_pin.controllers.base import TaskAttribute, TaskController
from smc_pin.controllers.estimator import StateEstimator, lead_task_reference
from smc_pin.controllers.gains import AutoGains, SensorSpec, auto_nominal, posture_gain
from smc_pin.controllers.gains_file import read_gains
from smc_pin.controllers.law_gains import LawGains, LawOptions
from smc_pin.controllers.legacy import apply_moved, law_gains_of, sort_moved
from smc_pin.controllers.smc_base import SlidingModeController
from smc_pin.controllers.task_space import (
    _NOT_ROTATION,
    TaskOptions,
    TaskSpace,
    _check_target,
    _damped_inverse,
    _task_error,
)
from smc_pin.controllers.torque_state import ActuatorSpec, DriveSpec, resolve_actuator
from smc_pin.errors import InputError
from smc_pin.regressor import Regressor
from smc_pin.robot import Robot

__all__ = ["CartesianSMC", "task_space_gains"]

_DESIGNED: Any = object()  # the estimator of the gains' own design
_TASK_FIELDS = ("axes", "singular_threshold", "max_damping", "posture", "posture_gain")


def task_space_gains(
    gains: dict[str, Any], robot: Robot, actuator: ActuatorSpec | None
) -> dict[str, Any]:
    """Deprecated: `AutoGains.for_task_space()` (on the record `AutoGains.design` returns).

    The dict of `auto_joint_gains` made fit for the task space (a new dict), as it was.
    """
    warnings.warn(
        "task_space_gains is deprecated: use AutoGains.for_task_space()",
        DeprecationWarning,
        stacklevel=2,
    )
    out = dict(gains)
    out.pop("max_reaching_velocity", None)
    out.pop("reaching_bandwidth", None)
    if np.ndim(out["Lambda"]) > 0:
        out["Lambda"] = float(np.min(out["Lambda"]))
        rate = resolve_actuator(robot, None, actuator)[1]
        if rate is not None:
            out["feedback_limit"] = rate / (2.0 * np.asarray(out["Kd"], dtype=float))
    return out


class CartesianSMC(SlidingModeController, TaskController):
    """Sliding mode control with bound estimation in Cartesian space. Implements eqs. (34)–(38).

    Args:
        regressor: Φ of eq. (7) for the controller's model of the arm.
        frame: the controlled frame (an unknown name raises `InputError` listing the frames).
        mode: `"position"` (the frame origin, 3-D or the `axes` chosen) or `"pose"` (6-D,
            orientation error from the SO(3) log).
        Lambda: Λ in task space, positive definite: scalar, `(k,)` or `(k, k)` [1/s].
        gains: the law's gains (`LawGains`: K_d in joint space, Γ, η̂(0), the boundary layer on
            `s`, the robust gains, the nominal parameters).
        estimator: as for `JointSMC`.
        task: the axes (position mode), the damped inverse's threshold and damping, the
            posture held in the null space of redundant arms and its gain (`TaskOptions`).
        options, drive: as for `JointSMC` (`LawOptions`, `DriveSpec`).
        **moved: the keywords these records replaced (`Kd=`, `Gamma=`, `eta0=`, `axes=`,
            `torque_limit=`, ...; `smc_pin.controllers.legacy.MOVED`), with a
            `DeprecationWarning`.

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
        gains: LawGains | None = None,
        estimator: StateEstimator | None = None,
        task: TaskOptions | None = None,
        options: LawOptions | None = None,
        drive: DriveSpec | None = None,
        **moved: Any,
    ) -> None:
        records = ("gains", "layer", "task", "options", "drive")
        parts = sort_moved(type(self).__name__, moved, records)
        super().__init__(
            regressor, law_gains_of(type(self).__name__, gains, parts["gains"], parts["layer"]),
            estimator=estimator, options=apply_moved(options, LawOptions, parts["options"]),
            drive=apply_moved(drive, DriveSpec, parts["drive"]),
        )  # fmt: skip
        self.task = TaskSpace(
            self.robot, frame, mode, apply_moved(task, TaskOptions, parts["task"])
        )
        self.Lambda = as_gain_matrix(Lambda, self.task.dim, "Lambda")
        task_space = self.task
        # the kernel's arrays: q̇_r, q̈_r, s (views below); x̃, ẋ̃, scratch; constants; flags
        self._refs = np.zeros((3, self.nv))
        self._v_r, self._a_r, self._s = self._refs
        self._task_rows = np.zeros((3, task_space.dim))
        self.task.error = self._task_rows[0]
        self._consts = np.array(
            [task_space.singular_threshold, task_space.max_damping, task_space.posture_gain]
        )
        self._flags = np.array(
            [task_space.mode == "pose", task_space.redundant, self.robot.vector_space],
            dtype=np.int64,
        )

    @classmethod
    def auto(
        cls,
        regressor: Regressor | Robot,
        frame: str,
        mode: str = "position",
        control_dt: float = 1e-3,
        *,
        sensor: SensorSpec | None = None,
        actuator: ActuatorSpec | None = None,
        **overrides: Any,
    ) -> CartesianSMC:
        """Gains from the model and the control period, as `JointSMC.auto` (docs/gains.md).

        Λ, K_d, Γ, η̂(0), the boundary layer and its bandwidth, the nominal parameters and the
        torque limits are those of `JointSMC.auto` (Λ applies to the task error); the posture
        gain is `min(5, 0.005 / dt)` [1/s] (`AutoGains.for_task_space`). Overrides win: any
        field of `AutoGains` or of `TaskOptions` (`axes`, `posture`, ...), `estimator`;
        `q_ref` sets where the regressor's column scales are measured. `sensor` (a
        `SensorModel`) builds the delay-compensating observer in, as for `JointSMC.auto`;
        `actuator` makes it rate-aware, as there, with one Λ in task space (the smallest of
        the joints') and, in place of the joint reaching governor, the feedback torque bounded
        at `τ̇_max,j / (2 k_j)` per joint. `nominal` may be an identified model (an
        `Identification` or its `.robot()`), as for `JointSMC.auto`.

        Raises:
            ConfigurationError: an unknown override (the message lists the allowed ones).
        """
        regressor, arm = auto_nominal(regressor, overrides, sensor)
        dt = check_dt(control_dt, "control_dt")
        q_ref = overrides.pop("q_ref", None)
        estimator = overrides.pop("estimator", _DESIGNED)
        task = {k: overrides.pop(k) for k in _TASK_FIELDS[:-1] if k in overrides}
        design = AutoGains.design(
            regressor, dt, q_ref=q_ref, sensor=sensor, actuator=actuator, nominal=arm
        )
        gains = design.for_task_space().overridden(
            overrides, also=("estimator", "q_ref", *_TASK_FIELDS)
        )
        return cls.from_auto_gains(
            regressor, frame, mode, gains, estimator=estimator, task=TaskOptions(**task)
        )

    @classmethod
    def from_auto_gains(
        cls,
        regressor: Regressor,
        frame: str,
        mode: str,
        gains: AutoGains,
        *,
        estimator: Any = _DESIGNED,
        task: TaskOptions | None = None,
    ) -> CartesianSMC:
        """The controller `gains` describe (`AutoGains`, made fit by `for_task_space`).

        Args:
            regressor: the regressor the gains were designed for.
            frame: the controlled frame.
            mode: `"position"` or `"pose"`.
            gains: the design (joint-space gains are made fit first: `for_task_space`).
            estimator: in place of the design's observer (None: none); default the design's.
            task: the task's options; its posture gain is the design's.
        """
        fit = gains if gains.posture_gain is not None else gains.for_task_space()
        options = TaskOptions() if task is None else task
        return cls(
            regressor, frame, mode, Lambda=fit.Lambda, gains=fit.law_gains(),
            estimator=fit.estimator(regressor.robot) if estimator is _DESIGNED else estimator,
            task=TaskOptions(options.axes, options.singular_threshold, options.max_damping,
                             options.posture, fit.posture_gain or posture_gain(fit.control_dt)),
            options=fit.options(), drive=fit.drive(),
        )  # fmt: skip

    @classmethod
    def from_gains(
        cls, regressor: Regressor | Robot, path: str | Path, *, nominal: object = None
    ) -> CartesianSMC:
        """The controller of a gains file (`smc-pin tune`'s `best_gains.toml`).

        As `JointSMC.from_gains` (`nominal` included); the file names the frame and the mode.

        Raises:
            ConfigurationError: a file for another controller or regressor, or malformed.
        """
        file = read_gains(path)
        regressor = file.regressor_for(regressor, nominal)
        file.check(cls.__name__, regressor)
        task = file.task or {}
        return cls.from_auto_gains(regressor, str(task["frame"]), str(task["mode"]), file.gains)

    # --- state: the task's (`TaskSpace`) ------------------------------------------------
    mode: TaskAttribute[str] = TaskAttribute('`"position"` or `"pose"`.')
    redundant: TaskAttribute[bool] = TaskAttribute(
        "Whether nv exceeds the task dimension (a null-space posture is held)."
    )
    damping: TaskAttribute[float] = TaskAttribute(
        "The damping λ of `J⁺` at the last step (0 away from singularities)."
    )
    sigma_min: TaskAttribute[float] = TaskAttribute(
        "The smallest singular value of `J` at the last step."
    )
    singular_threshold: TaskAttribute[float] = TaskAttribute(
        "ε: damping starts when `sigma_min` is below it."
    )
    max_damping: TaskAttribute[float] = TaskAttribute("λ_max, the damping at a singularity.")
    posture_gain: TaskAttribute[float] = TaskAttribute("k_n [1/s].")

    @property
    def posture_error(self) -> np.ndarray:
        """`q ⊖ q_p` `(nv,)` [rad] of the last step (zeros on a non-redundant task)."""
        return np.array(self.task.posture_error)

    @property
    def posture(self) -> np.ndarray | None:
        """The posture held in the null space (None until the first step sets it)."""
        return None if self.task.posture is None else np.array(self.task.posture)

    def reset(self) -> None:
        """Restore the initial estimates; the default posture is taken again at the next step."""
        super().reset()
        self.task.reset()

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
        task = self.task
        estimator = self._estimator  # the property's, without its call
        if estimator is not None:  # the reference is checked before the estimator moves
            checked = task.reference(x_d, xdot_d, xddot_d)
            x_d, xdot_d, xddot_d = lead_task_reference(*checked, estimator.lead)
            q, v = estimator.update(q, v)
        qa = as_vector(q, self.nq, "q", finite=False)
        va = as_vector(v, self.nv, "v", finite=False)
        target, xd_dot, xd_ddot = task.reference(x_d, xdot_d, xddot_d, finite=False)
        h = check_dt(dt)
        J, dJ, placement = task.jacobians(qa, va)
        redundant = task.redundant
        fresh_posture = redundant and task.posture is None  # taken from q once q is checked
        posture = qa if task.posture is None else task.posture
        if redundant and not self.robot.vector_space:  # the kernel copies it once q is checked
            posture = np.asarray(pin.difference(self.robot.model, posture, qa))
        bad = _cartesian_reference(
            qa, va, xd_dot, xd_ddot, target, placement, J, dJ, task.rows,
            self.Lambda, posture, self._consts, self._flags, self._task_rows, task._pinv,
            task._null, task._svd_work, self._refs, task.posture_error, task.info,
        )  # fmt: skip
        if bad >= 0:
            names = ("q", "v", "xdot_d", "xddot_d", "x_d")
            if bad == 5:
                raise InputError(_NOT_ROTATION)
            raise InputError(f"{names[bad]} must be finite")
        if fresh_posture:
            task.posture = qa.copy()
        u = self._apply_law(qa, va, h)  # (8)-(10)
        if estimator is not None:
            estimator.commanded(u)
        return u


@jit
def _cartesian_reference(
    q: np.ndarray,
    v: np.ndarray,
    xd_dot: np.ndarray,
    xd_ddot: np.ndarray,
    target: np.ndarray,
    placement: np.ndarray,
    J: np.ndarray,
    dJ: np.ndarray,
    rows: np.ndarray,
    Lambda: np.ndarray,
    posture: np.ndarray,
    consts: np.ndarray,
    flags: np.ndarray,
    task_rows: np.ndarray,
    pinv: np.ndarray,
    null: np.ndarray,
    work: np.ndarray,
    refs: np.ndarray,
    posture_error: np.ndarray,
    info: np.ndarray,
) -> int:
    """Eqs. (34)–(36) with the null-space posture: `q̇_r`, `q̈_r`, `s` into `refs (3, nv)`.

    First checks every input (finite; a pose target's rotation orthonormal to 1e-6 with
    det > 0) and returns the index of the first bad one (0 q, 1 v, 2 ẋ_d, 3 ẍ_d, 4 x_d,
    5 x_d's rotation) before writing anything; −1 when done. `posture` is `q_p` on a vector
    space, else `pin.difference(q_p, q)`. `task_rows (3, k)` receives `x̃`, `ẋ̃` and scratch,
    `info` `(σ_min, λ)`.
    """
    for idx, arr in enumerate((q, v, xd_dot, xd_ddot)):
        for x in arr:
            if not np.isfinite(x):
                return idx
    pose = flags[_POSE] == 1
    bad_target = _check_target(target, pose)
    if bad_target:
        return 3 + bad_target  # 4: not finite, 5: not a rotation
    k, nv = J.shape
    error, xdot_err, x_r = task_rows[0], task_rows[1], task_rows[2]
    v_r = refs[0]
    _task_error(placement, target, rows, pose, error)  # x̃ = x − x_d
    for i in range(k):
        acc = 0.0
        for j in range(nv):
            acc += J[i, j] * v[j]
        xdot_err[i] = acc - xd_dot[i]  # ẋ̃ = J q̇ − ẋ_d
    for i in range(k):
        acc = 0.0
        for c in range(k):
            acc += Lambda[i, c] * error[c]
        x_r[i] = xd_dot[i] - acc  # ẋ_d − Λ x̃
    info[0], info[1] = _damped_inverse(J, consts[_EPS], consts[_LAM_MAX], pinv, null, work)
    for j in range(nv):  # (34) q̇_r = J⁺ (ẋ_d − Λ x̃)
        acc = 0.0
        for i in range(k):
            acc += pinv[j, i] * x_r[i]
        v_r[j] = acc
    redundant = flags[_REDUNDANT] == 1
    if redundant:
        for j in range(nv):  # q ⊖ q_p; `posture` is already the difference off vector spaces
            posture_error[j] = q[j] - posture[j] if flags[_VECTOR_SPACE] == 1 else posture[j]
        gain = consts[_POSTURE_GAIN]
        for j in range(nv):  # q̇_r −= k_n N (q ⊖ q_p)
            acc = 0.0
            for c in range(nv):
                acc += null[j, c] * posture_error[c]
            v_r[j] -= gain * acc
    _acceleration_reference(v, xd_ddot, dJ, Lambda, consts, redundant, task_rows, pinv, null, refs)
    return -1


@jit
def _acceleration_reference(
    v: np.ndarray,
    xd_ddot: np.ndarray,
    dJ: np.ndarray,
    Lambda: np.ndarray,
    consts: np.ndarray,
    redundant: bool,
    task_rows: np.ndarray,
    pinv: np.ndarray,
    null: np.ndarray,
    refs: np.ndarray,
) -> None:
    """Eqs. (35)–(36): `q̈_r = J⁺ (ẍ_d − Λ ẋ̃ − J̇ q̇_r) [− k_n N q̇]` and `s = q̇ − q̇_r`.

    `task_rows[1]` holds ẋ̃, `task_rows[2]` is scratch; `refs (3, nv)` holds q̇_r and receives
    q̈_r and s.
    """
    k, nv = dJ.shape
    xdot_err, x_r = task_rows[1], task_rows[2]
    v_r, a_r, s = refs[0], refs[1], refs[2]
    for i in range(k):  # ẍ_d − Λ ẋ̃ − J̇ q̇_r
        acc = 0.0
        for c in range(k):
            acc += Lambda[i, c] * xdot_err[c]
        for j in range(nv):
            acc += dJ[i, j] * v_r[j]
        x_r[i] = xd_ddot[i] - acc
    for j in range(nv):  # (35) q̈_r = J⁺ (ẍ_d − Λ ẋ̃ − J̇ q̇_r) [− k_n N q̇]
        acc = 0.0
        for i in range(k):
            acc += pinv[j, i] * x_r[i]
        if redundant:
            for c in range(nv):
                acc -= consts[_POSTURE_GAIN] * null[j, c] * v[c]
        a_r[j] = acc
        s[j] = v[j] - v_r[j]  # (36) s = q̇ − q̇_r


_EPS, _LAM_MAX, _POSTURE_GAIN = range(3)
_POSE, _REDUNDANT, _VECTOR_SPACE = range(3)
