"""load_robot(..., inertia="strict" | "warn" | "repair") and repair_inertia."""

from __future__ import annotations

import importlib.util
import json
import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from smc_pin import load_robot
from smc_pin.cli import main
from smc_pin.errors import InputError, RobotLoadError
from smc_pin.robot import repair_inertia, triangle_violation
from smc_pin.simulation.tracking import run_joint_tracking

BAD = Path(__file__).parent / "data" / "bad_inertia_3dof.urdf"


def _random_rotation(rng: np.random.Generator) -> np.ndarray:
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    return q * np.sign(np.diag(r))


def _is_physical(inertia: np.ndarray, tol: float = 1e-12) -> bool:
    moments = np.linalg.eigvalsh(inertia)
    return bool(moments.min() >= -tol and moments[2] <= moments[0] + moments[1] + tol)


@pytest.mark.parametrize("case", range(40))
def test_repair_restores_the_triangle_inequality_with_a_change_below_the_violation(case):
    rng = np.random.default_rng(100 + case)
    moments = np.sort(rng.uniform(0.0, 1.0, 3))
    moments[2] = moments[0] + moments[1] + rng.uniform(0.01, 1.0)  # breaks the triangle
    if case % 4 == 0:
        moments[0] = -rng.uniform(0.0, 0.1)  # and positivity
    axes = _random_rotation(rng)
    original = axes @ np.diag(moments) @ axes.T
    assert not _is_physical(original)
    fix = repair_inertia(original)
    assert _is_physical(fix.inertia)
    # the change is no more than the violation, in Frobenius norm and per principal moment
    violation = triangle_violation(original)
    assert violation > 0 and fix.violation == pytest.approx(violation)
    change = float(np.linalg.norm(fix.inertia - original))
    assert change <= violation * (1 + 1e-9)
    assert np.max(np.abs(fix.moments_after - fix.moments_before)) <= violation * (1 + 1e-9)
    # the principal axes are kept: the repair commutes with the original
    np.testing.assert_allclose(fix.inertia @ original, original @ fix.inertia, atol=1e-12)
    # and it sits on the boundary: the nearest physical inertia, not an arbitrary one
    repaired = np.linalg.eigvalsh(fix.inertia)
    assert repaired[2] == pytest.approx(repaired[0] + repaired[1], abs=1e-12)


def test_repair_is_the_nearest_physical_inertia_among_random_ones():
    """No physical inertia with the same axes found by sampling is closer than the repair."""
    rng = np.random.default_rng(7)
    axes = _random_rotation(rng)
    original = axes @ np.diag([0.2, 0.3, 0.9]) @ axes.T
    best = np.linalg.norm(repair_inertia(original).inertia - original)
    for _ in range(2000):
        moments = np.sort(rng.uniform(0.0, 1.0, 3))
        if moments[2] > moments[0] + moments[1]:
            continue
        candidate = axes @ np.diag(moments) @ axes.T
        assert np.linalg.norm(candidate - original) >= best - 1e-12


def test_a_physical_inertia_is_left_as_it_is():
    inertia = np.diag([0.3, 0.4, 0.5])
    fix = repair_inertia(inertia)
    assert fix.violation == 0.0
    np.testing.assert_array_equal(fix.inertia, inertia)
    with pytest.raises(InputError, match=r"\(3, 3\)"):
        repair_inertia(np.eye(2))


def test_strict_refuses_and_names_the_option():
    with pytest.raises(RobotLoadError) as info:
        load_robot(BAD)
    message = str(info.value)
    assert "link 'link2' violates the triangle inequality" in message
    assert "link 'link3' has an inertia that is not positive semi-definite" in message
    assert "inertia='repair'" in message and "inertia='warn'" in message
    assert "--inertia" in message
    with pytest.raises(InputError, match="strict"):
        load_robot(BAD, inertia="fix")


def test_warn_loads_the_file_as_it_is():
    with pytest.warns(UserWarning, match="inertia='warn'"):
        robot = load_robot(BAD, inertia="warn")
    reference = pin.buildModelFromUrdf(str(BAD))
    for j in range(1, reference.njoints):
        np.testing.assert_allclose(
            robot.model.inertias[j].toDynamicParameters(),
            reference.inertias[j].toDynamicParameters(),
        )


def test_repair_keeps_mass_and_centre_and_fixes_the_principal_moments():
    with pytest.warns(UserWarning, match="repaired unphysical inertias") as record:
        robot = load_robot(BAD, inertia="repair")
    message = str(record[0].message)
    assert "link 'link2': principal moments" in message and "link 'link3'" in message
    assert "link 'link1'" not in message
    reference = pin.buildModelFromUrdf(str(BAD))  # Pinocchio reads the file as it is
    for j in range(1, reference.njoints):
        before, after = reference.inertias[j], robot.model.inertias[j]
        assert after.mass == pytest.approx(before.mass, rel=1e-15)
        np.testing.assert_allclose(after.lever, before.lever, atol=1e-15)
        assert _is_physical(after.inertia, tol=1e-15)
        change = np.linalg.norm(after.inertia - before.inertia)
        assert change <= triangle_violation(before.inertia) + 1e-15
        if robot.model.names[j] == "joint1":  # a physical link is untouched
            np.testing.assert_allclose(after.inertia, before.inertia, atol=1e-15)
        else:
            assert not _is_physical(before.inertia) and change > 0


def test_repaired_arm_tracks_with_auto_gains():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        robot = load_robot(BAD, inertia="repair", load_geometry=False)
    run = run_joint_tracking(robot, payload_kg=0.5, duration=3.0, t_after=2.0)
    assert np.all(np.isfinite(run.result.q))
    assert np.degrees(run.metrics.rms_error).max() < 0.5


def test_cli_track_inertia_option(tmp_path, capsys):
    args = ["track", "--robot", str(BAD), "--duration", "1", "--no-html", "--quiet"]
    assert main([*args, "--out", str(tmp_path / "strict")]) == 2
    assert "--inertia" in capsys.readouterr().err
    with pytest.warns(UserWarning, match="repaired"):
        assert main([*args, "--inertia", "repair", "--out", str(tmp_path / "repair")]) == 0
    metrics = json.loads((tmp_path / "repair" / "metrics.json").read_text())
    assert metrics["robot"] == "bad_inertia_3dof"


@pytest.mark.skipif(
    importlib.util.find_spec("pybullet_data") is None,
    reason="PyBullet's xarm6 URDF comes with pybullet (pip install pybullet)",
)
def test_pybullet_xarm6_loads_with_repair_and_tracks():
    import pybullet_data

    path = Path(pybullet_data.getDataPath()) / "xarm" / "xarm6_robot.urdf"
    with pytest.raises(RobotLoadError, match="inertia='repair'"):
        load_robot(path, load_geometry=False)
    with pytest.warns(UserWarning, match="link 'link2'.*link 'link3'"):
        robot = load_robot(path, inertia="repair", load_geometry=False)
    run = run_joint_tracking(robot, payload_kg=1.0, duration=3.0, t_after=2.0)
    assert np.degrees(run.metrics.rms_error).max() < 0.5  # 0.18 deg measured (joint 5)
