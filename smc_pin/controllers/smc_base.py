"""`SlidingModeController`: what the joint and Cartesian SMCs share.

Both build a reference velocity `q̇_r` and acceleration `q̈_r` their own way (eq. 6 in joint
space, eqs. 34–35 in Cartesian space), set `s = q̇ − q̇_r`, and then apply the same law
(`BoundEstimationLaw`) to `Φ(q, q̇, q̇_r, q̈_r)` and `s`. This class owns the law, the regressor
buffers and the read-only state.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Protocol

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from smc_pin._validation import as_vector
from smc_pin.controllers.base import Controller
from smc_pin.controllers.estimator import StateEstimator
from smc_pin.controllers.inertia import ModelInertia
from smc_pin.controllers.law import BoundEstimationLaw, RobustGains, TorqueRateLimiter
from smc_pin.errors import ConfigurationError
from smc_pin.regressor import Regressor
from smc_pin.robot import Robot

__all__ = [
    "ActuatorSpec",
    "SlidingModeController",
    "resolve_actuator",
    "resolve_drive",
    "resolve_nominal",
    "resolve_robust",
    "resolve_torque_limit",
]


class ActuatorSpec(Protocol):
    """What a rate-aware controller reads of a drive: `smc_pin.sensing.ActuatorModel` has it."""

    def effort_vector(self, nv: int) -> np.ndarray | None:
        """τ_max `(nv,)` [N·m], or None."""

    def rate_vector(self, nv: int) -> np.ndarray | None:
        """τ̇_max `(nv,)` [N·m/s], or None."""


def resolve_actuator(
    robot: Robot, torque_limit: str | npt.ArrayLike | None, actuator: ActuatorSpec | None
) -> tuple[np.ndarray | None, np.ndarray | None]:
    """`(torque limit, torque rate limit)` `(nv,)` for a controller driving `actuator`.

    The torque limit is the smaller of `torque_limit` (see `resolve_torque_limit`) and the
    drive's effort limit; the rate limit is the drive's (None: none).

    Raises:
        ConfigurationError: `actuator` is not an `ActuatorModel`-like object, or its limits
            do not fit the arm.
    """
    limit = resolve_torque_limit(robot, torque_limit)
    if actuator is None:
        return limit, None
    try:
        effort = actuator.effort_vector(robot.nv)
        rate = actuator.rate_vector(robot.nv)
    except AttributeError:
        raise ConfigurationError(
            "actuator must be a smc_pin.sensing.ActuatorModel (effort_vector, rate_vector), "
            f"got {actuator!r}"
        ) from None
    if effort is not None:
        limit = effort if limit is None else np.minimum(limit, effort)
    return limit, rate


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


def resolve_drive(
    robot: Robot,
    torque_limit: str | npt.ArrayLike | None,
    actuator: ActuatorSpec | None,
    torque_bandwidth: float | None = None,
) -> tuple[np.ndarray | None, TorqueRateLimiter | None]:
    """The baselines' drive: `(torque limit, the torque state or None)` (`resolve_actuator`).

    Raises:
        ConfigurationError: as `resolve_actuator`; a torque bandwidth without a rate limit.
    """
    limit, rate = resolve_actuator(robot, torque_limit, actuator)
    if rate is None:
        if torque_bandwidth is not None:
            raise ConfigurationError("torque_bandwidth needs an actuator with a rate limit")
        return limit, None
    return limit, TorqueRateLimiter(robot.nv, rate, limit, torque_bandwidth)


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


class SlidingModeController(Controller):
    """The shared part of `JointSMC` and `CartesianSMC`: the law (8)–(10) and its variants.

    Args:
        regressor: Φ of eq. (7) for the controller's model of the arm.
        Kd: K_d, positive definite: scalar, `(nv,)` or `(nv, nv)` [N·m·s/rad] (per unit
            inertia [1/s] with `inertia_scaled`).
        Gamma: adaptation rates Γ_i > 0, scalar or `(m,)`.
        eta0: initial bound estimates η̂_i(0) ≥ 0, scalar or `(m,)` (units of α_i).
        boundary_layer: φ_j > 0 [rad/s], scalar or `(nv,)`; None for the discontinuous law.
        robust: `RobustGains` (or a mapping of its fields) for the law (17)–(21); None for (8).
        nominal: None (the paper, α₀ = 0), `"urdf"` (α₀ from the regressor's robot) or `(m,)`.
        layer_bandwidth: beyond the paper: the largest bandwidth [1/s] the switching term may
            add inside the boundary layer, which is widened when needed (sampled control).
        layer_inertia: the constant inertia `(nv, nv)` that bandwidth refers to (unless
            `inertia_scaled`).
        inertia_scaled: `Kd` is per unit inertia [1/s] and multiplied by the model's `M(q)`
            every step (`K_d = L Kd Lᵀ`, `M = L Lᵀ`); the layer bandwidth uses the same `M(q)`.
        torque_limit: None, `"urdf"` (the URDF effort limits) or `(nv,)` [N·m]: a torque beyond
            a limit is scaled down as a whole and the adaptation frozen (anti-windup).
        adaptive: False freezes η̂ and σ̂ at their initial values (classic SMC, fixed bounds).
        eta_max: an upper bound on each η̂_i, or None (the paper: none); see docs/safety.md.
        leakage: σ-modification rate [1/s] pulling η̂ back to η̂(0) (0: the paper's law).
        estimator: a `StateEstimator` run on the measured state before every step (and told
            every torque); one that predicts (`lead > 0`) also moves the reference ahead by
            its lead. `auto(..., sensor=...)` builds the one its gains assume.
        actuator: the drive (`smc_pin.sensing.ActuatorModel`), or None. Its effort limit
            tightens `torque_limit`; its rate limit makes the torque a state that moves by at
            most `τ̇_max T` per period from the torque held (`hold`; without it, the model's
            bias torque at the first state), with the adaptation frozen in a period where it
            had to (no windup). The estimator is told the torque so limited, the one applied.

    Raises:
        ConfigurationError: on a gain of the wrong shape, or a K_d that is not positive
            definite.
    """

    def __init__(
        self,
        regressor: Regressor,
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
        adaptive: bool = True,
        eta_max: npt.ArrayLike | None = None,
        leakage: float = 0.0,
        estimator: StateEstimator | None = None,
        actuator: ActuatorSpec | None = None,
        feedback_limit: npt.ArrayLike | None = None,
        disturbance_feedforward: bool = False,
        torque_bandwidth: float | None = None,
    ) -> None:
        if not isinstance(regressor, Regressor):
            raise ConfigurationError(
                f"regressor must be a smc_pin Regressor, got {type(regressor).__name__}"
            )
        self.regressor = regressor
        self.robot = regressor.robot
        if estimator is not None and (
            not isinstance(estimator, StateEstimator)
            or (estimator.nq, estimator.nv) != (self.robot.nq, self.robot.nv)
        ):
            raise ConfigurationError(
                f"estimator must be a StateEstimator for nq={self.robot.nq}, nv={self.robot.nv}"
            )
        self.estimator = estimator
        nv, m = regressor.nv, regressor.n_params
        limit, rate = resolve_actuator(regressor.robot, torque_limit, actuator)
        self.actuator = actuator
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
            torque_limit=limit,
            adaptive=adaptive,
            eta_max=eta_max,
            leakage=leakage,
            torque_rate_limit=rate,
            feedback_limit=feedback_limit,
            torque_bandwidth=torque_bandwidth,
        )
        if disturbance_feedforward and not hasattr(estimator, "disturbance"):
            raise ConfigurationError(
                "disturbance_feedforward needs an estimator with a disturbance estimate "
                "(a StateObserver)"
            )
        self.disturbance_feedforward = bool(disturbance_feedforward)
        self._full_inertia = ModelInertia(self.robot) if disturbance_feedforward else None
        self._model = self.robot.model
        self._inertia = ModelInertia(self.robot) if inertia_scaled else None
        self._v_r = np.zeros(nv)
        self._a_r = np.zeros(nv)
        self._s = np.zeros(nv)
        self._phi = np.empty((nv, m))
        self._tau = np.empty(nv)
        self._bias_data = self._model.createData()

    # --- read-only state -------------------------------------------------------------------
    @property
    def Kd(self) -> np.ndarray:
        """K_d `(nv, nv)` of the last step (constant unless `inertia_scaled`)."""
        return np.array(self.law.Kd)

    @property
    def s(self) -> np.ndarray:
        """Sliding variable `s = q̇ − q̇_r` `(nv,)` [rad/s] of the last step."""
        return np.array(self._s)

    @property
    def v_r(self) -> np.ndarray:
        """Reference velocity q̇_r `(nv,)` [rad/s] of the last step."""
        return np.array(self._v_r)

    @property
    def a_r(self) -> np.ndarray:
        """Reference acceleration q̈_r `(nv,)` [rad/s²] of the last step."""
        return np.array(self._a_r)

    @property
    def eta(self) -> np.ndarray:
        """Bound estimates η̂ `(m,)` after the last step."""
        return np.array(self.law.eta)

    @property
    def sigma(self) -> np.ndarray:
        """Robust gains (σ̂0, σ̂1) `(2,)` after the last step (zeros without `robust`)."""
        return np.array(self.law.sigma)

    @property
    def Phi_T_s(self) -> np.ndarray:
        """`Φᵀ s` `(m,)` of the last step."""
        return np.array(self.law.Phi_T_s)

    @property
    def saturated(self) -> bool:
        """Whether the last torque was scaled down to the torque limit."""
        return self.law.saturated

    @property
    def rate_limited(self) -> bool:
        """Whether the last torque was held back by the actuator's rate limit."""
        return self.law.rate_limited

    @property
    def torque_rate_limit(self) -> np.ndarray | None:
        """τ̇_max `(nv,)` [N·m/s] the output respects (None: no rate limit)."""
        limit = self.law.torque_rate_limit
        return None if limit is None else np.array(limit)

    def hold(self, u0: npt.ArrayLike) -> None:
        """The start torque `u0 (nv,)` [N·m]: the drive holds it before the first period.

        The rate-limited torque starts from it (and returns to it on `reset`); the estimator
        takes it as the torque acting before the first command.

        Raises:
            InputError: a wrong shape or a non-finite value.
        """
        held = as_vector(u0, self.nv, "u0")
        self.law.hold(held)
        if self.estimator is not None:
            self.estimator.hold(self.law.held)

    def sync(self, tau: npt.ArrayLike) -> None:
        """The torque `tau (nv,)` [N·m] the joint received in the last period, mid-run.

        The rate-limited torque moves on from it (a safety layer cut the command); the
        estimator takes it as the last period's torque. `reset` still returns to `hold`'s.

        Raises:
            InputError: a wrong shape or a non-finite value.
        """
        received = as_vector(tau, self.nv, "tau")
        self.law.sync(received)
        if self.estimator is not None:
            self.estimator.sync(received)

    def reset(self) -> None:
        """Restore the initial bound estimates and σ̂; zero s, q̇_r and q̈_r."""
        self.law.reset()
        if self.estimator is not None:
            self.estimator.reset()
        self._s[:] = 0.0
        self._v_r[:] = 0.0
        self._a_r[:] = 0.0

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

    # --- the law ---------------------------------------------------------------------------
    def _apply_law(self, q: np.ndarray, v: np.ndarray, dt: float) -> np.ndarray:
        """Φ at `(q, q̇, q̇_r, q̈_r)`, then the law; returns the torque `(nv,)`.

        `self._v_r`, `self._a_r` and `self._s` must hold this step's q̇_r, q̈_r and
        `s = q̇ − q̇_r`.
        """
        self.regressor.compute_into(q, v, self._v_r, self._a_r, self._phi)
        law = self.law
        if law.torque_rate_limit is not None and not law.held_known:
            # no held torque given: the model's bias torque at the first state
            law.sync(pin.rnea(self._model, self._bias_data, q, v, np.zeros(self.nv)))
        M = None if self._inertia is None else self._inertia.upper(q)
        if self._full_inertia is not None:  # − M(q) ŵ: the acceleration the model misses
            w_hat = self.estimator.disturbance  # type: ignore[union-attr]
            np.matmul(self._full_inertia(q), -w_hat, out=law.feedforward)
        self.law.torque(self._phi, self._s, dt, self._tau, M)
        return np.array(self._tau)
