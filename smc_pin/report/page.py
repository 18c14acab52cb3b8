"""`ReportPage`: one self-contained HTML page of facts, targets, sections, tables and figures.

Everything a page shows is inside its one file: the style sheet, a few lines of script that
sort a table when its header is clicked, and the figures, drawn by matplotlib and written
inline as SVG (few elements: bars, short curves) or as PNG data URIs (dense scatters and long
time series, whose SVG would be megabytes). A page asks for nothing over the network.
"""

from __future__ import annotations

import base64
import html
import io
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

from matplotlib.figure import Figure

__all__ = [
    "REPORT_NAME",
    "ReportPage",
    "Section",
    "Target",
    "badge",
    "code",
    "details",
    "figure_html",
    "fmt",
    "image_html",
    "table_html",
]

#: the file a report is written to, in the folder it describes
REPORT_NAME = "report.html"


class Target(NamedTuple):
    """One line of a page's summary: a target, what was measured, and whether it holds.

    Attributes:
        name: what is asked, in words ("worst-joint RMS ≤ 0.5°").
        value: the measured figure, or None when nothing was measured.
        limit: the bound, or None for a yes/no target.
        unit: the unit of `value` and `limit` ("deg", "mm", "N·m/s"; "" for none).
        met: whether it holds; None when it could not be judged.
    """

    name: str
    value: float | str | None
    limit: float | str | None
    unit: str
    met: bool | None


@dataclass
class Section:
    """A titled part of a page: paragraphs, tables and figures, as HTML, in order.

    Attributes:
        title: the heading.
        blocks: the section's body, each an HTML fragment (see `table_html`, `figure_html`).
        note: a paragraph of plain text under the heading (escaped).
    """

    title: str
    blocks: list[str] = field(default_factory=list)
    note: str = ""

    def add(self, block: str) -> Section:
        """Append an HTML fragment; returns the section."""
        self.blocks.append(block)
        return self

    def text(self, paragraph: str) -> Section:
        """Append a paragraph of plain text (escaped); returns the section."""
        self.blocks.append(f"<p>{html.escape(paragraph)}</p>")
        return self


def fmt(x: Any, digits: int = 3) -> str:
    """A cell's text: numbers to `digits` significant digits, None and NaN as "—"."""
    if x is None:
        return "—"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, int):
        return f"{x:,}" if abs(x) >= 10_000 else str(x)
    if isinstance(x, float):
        if math.isnan(x):
            return "—"
        if math.isinf(x):
            return "∞" if x > 0 else "−∞"
        if x == 0:
            return "0"
        if abs(x) >= 1e9 or abs(x) < 1e-3:
            return f"{x:.{digits}g}"
        if abs(x) >= 10 ** (digits - 1) * 10 or "e" in f"{x:.{digits}g}":
            return f"{x:,.0f}"
        return f"{x:.{digits}g}"
    return str(x)


def _escape(x: Any) -> str:
    return html.escape(fmt(x))


def table_html(
    header: Sequence[str],
    rows: Iterable[Sequence[Any]],
    *,
    sortable: bool = True,
    raw_columns: Iterable[int] = (),
    row_classes: Sequence[str] | None = None,
    compact: bool = False,
) -> str:
    """A table; numbers go through `fmt` and are right-aligned.

    Args:
        header: the column titles.
        rows: the cells, one sequence per row.
        sortable: a click on a header sorts by that column (numbers by value).
        raw_columns: columns whose cells are HTML already (badges, code, links).
        row_classes: a CSS class per row ("missed", "met"), or None.
        compact: a key-value table: numbers left-aligned beside their keys.
    """
    raw = set(raw_columns)
    head = "".join(f"<th>{html.escape(h)}</th>" for h in header)
    body = []
    for i, row in enumerate(rows):
        cells = []
        for j, value in enumerate(row):
            if j in raw:
                cells.append(f"<td>{value}</td>")
            elif isinstance(value, (int, float)) and not isinstance(value, bool):
                sort = "" if isinstance(value, float) and math.isnan(value) else f"{value!r}"
                cells.append(f'<td class="num" data-v="{sort}">{_escape(value)}</td>')
            else:
                cells.append(f"<td>{_escape(value)}</td>")
        css = f' class="{row_classes[i]}"' if row_classes and row_classes[i] else ""
        body.append(f"<tr{css}>{''.join(cells)}</tr>")
    names = " ".join(n for n, on in (("sortable", sortable), ("kv", compact)) if on)
    cls = f' class="{names}"' if names else ""
    return (
        f'<div class="scroll"><table{cls}><thead><tr>{head}</tr></thead>'
        f"<tbody>{''.join(body)}</tbody></table></div>"
    )


def figure_html(fig: Figure, alt: str, *, svg: bool = False, dpi: int = 100) -> str:
    """`fig` inline: an `<svg>` element, or an `<img>` of a PNG data URI.

    SVG keeps text and thin lines sharp at any zoom and is small for a few hundred elements;
    a scatter of a thousand points or a 6,000-sample curve is smaller as a PNG.

    Args:
        fig: the figure (not shown, not kept).
        alt: what it shows, for readers without images.
        svg: write SVG (text as text, not paths) instead of PNG.
        dpi: the PNG's resolution [dots per inch].
    """
    import matplotlib

    buffer = io.BytesIO()
    if svg:
        with matplotlib.rc_context({"svg.fonttype": "none", "svg.hashsalt": "smc_pin"}):
            fig.savefig(buffer, format="svg", metadata={"Date": None})
        text = buffer.getvalue().decode("utf-8")
        text = text[text.index("<svg") :]
        return f'<figure role="img" aria-label="{html.escape(alt)}">{text}</figure>'
    fig.savefig(buffer, format="png", dpi=dpi, metadata={"Software": None})
    return _img(buffer.getvalue(), alt)


def _img(png: bytes, alt: str) -> str:
    data = base64.b64encode(png).decode("ascii")
    return f'<figure><img alt="{html.escape(alt)}" src="data:image/png;base64,{data}"></figure>'


def image_html(path: str | Path, alt: str) -> str:
    """A PNG file on disk, inline as a data URI (the page does not depend on the file)."""
    return _img(Path(path).read_bytes(), alt)


def badge(met: bool | None) -> str:
    """The met / missed / not judged badge of a target."""
    if met is None:
        return '<span class="badge none">not judged</span>'
    return (
        '<span class="badge met">met</span>' if met else '<span class="badge missed">missed</span>'
    )


def details(summary: str, block: str) -> str:
    """`block` folded under a line of text the reader clicks to open (a long table)."""
    return f"<details><summary>{html.escape(summary)}</summary>{block}</details>"


def code(text: str) -> str:
    """Inline code (escaped)."""
    return f"<code>{html.escape(text)}</code>"


_STYLE = """
:root { --ink: #1d2330; --muted: #5b6475; --line: #d9dde5; --met: #1a7f37; --missed: #c62828;
  --bg: #f6f7f9; }
* { box-sizing: border-box; }
body { margin: 0; font: 15px/1.45 system-ui, -apple-system, "Segoe UI", sans-serif;
  color: var(--ink); background: var(--bg); }
header { background: #20283a; color: #fff; padding: 18px 28px 14px; }
header h1 { margin: 0 0 4px; font-size: 22px; font-weight: 600; }
header p { margin: 0; color: #c9d1e0; }
main { max-width: 1180px; margin: 0 auto; padding: 8px 28px 40px; }
section { background: #fff; border: 1px solid var(--line); border-radius: 8px;
  padding: 6px 20px 14px; margin: 16px 0; }
h2 { font-size: 18px; margin: 12px 0 8px; }
p { margin: 6px 0 10px; }
.scroll { overflow-x: auto; }
table { border-collapse: collapse; margin: 6px 0 12px; font-size: 13.5px; }
th, td { padding: 4px 10px; border-bottom: 1px solid var(--line); text-align: left;
  vertical-align: top; }
th { background: #eef0f4; font-weight: 600; white-space: nowrap; }
table.sortable th { cursor: pointer; }
td.num { text-align: right; font-variant-numeric: tabular-nums; white-space: nowrap; }
tr.missed td { background: #fdf0f0; }
table.kv td.num { text-align: left; }
.badge { display: inline-block; padding: 0 8px; border-radius: 10px; font-size: 12.5px;
  font-weight: 600; color: #fff; }
.badge.met { background: var(--met); } .badge.missed { background: var(--missed); }
.badge.none { background: #8a93a5; }
.cards { display: flex; flex-wrap: wrap; gap: 10px; margin: 12px 0 4px; }
.card { background: #fff; border: 1px solid var(--line); border-radius: 8px; padding: 8px 14px;
  min-width: 140px; }
.card b { display: block; font-size: 20px; }
.card span { color: var(--muted); font-size: 12.5px; }
figure { margin: 8px 0 14px; }
figure img, figure svg { max-width: 100%; height: auto; display: block; }
code { font: 12.5px ui-monospace, "DejaVu Sans Mono", monospace; background: #eef0f4;
  padding: 1px 4px; border-radius: 3px; word-break: break-all; }
.muted { color: var(--muted); font-size: 13px; }
details { margin: 6px 0 12px; } summary { cursor: pointer; color: #2a5db0; }
footer { color: var(--muted); font-size: 12.5px; text-align: center; padding: 10px; }
"""

# sorts a table.sortable by the clicked column: numbers (data-v) by value, text by text
_SCRIPT = """
document.querySelectorAll("table.sortable th").forEach(function (th, _, all) {
  th.addEventListener("click", function () {
    var table = th.closest("table"), body = table.tBodies[0];
    var col = Array.prototype.indexOf.call(th.parentNode.children, th);
    var up = th.dataset.dir !== "up"; th.dataset.dir = up ? "up" : "down";
    var key = function (tr) {
      var td = tr.children[col]; if (!td) { return ""; }
      var v = td.getAttribute("data-v");
      return v === null ? td.textContent : (v === "" ? Infinity : parseFloat(v));
    };
    Array.prototype.slice.call(body.rows).sort(function (a, b) {
      var x = key(a), y = key(b);
      var numbers = typeof x === "number" && typeof y === "number";
      var c = numbers ? x - y : String(x).localeCompare(String(y));
      return up ? c : -c;
    }).forEach(function (tr) { body.appendChild(tr); });
  });
});
"""


@dataclass
class ReportPage:
    """A report page: a title, conditions, targets met or missed, and sections.

    Attributes:
        kind: the page kind's name (`ReportKind.name`).
        title: the page's heading.
        subtitle: a line under it (what ran, where).
        facts: the conditions of the run (robot, engine, duration...), shown as cards.
        targets: the summary of targets, shown first, met or missed.
        sections: the rest of the page, in order.
    """

    kind: str
    title: str
    subtitle: str = ""
    facts: Mapping[str, Any] = field(default_factory=dict)
    targets: list[Target] = field(default_factory=list)
    sections: list[Section] = field(default_factory=list)

    def section(self, title: str, note: str = "") -> Section:
        """A new section, appended to the page."""
        sec = Section(title, note=note)
        self.sections.append(sec)
        return sec

    def targets_html(self) -> str:
        """The summary table of the targets (empty without targets)."""
        if not self.targets:
            return ""
        rows = [
            (t.name, t.value, t.limit, t.unit, badge(t.met))
            for t in sorted(self.targets, key=lambda t: t.met is not False)
        ]
        classes = ["missed" if t.met is False else "" for t in sorted(
            self.targets, key=lambda t: t.met is not False)]  # fmt: skip
        met = sum(t.met is True for t in self.targets)
        judged = sum(t.met is not None for t in self.targets)
        head = f"<p><b>{met} of {judged}</b> targets met" + (
            f" ({len(self.targets) - judged} not judged)" if judged < len(self.targets) else ""
        )
        return head + "</p>" + table_html(
            ("target", "measured", "limit", "unit", ""), rows, raw_columns=(4,),
            row_classes=classes,
        )  # fmt: skip

    def html(self) -> str:
        """The whole page, one self-contained HTML document."""
        cards = "".join(
            f"<div class='card'><b>{_escape(v)}</b><span>{html.escape(k)}</span></div>"
            for k, v in self.facts.items()
        )
        parts = [
            "<!DOCTYPE html>",
            '<html lang="en"><head><meta charset="utf-8">',
            '<meta name="viewport" content="width=device-width, initial-scale=1">',
            f"<title>{html.escape(self.title)}</title><style>{_STYLE}</style></head><body>",
            f"<header><h1>{html.escape(self.title)}</h1>",
            f"<p>{html.escape(self.subtitle)}</p></header><main>",
        ]
        if cards:
            parts.append(f'<div class="cards">{cards}</div>')
        if self.targets:
            parts.append(f'<section id="targets"><h2>Targets</h2>{self.targets_html()}</section>')
        for i, sec in enumerate(self.sections):
            note = f"<p class='muted'>{html.escape(sec.note)}</p>" if sec.note else ""
            parts.append(
                f'<section id="s{i}"><h2>{html.escape(sec.title)}</h2>{note}'
                + "".join(sec.blocks)
                + "</section>"
            )
        parts.append(
            f"</main><footer>smc_pin report ({html.escape(self.kind)}): one file, no server, "
            f"no network.</footer><script>{_SCRIPT}</script></body></html>"
        )
        return "\n".join(parts) + "\n"

    def write(self, path: str | Path) -> Path:
        """Write the page to `path`; returns it."""
        out = Path(path)
        out.write_text(self.html(), encoding="utf-8")
        return out
