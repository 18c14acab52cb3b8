"""`smc-pin campaign`: a robustness campaign of randomized episodes on Dask."""

from __future__ import annotations

import argparse
import dataclasses
import math
from pathlib import Path
from typing import Any

from smc_pin.campaign import Campaign, Episode, run_episode
from smc_pin.campaign.episode import METRIC_COLUMNS
from smc_pin.cli.report import add_report_argument, write_folder_report
from smc_pin.errors import ConfigurationError
from smc_pin.plots.campaign import campaign_figures

__all__ = ["add_parser", "replay", "run"]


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
    parser.add_argument(
        "spec", type=Path, nargs="?", default=None, help="the campaign spec (.toml)"
    )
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
    parser.add_argument(
        "--replay",
        metavar="KEY",
        default=None,
        help="run the episode of DIR/episodes.parquet whose key starts with KEY again (no "
        "spec needed) and print its metrics beside the recorded ones (report.html lists the "
        "worst episodes with this command)",
    )
    add_report_argument(parser)
    parser.set_defaults(func=run)


def _row_episode(row: dict[str, Any]) -> Episode:
    """The `Episode` a row of episodes.parquet was made from (its columns hold every field)."""
    names = {f.name: f.type for f in dataclasses.fields(Episode)}
    values: dict[str, Any] = {}
    for name in names:
        if name not in row:
            continue
        value = row[name]
        values[name] = value.item() if hasattr(value, "item") else value
    return Episode(**values)


def replay(out: Path, key: str) -> int:
    """Run the episode `key` (a prefix) of `out/episodes.parquet` again; print both rows.

    Raises:
        ConfigurationError: without the table, or when the prefix matches no row or several.
    """
    import pandas as pd

    table = out / "episodes.parquet"
    if not table.is_file():
        raise ConfigurationError(f"--replay reads {table}, which does not exist")
    episodes = pd.read_parquet(table)
    match = episodes[episodes["key"].str.startswith(key)]
    if len(match) != 1:
        raise ConfigurationError(
            f"--replay {key!r} matches {len(match)} episodes of {table}: give a longer prefix "
            "of a key (report.html lists the worst episodes with theirs)"
        )
    recorded = match.iloc[0].to_dict()
    episode = _row_episode(recorded)
    again = run_episode(episode)
    print(
        f"episode {recorded['key']}: {episode.robot} {episode.controller} {episode.plant} "
        f"{episode.sensing}, draw {episode.draw}"
    )
    print(f"{'':>18} {'recorded':>14} {'replayed':>14}")
    for column in ("status", *METRIC_COLUMNS):
        a, b = recorded.get(column), again.get(column)
        shown = [f"{v:.8g}" if isinstance(v, float) and not math.isnan(v) else str(v)
                 for v in (a, b)]  # fmt: skip
        print(f"{column:>18} {shown[0]:>14} {shown[1]:>14}")
    if again["message"]:
        print(f"message: {again['message']}")
    return 0


def run(args: argparse.Namespace) -> int:
    """Run the campaign, write its figures and print the summary; exit 0 (130 on Ctrl-C)."""
    if args.replay is not None:
        return replay(args.out, args.replay)
    if args.spec is None:
        raise ConfigurationError("smc-pin campaign needs a spec (.toml), or --replay KEY")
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
    write_folder_report(args, args.out)
    return 0
