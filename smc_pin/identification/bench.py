"""The identification targets, measured: `python -m smc_pin.identification.bench`.

Per arm, on `drive_plant` (MuJoCo with franky-sim's FR3 rotor inertia, damping and stick-slip
friction, unknown to the identification), each run tracked by `JointSMC.auto` through the
robot loop (`record`, `SimInterface` at free pace):

1. `excitation`: its condition number against a random multi-sine's, and its time;
2. 30 s recorded as a Franka would (exact q, measured q̇, torque + 0.05 N·m): `identify`, the
   held-out error per joint on a second excitation, the URDF's, consistency, the URDF file;
3. the same under `SensorModel.realistic()` (positions only: `v=None`);
4. payloads (difference method) of 0.5, 1.5 and 3 kg at `PAYLOAD_COM`;
5. closing the loop: `JointSMC.auto(..., nominal=identification)` against `JointSMC.auto` on
   the same plant, a 10 s sinusoid (0.3 rad, 0.25 Hz), under `LOOP_SETTINGS`: chattering
   index (the total variation of the torque per second, summed over joints, second half),
   rate-limit share, RMS;
6. FIGAROH's pipeline on the same recordings, if installed.

Writes a JSON (`--out`) and prints a table. Timings are wall times on whatever the machine does
meanwhile: the load average is recorded beside them.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["LOOP_SETTINGS", "bench_arm", "loop_comparison", "main"]

LOOP_SECONDS = 10.0


def _load(name: str) -> Any:
    from smc_pin.robot import load_robot

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return load_robot(name, load_geometry=False)


def _record(robot: Any, traj: Any, *, payload: float = 0.0, realistic: bool = False,
            seed: int = 0) -> Any:  # fmt: skip
    from smc_pin.hardware import SimInterface
    from smc_pin.identification.plant import drive_plant
    from smc_pin.identification.session import record
    from smc_pin.sensing import SensorModel

    sensor = SensorModel.realistic() if realistic else None
    iface = SimInterface(drive_plant(robot, "mujoco", payload), traj.q0, sensor=sensor,
                         pace="free", seed=seed)  # fmt: skip
    return record(iface, robot, traj, torque_noise=0.05, seed=seed)[0]


#: the loop comparison's sensing and drive: exact; Franka's (measured q and dq, the torque one
#: period late, its 1000 N·m/s rate limit); `SensorModel.realistic()` with that rate limit
LOOP_SETTINGS = ("exact", "franka", "realistic")


def loop_comparison(robot: Any, ident: Any, setting: str) -> dict[str, Any]:
    """`auto` from the URDF against `auto(nominal=ident)` on the drive plant (docstring, 5)."""
    from smc_pin.controllers import JointSMC
    from smc_pin.identification.plant import drive_plant
    from smc_pin.sensing import FRANKA_TORQUE_RATE_LIMIT, ActuatorModel, SensorModel
    from smc_pin.simulation import simulate, tracking_metrics
    from smc_pin.trajectories import SinusoidTrajectory

    sensor = {
        "exact": None,
        "franka": SensorModel(velocity="measured", delay_periods=1),
        "realistic": SensorModel.realistic(),
    }[setting]
    actuator = (
        None
        if setting == "exact"
        else ActuatorModel(
            effort_limit=tuple(float(x) for x in robot.effort_limit),
            torque_rate_limit=FRANKA_TORQUE_RATE_LIMIT,
        )
    )
    rate = None if actuator is None else actuator.rate_vector(robot.nv)
    q_ref = robot.home()
    reference = SinusoidTrajectory(q_ref, 0.3, 0.25, model=robot.model)
    out: dict[str, Any] = {}
    for label, nominal in (("urdf", None), ("identified", ident)):
        extra = {} if nominal is None else {"nominal": nominal}
        ctrl = JointSMC.auto(robot, 1e-3, q_ref=q_ref, sensor=sensor, actuator=actuator, **extra)
        plant = drive_plant(robot, "mujoco")
        try:
            result = simulate(plant, ctrl, reference, LOOP_SECONDS, q0=q_ref, sensor=sensor,
                              actuator=actuator, progress=False)  # fmt: skip
        finally:
            plant.close()
        m = tracking_metrics(result, LOOP_SECONDS / 2, rate_limit=rate)
        share = m.rate_limit_share
        out[label] = {
            "rms_deg": math.degrees(float(np.max(m.rms_error))),
            "chattering": float(np.sum(m.torque_variation_per_s)),
            "rate_limit_share": float(np.nanmax(share)) if np.any(np.isfinite(share)) else 0.0,
            "max_torque_rate": float(np.max(m.max_torque_rate)),
            "eta_max": float(np.max(result.eta[-1])),
        }
    u, i = out["urdf"], out["identified"]
    out["chattering_ratio"] = u["chattering"] / max(i["chattering"], 1e-12)
    out["rms_ratio"] = u["rms_deg"] / max(i["rms_deg"], 1e-12)
    out["met"] = {
        "chattering >= 2x lower": out["chattering_ratio"] >= 2.0,
        "rate-limit share no higher": i["rate_limit_share"] <= u["rate_limit_share"] + 1e-12,
        "RMS equal or better": i["rms_deg"] <= u["rms_deg"] * 1.0001,
    }
    return out


def bench_arm(name: str, *, payloads: tuple[float, ...] = (), figaroh: bool = True,
              loop: bool = True) -> dict[str, Any]:  # fmt: skip
    """Every measurement of the module's docstring for one arm."""
    from smc_pin.identification import excitation, identify, identify_payload
    from smc_pin.identification.plant import PAYLOAD_COM
    from smc_pin.identification.session import nominal_prediction_error

    robot = _load(name)
    row: dict[str, Any] = {"robot": name, "load_average": os.getloadavg()}
    start = time.perf_counter()
    plans = [excitation(robot, 30.0, seed=k) for k in range(2)]
    row["excitation_s"] = (time.perf_counter() - start) / 2
    row["condition_number"] = plans[0].condition_number
    row["random_condition_number"] = plans[0].random_condition_number
    start = time.perf_counter()
    train, held = (_record(robot, p.trajectory, seed=k) for k, p in enumerate(plans))
    row["record_s"] = time.perf_counter() - start
    start = time.perf_counter()
    ident = identify(robot, train.t, train.q, train.tau, train.v)
    row["identify_s"] = time.perf_counter() - start
    row["held_out_error"] = ident.prediction_error(held.t, held.q, held.tau, held.v).tolist()
    row["urdf_error"] = nominal_prediction_error(robot, held.t, held.q, held.tau, held.v).tolist()
    row["physically_consistent"] = ident.physically_consistent
    import tempfile

    from smc_pin.robot import load_robot

    with tempfile.TemporaryDirectory() as tmp:
        path = ident.to_urdf(Path(tmp) / "identified.urdf")
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            load_robot(path, load_geometry=False)
        row["urdf_warnings"] = [str(w.message) for w in caught]
    real = [_record(robot, p.trajectory, realistic=True, seed=k) for k, p in enumerate(plans)]
    ident_r = identify(robot, real[0].t, real[0].q, real[0].tau, None)
    row["realistic_error"] = ident_r.prediction_error(real[1].t, real[1].q, real[1].tau).tolist()
    row["payloads"] = []
    for mass in payloads:
        carried = _record(robot, plans[0].trajectory, payload=mass, seed=5)
        found = identify_payload(robot, carried.t, carried.q, carried.tau, carried.v,
                                 reference=(train.t, train.q, train.tau, train.v))  # fmt: skip
        row["payloads"].append({
            "true_kg": mass,
            "mass_error": abs(found.mass - mass) / mass,
            "com_error_m": float(np.linalg.norm(found.com - np.array(PAYLOAD_COM))),
            **found.to_dict(),
        })  # fmt: skip
    if loop:
        for setting in LOOP_SETTINGS:
            row[f"loop_{setting}"] = loop_comparison(robot, ident, setting)
    if figaroh:
        try:
            from smc_pin.identification.figaroh_compare import figaroh_identify

            fig = figaroh_identify(robot, (train.t, train.q, train.tau), (held.t, held.q, held.tau))
            row["figaroh"] = {"held_out_error": fig.held_out_error.tolist(),
                              "condition_number": fig.condition_number, "n_base": fig.n_base,
                              "seconds": fig.seconds}  # fmt: skip
        except Exception as exc:  # an optional extra: report why it did not run
            row["figaroh"] = {"error": f"{type(exc).__name__}: {exc}"}
    row["n_base"] = ident.n_base
    return row


def _pct(values: Any) -> str:
    return ", ".join(f"{100 * v:.2f}" for v in values)


def main(argv: list[str] | None = None) -> int:
    """Run the bench for the arms asked; write the JSON; print the table."""
    parser = argparse.ArgumentParser(prog="python -m smc_pin.identification.bench")
    parser.add_argument("--robots", default="ur5,panda,xarm7,z1")
    parser.add_argument("--payload-robots", default="panda")
    parser.add_argument("--no-figaroh", action="store_true")
    parser.add_argument("--no-loop", action="store_true")
    parser.add_argument("--out", type=Path, default=Path("identification_bench.json"))
    args = parser.parse_args(argv)
    rows = []
    payload_robots = set(args.payload_robots.split(",")) if args.payload_robots else set()
    for name in args.robots.split(","):
        masses = (0.5, 1.5, 3.0) if name in payload_robots else ()
        row = bench_arm(name, payloads=masses, figaroh=not args.no_figaroh, loop=not args.no_loop)
        rows.append(row)
        args.out.write_text(json.dumps(rows, indent=2) + "\n", encoding="utf-8")
        print(f"{name}: held-out % [{_pct(row['held_out_error'])}], URDF % "
              f"[{_pct(row['urdf_error'])}], realistic % [{_pct(row['realistic_error'])}], "
              f"cond {row['condition_number']:.1f} / {row['random_condition_number']:.1f}, "
              f"excitation {row['excitation_s']:.1f} s, identify {row['identify_s']:.1f} s, "
              f"load {row['load_average'][0]:.1f}", flush=True)  # fmt: skip
        for key in (f"loop_{setting}" for setting in LOOP_SETTINGS):
            if key in row:
                print(f"  {key}: {json.dumps(row[key])}", flush=True)
        for p in row["payloads"]:
            print(f"  payload {p['true_kg']} kg: mass error {100 * p['mass_error']:.2f} %, "
                  f"com error {1e3 * p['com_error_m']:.2f} mm", flush=True)  # fmt: skip
        if "figaroh" in row:
            print(f"  figaroh: {json.dumps(row['figaroh'])}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
