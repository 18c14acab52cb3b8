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

What the URDF lacks (`extras`): real drives add rotor inertia and joint friction that no URDF
models. `extras` appends per-joint columns after the rigid-body (standard or base) ones, in the
fixed order `armature`, `viscous`, `coulomb`, `nv` columns each:

    armature:  q̈_r,i e_i                    (parameter: the rotor inertia I_a,i [kg·m²])
    viscous:   q̇_i e_i                      (F_v,i [N·m·s/rad])
    coulomb:   tanh(q̇_i / ε) e_i            (F_c,i [N·m]; ε = `coulomb_epsilon` [rad/s])

so that `Φ θ = M q̈_r + C(q, q̇) q̇_r + g + diag(I_a) q̈_r + F_v q̇ + F_c tanh(q̇ / ε)`, which
bound estimation and adaptation then cover. With `armature` among the extras, the robot's own
`model.armature` is the nominal of those columns instead of extra standard columns. The extras
are appended, not re-identified: in the base basis the armature column of a joint whose axis is
fixed in the base (the first joint) lies in the span of a rigid base column (its rotor inertia
adds to link 1's inertia about that axis), which bound estimation does not mind.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np
import pinocchio as pin

from smc_pin._jit import jit
from smc_pin.errors import ConfigurationError
from smc_pin.regressor.base import Regressor
from smc_pin.regressor.base_parameters import BaseParameters, identify_base_parameters
from smc_pin.robot import Robot

__all__ = ["EXTRAS", "SlotineLiRegressor"]

_BASES = ("standard", "base")
#: The extra per-joint terms a `SlotineLiRegressor` can carry, in their fixed column order.
EXTRAS = ("armature", "viscous", "coulomb")
_KAPPA = 1.0 / np.sqrt(8.0)
_KAPPA_2 = 0.5  # √2 κ


class SlotineLiRegressor(Regressor):
    """The Slotine–Li regressor Φ of Property 1 (eq. 7), in the standard or the base basis.

    Implements eq. (7): `Φ(q, q̇, q̇_r, q̈_r) α = M(q) q̈_r + C(q, q̇) q̇_r + g(q)`.

    Standard basis: `α = π`, the ten parameters of each moving body stacked
    (`[m, m c_x, m c_y, m c_z, Ixx, Ixy, Iyy, Ixz, Iyz, Izz]` in the joint frame, inertia about
    the joint origin), then the nonzero armatures. Base basis: the identifiable combinations
    `β = T π` (`base_parameters`), with `Φ_base = Φ_std[:, columns]`. Then the `extras`, `nv`
    columns each (module docstring): `θ = (α, I_a, F_v, F_c)`,
    `n_params = n_rigid + nv·len(extras)`.

    Args:
        robot: the robot whose kinematics define Φ.
        basis: `"standard"` or `"base"`.
        extras: any of `"armature"`, `"viscous"`, `"coulomb"` (`EXTRAS`), each at most once;
            their columns come in that fixed order whatever the order given.
        coulomb_epsilon: ε > 0 of the Coulomb column's smooth sign `tanh(q̇ / ε)` [rad/s]; the
            default 0.05 rad/s reaches 0.96 at 0.1 rad/s and keeps the column smooth against
            velocity noise of a few mrad/s.
        tolerance: relative rank tolerance for the base basis (see `identify_base_parameters`).
        n_samples: random states stacked to find the base basis; default
            `max(60, 3·n_standard / nv)`.
        seed: seed of the sampling of the base basis.

    Attributes:
        extras: the extras carried, in column order.
        n_rigid: the number of rigid-body columns (standard or base), the extras' offset.
        n_standard: the number of standard rigid-body parameters (inertial, then armatures).

    Raises:
        ConfigurationError: on an unknown basis, an unknown or repeated extra (the message
            lists the allowed ones), or a `coulomb_epsilon` that is not finite and > 0.
    """

    def __init__(
        self,
        robot: Robot,
        basis: str = "standard",
        extras: Iterable[str] = (),
        *,
        coulomb_epsilon: float = 0.05,
        tolerance: float = 1e-8,
        n_samples: int | None = None,
        seed: int = 0,
    ) -> None:
        if basis not in _BASES:
            raise ConfigurationError(f"basis must be one of {_BASES}, got {basis!r}")
        chosen = _check_extras(extras)
        eps = float(coulomb_epsilon)
        if not math.isfinite(eps) or eps <= 0.0:
            raise ConfigurationError(
                f"coulomb_epsilon must be finite and > 0 [rad/s], got {coulomb_epsilon!r}"
            )
        self.robot = robot
        self.basis = basis
        self.extras = chosen
        self.coulomb_epsilon = eps
        self._model = robot.model
        self._data = robot.model.createData()
        nv = robot.nv
        self._n_inertial = 10 * robot.n_bodies
        self.armature_joints = (
            np.zeros(0, dtype=np.int64)
            if "armature" in chosen
            else np.flatnonzero(np.asarray(robot.model.armature) != 0.0)
        )
        self.n_standard = self._n_inertial + len(self.armature_joints)
        self._extra_flags = np.array([name in chosen for name in EXTRAS], dtype=np.bool_)
        self._w_plus = np.empty(nv)
        self._w_minus = np.empty(nv)
        self._std = np.zeros((nv, self.n_standard))
        self._all_columns = np.arange(self.n_standard)
        self.base_parameters: BaseParameters | None = None
        if basis == "base":
            samples = n_samples if n_samples is not None else max(60, -(-3 * self.n_standard // nv))
            self.base_parameters = self._identify(samples, tolerance, seed)
            self._columns = np.ascontiguousarray(self.base_parameters.columns, dtype=np.int64)
            self.n_rigid = self.base_parameters.rank
        else:
            self._columns = np.arange(self.n_standard)
            self.n_rigid = self.n_standard
        self.n_params = self.n_rigid + nv * len(chosen)

    def extra_columns(self, name: str) -> slice:
        """The columns of Φ (and entries of θ) of the extra `name` (`nv` of them, joint order).

        Raises:
            ConfigurationError: if this regressor does not carry `name`.
        """
        if name not in self.extras:
            raise ConfigurationError(
                f"this regressor carries the extras {list(self.extras)}, not {name!r}"
            )
        start = self.n_rigid + self.nv * self.extras.index(name)
        return slice(start, start + self.nv)

    def describe(self) -> dict[str, object]:
        """The regressor as JSON-friendly fields: class, basis, extras and the Coulomb ε."""
        out = super().describe()
        out["extras"] = list(self.extras)
        if "coulomb" in self.extras:
            out["coulomb_epsilon"] = self.coulomb_epsilon
        return out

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

        Implements eq. (7), with the extras' columns after the rigid ones.
        """
        self._into(q, v, v_r, a_r, self._columns, out)
        if self.extras:
            _extras(v, a_r, self.n_rigid, self._extra_flags, 1.0 / self.coulomb_epsilon, out)

    def standard_parameters(self, robot: Robot | None = None) -> np.ndarray:
        """The standard parameters π `(n_standard,)` of `robot` [kg, kg·m, kg·m²].

        Raises:
            ConfigurationError: if `robot` differs in structure from `self.robot`.
        """
        robot = self.robot if robot is None else robot
        self._check_structure(robot)
        armature = np.asarray(robot.model.armature, dtype=float)
        extra = np.setdiff1d(np.flatnonzero(armature != 0.0), self.armature_joints)
        if extra.size and "armature" not in self.extras:
            names = [robot.joint_names[j] for j in extra]
            raise ConfigurationError(
                f"robot {robot.name!r} has armature on joints {names}, which the regressor built "
                f"for {self.robot.name!r} has no parameter for"
            )
        return np.concatenate([robot.standard_parameters(), armature[self.armature_joints]])

    def parameters(self, robot: Robot | None = None) -> np.ndarray:
        """The parameters θ `(n_params,)` of `robot` in this basis (`T π` for the base basis).

        The extras' entries follow the rigid ones: the armature is `robot.model.armature`, the
        viscous and Coulomb friction are the robot's `viscous_friction` and `coulomb_friction`
        when it knows them (an identified model, `Robot.with_friction`), else 0 (the plants
        take friction as a `Friction`, and ignore the URDF's `<dynamics>`, which Pinocchio
        reads into `model.damping` and `model.friction`).

        Raises:
            ConfigurationError: if `robot` differs in structure from `self.robot`.
        """
        robot = self.robot if robot is None else robot
        pi = self.standard_parameters(robot)
        rigid = pi if self.base_parameters is None else self.base_parameters.projection @ pi
        nominal = {
            "armature": np.asarray(robot.model.armature, dtype=float),
            "viscous": np.asarray(robot.viscous_friction or np.zeros(self.nv), dtype=float),
            "coulomb": np.asarray(robot.coulomb_friction or np.zeros(self.nv), dtype=float),
        }
        return np.concatenate([np.asarray(rigid), *(nominal[name] for name in self.extras)])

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


def _check_extras(extras: Iterable[str]) -> tuple[str, ...]:
    """`extras` as a tuple in the fixed column order; unknown or repeated names refused."""
    if isinstance(extras, str):
        extras = (extras,)
    try:
        given = list(extras)
    except TypeError:
        raise ConfigurationError(
            f"extras must be a sequence of names among {list(EXTRAS)}, got {extras!r}"
        ) from None
    unknown = [e for e in given if e not in EXTRAS]
    if unknown:
        raise ConfigurationError(f"unknown extras {unknown}; allowed: {list(EXTRAS)}")
    if len(set(given)) != len(given):
        raise ConfigurationError(f"extras must name each of {list(EXTRAS)} at most once: {given}")
    return tuple(name for name in EXTRAS if name in given)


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


@jit
def _extras(
    v: np.ndarray,
    a_r: np.ndarray,
    start: int,
    flags: np.ndarray,
    inv_epsilon: float,
    out: np.ndarray,
) -> None:
    """The extras' columns of Φ into `out[:, start:]`: `q̈_r,i e_i`, `q̇_i e_i`, `tanh(q̇_i/ε) e_i`.

    `flags` says which of (armature, viscous, coulomb) are present; each present one takes `nv`
    columns, in that order.
    """
    n = v.shape[0]
    col = start
    for kind in range(3):
        if not flags[kind]:
            continue
        for i in range(n):
            for j in range(n):
                out[j, col + i] = 0.0
            if kind == 0:
                out[i, col + i] = a_r[i]
            elif kind == 1:
                out[i, col + i] = v[i]
            else:
                out[i, col + i] = np.tanh(v[i] * inv_epsilon)
        col += n
