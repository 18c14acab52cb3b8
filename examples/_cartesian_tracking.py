"""Shared body of the Cartesian examples: `CartesianSMC.auto` on a circle, unknown payload."""

import argparse
from pathlib import Path

import numpy as np

from smc_pin import load_robot
from smc_pin.plots import plot_task_run
from smc_pin.simulation.tracking import run_cartesian_tracking
from smc_pin.viz import play_live


def main(robot_name: str, **scenario: object) -> None:
    parser = argparse.ArgumentParser(description=f"{robot_name}: Cartesian tracking, auto gains")
    parser.add_argument("--short", action="store_true", help="1.5 s instead of 6 s (for CI)")
    parser.add_argument("--out", type=Path, default=Path(f"out/examples/{robot_name}_cartesian"))
    parser.add_argument("--viewer", action="store_true", help="play the motion in meshcat")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    robot = load_robot(robot_name, load_geometry=args.viewer)
    duration, t_after = (1.5, 1.0) if args.short else (6.0, 2.0)
    run = run_cartesian_tracking(
        robot,
        duration=duration,
        t_after=t_after,
        progress=True,
        **scenario,  # type: ignore[arg-type]
    )
    m = run.metrics
    line = f"{robot_name}: position RMS after {t_after:g} s = {1e3 * m.position_rms:.3f} mm"
    if not np.isnan(m.orientation_rms):
        line += f", orientation RMS = {np.degrees(m.orientation_rms):.3f} deg"
    print(line)
    if run.joint_drift is not None:
        print(f"{robot_name}: joint drift over the last period = {run.joint_drift:.2e} rad")
    files = plot_task_run(run.result, args.out, prefix=robot_name, joint_names=robot.joint_names)
    run.result.save(args.out / f"{robot_name}.npz")
    print(f"wrote {len(files)} figures and {robot_name}.npz to {args.out}/")
    if args.viewer:
        play_live(robot, run.result)
