"""Long-run adaptation safety: do the bound estimates stay bounded under sensor noise?"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from smc_pin.controllers import JointSMC, LawOptions
from smc_pin.regressor import SlotineLiRegressor
from smc_pin.robot import load_robot
from smc_pin.simulation import MeasurementNoise, simulate
from smc_pin.trajectories import SinusoidTrajectory

__all__ = ["EtaRun", "eta_long_run"]


@dataclass(frozen=True)
class EtaRun:
    """Σ η̂ at the quarters of a long noisy run.

    Attributes:
        steps: control steps simulated.
        v_std: velocity noise [rad/s] (the boundary layer is 0.05 rad/s).
        leakage: σ-modification rate [1/s] (0: the paper's law).
        eta_sum_quarters: Σ η̂ after 1/4, 1/2, 3/4 and all of the run.
        max_abs_error_deg: max tracking error over the last quarter [deg].
    """

    steps: int
    v_std: float
    leakage: float
    eta_sum_quarters: list[float]
    max_abs_error_deg: float

    def as_dict(self) -> dict[str, Any]:
        """JSON-friendly fields."""
        return asdict(self)


def eta_long_run(
    steps: int = 1_000_000, v_std: float = 0.005, leakage: float = 0.0, progress: bool = True
) -> EtaRun:
    """The paper arm (base basis, nominal, φ = 0.05) tracking sinusoids for `steps` steps.

    Control and plant at 1 kHz (semi-implicit Euler), noise on q (1e-4 rad) and v, a 0.3 kg
    unknown load: the scenario of `tests/test_safety.py`, `steps` long.
    """
    robot = load_robot("su_leung_2link", load_geometry=False)
    ctrl = JointSMC(
        SlotineLiRegressor(robot, "base"),
        4.0,
        8.0,
        0.5,
        0.1,
        boundary_layer=0.05,
        nominal="urdf",
        options=LawOptions(leakage=leakage),
    )
    q0 = robot.configuration([-1.2, 0.9])
    result = simulate(
        robot.with_payload(0.3, (0.8, 0.0, 0.0), joint="joint2"),
        ctrl,
        SinusoidTrajectory(q0, 0.3, 0.5, model=robot.model),
        steps * 1e-3,
        control_dt=1e-3,
        plant_dt=1e-3,
        integrator="semi_implicit_euler",
        noise=MeasurementNoise(q_std=1e-4, v_std=v_std),
        progress=progress,
        seed=3,
    )
    total = result.eta.sum(axis=1)
    n = len(total)
    quarters = [float(total[n * k // 4 - 1]) for k in (1, 2, 3, 4)]
    tail = result.q_error[3 * n // 4 :]
    return EtaRun(steps, v_std, leakage, quarters, float(np.degrees(np.max(np.abs(tail)))))
