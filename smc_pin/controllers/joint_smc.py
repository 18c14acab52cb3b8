"""`JointSMC`: the joint-space sliding mode controller with bound estimation (Sec. III)."""

from __future__ import annotations

import inspect
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from smc_pin._validation import as_vector, check_dt
from smc_pin.controllers.base import JointController
from smc_pin.controllers.estimator import StateEstimator, lead_joint_reference
from smc_pin.controllers.gains import SensorSpec, auto_joint_gains, auto_regressor
from smc_pin.controllers.gains_file import constructor_gains, read_gains
from smc_pin.controllers.joint_reference import JointReference
from smc_pin.controllers.law import RobustGains
from smc_pin.controllers.reaching import ReachingGovernor
from smc_pin.controllers.smc_base import ActuatorSpec, SlidingModeController
from smc_pin.errors import ConfigurationError
from smc_pin.regressor import Regressor, SlotineLiRegressor
from smc_pin.robot import Robot

__all__ = ["REACHING_RATE_SHARE", "JointSMC"]

REACHING_RATE_SHARE = 0.25
"""The share of the drive's torque-rate limit the reaching governor's initial jerk may use."""


class JointSMC(SlidingModeController, JointController):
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
            scaled down as a whole to fit and the adaptation frozen meanwhile (anti-windup).
        adaptive: False freezes η̂ and σ̂ (classic SMC with fixed bounds, `ClassicSMC`).
        eta_max: beyond the paper: an upper bound on each η̂_i (None: none).
        leakage: beyond the paper: σ-modification rate [1/s] (0: none); docs/safety.md.
        estimator: a `StateEstimator` between the measurement and the law (see
            `SlidingModeController`); `auto(..., sensor=...)` builds one.
        actuator: the drive (`smc_pin.sensing.ActuatorModel`): its effort and rate limits
            bound the torque at every period, the start included (see
            `SlidingModeController`).
        max_reaching_velocity: beyond the paper: v̄ [rad/s], scalar or `(nv,)`, the largest
            velocity `Λ q̃` may ask for (a bounded reaching phase; `JointReference`). None:
            unbounded.
        reaching_bandwidth: beyond the paper: ω [rad/s] of the `ReachingGovernor` that
            closes the error found at the first step along a smooth, monotone path (with an
            actuator's rate limit, ω is lowered so that the path's jerk asks for at most
            `REACHING_RATE_SHARE` of it). None: the law closes it directly.
        feedback_limit: beyond the paper: the largest feedback torque per joint [N·m]
            (`BoundEstimationLaw`); None: unbounded.
        disturbance_feedforward: beyond the paper: add `− M(q) ŵ`, the estimator's
            disturbance estimate (a `StateObserver`'s ŵ [rad/s²]) as a torque.
        torque_bandwidth: beyond the paper, with an actuator's rate limit: the torque state
            follows the law's demand through a first-order lag of this bandwidth [rad/s]
            before the rate limit (None: at once).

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
        adaptive: bool = True,
        eta_max: npt.ArrayLike | None = None,
        leakage: float = 0.0,
        estimator: StateEstimator | None = None,
        actuator: ActuatorSpec | None = None,
        max_reaching_velocity: npt.ArrayLike | None = None,
        reaching_bandwidth: float | None = None,
        feedback_limit: npt.ArrayLike | None = None,
        disturbance_feedforward: bool = False,
        torque_bandwidth: float | None = None,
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
            adaptive=adaptive,
            eta_max=eta_max,
            leakage=leakage,
            estimator=estimator,
            actuator=actuator,
            feedback_limit=feedback_limit,
            disturbance_feedforward=disturbance_feedforward,
            torque_bandwidth=torque_bandwidth,
        )
        self._ref = JointReference(self.robot, Lambda, max_reaching_velocity)
        rate = self.law.torque_rate_limit
        self.governor = (
            None
            if reaching_bandwidth is None
            else ReachingGovernor(
                self.nv,
                reaching_bandwidth,
                None if rate is None else REACHING_RATE_SHARE * rate,
            )
        )
        self._governor_data = self._model.createData()
        # the law reads them in place
        self._v_r, self._a_r, self._s = self._ref.v_r, self._ref.a_r, self._ref.s

    @classmethod
    def auto(
        cls,
        regressor: Regressor | Robot,
        control_dt: float = 1e-3,
        *,
        sensor: SensorSpec | None = None,
        actuator: ActuatorSpec | None = None,
        **overrides: Any,
    ) -> JointSMC:
        """Gains picked from the model and the control period (see docs/gains.md).

        Args:
            regressor: the controller's regressor, or a `Robot` (a base-basis
                `SlotineLiRegressor` is then built for it).
            control_dt: the control period [s] the gains must be stable at.
            sensor: what the controller will be fed (a `smc_pin.sensing.SensorModel`): the
                returned controller meets its targets when its `step` gets exactly what the
                sensor delivers, the torque landing `sensor.delay_periods` later. A sensor
                that is not exact builds a delay-compensating `StateObserver` into it.
            actuator: the drive (a `smc_pin.sensing.ActuatorModel`): with a rate limit, the
                returned controller's own output respects the drive's effort and rate limits
                at every period, the start included (from the torque given to `hold`), by
                the rate-aware gains of docs/gains.md.
            **overrides: any constructor argument (`Lambda`, `Kd`, `Gamma`, `eta0`,
                `boundary_layer`, `robust`, `nominal`), or `q_ref`, the configuration `(nq,)`
                at which the inertia is taken (default: neutral). Overrides win. `nominal`
                may also be an identified model (`smc_pin.identification.Identification`, or
                its `.robot()`): θ₀ is then the regressor's parameters of the identified arm,
                its extras included (`auto_regressor`), and the gains' scales follow it.
        """
        regressor, theta0 = auto_regressor(regressor, overrides.get("nominal"), sensor)
        if theta0 is not None:
            overrides["nominal"] = theta0
        dt = check_dt(control_dt, "control_dt")
        q_ref = overrides.pop("q_ref", None)
        gains = auto_joint_gains(
            regressor, dt, q_ref=q_ref, sensor=sensor, actuator=actuator, nominal=theta0
        )
        allowed = set(inspect.signature(cls.__init__).parameters) - {"self", "regressor"}
        unknown = set(overrides) - allowed
        if unknown:
            raise ConfigurationError(
                f"unknown overrides {sorted(unknown)}; allowed: {sorted(allowed)} and q_ref"
            )
        gains.update(overrides)
        return cls(regressor, **gains)

    @classmethod
    def from_gains(cls, regressor: Regressor | Robot, path: str | Path) -> JointSMC:
        """The controller of a gains file (`smc-pin tune`'s `best_gains.toml`).

        Args:
            regressor: the regressor the gains were tuned with, or a `Robot` (a base-basis
                `SlotineLiRegressor` is built, as `auto` and `smc-pin tune` do).
            path: the file (see `smc_pin.controllers.gains_file`); its `[observer]`, if any,
                becomes the controller's `StateObserver`.

        Raises:
            ConfigurationError: a file for another controller or regressor, or malformed.
        """
        if isinstance(regressor, Robot):
            regressor = SlotineLiRegressor(regressor, "base")
        allowed = set(inspect.signature(cls.__init__).parameters) - {"self", "regressor"}
        file = read_gains(path)
        gains = constructor_gains(file, "JointSMC", regressor.robot, regressor.n_params, allowed)
        return cls(regressor, **gains)

    # --- state -----------------------------------------------------------------------------
    @property
    def Lambda(self) -> np.ndarray:
        """Λ `(nv, nv)` [1/s]."""
        return np.array(self._ref.Lambda)

    @property
    def q_error(self) -> np.ndarray:
        """Tracking error q̃ = q ⊖ q_d `(nv,)` [rad] of the last step."""
        return np.array(self._ref.q_error)

    def reset(self) -> None:
        """Restore the initial bound estimates and σ̂; zero s and q̃; re-arm the governor."""
        super().reset()
        self._ref.reset()
        if self.governor is not None:
            self.governor.reset()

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
        h = check_dt(dt)
        estimator = self.estimator
        if estimator is not None:  # the reference is checked before the estimator moves
            q_d, v_d, a_d = lead_joint_reference(self.robot, q_d, v_d, a_d, estimator.lead)
            q, v = estimator.update(q, v)
        governor = self.governor
        if governor is not None:
            q_d, v_d, a_d = self._governed(governor, q, v, q_d, v_d, a_d)
        # q̃, q̇_r = q̇_d − Λ q̃ (6), q̈_r = q̈_d − Λ q̃̇, s = q̃̇ + Λ q̃ = q̇ − q̇_r (4)
        qa, va = self._ref.update(q, v, q_d, v_d, a_d)[:2]
        u = self._apply_law(qa, va, h)  # (8)-(10)
        if estimator is not None:
            estimator.commanded(u)
        if governor is not None:
            governor.advance(h)
        return u

    def _governed(
        self,
        governor: ReachingGovernor,
        q: npt.ArrayLike,
        v: npt.ArrayLike,
        q_d: npt.ArrayLike,
        v_d: npt.ArrayLike,
        a_d: npt.ArrayLike,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The governed reference `(q_d ⊕ e, q̇_d + ė, q̈_d + ë)`; starts the governor."""
        robot, model = self.robot, self._model
        qa, va = as_vector(q, robot.nq, "q"), as_vector(v, robot.nv, "v")
        qd, vd = as_vector(q_d, robot.nq, "q_d"), as_vector(v_d, robot.nv, "v_d")
        ad = as_vector(a_d, robot.nv, "a_d")
        if not governor.started:
            error = np.asarray(pin.difference(model, qd, qa))
            inertia = np.diag(np.asarray(pin.crba(model, self._governor_data, qa)))
            governor.start(error, va - vd, inertia)
        e, de, dde = governor.offset
        q_g = qd + e if robot.vector_space else np.asarray(pin.integrate(model, qd, e))
        return q_g, vd + de, ad + dde
