"""`CampaignResult` and the per-combination summary of a campaign's episodes."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["COMBINATION", "SUCCESS_LIMITS", "CampaignResult", "summarize", "summary_markdown"]

#: the columns that name a combination
COMBINATION = ("robot", "space", "plant", "sensing", "controller")
#: an episode succeeds when it did not diverge and its RMS is at most this, per unit
SUCCESS_LIMITS = {"deg": 0.5, "mm": 1.0}


class CampaignResult(NamedTuple):
    """What `Campaign.run` returns.

    Attributes:
        out: the results folder (episodes.parquet, summary.json, summary.md).
        episodes: one row per episode of the spec (columns `EPISODE_COLUMNS`).
        summary: per combination: episodes, ok, diverged, failed, success rate, RMS p50, p95
            and max (what summary.json holds under `combinations`).
        ran: episodes run by this call.
        skipped: episodes found on disk and not rerun.
        wall_s: this call's wall time, cluster start included [s].
        episode_s: the sum of the wall times of the episodes this call ran [s].
        workers: the Dask threads that ran them.
    """

    out: Path
    episodes: pd.DataFrame
    summary: list[dict[str, Any]]
    ran: int
    skipped: int
    wall_s: float
    episode_s: float
    workers: int

    @property
    def overhead(self) -> float:
        """Wall time over (sum of episode times ÷ workers): 1 is a perfect pool."""
        ideal = self.episode_s / max(self.workers, 1)
        return self.wall_s / ideal if ideal > 0 else math.nan


def _stat(values: np.ndarray, q: float | None) -> float | None:
    if values.size == 0:
        return None
    return float(np.max(values) if q is None else np.percentile(values, q))


def summarize(episodes: pd.DataFrame) -> list[dict[str, Any]]:
    """Per combination: counts, the success rate and the RMS p50 / p95 / max of the ok runs.

    Success: status `"ok"` and RMS ≤ 0.5 deg (Cartesian: ≤ 1 mm). Diverged runs and runs that
    failed by the law (`failure_kind == "controller"`) count as failures; runs lost to the
    infrastructure are counted apart (`infrastructure`) and left out of the success rate, which
    is over the other episodes. The RMS statistics are over the ok runs.
    """
    out: list[dict[str, Any]] = []
    for combo, group in episodes.groupby(list(COMBINATION), sort=False):
        unit = str(group["unit"].iloc[0])
        lost = group["failure_kind"] == "infrastructure"
        group = group[~lost]
        ok = group[group["status"] == "ok"]
        rms = ok["rms"].to_numpy(dtype=float)
        success = int(np.sum(rms <= SUCCESS_LIMITS[unit]))
        out.append(
            {
                **dict(zip(COMBINATION, combo, strict=True)),
                "episodes": len(group) + int(np.sum(lost)),
                "ok": len(ok),
                "diverged": int(np.sum(group["status"] == "diverged")),
                "failed": int(np.sum(group["status"] == "failed")),
                "infrastructure": int(np.sum(lost)),
                "success_rate": success / len(group) if len(group) else math.nan,
                "unit": unit,
                "rms_p50": _stat(rms, 50),
                "rms_p95": _stat(rms, 95),
                "rms_max": _stat(rms, None),
            }
        )
    return out


def _g(x: float | None) -> str:
    return "—" if x is None else f"{x:.3g}"


def _lost(s: dict[str, Any]) -> str:
    n = int(s.get("infrastructure", 0))
    return f" (+{n} infrastructure)" if n else ""


def summary_markdown(name: str, summary: list[dict[str, Any]], info: dict[str, Any]) -> str:
    """The summary as a Markdown table (what summary.md holds)."""
    lines = [
        f"# Campaign `{name}`",
        "",
        f"{info['episodes']} episodes of {info['duration']:g} s; success = no divergence and "
        "RMS ≤ 0.5 deg (Cartesian: ≤ 1 mm) over the second half of the episode. RMS statistics "
        "over the runs that did not diverge.",
        "",
        "| robot | space | plant | sensing | controller | episodes | success | diverged | "
        "failed | RMS p50 | RMS p95 | RMS max |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    last = info.get("last_run", {})
    if last:
        lines[3:3] = [
            f"Last run: ran {last.get('ran', 0)}, reused {last.get('reused', 0)} "
            f"({last.get('reused_because', '')}); set aside: {last.get('set_aside') or 'none'}; "
            f"infrastructure failures: {last.get('infrastructure_failures', 0)} (not counted "
            "against a law, run again on resume).",
            "",
        ]
    for s in summary:
        lines.append(
            f"| {s['robot']} | {s['space']} | {s['plant']} | {s['sensing']} | {s['controller']} "
            f"| {s['episodes']} | {100 * s['success_rate']:.0f}% | {s['diverged']} | "
            f"{s['failed']}{_lost(s)} | {_g(s['rms_p50'])} {s['unit']} | "
            f"{_g(s['rms_p95'])} {s['unit']} | "
            f"{_g(s['rms_max'])} {s['unit']} |"
        )
    return "\n".join(lines) + "\n"


def write_summary(
    out: Path, name: str, summary: list[dict[str, Any]], info: dict[str, Any]
) -> None:
    """Write summary.json (info + combinations) and summary.md into `out`."""
    data = {**info, "combinations": summary}
    (out / "summary.json").write_text(json.dumps(data, indent=1) + "\n", encoding="utf-8")
    (out / "summary.md").write_text(summary_markdown(name, summary, info), encoding="utf-8")
