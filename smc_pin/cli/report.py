"""`smc-pin report DIR`: one self-contained report.html of a results folder.

The commands that write a results folder (`run`, `track`, `campaign`, `tune`, `validate`,
`identify`) write its page at their end too (`write_folder_report`; `--no-report` to skip it).
"""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path
from typing import Any

import numpy as np

from smc_pin.errors import SmcPinError
from smc_pin.report import KINDS, write_report
from smc_pin.robot import Robot
from smc_pin.sensing import ActuatorModel

__all__ = [
    "add_parser",
    "add_report_argument",
    "page_metrics",
    "run",
    "write_folder_report",
]


def add_parser(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Register `report`."""
    kinds = ", ".join(f"{k.name} ({k.description.split(': ', 1)[1]})" for k in KINDS)
    parser = subparsers.add_parser(
        "report",
        help="one self-contained report.html of a results folder (no server, no network)",
        description=(
            "Write DIR/report.html: the targets met or missed, the distributions, the worst "
            "episodes and the figures of a results folder, in one file that any browser opens "
            f"with no server and no network. The kind is found from the files: {kinds}."
        ),
    )
    parser.add_argument("dir", type=Path, help="the results folder")
    parser.add_argument(
        "--kind",
        choices=[k.name for k in KINDS],
        default=None,
        help="the page kind (default: found)",
    )
    parser.add_argument("--out", type=Path, default=None, help="the page (default DIR/report.html)")
    parser.set_defaults(func=run)


def add_report_argument(parser: argparse.ArgumentParser) -> None:
    """`--no-report`, for the commands that write DIR/report.html at their end."""
    parser.add_argument(
        "--no-report", action="store_true", help="do not write DIR/report.html (smc-pin report)"
    )


def run(args: argparse.Namespace) -> int:
    """Write the page and say where; exit 0."""
    page = write_report(args.dir, args.kind, args.out)
    print(f"wrote {page} ({page.stat().st_size / 1e6:.2f} MB)")
    return 0


def write_folder_report(args: argparse.Namespace, folder: Path) -> Path | None:
    """The end of a command: its folder's page, unless `--no-report`; None if not written.

    The results are on disk already: a page that cannot be made is said on stderr and the
    command goes on.
    """
    if getattr(args, "no_report", False):
        return None
    try:
        page = write_report(folder)
    except SmcPinError as exc:
        print(f"smc-pin: no report: {exc}", file=sys.stderr)
        return None
    print(f"report: {page}")
    return page


def page_metrics(
    args: argparse.Namespace, robot: Robot, actuator: ActuatorModel | None = None
) -> dict[str, Any]:
    """What a run's page needs beyond its results, for metrics.json.

    `command` (the command line, to run it again), `joint_names`, `effort_limit` `(nv,)`
    [N·m] (the URDF's, the drive's where smaller; None when the URDF gives none) and, with a
    drive, its `torque_rate_limit` [N·m/s].
    """
    effort = np.asarray(robot.effort_limit, dtype=float)
    out: dict[str, Any] = {
        "command": shlex.join(["smc-pin", *getattr(args, "argv", [])]),
        "joint_names": list(robot.joint_names),
    }
    drive = None if actuator is None else actuator.effort_limit
    if drive is not None and np.size(drive) in (1, effort.size):
        drive_limit = np.broadcast_to(np.asarray(drive, dtype=float), effort.shape)
        effort = np.where(effort > 0, np.minimum(effort, drive_limit), drive_limit)
    out["effort_limit"] = [float(e) for e in effort] if np.all(effort > 0) else None
    if actuator is not None and actuator.torque_rate_limit is not None:
        rate = np.asarray(actuator.torque_rate_limit, dtype=float)
        out["torque_rate_limit"] = float(rate) if rate.ndim == 0 else [float(r) for r in rate]
    return out
