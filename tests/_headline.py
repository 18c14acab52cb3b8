"""The README's figures (`docs/headline.json`) and the one rule that guards them in tests."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from smc_pin.benchmarks.headline import GUARD_MARGIN

DOCS = Path(__file__).resolve().parent.parent / "docs"
HEADLINE: dict[str, Any] = json.loads((DOCS / "headline.json").read_text(encoding="utf-8"))
FIGURES: dict[str, dict[str, Any]] = HEADLINE["figures"]
DETAILS: dict[str, Any] = HEADLINE["details"]


def assert_not_worse(measured: float, documented: float, better: str, what: str) -> None:
    """Fail if `measured` is worse than `documented` by more than `GUARD_MARGIN`.

    `better="lower"` (an error of ours): fails above `GUARD_MARGIN × documented`;
    `better="higher"` (a baseline's error, a ratio we claim): fails below
    `documented / GUARD_MARGIN`.
    A 2× regression fails either way.
    """
    if better == "lower":
        assert measured <= GUARD_MARGIN * documented, (
            f"{what}: {measured:.4g} > {GUARD_MARGIN} x the documented {documented:.4g}"
        )
    elif better == "higher":
        assert measured >= documented / GUARD_MARGIN, (
            f"{what}: {measured:.4g} < the documented {documented:.4g} / {GUARD_MARGIN}"
        )
    else:
        raise AssertionError(f"{what}: no direction to guard ({better!r})")


def assert_figure(key: str, measured: float) -> None:
    """Guard the README figure `key` of `docs/headline.json` with a rerun's `measured` value."""
    fig = FIGURES[key]
    assert_not_worse(measured, fig["value"], fig["better"], f"README figure {key} ({fig['what']})")
