"""Start configurations of Cartesian runs: manipulability, joint-limit margin, the search, --q0."""

from __future__ import annotations

import contextlib
import importlib.util
import io
import json
import math
import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from smc_pin import load_robot
from smc_pin.cli import main
from smc_pin.errors import InputError
from smc_pin.robot import joint_limit_margin, manipulability, start_configuration
from smc_pin.simulation.tracking import run_cartesian_tracking

from .conftest import cached_robot


def test_manipulability_of_the_paper_arm_is_r1_r2_sin_phi(rng):
    """Two-link planar arm, the tip's x-z velocity: det J = r1·r2·sin(φ) (closed form)."""
    robot = cached_robot("su_leung_2link")
    for _ in range(20):
        theta, phi = rng.uniform(-math.pi, math.pi, 2)
        q = robot.configuration([theta, phi])
        expected = 1.0 * 0.8 * abs(math.sin(phi))
        assert manipulability(robot, q, "tip", (0, 2)) == pytest.approx(expected, abs=1e-12)
    assert manipulability(robot, robot.configuration([0.3, 0.0]), "tip", (0, 2)) < 1e-12


def test_manipulability_against_finite_differences(rng):
    """√det(J Jᵀ) of a 7-joint arm, J taken by central differences of the tool position."""
    robot = cached_robot("xarm7")
    frame = robot.end_effector_frame
    fid = robot.frame_id(frame)
    model, data = robot.model, robot.model.createData()
    q = robot.random_configuration(rng)
    columns = []
    for i in range(robot.nv):
        dq = np.zeros(robot.nv)
        dq[i] = 1e-6
        ends = []
        for sign in (1.0, -1.0):
            pin.framesForwardKinematics(model, data, pin.integrate(model, q, sign * dq))
            ends.append(data.oMf[fid].translation.copy())
        columns.append((ends[0] - ends[1]) / 2e-6)
    jac = np.column_stack(columns)
    expected = math.sqrt(np.linalg.det(jac @ jac.T))
    assert manipulability(robot, q, frame, "position") == pytest.approx(expected, rel=1e-6)
    with pytest.raises(InputError, match="rows"):
        manipulability(robot, q, frame, (7,))


def test_joint_limit_margin_closed_form():
    robot = cached_robot("ur5")
    lower, upper = robot.lower_position_limit, robot.upper_position_limit
    lo, hi = np.maximum(lower, -math.pi), np.minimum(upper, math.pi)
    q = lo + np.array([0.5, 0.5, 0.1, 0.5, 0.9, 0.5]) * (hi - lo)
    assert joint_limit_margin(robot, q) == pytest.approx(0.1)
    assert joint_limit_margin(robot, robot.range_center()) == pytest.approx(0.5)


def test_a_named_robot_starts_at_its_home():
    robot = cached_robot("panda")
    start = start_configuration(robot)
    assert start.source == "home"
    np.testing.assert_array_equal(start.q, robot.home())


@pytest.mark.parametrize("name", ["xarm7", "z1", "so100"])
def test_search_start_is_well_conditioned_and_within_the_margins(name):
    """No named home: the seeded search beats the neutral pose and the middle of the ranges
    by far, stays 15 % off every limit, and gravity needs under half of each effort limit."""
    robot = load_robot(name, load_geometry=False)
    assert robot.home_angles is None
    frame = robot.end_effector_frame
    start = start_configuration(robot, frame)
    assert start.source == "search"
    assert start.manipulability == pytest.approx(manipulability(robot, start.q, frame))
    baseline = max(
        manipulability(robot, robot.neutral(), frame),
        manipulability(robot, robot.range_center(), frame),
    )
    assert start.manipulability > 1.5 * baseline
    assert start.limit_margin >= 0.15 - 1e-9
    assert start.limit_margin == pytest.approx(joint_limit_margin(robot, start.q))
    gravity = pin.computeGeneralizedGravity(robot.model, robot.model.createData(), start.q)
    limited = robot.effort_limit > 0
    assert np.all(np.abs(gravity[limited]) <= 0.5 * robot.effort_limit[limited] + 1e-9)
    # seeded: the same start every time, another seed another one
    np.testing.assert_array_equal(start_configuration(robot, frame).q, start.q)
    assert not np.allclose(start_configuration(robot, frame, seed=1).q, start.q)
    # better than most random configurations within the margins
    rng = np.random.default_rng(3)
    values = [manipulability(robot, robot.random_configuration(rng), frame) for _ in range(200)]
    assert start.manipulability >= np.quantile(values, 0.95)


def test_search_arguments_are_checked():
    robot = cached_robot("xarm7")
    for kwargs in ({"margin": 0.5}, {"torque_fraction": 0.0}, {"samples": 0}):
        with pytest.raises(InputError):
            start_configuration(robot, **kwargs)


def test_cartesian_run_without_a_home_starts_at_the_search():
    robot = load_robot("xarm7", load_geometry=False)
    run = run_cartesian_tracking(robot, payload_kg=0.0, duration=0.05, t_after=0.0)
    np.testing.assert_allclose(run.result.q[0], start_configuration(robot).q)
    q0 = robot.range_center()
    run = run_cartesian_tracking(robot, payload_kg=0.0, duration=0.05, t_after=0.0, q0=q0)
    np.testing.assert_allclose(run.result.q[0], q0)


def _track(args: list[str], out: Path) -> tuple[int, str]:
    stderr = io.StringIO()
    with contextlib.redirect_stderr(stderr), contextlib.redirect_stdout(io.StringIO()):
        code = main(["track", *args, "--quiet", "--no-html", "--out", str(out)])
    return code, stderr.getvalue()


def test_cli_q0_and_the_start_in_metrics(tmp_path):
    robot = cached_robot("xarm7")
    base = ["--robot", "xarm7", "--space", "cartesian", "--duration", "0.1"]
    assert _track(base, tmp_path / "auto")[0] == 0
    start = json.loads((tmp_path / "auto" / "metrics.json").read_text())["start"]
    expected = start_configuration(robot)
    assert start["source"] == "search"
    assert start["manipulability"] == pytest.approx(expected.manipulability, abs=1e-9)
    np.testing.assert_allclose(start["q0"], expected.q, atol=1e-6)
    result = np.load(tmp_path / "auto" / "result.npz")
    np.testing.assert_allclose(result["q"][0], expected.q)

    angles = [0.1, -0.4, 0.2, 0.9, 0.0, 1.2, 0.3]
    code, _ = _track([*base, "--q0", ",".join(map(str, angles))], tmp_path / "user")
    assert code == 0
    start = json.loads((tmp_path / "user" / "metrics.json").read_text())["start"]
    assert start["source"] == "user"
    np.testing.assert_allclose(start["q0"], angles, atol=1e-6)
    q = robot.configuration(angles)
    assert start["manipulability"] == pytest.approx(manipulability(robot, q, "link_eef"))
    np.testing.assert_allclose(np.load(tmp_path / "user" / "result.npz")["q"][0], q)


@pytest.mark.parametrize(
    ("extra", "words"),
    [
        (["--q0", "0.1,0.2"], ["--q0", "7 finite joint angles", "joint1"]),
        (["--q0", "a,b,c,d,e,f,g"], ["--q0"]),
        (["--space", "joint", "--q0", "0,0,0,0,0,0,0"], ["--q0", "Cartesian"]),
    ],
)
def test_cli_q0_errors(tmp_path, extra, words):
    args = ["--robot", "xarm7", "--space", "cartesian", "--duration", "0.1", *extra]
    code, err = _track(args, tmp_path)
    assert code == 2
    for word in words:
        assert word in err


@pytest.mark.skipif(
    importlib.util.find_spec("pybullet_data") is None,
    reason="the KUKA iiwa URDF comes with pybullet (pip install pybullet)",
)
def test_pybullet_iiwa_figure_eight_starts_away_from_the_singularity(tmp_path):
    import pybullet_data

    path = Path(pybullet_data.getDataPath()) / "kuka_iiwa" / "model.urdf"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        robot = load_robot(path, load_geometry=False)
    assert manipulability(robot, robot.neutral(), robot.end_effector_frame) < 1e-9
    args = ["--robot", str(path), "--space", "cartesian", "--mode", "pose"]
    assert _track([*args, "--trajectory", "figure8"], tmp_path)[0] == 0
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert metrics["start"]["source"] == "search"
    assert metrics["start"]["manipulability"] > 0.05
    assert metrics["position_rms_mm"] < 0.1  # 1.15 mm from the stretched neutral pose
    # past the figure-eight's velocity step at t = 0, every torque is far from the 300 N·m
    # limits (from the neutral pose, gravity alone holds joint 2 at its limit throughout)
    result = np.load(tmp_path / "result.npz")
    assert np.abs(result["u"][result["t"] >= 0.1]).max() < 0.5 * 300.0
