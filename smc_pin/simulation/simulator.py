"""`simulate`: a controller against a plant with other parameters, at a real control rate.

The plant is any `Plant` (Pinocchio's forward dynamics by default, MuJoCo, PyBullet): it
integrates `M q̈ + C q̇ + g + u_τ = u` (eq. 15) with a step chosen from an error tolerance or
a fixed one. The controller is sampled at its own period and its torque held (zero-order hold)
over the plant steps in between. Between the two sits a `SensorModel`
(what the controller reads, when its torque lands) and, optionally, a `StateEstimator`.
`simulate` checks what it runs as a `SimulationSetup` (`smc_pin.simulation.setup`), then runs
the loop's stages (`_SimulationStages`) with `ControlCycle`.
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
from smc_pin.controllers import Controller, JointController, TaskController
from smc_pin.controllers.estimator import StateEstimator
from smc_pin.errors import InputError, SimulationError
from smc_pin.plants import INTEGRATORS, Friction, Plant
from smc_pin.robot import Robot
from smc_pin.sensing import ActuatorModel, MeasurementNoise, SensorModel
from smc_pin.sensing.actuator_model import Actuator
from smc_pin.sensing.sensor_model import Sensor
from smc_pin.simulation.loop import ControlCycle, CycleStages
from smc_pin.simulation.result import SimulationResult
from smc_pin.simulation.setup import Reference, SimulationSetup

__all__ = ["INTEGRATORS", "run_setup", "simulate"]


def simulate(
    plant: Robot | Plant | SimulationSetup,
    controller: Controller | None = None,
    reference: Reference | None = None,
    duration: float | None = None,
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

    Per control period `t_k`: the plant's true state passes the `sensor`, then the `estimator`
    if given; the controller steps on what comes out, against the reference at `t_k` (at
    `t_k + estimator.lead` with one that predicts); its torque enters the sensor's actuation
    pipeline, and what comes out passes the `actuator` (effort clip, lag, rate limit) and is
    held on the plant over `[t_k, t_k+1)`. The controller and the estimator are reset first.
    The arguments are checked as a `SimulationSetup`, which says what each one is.

    Args:
        plant: a `Plant`, a `Robot` (a `PinocchioPlant` of it is built), or a whole
            `SimulationSetup` (then nothing else is given).
        controller: a joint or task controller.
        reference: `t ↦ (q_d, v_d, a_d)`, or `t ↦ (x_d, ẋ_d, ẍ_d)` in task space.
        duration: simulated time [s].
        control_dt: the control period [s].
        plant_dt: with a `Robot`: a fixed step [s] that divides `control_dt`.
        integrator: with a `Robot`: `"rk4"` or `"semi_implicit_euler"`.
        q0: the start `(nq,)` (default: the joint reference at 0).
        v0: the start velocity `(nv,)` (default: zero).
        friction: with a `Robot`: the plant's friction (eq. 15).
        disturbance: with a `Robot`: `t ↦ d(t)` `(nv,)` [N·m] (eq. 15).
        noise: short for `sensor=SensorModel(noise=noise)`.
        sensor: what the controller reads and when its torque lands (default exact).
        estimator: between the sensor and the controller.
        actuator: the drive on the plant's side (it starts from the torque holding the arm).
        seed: of the measurement noise.
        progress: a progress bar when the run lasts more than two seconds of wall time.
        max_velocity: a joint speed above it [rad/s] is a divergence.
        info: free-form description stored in the result.

    Returns:
        The run sampled at the control period (`N = round(duration / control_dt) + 1`: `q`,
        `v` the plant's true state, `u[k]` the torque acting over `[t_k, t_k+1)`, `u_command[k]`
        the controller's own output, `eta[k]`, `sigma[k]` after the step at `t_k`); with an
        actuator, `info["actuator"]` holds the start torque and the periods it cut.

    Raises:
        ConfigurationError: anything `SimulationSetup` refuses.
        SimulationError: the state diverged (the message gives the time and the joint).

    Warns:
        UserWarning: once per joint, when the plant leaves that joint's position limits.
    """
    parts = (controller, reference, duration)
    if isinstance(plant, SimulationSetup) and parts == (None, None, None):
        return run_setup(plant)
    if isinstance(plant, SimulationSetup) or controller is None or reference is None:
        raise TypeError("simulate takes a SimulationSetup alone, or plant, controller, ...")
    if duration is None:
        raise TypeError("simulate needs the duration")
    setup = SimulationSetup.build(
        plant, controller, reference, duration, plant_dt=plant_dt, integrator=integrator,
        friction=friction, disturbance=disturbance, noise=noise, sensor=sensor,
        control_dt=control_dt, q0=q0, v0=v0, estimator=estimator, actuator=actuator,
        seed=seed, progress=progress, max_velocity=max_velocity, info=info,
    )  # fmt: skip
    return run_setup(setup)


def run_setup(setup: SimulationSetup) -> SimulationResult:
    """Run a checked `SimulationSetup` (what `simulate` does once it has one)."""
    engine, dt, n_steps = setup.plant, setup.control_dt, setup.n_steps
    q, v = setup.start_state()
    sense = setup.sensor.make(engine.robot, dt, setup.seed)
    setup.controller.reset()  # a run starts from the controller's initial state
    if setup.estimator is not None:
        setup.estimator.reset()
    rec = _records(setup)
    bar = progress_bar(
        total=n_steps, desc="simulating", unit="step", delay=2.0, disable=not setup.progress,
        leave=False,
    )  # fmt: skip
    engine.reset(q, v)
    drive, held = _start_hold(setup, sense, q, v)
    exact = setup.sensor.is_exact
    stages = _SimulationStages(setup, rec, (q, v), None if exact else sense, drive, bar)
    try:
        ControlCycle(stages).run()
        bar.update(n_steps - bar.n)
    finally:
        bar.close()
    h = engine.substeps(dt)[1]  # a step chosen from a tolerance is known after the run
    return SimulationResult(control_dt=dt, plant_dt=h, info=_described(setup, drive, held), **rec)


def _start_hold(
    setup: SimulationSetup, sense: Sensor, q: np.ndarray, v: np.ndarray
) -> tuple[Actuator | None, np.ndarray]:
    """The drive, started from the torque that holds the arm; the sensor and law told it.

    With an actuator, the drive, the sensor's pipeline, the controller and the estimator all
    start from the plant's bias torque at the start state (`ControlLoop.start_torque` starts
    a robot's the same way). Without one, nothing is held (zeros).
    """
    nv = setup.robot.nv
    if setup.actuator is None:
        return None, np.zeros(nv)
    held = setup.plant.bias_torque(q, v)
    drive = setup.actuator.make(nv, setup.control_dt)
    drive.reset(held)
    sense.reset(held)
    setup.controller.hold(held)
    if setup.estimator is not None:
        setup.estimator.hold(held)
    return drive, held


def _records(setup: SimulationSetup) -> dict[str, np.ndarray]:
    """The run's arrays, one row per sample (`N = n_steps + 1`)."""
    robot, controller, dt = setup.robot, setup.controller, setup.control_dt
    nq, nv, n = robot.nq, robot.nv, setup.n_steps + 1
    task = controller if isinstance(controller, TaskController) else None
    rec: dict[str, np.ndarray] = {"t": np.arange(n) * dt}
    for key, width in (("q", nq), ("v", nv), ("q_d", nq), ("v_d", nv), ("q_error", nv),
                       ("u", nv), ("u_command", nv), ("s", nv),
                       ("eta", controller.eta.shape[0]), ("sigma", 2),
                       ("x", 3 if task is not None else 0),
                       ("x_error", task.task_dim if task is not None else 0)):  # fmt: skip
        rec[key] = np.empty((n, width))
    if not isinstance(controller, JointController):
        for key in ("q_d", "v_d", "q_error"):
            rec[key].fill(np.nan)
    return rec


def _described(setup: SimulationSetup, drive: Actuator | None, held: np.ndarray) -> dict[str, Any]:
    """The result's `info`: the caller's, the integrator and plant, the sensor, the drive."""
    engine = setup.plant
    described = dict(setup.info, integrator=getattr(engine, "integrator", engine.engine))
    described.setdefault("plant", engine.engine)
    if not setup.sensor.is_exact:
        described.setdefault("sensor", _describe(setup.sensor))
    if drive is not None and setup.actuator is not None:
        activity = drive.activity
        described["actuator"] = dict(
            setup.actuator.describe(),
            held_torque=held.tolist(),
            periods=activity.periods,
            clipped=activity.clipped.tolist(),
            rate_limited=activity.rate_limited.tolist(),
        )
    return described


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
        setup: SimulationSetup,
        rec: dict[str, np.ndarray],
        start: tuple[np.ndarray, np.ndarray],
        sense: Sensor | None,
        drive: Actuator | None,
        bar: Any,
    ) -> None:
        engine, controller, robot = setup.plant, setup.controller, setup.robot
        self.engine, self.controller, self.reference = engine, controller, setup.reference
        self.robot, self.dt, self.n_steps = robot, setup.control_dt, setup.n_steps
        self.q, self.v = start
        self.sensor, self.estimator, self.drive = sense, setup.estimator, drive
        self.lead = 0.0 if setup.estimator is None else setup.estimator.lead
        self.max_velocity, self.bar = setup.max_velocity, bar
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
                stacklevel=6,  # check, apply, ControlCycle.run, run_setup, simulate, its caller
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
