"""What the plant has and the controller does not know: friction, disturbances, sensor noise.

The uncertainties enter eq. (15): `M q̈ + C q̇ + g + u_τ = u`, with `u_τ` the friction plus the
disturbance torque.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import numpy.typing as npt

from smc_pin.plants.friction import Friction
from smc_pin.sensing.sensor_model import MeasurementNoise

__all__ = ["Friction", "MeasurementNoise", "sinusoidal_disturbance"]


def sinusoidal_disturbance(
    amplitude: float | npt.ArrayLike, frequency: float, nv: int
) -> Callable[[float], np.ndarray]:
    """`d(t) = A sin(ω t)` on every joint: `A` [N·m], `ω` = `frequency` [rad/s]."""
    amp = np.broadcast_to(np.asarray(amplitude, dtype=float), (nv,)).copy()

    def disturbance(t: float) -> np.ndarray:
        out: np.ndarray = amp * math.sin(frequency * t)
        return out

    return disturbance
