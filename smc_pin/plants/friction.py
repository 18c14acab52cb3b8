"""`Friction`: the viscous and Coulomb joint friction a plant has and the controller does not know.

It enters eq. (15), `M q̈ + C q̇ + g + u_τ = u`, as part of `u_τ`. Every engine takes it: the
Pinocchio plant subtracts it from the torque at each integration stage, MuJoCo maps it to joint
`damping` and `frictionloss`, PyBullet subtracts it at each step.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from smc_pin.errors import ConfigurationError

__all__ = ["Friction"]


def _per_joint(value: npt.ArrayLike, nv: int, name: str) -> np.ndarray:
    arr = np.broadcast_to(np.asarray(value, dtype=float), (nv,)).copy()
    if not np.all(np.isfinite(arr)) or np.any(arr < 0):
        raise ConfigurationError(f"{name} must be finite and >= 0 (scalar or ({nv},)), got {arr}")
    return arr


@dataclass(frozen=True)
class Friction:
    """Viscous and Coulomb joint friction `F_v q̇ + F_c sgn(q̇)` (Sec. III-B).

    Attributes:
        viscous: F_v ≥ 0, scalar or per joint [N·m·s/rad].
        coulomb: F_c ≥ 0, scalar or per joint [N·m].
    """

    viscous: float | npt.ArrayLike = 0.0
    coulomb: float | npt.ArrayLike = 0.0

    def coefficients(self, nv: int) -> tuple[np.ndarray, np.ndarray]:
        """`(F_v, F_c)`, each `(nv,)`, checked finite and >= 0.

        Raises:
            ConfigurationError: on a negative, non-finite or wrongly shaped coefficient.
        """
        return (
            _per_joint(self.viscous, nv, "viscous friction"),
            _per_joint(self.coulomb, nv, "Coulomb friction"),
        )

    def torque(self, v: np.ndarray) -> np.ndarray:
        """Friction torque `(nv,)` [N·m] at joint velocity `v` `(nv,)` [rad/s]."""
        viscous, coulomb = self.coefficients(v.shape[0])
        return np.asarray(viscous * v + coulomb * np.sign(v))
