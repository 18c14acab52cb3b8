"""`ReachingGovernor`: a large initial error closed along a smooth path, not by the feedback.

Beyond the paper. A sliding mode law asked to close a large error `q̃` at once demands
`K_d M (q̃̇ + Λ q̃)`: tens of thousands of N·m for 0.3 rad, far beyond what a drive can apply,
and, under a torque-rate limit, a torque that lags its demand (the loop through the rate limit
then loses stability). The governor instead hands the law a reference that starts where the
arm is and converges to the desired one:

`q_g = q_d ⊕ e`, `q̇_g = q̇_d + ė`, `q̈_g = q̈_d + ë`, with the offset `e (nv,)` obeying the
critically damped third-order filter `e⃛ = −ω³ e − 3ω² ė − 3ω ë`, started at the first step
from the measured error `e(0) = q ⊖ q_d`, `ė(0) = q̇ − q̇_d`, `ë(0) = 0`.

From rest (`ė(0) = 0`) each joint's offset is `e(0) (1 + ωt + ω²t²/2) exp(−ωt)`: it decays
monotonically (no overshoot), its acceleration and jerk start at zero and `−ω³ e(0)`; the law
sees a small error throughout, and the torque it asks for moves at about `M ω³ abs(e(0))`
[N·m/s]. `ω` is chosen at the start so that this stays within a share of the drive's rate
limit on every joint (`bandwidth_for`). The governor acts once per run (after `reset`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from smc_pin._validation import as_positive_vector
from smc_pin.errors import ConfigurationError

__all__ = ["ReachingGovernor", "ReachingSpec"]


@dataclass(frozen=True)
class ReachingSpec:
    """A bounded reaching phase for a joint-space law (beyond the paper).

    Attributes:
        max_velocity: v̄ > 0 [rad/s], scalar or `(nv,)`: the largest velocity `Λ q̃` may ask
            for (`JointReference`); None: unbounded.
        bandwidth: ω > 0 [rad/s] of the `ReachingGovernor` that closes the error found at the
            first step along a smooth, monotone path (lowered under a drive's rate limit);
            None: the law closes it directly.

    Raises:
        ConfigurationError: a velocity or bandwidth that is not > 0.
    """

    max_velocity: float | tuple[float, ...] | None = None
    bandwidth: float | None = None

    def __post_init__(self) -> None:
        if self.max_velocity is not None:
            v = np.asarray(self.max_velocity, dtype=float)
            if v.ndim > 1 or not (np.all(np.isfinite(v)) and np.all(v > 0)):
                raise ConfigurationError(
                    f"max_reaching_velocity must be > 0 [rad/s], got {self.max_velocity!r}"
                )
            object.__setattr__(
                self, "max_velocity", float(v) if v.ndim == 0 else tuple(float(x) for x in v)
            )
        b = self.bandwidth
        if b is not None:
            if isinstance(b, bool) or not (math.isfinite(b) and b > 0):
                raise ConfigurationError(f"reaching max_bandwidth must be > 0 [rad/s], got {b!r}")
            object.__setattr__(self, "bandwidth", float(b))


class ReachingGovernor:
    """The offset `e` of the governed reference from the desired one, per joint.

    Args:
        n_joints: nv.
        max_bandwidth: the largest ω [rad/s] (the reaching is then over in about `7 / ω` s).
        jerk_torque_rate: the torque rate [N·m/s], scalar or `(nv,)`, that the reaching's
            initial jerk may ask for (`M_jj ω³ abs(e_j(0))`); None: ω is `max_bandwidth`.

    Raises:
        ConfigurationError: a bandwidth or rate that is not > 0.
    """

    def __init__(
        self,
        n_joints: int,
        max_bandwidth: float,
        jerk_torque_rate: npt.ArrayLike | None = None,
    ) -> None:
        if not (np.isfinite(max_bandwidth) and max_bandwidth > 0):
            raise ConfigurationError(
                f"reaching max_bandwidth must be > 0 [rad/s], got {max_bandwidth!r}"
            )
        self.n_joints = int(n_joints)
        self.max_bandwidth = float(max_bandwidth)
        self.jerk_torque_rate = (
            None
            if jerk_torque_rate is None
            else as_positive_vector(jerk_torque_rate, self.n_joints, "jerk_torque_rate")
        )
        self._state = np.zeros((3, self.n_joints))  # e, ė, ë
        self.bandwidth = self.max_bandwidth
        self.started = False

    @property
    def offset(self) -> np.ndarray:
        """`(e, ė, ë)` `(3, nv)` [rad, rad/s, rad/s²] now (a copy)."""
        return self._state.copy()

    def reset(self) -> None:
        """Forget the offset: the next `start` takes the error again."""
        self._state[:] = 0.0
        self.started = False

    def bandwidth_for(self, error: np.ndarray, inertia_diagonal: np.ndarray | None) -> float:
        """ω: `max_bandwidth`, or less so that `M_jj ω³ abs(e_j) <= jerk_torque_rate_j`."""
        omega = self.max_bandwidth
        if self.jerk_torque_rate is None or inertia_diagonal is None:
            return omega
        demand = np.abs(inertia_diagonal) * np.abs(error)
        for j in range(self.n_joints):
            if demand[j] > 0.0:
                omega = min(omega, float(np.cbrt(self.jerk_torque_rate[j] / demand[j])))
        return omega

    def start(
        self,
        error: np.ndarray,
        velocity_error: np.ndarray,
        inertia_diagonal: np.ndarray | None = None,
    ) -> None:
        """Begin from the measured error `q ⊖ q_d (nv,)` [rad] and `q̇ − q̇_d (nv,)` [rad/s]."""
        self._state[0] = error
        self._state[1] = velocity_error
        self._state[2] = 0.0
        self.bandwidth = self.bandwidth_for(np.asarray(error), inertia_diagonal)
        self.started = True

    def advance(self, dt: float) -> None:
        """Integrate the filter over `dt` [s] (exactly: the matrix exponential of its chain)."""
        w = self.bandwidth
        # the triple pole at −ω, per joint: x(t + dt) = exp(A dt) x(t)
        phi = _triple_pole_transition(w, dt) * np.exp(-w * dt)
        self._state[:] = phi @ self._state


def _triple_pole_transition(w: float, t: float) -> np.ndarray:
    """`exp(A t) exp(ω t)` `(3, 3)` for the companion matrix of `(s + ω)³`."""
    x = w * t
    # columns: responses to unit e, ė, ë (times exp(ωt)); from the Laplace inverse
    e_e = 1.0 + x + 0.5 * x * x
    e_de = t * (1.0 + x)
    e_dde = 0.5 * t * t
    de_e = -0.5 * w * x * x
    de_de = 1.0 + x - x * x
    de_dde = t * (1.0 - 0.5 * x)
    dde_e = -0.5 * w * w * x * (2.0 - x)
    dde_de = -w * x * (3.0 - x)
    dde_dde = 1.0 - 2.0 * x + 0.5 * x * x
    return np.array([[e_e, e_de, e_dde], [de_e, de_de, de_dde], [dde_e, dde_de, dde_dde]])
