"""Concrete joint-space trajectories, each with analytic velocity and acceleration."""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from smc_pin._validation import as_positive_vector
from smc_pin.errors import ConfigurationError
from smc_pin.trajectories.base import (
    JointTrajectory,
    _config_vector,
    _finite_scalar,
    check_time,
)

__all__ = [
    "PaperTrajectory",
    "QuinticTrajectory",
    "SinusoidTrajectory",
    "WaypointTrajectory",
]


def _finite_broadcast(x: npt.ArrayLike, n: int, name: str) -> np.ndarray:
    """Broadcast a scalar or an `(n,)` array to a finite float vector of shape `(n,)`.

    Raises:
        ConfigurationError: on a wrong shape or a non-finite value.
    """
    try:
        arr = np.asarray(x, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ConfigurationError(f"{name} must be a scalar or have shape ({n},): {exc}") from None
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.shape != (n,):
        raise ConfigurationError(f"{name} must be a scalar or have shape ({n},), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ConfigurationError(f"{name} must be finite, got {arr}")
    return np.array(arr, dtype=float)


class PaperTrajectory(JointTrajectory):
    """The desired motion of Su & Leung (1993) for a two-link arm.

    Implements the desired motion of Sec. V: both joints follow
    `q_d(t) = −90° + 52.5°·(1 − cos(1.26 t))`, i.e. `q0 = [−π/2, −π/2]` [rad] and the offset
    `δ(t) = c (1 − cos ωt)` with `c = 52.5°` [rad] and `ω = 1.26` [rad/s] on each joint. The
    motion is periodic with period `2π/ω` [s] and swings each joint from −90° to +15°.

    Args:
        model: Pinocchio model with `nv == 2` (two revolute or continuous joints), or None
            for the plain angle vector `(2,)`. With a model, `q0` is
            `pin.integrate(model, pin.neutral(model), [−π/2, −π/2])`.

    Raises:
        ConfigurationError: if the model does not have exactly two degrees of freedom.
    """

    AMPLITUDE: float = math.radians(52.5)
    """Half swing `c` of each joint [rad]."""
    OMEGA: float = 1.26
    """Angular frequency `ω` [rad/s]."""
    Q_BASE: tuple[float, float] = (-math.pi / 2.0, -math.pi / 2.0)
    """Joint angles at `t = 0` [rad]."""

    def __init__(self, model: pin.Model | None = None) -> None:
        base = np.array(self.Q_BASE)
        if model is None:
            q0 = base
        else:
            if int(model.nv) != 2:
                raise ConfigurationError(
                    f"PaperTrajectory needs a model with nv == 2, got nv = {model.nv}"
                )
            q0 = np.asarray(pin.integrate(model, pin.neutral(model), base), dtype=float)
        super().__init__(q0, model)

    @property
    def duration(self) -> float:
        """Length of the motion [s]: `math.inf` (periodic)."""
        return math.inf

    @property
    def period(self) -> float:
        """Period of the motion, `2π/ω` [s]."""
        return 2.0 * math.pi / self.OMEGA

    def offset(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Tangent offset `c (1 − cos ωt)` and its derivatives on both joints.

        Args:
            t: Time [s].

        Returns:
            `(δ, δ̇, δ̈)`, each of shape `(2,)` [rad, rad/s, rad/s²].

        Raises:
            InputError: if `t` is not finite.
        """
        t = check_time(t)
        c, w = self.AMPLITUDE, self.OMEGA
        cos, sin = math.cos(w * t), math.sin(w * t)
        d, d_dot, d_ddot = c * (1.0 - cos), c * w * sin, c * w * w * cos  # the same on both
        return np.array((d, d)), np.array((d_dot, d_dot)), np.array((d_ddot, d_ddot))


class SinusoidTrajectory(JointTrajectory):
    """A sinusoid on each joint around a base configuration.

    The offset is `δ_i(t) = A_i sin(2π f_i t + φ_i)`, so `q_d(0) = integrate(q0, A sin φ)`.

    Args:
        q0: Base configuration, shape `(nq,)` [rad or m].
        amplitude: Amplitude `A`, a scalar or shape `(nv,)` [rad or m]; any sign.
        frequency: Frequency `f`, a positive scalar or shape `(nv,)` [Hz].
        phase: Phase `φ`, a scalar or shape `(nv,)` [rad].
        model: Pinocchio model, or None for a vector space (`nq = nv = len(q0)`).

    Raises:
        ConfigurationError: on a wrong shape, a non-finite value or a non-positive frequency.
    """

    def __init__(
        self,
        q0: npt.ArrayLike,
        amplitude: npt.ArrayLike,
        frequency: npt.ArrayLike,
        phase: npt.ArrayLike = 0.0,
        model: pin.Model | None = None,
    ) -> None:
        super().__init__(q0, model)
        self._amplitude = _finite_broadcast(amplitude, self.nv, "amplitude")
        self._frequency = as_positive_vector(frequency, self.nv, "frequency")
        self._phase = _finite_broadcast(phase, self.nv, "phase")
        self._omega = 2.0 * math.pi * self._frequency

    @property
    def amplitude(self) -> np.ndarray:
        """Amplitude per joint, shape `(nv,)` [rad or m]."""
        return np.array(self._amplitude, dtype=float)

    @property
    def frequency(self) -> np.ndarray:
        """Frequency per joint, shape `(nv,)` [Hz]."""
        return np.array(self._frequency, dtype=float)

    @property
    def phase(self) -> np.ndarray:
        """Phase per joint, shape `(nv,)` [rad]."""
        return np.array(self._phase, dtype=float)

    @property
    def duration(self) -> float:
        """Length of the motion [s]: `math.inf` (periodic)."""
        return math.inf

    def offset(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Tangent offset `A sin(2π f t + φ)` and its derivatives.

        Args:
            t: Time [s].

        Returns:
            `(δ, δ̇, δ̈)`, each of shape `(nv,)` [rad, rad/s, rad/s² or m, m/s, m/s²].

        Raises:
            InputError: if `t` is not finite.
        """
        t = check_time(t)
        arg = self._omega * t + self._phase
        s, c = np.sin(arg), np.cos(arg)
        a, w = self._amplitude, self._omega
        return a * s, a * w * c, -a * w * w * s


class QuinticTrajectory(JointTrajectory):
    """A rest-to-rest quintic from `q_start` to `q_goal`.

    The offset is `δ(t) = s(τ) δ_goal` with `τ = (t − t_start) / duration` clipped to
    `[0, 1]`, `s(τ) = 10τ³ − 15τ⁴ + 6τ⁵` and `δ_goal = pin.difference(model, q_start, q_goal)`
    (or `q_goal − q_start` without a model; continuous joints take the shortest way round).
    Velocity and acceleration are zero at both ends, so the reference is C² for all `t`: it
    holds `q_start` before `t_start` and `q_goal` after `t_start + duration`.

    Args:
        q_start: Start configuration, shape `(nq,)` [rad or m].
        q_goal: Goal configuration, shape `(nq,)` [rad or m].
        duration: Length of the motion, positive [s].
        model: Pinocchio model, or None for a vector space (`nq = nv = len(q_start)`).
        t_start: Time at which the motion starts [s].

    Raises:
        ConfigurationError: on a wrong shape, a non-finite value or a non-positive duration.
    """

    def __init__(
        self,
        q_start: npt.ArrayLike,
        q_goal: npt.ArrayLike,
        duration: float,
        model: pin.Model | None = None,
        t_start: float = 0.0,
    ) -> None:
        super().__init__(q_start, model)
        self._q_goal = _config_vector(q_goal, model, "q_goal", self.nq)
        self._duration = _finite_scalar(duration, "duration")
        if self._duration <= 0.0:
            raise ConfigurationError(f"duration must be positive, got {duration!r}")
        self._t_start = _finite_scalar(t_start, "t_start")
        if model is None:
            self._delta_goal = self._q_goal - self._q0
        else:
            self._delta_goal = np.asarray(
                pin.difference(model, self._q0, self._q_goal), dtype=float
            )

    @property
    def q_goal(self) -> np.ndarray:
        """A copy of the goal configuration, shape `(nq,)` [rad or m]."""
        return np.array(self._q_goal, dtype=float)

    @property
    def duration(self) -> float:
        """Length of the motion [s]."""
        return self._duration

    @property
    def t_start(self) -> float:
        """Time at which the motion starts [s]."""
        return self._t_start

    def offset(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Tangent offset `s(τ) δ_goal` and its derivatives.

        Args:
            t: Time [s].

        Returns:
            `(δ, δ̇, δ̈)`, each of shape `(nv,)` [rad, rad/s, rad/s² or m, m/s, m/s²].

        Raises:
            InputError: if `t` is not finite.
        """
        t = check_time(t)
        T = self._duration
        tau = min(max((t - self._t_start) / T, 0.0), 1.0)
        s = tau**3 * (10.0 + tau * (-15.0 + 6.0 * tau))
        ds = tau**2 * (30.0 + tau * (-60.0 + 30.0 * tau)) / T
        dds = tau * (60.0 + tau * (-180.0 + 120.0 * tau)) / (T * T)
        g = self._delta_goal
        return s * g, ds * g, dds * g


class WaypointTrajectory(JointTrajectory):
    """A C² trajectory through `K ≥ 2` waypoints at strictly increasing times.

    The offsets `Δ_k` of the waypoints relative to `waypoints[0]` are accumulated from
    `pin.difference` between consecutive waypoints (so continuous joints are unwrapped and
    each leg takes the shortest way round), then interpolated by a clamped cubic spline with
    zero velocity at both ends. The reference holds `waypoints[0]` before `times[0]` and
    `waypoints[-1]` after `times[-1]`; velocity is continuous there, while the acceleration
    jumps to zero.

    Args:
        waypoints: Configurations, shape `(K, nq)` [rad or m].
        times: Times at which the waypoints are reached, strictly increasing, shape `(K,)` [s].
        model: Pinocchio model, or None for a vector space (`nq = nv = waypoints.shape[1]`).

    Raises:
        ConfigurationError: on a wrong shape, a non-finite value, fewer than two waypoints,
            `len(times) != K` or times that are not strictly increasing.
    """

    def __init__(
        self,
        waypoints: npt.ArrayLike,
        times: npt.ArrayLike,
        model: pin.Model | None = None,
    ) -> None:
        try:
            wps = np.asarray(waypoints, dtype=float)
            ts = np.asarray(times, dtype=float)
        except (TypeError, ValueError) as exc:
            raise ConfigurationError(f"waypoints and times must be numeric: {exc}") from None
        if wps.ndim != 2 or wps.shape[0] < 2:
            raise ConfigurationError(
                f"waypoints must have shape (K, nq) with K >= 2, got {wps.shape}"
            )
        if model is not None and wps.shape[1] != int(model.nq):
            raise ConfigurationError(f"waypoints must have shape (K, {model.nq}), got {wps.shape}")
        K = wps.shape[0]
        if ts.shape != (K,):
            raise ConfigurationError(f"times must have shape ({K},), got {ts.shape}")
        if not np.all(np.isfinite(ts)):
            raise ConfigurationError(f"times must be finite, got {ts}")
        if np.any(np.diff(ts) <= 0.0):
            raise ConfigurationError(f"times must be strictly increasing, got {ts}")
        super().__init__(wps[0], model)
        self._waypoints = np.stack(
            [_config_vector(w, model, f"waypoints[{k}]", self.nq) for k, w in enumerate(wps)]
        )
        self._times = ts.copy()
        offsets = np.zeros((K, self.nv))
        for k in range(1, K):
            if model is None:
                offsets[k] = self._waypoints[k] - self._waypoints[0]
            else:
                step = pin.difference(model, self._waypoints[k - 1], self._waypoints[k])
                offsets[k] = offsets[k - 1] + np.asarray(step, dtype=float)
        self._offsets = offsets
        from scipy.interpolate import CubicSpline  # scipy.interpolate: 0.15 s, only here

        self._spline = CubicSpline(ts, offsets, axis=0, bc_type="clamped")

    @property
    def waypoints(self) -> np.ndarray:
        """A copy of the waypoints, shape `(K, nq)` [rad or m]."""
        return np.array(self._waypoints, dtype=float)

    @property
    def times(self) -> np.ndarray:
        """A copy of the waypoint times, shape `(K,)` [s]."""
        return np.array(self._times, dtype=float)

    @property
    def duration(self) -> float:
        """Length of the motion, `times[-1] − times[0]` [s]."""
        return float(self._times[-1] - self._times[0])

    @property
    def t_start(self) -> float:
        """Time of the first waypoint [s]."""
        return float(self._times[0])

    def offset(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Spline offset relative to `waypoints[0]` and its derivatives.

        Args:
            t: Time [s].

        Returns:
            `(δ, δ̇, δ̈)`, each of shape `(nv,)` [rad, rad/s, rad/s² or m, m/s, m/s²].

        Raises:
            InputError: if `t` is not finite.
        """
        t = check_time(t)
        zero = np.zeros(self.nv)
        if t < self._times[0]:
            return self._offsets[0].copy(), zero, zero.copy()
        if t > self._times[-1]:
            return self._offsets[-1].copy(), zero, zero.copy()
        spline = self._spline
        return (
            np.asarray(spline(t), dtype=float),
            np.asarray(spline(t, 1), dtype=float),
            np.asarray(spline(t, 2), dtype=float),
        )
