"""Timing benchmark: the cost of a control step next to the Pinocchio primitives it needs.

Everything is timed in the same process, in interleaved rounds, and reported as medians and
99th percentiles; the headline numbers are ratios (step ÷ three `computeJointTorqueRegressor`
calls), which are far less sensitive to a shared, noisy machine than absolute times.
"""

from __future__ import annotations

import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any, NamedTuple

import numpy as np
import pinocchio as pin

from smc_pin.controllers import (
    CartesianSMC,
    ClassicSMC,
    ComputedTorque,
    JointController,
    JointSMC,
    LawGains,
    SlotineLiAdaptive,
    TaskComputedTorque,
)
from smc_pin.regressor import SlotineLiRegressor
from smc_pin.robot import Robot, load_robot
from smc_pin.sensing import SensorModel
from smc_pin.simulation import simulate
from smc_pin.trajectories import SinusoidTrajectory, frame_pose

__all__ = [
    "REFERENCE",
    "TIMING_TARGETS",
    "PaperRuns",
    "TimingRow",
    "paper_command_runs",
    "serial_chain",
    "simulator_plant_dt",
    "simulator_real_time_factor",
    "time_robot",
    "timing_rows",
    "timing_targets",
]


REFERENCE = "3 x computeJointTorqueRegressor"
"""The operation every ratio is taken against (the issue's reference: Φ by polarization)."""

TIMING_TARGETS: dict[str, float] = {
    "JointSMC step (base)": 1.5,
    "JointSMC step (standard)": 1.5,
    "CartesianSMC step (pose)": 2.5,
    "CartesianSMC.auto step (pose)": 2.5,
}
"""Largest ratio (step ÷ `REFERENCE`) aimed at on 7-joint arms; `JointSMC.auto` has none."""

PAPER_TARGET_S = 10.0
"""Wall time aimed at for `smc-pin paper` (all cases, with the HTML) on 2 cores [s]."""


@dataclass(frozen=True)
class TimingRow:
    """Per-call times of one operation on one robot.

    Attributes:
        robot: the robot.
        nv: its number of joints.
        operation: what was timed.
        median_us: median time per call [µs].
        p99_us: 99th percentile [µs].
        ratio: step ÷ three regressor calls on the same robot: the median over the rounds of
            the ratio of their medians in that round.
    """

    robot: str
    nv: int
    operation: str
    median_us: float
    p99_us: float
    ratio: float

    def as_dict(self) -> dict[str, Any]:
        """JSON-friendly fields."""
        return asdict(self)


def serial_chain(n: int, seed: int = 0) -> Robot:
    """A synthetic serial arm of `n` revolute joints (axes cycling z, y, x), random inertias.

    Links are 0.1–0.3 m long with masses 0.2–2 kg and small rotational inertias; seeded.
    """
    rng = np.random.default_rng(seed)
    model = pin.Model()
    parent = 0
    axes = (pin.JointModelRZ, pin.JointModelRY, pin.JointModelRX)
    for k in range(n):
        placement = pin.SE3(np.eye(3), np.array([0.0, 0.0, rng.uniform(0.1, 0.3) if k else 0.0]))
        joint = model.addJoint(parent, axes[k % 3](), placement, f"joint{k + 1}")
        mass = rng.uniform(0.2, 2.0)
        inertia = pin.Inertia(mass, np.array([0.0, 0.0, 0.1]), np.diag(rng.uniform(1e-3, 1e-2, 3)))
        model.appendBodyToJoint(joint, inertia, pin.SE3.Identity())
        parent = joint
    model.addFrame(
        pin.Frame(
            "tool", parent, 0, pin.SE3(np.eye(3), np.array([0.0, 0.0, 0.1])), pin.FrameType.OP_FRAME
        )
    )
    model.effortLimit = np.full(n, 1e3)
    model.velocityLimit = np.full(n, 10.0)
    model.lowerPositionLimit = np.full(n, -np.pi)
    model.upperPositionLimit = np.full(n, np.pi)
    return Robot(model=model, data=model.createData(), name=f"chain{n}")


def _stepper(
    ctrl: JointController, q: np.ndarray, v: np.ndarray, q_d: np.ndarray, a: np.ndarray
) -> Callable[[], Any]:
    return lambda: ctrl.step(q, v, q_d, v, a, 1e-3)


def _time(
    calls: dict[str, Callable[[], Any]],
    repeats: int,
    rounds: int = 20,
    clock: Callable[[], float] = time.perf_counter,
) -> dict[str, np.ndarray]:
    """Per-call times [s] of each callable, `(rounds, repeats // rounds)`, in interleaved rounds.

    Each round times every callable in turn, so a slow spell of a shared machine falls on all
    of them alike; ratios are taken round by round (`time_robot`).
    """
    per_round = max(1, repeats // rounds)
    samples = {name: np.empty((rounds, per_round)) for name in calls}
    for fn in calls.values():
        fn()  # warm up
    for r in range(rounds):
        for name, fn in calls.items():
            out = samples[name][r]
            for i in range(per_round):
                t0 = clock()
                fn()
                out[i] = clock() - t0
    return samples


def time_robot(robot: Robot, repeats: int = 2000, controllers: bool = True) -> list[TimingRow]:
    """Time the primitives and every controller's `step` on `robot` at a seeded random state."""
    rng = np.random.default_rng(0)
    model, data = robot.model, robot.model.createData()
    q = robot.home()
    v, a = rng.standard_normal((2, robot.nv))
    zero = np.zeros(robot.nv)
    calls: dict[str, Callable[[], Any]] = {
        REFERENCE: lambda: (
            pin.computeJointTorqueRegressor(model, data, q, v, zero),
            pin.computeJointTorqueRegressor(model, data, q, v, zero),
            pin.computeJointTorqueRegressor(model, data, q, zero, a),
        ),
        # what the step calls since Φ is folded into two calls (docs/regressor.md)
        "2 x computeJointTorqueRegressor": lambda: (
            pin.computeJointTorqueRegressor(model, data, q, v, a),
            pin.computeJointTorqueRegressor(model, data, q, v, a),
        ),
        "rnea": lambda: pin.rnea(model, data, q, v, a),
        "aba": lambda: pin.aba(model, data, q, v, a),
    }
    if controllers:
        std, base = SlotineLiRegressor(robot), SlotineLiRegressor(robot, "base")
        plain: dict[str, Any] = {
            "Lambda": 5.0,
            "Kd": 5.0,
            "Gamma": 0.1,
            "eta0": 0.1,
            "boundary_layer": 0.05,
        }
        frame = robot.end_effector_frame
        pose = frame_pose(robot, q, frame)
        twist = np.zeros(6)
        q_d = np.asarray(pin.integrate(model, q, 0.01 * v))
        steppers: dict[str, JointController] = {
            "JointSMC step (standard)": JointSMC(std, **plain),
            "JointSMC step (base)": JointSMC(base, **plain),
            "JointSMC.auto step": JointSMC.auto(base, 1e-3),
            # the observer built in: what a realistic sensor makes auto build
            "JointSMC.auto step (observer)": JointSMC.auto(
                base, 1e-3, sensor=SensorModel.realistic()
            ),
            "ClassicSMC step": ClassicSMC(base, 5.0, 5.0, eta=0.1, boundary_layer=0.05),
            "SlotineLiAdaptive step": SlotineLiAdaptive(base, 5.0, 5.0, 0.1),
            "ComputedTorque step": ComputedTorque(robot, 100.0, 20.0),
        }
        for name, ctrl in steppers.items():
            calls[name] = _stepper(ctrl, q, v, q_d, a)
        cart = CartesianSMC.auto(base, frame, "pose", 1e-3)
        calls["CartesianSMC.auto step (pose)"] = lambda: cart.step(q, v, pose, twist, twist, 1e-3)
        plain_cart = CartesianSMC(
            base, frame, "pose", Lambda=5.0, gains=LawGains(5.0, 0.1, 0.1, boundary_layer=0.05)
        )
        calls["CartesianSMC step (pose)"] = lambda: plain_cart.step(q, v, pose, twist, twist, 1e-3)
        tct = TaskComputedTorque(robot, frame, "pose", Kp=100.0, Kd=20.0)
        calls["TaskComputedTorque step (pose)"] = lambda: tct.step(q, v, pose, twist, twist, 1e-3)
    return timing_rows(robot.name, robot.nv, _time(calls, repeats))


def timing_rows(robot: str, nv: int, times: dict[str, np.ndarray]) -> list[TimingRow]:
    """Rows from per-call times [s], `(rounds, calls)` per operation, `REFERENCE` among them.

    The ratio of an operation is the median over the rounds of (its median in the round ÷ the
    reference's median in the same round): a slow spell that hits a whole round cancels.
    """
    reference = np.median(times[REFERENCE], axis=1)  # per round
    return [
        TimingRow(
            robot,
            nv,
            name,
            1e6 * float(np.median(t)),
            1e6 * float(np.percentile(t, 99)),
            float(np.median(np.median(t, axis=1) / reference)),  # the median round's ratio
        )
        for name, t in times.items()
    ]


def simulator_real_time_factor(duration: float = 2.0, runs: int = 1) -> list[float]:
    """Simulated seconds per wall second, per run: ur5, `JointSMC.auto` at 1 kHz.

    The plant is the default: RK4 on `pin.aba`, its step chosen from the error tolerance
    (`simulator_plant_dt`).
    """
    robot = load_robot("ur5", load_geometry=False)
    q0 = robot.home()
    factors = []
    for _ in range(runs):
        ctrl = JointSMC.auto(robot, 1e-3)
        start = time.perf_counter()
        simulate(robot, ctrl, SinusoidTrajectory(q0, 0.4, 0.25), duration, progress=False)
        factors.append(duration / (time.perf_counter() - start))
    return factors


def simulator_plant_dt(duration: float = 0.2) -> float:
    """The plant step [s] `simulator_real_time_factor`'s runs use (the one chosen on ur5)."""
    robot = load_robot("ur5", load_geometry=False)
    q0 = robot.home()
    ctrl = JointSMC.auto(robot, 1e-3)
    result = simulate(robot, ctrl, SinusoidTrajectory(q0, 0.4, 0.25), duration, progress=False)
    return float(result.plant_dt)


class PaperRuns(NamedTuple):
    """What `smc-pin paper` (the README's command) did in `runs` fresh processes.

    Attributes:
        wall_s: wall time of each run [s].
        table: the table the last run printed (the README shows it).
        metrics: the last run's `metrics.json`.
        html_bytes: the size of its `paper.html` [bytes].
    """

    wall_s: list[float]
    table: str
    metrics: dict[str, Any]
    html_bytes: int


def paper_command_runs(runs: int = 3) -> PaperRuns:
    """Run `smc-pin paper --quiet` (all cases, with the HTML) `runs` times in fresh processes."""
    import json
    import tempfile
    from pathlib import Path

    walls: list[float] = []
    stdout = ""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        for _ in range(runs):
            start = time.perf_counter()
            proc = subprocess.run(
                [sys.executable, "-m", "smc_pin", "paper", "--quiet", "--out", str(out)],
                check=True,
                capture_output=True,
                text=True,
            )
            walls.append(time.perf_counter() - start)
            stdout = proc.stdout
        metrics = json.loads((out / "metrics.json").read_text(encoding="utf-8"))
        html_bytes = (out / "paper.html").stat().st_size
    table = stdout.split("\n\n", 1)[0].rstrip()
    return PaperRuns(walls, table, metrics, html_bytes)


def timing_targets(timing: list[TimingRow], paper_wall_s: float | None) -> list[dict[str, Any]]:
    """Each timing target with what was measured: `target`, `measured`, `met` (JSON-friendly).

    Step targets are checked on every 7-joint robot timed; the growth target compares the
    step's cost between the smallest and the largest synthetic chain with the regressor's.
    """
    out: list[dict[str, Any]] = []
    for row in timing:
        limit = TIMING_TARGETS.get(row.operation)
        if limit is not None and row.nv == 7 and not row.robot.startswith("chain"):
            out.append(
                {
                    "target": f"{row.operation} on {row.robot} <= {limit:g} x {REFERENCE}",
                    "measured": round(row.ratio, 2),
                    "met": row.ratio <= limit,
                }
            )
    chain_rows = {(r.nv, r.operation): r.median_us for r in timing if r.robot.startswith("chain")}
    chains = sorted({nv for nv, _ in chain_rows})
    if len(chains) >= 2:
        lo, hi = chains[0], chains[-1]

        def median(nv: int, op: str) -> float:
            return chain_rows[(nv, op)]

        for op in ("JointSMC step (base)", "CartesianSMC.auto step (pose)"):
            step_growth = median(hi, op) / median(lo, op)
            reg_growth = median(hi, REFERENCE) / median(lo, REFERENCE)
            out.append(
                {
                    "target": f"{op}: growth chain{lo} -> chain{hi} <= the regressor's",
                    "measured": f"{step_growth:.1f}x vs {reg_growth:.1f}x",
                    "met": step_growth <= reg_growth,
                }
            )
    if paper_wall_s is not None:
        out.append(
            {
                "target": f"smc-pin paper <= {PAPER_TARGET_S:g} s wall (median run)",
                "measured": f"{paper_wall_s:.1f} s",
                "met": paper_wall_s <= PAPER_TARGET_S,
            }
        )
    return out
