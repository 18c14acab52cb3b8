"""Figures of joint-space runs: tracking errors, sliding variables, torques, bound estimates.

Figures are drawn on `matplotlib.figure.Figure` objects (no pyplot state, no display needed).
Long runs are drawn through `envelope`: a line of 100,000 chattering samples costs Agg as much
as all the rest of a figure, and at a figure's width its pixels are those of the first, lowest,
highest and last samples of each of a few thousand time bins.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from smc_pin.simulation import SimulationResult

__all__ = [
    "PAPER_FIGURES",
    "envelope",
    "paper_figures",
    "plot_comparison",
    "plot_joint_signal",
    "plot_run",
]

ENVELOPE_BINS = 2000
"""Time bins a drawn line keeps four samples of (far more than a figure's pixel columns)."""

_SIGNALS = {
    "q_error": ("tracking error", "deg", True),
    "s": ("sliding variable", "rad/s", False),
    "u": ("torque", "N·m", False),
}

# paper figure number -> (case, signal, joint index, title)
PAPER_FIGURES: dict[int, tuple[str, str, int, str]] = {
    2: ("nominal", "q_error", 0, "Fig. 2: tracking error of joint one"),
    3: ("nominal", "q_error", 1, "Fig. 3: tracking error of joint two"),
    4: ("nominal", "s", 0, "Fig. 4: sliding surface s1"),
    5: ("nominal", "s", 1, "Fig. 5: sliding surface s2"),
    6: ("nominal", "u", 0, "Fig. 6: torque at joint one"),
    7: ("nominal", "u", 1, "Fig. 7: torque at joint two"),
    8: ("load", "q_error", 0, "Fig. 8: tracking error of joint one with load"),
    9: ("load", "q_error", 1, "Fig. 9: tracking error of joint two with load"),
    10: ("boundary", "q_error", 0, "Fig. 10: tracking error of joint one with boundary layer"),
    11: ("boundary", "q_error", 1, "Fig. 11: tracking error of joint two with boundary layer"),
    12: ("boundary", "s", 0, "Fig. 12: sliding variable s1 (boundary layer)"),
    13: ("boundary", "s", 1, "Fig. 13: sliding variable s2 (boundary layer)"),
    14: ("boundary", "u", 0, "Fig. 14: torque at joint one with boundary layer"),
    15: ("boundary", "u", 1, "Fig. 15: torque at joint two with boundary layer"),
}


def envelope(
    t: np.ndarray, y: np.ndarray, bins: int = ENVELOPE_BINS
) -> tuple[np.ndarray, np.ndarray]:
    """The samples of `y (N,)` over `t (N,)` a line drawn at a figure's width shows.

    Per bin of `N // bins` consecutive samples: the first, the lowest, the highest and the
    last, in time order (and every sample after the last whole bin). Shorter series, under
    four samples a bin, come back whole.
    """
    n = len(t)
    width = n // bins
    if width < 4:
        return t, y
    whole = bins * width
    rows = y[:whole].reshape(bins, width)
    first = np.arange(bins) * width
    kept = np.concatenate(
        [
            first,
            first + np.argmin(rows, axis=1),
            first + np.argmax(rows, axis=1),
            first + width - 1,
            np.arange(whole, n),
        ]
    )
    kept = np.unique(kept)  # sorted: time order
    return t[kept], y[kept]


def _series(result: SimulationResult, signal: str) -> tuple[np.ndarray, str, str]:
    if signal not in _SIGNALS:
        raise ValueError(f"signal must be one of {sorted(_SIGNALS)}, got {signal!r}")
    label, unit, degrees = _SIGNALS[signal]
    data = np.asarray(getattr(result, signal))
    return (np.degrees(data) if degrees else data), label, unit


def plot_joint_signal(
    result: SimulationResult,
    signal: str,
    joint: int,
    path: str | Path,
    title: str,
    *,
    inset_after: float | None = 5.0,
) -> Path:
    """One signal of one joint over time, written as a PNG.

    Args:
        result: the run.
        signal: `"q_error"` (in degrees), `"s"` or `"u"`.
        joint: the velocity index of the joint.
        path: the PNG to write.
        title: the figure title.
        inset_after: also draw the part after this time [s] at its own scale (None: no inset).
    """
    data, label, unit = _series(result, signal)
    fig = Figure(figsize=(6.4, 3.6))
    # fixed margins: a constrained layout costs as much again as the drawing itself
    fig.subplots_adjust(left=0.12, right=0.97, bottom=0.14, top=0.91)
    ax = fig.add_subplot()
    ax.plot(*envelope(result.t, data[:, joint]), lw=0.8)
    ax.set(xlabel="t [s]", ylabel=f"{label} [{unit}]", title=title)
    ax.grid(alpha=0.3)
    if inset_after is not None and result.t[-1] > inset_after:
        mask = result.t >= inset_after
        inset = ax.inset_axes((0.55, 0.5, 0.42, 0.42))
        inset.plot(*envelope(result.t[mask], data[mask, joint]), lw=0.6, color="C1")
        inset.set_title(f"t ≥ {inset_after:g} s", fontsize=7)
        inset.tick_params(labelsize=6)
        inset.grid(alpha=0.3)
    out = Path(path)
    fig.savefig(out, dpi=110)
    return out


def paper_figures(results: Mapping[str, SimulationResult], out_dir: str | Path) -> list[Path]:
    """The paper's Figs. 2–15 from the runs of its cases, and a robust-vs-plain comparison.

    Args:
        results: runs by case name (`nominal`, `load`, `boundary`, `robust`, `plain_friction`);
            figures of missing cases are skipped.
        out_dir: folder for `fig_NN_*.png` and `fig_robust_vs_plain.png`.

    Returns:
        The files written.
    """
    folder = Path(out_dir)
    written = []
    for number, (case, signal, joint, title) in PAPER_FIGURES.items():
        if case in results:
            name = f"fig_{number:02d}_{case}_{signal}_joint{joint + 1}.png"
            written.append(plot_joint_signal(results[case], signal, joint, folder / name, title))
    if "robust" in results and "plain_friction" in results:
        written.append(
            plot_comparison(
                {
                    "robust (17)-(21)": results["robust"],
                    "plain (8)-(10)": results["plain_friction"],
                },
                folder / "fig_robust_vs_plain.png",
                "Friction and disturbance: robust vs plain law",
            )
        )
    return written


def plot_comparison(runs: Mapping[str, SimulationResult], path: str | Path, title: str) -> Path:
    """Tracking errors [deg] of several runs, one panel per joint."""
    first = next(iter(runs.values()))
    nv = first.q_error.shape[1]
    fig = Figure(figsize=(6.4, 2.4 * nv), layout="constrained")
    axes = fig.subplots(nv, 1, sharex=True, squeeze=False)[:, 0]
    for label, run in runs.items():
        for j, ax in enumerate(axes):
            ax.plot(*envelope(run.t, np.degrees(run.q_error[:, j])), lw=0.8, label=label)
    for j, ax in enumerate(axes):
        ax.set(ylabel=f"joint {j + 1} error [deg]")
        ax.grid(alpha=0.3)
        tail = first.t >= 0.3 * first.t[-1]
        span = max(float(np.max(np.abs(np.degrees(r.q_error[tail, j])))) for r in runs.values())
        ax.set_ylim(-1.5 * span - 1e-6, 1.5 * span + 1e-6)
    axes[0].set_title(title)
    axes[0].legend(fontsize=8)
    axes[-1].set_xlabel("t [s]")
    out = Path(path)
    fig.savefig(out, dpi=110)
    return out


def plot_run(
    result: SimulationResult,
    out_dir: str | Path,
    prefix: str = "run",
    joint_names: Sequence[str] | None = None,
) -> list[Path]:
    """Three figures of any joint-space run: tracking errors, torques, bound estimates.

    Args:
        result: the run.
        out_dir: the folder to write `<prefix>_errors.png`, `<prefix>_torques.png` and
            `<prefix>_eta.png` into.
        prefix: file name prefix.
        joint_names: legend labels (default `joint 1`, ...).
    """
    folder = Path(out_dir)
    nv = result.q_error.shape[1]
    names = list(joint_names) if joint_names is not None else [f"joint {j + 1}" for j in range(nv)]
    written = []
    for signal, suffix in (("q_error", "errors"), ("u", "torques")):
        data, label, unit = _series(result, signal)
        fig = Figure(figsize=(7.0, 4.0), layout="constrained")
        ax = fig.add_subplot()
        for j in range(nv):
            ax.plot(*envelope(result.t, data[:, j]), lw=0.8, label=names[j])
        ax.set(xlabel="t [s]", ylabel=f"{label} [{unit}]", title=f"{prefix}: {label}")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, ncol=2)
        written.append(folder / f"{prefix}_{suffix}.png")
        fig.savefig(written[-1], dpi=110)
    if result.eta.size:
        fig = Figure(figsize=(7.0, 4.0), layout="constrained")
        ax = fig.add_subplot()
        ax.plot(result.t, result.eta, lw=0.6)
        ax.set(xlabel="t [s]", ylabel="η̂", title=f"{prefix}: bound estimates", yscale="symlog")
        ax.grid(alpha=0.3)
        written.append(folder / f"{prefix}_eta.png")
        fig.savefig(written[-1], dpi=110)
    return written
