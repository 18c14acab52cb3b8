"""`SlidingModeController`: what the joint and Cartesian SMCs share.

Both build a reference velocity `q̇_r` and acceleration `q̈_r` their own way (eq. 6 in joint
space, eqs. 34–35 in Cartesian space), set `s = q̇ − q̇_r`, and then apply the same law
(`BoundEstimationLaw`) to `Φ(q, q̇, q̇_r, q̈_r)` and `s`. This class owns the law, the regressor
buffers and the read-only state.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from smc_pin._validation import as_vector
from smc_pin.controllers.base import Controller
from smc_pin.controllers.estimator import StateEstimator
from smc_pin.controllers.inertia import ModelInertia
from smc_pin.controllers.law import BoundEstimationLaw
from smc_pin.controllers.law_gains import LawGains, LawOptions, RobustGains
from smc_pin.controllers.torque_state import (
    ActuatorSpec,
    DriveSpec,
    TorqueState,
    resolve_actuator,
    resolve_torque_limit,
)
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


def resolve_drive(
    robot: Robot,
    torque_limit: str | npt.ArrayLike | None,
    actuator: ActuatorSpec | None,
    torque_bandwidth: float | None = None,
) -> tuple[np.ndarray | None, TorqueState | None]:
    """The baselines' drive: `(torque limit, the torque state or None)` (`DriveSpec`).

    Raises:
        ConfigurationError: as `resolve_actuator`; a torque bandwidth without a rate limit.
    """
    limit = torque_limit if isinstance(torque_limit, str) else _as_values(torque_limit)
    spec = DriveSpec(torque_limit=limit, actuator=actuator, torque_bandwidth=torque_bandwidth)
    return spec.torque_state(robot)


def _as_values(x: npt.ArrayLike | None) -> float | tuple[float, ...] | None:
    if x is None:
        return None
    arr = np.asarray(x, dtype=float)
    return float(arr) if arr.ndim == 0 else tuple(float(v) for v in arr.reshape(-1))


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
    return RobustGains.of(robust)


class SlidingModeController(Controller):
    """The shared part of `JointSMC` and `CartesianSMC`: the law (8)–(10) and its variants.

    Args:
        regressor: Φ of eq. (7) for the controller's model of the arm.
        gains: the law's gains (`LawGains`: K_d, Γ, η̂(0), the boundary layer, the robust
            gains, the nominal parameters: None, `"urdf"` or `(m,)`).
        options: what the law does beyond the paper (`LawOptions`), or None.
        drive: what the torque meets (`DriveSpec`): its effort limit (`"urdf"`, values, the
            actuator's) bounds the torque with anti-windup; a rate limit makes the torque a
            `TorqueState` that moves by at most `τ̇_max T` per robot period from the torque
            held (`hold`; without it, the model's bias torque at the first state), with the
            adaptation frozen in a period where it had to (no windup). None: neither.
        estimator: a `StateEstimator` run on the measured state before every step (and told
            every torque); one that predicts (`lead > 0`) also moves the reference ahead by
            its lead. `auto(..., sensor=...)` builds the one its gains assume.

    Raises:
        ConfigurationError: on a gain of the wrong shape, a K_d that is not positive
            definite, an estimator of another size, or a disturbance feedforward without a
            disturbance estimate.
    """

    def __init__(
        self,
        regressor: Regressor,
        gains: LawGains,
        *,
        options: LawOptions | None = None,
        drive: DriveSpec | None = None,
        estimator: StateEstimator | None = None,
    ) -> None:
        if not isinstance(regressor, Regressor):
            raise ConfigurationError(
                f"regressor must be a smc_pin Regressor, got {type(regressor).__name__}"
            )
        self.regressor = regressor
        self.robot = regressor.robot
        self.estimator = estimator
        opts = LawOptions() if options is None else options
        self.drive = DriveSpec() if drive is None else drive
        self.actuator = self.drive.actuator
        limit, state = self.drive.torque_state(self.robot)
        alpha0 = resolve_nominal(regressor, gains.nominal)
        law_gains = LawGains(
            gains.Kd, gains.Gamma, gains.eta0, gains.boundary_layer, gains.robust,
            None if alpha0 is None else tuple(alpha0),
        )  # fmt: skip
        nv, m = regressor.nv, regressor.n_params
        self.law = BoundEstimationLaw(
            nv, m, law_gains, opts, torque_limit=limit, torque_state=state
        )
        if opts.disturbance_feedforward and not hasattr(estimator, "disturbance"):
            raise ConfigurationError(
                "disturbance_feedforward needs an estimator with a disturbance estimate "
                "(a StateObserver)"
            )
        self.disturbance_feedforward = opts.disturbance_feedforward
        self._full_inertia = ModelInertia(self.robot) if opts.disturbance_feedforward else None
        self._model = self.robot.model
        self._inertia = ModelInertia(self.robot) if opts.inertia_scaled else None
        self._v_r = np.zeros(nv)
        self._a_r = np.zeros(nv)
        self._s = np.zeros(nv)
        self._phi = np.empty((nv, m))
        self._tau = np.empty(nv)
        self._bias_data = self._model.createData()

    @property
    def estimator(self) -> StateEstimator | None:
        """The `StateEstimator` between the measurement and the law, or None."""
        return self._estimator

    @estimator.setter
    def estimator(self, estimator: StateEstimator | None) -> None:
        if estimator is not None and (
            not isinstance(estimator, StateEstimator)
            or (estimator.nq, estimator.nv) != (self.robot.nq, self.robot.nv)
        ):
            raise ConfigurationError(
                f"estimator must be a StateEstimator for nq={self.robot.nq}, nv={self.robot.nv}"
            )
        self._estimator = estimator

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
        held = self.law.hold(as_vector(u0, self.nv, "u0"))
        if self.estimator is not None:
            self.estimator.hold(held)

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
        law, state = self.law, self.law.torque_state
        if state is not None and not state.known:
            # no held torque given: the model's bias torque at the first state
            law.sync(pin.rnea(self._model, self._bias_data, q, v, np.zeros(self.nv)))
        M = None if self._inertia is None else self._inertia.upper(q)
        if self._full_inertia is not None:  # − M(q) ŵ: the acceleration the model misses
            w_hat = self._estimator.disturbance  # type: ignore[union-attr]
            np.matmul(self._full_inertia(q), -w_hat, out=law.feedforward)
        self.law.torque(self._phi, self._s, dt, self._tau, M)
        return np.array(self._tau)
