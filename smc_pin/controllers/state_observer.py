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

A step runs in the observer's own arrays (the torque history a ring of `d + 1` rows, the
prediction, the lead), the arithmetic compiled (`_predict_into`, `_correct`); what remains is
`pin.aba` once per prediction, `pin.integrate`/`pin.difference` on arms with continuous joints,
and the two arrays handed back.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from smc_pin._jit import jit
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
        # the kernels' copy, one column per joint
        self._gains = np.ascontiguousarray(
            np.broadcast_to(self.gains.reshape(3, -1), (3, robot.nv))
        )
        self._model = robot.model
        self._data = robot.model.createData()
        self._vector_space = robot.vector_space
        nq, nv = self.nq, self.nv
        self._q = robot.neutral()
        self._v = np.zeros(nv)
        self._w = np.zeros(nv)
        # torques commanded, a ring of d + 1 rows: [u_{k-1-d}, ..., u_{k-1}] once full
        self._history = np.zeros((self.delay_periods + 1, nv))
        self._count = 0  # torques in the ring (at most d + 1)
        self._next = 0  # the row the next torque goes to
        self._held = np.zeros(nv)  # acting before the first command (`hold`)
        self._q_pred, self._v_pred = np.empty(nq), np.empty(nv)
        self._q_lead, self._v_lead = np.empty(nq), np.empty(nv)
        self._e, self._dq = np.empty(nv), np.empty(nv)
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
        self._count = self._next = 0
        self._w[:] = 0.0
        self._started = False

    def _applied(self, i: int) -> np.ndarray:
        """The torque acting over period `i` after the last measurement (0: the last one)."""
        # in the order commanded, j = count − 1 is u_{k−1}; the one acting over
        # [t_{k−1}, t_k) is u_{k−1−d}
        j = self._count - 1 - self.delay_periods + i
        if not 0 <= j < self._count:
            return self._held
        rows = self._history.shape[0]
        row: np.ndarray = self._history[(self._next - self._count + j) % rows]
        return row

    def _predict(
        self, q: np.ndarray, v: np.ndarray, u: np.ndarray, q_out: np.ndarray, v_out: np.ndarray
    ) -> None:
        """One period ahead from `(q, v)` under `u` into `(q_out, v_out)` (they may be `q, v`)."""
        a = pin.aba(self._model, self._data, q, v, u)
        _predict_into(q, v, a, self._w, self.control_dt, self._vector_space, self._dq, q_out, v_out)
        if not self._vector_space:
            q_out[:] = pin.integrate(self._model, q, self._dq)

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
        q_hat, v_hat = self._q, self._v
        if not self._started:
            q_hat[:], v_hat[:] = qm, vm
            self._w[:] = 0.0
            self._started = True
        else:
            q_pred, v_pred, e = self._q_pred, self._v_pred, self._e
            self._predict(q_hat, v_hat, self._applied(0), q_pred, v_pred)
            if self._vector_space:
                np.subtract(qm, q_pred, out=e)
            else:
                e[:] = pin.difference(self._model, q_pred, qm)
            _correct(
                q_pred, v_pred, e, self._gains, self.control_dt, self._vector_space,
                q_hat, v_hat, self._w,
            )  # fmt: skip
            if not self._vector_space:
                q_hat[:] = pin.integrate(self._model, q_pred, self._gains[0] * e)
        q_lead, v_lead = self._q_lead, self._v_lead
        q_lead[:], v_lead[:] = q_hat, v_hat
        for i in range(1, self.delay_periods + 1):
            self._predict(q_lead, v_lead, self._applied(i), q_lead, v_lead)
        return q_lead.copy(), v_lead.copy()  # the caller's to keep

    def hold(self, u0: npt.ArrayLike) -> None:
        """The torque `(nv,)` [N·m] acting before the first command (default zero).

        It stays until the next `hold` (`reset` keeps it). Raises `InputError` on a wrong
        shape or a non-finite value.
        """
        self._held = as_vector(u0, self.nv, "u0").copy()

    def sync(self, tau: npt.ArrayLike) -> None:
        """The torque `(nv,)` [N·m] the joint received for the last command (mid-run).

        It replaces the last torque `commanded` recorded (none recorded yet: nothing to
        replace); the torque of `hold` stays. Raises `InputError` on a wrong shape or a
        non-finite value.
        """
        received = as_vector(tau, self.nv, "tau")
        if self._count:
            rows = self._history.shape[0]
            self._history[(self._next - 1) % rows] = received

    def commanded(self, u: npt.ArrayLike) -> None:
        """Record the torque `(nv,)` [N·m] commanded this period."""
        rows = self._history.shape[0]
        self._history[self._next] = as_vector(u, self.nv, "u")
        self._next = (self._next + 1) % rows
        self._count = min(self._count + 1, rows)


@jit
def _predict_into(
    q: np.ndarray,
    v: np.ndarray,
    a_model: np.ndarray,
    w: np.ndarray,
    T: float,
    vector_space: bool,
    dq: np.ndarray,
    q_out: np.ndarray,
    v_out: np.ndarray,
) -> None:
    """`a = FD + ŵ`, `dq = T v + ½ T² a`, `v⁺ = v + T a`, and `q⁺ = q + dq` on a vector space."""
    half_t2 = 0.5 * T * T
    for j in range(v.shape[0]):
        a = a_model[j] + w[j]
        dq[j] = T * v[j] + half_t2 * a
        v_out[j] = v[j] + T * a
    if vector_space:
        for j in range(q.shape[0]):
            q_out[j] = q[j] + dq[j]


@jit
def _correct(
    q_pred: np.ndarray,
    v_pred: np.ndarray,
    e: np.ndarray,
    gains: np.ndarray,
    T: float,
    vector_space: bool,
    q_out: np.ndarray,
    v_out: np.ndarray,
    w: np.ndarray,
) -> None:
    """`q̂ = q̂⁻ + l₁ e` (on a vector space), `v̂ = v̂⁻ + (l₂/T) e`, `ŵ += (l₃/T²) e`.

    `gains` is `(3, nv)`: the joint's own `(l₁, l₂, l₃)` in each column.
    """
    T2 = T * T
    for j in range(e.shape[0]):
        if vector_space:
            q_out[j] = q_pred[j] + gains[0, j] * e[j]
        v_out[j] = v_pred[j] + (gains[1, j] / T) * e[j]
        w[j] = w[j] + (gains[2, j] / T2) * e[j]
