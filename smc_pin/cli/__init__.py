"""The `smc-pin` command line."""

from smc_pin.cli.main import build_parser, main

__all__ = ["build_parser", "main"]
