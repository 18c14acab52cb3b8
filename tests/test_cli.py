from __future__ import annotations

import json
import subprocess
import sys

import pytest

from smc_pin import __version__
from smc_pin.cli import main
from smc_pin.simulation import SimulationResult


def test_version(capsys):
    with pytest.raises(SystemExit) as info:
        main(["--version"])
    assert info.value.code == 0
    assert __version__ in capsys.readouterr().out


def test_console_script_robots_lists_every_name():
    out = subprocess.run(
        [sys.executable, "-m", "smc_pin", "robots"], check=True, capture_output=True, text=True
    ).stdout
    lines = out.splitlines()
    assert lines[0].split()[:4] == ["name", "nq", "nv", "frames"]
    rows = {line.split()[0]: line.split() for line in lines[1:]}
    for name in (
        "su_leung_2link",
        "panda",
        "ur3",
        "ur5",
        "ur10",
        "xarm7",
        "z1",
        "so100",
        "double_pendulum",
    ):
        assert name in rows, name
    assert rows["panda"][1:4] == ["7", "7", "26"]
    assert rows["double_pendulum_continuous"][1:3] == ["4", "2"]
    assert rows["su_leung_2link"][-1].endswith("robots/su_leung_2link.urdf")


def test_no_command_prints_help(capsys):
    assert main([]) == 2
    assert "paper" in capsys.readouterr().out


def test_paper_short_run_writes_metrics_figures_and_results(tmp_path, capsys):
    assert (
        main(
            [
                "paper",
                "--case",
                "boundary",
                "--duration",
                "1",
                "--out",
                str(tmp_path),
                "--quiet",
                "--jobs",
                "1",
            ]
        )
        == 0
    )
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert set(metrics) == {"boundary"}
    entry = metrics["boundary"]
    assert set(entry) == {
        "t_converge_1deg",
        "rms_deg_after_5s",
        "max_abs_torque",
        "torque_variation_per_s",
        "max_torque_rate",
        "rate_limit_share",
        "eta_final",
    }
    assert len(entry["rms_deg_after_5s"]) == 2 and len(entry["eta_final"]) == 3
    figures = sorted(p.name for p in tmp_path.glob("fig_*.png"))
    assert len(figures) == 6 and figures[0].startswith("fig_10_")
    result = SimulationResult.load(tmp_path / "boundary.npz")
    assert result.t.shape == (10001,) and result.info["case"] == "boundary"
    table = capsys.readouterr().out
    assert "boundary" in table and "t_conv" in table


def test_paper_rejects_bad_case():
    with pytest.raises(SystemExit):
        main(["paper", "--case", "nope"])
