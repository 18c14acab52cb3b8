"""The viewer options shared by `smc-pin paper` and `smc-pin track`."""

from __future__ import annotations

import argparse
from pathlib import Path

from smc_pin.robot import Robot
from smc_pin.simulation import SimulationResult
from smc_pin.viz import play_live, write_html

__all__ = ["add_viewer_arguments", "show_run"]


def add_viewer_arguments(parser: argparse.ArgumentParser, html_name: str) -> None:
    """`--no-html`, `--viewer`, `--zmq-url`, `--speed`."""
    group = parser.add_argument_group("viewer")
    group.add_argument(
        "--no-html", action="store_true", help=f"do not write DIR/{html_name} (an animation)"
    )
    group.add_argument(
        "--viewer", action="store_true", help="play the motion live in meshcat (prints the URL)"
    )
    group.add_argument("--zmq-url", default=None, help="use this meshcat server (with --viewer)")
    group.add_argument("--speed", type=float, default=1.0, help="playback speed (1 = real time)")


def show_run(
    args: argparse.Namespace, robot: Robot, result: SimulationResult, html: Path
) -> Path | None:
    """Write the HTML animation unless `--no-html`; play live with `--viewer`."""
    written = None
    if not args.no_html:
        written = write_html(robot, result, html, speed=args.speed)
    if args.viewer:
        play_live(robot, result, zmq_url=args.zmq_url, speed=args.speed, hold=2.0)
    return written
