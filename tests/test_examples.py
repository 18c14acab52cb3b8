"""Every example runs headless in its short mode and writes its outputs."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import uuid
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def _run(script: str, out: Path, *extra: str, env_extra: dict[str, str] | None = None) -> str:
    env = dict(os.environ, MPLBACKEND="Agg", **(env_extra or {}))
    proc = subprocess.run(
        [sys.executable, str(EXAMPLES / script), "--short", "--out", str(out), *extra],
        check=True,
        capture_output=True,
        text=True,
        env=env,
        cwd=EXAMPLES,
        timeout=300,
    )
    return proc.stdout


def test_paper_arm_example(tmp_path):
    out = _run("paper_arm.py", tmp_path)
    assert "boundary" in out
    assert len(list(tmp_path.glob("fig_*.png"))) == 12
    assert (tmp_path / "paper_arm.html").stat().st_size > 100_000


def _meshcat_servers_with(token: str) -> list[int]:
    """Ids of the live meshcat servers whose environment carries `token` (started by us)."""
    found = []
    for proc in Path("/proc").iterdir():
        if not proc.name.isdigit():
            continue
        try:
            cmdline = (proc / "cmdline").read_bytes()
            environ = (proc / "environ").read_bytes()
        except OSError:  # gone, or not ours to read
            continue
        if b"meshcat.servers.zmqserver" in cmdline and token.encode() in environ:
            found.append(int(proc.name))
    return found


def test_example_viewer_leaves_no_server(tmp_path):
    """The servers this test starts inherit a marker in their environment; none may be left.

    Other programs' meshcat servers on the machine do not carry the marker and do not count.
    """
    token = f"SMC_PIN_TEST_VIEWER_{uuid.uuid4().hex}"
    out = _run("ur5_joint_tracking.py", tmp_path, "--viewer", env_extra={token: "1"})
    assert "meshcat viewer: http://127.0.0.1" in out  # a server of ours did start
    left = _meshcat_servers_with(token)
    for pid in left:  # do not leave them running when the test fails
        os.kill(pid, signal.SIGKILL)
    assert left == [], f"meshcat servers outlived the example: {left}"


def test_server_marker_finds_a_server_of_ours():
    """The check above can fail: a server started with the marker is found by its id."""
    token = f"SMC_PIN_TEST_VIEWER_{uuid.uuid4().hex}"
    proc = subprocess.Popen(
        [sys.executable, "-c", "import time; time.sleep(30)", "meshcat.servers.zmqserver"],
        env=dict(os.environ, **{token: "1"}),
    )
    try:
        deadline = time.monotonic() + 10
        while proc.pid not in _meshcat_servers_with(token) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert _meshcat_servers_with(token) == [proc.pid]
    finally:
        proc.kill()
        proc.wait()
    assert _meshcat_servers_with(token) == []


@pytest.mark.parametrize(
    "script,robot", [("ur5_joint_tracking.py", "ur5"), ("panda_joint_tracking.py", "panda")]
)
def test_joint_tracking_examples(tmp_path, script, robot):
    out = _run(script, tmp_path)
    assert "RMS error" in out
    assert (tmp_path / f"{robot}_errors.png").is_file() and (tmp_path / f"{robot}.npz").is_file()


# worst joint RMS [deg] of the `--short` runs (2 s, metrics after 1 s), measured; a run may be
# 1.5x worse. xarm7 is left out: it needs the full 7 s to settle (its short run misses 0.5°),
# and tests/test_targets.py checks all four arms at full length.
AUTO_SHORT_MEASURED_DEG = {"ur5": 0.0215, "panda": 0.0186, "z1": 0.0282}


def test_auto_targets_example(tmp_path):
    _run("auto_targets.py", tmp_path, "--robots", *AUTO_SHORT_MEASURED_DEG)
    table = json.loads((tmp_path / "auto_targets.json").read_text())
    assert set(table) == set(AUTO_SHORT_MEASURED_DEG)
    for name, row in table.items():
        rms = row["rms_deg_after"]
        assert row["meets_0.5deg"] is True, (name, rms)
        assert max(rms) <= 1.5 * AUTO_SHORT_MEASURED_DEG[name], (name, rms)


@pytest.mark.parametrize(
    "script,robot",
    [
        ("panda_cartesian.py", "panda"),
        ("ur5_cartesian.py", "ur5"),
        ("paper_arm_cartesian.py", "su_leung_2link"),
    ],
)
def test_cartesian_examples(tmp_path, script, robot):
    out = _run(script, tmp_path)
    assert "position RMS" in out
    for suffix in ("task_error", "torques", "path"):
        assert (tmp_path / f"{robot}_{suffix}.png").is_file()
    assert (tmp_path / f"{robot}.npz").is_file()
