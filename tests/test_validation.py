"""`smc-pin validate` and `smc-pin track --plant/--sensor`: the reality-gap product.

The cells are checked against what they measure (a short MuJoCo run under realistic sensing
tracks; the no-observer SMC does not), the target logic against hand-made cells, and the
committed docs/validation.md against the docs/validation.json it was generated with.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import replace
from pathlib import Path

import pytest

from smc_pin.benchmarks.validation import (
    NO_OBSERVER,
    ValidationCell,
    ValidationSpec,
    run_cell,
    validation_specs,
    validation_targets,
)
from smc_pin.cli import main

DOCS = Path(__file__).resolve().parents[1] / "docs"


def _cell(arm, engine, sensing, ctrl, rms, status="ok", space="joint"):
    unit = "mm" if space == "cartesian" else "deg"
    return ValidationCell(
        space, arm, engine, sensing, ctrl, status, "", rms, rms, 1.0, 1.0, unit, 0.1,
        max_torque_rate=1000.0, rate_limit_share=0.001, excursion=1.0,
    )  # fmt: skip


def test_the_table_covers_engines_sensing_arms_and_laws():
    specs = validation_specs()
    main_rows = [s for s in specs if s.scenario == "tracking" and s.control_dt == 1e-3]
    joint = {(s.arm, s.engine, s.sensing, s.controller) for s in main_rows if s.space == "joint"}
    assert len(joint) == 5 * 3 * (4 + 5)  # four laws exact; four + the no-observer SMC realistic
    cart = [s for s in specs if s.space == "cartesian"]
    assert {s.arm for s in cart} == {"panda", "ur5"}
    assert len(cart) == 2 * 3 * 2 * 3
    assert {s.engine for s in specs} == {"pinocchio", "mujoco", "pybullet"}
    # on MuJoCo under realistic sensing: the SMC at 500 Hz, reaching on four arms, the rotor
    extra = [s for s in specs if s not in main_rows and s.space == "joint"]
    assert {(s.engine, s.sensing) for s in extra} == {("mujoco", "realistic")}
    assert {s.arm for s in extra if s.control_dt == 2e-3} == {"ur5", "panda", "z1", "xarm7"}
    assert {s.arm for s in extra if s.scenario == "reaching"} == {"ur5", "panda", "z1", "xarm7"}
    assert len([s for s in extra if s.scenario == "reaching"]) == 4 * 4
    assert [s.arm for s in extra if s.scenario == "rotor"] == ["panda"] * 4


def test_a_realistic_mujoco_cell_tracks_and_the_no_observer_one_does_not():
    # 4 s: the rate-aware law closes the 0.1 rad start along its governed path (about 2 s)
    spec = ValidationSpec("joint", "ur5", "mujoco", "realistic", "SMC bound estimation", 4.0, 3.0)
    cell = run_cell(spec)
    assert cell.status == "ok", cell.message
    assert cell.rms < 0.1 and cell.unit == "deg"
    assert cell.peak_torque > 1.0 and cell.chattering > 0.0
    assert cell.max_torque_rate <= 1000.0 * (1 + 1e-9)  # its own output, the start included
    baseline = run_cell(
        ValidationSpec("joint", "ur5", "pybullet", "realistic", "computed torque", 2.0, 1.0)
    )
    assert baseline.status == "ok" and baseline.rms > cell.rms  # CT misses on the nominal model


def test_a_failing_cell_is_recorded_not_raised():
    cell = run_cell(
        ValidationSpec("joint", "no_such_arm", "mujoco", "exact", "computed torque", 1, 0.5)
    )
    assert cell.status == "failed"
    assert "unknown robot" in cell.message
    assert math.isnan(cell.rms) and cell.as_dict()["rms"] is None


def test_targets_are_judged_from_the_cells():
    smc = "SMC bound estimation"
    cells = [
        _cell("ur5", "mujoco", "realistic", smc, 0.05),
        _cell("xarm7", "mujoco", "realistic", smc, 0.6),
        _cell("ur5", "pinocchio", "exact", smc, 0.010),
        _cell("ur5", "mujoco", "exact", smc, 0.016),
        _cell("panda", "mujoco", "realistic", smc, 0.25, space="cartesian"),
        _cell("ur5", "mujoco", "realistic", NO_OBSERVER, math.nan, status="diverged"),
    ]
    fast = replace(cells[1], max_torque_rate=1500.0, chattering=2000.0)
    cells[1] = fast
    cells.append(replace(cells[0], scenario="reaching", rms=0.3, excursion=1.2))
    targets = {t["target"]: t for t in validation_targets(cells)}
    on = "MuJoCo, realistic sensing, SMC:"
    assert targets[f"{on} 1 kHz worst-joint RMS <= 0.1 deg (ur5)"]["met"]
    assert not targets[f"{on} 1 kHz worst-joint RMS <= 0.5 deg (xarm7)"]["met"]
    rate = f"{on} max torque rate <= 1000 N·m/s on every joint at every period"
    assert targets[f"{rate} (ur5, tracking)"]["met"]
    assert not targets[f"{rate} (xarm7, tracking)"]["met"]
    chatter = f"{on} chattering index <= 1000 N·m/s summed over joints"
    assert not targets[f"{chatter} (xarm7, tracking)"]["met"]
    assert targets[f"{on} reaching, RMS after 3 s <= 0.5 deg (ur5)"]["met"]
    excursion = targets[
        f"{on} reaching, no joint's error above 1.1x the largest initial error (ur5)"
    ]
    assert excursion["measured"] == pytest.approx(1.2) and not excursion["met"]
    ratio = targets["exact state: MuJoCo within 1.5x of the Pinocchio plant (ur5)"]
    assert ratio["measured"] == pytest.approx(1.6) and not ratio["met"]
    panda = f"{on} pose-circle position RMS <= 0.3 mm (panda)"
    assert targets[panda]["met"]
    divergence = next(t for t in targets.values() if t["target"].startswith("no divergence"))
    assert divergence["met"]  # the no-observer row is shown, not counted
    every = next(t for t in targets.values() if t["target"].startswith("every law's own"))
    assert every["measured"] == 1 and not every["met"]
    cells.append(_cell("ur5", "pybullet", "realistic", "classic SMC", math.nan, "diverged"))
    divergence = next(
        t for t in validation_targets(cells) if t["target"].startswith("no divergence")
    )
    assert not divergence["met"] and divergence["measured"] == 1


def test_validate_command_writes_the_table(tmp_path, capsys):
    out = tmp_path / "val"
    code = main(
        ["validate", "--quick", "--arms", "su_leung_2link", "--engines", "mujoco",
         "--workers", "1", "--quiet", "--out", str(out)]
    )  # fmt: skip
    assert code == 0
    report = json.loads((out / "validation.json").read_text())
    assert len(report["cells"]) == 9
    assert all(c["status"] == "ok" for c in report["cells"])
    text = (out / "validation.md").read_text()
    assert "| su_leung_2link | tracking | mujoco | realistic | SMC bound estimation |" in text
    assert all(c["max_torque_rate"] <= 1000.0 * (1 + 1e-9) for c in report["cells"]
               if c["controller"] != NO_OBSERVER)  # fmt: skip
    assert "MISSED" in capsys.readouterr().out or "met" in text


def test_committed_validation_doc_matches_its_json():
    """docs/validation.md is what `smc-pin validate --out docs` wrote with validation.json."""
    report = json.loads((DOCS / "validation.json").read_text())
    text = (DOCS / "validation.md").read_text()
    assert not report["quick"]
    engines = sorted({c["engine"] for c in report["cells"]})  # a run may name its engines
    assert len(report["cells"]) == len(validation_specs(engines=engines))
    for target in report["targets"]:
        row = re.search(re.escape(f"| {target['target']} |") + r" ([^|]+) \| (\S+) \|", text)
        assert row is not None, target["target"]
        assert row.group(2) == ("yes" if target["met"] else "**no**")
        if target["measured"] is not None:
            assert float(row.group(1)) == pytest.approx(target["measured"], rel=5e-3)


def test_track_on_mujoco_with_realistic_sensing(tmp_path):
    out = tmp_path / "trk"
    code = main(
        ["track", "--robot", "ur5", "--payload", "2", "--plant", "mujoco", "--sensor",
         "realistic", "--duration", "2", "--no-html", "--quiet", "--out", str(out)]
    )  # fmt: skip
    assert code == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["plant"] == "mujoco" and metrics["sensor"] == "realistic"
    assert max(metrics["rms_deg"]) < 0.1


def test_track_rejects_an_unknown_plant(capsys):
    with pytest.raises(SystemExit):
        main(["track", "--robot", "ur5", "--plant", "bullet"])
    assert "invalid choice: 'bullet'" in capsys.readouterr().err


def test_readme_validation_figures_are_the_tables():
    """Every `<!-- validation: space arm engine sensing controller -->N` figure of README.md is
    that cell's RMS in docs/validation.json (`validation-chattering:` its chattering index), to
    the digits written."""
    readme = (DOCS.parent / "README.md").read_text()
    cells = json.loads((DOCS / "validation.json").read_text())["cells"]
    pattern = re.compile(
        r"<!-- validation(-chattering)?: (\w+) (\S+) (\w+) (\w+) ([^>]+?) -->\s*([0-9.e+]+)"
    )
    found = pattern.findall(readme)
    assert len(found) >= 8
    report = json.loads((DOCS / "validation.json").read_text())
    runs = re.search(r"(\d+) runs, none diverged", readme)
    assert runs is not None and int(runs.group(1)) == len(report["cells"])
    assert all(c["status"] == "ok" for c in report["cells"])
    for chatter, space, arm, engine, sensing, ctrl, shown in found:
        cell = next(
            c for c in cells
            if (c["space"], c["arm"], c["engine"], c["sensing"], c["controller"])
            == (space, arm, engine, sensing, ctrl)
        )  # fmt: skip
        value = cell["chattering" if chatter else "rms"]
        digits = len(shown.split("e")[0].replace(".", "").lstrip("0"))
        assert float(f"{value:.{digits}g}") == pytest.approx(float(shown), rel=1e-9), (
            f"README says {shown} for {space} {arm} {engine} {sensing} {ctrl}; the table {value}"
        )
