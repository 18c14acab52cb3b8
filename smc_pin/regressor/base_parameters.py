"""Identifiable (base) parameters, found numerically as in system identification practice.

The regressor `Y(q, v, a)` is stacked at random states, its zero columns dropped, and a QR
decomposition with column pivoting picks the independent columns `b`; every other column `d`
is an exact linear combination `Y_d = Y_b K`. The base parameters are then
`β = π_b + K π_d`, so that `Y π = Y_b β` at every state (figaroh, SymPyBotics do the same).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from smc_pin.errors import ConfigurationError

__all__ = ["BaseParameters", "identify_base_parameters"]


@dataclass(frozen=True)
class BaseParameters:
    """The map from standard to base (identifiable) parameters.

    Attributes:
        columns: indices `(n_base,)` of the standard columns kept, increasing.
        projection: `T (n_base, n_standard)` with `β = T π`.
        rank: `n_base`, the numerical rank of the stacked regressor.
        tolerance: relative tolerance on `abs(R_ii) / abs(R_00)` used for the rank.
        n_rows: number of stacked rows (states × nv).
        residual: `max abs(W_d − W_b K) / max abs(W)` on the stacked samples.
    """

    columns: np.ndarray
    projection: np.ndarray
    rank: int
    tolerance: float
    n_rows: int
    residual: float


def identify_base_parameters(
    stacked: np.ndarray, tolerance: float = 1e-8, max_residual: float = 1e-8
) -> BaseParameters:
    """Find the base parameters of a stacked regressor.

    Args:
        stacked: `W (n_samples·nv, n_standard)`, the regressor stacked at random states.
            It must have at least as many rows as columns.
        tolerance: a pivot `R_ii` counts as nonzero when `abs(R_ii) > tolerance·abs(R_00)`.
        max_residual: the largest relative error allowed in reproducing the dependent columns
            (a looser `tolerance` regroups columns that are only nearly dependent, e.g. through
            a URDF's rounded right angles: allow that much here).

    Returns:
        The base-parameter map.

    Raises:
        ConfigurationError: if there are fewer rows than columns, or if the dependent columns
            are not reproduced by the independent ones (the sampling was too poor).
    """
    rows, cols = stacked.shape
    if rows < cols:
        raise ConfigurationError(
            f"need at least {cols} stacked rows to identify base parameters, got {rows}"
        )
    import scipy.linalg  # 0.12 s to import, needed once per base-basis regressor

    _, r, perm = scipy.linalg.qr(stacked, mode="economic", pivoting=True)
    diag = np.abs(np.diag(r))
    if diag[0] == 0.0:
        raise ConfigurationError("the regressor is identically zero: no parameter is identifiable")
    rank = int(np.count_nonzero(diag > tolerance * diag[0]))
    base = np.sort(perm[:rank])
    dependent = np.setdiff1d(np.arange(cols), base)
    w_b = stacked[:, base]
    coeffs, *_ = np.linalg.lstsq(w_b, stacked[:, dependent], rcond=None)
    coeffs[np.abs(coeffs) < 1e-12] = 0.0
    scale = float(np.max(np.abs(stacked)))
    residual = float(np.max(np.abs(w_b @ coeffs - stacked[:, dependent]), initial=0.0)) / scale
    if residual > max_residual:
        raise ConfigurationError(
            f"base parameters do not reproduce the regressor (residual {residual:.2e}); "
            "sample more states or loosen the tolerance"
        )
    projection = np.zeros((rank, cols))
    projection[:, base] = np.eye(rank)
    projection[:, dependent] = coeffs
    return BaseParameters(
        columns=base,
        projection=projection,
        rank=rank,
        tolerance=tolerance,
        n_rows=rows,
        residual=residual,
    )
