"""The Sec. V example of the paper as runnable cases: `nominal`, `load`, `boundary`, `robust`.

Every case tracks `θ_d = φ_d = −90° + 52.5°(1 − cos 1.26 t)` for 10 s on `su_leung_2link` from
`θ(0) = 80°, φ(0) = 70°` at rest, with the paper's gains `Λ = 4 I`, `K_d = 8 I`,
`Γ = (0.2, 0.15, 0.1)`, `η̂(0) = (0.8, 0.2, 0.2)`, control and integration step 1e-4 s (RK4).

- `nominal` (Figs. 2–7): the law (8)–(10) on the exact plant.
- `load` (Figs. 8–9): a 0.5 kg point mass at the tip of link 2, in the plant only.
- `boundary` (Figs. 10–15): the smoothed law (29)–(31) with `φ_1 = φ_2 = 0.05`.
- `robust` (beyond the paper's figures): the law (17)–(21), `ζ0 = ζ1 = 5`, on a plant with viscous
  friction 3 N·m·s/rad, Coulomb friction 2 N·m and a disturbance 2 sin(5t) N·m on each joint; the
  plain law on the same plant is run beside it as `plain_friction`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from smc_pin.controllers import JointSMC, RobustGains
from smc_pin.errors import ConfigurationError
from smc_pin.regressor import PaperRegressor, Regressor, SlotineLiRegressor
from smc_pin.robot import Robot, load_robot
from smc_pin.simulation.metrics import tracking_metrics
from smc_pin.simulation.result import SimulationResult
from smc_pin.simulation.simulator import simulate
from smc_pin.simulation.uncertainties import Friction, sinusoidal_disturbance
from smc_pin.trajectories import PaperTrajectory

__all__ = [
    "PAPER_CASES",
    "PAPER_REGRESSORS",
    "PaperCase",
    "paper_case",
    "paper_metrics",
    "run_paper_case",
]

PAPER_REGRESSORS = ("paper", "standard", "base")


@dataclass(frozen=True)
class PaperCase:
    """One simulated case of Sec. V.

    Attributes:
        name: the case's key in `metrics.json`.
        title: a one-line description.
        load_kg: point mass at the tip of link 2 in the plant only [kg].
        boundary_layer: φ [rad/s], or None for the discontinuous law.
        robust: the robust gains (17)–(21), or None.
        friction: the plant's joint friction (15), or None.
        disturbance_amplitude: amplitude A of `d(t) = A sin(5 t)` on each joint [N·m].
        figures: the paper's figure numbers this case reproduces.
    """

    name: str
    title: str
    load_kg: float = 0.0
    boundary_layer: float | None = None
    robust: RobustGains | None = None
    friction: Friction | None = None
    disturbance_amplitude: float = 0.0
    figures: tuple[int, ...] = ()


_FRICTION = Friction(viscous=3.0, coulomb=2.0)

PAPER_CASES: dict[str, PaperCase] = {
    case.name: case
    for case in (
        PaperCase("nominal", "law (8)-(10), exact plant", figures=(2, 3, 4, 5, 6, 7)),
        PaperCase("load", "0.5 kg load at the tip of link 2 (plant only)", 0.5, figures=(8, 9)),
        PaperCase(
            "boundary",
            "boundary layer (29)-(31), phi = 0.05",
            boundary_layer=0.05,
            figures=(10, 11, 12, 13, 14, 15),
        ),
        PaperCase(
            "robust",
            "robust law (17)-(21) under friction and disturbance",
            robust=RobustGains(zeta0=5.0, zeta1=5.0),
            friction=_FRICTION,
            disturbance_amplitude=2.0,
        ),
        PaperCase(
            "plain_friction",
            "plain law (8)-(10) under the same friction and disturbance",
            friction=_FRICTION,
            disturbance_amplitude=2.0,
        ),
    )
}

PAPER_DURATION = 10.0
PAPER_DT = 1e-4
PAPER_Q0_DEG = (80.0, 70.0)


def paper_case(name: str) -> PaperCase:
    """The case called `name`.

    Raises:
        ConfigurationError: for an unknown name; the message lists the cases.
    """
    if name not in PAPER_CASES:
        raise ConfigurationError(f"unknown case {name!r}; cases: {', '.join(PAPER_CASES)}")
    return PAPER_CASES[name]


def _regressor(robot: Robot, kind: str) -> tuple[Regressor, Any, Any]:
    """The regressor and its Γ, η̂(0): the paper's values, or uniform ones for Pinocchio's."""
    if kind == "paper":
        return PaperRegressor(robot), (0.2, 0.15, 0.1), (0.8, 0.2, 0.2)
    if kind in ("standard", "base"):
        return SlotineLiRegressor(robot, kind), 0.15, 0.3
    raise ConfigurationError(f"regressor must be one of {PAPER_REGRESSORS}, got {kind!r}")


def run_paper_case(
    name: str,
    regressor: str = "paper",
    *,
    duration: float = PAPER_DURATION,
    dt: float = PAPER_DT,
    progress: bool = False,
) -> SimulationResult:
    """Simulate one case of Sec. V.

    Args:
        name: a key of `PAPER_CASES`.
        regressor: `"paper"` (the paper's own Φ, exact reproduction), `"standard"` or `"base"`
            (`SlotineLiRegressor`, with `Γ_i = 0.15`, `η̂_i(0) = 0.3`).
        duration: simulated time [s] (the paper: 10 s).
        dt: control and integration step [s] (the paper: 1e-4 s).
        progress: show a progress bar.

    Raises:
        ConfigurationError: on an unknown case or regressor.
    """
    case = paper_case(name)
    robot = load_robot("su_leung_2link")
    reg, gamma, eta0 = _regressor(robot, regressor)
    controller = JointSMC(
        reg,
        Lambda=4.0,
        Kd=8.0,
        Gamma=gamma,
        eta0=eta0,
        boundary_layer=case.boundary_layer,
        robust=case.robust,
    )
    plant = (
        robot.with_payload(case.load_kg, (0.8, 0.0, 0.0), joint="joint2") if case.load_kg else robot
    )
    disturbance = (
        sinusoidal_disturbance(case.disturbance_amplitude, 5.0, robot.nv)
        if case.disturbance_amplitude
        else None
    )
    return simulate(
        plant,
        controller,
        PaperTrajectory(),
        duration,
        control_dt=dt,
        plant_dt=dt,
        q0=np.deg2rad(PAPER_Q0_DEG),
        friction=case.friction,
        disturbance=disturbance,
        progress=progress,
        info={"case": name, "regressor": regressor, "title": case.title},
    )


def paper_metrics(result: SimulationResult, t_after: float = 5.0) -> dict[str, Any]:
    """The `metrics.json` entry of a case.

    Keys: `t_converge_1deg` [s] (the time after which every joint stays within 1°),
    `rms_deg_after_5s` [°] per joint, `max_abs_torque` [N·m] per joint,
    `torque_variation_per_s` [N·m/s] per joint (over t ≥ 5 s), `max_torque_rate` [N·m/s]
    per joint (the whole run), `rate_limit_share` per joint (None: no rate limit known),
    `eta_final`.
    """
    metrics = tracking_metrics(result, t_start=t_after, band=math.radians(1.0))
    t_conv = metrics.t_converge
    return {
        "t_converge_1deg": None if math.isinf(t_conv) else round(t_conv, 6),
        "rms_deg_after_5s": np.degrees(metrics.rms_error).tolist(),
        "max_abs_torque": metrics.max_abs_torque.tolist(),
        "torque_variation_per_s": metrics.torque_variation_per_s.tolist(),
        "max_torque_rate": metrics.max_torque_rate.tolist(),
        "rate_limit_share": (
            None
            if np.all(np.isnan(metrics.rate_limit_share))
            else metrics.rate_limit_share.tolist()
        ),
        "eta_final": metrics.eta_final.tolist(),
    }
