"""Where campaigns and tuning spend their time: `simulate` and the plants against bare loops.

All timings are ratios measured in one process, in interleaved rounds (the machine may be shared;
the best round of each is kept), on the joint scenario of `smc-pin validate`: per-joint
sinusoids of 0.4 rad at 0.25 Hz about the middle of the ranges from a 0.1 rad error, an unknown
2 kg point mass 5 cm past the last joint, `JointSMC.auto`, control at 1 kHz.

- `simulate_speed`: `simulate` on the default plant (RK4 on `pin.aba`, its step chosen from the
  error tolerance, `smc_pin.plants.DEFAULT_TOLERANCE`) against a bare loop written here: the
  same controller, RK4 at 10 kHz on `pin.aba` in plain numpy, nothing recorded but the error.
  On MuJoCo, `MujocoPlant` (its timestep chosen the same way) against a bare loop of
  `mj_step(model, data, nstep=10)` at a 1e-4 s timestep. Both report the worst-joint RMS of
  either run over the second half.
- `step_accuracy`: the worst-joint RMS with the chosen step against RK4 at 10 kHz, on every
  arm of `smc-pin validate`, both engines, exact and realistic sensing (the SMC with bound
  estimation), and the paper arm's discontinuous law (8)–(10) sampled at 1 kHz.
- `simulate_profile`: where a period's time goes (cProfile, own time per function) in
  `simulate` on ur5, on the former fixed 10 kHz plant and on the default one.
- `campaign_throughput`: episodes of a campaign spec per core-second (episodes ÷ the CPU time
  of the process that runs them one after the other), here and, given a source tree of another
  commit, there, in alternating fresh processes.

Targets (issue 22): `simulate` ≥ 3× faster than its bare loop, `MujocoPlant` ≥ 1.5×, both
within 1 % of the bare loop's RMS; the chosen step within 1 % of the 10 kHz RMS everywhere;
campaign throughput ≥ 2.5× the baseline's.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import time
import warnings
from collections.abc import Callable, Sequence
from functools import partial
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import pinocchio as pin

from smc_pin.controllers import JointSMC
from smc_pin.plants import MujocoPlant, PinocchioPlant, Plant, make_plant
from smc_pin.regressor import PaperRegressor, SlotineLiRegressor
from smc_pin.robot import Robot, load_robot
from smc_pin.sensing import SensorModel
from smc_pin.simulation import simulate, tracking_metrics
from smc_pin.simulation.tracking import payload_past_last_joint
from smc_pin.trajectories import PaperTrajectory, SinusoidTrajectory

__all__ = [
    "SPEED_TARGETS",
    "AccuracyRow",
    "ProfileRow",
    "SpeedRow",
    "ThroughputRow",
    "campaign_throughput",
    "simulate_profile",
    "simulate_speed",
    "speed_targets",
    "step_accuracy",
]

SPEED_TARGETS = {"pinocchio": 3.0, "mujoco": 1.5, "rms_rel": 0.01, "campaign": 2.5}
"""Speed-up over the bare loop per engine, the RMS tolerance, the campaign throughput gain."""

_DT = 1e-3
_BARE_SUBSTEPS = 10  # the bare loops' 10 kHz


class SpeedRow(NamedTuple):
    """`simulate` on one engine against its bare loop (best of the rounds).

    Attributes:
        robot: the arm.
        engine: `"pinocchio"` or `"mujoco"`.
        duration: simulated time [s].
        simulate_s: `simulate`'s wall time [s] on the default plant.
        loop_s: the bare loop's wall time [s] (RK4 or `mj_step` at 10 kHz).
        speedup: `loop_s / simulate_s`.
        plant_dt: the step the plant chose [s].
        rms_simulate_deg: worst-joint RMS of `simulate`'s run over the second half [deg].
        rms_loop_deg: the same of the bare loop's run [deg].
        rms_rel: `rms_simulate / rms_loop − 1`.
        real_time_factor: `duration / simulate_s`.
    """

    robot: str
    engine: str
    duration: float
    simulate_s: float
    loop_s: float
    speedup: float
    plant_dt: float
    rms_simulate_deg: float
    rms_loop_deg: float
    rms_rel: float
    real_time_factor: float


class AccuracyRow(NamedTuple):
    """The chosen step against RK4 at 10 kHz on one cell.

    Attributes:
        case: `"<arm>/<engine>/<sensing>"` or `"paper arm, law (8)-(10) at 1 kHz/<case>"`.
        plant_dt: the chosen step [s].
        rms_fixed_deg: worst-joint RMS with the 10 kHz step [deg].
        rms_chosen_deg: the same with the chosen step [deg].
        rms_rel: `rms_chosen / rms_fixed − 1`.
    """

    case: str
    plant_dt: float
    rms_fixed_deg: float
    rms_chosen_deg: float
    rms_rel: float


class ThroughputRow(NamedTuple):
    """Episodes of a campaign per core-second at one source tree (best of the rounds).

    Attributes:
        source: `"this commit"` or the other tree's label.
        episodes: episodes run.
        cpu_s: the CPU time of running them [s].
        episodes_per_core_s: `episodes / cpu_s`.
        mean_rms_deg: mean worst-joint RMS of the episodes that ran (a check that the two
            trees ran the same episodes alike) [deg].
    """

    source: str
    episodes: int
    cpu_s: float
    episodes_per_core_s: float
    mean_rms_deg: float


class ProfileRow(NamedTuple):
    """One function's own time in a profiled `simulate` run.

    Attributes:
        plant: `"RK4 at 10 kHz"` or `"chosen step"`.
        function: `file:line(name)` or a built-in's name.
        calls: calls per control period.
        us_per_period: own time per control period [µs] (under the profiler: inflated alike).
        share: share of the run's profiled time.
    """

    plant: str
    function: str
    calls: float
    us_per_period: float
    share: float


def _scenario(robot: Robot) -> tuple[SinusoidTrajectory, np.ndarray, np.ndarray, Robot]:
    """The validation's joint scenario: reference, q_ref, q0, the plant's robot (2 kg)."""
    q_ref = robot.range_center()
    reference = SinusoidTrajectory(q_ref, 0.4, 0.25, model=robot.model)
    q0 = np.asarray(pin.integrate(robot.model, q_ref, np.full(robot.nv, 0.1)))
    return reference, q_ref, q0, payload_past_last_joint(robot, 2.0)


def _rms_deg(errors: np.ndarray, t: np.ndarray, t_start: float) -> float:
    tail = errors[t >= t_start]
    return math.degrees(float(np.max(np.sqrt(np.mean(tail**2, axis=0)))))


def _bare_rk4_loop(
    plant_robot: Robot,
    controller: JointSMC,
    reference: SinusoidTrajectory,
    q0: np.ndarray,
    n: int,
) -> np.ndarray:
    """The same controller on RK4 at 10 kHz on `pin.aba`, written plainly; `q − q_d` per period."""
    model, data = plant_robot.model, plant_robot.model.createData()
    h = _DT / _BARE_SUBSTEPS
    q, v = q0.copy(), np.zeros(plant_robot.nv)
    errors = np.empty((n + 1, plant_robot.nv))
    for k in range(n + 1):
        q_d, v_d, a_d = reference(k * _DT)
        errors[k] = q - q_d
        u = controller.step(q, v, q_d, v_d, a_d, _DT)
        if k == n:
            break
        for _ in range(_BARE_SUBSTEPS):
            a1 = pin.aba(model, data, q, v, u)
            v2 = v + 0.5 * h * a1
            a2 = pin.aba(model, data, q + 0.5 * h * v, v2, u)
            v3 = v + 0.5 * h * a2
            a3 = pin.aba(model, data, q + 0.5 * h * v2, v3, u)
            v4 = v + h * a3
            a4 = pin.aba(model, data, q + h * v3, v4, u)
            q = q + (h / 6.0) * (v + 2.0 * v2 + 2.0 * v3 + v4)
            v = v + (h / 6.0) * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
    return errors


def _bare_mujoco_loop(
    plant: MujocoPlant,
    controller: JointSMC,
    reference: SinusoidTrajectory,
    q0: np.ndarray,
    n: int,
) -> np.ndarray:
    """The same controller on `mj_step(nstep=10)` at a 1e-4 s timestep; `q − q_d` per period."""
    import mujoco

    model, data = plant.model, plant.data
    plant.reset(q0)
    model.opt.timestep = _DT / _BARE_SUBSTEPS
    # the plant's own maps between Pinocchio's and MuJoCo's joints (1-dof, vector space)
    qadr, dadr, pin_v = plant._qadr, plant._dadr, plant._pin_v
    nv = plant.nv
    q, v = np.empty(nv), np.empty(nv)
    errors = np.empty((n + 1, nv))
    for k in range(n + 1):
        q[pin_v], v[pin_v] = data.qpos[qadr], data.qvel[dadr]
        q_d, v_d, a_d = reference(k * _DT)
        errors[k] = q - q_d
        u = controller.step(q, v, q_d, v_d, a_d, _DT)
        if k == n:
            break
        data.qfrc_applied[dadr] = u[pin_v]
        mujoco.mj_step(model, data, nstep=_BARE_SUBSTEPS)
    return errors


def simulate_speed(
    robot_name: str = "ur5", engine: str = "pinocchio", duration: float = 4.0, rounds: int = 3
) -> SpeedRow:
    """Time `simulate` on the default `engine` plant against its bare loop (module docstring)."""
    robot = load_robot(robot_name, load_geometry=False)
    if not robot.vector_space:
        raise ValueError("the bare loops add q + dq: an arm without continuous joints")
    reference, q_ref, q0, plant_robot = _scenario(robot)
    reg = SlotineLiRegressor(robot, "base")
    n = round(duration / _DT)
    t = np.arange(n + 1) * _DT
    plant: Plant = make_plant(plant_robot, engine)
    bare_plant = MujocoPlant(plant_robot, dt=_DT / _BARE_SUBSTEPS) if engine == "mujoco" else None
    best = {"simulate": math.inf, "loop": math.inf}
    rms = {"simulate": math.nan, "loop": math.nan}
    plant_dt = math.nan
    for _ in range(rounds):
        controller = JointSMC.auto(reg, _DT, q_ref=q_ref)
        start = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            result = simulate(plant, controller, reference, duration, q0=q0, progress=False)
        best["simulate"] = min(best["simulate"], time.perf_counter() - start)
        worst = np.max(tracking_metrics(result, duration / 2).rms_error)
        rms["simulate"] = math.degrees(float(worst))
        plant_dt = result.plant_dt

        controller = JointSMC.auto(reg, _DT, q_ref=q_ref)
        start = time.perf_counter()
        if bare_plant is None:
            errors = _bare_rk4_loop(plant_robot, controller, reference, q0, n)
        else:
            errors = _bare_mujoco_loop(bare_plant, controller, reference, q0, n)
        best["loop"] = min(best["loop"], time.perf_counter() - start)
        rms["loop"] = _rms_deg(errors, t, duration / 2)
    sim, loop = best["simulate"], best["loop"]
    return SpeedRow(
        robot_name, engine, duration, sim, loop, loop / sim, plant_dt, rms["simulate"],
        rms["loop"], rms["simulate"] / rms["loop"] - 1.0, duration / sim,
    )  # fmt: skip


def simulate_profile(
    robot_name: str = "ur5", duration: float = 1.0, top: int = 8
) -> list[ProfileRow]:
    """The `top` functions by own time in `simulate` (cProfile), fixed 10 kHz and chosen step."""
    import cProfile
    import pstats

    robot = load_robot(robot_name, load_geometry=False)
    reference, q_ref, q0, plant_robot = _scenario(robot)
    reg = SlotineLiRegressor(robot, "base")
    periods = round(duration / _DT)
    rows: list[ProfileRow] = []
    for label, dt in (("RK4 at 10 kHz", _DT / _BARE_SUBSTEPS), ("chosen step", None)):
        plant = make_plant(plant_robot, "pinocchio", dt=dt)
        controller = JointSMC.auto(reg, _DT, q_ref=q_ref)
        simulate(plant, controller, reference, 0.05, q0=q0, progress=False)  # compiled, loaded
        profiler = cProfile.Profile()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            profiler.runcall(
                simulate, plant, controller, reference, duration, q0=q0, progress=False
            )
        stats: dict[Any, Any] = pstats.Stats(profiler).stats  # type: ignore[attr-defined]
        total = sum(entry[2] for entry in stats.values())
        ranked = sorted(stats.items(), key=lambda kv: kv[1][2], reverse=True)[:top]
        for (path, line, name), (_, calls, own, _, _) in ranked:
            where = name if path == "~" else f"{Path(path).name}:{line}({name})"
            rows.append(ProfileRow(label, where, calls / periods, 1e6 * own / periods, own / total))
    return rows


def _compare(case: str, run: Callable[[float | None], Any], t_start: float) -> AccuracyRow:
    """`run(plant_dt)` with RK4 at 10 kHz and with the chosen step (`None`), side by side."""
    rms, steps = [], []
    for dt in (_DT / _BARE_SUBSTEPS, None):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            result = run(dt)
        rms.append(math.degrees(float(np.max(tracking_metrics(result, t_start).rms_error))))
        steps.append(result.plant_dt)
    return AccuracyRow(case, steps[1], rms[0], rms[1], rms[1] / rms[0] - 1.0)


def _validation_run(arm: str, engine: str, sensing: str, duration: float, dt: float | None) -> Any:
    """The joint scenario of `smc-pin validate` for the SMC with bound estimation."""
    robot = load_robot(arm, load_geometry=False)
    reference, q_ref, q0, plant_robot = _scenario(robot)
    if arm == "su_leung_2link":  # as validate: the paper's 0.5 kg at the tip of link 2
        plant_robot = robot.with_payload(0.5, (0.8, 0.0, 0.0), joint="joint2")
    sensor = SensorModel.realistic() if sensing == "realistic" else SensorModel()
    controller = JointSMC.auto(SlotineLiRegressor(robot, "base"), _DT, q_ref=q_ref, sensor=sensor)
    plant = make_plant(plant_robot, engine, dt=dt)
    try:
        return simulate(
            plant, controller, reference, duration, q0=q0, sensor=sensor, progress=False
        )
    finally:
        plant.close()


def _paper_law_run(load_kg: float, duration: float, dt: float | None) -> Any:
    """The paper's discontinuous law (8)–(10) and gains on its arm, sampled at 1 kHz."""
    robot = load_robot("su_leung_2link")
    plant_robot = robot.with_payload(load_kg, (0.8, 0.0, 0.0), joint="joint2") if load_kg else robot
    law = JointSMC(
        PaperRegressor(robot), Lambda=4.0, Kd=8.0, Gamma=(0.2, 0.15, 0.1), eta0=(0.8, 0.2, 0.2)
    )
    q0 = np.deg2rad([80.0, 70.0])
    plant = PinocchioPlant(plant_robot, dt=dt)
    return simulate(plant, law, PaperTrajectory(), duration, q0=q0, progress=False)


def step_accuracy(
    arms: Sequence[str] = ("ur5", "panda", "xarm7", "z1", "su_leung_2link"),
    engines: Sequence[str] = ("pinocchio", "mujoco"),
    sensings: Sequence[str] = ("exact", "realistic"),
    duration: float = 6.0,
    paper_duration: float = 10.0,
) -> list[AccuracyRow]:
    """The chosen step against RK4 at 10 kHz, RMS over the second half (module docstring)."""
    rows = [
        _compare(
            f"{arm}/{engine}/{sensing}",
            partial(_validation_run, arm, engine, sensing, duration),
            duration / 2,
        )
        for arm in arms
        for engine in engines
        for sensing in sensings
    ]
    for case, load in (("nominal", 0.0), ("load", 0.5)):
        rows.append(
            _compare(
                f"paper arm, law (8)-(10) at 1 kHz/{case}",
                partial(_paper_law_run, load, paper_duration),
                paper_duration / 2,
            )
        )
    return rows


_THROUGHPUT_SCRIPT = """
import json, sys, time, warnings
warnings.simplefilter("ignore")
from smc_pin.campaign.episode import episodes_of, run_episode
from smc_pin.campaign.spec import CampaignSpec
episodes = episodes_of(CampaignSpec.from_toml(sys.argv[1]))
run_episode(episodes[0])  # imports, robots, compiled kernels: not counted
start = time.process_time()
rows = [run_episode(ep) for ep in episodes]
cpu = time.process_time() - start
rms = [r["rms"] for r in rows if r["status"] == "ok"]
print(json.dumps({"episodes": len(rows), "cpu_s": cpu, "mean_rms": sum(rms) / max(len(rms), 1)}))
"""


def campaign_throughput(
    spec_path: str | Path,
    baseline: str | Path | None = None,
    rounds: int = 1,
    label: str = "baseline",
) -> list[ThroughputRow]:
    """Episodes per core-second of `spec_path` here and, with `baseline`, at that source tree.

    Each measurement is a fresh process (`PYTHONPATH` = the tree's root for the baseline)
    that runs every episode one after the other; the trees alternate within each round and
    the best round of each is kept.
    """
    here = Path(__file__).resolve().parents[2]
    trees: list[tuple[str, Path]] = [("this commit", here)]
    if baseline is not None:
        trees.append((label, Path(baseline).resolve()))
    best: dict[str, dict[str, float]] = {}
    for _ in range(rounds):
        for name, root in trees:
            env = dict(os.environ, PYTHONPATH=str(root))
            proc = subprocess.run(
                [sys.executable, "-c", _THROUGHPUT_SCRIPT, str(Path(spec_path).resolve())],
                check=True,
                capture_output=True,
                text=True,
                env=env,
                cwd=root,
            )
            got = json.loads(proc.stdout.strip().splitlines()[-1])
            if name not in best or got["cpu_s"] < best[name]["cpu_s"]:
                best[name] = got
    return [
        ThroughputRow(
            name, int(b["episodes"]), b["cpu_s"], b["episodes"] / b["cpu_s"], b["mean_rms"]
        )
        for name, b in best.items()
    ]


def speed_targets(
    speed: Sequence[SpeedRow],
    accuracy: Sequence[AccuracyRow],
    throughput: Sequence[ThroughputRow],
    paper_wall_s: float | None,
) -> list[dict[str, Any]]:
    """Each of issue 22's targets with what was measured: `target`, `measured`, `met`."""
    out: list[dict[str, Any]] = []
    tol = SPEED_TARGETS["rms_rel"]
    for row in speed:
        want = SPEED_TARGETS[row.engine]
        what = "simulate" if row.engine == "pinocchio" else "MujocoPlant"
        out.append(
            {
                "target": f"{what} on {row.robot} >= {want:g}x its bare loop at 10 kHz, "
                f"RMS within {100 * tol:g} %",
                "measured": f"{row.speedup:.2f}x, RMS {100 * row.rms_rel:+.3f} %",
                "met": row.speedup >= want and abs(row.rms_rel) <= tol,
            }
        )
    if accuracy:
        worst = max(accuracy, key=lambda r: abs(r.rms_rel))
        out.append(
            {
                "target": f"chosen plant step: RMS within {100 * tol:g} % of RK4 at 10 kHz "
                f"on every cell ({len(accuracy)})",
                "measured": f"worst {100 * worst.rms_rel:+.3f} % ({worst.case})",
                "met": all(abs(r.rms_rel) <= tol for r in accuracy),
            }
        )
    if len(throughput) == 2:
        gain = throughput[0].episodes_per_core_s / throughput[1].episodes_per_core_s
        want = SPEED_TARGETS["campaign"]
        out.append(
            {
                "target": f"campaign episodes per core-second >= {want:g}x the "
                f"{throughput[1].source}'s (campaigns/scaling.toml)",
                "measured": f"{gain:.2f}x",
                "met": gain >= want,
            }
        )
    if paper_wall_s is not None:
        out.append(
            {
                "target": "smc-pin paper <= 10 s warm (median of 3)",
                "measured": f"{paper_wall_s:.1f} s",
                "met": paper_wall_s <= 10.0,
            }
        )
    return out
