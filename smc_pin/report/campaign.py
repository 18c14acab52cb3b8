"""The campaign page: success per combination, distributions, engines and sensing, worst runs.

Read from `episodes.parquet` (and `summary.json` when present). Everything is grouped by what
the rows carry: the combinations by `COMBINATION`, the perturbations by whichever drawn
columns vary (`perturbation_columns`), so a campaign with new perturbations gets them on its
page with no change here.
"""

from __future__ import annotations

import shlex
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from smc_pin.campaign.result import COMBINATION, SUCCESS_LIMITS, summarize
from smc_pin.plots.campaign import (
    METRICS,
    distribution_figure,
    metrics_against,
    paired_figure,
    paired_ratios,
    perturbation_columns,
    perturbation_figure,
)
from smc_pin.report.base import ReportKind, read_json
from smc_pin.report.page import ReportPage, Target, code, figure_html, fmt, table_html

__all__ = ["CampaignReport", "replay_command"]

#: how many of the worst episodes the page lists
WORST = 12


def replay_command(folder: Path, key: str) -> str:
    """The command that runs episode `key` of the campaign in `folder` again and compares it."""
    return f"smc-pin campaign --replay {key[:12]} --out {shlex.quote(str(folder))}"


class CampaignReport(ReportKind):
    """A campaign's folder (`smc-pin campaign`): `episodes.parquet`, `summary.json`."""

    name: ClassVar[str] = "campaign"
    files: ClassVar[tuple[str, ...]] = ("episodes.parquet",)
    description: ClassVar[str] = "a campaign (smc-pin campaign): episodes.parquet"

    def build(self, folder: Path) -> ReportPage:
        """The page of the campaign in `folder`."""
        import pandas as pd

        episodes = pd.read_parquet(folder / "episodes.parquet")
        info: dict[str, Any] = {}
        if (folder / "summary.json").is_file():
            info = read_json(folder / "summary.json")
        summary = summarize(episodes)
        name = str(info.get("name") or (episodes["campaign"].iloc[0] if len(episodes) else "?"))
        ok = episodes[episodes["status"] == "ok"]
        durations = sorted({float(d) for d in episodes["duration"]}) if len(episodes) else []
        last = info.get("last_run", {})
        page = ReportPage(
            self.name,
            f"Campaign {name}",
            f"{len(episodes)} episodes, {len(summary)} combinations of robot, space, engine, "
            f"sensing and law; metrics over the second half of each episode",
            facts={
                "episodes": len(episodes),
                "combinations": len(summary),
                "episode length [s]": ", ".join(f"{d:g}" for d in durations) or "—",
                "ran without failure": f"{len(ok)} of {len(episodes)}",
                "wall time [s]": last.get("wall_s"),
                "workers": last.get("workers"),
            },
        )
        for s in summary:
            combo = " · ".join(str(s[c]) for c in COMBINATION)
            limit = SUCCESS_LIMITS.get(str(s["unit"]), 0.5)
            rate = s["success_rate"]
            judged = bool(np.isfinite(rate))
            page.targets.append(
                Target(
                    f"{combo}: all within {limit:g} {s['unit']}, none diverged",
                    100.0 * rate if judged else None,
                    100.0,
                    "% of episodes",
                    bool(rate >= 1.0) if judged else None,
                )
            )
        self._combinations(page, summary)
        if len(ok):
            self._distributions(page, episodes)
            self._perturbations(page, episodes)
            self._paired(page, episodes)
        self._failures(page, episodes)
        self._worst(page, folder, episodes)
        return page

    @staticmethod
    def _failures(page: ReportPage, episodes: Any) -> None:
        """The episodes that did not run to the end, by combination, outcome and message."""
        bad = episodes[episodes["status"] != "ok"]
        if not len(bad):
            page.section("Failures").text(f"None: all {len(episodes)} episodes ran to the end.")
            return
        keys = [*COMBINATION, "status", "failure_kind", "message"]
        counts = bad.groupby(keys, sort=False, dropna=False).size().reset_index(name="n")
        page.section(
            "Failures",
            "diverged: the simulation left its bounds; failed by the controller: the law raised; "
            "infrastructure: lost to the machinery (run again on resume, not counted against "
            "the law)",
        ).add(table_html((*keys, "episodes"), counts.itertuples(index=False, name=None)))

    @staticmethod
    def _combinations(page: ReportPage, summary: list[dict[str, Any]]) -> None:
        rows = [
            (
                *(s[c] for c in COMBINATION), s["episodes"], 100.0 * s["success_rate"],
                s["diverged"], s["failed"], s.get("infrastructure", 0), s["rms_p50"],
                s["rms_p95"], s["rms_max"], s["unit"],
            )
            for s in summary
        ]  # fmt: skip
        page.section(
            "Per combination",
            "success: no divergence and RMS within the limit; RMS statistics over the episodes "
            "that ran to the end. Click a column to sort.",
        ).add(
            table_html(
                (
                    *COMBINATION,
                    "episodes",
                    "success [%]",
                    "diverged",
                    "failed",
                    "infrastructure",
                    "RMS p50",
                    "RMS p95",
                    "RMS max",
                    "unit",
                ),
                rows,
            )
        )

    @staticmethod
    def _distributions(page: ReportPage, episodes: Any) -> None:
        metrics = [m for m in METRICS if m in episodes.columns]
        page.section(
            "Distributions per law, engine and sensing",
            "Each box is one combination (quartiles; whiskers: 5th to 95th percentile; points: "
            "every episode). The engine and sensing variants of a law stand side by side in "
            "the same colours on every panel.",
        ).add(figure_html(distribution_figure(episodes, metrics), "distributions", dpi=90))

    @staticmethod
    def _perturbations(page: ReportPage, episodes: Any) -> None:
        sec = page.section(
            "Per perturbation",
            "RMS against each drawn perturbation (every engine and sensing pooled; the next "
            "figure and section compare those). Then RMS and chattering against the payload, "
            "a column per law and a curve per engine and sensing, on shared axes.",
        )
        sec.add(figure_html(perturbation_figure(episodes), "RMS per perturbation", dpi=90))
        column = "payload_kg" if "payload_kg" in perturbation_columns(episodes) else None
        if column:
            fig = metrics_against(episodes, column, "payload [kg]", True)
            sec.add(figure_html(fig, "RMS and chattering against payload", dpi=90))

    @staticmethod
    def _paired(page: ReportPage, episodes: Any) -> None:
        rows = []
        for axis in ("plant", "sensing"):
            for metric in ("rms", "chattering", "max_torque_rate"):
                if metric not in episodes.columns:
                    continue
                for level, ctrl, ratio in paired_ratios(episodes, axis, metric):
                    p5, med, p95 = np.percentile(ratio, [5, 50, 95])
                    rows.append((level, metric, ctrl, len(ratio), med, p5, p95))
        if not rows:
            return
        sec = page.section(
            "Engines and sensing, draw by draw",
            "Every combination meets the same draws, so each episode has a twin on the other "
            "engine (or sensing) that differs in nothing else: the ratio of a metric to its "
            "twin's is the difference the engine or the sensing makes (1: none).",
        )
        sec.add(figure_html(paired_figure(episodes), "paired ratios", dpi=90))
        sec.add(table_html(("ratio", "metric", "law", "pairs", "median", "p5", "p95"), rows))

    @staticmethod
    def _worst(page: ReportPage, folder: Path, episodes: Any) -> None:
        if not len(episodes):
            return
        limit = episodes["unit"].map(lambda u: SUCCESS_LIMITS.get(str(u), 0.5))
        badness = (episodes["rms"] / limit).fillna(np.inf)
        worst = episodes.assign(_bad=badness).sort_values("_bad", ascending=False).head(WORST)
        drawn = perturbation_columns(episodes)
        rows = []
        for _, r in worst.iterrows():
            draws = ", ".join(f"{c} {fmt(r[c])}" for c in drawn)
            rows.append(
                (
                    " · ".join(str(r[c]) for c in COMBINATION), int(r["draw"]), r["status"],
                    r["rms"], r["unit"], r["max_torque_rate"], draws, str(r["message"]) or "",
                    code(replay_command(folder, str(r["key"]))),
                )
            )  # fmt: skip
        page.section(
            f"The {len(rows)} worst episodes",
            "By RMS over the success limit; failed and diverged episodes first. The command "
            "runs the episode again from its row and prints its metrics beside the recorded "
            "ones.",
        ).add(
            table_html(
                (
                    "combination",
                    "draw",
                    "status",
                    "RMS",
                    "unit",
                    "max torque rate [N·m/s]",
                    "draws",
                    "message",
                    "replay",
                ),
                rows,
                raw_columns=(8,),
            )
        )
