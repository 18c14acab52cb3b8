"""The hardware layer without any robot or server: the safety layer, the soft start, and
`ControlLoop` driving an in-process arm (Pinocchio forward dynamics) through `RobotInterface`.

References are independent of the code under test: closed-form clips and rate bounds, finite
differences of the warped reference, RNEA for the gravity the loop must remove.
"""

from __future__ import annotations

import dataclasses
import math
import os
import signal
from typing import Any

import numpy as np
import pinocchio as pin
import pytest

from smc_pin.controllers import JointSMC
from smc_pin.errors import ConfigurationError, SmcPinError
from smc_pin.hardware import (
    ControlLoop,
    FrankaInterface,
    HardwareError,
    JointState,
    PreflightError,
    RobotInterface,
    SafetyLayer,
    SafetyLimits,
    SafetyViolationError,
    StartedReference,
    time_warp,
)
from smc_pin.sensing import ActuatorModel, SensorModel
from smc_pin.trajectories import SinusoidTrajectory
from tests.conftest import cached_robot

NV = 3
QUIET = {"realtime_setup": False}  # no CPU pinning or SCHED_FIFO for the test process


def limits(**kw: Any) -> SafetyLimits:
    base: dict[str, Any] = {
        "effort_limit": np.array([80.0, 40.0, 10.0]),
        "q_lower": np.full(NV, -1.0),
        "q_upper": np.full(NV, 1.0),
        "v_max": np.full(NV, 2.0),
        "hold_damping": np.full(NV, 3.0),
        "effort_fraction": 0.5,
        "torque_rate": 1000.0,
        "ramp_time": 0.2,
    }
    base.update(kw)
    return SafetyLimits(**base)


# --- the safety layer on its own ----------------------------------------------------------
def test_non_finite_torque_is_rejected_and_nothing_changes() -> None:
    layer = SafetyLayer(limits(), 1e-3)
    layer.command([0.5, 0.5, 0.5])
    for bad in ([np.nan, 0.0, 0.0], [0.0, np.inf, 0.0], [0.0, 0.0, -np.inf]):
        with pytest.raises(SafetyViolationError, match="non-finite torque"):
            layer.command(bad)
        np.testing.assert_array_equal(layer.last, [0.5, 0.5, 0.5])
    with pytest.raises(SafetyViolationError, match="shape"):
        layer.command([1.0, 2.0])
    assert issubclass(SafetyViolationError, SmcPinError)


def test_out_of_limit_torques_are_clipped_to_the_fraction() -> None:
    layer = SafetyLayer(limits(torque_rate=math.inf), 1e-3)
    out = layer.command([100.0, -100.0, 3.0])
    np.testing.assert_array_equal(out, [40.0, -20.0, 3.0])  # 0.5 · (80, 40, 10)
    assert layer.clipped_steps == 1 and layer.rate_limited_steps == 0
    layer.command([1.0, 1.0, 1.0])
    assert layer.clipped_steps == 1


def test_rate_limit_bounds_every_step_and_reaches_the_target() -> None:
    layer = SafetyLayer(limits(), 1e-3)  # 1000 N·m/s at 1 kHz: 1 N·m per step
    target = np.array([30.0, -12.5, 0.4])
    sent = [layer.command(target) for _ in range(40)]
    steps = np.abs(np.diff(np.vstack([np.zeros(NV), *sent]), axis=0))
    assert steps.max() <= 1.0 + 1e-12
    np.testing.assert_allclose(sent[0], [1.0, -1.0, 0.4])
    np.testing.assert_allclose(sent[12], [13.0, -12.5, 0.4])
    np.testing.assert_allclose(sent[-1], target)
    assert layer.rate_limited_steps == 29  # the 30th step is exactly 1 N·m


def test_envelope_position_velocity_and_non_finite_state() -> None:
    layer = SafetyLayer(limits(), 1e-3)
    layer.check_state(np.zeros(NV), np.ones(NV))
    with pytest.raises(SafetyViolationError, match=r"position envelope: q\[1\]"):
        layer.check_state(np.array([0.0, 1.01, 0.0]), np.zeros(NV))
    with pytest.raises(SafetyViolationError, match=r"position envelope: q\[2\] = -1.2"):
        layer.check_state(np.array([0.0, 0.0, -1.2]), np.zeros(NV))
    with pytest.raises(SafetyViolationError, match=r"velocity envelope: \|v\[0\]\| = 2.5"):
        layer.check_state(np.zeros(NV), np.array([-2.5, 0.0, 0.0]))
    with pytest.raises(SafetyViolationError, match="non-finite measured state"):
        layer.check_state(np.array([0.0, np.nan, 0.0]), np.zeros(NV))


def test_ramp_goes_to_the_hold_within_the_rate_limit() -> None:
    layer = SafetyLayer(limits(), 1e-3)
    layer.reset([20.0, -15.0, 4.0])
    start = layer.last
    hold = np.array([-0.3, 0.2, np.nan])  # a NaN in the hold becomes 0
    n = 200
    sent = [layer.ramp(start, hold, 1.0 - (j + 1) / n) for j in range(n)]
    assert np.abs(np.diff(np.vstack([start, *sent]), axis=0)).max() <= 1.0 + 1e-12
    np.testing.assert_allclose(sent[-1], [-0.3, 0.2, 0.0])


def test_limits_validation_and_for_robot() -> None:
    with pytest.raises(ConfigurationError, match="effort_fraction"):
        limits(effort_fraction=1.5)
    with pytest.raises(ConfigurationError, match="ramp_time"):
        limits(ramp_time=0.01)  # 0.5 · 80 N·m at 1000 N·m/s needs 0.04 s
    with pytest.raises(ConfigurationError, match="empty"):
        limits(q_lower=np.array([0.0, 0.0, 2.0]))
    with pytest.raises(ConfigurationError, match="torque_rate"):
        limits(torque_rate=0.0)
    panda = cached_robot("panda")
    lim = SafetyLimits.for_robot(panda, position_margin=0.1, velocity_fraction=0.5)
    np.testing.assert_allclose(lim.q_lower, panda.lower_position_limit + 0.1)
    np.testing.assert_allclose(lim.q_upper, panda.upper_position_limit - 0.1)
    np.testing.assert_allclose(lim.v_max, 0.5 * panda.velocity_limit)
    np.testing.assert_allclose(lim.torque_clip, 0.9 * panda.effort_limit)
    M = pin.crba(panda.model, panda.model.createData(), panda.home())
    np.testing.assert_allclose(lim.hold_damping, 10.0 * np.diag(M))
    tight = lim.with_envelope_around(panda.home(), 0.05)
    assert np.all(tight.q_upper - tight.q_lower <= 0.1 + 1e-12)
    with pytest.raises(ConfigurationError, match="half width"):
        lim.with_envelope_around(panda.home(), 0.0)


# --- the soft start ---------------------------------------------------------------------------
def test_time_warp_derivatives_and_continuity() -> None:
    T = 0.8
    for t in np.linspace(0.01, 1.2, 37):
        _, dtau, ddtau = time_warp(t, T)
        h = 1e-6
        assert dtau == pytest.approx((time_warp(t + h, T)[0] - time_warp(t - h, T)[0]) / (2 * h))
        assert ddtau == pytest.approx(
            (time_warp(t + h, T)[1] - time_warp(t - h, T)[1]) / (2 * h), abs=1e-6
        )
    assert time_warp(0.0, T) == (0.0, 0.0, 0.0)
    assert time_warp(T, T) == pytest.approx((0.5 * T, 1.0, 0.0))
    assert time_warp(3.0, 0.0) == (3.0, 1.0, 0.0)


def test_started_reference_starts_at_the_measured_state_at_rest() -> None:
    robot = cached_robot("panda")
    center = robot.home()
    traj = SinusoidTrajectory(center, 0.3, 0.25, model=robot.model)
    q0 = center + np.linspace(-0.05, 0.05, robot.nq)
    ref = StartedReference(traj, q0, blend=1.0, model=robot.model)
    q_d, v_d, a_d = ref(0.0)
    np.testing.assert_allclose(q_d, q0, atol=1e-15)
    np.testing.assert_array_equal(v_d, 0.0)
    np.testing.assert_array_equal(a_d, 0.0)
    h = 1e-5
    for t in (0.3, 0.99, 2.7):  # v_d and a_d are the derivatives of q_d
        qp, vp, _ = ref(t + h)
        qm, vm, _ = ref(t - h)
        np.testing.assert_allclose(ref(t)[1], (qp - qm) / (2 * h), atol=1e-7)
        np.testing.assert_allclose(ref(t)[2], (vp - vm) / (2 * h), atol=1e-5)
    # after the blend: the user's trajectory, shifted, half a blend late
    np.testing.assert_allclose(ref(2.5)[0], traj(2.0)[0] + (q0 - center), atol=1e-12)


# --- ControlLoop on an in-process arm ----------------------------------------------------
class SimulatedArm:
    """A `RobotInterface` over Pinocchio forward dynamics; adds gravity itself, like Franka."""

    control_period = 1e-3
    compensates_gravity = True
    torque_rate_limit = 1000.0

    def __init__(self, robot: Any, q0: np.ndarray, fail_read_at: int | None = None,
                 sigint_at: int | None = None) -> None:  # fmt: skip
        self.model = robot.model
        self.data = robot.model.createData()
        self.q, self.v = q0.copy(), np.zeros(robot.nv)
        self.t = 0.0
        self.tau: np.ndarray | None = None
        self.sent: list[np.ndarray] = []
        self.reads = 0
        self.stops = 0
        self.entered = 0
        self.fail_read_at = fail_read_at
        self.sigint_at = sigint_at

    def __enter__(self) -> SimulatedArm:
        self.entered += 1
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def sensor_model(self) -> SensorModel:
        return SensorModel()

    def actuator_model(self) -> ActuatorModel:
        return ActuatorModel.ideal()

    def start_state(self) -> JointState:
        return JointState(self.q.copy(), self.v.copy(), self.t, 1.0)

    def read(self) -> JointState:
        if self.tau is not None:
            g = pin.computeGeneralizedGravity(self.model, self.data, self.q).copy()
            for _ in range(10):  # semi-implicit Euler at 10 kHz, torque held
                a = pin.aba(self.model, self.data, self.q, self.v, self.tau + g)
                self.v = self.v + 1e-4 * a
                self.q = pin.integrate(self.model, self.q, 1e-4 * self.v)
            self.t += self.control_period
            self.tau = None
        self.reads += 1
        if self.fail_read_at is not None and self.reads == self.fail_read_at:
            raise HardwareError("connection lost")
        if self.sigint_at is not None and self.reads == self.sigint_at:
            os.kill(os.getpid(), signal.SIGINT)
        return JointState(self.q.copy(), self.v.copy(), self.t, 1.0)

    def write(self, tau: Any) -> None:
        assert self.tau is None, "two writes without a read"
        self.tau = np.array(tau, dtype=float)
        self.sent.append(self.tau.copy())

    def stop(self) -> None:
        self.stops += 1


@pytest.fixture(scope="module")
def two_link() -> Any:
    robot = cached_robot("su_leung_2link")
    q0 = np.array([-1.2, 0.3])
    controller = JointSMC.auto(robot, 1e-3, q_ref=q0)
    reference = SinusoidTrajectory(q0 + 0.2, 0.3, 0.5, model=robot.model)
    return robot, q0, controller, reference


def test_loop_tracks_removes_gravity_ramps_and_stops(two_link: Any) -> None:
    robot, q0, controller, reference = two_link
    arm = SimulatedArm(robot, q0)
    assert isinstance(arm, RobotInterface)
    run = ControlLoop(arm, controller, reference, 2.0, soft_start=0.5, **QUIET).run()
    assert run.stop.kind == "completed" and run.stop.ramped
    assert "at rest" in run.stop.reason
    assert arm.stops >= 1 and arm.entered == 1
    n_ramp = round(run.limits.ramp_time / 1e-3)
    assert np.count_nonzero(run.timing.phase == 1) == n_ramp
    res = run.result
    # 2 s of motion (its last second the stop), 0.5 s of hold at rest, then the ramp
    assert len(res.t) == 2500 + n_ramp
    np.testing.assert_allclose(np.diff(res.t), 1e-3, atol=1e-12)
    np.testing.assert_allclose(res.q_d[0], q0, atol=1e-12)  # no jump: starts where the arm is
    np.testing.assert_array_equal(res.v_d[0], 0.0)
    # the command excludes the model gravity (RNEA at rest) during tracking
    track = run.timing.phase == 0
    g = np.array([pin.rnea(robot.model, robot.data, q, np.zeros(2), np.zeros(2)) for q in res.q])
    np.testing.assert_allclose(run.timing.tau_sent[track], (res.u - g)[track], atol=1e-9)
    np.testing.assert_allclose(np.vstack(arm.sent), run.timing.tau_sent)
    assert run.max_torque_rate() <= 1000.0 * (1 + 1e-9)
    # completed at rest: the law keeps holding the arm over the last ticks, then stop()
    final = run.timing.phase == 1
    g_final = np.array(
        [pin.computeGeneralizedGravity(robot.model, robot.data, q) for q in res.q[final]]
    )
    np.testing.assert_allclose(run.timing.tau_sent[final], res.u[final] - g_final, atol=1e-9)
    assert np.abs(res.v[final]).max() <= 0.02
    err = np.degrees(np.abs(res.q_error[track][1000:])).max()
    assert err < 1.0, err


def test_loop_forced_violation_ramps_within_the_stated_time(two_link: Any) -> None:
    robot, q0, controller, reference = two_link
    arm = SimulatedArm(robot, q0)
    with pytest.raises(PreflightError, match=r"joint 'joint1' \(index 0\) at t = 0\.55\d s"):
        ControlLoop(arm, controller, reference, 3.0, start_envelope=0.1, **QUIET).run()
    assert arm.sent == [] and arm.stops >= 1  # refused before any torque
    arm = SimulatedArm(robot, q0)
    loop = ControlLoop(
        arm, controller, reference, 3.0, start_envelope=0.1, preflight=False, **QUIET
    )
    run = loop.run()
    assert run.stop.kind == "violation" and "position envelope" in run.stop.reason
    assert run.stop.ramped
    assert run.stop.t_stopped - run.stop.t_event == pytest.approx(run.limits.ramp_time - 1e-3)
    assert run.max_torque_rate() <= 1000.0 * (1 + 1e-9)
    assert arm.stops >= 1


def test_loop_controller_exception_and_interface_failure(two_link: Any) -> None:
    robot, q0, controller, reference = two_link

    class Failing(JointSMC):
        calls = 0

        def step(self, *args: Any, **kw: Any) -> np.ndarray:
            Failing.calls += 1
            if Failing.calls == 300:
                raise FloatingPointError("boom")
            return super().step(*args, **kw)

    failing = Failing.auto(robot, 1e-3, q_ref=q0)
    arm = SimulatedArm(robot, q0)
    run = ControlLoop(arm, failing, reference, 2.0, **QUIET).run()
    assert run.stop.kind == "exception" and "boom" in run.stop.reason and run.stop.ramped
    assert arm.stops >= 1

    class FailsAfterWrite(JointSMC):  # the log's read of `s` fails after the write
        reads = 0

        @property
        def s(self) -> np.ndarray:
            FailsAfterWrite.reads += 1
            if FailsAfterWrite.reads == 200:
                raise RuntimeError("log failed")
            return super().s

    late = FailsAfterWrite.auto(robot, 1e-3, q_ref=q0)
    arm = SimulatedArm(robot, q0)  # asserts read, write, read, write... throughout
    run = ControlLoop(arm, late, reference, 2.0, **QUIET).run()
    assert run.stop.kind == "exception" and "log failed" in run.stop.reason, run.stop
    assert run.stop.ramped and len(arm.sent) == arm.reads
    arm = SimulatedArm(robot, q0, fail_read_at=100)
    run = ControlLoop(arm, controller, reference, 2.0, **QUIET).run()
    assert run.stop.kind == "interface" and not run.stop.ramped
    assert "connection lost" in run.stop.reason and arm.stops >= 1


def test_loop_sigint_ramps_down(two_link: Any) -> None:
    robot, q0, controller, reference = two_link
    arm = SimulatedArm(robot, q0, sigint_at=500)
    previous = signal.getsignal(signal.SIGINT)
    run = ControlLoop(arm, controller, reference, 2.0, **QUIET).run()
    assert signal.getsignal(signal.SIGINT) is previous  # restored
    assert run.stop.kind == "sigint" and run.stop.ramped
    assert run.stop.t_event == pytest.approx(0.499, abs=2e-3)


def test_franka_interface_validates_without_pylibfranka_at_import() -> None:
    with pytest.raises(ConfigurationError, match="realtime"):
        FrankaInterface("127.0.0.1", realtime="sometimes")
    with pytest.raises(ConfigurationError, match="ip"):
        FrankaInterface("  ")
    iface = FrankaInterface("127.0.0.1", realtime="ignore")
    assert iface.compensates_gravity and iface.control_period == 1e-3
    assert iface.torque_rate_limit == 1000.0 and not iface.connected
    with pytest.raises(HardwareError, match="before connecting"):
        iface.read()
    iface.stop()  # idempotent when not connected


def test_importing_the_hardware_layer_does_not_import_pylibfranka() -> None:
    import subprocess
    import sys

    code = (
        "import sys, smc_pin.hardware, smc_pin.cli.run\n"
        "assert 'pylibfranka' not in sys.modules and 'franky_sim' not in sys.modules\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, timeout=120)


def test_tabulated_reference_matches_the_started_one_at_every_tick() -> None:
    from smc_pin.hardware import TabulatedReference

    robot = cached_robot("ur5")
    center = robot.home()
    traj = SinusoidTrajectory(center, 0.3, 0.25, model=robot.model)
    q0 = center + 0.02
    started = StartedReference(traj, q0, blend=1.0, model=robot.model)
    table = TabulatedReference(StartedReference(traj, center, blend=1.0), 1e-3, 3001)
    table.shift[:] = q0 - center
    for t in (0.0, 0.0004, 0.5, 1.0, 2.2, 3.0):
        k = round(t / 1e-3)
        for a, b in zip(table(t), started(k * 1e-3), strict=True):
            np.testing.assert_allclose(a, b, atol=1e-12)
    np.testing.assert_array_equal(table(10.0)[0], table(3.0)[0])  # held after the last row


def test_move_to_goes_from_the_measured_start_to_the_goal(two_link: Any) -> None:
    from smc_pin.hardware import MoveTo

    robot, q0, controller, _ = two_link
    goal = q0 + np.array([0.3, -0.2])
    arm = SimulatedArm(robot, q0)
    run = ControlLoop(arm, controller, MoveTo(goal, 1.0, model=robot.model), 1.5, **QUIET).run()
    assert run.stop.kind == "completed"
    res = run.result
    np.testing.assert_allclose(res.q_d[0], q0, atol=1e-12)  # the quintic starts at the arm
    np.testing.assert_allclose(res.q_d[1200], goal, atol=1e-12)  # and holds the goal
    np.testing.assert_allclose(res.q[1400], goal, atol=2e-3)


# --- the safety promises: limits on the torque the joint receives ---------------------------
def test_clip_acts_on_the_joint_torque_with_and_without_robot_gravity() -> None:
    lim = limits(torque_rate=math.inf)  # clip 0.5 · (80, 40, 10) = (40, 20, 5)
    g = np.array([25.0, -18.0, 4.0])
    u = np.array([50.0, -30.0, 3.0])  # the joint torque the law wants, gravity included
    plain = SafetyLayer(lim, 1e-3)
    np.testing.assert_array_equal(plain.command(u), [40.0, -20.0, 3.0])  # sent = joint torque
    franka = SafetyLayer(lim, 1e-3)
    sent = franka.command(u, g)  # the robot adds g itself: the joint receives sent + g
    np.testing.assert_allclose(sent + g, [40.0, -20.0, 3.0])
    np.testing.assert_allclose(sent, [15.0, -2.0, -1.0])
    # gravity beyond the clip is clipped too: the promise is on the joint, not on u − g
    heavy = SafetyLayer(lim, 1e-3)
    np.testing.assert_allclose(heavy.command(g * 3.0, g * 3.0) + g * 3.0, [40.0, -20.0, 5.0])
    # the ramp's hold is the joint torque g − D v, treated the same way
    ramp = SafetyLayer(lim, 1e-3)
    hold = np.array([60.0, 0.0, 0.0])
    np.testing.assert_allclose(ramp.ramp(np.zeros(NV), hold, 0.0, g) + g, [40.0, 0.0, 0.0])


def test_rate_limit_on_what_is_sent_and_it_wins_over_the_clip() -> None:
    lim = limits()  # 1 N·m per period
    layer = SafetyLayer(lim, 1e-3)
    g = np.array([10.0, 0.0, 0.0])
    sent = [layer.command(np.array([30.0, 5.0, 0.0]), g) for _ in range(25)]
    steps = np.abs(np.diff(np.vstack([np.zeros(NV), *sent]), axis=0))
    assert steps.max() <= 1.0 + 1e-12
    np.testing.assert_allclose(sent[-1], [20.0, 5.0, 0.0])
    # the robot's gravity jumps by 20 N·m: the joint torque comes back to the clip at the
    # rate limit's pace, not by a jump the robot would abort on
    moved = [
        layer.command(np.array([50.0, 5.0, 0.0]), np.array([30.0, 0.0, 0.0])) for _ in range(12)
    ]
    np.testing.assert_allclose(moved[0][0], 19.0)
    np.testing.assert_allclose(moved[-1][0] + 30.0, 40.0)


def test_default_torque_rate_keeps_a_margin_below_franka() -> None:
    from smc_pin.hardware import TORQUE_RATE_MARGIN

    panda = cached_robot("panda")
    assert SafetyLimits.for_robot(panda).torque_rate == 1000.0 - TORQUE_RATE_MARGIN == 999.999
    robot, q0 = cached_robot("su_leung_2link"), np.array([-1.2, 0.3])
    ctrl = JointSMC.auto(robot, 1e-3, q_ref=q0)
    ref = SinusoidTrajectory(q0, 0.05, 0.5)
    with pytest.raises(ConfigurationError, match="below the robot's limit"):
        ControlLoop(SimulatedArm(robot, q0), ctrl, ref, 2.0,
                    safety=SafetyLimits.for_robot(robot, torque_rate=1000.0))  # fmt: skip
    ur10 = cached_robot("ur10")  # 330 N·m joints: the ramp lengthens to what the rate needs
    assert SafetyLimits.for_robot(ur10).ramp_time == pytest.approx(0.298)


# --- the pre-flight -------------------------------------------------------------------------
def test_preflight_refuses_too_fast_and_too_much_torque_before_any_torque(two_link: Any) -> None:
    robot, q0, controller, _ = two_link
    fast = SinusoidTrajectory(q0, 0.3, 0.5, model=robot.model)  # 0.94 rad/s peak
    slow_arm = SafetyLimits.for_robot(robot, velocity_fraction=0.01)  # 0.2 rad/s
    arm = SimulatedArm(robot, q0)
    with pytest.raises(PreflightError, match=r"\|v\| = .* above the velocity bound 0.2000"):
        ControlLoop(arm, controller, fast, 3.0, safety=slow_arm, **QUIET).run()
    assert arm.sent == [] and arm.reads == 0  # torque control never started
    weak = SafetyLimits.for_robot(robot, effort_fraction=0.05)  # 10 N·m against its gravity
    slow = SinusoidTrajectory(q0, 0.05, 0.25, model=robot.model)
    arm = SimulatedArm(robot, q0)
    with pytest.raises(PreflightError, match=r"predicted torque .* above the effort clip 10"):
        ControlLoop(arm, controller, slow, 3.0, safety=weak, **QUIET).run()
    assert arm.sent == []
    # the same plan with the limits it fits: the pre-flight's torque is inverse dynamics
    loop = ControlLoop(SimulatedArm(robot, q0), controller, slow, 3.0, payload=0.0, **QUIET)
    plan = loop.plan(q0)
    assert plan is not None
    k = 1700
    tau = pin.rnea(robot.model, robot.data, plan.q[k], plan.v[k], plan.a[k])
    np.testing.assert_allclose(plan.tau[k], tau, atol=1e-9)
    np.testing.assert_allclose(plan.q[0], q0, atol=1e-12)  # shifted to the start
    np.testing.assert_allclose(plan.v[-1], 0.0, atol=1e-12)  # and at rest at the end


def test_check_plan_names_joint_time_and_limit() -> None:
    from smc_pin.hardware import check_plan

    robot = cached_robot("panda")
    lim = SafetyLimits.for_robot(robot)
    t = np.arange(200) * 1e-3
    q = np.tile(robot.home(), (200, 1))
    v = np.zeros((200, 7))
    a = np.zeros((200, 7))
    a[120:, 5] = 12.0  # joint 6 accelerates beyond 10 rad/s² at t = 0.12 s
    with pytest.raises(PreflightError, match=r"joint 'panda_joint6' \(index 5\) at t = 0.120 s"):
        check_plan(robot, t, q, v, a, lim, compensates_gravity=True)
    plan = check_plan(robot, t, q, v, a, lim, compensates_gravity=True, check=False)
    assert plan.peak_rate[5] > 0 and plan.summary()["joints"][5] == "panda_joint6"


# --- the stop at rest -------------------------------------------------------------------------
def test_time_warp_stop_is_smooth_and_rests() -> None:
    blend, end, stop = 0.5, 3.0, 1.0
    h = 1e-6
    for t in np.linspace(0.01, 3.4, 61):
        _, dtau, ddtau = time_warp(t, blend, end, stop)
        tp, tm = time_warp(t + h, blend, end, stop), time_warp(t - h, blend, end, stop)
        np.testing.assert_allclose(dtau, (tp[0] - tm[0]) / (2 * h), atol=1e-5)
        np.testing.assert_allclose(ddtau, (tp[1] - tm[1]) / (2 * h), atol=1e-4)
    assert time_warp(end, blend, end, stop)[1:] == (0.0, 0.0)
    assert time_warp(end + 5.0, blend, end, stop)[0] == time_warp(end, blend, end, stop)[0]
    with pytest.raises(ConfigurationError, match="soft start"):
        time_warp(0.0, 1.0, 1.5, 1.0)


def test_completed_run_ends_at_rest(two_link: Any) -> None:
    robot, q0, controller, reference = two_link
    run = ControlLoop(SimulatedArm(robot, q0), controller, reference, 2.0, soft_start=0.5,
                      stop_time=0.8, **QUIET).run()  # fmt: skip
    assert run.stop.kind == "completed" and "at rest" in run.stop.reason
    res = run.result
    assert np.abs(res.v[-1]).max() <= 0.02  # the last logged speed
    rest = (res.t >= 2.0) & (run.timing.phase == 0)
    assert np.all(res.v_d[rest] == 0.0) and np.ptp(res.q_d[rest], axis=0).max() == 0.0


# --- the estimator sees what the joint receives, and missed ticks ---------------------------
class SkippingArm(SimulatedArm):
    """Lets one robot tick pass unseen: read number `skip_at` returns two periods later."""

    def __init__(self, *args: Any, skip_at: int, **kw: Any) -> None:
        super().__init__(*args, **kw)
        self.skip_at = skip_at

    def read(self) -> JointState:
        if self.reads + 1 == self.skip_at and self.tau is not None:
            held = self.tau.copy()
            super().read()  # the tick the loop does not see, the torque held
            self.reads -= 1
            self.tau = held
        return super().read()


def test_estimator_told_the_applied_torque_and_the_missed_tick(two_link: Any) -> None:
    from smc_pin.sensing import SensorModel

    robot, q0, _, reference = two_link
    ctrl = JointSMC.auto(robot, 1e-3, q_ref=q0, sensor=SensorModel(delay_periods=1))
    observer = ctrl.estimator
    assert observer is not None
    told: list[np.ndarray] = []
    updates: list[float] = []
    commanded = observer.commanded
    update = observer.update

    def record_commanded(u: Any) -> None:
        told.append(np.array(u, dtype=float))
        commanded(u)

    def record_update(q: Any, v: Any) -> Any:
        updates.append(1.0)
        return update(q, v)

    observer.commanded = record_commanded  # type: ignore[method-assign]
    observer.update = record_update  # type: ignore[method-assign]
    dts: list[float] = []
    step = ctrl.step

    def record_step(*args: Any) -> Any:
        dts.append(args[-1])
        return step(*args)

    ctrl.step = record_step  # type: ignore[method-assign]
    # the clip acts: joint 2's just below the peak the same law asks for unclipped (a tighter
    # clip held for long leaves this high-gain law oscillating: not at rest, not "completed")
    probe = JointSMC.auto(robot, 1e-3, q_ref=q0, sensor=SensorModel(delay_periods=1))
    free = ControlLoop(SkippingArm(robot, q0, skip_at=400), probe, reference, 1.5,
                       soft_start=0.3, stop_time=0.3, preflight=False, **QUIET).run()  # fmt: skip
    base = SafetyLimits.for_robot(robot)
    effort = base.effort_limit.copy()
    effort[1] = 0.98 * float(np.max(np.abs(free.result.u[:, 1]))) / base.effort_fraction
    lim = dataclasses.replace(base, effort_limit=effort)
    arm = SkippingArm(robot, q0, skip_at=400)
    run = ControlLoop(arm, ctrl, reference, 1.5, soft_start=0.3, stop_time=0.3, safety=lim,
                      preflight=False, **QUIET).run()  # fmt: skip
    del told[0], updates[0], dts[0]  # the warm-up step at the home pose, before the run
    assert ctrl.estimator is observer  # put back after the run
    from smc_pin.hardware.loop import _AppliedTorque

    wrapped = _AppliedTorque(observer)  # what the law sees during the run: its own observer
    np.testing.assert_array_equal(wrapped.disturbance, observer.disturbance)
    assert wrapped.lead == observer.lead and wrapped.delay_periods == observer.delay_periods
    assert run.timing.missed_ticks == 1
    assert run.stop.kind == "completed"
    track = len(run.result.t)  # completed: the law ran at every tick, the final hold included
    # one update and one torque per robot tick, the unseen one included
    assert len(updates) == len(told) == track + 1
    # the law stepped by the period that passed
    assert sum(dt > 1.5e-3 for dt in dts) == 1 and dts[399] == pytest.approx(2e-3)
    # what the estimator was told: the torque sent plus the gravity the robot adds, i.e. the
    # torque the joint received, not the law's own output (which the rate limit cut at the start)
    g = np.array([pin.computeGeneralizedGravity(robot.model, robot.data, q) for q in run.result.q])
    joint = run.timing.tau_sent[:track] + g[:track]
    seen = np.delete(np.vstack(told), 399, axis=0)  # drop the filled-in tick
    np.testing.assert_allclose(seen, joint, atol=1e-9)
    np.testing.assert_allclose(told[399], told[398])  # the held torque over the unseen tick
    assert run.clipped_steps > 0
    assert np.abs(run.result.u[:track] - joint).max() > 1.0  # the law asked for more


class PlainArm(SimulatedArm):
    """The same arm, but the command is the joint torque: it adds no gravity."""

    compensates_gravity = False

    def read(self) -> JointState:
        if self.tau is not None:
            self.tau = self.tau - pin.computeGeneralizedGravity(self.model, self.data, self.q)
        return super().read()


def test_loop_clip_bounds_the_joint_torque_on_both_kinds_of_robot(two_link: Any) -> None:
    robot, q0, controller, reference = two_link
    g0 = pin.computeGeneralizedGravity(robot.model, robot.data, q0)
    fraction = 1.15 * float(np.max(np.abs(g0) / robot.effort_limit))  # just above gravity
    lim = SafetyLimits.for_robot(robot, effort_fraction=fraction)
    runs = {}
    for arm in (SimulatedArm(robot, q0), PlainArm(robot, q0)):
        runs[arm.compensates_gravity] = run = ControlLoop(
            arm, controller, reference, 1.5, soft_start=0.3, stop_time=0.3, safety=lim,
            preflight=False, **QUIET,
        ).run()  # fmt: skip
        g = np.array(
            [pin.computeGeneralizedGravity(robot.model, robot.data, q) for q in run.result.q]
        )
        joint = run.timing.tau_sent + (g if arm.compensates_gravity else 0.0)
        assert np.all(np.abs(joint) <= lim.torque_clip + 1e-9)
        assert run.clipped_steps > 0
    # what is sent differs by the gravity the robot adds; the joint torque is the law's, clipped
    comp, plain = runs[True], runs[False]
    g = np.array([pin.computeGeneralizedGravity(robot.model, robot.data, q) for q in comp.result.q])
    np.testing.assert_allclose(
        comp.timing.tau_sent[:50] + g[:50], plain.timing.tau_sent[:50], atol=1e-6
    )
