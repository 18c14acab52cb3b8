"""`SlotineLiAdaptive`: Slotine and Li's adaptive controller, the paper's ref. [15] (a baseline)."""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from smc_pin._validation import as_gain_matrix, check_dt
from smc_pin.controllers.base import JointController
from smc_pin.controllers.computed_torque import bias_torque
from smc_pin.controllers.joint_reference import JointReference
from smc_pin.controllers.legacy import apply_moved, sort_moved
from smc_pin.controllers.reaching import ReachingSpec
from smc_pin.controllers.smc_base import resolve_nominal
from smc_pin.controllers.torque_state import DrivenController, DriveSpec
from smc_pin.regressor import Regressor

__all__ = ["SlotineLiAdaptive"]


class SlotineLiAdaptive(DrivenController, JointController):
    """Adaptive control: `u = Φ α̂ − K_d s`, `α̂̇ = −Γ Φᵀ s`, with the reference of eq. (6).

    Unlike the paper's law, the parameters themselves are estimated (Remark 2 of Sec. III-A).

    Args:
        regressor: Φ of eq. (7).
        Lambda: Λ [1/s], positive definite.
        Kd: K_d [N·m·s/rad], positive definite.
        Gamma: Γ, positive definite: scalar, `(m,)` or `(m, m)`.
        alpha0: initial estimate α̂(0): None (zeros), `"urdf"` or `(m,)`.
        drive: the torque limit and the drive (`DriveSpec`), as for `ComputedTorque`; the
            adaptation is frozen while the limit or the rate limit acts.
        reaching: v̄ of `ReachingSpec.max_velocity` [rad/s], the largest `Λ q̃` the reference
            asks for (`JointReference`), as for `JointSMC` (its governor is not used).
        **moved: `torque_limit=`, `actuator=`, `torque_bandwidth=`, `max_reaching_velocity=`
            (now the records'), with a `DeprecationWarning`.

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
        *,
        drive: DriveSpec | None = None,
        reaching: ReachingSpec | None = None,
        **moved: Any,
    ) -> None:
        parts = sort_moved(type(self).__name__, moved, ("drive", "reaching"))
        reaching = apply_moved(reaching, ReachingSpec, parts["reaching"]) or ReachingSpec()
        self.regressor = regressor
        self.robot = regressor.robot
        nv, m = regressor.nv, regressor.n_params
        self._ref = JointReference(self.robot, Lambda, reaching.max_velocity)
        self.Kd = as_gain_matrix(Kd, nv, "Kd")
        self.Gamma = as_gain_matrix(Gamma, m, "Gamma")
        start = resolve_nominal(regressor, alpha0)
        self.alpha0 = np.zeros(m) if start is None else start
        self.alpha = self.alpha0.copy()
        self._set_drive(self.robot, apply_moved(drive, DriveSpec, parts["drive"]))
        self._data = self.robot.model.createData()
        self._phi = np.empty((nv, m))
        self._s = self._ref.s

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
        self._reset_drive()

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
        if not self._drive_torque(tau, h, lambda: bias_torque(self.robot, self._data, qa, va)):
            self.alpha -= h * (self.Gamma @ (self._phi.T @ self._s))
        return np.asarray(tau)
