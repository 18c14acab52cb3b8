"""Figures of a campaign: RMS against payload and against delay, one curve per controller.

One panel per (robot, space, plant, sensing); each controller's episodes are drawn as faint
points and their median per bin as a curve (payload: 6 equal bins of the drawn range; delay:
per whole period). Diverged episodes are left out (the summary counts them).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.figure import Figure

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["CAMPAIGN_FIGURES", "campaign_figures"]

#: file name → (column, label, binned)
CAMPAIGN_FIGURES: dict[str, tuple[str, str, bool]] = {
    "rms_vs_payload.png": ("payload_kg", "payload [kg]", True),
    "rms_vs_delay.png": ("delay_periods", "added delay [control periods]", False),
}
_PANEL = ["robot", "space", "plant", "sensing"]


def _curve(x: np.ndarray, y: np.ndarray, binned: bool) -> tuple[np.ndarray, np.ndarray]:
    """Median of `y` per bin of `x` (6 equal bins) or per distinct `x`."""
    if binned and np.ptp(x) > 0:
        edges = np.linspace(x.min(), x.max(), 7)
        idx = np.clip(np.digitize(x, edges) - 1, 0, 5)
        keys = np.unique(idx)
        centers = 0.5 * (edges[keys] + edges[keys + 1])
        return centers, np.array([np.median(y[idx == k]) for k in keys])
    keys = np.unique(x)
    return keys, np.array([np.median(y[x == k]) for k in keys])


def campaign_figures(episodes: pd.DataFrame, out_dir: str | Path) -> list[Path]:
    """Write `CAMPAIGN_FIGURES` into `out_dir` from a campaign's episodes table.

    Args:
        episodes: the rows of `episodes.parquet` (columns `EPISODE_COLUMNS`).
        out_dir: the folder (created).

    Returns:
        The paths written (none when no episode ran to the end).
    """
    folder = Path(out_dir)
    folder.mkdir(parents=True, exist_ok=True)
    ok = episodes[episodes["status"] == "ok"]
    if not len(ok):
        return []
    panels = list(ok.groupby(_PANEL, sort=False))
    written = []
    for name, (column, label, binned) in CAMPAIGN_FIGURES.items():
        cols = min(len(panels), 4)
        rows = -(-len(panels) // cols)
        fig = Figure(figsize=(4.2 * cols, 3.4 * rows), layout="constrained")
        axes = fig.subplots(rows, cols, squeeze=False)
        for ax in axes.flat[len(panels) :]:
            ax.set_visible(False)
        for ax, (panel, group) in zip(axes.flat, panels, strict=False):
            unit = str(group["unit"].iloc[0])
            for ctrl, runs in group.groupby("controller", sort=False):
                x = runs[column].to_numpy(dtype=float)
                y = np.maximum(runs["rms"].to_numpy(dtype=float), 1e-6)
                (line,) = ax.plot(*_curve(x, y, binned), marker="o", ms=3, label=str(ctrl))
                ax.scatter(x, y, s=4, alpha=0.25, color=line.get_color())
            ax.axhline(0.5 if unit == "deg" else 1.0, color="k", lw=0.6, ls="--")
            ax.set_yscale("log")
            ax.set_xlabel(label)
            ax.set_ylabel(f"RMS [{unit}]")
            ax.set_title(" · ".join(str(p) for p in panel), fontsize=9)
            ax.grid(True, which="both", alpha=0.3)
        axes.flat[0].legend(fontsize=7)
        written.append(folder / name)
        fig.savefig(written[-1], dpi=100)
    return written
