"""`SlotineLiAdaptive`: Slotine and Li's adaptive controller, the paper's ref. [15] (a baseline)."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from smc_pin._validation import as_gain_matrix, as_vector, check_dt
from smc_pin.controllers.base import JointController
from smc_pin.controllers.computed_torque import bias_torque, scale_to_limit
from smc_pin.controllers.joint_reference import JointReference
from smc_pin.controllers.smc_base import ActuatorSpec, resolve_drive, resolve_nominal
from smc_pin.regressor import Regressor

__all__ = ["SlotineLiAdaptive"]


class SlotineLiAdaptive(JointController):
    """Adaptive control: `u = Φ α̂ − K_d s`, `α̂̇ = −Γ Φᵀ s`, with the reference of eq. (6).

    Unlike the paper's law, the parameters themselves are estimated (Remark 2 of Sec. III-A).

    Args:
        regressor: Φ of eq. (7).
        Lambda: Λ [1/s], positive definite.
        Kd: K_d [N·m·s/rad], positive definite.
        Gamma: Γ, positive definite: scalar, `(m,)` or `(m, m)`.
        alpha0: initial estimate α̂(0): None (zeros), `"urdf"` or `(m,)`.
        torque_limit: None, `"urdf"` or `(nv,)` [N·m]; adaptation frozen while saturated.
        actuator, torque_bandwidth: the drive, as for `ComputedTorque`; adaptation frozen
            while the rate limit acts too.
        max_reaching_velocity: v̄ [rad/s], the largest `Λ q̃` the reference asks for
            (`JointReference`), as for `JointSMC`; None: unbounded.

    Raises:
        ConfigurationError: on a gain that is not positive definite or a wrong shape.
    """

    def __init__(
        self,
        regressor: Regressor,
        Lambda: npt.ArrayLike,
        Kd: npt.ArrayLike,
        Gamma: npt.ArrayLike,
        alpha0: str | npt.ArrayLike | None = "urdf",
        torque_limit: str | npt.ArrayLike | None = None,
        actuator: ActuatorSpec | None = None,
        torque_bandwidth: float | None = None,
        max_reaching_velocity: npt.ArrayLike | None = None,
    ) -> None:
        self.regressor = regressor
        self.robot = regressor.robot
        nv, m = regressor.nv, regressor.n_params
        self._ref = JointReference(self.robot, Lambda, max_reaching_velocity)
        self.Kd = as_gain_matrix(Kd, nv, "Kd")
        self.Gamma = as_gain_matrix(Gamma, m, "Gamma")
        start = resolve_nominal(regressor, alpha0)
        self.alpha0 = np.zeros(m) if start is None else start
        self.alpha = self.alpha0.copy()
        self.torque_limit, self.rate_limiter = resolve_drive(
            self.robot, torque_limit, actuator, torque_bandwidth
        )
        self._data = self.robot.model.createData()
        self._phi = np.empty((nv, m))
        self._s = self._ref.s
        self.saturated = False

    @property
    def s(self) -> np.ndarray:
        """S `(nv,)` [rad/s] of the last step."""
        return np.array(self._s)

    @property
    def eta(self) -> np.ndarray:
        """The parameter estimate α̂ `(m,)` (recorded in the `eta` column of results)."""
        return np.array(self.alpha)

    def reset(self) -> None:
        """Back to α̂(0) and to the torque given to `hold`."""
        self.alpha[:] = self.alpha0
        self._ref.reset()
        if self.rate_limiter is not None:
            self.rate_limiter.reset()

    def hold(self, u0: npt.ArrayLike) -> None:
        """The torque `(nv,)` [N·m] held before the first period (with a rate limit)."""
        if self.rate_limiter is not None:
            self.rate_limiter.hold(as_vector(u0, self.nv, "u0"))

    def sync(self, tau: npt.ArrayLike) -> None:
        """The torque `(nv,)` [N·m] the joint received mid-run (with a rate limit)."""
        if self.rate_limiter is not None:
            self.rate_limiter.sync(as_vector(tau, self.nv, "tau"))

    def step(
        self,
        q: npt.ArrayLike,
        v: npt.ArrayLike,
        q_d: npt.ArrayLike,
        v_d: npt.ArrayLike,
        a_d: npt.ArrayLike,
        dt: float,
    ) -> np.ndarray:
        """Torque `(nv,)` [N·m], then `α̂ ← α̂ − dt Γ Φᵀ s`; inputs checked before any change."""
        h = check_dt(dt)
        ref = self._ref
        qa, va = ref.update(q, v, q_d, v_d, a_d)[:2]  # eq. (6) and s = q̇ − q̇_r
        self.regressor.compute_into(qa, va, ref.v_r, ref.a_r, self._phi)
        tau = self._phi @ self.alpha - self.Kd @ self._s
        self.saturated = scale_to_limit(tau, self.torque_limit)
        drive = self.rate_limiter
        limited = False
        if drive is not None:
            start = None if drive.known else bias_torque(self.robot, self._data, qa, va)
            limited = drive.apply(tau, h, start)
        if not (self.saturated or limited):
            self.alpha -= h * (self.Gamma @ (self._phi.T @ self._s))
        return np.asarray(tau)
