"""One loop shape: `simulate` and `ControlLoop` both run `ControlCycle` over their stages, in the
order of `LOOP_STAGES`, and do each stage's work in that stage.

The same recorder and the same assertions are applied to the simulator and to the robot loop
(on a `SimInterface`, free-running): every period calls sensor, estimator, controller, actuator,
plant, log in that order; the law runs in the controller stage; the torque leaves (the plant
integrates under it, or the robot is written it) in the plant stage, and it is the torque the
actuator stage returned.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest

from smc_pin.controllers import JointSMC, StateObserver
from smc_pin.hardware import ControlLoop, SimInterface
from smc_pin.hardware.loop import _RobotStages
from smc_pin.plants import PinocchioPlant
from smc_pin.simulation import simulate
from smc_pin.simulation.loop import LOOP_STAGES, ControlCycle, CycleStages
from smc_pin.simulation.simulator import _SimulationStages
from smc_pin.trajectories import SinusoidTrajectory
from tests.conftest import cached_robot

METHODS = ("sense", "estimate", "control", "actuate", "apply", "log")


class Recorder:
    """The stage being run, every stage call, and events tagged with the stage they fell in."""

    def __init__(self) -> None:
        self.stage: str | None = None
        self.calls: list[str] = []
        self.events: list[tuple[str, str | None]] = []
        self.actuated: list[np.ndarray] = []
        self.applied: list[np.ndarray] = []

    def event(self, name: str) -> None:
        if self.calls:  # before the first period: the robot loop's warm-up, off the clock
            self.events.append((name, self.stage))


def instrument(monkeypatch: pytest.MonkeyPatch, cls: type[CycleStages], rec: Recorder) -> None:
    for method, stage in zip(METHODS, LOOP_STAGES, strict=True):
        original = getattr(cls, method)

        def wrapper(self: Any, *args: Any, _o: Any = original, _s: str = stage) -> Any:
            rec.stage = _s
            rec.calls.append(_s)
            try:
                out = _o(self, *args)
            finally:
                rec.stage = None
            if _s == "actuator":
                rec.actuated.append(np.array(out, dtype=float))
            if _s == "plant":
                rec.applied.append(np.array(args[0], dtype=float))
            return out

        monkeypatch.setattr(cls, method, wrapper)


def spy(monkeypatch: pytest.MonkeyPatch, obj: Any, name: str, rec: Recorder, tag: str) -> None:
    original = getattr(obj, name)

    def wrapper(*args: Any, **kw: Any) -> Any:
        rec.event(tag)
        return original(*args, **kw)

    monkeypatch.setattr(obj, name, wrapper)


def periods(calls: list[str]) -> Iterator[list[str]]:
    cycle: list[str] = []
    for c in calls:
        if c == "sensor" and cycle:
            yield cycle
            cycle = []
        cycle.append(c)
    yield cycle


def assert_one_loop_shape(rec: Recorder, out_event: str, runs: int) -> None:
    """The assertions both loops must pass (`runs`: `ControlCycle.run` calls, each ending
    where a period would begin: a sensor stage that returned None)."""
    all_cycles = list(periods(rec.calls))
    ends = [i for i, c in enumerate(all_cycles) if c == ["sensor"]]
    assert len(ends) == runs and ends[-1] == len(all_cycles) - 1
    cycles = [c for c in all_cycles if c != ["sensor"]]
    assert len(cycles) > 3
    for cycle in cycles:
        assert tuple(cycle) == LOOP_STAGES, cycle
    steps = [stage for name, stage in rec.events if name == "law"]
    outs = [stage for name, stage in rec.events if name == out_event]
    assert steps and set(steps) == {"controller"}
    assert outs and set(outs) == {"plant"}
    assert len(rec.actuated) == len(rec.applied) == len(cycles)
    for a, b in zip(rec.actuated, rec.applied, strict=True):
        np.testing.assert_array_equal(a, b)  # what the actuator stage returned went out


def test_simulate_runs_the_loop_shape(monkeypatch: pytest.MonkeyPatch) -> None:
    robot = cached_robot("su_leung_2link")
    q0 = np.array([-1.2, 0.3])
    rec = Recorder()
    instrument(monkeypatch, _SimulationStages, rec)
    ctrl = JointSMC.auto(robot, 1e-3, q_ref=q0)
    spy(monkeypatch, ctrl, "step", rec, "law")
    observer = StateObserver(robot, 1e-3, 200.0, 0)
    spy(monkeypatch, observer, "update", rec, "estimate")
    plant = PinocchioPlant(robot)
    spy(monkeypatch, plant, "advance", rec, "torque out")
    ref = SinusoidTrajectory(q0, 0.1, 0.5, model=robot.model)
    result = simulate(plant, ctrl, ref, 0.05, q0=q0, estimator=observer, progress=False)
    assert_one_loop_shape(rec, "torque out", runs=1)
    assert {stage for name, stage in rec.events if name == "estimate"} == {"estimator"}
    assert len(result.t) == len(rec.applied)  # one log row per period
    # simulate does not advance past its last sample: one advance fewer than periods
    assert sum(1 for name, _ in rec.events if name == "torque out") == len(result.t) - 1


def test_robot_loop_runs_the_loop_shape(monkeypatch: pytest.MonkeyPatch) -> None:
    robot = cached_robot("su_leung_2link")
    q0 = np.array([-1.2, 0.3])
    rec = Recorder()
    instrument(monkeypatch, _RobotStages, rec)
    ctrl = JointSMC.auto(robot, 1e-3, q_ref=q0)
    spy(monkeypatch, ctrl, "step", rec, "law")
    iface = SimInterface(PinocchioPlant(robot), q0, pace="free")
    spy(monkeypatch, iface, "write", rec, "torque out")
    spy(monkeypatch, iface, "read", rec, "tick")
    ref = SinusoidTrajectory(q0, 0.05, 0.5, model=robot.model)
    loop = ControlLoop(iface, ctrl, ref, 0.6, soft_start=0.2, stop_time=0.2, hold_time=0.1,
                       realtime_setup=False)  # fmt: skip
    run = loop.run()
    assert run.stop.kind == "completed", run.stop
    assert_one_loop_shape(rec, "torque out", runs=2)  # tracking, then the ramp-down
    # paced by the robot's clock: every read after the first (before the loop) is a sensor stage
    ticks = [stage for name, stage in rec.events if name == "tick"]
    assert ticks and set(ticks) == {"sensor"}
    assert len(run.result.t) == len(rec.applied)  # tracking and ramp-down, one row a tick


def test_control_cycle_stops_on_none_and_propagates_errors() -> None:
    class Counting(CycleStages):
        def __init__(self, n: int, fail_at: int | None = None) -> None:
            self.n, self.k, self.fail_at, self.logged = n, 0, fail_at, 0

        def sense(self) -> tuple[np.ndarray, np.ndarray] | None:
            self.k += 1
            return None if self.k > self.n else (np.zeros(1), np.zeros(1))

        def control(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
            if self.k == self.fail_at:
                raise RuntimeError("law failed")
            return q + 1.0

        def apply(self, tau: np.ndarray) -> None:
            assert tau[0] == 1.0

        def log(self, u: np.ndarray, tau: np.ndarray) -> None:
            self.logged += 1

    stages = Counting(5)
    assert ControlCycle(stages).run() == 5 and stages.logged == 5
    failing = Counting(5, fail_at=3)
    cycle = ControlCycle(failing)
    with pytest.raises(RuntimeError, match="law failed"):
        cycle.run()
    assert cycle.cycles == 2 and failing.logged == 2
