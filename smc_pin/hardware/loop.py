"""`ControlLoop`: a controller driving a robot through a `RobotInterface`, safely.

The robot gives the clock: every cycle runs the stages of `smc_pin.simulation.loop` in their
one order (sensor: `read()`, which blocks to the robot's tick; estimator; controller; safety;
robot: `write()`; log). There is no sleep anywhere. The loop

- reads where the arm stands before torque control starts, moves the reference to start
  there at rest, and checks the whole plan before anything is sent (`check_plan`): an
  out-of-limits plan raises `PreflightError` and the robot never receives a torque;
- ends every reference in a smooth stop (`stop_time`) and holds it: a run completes with the
  arm at rest (every joint slower than `rest_speed`), then ramps to the damping-only hold and
  stops;
- passes every command through the `SafetyLayer`, whose limits apply to the torque the joint
  receives (the gravity a robot adds itself accounted for), and checks every measured state;
- tells the controller's estimator the torque actually applied (after the safety layer, gravity
  included) and the robot's measured period: a missed tick steps the law by the period that
  passed and the estimator through the tick it did not see;
- on a safety violation, an exception in the controller or Ctrl-C (SIGINT) ramps the torque
  over `ramp_time` to a damping-only hold, then calls `stop()`, and says why; a completed run
  (the arm at rest) keeps the law holding it for `ramp_time` more, then stops;
- runs with the cyclic garbage collector frozen and off, and, when permitted, pinned to a CPU
  under `SCHED_FIFO` (what it could and could not set is in the log's `info["realtime"]`);
- logs every cycle in the simulator's `SimulationResult` format, plus its timing.
"""

from __future__ import annotations

import gc
import math
import os
import signal
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import FrameType
from typing import Any

import numpy as np
import pinocchio as pin

from smc_pin._progress import progress_bar, stop_monitor
from smc_pin._validation import check_dt
from smc_pin.controllers import Controller, JointController, TaskController
from smc_pin.controllers.estimator import StateEstimator
from smc_pin.errors import ConfigurationError
from smc_pin.hardware.interface import JointState, RobotInterface
from smc_pin.hardware.preflight import (
    DEFAULT_MAX_ACCELERATION,
    DEFAULT_PAYLOAD,
    PlanCheck,
    check_plan,
)
from smc_pin.hardware.reference import StartedReference, TabulatedReference, time_warp
from smc_pin.hardware.safety import (
    TORQUE_RATE_MARGIN,
    SafetyLayer,
    SafetyLimits,
    SafetyViolationError,
)
from smc_pin.simulation import SimulationResult
from smc_pin.simulation.loop import ControlCycle, CycleStages

__all__ = [
    "HISTOGRAM_EDGES_US",
    "STOP_KINDS",
    "ControlLoop",
    "LoopRun",
    "LoopTiming",
    "StopReport",
]

Reference = Callable[[float], Sequence[Any]]

STOP_KINDS = ("completed", "not_at_rest", "violation", "sigint", "exception", "interface")

HISTOGRAM_EDGES_US = np.geomspace(1.0, 1e5, 101)
"""Bin edges [µs] of the compute-time histogram in timing.npz (1 µs to 100 ms, log spaced)."""

_TRACK, _RAMP = 0, 1


@dataclass(frozen=True)
class StopReport:
    """Why and how a run ended.

    Attributes:
        kind: one of `STOP_KINDS`: `"completed"` (the motion and the hold done, the arm at
            rest), `"not_at_rest"` (the arm still moved `rest_timeout` after the hold: the
            torque is ramped down as after a fault), `"violation"` (the safety layer),
            `"sigint"` (Ctrl-C), `"exception"` (the controller or reference raised),
            `"interface"` (the robot's read or write failed: no ramp is possible).
        reason: a sentence: the violation, the exception's message.
        t_event: robot time of the event [s] from the start of the run.
        ramped: True when the ramp-down ran to its end before `stop()`.
        ramp_time: the stated ramp time [s].
        t_stopped: robot time of the last command before `stop()` [s].
    """

    kind: str
    reason: str
    t_event: float
    ramped: bool
    ramp_time: float
    t_stopped: float


@dataclass(frozen=True)
class LoopTiming:
    """Per-cycle timing and the commands actually sent.

    Attributes:
        compute_s: wall time from `read()` returning to `write()` being called `(N,)` [s].
        robot_dt: the robot's time between this sample and the previous one `(N,)` [s]
            (0 for the first).
        success_rate: the robot's `control_command_success_rate` per sample `(N,)` (NaN if the
            robot reports none).
        tau_sent: the torques written `(N, nv)` [N·m] (gravity excluded when the robot
            compensates it).
        phase: 0 while tracking, 1 during the ramp-down `(N,)`.
        period: the robot's control period [s].
        tau_held: the command the robot held before the first write `(nv,)` [N·m] (as
            `tau_sent`), or None (unknown: zeros).
    """

    compute_s: np.ndarray
    robot_dt: np.ndarray
    success_rate: np.ndarray
    tau_sent: np.ndarray
    phase: np.ndarray
    period: float
    tau_held: np.ndarray | None = None

    @property
    def missed_ticks(self) -> int:
        """Robot ticks that passed without a sample (a `robot_dt` of k periods misses k − 1)."""
        if len(self.robot_dt) < 2:
            return 0
        ticks = np.rint(self.robot_dt[1:] / self.period).astype(np.int64)
        return int(np.sum(np.maximum(ticks - 1, 0)))

    @property
    def overruns(self) -> int:
        """Cycles whose compute time exceeded the control period."""
        return int(np.count_nonzero(self.compute_s > self.period))

    def summary(self) -> dict[str, Any]:
        """Percentiles of the compute time [µs], misses and success rate, JSON-friendly."""
        c = 1e6 * self.compute_s
        rates = self.success_rate[np.isfinite(self.success_rate)]
        return {
            "cycles": len(c),
            "compute_us_p50": round(float(np.percentile(c, 50)), 3) if len(c) else None,
            "compute_us_p99": round(float(np.percentile(c, 99)), 3) if len(c) else None,
            "compute_us_max": round(float(np.max(c)), 3) if len(c) else None,
            "deadline_overruns": self.overruns,
            "missed_ticks": self.missed_ticks,
            "control_command_success_rate_min": float(np.min(rates)) if rates.size else None,
            "control_command_success_rate_final": float(rates[-1]) if rates.size else None,
        }

    def histogram(self) -> tuple[np.ndarray, np.ndarray]:
        """Counts of the compute time per bin, and the bin edges [µs] (`HISTOGRAM_EDGES_US`)."""
        counts, _ = np.histogram(1e6 * self.compute_s, bins=HISTOGRAM_EDGES_US)
        over = int(np.count_nonzero(1e6 * self.compute_s > HISTOGRAM_EDGES_US[-1]))
        counts[-1] += over  # the last bin holds everything slower
        return counts, HISTOGRAM_EDGES_US.copy()

    def save(self, path: str | Path) -> Path:
        """Write every array, and the compute-time histogram, to an `.npz` file."""
        out = Path(path)
        counts, edges = self.histogram()
        np.savez(
            out,
            compute_s=self.compute_s,
            robot_dt=self.robot_dt,
            success_rate=self.success_rate,
            tau_sent=self.tau_sent,
            phase=self.phase,
            period=np.array(self.period),
            tau_held=np.zeros(self.tau_sent.shape[1:]) if self.tau_held is None else self.tau_held,
            compute_hist_counts=counts,
            compute_hist_edges_us=edges,
        )
        return out

    def plot(self, path: str | Path) -> Path:
        """The per-cycle compute-time histogram and the robot's period, as a figure."""
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        out = Path(path)
        counts, edges = self.histogram()
        fig, (ax_h, ax_p) = plt.subplots(1, 2, figsize=(10, 3.6))
        ax_h.stairs(np.maximum(counts, 0.5), edges, fill=True, alpha=0.7)
        ax_h.set_xscale("log")
        ax_h.set_yscale("log")
        ax_h.axvline(1e6 * self.period, color="r", lw=0.8, ls="--", label="the period")
        ax_h.set_xlabel("compute per cycle [µs] (read to write)")
        ax_h.set_ylabel("cycles")
        ax_h.legend(fontsize=8)
        ticks: np.ndarray = (
            np.rint(self.robot_dt[1:] / self.period) if len(self.robot_dt) > 1 else np.zeros(0)
        )
        ax_p.plot(np.asarray(ticks), ".", ms=2)
        ax_p.set_xlabel("cycle")
        ax_p.set_ylabel("robot period / control period")
        summary = self.summary()
        fig.suptitle(
            f"p50 {summary['compute_us_p50']} µs, p99 {summary['compute_us_p99']} µs, max "
            f"{summary['compute_us_max']} µs; overruns {summary['deadline_overruns']}, missed "
            f"ticks {summary['missed_ticks']}",
            fontsize=9,
        )
        fig.tight_layout()
        fig.savefig(out, dpi=110)
        plt.close(fig)
        return out


@dataclass(frozen=True)
class LoopRun:
    """A run on a robot: the log in the simulator's format, the timing, and how it ended.

    Attributes:
        result: every cycle (tracking and ramp-down), in the `SimulationResult` format; `u` is
            the joint torque the controller meant including model gravity (what the simulator
            logs); `timing.tau_sent` holds what was written.
        timing: per-cycle timing and sent torques.
        stop: why and how the run ended.
        t_track_end: robot time of the last tracking cycle [s].
        clipped_steps: commands in which the safety layer clipped a joint.
        rate_limited_steps: commands in which the rate limit slowed a joint.
        limits: the safety limits that were applied.
        plan: the pre-flight's checked plan (a task-space reference as the joint motion it
            asks for), or None without a pre-flight.
    """

    result: SimulationResult
    timing: LoopTiming
    stop: StopReport
    t_track_end: float
    clipped_steps: int
    rate_limited_steps: int
    limits: SafetyLimits = field(repr=False)
    plan: PlanCheck | None = field(default=None, repr=False)

    def tracking_result(self) -> SimulationResult:
        """The tracking cycles only (the ramp-down cut off), for the simulator's metrics."""
        n = int(np.count_nonzero(self.timing.phase == _TRACK))
        r = self.result
        keep = slice(0, max(n, 1))
        return SimulationResult(
            t=r.t[keep],
            q=r.q[keep],
            v=r.v[keep],
            q_d=r.q_d[keep],
            v_d=r.v_d[keep],
            q_error=r.q_error[keep],
            u=r.u[keep],
            s=r.s[keep],
            eta=r.eta[keep],
            sigma=r.sigma[keep],
            control_dt=r.control_dt,
            plant_dt=r.plant_dt,
            x=r.x[keep],
            x_error=r.x_error[keep],
            info=dict(r.info),
        )

    def max_torque_rate(self) -> float:
        """The largest rate of the sent torque over the run [N·m/s].

        The first command's counts from the command the robot held before it
        (`timing.tau_held`; zeros when unknown).
        """
        tau = self.timing.tau_sent
        if not len(tau):
            return 0.0
        held = self.timing.tau_held
        start = np.zeros(tau.shape[1]) if held is None else held
        steps = np.abs(np.diff(np.vstack([start[None, :], tau]), axis=0))
        return float(np.max(steps)) / self.timing.period


class _SigintFlag:
    """Turns SIGINT into a flag the loop polls, in the main thread; restores the old handler."""

    def __init__(self, enabled: bool) -> None:
        self.raised = False
        self._enabled = enabled and threading.current_thread() is threading.main_thread()
        self._previous: Any = None

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        self.raised = True

    def __enter__(self) -> _SigintFlag:
        if self._enabled:
            self._previous = signal.signal(signal.SIGINT, self._handle)
        return self

    def __exit__(self, *exc: object) -> None:
        if self._enabled:
            signal.signal(signal.SIGINT, self._previous)


class _Realtime:
    """Real-time hygiene for the loop's duration, undone after.

    The cyclic garbage collector is run once, its survivors frozen (`gc.freeze`) and the
    collector disabled: its pauses reach milliseconds, and arrays are freed by reference
    counting all the same. When `enabled`, the thread is pinned to one CPU
    (`os.sched_setaffinity`) and put under `SCHED_FIFO` at `priority`; what could not be set is
    said in `notes` (an ordinary user may not raise the policy: `ulimit -r`, or CAP_SYS_NICE).
    """

    def __init__(self, enabled: bool, cpu: int | None, priority: int) -> None:
        self.enabled, self.cpu, self.priority = enabled, cpu, priority
        self.notes: dict[str, str] = {}
        self._affinity: set[int] | None = None
        self._policy: tuple[int, Any] | None = None

    def __enter__(self) -> _Realtime:
        self._was_enabled = gc.isenabled()
        gc.collect()
        gc.freeze()
        gc.disable()
        self.notes["gc"] = "frozen and disabled"
        if stop_monitor():  # no thread of ours wakes inside the loop (its bar starts none)
            self.notes["threads"] = "tqdm's monitor thread stopped"
        if not self.enabled:
            self.notes["cpu"] = self.notes["scheduler"] = "not requested"
            return self
        try:
            allowed = os.sched_getaffinity(0)
            cpu = max(allowed) if self.cpu is None else int(self.cpu)
            os.sched_setaffinity(0, {cpu})
            self._affinity = allowed
            self.notes["cpu"] = f"pinned to CPU {cpu}"
        except (AttributeError, OSError, ValueError) as exc:
            self.notes["cpu"] = f"not pinned ({type(exc).__name__}: {exc})"
        try:
            previous = (os.sched_getscheduler(0), os.sched_getparam(0))
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(self.priority))
            self._policy = previous
            self.notes["scheduler"] = f"SCHED_FIFO priority {self.priority}"
        except (AttributeError, OSError) as exc:
            self.notes["scheduler"] = (
                f"SCHED_OTHER: SCHED_FIFO not permitted ({type(exc).__name__}: {exc}); allow "
                "it with `ulimit -r` / CAP_SYS_NICE for a real arm"
            )
        return self

    def __exit__(self, *exc: object) -> None:
        if self._policy is not None:
            with _suppressed():
                os.sched_setscheduler(0, self._policy[0], self._policy[1])
        if self._affinity is not None:
            with _suppressed():
                os.sched_setaffinity(0, self._affinity)
        gc.unfreeze()
        if self._was_enabled:
            gc.enable()


class _suppressed:  # noqa: N801 - a tiny contextlib.suppress(OSError) without the import cost
    def __enter__(self) -> None:
        return None

    def __exit__(self, exc_type: type[BaseException] | None, *rest: object) -> bool:
        return exc_type is not None and issubclass(exc_type, OSError)


class _AppliedTorque(StateEstimator):
    """The controller's own estimator, told by the loop instead of by the controller.

    The controller calls `update` and `commanded` as it always does; `commanded` is dropped
    here, and the loop calls `told(tau)` with the torque the joint actually receives (after
    the safety layer, the robot's gravity added back), once per robot tick.
    """

    def __init__(self, inner: StateEstimator) -> None:
        self.inner = inner
        self.nq, self.nv = inner.nq, inner.nv

    @property
    def lead(self) -> float:
        return self.inner.lead

    def reset(self) -> None:
        self.inner.reset()

    def update(self, q: Any, v: Any) -> tuple[np.ndarray, np.ndarray]:
        return self.inner.update(q, v)

    def commanded(self, u: Any) -> None:
        """Dropped: the loop tells the applied torque (`told`)."""

    def hold(self, u0: Any) -> None:
        """The start torque: the inner estimator's (the torque acting before the first)."""
        self.inner.hold(u0)

    def sync(self, tau: Any) -> None:
        """The torque the joint received for the last command: the inner estimator's."""
        self.inner.sync(tau)

    def told(self, tau: np.ndarray) -> None:
        self.inner.commanded(tau)

    def __getattr__(self, name: str) -> Any:
        """Everything else is the inner estimator's (`disturbance`, `estimate`, ...).

        A law that reads its estimator sees the one it was built with.
        """
        if name == "inner":  # not set yet (copy, pickle): no recursion
            raise AttributeError(name)
        return getattr(self.inner, name)


class ControlLoop:
    """Run `controller` on a robot through `interface`, paced by the robot's clock.

    Args:
        interface: the robot (a `RobotInterface`); the loop enters and leaves its context.
        controller: a `JointController` (reference `t ↦ (q_d, v_d, a_d)`) or a
            `TaskController` (reference `t ↦ (pose, twist, acceleration)`), on the robot's
            model (same joints, same order).
        reference: the trajectory; it is moved to start at the measured state
            (`StartedReference`), or, if it has a `started_at(q0)` method (`MoveTo`), replaced
            by what that returns for the measured configuration.
        duration: the motion's time [s], its stop segment included; the hold follows, then
            the ramp-down.
        safety: the limits; default `SafetyLimits.for_robot(controller.robot)` with the
            interface's torque rate limit less `TORQUE_RATE_MARGIN`.
        soft_start: the reference's soft start [s] (zero velocity at the start).
        stop_time: the smooth stop at the end of the motion [s] (the reference comes to rest
            at `duration`, zero velocity and acceleration); 0: none (a `MoveTo` ends at rest by
            itself and gets none).
        hold_time: after the motion, the controller holds the rested reference this long [s]
            before the run completes.
        rest_speed: the run completes once every joint is slower than this [rad/s] after the
            hold (the hold goes on, at most `rest_timeout` [s] more, until it is).
        rest_timeout: see `rest_speed` [s].
        start_envelope: if given, the position envelope is also cut to the measured start
            `± start_envelope` [rad] (`SafetyLimits.with_envelope_around`).
        preflight: check the whole plan before the first torque (`check_plan`; joint-space
            references).
        max_acceleration: the pre-flight's acceleration bound, scalar or `(nv,)` [rad/s²].
        payload: the pre-flight's payload margin [kg].
        realtime_setup: pin the loop to a CPU and ask for `SCHED_FIFO` (the gc is frozen
            always); what was and was not possible is in `info["realtime"]`.
        cpu: the CPU to pin to (default: the highest allowed).
        fifo_priority: the `SCHED_FIFO` priority (1–99).
        handle_sigint: turn Ctrl-C into a clean ramp-down (main thread only).
        progress: show a progress bar (updated every 250 cycles).
        info: free-form description stored in the log.

    Raises:
        ConfigurationError: a non-positive duration, a stop that overlaps the soft start,
            safety limits of another size, or a safety torque rate too close to the robot's.
    """

    def __init__(
        self,
        interface: RobotInterface,
        controller: Controller,
        reference: Reference,
        duration: float,
        *,
        safety: SafetyLimits | None = None,
        soft_start: float = 1.0,
        stop_time: float = 1.0,
        hold_time: float = 0.5,
        rest_speed: float = 0.02,
        rest_timeout: float = 2.0,
        start_envelope: float | None = None,
        preflight: bool = True,
        max_acceleration: float | Any = DEFAULT_MAX_ACCELERATION,
        payload: float = DEFAULT_PAYLOAD,
        realtime_setup: bool = True,
        cpu: int | None = None,
        fifo_priority: int = 80,
        handle_sigint: bool = True,
        progress: bool = False,
        info: dict[str, Any] | None = None,
    ) -> None:
        self.interface = interface
        self.controller = controller
        self.reference = reference
        self.duration = check_dt(duration, "duration")
        self.period = check_dt(interface.control_period, "control_period")
        robot_rate = float(interface.torque_rate_limit)
        if safety is None:
            rate = robot_rate - TORQUE_RATE_MARGIN if math.isfinite(robot_rate) else math.inf
            safety = SafetyLimits.for_robot(controller.robot, torque_rate=rate)
        if safety.nv != controller.nv or safety.q_lower.shape[0] != controller.nq:
            raise ConfigurationError(
                f"safety limits for nv={safety.nv}, nq={safety.q_lower.shape[0]}; the controller "
                f"has nv={controller.nv}, nq={controller.nq}"
            )
        if safety.torque_rate > robot_rate - TORQUE_RATE_MARGIN:
            raise ConfigurationError(
                f"safety torque_rate {safety.torque_rate} N·m/s must stay at least "
                f"{TORQUE_RATE_MARGIN} below the robot's limit {robot_rate} N·m/s"
            )
        self.safety = safety
        self.soft_start = float(soft_start)
        for name, value in (("stop_time", stop_time), ("hold_time", hold_time)):
            if not (math.isfinite(value) and value >= 0):
                raise ConfigurationError(f"{name} must be finite and >= 0 [s], got {value}")
        if not rest_speed > 0 or not (math.isfinite(rest_timeout) and rest_timeout >= 0):
            raise ConfigurationError(
                f"rest_speed must be > 0 and rest_timeout >= 0, got {rest_speed}, {rest_timeout}"
            )
        self.stop_time, self.hold_time = float(stop_time), float(hold_time)
        self.rest_speed, self.rest_timeout = float(rest_speed), float(rest_timeout)
        # a MoveTo ends at rest by itself: no stop segment
        stops = self.stop_time > 0 and not hasattr(reference, "started_at")
        self._end = self.duration if stops else None
        time_warp(0.0, self.soft_start, self._end, self.stop_time)  # validates the stop
        if start_envelope is not None and not start_envelope > 0:
            raise ConfigurationError(f"start_envelope must be > 0 [rad], got {start_envelope}")
        self.start_envelope = start_envelope
        self.preflight = bool(preflight)
        self.max_acceleration = max_acceleration
        self.payload = float(payload)
        self.realtime_setup, self.cpu, self.fifo_priority = realtime_setup, cpu, fifo_priority
        self.handle_sigint = handle_sigint
        self.progress = progress
        self.info = dict(info or {})
        self._model = controller.robot.model
        self._data = self._model.createData()

    def _gravity(self, q: np.ndarray) -> np.ndarray:
        return np.asarray(pin.computeGeneralizedGravity(self._model, self._data, q))

    def _started(self, q0: np.ndarray, table: TabulatedReference | None) -> Reference:
        """The reference moved to the measured `q0`, at rest at both ends."""
        ctrl = self.controller
        started_at = getattr(self.reference, "started_at", None)
        if callable(started_at):
            started: Reference = started_at(q0.copy())
            return started
        if table is not None:
            table.shift[:] = q0 - np.asarray(self.reference(0.0)[0], dtype=float)
            return table
        start: Any = q0.copy()
        if isinstance(ctrl, TaskController):
            from smc_pin.trajectories import frame_pose

            start = frame_pose(ctrl.robot, q0, ctrl.frame)
        return StartedReference(
            self.reference, start, self.soft_start, model=self._model, end=self._end,
            end_blend=self.stop_time,
        )  # fmt: skip

    def plan(self, q0: Any, *, check: bool = True) -> PlanCheck | None:
        """The pre-flight of the run from the configuration `q0` `(nq,)`, without a robot.

        `smc-pin run --dry-run` calls it with the measured start. A task-space reference is
        turned into joint motion first (`_joint_plan`). None for a task controller without a
        `TaskSpace` (`.task`).

        Raises:
            PreflightError: with `check`, the first breach of a limit.
        """
        q_start = np.asarray(q0, dtype=float).reshape(-1)
        joint = isinstance(self.controller, JointController)
        if not joint and getattr(self.controller, "task", None) is None:
            return None
        n = round((self.duration + self.hold_time) / self.period) + 1
        table = self._tabulate(n) if joint and self.controller.robot.vector_space else None
        return self._check(self._started(q_start, table), n, q_start, check)

    _PLAN_GAIN = 50.0  # [1/s] the task error's feedback in the pre-flight's joint plan

    def _joint_plan(
        self, ref_fn: Reference, t: np.ndarray, q0: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """A task reference as joint motion: damped least squares on the controller's task.

        `v = J⁺ (ẋ_d − K e)`, `q ⊕= T v` from the measured `q0` (`J`, `e` of the controller's
        `TaskSpace`, LOCAL_WORLD_ALIGNED); the acceleration is the difference of `v`. It is the
        motion the law asks for up to its posture term in the null space.
        """
        task = self.controller.task  # type: ignore[attr-defined]
        model, dt = self._model, self.period
        n, nv = t.shape[0], self.controller.nv
        q = np.empty((n, q0.shape[0]))
        v = np.zeros((n, nv))
        qk, vk = q0.copy(), np.zeros(nv)
        for k in range(n):
            x_d, rates, _ = task.reference(*ref_fn(float(t[k]))[:3])
            J, _ = task.kinematics(qk, vk, x_d)
            pinv, _ = task.inverse(J)
            q[k] = qk
            vk = pinv @ (rates - self._PLAN_GAIN * task.error)
            v[k] = vk
            qk = np.asarray(pin.integrate(model, qk, dt * vk))
        a = np.zeros_like(v)
        a[1:] = np.diff(v, axis=0) / dt
        task.reset()
        return q, v, a

    def _check(self, ref_fn: Reference, n: int, q0: np.ndarray, check: bool) -> PlanCheck:
        robot, dt = self.controller.robot, self.period
        t = np.arange(n) * dt
        if not isinstance(self.controller, JointController):
            q, v, a = self._joint_plan(ref_fn, t, q0)
        elif isinstance(ref_fn, TabulatedReference) and ref_fn.q.shape[0] >= n:
            q = ref_fn.q[:n] + ref_fn.shift
            v, a = ref_fn.v[:n], ref_fn.a[:n]
        else:
            rows = [ref_fn(float(x)) for x in t]
            q = np.array([r[0] for r in rows], dtype=float)
            v = np.array([r[1] for r in rows], dtype=float)
            a = np.array([r[2] for r in rows], dtype=float)
        limits = self.safety
        if self.start_envelope is not None:
            limits = limits.with_envelope_around(q0, self.start_envelope)
        return check_plan(
            robot, t, q, v, a, limits,
            compensates_gravity=bool(self.interface.compensates_gravity),
            max_acceleration=self.max_acceleration, payload=self.payload, check=check,
        )  # fmt: skip

    def run(self) -> LoopRun:
        """Connect, check the plan, track for `duration`, hold at rest, ramp down, stop.

        Raises:
            PreflightError: the plan breaks a limit (nothing was sent; the robot is stopped).
            ConfigurationError: the robot's state does not match the controller's size (the
                robot is stopped first).
            HardwareError: the robot could not be reached (from the interface).
        """
        ctrl, iface, dt = self.controller, self.interface, self.period
        nq, nv = ctrl.nq, ctrl.nv
        joint = isinstance(ctrl, JointController)
        n_ramp = max(1, round(self.safety.ramp_time / dt))
        n_track = round((self.duration + self.hold_time + self.rest_timeout) / dt) + 1
        n_plan = round((self.duration + self.hold_time) / dt) + 1
        log = _Log(n_track + n_ramp, ctrl)
        self._warm_up()
        table = self._tabulate(n_track) if joint and ctrl.robot.vector_space else None
        estimator = getattr(ctrl, "estimator", None)
        applied = _AppliedTorque(estimator) if isinstance(estimator, StateEstimator) else None
        realtime = _Realtime(self.realtime_setup, self.cpu, self.fifo_priority)
        plan: PlanCheck | None = None
        limits = self.safety
        stages: _RobotStages | None = None
        kind, reason, t_event, ramped = "completed", "the duration ran out", 0.0, False
        try:
            if applied is not None:
                setattr(ctrl, "estimator", applied)  # noqa: B010 - the controller's own slot
            with _SigintFlag(self.handle_sigint) as sigint, iface:
                start_state = getattr(iface, "start_state", None)
                first = start_state() if callable(start_state) else iface.read()
                if first.q.shape != (nq,) or first.v.shape != (nv,):
                    raise ConfigurationError(
                        f"the robot reports q {first.q.shape}, v {first.v.shape}; the "
                        f"controller expects ({nq},), ({nv},)"
                    )
                if self.start_envelope is not None:
                    limits = limits.with_envelope_around(first.q, self.start_envelope)
                if self.preflight and (joint or getattr(ctrl, "task", None) is not None):
                    plan = self._check(self._started(first.q, table), n_plan, first.q, True)
                ctrl.reset()
                with realtime:
                    state = iface.read() if callable(start_state) else first
                    ref_fn = self._started(state.q, table)
                    layer = SafetyLayer(limits, dt)
                    # the law, its estimator and the layer's rate limit all start from the
                    # torque the robot holds the arm with (`start_torque`)
                    joint_held, log.held = self.start_torque(state)
                    ctrl.hold(joint_held)
                    layer.reset(log.held)
                    stages = _RobotStages(
                        self, iface, ctrl, ref_fn, layer, log, state,
                        n_track, n_ramp, applied, sigint,
                    )  # fmt: skip
                    stages.last_told = joint_held
                    bar = progress_bar(
                        total=n_plan, desc="running", unit="cycle", disable=not self.progress
                    )
                    stages.bar = bar
                    try:
                        ControlCycle(stages).run()
                        kind, reason = stages.end_kind, stages.end_reason
                    except SafetyViolationError as exc:
                        kind, reason = "violation", str(exc)
                    except KeyboardInterrupt:
                        kind, reason = "sigint", "Ctrl-C (KeyboardInterrupt)"
                    except Exception as exc:
                        kind = "interface" if stages.io else "exception"
                        reason = f"{type(exc).__name__}: {exc}"
                    finally:
                        bar.close()
                    t_event = stages.t
                    if kind != "interface":
                        stages.begin_ramp(kind == "completed")
                        try:
                            ControlCycle(stages).run()
                            ramped = True
                        except Exception as exc:
                            reason = f"{reason}; the ramp-down failed: {type(exc).__name__}: {exc}"
                try:
                    iface.stop()
                except Exception as exc:  # report it with the run rather than lose the log
                    reason = f"{reason}; stop() failed: {type(exc).__name__}: {exc}"
        finally:
            if applied is not None:
                setattr(ctrl, "estimator", estimator)  # noqa: B010
        k = log.k
        stop = StopReport(
            kind, reason, float(t_event), ramped, limits.ramp_time,
            float(log.t[k - 1]) if k else 0.0,
        )  # fmt: skip
        info = dict(
            self.info, interface=type(iface).__name__, stop=kind, stop_reason=reason,
            realtime=dict(realtime.notes),
        )  # fmt: skip
        layer = stages.layer if stages is not None else SafetyLayer(limits, dt)
        return LoopRun(
            log.result(dt, info),
            log.timing(dt),
            stop,
            log.t_track_end(),
            layer.clipped_steps,
            layer.rate_limited_steps,
            limits,
            plan,
        )

    def start_torque(self, state: JointState) -> tuple[np.ndarray, np.ndarray]:
        """The torque the robot holds the arm with before the first command, at `state`.

        The interface's own statement (`held_torque()`, the command it holds, as `write`
        takes it) where it has one (`SimInterface`: what its drive holds); else zero for a
        robot that adds gravity itself (Franka: the command starts at zero, the robot holds
        the arm with its gravity), or the model's bias torque at `state` (`pin.rnea` at zero
        acceleration). `simulate(actuator=)` starts the law from its plant's the same way.

        Returns:
            `(joint, sent)` `(nv,)` [N·m]: the joint torque (gravity included, what the law
            and its estimator start from) and the command (what the safety layer's rate limit
            starts from).
        """
        nv = self.controller.nv
        g = self._gravity(state.q)
        held = getattr(self.interface, "held_torque", None)
        compensates = bool(self.interface.compensates_gravity)
        if callable(held):
            sent = np.array(held(), dtype=float).reshape(nv)
        elif compensates:
            sent = np.zeros(nv)
        else:
            sent = np.asarray(pin.rnea(self._model, self._data, state.q, state.v, np.zeros(nv)))
        return (sent + g if compensates else sent.copy()), sent

    _MAX_TABLE = 600_000  # ten minutes at 1 kHz: 100 MB for seven joints

    def _tabulate(self, samples: int) -> TabulatedReference | None:
        """The soft-started, stopped joint reference at every tick, computed before connecting."""
        if samples > self._MAX_TABLE or hasattr(self.reference, "started_at"):
            return None
        origin = np.asarray(self.reference(0.0)[0], dtype=float)
        if origin.shape != (self.controller.nq,):
            return None
        warped = StartedReference(
            self.reference, origin, self.soft_start, end=self._end, end_blend=self.stop_time
        )
        return TabulatedReference(warped, self.period, samples)

    def _warm_up(self) -> None:
        """One step before connecting: compiles the kernels (seconds, once) off the clock.

        Raises:
            ConfigurationError: the reference does not fit the controller.
        """
        ctrl = self.controller
        q = ctrl.robot.home()
        try:
            ref = self.reference(0.0)
            ctrl.step(q, np.zeros(ctrl.nv), ref[0], ref[1], ref[2], self.period)
            if isinstance(ctrl, TaskController):
                ctrl.frame_position(q)
                ctrl.task_error_at(q, ref[0])
        except Exception as exc:
            raise ConfigurationError(
                f"the controller cannot step on this reference: {type(exc).__name__}: {exc}"
            ) from exc
        finally:
            ctrl.reset()
        g = self._gravity(q)
        start: Any = q
        if isinstance(ctrl, TaskController):
            from smc_pin.trajectories import frame_pose

            start = frame_pose(ctrl.robot, q, ctrl.frame)
        StartedReference(self.reference, start, self.soft_start, model=self._model)(0.5)
        layer = SafetyLayer(self.safety, self.period)  # compiles (or loads) its kernels
        try:
            layer.check_state(q, np.zeros(ctrl.nv))
        except SafetyViolationError:
            pass  # the home may lie outside a tight envelope: only the kernels matter here
        zero = np.zeros(ctrl.nv)
        layer.command(zero, g)
        layer.ramp(zero, zero, 0.5, g)


class _Log:
    """The run's preallocated records, one row per robot tick."""

    def __init__(self, cap: int, ctrl: Controller) -> None:
        nq, nv, m = ctrl.nq, ctrl.nv, ctrl.eta.shape[0]
        task = ctrl if isinstance(ctrl, TaskController) else None
        self.k = 0
        self.t = np.zeros(cap)
        self.q, self.v = np.zeros((cap, nq)), np.zeros((cap, nv))
        self.q_d, self.v_d = np.full((cap, nq), np.nan), np.full((cap, nv), np.nan)
        self.q_error, self.u = np.full((cap, nv), np.nan), np.zeros((cap, nv))
        self.s, self.eta, self.sigma = np.zeros((cap, nv)), np.zeros((cap, m)), np.zeros((cap, 2))
        self.x = np.zeros((cap, 3 if task is not None else 0))
        self.x_error = np.zeros((cap, task.task_dim if task is not None else 0))
        self.compute, self.robot_dt = np.zeros(cap), np.zeros(cap)
        self.success, self.sent = np.full(cap, np.nan), np.zeros((cap, nv))
        self.phase = np.zeros(cap, dtype=np.int8)
        self.held: np.ndarray | None = None  # the command held before the first write

    def t_track_end(self) -> float:
        track = np.flatnonzero(self.phase[: self.k] == _TRACK)
        return float(self.t[track[-1]]) if track.size else 0.0

    def result(self, dt: float, info: dict[str, Any]) -> SimulationResult:
        sl = slice(0, self.k)
        return SimulationResult(
            t=self.t[sl], q=self.q[sl], v=self.v[sl], q_d=self.q_d[sl], v_d=self.v_d[sl],
            q_error=self.q_error[sl], u=self.u[sl], s=self.s[sl], eta=self.eta[sl],
            sigma=self.sigma[sl], control_dt=dt, plant_dt=dt, x=self.x[sl],
            x_error=self.x_error[sl], info=info,
        )  # fmt: skip

    def timing(self, dt: float) -> LoopTiming:
        sl = slice(0, self.k)
        return LoopTiming(
            self.compute[sl], self.robot_dt[sl], self.success[sl], self.sent[sl],
            self.phase[sl], dt, None if self.held is None else self.held.copy(),
        )  # fmt: skip


class _RobotStages(CycleStages):
    """`ControlLoop`'s stages (`smc_pin.simulation.loop`), paced by the robot's clock.

    sensor: the robot's next state (`read()` blocks to its tick; the first is in hand), the
    end of the phase, the state checked by the safety layer, a missed tick passed through the
    estimator; controller: the law on the reference, stepped by the measured period (the ramp:
    the mix of the last torque and the damping-only hold); safety: the `SafetyLayer`, the
    estimator told the joint torque; robot: `write()`; log: the row.
    """

    def __init__(
        self,
        loop: ControlLoop,
        iface: RobotInterface,
        ctrl: Controller,
        ref_fn: Reference,
        layer: SafetyLayer,
        log: _Log,
        state: JointState,
        n_track: int,
        n_ramp: int,
        applied: _AppliedTorque | None,
        sigint: _SigintFlag,
    ) -> None:
        self.iface, self.ctrl, self.ref_fn, self.layer, self.rec = iface, ctrl, ref_fn, layer, log
        self.dt = loop.period
        self.state, self.t0 = state, state.t
        self.n_track, self.n_ramp = n_track, n_ramp
        self.applied, self.sigint = applied, sigint
        self.compensate = bool(iface.compensates_gravity)
        self.damping = loop.safety.hold_damping
        self.model = loop._model
        self.gravity_of = loop._gravity
        self.joint = isinstance(ctrl, JointController)
        self.task = ctrl if isinstance(ctrl, TaskController) else None
        self.vector_space = ctrl.robot.vector_space
        self.t_hold_end = loop.duration + loop.hold_time - 0.5 * self.dt
        self.t_rest_end = self.t_hold_end + loop.rest_timeout
        self.rest_speed = loop.rest_speed
        self.bar: Any = None
        self.phase = _TRACK
        self.pending = True  # the state in hand has not been answered by a write yet
        self.fresh = True  # the state in hand is this cycle's (the first one)
        self.io = False
        self.t = self.prev_t = 0.0
        self.h = self.dt
        self.ref: Sequence[Any] | None = None
        self.g = np.zeros(ctrl.nv)
        self.tick = 0.0
        self.j = 0
        self.ramp_start = np.zeros(ctrl.nv)
        self.law_holds = False
        self.prev_q, self.prev_v = state.q.copy(), state.v.copy()
        self.last_told = np.zeros(ctrl.nv)
        self.end_kind, self.end_reason = "completed", "the duration ran out"

    def begin_ramp(self, completed: bool) -> None:
        """Start the last `n_ramp` ticks.

        After a fault: the ramp-down to the damping-only hold. After a completed run (the arm
        at rest): the law keeps holding it on the rested reference, and the robot is stopped
        after (a ramp away from the torque that holds it would let it move).
        """
        self.phase = _RAMP
        self.j = 0
        self.ramp_start = self.layer.last
        self.law_holds = completed

    def _next_state(self) -> JointState:
        if self.fresh:
            self.fresh = False
            return self.state
        if not self.pending:
            self.io = True
            self.state = self.iface.read()
            self.io, self.pending = False, True
        return self.state

    def sense(self) -> tuple[np.ndarray, np.ndarray] | None:
        if self.phase == _RAMP:
            if self.j >= self.n_ramp:
                return None
            state = self._next_state()
            self.tick = time.perf_counter()
            self.t = state.t - self.t0
            if self.law_holds:
                self.h = (self.t - self.prev_t) if self.rec.k else self.dt
                missed = round(self.h / self.dt) - 1
                if missed > 0 and self.applied is not None:
                    self._fill(missed, state)
            return state.q, state.v
        if self.rec.k and not self.pending:
            self.io = True
            self.state = self.iface.read()
            self.io, self.pending = False, True
        self.fresh = False
        state = self.state
        self.tick = time.perf_counter()
        t = self.t = state.t - self.t0
        if self.sigint.raised:
            self.end_kind, self.end_reason = "sigint", "Ctrl-C (SIGINT)"
            return None
        out_of_log = self.rec.k >= self.n_track
        if t > self.t_hold_end or out_of_log:
            speed = float(np.max(np.abs(state.v))) if state.v.size else 0.0
            if speed <= self.rest_speed:
                self.end_reason = f"the arm is at rest after the hold (max |v| = {speed:.4f} rad/s)"
                return None
            if t > self.t_rest_end or out_of_log:
                self.end_kind = "not_at_rest"
                self.end_reason = (
                    f"the arm was not at rest {self.t_rest_end - self.t_hold_end:g} s after the "
                    f"hold: max |v| = {speed:.4f} rad/s > {self.rest_speed} rad/s"
                )
                return None
        self.layer.check_state(state.q, state.v)
        self.h = h = (t - self.prev_t) if self.rec.k else self.dt
        missed = round(h / self.dt) - 1 if self.rec.k else 0
        if missed > 0 and self.applied is not None:
            self._fill(missed, state)
        return state.q, state.v

    def _fill(self, missed: int, state: JointState) -> None:
        """The estimator through the ticks it did not see, under the torque the robot held."""
        for i in range(1, missed + 1):
            w = i / (missed + 1)
            q = (
                self.prev_q + w * (state.q - self.prev_q)
                if self.vector_space
                else np.asarray(pin.interpolate(self.model, self.prev_q, state.q, w))
            )
            v = self.prev_v + w * (state.v - self.prev_v)
            assert self.applied is not None
            self.applied.update(q, v)
            self.applied.told(self.last_told)

    def control(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        finite = bool(np.isfinite(q).all())
        self.g = self.gravity_of(q) if finite else np.zeros(self.ctrl.nv)
        if self.phase == _RAMP and not self.law_holds:
            try:
                self.ref = self.ref_fn(self.t)
            except Exception:
                self.ref = None
            hold = self.g - self.damping * v
            w = 1.0 - (self.j + 1) / self.n_ramp
            start = self.ramp_start + (self.g if self.compensate else 0.0)
            mix: np.ndarray = w * start + (1.0 - w) * hold
            return mix
        ref = self.ref = self.ref_fn(self.t)
        u: np.ndarray = self.ctrl.step(q, v, ref[0], ref[1], ref[2], self.h)
        return u

    def actuate(self, u: np.ndarray) -> np.ndarray:
        g = self.g if self.compensate else None
        ramp = self.phase == _RAMP and not self.law_holds
        if ramp:
            hold = self.g - self.damping * self.state.v
            w = 1.0 - (self.j + 1) / self.n_ramp
            return self.layer.ramp(self.ramp_start, hold, w, g)
        layer = self.layer
        acted_before = layer.clipped_steps + layer.rate_limited_steps
        sent = layer.command(u, g)
        told = sent + self.g if self.compensate else sent
        if self.applied is not None:
            self.applied.told(told)
            self.last_told = told
        if layer.clipped_steps + layer.rate_limited_steps > acted_before:
            # the layer changed the torque: a rate-aware law's torque state continues from what
            # the joint received, not from what it asked (no windup against the layer)
            self.ctrl.sync(told)
        return sent

    def apply(self, tau: np.ndarray) -> None:
        self.compute = time.perf_counter() - self.tick
        self.io = True
        self.iface.write(tau)
        self.io = self.pending = False

    def log(self, u: np.ndarray, tau: np.ndarray) -> None:
        rec, state, ref, k = self.rec, self.state, self.ref, self.rec.k
        rec.t[k], rec.q[k], rec.v[k] = self.t, state.q, state.v
        if self.joint and ref is not None:
            rec.q_d[k], rec.v_d[k] = ref[0], ref[1]
            rec.q_error[k] = (
                state.q - ref[0]
                if self.vector_space
                else pin.difference(self.model, ref[0], state.q)
            )
        task = self.task
        if task is not None:
            rec.x[k] = task.frame_position(state.q)
            if ref is not None:
                rec.x_error[k] = task.task_error_at(state.q, ref[0])
        ramp = self.phase == _RAMP
        mixed = ramp and not self.law_holds
        rec.u[k] = (tau + self.g if self.compensate else tau) if mixed else u
        rec.sent[k], rec.s[k] = tau, self.ctrl.s
        rec.eta[k], rec.sigma[k] = self.ctrl.eta, self.ctrl.sigma
        rec.compute[k], rec.robot_dt[k] = self.compute, (self.t - self.prev_t) if k else 0.0
        rec.success[k], rec.phase[k] = state.success_rate, self.phase
        rec.k = k + 1
        self.prev_t = self.t
        self.prev_q, self.prev_v = state.q, state.v
        if ramp:
            self.j += 1
        elif self.bar is not None and rec.k % 250 == 0:
            self.bar.update(250)
