"""The robot loop's stages: `RobotIO` (read, write, the state in hand) and one object a phase.

`ControlLoop` runs `_RobotStages` (the stages of `smc_pin.simulation.loop`) twice: through the
tracking phase, then through the last `n_ramp` ticks, either holding the arm at rest with the
law (a completed run) or ramping to the damping-only hold (any other end). What differs
between the phases is one object each, with the same three methods:

- `begin(state)`: whether this tick belongs to the phase (the ends: Ctrl-C, the arm at rest
  or not after the hold, the ramp's length), and its checks;
- `control(q, v)`: the torque the phase asks for (the law, or the ramp's mix);
- `actuate(u)`: what the safety layer sends of it (and, for the law, what its estimator and
  torque state are told).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from smc_pin.controllers import JointController, TaskController
from smc_pin.controllers.estimator import StateEstimator
from smc_pin.hardware.interface import JointState, RobotInterface
from smc_pin.hardware.safety import SafetyLayer
from smc_pin.simulation.loop import CycleStages

if TYPE_CHECKING:
    from smc_pin.hardware.loop import ControlLoop, _Log, _SigintFlag

__all__ = ["RAMP", "TRACK", "RobotIO"]

TRACK, RAMP = 0, 1
"""The phase of a logged tick: tracking (the hold at rest included), or the last ticks."""

Reference = Callable[[float], Sequence[Any]]


class RobotIO:
    """The robot's side of the loop: its reads and writes, and the state in hand.

    A state read is answered by exactly one write; the next `next()` reads again (and blocks
    to the robot's tick). `failed` is True while a read or a write is under way, so a failure
    there (the robot unreachable: no ramp is possible) is told from one elsewhere.

    Args:
        interface: the robot.
        state: the state in hand, not answered yet (the run's first).
    """

    def __init__(self, interface: RobotInterface, state: JointState) -> None:
        self.interface = interface
        self.state = state
        self.t0 = state.t
        self.pending = True
        self.failed = False

    def next(self) -> JointState:
        """The state to answer: the one in hand if not answered yet, else the next tick's."""
        if not self.pending:
            self.failed = True
            self.state = self.interface.read()
            self.failed, self.pending = False, True
        return self.state

    def write(self, tau: npt.ArrayLike) -> None:
        """Send `tau` `(nv,)` [N·m]: the answer to the state in hand."""
        self.failed = True
        self.interface.write(tau)
        self.failed = self.pending = False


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


class _LawPhase:
    """The law runs on the reference; its torque passes the safety layer (tracking)."""

    kind = TRACK
    mixes = False  # the log's `u` is the law's

    def __init__(self, stages: _RobotStages) -> None:
        self.s = stages

    def done(self) -> bool:
        """Whether the phase is over before its next tick is read."""
        return False

    def begin(self, state: JointState) -> bool:
        """Whether `state`'s tick belongs to the phase; its checks (they may raise)."""
        s = self.s
        if s.sigint.raised:
            s.end_kind, s.end_reason = "sigint", "Ctrl-C (SIGINT)"
            return False
        if self._ended(state):
            return False
        s.layer.check_state(state.q, state.v)
        s.stepped_by_the_period(state)
        return True

    def _ended(self, state: JointState) -> bool:
        """The end of tracking: at rest after the hold, or not at rest in time."""
        s = self.s
        out_of_log = s.rec.k >= s.n_track
        if not (s.t > s.t_hold_end or out_of_log):
            return False
        speed = float(np.max(np.abs(state.v))) if state.v.size else 0.0
        if speed <= s.rest_speed:
            s.end_reason = f"the arm is at rest after the hold (max |v| = {speed:.4f} rad/s)"
            return True
        if s.t > s.t_rest_end or out_of_log:
            s.end_kind = "not_at_rest"
            s.end_reason = (
                f"the arm was not at rest {s.t_rest_end - s.t_hold_end:g} s after the hold: "
                f"max |v| = {speed:.4f} rad/s > {s.rest_speed} rad/s"
            )
            return True
        return False

    def control(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        s = self.s
        ref = s.ref = s.ref_fn(s.t)
        u: np.ndarray = s.ctrl.step(q, v, ref[0], ref[1], ref[2], s.h)
        return u

    def actuate(self, u: np.ndarray) -> np.ndarray:
        s = self.s
        layer = s.layer
        acted_before = layer.clipped_steps + layer.rate_limited_steps
        sent = layer.command(u, s.g if s.compensate else None)
        told = sent + s.g if s.compensate else sent
        if s.applied is not None:
            s.applied.told(told)
            s.last_told = told
        if layer.clipped_steps + layer.rate_limited_steps > acted_before:
            # the layer changed the torque: a rate-aware law's torque state continues from what
            # the joint received, not from what it asked (no windup against the layer)
            s.ctrl.sync(told)
        return sent


class _HoldAtRest(_LawPhase):
    """After a completed run: the law keeps holding the rested reference, `n_ramp` ticks."""

    kind = RAMP

    def done(self) -> bool:
        return self.s.j >= self.s.n_ramp

    def begin(self, state: JointState) -> bool:
        self.s.stepped_by_the_period(state)
        return True


class _RampDown:
    """After any other end: the torque goes to the damping-only hold over `n_ramp` ticks."""

    kind = RAMP
    mixes = True  # the log's `u` is the joint torque of the mix

    def __init__(self, stages: _RobotStages) -> None:
        self.s = stages

    def done(self) -> bool:
        return self.s.j >= self.s.n_ramp

    def begin(self, state: JointState) -> bool:
        return True

    def _weight(self) -> float:
        return 1.0 - (self.s.j + 1) / self.s.n_ramp

    def control(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        s = self.s
        try:
            s.ref = s.ref_fn(s.t)
        except Exception:
            s.ref = None
        hold = s.g - s.damping * v
        start = s.ramp_start + (s.g if s.compensate else 0.0)
        w = self._weight()
        mix: np.ndarray = w * start + (1.0 - w) * hold
        return mix

    def actuate(self, u: np.ndarray) -> np.ndarray:
        s = self.s
        hold = s.g - s.damping * s.io.state.v
        return s.layer.ramp(s.ramp_start, hold, self._weight(), s.g if s.compensate else None)


class _RobotStages(CycleStages):
    """`ControlLoop`'s stages (`smc_pin.simulation.loop`), paced by the robot's clock.

    sensor: the robot's next state (`RobotIO.next` blocks to its tick; the first is in hand)
    and the phase's `begin`; controller: the phase's torque (the law stepped by the measured
    period, or the ramp's mix); safety: the phase's `actuate` through the `SafetyLayer`;
    robot: `RobotIO.write`; log: the row.
    """

    def __init__(
        self,
        loop: ControlLoop,
        io: RobotIO,
        ref_fn: Reference,
        layer: SafetyLayer,
        log: _Log,
        sigint: _SigintFlag,
    ) -> None:
        ctrl = loop.controller
        self.io, self.ctrl, self.ref_fn, self.layer, self.rec = io, ctrl, ref_fn, layer, log
        estimator = getattr(ctrl, "estimator", None)
        self.applied: _AppliedTorque | None = (
            estimator if isinstance(estimator, _AppliedTorque) else None
        )
        self.sigint = sigint
        self.dt = loop.period
        self.n_track, self.n_ramp = loop.ticks()[:2]
        self.compensate = bool(io.interface.compensates_gravity)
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
        self.phase: _LawPhase | _RampDown = _LawPhase(self)
        self.t = self.prev_t = 0.0
        self.h = self.dt
        self.ref: Sequence[Any] | None = None
        self.g = np.zeros(ctrl.nv)
        self.tick = self.compute = 0.0
        self.j = 0
        self.ramp_start = np.zeros(ctrl.nv)
        self.prev_q, self.prev_v = io.state.q.copy(), io.state.v.copy()
        self.last_told = np.zeros(ctrl.nv)
        self.end_kind, self.end_reason = "completed", "the arm is at rest"

    @property
    def state(self) -> JointState:
        """The state in hand."""
        return self.io.state

    def begin_ramp(self, completed: bool) -> None:
        """Start the last `n_ramp` ticks.

        After a completed run (the arm at rest): the law keeps holding it on the rested
        reference, and the robot is stopped after (a ramp away from the torque that holds it
        would let it move). After anything else: the ramp-down to the damping-only hold.
        """
        self.phase = _HoldAtRest(self) if completed else _RampDown(self)
        self.j = 0
        self.ramp_start = self.layer.last

    def stepped_by_the_period(self, state: JointState) -> None:
        """The law's step `h`: the robot's period that passed; missed ticks to the estimator."""
        self.h = (self.t - self.prev_t) if self.rec.k else self.dt
        missed = round(self.h / self.dt) - 1
        if missed > 0 and self.applied is not None:
            self._fill(missed, state)

    def _fill(self, missed: int, state: JointState) -> None:
        """The estimator through the ticks it did not see, under the torque the robot held."""
        assert self.applied is not None
        for i in range(1, missed + 1):
            w = i / (missed + 1)
            q = (
                self.prev_q + w * (state.q - self.prev_q)
                if self.vector_space
                else np.asarray(pin.interpolate(self.model, self.prev_q, state.q, w))
            )
            v = self.prev_v + w * (state.v - self.prev_v)
            self.applied.update(q, v)
            self.applied.told(self.last_told)

    def sense(self) -> tuple[np.ndarray, np.ndarray] | None:
        if self.phase.done():
            return None
        state = self.io.next()
        self.tick = time.perf_counter()
        self.t = state.t - self.io.t0
        if not self.phase.begin(state):
            return None
        return state.q, state.v

    def control(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        finite = bool(np.isfinite(q).all())
        self.g = self.gravity_of(q) if finite else np.zeros(self.ctrl.nv)
        return self.phase.control(q, v)

    def actuate(self, u: np.ndarray) -> np.ndarray:
        return self.phase.actuate(u)

    def apply(self, tau: np.ndarray) -> None:
        self.compute = time.perf_counter() - self.tick
        self.io.write(tau)

    def log(self, u: np.ndarray, tau: np.ndarray) -> None:
        rec, state, ref, k = self.rec, self.io.state, self.ref, self.rec.k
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
        phase = self.phase
        rec.u[k] = (tau + self.g if self.compensate else tau) if phase.mixes else u
        rec.sent[k], rec.s[k] = tau, self.ctrl.s
        rec.eta[k], rec.sigma[k] = self.ctrl.eta, self.ctrl.sigma
        rec.compute[k], rec.robot_dt[k] = self.compute, (self.t - self.prev_t) if k else 0.0
        rec.success[k], rec.phase[k] = state.success_rate, phase.kind
        rec.k = k + 1
        self.prev_t = self.t
        self.prev_q, self.prev_v = state.q, state.v
        if phase.kind == RAMP:
            self.j += 1
        elif self.bar is not None and rec.k % 250 == 0:
            self.bar.update(250)
