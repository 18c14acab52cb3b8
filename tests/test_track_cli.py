"""Tests of `smc-pin track` (in process): outputs, metrics consistent with result.npz, errors.

Every metric is recomputed from the saved result with closed forms (RMS, max, total variation,
convergence time), independently of `smc_pin.simulation.metrics`.
"""

from __future__ import annotations

import contextlib
import io
import json
import math

import numpy as np
import pytest

from smc_pin.cli import main
from smc_pin.simulation import SimulationResult, task_metrics

CARTESIAN_KEYS = {
    "robot",
    "space",
    "mode",
    "trajectory",
    "frame",
    "position_rms_mm",
    "position_max_mm",
    "orientation_rms_deg",
    "joint_drift_rad",
    "max_abs_torque",
    "torque_variation_per_s",
    "max_torque_rate",
    "rate_limit_share",
    "eta_final",
    "window_start_s",
}
ROUNDING = 1e-6  # metrics.json rounds to 6 decimals


def _run(args, out):
    """`smc-pin track ARGS --quiet --no-html --out OUT`; returns (exit code, stdout)."""
    stdout = io.StringIO()
    with contextlib.redirect_stdout(stdout):
        code = main(["track", *args, "--quiet", "--no-html", "--out", str(out)])
    return code, stdout.getvalue()


def _window(result, start):
    return result.t >= start - 1e-12


def _total_variation_per_s(t, u):
    return np.sum(np.abs(np.diff(u, axis=0)), axis=0) / (t[-1] - t[0])


def _check_common(metrics, result):
    """Torque and η̂ metrics against the saved run."""
    mask = _window(result, metrics["window_start_s"])
    nv = result.u.shape[1]
    assert len(metrics["max_abs_torque"]) == nv
    np.testing.assert_allclose(
        metrics["max_abs_torque"], np.max(np.abs(result.u), axis=0), atol=ROUNDING
    )
    np.testing.assert_allclose(
        metrics["torque_variation_per_s"],
        _total_variation_per_s(result.t[mask], result.u[mask]),
        rtol=1e-9,
        atol=ROUNDING,
    )
    np.testing.assert_allclose(metrics["eta_final"], result.eta[-1], atol=ROUNDING)
    # the controller's own output over the whole run, from the held torque when an actuator held
    u_cmd = result.u_command
    held = result.info.get("actuator", {}).get("held_torque")
    if held is not None:
        u_cmd = np.vstack([held, u_cmd])
    np.testing.assert_allclose(
        metrics["max_torque_rate"],
        np.max(np.abs(np.diff(u_cmd, axis=0)), axis=0) / result.control_dt,
        rtol=1e-9,
        atol=ROUNDING,
    )
    limit = result.info.get("actuator", {}).get("torque_rate_limit")
    if limit is None:
        assert metrics["rate_limit_share"] is None
    else:
        rate = np.abs(np.diff(u_cmd, axis=0)) / result.control_dt
        np.testing.assert_allclose(
            metrics["rate_limit_share"],
            np.mean(rate >= (1 - 1e-6) * np.asarray(limit), axis=0),
            atol=ROUNDING,
        )


def _check_task_errors(metrics, result, pose):
    start = metrics["window_start_s"]
    err = result.x_error[_window(result, start)]
    pos = np.linalg.norm(err[:, :3] if pose else err, axis=1)
    assert metrics["position_rms_mm"] == pytest.approx(
        1e3 * math.sqrt(np.mean(pos**2)), abs=ROUNDING
    )
    assert metrics["position_max_mm"] == pytest.approx(1e3 * np.max(pos), abs=ROUNDING)
    m = task_metrics(result, t_start=start)
    assert metrics["position_rms_mm"] == pytest.approx(1e3 * m.position_rms, abs=ROUNDING)
    if pose:
        ang = np.linalg.norm(err[:, 3:], axis=1)
        assert metrics["orientation_rms_deg"] == pytest.approx(
            math.degrees(math.sqrt(np.mean(ang**2))), abs=ROUNDING
        )
        assert metrics["orientation_max_deg"] == pytest.approx(
            math.degrees(np.max(ang)), abs=ROUNDING
        )
    else:
        assert metrics["orientation_rms_deg"] is None
        assert metrics["orientation_max_deg"] is None


# --- Cartesian, position mode in the x–z plane --------------------------------------------
@pytest.fixture(scope="module")
def su_leung_track(tmp_path_factory):
    out = tmp_path_factory.mktemp("track_su_leung")
    args = [
        "--robot",
        "su_leung_2link",
        "--space",
        "cartesian",
        "--mode",
        "position",
        "--axes",
        "xz",
        "--plane",
        "xz",
        "--radius",
        "0.1",
        "--payload",
        "0.5",
        "--duration",
        "2",
    ]
    code, stdout = _run(args, out)
    return code, out, stdout


def test_su_leung_position_track_writes_outputs(su_leung_track):
    code, out, stdout = su_leung_track
    assert code == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert CARTESIAN_KEYS <= set(metrics)
    assert metrics["robot"] == "su_leung_2link" and metrics["space"] == "cartesian"
    assert metrics["mode"] == "position" and metrics["trajectory"] == "circle"
    assert metrics["frame"] == "tip"
    assert metrics["orientation_rms_deg"] is None
    assert metrics["joint_drift_rad"] is None  # not a redundant arm
    assert len(metrics["max_abs_torque"]) == 2
    assert metrics["window_start_s"] == pytest.approx(min(2.0, 0.5 * 2.0))
    for name in ("track_task_error.png", "track_torques.png", "track_path.png"):
        assert (out / name).stat().st_size > 1000, name
    assert not (out / "track.html").exists()  # --no-html
    assert "position RMS" in stdout
    assert f"{metrics['position_rms_mm']:.3f} mm" in stdout


def test_su_leung_metrics_match_saved_result(su_leung_track):
    _, out, _ = su_leung_track
    metrics = json.loads((out / "metrics.json").read_text())
    result = SimulationResult.load(out / "result.npz")
    n = round(2.0 / 1e-3) + 1
    assert result.t.shape == (n,) and result.x_error.shape == (n, 2) and result.x.shape == (n, 3)
    assert result.info["axes"] == [0, 2] and result.info["payload_kg"] == 0.5
    assert np.all(np.isnan(result.q_d))
    _check_task_errors(metrics, result, pose=False)
    _check_common(metrics, result)
    # one revolution of a 0.1 m circle in the x–z plane (the arm moves in that plane)
    assert np.ptp(result.x[:, 0]) > 0.18 and np.ptp(result.x[:, 2]) > 0.18
    np.testing.assert_allclose(result.x[:, 1], 0.0, atol=1e-9)
    assert metrics["position_max_mm"] < 5.0  # it tracks


# --- Cartesian, pose mode ----------------------------------------------------------------
# measured on these 1.5 s runs (t >= 0.75 s): position RMS [mm], orientation RMS [deg]; the
# bounds are 1.5x these, so a 2x regression of the tracking fails
UR5_POSE_MEASURED = {
    "circle": (0.0229, 0.00768),
    "figure8": (0.0152, 0.00703),
    "line": (0.00091, 2e-6),
}
UR5_JOINT_MEASURED_DEG = 0.0223  # worst joint RMS, 2 kg payload, t >= 0.75 s of 1.5 s
MARGIN = 1.5


@pytest.mark.parametrize("trajectory", ["circle", "figure8", "line"])
def test_ur5_pose_track_has_orientation_metrics(tmp_path, trajectory):
    args = ["--robot", "ur5", "--space", "cartesian", "--mode", "pose"]
    args += ["--trajectory", trajectory, "--duration", "1.5"]
    code, stdout = _run(args, tmp_path)
    assert code == 0
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert CARTESIAN_KEYS <= set(metrics)
    assert metrics["robot"] == "ur5" and metrics["mode"] == "pose"
    assert metrics["trajectory"] == trajectory and metrics["frame"] == "tool0"
    assert isinstance(metrics["orientation_rms_deg"], float)
    assert isinstance(metrics["orientation_max_deg"], float)
    assert metrics["orientation_max_deg"] >= metrics["orientation_rms_deg"] >= 0.0
    position_mm, orientation_deg = UR5_POSE_MEASURED[trajectory]
    assert metrics["position_rms_mm"] <= MARGIN * position_mm, metrics["position_rms_mm"]
    # orientation from the saved run, unrounded (the line's is about 2e-6 deg)
    saved = SimulationResult.load(tmp_path / "result.npz")
    ang = np.linalg.norm(saved.x_error[_window(saved, metrics["window_start_s"]), 3:], axis=1)
    orientation_rms = math.degrees(math.sqrt(np.mean(ang**2)))
    assert 0.0 < orientation_rms <= MARGIN * orientation_deg, orientation_rms
    result = SimulationResult.load(tmp_path / "result.npz")
    assert result.x_error.shape == (len(result.t), 6)
    assert result.info["trajectory"] == trajectory
    _check_task_errors(metrics, result, pose=True)
    _check_common(metrics, result)
    assert "position RMS" in stdout and "orientation RMS" in stdout
    for name in ("track_task_error.png", "track_torques.png", "track_path.png"):
        assert (tmp_path / name).is_file(), name


# --- joint space -------------------------------------------------------------------------
def test_ur5_joint_track_writes_joint_metrics(tmp_path):
    args = ["--robot", "ur5", "--space", "joint", "--payload", "2", "--duration", "1.5"]
    code, stdout = _run(args, tmp_path)
    assert code == 0
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert {"rms_deg", "max_deg", "t_converge_1deg", "max_abs_torque", "eta_final"} <= set(metrics)
    assert metrics["space"] == "joint" and metrics["trajectory"] == "sinusoid"
    assert len(metrics["rms_deg"]) == 6 and len(metrics["max_deg"]) == 6
    assert max(metrics["rms_deg"]) <= MARGIN * UR5_JOINT_MEASURED_DEG, metrics["rms_deg"]
    for name in ("track_errors.png", "track_torques.png", "track_eta.png"):
        assert (tmp_path / name).stat().st_size > 1000, name
    result = SimulationResult.load(tmp_path / "result.npz")
    start = metrics["window_start_s"]
    assert start == pytest.approx(min(3.0, 0.5 * 1.5))
    err = np.degrees(result.q_error[_window(result, start)])
    np.testing.assert_allclose(metrics["rms_deg"], np.sqrt(np.mean(err**2, axis=0)), atol=1e-6)
    np.testing.assert_allclose(metrics["max_deg"], np.max(np.abs(err), axis=0), atol=1e-6)
    # convergence time: the first sample after the last one outside the 1° band
    outside = np.flatnonzero(np.any(np.abs(np.degrees(result.q_error)) > 1.0, axis=1))
    if outside.size and outside[-1] == len(result.t) - 1:
        assert metrics["t_converge_1deg"] is None
    else:
        expected = result.t[0] if outside.size == 0 else result.t[outside[-1] + 1]
        assert metrics["t_converge_1deg"] == pytest.approx(expected)
    _check_common(metrics, result)
    assert result.info["payload_kg"] == 2.0
    assert "worst RMS" in stdout and f"{max(metrics['rms_deg']):.3f} deg" in stdout


# --- errors ------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("args", "needles"),
    [
        ("--robot ur5 --space joint --trajectory circle", ["sinusoid"]),
        ("--robot ur5 --space cartesian --trajectory sinusoid", ["joint"]),
        ("--robot su_leung_2link --space cartesian --mode position --axes xw", ["--axes", "xw"]),
        ("--robot no_such_robot_xyz", ["no_such_robot_xyz", "su_leung_2link", "ur5"]),
        (
            "--robot ur5 --space cartesian --frame no_such_frame",
            ["no_such_frame", "tool0", "wrist_3_link"],
        ),
    ],
)
def test_track_errors_exit_2_with_message(tmp_path, capsys, args, needles):
    out = tmp_path / "out"
    code = main(
        ["track", *args.split(), "--duration", "0.2", "--quiet", "--no-html", "--out", str(out)]
    )
    captured = capsys.readouterr()
    assert code == 2
    assert captured.err.startswith("smc-pin: error: ")
    assert "Traceback" not in captured.err
    for needle in needles:
        assert needle in captured.err, needle
    assert not (out / "metrics.json").exists()
