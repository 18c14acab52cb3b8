"""The issues' targets and the README's figures, on full-length runs (not timings).

- `smc-pin paper --case all` (Sec. V, 10 s at 1e-4 s) meets the reproduction targets, and every
  number of the table the README shows stays within 1.5x of it (docs/headline.json);
- `JointSMC.auto` tracks within 0.5° RMS on ur5, panda, xarm7 and z1 with an unknown payload,
  each arm within 1.5x of its documented worst joint;
- `CartesianSMC.auto` tracks a 10 cm circle at 0.5 Hz within 1 mm and 0.5° on panda (position
  and pose) and ur5 (pose) with an unknown 1 kg payload, without joint drift on Panda; Panda's
  pose run within 1.5x of the README's figures.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from smc_pin import load_robot
from smc_pin.cli import main
from smc_pin.simulation.tracking import run_cartesian_tracking, run_joint_tracking

from ._headline import DETAILS, FIGURES, assert_figure, assert_not_worse

DOCUMENTED_PAPER = DETAILS["paper_metrics"]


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


@pytest.mark.parametrize("case", list(DOCUMENTED_PAPER))
def test_paper_table_figures_hold(paper_metrics, case):
    """Each number of the README's `smc-pin paper` table, within 1.5x in the wrong direction."""
    got, doc = paper_metrics[case], DOCUMENTED_PAPER[case]
    ours = case != "plain_friction"  # the plain law under friction is the counterexample
    what = f"smc-pin paper, {case}"
    if ours:
        assert got["t_converge_1deg"] is not None
        assert_not_worse(got["t_converge_1deg"], doc["t_converge_1deg"], "lower", what + " t_conv")
    for j in range(2):
        rms, rms_doc = got["rms_deg_after_5s"][j], doc["rms_deg_after_5s"][j]
        if ours:
            assert_not_worse(rms, rms_doc, "lower", f"{what} RMS joint {j + 1}")
            assert_not_worse(
                got["max_abs_torque"][j], doc["max_abs_torque"][j], "lower", f"{what} max|u|"
            )
        if case == "boundary":
            tv, tv_doc = got["torque_variation_per_s"][j], doc["torque_variation_per_s"][j]
            assert_not_worse(tv, tv_doc, "lower", f"{what} TV(u) joint {j + 1}")
    if not ours:
        worst, worst_doc = max(got["rms_deg_after_5s"]), max(doc["rms_deg_after_5s"])
        assert_not_worse(worst, worst_doc, "higher", what + " worst RMS")


def test_paper_boundary_layer_ratio_figures_hold(paper_metrics):
    for j in range(2):
        ratio = (
            paper_metrics["nominal"]["torque_variation_per_s"][j]
            / paper_metrics["boundary"]["torque_variation_per_s"][j]
        )
        assert_figure(f"paper_tv_ratio_joint{j + 1}", ratio)


@pytest.mark.parametrize("name", ["ur5", "panda", "xarm7", "z1"])
def test_auto_gains_target(name):
    robot = load_robot(name, load_geometry=False)
    run = run_joint_tracking(robot, payload_kg=2.0, duration=7.0, t_after=3.0)
    rms_deg = np.degrees(run.metrics.rms_error)
    assert np.all(rms_deg <= 0.5), rms_deg
    # the README's "worst joint" figure is the worst of these four documented values
    documented = max(DETAILS["auto_rms_deg"][name])
    assert_not_worse(float(rms_deg.max()), documented, "lower", f"JointSMC.auto on {name}")
    assert documented <= FIGURES["auto_worst_rms_deg"]["value"]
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
    if (name, mode) == ("panda", "pose"):  # the README's `smc-pin track` example
        assert_figure("track_position_rms_mm", 1e3 * run.metrics.position_rms)
        assert_figure("track_orientation_rms_deg", float(np.degrees(run.metrics.orientation_rms)))
    if run.controller.redundant:
        assert run.joint_drift is not None and run.joint_drift < 1e-2
    assert np.all(run.metrics.max_abs_torque <= robot.effort_limit * (1 + 1e-9))
