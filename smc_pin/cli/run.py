"""`smc-pin run`: track a trajectory on a real robot, franky-sim, or a simulated arm.

`--interface franka` drives a Franka (or franky-sim) through libfranka; `--interface sim`
drives any arm of `smc-pin robots` (a `Plant`, `--plant`, `--sensor`) at wall-clock 1 kHz
through the same `ControlLoop`. The controller is built once, by `build_controller`, from the
interface's `sensor_model()` and `actuator_model()`: the rate-aware `auto` the simulation
validates.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from smc_pin.cli.plant_options import add_plant_arguments, sensor_from_name
from smc_pin.cli.report import add_report_argument, page_metrics, write_folder_report
from smc_pin.cli.track import parse_axes
from smc_pin.cli.viewer import add_viewer_arguments, show_run
from smc_pin.controllers import CartesianSMC, Controller, JointSMC
from smc_pin.errors import ConfigurationError, SmcPinError
from smc_pin.hardware import (
    FRANKA_DOF,
    PACES,
    TORQUE_RATE_MARGIN,
    ControlLoop,
    FrankaInterface,
    LoopRun,
    MoveTo,
    RobotInterface,
    SafetyLimits,
    SimInterface,
)
from smc_pin.hardware.preflight import DEFAULT_MAX_ACCELERATION, DEFAULT_PAYLOAD
from smc_pin.plots import plot_run, plot_task_run
from smc_pin.regressor import SlotineLiRegressor
from smc_pin.robot import Robot, load_robot
from smc_pin.simulation import task_metrics, tracking_metrics
from smc_pin.simulation.tracking import CARTESIAN_TRAJECTORIES
from smc_pin.trajectories import (
    CartesianTrajectory,
    CircleTrajectory,
    FigureEightTrajectory,
    LineTrajectory,
    SinusoidTrajectory,
    frame_pose,
)

__all__ = ["EXIT_CODES", "INTERFACES", "add_parser", "build_controller", "load_franka_robot", "run"]

INTERFACES = ("franka", "sim")

EXIT_CODES = {
    "completed": 0,
    "violation": 1,
    "exception": 1,
    "interface": 1,
    "not_at_rest": 3,
    "sigint": 130,
}


def add_parser(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Register `run`."""
    parser = subparsers.add_parser(
        "run",
        help="track a trajectory on a real robot through its torque interface, with safety",
        description=(
            "Drive a robot (a Franka FR3 or Panda through libfranka, franky-sim on 127.0.0.1, "
            "or any arm simulated with --interface sim) with JointSMC.auto or "
            "CartesianSMC.auto, built for the interface's sensing, at the robot's own 1 kHz "
            "clock. The plan is checked before any torque is sent (--dry-run: only that); the "
            "trajectory starts where the arm is, at rest, and ends in a smooth stop; the run "
            "completes with the arm at rest. A safety layer checks every command; any "
            "violation, error or Ctrl-C ramps the torque down to a damping-only hold and stops. "
            "Writes metrics.json, result.npz, timing.npz, figures and track.html. See "
            "docs/hardware.md first."
        ),
    )
    parser.add_argument(
        "--interface",
        choices=INTERFACES,
        default="franka",
        help="franka: libfranka (a Franka or franky-sim); sim: a simulated arm (--plant)",
    )
    parser.add_argument("--robot-ip", default=None, help="franka: the robot's FCI address")
    parser.add_argument(
        "--recover", action="store_true", help="franka: automatic error recovery before the start"
    )
    parser.add_argument(
        "--dry-run",
        action="store_true",
        help="only the pre-flight: print the plan, its predicted peak torque and rate, plot them",
    )
    sim = parser.add_argument_group("--interface sim")
    add_plant_arguments(sim)
    sim.add_argument(
        "--sim-pace",
        choices=PACES,
        default="wall",
        help=(
            "wall: one tick per millisecond of wall time (a rehearsal of the real loop); free: "
            "as fast as it runs, for tests only (its timing means nothing)"
        ),
    )
    sim.add_argument(
        "--sim-payload",
        type=float,
        default=0.0,
        help="an unknown payload [kg] 5 cm past the last joint of the simulated arm",
    )
    sim.add_argument(
        "--sim-gravity",
        action="store_true",
        help="the simulated robot adds gravity to the command itself, as Franka does",
    )
    parser.add_argument(
        "--realtime",
        choices=("enforce", "ignore"),
        default="enforce",
        help=(
            "franka: libfranka's realtime check (a real robot: enforce, on a PREEMPT_RT "
            "kernel; franky-sim: ignore)"
        ),
    )
    parser.add_argument("--robot", required=True, help="the arm's URDF, or a name of `robots`")
    parser.add_argument("--lock", action="append", default=[], help="a joint to lock (repeat)")
    parser.add_argument(
        "--trajectory",
        choices=("sinusoid", "home", *CARTESIAN_TRAJECTORIES),
        default="sinusoid",
        help=(
            "sinusoid: every joint; home: a rest-to-rest move to --goal in 3/4 of --duration; "
            "circle, figure8, line: the tool frame (Cartesian)"
        ),
    )
    parser.add_argument(
        "--goal", default=None, help="home: the goal q, comma-separated [rad] (default: home)"
    )
    parser.add_argument("--frame", default=None, help="Cartesian frame (default: the tool)")
    parser.add_argument("--mode", choices=("position", "pose"), default="pose")
    parser.add_argument("--axes", default=None, help="position mode: axes, e.g. xz or 0,2")
    parser.add_argument("--plane", choices=("xy", "xz", "yz"), default="xy")
    parser.add_argument(
        "--amplitude", type=float, default=0.05, help="joint amplitude [rad] (first run: 0.05)"
    )
    parser.add_argument("--radius", type=float, default=0.1, help="Cartesian size [m]")
    parser.add_argument("--frequency", type=float, default=None, help="[Hz] (0.25 / 0.5)")
    parser.add_argument(
        "--duration", type=float, default=10.0, help="motion time [s], its stop included"
    )
    parser.add_argument("--soft-start", type=float, default=1.0, help="zero-velocity start [s]")
    parser.add_argument(
        "--stop-time", type=float, default=1.0, help="the smooth stop ending the motion [s]"
    )
    parser.add_argument("--hold-time", type=float, default=0.5, help="held at rest after [s]")
    safety = parser.add_argument_group("safety")
    safety.add_argument(
        "--effort-fraction", type=float, default=0.9, help="clip to this share of the limits"
    )
    safety.add_argument(
        "--torque-rate",
        type=float,
        default=None,
        help=(
            f"[N·m/s] (default: the robot's limit less {TORQUE_RATE_MARGIN}; none for a "
            "simulated arm whose drives have no rate limit)"
        ),
    )
    safety.add_argument(
        "--max-acceleration",
        type=float,
        default=DEFAULT_MAX_ACCELERATION,
        help="pre-flight: the plan's acceleration bound [rad/s²]",
    )
    safety.add_argument(
        "--payload",
        type=float,
        default=DEFAULT_PAYLOAD,
        help="pre-flight: payload margin at the tool for the predicted torque [kg]",
    )
    safety.add_argument(
        "--ramp-time",
        type=float,
        default=None,
        help="ramp-down time [s] (default 0.2, longer if the rate limit needs it)",
    )
    safety.add_argument(
        "--position-margin", type=float, default=0.05, help="envelope inside the limits [rad]"
    )
    safety.add_argument(
        "--velocity-fraction", type=float, default=0.8, help="velocity bound / URDF limit"
    )
    safety.add_argument(
        "--envelope", type=float, default=None, help="also keep every joint within ± this of start"
    )
    parser.add_argument("--out", type=Path, default=Path("out/run"), help="output folder")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.add_argument(
        "--no-rt-setup",
        action="store_true",
        help="do not pin the loop to a CPU nor ask for SCHED_FIFO (the gc is frozen always)",
    )
    add_viewer_arguments(parser, "track.html")
    add_report_argument(parser)
    parser.set_defaults(func=run)


def load_franka_robot(spec: str, locks: list[str], load_geometry: bool = False) -> Robot:
    """The arm's model for a Franka: the fingers (joints named `*finger*`) are locked.

    Raises:
        ConfigurationError: if the model does not have 7 joints then.
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a mimic finger: it is locked below
        robot = load_robot(spec, locks, load_geometry=False)
    if robot.nv > FRANKA_DOF:
        fingers = [n for n in robot.joint_names if "finger" in n and n not in locks]
        locks = [*locks, *fingers]
        robot = load_robot(spec, locks, load_geometry=load_geometry)
    elif load_geometry:
        robot = load_robot(spec, locks, load_geometry=True)
    if robot.nv != FRANKA_DOF:
        raise ConfigurationError(
            f"{robot.name} has {robot.nv} joints ({robot.joint_names}); a Franka arm has "
            f"{FRANKA_DOF}: lock the others with --lock"
        )
    return robot


def _rounded(values: np.ndarray, scale: float = 1.0) -> list[float]:
    return [float(v) for v in np.round(np.asarray(values) * scale, 6)]


def _share(values: np.ndarray) -> list[float] | None:
    """`rate_limit_share` for JSON: None when no rate limit was known (NaN)."""
    return None if np.all(np.isnan(values)) else _rounded(values)


def _parse_goal(text: str, nq: int) -> np.ndarray:
    try:
        goal = np.array([float(x) for x in text.replace(" ", "").split(",") if x], dtype=float)
    except ValueError:
        raise ConfigurationError(
            f"--goal takes {nq} comma-separated numbers, got {text!r}"
        ) from None
    if goal.shape != (nq,) or not np.all(np.isfinite(goal)):
        raise ConfigurationError(f"--goal takes {nq} finite comma-separated numbers, got {text!r}")
    return goal


def build_controller(
    interface: RobotInterface,
    robot: Robot,
    *,
    space: str = "joint",
    q_ref: Any = None,
    frame: str | None = None,
    mode: str = "pose",
    axes: Any = None,
) -> Controller:
    """The controller `smc-pin run` drives `interface` with: the one the simulation validates.

    `JointSMC.auto` (or `CartesianSMC.auto` for `space="cartesian"`) at the interface's
    control period, told what the interface measures (`sensor=interface.sensor_model()`: a
    sensor that is not exact builds the delay-compensating `StateObserver` in) and what its
    drive accepts (`actuator=interface.actuator_model()`: a rate limit makes the law
    rate-aware, docs/gains.md).

    Args:
        interface: the robot.
        robot: the controller's model.
        space: `"joint"` or `"cartesian"`.
        q_ref: where the gains take the inertia (default: the robot's home).
        frame: Cartesian: the frame.
        mode: Cartesian: `"position"` or `"pose"`.
        axes: Cartesian position mode: the axes.
    """
    dt = interface.control_period
    regressor = SlotineLiRegressor(robot, "base")
    q = robot.home() if q_ref is None else q_ref
    sensor = interface.sensor_model()
    actuator = interface.actuator_model()
    if space == "cartesian":
        return CartesianSMC.auto(
            regressor, frame or robot.end_effector_frame, mode, dt, q_ref=q, axes=axes,
            sensor=sensor, actuator=actuator,
        )  # fmt: skip
    return JointSMC.auto(regressor, dt, q_ref=q, sensor=sensor, actuator=actuator)


def _build(
    args: argparse.Namespace, robot: Robot, interface: RobotInterface
) -> tuple[Controller, Any, dict[str, Any]]:
    """The controller and the reference, built about the robot's home (the loop moves it)."""
    q_home = robot.home()
    if args.trajectory == "home":
        goal = q_home if args.goal is None else _parse_goal(args.goal, robot.nq)
        controller_h = build_controller(interface, robot, q_ref=goal)
        move = MoveTo(goal, 0.75 * args.duration, model=robot.model)
        return controller_h, move, {"space": "joint", "goal_rad": _rounded(goal)}
    if args.trajectory == "sinusoid":
        frequency = 0.25 if args.frequency is None else args.frequency
        controller = build_controller(interface, robot, q_ref=q_home)
        reference: Any = SinusoidTrajectory(q_home, args.amplitude, frequency, model=robot.model)
        desc = {"space": "joint", "amplitude_rad": args.amplitude, "frequency_hz": frequency}
        return controller, reference, desc
    frequency = 0.5 if args.frequency is None else args.frequency
    frame = robot.end_effector_frame if args.frame is None else args.frame
    pose = frame_pose(robot, q_home, frame)
    path: CartesianTrajectory
    if args.trajectory == "circle":
        path = CircleTrajectory.from_pose(pose, args.radius, frequency, plane=args.plane)
    elif args.trajectory == "figure8":
        path = FigureEightTrajectory.from_pose(pose, args.radius, frequency, plane=args.plane)
    else:
        first_axis = np.eye(3)["xyz".index(args.plane[0])]
        path = LineTrajectory.from_pose(pose, 2.0 * args.radius * first_axis, 1.0 / frequency)
    controller = build_controller(
        interface, robot, space="cartesian", q_ref=q_home, frame=frame, mode=args.mode,
        axes=parse_axes(args.axes),
    )  # fmt: skip
    desc = {
        "space": "cartesian",
        "frame": frame,
        "mode": args.mode,
        "radius_m": args.radius,
        "plane": args.plane,
        "frequency_hz": frequency,
    }
    return controller, path, desc


def run_metrics(run_: LoopRun, t_after: float) -> dict[str, Any]:
    """metrics.json's accuracy, timing, safety and stop entries of a run."""
    tracked = run_.tracking_result()
    stop = run_.stop
    out: dict[str, Any] = {
        "stop": {
            "kind": stop.kind,
            "reason": stop.reason,
            "t_event_s": round(stop.t_event, 6),
            "t_stopped_s": round(stop.t_stopped, 6),
            "ramped": stop.ramped,
            "ramp_time_s": stop.ramp_time,
        },
        "timing": run_.timing.summary(),
        "safety": {
            "effort_fraction": run_.limits.effort_fraction,
            "torque_rate_limit": run_.limits.torque_rate,
            "max_torque_rate": round(run_.max_torque_rate(), 6),
            "clipped_steps": run_.clipped_steps,
            "rate_limited_steps": run_.rate_limited_steps,
        },
        "tracked_s": round(run_.t_track_end, 6),
        "last_speed": round(float(np.max(np.abs(run_.result.v[-1]))), 6)
        if len(run_.result.t)
        else 0.0,
    }
    window = min(t_after, 0.5 * run_.t_track_end)
    out["window_start_s"] = window
    # the safety layer's: the share of periods it acts on (none known for an unlimited one)
    rate_limit = run_.limits.torque_rate if math.isfinite(run_.limits.torque_rate) else None
    if len(tracked.t) < 4:
        return out
    if tracked.x_error.shape[1]:
        m = task_metrics(tracked, t_start=window, rate_limit=rate_limit)
        pose = tracked.x_error.shape[1] == 6
        out.update(
            position_rms_mm=round(1e3 * m.position_rms, 6),
            position_max_mm=round(1e3 * m.position_max, 6),
            orientation_rms_deg=round(math.degrees(m.orientation_rms), 6) if pose else None,
            max_abs_torque=_rounded(m.max_abs_torque),
            max_torque_rate=_rounded(m.max_torque_rate),
            rate_limit_share=_share(m.rate_limit_share),
        )
    else:
        j = tracking_metrics(tracked, t_start=window, rate_limit=rate_limit)
        out.update(
            rms_deg=_rounded(j.rms_error, 180.0 / math.pi),
            max_deg=_rounded(j.max_error, 180.0 / math.pi),
            max_abs_torque=_rounded(j.max_abs_torque),
            torque_variation_per_s=_rounded(j.torque_variation_per_s),
            max_torque_rate=_rounded(j.max_torque_rate),
            rate_limit_share=_share(j.rate_limit_share),
        )
    return out


def _interface(args: argparse.Namespace) -> tuple[RobotInterface, Robot]:
    """The interface `--interface` names, and the controller's model of its arm."""
    if args.interface == "franka":
        if not args.robot_ip:
            raise ConfigurationError("--interface franka needs --robot-ip (127.0.0.1: franky-sim)")
        robot = load_franka_robot(args.robot, args.lock, load_geometry=not args.no_html)
        return FrankaInterface(args.robot_ip, realtime=args.realtime, recover=args.recover), robot
    from smc_pin.plants import make_plant

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        robot = load_robot(args.robot, args.lock, load_geometry=not args.no_html)
    from smc_pin.simulation.tracking import payload_past_last_joint

    carried = payload_past_last_joint(robot, args.sim_payload) if args.sim_payload else robot
    plant = make_plant(carried, args.plant)
    sim = SimInterface(
        plant,
        robot.home(),
        sensor=sensor_from_name(args.sensor),
        compensates_gravity=args.sim_gravity,
        pace=args.sim_pace,
    )
    return sim, robot


def _dry_run(loop: ControlLoop, interface: RobotInterface, out: Path) -> int:
    """Read the start, check the plan, print it and its peaks, plot them; send nothing."""
    with interface:
        start = interface.start_state()
    plan = loop.plan(start.q, check=False)
    if plan is None:
        print("dry run: no pre-flight for this controller")
        return 0
    summary = plan.summary()
    (out / "plan.json").write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    figure = plan.plot(out / "plan.png")
    print(f"dry run from q0 = {_rounded(start.q)}: {summary['duration_s']} s planned")
    print(
        f"{'joint':>24} {'peak |v|':>9} {'peak |a|':>9} {'peak |τ|':>9} {'clip':>8} {'peak |τ̇|':>9}"
    )
    for j, name in enumerate(summary["joints"]):
        print(
            f"{name:>24} {summary['peak_velocity'][j]:9.4f} {summary['peak_acceleration'][j]:9.4f}"
            f" {summary['peak_torque'][j]:9.3f} {summary['torque_limit'][j]:8.3f}"
            f" {summary['peak_torque_rate'][j]:9.2f}"
        )
    print(f"torque rate limit {summary['torque_rate_limit']} N·m/s; wrote {figure}, plan.json")
    try:
        loop.plan(start.q, check=True)
    except SmcPinError as exc:
        print(f"REFUSED: {exc}", file=sys.stderr)
        return 1
    print("the plan passes the pre-flight")
    return 0


def run(args: argparse.Namespace) -> int:
    """Connect, check the plan, track, stop at rest, ramp down, stop; write the log.

    Exit 0 when the run completed (the arm at rest), 1 on a violation or error, 3 when the
    arm was not at rest after the hold, 130 on Ctrl-C; a refused plan is an `SmcPinError`
    (exit 2, nothing sent).
    """
    start = time.perf_counter()
    interface, robot = _interface(args)
    controller, reference, desc = _build(args, robot, interface)
    robot_rate = float(interface.torque_rate_limit)
    default_rate = robot_rate - TORQUE_RATE_MARGIN if math.isfinite(robot_rate) else math.inf
    limits = SafetyLimits.for_robot(
        robot,
        effort_fraction=args.effort_fraction,
        torque_rate=default_rate if args.torque_rate is None else args.torque_rate,
        position_margin=args.position_margin,
        velocity_fraction=args.velocity_fraction,
        ramp_time=args.ramp_time,
    )
    controller_name = type(controller).__name__ + ".auto"
    loop = ControlLoop(
        interface,
        controller,
        reference,
        args.duration,
        safety=limits,
        soft_start=args.soft_start,
        stop_time=args.stop_time,
        hold_time=args.hold_time,
        start_envelope=args.envelope,
        max_acceleration=args.max_acceleration,
        payload=args.payload,
        realtime_setup=not args.no_rt_setup,
        progress=not args.quiet,
        info={"robot": robot.name, "controller": controller_name, "trajectory": args.trajectory},
    )
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    if args.dry_run:
        return _dry_run(loop, interface, out)
    result_run = loop.run()
    t_after = 2.0 if desc["space"] == "cartesian" else 3.0
    metrics: dict[str, Any] = {
        "robot": robot.name,
        "interface": args.interface,
        "robot_ip": args.robot_ip,
        "realtime": args.realtime,
        "controller": controller_name,
        "sensor": interface.sensor_model().__class__.__name__,
        "trajectory": args.trajectory,
        **desc,
        "duration_s": args.duration,
        "control_dt_s": interface.control_period,
        "realtime_setup": result_run.result.info.get("realtime", {}),
        **run_metrics(result_run, t_after),
        **page_metrics(args, robot),
    }
    if args.interface == "sim":
        metrics.update(
            plant=args.plant,
            sensor=args.sensor,
            sim_pace=args.sim_pace,
            sim_payload_kg=args.sim_payload,
        )
    if result_run.plan is not None:
        metrics["plan"] = result_run.plan.summary()
    (out / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n", encoding="utf-8")
    result = result_run.result
    result.save(out / "result.npz")
    result_run.timing.save(out / "timing.npz")
    result_run.timing.plot(out / "timing.png")
    if desc["space"] == "cartesian":
        figures = plot_task_run(result, out, prefix="run", joint_names=robot.joint_names)
    else:
        figures = plot_run(result, out, prefix="run", joint_names=robot.joint_names)
    html = show_run(args, robot, result, out / "track.html") if len(result.t) > 1 else None
    timing = metrics["timing"]
    stop = result_run.stop
    if "rms_deg" in metrics:
        accuracy = f"worst RMS {max(metrics['rms_deg']):.3f} deg"
    elif "position_rms_mm" in metrics:
        accuracy = f"position RMS {metrics['position_rms_mm']:.3f} mm"
    else:
        accuracy = "too short for metrics"
    rt = metrics["realtime_setup"]
    print(f"real-time setup: {rt.get('gc')}; {rt.get('cpu')}; {rt.get('scheduler')}")
    print(
        f"{robot.name} {args.trajectory}: {stop.kind} ({stop.reason}) at "
        f"t = {stop.t_event:.3f} s; {accuracy} (t >= {metrics['window_start_s']:g} s); "
        f"last speed {metrics['last_speed']:.4f} rad/s; "
        f"compute p99 {timing['compute_us_p99']} us, missed ticks {timing['missed_ticks']}, "
        f"success rate min {timing['control_command_success_rate_min']}"
    )
    print(
        f"wrote {out / 'metrics.json'}, result.npz, timing.npz, timing.png and {len(figures)} "
        f"figures to {out}/ in {time.perf_counter() - start:.1f} s"
        + (f"; animation: {html}" if html else "")
    )
    write_folder_report(args, out)
    return EXIT_CODES[stop.kind]
