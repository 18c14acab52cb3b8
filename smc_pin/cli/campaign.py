"""`smc-pin campaign`: a robustness campaign of randomized episodes on Dask."""

from __future__ import annotations

import argparse
from pathlib import Path

from smc_pin.campaign import Campaign
from smc_pin.plots.campaign import campaign_figures

__all__ = ["add_parser", "run"]


def add_parser(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Register `campaign`."""
    parser = subparsers.add_parser(
        "campaign",
        help="randomized robustness episodes on Dask; writes episodes.parquet and a summary",
        description=(
            "Run the episodes of a TOML campaign spec (see campaigns/ and docs/campaigns.md) on "
            "an embedded loopback LocalCluster or an existing Dask scheduler; write "
            "DIR/episodes.parquet, summary.json, summary.md and the RMS figures. Rerunning "
            "into the same DIR runs only the missing episodes."
        ),
    )
    parser.add_argument("spec", type=Path, help="the campaign spec (.toml)")
    parser.add_argument("--out", type=Path, required=True, help="results folder (DIR)")
    parser.add_argument(
        "--workers", type=int, default=None, help="local worker processes (default: cores)"
    )
    parser.add_argument(
        "--scheduler",
        default=None,
        help="address of a running scheduler, tcp://HOST:PORT (default: DASK_SCHEDULER_ADDRESS, "
        "else a local cluster)",
    )
    parser.add_argument("--no-dashboard", action="store_true", help="no local dashboard")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run the campaign, write its figures and print the summary; exit 0 (130 on Ctrl-C)."""
    campaign = Campaign.from_toml(args.spec)
    try:
        result = campaign.run(
            args.out,
            scheduler=args.scheduler,
            workers=args.workers,
            dashboard=not args.no_dashboard,
            progress=not args.quiet,
        )
    except KeyboardInterrupt:
        print(f"interrupted: the finished episodes are in {args.out}; rerun to resume")
        return 130
    campaign_figures(result.episodes, args.out)
    for s in result.summary:
        p95 = "-" if s["rms_p95"] is None else f"{s['rms_p95']:.3g} {s['unit']}"
        print(
            f"{s['robot']} {s['plant']} {s['sensing']} {s['controller']}: "
            f"success {100 * s['success_rate']:.0f}% of {s['episodes']}, RMS p95 {p95}"
        )
    print(
        f"ran {result.ran} episodes, skipped {result.skipped} (already in {args.out}), "
        f"in {result.wall_s:.1f} s"
    )
    return 0
