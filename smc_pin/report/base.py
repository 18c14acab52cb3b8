"""`ReportKind`: one kind of report page, recognised by the files its folder holds.

A kind is one small module: a subclass with a `name`, the `files` its folder must hold (what
`detect` looks for) and `build`, which reads the folder and returns a `ReportPage`. The kinds
are listed, most specific first, in `smc_pin.report.KINDS`; `write_report` uses the first
whose `detect` is true. A new command that writes a folder gets a page by adding one module
and one entry there (docs/report.md).
"""

from __future__ import annotations

import json
from abc import ABC, abstractmethod
from pathlib import Path
from typing import Any, ClassVar

from smc_pin.errors import ConfigurationError
from smc_pin.report.page import ReportPage

__all__ = ["ReportKind", "read_json"]


def read_json(path: Path) -> Any:
    """A JSON file's content.

    Raises:
        ConfigurationError: if it cannot be read or parsed (the message names the file).
    """
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise ConfigurationError(f"cannot read {path}: {exc}") from exc


class ReportKind(ABC):
    """A kind of report page (a run, a campaign, a study, a validation, an identification).

    Subclasses set `name` (what `smc-pin report --kind` takes), `files` (every file the
    folder must hold for `detect`) and `description`, and implement `build`.
    """

    name: ClassVar[str]
    files: ClassVar[tuple[str, ...]]
    description: ClassVar[str]

    @classmethod
    def detect(cls, folder: Path) -> bool:
        """Whether `folder` holds this kind's files."""
        return all((folder / f).is_file() for f in cls.files)

    @abstractmethod
    def build(self, folder: Path) -> ReportPage:
        """Read `folder` and return its page (nothing is written)."""
