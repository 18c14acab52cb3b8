"""Every figure docs/*.md quotes from a results table is that table's, to the digits shown.

How the docs mark a quoted figure: `<!-- quote: FILE PATH -->NUMBER`, an HTML comment (not
rendered) right before the number. FILE is a JSON file under docs/ (docs/validation.json,
docs/campaign_panda-1000/summary.json, docs/tuning_xarm7_study.json...); PATH walks into it
by keys separated by dots, and `name[key=value,...]` picks the one element of the list
`name` whose keys have those values (numbers compared as numbers). The number shown must be
the value rounded to as many significant digits as it is written with (thousands commas
allowed). When a table is regenerated, this test says which sentence no longer matches it,
as tests/test_headline.py does for the README.
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import pytest

DOCS = Path(__file__).resolve().parent.parent / "docs"
NUMBER = r"-?(?:\d{1,3}(?:,\d{3})+|\d+)(?:\.\d+)?"
QUOTE = re.compile(rf"<!--\s*quote:\s*(\S+)\s+(.+?)\s*-->\s*({NUMBER})")
STEP = re.compile(r"([^.\[]+)(?:\[([^\]]*)\])?")


def _matches(item: dict[str, Any], conditions: str) -> bool:
    for condition in conditions.split(","):
        key, _, want = condition.partition("=")
        have = item.get(key.strip())
        try:
            if float(want) != float(have):
                return False
        except (TypeError, ValueError):
            if str(have) != want.strip():
                return False
    return True


def resolve(data: Any, path: str) -> Any:
    """The value at `path` (see the module's docstring) in `data`."""
    parts = re.findall(r"[^.\[]+(?:\[[^\]]*\])?", path)
    for part in parts:
        step = STEP.fullmatch(part)
        assert step is not None, f"cannot read {part!r} of {path!r}"
        name, conditions = step.group(1), step.group(2)
        data = data[name]
        if conditions is not None:
            found = [item for item in data if _matches(item, conditions)]
            assert len(found) == 1, f"{path!r}: {len(found)} items match [{conditions}]"
            data = found[0]
    return data


def quotes() -> list[tuple[str, str, str, str]]:
    """(doc, file, path, shown) of every marked figure in docs/*.md."""
    out = []
    for doc in sorted(DOCS.glob("*.md")):
        for file, path, shown in QUOTE.findall(doc.read_text(encoding="utf-8")):
            out.append((doc.name, file, path, shown))
    return out


def digits(shown: str) -> int:
    """Significant digits written (`0.0197` 3, `1,038` 4, `246` 3)."""
    return len(shown.replace(",", "").replace("-", "").replace(".", "").lstrip("0")) or 1


def test_the_docs_quote_enough_figures() -> None:
    found = quotes()
    docs = {doc for doc, *_ in found}
    assert {"gains.md", "campaigns.md"} <= docs, docs
    assert len(found) >= 50


@pytest.mark.parametrize(("doc", "file", "path", "shown"), quotes())
def test_a_quoted_figure_is_its_table(doc: str, file: str, path: str, shown: str) -> None:
    data = json.loads((DOCS / file).read_text(encoding="utf-8"))
    value = float(resolve(data, path))
    want = float(shown.replace(",", ""))
    rounded = float(f"{value:.{digits(shown)}g}")
    assert rounded == pytest.approx(want, rel=1e-9), (
        f"docs/{doc} says {shown} for {file} {path}; the table has {value:.6g}"
    )


def test_a_drifted_figure_fails() -> None:
    """The check itself: a figure one digit off, or a selector matching two rows, fails."""
    data = {"cells": [{"arm": "ur5", "dt": 0.001, "rms": 0.01897}, {"arm": "ur5", "dt": 0.002}]}
    assert resolve(data, "cells[arm=ur5,dt=0.001].rms") == 0.01897
    assert float(f"{0.01897:.{digits('0.019')}g}") == 0.019
    assert float(f"{0.01897:.{digits('0.0189')}g}") != 0.0189
    with pytest.raises(AssertionError, match="2 items match"):
        resolve(data, "cells[arm=ur5].rms")
    text = (
        "<!-- quote: validation.json cells[arm=ur5,controller=SMC bound estimation].rms -->1,038°"
    )
    assert QUOTE.findall(text) == [
        ("validation.json", "cells[arm=ur5,controller=SMC bound estimation].rms", "1,038")
    ]
