"""The state a run starts from and carries, in `simulate` and in `ControlLoop` alike.

- one torque budget per robot period: a step given a longer period (a missed tick) still moves
  the torque by at most `τ̇_max T` from the torque the joint last received;
- `simulate` resets the controller and its estimator: two identical calls, identical runs;
- both loops start the law from the torque that holds the arm (the interface's where it has
  one, the plant's drive in simulation), and the safety layer's rate limit from the same;
- `hold` is the start torque (`reset` returns to it), `sync` the torque received mid-run;
- `SimInterface` primes its sensor's torque pipeline with that torque;
- the first command's rate counts from the torque held, not from zero;
- a run is "completed" only at rest; else `not_at_rest`, a non-zero exit of `smc-pin run`.
"""

from __future__ import annotations

import dataclasses
import threading
from typing import Any

import numpy as np
import numpy.typing as npt
import pinocchio as pin
import pytest

from smc_pin.cli.run import EXIT_CODES
from smc_pin.controllers import (
    ComputedTorque,
    DriveSpec,
    JointController,
    JointSMC,
    StateObserver,
)
from smc_pin.hardware import STOP_KINDS, ControlLoop, SafetyLimits, SimInterface
from smc_pin.hardware.loop import _AppliedTorque
from smc_pin.plants import PinocchioPlant
from smc_pin.robot import payload_past_last_joint
from smc_pin.sensing import ActuatorModel, SensorModel
from smc_pin.simulation import simulate
from smc_pin.trajectories import SinusoidTrajectory
from tests.conftest import cached_robot

QUIET = {"realtime_setup": False, "handle_sigint": False, "progress": False}
RATE = 1000.0


def _two_link() -> tuple[Any, np.ndarray, SinusoidTrajectory]:
    robot = cached_robot("su_leung_2link")
    q0 = np.array([-1.2, 0.3])
    return robot, q0, SinusoidTrajectory(q0, 0.2, 0.5, model=robot.model)


def _bias(robot: Any, q: np.ndarray) -> np.ndarray:
    return np.asarray(pin.rnea(robot.model, robot.data, q, np.zeros(robot.nv), np.zeros(robot.nv)))


# --- one torque budget per robot period ---------------------------------------------------
@pytest.mark.parametrize("law", ["JointSMC", "computed torque"])
def test_a_missed_tick_never_widens_the_torque_budget(law: str) -> None:
    robot, q0, _ = _two_link()
    drive = ActuatorModel(torque_rate_limit=RATE)
    if law == "JointSMC":
        # no reaching governor: the error below is the law's own to close, at the rate limit
        ctrl: JointController = JointSMC.auto(robot, 1e-3, q_ref=q0, actuator=drive,
                                              reaching_bandwidth=None)  # fmt: skip
    else:
        ctrl = ComputedTorque(robot, 400.0, 40.0, drive=DriveSpec(actuator=drive))
    ctrl.hold(_bias(robot, q0))
    zero = np.zeros(robot.nv)
    q_d = q0 + 0.3  # far off: the demand moves the torque at the rate limit
    last = _bias(robot, q0)
    for dt in (1e-3, 1e-3, 2e-3, 1e-3, 3e-3):  # two missed ticks among them
        u = ctrl.step(q0, zero, q_d, zero, zero, dt)
        assert np.max(np.abs(u - last)) <= RATE * 1e-3 * (1 + 1e-9), dt
        last = u
    # a torque received mid-run (a safety layer cut it): the next one moves on from it
    received = last - 0.7
    ctrl.sync(received)
    u = ctrl.step(q0, zero, q_d, zero, zero, 2e-3)
    assert np.max(np.abs(u - received)) <= RATE * 1e-3 * (1 + 1e-9)


# --- simulate starts every run from the controller's initial state ------------------------
def test_two_identical_simulate_calls_give_identical_runs() -> None:
    robot = cached_robot("panda")
    q_ref = robot.home()
    sensor = SensorModel(velocity="measured", delay_periods=1)
    drive = ActuatorModel.franka()
    ctrl = JointSMC.auto(robot, 1e-3, q_ref=q_ref, sensor=sensor, actuator=drive)
    assert ctrl.governor is not None
    plant = payload_past_last_joint(robot, 1.0)
    reference = SinusoidTrajectory(q_ref, 0.2, 0.25, model=robot.model)
    q0 = q_ref + 0.05  # an initial error: the reaching governor closes it
    kwargs: dict[str, Any] = {"q0": q0, "sensor": sensor, "actuator": drive, "progress": False}
    first = simulate(plant, ctrl, reference, 0.3, **kwargs)
    bandwidth = ctrl.governor.bandwidth
    second = simulate(plant, ctrl, reference, 0.3, **kwargs)
    assert ctrl.governor.bandwidth == bandwidth  # governed again, from the same error
    for name in ("u_command", "u", "q", "v", "eta"):
        np.testing.assert_array_equal(getattr(second, name), getattr(first, name), err_msg=name)


# --- both loops start the law from the torque that holds the arm --------------------------
def _holds(monkeypatch: pytest.MonkeyPatch, ctrl: Any) -> list[np.ndarray]:
    seen: list[np.ndarray] = []
    original = ctrl.hold

    def hold(u0: Any) -> None:
        seen.append(np.array(u0, dtype=float))
        original(u0)

    monkeypatch.setattr(ctrl, "hold", hold)
    return seen


@pytest.mark.parametrize("compensates", [False, True])
def test_both_loops_start_the_law_from_the_same_held_torque(
    monkeypatch: pytest.MonkeyPatch, compensates: bool
) -> None:
    robot, q0, reference = _two_link()
    truth = payload_past_last_joint(robot, 1.0)  # the held torque is not the model's
    drive = ActuatorModel(effort_limit=tuple(robot.effort_limit), torque_rate_limit=RATE)
    sensor = SensorModel(delay_periods=1)
    ctrl = JointSMC.auto(robot, 1e-3, q_ref=q0, sensor=sensor, actuator=drive)
    seen = _holds(monkeypatch, ctrl)
    simulate(PinocchioPlant(truth), ctrl, reference, 0.05, q0=q0, sensor=sensor,
             actuator=drive, progress=False)  # fmt: skip
    plant_bias = PinocchioPlant(truth).bias_torque(q0, np.zeros(robot.nv))
    np.testing.assert_allclose(seen[-1], plant_bias, atol=1e-12)
    seen.clear()
    iface = SimInterface(PinocchioPlant(truth), q0, sensor=sensor, actuator=drive,
                         compensates_gravity=compensates, pace="free")  # fmt: skip
    loop = ControlLoop(iface, ctrl, reference, 0.2, soft_start=0.05, stop_time=0.05,
                       hold_time=0.05, preflight=False, **QUIET)  # fmt: skip
    run = loop.run()
    # a robot adding gravity holds the arm with a zero command: the law's start is the model's
    # gravity then (what the loop adds back); else the torque the drive holds, the plant's
    expected = _bias(robot, q0) if compensates else plant_bias
    assert len(seen) == 1
    np.testing.assert_allclose(seen[0], expected, atol=1e-9)
    # the layer's rate limit starts from the same command
    held = np.zeros(robot.nv) if compensates else plant_bias
    np.testing.assert_allclose(run.timing.tau_held, held, atol=1e-9)
    assert run.max_torque_rate() <= RATE


def test_without_a_statement_the_loop_starts_from_the_model() -> None:
    """An interface without `held_torque`: the model's bias torque (zero command if it adds
    gravity itself), told to the law and to its estimator."""
    from tests.test_hardware import PlainArm, SimulatedArm

    robot, q0, reference = _two_link()
    for arm_cls in (SimulatedArm, PlainArm):
        ctrl = JointSMC.auto(robot, 1e-3, q_ref=q0, sensor=SensorModel(delay_periods=1))
        arm = arm_cls(robot, q0)
        loop = ControlLoop(arm, ctrl, reference, 0.1, soft_start=0.05, stop_time=0.05,
                           hold_time=0.05, preflight=False, **QUIET)  # fmt: skip
        state = arm.start_state()
        joint, sent = loop.start_torque(state)
        np.testing.assert_allclose(joint, _bias(robot, q0), atol=1e-12)
        np.testing.assert_allclose(sent, np.zeros(2) if arm.compensates_gravity else joint)
        observer = ctrl.estimator
        assert isinstance(observer, StateObserver)
        loop.run()
        np.testing.assert_allclose(observer._held, joint, atol=1e-12)


# --- hold is the start, sync is mid-run ----------------------------------------------------
def test_hold_is_restored_by_reset_and_sync_never_changes_it() -> None:
    robot, q0, _ = _two_link()
    drive = ActuatorModel(torque_rate_limit=RATE)
    ctrl = JointSMC.auto(robot, 1e-3, q_ref=q0, sensor=SensorModel(delay_periods=1),
                         actuator=drive)  # fmt: skip
    start = _bias(robot, q0)
    ctrl.hold(start)
    ctrl.step(q0, np.zeros(2), q0 + 0.1, np.zeros(2), np.zeros(2), 1e-3)
    ctrl.sync(start + 0.4)
    np.testing.assert_allclose(ctrl.law.held, start + 0.4)
    ctrl.reset()
    np.testing.assert_array_equal(ctrl.law.held, start)


def test_the_loop_wrapper_forwards_hold_and_sync_to_the_observer() -> None:
    robot, q0, _ = _two_link()
    observer = StateObserver(robot, 1e-3, 200.0, delay_periods=1)
    wrapped = _AppliedTorque(observer)
    wrapped.hold(np.array([1.0, 2.0]))
    np.testing.assert_array_equal(observer._held, [1.0, 2.0])
    wrapped.update(q0, np.zeros(2))
    wrapped.told(np.array([3.0, 4.0]))
    wrapped.sync(np.array([5.0, 6.0]))  # the joint received this for the last command
    np.testing.assert_array_equal(observer._applied(1), [5.0, 6.0])
    np.testing.assert_array_equal(observer._held, [1.0, 2.0])


def test_a_layer_that_acts_mid_run_leaves_the_start_torque_alone() -> None:
    robot, q0, reference = _two_link()
    drive = ActuatorModel(torque_rate_limit=RATE)
    ctrl = JointSMC.auto(robot, 1e-3, q_ref=q0, actuator=drive)
    iface = SimInterface(PinocchioPlant(robot), q0, actuator=drive, pace="free")
    base = SafetyLimits.for_robot(robot, torque_rate=100.0)  # slower than the law: it acts
    limits = dataclasses.replace(base, ramp_time=2.0)
    loop = ControlLoop(iface, ctrl, reference, 0.3, safety=limits, soft_start=0.1,
                       stop_time=0.1, hold_time=0.05, preflight=False, **QUIET)  # fmt: skip
    run = loop.run()
    assert run.rate_limited_steps > 0
    ctrl.reset()
    np.testing.assert_allclose(ctrl.law.held, _bias(robot, q0), atol=1e-9)


# --- the simulated robot's sensor pipeline and what the log reports ------------------------
def test_sim_interface_primes_its_delayed_sensor() -> None:
    robot, q0, _ = _two_link()
    plant = PinocchioPlant(robot)
    applied: list[np.ndarray] = []
    advance = plant.advance

    def record(tau: npt.ArrayLike, dt: float) -> None:
        applied.append(np.array(tau, dtype=float))
        advance(tau, dt)

    plant.advance = record  # type: ignore[method-assign]
    iface = SimInterface(plant, q0, sensor=SensorModel(delay_periods=1), pace="free")
    with iface:
        iface.read()
        iface.write(np.zeros(2))  # lands one period later
        iface.read()
        iface.read()
    bias = _bias(robot, q0)
    np.testing.assert_allclose(applied[0], bias, atol=1e-12)  # the held torque, not zero
    np.testing.assert_allclose(applied[1], np.zeros(2), atol=1e-12)


def test_the_first_command_rate_counts_from_the_held_torque() -> None:
    robot, q0, reference = _two_link()
    assert np.max(np.abs(_bias(robot, q0))) > 2.0  # from zero: thousands of N·m/s
    iface = SimInterface(PinocchioPlant(robot), q0, pace="free")
    limits = SafetyLimits.for_robot(robot)  # 999.999 N·m/s
    run = ControlLoop(iface, JointSMC.auto(robot, 1e-3, q_ref=q0), reference, 0.2,
                      safety=limits, soft_start=0.05, stop_time=0.05, hold_time=0.05,
                      preflight=False, **QUIET).run()  # fmt: skip
    assert run.max_torque_rate() <= RATE


def test_stop_closes_the_plant() -> None:
    robot, q0, _ = _two_link()
    plant = PinocchioPlant(robot)
    closed: list[bool] = []
    plant.close = lambda: closed.append(True)  # type: ignore[method-assign]
    with SimInterface(plant, q0, pace="free") as iface:
        iface.read()
    assert closed


# --- completed only at rest -----------------------------------------------------------------
class _Shaking(JointController):
    """Gravity and damping plus a sinusoidal push: the arm never comes to rest."""

    def __init__(self, robot: Any) -> None:
        self.robot = robot
        self._data = robot.model.createData()
        self.k = 0

    def reset(self) -> None:
        self.k = 0

    def step(self, q: Any, v: Any, q_d: Any, v_d: Any, a_d: Any, dt: float) -> np.ndarray:
        self.k += 1
        g = pin.computeGeneralizedGravity(self.robot.model, self._data, np.asarray(q))
        push = 1.0 * np.sin(2 * np.pi * 2.0 * self.k * 1e-3)
        return np.asarray(g - 0.5 * np.asarray(v) + np.array([push, 0.0]))


def test_a_run_not_at_rest_is_not_completed_and_exits_non_zero() -> None:
    robot, q0, reference = _two_link()
    iface = SimInterface(PinocchioPlant(robot), q0, pace="free")
    run = ControlLoop(iface, _Shaking(robot), reference, 0.2, soft_start=0.05, stop_time=0.05,
                      hold_time=0.05, rest_timeout=0.2, preflight=False, **QUIET).run()  # fmt: skip
    assert run.stop.kind == "not_at_rest" and "not at rest" in run.stop.reason
    assert run.stop.ramped
    assert set(EXIT_CODES) == set(STOP_KINDS)
    assert EXIT_CODES["completed"] == 0
    assert all(EXIT_CODES[kind] != 0 for kind in STOP_KINDS if kind != "completed")


def test_the_progress_bar_starts_no_thread_inside_the_loop() -> None:
    robot, q0, reference = _two_link()
    iface = SimInterface(PinocchioPlant(robot), q0, pace="free")
    threads: list[list[str]] = []
    read = iface.read

    def record() -> Any:
        threads.append([type(t).__name__ for t in threading.enumerate()])
        return read()

    iface.read = record  # type: ignore[method-assign]
    quiet = dict(QUIET, progress=True)
    ControlLoop(iface, JointSMC.auto(robot, 1e-3, q_ref=q0), reference, 0.1, soft_start=0.03,
                stop_time=0.03, hold_time=0.02, preflight=False, **quiet).run()  # fmt: skip
    assert threads and not any("TMonitor" in names for names in threads)


def test_franka_gives_the_scheduling_back_when_recovery_fails(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    from types import SimpleNamespace

    import smc_pin.hardware.franka as franka
    from smc_pin.hardware import FrankaInterface, HardwareError

    class Robot:
        def __init__(self, ip: str, config: Any) -> None:
            pass

        def automatic_error_recovery(self) -> None:
            raise RuntimeError("reflex still active")

        def read_once(self) -> Any:
            raise RuntimeError("unreachable")

    lib = SimpleNamespace(Robot=Robot, RealtimeConfig=SimpleNamespace(kEnforce=1, kIgnore=0))
    monkeypatch.setattr(franka, "_import_pylibfranka", lambda: lib)
    policy = ("SCHED_OTHER", 0)
    monkeypatch.setattr(franka, "_scheduling", lambda: policy)
    restored: list[Any] = []
    monkeypatch.setattr(franka, "_restore_scheduling", restored.append)
    iface = FrankaInterface("127.0.0.1", realtime="ignore", recover=True)
    with pytest.raises(HardwareError, match="automatic error recovery failed"):
        iface.__enter__()
    assert restored == [policy] and not iface.connected
