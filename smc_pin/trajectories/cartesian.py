"""Cartesian (task-space) trajectories of one frame, with analytic twist and acceleration.

Every reference is in the LOCAL_WORLD_ALIGNED convention: the position `p` of the frame
origin, its linear velocity `ṗ` and acceleration `p̈` in world coordinates, and the angular
velocity `ω` and angular acceleration `ω̇` of the frame in world coordinates. The
`acceleration` of a `CartesianReference` is the time derivative of its `twist`, `(p̈, ω̇)`:
the *classical* acceleration, i.e. what
`pin.getFrameClassicalAcceleration(model, data, frame_id, pin.LOCAL_WORLD_ALIGNED)` and
`J̇ v + J a` (with the LOCAL_WORLD_ALIGNED frame Jacobian) return, not the spatial
acceleration of `pin.getFrameAcceleration`, whose linear part is `p̈ − ω × ṗ`.

A `CartesianTrajectory` combines a position path (`position`) with an orientation profile
(`HeldOrientation`, `SlerpOrientation` or any callable `t -> (R, ω, ω̇)`). `frame_pose`,
the `from_pose` class methods and `start_at_frame` build trajectories that start at a
robot frame's current pose.
"""

from __future__ import annotations

import abc
import math
from typing import TYPE_CHECKING, Any, NamedTuple, Protocol, TypeVar

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from smc_pin.errors import ConfigurationError, InputError
from smc_pin.trajectories.base import _finite_scalar, check_time

if TYPE_CHECKING:
    from smc_pin.robot import Robot

__all__ = [
    "CartesianReference",
    "CartesianTrajectory",
    "CircleTrajectory",
    "FigureEightTrajectory",
    "HeldOrientation",
    "LineTrajectory",
    "OrientationProfile",
    "SlerpOrientation",
    "frame_pose",
    "start_at_frame",
]

_ROTATION_TOL = 1e-6
"""Largest `‖RᵀR − I‖_max` accepted for a rotation matrix (it is then re-orthonormalized)."""
_AXES_TOL = 1e-9
"""Largest deviation from orthonormality accepted for the plane axes `(u, w)`."""

_PLANES: dict[str, tuple[tuple[float, float, float], tuple[float, float, float]]] = {
    "xy": ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0)),
    "xz": ((1.0, 0.0, 0.0), (0.0, 0.0, 1.0)),
    "yz": ((0.0, 1.0, 0.0), (0.0, 0.0, 1.0)),
}


class CartesianReference(NamedTuple):
    """A desired task-space state of one frame at one instant (LOCAL_WORLD_ALIGNED).

    Attributes:
        pose: Desired placement of the frame in the world, `pin.SE3` (rotation `(3, 3)`,
            translation `(3,)` [m]).
        twist: Desired twist `(ṗ, ω)`, shape `(6,)` [m/s, rad/s]: linear velocity of the
            frame origin and angular velocity, both in world coordinates.
        acceleration: Time derivative of `twist`, `(p̈, ω̇)`, shape `(6,)` [m/s², rad/s²],
            in world coordinates (the classical acceleration of the frame origin).
    """

    pose: pin.SE3
    twist: np.ndarray
    acceleration: np.ndarray


class OrientationProfile(Protocol):
    """An orientation as a function of time: `t -> (R, ω, ω̇)`.

    `R` is the frame's rotation in the world, shape `(3, 3)`; `ω` [rad/s] and `ω̇` [rad/s²]
    are its angular velocity and acceleration in world coordinates, shape `(3,)` each
    (LOCAL_WORLD_ALIGNED), so that `Ṙ = [ω]× R`.
    """

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Rotation `(3, 3)`, angular velocity `(3,)` [rad/s], angular acceleration `(3,)`."""
        ...


# --- validation helpers ----------------------------------------------------------------------
def _positive_scalar(x: float, name: str, unit: str) -> float:
    """Return `x` as a finite positive float.

    Raises:
        ConfigurationError: if `x` is not a finite number > 0.
    """
    value = _finite_scalar(x, name)
    if value <= 0.0:
        raise ConfigurationError(f"{name} must be a positive number {unit}, got {x!r}")
    return value


def _point(x: npt.ArrayLike, name: str) -> np.ndarray:
    """Return `x` as a finite float vector of shape `(3,)`.

    Raises:
        ConfigurationError: on a wrong shape or a non-finite entry.
    """
    try:
        arr = np.asarray(x, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ConfigurationError(f"{name} must be a numeric vector of shape (3,): {exc}") from None
    if arr.shape != (3,):
        raise ConfigurationError(f"{name} must have shape (3,), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ConfigurationError(f"{name} must be finite, got {arr}")
    return np.array(arr, dtype=float)


def _rotation(x: npt.ArrayLike, name: str) -> np.ndarray:
    """Return `x` as a rotation matrix `(3, 3)`, projected onto SO(3).

    A matrix with `max|RᵀR − I| ≤ 1e-6` and `det R > 0` is accepted and replaced by its
    nearest rotation (SVD projection), so that round-off does not accumulate.

    Raises:
        ConfigurationError: on a wrong shape, a non-finite entry, a matrix that is not
            orthonormal within 1e-6, or a reflection (`det R < 0`).
    """
    try:
        arr = np.asarray(x, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ConfigurationError(
            f"{name} must be a numeric rotation matrix of shape (3, 3): {exc}"
        ) from None
    if arr.shape != (3, 3):
        raise ConfigurationError(
            f"{name} must be a rotation matrix of shape (3, 3), got {arr.shape}"
        )
    if not np.all(np.isfinite(arr)):
        raise ConfigurationError(f"{name} must be finite, got {arr}")
    err = float(np.max(np.abs(arr.T @ arr - np.eye(3))))
    if err > _ROTATION_TOL:
        raise ConfigurationError(
            f"{name} must be a rotation matrix (RᵀR = I within {_ROTATION_TOL:g}); "
            f"max|RᵀR − I| = {err:.3g}"
        )
    if np.linalg.det(arr) <= 0.0:
        raise ConfigurationError(f"{name} must be a rotation (det R = +1), not a reflection")
    U, _, Vt = np.linalg.svd(arr)
    return np.asarray(U @ Vt, dtype=float)


def _plane_axes(axes: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """Return the plane axes `(u, w)`, each `(3,)`, re-orthonormalized by Gram–Schmidt.

    Raises:
        ConfigurationError: on a shape other than `(2, 3)`, a non-finite entry, or vectors
            that are not orthonormal within 1e-9.
    """
    try:
        arr = np.asarray(axes, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ConfigurationError(f"axes must be two vectors (u, w) of shape (3,): {exc}") from None
    if arr.shape != (2, 3):
        raise ConfigurationError(
            f"axes must be two orthonormal vectors (u, w), shape (2, 3), got {arr.shape}"
        )
    if not np.all(np.isfinite(arr)):
        raise ConfigurationError(f"axes must be finite, got {arr}")
    gram = arr @ arr.T
    err = float(np.max(np.abs(gram - np.eye(2))))
    if err > _AXES_TOL:
        raise ConfigurationError(
            "axes must be two orthonormal vectors (u, w) (unit length, perpendicular, within "
            f"{_AXES_TOL:g}); max|[u w]ᵀ[u w] − I| = {err:.3g}"
        )
    u = arr[0] / np.linalg.norm(arr[0])
    w = arr[1] - float(u @ arr[1]) * u
    w = w / np.linalg.norm(w)
    return np.asarray(u, dtype=float), np.asarray(w, dtype=float)


def _plane(plane: str) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """World axes `(u, w)` of the plane called `plane`.

    Raises:
        ConfigurationError: if `plane` is not one of "xy", "xz", "yz".
    """
    if not isinstance(plane, str) or plane not in _PLANES:
        raise ConfigurationError(f"plane must be one of {', '.join(_PLANES)}, got {plane!r}")
    return _PLANES[plane]


def _quintic(t: float, t_start: float, duration: float) -> tuple[float, float, float]:
    """Quintic time scaling `s = 10τ³ − 15τ⁴ + 6τ⁵` and its time derivatives `(s, ṡ, s̈)`.

    `τ = (t − t_start) / duration` clipped to `[0, 1]`; `ṡ` [1/s] and `s̈` [1/s²] vanish at
    both ends, so the motion is rest to rest and C² for all `t`.
    """
    T = duration
    tau = min(max((t - t_start) / T, 0.0), 1.0)
    s = tau**3 * (10.0 + tau * (-15.0 + 6.0 * tau))
    ds = tau**2 * (30.0 + tau * (-60.0 + 30.0 * tau)) / T
    dds = tau * (60.0 + tau * (-180.0 + 120.0 * tau)) / (T * T)
    return s, ds, dds


# --- orientation profiles --------------------------------------------------------------------
class HeldOrientation:
    """A constant orientation: `R(t) = R`, `ω = ω̇ = 0`.

    Args:
        rotation: Rotation of the frame in the world, shape `(3, 3)`; orthonormal within
            1e-6 with `det = +1` (it is re-orthonormalized).

    Raises:
        ConfigurationError: if `rotation` is not a rotation matrix.
    """

    def __init__(self, rotation: npt.ArrayLike) -> None:
        self._rotation = _rotation(rotation, "rotation")

    @property
    def rotation(self) -> np.ndarray:
        """A copy of the held rotation, shape `(3, 3)`."""
        return np.array(self._rotation, dtype=float)

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Rotation and its (zero) derivatives at time `t`.

        Args:
            t: Time [s].

        Returns:
            `(R (3, 3), ω (3,) [rad/s], ω̇ (3,) [rad/s²])` with `ω = ω̇ = 0`.

        Raises:
            InputError: if `t` is not finite.
        """
        check_time(t)
        return np.array(self._rotation, dtype=float), np.zeros(3), np.zeros(3)


class _RestToRest:
    """A rest-to-rest motion from `start` to `goal` over `[t_start, t_start + duration]`.

    Shared by `SlerpOrientation` (rotations) and `LineTrajectory` (points): the stored ends,
    the timing and its quintic `s(t)`.
    """

    _start: np.ndarray
    _goal: np.ndarray
    _duration: float
    _t_start: float

    def _set_timing(self, duration: float, t_start: float) -> None:
        self._duration = _positive_scalar(duration, "duration", "[s]")
        self._t_start = _finite_scalar(t_start, "t_start")

    @property
    def start(self) -> np.ndarray:
        """A copy of the start: a point `(3,)` [m] or a rotation `(3, 3)`."""
        return np.array(self._start, dtype=float)

    @property
    def goal(self) -> np.ndarray:
        """A copy of the goal: a point `(3,)` [m] or a rotation `(3, 3)`."""
        return np.array(self._goal, dtype=float)

    @property
    def duration(self) -> float:
        """Length of the motion [s]."""
        return self._duration

    @property
    def t_start(self) -> float:
        """Time at which the motion starts [s]."""
        return self._t_start

    @property
    def t_end(self) -> float:
        """Time after which the motion stays at `goal` [s]: `t_start + duration`."""
        return self._t_start + self._duration

    def _timing(self, t: float) -> tuple[float, float, float]:
        """`(s, ṡ, s̈)` of the quintic at time `t` (checked finite)."""
        return _quintic(check_time(t), self._t_start, self._duration)


class SlerpOrientation(_RestToRest):
    """A rest-to-rest geodesic rotation from `start` to `goal` with quintic timing.

    `R(t) = R0 · Exp(s(t) φ)` with `φ = log3(R0ᵀ R1)` (a fixed axis in the start frame),
    `s = 10τ³ − 15τ⁴ + 6τ⁵` and `τ = clip((t − t_start) / duration, 0, 1)`. Because the
    axis is fixed, the world angular velocity and acceleration are exactly
    `ω = ṡ R0 φ` [rad/s] and `ω̇ = s̈ R0 φ` [rad/s²] (LOCAL_WORLD_ALIGNED). The profile holds
    `R0` before `t_start` and `R1` after `t_start + duration`. For a relative rotation of
    exactly π the direction of turn is the one `pin.log3` picks.

    Args:
        start: Start rotation `R0`, shape `(3, 3)`.
        goal: Goal rotation `R1`, shape `(3, 3)`.
        duration: Length of the rotation, positive [s].
        t_start: Time at which the rotation starts [s].

    Raises:
        ConfigurationError: if `start` or `goal` is not a rotation matrix, or `duration` is
            not positive, or `t_start` is not finite.
    """

    def __init__(
        self,
        start: npt.ArrayLike,
        goal: npt.ArrayLike,
        duration: float,
        t_start: float = 0.0,
    ) -> None:
        self._start = _rotation(start, "start")
        self._goal = _rotation(goal, "goal")
        self._set_timing(duration, t_start)
        self._phi = np.asarray(pin.log3(self._start.T @ self._goal), dtype=float)
        self._axis_world = np.asarray(self._start @ self._phi, dtype=float)

    @property
    def angle(self) -> float:
        """Total rotation angle `‖log3(R0ᵀ R1)‖` [rad], in `[0, π]`."""
        return float(np.linalg.norm(self._phi))

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Rotation, world angular velocity and world angular acceleration at time `t`.

        Args:
            t: Time [s].

        Returns:
            `(R (3, 3), ω (3,) [rad/s], ω̇ (3,) [rad/s²])`, `ω` and `ω̇` in world
            coordinates.

        Raises:
            InputError: if `t` is not finite.
        """
        s, ds, dds = self._timing(t)
        R = np.asarray(self._start @ pin.exp3(s * self._phi), dtype=float)
        return R, ds * self._axis_world, dds * self._axis_world


def _orientation_profile(orientation: object, name: str = "orientation") -> OrientationProfile:
    """Return `orientation` as a profile: a profile as is, None as identity, a matrix held.

    Raises:
        ConfigurationError: if `orientation` is neither callable nor a rotation matrix.
    """
    if orientation is None:
        return HeldOrientation(np.eye(3))
    if callable(orientation):
        return orientation
    try:
        arr = np.asarray(orientation, dtype=float)
    except (TypeError, ValueError):
        arr = np.empty(0)
    if arr.shape == (3, 3):
        return HeldOrientation(arr)
    raise ConfigurationError(
        f"{name} must be an orientation profile (callable t -> (R, ω, ω̇), e.g. HeldOrientation "
        f"or SlerpOrientation), a rotation matrix (3, 3) or None, got {orientation!r}"
    )


def _pose_orientation(pose: pin.SE3, orientation: object) -> OrientationProfile:
    """Orientation of a `from_pose` trajectory: "hold" holds `pose.rotation`.

    Raises:
        ConfigurationError: if `orientation` is neither "hold" nor a valid orientation.
    """
    if isinstance(orientation, str):
        if orientation != "hold":
            raise ConfigurationError(
                'orientation must be "hold", an orientation profile or a rotation matrix (3, 3), '
                f"got {orientation!r}"
            )
        return HeldOrientation(np.asarray(pose.rotation, dtype=float))
    return _orientation_profile(orientation)


def _check_pose(pose: object) -> pin.SE3:
    """Return `pose` if it is a `pin.SE3`.

    Raises:
        ConfigurationError: if it is not.
    """
    if not isinstance(pose, pin.SE3):
        raise ConfigurationError(f"pose must be a pinocchio.SE3, got {type(pose).__name__}")
    return pose


# --- trajectories ----------------------------------------------------------------------------
class CartesianTrajectory(abc.ABC):
    """Base class of task-space trajectories: a position path and an orientation profile.

    Calling the trajectory at `t` gives a `CartesianReference` in the LOCAL_WORLD_ALIGNED
    convention: `pose = SE3(R(t), p(t))`, `twist = (ṗ, ω)` and `acceleration = (p̈, ω̇)`,
    all in world coordinates. Subclasses implement `position` analytically and `duration`.

    Args:
        orientation: Orientation profile, a callable `t -> (R (3, 3), ω (3,), ω̇ (3,))` such
            as `HeldOrientation` or `SlerpOrientation`. A rotation matrix `(3, 3)` is held;
            None holds the identity.

    Raises:
        ConfigurationError: if `orientation` is not a profile, a rotation matrix or None.
    """

    def __init__(self, orientation: OrientationProfile | npt.ArrayLike | None = None) -> None:
        self._orientation = _orientation_profile(orientation)

    @property
    def orientation(self) -> OrientationProfile:
        """The orientation profile `t -> (R, ω, ω̇)`."""
        return self._orientation

    @property
    @abc.abstractmethod
    def duration(self) -> float:
        """Length of the motion [s]; `math.inf` for periodic trajectories."""

    @abc.abstractmethod
    def position(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position of the frame origin at time `t` and its first two time derivatives.

        Args:
            t: Time [s].

        Returns:
            `(p, ṗ, p̈)`, each of shape `(3,)` [m, m/s, m/s²], in world coordinates.

        Raises:
            InputError: if `t` is not finite.
        """

    def __call__(self, t: float) -> CartesianReference:
        """Desired pose, twist and acceleration at time `t` (LOCAL_WORLD_ALIGNED).

        Args:
            t: Time [s].

        Returns:
            The reference `(pose SE3, twist (6,) [m/s, rad/s], acceleration (6,)
            [m/s², rad/s²])`, linear part first.

        Raises:
            InputError: if `t` is not finite, or the orientation profile returns arrays of
                the wrong shape.
        """
        t = check_time(t)
        p, dp, ddp = self.position(t)
        R, w, dw = self._orientation(t)
        R = np.asarray(R, dtype=float)
        w = np.asarray(w, dtype=float)
        dw = np.asarray(dw, dtype=float)
        if R.shape != (3, 3) or w.shape != (3,) or dw.shape != (3,):
            raise InputError(
                "the orientation profile must return (R (3, 3), ω (3,), ω̇ (3,)), got shapes "
                f"{R.shape}, {w.shape}, {dw.shape}"
            )
        pose = pin.SE3(R, np.asarray(p, dtype=float))
        return CartesianReference(pose, np.concatenate([dp, w]), np.concatenate([ddp, dw]))


class LineTrajectory(_RestToRest, CartesianTrajectory):
    """A rest-to-rest straight line from `start` to `goal` with quintic timing.

    `p(t) = start + s(τ) (goal − start)` with `τ = clip((t − t_start) / duration, 0, 1)` and
    `s = 10τ³ − 15τ⁴ + 6τ⁵`: velocity and acceleration vanish at both ends, and the line
    holds `start` before `t_start` and `goal` after `t_start + duration`.

    Args:
        start: Start point of the frame origin, shape `(3,)` [m], world coordinates.
        goal: Goal point, shape `(3,)` [m], world coordinates.
        duration: Length of the motion, positive [s].
        orientation: Orientation profile (see `CartesianTrajectory`); default: the identity,
            held.
        t_start: Time at which the motion starts [s].

    Raises:
        ConfigurationError: on a wrong shape, a non-finite value, a non-positive duration or
            an invalid orientation.
    """

    def __init__(
        self,
        start: npt.ArrayLike,
        goal: npt.ArrayLike,
        duration: float,
        orientation: OrientationProfile | npt.ArrayLike | None = None,
        t_start: float = 0.0,
    ) -> None:
        super().__init__(orientation)
        self._start = _point(start, "start")
        self._goal = _point(goal, "goal")
        self._set_timing(duration, t_start)
        self._delta = self._goal - self._start

    @classmethod
    def from_pose(
        cls,
        pose: pin.SE3,
        displacement: npt.ArrayLike,
        duration: float,
        goal_rotation: npt.ArrayLike | None = None,
        t_start: float = 0.0,
    ) -> LineTrajectory:
        """A line from the position of `pose` to `pose.translation + displacement`.

        The orientation is `pose.rotation` held or, with `goal_rotation`, a
        `SlerpOrientation` to it over the same interval.

        Args:
            pose: Start pose of the frame in the world.
            displacement: Vector from start to goal, shape `(3,)` [m], world coordinates.
            duration: Length of the motion, positive [s].
            goal_rotation: Final rotation `(3, 3)`, or None to hold `pose.rotation`.
            t_start: Time at which the motion starts [s].

        Returns:
            The line trajectory.

        Raises:
            ConfigurationError: on a wrong type, shape or value.
        """
        pose = _check_pose(pose)
        p0 = np.asarray(pose.translation, dtype=float)
        R0 = np.asarray(pose.rotation, dtype=float)
        orientation: OrientationProfile
        if goal_rotation is None:
            orientation = HeldOrientation(R0)
        else:
            orientation = SlerpOrientation(R0, goal_rotation, duration, t_start)
        goal = p0 + _point(displacement, "displacement")
        return cls(p0, goal, duration, orientation, t_start)

    def position(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Point on the line and its derivatives at time `t`.

        Args:
            t: Time [s].

        Returns:
            `(p, ṗ, p̈)`, each of shape `(3,)` [m, m/s, m/s²], in world coordinates.

        Raises:
            InputError: if `t` is not finite.
        """
        s, ds, dds = self._timing(t)
        d = self._delta
        return self._start + s * d, ds * d, dds * d


_XY = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0))
_Curve = TypeVar("_Curve", bound="_PlanarPeriodic")


class _PlanarPeriodic(CartesianTrajectory):
    """Periodic curves of one length scale in a plane `(u, w)`, at angle `θ = 2π f t + phase`.

    A subclass names its scale (`_SCALE`: "radius", "size"), says where the centre is
    relative to the start point (`_center_from_start`) and gives the curve (`_curve`); the
    constructor, the validation, `from_pose` and `position` are shared.

    Args:
        center: Center `c`, shape `(3,)` [m], world coordinates.
        scale: The curve's length scale (the subclass's `_SCALE`), positive [m].
        frequency: Periods per second `f`, positive [Hz].
        orientation: Orientation profile (see `CartesianTrajectory`).
        axes: Two orthonormal vectors `(u, w)` spanning the plane, shape `(2, 3)`; orthonormal
            within 1e-9 (they are re-orthonormalized).
        phase: Angle `θ` at `t = 0` [rad].

    Raises:
        ConfigurationError: on a wrong shape, a non-finite value, a non-positive scale or
            frequency, axes that are not orthonormal, or an invalid orientation.
    """

    _SCALE = "scale"

    def __init__(
        self,
        center: npt.ArrayLike,
        scale: float,
        frequency: float,
        orientation: OrientationProfile | npt.ArrayLike | None,
        axes: npt.ArrayLike = _XY,
        phase: float = 0.0,
    ) -> None:
        super().__init__(orientation)
        self._center = _point(center, "center")
        self._scale = _positive_scalar(scale, self._SCALE, "[m]")
        self._frequency = _positive_scalar(frequency, "frequency", "[Hz]")
        self._u, self._w = _plane_axes(axes)
        self._phase = _finite_scalar(phase, "phase")
        self._omega = 2.0 * math.pi * self._frequency

    @classmethod
    def _from_start(
        cls: type[_Curve],
        pose: pin.SE3,
        scale: float,
        frequency: float,
        plane: str,
        orientation: str | OrientationProfile | npt.ArrayLike,
    ) -> _Curve:
        """The curve in a world plane that passes through the position of `pose` at `t = 0`.

        Args:
            pose: Start pose of the frame in the world.
            scale: The curve's length scale, positive [m].
            frequency: Periods per second, positive [Hz].
            plane: "xy", "xz" or "yz": the two world axes `(u, w)`, in that order.
            orientation: "hold" to hold `pose.rotation`, or an orientation profile.

        Raises:
            ConfigurationError: on a wrong type or value.
        """
        pose = _check_pose(pose)
        u, w = _plane(plane)
        a = _positive_scalar(scale, cls._SCALE, "[m]")
        start = np.asarray(pose.translation, dtype=float)
        center = cls._center_from_start(start, a, np.asarray(u))
        return cls(center, a, frequency, _pose_orientation(pose, orientation), (u, w), 0.0)

    @staticmethod
    def _center_from_start(start: np.ndarray, scale: float, u: np.ndarray) -> np.ndarray:
        """The center `(3,)` [m] of the curve whose point at `θ = 0` is `start`."""
        return start

    @abc.abstractmethod
    def _curve(self, theta: float, dtheta: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """`(p, ṗ, p̈)` at angle `theta` [rad] turning at `dtheta` [rad/s]."""

    @property
    def center(self) -> np.ndarray:
        """A copy of the center, shape `(3,)` [m]."""
        return np.array(self._center, dtype=float)

    @property
    def frequency(self) -> float:
        """Frequency `f` [Hz]."""
        return self._frequency

    @property
    def phase(self) -> float:
        """Phase `θ(0)` [rad]."""
        return self._phase

    @property
    def axes(self) -> np.ndarray:
        """The orthonormal plane axes `(u, w)` as rows, shape `(2, 3)`."""
        return np.array([self._u, self._w], dtype=float)

    @property
    def normal(self) -> np.ndarray:
        """Unit normal of the plane, `u × w`, shape `(3,)`."""
        return np.asarray(np.cross(self._u, self._w), dtype=float)

    @property
    def period(self) -> float:
        """Period of the motion, `1 / f` [s]."""
        return 1.0 / self._frequency

    @property
    def duration(self) -> float:
        """Length of the motion [s]: `math.inf` (periodic)."""
        return math.inf

    def position(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Point on the curve and its derivatives at time `t`.

        Args:
            t: Time [s].

        Returns:
            `(p, ṗ, p̈)`, each of shape `(3,)` [m, m/s, m/s²], in world coordinates.

        Raises:
            InputError: if `t` is not finite.
        """
        t = check_time(t)
        return self._curve(self._omega * t + self._phase, self._omega)


class CircleTrajectory(_PlanarPeriodic):
    """A circle at constant speed: `p = c + r (cos θ u + sin θ w)`, `θ = 2π f t + phase`.

    The frame origin turns from `u` towards `w` (counter-clockwise about `u × w`). Arguments
    and errors as `_PlanarPeriodic`'s, the scale being the radius `r` [m].
    """

    _SCALE = "radius"

    def __init__(
        self,
        center: npt.ArrayLike,
        radius: float,
        frequency: float,
        orientation: OrientationProfile | npt.ArrayLike | None,
        axes: npt.ArrayLike = _XY,
        phase: float = 0.0,
    ) -> None:
        super().__init__(center, radius, frequency, orientation, axes, phase)

    @classmethod
    def from_pose(
        cls,
        pose: pin.SE3,
        radius: float,
        frequency: float,
        plane: str = "xy",
        orientation: str | OrientationProfile | npt.ArrayLike = "hold",
    ) -> CircleTrajectory:
        """A circle through the position `p0` of `pose` at `t = 0`, in a world plane.

        The center is `p0 − r u` and the phase 0, so that the frame starts moving along `+w`.
        Arguments and errors as `_PlanarPeriodic._from_start`'s (`radius` [m] the scale).
        """
        return cls._from_start(pose, radius, frequency, plane, orientation)

    @staticmethod
    def _center_from_start(start: np.ndarray, scale: float, u: np.ndarray) -> np.ndarray:
        return start - scale * u

    @property
    def radius(self) -> float:
        """Radius `r` [m]."""
        return self._scale

    def _curve(self, theta: float, dtheta: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        c, s = math.cos(theta), math.sin(theta)
        r, u, w = self._scale, self._u, self._w
        radial = c * u + s * w
        tangent = -s * u + c * w
        return (
            self._center + r * radial,
            r * dtheta * tangent,
            -r * dtheta * dtheta * radial,
        )


class FigureEightTrajectory(_PlanarPeriodic):
    """A lemniscate of Gerono: `p = c + a (sin θ u + ½ sin 2θ w)`, `θ = 2π f t + phase`.

    The curve spans `±a` along `u` and `±a/2` along `w`; it crosses the center at `θ = 0`
    (heading along `(u + w)/√2`) and at `θ = π` (heading along `(−u + w)/√2`), and is
    symmetric about both axes through the center. One figure eight takes one period `1/f`.
    Arguments and errors as `_PlanarPeriodic`'s, the scale being the half width `a` [m]
    (`size`), the center `c` the crossing point.
    """

    _SCALE = "size"

    def __init__(
        self,
        center: npt.ArrayLike,
        size: float,
        frequency: float,
        orientation: OrientationProfile | npt.ArrayLike | None,
        axes: npt.ArrayLike = _XY,
        phase: float = 0.0,
    ) -> None:
        super().__init__(center, size, frequency, orientation, axes, phase)

    @classmethod
    def from_pose(
        cls,
        pose: pin.SE3,
        size: float,
        frequency: float,
        plane: str = "xy",
        orientation: str | OrientationProfile | npt.ArrayLike = "hold",
    ) -> FigureEightTrajectory:
        """A figure eight centred on the position of `pose` (`p(0) = p0`), in a world plane.

        Arguments and errors as `_PlanarPeriodic._from_start`'s (`size` [m] the half width).
        """
        return cls._from_start(pose, size, frequency, plane, orientation)

    @property
    def size(self) -> float:
        """Half width `a` along `u` [m]."""
        return self._scale

    def _curve(self, theta: float, dtheta: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        a, u, w = self._scale, self._u, self._w
        s1, c1 = math.sin(theta), math.cos(theta)
        s2, c2 = math.sin(2.0 * theta), math.cos(2.0 * theta)
        return (
            self._center + a * (s1 * u + 0.5 * s2 * w),
            a * dtheta * (c1 * u + c2 * w),
            -a * dtheta * dtheta * (s1 * u + 2.0 * s2 * w),
        )


# --- starting at a robot's current pose ------------------------------------------------------
_KINDS: dict[str, type[LineTrajectory | CircleTrajectory | FigureEightTrajectory]] = {
    "line": LineTrajectory,
    "circle": CircleTrajectory,
    "figure8": FigureEightTrajectory,
}
"""The trajectory kinds of `start_at_frame` and their classes."""


def frame_pose(robot: Robot, q: npt.ArrayLike, frame: str) -> pin.SE3:
    """World placement of a robot frame at configuration `q` (forward kinematics).

    Uses a fresh `robot.model.createData()`, so `robot.data` is left untouched.

    Args:
        robot: The robot.
        q: Configuration, shape `(nq,)` [rad or m].
        frame: Name of the frame (see `Robot.frame_id`).

    Returns:
        A copy of `data.oMf[frame_id]`: the frame's rotation `(3, 3)` and origin `(3,)` [m]
        in the world.

    Raises:
        InputError: if `q` has a wrong shape or is not finite, or there is no such frame.
    """
    fid = robot.frame_id(frame)
    qv = robot.check_configuration(q)
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, qv)
    return pin.SE3(data.oMf[fid])


def start_at_frame(
    robot: Robot, q: npt.ArrayLike, frame: str, kind: str, **kwargs: Any
) -> CartesianTrajectory:
    """A trajectory that starts at the current pose of a robot frame.

    Calls `LineTrajectory.from_pose`, `CircleTrajectory.from_pose` or
    `FigureEightTrajectory.from_pose` with `frame_pose(robot, q, frame)`.

    Args:
        robot: The robot.
        q: Configuration, shape `(nq,)` [rad or m].
        frame: Name of the frame.
        kind: "line", "circle" or "figure8".
        **kwargs: The remaining arguments of that `from_pose` (e.g. `radius=0.05,
            frequency=0.5` for a circle, `displacement=(0.1, 0, 0), duration=2.0` for a line).

    Returns:
        The trajectory, whose reference at `t = 0` has the frame's current pose.

    Raises:
        ConfigurationError: on an unknown `kind` or invalid trajectory arguments.
        InputError: if `q` has a wrong shape or there is no such frame.
        TypeError: if `kwargs` misses a required argument of `from_pose` or has an unknown one.
    """
    if not isinstance(kind, str) or kind not in _KINDS:
        raise ConfigurationError(
            f"unknown trajectory kind {kind!r}; allowed kinds: {', '.join(_KINDS)}"
        )
    pose = frame_pose(robot, q, frame)
    return _KINDS[kind].from_pose(pose, **kwargs)
