"""Figures of a tuning study, from its `study.json`: history, Pareto front, importances."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

__all__ = [
    "TUNING_FIGURES",
    "history_figure",
    "importances_figure",
    "pareto_figure",
    "tuning_figures",
]

TUNING_FIGURES = ("history.png", "pareto.png", "importances.png")


def _complete(data: dict[str, Any]) -> list[dict[str, Any]]:
    return [t for t in data["trials"] if t["state"] == "COMPLETE" and t["values"]]


def history_figure(data: dict[str, Any]) -> Figure | None:
    """Each trial's first objective (feasible filled, infeasible hollow), the best so far.

    Args:
        data: the content of `study.json`.

    Returns:
        The figure, or None without a complete trial.
    """
    trials = _complete(data)
    if not trials:
        return None
    fig = Figure(figsize=(7, 4), layout="constrained")
    ax = fig.subplots()
    n = np.array([t["number"] for t in trials])
    v = np.array([t["values"][0] for t in trials], dtype=float)
    ok = np.array([t["feasible"] for t in trials])
    ax.plot(n[ok], v[ok], "o", color="C0", label="feasible")
    ax.plot(n[~ok], np.minimum(v[~ok], np.nanmax(v[ok]) if ok.any() else 1.0), "o",
            mfc="none", color="C3", label="infeasible (clipped)")  # fmt: skip
    best = np.minimum.accumulate(np.where(ok, v, np.inf))
    ax.step(n, best, where="post", color="k", label="best feasible")
    auto = [t for t in trials if t.get("auto")]
    if auto:
        ax.axhline(auto[0]["values"][0], color="C2", lw=1, ls="--", label="auto (trial 0)")
    ax.set_yscale("log")
    ax.set_xlabel("trial")
    ax.set_ylabel(data["objective"][0])
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    return fig


def pareto_figure(data: dict[str, Any]) -> Figure | None:
    """Two objectives: every feasible trial, the front as squares (None for one objective)."""
    trials = _complete(data)
    if len(data["objective"]) != 2 or not trials:
        return None
    fig = Figure(figsize=(5, 4), layout="constrained")
    ax = fig.subplots()
    feas = [t for t in trials if t["feasible"]]
    front = set(data.get("pareto", []))
    for group, style in ((feas, "o"), ([t for t in feas if t["number"] in front], "s")):
        x = [t["values"][0] for t in group]
        y = [t["values"][1] for t in group]
        ax.plot(x, y, style, mfc="none" if style == "o" else None, label=None)
    ax.set_xlabel(data["objective"][0])
    ax.set_ylabel(data["objective"][1])
    ax.set_title("feasible trials; squares: the Pareto front")
    return fig


def importances_figure(data: dict[str, Any]) -> Figure | None:
    """The parameters' importances (fANOVA), when Optuna could compute them (else None)."""
    imp = data.get("importances") or {}
    if not imp:
        return None
    fig = Figure(figsize=(5, 3), layout="constrained")
    ax = fig.subplots()
    names = list(imp)
    ax.barh(names[::-1], [imp[k] for k in names][::-1])
    ax.set_xlabel(f"importance for {data['objective'][0]}")
    return fig


def tuning_figures(folder: str | Path) -> list[Path]:
    """Write the figures of `folder/study.json` beside it; returns the files written.

    `history.png` (`history_figure`), `pareto.png` (two objectives, `pareto_figure`),
    `importances.png` (`importances_figure`).
    """
    out = Path(folder)
    data: dict[str, Any] = json.loads((out / "study.json").read_text(encoding="utf-8"))
    written = []
    for name, draw in zip(
        TUNING_FIGURES, (history_figure, pareto_figure, importances_figure), strict=True
    ):
        fig = draw(data)
        if fig is not None:
            fig.savefig(out / name, dpi=110, bbox_inches="tight")
            written.append(out / name)
    return written
