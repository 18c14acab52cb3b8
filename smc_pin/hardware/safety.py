"""The safety layer that stands between a controller and a real robot.

Every limit applies to the torque the joint receives. The controller's torque `u` includes
gravity (it is the joint torque of its model); a robot that adds gravity itself (Franka:
`RobotInterface.compensates_gravity`) is sent `u − g(q)` and the joint receives that plus the
robot's `g(q)`. Before every write, `SafetyLayer.command(u, gravity)` turns `u` into the torque
sent:

1. a non-finite torque (NaN, Inf) is rejected: `SafetyViolationError`, nothing is sent;
2. the joint torque is clipped to `effort_fraction` of each joint's effort limit;
3. the gravity the robot adds (`gravity`, None for none) is taken out: that is what is sent;
4. the change of the sent torque from the last one is limited to `torque_rate · period` per
   joint (the robot checks the rate of what it is sent, and a faster command aborts a Franka
   motion). The rate limit wins over the clip: a joint torque outside the clip (the first
   ticks of a robot whose own gravity exceeds it, which the pre-flight refuses) is brought
   inside at the rate limit's pace, never by a jump.

`SafetyLayer.check_state` watches the measured state: a non-finite value, a joint outside the
position envelope or faster than its velocity bound raises `SafetyViolationError`. The control
loop answers every violation by `ramp`: the joint torque goes linearly, over `ramp_time`, from
the last one to the damping-only hold `g(q) − D q̇`, clipped and rate limited like every other
command (the robot's own gravity taken out in the same way), and then the robot is stopped.
The default `torque_rate` keeps `TORQUE_RATE_MARGIN` below Franka's 1000 N·m/s.
docs/hardware.md says what this does and does not promise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from smc_pin._jit import jit
from smc_pin._validation import as_vector
from smc_pin.errors import ConfigurationError, SmcPinError
from smc_pin.robot import Robot

__all__ = ["TORQUE_RATE_MARGIN", "SafetyLayer", "SafetyLimits", "SafetyViolationError"]

TORQUE_RATE_MARGIN = 1e-3
"""How far [N·m/s] the layer's default torque rate stays below the robot's limit (Franka:
`1000 − 1e-3`, libfranka's `kMaxTorqueRate`)."""

_DEFAULT_RATE = 1000.0 - TORQUE_RATE_MARGIN

_RATE_TOLERANCE = 1e-9
"""[N·m] a rate-limit cut this small (rounding in a law that plans to the same limit) is not
counted in `rate_limited_steps`; the torque sent is cut all the same."""


class SafetyViolationError(SmcPinError, RuntimeError):
    """A torque or a measured state broke the safety limits; the loop ramps down and stops."""


def _vector(x: npt.ArrayLike, n: int, name: str, *, positive: bool = False) -> np.ndarray:
    try:
        out = np.array(np.broadcast_to(np.asarray(x, dtype=float), (n,)), dtype=float)
    except (TypeError, ValueError):
        raise ConfigurationError(f"{name} must be a scalar or have shape ({n},)") from None
    if np.any(np.isnan(out)):
        raise ConfigurationError(f"{name} must not hold NaN")
    if positive and np.any(out <= 0):
        raise ConfigurationError(f"{name} must be > 0 on every joint, got {out}")
    return out


@dataclass(frozen=True)
class SafetyLimits:
    """The limits the safety layer enforces.

    Attributes:
        effort_limit: the robot's effort limits `(nv,)` [N·m], > 0.
        effort_fraction: torques are clipped to this fraction of `effort_limit`, in (0, 1].
        torque_rate: the largest change of the sent torque per second [N·m/s], > 0 (may be
            `math.inf`); default `1000 − TORQUE_RATE_MARGIN`, below Franka's 1000.
        q_lower: lower edge of the position envelope `(nq,)` [rad] (−inf: unbounded).
        q_upper: upper edge of the position envelope `(nq,)` [rad] (+inf: unbounded).
        v_max: velocity bound `(nv,)` [rad/s], > 0.
        ramp_time: the ramp-down to the damping-only hold lasts this long [s], > 0; at least
            `effort_fraction · max(effort_limit) / torque_rate`, so that the rate limit lets a
            torque at its clip reach the hold in time.
        hold_damping: `D` of the hold torque `−D q̇` `(nv,)` [N·m·s/rad], ≥ 0.

    Raises:
        ConfigurationError: on a wrong shape, a value out of range, an empty envelope or a
            ramp too short for the rate limit.
    """

    effort_limit: np.ndarray
    q_lower: np.ndarray
    q_upper: np.ndarray
    v_max: np.ndarray
    hold_damping: np.ndarray
    effort_fraction: float = 0.9
    torque_rate: float = _DEFAULT_RATE
    ramp_time: float = 0.2

    def __post_init__(self) -> None:
        effort = np.asarray(self.effort_limit, dtype=float)
        nv = effort.shape[0] if effort.ndim == 1 else 0
        if nv == 0:
            raise ConfigurationError("effort_limit must be a non-empty vector (nv,) [N·m]")
        object.__setattr__(self, "effort_limit", _vector(effort, nv, "effort_limit", positive=True))
        object.__setattr__(self, "v_max", _vector(self.v_max, nv, "v_max", positive=True))
        damping = _vector(self.hold_damping, nv, "hold_damping")
        if np.any(damping < 0) or not np.all(np.isfinite(damping)):
            raise ConfigurationError(f"hold_damping must be finite and >= 0, got {damping}")
        object.__setattr__(self, "hold_damping", damping)
        lower = np.array(self.q_lower, dtype=float).reshape(-1)
        upper = np.array(self.q_upper, dtype=float).reshape(-1)
        if lower.shape != upper.shape or np.any(np.isnan(lower)) or np.any(np.isnan(upper)):
            raise ConfigurationError("q_lower and q_upper must have the same shape (nq,), no NaN")
        if np.any(lower >= upper):
            raise ConfigurationError(
                f"the position envelope is empty on entries {np.flatnonzero(lower >= upper)}"
            )
        object.__setattr__(self, "q_lower", lower)
        object.__setattr__(self, "q_upper", upper)
        fraction = float(self.effort_fraction)
        if not 0.0 < fraction <= 1.0:
            raise ConfigurationError(f"effort_fraction must be in (0, 1], got {fraction}")
        rate = float(self.torque_rate)
        if not rate > 0.0:
            raise ConfigurationError(f"torque_rate must be > 0 [N·m/s], got {rate}")
        ramp = float(self.ramp_time)
        if not (math.isfinite(ramp) and ramp > 0.0):
            raise ConfigurationError(f"ramp_time must be finite and > 0 [s], got {ramp}")
        needed = fraction * float(np.max(self.effort_limit)) / rate
        if ramp < needed:
            raise ConfigurationError(
                f"ramp_time={ramp} s is shorter than the {needed:.4g} s the torque rate limit "
                f"({rate} N·m/s) needs to bring a clipped torque to the hold"
            )
        object.__setattr__(self, "effort_fraction", fraction)
        object.__setattr__(self, "torque_rate", rate)
        object.__setattr__(self, "ramp_time", ramp)

    @property
    def nv(self) -> int:
        """Number of joints."""
        return int(self.effort_limit.shape[0])

    @property
    def torque_clip(self) -> np.ndarray:
        """`effort_fraction · effort_limit` `(nv,)` [N·m]."""
        return self.effort_fraction * self.effort_limit

    @classmethod
    def for_robot(
        cls,
        robot: Robot,
        *,
        effort_fraction: float = 0.9,
        torque_rate: float = _DEFAULT_RATE,
        position_margin: float = 0.05,
        velocity_fraction: float = 0.8,
        ramp_time: float | None = None,
        hold_bandwidth: float = 10.0,
        q_ref: npt.ArrayLike | None = None,
    ) -> SafetyLimits:
        """Limits from the robot's URDF.

        Args:
            robot: the controller's model (its effort, position and velocity limits).
            effort_fraction: see the class.
            torque_rate: see the class [N·m/s].
            position_margin: the envelope is the URDF position range shrunk by this much at
                each end [rad]; joints without finite limits (or with `nq ≠ 1`) are unbounded.
            velocity_fraction: `v_max` is this fraction of the URDF velocity limits (joints
                without one: 2 rad/s).
            ramp_time: see the class [s]; default 0.2, or the time the rate limit needs to bring
                the largest clipped torque to the hold, rounded up to the millisecond.
            hold_bandwidth: `D_jj = hold_bandwidth · M_jj(q_ref)` [1/s], the hold's damping per
                unit of the joint's own inertia.
            q_ref: where the inertia is taken (default `robot.home()`).

        Raises:
            ConfigurationError: when the URDF has no positive effort limit on some joint, or a
                value is out of range.
        """
        effort = robot.effort_limit
        if effort.shape[0] != robot.nv or np.any(~(effort > 0)) or not np.all(np.isfinite(effort)):
            raise ConfigurationError(
                f"{robot.name}: the URDF needs a positive effort limit on every joint, got "
                f"{effort}; give SafetyLimits explicitly"
            )
        if position_margin < 0 or not math.isfinite(position_margin):
            raise ConfigurationError(f"position_margin must be >= 0, got {position_margin}")
        if not 0.0 < velocity_fraction <= 1.0:
            raise ConfigurationError(
                f"velocity_fraction must be in (0, 1], got {velocity_fraction}"
            )
        model = robot.model
        lower = np.full(robot.nq, -np.inf)
        upper = np.full(robot.nq, np.inf)
        for jid in range(1, model.njoints):
            joint = model.joints[jid]
            iq = joint.idx_q
            lo, hi = float(model.lowerPositionLimit[iq]), float(model.upperPositionLimit[iq])
            if joint.nq == 1 and math.isfinite(lo) and math.isfinite(hi) and lo < hi:
                margin = min(position_margin, 0.25 * (hi - lo))
                lower[iq], upper[iq] = lo + margin, hi - margin
        vel = robot.velocity_limit
        vel = np.where(np.isfinite(vel) & (vel > 0), vel, 2.0)
        if ramp_time is None:
            needed = effort_fraction * float(np.max(effort)) / float(torque_rate)
            ramp_time = max(0.2, math.ceil(needed * 1e3) / 1e3)
        q = robot.home() if q_ref is None else as_vector(q_ref, robot.nq, "q_ref")
        inertia = np.diag(pin.crba(model, model.createData(), q)).copy()
        return cls(
            effort_limit=effort,
            q_lower=lower,
            q_upper=upper,
            v_max=velocity_fraction * vel,
            hold_damping=float(hold_bandwidth) * inertia,
            effort_fraction=effort_fraction,
            torque_rate=torque_rate,
            ramp_time=ramp_time,
        )

    def with_envelope_around(self, q0: npt.ArrayLike, half_width: float) -> SafetyLimits:
        """The same limits with the position envelope cut to `q0 ± half_width` [rad].

        Raises:
            ConfigurationError: if `half_width` is not > 0 or `q0` lies outside the envelope.
        """
        q = np.asarray(q0, dtype=float).reshape(-1)
        if q.shape != self.q_lower.shape:
            raise ConfigurationError(f"q0 must have shape {self.q_lower.shape}, got {q.shape}")
        if not half_width > 0:
            raise ConfigurationError(f"the envelope half width must be > 0, got {half_width}")
        bounded = np.isfinite(self.q_lower) & np.isfinite(self.q_upper)
        lower = np.where(bounded, np.maximum(self.q_lower, q - half_width), self.q_lower)
        upper = np.where(bounded, np.minimum(self.q_upper, q + half_width), self.q_upper)
        return SafetyLimits(
            effort_limit=self.effort_limit,
            q_lower=lower,
            q_upper=upper,
            v_max=self.v_max,
            hold_damping=self.hold_damping,
            effort_fraction=self.effort_fraction,
            torque_rate=self.torque_rate,
            ramp_time=self.ramp_time,
        )


class SafetyLayer:
    """Checks every command and state against `SafetyLimits`; keeps the last sent torque.

    Args:
        limits: the limits.
        period: the control period [s] (the rate limit allows `torque_rate · period` per step).

    Attributes:
        clipped_steps: commands in which some joint was clipped to the effort fraction.
        rate_limited_steps: commands in which some joint was slowed by the rate limit.
    """

    def __init__(self, limits: SafetyLimits, period: float) -> None:
        if not (math.isfinite(period) and period > 0):
            raise ConfigurationError(f"period must be finite and > 0 [s], got {period}")
        self.limits = limits
        self.period = float(period)
        self._clip = limits.torque_clip
        self._step = limits.torque_rate * self.period
        self._last = np.zeros(limits.nv)
        self._out = np.zeros(limits.nv)
        self._zero = np.zeros(limits.nv)
        self.clipped_steps = 0
        self.rate_limited_steps = 0

    @property
    def last(self) -> np.ndarray:
        """The last torque sent `(nv,)` [N·m] (zeros before the first)."""
        return self._last.copy()

    def reset(self, last: npt.ArrayLike | None = None) -> None:
        """Forget the history; the rate limit then starts from `last` (default zeros)."""
        self._last[:] = 0.0 if last is None else as_vector(last, self.limits.nv, "last")
        self.clipped_steps = self.rate_limited_steps = 0

    def check_state(self, q: np.ndarray, v: np.ndarray) -> None:
        """Raise `SafetyViolationError` if `q` or `v` is non-finite or outside the envelope."""
        lim = self.limits
        code = _outside(q, v, lim.q_lower, lim.q_upper, lim.v_max)
        if code == -1:
            return
        if code == -2:
            raise SafetyViolationError("non-finite measured state")
        nq = q.shape[0]
        if code < nq:
            i = code
            edge = lim.q_lower[i] if q[i] < lim.q_lower[i] else lim.q_upper[i]
            raise SafetyViolationError(
                f"joint position envelope: q[{i}] = {q[i]:.4f} rad beyond {edge:.4f} rad"
            )
        i = code - nq
        raise SafetyViolationError(
            f"joint velocity envelope: |v[{i}]| = {abs(v[i]):.4f} rad/s > {lim.v_max[i]:.4f}"
        )

    def command(self, tau: npt.ArrayLike, gravity: np.ndarray | None = None) -> np.ndarray:
        """The torque to send `(nv,)` [N·m]: checked, clipped, rate limited; becomes `last`.

        Args:
            tau: the joint torque the controller wants `(nv,)` [N·m], gravity included.
            gravity: the torque the robot adds itself `(nv,)` [N·m] (`g(q)` for Franka), or
                None when it adds nothing; it is taken out of what is sent.

        Raises:
            SafetyViolationError: on a wrong shape or a non-finite entry (nothing is sent then and
                `last` is unchanged).
        """
        x = np.asarray(tau, dtype=float)
        if x.shape != self._last.shape:
            raise SafetyViolationError(f"torque of shape {x.shape}, expected {self._last.shape}")
        if not np.isfinite(x).all():
            raise SafetyViolationError(f"non-finite torque {x}")
        return self._limit(x, self._zero if gravity is None else gravity)

    def _limit(self, x: np.ndarray, gravity: np.ndarray) -> np.ndarray:
        flags = _clip_and_rate(x, gravity, self._clip, self._step, self._last, self._out)
        self.clipped_steps += flags & 1
        self.rate_limited_steps += flags >> 1
        return self._out.copy()

    def ramp(
        self, start: np.ndarray, hold: np.ndarray, w: float, gravity: np.ndarray | None = None
    ) -> np.ndarray:
        """A ramp-down command, sent terms: `w·(start + g) + (1 − w)·hold − g`, limited.

        Never raises: a non-finite `hold` or `gravity` (a bad measurement) is replaced by
        zeros.

        Args:
            start: the torque sent when the ramp began `(nv,)` [N·m].
            hold: the joint torque to hold now, `g(q) − D q̇` `(nv,)` [N·m].
            w: the ramp's weight, 1 at its start and 0 at its end.
            gravity: what the robot adds itself `(nv,)` [N·m], as in `command`.
        """
        g = self._zero if gravity is None else np.where(np.isfinite(gravity), gravity, 0.0)
        h = np.where(np.isfinite(hold), hold, 0.0)
        w = min(max(float(w), 0.0), 1.0)
        return self._limit(w * (start + g) + (1.0 - w) * h, g)


@jit
def _outside(
    q: np.ndarray, v: np.ndarray, lower: np.ndarray, upper: np.ndarray, v_max: np.ndarray
) -> int:
    """−1 inside; −2 a non-finite entry; `i` for `q[i]` out; `nq + j` for `v[j]` too fast."""
    nq = q.shape[0]
    for i in range(nq):
        if not np.isfinite(q[i]):
            return -2
    for j in range(v.shape[0]):
        if not np.isfinite(v[j]):
            return -2
    for i in range(nq):
        if q[i] < lower[i] or q[i] > upper[i]:
            return i
    for j in range(v.shape[0]):
        if abs(v[j]) > v_max[j]:
            return int(nq + j)
    return -1


@jit
def _clip_and_rate(
    x: np.ndarray,
    g: np.ndarray,
    clip: np.ndarray,
    step: float,
    last: np.ndarray,
    out: np.ndarray,
) -> int:
    """`out = clip(clip(x, ±clip) − g, last ± step)`, then `last = out`.

    Returns bit 0: clipped, bit 1: rate limited.
    """
    clipped = 0
    limited = 0
    for j in range(x.shape[0]):
        y = min(max(x[j], -clip[j]), clip[j])
        if y != x[j]:
            clipped = 1
        y -= g[j]
        lo, hi = last[j] - step, last[j] + step
        z = min(max(y, lo), hi)
        if abs(z - y) > _RATE_TOLERANCE:  # a cut of float noise is not the limit acting
            limited = 1
        out[j] = z
        last[j] = z
    return clipped | (limited << 1)
