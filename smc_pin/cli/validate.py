"""`smc-pin validate`: the controller on MuJoCo, PyBullet and Pinocchio, exact and realistic."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from smc_pin.benchmarks.validation import run_validation
from smc_pin.cli.report import add_report_argument, write_folder_report
from smc_pin.plants import ENGINES

__all__ = ["add_parser", "run"]


def add_parser(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Register `validate`."""
    parser = subparsers.add_parser(
        "validate",
        help="engine x sensing x arm x controller table; writes validation.json and .md",
        description=(
            "Run every controller on every arm on the Pinocchio, MuJoCo and PyBullet plants, "
            "with exact and realistic sensing; write validation.json and validation.md (with "
            "the reality-gap targets and where each law loses). --out docs regenerates "
            "docs/validation.md."
        ),
    )
    parser.add_argument("--out", type=Path, default=Path("out/validation"), help="output folder")
    parser.add_argument("--quick", action="store_true", help="ur5 and the paper arm, 2 s runs")
    parser.add_argument(
        "--workers", type=int, default=os.cpu_count() or 1, help="processes (default: cores)"
    )
    parser.add_argument(
        "--engines", nargs="+", choices=ENGINES, default=list(ENGINES), help="engines to run"
    )
    parser.add_argument("--arms", nargs="+", default=None, help="arms to run (default: all)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    add_report_argument(parser)
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run the table; print the targets; exit 0 (a missed target is a finding, not an error)."""
    report = run_validation(
        args.out,
        quick=args.quick,
        workers=max(1, args.workers),
        engines=args.engines,
        arms=args.arms,
        log=None if args.quiet else print,
    )
    for target in report["targets"]:
        measured = target["measured"]
        shown = "-" if measured is None else f"{measured:.3g}"
        print(f"{'met   ' if target['met'] else 'MISSED'} {target['target']}: {shown}")
    print(f"{len(report['cells'])} cells in {report['elapsed_s']:.0f} s")
    write_folder_report(args, args.out)
    return 0
