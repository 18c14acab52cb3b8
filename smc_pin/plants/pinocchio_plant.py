"""`PinocchioPlant`: the arm integrated by Pinocchio's forward dynamics (`pin.aba`).

The plant integrates `M q̈ + C q̇ + g + u_τ = u` (eq. 15), RK4 or semi-implicit Euler, with a
step chosen from an error tolerance (the default with RK4: `Plant`'s step doubling) or a fixed
one, `q` advanced by `pin.integrate` (continuous joints stay on their circle). An RK4 step
runs in the plant's work arrays: per stage one compiled call (`_stage`) and one `pin.aba`, then
the weighted sums (`_rk4_combine`); a period of `n` steps copies its state in and out once.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from smc_pin._jit import jit
from smc_pin.errors import ConfigurationError
from smc_pin.plants.base import DEFAULT_TOLERANCE, Plant
from smc_pin.plants.friction import Friction
from smc_pin.robot import Robot

__all__ = ["INTEGRATORS", "PinocchioPlant"]

INTEGRATORS = ("rk4", "semi_implicit_euler")


class PinocchioPlant(Plant):
    """The arm integrated by `pin.aba`: smc_pin's own plant, the default.

    Args:
        robot: the plant's model (its true parameters: payload, scaled masses, armature).
        integrator: `"rk4"` or `"semi_implicit_euler"`.
        dt: a fixed integration step [s] (`1e-4` at 1 kHz control is the former default, a
            tenth of the period); default: chosen from `tolerance` with RK4, a tenth of the
            control period with semi-implicit Euler (Bullet's integrator, compared at its step).
        tolerance: the error per control period [rad] the step is chosen from by step
            doubling (`Plant`); default `DEFAULT_TOLERANCE` with RK4 when `dt` is not given.
        friction: viscous and Coulomb joint friction (eq. 15), unknown to the controller.
        disturbance: `t ↦ d(t)` `(nv,)` [N·m], an additive torque disturbance (eq. 15).

    Raises:
        ConfigurationError: an unknown integrator or a bad friction coefficient.
    """

    engine = "pinocchio"

    def __init__(
        self,
        robot: Robot,
        integrator: str = "rk4",
        dt: float | None = None,
        *,
        tolerance: float | None = None,
        friction: Friction | None = None,
        disturbance: Callable[[float], npt.ArrayLike] | None = None,
    ) -> None:
        if dt is None and tolerance is None and integrator == "rk4":
            tolerance = DEFAULT_TOLERANCE
        super().__init__(robot, dt, tolerance)
        if integrator not in INTEGRATORS:
            raise ConfigurationError(f"integrator must be one of {INTEGRATORS}, got {integrator!r}")
        self.integrator = integrator
        self.order = 4 if integrator == "rk4" else 1
        self.model = robot.model
        self.data = robot.model.createData()
        self.disturbance = disturbance
        self.friction = friction
        nv = robot.nv
        # one work array for the RK4 kernels, rows named by the _W_* constants; q-sized rows
        # (the step's start and the stage's configuration) in a second one
        self._work = np.zeros((_W_ROWS, nv))
        self._qw = np.zeros((2, robot.nq))
        self._vel = [self._work[_W_VEL + i] for i in range(4)]  # v1 = v, v2..v4
        self._dq, self._tau, self._u = self._work[_W_DQ], self._work[_W_TAU], self._work[_W_U]
        self._q_start, self._q_stage = self._qw[0], self._qw[1]
        # viscous and Coulomb coefficients, resolved once (acceleration runs 4× per RK4 step)
        self._has_friction = friction is not None
        if friction is not None:
            friction.check_engine(self.engine)
            self._work[_W_VISCOUS], self._work[_W_COULOMB] = friction.coefficients(nv)
        self._no_acc = np.zeros(nv)
        self.vector_space = robot.vector_space  # q ⊕ dq = q + dq exactly
        self._flags = (_FRICTION if self._has_friction else 0) | (
            _VECTOR_SPACE if self.vector_space else 0
        )
        self._q = robot.neutral()
        self._v = np.zeros(nv)

    @property
    def q(self) -> np.ndarray:
        """The true configuration `(nq,)` (a copy)."""
        return self._q.copy()

    @property
    def v(self) -> np.ndarray:
        """The true velocity `(nv,)` [rad/s] (a copy)."""
        return self._v.copy()

    def mass_matrix(self, q: npt.ArrayLike) -> np.ndarray:
        """`M(q)` `(nv, nv)` [kg·m²] (`pin.crba`, both triangles)."""
        M = np.asarray(pin.crba(self.model, self.data, self.robot.check_configuration(q)))
        full: np.ndarray = np.triu(M) + np.triu(M, 1).T
        return full

    def bias_torque(self, q: npt.ArrayLike, v: npt.ArrayLike | None = None) -> np.ndarray:
        """`C(q, v) v + g(q)` `(nv,)` [N·m] (`pin.rnea` with zero acceleration)."""
        va = np.zeros(self.nv) if v is None else np.asarray(v, dtype=float)
        zero = np.zeros(self.nv)
        return np.array(
            pin.rnea(self.model, self.data, self.robot.check_configuration(q), va, zero)
        )

    def read(self) -> tuple[np.ndarray, np.ndarray]:
        """The true `(q, v)` without a copy (each step makes new arrays; do not modify them)."""
        return self._q, self._v

    def _set_state(self, q: np.ndarray, v: np.ndarray) -> None:
        self._q, self._v = q.copy(), v.copy()

    def _snapshot(self) -> object:
        return self._q, self._v  # each step makes new arrays: these stay as they are

    def _restore(self, snapshot: object) -> None:
        self._q, self._v = snapshot  # type: ignore[misc]

    def _advance(self, u: np.ndarray, n: int, h: float) -> None:
        if self.integrator != "rk4":
            q, v, t = self._q, self._v, self._t
            for j in range(n):
                q, v = self.semi_implicit_euler(t + j * h, q, v, u, h)
            self._q, self._v = q, v
            return
        self._u[:], self._vel[0][:], self._q_start[:] = u, self._v, self._q
        for j in range(n):
            self._rk4_in_place(self._t + j * h, h)
        self._q, self._v = self._q_start.copy(), self._vel[0].copy()

    def _rk4_in_place(self, t: float, h: float) -> None:
        """One RK4 step of `h` [s] from the work arrays' `(q, v)` under their torque, in place.

        Per stage one kernel call (the previous stage's q̈ stored, this stage's velocity,
        configuration and torque) and one `pin.aba`; then the weighted sums, which leave
        `(q_next, v_next)` where the step started.
        """
        model, data, work, qw, flags = self.model, self.data, self._work, self._qw, self._flags
        vel, tau, q_stage = self._vel, self._tau, self._q_stage
        vector_space, disturbance = self.vector_space, self.disturbance
        a = self._no_acc  # the previous stage's q̈, stored by the next kernel call
        for i, c in ((0, 0.0), (1, 0.5 * h), (2, 0.5 * h), (3, h)):
            # a_{i-1} stored, v_i = v + c a_{i-1}, q_i = q ⊕ c v_{i-1}, tau = u − friction(v_i)
            _stage(a, work, qw, i, c, flags)
            if not vector_space:
                q_stage[:] = pin.integrate(model, self._q_start, self._dq)
            if disturbance is not None:
                np.subtract(tau, disturbance(t + c), out=tau)
            a = pin.aba(model, data, q_stage, vel[i], tau)
        _rk4_combine(a, work, qw, h, flags)  # a4 stored, the weighted sums, the step taken
        if not vector_space:
            self._q_start[:] = pin.integrate(model, self._q_start, self._dq)

    def _acceleration_into(
        self, t: float, q: np.ndarray, v: np.ndarray, u: np.ndarray, out: np.ndarray
    ) -> None:
        """q̈ `(nv,)` [rad/s²] under torque `u`, less friction and disturbance (eq. 15)."""
        tau = self._tau
        _net_torque(u, v, self._work, self._has_friction, tau)
        if self.disturbance is not None:
            np.subtract(tau, self.disturbance(t), out=tau)
        out[:] = pin.aba(self.model, self.data, q, v, tau)

    def acceleration(self, t: float, q: np.ndarray, v: np.ndarray, u: np.ndarray) -> np.ndarray:
        """q̈ `(nv,)` [rad/s²] under torque `u`, less friction and disturbance (eq. 15)."""
        out = np.empty(self.nv)
        self._acceleration_into(t, q, v, u, out)
        return out

    def _integrate_into(self, q: np.ndarray, dq: np.ndarray, out: np.ndarray) -> np.ndarray:
        """`q ⊕ dq` into `out` (`pin.integrate` unless every joint is a vector space)."""
        if self.vector_space:
            np.add(q, dq, out=out)
        else:
            out[:] = pin.integrate(self.model, q, dq)
        return out

    def rk4(
        self, t: float, q: np.ndarray, v: np.ndarray, u: np.ndarray, h: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """One RK4 step of `h` [s] on (q, v), `q` through `pin.integrate`; new arrays."""
        self._u[:], self._vel[0][:], self._q_start[:] = u, v, q
        self._rk4_in_place(t, h)
        return self._q_start.copy(), self._vel[0].copy()

    def semi_implicit_euler(
        self, t: float, q: np.ndarray, v: np.ndarray, u: np.ndarray, h: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """One semi-implicit Euler step: `v += h q̈`, then `q ← q ⊕ h v`."""
        v_next = v + h * self.acceleration(t, q, v, u)
        return self._integrate_into(q, h * v_next, np.empty_like(q)), v_next


# rows of the plant's work array
_W_ACC, _W_VEL, _W_DQ, _W_TAU, _W_VISCOUS, _W_COULOMB, _W_U = 0, 4, 8, 9, 10, 11, 12
_W_ROWS = 13
# the kernels' flags
_FRICTION, _VECTOR_SPACE = 1, 2


@jit
def _net_torque(
    u: np.ndarray, v: np.ndarray, work: np.ndarray, has_friction: bool, out: np.ndarray
) -> None:
    """`u − (F_v q̇ + F_c sgn(q̇))` (eq. 15) into `out`."""
    for j in range(u.shape[0]):
        out[j] = u[j]
        if has_friction:
            out[j] -= work[_W_VISCOUS, j] * v[j] + work[_W_COULOMB, j] * np.sign(v[j])


@jit
def _stage(
    a_prev: np.ndarray, work: np.ndarray, qw: np.ndarray, i: int, c: float, flags: int
) -> None:
    """RK4 stage `i`: store `a_{i−1}`, then `v_i = v + c a_{i−1}`, `dq = c v_{i−1}`, the torque.

    `v = v_1` is the work array's first velocity row and `q` the first row of `qw`; on a vector
    space `q_i = q + dq` into the second; `tau = u − (F_v v_i + F_c sgn(v_i))` (eq. 15).
    """
    vel, acc = work[_W_VEL : _W_VEL + 4], work[_W_ACC : _W_ACC + 4]
    dq, v = work[_W_DQ], work[_W_VEL]
    for j in range(v.shape[0]):
        if i == 0:
            dq[j] = 0.0
        else:
            acc[i - 1, j] = a_prev[j]
            vel[i, j] = v[j] + c * a_prev[j]
            dq[j] = c * vel[i - 1, j]
    _net_torque(work[_W_U], vel[i], work, flags & _FRICTION != 0, work[_W_TAU])
    if flags & _VECTOR_SPACE:
        for j in range(qw.shape[1]):
            qw[1, j] = qw[0, j] + dq[j]


@jit
def _rk4_combine(a4: np.ndarray, work: np.ndarray, qw: np.ndarray, h: float, flags: int) -> None:
    """`dq = h/6 (v1 + 2 v2 + 2 v3 + v4)`, `v ← v + h/6 (a1 + 2 a2 + 2 a3 + a4)`, `q ← q + dq`.

    `v` is the first velocity row (it becomes `v_next`); `q ← q + dq` on a vector space only.
    """
    vel, acc, dq = work[_W_VEL : _W_VEL + 4], work[_W_ACC : _W_ACC + 4], work[_W_DQ]
    w = h / 6.0
    for j in range(a4.shape[0]):
        acc[3, j] = a4[j]
        dq[j] = w * (vel[0, j] + 2.0 * vel[1, j] + 2.0 * vel[2, j] + vel[3, j])
        vel[0, j] = vel[0, j] + w * (acc[0, j] + 2.0 * acc[1, j] + 2.0 * acc[2, j] + acc[3, j])
    if flags & _VECTOR_SPACE:
        for j in range(qw.shape[1]):
            qw[0, j] = qw[0, j] + dq[j]
