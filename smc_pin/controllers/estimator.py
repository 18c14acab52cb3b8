"""`StateEstimator`: what sits between the robot's sensors and the control law.

A real arm hands its controller quantized encoder positions, a velocity that is a filtered
difference of them, and applies the torque one or more periods after it was computed. An
estimator turns the measurements into the state the law should act on, and may predict it
`lead` seconds ahead, to the moment the next torque will land (delay compensation). It is told
every torque commanded, so a model-based estimator knows what acts on the arm.

Use one on its own (`reset`, `update`, `commanded`), give it to `simulate(..., estimator=...)`,
or let `JointSMC.auto(..., sensor=...)` build the one its gains assume into the controller.
"""

from __future__ import annotations

import abc

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from smc_pin._validation import as_vector
from smc_pin.robot import Robot

__all__ = ["StateEstimator", "lead_joint_reference", "lead_task_reference"]


class StateEstimator(abc.ABC):
    """Measured `(q, v)` in, the state the law should use out, once per control period.

    Attributes:
        nq: size of a configuration.
        nv: size of a velocity.
    """

    nq: int
    nv: int

    @property
    def lead(self) -> float:
        """How far ahead [s] of the measurement the estimate is (0: no prediction)."""
        return 0.0

    @abc.abstractmethod
    def reset(self) -> None:
        """Forget the past: the next `update` starts from its measurement."""

    @abc.abstractmethod
    def update(self, q: npt.ArrayLike, v: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """The estimate `(q̂ (nq,), v̂ (nv,))` from this period's measurement.

        Args:
            q: measured configuration `(nq,)`.
            v: measured velocity `(nv,)` [rad/s].

        Raises:
            InputError: on a wrong shape or a non-finite value (no state changes).
        """

    def commanded(self, u: npt.ArrayLike) -> None:  # noqa: B027 - optional for estimators
        """Record the torque `(nv,)` [N·m] commanded this period (model-based estimators)."""

    def hold(self, u0: npt.ArrayLike) -> None:  # noqa: B027 - optional for estimators
        """The torque `(nv,)` [N·m] acting before the first command (model-based estimators).

        It stays until the next `hold` (a `reset` keeps it): the torque a drive holds at rest.
        """

    def sync(self, tau: npt.ArrayLike) -> None:  # noqa: B027 - optional for estimators
        """The torque `(nv,)` [N·m] the joint in fact received for the last command, mid-run.

        A model-based estimator replaces the last torque it was told by it; the start torque
        of `hold` stays.
        """


def lead_joint_reference(
    robot: Robot, q_d: npt.ArrayLike, v_d: npt.ArrayLike, a_d: npt.ArrayLike, lead: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The joint reference `lead` [s] later, to second order: checked `(q_d, v_d, a_d)` out.

    `q_d ⊕ (τ v_d + ½ τ² a_d)`, `v_d + τ a_d`, `a_d` (`pin.integrate` on non-vector-space
    joints). The error is `τ³/6` times the jerk: below 1e-9 rad at τ = 2 ms for the paths here.

    Raises:
        InputError: on a wrong shape or a non-finite value.
    """
    qd = as_vector(q_d, robot.nq, "q_d")
    vd = as_vector(v_d, robot.nv, "v_d")
    ad = as_vector(a_d, robot.nv, "a_d")
    dq = lead * vd + (0.5 * lead * lead) * ad
    q_lead = qd + dq if robot.vector_space else np.asarray(pin.integrate(robot.model, qd, dq))
    return q_lead, vd + lead * ad, ad.copy()


def lead_task_reference(
    target: pin.SE3 | np.ndarray, rates: np.ndarray, accel: np.ndarray, lead: float
) -> tuple[pin.SE3 | np.ndarray, np.ndarray, np.ndarray]:
    """A checked task reference `lead` [s] later, to second order (LOCAL_WORLD_ALIGNED).

    A point: `x + τ ẋ + ½ τ² ẍ`; a pose: its translation so, its rotation
    `exp3(τ ω + ½ τ² ω̇) R` (world-frame angular rates). The rates advance by `τ ẍ`.
    """
    half = 0.5 * lead * lead
    if isinstance(target, pin.SE3):
        p = np.asarray(target.translation) + lead * rates[:3] + half * accel[:3]
        R = pin.exp3(lead * rates[3:] + half * accel[3:]) @ np.asarray(target.rotation)
        return pin.SE3(R, p), rates + lead * accel, accel.copy()
    return target + lead * rates + half * accel, rates + lead * accel, accel.copy()
