"""`JointSMC`: the joint-space sliding mode controller with bound estimation (Sec. III)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from smc_pin._validation import as_vector, check_dt
from smc_pin.controllers.base import JointController
from smc_pin.controllers.estimator import StateEstimator, lead_joint_reference
from smc_pin.controllers.gains import AutoGains, SensorSpec, auto_nominal
from smc_pin.controllers.gains_file import read_gains
from smc_pin.controllers.joint_reference import JointReference
from smc_pin.controllers.law_gains import LawGains, LawOptions, LayerSpec, RobustGains
from smc_pin.controllers.legacy import apply_moved, sort_moved, with_layer
from smc_pin.controllers.reaching import ReachingGovernor, ReachingSpec
from smc_pin.controllers.smc_base import SlidingModeController
from smc_pin.controllers.torque_state import ActuatorSpec, DriveSpec
from smc_pin.regressor import Regressor
from smc_pin.robot import Robot

__all__ = ["REACHING_RATE_SHARE", "JointSMC"]

REACHING_RATE_SHARE = 0.25
"""The share of the drive's torque-rate limit the reaching governor's initial jerk may use."""

_DESIGNED: Any = object()  # the estimator of the gains' own design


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
        Kd: K_d, positive definite: scalar, `(nv,)` or `(nv, nv)` [N·m·s/rad] (per unit
            inertia [1/s] with `options.inertia_scaled`).
        Gamma: adaptation rates Γ_i > 0, scalar or `(m,)`.
        eta0: initial bound estimates η̂_i(0) ≥ 0, scalar or `(m,)` (units of α_i).
        boundary_layer: φ_j > 0 [rad/s], scalar or `(nv,)`, or a `LayerSpec` (with its
            bandwidth, beyond the paper); None (default) for the discontinuous law.
        robust: `RobustGains` (or a mapping of its fields) for the law (17)–(21); None for (8).
        nominal: None (the paper, α₀ = 0), `"urdf"` (α₀ from the regressor's robot) or `(m,)`.
        estimator: a `StateEstimator` between the measurement and the law (see
            `SlidingModeController`); `auto(..., sensor=...)` builds one.
        options: beyond the paper (`LawOptions`): inertia-scaled gains, fixed bounds, a cap
            and a leakage on η̂, a bounded feedback, the disturbance feedforward.
        drive: the torque limit and the drive (`DriveSpec`): its effort and rate limits
            bound the torque at every period, the start included (`SlidingModeController`).
        reaching: beyond the paper (`ReachingSpec`): the largest velocity `Λ q̃` may ask for
            (`JointReference`), and the bandwidth of the `ReachingGovernor` that closes the
            error found at the first step along a smooth, monotone path (under a drive's rate
            limit, lowered so that the path's jerk asks for at most `REACHING_RATE_SHARE` of
            it).
        **moved: the keywords these records replaced (`torque_limit=`, `eta_max=`, ...;
            `smc_pin.controllers.legacy.MOVED`), with a `DeprecationWarning`.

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
        boundary_layer: npt.ArrayLike | LayerSpec | None = None,
        robust: RobustGains | Mapping[str, float] | None = None,
        nominal: str | npt.ArrayLike | None = None,
        *,
        estimator: StateEstimator | None = None,
        options: LawOptions | None = None,
        drive: DriveSpec | None = None,
        reaching: ReachingSpec | None = None,
        **moved: Any,
    ) -> None:
        parts = sort_moved(type(self).__name__, moved, ("layer", "options", "drive", "reaching"))
        boundary_layer = with_layer(boundary_layer, parts["layer"])
        gains = LawGains(Kd, Gamma, eta0, boundary_layer, robust, nominal)  # type: ignore[arg-type]
        super().__init__(
            regressor, gains, estimator=estimator,
            options=apply_moved(options, LawOptions, parts["options"]),
            drive=apply_moved(drive, DriveSpec, parts["drive"]),
        )  # fmt: skip
        self.reaching = apply_moved(reaching, ReachingSpec, parts["reaching"]) or ReachingSpec()
        self._ref = JointReference(self.robot, Lambda, self.reaching.max_velocity)
        rate = self.law.torque_rate_limit
        bandwidth = self.reaching.bandwidth
        self.governor = (
            None
            if bandwidth is None
            else ReachingGovernor(
                self.nv, bandwidth, None if rate is None else REACHING_RATE_SHARE * rate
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
            **overrides: any field of `AutoGains` (`Lambda`, `Kd`, `Gamma`, `eta0`,
                `boundary_layer`, `robust`, `nominal`, `torque_limit`, ...), `estimator` (the
                controller's, in place of the designed observer), or `q_ref`, the
                configuration `(nq,)` at which the inertia is taken (default: neutral).
                Overrides win. `nominal` may also be an identified model
                (`smc_pin.identification.Identification`, or its `.robot()`): the controller's
                model is then the identified arm, its extras included (`auto_regressor`), and
                θ₀ and the gains' scales follow it (`AutoGains.design(..., nominal=...)`).

        Raises:
            ConfigurationError: an unknown override (the message lists the allowed ones), a
                design that does not fit (`AutoGains.design`), or an identified model of
                another arm.
        """
        regressor, arm = auto_nominal(regressor, overrides, sensor)
        dt = check_dt(control_dt, "control_dt")
        q_ref = overrides.pop("q_ref", None)
        estimator = overrides.pop("estimator", _DESIGNED)
        gains = AutoGains.design(
            regressor, dt, q_ref=q_ref, sensor=sensor, actuator=actuator, nominal=arm
        )
        gains = gains.overridden(overrides, also=("estimator", "q_ref"))
        return cls.from_auto_gains(regressor, gains, estimator=estimator)

    @classmethod
    def from_auto_gains(
        cls, regressor: Regressor, gains: AutoGains, *, estimator: Any = _DESIGNED
    ) -> JointSMC:
        """The controller `gains` describe (`AutoGains`), its observer built.

        Args:
            regressor: the regressor the gains were designed for.
            gains: the design.
            estimator: the controller's estimator in place of the design's observer (None:
                none); default: the design's.
        """
        return cls(
            regressor, gains.Lambda, gains.Kd, gains.Gamma, gains.eta0, gains.layer(),
            gains.robust, gains.nominal,
            estimator=gains.estimator(regressor.robot) if estimator is _DESIGNED else estimator,
            options=gains.options(), drive=gains.drive(), reaching=gains.reaching(),
        )  # fmt: skip

    @classmethod
    def from_gains(
        cls, regressor: Regressor | Robot, path: str | Path, *, nominal: object = None
    ) -> JointSMC:
        """The controller of a gains file (`smc-pin tune`'s `best_gains.toml`).

        Args:
            regressor: the regressor the gains were tuned with, or a `Robot` (a
                `SlotineLiRegressor` of the basis and extras the file records is built, as
                `auto` and `smc-pin tune` do: `GainsFile.regressor_for`).
            path: the file (see `smc_pin.controllers.gains_file`): its `AutoGains`, the
                `[observer]` (if any) the controller's `StateObserver`.
            nominal: with a `Robot`, the identification the gains were tuned with (a study
                whose campaign names one): the regressor is then built on its identified arm.

        Raises:
            ConfigurationError: a file for another controller or regressor, or malformed.
        """
        file = read_gains(path)
        regressor = file.regressor_for(regressor, nominal)
        file.check(cls.__name__, regressor)
        return cls.from_auto_gains(regressor, file.gains)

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
        estimator = self._estimator  # the property's, without its call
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
