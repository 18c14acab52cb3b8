"""`smc-pin bench --quick` runs and writes a consistent report (a smoke test, not a timing)."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from smc_pin.benchmarks import (
    RunConditions,
    TimingRow,
    check_quiet,
    control_energy,
    headline,
    serial_chain,
    timing_targets,
)
from smc_pin.benchmarks import conditions as conditions_module
from smc_pin.benchmarks.conditions import writes_readme_figures
from smc_pin.benchmarks.headline import fmt3
from smc_pin.benchmarks.timing import REFERENCE, _time, timing_rows
from smc_pin.cli import main
from smc_pin.errors import ConfigurationError
from smc_pin.simulation import SimulationResult

DOCS = Path(__file__).resolve().parent.parent / "docs"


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
    assert "2 x computeJointTorqueRegressor" in ops and "CartesianSMC step (pose)" in ops
    # the growth targets are the chains' medians, recomputed here from the timing rows
    median = {(r["robot"], r["operation"]): r["median_us"] for r in report["timing"]}
    growth = {t["target"]: t["measured"] for t in report["targets"] if "growth" in t["target"]}
    assert len(growth) == 2
    ref = "3 x computeJointTorqueRegressor"
    for op in ("JointSMC step (base)", "CartesianSMC.auto step (pose)"):
        step = median[("chain4", op)] / median[("chain2", op)]
        reg = median[("chain4", ref)] / median[("chain2", ref)]
        assert growth[f"{op}: growth chain2 -> chain4 <= the regressor's"] == (
            f"{step:.1f}x vs {reg:.1f}x"
        )
    markdown = (tmp_path / "benchmarks.md").read_text()
    assert "(this is a `--quick` run)" in markdown
    for row in report["quality"]:  # every row of the JSON is a row of the table
        assert f"| {row['case']} | {row['payload_kg']:g} |" in markdown
        assert f"| {row['controller']} | {fmt3(row['rms'])} {row['unit']} |" in markdown
    rtf = report["simulator_real_time_factor_runs"]
    assert len(rtf) == 2 and report["simulator_real_time_factor"] == float(np.median(rtf))
    assert json.loads((tmp_path / "headline.json").read_text()) == json.loads(
        json.dumps(headline(report), ensure_ascii=False)
    )
    assert len(list((tmp_path / "img").glob("bench_*.png"))) == 3  # chains + two cases
    # the run records its conditions: the load before and after, the CPU, the cores
    conditions = report["conditions"]
    assert conditions["cores"] == os.cpu_count() and conditions["cpu_model"]
    assert len(conditions["load_before"]) == 3 and len(conditions["load_after"]) == 3
    assert all(x >= 0 for x in conditions["load_before"] + conditions["load_after"])
    assert f"load average {conditions['load_before'][0]:.2f} before" in markdown


def _readme_folder(tmp_path: Path) -> Path:
    """tmp/docs beside a README that takes its figures from docs/headline.json."""
    (tmp_path / "README.md").write_text("took <!-- headline: paper_runs -->3<!-- /headline -->\n")
    docs = tmp_path / "docs"
    docs.mkdir()
    return docs


def _load(monkeypatch, value: float) -> None:
    monkeypatch.setattr(conditions_module, "load_average", lambda: (value, value, value))


def test_bench_refuses_the_readme_figures_on_a_loaded_machine(tmp_path, monkeypatch, capsys):
    docs = _readme_folder(tmp_path)
    assert writes_readme_figures(docs) and not writes_readme_figures(tmp_path / "x" / "out")
    cores = os.cpu_count() or 1
    _load(monkeypatch, 0.5 * cores + 0.1)
    started = []
    monkeypatch.setattr("smc_pin.benchmarks.report.run_quality", lambda *a, **k: started.append(1))
    assert main(["bench", "--quiet", "--out", str(docs)]) == 2
    err = capsys.readouterr().err
    assert "above" in err and "half the cores" in err and "--force" in err
    assert started == [] and not (docs / "headline.json").exists()  # nothing ran
    # a quiet machine passes the guard (and the run starts)
    _load(monkeypatch, 0.5 * cores)
    with pytest.raises(TypeError):  # the stub above returns None: the run had started
        main(["bench", "--quiet", "--out", str(docs)])
    assert started == [1]


def test_headline_only_needs_a_quiet_recorded_run_or_force(tmp_path, capsys):
    docs = _readme_folder(tmp_path)
    report = json.loads((DOCS / "bench.json").read_text())
    report.pop("conditions", None)
    (docs / "bench.json").write_text(json.dumps(report))
    args = ["bench", "--headline-only", "--out", str(docs)]
    assert main(args) == 2 and "records no load average" in capsys.readouterr().err
    cores = os.cpu_count() or 1
    for load, code in ((0.5 * cores + 0.5, 2), (0.25 * cores, 0)):
        report["conditions"] = RunConditions("cpu", cores, (load,) * 3, (load + 1.0,) * 3).as_dict()
        (docs / "bench.json").write_text(json.dumps(report))
        assert main(args) == code
        assert (docs / "headline.json").exists() == (code == 0)
    (docs / "headline.json").unlink()
    report["conditions"]["load_before"] = [2.0 * cores] * 3
    (docs / "bench.json").write_text(json.dumps(report))
    assert main([*args, "--force"]) == 0 and (docs / "headline.json").exists()
    # elsewhere than beside a README the guard does not apply
    out = tmp_path / "elsewhere" / "out"
    out.mkdir(parents=True)
    (out / "bench.json").write_text(json.dumps(report))
    assert main(["bench", "--headline-only", "--out", str(out)]) == 0


def test_run_conditions_quiet_and_described():
    c = RunConditions("AMD EPYC", 2, (0.8, 0.5, 0.3), (1.9, 1.0, 0.5))
    assert c.quiet_before and c.quiet_after  # after: less the benchmark's own process
    assert not RunConditions("x", 2, (1.2, 1.0, 1.0)).quiet_before
    assert not RunConditions("x", 2, (0.2, 0.2, 0.2), (2.3, 1, 1)).quiet_after
    assert c.describe() == "AMD EPYC, 2 cores, load average 0.80 before and 1.90 after"
    assert RunConditions.from_dict(c.as_dict()) == c
    with pytest.raises(ConfigurationError, match=r"rose to 2\.30"):
        check_quiet(RunConditions("x", 2, (0.2, 0.2, 0.2), (2.3, 1, 1)), "test")


def test_timing_rows_take_the_median_round_ratio():
    """20 rounds of 5 calls: the ratio is the median of the per-round ratios (not their mean,
    not the ratio of overall medians when rounds differ), medians and p99 in µs."""
    rounds = np.arange(1.0, 21.0)[:, None] * np.ones((1, 5)) * 1e-6  # round r: r µs
    per_round_ratio = np.where(np.arange(20) < 9, 1.0, 2.0)[:, None]  # 9 rounds 1x, 11 rounds 2x
    rows = timing_rows("x", 3, {REFERENCE: rounds, "step": rounds * per_round_ratio})
    ref, step = rows
    assert ref.operation == REFERENCE and ref.ratio == 1.0
    assert ref.median_us == pytest.approx(10.5) and ref.p99_us == pytest.approx(20.0)
    assert step.ratio == pytest.approx(2.0)  # the mean of the ratios would be 1.55
    assert step.median_us == pytest.approx(np.median(rounds * per_round_ratio) * 1e6)


def test_time_measures_each_call_with_the_clock():
    now = [0.0]
    calls = {
        "a": lambda: now.__setitem__(0, now[0] + 2.0),
        "b": lambda: now.__setitem__(0, now[0] + 3.0),
    }
    samples = _time(calls, repeats=40, rounds=4, clock=lambda: now[0])
    assert samples["a"].shape == (4, 10) and samples["b"].shape == (4, 10)
    assert np.all(samples["a"] == 2.0) and np.all(samples["b"] == 3.0)
    assert now[0] == 2.0 + 3.0 + 40 * (2.0 + 3.0)  # one warm-up call each, then 40 timed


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
        "smc-pin paper <= 10 s wall (median run)": False,
    }
