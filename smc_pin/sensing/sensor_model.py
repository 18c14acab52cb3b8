"""`SensorModel`: what a real arm hands its controller, and when its torque lands.

Per control period `T`, from the plant's true `(q, v)`:

- **positions** are quantized to the encoder's resolution `r` (`round(θ / r) r` per joint;
  continuous joints on their angle), then Gaussian noise is added if asked;
- **velocity** is the plant's own (`"measured"`), or the difference of successive quantized
  positions over `T` (`"difference"`), the usual estimate from encoders; either may then pass
  a first-order low-pass filter at `velocity_cutoff_hz`;
- **torque** commanded at `t_k` acts from `t_{k+d}` (`d = delay_periods`), held over a period;
  zero acts until the first command arrives.

`SensorModel.realistic()` is the combination named in the reality-gap study: 18-bit encoders
(`2π / 2¹⁸` rad), differenced velocity through a 60 Hz filter, torque one period late.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from smc_pin._validation import as_vector, check_dt
from smc_pin.errors import ConfigurationError
from smc_pin.robot import Robot

__all__ = ["VELOCITY_SOURCES", "MeasurementNoise", "Sensor", "SensorModel"]

VELOCITY_SOURCES = ("measured", "difference")


@dataclass(frozen=True)
class MeasurementNoise:
    """Zero-mean Gaussian noise on the measured `q` (in the tangent space) and `v`.

    Attributes:
        q_std: standard deviation on positions [rad], scalar or per joint.
        v_std: standard deviation on velocities [rad/s], scalar or per joint.
    """

    q_std: float | npt.ArrayLike = 0.0
    v_std: float | npt.ArrayLike = 0.0


@dataclass(frozen=True)
class SensorModel:
    """The sensing and actuation of a real arm, as the controller meets them.

    Attributes:
        position_resolution: the encoder's step r > 0 [rad] (m on prismatic joints), or None
            for exact positions.
        velocity: `"measured"` (the plant's velocity) or `"difference"` (of the quantized
            positions over the period).
        velocity_cutoff_hz: a first-order low-pass filter on the velocity [Hz], or None.
        noise: Gaussian noise added to the positions and velocities, or None.
        delay_periods: d ≥ 0, the whole control periods between computing a torque and its
            landing on the arm.

    Raises:
        ConfigurationError: a resolution ≤ 0, an unknown velocity source, a cutoff ≤ 0 or a
            negative or fractional delay.
    """

    position_resolution: float | None = None
    velocity: str = "measured"
    velocity_cutoff_hz: float | None = None
    noise: MeasurementNoise | None = None
    delay_periods: int = 0

    def __post_init__(self) -> None:
        r = self.position_resolution
        if r is not None and not (isinstance(r, int | float) and math.isfinite(r) and r > 0):
            raise ConfigurationError(
                f"position_resolution must be None (exact) or a step > 0 rad, got {r!r}"
            )
        if self.velocity not in VELOCITY_SOURCES:
            raise ConfigurationError(
                f"velocity must be one of {VELOCITY_SOURCES}, got {self.velocity!r}"
            )
        fc = self.velocity_cutoff_hz
        if fc is not None and not (isinstance(fc, int | float) and math.isfinite(fc) and fc > 0):
            raise ConfigurationError(
                f"velocity_cutoff_hz must be None (no filter) or > 0 Hz, got {fc!r}"
            )
        d = self.delay_periods
        if isinstance(d, bool) or not isinstance(d, int | np.integer) or d < 0:
            raise ConfigurationError(f"delay_periods must be an integer >= 0, got {d!r}")

    @classmethod
    def exact(cls) -> SensorModel:
        """The ideal sensor: the true state, torque applied at once."""
        return cls()

    @classmethod
    def realistic(cls) -> SensorModel:
        """18-bit encoders, differenced velocity through a 60 Hz filter, one period late."""
        return cls(
            position_resolution=2.0 * math.pi / 2**18,
            velocity="difference",
            velocity_cutoff_hz=60.0,
            delay_periods=1,
        )

    @property
    def is_exact(self) -> bool:
        """True when the controller sees the true state and its torque lands at once."""
        return self == SensorModel()

    def make(self, robot: Robot, control_dt: float, seed: int = 0) -> Sensor:
        """The running sensor for `robot` at the period `control_dt` [s] (noise seeded)."""
        return Sensor(self, robot, control_dt, seed)


class Sensor:
    """A `SensorModel` running on one arm: `measure` each period, `actuate` each torque.

    Args:
        model: the sensor's description.
        robot: the arm (joint kinds for quantization and differencing).
        control_dt: the period T [s].
        seed: seed of the noise.
    """

    def __init__(self, model: SensorModel, robot: Robot, control_dt: float, seed: int = 0) -> None:
        self.model = model
        self.robot = robot
        self.control_dt = check_dt(control_dt, "control_dt")
        self.nq, self.nv = robot.nq, robot.nv
        self._pmodel = robot.model
        self._vector_space = robot.vector_space
        self._rng = np.random.default_rng(seed)
        fc = model.velocity_cutoff_hz
        self.alpha = 1.0 if fc is None else 1.0 - math.exp(-2.0 * math.pi * fc * self.control_dt)
        self._q_std = self._v_std = None
        if model.noise is not None:
            self._q_std = np.broadcast_to(np.asarray(model.noise.q_std, float), (self.nv,)).copy()
            self._v_std = np.broadcast_to(np.asarray(model.noise.v_std, float), (self.nv,)).copy()
        # continuous joints: (idx_q of cos, idx_v); other 1-dof joints quantize q directly
        pm = robot.model
        self._angles = [
            (int(pm.joints[j].idx_q), int(pm.joints[j].idx_v))
            for j in range(1, pm.njoints)
            if pm.joints[j].nq == 2 and pm.joints[j].nv == 1
        ]
        self._plain = np.array(
            [int(pm.joints[j].idx_q) for j in range(1, pm.njoints) if pm.joints[j].nq == 1],
            dtype=np.int64,
        )
        self._queue: deque[np.ndarray] = deque()
        self._q_prev: np.ndarray | None = None
        self._v_filt = np.zeros(self.nv)
        self.reset()

    def reset(self, u0: npt.ArrayLike | None = None) -> None:
        """Fill the torque pipeline with `u0 (nv,)` [N·m]; forget the velocity history.

        `u0` (default zeros) is the torque acting until the first command lands.
        """
        held = np.zeros(self.nv) if u0 is None else as_vector(u0, self.nv, "u0")
        self._queue = deque(held.copy() for _ in range(self.model.delay_periods))
        self._q_prev = None

    def quantize(self, q: npt.ArrayLike) -> np.ndarray:
        """`q (nq,)` rounded to the encoder step on every joint (angles of continuous ones)."""
        qa = as_vector(q, self.nq, "q").copy()
        r = self.model.position_resolution
        if r is None:
            return qa
        qa[self._plain] = np.round(qa[self._plain] / r) * r
        for iq, _ in self._angles:
            angle = round(math.atan2(qa[iq + 1], qa[iq]) / r) * r
            qa[iq], qa[iq + 1] = math.cos(angle), math.sin(angle)
        return qa

    def measure(self, q: npt.ArrayLike, v: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """What the controller reads this period from the true `q (nq,)`, `v (nv,)`."""
        q_m = self.quantize(q)
        v_true = as_vector(v, self.nv, "v")
        if self._q_std is not None and self._v_std is not None:
            dq = self._rng.normal(0.0, 1.0, self.nv) * self._q_std
            q_m = (
                q_m + dq if self._vector_space else np.asarray(pin.integrate(self._pmodel, q_m, dq))
            )
        first = self._q_prev is None
        if self.model.velocity == "measured" or self._q_prev is None:
            v_raw = v_true.copy()
        elif self._vector_space:
            v_raw = (q_m - self._q_prev) / self.control_dt
        else:
            v_raw = np.asarray(pin.difference(self._pmodel, self._q_prev, q_m)) / self.control_dt
        self._q_prev = q_m
        if first:
            self._v_filt[:] = v_raw
        else:
            self._v_filt += self.alpha * (v_raw - self._v_filt)
        v_m = self._v_filt.copy()
        if self._v_std is not None:
            v_m += self._rng.normal(0.0, 1.0, self.nv) * self._v_std
        return q_m, v_m

    def actuate(self, u: npt.ArrayLike) -> np.ndarray:
        """The torque `(nv,)` [N·m] that acts this period, given the one commanded now."""
        ua = as_vector(u, self.nv, "torque").copy()
        if self.model.delay_periods == 0:
            return ua
        self._queue.append(ua)
        return self._queue.popleft()
