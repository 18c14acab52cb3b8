"""`smc-pin identify`: excite the arm, record, identify, validate on a second excitation.

The excitation is planned and checked by the pre-flight (`--dry-run`: only that), tracked by
`JointSMC.auto` through the same robot loop as `smc-pin run`, and the joint torque the robot
measures (Franka: `tau_J`) identified; a second excitation (another seed) is held out. Writes
`identified.urdf` (or `payload.json`), `identification.json` (the model and what it scored:
method, condition numbers, held-out errors per joint, the payload, `targets`) and
`residuals.png`. See docs/identification.md.
"""

from __future__ import annotations

import argparse
import json
import math
import shlex
import sys
import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from smc_pin.cli.plant_options import add_plant_arguments, sensor_from_name
from smc_pin.cli.report import add_report_argument, write_folder_report
from smc_pin.errors import ConfigurationError, SmcPinError
from smc_pin.hardware import FrankaInterface, RobotInterface, SafetyLimits, SimInterface
from smc_pin.hardware.preflight import check_plan
from smc_pin.identification.plant import PAYLOAD_COM, drive_plant

__all__ = ["add_parser", "identify_command"]

_DESCRIPTION = (
    "Plan an excitation (a Fourier series per joint optimised for the condition number), check "
    "it with the pre-flight, track it with JointSMC.auto through the robot loop, identify the "
    "base parameters with the controller's regressor (rotor inertia and friction included), "
    "validate on a second excitation, and write identified.urdf (or payload.json), "
    "identification.json, residuals.png and report.html."
)


def add_parser(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Register `identify`."""
    parser = subparsers.add_parser(
        "identify",
        help="identify the arm (or its payload) from an optimised excitation",
        description=_DESCRIPTION,
    )
    parser.add_argument("--robot", required=True, help="the arm's URDF, or a name of `robots`")
    parser.add_argument("--interface", choices=("sim", "franka"), default="sim")
    parser.add_argument("--robot-ip", default=None, help="franka: the robot's FCI address")
    parser.add_argument("--realtime", choices=("enforce", "ignore"), default="enforce")
    parser.add_argument("--lock", action="append", default=[], help="a joint to lock (repeat)")
    sim = parser.add_argument_group("--interface sim")
    add_plant_arguments(sim)
    sim.add_argument("--sim-pace", choices=("wall", "free"), default="wall")
    sim.add_argument(
        "--sim-payload", type=float, default=1.5, help="--payload-only: the payload [kg]"
    )
    sim.add_argument(
        "--torque-noise", type=float, default=0.05, help="the simulated torque sensor's σ [N·m]"
    )
    parser.add_argument("--payload-only", action="store_true", help="identify a payload only")
    parser.add_argument(
        "--reference", type=Path, default=None,
        help="--payload-only on a real robot: identification.json of the arm without it",
    )  # fmt: skip
    parser.add_argument("--duration", type=float, default=30.0, help="excitation [s]")
    parser.add_argument(
        "--scale", type=float, default=1.0,
        help="multiply the planned amplitude (above 1 it may leave the limits: refused)",
    )  # fmt: skip
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--dry-run", action="store_true", help="only plan and pre-flight")
    parser.add_argument("--out", type=Path, default=Path("out/identify"))
    parser.add_argument("--quiet", action="store_true")
    add_report_argument(parser)
    parser.set_defaults(func=identify_command)


def _interface(args: argparse.Namespace, robot: Any, payload: float) -> RobotInterface:
    if args.interface == "franka":
        if not args.robot_ip:
            raise ConfigurationError("--interface franka needs --robot-ip (127.0.0.1: franky-sim)")
        return FrankaInterface(args.robot_ip, realtime=args.realtime)
    return SimInterface(
        drive_plant(robot, args.plant, payload), robot.home(),
        sensor=sensor_from_name(args.sensor), pace=args.sim_pace,
    )  # fmt: skip


def _load(args: argparse.Namespace) -> Any:
    if args.interface == "franka":
        from smc_pin.cli.run import load_franka_robot

        return load_franka_robot(args.robot, args.lock)
    from smc_pin.robot import load_robot

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return load_robot(args.robot, args.lock, load_geometry=False)


def _plot_residuals(path: Path, names: list[str], t: np.ndarray, measured: np.ndarray,
                    predicted: np.ndarray) -> Path:  # fmt: skip
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(names)
    fig, axes = plt.subplots(n, 1, figsize=(9, 1.6 * n + 1), sharex=True)
    for j, ax in enumerate(np.atleast_1d(axes)):
        ax.plot(t, measured[:, j], lw=1, label="measured")
        ax.plot(t, predicted[:, j], lw=1, ls="--", label="identified")
        ax.plot(t, measured[:, j] - predicted[:, j], lw=0.8, label="residual")
        ax.set_ylabel(f"{names[j]}\n[N·m]", fontsize=7)
    np.atleast_1d(axes)[0].legend(fontsize=7, ncol=3)
    np.atleast_1d(axes)[-1].set_xlabel("t [s] (held-out excitation)")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def identify_command(args: argparse.Namespace) -> int:
    """Plan, pre-flight, excite, identify, validate, write. Exit 1 on a refused dry run."""
    from smc_pin.identification import Identification, excitation, identify, identify_payload
    from smc_pin.identification.session import finite, nominal_prediction_error, record

    start = time.perf_counter()
    robot = _load(args)
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    payload_mass = args.sim_payload if args.payload_only else 0.0
    interface = _interface(args, robot, 0.0 if args.payload_only else payload_mass)
    rate = float(interface.torque_rate_limit)
    limits = SafetyLimits.for_robot(
        robot, torque_rate=rate - 1.0 if math.isfinite(rate) else math.inf
    )
    with interface:
        q0 = interface.start_state().q
    gravity = interface.compensates_gravity
    plans = [
        excitation(
            robot,
            args.duration,
            q0=q0,
            limits=limits,
            compensates_gravity=gravity,
            seed=args.seed + k,
        )
        for k in range(2)
    ]
    trajectories = [p.trajectory.scaled(args.scale) for p in plans]
    t_plan = np.arange(0.0, trajectories[0].duration + 0.5e-3, 1e-3)
    d, v, a = trajectories[0].sample(t_plan)
    plan = check_plan(robot, t_plan, q0 + d, v, a, limits, compensates_gravity=gravity,
                      check=False)  # fmt: skip
    summary = plan.summary()
    summary["condition_number"] = plans[0].condition_number
    summary["random_condition_number"] = plans[0].random_condition_number
    (out / "plan.json").write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    print(
        f"excitation: {trajectories[0].duration:g} s, condition number "
        f"{plans[0].condition_number:.1f} "
        f"(random multi-sine {plans[0].random_condition_number:.1f})"
    )
    try:
        check_plan(robot, t_plan, q0 + d, v, a, limits, compensates_gravity=gravity)
    except SmcPinError as exc:
        print(f"REFUSED: {exc}", file=sys.stderr)
        return 1
    if args.dry_run:
        print("the plan passes the pre-flight (dry run: nothing sent)")
        return 0
    noise = args.torque_noise if args.interface == "sim" else 0.0
    # a differenced, filtered velocity lags the torque: identify from the positions then
    lagging = interface.sensor_model().velocity == "difference"
    records = []
    # a payload needs the run without it (sim) or nothing more (a reference file): one run
    for k, traj in enumerate(trajectories[:1] if args.payload_only else trajectories):
        iface = (
            interface
            if k == 0
            else _interface(args, robot, 0.0 if args.payload_only else payload_mass)
        )
        run = record(iface, robot, traj, torque_noise=noise, limits=limits, seed=k,
                     progress=not args.quiet)  # fmt: skip
        records.append(run[0])
        records[-1].save(str(out / ("train.npz" if k == 0 else "held_out.npz")))
    report: dict[str, Any] = {
        "robot": robot.name,
        "command": shlex.join(["smc-pin", *getattr(args, "argv", [])]),  # to run it again
        "interface": args.interface,
        "torque": "tau_J" if args.interface == "franka" else "the torque on the simulated joints",
        "excitation_s": args.duration,
        "excitation_condition_number": plans[0].condition_number,
        "random_multisine_condition_number": plans[0].random_condition_number,
    }
    targets: list[dict[str, Any]] = []
    if args.payload_only:
        if args.interface == "franka":
            if args.reference is None:
                raise ConfigurationError("--payload-only on a robot needs --reference FILE")
            ref: Any = Identification.load(args.reference, robot)
            loaded = records[0]
        else:
            first = records[0]  # (t, q, tau, v) without it
            ref = (first.t, first.q, first.tau, None if lagging else first.v)
            loaded = record(_interface(args, robot, payload_mass), robot, trajectories[0],
                            torque_noise=noise, limits=limits, seed=2)[0]  # fmt: skip
        found = identify_payload(robot, loaded.t, loaded.q, loaded.tau, None if lagging else
                                 loaded.v, reference=ref)  # fmt: skip
        (out / "payload.json").write_text(json.dumps(found.to_dict(), indent=2) + "\n")
        report["payload"] = {  # the report page's shape (docs/report.md), then the rest
            "mass_kg": found.mass,
            "mass_std_kg": None if found.std is None else found.std.mass,
            "com_m": found.com.tolist(),
            "com_std_m": None if found.std is None else found.std.com.tolist(),
            **found.to_dict(),
        }
        if args.interface == "sim":
            err = abs(found.mass - payload_mass) / payload_mass
            com_err = float(np.linalg.norm(found.com - np.array(PAYLOAD_COM)))
            targets += [
                {"name": "payload mass error", "value": err, "limit": 0.01, "unit": "1",
                 "met": err <= 0.01},
                {"name": "payload centre of mass error", "value": com_err, "limit": 0.002,
                 "unit": "m", "met": com_err <= 0.002},
            ]  # fmt: skip
        report["targets"] = targets
        (out / "identification.json").write_text(json.dumps(report, indent=2) + "\n")
        print(
            f"payload {found.mass:.4f} kg at {np.round(found.com, 4)} m; wrote {out}/payload.json"
        )
        write_folder_report(args, out)
        return 0
    train, held = records
    v_train, v_held = (None, None) if lagging else (train.v, held.v)
    ident = identify(robot, train.t, train.q, train.tau, v_train)
    errors = ident.prediction_error(held.t, held.q, held.tau, v_held)
    urdf_errors = nominal_prediction_error(robot, held.t, held.q, held.tau, v_held)
    ident.to_urdf(out / "identified.urdf")
    worst, ratio = float(np.max(errors)), float(np.min(urdf_errors / np.maximum(errors, 1e-12)))
    targets += [
        {"name": "held-out torque error, worst joint", "value": worst, "limit": 0.02,
         "unit": "1", "met": worst <= 0.02},
        {"name": "URDF's error / identified, worst joint", "value": finite(ratio),
         "limit": 10.0, "unit": "1", "met": ratio >= 10.0},
        {"name": "physically consistent", "value": ident.physically_consistent, "limit": True,
         "unit": "", "met": bool(ident.physically_consistent)},
        {"name": "excitation condition number / random multi-sine's",
         "value": plans[0].condition_number / plans[0].random_condition_number,
         "limit": 1.0 / 3.0, "unit": "1",
         "met": plans[0].condition_number <= plans[0].random_condition_number / 3.0},
    ]  # fmt: skip
    measured, predicted = ident.residuals(held.t, held.q, held.tau, v_held, rate=100.0)
    report.update(
        held_out={  # the report page's shape (docs/report.md)
            "joints": robot.joint_names,
            "rms_error": np.sqrt(np.mean((predicted - measured) ** 2, axis=0)).tolist(),
            "unit": "N·m",
            "relative_error": errors.tolist(),
            "urdf_relative_error": urdf_errors.tolist(),
        },
        held_out_error=errors.tolist(),
        urdf_held_out_error=urdf_errors.tolist(),
        extras={name: ident.extra(name).tolist() for name in ident.extras},
        targets=targets,
        wall_time_s=round(time.perf_counter() - start, 1),
    )
    ident.save(out / "identification.json", report)
    _plot_residuals(out / "residuals.png", robot.joint_names,
                    np.arange(measured.shape[0]) / 100.0, measured, predicted)  # fmt: skip
    print(
        f"{robot.name}: held-out error per joint {np.round(100 * errors, 2).tolist()} % (URDF "
        f"{np.round(100 * urdf_errors, 1).tolist()} %); consistent {ident.physically_consistent}; "
        f"wrote identified.urdf, identification.json, residuals.png to {out}/ in "
        f"{time.perf_counter() - start:.1f} s"
    )
    write_folder_report(args, out)
    return 0
