"""Reading TOML files (specs, gains) with one rule for the errors every layer reports."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

from smc_pin.errors import ConfigurationError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

__all__ = ["read_toml"]


def read_toml(path: str | Path, what: str) -> dict[str, Any]:
    """The tables of the TOML file `path`, `what` naming it in errors ("campaign spec", ...).

    Raises:
        ConfigurationError: the file cannot be read, or is not valid TOML (with the parser's
            message and position).
    """
    file = Path(path)
    try:
        text = file.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigurationError(f"cannot read {what} {file}: {exc}") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigurationError(f"{what} {file} is not valid TOML: {exc}") from None
