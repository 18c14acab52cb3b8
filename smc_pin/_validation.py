"""Shape and value checks shared by every layer.

Each failure is an `InputError` or a `ConfigurationError` whose message gives the expected
shape or the allowed values.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from smc_pin.errors import ConfigurationError, InputError

__all__ = ["as_gain_matrix", "as_positive_vector", "as_vector", "check_dt"]


_ZEROS: dict[int, np.ndarray] = {}
_F64 = np.dtype(np.float64)  # numpy's shared descriptor; other float64 arrays take the slow path


def as_vector(x: npt.ArrayLike, n: int, name: str, *, finite: bool = True) -> np.ndarray:
    """Return `x` as a finite float vector of shape `(n,)`, C-contiguous.

    A C-contiguous float64 array of the right shape is returned as it is (no copy): this runs
    several times per control step. Finiteness is checked with one dot product with zeros,
    which is NaN exactly when an entry is NaN or infinite; `finite=False` leaves that check
    to the caller for such arrays (the control kernels check finiteness themselves before
    they change any state).

    Raises:
        InputError: if `x` does not have shape `(n,)` or holds NaN or Inf.
    """
    if type(x) is np.ndarray and x.dtype is _F64 and x.shape == (n,) and x.flags.c_contiguous:
        if not finite:
            return x
        zeros = _ZEROS.get(n)
        if zeros is None:
            zeros = _ZEROS.setdefault(n, np.zeros(n))
        if x.dot(zeros) == 0.0:
            return x
        raise InputError(f"{name} must be finite, got {x}")
    try:
        arr = np.asarray(x, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name} must be a numeric array of shape ({n},): {exc}") from None
    if arr.shape != (n,):
        raise InputError(f"{name} must have shape ({n},), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{name} must be finite, got {arr}")
    return np.ascontiguousarray(arr)


def as_positive_vector(
    x: npt.ArrayLike, n: int, name: str, *, allow_zero: bool = False
) -> np.ndarray:
    """Broadcast a scalar or an `(n,)` array to a positive float vector of shape `(n,)`.

    Raises:
        ConfigurationError: on a wrong shape, a non-finite value or a value that is not
            positive (or negative, when `allow_zero`).
    """
    arr = np.asarray(x, dtype=float)
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.shape != (n,):
        raise ConfigurationError(f"{name} must be a scalar or have shape ({n},), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ConfigurationError(f"{name} must be finite, got {arr}")
    bad = arr < 0 if allow_zero else arr <= 0
    if np.any(bad):
        kind = "non-negative" if allow_zero else "positive"
        raise ConfigurationError(f"{name} must be {kind}, got {arr}")
    return np.array(arr, dtype=float)


def as_gain_matrix(x: npt.ArrayLike, n: int, name: str) -> np.ndarray:
    """Return a symmetric positive definite gain of shape `(n, n)`.

    Accepts a scalar (times the identity), a vector `(n,)` (a diagonal) or a matrix `(n, n)`.

    Raises:
        ConfigurationError: if the gain has the wrong shape, is not symmetric or is not
            positive definite.
    """
    arr = np.asarray(x, dtype=float)
    if arr.ndim == 0:
        mat = float(arr) * np.eye(n)
    elif arr.shape == (n,):
        mat = np.diag(arr)
    elif arr.shape == (n, n):
        mat = arr.copy()
    else:
        raise ConfigurationError(
            f"{name} must be a scalar, a vector ({n},) or a matrix ({n}, {n}), got {arr.shape}"
        )
    if not np.all(np.isfinite(mat)):
        raise ConfigurationError(f"{name} must be finite")
    if not np.allclose(mat, mat.T, rtol=1e-10, atol=1e-12):
        raise ConfigurationError(f"{name} must be symmetric")
    eig = np.linalg.eigvalsh(mat)
    if eig.min() <= 0.0:
        raise ConfigurationError(
            f"{name} must be positive definite; its smallest eigenvalue is {eig.min():.3g}"
        )
    return mat


def check_dt(dt: float, name: str = "dt") -> float:
    """Return `dt` as a float, checking that it is finite and positive [s].

    Raises:
        InputError: if `dt` is not a finite positive number.
    """
    try:
        value = float(dt)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a positive number of seconds, got {dt!r}") from None
    if not math.isfinite(value) or value <= 0.0:
        raise InputError(f"{name} must be a positive number of seconds, got {dt!r}")
    return value
