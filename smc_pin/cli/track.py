"""`smc-pin track`: track a joint or Cartesian trajectory on any arm with `auto` gains."""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from smc_pin.cli.plant_options import add_plant_arguments, sensor_from_name
from smc_pin.cli.report import add_report_argument, page_metrics, write_folder_report
from smc_pin.cli.viewer import add_viewer_arguments, show_run
from smc_pin.errors import ConfigurationError
from smc_pin.plots import plot_run, plot_task_run
from smc_pin.robot import (
    INERTIA_MODES,
    Robot,
    StartPose,
    joint_limit_margin,
    load_robot,
    manipulability,
    start_configuration,
)
from smc_pin.sensing import ActuatorModel
from smc_pin.simulation.tracking import (
    CARTESIAN_TRAJECTORIES,
    run_cartesian_tracking,
    run_joint_tracking,
)

__all__ = ["add_parser", "parse_axes", "run", "start_pose"]


def parse_axes(text: str | None) -> tuple[int, ...] | None:
    """`"xz"` or `"0,2"` → `(0, 2)`; None stays None.

    Raises:
        ConfigurationError: on anything else.
    """
    if text is None:
        return None
    cleaned = text.replace(",", "").replace(" ", "").lower()
    try:
        axes = tuple("xyz".index(c) if c in "xyz" else int(c) for c in cleaned)
    except ValueError:
        raise ConfigurationError(
            f"--axes takes letters of 'xyz' or indices 0-2, got {text!r}"
        ) from None
    return axes


def add_parser(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Register `track`."""
    parser = subparsers.add_parser(
        "track",
        help="track a joint or Cartesian trajectory on any arm with auto gains",
        description=(
            "Simulate an arm tracking a trajectory with JointSMC.auto or CartesianSMC.auto, "
            "the plant carrying an unknown payload 5 cm past the last joint; control at "
            "--control-dt, the plant at a tenth of it (RK4). Writes metrics.json, result.npz "
            "and figures."
        ),
    )
    parser.add_argument("--robot", required=True, help="a name of `smc-pin robots` or a .urdf")
    parser.add_argument("--frame", default=None, help="Cartesian frame (default: the tool)")
    parser.add_argument("--space", choices=("joint", "cartesian"), default="joint")
    parser.add_argument("--mode", choices=("position", "pose"), default="pose")
    parser.add_argument("--axes", default=None, help="position mode: axes, e.g. xz or 0,2")
    parser.add_argument(
        "--trajectory",
        choices=("sinusoid", *CARTESIAN_TRAJECTORIES),
        default=None,
        help="joint: sinusoid; Cartesian: circle (default), figure8, line",
    )
    parser.add_argument("--plane", choices=("xy", "xz", "yz"), default="xy")
    parser.add_argument("--radius", type=float, default=0.05, help="Cartesian size [m]")
    parser.add_argument("--amplitude", type=float, default=0.4, help="joint amplitude [rad]")
    parser.add_argument("--frequency", type=float, default=None, help="[Hz] (0.25 / 0.5)")
    parser.add_argument("--payload", type=float, default=0.0, help="unknown payload [kg]")
    parser.add_argument("--duration", type=float, default=6.0, help="simulated time [s]")
    parser.add_argument("--control-dt", type=float, default=1e-3, help="control period [s]")
    parser.add_argument("--lock", action="append", default=[], help="a joint to lock (repeat)")
    parser.add_argument(
        "--actuator",
        choices=("none", "franka"),
        default="none",
        help="the drive: none, or franka (87/12 N·m, 1000 N·m/s), applied on the plant's side "
        "and told to auto (the rate-aware gains of docs/gains.md)",
    )
    add_plant_arguments(parser)
    parser.add_argument(
        "--inertia",
        choices=INERTIA_MODES,
        default="strict",
        help="a link with an unphysical inertia: refuse the URDF (strict, default), load it "
        "as it is (warn), or make the smallest change to its principal moments (repair)",
    )
    parser.add_argument(
        "--q0",
        default=None,
        help="Cartesian start: joint angles 'a1,a2,...' [rad or m] (nv values) or 'home'; "
        "default: the name's home, else a seeded search for a pose of large manipulability "
        "15%% of each range off the joint limits, gravity under half the effort limits",
    )
    parser.add_argument("--out", type=Path, default=Path("out/track"), help="output folder")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    add_viewer_arguments(parser, "track.html")
    add_report_argument(parser)
    parser.set_defaults(func=run)


def start_pose(
    robot: Robot, text: str | None, frame: str, rows: str | tuple[int, ...]
) -> StartPose:
    """The start of a Cartesian run from `--q0`: angles, `home`, or None (`start_configuration`).

    Raises:
        ConfigurationError: on text that is not `home` or nv numbers.
    """
    if text is None:
        return start_configuration(robot, frame, rows)
    if text.strip().lower() == "home":
        q = robot.home()
        source = "home"
    else:
        try:
            angles = [float(v) for v in text.replace(",", " ").split()]
        except ValueError:
            angles = []
        if len(angles) != robot.nv or not all(math.isfinite(a) for a in angles):
            raise ConfigurationError(
                f"--q0 takes 'home' or {robot.nv} finite joint angles separated by commas "
                f"(joints: {', '.join(robot.joint_names)}), got {text!r}"
            )
        q = robot.configuration(angles)
        source = "user"
    return StartPose(q, manipulability(robot, q, frame, rows), joint_limit_margin(robot, q), source)


def _rounded(values: np.ndarray, scale: float = 1.0) -> list[float]:
    return [float(v) for v in np.round(np.asarray(values) * scale, 6)]


def _share(values: np.ndarray) -> list[float] | None:
    """`rate_limit_share` for JSON: None when no rate limit was known (NaN)."""
    return None if np.all(np.isnan(values)) else _rounded(values)


def run(args: argparse.Namespace) -> int:
    """Run the tracking case, write `metrics.json`, `result.npz` and figures, print a summary."""
    start = time.perf_counter()
    robot = load_robot(
        args.robot,
        args.lock,
        load_geometry=not args.no_html or args.viewer,
        inertia=args.inertia,
    )
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    t_after = min(2.0 if args.space == "cartesian" else 3.0, 0.5 * args.duration)
    metrics: dict[str, Any] = {
        "robot": robot.name,
        "space": args.space,
        "payload_kg": args.payload,
        "duration_s": args.duration,
        "control_dt_s": args.control_dt,
        "window_start_s": t_after,
        "plant": args.plant,
        "sensor": args.sensor,
        "actuator": args.actuator,
    }
    sensor = sensor_from_name(args.sensor)
    actuator = ActuatorModel.named(args.actuator)
    metrics.update(page_metrics(args, robot, actuator))
    if args.space == "cartesian":
        kind = args.trajectory or "circle"
        if kind == "sinusoid":
            raise ConfigurationError(
                "--trajectory sinusoid is a joint trajectory: use --space joint"
            )
        axes = parse_axes(args.axes)
        frame = robot.end_effector_frame if args.frame is None else args.frame
        robot.frame_id(frame)  # an unknown frame fails here, before the search
        rows = "pose" if args.mode == "pose" else ("position" if axes is None else axes)
        initial = start_pose(robot, args.q0, frame, rows)
        metrics["start"] = {
            "source": initial.source,
            "q0": _rounded(pin.difference(robot.model, robot.neutral(), initial.q)),
            "manipulability": round(initial.manipulability, 9),
            "joint_limit_margin": round(initial.limit_margin, 6),
        }
        run_c = run_cartesian_tracking(
            robot,
            frame=frame,
            mode=args.mode,
            trajectory=kind,
            axes=axes,
            plane=args.plane,
            radius=args.radius,
            frequency=0.5 if args.frequency is None else args.frequency,
            payload_kg=args.payload,
            duration=args.duration,
            t_after=t_after,
            q0=initial.q,
            control_dt=args.control_dt,
            progress=not args.quiet,
            plant=args.plant,
            sensor=sensor,
            actuator=actuator,
        )
        m = run_c.metrics
        pose = args.mode == "pose"
        metrics.update(
            frame=run_c.controller.frame,
            mode=args.mode,
            trajectory=kind,
            position_rms_mm=round(1e3 * m.position_rms, 6),
            position_max_mm=round(1e3 * m.position_max, 6),
            orientation_rms_deg=round(math.degrees(m.orientation_rms), 6) if pose else None,
            orientation_max_deg=round(math.degrees(m.orientation_max), 6) if pose else None,
            joint_drift_rad=run_c.joint_drift,
            max_abs_torque=_rounded(m.max_abs_torque),
            torque_variation_per_s=_rounded(m.torque_variation_per_s),
            max_torque_rate=_rounded(m.max_torque_rate),
            rate_limit_share=_share(m.rate_limit_share),
            eta_final=_rounded(m.eta_final),
        )
        result = run_c.result
        figures = plot_task_run(result, out, prefix="track", joint_names=robot.joint_names)
        summary = (
            f"{robot.name} {args.mode} {kind} on {args.plant}, {args.sensor} sensing: "
            f"position RMS {metrics['position_rms_mm']:.3f} mm"
            + (f", orientation RMS {metrics['orientation_rms_deg']:.3f} deg" if pose else "")
            + f" (t >= {t_after:g} s)"
        )
    else:
        if args.trajectory not in (None, "sinusoid"):
            raise ConfigurationError("joint space tracks --trajectory sinusoid")
        if args.q0 is not None:
            raise ConfigurationError(
                "--q0 sets the start of a Cartesian run (--space cartesian); a joint run starts "
                "0.1 rad off the middle of the joint ranges"
            )
        run_j = run_joint_tracking(
            robot,
            payload_kg=args.payload,
            duration=args.duration,
            t_after=t_after,
            amplitude=args.amplitude,
            frequency=0.25 if args.frequency is None else args.frequency,
            control_dt=args.control_dt,
            progress=not args.quiet,
            plant=args.plant,
            sensor=sensor,
            actuator=actuator,
        )
        j = run_j.metrics
        metrics.update(
            trajectory="sinusoid",
            rms_deg=_rounded(j.rms_error, 180.0 / math.pi),
            max_deg=_rounded(j.max_error, 180.0 / math.pi),
            t_converge_1deg=None if math.isinf(j.t_converge) else j.t_converge,
            max_abs_torque=_rounded(j.max_abs_torque),
            torque_variation_per_s=_rounded(j.torque_variation_per_s),
            max_torque_rate=_rounded(j.max_torque_rate),
            rate_limit_share=_share(j.rate_limit_share),
            eta_final=_rounded(j.eta_final),
        )
        result = run_j.result
        figures = plot_run(result, out, prefix="track", joint_names=robot.joint_names)
        summary = (
            f"{robot.name} joint sinusoid on {args.plant}, {args.sensor} sensing: "
            f"worst RMS {max(metrics['rms_deg']):.3f} deg "
            f"(t >= {t_after:g} s)"
        )
    (out / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n", encoding="utf-8")
    result.save(out / "result.npz")
    html = show_run(args, robot, result, out / "track.html")
    print(summary)
    print(
        f"wrote {out / 'metrics.json'}, result.npz and {len(figures)} figures to {out}/ in "
        f"{time.perf_counter() - start:.1f} s" + (f"; animation: {html}" if html else "")
    )
    write_folder_report(args, out)
    return 0
