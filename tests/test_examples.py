"""Every example runs headless in its short mode and writes its outputs."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def _run(script: str, out: Path, *extra: str) -> str:
    env = dict(os.environ, MPLBACKEND="Agg")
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


def test_example_viewer_leaves_no_server(tmp_path):
    out = _run("ur5_joint_tracking.py", tmp_path, "--viewer")
    assert "meshcat viewer: http://127.0.0.1" in out
    left = subprocess.run(
        ["pgrep", "-f", "meshcat.servers.zmqserver"], capture_output=True, text=True
    )
    assert left.stdout.strip() == "", left.stdout


@pytest.mark.parametrize(
    "script,robot", [("ur5_joint_tracking.py", "ur5"), ("panda_joint_tracking.py", "panda")]
)
def test_joint_tracking_examples(tmp_path, script, robot):
    out = _run(script, tmp_path)
    assert "RMS error" in out
    assert (tmp_path / f"{robot}_errors.png").is_file() and (tmp_path / f"{robot}.npz").is_file()


def test_auto_targets_example(tmp_path):
    _run("auto_targets.py", tmp_path)
    table = json.loads((tmp_path / "auto_targets.json").read_text())
    assert set(table) == {"ur5", "panda", "xarm7", "z1"}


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
