"""`StateObserver`: a model-based observer that predicts the state at the moment torque lands.

Per control period `T`, from the measured configuration alone (an encoder: quantized, but not
lagged as a filtered difference is), with the controller's model of the arm and the torques
that actually act on it (those commanded `d` periods before, `d = delay_periods`):

1. **Predict** one period: `a = FD(q̂, v̂, u_applied) + ŵ` (`pin.aba` of the model),
   `q̂⁻ = q̂ ⊕ (T v̂ + ½ T² a)`, `v̂⁻ = v̂ + T a`. `ŵ` [rad/s²] is the extended state: what the
   model gets wrong (an unknown payload, friction, a disturbance), as an acceleration.
2. **Correct** with the measurement: `e = q ⊖ q̂⁻`; `q̂ = q̂⁻ ⊕ l₁ e`, `v̂ = v̂⁻ + (l₂/T) e`,
   `ŵ = ŵ + (l₃/T²) e`. The gains place the three poles of the error dynamics (per joint,
   `e⁺ = (I − L C) A e`) at `z = exp(−ω_o T)`, `ω_o` the observer's bandwidth [rad/s].
3. **Lead** `d` periods: the same prediction step, once per torque already committed but not
   yet applied (`u_{k−d}, …, u_{k−1}`), to the instant `t + d T` at which this period's torque
   will start to act. The law then acts on the state it will meet.

With `delay_periods = 0` it is a plain extended-state observer (lead 0). The measured velocity
is not used: a differenced, filtered velocity lags by several periods, which is what the
observer is there to remove.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from smc_pin._validation import as_vector, check_dt
from smc_pin.controllers.estimator import StateEstimator
from smc_pin.errors import ConfigurationError
from smc_pin.robot import Robot

__all__ = ["StateObserver", "observer_gains"]


def observer_gains(bandwidth: float, control_dt: float) -> np.ndarray:
    """`(l₁, l₂, l₃)` placing the observer's three poles at `exp(−ω_o T)` (dimensionless).

    The scaled error `(q̃, T ṽ, T² w̃)` of one joint evolves as `e⁺ = (I − L C) A e`, with
    `A = [[1, 1, ½], [0, 1, 1], [0, 0, 1]]` and `C = [1, 0, 0]`; Ackermann's formula on the
    pair `(A, C A)` gives `L`.

    Args:
        bandwidth: ω_o > 0 [rad/s].
        control_dt: T > 0 [s].
    """
    p = math.exp(-float(bandwidth) * float(control_dt))
    A = np.array([[1.0, 1.0, 0.5], [0.0, 1.0, 1.0], [0.0, 0.0, 1.0]])
    C = np.array([[1.0, 0.0, 0.0]]) @ A
    obs = np.vstack([C, C @ A, C @ A @ A])
    eye = np.eye(3)
    phi = (A - p * eye) @ (A - p * eye) @ (A - p * eye)
    gains: np.ndarray = phi @ np.linalg.solve(obs, np.array([0.0, 0.0, 1.0]))
    return gains


class StateObserver(StateEstimator):
    """An extended-state observer on the arm's model, with delay compensation.

    Args:
        robot: the controller's model of the arm (the observer's `pin.aba`).
        control_dt: the control period T [s].
        bandwidth: ω_o [rad/s], the observer's poles at `exp(−ω_o T)`; must be below
            `0.7 / T` (the poles stay in (0.5, 1)). A scalar, or one per joint `(nv,)` (the
            error dynamics are placed joint by joint).
        delay_periods: d ≥ 0, the periods between computing a torque and its landing.

    Raises:
        ConfigurationError: on a bandwidth out of range or a negative delay.
    """

    def __init__(
        self,
        robot: Robot,
        control_dt: float,
        bandwidth: float | npt.ArrayLike = 200.0,
        delay_periods: int = 0,
    ) -> None:
        self.control_dt = check_dt(control_dt, "control_dt")
        band = np.asarray(bandwidth, dtype=float)
        top = 0.7 / self.control_dt
        if (
            band.ndim > 1
            or not (np.all(np.isfinite(band)) and np.all(band > 0))
            or np.any(band > top)
        ):
            raise ConfigurationError(
                f"observer bandwidth must be in (0, {top:g}] rad/s (0.7 / T), a scalar or one "
                f"per joint, got {bandwidth!r}"
            )
        if band.ndim == 1 and band.shape != (robot.nv,):
            raise ConfigurationError(
                f"observer bandwidth has {band.size} entries; the arm has nv = {robot.nv}"
            )
        if int(delay_periods) != delay_periods or delay_periods < 0:
            raise ConfigurationError(
                f"delay_periods must be an integer >= 0, got {delay_periods!r}"
            )
        self.robot = robot
        self.nq, self.nv = robot.nq, robot.nv
        self.bandwidth: float | np.ndarray = float(band) if band.ndim == 0 else band.copy()
        self.delay_periods = int(delay_periods)
        # (3,) for one bandwidth, (3, nv) for one per joint: l₁, l₂, l₃ broadcast over joints
        self.gains = (
            observer_gains(float(band), self.control_dt)
            if band.ndim == 0
            else np.stack([observer_gains(float(b), self.control_dt) for b in band], axis=1)
        )
        self._model = robot.model
        self._data = robot.model.createData()
        self._vector_space = robot.vector_space
        self._q = robot.neutral()
        self._v = np.zeros(self.nv)
        self._w = np.zeros(self.nv)
        # torques commanded, oldest first: [u_{k-1-d}, ..., u_{k-1}] once full
        self._history: deque[np.ndarray] = deque(maxlen=self.delay_periods + 1)
        self._held = np.zeros(self.nv)  # acting before the first command (`hold`)
        self._started = False

    @property
    def lead(self) -> float:
        """`d T` [s]: the estimate is for the instant the next torque lands."""
        return self.delay_periods * self.control_dt

    @property
    def disturbance(self) -> np.ndarray:
        """ŵ `(nv,)` [rad/s²]: the acceleration the model misses, as estimated."""
        return self._w.copy()

    @property
    def estimate(self) -> tuple[np.ndarray, np.ndarray]:
        """`(q̂, v̂)` at the last measurement's instant (before the lead)."""
        return self._q.copy(), self._v.copy()

    def reset(self) -> None:
        """Forget the state and the torques: the next `update` starts at its measurement."""
        self._history.clear()
        self._w[:] = 0.0
        self._started = False

    def _applied(self, i: int) -> np.ndarray:
        """The torque acting over period `i` after the last measurement (0: the last one)."""
        hist = self._history
        # hist[-1] = u_{k-1}; the one acting over [t_{k-1}, t_k) is u_{k-1-d}
        j = len(hist) - 1 - self.delay_periods + i
        return hist[j] if 0 <= j < len(hist) else self._held

    def _predict(
        self, q: np.ndarray, v: np.ndarray, u: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        T = self.control_dt
        a = np.asarray(pin.aba(self._model, self._data, q, v, u)) + self._w
        dq = T * v + (0.5 * T * T) * a
        q_next = q + dq if self._vector_space else np.asarray(pin.integrate(self._model, q, dq))
        return q_next, v + T * a

    def update(self, q: npt.ArrayLike, v: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """`(q̂, v̂)` predicted `lead` seconds past this measurement (see the module docstring).

        Args:
            q: measured configuration `(nq,)` (quantized encoders are fine).
            v: measured velocity `(nv,)` [rad/s]: used only to start the observer.

        Raises:
            InputError: on a wrong shape or a non-finite value (no state changes).
        """
        qm = as_vector(q, self.nq, "q")
        vm = as_vector(v, self.nv, "v")
        if not self._started:
            self._q, self._v = qm.copy(), vm.copy()
            self._w[:] = 0.0
            self._started = True
        else:
            T = self.control_dt
            q_pred, v_pred = self._predict(self._q, self._v, self._applied(0))
            e = qm - q_pred if self._vector_space else pin.difference(self._model, q_pred, qm)
            l1, l2, l3 = self.gains
            self._q = (
                q_pred + l1 * e
                if self._vector_space
                else np.asarray(pin.integrate(self._model, q_pred, l1 * e))
            )
            self._v = v_pred + (l2 / T) * e
            self._w += (l3 / (T * T)) * e
        q_lead, v_lead = self._q, self._v
        for i in range(1, self.delay_periods + 1):
            q_lead, v_lead = self._predict(q_lead, v_lead, self._applied(i))
        return q_lead.copy(), v_lead.copy()

    def hold(self, u0: npt.ArrayLike) -> None:
        """The torque `(nv,)` [N·m] acting before the first command (default zero).

        It stays until the next `hold` (`reset` keeps it). Raises `InputError` on a wrong
        shape or a non-finite value.
        """
        self._held = as_vector(u0, self.nv, "u0").copy()

    def commanded(self, u: npt.ArrayLike) -> None:
        """Record the torque `(nv,)` [N·m] commanded this period."""
        self._history.append(as_vector(u, self.nv, "u").copy())
