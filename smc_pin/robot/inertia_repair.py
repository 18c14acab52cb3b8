"""Physical consistency of a rigid body's rotational inertia, and its smallest repair.

A rotational inertia about the centre of mass is physical when its principal moments
`λ₁ ≤ λ₂ ≤ λ₃` are non-negative and obey the triangle inequality `λ₃ ≤ λ₁ + λ₂` (each moment
is a sum of two of the three second moments of the mass distribution). Vendor URDFs break it
now and then (PyBullet's xarm6 by 0.7 % and 13 %); `load_robot(..., inertia="repair")` fixes
such links with `repair_inertia`.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from smc_pin.errors import InputError

__all__ = ["INERTIA_MODES", "InertiaRepair", "repair_inertia", "triangle_violation"]

INERTIA_MODES = ("strict", "warn", "repair")
"""What `load_robot` does with a non-physical inertia: refuse, load as is, or repair."""


class InertiaRepair(NamedTuple):
    """The repair of one rotational inertia.

    Attributes:
        inertia: the repaired inertia `(3, 3)` [kg·m²], same principal axes.
        moments_before: the principal moments `(3,)` ascending [kg·m²].
        moments_after: the repaired principal moments `(3,)` [kg·m²] (same axes, same order).
        violation: `triangle_violation` of the original [kg·m²].
    """

    inertia: np.ndarray
    moments_before: np.ndarray
    moments_after: np.ndarray
    violation: float


def _moments(inertia: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    matrix = np.asarray(inertia, dtype=float)
    if matrix.shape != (3, 3) or not np.all(np.isfinite(matrix)):
        raise InputError(f"an inertia must be a finite (3, 3) matrix, got shape {matrix.shape}")
    moments, axes = np.linalg.eigh(0.5 * (matrix + matrix.T))
    return moments, axes


def triangle_violation(inertia: npt.ArrayLike) -> float:
    """How far `inertia` `(3, 3)` [kg·m²] is from physical: `Σ max(0, −λᵢ) + max(0, λ₃ − λ₁ − λ₂)`.

    The first term is the negative part of the principal moments, the second the excess of the
    largest over the sum of the two others once those are clipped at zero [kg·m²]; 0 for a
    physical inertia.
    """
    moments, _ = _moments(inertia)
    negative = float(np.sum(np.maximum(-moments, 0.0)))
    clipped = np.maximum(moments, 0.0)
    return negative + max(0.0, float(clipped[2] - clipped[0] - clipped[1]))


def repair_inertia(inertia: npt.ArrayLike) -> InertiaRepair:
    """The physical inertia nearest to `inertia` `(3, 3)` [kg·m²], principal axes kept.

    Negative principal moments are raised to 0; then, if `λ₃ > λ₁ + λ₂` by `d`, the moments
    are projected onto the plane `λ₃ = λ₁ + λ₂`: `λ₁ += d/3`, `λ₂ += d/3`, `λ₃ −= d/3`. That
    is the Euclidean projection onto the triangle inequality's half-space, so the
    Frobenius-norm change is `d/√3` (plus the clipped negative part), never more than
    `triangle_violation`. Mass and centre of mass are not part of this: they stay as they are.
    A physical inertia is returned unchanged.

    Raises:
        InputError: if `inertia` is not a finite (3, 3) matrix.
    """
    moments, axes = _moments(inertia)
    violation = triangle_violation(inertia)
    if violation == 0.0:
        matrix = np.asarray(inertia, dtype=float).copy()
        return InertiaRepair(matrix, moments, moments.copy(), 0.0)
    fixed = np.maximum(moments, 0.0)
    excess = float(fixed[2] - fixed[0] - fixed[1])
    if excess > 0.0:
        fixed = fixed + (excess / 3.0) * np.array([1.0, 1.0, -1.0])
    matrix = axes @ np.diag(fixed) @ axes.T
    return InertiaRepair(0.5 * (matrix + matrix.T), moments, fixed, violation)
