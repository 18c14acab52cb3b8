"""`simulate`: a controller against a plant with other parameters, at a real control rate.

The plant is any `Plant` (Pinocchio's forward dynamics by default, MuJoCo, PyBullet): it
integrates `M q̈ + C q̇ + g + u_τ = u` (eq. 15) with a step chosen from an error tolerance or
a fixed one. The controller is sampled at its own period and its torque held (zero-order hold)
over the plant steps in between. Between the two sits a `SensorModel`
(what the controller reads, when its torque lands) and, optionally, a `StateEstimator`.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from smc_pin._jit import jit
from smc_pin._progress import progress_bar
from smc_pin._validation import as_vector, check_dt
from smc_pin.controllers import Controller, JointController, TaskController
from smc_pin.controllers.estimator import StateEstimator
from smc_pin.errors import ConfigurationError, InputError, SimulationError
from smc_pin.plants import INTEGRATORS, Friction, PinocchioPlant, Plant
from smc_pin.robot import Robot
from smc_pin.sensing import ActuatorModel, MeasurementNoise, SensorModel
from smc_pin.sensing.actuator_model import Actuator
from smc_pin.sensing.sensor_model import Sensor
from smc_pin.simulation.loop import ControlCycle, CycleStages
from smc_pin.simulation.result import SimulationResult

__all__ = ["INTEGRATORS", "simulate"]

Reference = Callable[[float], Sequence[Any]]


def simulate(
    plant: Robot | Plant,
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
    sensor: SensorModel | None = None,
    estimator: StateEstimator | None = None,
    actuator: ActuatorModel | None = None,
    seed: int = 0,
    progress: bool = True,
    max_velocity: float = 1e3,
    info: dict[str, Any] | None = None,
) -> SimulationResult:
    """Run `controller` on `plant` tracking `reference` for `duration` seconds.

    Per control period `t_k`: the plant's true state passes the `sensor` (quantization,
    velocity estimate, noise), then the `estimator` if given; the controller steps on what
    comes out, against the reference at `t_k` (at `t_k + estimator.lead` with an estimator that
    predicts); its torque enters the sensor's actuation pipeline, and the torque that comes out
    of it passes the `actuator` (effort clip, lag, rate limit, as the drive would apply it) and
    is held on the plant over `[t_k, t_k+1)`.

    Args:
        plant: the simulated arm: a `Plant` (`PinocchioPlant`, `MujocoPlant`,
            `PyBulletPlant`), or a `Robot`, for a `PinocchioPlant` of it built from
            `integrator`, `plant_dt`, `friction` and `disturbance`. Its parameters may differ
            from the controller's (payload, scaled masses), its structure may not.
        controller: a joint or task controller, called once per control period.
        reference: `t ↦ (q_d, v_d, a_d)` for a joint controller (e.g. a `JointTrajectory`), or
            `t ↦ (x_d, ẋ_d, ẍ_d)` for a Cartesian one (e.g. a `CartesianTrajectory`).
        duration: simulated time [s].
        control_dt: the control period [s] (torque held in between: zero-order hold).
        plant_dt: with a `Robot`: a fixed integration step [s] that divides `control_dt`;
            default: the plant chooses it from its error tolerance (`PinocchioPlant`).
        integrator: with a `Robot`: `"rk4"` or `"semi_implicit_euler"`.
        q0: initial configuration `(nq,)`; default the joint reference at t = 0 (required
            with a Cartesian controller).
        v0: initial velocity `(nv,)`; default zero.
        friction: with a `Robot`: viscous and Coulomb friction of the plant (eq. 15).
        disturbance: with a `Robot`: `t ↦ d(t)` `(nv,)` [N·m], an additive torque
            disturbance (eq. 15).
        noise: Gaussian noise on the measured q and v (short for
            `sensor=SensorModel(noise=noise)`).
        sensor: what the controller reads and when its torque lands; default exact.
        estimator: turns the sensor's output into the controller's input (reset first, as
            the controller is: every run starts from the initial estimates).
        actuator: the drive, on the plant's side: what it does to each torque that lands
            (`ActuatorModel`); default none. It starts from the torque that holds the arm at
            `q0` (the plant's `bias_torque(q0, v0)`), as a robot holds itself before the
            first command; the sensor's torque pipeline is filled with it and the controller
            (and the estimator) told it (`hold`), so that a rate-aware law starts from it;
            `info["actuator"]` holds that torque (`held_torque`) and counts the periods at
            which the clip and the rate limit acted (`clipped`, `rate_limited`).
        seed: seed of the measurement noise.
        progress: show a progress bar when the run lasts more than two seconds of wall time.
        max_velocity: a joint speed above this [rad/s] counts as divergence.
        info: free-form description stored in the result.

    Returns:
        The run sampled at the control period (`N = round(duration / control_dt) + 1` samples;
        `q`, `v` are the plant's true state, `u[k]` the torque that acts on the plant over
        `[t_k, t_k+1)` (the one commanded `delay_periods` earlier, as the actuator applied
        it), `u_command[k]` the controller's own output at `t_k`, `eta[k]` and `sigma[k]` the
        estimates after the step at `t_k`).

    Raises:
        ConfigurationError: mismatched sizes, a plant step that does not divide the control
            period, an unknown integrator, or plant options given with a `Plant`.
        SimulationError: the state diverged (NaN or a speed above `max_velocity`); the message
            gives the time and the joint.

    Warns:
        UserWarning: once per joint, when the plant leaves that joint's position limits.
    """
    if isinstance(plant, Plant):
        given = {
            "plant_dt": plant_dt is not None,
            "integrator": integrator != "rk4",
            "friction": friction is not None,
            "disturbance": disturbance is not None,
        }
        if any(given.values()):
            raise ConfigurationError(
                f"{[k for k, v in given.items() if v]} are options of the plant built from a "
                f"Robot; give them to the {type(plant).__name__} constructor instead"
            )
        engine = plant
    elif isinstance(plant, Robot):
        engine = PinocchioPlant(
            plant, integrator, plant_dt, friction=friction, disturbance=disturbance
        )
    else:
        raise ConfigurationError(f"plant must be a Robot or a Plant, got {type(plant).__name__}")
    robot = engine.robot
    if robot.nq != controller.nq or robot.nv != controller.nv:
        raise ConfigurationError(
            f"plant (nq={robot.nq}, nv={robot.nv}) and controller (nq={controller.nq}, "
            f"nv={controller.nv}) differ in size"
        )
    if noise is not None and sensor is not None:
        raise ConfigurationError("give noise or sensor (SensorModel(noise=...)), not both")
    sensing = SensorModel(noise=noise) if sensor is None and noise is not None else sensor
    sensing = SensorModel() if sensing is None else sensing
    if not isinstance(sensing, SensorModel):
        raise ConfigurationError(f"sensor must be a SensorModel, got {type(sensing).__name__}")
    if actuator is not None and not isinstance(actuator, ActuatorModel):
        raise ConfigurationError(
            f"actuator must be an ActuatorModel or None, got {type(actuator).__name__}"
        )
    if estimator is not None and (estimator.nq != robot.nq or estimator.nv != robot.nv):
        raise ConfigurationError(
            f"estimator (nq={estimator.nq}, nv={estimator.nv}) does not fit the plant "
            f"(nq={robot.nq}, nv={robot.nv})"
        )
    dt = check_dt(control_dt, "control_dt")
    engine.substeps(dt)  # a fixed step that does not divide the period fails here, not later
    n_steps = round(check_dt(duration, "duration") / dt)
    nq, nv = robot.nq, robot.nv
    if q0 is None and not isinstance(controller, JointController):
        raise ConfigurationError("q0 is required when the reference is not a joint reference")
    q = as_vector(reference(0.0)[0] if q0 is None else q0, nq, "q0").copy()
    v = np.zeros(nv) if v0 is None else as_vector(v0, nv, "v0").copy()
    sense = sensing.make(robot, dt, seed)
    exact = sensing.is_exact
    lead = 0.0
    controller.reset()  # a run starts from the controller's initial state (its estimator too)
    if estimator is not None:
        estimator.reset()
        lead = estimator.lead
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
        "u_command": np.empty((n, nv)),
        "s": np.empty((n, nv)),
        "eta": np.empty((n, m)),
        "sigma": np.empty((n, 2)),
        "x": np.empty((n, 3 if task_controller is not None else 0)),
        "x_error": np.empty((n, k_task)),
    }
    if not joint_space:
        for key in ("q_d", "v_d", "q_error"):
            rec[key].fill(np.nan)
    bar = progress_bar(
        total=n_steps, desc="simulating", unit="step", delay=2.0, disable=not progress, leave=False
    )
    engine.reset(q, v)
    drive = None
    held = np.zeros(nv)
    if actuator is not None:
        # the drive, the sensor's pipeline and the law all start from the torque holding the arm
        held = engine.bias_torque(q, v)
        drive = actuator.make(nv, dt)
        drive.reset(held)
        sense.reset(held)
        controller.hold(held)
        if estimator is not None and hasattr(estimator, "hold"):
            estimator.hold(held)
    stages = _SimulationStages(
        engine, controller, reference, rec, dt, n_steps, q, v,
        None if exact else sense, estimator, lead, drive, max_velocity, bar,
    )  # fmt: skip
    try:
        ControlCycle(stages).run()
        bar.update(n_steps - bar.n)
    finally:
        bar.close()
    described = dict(info or {}, integrator=getattr(engine, "integrator", engine.engine))
    described.setdefault("plant", engine.engine)
    if not exact:
        described.setdefault("sensor", _describe(sensing))
    if drive is not None:
        activity = drive.activity
        described["actuator"] = dict(
            actuator.describe() if actuator is not None else {},
            held_torque=held.tolist(),
            periods=activity.periods,
            clipped=activity.clipped.tolist(),
            rate_limited=activity.rate_limited.tolist(),
        )
    h = engine.substeps(dt)[1]  # a step chosen from a tolerance is known after the run
    return SimulationResult(control_dt=dt, plant_dt=h, info=described, **rec)


class _SimulationStages(CycleStages):
    """`simulate`'s stages (`smc_pin.simulation.loop`), paced by the plant.

    sensor: the plant's true state at `t_k`, stamped into row `k` of the log (the plant moves
    on from it), through the `Sensor`; estimator: the optional `StateEstimator`; controller:
    the law against the reference at `t_k` (`t_k + lead` with a predicting estimator), its
    output kept as `u_command`; actuator: the sensor's actuation delay, then the drive;
    plant: one control period of integration (none after the last sample), with the
    divergence and position-limit checks; log: the rest of row `k`.
    """

    def __init__(
        self,
        engine: Plant,
        controller: Controller,
        reference: Reference,
        rec: dict[str, np.ndarray],
        dt: float,
        n_steps: int,
        q: np.ndarray,
        v: np.ndarray,
        sense: Sensor | None,
        estimator: StateEstimator | None,
        lead: float,
        drive: Actuator | None,
        max_velocity: float,
        bar: Any,
    ) -> None:
        robot = engine.robot
        self.engine, self.controller, self.reference = engine, controller, reference
        self.robot, self.dt, self.n_steps = robot, dt, n_steps
        self.q, self.v = q, v
        self.sensor, self.estimator, self.lead, self.drive = sense, estimator, lead, drive
        self.max_velocity, self.bar = max_velocity, bar
        self.limits = _PositionLimits(robot)
        self.k = -1
        self.t = 0.0
        self.ref: Sequence[Any] = ()
        self.joint_space = isinstance(controller, JointController)
        self.task = controller if isinstance(controller, TaskController) else None
        self.vector_space = robot.vector_space
        self.nv = robot.nv
        self.r_q, self.r_v, self.r_qd, self.r_vd, self.r_qe = (
            rec[key] for key in ("q", "v", "q_d", "v_d", "q_error")
        )
        self.r_u, self.r_uc, self.r_s, self.r_eta, self.r_sigma, self.r_x, self.r_xe = (
            rec[key] for key in ("u", "u_command", "s", "eta", "sigma", "x", "x_error")
        )

    def sense(self) -> tuple[np.ndarray, np.ndarray] | None:
        k = self.k = self.k + 1
        if k > self.n_steps:
            return None
        self.t = k * self.dt
        q, v = self.q, self.v
        self.r_q[k], self.r_v[k] = q, v
        return (q, v) if self.sensor is None else self.sensor.measure(q, v)

    def estimate(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        estimator = self.estimator
        return (q, v) if estimator is None else estimator.update(q, v)

    def control(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        t, reference = self.t, self.reference
        ref = self.ref = reference(t)
        ref_ctrl = reference(t + self.lead) if self.lead else ref
        u = self.controller.step(q, v, ref_ctrl[0], ref_ctrl[1], ref_ctrl[2], self.dt)
        if self.estimator is not None:
            self.estimator.commanded(u)
        self.r_uc[self.k] = u
        return u

    def actuate(self, u: np.ndarray) -> np.ndarray:
        if self.sensor is not None:
            u = self.sensor.actuate(u)
        if self.drive is not None:
            bad = np.asarray(u, dtype=float)
            if bad.shape == (self.nv,) and not np.all(np.isfinite(bad)):
                _raise_bad_torque(self.robot, self.t, bad)
            u = self.drive.apply(u)
        return u

    def apply(self, tau: np.ndarray) -> None:
        if self.k == self.n_steps:
            return  # the last sample: nothing integrates past the duration
        engine, t, dt = self.engine, self.t, self.dt
        try:
            engine.advance(tau, dt)  # checks the torque before it moves anything
        except InputError:
            bad = np.asarray(tau, dtype=float)
            if bad.shape != (self.nv,) or np.all(np.isfinite(bad)):
                raise  # a wrong shape: the controller's error, as the plant words it
            _raise_bad_torque(self.robot, t, bad)
        q, v = self.q, self.v = engine.read()
        limits = self.limits
        # one compiled call for both checks; nonzero: a divergence or a joint newly out
        if _state_code(q, v, self.max_velocity, limits._index, limits._bounds, limits._warned):
            _check_divergence(self.robot, t + dt, q, v, self.max_velocity)
            limits.check(t + dt, q)
        if not self.k & 63:
            self.bar.update(64 if self.k else 0)

    def log(self, u: np.ndarray, tau: np.ndarray) -> None:
        k, ref, controller = self.k, self.ref, self.controller
        q = self.r_q[k]  # the true state at t_k (the plant has moved on)
        if self.joint_space:
            self.r_qd[k], self.r_vd[k] = ref[0], ref[1]
            if self.vector_space:
                np.subtract(q, ref[0], out=self.r_qe[k])
            else:
                self.r_qe[k] = pin.difference(self.robot.model, ref[0], q)
        task = self.task
        if task is not None:
            self.r_x[k] = task.frame_position(q)
            self.r_xe[k] = task.task_error_at(q, ref[0])
        self.r_u[k], self.r_s[k] = tau, controller.s
        self.r_eta[k], self.r_sigma[k] = controller.eta, controller.sigma


def _joint_of_velocity_index(robot: Robot, index: int) -> str:
    model = robot.model
    jid = next(
        j
        for j in range(1, model.njoints)
        if model.joints[j].idx_v <= index < model.joints[j].idx_v + model.joints[j].nv
    )
    return str(model.names[jid])


def _raise_bad_torque(robot: Robot, t: float, u: np.ndarray) -> None:
    """Raise `SimulationError`: the torque to apply at `t` is not finite."""
    j = int(np.flatnonzero(~np.isfinite(u))[0])
    raise SimulationError(
        f"simulation diverged at t = {t:.4f} s on joint {_joint_of_velocity_index(robot, j)!r} "
        f"(velocity index {j}): the torque to apply, {u[j]}, is not finite"
    )


def _describe(sensor: SensorModel) -> dict[str, Any]:
    """The sensor as JSON-friendly fields."""
    noise = sensor.noise
    return {
        "position_resolution": sensor.position_resolution,
        "velocity": sensor.velocity,
        "velocity_cutoff_hz": sensor.velocity_cutoff_hz,
        "noise": None
        if noise is None
        else {"q_std": np.asarray(noise.q_std).tolist(), "v_std": np.asarray(noise.v_std).tolist()},
        "delay_periods": int(sensor.delay_periods),
    }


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
                stacklevel=5,  # check, apply, ControlCycle.run, simulate, its caller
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
    raise SimulationError(
        f"simulation diverged at t = {t:.4f} s on joint {_joint_of_velocity_index(robot, joint)!r} "
        f"(velocity index {joint}): |v| = {abs(v[joint]):.3g} rad/s exceeds {limit:g} or is not "
        "finite"
    )


@jit
def _state_code(
    q: np.ndarray,
    v: np.ndarray,
    limit: float,
    index: np.ndarray,
    bounds: np.ndarray,
    warned: np.ndarray,
) -> int:
    """0: the state is fine and inside the limits warned about; 1: look closer (either check)."""
    if _first_bad(q, v, limit) >= 0 or _newly_outside(q, index, bounds, warned) >= 0:
        return 1
    return 0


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
