"""Shared body of the joint tracking examples: `JointSMC.auto` with an unknown 2 kg payload."""

import argparse
from pathlib import Path

import numpy as np

from smc_pin import load_robot
from smc_pin.plots import plot_run
from smc_pin.simulation.tracking import run_joint_tracking
from smc_pin.viz import play_live


def main(robot_name: str) -> None:
    parser = argparse.ArgumentParser(description=f"{robot_name}: joint tracking with auto gains")
    parser.add_argument("--short", action="store_true", help="1.5 s instead of 7 s (for CI)")
    parser.add_argument("--out", type=Path, default=Path(f"out/examples/{robot_name}_joint"))
    parser.add_argument("--viewer", action="store_true", help="play the motion in meshcat")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    robot = load_robot(robot_name, load_geometry=args.viewer)
    duration, t_after = (1.5, 1.0) if args.short else (7.0, 3.0)
    run = run_joint_tracking(robot, duration=duration, t_after=t_after, progress=True)
    rms = np.degrees(run.metrics.rms_error)
    print(f"{robot_name}: RMS error after {t_after:g} s per joint [deg]: {np.round(rms, 3)}")
    print(f"{robot_name}: peak |torque| [N·m]: {np.round(run.metrics.max_abs_torque, 1)}")
    files = plot_run(run.result, args.out, prefix=robot_name, joint_names=robot.joint_names)
    run.result.save(args.out / f"{robot_name}.npz")
    print(f"wrote {len(files)} figures and {robot_name}.npz to {args.out}/")
    if args.viewer:
        play_live(robot, run.result)
