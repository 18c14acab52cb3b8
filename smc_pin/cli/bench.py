"""`smc-pin bench`: the quality and timing benchmarks (JSON, markdown table, figures)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from smc_pin.benchmarks import run_bench, write_headline
from smc_pin.benchmarks.conditions import RunConditions, check_quiet, writes_readme_figures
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
        "--force",
        action="store_true",
        help="write the README's figures (OUT/headline.json beside a README) even when the "
        "load average was above half the cores",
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
        if writes_readme_figures(args.out) and not args.force:
            recorded = report.get("conditions")
            if not recorded:
                raise ConfigurationError(
                    f"{source} records no load average (a run before the conditions were "
                    "kept): rerun smc-pin bench on a quiet machine, or --force"
                )
            check_quiet(RunConditions.from_dict(recorded), f"--headline-only from {source}")
        write_headline(report, args.out)
        print(f"wrote {args.out / 'headline.json'} from {source}")
        return 0
    log = (lambda _msg: None) if args.quiet else (lambda msg: print(msg, flush=True))
    quiet = writes_readme_figures(args.out) and not args.force
    report = run_bench(
        args.out, quick=args.quick, log=log, baseline=args.baseline, require_quiet=quiet
    )
    elapsed = report["elapsed_s"]
    print(
        f"wrote {args.out / 'bench.json'}, {args.out / 'benchmarks.md'} and "
        f"{args.out / 'headline.json'} in {elapsed:.0f} s"
    )
    return 0
