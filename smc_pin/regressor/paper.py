"""`PaperRegressor`: the paper's own 3-parameter Φ for the Sec. V two-link arm."""

from __future__ import annotations

import math

import numpy as np

from smc_pin._jit import jit
from smc_pin.errors import ConfigurationError
from smc_pin.regressor.base import Regressor
from smc_pin.regressor.slotine_li import SlotineLiRegressor
from smc_pin.robot import Robot

__all__ = ["PaperRegressor"]


class PaperRegressor(Regressor):
    """Sec. V's regressor, `α = ((m1+m2) r1², m2 r2², m2 r1 r2)`, with `e = g / r1`.

    Implements the regressor of Sec. V (with the erratum `Φ_11 = q̈_1r + e cos θ`):

        Φ_11 = q̈_1r + e cos θ        Φ_12 = q̈_1r + q̈_2r
        Φ_13 = (2 q̈_1r + q̈_2r) cos φ − (φ̇ q̇_1r + (θ̇ + φ̇) q̇_2r) sin φ + e cos(θ + φ)
        Φ_21 = 0                     Φ_22 = q̈_1r + q̈_2r
        Φ_23 = θ̇ q̇_1r sin φ + q̈_1r cos φ + e cos(θ + φ)

    `q = (θ, φ)`, θ from the horizontal positive upwards, φ relative to link 1. The kinematic
    constants `r1` (the distance between the joints) and `g` are read from the robot.

    Args:
        robot: a two-joint arm with point masses at the link tips (su_leung_2link).

    Raises:
        ConfigurationError: if the robot is not a two-revolute-joint arm.
    """

    basis = "paper"
    n_params = 3

    def __init__(self, robot: Robot) -> None:
        joints = [robot.model.joints[j].shortname() for j in range(1, robot.model.njoints)]
        if robot.nv != 2 or robot.nq != 2 or not all(j.startswith("JointModelR") for j in joints):
            raise ConfigurationError(
                f"the paper's regressor is for a two-revolute-joint planar arm; {robot.name!r} "
                f"has joints {joints}"
            )
        self.robot = robot
        self.r1 = float(np.linalg.norm(robot.model.jointPlacements[2].translation))
        self.g = float(np.linalg.norm(robot.model.gravity.linear))
        if self.r1 <= 0:
            raise ConfigurationError("the paper's regressor needs r1 > 0 between the two joints")
        self._reference = SlotineLiRegressor(robot)

    def compute_into(
        self, q: np.ndarray, v: np.ndarray, v_r: np.ndarray, a_r: np.ndarray, out: np.ndarray
    ) -> None:
        """Write the paper's Φ `(2, 3)` into `out`, unchecked. Implements Sec. V's Φ."""
        _paper_phi(q, v, v_r, a_r, self.g / self.r1, out)

    def parameters(self, robot: Robot | None = None) -> np.ndarray:
        """The paper's α `(3,)` of `robot` [kg·m²], fitted exactly against Pinocchio's Φ.

        α is the least-squares solution of `Φ_paper α = Φ_std π` over random states; the fit
        must be exact (to 1e-9 relative), which holds for point masses at the link tips.

        Raises:
            ConfigurationError: if `robot` is not of the paper's point-mass structure.
        """
        robot = self.robot if robot is None else robot
        pi = self._reference.parameters(robot)
        rng = np.random.default_rng(0)
        rows_a, rows_b = [], []
        for _ in range(20):
            q = rng.uniform(-math.pi, math.pi, 2)
            v, v_r, a_r = rng.standard_normal((3, 2))
            rows_a.append(self(q, v, v_r, a_r))
            rows_b.append(self._reference(q, v, v_r, a_r) @ pi)
        mat, rhs = np.vstack(rows_a), np.concatenate(rows_b)
        alpha, *_ = np.linalg.lstsq(mat, rhs, rcond=None)
        residual = float(np.max(np.abs(mat @ alpha - rhs)) / max(1.0, float(np.max(np.abs(rhs)))))
        if residual > 1e-9:
            raise ConfigurationError(
                f"robot {robot.name!r} is not of the paper's point-mass structure "
                f"(fit residual {residual:.2e}); use SlotineLiRegressor"
            )
        return np.asarray(alpha)


@jit
def _paper_phi(
    q: np.ndarray, v: np.ndarray, v_r: np.ndarray, a_r: np.ndarray, e: float, out: np.ndarray
) -> None:
    """Sec. V's Φ `(2, 3)` into `out`; `e = g / r1` [1/s²]."""
    th, ph = q[0], q[1]
    thd, phd = v[0], v[1]
    v1, v2 = v_r[0], v_r[1]
    a1, a2 = a_r[0], a_r[1]
    c, s = math.cos(ph), math.sin(ph)
    c12 = e * math.cos(th + ph)
    out[0, 0] = a1 + e * math.cos(th)
    out[0, 1] = a1 + a2
    out[0, 2] = (2.0 * a1 + a2) * c - (phd * v1 + (thd + phd) * v2) * s + c12
    out[1, 0] = 0.0
    out[1, 1] = a1 + a2
    out[1, 2] = thd * v1 * s + a1 * c + c12
