"""`smc-pin bench`: the quality and timing benchmarks (JSON, markdown table, figures)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from smc_pin.benchmarks import run_bench, write_headline
from smc_pin.errors import ConfigurationError

__all__ = ["add_parser", "run"]


def add_parser(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Register `bench`."""
    parser = subparsers.add_parser(
        "bench",
        help="benchmark quality (vs baselines) and step timing; writes JSON and markdown",
    )
    parser.add_argument("--quick", action="store_true", help="a short smoke run (CI)")
    parser.add_argument(
        "--out", type=Path, default=Path("out/bench"), help="output folder (docs: the docs)"
    )
    parser.add_argument("--quiet", action="store_true", help="no progress messages")
    parser.add_argument(
        "--headline-only",
        action="store_true",
        help="rewrite OUT/headline.json (the README's figures) from OUT/bench.json; run nothing",
    )
    parser.add_argument(
        "--baseline",
        type=Path,
        default=None,
        help="a source tree of another commit (git worktree add DIR COMMIT): the campaign "
        "throughput is measured there too, side by side",
    )
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run both benchmarks and print where the report went."""
    if args.headline_only:
        source = args.out / "bench.json"
        if not source.is_file():
            raise ConfigurationError(f"--headline-only reads {source}, which does not exist")
        report = json.loads(source.read_text(encoding="utf-8"))
        write_headline(report, args.out)
        print(f"wrote {args.out / 'headline.json'} from {source}")
        return 0
    log = (lambda _msg: None) if args.quiet else (lambda msg: print(msg, flush=True))
    report = run_bench(args.out, quick=args.quick, log=log, baseline=args.baseline)
    elapsed = report["elapsed_s"]
    print(
        f"wrote {args.out / 'bench.json'}, {args.out / 'benchmarks.md'} and "
        f"{args.out / 'headline.json'} in {elapsed:.0f} s"
    )
    return 0
