"""Record an excitation through the robot loop and identify: what `smc-pin identify` runs.

The excitation is tracked by `JointSMC.auto` (built as `smc-pin run` builds it) through the same
`ControlLoop` as any run, pre-flight included; a `RecordingInterface` around the robot keeps
what it reports at each tick: the measured state and the measured joint torque
(`JointState.tau`: Franka's `tau_J`; a simulated arm's torque on its joints, to which white
noise of `torque_noise` [N·m] is added, as a torque sensor would).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from types import TracebackType
from typing import Any, NamedTuple

import numpy as np
import numpy.typing as npt

from smc_pin.errors import InputError
from smc_pin.hardware import ControlLoop, JointState, RobotInterface, SafetyLimits
from smc_pin.identification.excitation import FourierTrajectory
from smc_pin.identification.identification import (
    DEFAULT_CUTOFF,
    _filtered_system,
    identification_regressor,
    relative_error,
    trim_for,
)
from smc_pin.regressor import BaseParameters
from smc_pin.robot import Robot
from smc_pin.sensing import ActuatorModel, SensorModel

__all__ = ["Recording", "RecordingInterface", "nominal_prediction_error", "record", "uniform"]


class Recording(NamedTuple):
    """What the robot reported at each tick of a run.

    Attributes:
        t: `(N,)` [s]; q: `(N, nq)` [rad]; v: `(N, nv)` [rad/s]; tau: the measured joint
            torque `(N, nv)` [N·m].
    """

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    tau: np.ndarray

    def save(self, path: str) -> None:
        """Write the recording as `.npz` (t, q, v, tau)."""
        np.savez_compressed(path, t=self.t, q=self.q, v=self.v, tau=self.tau)


class RecordingInterface:
    """A `RobotInterface` that passes everything through and keeps each `read()`'s state.

    Args:
        inner: the robot.
        torque_noise: the std of white noise added to the recorded torque [N·m] (a
            simulated torque sensor; 0 on a real robot).
        seed: the noise's seed.
    """

    def __init__(self, inner: RobotInterface, torque_noise: float = 0.0, seed: int = 0) -> None:
        self.inner = inner
        self.control_period = inner.control_period
        self.compensates_gravity = inner.compensates_gravity
        self.torque_rate_limit = inner.torque_rate_limit
        self.torque_noise = float(torque_noise)
        self._rng = np.random.default_rng(seed)
        self.states: list[JointState] = []

    def start_state(self) -> JointState:
        """The robot's, passed through."""
        return self.inner.start_state()

    def read(self) -> JointState:
        """The robot's next state, kept."""
        state = self.inner.read()
        self.states.append(state)
        return state

    def sensor_model(self) -> SensorModel:
        """The robot's, passed through."""
        return self.inner.sensor_model()

    def actuator_model(self) -> ActuatorModel:
        """The robot's, passed through."""
        return self.inner.actuator_model()

    @property
    def held_torque(self) -> Callable[[], np.ndarray]:
        """The robot's `held_torque` where it has one (`SimInterface`), for `ControlLoop`.

        Raises:
            AttributeError: the robot has none (the loop then falls back as for the robot).
        """
        held: Callable[[], np.ndarray] = getattr(self.inner, "held_torque")  # noqa: B009
        return held

    def write(self, tau: npt.ArrayLike) -> None:
        """Passed through."""
        self.inner.write(tau)

    def stop(self) -> None:
        """Passed through."""
        self.inner.stop()

    def __enter__(self) -> RecordingInterface:
        self.inner.__enter__()
        self.states = []
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.inner.__exit__(exc_type, exc, tb)

    def recording(self) -> Recording:
        """The states read so far, one per control period.

        Ticks without a torque reading are dropped; ticks the loop missed (a robot's time
        stamps two periods apart) are filled by linear interpolation, so that the samples are
        uniformly spaced, as `identify` needs.

        Raises:
            InputError: the robot reports no joint torque.
        """
        states = [s for s in self.states if s.tau is not None]
        if len(states) < 2:
            raise InputError("the robot reported no joint torque (JointState.tau): cannot identify")
        t = np.array([s.t for s in states]) - states[0].t
        q, v = np.array([s.q for s in states]), np.array([s.v for s in states])
        tau = np.array([s.tau for s in states])
        if self.torque_noise > 0:
            tau = tau + self.torque_noise * self._rng.standard_normal(tau.shape)
        return uniform(Recording(t, q, v, tau), self.control_period)


def uniform(rec: Recording, period: float) -> Recording:
    """`rec` on the uniform grid of `period` [s] (missed ticks interpolated linearly)."""
    keep = np.concatenate([[True], np.diff(rec.t) > 0.5 * period])  # repeated stamps out
    t = rec.t[keep]
    grid = t[0] + period * np.arange(round((t[-1] - t[0]) / period) + 1)
    if grid.size == t.size and np.allclose(grid, t, atol=1e-3 * period):
        return Recording(t, rec.q[keep], rec.v[keep], rec.tau[keep])

    def on_grid(x: np.ndarray) -> np.ndarray:
        x = x[keep]
        return np.stack([np.interp(grid, t, x[:, j]) for j in range(x.shape[1])], axis=1)

    return Recording(grid, on_grid(rec.q), on_grid(rec.v), on_grid(rec.tau))


def record(
    interface: RobotInterface,
    robot: Robot,
    trajectory: FourierTrajectory,
    *,
    torque_noise: float = 0.0,
    limits: SafetyLimits | None = None,
    realtime_setup: bool = False,
    progress: bool = False,
    seed: int = 0,
) -> tuple[Recording, Any]:
    """Track `trajectory` on `interface` with `JointSMC.auto` through `ControlLoop`; record.

    Returns:
        The recording (the tracking part, from the first tick) and the `LoopRun`.
    """
    from smc_pin.controllers import JointSMC

    rec = RecordingInterface(interface, torque_noise, seed)
    controller = JointSMC.auto(
        robot, interface.control_period, q_ref=trajectory.q0,
        sensor=interface.sensor_model(), actuator=interface.actuator_model(),
    )  # fmt: skip
    loop = ControlLoop(
        rec, controller, trajectory, trajectory.duration, safety=limits, soft_start=0.5,
        stop_time=0.0, hold_time=0.3, realtime_setup=realtime_setup, progress=progress,
        info={"robot": robot.name, "controller": "JointSMC.auto", "trajectory": "excitation"},
    )  # fmt: skip
    run = loop.run()
    if run.stop.kind != "completed":
        raise InputError(
            f"the excitation run did not complete: {run.stop.kind} ({run.stop.reason})"
        )
    return rec.recording(), run


def nominal_prediction_error(
    robot: Robot, t: npt.ArrayLike, q: npt.ArrayLike, tau: npt.ArrayLike, v: npt.ArrayLike | None
) -> np.ndarray:
    """`RMS(τ̂ − τ)/RMS(τ)` per joint of the URDF's own model (no extras) on a recording."""
    reg = identification_regressor(robot, ())
    n = reg.n_params
    every = BaseParameters(np.arange(n), np.eye(n), n, 0.0, 0, 0.0)
    W, y, _ = _filtered_system(
        reg, every, t, q, tau, v, DEFAULT_CUTOFF, trim_for(DEFAULT_CUTOFF), None
    )
    nv = robot.nv
    return relative_error((W @ reg.parameters(robot)).reshape(-1, nv), y.reshape(-1, nv))


def finite(x: float) -> float | None:
    """`x`, or None when not finite (JSON)."""
    return float(x) if math.isfinite(x) else None
