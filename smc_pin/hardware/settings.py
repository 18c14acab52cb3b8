"""How `ControlLoop` runs: its phases, its pre-flight and its real-time setup, as records.

- `RunPhases`: the soft start, the smooth stop, the hold at rest and when the arm counts as at
  rest (a run is "completed" only then);
- `PreflightSpec`: whether and how the whole plan is checked before the first torque;
- `RealtimeSpec`: the CPU and `SCHED_FIFO` priority of the loop, Ctrl-C, the progress bar.

Each checks its values when built.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from smc_pin.errors import ConfigurationError
from smc_pin.hardware.preflight import DEFAULT_MAX_ACCELERATION, DEFAULT_PAYLOAD

__all__ = ["PreflightSpec", "RealtimeSpec", "RunPhases"]


@dataclass(frozen=True)
class RunPhases:
    """The phases of a run on a robot: soft start, motion, smooth stop, hold at rest.

    Attributes:
        soft_start: the reference's soft start [s] (zero velocity at the start).
        stop_time: the smooth stop at the end of the motion [s] (the reference comes to rest
            at the duration, zero velocity and acceleration); 0: none (a `MoveTo` ends at rest
            by itself and gets none).
        hold_time: after the motion, the controller holds the rested reference this long [s]
            before the run may complete.
        rest_speed: the run completes once every joint is slower than this [rad/s] after the
            hold (the hold goes on, at most `rest_timeout` [s] more, until it is; after that
            the run ends `not_at_rest`).
        rest_timeout: see `rest_speed` [s].

    Raises:
        ConfigurationError: a negative or non-finite time, or a rest speed that is not > 0.
    """

    soft_start: float = 1.0
    stop_time: float = 1.0
    hold_time: float = 0.5
    rest_speed: float = 0.02
    rest_timeout: float = 2.0

    def __post_init__(self) -> None:
        for name in ("soft_start", "stop_time", "hold_time"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ConfigurationError(f"{name} must be finite and >= 0 [s], got {value}")
            object.__setattr__(self, name, float(value))
        if not self.rest_speed > 0 or not (
            math.isfinite(self.rest_timeout) and self.rest_timeout >= 0
        ):
            raise ConfigurationError(
                f"rest_speed must be > 0 and rest_timeout >= 0, got {self.rest_speed}, "
                f"{self.rest_timeout}"
            )
        object.__setattr__(self, "rest_speed", float(self.rest_speed))
        object.__setattr__(self, "rest_timeout", float(self.rest_timeout))


@dataclass(frozen=True)
class PreflightSpec:
    """The check of the whole plan before the first torque (`check_plan`).

    Attributes:
        enabled: run it (joint-space references, and task-space ones as the joint motion
            they ask for).
        max_acceleration: the acceleration bound, scalar or `(nv,)` [rad/s²].
        payload: the payload margin [kg].
        start_envelope: if given, the position envelope is also cut to the measured start
            `± start_envelope` [rad] (`SafetyLimits.with_envelope_around`).

    Raises:
        ConfigurationError: a start envelope that is not > 0, a negative payload, or a
            non-positive acceleration bound.
    """

    enabled: bool = True
    max_acceleration: float | tuple[float, ...] = DEFAULT_MAX_ACCELERATION
    payload: float = DEFAULT_PAYLOAD
    start_envelope: float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "enabled", bool(self.enabled))
        if self.start_envelope is not None and not self.start_envelope > 0:
            raise ConfigurationError(f"start_envelope must be > 0 [rad], got {self.start_envelope}")
        if not (math.isfinite(self.payload) and self.payload >= 0):
            raise ConfigurationError(f"payload must be finite and >= 0 [kg], got {self.payload}")
        acc = np.asarray(self.max_acceleration, dtype=float)
        if acc.ndim > 1 or not np.all(acc > 0):
            raise ConfigurationError(
                f"max_acceleration must be > 0 [rad/s²], got {self.max_acceleration!r}"
            )
        value = float(acc) if acc.ndim == 0 else tuple(float(x) for x in acc)
        object.__setattr__(self, "max_acceleration", value)
        object.__setattr__(self, "payload", float(self.payload))


@dataclass(frozen=True)
class RealtimeSpec:
    """How the loop runs on its machine (docs/hardware.md, real-time hygiene).

    Attributes:
        enabled: pin the loop to a CPU and ask for `SCHED_FIFO` (the gc is frozen always);
            what was and was not possible is in the log's `info["realtime"]`.
        cpu: the CPU to pin to (default: the highest allowed).
        fifo_priority: the `SCHED_FIFO` priority (1–99).
        handle_sigint: turn Ctrl-C into a clean ramp-down (main thread only).
        progress: show a progress bar (updated every 250 cycles; it starts no thread).

    Raises:
        ConfigurationError: a priority outside 1–99 or a negative CPU.
    """

    enabled: bool = True
    cpu: int | None = None
    fifo_priority: int = 80
    handle_sigint: bool = True
    progress: bool = False

    def __post_init__(self) -> None:
        if not 1 <= int(self.fifo_priority) <= 99:
            raise ConfigurationError(f"fifo_priority must be in 1–99, got {self.fifo_priority}")
        if self.cpu is not None and int(self.cpu) < 0:
            raise ConfigurationError(f"cpu must be >= 0, got {self.cpu}")
        for name in ("enabled", "handle_sigint", "progress"):
            object.__setattr__(self, name, bool(getattr(self, name)))
