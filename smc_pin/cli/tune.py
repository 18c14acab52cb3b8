"""`smc-pin tune`: tune the SMC's gains over a campaign spec with Optuna on Dask."""

from __future__ import annotations

import argparse
from pathlib import Path

from smc_pin.cli.report import add_report_argument, write_folder_report
from smc_pin.plots.tuning import tuning_figures
from smc_pin.tuning import tune

__all__ = ["add_parser", "run"]


def add_parser(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Register `tune`."""
    parser = subparsers.add_parser(
        "tune",
        help="tune the SMC's gains over a campaign (Optuna on Dask), judged held out",
        description=(
            "Search factors of the auto gains over the episodes of a campaign spec with a "
            "[tuning] table (see docs/tuning.md); write DIR/best_gains.toml "
            "(JointSMC.from_gains), study.json, report.md and figures. The study is stored in "
            "DIR/study.db and resumes."
        ),
    )
    parser.add_argument("spec", type=Path, help="the tuning spec (.toml)")
    parser.add_argument("--trials", type=int, required=True, help="complete trials wanted")
    parser.add_argument("--out", type=Path, required=True, help="results folder (DIR)")
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--workers", type=int, default=None, help="local workers (default: cores)")
    group.add_argument(
        "--scheduler", default=None, help="address of a running scheduler, tcp://HOST:PORT"
    )
    parser.add_argument(
        "--storage", default=None, help="an Optuna storage URL (default: sqlite in DIR)"
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    add_report_argument(parser)
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run the study, write the figures, print train and held-out figures; exit 0."""
    result = tune(
        args.spec,
        args.trials,
        args.out,
        scheduler=args.scheduler,
        workers=args.workers,
        storage=args.storage,
        progress=not args.quiet,
    )
    tuning_figures(args.out)
    for draws, table in (("training", result.train), ("held out", result.held_out)):
        for gains, s in table.items():
            print(
                f"{draws:>9} {gains:>5}: RMS p95 {s.p95_rms:.4g}, chattering {s.chattering:.4g}, "
                f"failed {s.failed}/{s.episodes}"
            )
    print(result.verdict)
    print(f"{result.trials} trials ({result.feasible} feasible) in {result.wall_s:.0f} s")
    write_folder_report(args, args.out)
    return 0
