"""`VelocityFilter`: a first-order low-pass filter on the measured velocity."""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from smc_pin._validation import as_vector, check_dt
from smc_pin.controllers.estimator import StateEstimator
from smc_pin.errors import ConfigurationError

__all__ = ["VelocityFilter"]


class VelocityFilter(StateEstimator):
    """`v̂_k = v̂_{k−1} + α (v_k − v̂_{k−1})`, `α = 1 − exp(−2π f_c T)`; `q` passes through.

    The discrete first-order filter with the step response of `1 − exp(−2π f_c t)` sampled
    at the period `T`. The first `update` after `reset` starts the filter at its input.

    Args:
        nq: size of a configuration.
        nv: size of a velocity.
        cutoff_hz: f_c > 0 [Hz].
        control_dt: T > 0 [s].

    Raises:
        ConfigurationError: on a non-positive cutoff or period.
    """

    def __init__(self, nq: int, nv: int, cutoff_hz: float, control_dt: float) -> None:
        if not (math.isfinite(cutoff_hz) and cutoff_hz > 0):
            raise ConfigurationError(f"cutoff_hz must be > 0 Hz, got {cutoff_hz!r}")
        self.nq, self.nv = int(nq), int(nv)
        self.cutoff_hz = float(cutoff_hz)
        self.control_dt = check_dt(control_dt, "control_dt")
        self.alpha = 1.0 - math.exp(-2.0 * math.pi * self.cutoff_hz * self.control_dt)
        self._v = np.zeros(self.nv)
        self._started = False

    @property
    def lag(self) -> float:
        """The filter's group delay at low frequency [s]: `T (1 − α) / α`."""
        return self.control_dt * (1.0 - self.alpha) / self.alpha

    def reset(self) -> None:
        """The next `update` starts the filter at its input."""
        self._started = False

    def update(self, q: npt.ArrayLike, v: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """`(q, v̂)`: the configuration as measured, the filtered velocity `(nv,)` [rad/s]."""
        qa = as_vector(q, self.nq, "q")
        va = as_vector(v, self.nv, "v")
        if self._started:
            self._v += self.alpha * (va - self._v)
        else:
            self._v[:] = va
            self._started = True
        return qa.copy(), self._v.copy()
