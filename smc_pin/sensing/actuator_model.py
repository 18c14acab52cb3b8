"""`ActuatorModel`: what a drive does with the torque it is commanded.

Per control period `T`, a drive takes the command `u_c` and applies, in this order:

1. **effort clip**: `clip(u_c, −τ_max, τ_max)` per joint (`effort_limit`);
2. **first-order lag** at `bandwidth_hz` `f`: `y ← y + (1 − exp(−2π f T)) (clip − y)`, the
   discrete response of a current loop of that bandwidth, sampled at the period;
3. **rate limit**: the applied torque moves by at most `τ̇_max T` per period from the one
   applied the period before (`torque_rate_limit` [N·m/s]); the start included: the drive
   starts from the torque it held before the first command (`Actuator.reset(u0)`).

The applied torque is held over the period. A Franka arm refuses (rather than limits) a
command whose rate exceeds `kMaxTorqueRate` = 1000 N·m/s; the model limits, and counts every
period at which it acted, so a run can say how often a real robot would have refused it.

`ActuatorModel.franka()` is Franka's: 87 N·m on joints 1–4, 12 N·m on joints 5–7, 1000 N·m/s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from smc_pin._validation import as_vector, check_dt
from smc_pin.errors import ConfigurationError

__all__ = [
    "FRANKA_EFFORT_LIMIT",
    "FRANKA_TORQUE_RATE_LIMIT",
    "Actuator",
    "ActuatorActivity",
    "ActuatorModel",
]

FRANKA_EFFORT_LIMIT = (87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0)
"""Franka's joint torque limits [N·m] (FR3 and Panda)."""

FRANKA_TORQUE_RATE_LIMIT = 1000.0
"""libfranka's `kMaxTorqueRate` [N·m/s]: a larger rate on any joint aborts the motion."""


def _positive_or_none(value: object, name: str, unit: str) -> None:
    if value is None:
        return
    arr = np.asarray(value, dtype=float) if not isinstance(value, str) else None
    if (
        arr is None
        or arr.ndim > 1
        or arr.size == 0
        or not np.all(np.isfinite(arr))
        or np.any(arr <= 0)
    ):
        raise ConfigurationError(
            f"{name} must be None (none) or > 0 {unit}, a scalar or one per joint; got {value!r}"
        )


@dataclass(frozen=True)
class ActuatorModel:
    """A drive's effort limit, torque-rate limit and bandwidth.

    Attributes:
        effort_limit: τ_max > 0 [N·m], a scalar or `(nv,)`, or None for no clip.
        torque_rate_limit: τ̇_max > 0 [N·m/s], a scalar or `(nv,)`, or None for no limit.
        bandwidth_hz: the drive's first-order bandwidth f > 0 [Hz], or None for an ideal drive.

    Raises:
        ConfigurationError: a limit or bandwidth that is not None and not > 0 (or not finite).
    """

    effort_limit: float | tuple[float, ...] | None = None
    torque_rate_limit: float | tuple[float, ...] | None = None
    bandwidth_hz: float | None = None

    def __post_init__(self) -> None:
        _positive_or_none(self.effort_limit, "effort_limit", "N·m")
        _positive_or_none(self.torque_rate_limit, "torque_rate_limit", "N·m/s")
        f = self.bandwidth_hz
        if f is not None and not (
            isinstance(f, int | float) and not isinstance(f, bool) and math.isfinite(f) and f > 0
        ):
            raise ConfigurationError(f"bandwidth_hz must be None (ideal) or > 0 Hz, got {f!r}")
        for name in ("effort_limit", "torque_rate_limit"):  # hashable, comparable
            value = getattr(self, name)
            if value is not None and np.ndim(value) == 1:
                object.__setattr__(self, name, tuple(float(x) for x in np.asarray(value)))
            elif value is not None:
                object.__setattr__(self, name, float(value))

    @classmethod
    def ideal(cls) -> ActuatorModel:
        """A drive that applies every command as it is."""
        return cls()

    @classmethod
    def franka(cls) -> ActuatorModel:
        """Franka's drives: 87 N·m (joints 1–4) and 12 N·m (5–7), 1000 N·m/s on every joint."""
        return cls(effort_limit=FRANKA_EFFORT_LIMIT, torque_rate_limit=FRANKA_TORQUE_RATE_LIMIT)

    @classmethod
    def named(cls, name: str) -> ActuatorModel | None:
        """`"none"` (None: no actuator stage) or `"franka"`, as the CLI's `--actuator` names them.

        Raises:
            ConfigurationError: another name.
        """
        if name == "none":
            return None
        if name == "franka":
            return cls.franka()
        raise ConfigurationError(f"actuator must be one of ['franka', 'none'], got {name!r}")

    @property
    def is_ideal(self) -> bool:
        """True when the drive applies every command unchanged."""
        return self == ActuatorModel()

    def effort_vector(self, nv: int) -> np.ndarray | None:
        """τ_max `(nv,)` [N·m], or None.

        Raises:
            ConfigurationError: a per-joint limit of another length.
        """
        return _per_joint(self.effort_limit, nv, "effort_limit")

    def rate_vector(self, nv: int) -> np.ndarray | None:
        """τ̇_max `(nv,)` [N·m/s], or None.

        Raises:
            ConfigurationError: a per-joint limit of another length.
        """
        return _per_joint(self.torque_rate_limit, nv, "torque_rate_limit")

    def lag_factor(self, control_dt: float) -> float:
        """`1 − exp(−2π f T)`: the share of the step a first-order drive follows in a period."""
        f = self.bandwidth_hz
        dt = check_dt(control_dt, "control_dt")
        return 1.0 if f is None else 1.0 - math.exp(-2.0 * math.pi * f * dt)

    def make(self, nv: int, control_dt: float) -> Actuator:
        """The running drive of `nv` joints at the period `control_dt` [s]."""
        return Actuator(self, nv, control_dt)

    def describe(self) -> dict[str, object]:
        """The model as JSON-friendly fields."""

        def plain(x: float | tuple[float, ...] | None) -> object:
            return list(x) if isinstance(x, tuple) else x

        return {
            "effort_limit": plain(self.effort_limit),
            "torque_rate_limit": plain(self.torque_rate_limit),
            "bandwidth_hz": self.bandwidth_hz,
        }


def _per_joint(value: float | tuple[float, ...] | None, nv: int, name: str) -> np.ndarray | None:
    if value is None:
        return None
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        return np.full(nv, float(arr))
    if arr.shape != (nv,):
        raise ConfigurationError(
            f"{name} has {arr.size} entries; this arm has nv = {nv} joints (give a scalar or {nv})"
        )
    return arr.copy()


class ActuatorActivity(NamedTuple):
    """How often a drive changed the commands of a run, per joint.

    Attributes:
        periods: the number of commands applied.
        clipped: periods at which the effort clip acted `(nv,)`.
        rate_limited: periods at which the rate limit acted `(nv,)`.
    """

    periods: int
    clipped: np.ndarray
    rate_limited: np.ndarray

    @property
    def clipped_share(self) -> np.ndarray:
        """Share of the periods at which the clip acted `(nv,)`."""
        return self.clipped / max(self.periods, 1)

    @property
    def rate_limited_share(self) -> np.ndarray:
        """Share of the periods at which the rate limit acted `(nv,)`."""
        return self.rate_limited / max(self.periods, 1)


class Actuator:
    """An `ActuatorModel` running on `nv` joints: `apply` one command per period.

    Args:
        model: the drive's description.
        nv: the number of joints.
        control_dt: the period T [s].

    Raises:
        ConfigurationError: per-joint limits of another length than `nv`.
    """

    def __init__(self, model: ActuatorModel, nv: int, control_dt: float) -> None:
        self.model = model
        self.nv = int(nv)
        self.control_dt = check_dt(control_dt, "control_dt")
        self._effort = model.effort_vector(self.nv)
        rate = model.rate_vector(self.nv)
        self._step = None if rate is None else rate * self.control_dt
        self._alpha = model.lag_factor(self.control_dt)
        self._applied = np.zeros(self.nv)
        self._target = np.empty(self.nv)
        self._clipped = np.zeros(self.nv, dtype=np.int64)
        self._rate_limited = np.zeros(self.nv, dtype=np.int64)
        self._periods = 0

    @property
    def applied(self) -> np.ndarray:
        """The torque applied over the last period `(nv,)` [N·m] (a copy)."""
        return self._applied.copy()

    @property
    def activity(self) -> ActuatorActivity:
        """Counts of the periods at which the clip and the rate limit acted, so far."""
        return ActuatorActivity(self._periods, self._clipped.copy(), self._rate_limited.copy())

    def reset(self, u0: npt.ArrayLike | None = None) -> None:
        """Start again from the held torque `u0 (nv,)` [N·m] (default zero); zero the counts."""
        self._applied[:] = 0.0 if u0 is None else as_vector(u0, self.nv, "u0")
        self._clipped[:] = 0
        self._rate_limited[:] = 0
        self._periods = 0

    def apply(self, u: npt.ArrayLike) -> np.ndarray:
        """The torque `(nv,)` [N·m] the drive applies this period for the command `u (nv,)`.

        The returned array is the actuator's own buffer, valid until the next call.

        Raises:
            InputError: a command of another shape, or not finite.
        """
        target = self._target
        target[:] = as_vector(u, self.nv, "torque command")
        if self._effort is not None:
            over = np.abs(target) > self._effort
            self._clipped += over
            np.clip(target, -self._effort, self._effort, out=target)
        applied = self._applied
        if self._alpha != 1.0:
            target -= applied
            target *= self._alpha
            target += applied
        if self._step is not None:
            target -= applied  # the change asked for this period
            fast = np.abs(target) > self._step * (1.0 + 1e-12)
            self._rate_limited += fast
            np.clip(target, -self._step, self._step, out=target)
            applied += target
        else:
            applied[:] = target
        self._periods += 1
        return applied
