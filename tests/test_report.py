"""`smc-pin report`: one self-contained page per results folder, rendered in headless Chromium.

Each kind of page is built from a folder the real command wrote (a run, a `smc-pin run` on the
simulated arm, a campaign, a validation, a study) or, for the identification that issue 26
adds, a folder in the shape docs/report.md documents. Every page is loaded in Chromium over
the DevTools protocol: no console error, no request that leaves the machine, loaded within
`RENDER_BUDGET_S`; the 1,008-episode campaign's page is at most `CAMPAIGN_PAGE_MB`. What the
pages say is checked against the files they come from.
"""

from __future__ import annotations

import html
import json
import re
import shlex
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from matplotlib.figure import Figure

from smc_pin.cli import main
from smc_pin.errors import ConfigurationError
from smc_pin.report import KINDS, detect_kind, write_report
from smc_pin.report.page import ReportPage, Section, Target, fmt, table_html

from ._chromium import load_page, require_chromium

DOCS = Path(__file__).resolve().parent.parent / "docs"
CAMPAIGN_1000 = DOCS / "campaign_panda-1000"
RENDER_BUDGET_S = 5.0  # the target: every page renders within 5 s
CAMPAIGN_PAGE_MB = 5.0  # and a 1,000-episode campaign's page is at most 5 MB
URL = re.compile(r"""(?:src|href)\s*=\s*["']?\s*(?:https?:)?//""", re.I)


@pytest.fixture(scope="module")
def chromium() -> str:
    return require_chromium()


def assert_renders_offline(chromium: str, page: Path) -> float:
    """The page loads in Chromium with no console error and no network request, in budget."""
    text = page.read_text(encoding="utf-8")
    assert not URL.search(text), "the page links to a remote resource"
    load = load_page(chromium, page)
    assert load.errors == [], load.errors
    assert load.network == [], load.network
    assert all(u.startswith(("file:", "data:", "about:")) for u in load.requests)
    assert load.load_s <= RENDER_BUDGET_S, f"{page.name}: {load.load_s:.2f} s"
    return load.load_s


def badges(text: str) -> tuple[int, int]:
    """(met, missed) badges of the targets table."""
    targets = text.split('id="targets"', 1)[1].split("</section>", 1)[0]
    return targets.count('class="badge met"'), targets.count('class="badge missed"')


# ------------------------------------------------------------------------------------------
# the page itself


def test_page_is_one_document_that_escapes_its_text(tmp_path: Path) -> None:
    page = ReportPage("run", "a <b> title", facts={"x & y": 1.5})
    page.targets += [Target("a", 0.2, 0.5, "deg", True), Target("b", 2.0, 1.0, "mm", False)]
    fig = Figure(figsize=(2, 2))
    fig.subplots().plot([0, 1], [1, 0])
    from smc_pin.report.page import figure_html

    page.sections.append(Section("s").text("<script>").add(figure_html(fig, "line", svg=True)))
    text = page.html()
    assert text.startswith("<!DOCTYPE html>") and text.count("<html") == 1
    assert "a &lt;b&gt; title" in text and "&lt;script&gt;" in text and "x &amp; y" in text
    assert badges(text) == (1, 1) and "<b>1 of 2</b> targets met" in text
    assert text.index("missed</span>") < text.index("met</span>")  # missed targets first
    assert "<svg" in text and "http://www.w3.org/2000/svg" in text  # the SVG namespace only
    assert fmt(1234.5) == "1,234" and fmt(0.01234) == "0.0123" and fmt(999.7) == "1,000"
    assert fmt(float("nan")) == "—" and fmt(None) == "—" and fmt(2.5e-5) == "2.5e-05"
    sortable = table_html(("a", "b"), [(1.0, "x"), (float("nan"), "y")])
    assert 'data-v="1.0"' in sortable and 'data-v=""' in sortable


def test_kinds_are_detected_from_the_files(tmp_path: Path) -> None:
    assert [k.name for k in KINDS] == ["identification", "study", "validation", "campaign", "run"]
    with pytest.raises(ConfigurationError, match="holds no results"):
        detect_kind(tmp_path)
    with pytest.raises(ConfigurationError, match="not a folder"):
        detect_kind(tmp_path / "missing")
    (tmp_path / "metrics.json").write_text("{}")
    with pytest.raises(ConfigurationError, match=r"metrics\.json, result\.npz"):
        detect_kind(tmp_path)
    shutil.copy(DOCS / "validation.json", tmp_path)
    assert detect_kind(tmp_path).name == "validation"
    with pytest.raises(ConfigurationError, match="is not a campaign"):
        write_report(tmp_path, kind="campaign")
    assert main(["report", str(tmp_path), "--kind", "study"]) == 2
    assert not (tmp_path / "report.html").exists()


# ------------------------------------------------------------------------------------------
# one page of each kind, from what the commands wrote


def test_track_writes_its_run_page(tmp_path: Path, chromium: str) -> None:
    out = tmp_path / "track"
    argv = ["track", "--robot", "panda", "--duration", "1.5", "--actuator", "franka"]
    argv += ["--no-html", "--quiet", "--out", str(out)]
    assert main(argv) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["command"] == shlex.join(["smc-pin", *argv])
    assert metrics["torque_rate_limit"] == 1000.0 and len(metrics["effort_limit"]) == 7
    text = (out / "report.html").read_text()
    worst = max(metrics["rms_deg"])
    assert f'<td class="num" data-v="{worst!r}">{fmt(worst)}</td>' in text
    assert html.escape(metrics["command"]) in text
    met, missed = badges(text)
    rate_ok = max(metrics["max_torque_rate"]) <= 1000.0 * (1 + 1e-9)
    assert met + missed == 3 and missed == (not rate_ok) + (worst > 0.5)
    assert "Torques against their limits" in text and "torque / effort limit" in text
    assert_renders_offline(chromium, out / "report.html")


def test_run_writes_its_page_with_the_timing(tmp_path: Path, chromium: str) -> None:
    argv = ["run", "--interface", "sim", "--robot", "ur5", "--sim-pace", "free"]
    argv += ["--duration", "1.5", "--soft-start", "0.4", "--stop-time", "0.4", "--hold-time", "0.2"]
    argv += ["--out", str(tmp_path), "--quiet", "--no-html", "--no-rt-setup"]
    assert main(argv) == 0
    text = (tmp_path / "report.html").read_text()
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert "(run)" in text and "<h2>Timing</h2>" in text and "the run completed" in text
    assert f">{metrics['timing']['missed_ticks']}<" in text
    assert_renders_offline(chromium, tmp_path / "report.html")


def test_campaign_writes_its_page_and_the_worst_episode_replays(
    tmp_path: Path, chromium: str, capsys: pytest.CaptureFixture[str]
) -> None:
    from .test_campaign import tiny, write_toml

    spec = write_toml(tmp_path / "tiny.toml", tiny(episodes=4))
    out = tmp_path / "out"
    argv = ["campaign", str(spec), "--out", str(out), "--workers", "1", "--no-dashboard"]
    assert main([*argv, "--quiet"]) == 0
    episodes = pd.read_parquet(out / "episodes.parquet")
    text = (out / "report.html").read_text()
    summary = json.loads((out / "summary.json").read_text())["combinations"]
    met = sum(s["success_rate"] >= 1.0 for s in summary)
    assert badges(text) == (met, len(summary) - met)
    # the worst episode first, with the command that runs it again
    commands = re.findall(r"<code>(smc-pin campaign --replay [^<]+)</code>", text)
    assert len(commands) == len(episodes)
    worst = episodes.loc[episodes["rms"].idxmax()]
    replay = shlex.split(html.unescape(commands[0]))
    assert replay[3] == worst["key"][:12]
    capsys.readouterr()
    assert main(replay[1:]) == 0
    printed = capsys.readouterr().out
    row = re.search(r"^\s+rms\s+(\S+)\s+(\S+)$", printed, re.M)
    assert row is not None and float(row.group(1)) == pytest.approx(worst["rms"], rel=1e-7)
    assert float(row.group(2)) == pytest.approx(worst["rms"], rel=1e-7)  # the same run again
    assert main(["campaign", "--replay", "0000000000000", "--out", str(out)]) == 2
    # a failed episode is listed with its message (the page is rebuilt from an edited table)
    episodes.loc[0, ["status", "failure_kind", "message"]] = ["failed", "controller", "boom"]
    episodes.loc[0, "rms"] = float("nan")
    episodes.to_parquet(out / "episodes.parquet")
    failed = write_report(out).read_text()
    section = failed.split("<h2>Failures</h2>", 1)[1].split("</section>", 1)[0]
    assert "<td>boom</td>" in section and "<td>failed</td>" in section
    assert "None: all" in text
    assert_renders_offline(chromium, out / "report.html")


def test_the_1000_episode_campaign_page(tmp_path: Path, chromium: str) -> None:
    folder = tmp_path / "panda-1000"
    shutil.copytree(CAMPAIGN_1000, folder)
    page = write_report(folder)
    size_mb = page.stat().st_size / 1e6
    assert size_mb <= CAMPAIGN_PAGE_MB, size_mb
    episodes = pd.read_parquet(folder / "episodes.parquet")
    assert len(episodes) >= 1000
    text = page.read_text()
    for section in ("Distributions per law", "Per perturbation", "draw by draw", "worst"):
        assert section in text
    # the paired table: every law on each engine and sensing against its twin draws
    pairs = re.findall(r"<td>(mujoco ÷ pinocchio|realistic ÷ exact)</td><td>rms</td>", text)
    assert len(pairs) == 2 * episodes["controller"].nunique()
    assert_renders_offline(chromium, page)


def test_validation_page(tmp_path: Path, chromium: str) -> None:
    shutil.copy(DOCS / "validation.json", tmp_path)
    report = json.loads((tmp_path / "validation.json").read_text())
    page = write_report(tmp_path)
    text = page.read_text()
    met = sum(bool(t["met"]) for t in report["targets"])
    assert badges(text) == (met, len(report["targets"]) - met)
    scenarios = {c["scenario"] for c in report["cells"]}
    for scenario in scenarios:
        assert f"<h2>joint · {scenario}" in text or f"<h2>cartesian · {scenario}" in text
    assert "smc-pin validate --engines mujoco --arms" in text
    assert_renders_offline(chromium, page)


def test_validation_page_is_generic_over_columns_and_scenarios(tmp_path: Path) -> None:
    """A scenario and columns the page was not written for (issue 25's disturbances)."""
    report = json.loads((DOCS / "validation.json").read_text())
    cell = dict(report["cells"][0], scenario="push", recovery_time_s=0.42, rms_after=0.031)
    report["cells"].append(cell)
    (tmp_path / "validation.json").write_text(json.dumps(report))
    text = write_report(tmp_path).read_text()
    section = text.split("<h2>joint · push · 1000 Hz</h2>", 1)[1].split("</section>", 1)[0]
    assert "recovery_time_s" in section and "rms_after" in section and ">0.42<" in section


def test_study_page(tmp_path: Path, chromium: str) -> None:
    shutil.copy(DOCS / "tuning_xarm7_study.json", tmp_path / "study.json")
    data = json.loads((tmp_path / "study.json").read_text())
    text = write_report(tmp_path).read_text()
    assert badges(text) == (0, 1) if data["kept_auto"] else badges(text) == (1, 0)
    assert html.escape(data["verdict"]) in text
    assert text.count("<svg") >= 2  # the history and the importances
    for name in data["importances"]:
        assert name in text
    assert_renders_offline(chromium, tmp_path / "report.html")


def identification_folder(folder: Path) -> dict:
    """A folder in the shape `smc-pin identify` writes (docs/report.md), with a residual PNG."""
    data = {
        "robot": "panda",
        "method": "weighted least squares on the base parameters",
        "condition_number": 38.5,
        "held_out": {
            "joints": [f"panda_joint{j}" for j in range(1, 8)],
            "rms_error": [0.41, 0.62, 0.22, 0.31, 0.05, 0.07, 0.02],
            "unit": "N·m",
        },
        "payload": {"mass_kg": 1.012, "mass_std_kg": 0.008, "com_m": [0.0, 0.0, 0.051]},
        "targets": [
            {"name": "payload mass within 2 %", "value": 1.2, "limit": 2.0, "unit": "%",
             "met": True},
            {"name": "held-out torque error", "value": 0.62, "limit": 0.5, "unit": "N·m",
             "met": False},
        ],
    }  # fmt: skip
    (folder / "identification.json").write_text(json.dumps(data))
    fig = Figure(figsize=(4, 2))
    t = np.linspace(0, 1, 50)
    fig.subplots().plot(t, np.sin(6 * t), t, np.sin(6 * t) + 0.05)
    fig.savefig(folder / "residuals_joint1.png", dpi=60)
    return data


def test_identification_page(tmp_path: Path, chromium: str) -> None:
    data = identification_folder(tmp_path)
    assert main(["report", str(tmp_path)]) == 0
    text = (tmp_path / "report.html").read_text()
    assert badges(text) == (1, 1)
    assert "38.5" in text and "mass std kg" not in text  # a nested key stays in its table
    assert "mass_std_kg" in text and "0.008" in text
    for name, err in zip(data["held_out"]["joints"], data["held_out"]["rms_error"], strict=True):
        assert f"<td>{name}</td>" in text and f">{fmt(err)}<" in text
    assert text.count("data:image/png;base64,") == 1  # the residual figure, inline
    assert_renders_offline(chromium, tmp_path / "report.html")
