"""`ComputedTorque`: PD plus inverse dynamics from the controller's nominal model (a baseline)."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from smc_pin._validation import as_gain_matrix, as_vector, check_dt
from smc_pin.controllers.base import JointController
from smc_pin.controllers.joint_reference import JointReference
from smc_pin.controllers.smc_base import ActuatorSpec, resolve_drive
from smc_pin.robot import Robot

__all__ = ["ComputedTorque", "bias_torque", "scale_to_limit"]


def bias_torque(robot: Robot, data: pin.Data, q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The model's `C(q, q̇) q̇ + g(q)` `(nv,)` [N·m] (`pin.rnea` at zero acceleration)."""
    return np.array(pin.rnea(robot.model, data, q, v, np.zeros(robot.nv)))


def scale_to_limit(tau: np.ndarray, limit: np.ndarray | None) -> bool:
    """Scale `tau` in place, as a whole vector, so that `abs(tau) <= limit`; True if it was."""
    if limit is None:
        return False
    excess = float(np.max(np.abs(tau) / limit))
    if excess > 1.0:
        tau /= excess
        return True
    return False


class ComputedTorque(JointController):
    """Computed torque: `u = M₀(q)(q̈_d − K_d q̃̇ − K_p q̃) + C₀(q, q̇) q̇ + g₀(q)` (`pin.rnea`).

    The model (M₀, C₀, g₀) is the controller's robot, i.e. its nominal URDF: an unknown payload
    shows up as a tracking error, which only the PD gains reduce.

    Args:
        robot: the controller's nominal model.
        Kp: K_p, positive definite: scalar, `(nv,)` or `(nv, nv)` [1/s²].
        Kd: K_d, positive definite [1/s].
        torque_limit: None, `"urdf"` or `(nv,)` [N·m]: the torque is scaled down to fit.
        actuator: the drive (`smc_pin.sensing.ActuatorModel`): its effort limit tightens
            `torque_limit`; with a rate limit the torque is the rate-limited state of
            `TorqueRateLimiter` (from the torque given to `hold`, else the model's bias
            torque at the first state), as for the SMC.
        torque_bandwidth: the torque state's first-order bandwidth [rad/s] (with a rate
            limit), or None.

    Raises:
        ConfigurationError: on a gain that is not positive definite.
    """

    def __init__(
        self,
        robot: Robot,
        Kp: npt.ArrayLike,
        Kd: npt.ArrayLike,
        torque_limit: str | npt.ArrayLike | None = None,
        actuator: ActuatorSpec | None = None,
        torque_bandwidth: float | None = None,
    ) -> None:
        self.robot = robot
        self.Kp = as_gain_matrix(Kp, robot.nv, "Kp")
        self.Kd = as_gain_matrix(Kd, robot.nv, "Kd")
        self.torque_limit, self.rate_limiter = resolve_drive(
            robot, torque_limit, actuator, torque_bandwidth
        )
        self._ref = JointReference(robot, 1.0)
        self._data = robot.model.createData()
        self._a = np.zeros(robot.nv)
        self.saturated = False

    @property
    def q_error(self) -> np.ndarray:
        """q̃ = q ⊖ q_d `(nv,)` [rad] of the last step."""
        return np.array(self._ref.q_error)

    def reset(self) -> None:
        """Forget the last errors; back to the torque given to `hold`."""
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
        """Torque `(nv,)` [N·m]; inputs checked before use (`InputError`)."""
        check_dt(dt)
        qa, va, _, _, ada = self._ref.update(q, v, q_d, v_d, a_d)
        self._a[:] = ada - self.Kd @ self._ref.v_error - self.Kp @ self._ref.q_error
        tau = np.array(pin.rnea(self.robot.model, self._data, qa, va, self._a))
        self.saturated = scale_to_limit(tau, self.torque_limit)
        drive = self.rate_limiter
        if drive is not None:
            start = None if drive.known else bias_torque(self.robot, self._data, qa, va)
            drive.apply(tau, dt, start)
        return tau
