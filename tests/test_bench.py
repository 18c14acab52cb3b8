"""`smc-pin bench --quick` runs and writes a consistent report (a smoke test, not a timing)."""

from __future__ import annotations

import json

import numpy as np
import pinocchio as pin

from smc_pin.benchmarks import control_energy, serial_chain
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
    assert "| case |" in markdown and "| robot |" in markdown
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
