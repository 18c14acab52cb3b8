"""`ClassicSMC`: sliding mode control with fixed, known, conservative bounds (a baseline)."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import numpy.typing as npt

from smc_pin.controllers.estimator import StateEstimator
from smc_pin.controllers.joint_smc import JointSMC
from smc_pin.controllers.law_gains import LawOptions, LayerSpec
from smc_pin.controllers.reaching import ReachingSpec
from smc_pin.controllers.torque_state import DriveSpec
from smc_pin.regressor import Regressor

__all__ = ["ClassicSMC"]


class ClassicSMC(JointSMC):
    """The law (8)–(9) with fixed bounds `η` instead of estimated ones (no eq. 10).

    `u = Φ (α₀ + ψ) − K_d s`, `ψ_i = −η_i sgn((Φᵀ s)_i)` (or `sat` in a boundary layer), with
    `η_i ≥ abs(α_i − α₀_i)` known in advance. The paper's point: such bounds must be
    conservative, and the control is then larger than needed.

    Args:
        regressor: Φ of eq. (7).
        Lambda: Λ [1/s].
        Kd: K_d [N·m·s/rad] (per unit inertia with `options.inertia_scaled`).
        eta: the fixed bounds `(m,)` or scalar (units of α_i).
        boundary_layer, nominal, estimator, drive, reaching: as for `JointSMC`.
        options: as for `JointSMC`; `adaptive` is always False here.
        **moved: the keywords the records replaced, as for `JointSMC`.
    """

    def __init__(
        self,
        regressor: Regressor,
        Lambda: npt.ArrayLike,
        Kd: npt.ArrayLike,
        eta: npt.ArrayLike,
        boundary_layer: npt.ArrayLike | LayerSpec | None = None,
        nominal: str | npt.ArrayLike | None = None,
        *,
        estimator: StateEstimator | None = None,
        options: LawOptions | None = None,
        drive: DriveSpec | None = None,
        reaching: ReachingSpec | None = None,
        **moved: Any,
    ) -> None:
        fixed = dataclasses.replace(options or LawOptions(), adaptive=False)
        moved.pop("adaptive", None)  # fixed bounds: never adaptive
        super().__init__(
            regressor, Lambda, Kd, 1.0, eta, boundary_layer, None, nominal,
            estimator=estimator, options=fixed, drive=drive, reaching=reaching, **moved,
        )  # fmt: skip

    @staticmethod
    def conservative_bounds(
        regressor: Regressor, nominal: npt.ArrayLike | None, worst: npt.ArrayLike, margin: float
    ) -> np.ndarray:
        """Bounds `(1 + margin)·abs(α_worst − α₀)` from a worst case the designer knows.

        Args:
            regressor: gives the basis.
            nominal: α₀ `(m,)` or None (zeros, the paper's law).
            worst: α of the worst plant the designer plans for `(m,)`.
            margin: relative safety margin ≥ 0.
        """
        alpha0 = np.zeros(regressor.n_params) if nominal is None else np.asarray(nominal, float)
        return np.asarray((1.0 + margin) * np.abs(np.asarray(worst, dtype=float) - alpha0))
