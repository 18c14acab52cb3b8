"""`write_report`: the page of a results folder, by the first kind whose files it holds."""

from __future__ import annotations

from pathlib import Path

from smc_pin.errors import ConfigurationError
from smc_pin.report.base import ReportKind
from smc_pin.report.campaign import CampaignReport
from smc_pin.report.identification import IdentificationReport
from smc_pin.report.page import REPORT_NAME
from smc_pin.report.run import RunReport
from smc_pin.report.study import StudyReport
from smc_pin.report.validation import ValidationReport

__all__ = ["KINDS", "detect_kind", "kind_named", "write_report"]

#: every page kind, the most specific first (a study folder also holds campaign-like files)
KINDS: tuple[type[ReportKind], ...] = (
    IdentificationReport,
    StudyReport,
    ValidationReport,
    CampaignReport,
    RunReport,
)


def kind_named(name: str) -> type[ReportKind]:
    """The kind called `name`.

    Raises:
        ConfigurationError: for another name (the message lists the kinds).
    """
    for kind in KINDS:
        if kind.name == name:
            return kind
    raise ConfigurationError(
        f"no report kind {name!r}; the kinds are {', '.join(k.name for k in KINDS)}"
    )


def detect_kind(folder: str | Path) -> type[ReportKind]:
    """The first of `KINDS` whose files `folder` holds.

    Raises:
        ConfigurationError: if `folder` is not a folder, or holds no kind's files (the message
            lists what each kind needs).
    """
    path = Path(folder)
    if not path.is_dir():
        raise ConfigurationError(f"{path} is not a folder")
    for kind in KINDS:
        if kind.detect(path):
            return kind
    needs = "; ".join(f"{k.description}" for k in KINDS)
    raise ConfigurationError(f"{path} holds no results a report is made of: {needs}")


def write_report(
    folder: str | Path, kind: str | None = None, out: str | Path | None = None
) -> Path:
    """Write the report page of the results in `folder`; returns the file.

    Args:
        folder: a results folder (of `smc-pin run`, `track`, `campaign`, `tune`, `validate`,
            `identify`).
        kind: the page kind's name (`KINDS`); None detects it from the files.
        out: the page to write (default `folder/report.html`).

    Raises:
        ConfigurationError: if the folder holds no kind's files, or not those of `kind`.
    """
    path = Path(folder)
    cls = detect_kind(path) if kind is None else kind_named(kind)
    if not cls.detect(path):
        raise ConfigurationError(f"{path} is not {cls.description}")
    page = cls().build(path)
    return page.write(path / REPORT_NAME if out is None else Path(out))
