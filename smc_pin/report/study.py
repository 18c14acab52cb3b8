"""The study page (`smc-pin tune`): the verdict, the held-out check, history and importances.

Read from `study.json` (and `best_gains.toml` when present). The page leads with the one
question a study answers, whether the pick beats `auto` on draws the study never saw, and
shows why: the candidates' training and held-out objectives side by side.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, ClassVar

from smc_pin.plots.tuning import history_figure, importances_figure, pareto_figure
from smc_pin.report.base import ReportKind, read_json
from smc_pin.report.page import ReportPage, Target, code, details, figure_html, table_html

__all__ = ["StudyReport"]

_SUMMARY = (
    ("p50_rms", "p50 RMS"),
    ("p95_rms", "p95 RMS"),
    ("max_rms", "max RMS"),
    ("trimmed_rms", "trimmed mean RMS"),
    ("chattering", "chattering [N·m/s]"),
    ("max_torque_rate", "max torque rate [N·m/s]"),
    ("saturation", "saturation"),
    ("failed", "failed"),
    ("episodes", "episodes"),
)


class StudyReport(ReportKind):
    """A tuning study's folder (`smc-pin tune`): `study.json`."""

    name: ClassVar[str] = "study"
    files: ClassVar[tuple[str, ...]] = ("study.json",)
    description: ClassVar[str] = "a tuning study (smc-pin tune): study.json"

    def build(self, folder: Path) -> ReportPage:
        """The page of the study in `folder`."""
        data: dict[str, Any] = read_json(folder / "study.json")
        objective = list(data.get("objective", ["?"]))
        page = ReportPage(
            self.name,
            f"Tuning study {data.get('name', '?')}",
            f"objective {' and '.join(objective)}; {data.get('verdict', '')}",
            facts={
                "trials": data.get("complete"),
                "feasible": data.get("feasible"),
                "episodes per trial": data.get("episodes_per_trial"),
                "picked": "auto (kept)" if data.get("kept_auto") else data.get("best_number"),
                "wall time [s]": data.get("wall_s"),
                "workers": data.get("workers"),
            },
        )
        held = data.get("held_out") or {}
        first = objective[0]
        auto_value = (held.get("auto") or {}).get(first)
        picked = [
            c for c in data.get("candidates", []) if c.get("number") == data.get("best_number")
        ]
        page.targets.append(
            Target(
                f"the pick beats auto on the held-out draws ({first})",
                picked[0].get("held_out") if picked and not data.get("kept_auto") else None,
                auto_value,
                "",
                None if not data.get("candidates") else not data.get("kept_auto"),
            )
        )
        self._held_out(page, data)
        sec = page.section(
            "History",
            "each trial's objective (filled: feasible; hollow: infeasible), the best feasible "
            "so far, and auto",
        )
        for fig, alt in ((history_figure(data), "history"), (pareto_figure(data), "Pareto")):
            if fig is not None:
                sec.add(figure_html(fig, alt, svg=True))
        imp = importances_figure(data)
        if imp is not None:
            page.section(
                "Parameter importances",
                f"fANOVA importances of the factors for {first} (Optuna), over the complete trials",
            ).add(figure_html(imp, "importances", svg=True))
        self._best(page, folder, data)
        self._trials(page, data)
        return page

    @staticmethod
    def _held_out(page: ReportPage, data: dict[str, Any]) -> None:
        rows = []
        for draws, key in (("training", "train"), ("held out", "held_out")):
            for gains, s in (data.get(key) or {}).items():
                rows.append((draws, gains, *(s.get(k) for k, _ in _SUMMARY)))
        sec = page.section(
            "The held-out check",
            f"the pick and auto on the training draws and on {data.get('held_out_seed', '?')}-"
            "seeded draws the study never saw; a pick is kept only if it beats auto there",
        )
        sec.text(str(data.get("verdict", "")))
        if rows:
            sec.add(table_html(("draws", "gains", *(label for _, label in _SUMMARY)), rows))
        cands = data.get("candidates") or []
        if cands:
            sec.add(
                table_html(
                    (
                        "trial",
                        "training objective",
                        "held-out objective",
                        "held-out p95 RMS",
                        "feasible held out",
                        "beats auto",
                    ),
                    [
                        (
                            c["number"],
                            c.get("train"),
                            c.get("held_out"),
                            c.get("p95_rms"),
                            c.get("feasible"),
                            c.get("beats_auto"),
                        )
                        for c in cands
                    ],
                )
            )

    @staticmethod
    def _best(page: ReportPage, folder: Path, data: dict[str, Any]) -> None:
        best = data.get("best") or {}
        ranges = data.get("ranges") or {}
        if not best:
            return
        sec = page.section("The gains kept", "factors of auto's gains, and the range searched")
        sec.add(
            table_html(
                ("factor", "kept", "searched from", "to"),
                [(k, v, *(ranges.get(k) or (None, None))) for k, v in best.items()],
            )
        )
        if (folder / "best_gains.toml").is_file():
            sec.add(
                f"<p>{code('best_gains.toml')} beside this page: "
                f"{code('JointSMC.from_gains(robot, path)')} builds the controller.</p>"
            )

    @staticmethod
    def _trials(page: ReportPage, data: dict[str, Any]) -> None:
        trials = data.get("trials") or []
        names = list(data.get("ranges") or {})
        rows = []
        for t in trials:
            values = t.get("values") or []
            params = t.get("params") or {}
            rows.append(
                (t["number"], t["state"], values[0] if values else None, t.get("feasible"),
                 *(params.get(n) for n in names), t.get("error") or "")
            )  # fmt: skip
        header = ("trial", "state", data["objective"][0], "feasible", *names, "error")
        page.section("Every trial", "click a column to sort").add(
            details(f"the {len(rows)} trials", table_html(header, rows))
        )
