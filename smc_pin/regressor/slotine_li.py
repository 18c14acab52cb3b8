"""`SlotineLiRegressor`: Φ of eq. (7) for any fixed-base arm, from Pinocchio's torque regressor.

`pin.computeJointTorqueRegressor(q, v, a)` gives `Y` with `Y π = M a + C(q, v) v + g`. The
controller needs `M q̈_r + C(q, q̇) q̇_r + g`, with the measured `q̇` inside `C` and the reference
`q̇_r` outside. Pinocchio's `C` is Christoffel-consistent, so `c(w) = C(q, w) w` is the quadratic
form of a symmetric bilinear map `b` with `b(v, w) = C(q, v) w = C(q, w) v`. With
`c(αv + βw) = α² c(v) + 2αβ b(v, w) + β² c(w)`, two calls are enough:

    Φ(q, q̇, q̇_r, q̈_r) = 2 Y(q, κ (q̇ + q̇_r), q̈_r) − Y(q, √2 κ (q̇ − q̇_r), q̈_r),   κ = 1/√8,

since `2 (M a + κ² c(v + w) + g) − (M a + 2κ² c(v − w) + g) = M a + g + 2κ² · 4 b(v, w)` and
`8κ² = 1`: the squares `c(q̇)`, `c(q̇_r)` cancel, `M q̈_r + g` is counted once. Two regressor
calls per evaluation (the three-call form `Y(q, 0, q̈_r) + ¼ [Y(q, q̇ + q̇_r, 0) − Y(q, q̇ − q̇_r,
0)]` costs one more); `tests/test_regressor.py` checks Φ α against `rnea` and the three-call
form.

Armature (rotor inertia): `pin.rnea` and `pin.crba` add `model.armature·a`, the torque
regressor does not. Each joint whose armature is nonzero in the robot the regressor is built for
gets one extra parameter (its armature) with the column `q̈_r,i e_i`, so that `Φ α` equals
`M q̈_r + C q̇_r + g` with `M` from `crba`. Arms without armature (all example-robot-data arms)
get no extra column.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from smc_pin._jit import jit
from smc_pin.errors import ConfigurationError
from smc_pin.regressor.base import Regressor
from smc_pin.regressor.base_parameters import BaseParameters, identify_base_parameters
from smc_pin.robot import Robot

__all__ = ["SlotineLiRegressor"]

_BASES = ("standard", "base")
_KAPPA = 1.0 / np.sqrt(8.0)
_KAPPA_2 = 0.5  # √2 κ


class SlotineLiRegressor(Regressor):
    """The Slotine–Li regressor Φ of Property 1 (eq. 7), in the standard or the base basis.

    Implements eq. (7): `Φ(q, q̇, q̇_r, q̈_r) α = M(q) q̈_r + C(q, q̇) q̇_r + g(q)`.

    Standard basis: `α = π`, the ten parameters of each moving body stacked
    (`[m, m c_x, m c_y, m c_z, Ixx, Ixy, Iyy, Ixz, Iyz, Izz]` in the joint frame, inertia about
    the joint origin), then the nonzero armatures. Base basis: the identifiable combinations
    `β = T π` (`base_parameters`), with `Φ_base = Φ_std[:, columns]`.

    Args:
        robot: the robot whose kinematics define Φ.
        basis: `"standard"` or `"base"`.
        tolerance: relative rank tolerance for the base basis (see `identify_base_parameters`).
        n_samples: random states stacked to find the base basis; default
            `max(60, 3·n_standard / nv)`.
        seed: seed of the sampling of the base basis.

    Raises:
        ConfigurationError: on an unknown basis.
    """

    def __init__(
        self,
        robot: Robot,
        basis: str = "standard",
        *,
        tolerance: float = 1e-8,
        n_samples: int | None = None,
        seed: int = 0,
    ) -> None:
        if basis not in _BASES:
            raise ConfigurationError(f"basis must be one of {_BASES}, got {basis!r}")
        self.robot = robot
        self.basis = basis
        self._model = robot.model
        self._data = robot.model.createData()
        nv = robot.nv
        self._n_inertial = 10 * robot.n_bodies
        self.armature_joints = np.flatnonzero(np.asarray(robot.model.armature) != 0.0)
        self.n_standard = self._n_inertial + len(self.armature_joints)
        self._w_plus = np.empty(nv)
        self._w_minus = np.empty(nv)
        self._std = np.zeros((nv, self.n_standard))
        self._all_columns = np.arange(self.n_standard)
        self.base_parameters: BaseParameters | None = None
        if basis == "base":
            samples = n_samples if n_samples is not None else max(60, -(-3 * self.n_standard // nv))
            self.base_parameters = self._identify(samples, tolerance, seed)
            self._columns = np.ascontiguousarray(self.base_parameters.columns, dtype=np.int64)
            self.n_params = self.base_parameters.rank
        else:
            self._columns = np.arange(self.n_standard)
            self.n_params = self.n_standard

    def _identify(self, n_samples: int, tolerance: float, seed: int) -> BaseParameters:
        """Stack the standard regressor at random states and find the base parameters."""
        rng = np.random.default_rng(seed)
        nv = self.nv
        stacked = np.empty((n_samples * nv, self.n_standard))
        for k in range(n_samples):
            q = self.robot.random_configuration(rng)
            v, v_r, a_r = rng.standard_normal((3, nv))
            self._standard_into(q, v, v_r, a_r)
            stacked[k * nv : (k + 1) * nv] = self._std
        return identify_base_parameters(stacked, tolerance)

    def _standard_into(
        self, q: np.ndarray, v: np.ndarray, v_r: np.ndarray, a_r: np.ndarray
    ) -> None:
        """Fill `self._std` with the standard-basis Φ (two torque-regressor calls)."""
        self._into(q, v, v_r, a_r, self._all_columns, self._std)

    def _into(
        self,
        q: np.ndarray,
        v: np.ndarray,
        v_r: np.ndarray,
        a_r: np.ndarray,
        columns: np.ndarray,
        out: np.ndarray,
    ) -> None:
        """The standard-basis columns `columns` of Φ into `out` `(nv, len(columns))`."""
        _velocities(v, v_r, self._w_plus, self._w_minus)
        model, data = self._model, self._data
        plus = pin.computeJointTorqueRegressor(model, data, q, self._w_plus, a_r)
        minus = pin.computeJointTorqueRegressor(model, data, q, self._w_minus, a_r)
        if plus.ndim == 1:  # Pinocchio's bindings return a one-row matrix as a vector (nv = 1)
            plus, minus = plus.reshape(1, -1), minus.reshape(1, -1)
        _combine(plus, minus, a_r, columns, self.armature_joints, out)

    def compute_into(
        self, q: np.ndarray, v: np.ndarray, v_r: np.ndarray, a_r: np.ndarray, out: np.ndarray
    ) -> None:
        """Write Φ `(nv, n_params)` into `out` (float64, C-contiguous), unchecked.

        Implements eq. (7).
        """
        self._into(q, v, v_r, a_r, self._columns, out)

    def standard_parameters(self, robot: Robot | None = None) -> np.ndarray:
        """The standard parameters π `(n_standard,)` of `robot` [kg, kg·m, kg·m²].

        Raises:
            ConfigurationError: if `robot` differs in structure from `self.robot`.
        """
        robot = self.robot if robot is None else robot
        self._check_structure(robot)
        armature = np.asarray(robot.model.armature, dtype=float)
        extra = np.setdiff1d(np.flatnonzero(armature != 0.0), self.armature_joints)
        if extra.size:
            names = [robot.joint_names[j] for j in extra]
            raise ConfigurationError(
                f"robot {robot.name!r} has armature on joints {names}, which the regressor built "
                f"for {self.robot.name!r} has no parameter for"
            )
        return np.concatenate([robot.standard_parameters(), armature[self.armature_joints]])

    def parameters(self, robot: Robot | None = None) -> np.ndarray:
        """The parameters α `(n_params,)` of `robot` in this basis (`T π` for the base basis).

        Raises:
            ConfigurationError: if `robot` differs in structure from `self.robot`.
        """
        pi = self.standard_parameters(robot)
        if self.base_parameters is None:
            return pi
        return np.asarray(self.base_parameters.projection @ pi)

    def _check_structure(self, robot: Robot) -> None:
        """Raise unless `robot` has the joints and joint placements of `self.robot`."""
        mine, theirs = self.robot.model, robot.model
        same = mine.njoints == theirs.njoints and mine.nq == theirs.nq and mine.nv == theirs.nv
        if same:
            for jid in range(1, mine.njoints):
                if mine.joints[jid].shortname() != theirs.joints[
                    jid
                ].shortname() or not np.allclose(
                    mine.jointPlacements[jid].homogeneous,
                    theirs.jointPlacements[jid].homogeneous,
                    atol=1e-12,
                ):
                    same = False
                    break
        if not same:
            raise ConfigurationError(
                f"robot {robot.name!r} does not have the kinematic structure of "
                f"{self.robot.name!r} (joints {self.robot.joint_names})"
            )


@jit
def _velocities(v: np.ndarray, v_r: np.ndarray, w_plus: np.ndarray, w_minus: np.ndarray) -> None:
    """The two velocities of the two-call form: `κ (q̇ + q̇_r)` and `√2 κ (q̇ − q̇_r)`."""
    for j in range(v.shape[0]):
        w_plus[j] = _KAPPA * (v[j] + v_r[j])
        w_minus[j] = _KAPPA_2 * (v[j] - v_r[j])


@jit
def _combine(
    plus: np.ndarray,
    minus: np.ndarray,
    a_r: np.ndarray,
    columns: np.ndarray,
    armature_joints: np.ndarray,
    out: np.ndarray,
) -> None:
    """`out[:, c] = 2 Y₊[:, columns[c]] − Y₋[:, columns[c]]`; armature columns `q̈_r,i e_i`.

    Standard columns past the `10·n_bodies` inertial ones are the armatures, in the order of
    `armature_joints`.
    """
    n, n_inertial = plus.shape
    for c in range(columns.shape[0]):
        col = columns[c]
        if col < n_inertial:
            for j in range(n):
                out[j, c] = 2.0 * plus[j, col] - minus[j, col]
        else:
            for j in range(n):
                out[j, c] = 0.0
            joint = armature_joints[col - n_inertial]
            out[joint, c] = a_r[joint]
