"""The validation page (`smc-pin validate`): the targets, the findings, every cell by scenario.

Read from `validation.json`. Cells are grouped by what they carry: every text column that is
not the cell's own name (the scenario, the space) and the control period make a group, and
every numeric column is a metric drawn and tabled, so a new scenario or a new column (a
recovery time) appears on the page with no change here.
"""

from __future__ import annotations

import math
import shlex
from collections.abc import Sequence
from pathlib import Path
from typing import Any, ClassVar

from matplotlib.figure import Figure

from smc_pin.campaign.result import SUCCESS_LIMITS
from smc_pin.report.base import ReportKind, read_json
from smc_pin.report.page import ReportPage, Target, code, details, figure_html, fmt, table_html

__all__ = ["ValidationReport", "cell_groups", "metric_columns"]

#: what names a cell within its group (the rows of a group's figure and table)
_NAME = ("arm", "engine", "sensing", "controller")
#: columns that are neither a group nor a metric
_OTHER = frozenset({"status", "message", "unit", "wall_s"})
#: metrics drawn first, in this order, when present; any other numeric column follows
_FIRST = ("rms", "max", "chattering", "max_torque_rate", "rate_limit_share", "peak_torque")
WORST = 10


def metric_columns(cells: Sequence[dict[str, Any]]) -> list[str]:
    """The numeric columns of the cells (a metric each), the usual ones first."""
    found: dict[str, None] = {}
    for cell in cells:
        for k, v in cell.items():
            if k in _OTHER or k in _NAME or k == "control_dt":
                continue
            if isinstance(v, (int, float)) and not isinstance(v, bool):
                found[k] = None
    return [m for m in _FIRST if m in found] + [m for m in found if m not in _FIRST]


def _group_keys(cells: Sequence[dict[str, Any]]) -> list[str]:
    keys: dict[str, None] = {}
    for cell in cells:
        for k, v in cell.items():
            if k not in _NAME and k not in _OTHER and isinstance(v, str):
                keys[k] = None
    return [*keys, "control_dt"]


def cell_groups(
    cells: Sequence[dict[str, Any]],
) -> list[tuple[dict[str, Any], list[dict[str, Any]]]]:
    """The cells grouped by their text columns (scenario, space...) and control period."""
    keys = _group_keys(cells)
    groups: dict[tuple[Any, ...], list[dict[str, Any]]] = {}
    for cell in cells:
        groups.setdefault(tuple(cell.get(k) for k in keys), []).append(cell)
    return [(dict(zip(keys, g, strict=True)), rows) for g, rows in groups.items()]


def _title(group: dict[str, Any]) -> str:
    parts = [str(v) for k, v in group.items() if k != "control_dt" and v is not None]
    dt = group.get("control_dt")
    if dt:
        parts.append(f"{1.0 / float(dt):g} Hz")
    return " · ".join(parts)


def _dot_figure(rows: list[dict[str, Any]], metrics: list[str]) -> Figure:
    """One column per metric, one line per arm · engine · sensing, one colour per law."""
    labels = list(dict.fromkeys(" · ".join(str(r[k]) for k in _NAME[:3]) for r in rows))
    laws = list(dict.fromkeys(str(r["controller"]) for r in rows))
    fig = Figure(
        figsize=(min(2.6 * len(metrics), 15.0) + 1.8, 0.36 * len(labels) + 1.8),
        layout="constrained",
    )
    axes = fig.subplots(1, len(metrics), squeeze=False, sharey=True)[0]
    for ax, metric in zip(axes, metrics, strict=True):
        values = [r.get(metric) for r in rows]
        positive = [float(v) for v in values if isinstance(v, (int, float)) and v and v > 0]
        log = bool(positive) and max(positive) / min(positive) > 100
        for i, law in enumerate(laws):
            xs, ys = [], []
            for r in rows:
                v = r.get(metric)
                if r["controller"] != law or not isinstance(v, (int, float)) or math.isnan(v):
                    continue
                if log and v <= 0:
                    continue
                xs.append(float(v))
                ys.append(labels.index(" · ".join(str(r[k]) for k in _NAME[:3])))
            ax.plot(xs, ys, "o", ms=5, color=f"C{i % 10}", alpha=0.85, label=law)
        if log:
            ax.set_xscale("log")
        else:
            ax.ticklabel_format(axis="x", useOffset=False)
            if positive and max(positive) - min(positive) <= 1e-9 * max(positive):
                ax.set_xlim(0.9 * positive[0], 1.1 * positive[0])  # one value, centred
        unit = str(rows[0].get("unit", "")) if metric in ("rms", "max") else ""
        ax.set_title(f"{metric} [{unit}]" if unit else metric, fontsize=9)
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_yticks(range(len(labels)), labels, fontsize=8)
    axes[0].invert_yaxis()
    fig.legend(*axes[0].get_legend_handles_labels(), loc="outside lower center",
               ncols=min(len(laws), 5), fontsize=8)  # fmt: skip
    return fig


class ValidationReport(ReportKind):
    """A validation's folder (`smc-pin validate`): `validation.json`."""

    name: ClassVar[str] = "validation"
    files: ClassVar[tuple[str, ...]] = ("validation.json",)
    description: ClassVar[str] = "a validation (smc-pin validate): validation.json"

    def build(self, folder: Path) -> ReportPage:
        """The page of the validation in `folder`."""
        report: dict[str, Any] = read_json(folder / "validation.json")
        cells: list[dict[str, Any]] = list(report.get("cells", []))
        engines = sorted({str(c.get("engine")) for c in cells})
        arms = sorted({str(c.get("arm")) for c in cells})
        failed = sum(c.get("status") != "ok" for c in cells)
        page = ReportPage(
            self.name,
            "Validation: engines × sensing × arms × laws",
            f"{len(cells)} cells on {', '.join(engines)}; {report.get('machine', '')}",
            facts={
                "cells": len(cells),
                "not ok": failed,
                "engines": ", ".join(engines),
                "arms": len(arms),
                "quick": bool(report.get("quick")),
                "wall time [s]": report.get("elapsed_s"),
            },
        )
        for t in report.get("targets", []):
            page.targets.append(
                Target(
                    str(t["target"]),
                    t.get("measured"),
                    t.get("limit"),
                    t.get("unit", ""),
                    t.get("met"),
                )
            )
        findings = report.get("findings") or []
        if findings:
            page.section("Where a law loses", "the table's own findings").add(
                "<ul>" + "".join(f"<li>{fmt(f)}</li>" for f in findings) + "</ul>"
            )
        metrics = metric_columns(cells)
        for group, rows in cell_groups(cells):
            present = [m for m in metrics if any(isinstance(r.get(m), (int, float)) for r in rows)]
            sec = page.section(
                _title(group),
                f"{len(rows)} cells; each line an arm, engine and sensing, each colour a law",
            )
            if present:
                sec.add(figure_html(_dot_figure(rows, present), _title(group), dpi=90))
            header = [*_NAME, "status", *present]
            table = table_html(header, [[r.get(k) for k in header] for r in rows])
            sec.add(details(f"the {len(rows)} cells as a table", table))
        self._worst(page, folder, cells, bool(report.get("quick")))
        return page

    @staticmethod
    def _worst(page: ReportPage, folder: Path, cells: list[dict[str, Any]], quick: bool) -> None:
        def badness(c: dict[str, Any]) -> float:
            rms = c.get("rms")
            if c.get("status") != "ok" or not isinstance(rms, (int, float)) or math.isnan(rms):
                return math.inf
            return float(rms) / float(SUCCESS_LIMITS.get(str(c.get("unit")), 0.5))

        worst = sorted(cells, key=badness, reverse=True)[:WORST]
        rows = []
        for c in worst:
            replay = (
                f"smc-pin validate{' --quick' if quick else ''} --engines {c.get('engine')} "
                f"--arms {c.get('arm')} --out {shlex.quote(str(folder / 'replay'))}"
            )
            rows.append(
                (" · ".join(str(c.get(k)) for k in ("scenario", "space", *_NAME)),
                 c.get("status"), c.get("rms"), c.get("unit"), badness(c),
                 c.get("max_torque_rate"), code(replay))
            )  # fmt: skip
        page.section(
            f"The {len(rows)} worst cells",
            "by RMS over the success limit (0.5° or 1 mm); the command reruns every cell of "
            "that arm on that engine",
        ).add(
            table_html(
                (
                    "cell",
                    "status",
                    "RMS",
                    "unit",
                    "RMS / limit",
                    "max torque rate [N·m/s]",
                    "replay",
                ),
                rows,
                raw_columns=(6,),
            )
        )
