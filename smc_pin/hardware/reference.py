"""`StartedReference`: a reference moved to start where the arm is, at rest.

The control loop does not know where a real arm stands until it reads it. It wraps the user's
reference so that

- the reference starts at the measured configuration (joint space: shifted by
  `q_0 ⊖ q_r(0)`) or at the measured frame pose (task space: translated by `p_0 − p_r(0)`,
  turned by `R_0 R_r(0)ᵀ`), so there is no jump in position;
- it starts with zero velocity and acceleration: time runs through a quintic warp `τ(t)` with
  `τ̇(0) = τ̈(0) = 0` that reaches full speed `τ̇ = 1` at `t = T_blend` and stays there
  (`τ(t) = t − T_blend/2` after), so derivatives are `ẋ = x'(τ) τ̇`, `ẍ = x''(τ) τ̇² + x'(τ) τ̈`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from smc_pin.errors import ConfigurationError
from smc_pin.trajectories import QuinticTrajectory

__all__ = ["MoveTo", "StartedReference", "TabulatedReference", "time_warp"]

Reference = Callable[[float], Sequence[Any]]


def time_warp(
    t: float, blend: float, end: float | None = None, end_blend: float = 0.0
) -> tuple[float, float, float]:
    """`(τ, τ̇, τ̈)` at `t` [s]: a soft start of `blend` [s], and optionally a smooth stop.

    The start: `τ̇` rises from 0 to 1 over `[0, blend]` (a quintic, `τ̈` continuous). The stop
    (when `end` is given): `τ̇` falls from 1 to 0 over `[end − end_blend, end]`, the start's
    profile mirrored, and the reference rests from `end` on (`τ̇ = τ̈ = 0`). `blend = 0`,
    `end = None`: `τ = t`.

    Raises:
        ConfigurationError: when the stop begins before the start has finished
            (`end − end_blend < blend`) or `end_blend < 0`.
    """
    if end is not None:
        if not end_blend >= 0.0 or end - end_blend < blend:
            raise ConfigurationError(
                f"the stop over [{end - end_blend:g}, {end:g}] s must begin after the "
                f"{blend:g} s soft start, with a stop time >= 0: make the duration at least "
                "the soft start plus the stop time"
            )
        if end_blend > 0.0 and t > end - end_blend:
            tau0 = time_warp(end - end_blend, blend)[0]
            if t >= end:
                return tau0 + 0.5 * end_blend, 0.0, 0.0
            x = (end - t) / end_blend  # 1 at the stop's start, 0 at its end
            x2 = x * x
            tau = tau0 + end_blend * (0.5 - x2 * x2 * (2.5 - 3.0 * x + x2))
            dtau = x2 * x * (10.0 - 15.0 * x + 6.0 * x2)
            ddtau = -30.0 * x2 * (1.0 - x) * (1.0 - x) / end_blend
            return tau, dtau, ddtau
        if t >= end:
            return time_warp(end, blend)[0], 0.0, 0.0
    if blend <= 0.0 or t >= blend:
        return t - 0.5 * blend, 1.0, 0.0
    if t <= 0.0:
        return 0.0, 0.0, 0.0
    x = t / blend
    x2 = x * x
    x3 = x2 * x
    tau = blend * x2 * x2 * (2.5 - 3.0 * x + x2)
    dtau = x3 * (10.0 - 15.0 * x + 6.0 * x2)
    ddtau = 30.0 * x2 * (1.0 - x) * (1.0 - x) / blend
    return tau, dtau, ddtau


class StartedReference:
    """A joint or task reference that starts at the measured state with zero velocity.

    Args:
        reference: `t ↦ (x_d, ẋ_d, ẍ_d)`: joint `(q_d (nq,), v_d (nv,), a_d (nv,))`, or task
            `(pose pin.SE3 or point (3,), twist (6,) or (3,), acceleration)` (LOCAL_WORLD_ALIGNED).
        start: the measured start: a configuration `(nq,)` (joint), a `pin.SE3` or a point
            `(3,)` (task).
        blend: the soft-start time `T_blend` [s], ≥ 0.
        model: joint space: the model, for `pin.difference`/`pin.integrate` (None: plain
            addition).
        end: if given, the reference comes to rest at `end` [s] (a smooth stop, zero velocity
            and acceleration, `time_warp`) and stays there.
        end_blend: the length of the stop [s].

    Raises:
        ConfigurationError: on a negative blend, a stop that overlaps the soft start, or a
            start that does not match the reference.
    """

    def __init__(
        self,
        reference: Reference,
        start: pin.SE3 | npt.ArrayLike,
        blend: float = 1.0,
        model: pin.Model | None = None,
        end: float | None = None,
        end_blend: float = 0.0,
    ) -> None:
        if not (math.isfinite(blend) and blend >= 0.0):
            raise ConfigurationError(f"blend must be finite and >= 0 [s], got {blend}")
        self.reference = reference
        self.blend = float(blend)
        self.end = None if end is None else float(end)
        self.end_blend = float(end_blend)
        time_warp(0.0, self.blend, self.end, self.end_blend)  # validates the stop
        self._model = model
        x0 = reference(0.0)[0]
        self._rotation: np.ndarray | None = None
        if isinstance(x0, pin.SE3):
            p0, R0 = (
                (np.asarray(start.translation), np.asarray(start.rotation))
                if isinstance(start, pin.SE3)
                else (np.asarray(start, dtype=float).reshape(3), np.asarray(x0.rotation))
            )
            self._rotation = R0 @ np.asarray(x0.rotation).T
            self._shift = p0 - np.asarray(x0.translation)
            self._kind = "pose"
        else:
            first = np.asarray(x0, dtype=float)
            s = np.asarray(start.translation if isinstance(start, pin.SE3) else start, float)
            if s.shape != first.shape:
                raise ConfigurationError(
                    f"start of shape {s.shape} does not match the reference's {first.shape}"
                )
            if model is not None and model.nq == first.shape[0]:
                self._shift = np.asarray(pin.difference(model, first, s))
                self._kind = "joint"
            else:
                self._shift = s - first
                self._kind = "vector"

    def __call__(self, t: float) -> tuple[Any, np.ndarray, np.ndarray]:
        """The shifted, warped reference `(x_d, ẋ_d, ẍ_d)` at time `t` [s]."""
        tau, dtau, ddtau = time_warp(t, self.blend, self.end, self.end_blend)
        x, dx, ddx = self.reference(tau)[:3]
        dx = np.asarray(dx, dtype=float)
        ddx = np.asarray(ddx, dtype=float)
        vel = dx * dtau
        acc = ddx * (dtau * dtau) + dx * ddtau
        if self._kind == "pose":
            R = self._rotation
            assert R is not None
            pose = pin.SE3(R @ np.asarray(x.rotation), np.asarray(x.translation) + self._shift)
            vel[3:] = R @ vel[3:]
            acc[3:] = R @ acc[3:]
            return pose, vel, acc
        if self._kind == "joint" and self._model is not None:
            return np.asarray(pin.integrate(self._model, np.asarray(x), self._shift)), vel, acc
        return np.asarray(x, dtype=float) + self._shift, vel, acc


class MoveTo:
    """A rest-to-rest move from wherever the arm is to `q_goal`, then held there.

    The control loop calls `started_at(q0)` with the measured configuration (instead of
    shifting the reference): the move is the `QuinticTrajectory` from `q0` to `q_goal` in
    `duration`, with zero velocity and acceleration at both ends. Use it to bring an arm to a
    known start before a run.

    Args:
        q_goal: the goal configuration `(nq,)` [rad].
        duration: the length of the move [s], > 0.
        model: the model (`pin.difference`; None: plain subtraction).

    Raises:
        ConfigurationError: on a wrong shape, a non-finite value or a non-positive duration.
    """

    def __init__(self, q_goal: npt.ArrayLike, duration: float, model: pin.Model | None = None):
        self.q_goal = np.array(q_goal, dtype=float)
        self.duration = float(duration)
        self.model = model
        self._hold = QuinticTrajectory(self.q_goal, self.q_goal, self.duration, model=model)

    def started_at(self, q0: npt.ArrayLike) -> QuinticTrajectory:
        """The move from the measured `q0` `(nq,)`."""
        return QuinticTrajectory(q0, self.q_goal, self.duration, model=self.model)

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Holding the goal (the move itself needs the start: `started_at`)."""
        ref = self._hold(t)
        return ref[0], ref[1], ref[2]


class TabulatedReference:
    """A joint reference sampled at every control tick before the run, plus a shift.

    Evaluating a trajectory costs several microseconds of interpreter time per cycle; a row
    lookup costs one. The loop tabulates the soft-started reference before it connects and
    sets `shift = q_0 − q_r(0)` once it has read the arm (vector-space joints only).

    Args:
        reference: `t ↦ (q_d (nq,), v_d (nv,), a_d (nv,))`, with `nq = nv`.
        period: the tick [s].
        samples: rows `t = 0, period, ..., (samples − 1)·period`; later times get the last row.

    Attributes:
        shift: added to every `q_d` `(nq,)` [rad] (zeros until set).
    """

    def __init__(self, reference: Reference, period: float, samples: int) -> None:
        if not (math.isfinite(period) and period > 0) or samples < 1:
            raise ConfigurationError("period must be > 0 and samples >= 1")
        first = reference(0.0)
        nq = np.asarray(first[0]).shape[0]
        self.period = float(period)
        self.q = np.empty((samples, nq))
        self.v = np.empty((samples, nq))
        self.a = np.empty((samples, nq))
        for k in range(samples):
            row = reference(k * self.period)
            self.q[k], self.v[k], self.a[k] = row[0], row[1], row[2]
        self.shift = np.zeros(nq)
        self._last = samples - 1

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The row of the tick nearest to `t` [s]: `(q_d + shift, v_d, a_d)`."""
        i = min(max(int(t / self.period + 0.5), 0), self._last)
        return self.q[i] + self.shift, self.v[i], self.a[i]
