"""The identification page (`smc-pin identify`): targets, conditioning, held-out errors, payload.

Read from `identification.json` and the PNG figures beside it (the residuals per joint). The
file's shape (docs/report.md):

    {"method": str, "condition_number": float,
     "held_out": {"joints": [str], "rms_error": [float], "unit": "N·m", ...},
     "payload": {"mass_kg": float, "mass_std_kg": float, ...},
     "targets": [{"name": str, "value": float, "limit": float, "unit": str, "met": bool}],
     ...}

Anything else the file holds is shown too: numbers and text as facts, a list per joint as a
column of the per-joint table, a table of numbers as a table. The page never needs to know a
key in advance except `targets`.
"""

from __future__ import annotations

import html
from pathlib import Path
from typing import Any, ClassVar

from smc_pin.report.base import ReportKind, read_json
from smc_pin.report.page import ReportPage, Target, image_html, table_html

__all__ = ["IdentificationReport"]


def _scalar(v: Any) -> bool:
    return v is None or isinstance(v, (int, float, str, bool))


class IdentificationReport(ReportKind):
    """An identification's folder (`smc-pin identify`): `identification.json`."""

    name: ClassVar[str] = "identification"
    files: ClassVar[tuple[str, ...]] = ("identification.json",)
    description: ClassVar[str] = "an identification (smc-pin identify): identification.json"

    def build(self, folder: Path) -> ReportPage:
        """The page of the identification in `folder`."""
        data: dict[str, Any] = read_json(folder / "identification.json")
        scalars = {k: v for k, v in data.items() if _scalar(v) and k != "targets"}
        page = ReportPage(
            self.name,
            f"Identification: {data.get('robot', folder.name)}",
            f"method {data.get('method', '?')}",
            facts={k.replace("_", " "): v for k, v in scalars.items()},
        )
        for t in data.get("targets", []):
            page.targets.append(
                Target(
                    str(t.get("name")),
                    t.get("value"),
                    t.get("limit"),
                    str(t.get("unit", "")),
                    t.get("met"),
                )
            )
        for key, value in data.items():
            if key == "targets" or _scalar(value):
                continue
            title = key.replace("_", " ")
            if isinstance(value, dict):
                self._mapping(page, title, value)
            elif isinstance(value, list) and value and all(isinstance(r, dict) for r in value):
                header = list(dict.fromkeys(k for r in value for k in r))
                page.section(title).add(table_html(header, [[r.get(h) for h in header]
                                                            for r in value]))  # fmt: skip
            elif isinstance(value, list):
                page.section(title).add(table_html(("", title), list(enumerate(value))))
        figures = sorted(folder.glob("*.png"))
        if figures:
            sec = page.section("Figures", "the residuals per joint, measured against predicted")
            for png in figures:
                sec.add(f"<p class='muted'>{html.escape(png.name)}</p>" + image_html(png, png.stem))
        return page

    @staticmethod
    def _mapping(page: ReportPage, title: str, value: dict[str, Any]) -> None:
        """A dict: its scalars as one table, its equal-length lists as columns of another."""
        sec = page.section(title)
        scalars = [(k, v) for k, v in value.items() if _scalar(v)]
        if scalars:
            sec.add(table_html(("", "value"), scalars, sortable=False, compact=True))
        lists = {k: v for k, v in value.items() if isinstance(v, list)}
        lengths = {len(v) for v in lists.values()}
        if len(lengths) == 1:
            header = list(lists)
            n = lengths.pop()
            sec.add(table_html(header, [[lists[h][i] for h in header] for i in range(n)]))
        else:
            for k, v in lists.items():
                sec.add(table_html(("", k), list(enumerate(v))))
        for k, v in value.items():
            if isinstance(v, dict):
                sec.add(f"<p><b>{html.escape(str(k))}</b></p>")
                sec.add(table_html(("", "value"), [(a, b) for a, b in v.items() if _scalar(b)]))
