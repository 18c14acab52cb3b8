"""`--interface sim`: every arm of `smc-pin robots` with effort limits rehearses the robot loop
(pre-flight, safety layer, stop at rest, ramp-down, logs) behind `SimInterface`.

These runs use `pace="free"` (`--sim-pace free`): each `read()` is one tick later without
waiting for the wall clock, so a test lasts what the machine needs, and nothing here asserts a
timing figure (docs/hardware.md has the wall-clock measurements). Accuracy bounds are loose:
the runs are short.
"""

from __future__ import annotations

import contextlib
import io
import json
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pinocchio as pin
import pytest

from smc_pin.cli import main
from smc_pin.cli.run import build_controller
from smc_pin.hardware import (
    ControlLoop,
    PreflightError,
    SafetyLimits,
    SimInterface,
    franka_advice,
)
from smc_pin.hardware.franka import _error_flags
from smc_pin.plants import PinocchioPlant
from smc_pin.trajectories import SinusoidTrajectory
from tests.conftest import cached_robot

ARMS_WITH_EFFORT_LIMITS = [
    "su_leung_2link",
    "panda",
    "panda_fingers",
    "ur3",
    "ur5",
    "ur10",
    "xarm7",
    "z1",
    "z1_gripper",
    "so100",
    "so101",
]


def _load(name: str) -> Any:
    return cached_robot(name)  # shared with the other tests; never modified


def _amplitude(robot: Any, q0: np.ndarray, limits: SafetyLimits) -> np.ndarray:
    """0.05 rad, or less where the envelope around the home is narrower (a gripper's fingers)."""
    room = np.minimum(q0 - limits.q_lower, limits.q_upper - q0)
    return np.minimum(0.05, 0.5 * room)


def test_the_list_is_every_arm_with_effort_limits() -> None:
    from smc_pin.robot import known_robots

    limited = []
    for name in known_robots():
        effort = _load(name).effort_limit
        if np.all(np.isfinite(effort)) and np.all(effort > 0):
            limited.append(name)
    assert sorted(limited) == sorted(ARMS_WITH_EFFORT_LIMITS)


@pytest.mark.parametrize("name", ARMS_WITH_EFFORT_LIMITS)
def test_sim_interface_runs_the_robot_loop(name: str) -> None:
    robot = _load(name)
    q0 = robot.home()
    iface = SimInterface(PinocchioPlant(robot, dt=5e-4), q0, pace="free")
    ctrl = build_controller(iface, robot, q_ref=q0)
    amplitude = _amplitude(robot, q0, SafetyLimits.for_robot(robot))
    ref = SinusoidTrajectory(q0, amplitude, 0.5, model=robot.model)
    loop = ControlLoop(iface, ctrl, ref, 0.9, soft_start=0.3, stop_time=0.3, hold_time=0.1,
                       realtime_setup=False)  # fmt: skip
    run = loop.run()
    assert run.stop.kind == "completed" and "at rest" in run.stop.reason, run.stop
    assert run.plan is not None  # the pre-flight ran
    res, timing = run.result, run.timing
    assert np.abs(res.v[-1]).max() <= 0.02  # the last logged speed
    # the interface adds no gravity: what is sent is the joint torque, within the clip
    assert np.all(np.abs(timing.tau_sent) <= run.limits.torque_clip + 1e-9)
    held = pin.computeGeneralizedGravity(robot.model, robot.data, q0)
    sent = np.vstack([held, timing.tau_sent])  # the rate limit starts from the held torque
    assert np.abs(np.diff(sent, axis=0)).max() <= run.limits.torque_rate * 1e-3 * (1 + 1e-9)
    track = timing.phase == 0
    assert np.degrees(np.abs(res.q_error[track])).max() < 1.0
    assert iface.ticks == len(res.t) - 1  # one tick per logged cycle, none missed


def test_sim_refused_plan_never_moves_the_arm() -> None:
    robot = _load("panda")
    iface = SimInterface(PinocchioPlant(robot), robot.home(), pace="free")
    ctrl = build_controller(iface, robot)
    ref = SinusoidTrajectory(robot.home(), 2.5, 0.25, model=robot.model)
    with pytest.raises(PreflightError, match=r"joint 'panda_joint\d' \(index \d\) at t = "):
        ControlLoop(iface, ctrl, ref, 4.0, realtime_setup=False).run()
    assert iface.ticks == 0  # nothing integrated: torque control never started


def _run_cli(argv: list[str]) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    return code, out.getvalue(), err.getvalue()


def test_cli_sim_mujoco_realistic_run(tmp_path: Path) -> None:
    pytest.importorskip("mujoco")
    argv = ["run", "--interface", "sim", "--robot", "ur5", "--plant", "mujoco"]
    argv += ["--sensor", "realistic", "--sim-pace", "free", "--duration", "1.5"]
    argv += ["--soft-start", "0.4", "--stop-time", "0.4", "--hold-time", "0.2"]
    argv += ["--out", str(tmp_path), "--quiet", "--no-html", "--no-rt-setup"]
    code, printed, err = _run_cli(argv)
    assert code == 0, printed + err
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    # the reported velocity is a differenced 18-bit encoder: one step per period is 0.024 rad/s
    assert metrics["stop"]["kind"] == "completed" and metrics["last_speed"] <= 0.05
    assert metrics["plant"] == "mujoco" and metrics["sensor"] == "realistic"
    assert metrics["plan"]["joints"][0] == "shoulder_pan_joint"
    timing = np.load(tmp_path / "timing.npz")
    assert timing["compute_hist_counts"].sum() == len(timing["compute_s"])
    assert (tmp_path / "timing.png").stat().st_size > 0
    assert "real-time setup: frozen and disabled" in printed


def test_cli_dry_run_prints_the_plan_and_refuses_a_bad_one(tmp_path: Path) -> None:
    argv = ["run", "--interface", "sim", "--robot", "panda", "--dry-run", "--duration", "4"]
    argv += ["--out", str(tmp_path), "--quiet", "--no-html"]
    code, printed, _ = _run_cli(argv)
    assert code == 0, printed
    assert "peak |τ|" in printed and "passes the pre-flight" in printed
    plan = json.loads((tmp_path / "plan.json").read_text())
    assert len(plan["peak_torque"]) == 7 and (tmp_path / "plan.png").stat().st_size > 0
    assert not (tmp_path / "result.npz").exists()  # nothing ran
    code, printed, err = _run_cli([*argv, "--amplitude", "2.5"])
    assert code == 1 and "REFUSED" in err and "panda_joint" in err
    # the same plan without --dry-run: refused before any torque, exit 2
    argv = ["run", "--interface", "sim", "--robot", "panda", "--amplitude", "2.5"]
    argv += ["--duration", "4", "--out", str(tmp_path / "run"), "--quiet", "--no-html"]
    code, _, err = _run_cli(argv)
    assert code == 2 and "pre-flight refused the plan" in err
    assert not (tmp_path / "run" / "result.npz").exists()


def test_franka_errors_say_what_to_do() -> None:
    rt = franka_advice("libfranka: Running kernel does not have realtime capabilities.", [])
    assert "install a PREEMPT_RT kernel for a real arm" in rt
    assert "--realtime ignore for a simulator" in rt
    assert "--recover" in franka_advice("Motion aborted by reflex!", ["joint_reflex"])
    assert "1000 N·m/s" in franka_advice("x", ["controller_torque_discontinuity"])
    flags = SimpleNamespace(joint_reflex=True, cartesian_reflex=False, power_limit_violation=True)
    assert _error_flags(flags) == ["joint_reflex", "power_limit_violation"]


def test_sim_interface_validates() -> None:
    from smc_pin.errors import ConfigurationError

    robot = _load("su_leung_2link")
    with pytest.raises(ConfigurationError, match="pace"):
        SimInterface(PinocchioPlant(robot), pace="fast")
    iface = SimInterface(PinocchioPlant(robot), sensor=None, compensates_gravity=True)
    assert iface.sensor_model().is_exact and iface.torque_rate_limit == float("inf")
    assert SafetyLimits.for_robot(robot).nv == 2


def test_cartesian_plan_is_checked_as_joint_motion() -> None:
    from smc_pin.trajectories import CircleTrajectory, frame_pose

    robot = _load("panda")
    q0 = robot.home()
    iface = SimInterface(PinocchioPlant(robot), q0, pace="free")
    frame = robot.end_effector_frame
    ctrl = build_controller(iface, robot, space="cartesian", q_ref=q0, frame=frame, mode="pose")
    pose = frame_pose(robot, q0, frame)
    circle = CircleTrajectory.from_pose(pose, 0.05, 0.5, plane="xy")
    plan = ControlLoop(iface, ctrl, circle, 2.5, realtime_setup=False).plan(q0)
    assert plan is not None
    # the joint plan follows the circle: the tool's path from forward kinematics
    data = robot.model.createData()
    x = []
    for q in plan.q[::100]:
        pin.framesForwardKinematics(robot.model, data, q)
        x.append(np.array(data.oMf[robot.model.getFrameId(frame)].translation))
    assert 0.09 < np.ptp(np.array(x)[:, 0]) < 0.11  # across the 10 cm diameter
    np.testing.assert_allclose(plan.v[-1], 0.0, atol=1e-6)  # at rest at the end
    huge = CircleTrajectory.from_pose(pose, 0.6, 1.0, plane="xy")
    with pytest.raises(PreflightError, match=r"joint 'panda_joint\d' \(index \d\) at t = "):
        ControlLoop(iface, ctrl, huge, 2.5, realtime_setup=False).run()
    assert iface.ticks == 0
