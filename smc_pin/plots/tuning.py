"""Figures of a tuning study, from its `study.json`: history, Pareto front, importances."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

__all__ = ["TUNING_FIGURES", "tuning_figures"]

TUNING_FIGURES = ("history.png", "pareto.png", "importances.png")


def tuning_figures(folder: str | Path) -> list[Path]:
    """Write the figures of `folder/study.json` beside it; returns the files written.

    `history.png`: each trial's first objective (feasible filled, infeasible hollow) and the
    best feasible so far; `pareto.png` (two objectives): every feasible trial and the front;
    `importances.png`: the parameters' importances (fANOVA), when Optuna could compute them.
    """
    out = Path(folder)
    data: dict[str, Any] = json.loads((out / "study.json").read_text(encoding="utf-8"))
    trials = [t for t in data["trials"] if t["state"] == "COMPLETE" and t["values"]]
    written = []
    if trials:
        fig = Figure(figsize=(7, 4))
        ax = fig.subplots()
        n = np.array([t["number"] for t in trials])
        v = np.array([t["values"][0] for t in trials], dtype=float)
        ok = np.array([t["feasible"] for t in trials])
        ax.plot(n[ok], v[ok], "o", color="C0", label="feasible")
        ax.plot(n[~ok], np.minimum(v[~ok], np.nanmax(v[ok]) if ok.any() else 1.0), "o",
                mfc="none", color="C3", label="infeasible (clipped)")  # fmt: skip
        best = np.minimum.accumulate(np.where(ok, v, np.inf))
        ax.step(n, best, where="post", color="k", label="best feasible")
        ax.set_yscale("log")
        ax.set_xlabel("trial")
        ax.set_ylabel(data["objective"][0])
        ax.legend()
        fig.savefig(out / "history.png", dpi=110, bbox_inches="tight")
        written.append(out / "history.png")
    if len(data["objective"]) == 2 and trials:
        fig = Figure(figsize=(5, 4))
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
        fig.savefig(out / "pareto.png", dpi=110, bbox_inches="tight")
        written.append(out / "pareto.png")
    imp = data.get("importances") or {}
    if imp:
        fig = Figure(figsize=(5, 3))
        ax = fig.subplots()
        names = list(imp)
        ax.barh(names[::-1], [imp[k] for k in names][::-1])
        ax.set_xlabel(f"importance for {data['objective'][0]}")
        fig.savefig(out / "importances.png", dpi=110, bbox_inches="tight")
        written.append(out / "importances.png")
    return written
