"""Validation on engines smc_pin did not write, under the sensing a real arm gives.

One table: engine (pinocchio, mujoco, pybullet) × sensing (exact, realistic) × arm (ur5, panda,
xarm7, z1, the paper arm) × controller (SMC with bound estimation, classic SMC with fixed
bounds, Slotine–Li adaptive, computed torque), plus the Cartesian pose circle on panda and ur5
(SMC, classic SMC, task-space computed torque). Every law sees the same sensing; under
realistic sensing every law acts on the same delay-compensating `StateObserver` that
`auto(sensor=...)` builds into the SMC, so the table compares the laws, not the observer. The
row `SMC, no observer` is the SMC with plain `auto()` gains fed the raw sensor, the failure
the observer removes.

Joint scenario (the `auto` target): per-joint sinusoids of 0.4 rad at 0.25 Hz about the middle
of the ranges from a 0.1 rad error, an unknown 2 kg point mass 5 cm past the last joint (the
paper arm: the paper's 0.5 kg load at the tip of link 2), control at 1 kHz, the engine at
10 kHz (at 500 Hz: 5 kHz, a tenth of the period); worst-joint RMS and max error over
`t ≥ 3 s` of 6 s. Cartesian: a 5 cm-radius circle at 0.5 Hz from `home`, pose mode, an
unknown 1 kg payload; position RMS and max over `t ≥ 2 s` of 5 s.

Every cell drives the arm through a drive with a torque-rate limit of 1000 N·m/s (libfranka's
`kMaxTorqueRate`; Panda: `ActuatorModel.franka()`, 87/12 N·m), applied on the plant's side, and
every law is built for it (`actuator=`): the rate-aware `auto` for the SMCs, the same
`TorqueState` for the others. Each row reports the controller's own output over the
whole run: its max torque rate (worst joint, the start included from the held torque) and the
share of periods at the rate limit. Beyond the table of engines and sensings (scenario
`tracking`), on MuJoCo under realistic sensing: the joint scenario at 500 Hz (a UR's direct
torque interface); `reaching`: sinusoids of 0.3 rad at 0.25 Hz with phases 0.9·i about `home`,
the arm starting at rest at home (up to 0.29 rad off the path), worst-joint RMS over
`t ≥ 3 s` of 6 s and the largest error of the run against the largest initial one; `rotor`:
the Panda joint scenario with rotor inertia 0.1 kg·m², damping 1 N·m·s/rad and Coulomb friction
0.5 N·m on every joint in MuJoCo, none of it known to the controllers.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from smc_pin.controllers import (
    CartesianSMC,
    Controller,
    JointSMC,
    StateEstimator,
    arm_controller,
    arm_estimator,
)
from smc_pin.errors import SmcPinError
from smc_pin.plants import ENGINES, Friction, make_plant
from smc_pin.regressor import SlotineLiRegressor
from smc_pin.robot import Robot, load_robot
from smc_pin.sensing import FRANKA_TORQUE_RATE_LIMIT, ActuatorModel, SensorModel
from smc_pin.simulation import simulate, task_metrics, tracking_metrics
from smc_pin.simulation.tracking import payload_past_last_joint
from smc_pin.trajectories import CircleTrajectory, SinusoidTrajectory, frame_pose

__all__ = [
    "SCENARIOS",
    "VALIDATION_ARMS",
    "VALIDATION_CONTROLLERS",
    "VALIDATION_TARGETS",
    "ValidationCell",
    "ValidationSpec",
    "render_markdown",
    "run_cell",
    "run_validation",
    "validation_specs",
    "validation_targets",
]

VALIDATION_ARMS = ("ur5", "panda", "xarm7", "z1", "su_leung_2link")
TARGET_ARMS = ("ur5", "panda", "z1", "xarm7")
SCENARIOS = ("tracking", "reaching", "rotor")
ROTOR_ARMATURE = 0.1
"""The `rotor` scenario's rotor inertia on every joint [kg·m²] (unknown to the controllers)."""
ROTOR_FRICTION = Friction(viscous=1.0, coulomb=0.5)
"""The `rotor` scenario's damping [N·m·s/rad] and Coulomb friction [N·m] on every joint."""
RATE_LIMIT = FRANKA_TORQUE_RATE_LIMIT
"""The drive's torque-rate limit in every cell [N·m/s]."""
CARTESIAN_ARMS = ("panda", "ur5")
SENSINGS = ("exact", "realistic")
NO_OBSERVER = "SMC, no observer"
VALIDATION_CONTROLLERS = (
    "SMC bound estimation",
    NO_OBSERVER,
    "classic SMC",
    "Slotine-Li adaptive",
    "computed torque",
    "task computed torque",
)
#: (text, space, scenario, control_dt, arms, limit [deg or mm]) on MuJoCo, realistic sensing, SMC
_ON_MUJOCO = "MuJoCo, realistic sensing, SMC:"
VALIDATION_TARGETS: tuple[tuple[str, str, str, float, tuple[str, ...], float], ...] = (
    (f"{_ON_MUJOCO} 1 kHz worst-joint RMS <= 0.1 deg", "joint", "tracking", 1e-3,
     ("ur5", "panda", "z1"), 0.1),
    (f"{_ON_MUJOCO} 1 kHz worst-joint RMS <= 0.5 deg", "joint", "tracking", 1e-3, ("xarm7",), 0.5),
    (f"{_ON_MUJOCO} 500 Hz worst-joint RMS <= 0.2 deg", "joint", "tracking", 2e-3,
     ("ur5", "panda", "z1"), 0.2),
    (f"{_ON_MUJOCO} 500 Hz worst-joint RMS <= 1.0 deg", "joint", "tracking", 2e-3, ("xarm7",), 1.0),
    (f"{_ON_MUJOCO} pose-circle position RMS <= 0.3 mm", "cartesian", "tracking", 1e-3,
     CARTESIAN_ARMS, 0.3),
    (f"{_ON_MUJOCO} reaching, RMS after 3 s <= 0.5 deg", "joint", "reaching", 1e-3, TARGET_ARMS,
     0.5),
    (f"{_ON_MUJOCO} rotor inertia and friction, RMS <= 0.25 deg", "joint", "rotor", 1e-3,
     ("panda",), 0.25),
)  # fmt: skip


@dataclass(frozen=True)
class ValidationSpec:
    """One cell to run: a space, an arm, an engine, a sensing, a controller, a scenario, a rate."""

    space: str
    arm: str
    engine: str
    sensing: str
    controller: str
    duration: float
    t_after: float
    scenario: str = "tracking"
    control_dt: float = 1e-3


@dataclass(frozen=True)
class ValidationCell:
    """One cell of the validation table.

    Attributes:
        space: `"joint"` or `"cartesian"`.
        arm: the robot's name.
        engine: the plant's engine.
        sensing: `"exact"` or `"realistic"` (`SensorModel.realistic()`).
        controller: a name of `VALIDATION_CONTROLLERS`.
        status: `"ok"`, `"diverged"` (a `SimulationError`) or `"failed"` (another error).
        message: the error's message, or "".
        rms: worst-joint RMS [deg] or position RMS [mm] after the transient (NaN if not ok).
        max: max error after the transient, same unit.
        peak_torque: max abs(u) over joints after the transient [N·m].
        chattering: total variation of u per second after the transient, summed over joints
            [N·m/s].
        unit: `"deg"` or `"mm"`.
        wall_s: the run's wall time [s].
        scenario: `"tracking"`, `"reaching"` or `"rotor"` (module docstring).
        control_dt: the control period [s].
        max_torque_rate: the controller's own output, max abs(Δu)/T over the whole run and
            the joints, the start included (from the torque the drive held) [N·m/s].
        rate_limit_share: the largest share over the joints of the periods at the rate limit.
        excursion: the largest joint error of the run over the largest initial one (joint
            space; NaN in Cartesian space).
    """

    space: str
    arm: str
    engine: str
    sensing: str
    controller: str
    status: str
    message: str
    rms: float
    max: float
    peak_torque: float
    chattering: float
    unit: str
    wall_s: float
    scenario: str = "tracking"
    control_dt: float = 1e-3
    max_torque_rate: float = math.nan
    rate_limit_share: float = math.nan
    excursion: float = math.nan

    def as_dict(self) -> dict[str, Any]:
        """JSON-friendly fields (NaN as None)."""
        out = asdict(self)
        return {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in out.items()}


def validation_specs(
    quick: bool = False,
    engines: Sequence[str] = ENGINES,
    arms: Sequence[str] | None = None,
) -> list[ValidationSpec]:
    """Every cell of the table (`quick`: ur5 and the paper arm, 2 s runs, no Cartesian).

    Beyond engine × sensing × arm × controller (`tracking`), on MuJoCo under realistic sensing
    (not `quick`): the SMC at 500 Hz, the `reaching` scenario (every joint controller) on ur5,
    panda, z1 and xarm7, and the `rotor` scenario on the Panda.

    Args:
        quick: the smoke run.
        engines: the engines to run.
        arms: the arms to run (default: all five; quick: ur5 and the paper arm). The Cartesian
            circle runs on those of panda and ur5 among them.
    """
    if arms is None:
        arms = ("ur5", "su_leung_2link") if quick else VALIDATION_ARMS
    duration, t_after = (2.0, 1.0) if quick else (6.0, 3.0)
    joint = [c for c in VALIDATION_CONTROLLERS if c != "task computed torque"]
    specs = []
    for arm in arms:
        for engine in engines:
            for sensing in SENSINGS:
                for ctrl in joint:
                    if ctrl == NO_OBSERVER and sensing == "exact":
                        continue  # the same run as the SMC's
                    specs.append(
                        ValidationSpec("joint", arm, engine, sensing, ctrl, duration, t_after)
                    )
    if not quick and "mujoco" in engines:
        for arm in (a for a in TARGET_ARMS if a in arms):
            specs.append(
                ValidationSpec(
                    "joint", arm, "mujoco", "realistic", "SMC bound estimation", duration,
                    t_after, "tracking", 2e-3,
                )
            )  # fmt: skip
            for ctrl in (c for c in joint if c != NO_OBSERVER):
                specs.append(
                    ValidationSpec(
                        "joint", arm, "mujoco", "realistic", ctrl, duration, t_after, "reaching"
                    )
                )
        if "panda" in arms:
            for ctrl in (c for c in joint if c != NO_OBSERVER):
                specs.append(
                    ValidationSpec(
                        "joint", "panda", "mujoco", "realistic", ctrl, duration, t_after, "rotor"
                    )
                )
    if not quick:
        for arm in (a for a in CARTESIAN_ARMS if a in arms):
            for engine in engines:
                for sensing in SENSINGS:
                    for ctrl in ("SMC bound estimation", "classic SMC", "task computed torque"):
                        specs.append(
                            ValidationSpec("cartesian", arm, engine, sensing, ctrl, 5.0, 2.0)
                        )
    return specs


def _payload(robot: Robot, space: str) -> Robot:
    if robot.name == "su_leung_2link":  # the paper's load: 0.5 kg at the tip of link 2
        return robot.with_payload(0.5, (0.8, 0.0, 0.0), joint="joint2")
    return payload_past_last_joint(robot, 2.0 if space == "joint" else 1.0)


def validation_drive(arm: str) -> ActuatorModel:
    """The drive of every cell: Franka's on the Panda, else a 1000 N·m/s rate limit alone."""
    if arm == "panda":
        return ActuatorModel.franka()
    return ActuatorModel(torque_rate_limit=RATE_LIMIT)


def _controller(
    spec: ValidationSpec,
    robot: Robot,
    q_ref: np.ndarray,
    sensor: SensorModel,
    drive: ActuatorModel,
) -> tuple[Controller, StateEstimator | None]:
    """The controller and the estimator `simulate` runs in front of it (None: built in)."""
    dt = spec.control_dt
    reg = SlotineLiRegressor(robot, "base")
    if spec.controller == "SMC bound estimation":
        if spec.space == "cartesian":
            frame = robot.end_effector_frame
            smc = CartesianSMC.auto(
                reg, frame, "pose", dt, q_ref=q_ref, sensor=sensor, actuator=drive
            )
            return smc, None
        return JointSMC.auto(reg, dt, q_ref=q_ref, sensor=sensor, actuator=drive), None
    if spec.controller == NO_OBSERVER:  # gains for exact positions, fed the raw sensor
        return JointSMC.auto(reg, dt, q_ref=q_ref, actuator=drive), None
    known = None if sensor.is_exact else sensor
    ctrl = arm_controller(
        spec.controller, robot, q_ref, cartesian=spec.space == "cartesian", regressor=reg,
        control_dt=dt, sensor=known, actuator=drive,
    )  # fmt: skip
    return ctrl, arm_estimator(ctrl, reg, q_ref, control_dt=dt, sensor=known, actuator=drive)


def _scenario(spec: ValidationSpec, robot: Robot) -> tuple[Any, np.ndarray, np.ndarray]:
    """`(reference, q0, q_ref)` of the cell's scenario."""
    if spec.space == "cartesian":
        q0 = q_ref = robot.home()
        pose = frame_pose(robot, q_ref, robot.end_effector_frame)
        return CircleTrajectory.from_pose(pose, 0.05, 0.5, plane="xy"), q0, q_ref
    if spec.scenario == "reaching":
        q_ref = robot.home()
        phases = 0.9 * np.arange(robot.nv)
        reference = SinusoidTrajectory(q_ref, 0.3, 0.25, phase=phases, model=robot.model)
        return reference, q_ref.copy(), q_ref
    q_ref = robot.range_center()
    reference = SinusoidTrajectory(q_ref, 0.4, 0.25, model=robot.model)
    q0 = np.asarray(pin.integrate(robot.model, q_ref, np.full(robot.nv, 0.1)))
    return reference, q0, q_ref


def run_cell(spec: ValidationSpec) -> ValidationCell:
    """Run one cell; a diverged or failing run is a recorded outcome, not an exception."""
    start = time.perf_counter()
    unit = "mm" if spec.space == "cartesian" else "deg"
    nan = math.nan
    try:
        robot = load_robot(spec.arm, load_geometry=False)
        sensor = SensorModel.realistic() if spec.sensing == "realistic" else SensorModel()
        reference, q0, q_ref = _scenario(spec, robot)
        drive = validation_drive(spec.arm)
        controller, estimator = _controller(spec, robot, q_ref, sensor, drive)
        truth = _payload(robot, spec.space)
        friction = None
        if spec.scenario == "rotor":
            truth, friction = truth.with_armature(ROTOR_ARMATURE), ROTOR_FRICTION
        plant = make_plant(truth, spec.engine, dt=spec.control_dt / 10, friction=friction)
        try:
            # the drive holds the arm before the first command, as simulate's actuator does
            held = plant.bias_torque(q0, np.zeros(robot.nv))
            controller.hold(held)
            if estimator is not None:
                estimator.hold(held)
            result = simulate(
                plant,
                controller,
                reference,
                spec.duration,
                control_dt=spec.control_dt,
                q0=q0,
                sensor=sensor,
                estimator=estimator,
                actuator=drive,
                progress=False,
            )
        finally:
            plant.close()
    except SmcPinError as exc:
        status = "diverged" if type(exc).__name__ == "SimulationError" else "failed"
        return ValidationCell(
            spec.space, spec.arm, spec.engine, spec.sensing, spec.controller, status,
            str(exc).splitlines()[0], nan, nan, nan, nan, unit, time.perf_counter() - start,
            spec.scenario, spec.control_dt,
        )  # fmt: skip
    excursion = nan
    if spec.space == "cartesian":
        tm = task_metrics(result, spec.t_after)
        rms, mx = 1e3 * tm.position_rms, 1e3 * tm.position_max
        chatter, peak = float(np.sum(tm.torque_variation_per_s)), float(np.max(tm.max_abs_torque))
        rate, share = tm.max_torque_rate, tm.rate_limit_share
    else:
        jm = tracking_metrics(result, spec.t_after)
        rms = math.degrees(float(np.max(jm.rms_error)))
        mx = math.degrees(float(np.max(jm.max_error)))
        chatter, peak = float(np.sum(jm.torque_variation_per_s)), float(np.max(jm.max_abs_torque))
        rate, share = jm.max_torque_rate, jm.rate_limit_share
        initial = float(np.max(np.abs(result.q_error[0])))
        excursion = float(np.max(np.abs(result.q_error))) / initial if initial > 0 else nan
    return ValidationCell(
        spec.space, spec.arm, spec.engine, spec.sensing, spec.controller, "ok", "",
        rms, mx, peak, chatter, unit, time.perf_counter() - start, spec.scenario,
        spec.control_dt, float(np.max(rate)), float(np.nanmax(share)), excursion,
    )  # fmt: skip


def _find(
    cells: Sequence[ValidationCell],
    space: str,
    arm: str,
    engine: str,
    sensing: str,
    ctrl: str,
    scenario: str = "tracking",
    control_dt: float = 1e-3,
) -> ValidationCell | None:
    key = (space, arm, engine, sensing, ctrl, scenario)
    for c in cells:
        if (c.space, c.arm, c.engine, c.sensing, c.controller, c.scenario) == key and math.isclose(
            c.control_dt, control_dt
        ):
            return c
    return None


def _where(cell: ValidationCell) -> str:
    rate = f", {1.0 / cell.control_dt:.0f} Hz" if not math.isclose(cell.control_dt, 1e-3) else ""
    what = "Cartesian" if cell.space == "cartesian" else cell.scenario
    return f"{cell.arm}, {what}{rate}"


def validation_targets(cells: Sequence[ValidationCell]) -> list[dict[str, Any]]:
    """The targets of issue 19 and the reality-gap ones, each measured and met or not."""
    out: list[dict[str, Any]] = []
    smc = "SMC bound estimation"
    for text, space, scenario, dt, arms, limit in VALIDATION_TARGETS:
        for arm in arms:
            cell = _find(cells, space, arm, "mujoco", "realistic", smc, scenario, dt)
            if cell is None:
                continue
            met = cell.status == "ok" and cell.rms <= limit
            out.append({"target": f"{text} ({arm})", "measured": cell.rms, "met": met})
    targeted = [
        c
        for c in cells
        if c.engine == "mujoco" and c.sensing == "realistic" and c.controller == smc
    ]
    for c in targeted:
        out.append(
            {
                "target": f"{_ON_MUJOCO} max torque rate <= {RATE_LIMIT:g} N·m/s on every joint "
                f"at every period ({_where(c)})",
                "measured": c.max_torque_rate,
                "met": c.status == "ok" and c.max_torque_rate <= RATE_LIMIT * (1 + 1e-9),
            }
        )
        out.append(
            {
                "target": f"{_ON_MUJOCO} chattering index <= 1000 N·m/s summed over joints "
                f"({_where(c)})",
                "measured": c.chattering,
                "met": c.status == "ok" and c.chattering <= 1000.0,
            }
        )
    for arm in TARGET_ARMS:
        cell = _find(cells, "joint", arm, "mujoco", "realistic", smc, "reaching")
        if cell is not None:
            out.append(
                {
                    "target": f"{_ON_MUJOCO} reaching, no joint's error above 1.1x the largest "
                    f"initial error ({arm})",
                    "measured": cell.excursion,
                    "met": cell.status == "ok" and cell.excursion <= 1.1,
                }
            )
    for arm in VALIDATION_ARMS:
        pin_cell = _find(cells, "joint", arm, "pinocchio", "exact", smc)
        mj_cell = _find(cells, "joint", arm, "mujoco", "exact", smc)
        if pin_cell is None or mj_cell is None:
            continue
        ratio = mj_cell.rms / pin_cell.rms if pin_cell.rms > 0 else math.nan
        out.append(
            {
                "target": f"exact state: MuJoCo within 1.5x of the Pinocchio plant ({arm})",
                "measured": ratio,
                "met": bool(ratio <= 1.5),
            }
        )
    counted = [c for c in cells if c.controller != NO_OBSERVER]
    bad = [c for c in counted if c.status != "ok"]
    out.append(
        {
            "target": f"no divergence in any cell ({len(counted)} cells; SMC-without-observer "
            "rows excluded: they show the failure)",
            "measured": len(bad),
            "met": not bad,
        }
    )
    fast = [
        c for c in counted if c.status == "ok" and not c.max_torque_rate <= RATE_LIMIT * (1 + 1e-9)
    ]
    out.append(
        {
            "target": f"every law's own output within {RATE_LIMIT:g} N·m/s in every cell "
            f"({len(counted)} cells)",
            "measured": len(fast),
            "met": not fast,
        }
    )
    return out


def _fmt(x: float, unit: str) -> str:
    if math.isnan(x):
        return "—"
    if unit == "deg" or unit == "mm":
        return f"{x:.3g}"
    return f"{x:.3g}"


def validate_command(
    folder: Path, quick: bool, engines: Sequence[str], arms: Sequence[str] | None
) -> str:
    """The `smc-pin validate` command line that makes this run (what validation.md names)."""
    words = ["smc-pin", "validate", "--out", str(folder)]
    if quick:
        words.append("--quick")
    if tuple(engines) != tuple(ENGINES):
        words += ["--engines", *engines]
    if arms is not None:
        words += ["--arms", *arms]
    return " ".join(words)


def _rates(cells: Sequence[ValidationCell]) -> str:
    """The engines' step and the held torque's period, per control rate of the cells."""
    periods = sorted({c.control_dt for c in cells})
    return "; ".join(
        f"{1e-3 / (dt / 10):g} kHz under a torque held over each {1e3 * dt:g} ms period"
        + (" (the 500 Hz rows)" if len(periods) > 1 and abs(dt - 2e-3) < 1e-12 else "")
        for dt in periods
    )


def _markdown(cells: Sequence[ValidationCell], report: dict[str, Any]) -> str:
    command = report.get("command", "smc-pin validate --out docs")
    lines = [
        "# Validation on independent engines, under realistic sensing",
        "",
        f"Generated by `{command}` "
        f"({report['machine']}, {report['elapsed_s']:.0f} s on {report['workers']} workers); "
        "the numbers below are that run's. See `smc_pin/benchmarks/validation.py` for the "
        "scenarios.",
        "",
        f"- **This run:** engines {', '.join(sorted({c.engine for c in cells}))}, "
        f"{len(cells)} cells.",
        "- **Engines.** `pinocchio`: smc_pin's own plant (RK4, `pin.aba`). `mujoco`: MuJoCo "
        f"{report['versions'].get('mujoco', '?')} through its own URDF importer, RK4. "
        f"`pybullet`: Bullet {report['versions'].get('pybullet', '?')} (PyBullet, DIRECT), its "
        f"semi-implicit Euler. Each at a tenth of the control period: {_rates(cells)}.",
        "- **Sensing.** `exact`: the true state, the torque applied at once. `realistic`: "
        "18-bit encoders (2π/2¹⁸ rad), velocity differenced from them through a 60 Hz "
        "first-order filter, the torque landing one period late (`SensorModel.realistic()`).",
        "- **Drive.** Every cell drives the arm through a torque-rate limit of 1000 N·m/s "
        "(libfranka's `kMaxTorqueRate`; the Panda: `ActuatorModel.franka()`, 87/12 N·m) on "
        "the plant's side, starting from the torque that holds the arm at q₀, and every law "
        "is built for it: `JointSMC.auto(..., sensor=..., actuator=...)` (the rate-aware "
        "gains of docs/gains.md), the same `TorqueState` for computed "
        "torque and Slotine–Li. `max rate` is the controller's own output, max abs(Δu)/T "
        "over the whole run and the joints, the first period included (from the held torque); "
        "`at limit` the largest share over the joints of the periods at 1000 N·m/s.",
        "- **Observer.** Under realistic sensing every law acts on the rate-aware SMC's "
        "`StateObserver` (positions only, the controller's model, a bandwidth per joint from "
        "the encoder and the rate budget, one period of prediction), built into the SMCs; "
        "`SMC, no observer` is `auto(actuator=...)` for exact positions fed the raw sensor.",
        "- **Scenarios.** Joint: per-joint sinusoids of 0.4 rad at 0.25 Hz, 0.1 rad initial "
        "error, an unknown 2 kg payload 5 cm past the last joint (paper arm: its 0.5 kg load), "
        "worst-joint RMS and max error over t ≥ 3 s of 6 s. Cartesian: 5 cm-radius pose "
        "circle at 0.5 Hz, 1 kg, position RMS and max over t ≥ 2 s of 5 s.",
        "- **More scenarios** (MuJoCo, realistic sensing): the joint scenario at 500 Hz "
        "(`tracking, 500 Hz`); `reaching`: sinusoids of 0.3 rad at 0.25 Hz with phases "
        "0.9·i about `home`, starting at rest at home, up to 0.29 rad off the path "
        "(`excursion`: the largest error of the run over the largest initial one); `rotor`: "
        "the Panda joint scenario with rotor inertia 0.1 kg·m², damping 1 N·m·s/rad and "
        "Coulomb friction 0.5 N·m on every joint, unknown to the controllers.",
        "- **Columns.** Peak torque and chattering (total variation of u per second, summed "
        "over joints) are over the same window as the RMS.",
        "",
        "## Targets",
        "",
        "| target | measured | met |",
        "| --- | --- | --- |",
    ]
    for t in report["targets"]:
        measured = t["measured"]
        shown = (
            "—"
            if measured is None or (isinstance(measured, float) and math.isnan(measured))
            else f"{measured:.3g}"
        )
        lines.append(f"| {t['target']} | {shown} | {'yes' if t['met'] else '**no**'} |")
    lines += ["", "## Where a law loses", ""]
    lines += [f"- {s}" for s in report["findings"]] or ["- (none found)"]
    for space, title in (("joint", "Joint space"), ("cartesian", "Cartesian pose circle")):
        rows = [c for c in cells if c.space == space]
        if not rows:
            continue
        unit = rows[0].unit
        lines += [
            "",
            f"## {title}",
            "",
            f"| arm | scenario | engine | sensing | controller | RMS [{unit}] | max [{unit}] | "
            "peak torque [N·m] | chattering [N·m/s] | max rate [N·m/s] | at limit | "
            "excursion | status |",
            "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
        ]
        for c in rows:
            status = c.status if c.status == "ok" else f"**{c.status}**: {c.message[:80]}"
            rate = "" if math.isclose(c.control_dt, 1e-3) else f", {1.0 / c.control_dt:.0f} Hz"
            lines.append(
                f"| {c.arm} | {c.scenario}{rate} | {c.engine} | {c.sensing} | {c.controller} | "
                f"{_fmt(c.rms, unit)} | {_fmt(c.max, unit)} | {_fmt(c.peak_torque, '')} | "
                f"{_fmt(c.chattering, '')} | {_fmt(c.max_torque_rate, '')} | "
                f"{_fmt(c.rate_limit_share, '')} | {_fmt(c.excursion, '')} | {status} |"
            )
    return "\n".join(lines) + "\n"


def render_markdown(report: dict[str, Any]) -> str:
    """validation.md from a validation.json report (what `run_validation` writes)."""
    cells = []
    for c in report["cells"]:
        fields: dict[str, Any] = {k: (math.nan if v is None else v) for k, v in c.items()}
        cells.append(ValidationCell(**fields))
    return _markdown(cells, report)


def _findings(cells: Sequence[ValidationCell]) -> list[str]:
    """Plain sentences on where each law loses, from the table."""
    out = []
    keys = sorted({(c.space, c.arm, c.engine, c.sensing, c.scenario, c.control_dt) for c in cells})
    for space, arm, engine, sensing, scenario, dt in keys:
        group = [
            c
            for c in cells
            if (c.space, c.arm, c.engine, c.sensing, c.scenario, c.control_dt)
            == (space, arm, engine, sensing, scenario, dt)
        ]
        smc = next((c for c in group if c.controller == "SMC bound estimation"), None)
        if smc is None:
            continue
        for c in group:
            if c is smc or c.controller == NO_OBSERVER:
                continue
            if c.status == "ok" and (smc.status != "ok" or c.rms < smc.rms):
                out.append(
                    f"{_where(c)} ({space}), {engine}, {sensing}: {c.controller} {c.rms:.3g} "
                    f"{c.unit} beats the SMC's {smc.rms:.3g} {c.unit}"
                )
    for c in cells:
        if c.status != "ok":
            where = f"{c.arm} ({c.space}), {c.engine}, {c.sensing}"
            out.append(f"{where}: {c.controller} {c.status}: {c.message[:100]}")
    return out


def run_validation(
    out: str | Path,
    *,
    quick: bool = False,
    workers: int = 2,
    engines: Sequence[str] = ENGINES,
    arms: Sequence[str] | None = None,
    log: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """Run every cell (in `workers` processes), write `validation.json` and `validation.md`.

    Returns:
        The report written to `validation.json` (cells, targets, findings, timing).
    """
    from tqdm import tqdm

    from smc_pin.benchmarks.report import machine_description

    folder = Path(out)
    folder.mkdir(parents=True, exist_ok=True)
    specs = validation_specs(quick, engines, arms)
    start = time.perf_counter()
    done: dict[int, ValidationCell] = {}
    bar = tqdm(total=len(specs), desc="validating", unit="run", disable=log is None)
    if workers <= 1:
        for i, spec in enumerate(specs):
            done[i] = run_cell(spec)
            bar.update(1)
    else:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            futures = {pool.submit(run_cell, spec): i for i, spec in enumerate(specs)}
            for future in as_completed(futures):
                done[futures[future]] = future.result()
                bar.update(1)
    bar.close()
    cells = [done[i] for i in range(len(specs))]
    versions: dict[str, str] = {"pinocchio": str(pin.__version__)}
    try:
        import mujoco

        versions["mujoco"] = str(mujoco.__version__)
    except ImportError:  # pragma: no cover - a dependency
        pass
    try:
        from importlib.metadata import version

        versions["pybullet"] = version("pybullet")
    except Exception:
        pass
    report: dict[str, Any] = {
        "machine": machine_description(),
        "versions": versions,
        "workers": workers,
        "quick": quick,
        "command": validate_command(folder, quick, engines, arms),
        "elapsed_s": time.perf_counter() - start,
        "targets": validation_targets(cells),
        "findings": _findings(cells),
        "cells": [c.as_dict() for c in cells],
    }
    (folder / "validation.json").write_text(json.dumps(report, indent=1) + "\n", encoding="utf-8")
    (folder / "validation.md").write_text(_markdown(cells, report), encoding="utf-8")
    if log is not None:
        log(f"wrote {folder / 'validation.json'} and {folder / 'validation.md'}")
    return report
