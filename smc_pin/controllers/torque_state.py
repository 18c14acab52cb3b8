"""The drive a law meets (`DriveSpec`) and the torque state a rate-aware law commands.

A drive limits the torque (`torque_limit`, τ_max [N·m]) and how fast it may change
(`torque_rate_limit`, τ̇_max [N·m/s]). A law built for a rate-limited drive makes its torque a
state (`TorqueState`) that moves toward the law's demand `u` once per robot period T, from the
torque the joint last received `τ`:

1. a first-order lag of bandwidth ω_τ (`torque_bandwidth`), which filters what noise the demand
   carries: `u ← τ + (1 − exp(−ω_τ h)) (u − τ)`, h the step's period;
2. the rate limit: the change `Δ = u − τ` scaled as a whole vector so that no joint moves by
   more than `τ̇_max T` (clipping joint by joint would turn the change's direction, and with it
   the coupling the torque compensates). T is the robot's period, not the step's: after a
   missed tick the robot still allows `τ̇_max T` from the torque it last received.

Every law uses the same state: the SMC's compiled kernel calls `_apply_torque_state` on the
state's arrays, the baselines `TorqueState.apply`. `hold` gives the start torque (the robot's
torque before the first command; `reset` returns to it), `sync` the torque the joint received
mid-run (a safety layer cut the command): it never changes what `reset` restores.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import numpy.typing as npt

from smc_pin._jit import jit_inline
from smc_pin._validation import as_positive_vector, as_vector
from smc_pin.errors import ConfigurationError
from smc_pin.robot import Robot

__all__ = [
    "ActuatorSpec",
    "DriveSpec",
    "DrivenController",
    "TorqueState",
    "resolve_actuator",
    "resolve_torque_limit",
    "scale_to_limit",
]


class ActuatorSpec(Protocol):
    """What a rate-aware controller reads of a drive: `smc_pin.sensing.ActuatorModel` has it."""

    def effort_vector(self, nv: int) -> np.ndarray | None:
        """τ_max `(nv,)` [N·m], or None."""

    def rate_vector(self, nv: int) -> np.ndarray | None:
        """τ̇_max `(nv,)` [N·m/s], or None."""


def _floats(value: npt.ArrayLike | None, name: str) -> float | tuple[float, ...] | None:
    """None, a float or a tuple of floats, each finite and > 0 (frozen, comparable)."""
    if value is None:
        return None
    arr = np.asarray(value, dtype=float)
    if arr.ndim > 1 or arr.size == 0 or not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        raise ConfigurationError(f"{name} must be > 0 and finite, a scalar or one per joint")
    return float(arr) if arr.ndim == 0 else tuple(float(x) for x in arr)


def _positive(value: float | None, name: str, unit: str) -> float | None:
    if value is None:
        return None
    if isinstance(value, bool) or not (math.isfinite(value) and value > 0):
        raise ConfigurationError(f"{name} must be None or > 0 [{unit}], got {value!r}")
    return float(value)


@dataclass(frozen=True)
class DriveSpec:
    """What a controller's torque meets on its way to the joint.

    Attributes:
        torque_limit: None, `"urdf"` (the URDF's effort limits) or τ_max > 0 [N·m], scalar or
            `(nv,)`: a torque beyond it is scaled down as a whole vector.
        actuator: the drive (`smc_pin.sensing.ActuatorModel`), or None: its effort limit
            tightens `torque_limit`, its rate limit makes the torque a `TorqueState`.
        torque_rate_limit: τ̇_max > 0 [N·m/s], scalar or `(nv,)`, beside the actuator's (the
            smaller wins), or None.
        torque_bandwidth: ω_τ > 0 [rad/s] of the torque state's lag, or None (rate limit only).
        period: the robot's period T [s] the rate budget `τ̇_max T` is per; None: the first
            step's period of each run.

    Raises:
        ConfigurationError: an unknown string, a non-positive limit, bandwidth or period, an
            actuator without `effort_vector`/`rate_vector`, or a bandwidth without a rate
            limit.
    """

    torque_limit: str | float | tuple[float, ...] | None = None
    actuator: ActuatorSpec | None = None
    torque_rate_limit: float | tuple[float, ...] | None = None
    torque_bandwidth: float | None = None
    period: float | None = None

    def __post_init__(self) -> None:
        limit = self.torque_limit
        if isinstance(limit, str):
            if limit != "urdf":
                raise ConfigurationError(
                    f"torque_limit must be None, 'urdf' or values, got {limit!r}"
                )
        else:
            object.__setattr__(self, "torque_limit", _floats(limit, "torque_limit"))
        rate = _floats(self.torque_rate_limit, "torque_rate_limit")
        object.__setattr__(self, "torque_rate_limit", rate)
        if self.actuator is not None and not (
            hasattr(self.actuator, "effort_vector") and hasattr(self.actuator, "rate_vector")
        ):
            raise ConfigurationError(
                "actuator must be a smc_pin.sensing.ActuatorModel (effort_vector, rate_vector), "
                f"got {self.actuator!r}"
            )
        bandwidth = _positive(self.torque_bandwidth, "torque_bandwidth", "rad/s")
        object.__setattr__(self, "torque_bandwidth", bandwidth)
        object.__setattr__(self, "period", _positive(self.period, "period", "s"))

    def limits(self, robot: Robot) -> tuple[np.ndarray | None, np.ndarray | None]:
        """`(torque limit, torque rate limit)` `(nv,)` on `robot` (None: none).

        Raises:
            ConfigurationError: `"urdf"` on a URDF without effort limits, or limits that do
                not fit the arm.
        """
        limit, rate = resolve_actuator(robot, self.torque_limit, self.actuator)
        if self.torque_rate_limit is not None:
            own = np.broadcast_to(np.asarray(self.torque_rate_limit, dtype=float), (robot.nv,))
            if np.ndim(self.torque_rate_limit) == 1 and len(own) != robot.nv:
                raise ConfigurationError(
                    f"torque_rate_limit has {len(own)} entries; the arm has nv = {robot.nv}"
                )
            rate = own.copy() if rate is None else np.minimum(rate, own)
        if self.torque_bandwidth is not None and rate is None:
            raise ConfigurationError("torque_bandwidth needs a drive with a rate limit")
        return limit, rate

    def torque_state(self, robot: Robot) -> tuple[np.ndarray | None, TorqueState | None]:
        """`(torque limit, the torque state or None)` on `robot` (see `limits`)."""
        limit, rate = self.limits(robot)
        if rate is None:
            return limit, None
        return limit, TorqueState(robot.nv, rate, limit, self.torque_bandwidth, self.period)


def resolve_torque_limit(robot: Robot, limit: str | npt.ArrayLike | None) -> np.ndarray | None:
    """Torque limits `(nv,)` [N·m]: None, `"urdf"` (effort limits, all > 0) or given values.

    Raises:
        ConfigurationError: `"urdf"` on a URDF without effort limits on every joint, or an
            unknown string.
    """
    if limit is None:
        return None
    if isinstance(limit, str):
        if limit != "urdf":
            raise ConfigurationError(f"torque_limit must be None, 'urdf' or values, got {limit!r}")
        effort = robot.effort_limit
        if np.any(effort <= 0) or not np.all(np.isfinite(effort)):
            raise ConfigurationError(
                f"robot {robot.name!r} lacks effort limits on some joints ({effort}); give "
                "torque_limit values"
            )
        return effort
    return np.broadcast_to(np.asarray(limit, dtype=float), (robot.nv,)).copy()


def resolve_actuator(
    robot: Robot, torque_limit: str | npt.ArrayLike | None, actuator: ActuatorSpec | None
) -> tuple[np.ndarray | None, np.ndarray | None]:
    """`(torque limit, torque rate limit)` `(nv,)` for a controller driving `actuator`.

    The torque limit is the smaller of `torque_limit` (see `resolve_torque_limit`) and the
    drive's effort limit; the rate limit is the drive's (None: none).

    Raises:
        ConfigurationError: `actuator` is not an `ActuatorModel`-like object, or its limits
            do not fit the arm.
    """
    limit = resolve_torque_limit(robot, torque_limit)
    if actuator is None:
        return limit, None
    try:
        effort = actuator.effort_vector(robot.nv)
        rate = actuator.rate_vector(robot.nv)
    except AttributeError:
        raise ConfigurationError(
            "actuator must be a smc_pin.sensing.ActuatorModel (effort_vector, rate_vector), "
            f"got {actuator!r}"
        ) from None
    if effort is not None:
        limit = effort if limit is None else np.minimum(limit, effort)
    return limit, rate


# the state's arrays: rows (nv,) and scalars, each named by an index
_HELD, _HELD0, _RATE, _LIMIT = range(4)
_N_ROWS = 4
_BANDWIDTH, _PERIOD, _KNOWN, _HAS_HELD0, _HAS_LIMIT, _FIXED_PERIOD = range(6)
_N_SCALARS = 6


class TorqueState:
    """The torque a rate-aware law commands: lag and rate limit per robot period.

    Args:
        n_joints: nv.
        torque_rate_limit: τ̇_max > 0 `(nv,)` or scalar [N·m/s].
        torque_limit: τ_max > 0 `(nv,)` [N·m] the held torque is clipped to, or None.
        torque_bandwidth: ω_τ > 0 [rad/s] of the lag, or None.
        period: the robot's period T [s] of the budget `τ̇_max T`; None: the first step's of
            each run (after `reset`).

    Attributes:
        rows: `(4, nv)`: the held torque, the start torque, τ̇_max, τ_max (the kernel's).
        scalars: `(6,)`: ω_τ, T, and flags (held known, start known, limited, T fixed).
        rate_limited: whether the last `apply` was cut by the rate limit.

    Raises:
        ConfigurationError: a non-positive limit, bandwidth or period, or a wrong shape.
    """

    def __init__(
        self,
        n_joints: int,
        torque_rate_limit: npt.ArrayLike,
        torque_limit: npt.ArrayLike | None = None,
        torque_bandwidth: float | None = None,
        period: float | None = None,
    ) -> None:
        n = self.n_joints = int(n_joints)
        self.rows = np.zeros((_N_ROWS, n))
        self.scalars = np.zeros(_N_SCALARS)
        self.rows[_RATE] = as_positive_vector(torque_rate_limit, n, "torque_rate_limit")
        if torque_limit is not None:
            self.rows[_LIMIT] = as_positive_vector(torque_limit, n, "torque_limit")
            self.scalars[_HAS_LIMIT] = 1.0
        self.torque_bandwidth = _positive(torque_bandwidth, "torque_bandwidth", "rad/s")
        self.scalars[_BANDWIDTH] = self.torque_bandwidth or 0.0
        fixed = _positive(period, "period", "s")
        self.scalars[_FIXED_PERIOD] = fixed or 0.0
        self.held = self.rows[_HELD]
        self.torque_rate_limit = self.rows[_RATE]
        self.rate_limited = False
        self.reset()

    @property
    def torque_limit(self) -> np.ndarray | None:
        """τ_max `(nv,)` [N·m] the held torque is clipped to, or None."""
        return self.rows[_LIMIT] if self.scalars[_HAS_LIMIT] else None

    @property
    def period(self) -> float | None:
        """The robot's period T [s] of the rate budget (None until the first step sets it)."""
        return float(self.scalars[_PERIOD]) or None

    @property
    def known(self) -> bool:
        """Whether the torque held before the next period is known (`hold`, `sync`, a step)."""
        return bool(self.scalars[_KNOWN])

    def hold(self, u0: npt.ArrayLike) -> None:
        """The start torque `(nv,)` [N·m] (clipped to τ_max): held now and after `reset`."""
        self.sync(u0)
        self.rows[_HELD0] = self.held
        self.scalars[_HAS_HELD0] = 1.0

    def sync(self, tau: npt.ArrayLike) -> None:
        """The torque `(nv,)` [N·m] the joint received mid-run; `reset` does not return to it."""
        held = np.asarray(tau, dtype=float).reshape(self.n_joints)
        limit = self.torque_limit
        self.held[:] = held if limit is None else np.clip(held, -limit, limit)
        self.scalars[_KNOWN] = 1.0

    def reset(self) -> None:
        """Back to the start torque of `hold` (unknown if none); T is taken again if not fixed."""
        self.rate_limited = False
        self.scalars[_PERIOD] = self.scalars[_FIXED_PERIOD]
        self.held[:] = self.rows[_HELD0]
        self.scalars[_KNOWN] = self.scalars[_HAS_HELD0]

    def apply(self, u: np.ndarray, dt: float, start: npt.ArrayLike | None = None) -> bool:
        """Turn the demand `u (nv,)` [N·m] in place into the torque the state moves to.

        Args:
            u: the law's demand, overwritten with the torque to command.
            dt: the step's period h [s] (the lag's; the budget is per robot period).
            start: the torque to start from when none is held yet: the model's bias torque at
                the first state; None: the demand itself.

        Returns:
            True when the rate limit acted on any joint.
        """
        if not self.known:
            self.sync(u if start is None else start)
        self.rate_limited = _apply_torque_state(u, self.rows, self.scalars, float(dt))
        return self.rate_limited


@jit_inline
def _apply_torque_state(out: np.ndarray, rows: np.ndarray, scalars: np.ndarray, dt: float) -> bool:
    """One period of the torque state: `out` (the demand) becomes the torque, held after.

    The lag over `dt`, then the change scaled as a whole vector to at most `τ̇_max T` per
    joint (T the robot's period: `scalars[_PERIOD]`, set from `dt` at a run's first step).
    A state without a known torque starts from the demand. Returns True when the rate limit
    acted.
    """
    held, rate = rows[_HELD], rows[_RATE]
    n = out.shape[0]
    if scalars[_KNOWN] == 0.0:
        for j in range(n):
            held[j] = out[j]
        scalars[_KNOWN] = 1.0
    if scalars[_PERIOD] <= 0.0:
        scalars[_PERIOD] = dt
    bandwidth = scalars[_BANDWIDTH]
    if bandwidth > 0.0:  # a first-order state: τ moves a share of the way per period
        share = 1.0 - np.exp(-bandwidth * dt)
        for j in range(n):
            out[j] = held[j] + share * (out[j] - held[j])
    budget = scalars[_PERIOD]
    excess = 0.0
    for j in range(n):
        excess = max(excess, abs(out[j] - held[j]) / (rate[j] * budget))
    limited = excess > 1.0
    for j in range(n):
        change = out[j] - held[j]
        if limited:
            change /= excess
        held[j] += change
        out[j] = held[j]
    return limited


class DrivenController:
    """A baseline's drive: its torque limit and `TorqueState` (`DriveSpec`), hold and sync.

    The computed torques and Slotine–Li mix it in so that every law meets the drive as the
    SMC does: `_set_drive` in the constructor, `_drive_torque` on each step's demand.
    """

    nv: int
    torque_limit: np.ndarray | None
    rate_limiter: TorqueState | None
    saturated: bool

    def _set_drive(self, robot: Robot, drive: DriveSpec | None) -> None:
        """The torque limit and the torque state of `drive` on `robot` (None: neither)."""
        self.drive = DriveSpec() if drive is None else drive
        self.torque_limit, self.rate_limiter = self.drive.torque_state(robot)
        self.saturated = False

    def hold(self, u0: npt.ArrayLike) -> None:
        """The start torque `(nv,)` [N·m] (with a rate limit), restored by `reset`."""
        if self.rate_limiter is not None:
            self.rate_limiter.hold(as_vector(u0, self.nv, "u0"))

    def sync(self, tau: npt.ArrayLike) -> None:
        """The torque `(nv,)` [N·m] the joint received mid-run (with a rate limit)."""
        if self.rate_limiter is not None:
            self.rate_limiter.sync(as_vector(tau, self.nv, "tau"))

    def _reset_drive(self) -> None:
        if self.rate_limiter is not None:
            self.rate_limiter.reset()

    def _drive_torque(self, tau: np.ndarray, dt: float, bias: Callable[[], np.ndarray]) -> bool:
        """Scale `tau` in place to the torque limit, then through the torque state.

        Args:
            tau: the law's demand `(nv,)` [N·m], overwritten with the torque to command.
            dt: the step's period [s].
            bias: the model's bias torque at this state, for a state with no torque held yet.

        Returns:
            True when the limit or the rate limit acted (no adaptation then).
        """
        self.saturated = scale_to_limit(tau, self.torque_limit)
        state = self.rate_limiter
        if state is None:
            return self.saturated
        limited = state.apply(tau, dt, None if state.known else bias())
        return self.saturated or limited


def scale_to_limit(tau: np.ndarray, limit: np.ndarray | None) -> bool:
    """Scale `tau` in place, as a whole vector, so that `abs(tau) <= limit`; True if it was."""
    if limit is None:
        return False
    excess = float(np.max(np.abs(tau) / limit))
    if excess > 1.0:
        tau /= excess
        return True
    return False
