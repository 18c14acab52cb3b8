"""`JointSMC`: the joint-space sliding mode controller with bound estimation (Sec. III)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from smc_pin._validation import as_gain_matrix, as_vector, check_dt
from smc_pin.controllers.base import JointController
from smc_pin.controllers.inertia import ModelInertia
from smc_pin.controllers.law import BoundEstimationLaw, RobustGains
from smc_pin.errors import ConfigurationError
from smc_pin.regressor import Regressor, SlotineLiRegressor
from smc_pin.robot import Robot

__all__ = [
    "JointSMC",
    "resolve_nominal",
    "resolve_robust",
    "resolve_torque_limit",
]


def resolve_torque_limit(robot: Robot, limit: str | npt.ArrayLike | None) -> np.ndarray | None:
    """Torque limits `(nv,)` [N·m]: None, `"urdf"` (effort limits, all > 0) or given values.

    Raises:
        ConfigurationError: `"urdf"` on a URDF without effort limits on every joint, or an
            unknown string.
    """
    if limit is None:
        return None
    if isinstance(limit, str):
        if limit != "urdf":
            raise ConfigurationError(f"torque_limit must be None, 'urdf' or values, got {limit!r}")
        effort = robot.effort_limit
        if np.any(effort <= 0) or not np.all(np.isfinite(effort)):
            raise ConfigurationError(
                f"robot {robot.name!r} lacks effort limits on some joints ({effort}); give "
                "torque_limit values"
            )
        return effort
    return np.asarray(limit, dtype=float)


def resolve_nominal(regressor: Regressor, nominal: str | npt.ArrayLike | None) -> np.ndarray | None:
    """The nominal parameters α₀ `(m,)`: None (the paper), `"urdf"` or given values.

    Raises:
        ConfigurationError: on an unknown string or a wrong shape.
    """
    if nominal is None:
        return None
    if isinstance(nominal, str):
        if nominal != "urdf":
            raise ConfigurationError(f"nominal must be None, 'urdf' or a vector, got {nominal!r}")
        return regressor.parameters()
    alpha0 = np.asarray(nominal, dtype=float)
    if alpha0.shape != (regressor.n_params,) or not np.all(np.isfinite(alpha0)):
        raise ConfigurationError(
            f"nominal parameters must be finite with shape ({regressor.n_params},), "
            f"got {alpha0.shape}"
        )
    return alpha0


def resolve_robust(robust: RobustGains | Mapping[str, float] | None) -> RobustGains | None:
    """Accept `RobustGains`, a mapping of its fields (`zeta0`, `zeta1`, ...) or None."""
    if robust is None or isinstance(robust, RobustGains):
        return robust
    if isinstance(robust, Mapping):
        try:
            return RobustGains(**robust)
        except TypeError as exc:
            raise ConfigurationError(
                f"robust: {exc}; fields: zeta0, zeta1, sigma0, sigma1"
            ) from None
    raise ConfigurationError(f"robust must be RobustGains, a mapping or None, got {robust!r}")


class JointSMC(JointController):
    """Sliding mode control with bound estimation in joint space. Implements eqs. (4)–(10).

    Per control period, with `q̃ = q ⊖ q_d` (`pin.difference(q_d, q)`, so continuous joints work):

    - sliding variable (4): `s = q̃̇ + Λ q̃`;
    - reference (6): `q̇_r = q̇_d − Λ q̃`, `q̈_r = q̈_d − Λ q̃̇`, so that `s = q̇ − q̇_r`;
    - control (8)–(10) through `BoundEstimationLaw`; with `robust`, eqs. (17)–(21); with
      `boundary_layer`, eqs. (29)–(31); with `nominal`, `u = Φ (α₀ + ψ) − K_d s`.

    Args:
        regressor: Φ of eq. (7) for the controller's model of the arm.
        Lambda: Λ, positive definite: scalar, `(nv,)` or `(nv, nv)` [1/s].
        Kd: K_d, positive definite: scalar, `(nv,)` or `(nv, nv)` [N·m·s/rad].
        Gamma: adaptation rates Γ_i > 0, scalar or `(m,)`.
        eta0: initial bound estimates η̂_i(0) ≥ 0, scalar or `(m,)` (units of α_i).
        boundary_layer: φ_j > 0 [rad/s], scalar or `(nv,)`; None (default) for the
            discontinuous law.
        robust: `RobustGains` (or a mapping of its fields) for the law (17)–(21); None for (8).
        nominal: None (the paper, α₀ = 0), `"urdf"` (α₀ from the regressor's robot) or `(m,)`.
        layer_bandwidth: beyond the paper: the largest bandwidth [1/s] the switching term may
            add inside the boundary layer, which is widened when needed (sampled control).
        layer_inertia: the constant inertia `(nv, nv)` that bandwidth refers to (unless
            `inertia_scaled`).
        inertia_scaled: `Kd` is per unit inertia [1/s] and multiplied by the model's `M(q)`
            every step (`K_d = L Kd Lᵀ`, `M = L Lᵀ`); the layer bandwidth uses the same `M(q)`.
        torque_limit: None, `"urdf"` (the URDF effort limits) or `(nv,)` [N·m]: torques are
            clipped and the adaptation frozen while they are (anti-windup).

    Raises:
        ConfigurationError: if Λ or K_d is not positive definite (the message says which), or
            a gain has the wrong shape.
    """

    def __init__(
        self,
        regressor: Regressor,
        Lambda: npt.ArrayLike,
        Kd: npt.ArrayLike,
        Gamma: npt.ArrayLike,
        eta0: npt.ArrayLike,
        boundary_layer: npt.ArrayLike | None = None,
        robust: RobustGains | Mapping[str, float] | None = None,
        nominal: str | npt.ArrayLike | None = None,
        layer_bandwidth: float | None = None,
        layer_inertia: npt.ArrayLike | None = None,
        inertia_scaled: bool = False,
        torque_limit: str | npt.ArrayLike | None = None,
    ) -> None:
        if not isinstance(regressor, Regressor):
            raise ConfigurationError(
                f"regressor must be a smc_pin Regressor, got {type(regressor).__name__}"
            )
        self.regressor = regressor
        self.robot = regressor.robot
        nv, m = regressor.nv, regressor.n_params
        self.Lambda = as_gain_matrix(Lambda, nv, "Lambda")
        self.law = BoundEstimationLaw(
            nv,
            m,
            Kd=Kd,
            Gamma=Gamma,
            eta0=eta0,
            boundary_layer=boundary_layer,
            robust=resolve_robust(robust),
            alpha0=resolve_nominal(regressor, nominal),
            layer_bandwidth=layer_bandwidth,
            layer_inertia=layer_inertia,
            inertia_scaled=inertia_scaled,
            torque_limit=resolve_torque_limit(regressor.robot, torque_limit),
        )
        self._inertia = ModelInertia(self.robot) if inertia_scaled else None
        self._model = self.robot.model
        self._q_err = np.zeros(nv)
        self._v_err = np.empty(nv)
        self._v_r = np.empty(nv)
        self._a_r = np.empty(nv)
        self._s = np.zeros(nv)
        self._phi = np.empty((nv, m))
        self._tau = np.empty(nv)

    @classmethod
    def auto(
        cls, regressor: Regressor | Robot, control_dt: float = 1e-3, **overrides: Any
    ) -> JointSMC:
        """Gains picked from the model and the control period (see docs/gains.md).

        Args:
            regressor: the controller's regressor, or a `Robot` (a base-basis
                `SlotineLiRegressor` is then built for it).
            control_dt: the control period [s] the gains must be stable at.
            **overrides: any constructor argument (`Lambda`, `Kd`, `Gamma`, `eta0`,
                `boundary_layer`, `robust`, `nominal`), or `q_ref`, the configuration `(nq,)`
                at which the inertia is taken (default: neutral). Overrides win.
        """
        from smc_pin.controllers.gains import auto_joint_gains

        if isinstance(regressor, Robot):
            regressor = SlotineLiRegressor(regressor, "base")
        dt = check_dt(control_dt, "control_dt")
        q_ref = overrides.pop("q_ref", None)
        gains = auto_joint_gains(regressor, dt, q_ref=q_ref)
        unknown = set(overrides) - set(gains)
        if unknown:
            raise ConfigurationError(
                f"unknown overrides {sorted(unknown)}; allowed: {sorted(gains)} and q_ref"
            )
        gains.update(overrides)
        return cls(regressor, **gains)

    # --- state -----------------------------------------------------------------------------
    @property
    def Kd(self) -> np.ndarray:
        """K_d `(nv, nv)`."""
        return self.law.Kd.copy()

    @property
    def s(self) -> np.ndarray:
        """Sliding variable s `(nv,)` [rad/s] of the last step."""
        return self._s.copy()

    @property
    def eta(self) -> np.ndarray:
        """Bound estimates η̂ `(m,)` after the last step."""
        return self.law.eta.copy()

    @property
    def sigma(self) -> np.ndarray:
        """Robust gains (σ̂0, σ̂1) `(2,)` after the last step (zeros without `robust`)."""
        return self.law.sigma.copy()

    @property
    def Phi_T_s(self) -> np.ndarray:
        """`Φᵀ s` `(m,)` of the last step."""
        return self.law.Phi_T_s.copy()

    @property
    def saturated(self) -> bool:
        """Whether the last torque was clipped to the torque limit."""
        return self.law.saturated

    @property
    def q_error(self) -> np.ndarray:
        """Tracking error q̃ = q ⊖ q_d `(nv,)` [rad] of the last step."""
        return self._q_err.copy()

    def reset(self) -> None:
        """Restore the initial bound estimates and σ̂; zero s."""
        self.law.reset()
        self._s[:] = 0.0
        self._q_err[:] = 0.0

    def lyapunov(self, M: npt.ArrayLike, eta_true: npt.ArrayLike) -> float:
        """Lyapunov function (12): `½ sᵀ M s + ½ Σ (η_i − η̂_i)² / Γ_i`.

        Implements eq. (12) (with `s_φ` for `s` under a boundary layer, eq. 32).

        Args:
            M: the plant's inertia matrix `(nv, nv)` [kg·m²] at the last state.
            eta_true: the true bounds η_i ≥ abs(α_i − α₀_i) `(m,)`.
        """
        s = self._s if self.law.boundary_layer is None else self.law.s_phi
        mat = np.asarray(M, dtype=float)
        gap = np.asarray(eta_true, dtype=float) - self.law.eta
        return float(0.5 * s @ mat @ s + 0.5 * np.sum(gap * gap / self.law.Gamma))

    # --- the control period ----------------------------------------------------------------
    def step(
        self,
        q: npt.ArrayLike,
        v: npt.ArrayLike,
        q_d: npt.ArrayLike,
        v_d: npt.ArrayLike,
        a_d: npt.ArrayLike,
        dt: float,
    ) -> np.ndarray:
        """Torque `(nv,)` [N·m] for one control period of `dt` [s]. Implements eqs. (4)–(10).

        All inputs are checked (shape, finiteness, `dt > 0`) before any state changes.

        Args:
            q: measured configuration `(nq,)`.
            v: measured velocity `(nv,)` [rad/s].
            q_d: desired configuration `(nq,)`.
            v_d: desired velocity `(nv,)` [rad/s].
            a_d: desired acceleration `(nv,)` [rad/s²].
            dt: the control period [s].

        Raises:
            InputError: on a wrong shape, a NaN or Inf, or `dt <= 0`.
        """
        nq, nv = self.nq, self.nv
        qa = as_vector(q, nq, "q")
        va = as_vector(v, nv, "v")
        qda = as_vector(q_d, nq, "q_d")
        vda = as_vector(v_d, nv, "v_d")
        ada = as_vector(a_d, nv, "a_d")
        h = check_dt(dt)
        self._q_err[:] = pin.difference(self._model, qda, qa)  # q̃ = q ⊖ q_d
        np.subtract(va, vda, out=self._v_err)  # q̃̇
        np.dot(self.Lambda, self._q_err, out=self._v_r)
        np.subtract(vda, self._v_r, out=self._v_r)  # q̇_r = q̇_d − Λ q̃       (6)
        np.dot(self.Lambda, self._v_err, out=self._a_r)
        np.subtract(ada, self._a_r, out=self._a_r)  # q̈_r = q̈_d − Λ q̃̇
        np.subtract(va, self._v_r, out=self._s)  # s = q̃̇ + Λ q̃ = q̇ − q̇_r   (4)
        self.regressor.compute_into(qa, va, self._v_r, self._a_r, self._phi)
        if self._inertia is not None:
            self.law.set_inertia(self._inertia(qa))
        self.law.torque(self._phi, self._s, h, self._tau)
        return self._tau.copy()
