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
    """Forward dynamics of the plant with friction and disturbance, and one integration step."""

    def __init__(
        self,
        robot: Robot,
        friction: Friction | None,
        disturbance: Callable[[float], npt.ArrayLike] | None,
    ) -> None:
        self.model = robot.model
        self.data = robot.model.createData()
        self.disturbance = disturbance
        self._viscous = self._coulomb = None
        if friction is not None:  # resolved once: acceleration runs four times per RK4 step
            self._viscous, self._coulomb = friction.coefficients(robot.nv)
        self.nv = robot.nv
        self._tau = np.empty(robot.nv)
        self.vector_space = robot.vector_space  # q ⊕ dq = q + dq exactly

    def acceleration(self, t: float, q: np.ndarray, v: np.ndarray, u: np.ndarray) -> np.ndarray:
        """q̈ `(nv,)` [rad/s²] under torque `u`, less friction and disturbance (eq. 15)."""
        tau = self._tau
        tau[:] = u
        if self._viscous is not None and self._coulomb is not None:
            tau -= self._viscous * v + self._coulomb * np.sign(v)
        if self.disturbance is not None:
            tau -= np.asarray(self.disturbance(t), dtype=float)
        return np.array(pin.aba(self.model, self.data, q, v, tau))

    def integrate(self, q: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """`q ⊕ dq`: `pin.integrate`, or a plain sum when every joint is a vector space."""
        if self.vector_space:
            return np.asarray(q + dq)
        return np.asarray(pin.integrate(self.model, q, dq))

    def rk4(
        self, t: float, q: np.ndarray, v: np.ndarray, u: np.ndarray, h: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """One RK4 step of `h` [s] on (q, v), `q` through `pin.integrate`."""
        a1 = self.acceleration(t, q, v, u)
        v2 = v + 0.5 * h * a1
        a2 = self.acceleration(t + 0.5 * h, self.integrate(q, 0.5 * h * v), v2, u)
        v3 = v + 0.5 * h * a2
        a3 = self.acceleration(t + 0.5 * h, self.integrate(q, 0.5 * h * v2), v3, u)
        v4 = v + h * a3
        a4 = self.acceleration(t + h, self.integrate(q, h * v3), v4, u)
        q_next = self.integrate(q, (h / 6.0) * (v + 2.0 * v2 + 2.0 * v3 + v4))
        v_next = v + (h / 6.0) * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
        return q_next, v_next

    def semi_implicit_euler(
        self, t: float, q: np.ndarray, v: np.ndarray, u: np.ndarray, h: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """One semi-implicit Euler step: `v += h q̈`, then `q ← q ⊕ h v`."""
        v_next = v + h * self.acceleration(t, q, v, u)
        return self.integrate(q, h * v_next), v_next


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
    try:
        for k in range(n):
            t = k * dt
            ref = reference(t)
            q_meas, v_meas = q, v
            if q_std is not None and v_std is not None:
                q_meas = np.asarray(pin.integrate(plant.model, q, rng.normal(0.0, 1.0, nv) * q_std))
                v_meas = v + rng.normal(0.0, 1.0, nv) * v_std
            u = controller.step(q_meas, v_meas, ref[0], ref[1], ref[2], dt)
            rec["q"][k], rec["v"][k] = q, v
            if joint_space:
                rec["q_d"][k], rec["v_d"][k] = ref[0], ref[1]
                rec["q_error"][k] = pin.difference(plant.model, ref[0], q)
            if task_controller is not None:
                rec["x"][k] = task_controller.frame_position(q)
                rec["x_error"][k] = task_controller.task_error_at(q, ref[0])
            rec["u"][k], rec["s"][k] = u, controller.s
            rec["eta"][k], rec["sigma"][k] = controller.eta, controller.sigma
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
        self._joints = []
        for jid in range(1, model.njoints):
            joint = model.joints[jid]
            lo, hi = model.lowerPositionLimit[joint.idx_q], model.upperPositionLimit[joint.idx_q]
            if joint.nq == 1 and np.isfinite(lo) and np.isfinite(hi) and lo < hi:
                self._joints.append((str(model.names[jid]), joint.idx_q, float(lo), float(hi)))
        self._warned: set[str] = set()

    def check(self, t: float, q: np.ndarray) -> None:
        for name, iq, lo, hi in self._joints:
            if name not in self._warned and not lo <= q[iq] <= hi:
                self._warned.add(name)
                warnings.warn(
                    f"joint {name!r} left its position limits [{lo:.4g}, {hi:.4g}] at "
                    f"t = {t:.4f} s (q = {q[iq]:.4g}); warned once per joint",
                    stacklevel=3,
                )


def _check_divergence(robot: Robot, t: float, q: np.ndarray, v: np.ndarray, limit: float) -> None:
    """Raise `SimulationError` naming the time and joint if the state is not finite or too fast."""
    fastest = float(np.max(np.abs(v)))
    if fastest < limit and q.dot(np.zeros_like(q)) == 0.0:  # NaN fails both comparisons
        return
    bad = ~np.isfinite(v) | (np.abs(v) > limit)
    joint = int(np.flatnonzero(bad)[0]) if np.any(bad) else 0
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
