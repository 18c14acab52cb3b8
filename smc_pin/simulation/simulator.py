"""`simulate`: a controller against a plant with other parameters, at a real control rate.

The plant integrates `M q̈ + C q̇ + g + u_τ = u` (eq. 15) by forward dynamics (`pin.aba`) with a
fixed step, RK4 or semi-implicit Euler, `q` advanced by `pin.integrate` (continuous joints stay
on their circle). The controller is sampled at its own period and its torque held (zero-order
hold) over the plant steps in between; the default plant step is a tenth of the control period.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt
import pinocchio as pin
from tqdm import tqdm

from smc_pin._jit import jit
from smc_pin._validation import as_vector, check_dt
from smc_pin.controllers import Controller, JointController, TaskController
from smc_pin.errors import ConfigurationError, SimulationError
from smc_pin.robot import Robot
from smc_pin.simulation.result import SimulationResult
from smc_pin.simulation.uncertainties import Friction, MeasurementNoise

__all__ = ["INTEGRATORS", "simulate"]

INTEGRATORS = ("rk4", "semi_implicit_euler")

Reference = Callable[[float], Sequence[Any]]


class _Plant:
    """Forward dynamics of the plant with friction and disturbance, and one integration step.

    The stage arithmetic is compiled (`_stage`, `_rk4_combine`); the dynamics are `pin.aba`.
    """

    def __init__(
        self,
        robot: Robot,
        friction: Friction | None,
        disturbance: Callable[[float], npt.ArrayLike] | None,
    ) -> None:
        self.model = robot.model
        self.data = robot.model.createData()
        self.disturbance = disturbance
        nv = robot.nv
        self.nv = nv
        # one work array for the stage kernel, rows named by the _W_* constants
        self._work = np.zeros((_W_ROWS, nv))
        self._vel = self._work[_W_VEL : _W_VEL + 4]  # v1 = v, v2..v4
        self._dq = self._work[_W_DQ]
        self._tau = self._work[_W_TAU]
        # viscous and Coulomb coefficients, resolved once (acceleration runs 4× per RK4 step)
        self._has_friction = friction is not None
        if friction is not None:
            self._work[_W_VISCOUS], self._work[_W_COULOMB] = friction.coefficients(nv)
        self._q_stage = np.empty(robot.nq)
        self._no_acc = np.zeros(nv)
        self.vector_space = robot.vector_space  # q ⊕ dq = q + dq exactly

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
        vel, dq, q_stage, tau = self._vel, self._dq, self._q_stage, self._tau
        model, data, work = self.model, self.data, self._work
        has_friction, vector_space = self._has_friction, self.vector_space
        disturbance = self.disturbance
        a = self._no_acc  # the previous stage's q̈, stored by the next kernel call
        for i, c in ((0, 0.0), (1, 0.5 * h), (2, 0.5 * h), (3, h)):
            # a_{i-1} stored, v_i = v + c a_{i-1}, q_i = q ⊕ c v_{i-1}, tau = u − friction(v_i)
            _stage(q, v, u, a, work, q_stage, i, c, has_friction, vector_space)
            if not vector_space:
                q_stage[:] = pin.integrate(model, q, dq)
            if disturbance is not None:
                np.subtract(tau, disturbance(t + c), out=tau)
            a = pin.aba(model, data, q_stage, vel[i], tau)
        v_next = np.empty(self.nv)
        _rk4_combine(v, a, work, h, v_next)  # a4 stored, then the weighted sums
        return self._integrate_into(q, dq, np.empty_like(q)), v_next

    def semi_implicit_euler(
        self, t: float, q: np.ndarray, v: np.ndarray, u: np.ndarray, h: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """One semi-implicit Euler step: `v += h q̈`, then `q ← q ⊕ h v`."""
        v_next = v + h * self.acceleration(t, q, v, u)
        return self._integrate_into(q, h * v_next, np.empty_like(q)), v_next


# rows of the plant's work array
_W_ACC, _W_VEL, _W_DQ, _W_TAU, _W_VISCOUS, _W_COULOMB = 0, 4, 8, 9, 10, 11
_W_ROWS = 12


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
    q: np.ndarray,
    v: np.ndarray,
    u: np.ndarray,
    a_prev: np.ndarray,
    work: np.ndarray,
    q_stage: np.ndarray,
    i: int,
    c: float,
    has_friction: bool,
    vector_space: bool,
) -> None:
    """RK4 stage `i`: store `a_{i−1}`, then `v_i = v + c a_{i−1}`, `dq = c v_{i−1}`, the torque.

    `q_i = q + dq` on a vector space; `tau = u − (F_v v_i + F_c sgn(v_i))` (eq. 15).
    """
    vel, acc = work[_W_VEL : _W_VEL + 4], work[_W_ACC : _W_ACC + 4]
    dq = work[_W_DQ]
    for j in range(v.shape[0]):
        if i == 0:
            vel[0, j] = v[j]
            dq[j] = 0.0
        else:
            acc[i - 1, j] = a_prev[j]
            vel[i, j] = v[j] + c * a_prev[j]
            dq[j] = c * vel[i - 1, j]
    _net_torque(u, vel[i], work, has_friction, work[_W_TAU])
    if vector_space:
        for j in range(q.shape[0]):
            q_stage[j] = q[j] + dq[j]


@jit
def _rk4_combine(
    v: np.ndarray, a4: np.ndarray, work: np.ndarray, h: float, v_next: np.ndarray
) -> None:
    """`dq = h/6 (v1 + 2 v2 + 2 v3 + v4)`, `v_next = v + h/6 (a1 + 2 a2 + 2 a3 + a4)`."""
    vel, acc, dq = work[_W_VEL : _W_VEL + 4], work[_W_ACC : _W_ACC + 4], work[_W_DQ]
    w = h / 6.0
    for j in range(v.shape[0]):
        acc[3, j] = a4[j]
        dq[j] = w * (vel[0, j] + 2.0 * vel[1, j] + 2.0 * vel[2, j] + vel[3, j])
        v_next[j] = v[j] + w * (acc[0, j] + 2.0 * acc[1, j] + 2.0 * acc[2, j] + acc[3, j])


def simulate(
    plant: Robot,
    controller: Controller,
    reference: Reference,
    duration: float,
    *,
    control_dt: float = 1e-3,
    plant_dt: float | None = None,
    integrator: str = "rk4",
    q0: npt.ArrayLike | None = None,
    v0: npt.ArrayLike | None = None,
    friction: Friction | None = None,
    disturbance: Callable[[float], npt.ArrayLike] | None = None,
    noise: MeasurementNoise | None = None,
    seed: int = 0,
    progress: bool = True,
    max_velocity: float = 1e3,
    info: dict[str, Any] | None = None,
) -> SimulationResult:
    """Run `controller` on `plant` tracking `reference` for `duration` seconds.

    Args:
        plant: the simulated arm; its parameters may differ from the controller's (payload,
            scaled masses), its structure may not.
        controller: a joint controller, called once per control period.
        reference: `t ↦ (q_d, v_d, a_d)` for a joint controller (e.g. a `JointTrajectory`), or
            `t ↦ (x_d, ẋ_d, ẍ_d)` for a Cartesian one (e.g. a `CartesianTrajectory`).
        duration: simulated time [s].
        control_dt: the control period [s] (torque held in between: zero-order hold).
        plant_dt: the integration step [s]; default `control_dt / 10`. It must divide
            `control_dt`.
        integrator: `"rk4"` or `"semi_implicit_euler"`.
        q0: initial configuration `(nq,)`; default the joint reference at t = 0 (required
            with a Cartesian controller).
        v0: initial velocity `(nv,)`; default zero.
        friction: viscous and Coulomb friction of the plant (eq. 15).
        disturbance: `t ↦ d(t)` `(nv,)` [N·m], an additive torque disturbance (eq. 15).
        noise: Gaussian noise on the measured q and v given to the controller.
        seed: seed of the measurement noise.
        progress: show a progress bar when the run lasts more than two seconds of wall time.
        max_velocity: a joint speed above this [rad/s] counts as divergence.
        info: free-form description stored in the result.

    Returns:
        The run sampled at the control period (`N = round(duration / control_dt) + 1` samples;
        `u[k]` is the torque held over `[t_k, t_k+1)`, `eta[k]` and `sigma[k]` the estimates
        after the step at `t_k`).

    Raises:
        ConfigurationError: mismatched sizes, a plant step that does not divide the control
            period, or an unknown integrator.
        SimulationError: the state diverged (NaN or a speed above `max_velocity`); the message
            gives the time and the joint.

    Warns:
        UserWarning: once per joint, when the plant leaves that joint's position limits.
    """
    if plant.nq != controller.nq or plant.nv != controller.nv:
        raise ConfigurationError(
            f"plant (nq={plant.nq}, nv={plant.nv}) and controller (nq={controller.nq}, "
            f"nv={controller.nv}) differ in size"
        )
    if integrator not in INTEGRATORS:
        raise ConfigurationError(f"integrator must be one of {INTEGRATORS}, got {integrator!r}")
    dt = check_dt(control_dt, "control_dt")
    h = dt / 10.0 if plant_dt is None else check_dt(plant_dt, "plant_dt")
    n_sub = round(dt / h)
    if n_sub < 1 or abs(n_sub * h - dt) > 1e-9 * dt:
        raise ConfigurationError(f"plant_dt={h} must divide control_dt={dt}")
    h = dt / n_sub
    n_steps = round(check_dt(duration, "duration") / dt)
    nq, nv = plant.nq, plant.nv
    sim = _Plant(plant, friction, disturbance)
    advance = sim.rk4 if integrator == "rk4" else sim.semi_implicit_euler
    if q0 is None and not isinstance(controller, JointController):
        raise ConfigurationError("q0 is required when the reference is not a joint reference")
    q = as_vector(reference(0.0)[0] if q0 is None else q0, nq, "q0").copy()
    v = np.zeros(nv) if v0 is None else as_vector(v0, nv, "v0").copy()
    rng = np.random.default_rng(seed)
    q_std = v_std = None
    if noise is not None:
        q_std = np.broadcast_to(np.asarray(noise.q_std, dtype=float), (nv,))
        v_std = np.broadcast_to(np.asarray(noise.v_std, dtype=float), (nv,))
    m = controller.eta.shape[0]
    n = n_steps + 1
    joint_space = isinstance(controller, JointController)
    task_controller = controller if isinstance(controller, TaskController) else None
    k_task = task_controller.task_dim if task_controller is not None else 0
    rec: dict[str, np.ndarray] = {
        "t": np.arange(n) * dt,
        "q": np.empty((n, nq)),
        "v": np.empty((n, nv)),
        "q_d": np.empty((n, nq)),
        "v_d": np.empty((n, nv)),
        "q_error": np.empty((n, nv)),
        "u": np.empty((n, nv)),
        "s": np.empty((n, nv)),
        "eta": np.empty((n, m)),
        "sigma": np.empty((n, 2)),
        "x": np.empty((n, 3 if task_controller is not None else 0)),
        "x_error": np.empty((n, k_task)),
    }
    if not joint_space:
        for key in ("q_d", "v_d", "q_error"):
            rec[key].fill(np.nan)
    limits = _PositionLimits(plant)
    bar = tqdm(
        total=n_steps, desc="simulating", unit="step", delay=2.0, disable=not progress, leave=False
    )
    r_q, r_v, r_qd, r_vd, r_qe = rec["q"], rec["v"], rec["q_d"], rec["v_d"], rec["q_error"]
    r_u, r_s, r_eta, r_sigma, r_x, r_xe = (
        rec[key] for key in ("u", "s", "eta", "sigma", "x", "x_error")
    )
    vector_space = sim.vector_space
    try:
        for k in range(n):
            t = k * dt
            ref = reference(t)
            q_meas, v_meas = q, v
            if q_std is not None and v_std is not None:
                q_meas = np.asarray(pin.integrate(plant.model, q, rng.normal(0.0, 1.0, nv) * q_std))
                v_meas = v + rng.normal(0.0, 1.0, nv) * v_std
            u = controller.step(q_meas, v_meas, ref[0], ref[1], ref[2], dt)
            r_q[k], r_v[k] = q, v
            if joint_space:
                r_qd[k], r_vd[k] = ref[0], ref[1]
                if vector_space:
                    np.subtract(q, ref[0], out=r_qe[k])
                else:
                    r_qe[k] = pin.difference(plant.model, ref[0], q)
            if task_controller is not None:
                r_x[k] = task_controller.frame_position(q)
                r_xe[k] = task_controller.task_error_at(q, ref[0])
            r_u[k], r_s[k] = u, controller.s
            r_eta[k], r_sigma[k] = controller.eta, controller.sigma
            if k == n_steps:
                break
            for j in range(n_sub):
                q, v = advance(t + j * h, q, v, u, h)
            _check_divergence(plant, t + dt, q, v, max_velocity)
            limits.check(t + dt, q)
            bar.update(1)
    finally:
        bar.close()
    return SimulationResult(
        control_dt=dt, plant_dt=h, info=dict(info or {}, integrator=integrator), **rec
    )


class _PositionLimits:
    """Warns once per joint when the plant leaves a joint's position limits."""

    def __init__(self, robot: Robot) -> None:
        model = robot.model
        names, index, lower, upper = [], [], [], []
        for jid in range(1, model.njoints):
            joint = model.joints[jid]
            lo, hi = model.lowerPositionLimit[joint.idx_q], model.upperPositionLimit[joint.idx_q]
            if joint.nq == 1 and np.isfinite(lo) and np.isfinite(hi) and lo < hi:
                names.append(str(model.names[jid]))
                index.append(joint.idx_q)
                lower.append(float(lo))
                upper.append(float(hi))
        self._names = names
        self._index = np.array(index, dtype=np.int64)
        self._bounds = np.array([lower, upper], dtype=float).reshape(2, len(names))
        self._warned = np.zeros(len(names), dtype=np.bool_)

    def check(self, t: float, q: np.ndarray) -> None:
        while (k := _newly_outside(q, self._index, self._bounds, self._warned)) >= 0:
            self._warned[k] = True
            iq, (lo, hi) = self._index[k], self._bounds[:, k]
            warnings.warn(
                f"joint {self._names[k]!r} left its position limits [{lo:.4g}, {hi:.4g}] at "
                f"t = {t:.4f} s (q = {q[iq]:.4g}); warned once per joint",
                stacklevel=3,
            )


@jit
def _newly_outside(q: np.ndarray, index: np.ndarray, bounds: np.ndarray, warned: np.ndarray) -> int:
    """The first limited joint outside `[lower, upper]` not warned about yet, or −1."""
    for k in range(index.shape[0]):
        x = q[index[k]]
        if not warned[k] and not bounds[0, k] <= x <= bounds[1, k]:
            return k
    return -1


def _check_divergence(robot: Robot, t: float, q: np.ndarray, v: np.ndarray, limit: float) -> None:
    """Raise `SimulationError` naming the time and joint if the state is not finite or too fast."""
    joint = _first_bad(q, v, limit)
    if joint < 0:
        return
    model = robot.model
    jid = next(
        j
        for j in range(1, model.njoints)
        if model.joints[j].idx_v <= joint < model.joints[j].idx_v + model.joints[j].nv
    )
    raise SimulationError(
        f"simulation diverged at t = {t:.4f} s on joint {str(model.names[jid])!r} (velocity "
        f"index {joint}): |v| = {abs(v[joint]):.3g} rad/s exceeds {limit:g} or is not finite"
    )


@jit
def _first_bad(q: np.ndarray, v: np.ndarray, limit: float) -> int:
    """The first velocity index whose speed is not finite or exceeds `limit`.

    0 if only `q` is not finite; −1 if the state is fine.
    """
    for j in range(v.shape[0]):
        if not abs(v[j]) <= limit:  # NaN fails too
            return j
    for x in q:
        if not np.isfinite(x):
            return 0
    return -1
