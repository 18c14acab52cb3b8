"""One loop shape for the simulator and the robot: `CycleStages` run by `ControlCycle`.

Every control period, in simulation and on a robot alike, runs the same six stages in the same
order (`LOOP_STAGES`):

1. **sensor** (`sense`): the measured state of this period. This is also where the loop is
   paced: a simulator reads its plant's state after the plant's last advance (as fast as the
   plant integrates), a robot blocks in `read()` until its own clock ticks. Returns None when
   the loop is over.
2. **estimator** (`estimate`): the measured state turned into the state the law acts on (an
   observer, a filter; by default the measurement as it is).
3. **controller** (`control`): the law's torque `(nv,)` [N·m] against the reference.
4. **actuator / safety** (`actuate`): what becomes of the torque on its way to the joint: a
   simulated drive (delay, clip, lag, rate limit) or the robot loop's safety layer.
5. **plant / robot** (`apply`): the torque goes out: the plant integrates one period under it,
   or the robot is sent it.
6. **log** (`log`): the period's record is written.

`ControlCycle.run` is the only place that orders them; `simulate` (`smc_pin.simulation`) and
`ControlLoop` (`smc_pin.hardware`) fill in the stages. A stage that raises ends the run with
its exception; the caller decides what follows (the robot loop ramps down).
"""

from __future__ import annotations

import abc

import numpy as np

__all__ = ["LOOP_STAGES", "ControlCycle", "CycleStages"]

LOOP_STAGES = ("sensor", "estimator", "controller", "actuator", "plant", "log")
"""The stages of one control period, in the order `ControlCycle.run` calls them."""


class CycleStages(abc.ABC):
    """The six stages of one control period; a simulator or a robot loop implements them.

    Methods are called once per period, strictly in the order of `LOOP_STAGES`, by
    `ControlCycle.run`. They may keep what a later stage needs (the reference of this period,
    the time) on `self`.
    """

    @abc.abstractmethod
    def sense(self) -> tuple[np.ndarray, np.ndarray] | None:
        """The sensor stage: the measured `(q (nq,), v (nv,))`, or None to end the loop.

        It paces the loop: a plant's state after its last advance, a robot's next tick.
        """

    def estimate(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The estimator stage: the state the law acts on (default: the measurement itself)."""
        return q, v

    @abc.abstractmethod
    def control(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """The controller stage: the law's torque `(nv,)` [N·m] for the state `(q, v)`."""

    def actuate(self, u: np.ndarray) -> np.ndarray:
        """The actuator / safety stage: the torque that goes out `(nv,)` [N·m] (default: `u`)."""
        return u

    @abc.abstractmethod
    def apply(self, tau: np.ndarray) -> None:
        """The plant / robot stage: integrate the plant over one period under `tau`, or send it."""

    @abc.abstractmethod
    def log(self, u: np.ndarray, tau: np.ndarray) -> None:
        """The log stage: record the period (`u` the law's torque, `tau` the one sent)."""


class ControlCycle:
    """Runs `CycleStages` period after period, in the order of `LOOP_STAGES`.

    Args:
        stages: the stages of the simulator or of the robot loop.

    Attributes:
        cycles: periods completed by the last `run` (the log stage reached).
    """

    def __init__(self, stages: CycleStages) -> None:
        self.stages = stages
        self.cycles = 0

    def run(self) -> int:
        """Run periods until `sense` returns None; the number run.

        An exception in a stage propagates; `cycles` then counts the periods that completed.
        """
        s = self.stages
        sense, estimate, control = s.sense, s.estimate, s.control
        actuate, apply, log = s.actuate, s.apply, s.log
        done = 0
        try:
            while (measured := sense()) is not None:
                q, v = estimate(*measured)
                u = control(q, v)
                tau = actuate(u)
                apply(tau)
                log(u, tau)
                done += 1
        finally:
            self.cycles = done
        return done
