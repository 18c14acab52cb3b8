"""`ControlLoop`: a controller driving a robot through a `RobotInterface`, safely.

The robot gives the clock: every cycle is `read()` (blocks to the robot's tick), the
controller's step, the safety layer, `write()`. There is no sleep anywhere. The loop

- moves the reference to start at the measured state with zero velocity (`StartedReference`);
- takes the controller's model gravity `g(q)` out of the command when the robot compensates
  gravity itself;
- passes every command through the `SafetyLayer` and checks every measured state;
- on completion, a safety violation, an exception in the controller or Ctrl-C (SIGINT) ramps
  the torque over `ramp_time` to a damping-only hold, then calls `stop()`, and says why;
- logs every cycle in the simulator's `SimulationResult` format, plus its timing.
"""

from __future__ import annotations

import gc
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
from tqdm import tqdm

from smc_pin._validation import check_dt
from smc_pin.controllers import Controller, JointController, TaskController
from smc_pin.errors import ConfigurationError
from smc_pin.hardware.interface import JointState, RobotInterface
from smc_pin.hardware.reference import StartedReference, TabulatedReference
from smc_pin.hardware.safety import SafetyLayer, SafetyLimits, SafetyViolationError
from smc_pin.simulation import SimulationResult

__all__ = ["STOP_KINDS", "ControlLoop", "LoopRun", "LoopTiming", "StopReport"]

Reference = Callable[[float], Sequence[Any]]

STOP_KINDS = ("completed", "violation", "sigint", "exception", "interface")

_TRACK, _RAMP = 0, 1


@dataclass(frozen=True)
class StopReport:
    """Why and how a run ended.

    Attributes:
        kind: one of `STOP_KINDS`: `"completed"` (the duration ran out), `"violation"` (the
            safety layer), `"sigint"` (Ctrl-C), `"exception"` (the controller or reference
            raised), `"interface"` (the robot's read or write failed: no ramp is possible).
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
    """

    compute_s: np.ndarray
    robot_dt: np.ndarray
    success_rate: np.ndarray
    tau_sent: np.ndarray
    phase: np.ndarray
    period: float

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

    def save(self, path: str | Path) -> Path:
        """Write every array to an `.npz` file."""
        out = Path(path)
        np.savez(
            out,
            compute_s=self.compute_s,
            robot_dt=self.robot_dt,
            success_rate=self.success_rate,
            tau_sent=self.tau_sent,
            phase=self.phase,
            period=np.array(self.period),
        )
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
    """

    result: SimulationResult
    timing: LoopTiming
    stop: StopReport
    t_track_end: float
    clipped_steps: int
    rate_limited_steps: int
    limits: SafetyLimits = field(repr=False)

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
        """The largest rate of the sent torque over the run [N·m/s] (0 if one sample)."""
        tau = self.timing.tau_sent
        if len(tau) < 2:
            return float(np.max(np.abs(tau)) / self.timing.period) if len(tau) else 0.0
        first = float(np.max(np.abs(tau[0])))  # from the zero torque before the run
        return max(first, float(np.max(np.abs(np.diff(tau, axis=0))))) / self.timing.period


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


class _NoGc:
    """No cyclic garbage collection inside the loop (its pauses reach milliseconds).

    Arrays are freed by reference counting all the same; the collector runs once before and
    is restored after.
    """

    def __enter__(self) -> _NoGc:
        self._was_enabled = gc.isenabled()
        gc.collect()
        gc.disable()
        return self

    def __exit__(self, *exc: object) -> None:
        if self._was_enabled:
            gc.enable()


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
        duration: tracking time [s]; the ramp-down follows.
        safety: the limits; default `SafetyLimits.for_robot(controller.robot)` with the
            interface's torque rate limit.
        soft_start: the reference's soft start [s] (zero velocity at the start).
        start_envelope: if given, the position envelope is also cut to the measured start
            `± start_envelope` [rad] (`SafetyLimits.with_envelope_around`).
        handle_sigint: turn Ctrl-C into a clean ramp-down (main thread only).
        progress: show a progress bar (updated every 250 cycles).
        info: free-form description stored in the log.

    Raises:
        ConfigurationError: a non-positive duration, or safety limits of another size.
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
        start_envelope: float | None = None,
        handle_sigint: bool = True,
        progress: bool = False,
        info: dict[str, Any] | None = None,
    ) -> None:
        self.interface = interface
        self.controller = controller
        self.reference = reference
        self.duration = check_dt(duration, "duration")
        self.period = check_dt(interface.control_period, "control_period")
        if safety is None:
            safety = SafetyLimits.for_robot(
                controller.robot, torque_rate=interface.torque_rate_limit
            )
        if safety.nv != controller.nv or safety.q_lower.shape[0] != controller.nq:
            raise ConfigurationError(
                f"safety limits for nv={safety.nv}, nq={safety.q_lower.shape[0]}; the controller "
                f"has nv={controller.nv}, nq={controller.nq}"
            )
        if safety.torque_rate > interface.torque_rate_limit:
            raise ConfigurationError(
                f"safety torque_rate {safety.torque_rate} N·m/s exceeds the robot's limit "
                f"{interface.torque_rate_limit}"
            )
        self.safety = safety
        self.soft_start = float(soft_start)
        if start_envelope is not None and not start_envelope > 0:
            raise ConfigurationError(f"start_envelope must be > 0 [rad], got {start_envelope}")
        self.start_envelope = start_envelope
        self.handle_sigint = handle_sigint
        self.progress = progress
        self.info = dict(info or {})
        self._model = controller.robot.model
        self._data = self._model.createData()

    def _gravity(self, q: np.ndarray) -> np.ndarray:
        return np.asarray(pin.computeGeneralizedGravity(self._model, self._data, q))

    def run(self) -> LoopRun:
        """Connect, track for `duration`, ramp down, stop; the log and why it ended.

        Raises:
            ConfigurationError: the robot's state does not match the controller's size (the
                robot is stopped first).
            HardwareError: the robot could not be reached (from the interface).
        """
        ctrl, iface, dt = self.controller, self.interface, self.period
        nq, nv, m = ctrl.nq, ctrl.nv, ctrl.eta.shape[0]
        joint = isinstance(ctrl, JointController)
        task = ctrl if isinstance(ctrl, TaskController) else None
        k_task = task.task_dim if task is not None else 0
        n_ramp = max(1, round(self.safety.ramp_time / dt))
        cap = round(self.duration / dt) + 1 + n_ramp
        t_rec = np.zeros(cap)
        q_rec, v_rec = np.zeros((cap, nq)), np.zeros((cap, nv))
        qd_rec, vd_rec = np.full((cap, nq), np.nan), np.full((cap, nv), np.nan)
        qe_rec, u_rec, s_rec = np.full((cap, nv), np.nan), np.zeros((cap, nv)), np.zeros((cap, nv))
        eta_rec, sig_rec = np.zeros((cap, m)), np.zeros((cap, 2))
        x_rec = np.zeros((cap, 3 if task is not None else 0))
        xe_rec = np.zeros((cap, k_task))
        comp_rec, rdt_rec = np.zeros(cap), np.zeros(cap)
        sr_rec, sent_rec = np.full(cap, np.nan), np.zeros((cap, nv))
        phase_rec = np.zeros(cap, dtype=np.int8)
        limits = self.safety
        layer = SafetyLayer(limits, dt)
        compensate = bool(iface.compensates_gravity)
        damping = self.safety.hold_damping
        vector_space = ctrl.robot.vector_space
        model = self._model
        k = 0
        kind, reason, t_event, ramped = "completed", "the duration ran out", 0.0, False

        def record(
            state: JointState,
            t: float,
            prev_t: float,
            ref: Sequence[Any] | None,
            u: np.ndarray,
            sent: np.ndarray,
            compute: float,
            phase: int,
        ) -> None:
            nonlocal k
            t_rec[k], q_rec[k], v_rec[k] = t, state.q, state.v
            if joint and ref is not None:
                qd_rec[k], vd_rec[k] = ref[0], ref[1]
                qe_rec[k] = (
                    state.q - ref[0] if vector_space else pin.difference(model, ref[0], state.q)
                )
            if task is not None:
                x_rec[k] = task.frame_position(state.q)
                if ref is not None:
                    xe_rec[k] = task.task_error_at(state.q, ref[0])
            u_rec[k], sent_rec[k], s_rec[k] = u, sent, ctrl.s
            eta_rec[k], sig_rec[k] = ctrl.eta, ctrl.sigma
            comp_rec[k], rdt_rec[k] = compute, (t - prev_t) if k else 0.0
            sr_rec[k], phase_rec[k] = state.success_rate, phase
            k += 1

        self._warm_up()
        table = self._tabulate(cap) if joint and vector_space else None
        with _SigintFlag(self.handle_sigint) as sigint, _NoGc(), iface:
            state = iface.read()
            if state.q.shape != (nq,) or state.v.shape != (nv,):
                raise ConfigurationError(
                    f"the robot reports q {state.q.shape}, v {state.v.shape}; the controller "
                    f"expects ({nq},), ({nv},)"
                )
            t0 = state.t
            if self.start_envelope is not None:
                limits = limits.with_envelope_around(state.q, self.start_envelope)
                layer = SafetyLayer(limits, dt)
            start: Any = state.q.copy()
            if task is not None:
                from smc_pin.trajectories import frame_pose

                start = frame_pose(ctrl.robot, state.q, task.frame)
            started_at = getattr(self.reference, "started_at", None)
            ref_fn: Reference
            if callable(started_at):
                ref_fn = started_at(state.q.copy())
            elif table is not None:
                table.shift[:] = state.q - np.asarray(self.reference(0.0)[0], dtype=float)
                ref_fn = table
            else:
                ref_fn = StartedReference(self.reference, start, self.soft_start, model=model)
            ctrl.reset()
            n_track = cap - n_ramp
            bar = tqdm(total=n_track, desc="running", unit="cycle", disable=not self.progress)
            prev_t, t, ref = 0.0, 0.0, None
            io = False
            pending = True  # the state in hand has not been answered by a write yet
            t_end = self.duration + 0.5 * dt
            try:
                while True:
                    tick = time.perf_counter()
                    t = state.t - t0
                    if sigint.raised:
                        kind, reason = "sigint", "Ctrl-C (SIGINT)"
                        break
                    if k >= n_track or t > t_end:
                        break
                    layer.check_state(state.q, state.v)
                    ref = ref_fn(t)
                    u = ctrl.step(state.q, state.v, ref[0], ref[1], ref[2], dt)
                    tau = u - self._gravity(state.q) if compensate else u
                    sent = layer.command(tau)
                    compute = time.perf_counter() - tick
                    io = True
                    iface.write(sent)
                    io = pending = False
                    record(state, t, prev_t, ref, u, sent, compute, _TRACK)
                    if k % 250 == 0:
                        bar.update(250)
                    prev_t = t
                    io = True
                    state = iface.read()
                    io, pending = False, True
            except SafetyViolationError as exc:
                kind, reason = "violation", str(exc)
            except KeyboardInterrupt:
                kind, reason = "sigint", "Ctrl-C (KeyboardInterrupt)"
            except Exception as exc:
                kind = "interface" if io else "exception"
                reason = f"{type(exc).__name__}: {exc}"
            finally:
                bar.close()
            t_event = t
            t_track_end = float(t_rec[k - 1]) if k else 0.0
            if kind != "interface":
                ramped, reason = self._ramp(
                    iface,
                    layer,
                    state,
                    pending,
                    t0,
                    prev_t,
                    ref_fn,
                    n_ramp,
                    damping,
                    compensate,
                    record,
                    reason,
                )
            try:
                iface.stop()
            except Exception as exc:  # report it with the run rather than lose the log
                reason = f"{reason}; stop() failed: {type(exc).__name__}: {exc}"
        stop = StopReport(
            kind,
            reason,
            float(t_event),
            ramped,
            limits.ramp_time,
            float(t_rec[k - 1]) if k else 0.0,
        )
        sl = slice(0, k)
        info = dict(self.info, interface=type(iface).__name__, stop=kind, stop_reason=reason)
        result = SimulationResult(
            t=t_rec[sl], q=q_rec[sl], v=v_rec[sl], q_d=qd_rec[sl], v_d=vd_rec[sl],
            q_error=qe_rec[sl], u=u_rec[sl], s=s_rec[sl], eta=eta_rec[sl], sigma=sig_rec[sl],
            control_dt=dt, plant_dt=dt, x=x_rec[sl], x_error=xe_rec[sl], info=info,
        )  # fmt: skip
        timing = LoopTiming(comp_rec[sl], rdt_rec[sl], sr_rec[sl], sent_rec[sl], phase_rec[sl], dt)
        return LoopRun(
            result,
            timing,
            stop,
            t_track_end,
            layer.clipped_steps,
            layer.rate_limited_steps,
            limits,
        )

    _MAX_TABLE = 600_000  # ten minutes at 1 kHz: 100 MB for seven joints

    def _tabulate(self, samples: int) -> TabulatedReference | None:
        """The soft-started joint reference at every tick, computed before connecting."""
        if samples > self._MAX_TABLE or hasattr(self.reference, "started_at"):
            return None
        origin = np.asarray(self.reference(0.0)[0], dtype=float)
        if origin.shape != (self.controller.nq,):
            return None
        warped = StartedReference(self.reference, origin, self.soft_start)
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
        self._gravity(q)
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
        layer.command(zero)
        layer.ramp(zero, zero, 0.5)

    def _ramp(
        self,
        iface: RobotInterface,
        layer: SafetyLayer,
        state: JointState,
        pending: bool,
        t0: float,
        prev_t: float,
        ref_fn: Reference,
        n_ramp: int,
        damping: np.ndarray,
        compensate: bool,
        record: Callable[..., None],
        reason: str,
    ) -> tuple[bool, str]:
        """Ramp from the last sent torque to the damping-only hold over `n_ramp` ticks.

        If the state in hand has been read but not answered (`pending`), the first ramp command
        answers it; else a fresh state is read first. Returns whether the ramp ran to its end,
        and the reason (extended on a failure).
        """
        start = layer.last
        try:
            if not pending:
                state = iface.read()
            for j in range(n_ramp):
                tick = time.perf_counter()
                t = state.t - t0
                hold = -damping * state.v
                g = self._gravity(state.q) if np.all(np.isfinite(state.q)) else None
                if not compensate and g is not None:
                    hold = hold + g
                sent = layer.ramp(start, hold, 1.0 - (j + 1) / n_ramp)
                compute = time.perf_counter() - tick
                iface.write(sent)
                try:
                    ref = ref_fn(t)
                except Exception:
                    ref = None
                u = sent + g if (compensate and g is not None) else sent
                record(state, t, prev_t, ref, u, sent, compute, _RAMP)
                prev_t = t
                if j + 1 < n_ramp:
                    state = iface.read()
        except Exception as exc:
            return False, f"{reason}; the ramp-down failed: {type(exc).__name__}: {exc}"
        return True, reason
