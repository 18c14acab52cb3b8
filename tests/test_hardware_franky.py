"""`smc-pin run` and `ControlLoop` end to end against franky-sim, a MuJoCo FR3 that speaks the
libfranka protocol, through pylibfranka.

The server is a `franky-sim --simulator mujoco --hostname 127.0.0.1` process started here and
stopped by its process id; nothing connects anywhere but 127.0.0.1. Skipped, with the reason,
when pylibfranka, franky-sim or mujoco is missing (`pip install -e ".[franka]"`) or when port
1337 or 1338 is taken. Accuracy bounds are looser than the 10 s figures of docs/hardware.md:
these runs are short and the machine is shared.
"""

from __future__ import annotations

import contextlib
import importlib.util
import io
import json
import math
import os
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from smc_pin.cli import main
from smc_pin.controllers import CartesianSMC, JointSMC
from smc_pin.hardware import ControlLoop, FrankaInterface
from smc_pin.simulation import SimulationResult, task_metrics
from smc_pin.trajectories import CircleTrajectory, SinusoidTrajectory, frame_pose

HOST = "127.0.0.1"
PORTS = (1337, 1338)
FRANKY_START = np.array([0.0, 0.0, 0.0, -1.57, 0.0, 1.57, 0.785])  # franky-sim's initial q
_MISSING = [
    m for m in ("pylibfranka", "franky_sim", "mujoco") if importlib.util.find_spec(m) is None
]

pytestmark = pytest.mark.skipif(
    bool(_MISSING),
    reason=f"needs {', '.join(_MISSING)}: pip install -e '.[franka]' to run the franky-sim tests",
)


def _taken_port() -> int | None:
    for port in PORTS:
        with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
            try:
                s.bind((HOST, port))
            except OSError:
                return port
    return None


def _franky_sim_command() -> list[str]:
    beside = Path(sys.executable).with_name("franky-sim")
    exe = str(beside) if beside.exists() else shutil.which("franky-sim")
    if exe is None:
        pytest.skip("the franky-sim command is not on PATH")
    return [exe, "--simulator", "mujoco", "--hostname", HOST]


class _Output:
    """Collects a process's output in a thread, so that reading never blocks the test."""

    def __init__(self, stream: io.TextIOBase) -> None:
        self.text = ""
        self._lock = threading.Lock()
        self._thread = threading.Thread(target=self._pump, args=(stream,), daemon=True)
        self._thread.start()

    def _pump(self, stream: io.TextIOBase) -> None:
        for chunk in iter(lambda: stream.read(1), ""):
            with self._lock:
                self.text += chunk

    def wait_for(self, needle: str, timeout: float, proc: subprocess.Popen[str]) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            with self._lock:
                if needle in self.text:
                    return True
            if proc.poll() is not None:
                return False
            time.sleep(0.05)
        return False


def _stop(proc: subprocess.Popen[str]) -> None:
    """SIGINT by pid (the server shuts down cleanly), then SIGKILL if it lingers."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=10)


@pytest.fixture
def franky_server() -> Iterator[int]:
    """A fresh server per test: the arm at rest at franky-sim's start, whatever ran before."""
    port = _taken_port()
    if port is not None:
        pytest.skip(f"port {port} on {HOST} is taken (another franky-sim?): not starting ours")
    proc = subprocess.Popen(
        _franky_sim_command(),
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        stdin=subprocess.DEVNULL,
    )
    assert proc.stdout is not None
    out = _Output(proc.stdout)
    try:
        if not out.wait_for("Connect to the server", 90.0, proc):
            pytest.fail(f"franky-sim did not come up:\n{out.text}")
        yield proc.pid
    finally:
        _stop(proc)
        assert proc.poll() is not None, "franky-sim outlived its test"
        with pytest.raises(ProcessLookupError):
            os.kill(proc.pid, 0)


@pytest.fixture(scope="module")
def fr3_urdf() -> str:
    import franky_sim

    return str(Path(franky_sim.__file__).parent / "assets" / "fr3.urdf")


@pytest.fixture(scope="module")
def fr3(fr3_urdf: str):  # type: ignore[no-untyped-def]
    from smc_pin.cli.run import load_franka_robot

    return load_franka_robot(fr3_urdf, [])


def test_joint_run_through_the_cli(franky_server: int, fr3_urdf: str, tmp_path: Path) -> None:
    argv = ["run", "--interface", "franka", "--robot-ip", HOST, "--realtime", "ignore"]
    argv += ["--robot", fr3_urdf, "--trajectory", "sinusoid", "--amplitude", "0.3"]
    argv += ["--frequency", "0.25", "--duration", "4", "--out", str(tmp_path)]
    argv += ["--quiet", "--no-html", "--no-rt-setup"]
    with contextlib.redirect_stdout(io.StringIO()) as printed:
        code = main(argv)
    assert code == 0, printed.getvalue()
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert metrics["stop"]["kind"] == "completed" and metrics["stop"]["ramped"]
    assert "at rest" in metrics["stop"]["reason"]
    assert metrics["controller"] == "JointSMC.auto" and metrics["plan"]["joints"]
    result = SimulationResult.load(tmp_path / "result.npz")
    timing = np.load(tmp_path / "timing.npz")
    track = timing["phase"] == 0
    t = result.t[track]
    assert t[-1] >= 4.0 - 1e-9
    # the robot's clock paces the loop: samples 1 ms apart (missed ticks and compute time are
    # measured in docs/hardware.md, not asserted: the machine is shared)
    assert np.median(np.diff(t)) == pytest.approx(1e-3)
    # completed = at rest: the last logged speed, after the stop, the hold and the ramp
    assert np.abs(result.v[-1]).max() <= 0.02
    # the worst-joint RMS after 2 s, recomputed from result.npz
    window = t >= metrics["window_start_s"] - 1e-12
    rms = np.sqrt(np.mean(result.q_error[track][window] ** 2, axis=0))
    np.testing.assert_allclose(np.degrees(rms), metrics["rms_deg"], atol=1e-5)
    assert np.degrees(rms).max() <= 0.5, np.degrees(rms)
    # the sent torque never changed faster than 1000 − 1e-3 N·m/s, from the zero before the start
    sent = np.vstack([np.zeros(7), timing["tau_sent"]])
    assert np.abs(np.diff(sent, axis=0)).max() <= 0.999999 + 1e-12
    assert metrics["safety"]["max_torque_rate"] <= 999.999 + 1e-6


def test_cartesian_circle(franky_server: int, fr3) -> None:  # type: ignore[no-untyped-def]
    q_home = fr3.home()
    frame = fr3.end_effector_frame
    controller = CartesianSMC.auto(fr3, frame, "pose", 1e-3, q_ref=q_home)
    circle = CircleTrajectory.from_pose(frame_pose(fr3, q_home, frame), 0.1, 0.5, plane="xy")
    # 2.9 s with the 1 s soft start and the 1 s stop: 0.95 turn of the path, ending before it
    # comes back through the start, where the arm's joints 1 and 3 are aligned
    # (docs/hardware.md, known issue)
    policy = os.sched_getscheduler(0)
    run = ControlLoop(FrankaInterface(HOST, "ignore"), controller, circle, 2.9,
                      realtime_setup=False).run()  # fmt: skip
    assert os.sched_getscheduler(0) == policy  # libfranka's SCHED_FIFO 99 given back
    assert run.stop.kind == "completed", (run.stop, run.timing.summary())
    tracked = run.tracking_result()
    np.testing.assert_allclose(tracked.q[0], FRANKY_START, atol=2e-3)  # a fresh server
    m = task_metrics(tracked, t_start=1.2)
    assert m.position_rms <= 1e-3, m.position_rms
    # the path really is the 10 cm circle: across its diameter along x after the soft start
    x = tracked.x[tracked.t >= 1.0]
    assert np.ptp(x[:, 0]) > 0.15, np.ptp(x[:, 0])
    assert run.max_torque_rate() <= 1000.0 * (1 + 1e-9)


def test_refused_plan_then_forced_violation(  # type: ignore[no-untyped-def]
    franky_server: int, fr3, fr3_urdf: str, tmp_path: Path
) -> None:
    # a typo in a first run: refused by the pre-flight, nothing sent, the arm has not moved
    argv = ["run", "--interface", "franka", "--robot-ip", HOST, "--realtime", "ignore"]
    argv += ["--robot", fr3_urdf, "--amplitude", "2.5", "--duration", "4"]
    argv += ["--out", str(tmp_path), "--quiet", "--no-html"]
    with contextlib.redirect_stderr(io.StringIO()) as err:
        assert main(argv) == 2
    assert "pre-flight refused the plan: joint 'fr3_joint" in err.getvalue()
    assert not (tmp_path / "result.npz").exists()
    with FrankaInterface(HOST, "ignore") as arm:
        np.testing.assert_allclose(arm.start_state().q, FRANKY_START, atol=2e-3)
    if "PREEMPT_RT" not in os.uname().version:  # libfranka refuses realtime here: say what to do
        argv = ["run", "--robot-ip", HOST, "--robot", fr3_urdf, "--duration", "3"]
        argv += ["--out", str(tmp_path / "rt"), "--quiet", "--no-html", "--no-rt-setup"]
        with contextlib.redirect_stderr(io.StringIO()) as err:
            assert main(argv) == 2
        text = err.getvalue()
        assert "install a PREEMPT_RT kernel for a real arm" in text, text
        assert "--realtime ignore for a simulator" in text
    # the envelope forced during the run (the pre-flight off, or it would refuse the plan)
    q_home = fr3.home()
    controller = JointSMC.auto(fr3, 1e-3, q_ref=q_home)
    reference = SinusoidTrajectory(q_home, 0.3, 0.25, model=fr3.model)
    loop = ControlLoop(FrankaInterface(HOST, "ignore"), controller, reference, 4.0,
                       start_envelope=0.05, preflight=False, realtime_setup=False)  # fmt: skip
    run = loop.run()
    stop = run.stop
    assert stop.kind == "violation" and "position envelope" in stop.reason, stop
    assert stop.ramped and stop.t_event < 4.0
    ramp = run.timing.phase == 1
    assert np.count_nonzero(ramp) == round(stop.ramp_time / 1e-3)
    # the stated time on the robot's clock (a missed tick may stretch it by a period or two)
    assert stop.t_stopped - stop.t_event == pytest.approx(stop.ramp_time - 1e-3, abs=3e-3)
    assert run.max_torque_rate() <= 1000.0 * (1 + 1e-9)
    hold = -run.limits.hold_damping * run.result.v[-1]
    np.testing.assert_allclose(run.timing.tau_sent[-1], hold, atol=1e-9)


def test_sigint_ramps_down_and_exits(franky_server: int, fr3_urdf: str, tmp_path: Path) -> None:
    cmd = [sys.executable, "-m", "smc_pin", "run", "--robot-ip", HOST, "--realtime", "ignore"]
    cmd += ["--robot", fr3_urdf, "--duration", "30", "--out", str(tmp_path), "--no-html"]
    proc = subprocess.Popen(
        cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, stdin=subprocess.DEVNULL
    )
    assert proc.stdout is not None
    out = _Output(proc.stdout)
    try:
        assert out.wait_for("running", 60.0, proc), out.text
        time.sleep(1.0)
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=10)
    assert proc.returncode == 130, out.text
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert metrics["stop"]["kind"] == "sigint" and metrics["stop"]["ramped"]
    # interrupted while tracking (a loaded machine slows franky-sim's clock below real time)
    assert 0.0 < metrics["stop"]["t_event_s"] < 10.0 and metrics["tracked_s"] > 0.05
    assert metrics["safety"]["max_torque_rate"] <= 1000.0 + 1e-6
    assert math.isfinite(metrics["timing"]["compute_us_p99"])


def test_no_server_is_a_clear_hardware_error(tmp_path: Path, fr3_urdf: str) -> None:
    # 127.0.0.2 is loopback too, and nothing listens there
    from smc_pin.hardware import HardwareError

    with pytest.raises(
        HardwareError, match=r"cannot connect on 127\.0\.0\.2: libfranka .*Next step"
    ):
        with FrankaInterface("127.0.0.2", "ignore"):
            pass
    argv = ["run", "--robot-ip", "127.0.0.2", "--realtime", "ignore", "--robot", fr3_urdf]
    argv += ["--duration", "3", "--out", str(tmp_path), "--quiet", "--no-html"]
    with contextlib.redirect_stderr(io.StringIO()) as err:
        assert main(argv) == 2
    assert "cannot connect on 127.0.0.2" in err.getvalue()
