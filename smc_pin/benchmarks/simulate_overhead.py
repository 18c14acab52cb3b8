"""The cost of `simulate` next to the bare loop of the calls it makes, per engine.

A campaign's cost is the simulator's, so this times, in one process and interleaved rounds:
`simulate` (recording, divergence and limit checks included), the bare loop of the calls it
makes (`reference(t)`, `controller.step`, `plant.advance`) and the engine alone (`advance`
replaying the recorded torques). The target is `simulate` ≤ 1.3× the bare loop for the
Pinocchio and MuJoCo plants at 1 kHz control; the real-time factor is simulated ÷ wall time.
"""

from __future__ import annotations

import time
import warnings
from typing import NamedTuple

import numpy as np

from smc_pin.controllers import JointSMC
from smc_pin.plants import make_plant
from smc_pin.regressor import SlotineLiRegressor
from smc_pin.robot import load_robot
from smc_pin.simulation import simulate
from smc_pin.trajectories import SinusoidTrajectory

__all__ = ["SIMULATE_OVERHEAD_TARGET", "OverheadRow", "simulate_overhead"]

SIMULATE_OVERHEAD_TARGET = 1.3
"""`simulate` may cost at most this many times the bare loop of its calls."""


class OverheadRow(NamedTuple):
    """One robot on one engine: best-of-rounds wall times of a run [s].

    Attributes:
        robot: the arm.
        engine: the plant's engine.
        duration: simulated time [s] (control at 1 kHz, the engine at 10 kHz).
        simulate_s: `simulate`.
        loop_s: the bare loop: reference, controller step, plant advance.
        engine_s: the plant's `advance` alone, replaying the torques.
        ratio: `simulate_s / loop_s`.
        real_time_factor: `duration / simulate_s`.
    """

    robot: str
    engine: str
    duration: float
    simulate_s: float
    loop_s: float
    engine_s: float
    ratio: float
    real_time_factor: float


def simulate_overhead(
    robot_name: str = "panda", engine: str = "pinocchio", duration: float = 2.0, rounds: int = 3
) -> OverheadRow:
    """Time `simulate` against its bare loop on `engine` (JointSMC.auto, joint sinusoids)."""
    robot = load_robot(robot_name, load_geometry=False)
    dt = 1e-3
    q_ref = robot.home()
    reference = SinusoidTrajectory(q_ref, 0.4, 0.25, model=robot.model)
    reg = SlotineLiRegressor(robot, "base")
    plant = make_plant(robot, engine)
    n = round(duration / dt)
    best = {"simulate": np.inf, "loop": np.inf, "engine": np.inf}
    try:
        for _ in range(rounds):
            ctrl = JointSMC.auto(reg, dt, q_ref=q_ref)
            start = time.perf_counter()
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                result = simulate(plant, ctrl, reference, duration, q0=q_ref, progress=False)
            best["simulate"] = min(best["simulate"], time.perf_counter() - start)

            ctrl = JointSMC.auto(reg, dt, q_ref=q_ref)
            start = time.perf_counter()
            plant.reset(q_ref, np.zeros(robot.nv))
            q, v = plant.q, plant.v
            for k in range(n + 1):
                q_d, v_d, a_d = reference(k * dt)
                u = ctrl.step(q, v, q_d, v_d, a_d, dt)
                if k == n:
                    break
                plant.advance(u, dt)
                q, v = plant.q, plant.v
            best["loop"] = min(best["loop"], time.perf_counter() - start)

            torques = result.u
            start = time.perf_counter()
            plant.reset(q_ref, np.zeros(robot.nv))
            for k in range(n):
                plant.advance(torques[k], dt)
            best["engine"] = min(best["engine"], time.perf_counter() - start)
    finally:
        plant.close()
    sim, loop = best["simulate"], best["loop"]
    return OverheadRow(
        robot_name, engine, duration, sim, loop, best["engine"], sim / loop, duration / sim
    )
