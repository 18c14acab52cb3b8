"""Quality benchmark: bound estimation against the classics, with unknown payloads and friction.

The claim of the paper to check: the SMC with bound estimation tracks as well as the others
without knowing the parameters or their bounds, and with a smaller control than a classic SMC
with fixed conservative bounds. Every case runs every controller on the same plant; the gains of
each controller are stated in `CONTROLLER_GAINS` (and in the report). The paper arm runs at the
paper's step, 1e-4 s for control and integration (its gains are continuous-time gains;
`--quick` uses 1e-3 s), the arms at 1 kHz with the plant at 10 kHz.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from smc_pin.controllers import (
    ARM_CLASSIC_SIZED_KG,
    ClassicSMC,
    ComputedTorque,
    Controller,
    JointSMC,
    SlotineLiAdaptive,
    arm_controllers,
)
from smc_pin.errors import ConfigurationError
from smc_pin.regressor import PaperRegressor
from smc_pin.robot import Robot, load_robot
from smc_pin.simulation import Friction, SimulationResult, simulate
from smc_pin.simulation.tracking import payload_past_last_joint
from smc_pin.trajectories import CircleTrajectory, PaperTrajectory, SinusoidTrajectory, frame_pose

__all__ = [
    "ARM_CLASSIC_SIZED_KG",
    "CONTROLLER_GAINS",
    "PAPER_CLASSIC_SIZED_KG",
    "PAPER_LOAD_PER_KG",
    "QualityRow",
    "control_energy",
    "quality_cases",
    "run_quality",
]

PAPER_LOAD_PER_KG = 0.5
"""On the paper arm, each benchmark kg is this many kg at the tip of link 2 (the paper's load)."""

PAPER_CLASSIC_SIZED_KG = 0.5
"""The paper-arm classic SMC's fixed bounds are sized for this load at the tip of link 2 [kg]."""

CONTROLLER_GAINS: dict[str, str] = {
    "SMC bound estimation": (
        "paper arm: the paper's gains (Λ=4, K_d=8, Γ=(0.2,0.15,0.1), η̂(0)=(0.8,0.2,0.2), "
        "φ=0.05); arms: JointSMC.auto / CartesianSMC.auto (docs/gains.md)"
    ),
    "classic SMC": (
        "the same gains, adaptation off, fixed bounds η = 1.5·abs(α(3 kg plant) − α₀) "
        "(paper arm: α₀ = 0, η = 1.5·abs(α(0.5 kg load)))"
    ),
    "computed torque": (
        "PD + nominal inverse dynamics, K_p = ω², K_d = 2ω, ω = 20 rad/s (paper arm: ω = 4)"
    ),
    "Slotine-Li adaptive": (
        "Λ and K_d as the SMC (K_d = 500 M(q_home) on the arms), Γ = 0.05·diag(a_i²), "
        "α̂(0) = α₀ (paper arm: Λ=4, K_d=8, Γ=0.5, α̂(0)=α_URDF)"
    ),
    "task computed torque": "K_p = ω², K_d = 2ω in task space, ω = 20 rad/s, posture k_n = 5",
}


@dataclass(frozen=True)
class QualityRow:
    """One controller on one plant.

    Attributes:
        case: the scenario (robot and trajectory).
        payload_kg: the unknown payload [kg].
        friction: whether the plant has joint friction.
        controller: the controller's name (a key of `CONTROLLER_GAINS`).
        rms: tracking RMS after the transient (joint: worst joint [deg]; Cartesian: position [mm]).
        max: max error after the transient (same units).
        peak_torque: max abs(u) over joints and time [N·m].
        chattering: total variation of u per second after the transient, summed over joints
            [N·m/s].
        energy: `∫ abs(u·v) dt` over the run [J].
        unit: the unit of `rms` and `max`.
        diverged: the run stopped on divergence (the other numbers are then NaN).
    """

    case: str
    payload_kg: float
    friction: bool
    controller: str
    rms: float
    max: float
    peak_torque: float
    chattering: float
    energy: float
    unit: str
    diverged: bool = False

    def as_dict(self) -> dict[str, Any]:
        """JSON-friendly fields."""
        return asdict(self)


def control_energy(result: SimulationResult) -> float:
    """`∫ abs(u·v) dt` [J], the mechanical work the actuators exchange with the arm."""
    power = np.abs(np.sum(result.u * result.v, axis=1))
    return float(np.sum(power[:-1]) * result.control_dt)


@dataclass(frozen=True)
class _Case:
    name: str
    robot: str
    cartesian: bool
    duration: float
    t_after: float
    dt: float = 1e-3
    plant_dt: float = 1e-4  # RK4 at 10 kHz: the rows stay comparable across versions


def quality_cases(quick: bool) -> list[_Case]:
    """The scenarios: the paper arm; ur5 and panda in joint and Cartesian space."""
    if quick:
        return [
            _Case("su_leung_2link, paper trajectory", "su_leung_2link", False, 3.0, 2.0),
            _Case("ur5, joint sinusoids", "ur5", False, 2.0, 1.0),
        ]
    return [
        _Case("su_leung_2link, paper trajectory", "su_leung_2link", False, 10.0, 5.0, 1e-4, 1e-4),
        _Case("ur5, joint sinusoids", "ur5", False, 6.0, 3.0),
        _Case("panda, joint sinusoids", "panda", False, 6.0, 3.0),
        _Case("ur5, Cartesian circle (pose)", "ur5", True, 5.0, 2.0),
        _Case("panda, Cartesian circle (pose)", "panda", True, 5.0, 2.0),
    ]


def _paper_controllers(robot: Robot) -> dict[str, Controller]:
    reg = PaperRegressor(robot)
    sized = robot.with_payload(PAPER_CLASSIC_SIZED_KG, (0.8, 0.0, 0.0), joint="joint2")
    worst = reg.parameters(sized)
    return {
        "SMC bound estimation": JointSMC(
            reg, 4.0, 8.0, (0.2, 0.15, 0.1), (0.8, 0.2, 0.2), boundary_layer=0.05
        ),
        "classic SMC": ClassicSMC(reg, 4.0, 8.0, eta=1.5 * np.abs(worst), boundary_layer=0.05),
        "computed torque": ComputedTorque(robot, 16.0, 8.0),
        "Slotine-Li adaptive": SlotineLiAdaptive(reg, 4.0, 8.0, 0.5, alpha0="urdf"),
    }


def run_quality(
    quick: bool = False,
    payloads: Sequence[float] | None = None,
    progress: Callable[[str], None] | None = None,
    *,
    cases: Sequence[str] | None = None,
    frictions: Sequence[bool] = (False, True),
    controllers: Sequence[str] | None = None,
) -> tuple[list[QualityRow], dict[str, SimulationResult]]:
    """Run every controller on every case, payload and friction setting.

    Args:
        quick: two short cases and one payload (a smoke run, for CI).
        payloads: unknown payloads [kg]; default 0, 1 and 3 (quick: 1).
        progress: called with a description before each run.
        cases: only the cases of these names (default all; the tests rerun single rows).
        frictions: the friction settings to run.
        controllers: only the controllers of these names (default all).

    Returns:
        The rows, and the results of the 1 kg, friction-free runs by `case/controller` (for the
        figures).
    """
    masses = list(payloads) if payloads is not None else ([1.0] if quick else [0.0, 1.0, 3.0])
    rows: list[QualityRow] = []
    kept: dict[str, SimulationResult] = {}
    chosen = quality_cases(quick)
    if cases is not None:
        known = {c.name for c in chosen}
        unknown = sorted(set(cases) - known)
        if unknown:
            raise ConfigurationError(f"unknown quality case(s) {unknown}; known: {sorted(known)}")
        chosen = [c for c in chosen if c.name in cases]
    for case in chosen:
        robot = load_robot(case.robot, load_geometry=False)
        paper = case.robot == "su_leung_2link"
        for mass in masses:
            for friction in frictions:
                plant = _plant(robot, mass, paper)
                fric = (Friction(3.0, 2.0) if paper else Friction(1.0, 0.5)) if friction else None
                q_home = robot.home()
                if paper:
                    built = _paper_controllers(robot)
                else:
                    built = arm_controllers(robot, q_home, case.cartesian)
                for name, ctrl in built.items():
                    if controllers is not None and name not in controllers:
                        continue
                    if progress is not None:
                        progress(f"{case.name}, {mass:g} kg, friction {friction}: {name}")
                    row, result = _run(case, ctrl, name, plant, mass, fric, robot, q_home, paper)
                    rows.append(row)
                    if (
                        result is not None
                        and mass == masses[min(1, len(masses) - 1)]
                        and not friction
                    ):
                        kept[f"{case.name}/{name}"] = result
    return rows, kept


def _plant(robot: Robot, mass: float, paper: bool) -> Robot:
    if mass == 0:
        return robot
    if paper:  # the paper's load is at the tip of link 2; scale it with the benchmark's mass
        return robot.with_payload(PAPER_LOAD_PER_KG * mass, (0.8, 0.0, 0.0), joint="joint2")
    return payload_past_last_joint(robot, mass)


def _run(
    case: _Case,
    ctrl: Controller,
    name: str,
    plant: Robot,
    mass: float,
    friction: Friction | None,
    robot: Robot,
    q_home: np.ndarray,
    paper: bool,
) -> tuple[QualityRow, SimulationResult | None]:
    from smc_pin.errors import SimulationError
    from smc_pin.simulation import task_metrics, tracking_metrics

    if paper:
        reference: Any = PaperTrajectory()
        q0 = np.deg2rad((80.0, 70.0))
    elif case.cartesian:
        reference = CircleTrajectory.from_pose(
            frame_pose(robot, q_home, robot.end_effector_frame), 0.05, 0.5
        )
        q0 = q_home
    else:
        reference = SinusoidTrajectory(q_home, 0.4, 0.25, model=robot.model)
        q0 = np.asarray(q_home) + 0.1
    try:
        result = simulate(
            plant,
            ctrl,
            reference,
            case.duration,
            control_dt=case.dt,
            plant_dt=case.plant_dt,
            q0=q0,
            friction=friction,
            progress=False,
        )
    except SimulationError:
        nan = math.nan
        unit = "mm" if case.cartesian else "deg"
        return QualityRow(
            case.name, mass, friction is not None, name, nan, nan, nan, nan, nan, unit, True
        ), None
    if case.cartesian:
        tm = task_metrics(result, case.t_after)
        rms, mx, unit = 1e3 * tm.position_rms, 1e3 * tm.position_max, "mm"
        chatter, peak = float(np.sum(tm.torque_variation_per_s)), float(np.max(tm.max_abs_torque))
    else:
        jm = tracking_metrics(result, case.t_after)
        rms, mx, unit = (
            math.degrees(float(np.max(jm.rms_error))),
            math.degrees(float(np.max(jm.max_error))),
            "deg",
        )
        chatter, peak = float(np.sum(jm.torque_variation_per_s)), float(np.max(jm.max_abs_torque))
    row = QualityRow(
        case.name,
        mass,
        friction is not None,
        name,
        rms,
        mx,
        peak,
        chatter,
        control_energy(result),
        unit,
    )
    return row, result
