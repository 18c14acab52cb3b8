"""Entry point of the `smc-pin` command: one subcommand per module of this package."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from smc_pin._version import __version__
from smc_pin.cli import (
    bench,
    campaign,
    identify,
    paper,
    report,
    robots,
    run,
    track,
    tune,
    validate,
)
from smc_pin.errors import SmcPinError

__all__ = ["build_parser", "main"]


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of `smc-pin` with every subcommand."""
    parser = argparse.ArgumentParser(
        prog="smc-pin",
        description="Sliding mode control with bound estimation (Su & Leung 1993) on any URDF arm.",
    )
    parser.add_argument("--version", action="version", version=f"smc-pin {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    robots.add_parser(subparsers)
    paper.add_parser(subparsers)
    track.add_parser(subparsers)
    run.add_parser(subparsers)
    identify.add_parser(subparsers)
    bench.add_parser(subparsers)
    validate.add_parser(subparsers)
    campaign.add_parser(subparsers)
    tune.add_parser(subparsers)
    report.add_parser(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run `smc-pin`; returns the exit code (2 for a usage or smc_pin error)."""
    parser = build_parser()
    words = list(sys.argv[1:] if argv is None else argv)
    args = parser.parse_args(words)
    args.argv = words  # what the command was called with (metrics.json records it)
    if not hasattr(args, "func"):
        parser.print_help()
        return 2
    try:
        return int(args.func(args))
    except SmcPinError as exc:
        print(f"smc-pin: error: {exc}", file=sys.stderr)
        return 2
