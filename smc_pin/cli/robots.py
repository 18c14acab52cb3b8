"""`smc-pin robots`: every robot known by name."""

from __future__ import annotations

import argparse
import warnings

from smc_pin.errors import SmcPinError
from smc_pin.robot import known_robots, load_robot

__all__ = ["add_parser", "run"]


def add_parser(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Register `robots`."""
    parser = subparsers.add_parser(
        "robots", help="list the robots known by name (nq, nv, frames, URDF path)"
    )
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Print one line per known robot: name, nq, nv, number of frames, source and URDF path."""
    rows = []
    for name, entry in known_robots().items():
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                robot = load_robot(name, load_geometry=False)
            sizes = (str(robot.nq), str(robot.nv), str(robot.nframes))
        except SmcPinError as exc:
            sizes = ("?", "?", f"error: {exc}")
        rows.append((name, *sizes, entry.source, str(entry.urdf)))
    header = ("name", "nq", "nv", "frames", "source", "urdf")
    widths = [max(len(r[i]) for r in [header, *rows]) for i in range(5)]
    for row in [header, *rows]:
        print("  ".join(c.ljust(w) for c, w in zip(row[:5], widths, strict=False)) + "  " + row[5])
    return 0
