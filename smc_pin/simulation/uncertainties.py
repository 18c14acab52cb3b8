"""What the plant has and the controller does not know: friction, disturbances, sensor noise.

The uncertainties enter eq. (15): `M q̈ + C q̇ + g + u_τ = u`, with `u_τ` the friction plus the
disturbance torque.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from smc_pin.errors import ConfigurationError

__all__ = ["Friction", "MeasurementNoise", "sinusoidal_disturbance"]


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


@dataclass(frozen=True)
class MeasurementNoise:
    """Zero-mean Gaussian noise on the measured `q` (in the tangent space) and `v`.

    Attributes:
        q_std: standard deviation on positions [rad], scalar or per joint.
        v_std: standard deviation on velocities [rad/s], scalar or per joint.
    """

    q_std: float | npt.ArrayLike = 0.0
    v_std: float | npt.ArrayLike = 0.0


def sinusoidal_disturbance(
    amplitude: float | npt.ArrayLike, frequency: float, nv: int
) -> Callable[[float], np.ndarray]:
    """`d(t) = A sin(ω t)` on every joint: `A` [N·m], `ω` = `frequency` [rad/s]."""
    amp = np.broadcast_to(np.asarray(amplitude, dtype=float), (nv,)).copy()

    def disturbance(t: float) -> np.ndarray:
        out: np.ndarray = amp * math.sin(frequency * t)
        return out

    return disturbance
