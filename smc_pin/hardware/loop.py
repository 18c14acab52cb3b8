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

import contextlib
import dataclasses
import gc
import math
import os
import signal
import threading
from collections.abc import Callable, Iterator, Sequence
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
from smc_pin.hardware.phases import RAMP, TRACK, RobotIO, _AppliedTorque, _RobotStages
from smc_pin.hardware.preflight import PlanCheck, check_plan
from smc_pin.hardware.reference import StartedReference, TabulatedReference, time_warp
from smc_pin.hardware.safety import (
    TORQUE_RATE_MARGIN,
    SafetyLayer,
    SafetyLimits,
    SafetyViolationError,
)
from smc_pin.hardware.settings import PreflightSpec, RealtimeSpec, RunPhases
from smc_pin.simulation import SimulationResult
from smc_pin.simulation.loop import ControlCycle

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

_TRACK, _RAMP = TRACK, RAMP

#: `ControlLoop`'s settings by their names (its keyword arguments): the record, its field
_SETTINGS: dict[str, tuple[str, str]] = {
    **{name: ("phases", name) for name in
       ("soft_start", "stop_time", "hold_time", "rest_speed", "rest_timeout")},
    **{name: ("checks", name) for name in ("max_acceleration", "payload", "start_envelope")},
    **{name: ("realtime", name) for name in
       ("cpu", "fifo_priority", "handle_sigint", "progress")},
    "realtime_setup": ("realtime", "enabled"),
}  # fmt: skip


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


def _settings(
    phases: RunPhases, checks: PreflightSpec, realtime: RealtimeSpec, given: dict[str, Any]
) -> tuple[RunPhases, PreflightSpec, RealtimeSpec]:
    """The records with the settings given by name (`_SETTINGS`) put in.

    Raises:
        TypeError: a name that is not a setting (as Python says it).
    """
    parts: dict[str, dict[str, Any]] = {"phases": {}, "checks": {}, "realtime": {}}
    for name, value in given.items():
        if name not in _SETTINGS:
            raise TypeError(f"ControlLoop() got an unexpected keyword argument {name!r}")
        record, key = _SETTINGS[name]
        parts[record][key] = value
    return (
        dataclasses.replace(phases, **parts["phases"]),
        dataclasses.replace(checks, **parts["checks"]),
        dataclasses.replace(realtime, **parts["realtime"]),
    )


@contextlib.contextmanager
def _told_by_the_loop(ctrl: Controller) -> Iterator[None]:
    """The controller's own estimator wrapped (`_AppliedTorque`) for the run, then put back."""
    estimator = getattr(ctrl, "estimator", None)
    if not isinstance(estimator, StateEstimator):
        yield
        return
    setattr(ctrl, "estimator", _AppliedTorque(estimator))  # noqa: B010 - its own slot
    try:
        yield
    finally:
        setattr(ctrl, "estimator", estimator)  # noqa: B010


@dataclass
class _Outcome:
    """How the run is going, then how it went (`ControlLoop.run`'s steps fill it in)."""

    limits: SafetyLimits
    kind: str = "completed"
    reason: str = "the duration ran out"
    t_event: float = 0.0
    ramped: bool = False
    plan: PlanCheck | None = None
    stages: _RobotStages | None = None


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
        phases: the soft start, the smooth stop, the hold and when the arm is at rest
            (`RunPhases`).
        preflight: check the whole plan before the first torque (`check_plan`): True, False,
            or a `PreflightSpec` (its bounds and the start envelope).
        realtime: the CPU, `SCHED_FIFO`, Ctrl-C and the progress bar (`RealtimeSpec`).
        info: free-form description stored in the log.
        **settings: any field of `RunPhases` (`soft_start`, `stop_time`, `hold_time`,
            `rest_speed`, `rest_timeout`), of `PreflightSpec` (`max_acceleration`,
            `payload`, `start_envelope`) or of `RealtimeSpec` (`cpu`, `fifo_priority`,
            `handle_sigint`, `progress`; `realtime_setup` for its `enabled`) by its name, as
            the loop has always taken them; they win over the records'.

    Raises:
        ConfigurationError: a non-positive duration, a stop that overlaps the soft start,
            safety limits of another size, a safety torque rate too close to the robot's, or
            an unknown setting.
    """

    def __init__(
        self,
        interface: RobotInterface,
        controller: Controller,
        reference: Reference,
        duration: float,
        *,
        safety: SafetyLimits | None = None,
        phases: RunPhases | None = None,
        preflight: bool | PreflightSpec = True,
        realtime: RealtimeSpec | None = None,
        info: dict[str, Any] | None = None,
        **settings: Any,
    ) -> None:
        self.interface = interface
        self.controller = controller
        self.reference = reference
        self.duration = check_dt(duration, "duration")
        self.period = check_dt(interface.control_period, "control_period")
        self.safety = self._limits(safety)
        checks = preflight if isinstance(preflight, PreflightSpec) else PreflightSpec(preflight)
        self.phases, self.checks, self.realtime = _settings(
            phases or RunPhases(), checks, realtime or RealtimeSpec(), settings
        )
        # a MoveTo ends at rest by itself: no stop segment
        stops = self.phases.stop_time > 0 and not hasattr(reference, "started_at")
        self._end = self.duration if stops else None
        time_warp(0.0, self.phases.soft_start, self._end, self.phases.stop_time)  # validates
        p, c, r = self.phases, self.checks, self.realtime  # as the loop's attributes too
        self.soft_start, self.stop_time, self.hold_time = p.soft_start, p.stop_time, p.hold_time
        self.rest_speed, self.rest_timeout = p.rest_speed, p.rest_timeout
        self.preflight, self.start_envelope = c.enabled, c.start_envelope
        self.max_acceleration, self.payload = c.max_acceleration, c.payload
        self.realtime_setup, self.cpu, self.fifo_priority = r.enabled, r.cpu, r.fifo_priority
        self.handle_sigint, self.progress = r.handle_sigint, r.progress
        self.info = dict(info or {})
        self._model = controller.robot.model
        self._data = self._model.createData()

    def _limits(self, safety: SafetyLimits | None) -> SafetyLimits:
        """The safety limits, the default's from the robot; checked against the robot's rate."""
        controller = self.controller
        robot_rate = float(self.interface.torque_rate_limit)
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
        return safety

    def ticks(self) -> tuple[int, int, int]:
        """`(n_track, n_ramp, n_plan)`: ticks of the run.

        The log's tracking ticks (at most), the last ticks (hold or ramp-down), and the
        planned ones (motion and hold).
        """
        dt = self.period
        n_ramp = max(1, round(self.safety.ramp_time / dt))
        n_track = round((self.duration + self.hold_time + self.rest_timeout) / dt) + 1
        n_plan = round((self.duration + self.hold_time) / dt) + 1
        return n_track, n_ramp, n_plan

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
        ctrl, iface = self.controller, self.interface
        n_track, n_ramp, _ = self.ticks()
        log = _Log(n_track + n_ramp, ctrl)
        self._warm_up()
        joint = isinstance(ctrl, JointController)
        table = self._tabulate(n_track) if joint and ctrl.robot.vector_space else None
        realtime = _Realtime(self.realtime_setup, self.cpu, self.fifo_priority)
        out = _Outcome(self.safety)
        with contextlib.ExitStack() as stack:
            stack.enter_context(_told_by_the_loop(ctrl))
            sigint = stack.enter_context(_SigintFlag(self.handle_sigint))
            stack.enter_context(iface)
            first = self._connect(out, table)
            with realtime:
                self._cycles(out, log, table, first, sigint)
            try:
                iface.stop()
            except Exception as exc:  # report it with the run rather than lose the log
                out.reason = f"{out.reason}; stop() failed: {type(exc).__name__}: {exc}"
        return self._result(out, log, realtime)

    def _connect(self, out: _Outcome, table: TabulatedReference | None) -> JointState | None:
        """The start: read it, cut the envelope, run the pre-flight, reset the controller.

        Returns the state in hand when the interface has no `start_state` (then it is the
        first tick's), else None (the first tick is read under the real-time setup).

        Raises:
            ConfigurationError: a state of another size than the controller's.
            PreflightError: the plan breaks a limit.
        """
        ctrl, iface = self.controller, self.interface
        start_state = getattr(iface, "start_state", None)
        first = start_state() if callable(start_state) else iface.read()
        if first.q.shape != (ctrl.nq,) or first.v.shape != (ctrl.nv,):
            raise ConfigurationError(
                f"the robot reports q {first.q.shape}, v {first.v.shape}; the controller "
                f"expects ({ctrl.nq},), ({ctrl.nv},)"
            )
        if self.start_envelope is not None:
            out.limits = out.limits.with_envelope_around(first.q, self.start_envelope)
        if self.preflight and (
            isinstance(ctrl, JointController) or getattr(ctrl, "task", None) is not None
        ):
            n_plan = self.ticks()[2]
            out.plan = self._check(self._started(first.q, table), n_plan, first.q, True)
        ctrl.reset()
        return None if callable(start_state) else first

    def _cycles(
        self,
        out: _Outcome,
        log: _Log,
        table: TabulatedReference | None,
        first: JointState | None,
        sigint: _SigintFlag,
    ) -> None:
        """Track, then the last ticks (the hold at rest, or the ramp-down); into `out`."""
        state = self.interface.read() if first is None else first
        layer = SafetyLayer(out.limits, self.period)
        # the law, its estimator and the layer's rate limit all start from the torque the
        # robot holds the arm with (`start_torque`)
        joint_held, log.held = self.start_torque(state)
        self.controller.hold(joint_held)
        layer.reset(log.held)
        io = RobotIO(self.interface, state)
        stages = out.stages = _RobotStages(
            self, io, self._started(state.q, table), layer, log, sigint
        )
        stages.last_told = joint_held
        bar = stages.bar = progress_bar(
            total=self.ticks()[2], desc="running", unit="cycle", disable=not self.progress
        )
        try:
            ControlCycle(stages).run()
            out.kind, out.reason = stages.end_kind, stages.end_reason
        except SafetyViolationError as exc:
            out.kind, out.reason = "violation", str(exc)
        except KeyboardInterrupt:
            out.kind, out.reason = "sigint", "Ctrl-C (KeyboardInterrupt)"
        except Exception as exc:
            out.kind = "interface" if io.failed else "exception"
            out.reason = f"{type(exc).__name__}: {exc}"
        finally:
            bar.close()
        out.t_event = stages.t
        if out.kind == "interface":
            return  # the robot cannot be reached: no ramp is possible
        stages.begin_ramp(out.kind == "completed")
        try:
            ControlCycle(stages).run()
            out.ramped = True
        except Exception as exc:
            out.reason = f"{out.reason}; the ramp-down failed: {type(exc).__name__}: {exc}"

    def _result(self, out: _Outcome, log: _Log, realtime: _Realtime) -> LoopRun:
        """The run's log, timing and stop report."""
        dt, k = self.period, log.k
        stop = StopReport(
            out.kind, out.reason, float(out.t_event), out.ramped, out.limits.ramp_time,
            float(log.t[k - 1]) if k else 0.0,
        )  # fmt: skip
        info = dict(
            self.info, interface=type(self.interface).__name__, stop=out.kind,
            stop_reason=out.reason, realtime=dict(realtime.notes),
        )  # fmt: skip
        layer = out.stages.layer if out.stages is not None else SafetyLayer(out.limits, dt)
        return LoopRun(
            log.result(dt, info), log.timing(dt), stop, log.t_track_end(), layer.clipped_steps,
            layer.rate_limited_steps, out.limits, out.plan,
        )  # fmt: skip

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
