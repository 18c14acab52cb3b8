"""The issues' targets, measured on full-length runs (correctness checks, not timings).

- `smc-pin paper --case all` (Sec. V, 10 s at 1e-4 s) meets the reproduction targets;
- `JointSMC.auto` tracks within 0.5° RMS on ur5, panda, xarm7 and z1 with an unknown payload;
- `CartesianSMC.auto` tracks a 10 cm circle at 0.5 Hz within 1 mm and 0.5° on panda (position
  and pose) and ur5 (pose) with an unknown 1 kg payload, without joint drift on Panda.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from smc_pin import load_robot
from smc_pin.cli import main
from smc_pin.simulation.tracking import run_cartesian_tracking, run_joint_tracking


@pytest.fixture(scope="module")
def paper_metrics(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper")
    assert main(["paper", "--case", "all", "--out", str(out), "--quiet", "--jobs", "2"]) == 0
    return json.loads((out / "metrics.json").read_text())


@pytest.mark.parametrize("case", ["nominal", "load"])
def test_paper_nominal_and_load(paper_metrics, case):
    m = paper_metrics[case]
    assert m["t_converge_1deg"] is not None and m["t_converge_1deg"] <= 1.5
    assert max(m["rms_deg_after_5s"]) <= 0.1


def test_paper_boundary_layer_removes_chattering(paper_metrics):
    m, nominal = paper_metrics["boundary"], paper_metrics["nominal"]
    assert max(m["rms_deg_after_5s"]) <= 0.5
    for j in range(2):
        assert m["torque_variation_per_s"][j] <= nominal["torque_variation_per_s"][j] / 1000


def test_paper_robust_beats_plain_under_friction(paper_metrics):
    robust, plain = paper_metrics["robust"], paper_metrics["plain_friction"]
    assert robust["t_converge_1deg"] is not None and robust["t_converge_1deg"] <= 1.5
    assert max(robust["rms_deg_after_5s"]) <= 0.2
    assert max(robust["rms_deg_after_5s"]) < max(plain["rms_deg_after_5s"])
    assert plain["t_converge_1deg"] is None or robust["t_converge_1deg"] < plain["t_converge_1deg"]


@pytest.mark.parametrize("name", ["ur5", "panda", "xarm7", "z1"])
def test_auto_gains_target(name):
    robot = load_robot(name, load_geometry=False)
    run = run_joint_tracking(robot, payload_kg=2.0, duration=7.0, t_after=3.0)
    rms_deg = np.degrees(run.metrics.rms_error)
    assert np.all(rms_deg <= 0.5), rms_deg
    assert np.all(run.metrics.max_abs_torque <= robot.effort_limit * (1 + 1e-9))


@pytest.mark.parametrize("name,mode", [("panda", "position"), ("panda", "pose"), ("ur5", "pose")])
def test_cartesian_auto_target(name, mode):
    robot = load_robot(name, load_geometry=False)
    run = run_cartesian_tracking(
        robot, mode=mode, radius=0.05, frequency=0.5, payload_kg=1.0, duration=6.0, t_after=2.0
    )
    assert run.metrics.position_rms <= 1e-3
    if mode == "pose":
        assert np.degrees(run.metrics.orientation_rms) <= 0.5
    if run.controller.redundant:
        assert run.joint_drift is not None and run.joint_drift < 1e-2
    assert np.all(run.metrics.max_abs_torque <= robot.effort_limit * (1 + 1e-9))
