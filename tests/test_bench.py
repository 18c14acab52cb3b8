"""`smc-pin bench --quick` runs and writes a consistent report (a smoke test, not a timing)."""

from __future__ import annotations

import json

import numpy as np
import pinocchio as pin

from smc_pin.benchmarks import TimingRow, control_energy, serial_chain, timing_targets
from smc_pin.cli import main
from smc_pin.simulation import SimulationResult


def test_bench_quick_writes_json_markdown_and_figures(tmp_path, capsys):
    assert main(["bench", "--quick", "--quiet", "--out", str(tmp_path)]) == 0
    report = json.loads((tmp_path / "bench.json").read_text())
    controllers = {row["controller"] for row in report["quality"]}
    assert {
        "SMC bound estimation",
        "classic SMC",
        "computed torque",
        "Slotine-Li adaptive",
    } <= controllers
    ops = {row["operation"] for row in report["timing"]}
    assert "3 x computeJointTorqueRegressor" in ops and "CartesianSMC.auto step (pose)" in ops
    for row in report["timing"]:
        assert row["median_us"] > 0 and row["p99_us"] >= row["median_us"]
        if row["operation"] == "3 x computeJointTorqueRegressor":
            assert row["ratio"] == 1.0
    markdown = (tmp_path / "benchmarks.md").read_text()
    assert "| case |" in markdown and "| robot |" in markdown and "| target |" in markdown
    assert "2 x computeJointTorqueRegressor" in ops and "CartesianSMC step (pose)" in ops
    assert any("growth" in t["target"] for t in report["targets"])
    assert report["simulator_real_time_factor"] > 0
    assert list((tmp_path / "img").glob("bench_*.png"))


def test_serial_chain_is_a_valid_arm():
    robot = serial_chain(5)
    assert robot.nv == 5 and robot.end_effector_frame == "tool"
    assert (
        np.abs(pin.computeGeneralizedGravity(robot.model, robot.data, robot.home())).max() < 1e-12
    )
    q = robot.random_configuration(np.random.default_rng(0))  # upright home: no gravity torque
    tau = pin.rnea(robot.model, robot.data, q, np.zeros(5), np.zeros(5))
    assert np.all(np.isfinite(tau)) and np.abs(tau).max() > 0.1


def test_control_energy_closed_form():
    t = np.linspace(0.0, 1.0, 1001)
    u = np.column_stack([np.full_like(t, 2.0), np.zeros_like(t)])
    v = np.column_stack([np.full_like(t, -3.0), np.ones_like(t)])
    empty = np.zeros((len(t), 0))
    nan = np.full((len(t), 2), np.nan)
    result = SimulationResult(
        t, v, v, nan, nan, nan, u, v, empty, np.zeros((len(t), 2)), 1e-3, 1e-4
    )
    assert control_energy(result) == np.float64(6.0)


def test_timing_targets_compare_ratios_and_growth():
    ref = "3 x computeJointTorqueRegressor"
    rows = [
        TimingRow("panda", 7, "JointSMC step (base)", 14.0, 20.0, 1.4),
        TimingRow("panda", 7, "CartesianSMC.auto step (pose)", 27.0, 40.0, 2.7),
        TimingRow("ur5", 6, "JointSMC step (base)", 30.0, 40.0, 4.0),  # not 7 joints: no target
        TimingRow("chain2", 2, ref, 2.0, 3.0, 1.0),
        TimingRow("chain30", 30, ref, 100.0, 120.0, 1.0),
        TimingRow("chain2", 2, "JointSMC step (base)", 10.0, 12.0, 5.0),
        TimingRow("chain30", 30, "JointSMC step (base)", 120.0, 150.0, 1.2),  # 12x < 50x
        TimingRow("chain2", 2, "CartesianSMC.auto step (pose)", 1.0, 2.0, 0.5),
        TimingRow("chain30", 30, "CartesianSMC.auto step (pose)", 80.0, 90.0, 0.8),  # 80x > 50x
    ]
    met = {t["target"]: t["met"] for t in timing_targets(rows, 11.0)}
    assert met == {
        f"JointSMC step (base) on panda <= 1.5 x {ref}": True,
        f"CartesianSMC.auto step (pose) on panda <= 2.5 x {ref}": False,
        "JointSMC step (base): growth chain2 -> chain30 <= the regressor's": True,
        "CartesianSMC.auto step (pose): growth chain2 -> chain30 <= the regressor's": False,
        "smc-pin paper --case all <= 10 s wall": False,
    }
