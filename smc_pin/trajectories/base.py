"""The joint-space reference interface: an offset in the tangent space at a base configuration.

A joint trajectory is described by an offset `δ(t)` of shape `(nv,)` in the tangent space at a
base configuration `q0` of shape `(nq,)`:

    q_d(t) = integrate(q0, δ(t)),    v_d(t) = δ̇(t),    a_d(t) = δ̈(t).

For revolute, prismatic and continuous (unbounded revolute, `nq = 2` per joint: cos, sin)
joints the exponential map is a plain addition of the joint angle, so the velocity and
acceleration of `q_d` are exactly `δ̇` and `δ̈`.
"""

from __future__ import annotations

import abc
import math
from typing import NamedTuple

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from smc_pin._validation import as_vector
from smc_pin.errors import ConfigurationError, InputError

__all__ = ["JointReference", "JointTrajectory", "check_time"]

_NORMALIZATION_TOL = 1e-6


class JointReference(NamedTuple):
    """A desired joint-space state at one instant.

    Attributes:
        q: Desired configuration, shape `(nq,)` [rad or m].
        v: Desired velocity, shape `(nv,)` [rad/s or m/s].
        a: Desired acceleration, shape `(nv,)` [rad/s² or m/s²].
    """

    q: np.ndarray
    v: np.ndarray
    a: np.ndarray


def _finite_scalar(x: float, name: str) -> float:
    """Return `x` as a finite float.

    Raises:
        ConfigurationError: if `x` is not a finite real number.
    """
    try:
        value = float(x)
    except (TypeError, ValueError):
        raise ConfigurationError(f"{name} must be a finite number, got {x!r}") from None
    if not math.isfinite(value):
        raise ConfigurationError(f"{name} must be a finite number, got {x!r}")
    return value


def check_time(t: float, name: str = "t") -> float:
    """Return the time `t` as a float, checking that it is a finite number [s].

    Args:
        t: Time [s].
        name: Name used in the error message.

    Returns:
        `t` as a Python float [s].

    Raises:
        InputError: if `t` is not a real number or is NaN or infinite.
    """
    try:
        value = float(t)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a finite number of seconds, got {t!r}") from None
    if not math.isfinite(value):
        raise InputError(f"{name} must be a finite number of seconds, got {t!r}")
    return value


def _config_vector(
    q: npt.ArrayLike, model: pin.Model | None, name: str, n: int | None = None
) -> np.ndarray:
    """Validate a configuration given to a trajectory constructor.

    Args:
        q: Configuration, shape `(model.nq,)`, or `(n,)` when `model` is None [rad or m].
        model: Pinocchio model, or None for a plain vector space.
        name: Name used in error messages.
        n: Expected length when `model` is None; any non-empty length when None too.

    Returns:
        A float copy of `q`, shape `(nq,)`.

    Raises:
        ConfigurationError: on a wrong shape, a non-finite entry or, with a model, a
            configuration that is not normalized (e.g. cos² + sin² ≠ 1 for a continuous joint).
    """
    if model is not None:
        n = int(model.nq)
    elif n is None:
        try:
            arr = np.asarray(q, dtype=float)
        except (TypeError, ValueError) as exc:
            raise ConfigurationError(f"{name} must be a numeric vector: {exc}") from None
        if arr.ndim != 1 or arr.size == 0:
            raise ConfigurationError(
                f"{name} must be a non-empty vector of shape (n,), got shape {arr.shape}"
            )
        n = arr.size
    try:
        vec = as_vector(q, n, name)
    except InputError as exc:
        raise ConfigurationError(str(exc)) from None
    if model is not None and not pin.isNormalized(model, vec, _NORMALIZATION_TOL):
        raise ConfigurationError(f"{name} is not a normalized configuration of the model: {vec}")
    return np.array(vec, dtype=float)


class JointTrajectory(abc.ABC):
    """Base class of joint-space trajectories: a tangent offset `δ(t)` at a configuration `q0`.

    The desired state is `q_d(t) = pin.integrate(model, q0, δ(t))` (or `q0 + δ(t)` when `model`
    is None, in which case `nq = nv = len(q0)`), `v_d(t) = δ̇(t)` and `a_d(t) = δ̈(t)`.
    Subclasses implement `offset` analytically and `duration`.

    Args:
        q0: Base configuration, shape `(nq,)` [rad or m].
        model: Pinocchio model giving the configuration space, or None for a vector space.

    Raises:
        ConfigurationError: if `q0` is not finite, has a wrong shape or, with a model, is not
            normalized.
    """

    def __init__(self, q0: npt.ArrayLike, model: pin.Model | None = None) -> None:
        self._model = model
        # revolute/prismatic joints only: integrate(q0, δ) = q0 + δ exactly (the hot path)
        self._vector_space = model is None or all(
            model.joints[j].nq == 1 and model.joints[j].nv == 1 for j in range(1, model.njoints)
        )
        self._q0 = _config_vector(q0, model, "q0")
        if model is None:
            self._nq = self._nv = int(self._q0.size)
        else:
            self._nq = int(model.nq)
            self._nv = int(model.nv)

    @property
    def nq(self) -> int:
        """Size of a configuration vector."""
        return self._nq

    @property
    def nv(self) -> int:
        """Size of a velocity (tangent) vector."""
        return self._nv

    @property
    def q0(self) -> np.ndarray:
        """A copy of the base configuration, shape `(nq,)` [rad or m]."""
        return np.array(self._q0, dtype=float)

    @property
    def model(self) -> pin.Model | None:
        """The Pinocchio model, or None for a plain vector space."""
        return self._model

    @property
    @abc.abstractmethod
    def duration(self) -> float:
        """Length of the motion [s]; `math.inf` for periodic trajectories."""

    @property
    def t_start(self) -> float:
        """Time at which the motion starts [s]."""
        return 0.0

    @property
    def t_end(self) -> float:
        """Time after which the reference stays constant [s]: `t_start + duration`."""
        return self.t_start + self.duration

    @abc.abstractmethod
    def offset(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Tangent offset at time `t` and its first two time derivatives.

        Args:
            t: Time [s].

        Returns:
            `(δ, δ̇, δ̈)`, each of shape `(nv,)` [rad, rad/s, rad/s² or m, m/s, m/s²].

        Raises:
            InputError: if `t` is not finite.
        """

    def configuration(self, delta: npt.ArrayLike) -> np.ndarray:
        """Map a tangent offset to a configuration, `integrate(q0, delta)`.

        Args:
            delta: Tangent offset, shape `(nv,)` [rad or m].

        Returns:
            Configuration, shape `(nq,)` [rad or m].

        Raises:
            InputError: if `delta` has a wrong shape or is not finite.
        """
        d = as_vector(delta, self._nv, "delta")
        if self._model is None or self._vector_space:
            q: np.ndarray = self._q0 + d
            return q
        return np.asarray(pin.integrate(self._model, self._q0, d), dtype=float)

    def __call__(self, t: float) -> JointReference:
        """Desired configuration, velocity and acceleration at time `t`.

        Args:
            t: Time [s].

        Returns:
            The reference `(q (nq,), v (nv,), a (nv,))`.

        Raises:
            InputError: if `t` is not finite.
        """
        t = check_time(t)
        delta, delta_dot, delta_ddot = self.offset(t)
        return JointReference(self.configuration(delta), delta_dot, delta_ddot)
