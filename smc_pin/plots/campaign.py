"""Figures of a campaign's episodes table: what each law does, and what engines and sensing change.

Every metric of a row (`rms`, `max`, `chattering`, `saturation`) is taken over the second half
of the episode (`max_torque_rate` and `peak_torque` over the whole run, the start included):
an episode must be long enough that its second half is past the start transient for these
figures to compare steady tracking (docs/campaigns.md runs 4 s episodes, one period of the
sinusoids). Panels that compare engines or sensing share their axes, so that a difference is
a difference in height; and because every combination meets the same draws, engines and
sensing are also compared draw by draw (`paired_figure`), the sharpest view of a small
difference.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from matplotlib.figure import Figure

from smc_pin.campaign.episode import METRIC_COLUMNS

if TYPE_CHECKING:
    import pandas as pd

__all__ = [
    "CAMPAIGN_FIGURES",
    "METRICS",
    "PAIRED_FIGURE",
    "campaign_figures",
    "distribution_figure",
    "metrics_against",
    "paired_figure",
    "paired_ratios",
    "perturbation_columns",
    "perturbation_figure",
]

#: file name → (column, label, binned) of the figures against a perturbation `campaign_figures`
#: writes (`metrics_against`)
CAMPAIGN_FIGURES: dict[str, tuple[str, str, bool]] = {
    "rms_vs_payload.png": ("payload_kg", "payload [kg]", True),
    "rms_vs_delay.png": ("delay_periods", "added delay [control periods]", False),
}
#: the paired comparison `campaign_figures` also writes (engines and sensing, draw by draw)
PAIRED_FIGURE = "engines_and_sensing.png"
_PANEL = ["robot", "space", "plant", "sensing"]
_GROUP = ["robot", "space"]
#: columns of the episodes table that are not drawn perturbations (nor the metrics of
#: `METRIC_COLUMNS`, left out too, whatever metrics the runner adds)
_NOT_PERTURBATIONS = frozenset(
    {
        "key", "campaign", "draw", "robot", "controller", "plant", "sensing", "space", "seed",
        "duration", "control_dt", "actuator", "friction_model", "robot_sha", "code", "status",
        "failure_kind", "message", "unit", "wall_s", *METRIC_COLUMNS,
    }
)  # fmt: skip
_COMPARED = ("plant", "sensing")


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


def _ok(episodes: pd.DataFrame) -> pd.DataFrame:
    return episodes[episodes["status"] == "ok"]


def _window(episodes: pd.DataFrame) -> str:
    """The metrics window of the episodes' durations: their second half ("t ≥ 2 s of 4 s")."""
    durations = sorted({float(d) for d in episodes["duration"]})
    return ", ".join(f"t ≥ {d / 2:g} s of {d:g} s" for d in durations)


def _colors(names: Sequence[Any]) -> dict[Any, str]:
    return {name: f"C{i % 10}" for i, name in enumerate(names)}


def _positive(y: np.ndarray) -> np.ndarray:
    out: np.ndarray = np.maximum(np.asarray(y, dtype=float), 1e-9)
    return out


def metrics_against(
    episodes: pd.DataFrame,
    column: str,
    label: str,
    binned: bool,
    metrics: Sequence[str] = ("rms", "chattering"),
) -> Figure:
    """Metrics against one drawn perturbation: a column per law, a curve per engine × sensing.

    One row per metric (RMS, the chattering index), one column per robot, space and law; in
    each panel one curve (binned medians; `binned`: 6 equal bins of the drawn range, else per
    distinct value) per engine and sensing, the episodes as faint points. A row shares its
    y axis and every panel the x axis, so the engines and the sensings of a law are compared
    on the same axes, curve over curve. Failed and diverged episodes are left out.
    """
    ok = _ok(episodes)
    metrics = [m for m in metrics if m in ok.columns]
    laws = list(ok.groupby([*_GROUP, "controller"], sort=False)) or [(("—", "—", "—"), ok)]
    variants = _variants(ok)
    colors = _colors(variants)
    styles = ("-", "--", ":", "-.")
    fig = Figure(figsize=(3.1 * len(laws) + 0.8, 2.7 * len(metrics) + 0.9), layout="constrained")
    axes = fig.subplots(len(metrics), len(laws), squeeze=False, sharex=True, sharey="row")
    for c, (law, group) in enumerate(laws):
        unit = str(group["unit"].iloc[0]) if len(group) else ""
        for r, metric in enumerate(metrics):
            ax = axes[r, c]
            for k, variant in enumerate(variants):
                runs = group[(group["plant"] == variant[0]) & (group["sensing"] == variant[1])]
                if not len(runs):
                    continue
                x = runs[column].to_numpy(dtype=float)
                y = _positive(runs[metric].to_numpy(dtype=float))
                color = colors[variant]
                ax.scatter(x, y, s=4, alpha=0.2, color=color, lw=0)
                ax.plot(*_curve(x, y, binned), ls=styles[k % len(styles)], marker="o", ms=3,
                        lw=1.5, color=color, label=" · ".join(variant))  # fmt: skip
            if metric == "rms":
                ax.axhline(0.5 if unit == "deg" else 1.0, color="k", lw=0.8, ls="--")
            ax.set_yscale("log")
            ax.grid(True, which="both", alpha=0.3)
            if r == 0:
                ax.set_title(" · ".join(str(p) for p in law), fontsize=9)
            if c == 0:
                name = METRICS.get(metric, metric)
                ax.set_ylabel(f"{name} [{unit}]" if metric in ("rms", "max") else name)
            if r == len(metrics) - 1:
                ax.set_xlabel(label)
    handles, names = axes[0, 0].get_legend_handles_labels()
    if handles:
        fig.legend(handles, names, loc="outside lower center", ncols=len(names), fontsize=8)
    fig.suptitle(
        f"over {_window(ok)}; one curve per engine and sensing (dashed: the success limit)",
        fontsize=9,
    )
    return fig


def perturbation_columns(episodes: pd.DataFrame) -> list[str]:
    """The drawn perturbations of the table: numeric columns, not a metric or a name, that vary.

    Whatever the spec draws is found here (payload, friction, delay, or perturbations added
    later), so the figures need no list of them.
    """
    out = []
    for column in episodes.columns:
        if column in _NOT_PERTURBATIONS:
            continue
        values = episodes[column]
        if values.dtype.kind in "biuf" and values.nunique(dropna=True) > 1:
            out.append(str(column))
    return out


def perturbation_figure(episodes: pd.DataFrame, metric: str = "rms", columns: int = 3) -> Figure:
    """`metric` against every drawn perturbation: a panel per robot, space and perturbation.

    One curve per law (binned medians of every engine and sensing together: `paired_figure`
    shows how close those are), the episodes as faint points; `columns` panels a row, the
    panels of a robot and space on one y axis.
    """
    ok = _ok(episodes)
    drawn = perturbation_columns(episodes) or ["draw"]
    groups = list(ok.groupby(_GROUP, sort=False)) or [(("—", "—"), ok)]
    panels = [(g, column) for g in range(len(groups)) for column in drawn]
    cols = min(columns, len(panels))
    rows = -(-len(panels) // cols)
    fig = Figure(figsize=(3.7 * cols + 0.5, 2.8 * rows + 0.7), layout="constrained")
    axes = fig.subplots(rows, cols, squeeze=False, sharey=len(groups) == 1)
    for ax in axes.flat[len(panels) :]:
        ax.set_visible(False)
    colors = _colors(list(dict.fromkeys(ok["controller"])))
    for ax, (g, column) in zip(axes.flat, panels, strict=False):
        name, group = groups[g]
        unit = str(group["unit"].iloc[0]) if len(group) else ""
        for ctrl, runs in group.groupby("controller", sort=False):
            x = runs[column].to_numpy(dtype=float)
            y = _positive(runs[metric].to_numpy(dtype=float))
            ax.scatter(x, y, s=4, alpha=0.2, color=colors[ctrl], lw=0)
            binned = runs[column].nunique() > 8
            ax.plot(*_curve(x, y, binned), marker="o", ms=3, color=colors[ctrl], label=ctrl)
        ax.set_yscale("log")
        ax.grid(True, which="both", alpha=0.3)
        ax.set_xlabel(column)
        where = f" · {' '.join(str(n) for n in name)}" if len(groups) > 1 else ""
        ax.set_ylabel(f"{metric} [{unit}]{where}", fontsize=9)
    handles, names = axes.flat[0].get_legend_handles_labels()
    if handles:
        fig.legend(handles, names, loc="outside lower center", ncols=len(names), fontsize=8)
    fig.suptitle(f"{metric} over {_window(ok)}: medians per bin", fontsize=9)
    return fig


#: a metric → its label and unit for `distribution_figure`, in the order drawn
METRICS: dict[str, str] = {
    "rms": "RMS",
    "chattering": "chattering index [N·m/s]",
    "max_torque_rate": "max torque rate [N·m/s] (whole run)",
    "rate_limit_share": "rate-limit share",
    "peak_torque": "peak torque [N·m] (whole run)",
}


def _variants(frame: pd.DataFrame) -> list[tuple[Any, ...]]:
    return list(dict.fromkeys(zip(frame["plant"], frame["sensing"], strict=True)))


def distribution_figure(
    episodes: pd.DataFrame, metrics: Sequence[str] = tuple(METRICS), columns: int = 3
) -> Figure:
    """Each metric's distribution per law, engine and sensing: one box per combination.

    One panel per robot × space and metric (`columns` panels a row); within a law the engine
    × sensing variants stand side by side in the same colours on every panel (box: quartiles,
    whiskers: 5th–95th percentile, points: every episode). Metrics spanning more than two
    decades are drawn on a log axis; a metric that is 0 in every episode is left out.
    """
    ok = _ok(episodes)
    metrics = [
        m for m in metrics if m in ok.columns and np.nanmax(np.abs(ok[m].to_numpy(float))) > 0
    ]
    groups = list(ok.groupby(_GROUP, sort=False)) or [(("—", "—"), ok)]
    variants = _variants(ok)
    colors = _colors(variants)
    controllers = list(dict.fromkeys(ok["controller"]))
    width = 0.8 / max(len(variants), 1)
    panels = [(g, m) for g in range(len(groups)) for m in metrics] or [(0, "rms")]
    cols = min(columns, len(panels))
    rows = -(-len(panels) // cols)
    fig = Figure(figsize=(3.9 * cols + 0.4, 3.0 * rows + 0.9), layout="constrained")
    axes = fig.subplots(rows, cols, squeeze=False)
    for ax in axes.flat[len(panels) :]:
        ax.set_visible(False)
    rng = np.random.default_rng(0)
    for ax, (g, metric) in zip(axes.flat, panels, strict=False):
        name, group = groups[g]
        if metric not in group.columns:
            continue
        unit = str(group["unit"].iloc[0]) if len(group) else ""
        values = group[metric].to_numpy(dtype=float)
        finite = values[np.isfinite(values) & (values > 0)]
        log = finite.size > 0 and finite.max() / finite.min() > 100
        for i, ctrl in enumerate(controllers):
            for k, variant in enumerate(variants):
                pick = group[
                    (group["controller"] == ctrl)
                    & (group["plant"] == variant[0])
                    & (group["sensing"] == variant[1])
                ]
                y = pick[metric].to_numpy(dtype=float)
                y = y[np.isfinite(y)]
                if log:
                    y = y[y > 0]
                if not y.size:
                    continue
                _draw_box(ax, i - 0.4 + width * (k + 0.5), 0.8 * width, y, colors[variant], rng)
        ax.set_xticks(range(len(controllers)), controllers, rotation=15, fontsize=8.5)
        ax.set_xlim(-0.6, len(controllers) - 0.4)
        if log:
            ax.set_yscale("log")
        ax.grid(True, axis="y", which="both", alpha=0.3)
        label = METRICS.get(metric, metric)
        label = label.replace("RMS", f"RMS [{unit}]") if metric == "rms" else label
        where = " · ".join(str(n) for n in name)
        ax.set_title(f"{label}\n{where}" if len(groups) > 1 else label, fontsize=10)
    handles = [_box(0, 0, 0, 0, colors[v]) for v in variants]
    fig.legend(
        handles, [" · ".join(v) for v in variants], loc="outside lower center",
        ncols=min(len(variants), 4), fontsize=9,
    )  # fmt: skip
    return fig


def _plain_ticks(ax: Any) -> None:
    """Tick labels as plain numbers (0.99, 1.01) on a log axis that spans under a decade."""
    from matplotlib.ticker import NullFormatter, ScalarFormatter

    low, high = ax.get_ylim()
    if low > 0 and high / low < 10:
        ax.yaxis.set_major_formatter(ScalarFormatter(useOffset=False))
        ax.yaxis.set_minor_formatter(NullFormatter())


def _draw_box(
    ax: Any, x: float, width: float, y: np.ndarray, color: str, rng: np.random.Generator
) -> float:
    """A box at `x` (quartiles, whiskers 5th–95th percentile, median) and `y` as points.

    Returns:
        The median.
    """
    p5, q1, med, q3, p95 = np.percentile(y, [5, 25, 50, 75, 95])
    ax.add_patch(_box(x, width, q1, q3, color))
    ax.plot([x, x], [p5, q1], color=color, lw=1)
    ax.plot([x, x], [q3, p95], color=color, lw=1)
    ax.plot([x - width / 2, x + width / 2], [med, med], color="k", lw=1.4)
    jitter = x + (rng.random(y.size) - 0.5) * width * 0.75
    ax.scatter(jitter, y, s=3, color=color, alpha=0.35, lw=0)
    return float(med)


def _box(x: float, width: float, low: float, high: float, color: str) -> Any:
    from matplotlib.patches import Rectangle

    return Rectangle(
        (x - width / 2, low), width, high - low, facecolor=color, alpha=0.45, edgecolor=color
    )


def paired_ratios(
    episodes: pd.DataFrame, axis: str, metric: str
) -> list[tuple[str, str, np.ndarray]]:
    """Draw-by-draw ratios of `metric` between the levels of `axis` ("plant" or "sensing").

    Every combination meets the same draws, so an episode of one engine (or sensing) has a
    twin on the other that differs in nothing else. Returns `(level, controller, ratios)` for
    each level after the first (the reference) and each law.
    """
    ok = _ok(episodes)
    levels = list(dict.fromkeys(ok[axis]))
    if len(levels) < 2:
        return []
    others = [c for c in ("robot", "space", "plant", "sensing") if c != axis]
    keys = [*others, "controller", "draw"]
    ref = ok[ok[axis] == levels[0]].set_index(keys)[metric]
    out = []
    for level in levels[1:]:
        cur = ok[ok[axis] == level].set_index(keys)[metric]
        both = ref.to_frame("ref").join(cur.to_frame("cur"), how="inner")
        for ctrl in dict.fromkeys(ok["controller"]):
            pick = both.xs(ctrl, level="controller")
            ratio = (pick["cur"] / pick["ref"]).to_numpy(dtype=float)
            ratio = ratio[np.isfinite(ratio) & (ratio > 0)]
            if ratio.size:
                out.append((f"{level} ÷ {levels[0]}", str(ctrl), ratio))
    return out


def paired_figure(episodes: pd.DataFrame, metrics: Sequence[str] = ("rms", "chattering")) -> Figure:
    """Engines and sensing compared draw by draw: the ratio of each metric to its twin's.

    One row per compared axis (engine, sensing) that has two levels or more, one column per
    metric; per law a box of the ratios (quartiles, whiskers 5th–95th percentile) and every
    draw as a point. A ratio of 1 is no difference; the axis is logarithmic and its labels
    say the ratio.
    """
    rows = [(axis, m) for axis in _COMPARED for m in metrics if paired_ratios(episodes, axis, m)]
    axes_present = list(dict.fromkeys(a for a, _ in rows))
    fig = Figure(
        figsize=(4.4 * len(metrics) + 0.6, 2.9 * max(len(axes_present), 1) + 0.7),
        layout="constrained",
    )
    axes = fig.subplots(max(len(axes_present), 1), len(metrics), squeeze=False)
    rng = np.random.default_rng(0)
    ok = _ok(episodes)
    for r, axis in enumerate(axes_present):
        for c, metric in enumerate(metrics):
            ax = axes[r, c]
            data = paired_ratios(episodes, axis, metric)
            labels = []
            for i, (_, ctrl, ratio) in enumerate(data):
                med = _draw_box(ax, i, 0.6, ratio, f"C{i % 10}", rng)
                labels.append(f"{ctrl}\nmedian {med:.3g}")
            ax.axhline(1.0, color="k", lw=0.8, ls="--")
            ax.set_yscale("log")
            _plain_ticks(ax)
            ax.set_xticks(range(len(labels)), labels, fontsize=7.5)
            ax.set_xlim(-0.6, len(labels) - 0.4)
            ax.grid(True, axis="y", which="both", alpha=0.3)
            level = data[0][0] if data else ""
            ax.set_title(f"{METRICS.get(metric, metric)}: {level}, same draws", fontsize=9)
    if not axes_present:
        axes[0, 0].text(0.5, 0.5, "one engine and one sensing: nothing to compare", ha="center")
    fig.suptitle(f"draw by draw, {_window(ok)}; dashed: no difference", fontsize=9)
    return fig


def campaign_figures(episodes: pd.DataFrame, out_dir: str | Path) -> list[Path]:
    """Write `CAMPAIGN_FIGURES` and the paired comparison into `out_dir`.

    Args:
        episodes: the rows of `episodes.parquet` (columns `EPISODE_COLUMNS`).
        out_dir: the folder (created).

    Returns:
        The paths written (none when no episode ran to the end).
    """
    folder = Path(out_dir)
    folder.mkdir(parents=True, exist_ok=True)
    if not len(_ok(episodes)):
        return []
    written = []
    for name, (column, label, binned) in CAMPAIGN_FIGURES.items():
        if column not in episodes.columns:
            continue
        written.append(folder / name)
        metrics_against(episodes, column, label, binned).savefig(written[-1], dpi=100)
    if any(paired_ratios(episodes, axis, "rms") for axis in _COMPARED):
        written.append(folder / PAIRED_FIGURE)
        paired_figure(episodes).savefig(written[-1], dpi=100)
    return written
