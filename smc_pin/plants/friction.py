"""`Friction`: the viscous and Coulomb joint friction a plant has and the controller does not know.

It enters eq. (15), `M q̈ + C q̇ + g + u_τ = u`, as part of `u_τ`. Every engine takes it, with
one Coulomb model named by `Friction.model` (`FRICTION_MODELS`):

- `"sign"` (the default, the paper's `F_c sgn(q̇)`): the same law in all three engines. The
  Pinocchio plant subtracts it from the torque at each integration stage, MuJoCo and PyBullet
  at each of their steps (MuJoCo through `qfrc_applied`, its `frictionloss` left at zero); a
  joint whose torque is below `F_c` dithers about zero velocity in all three alike.
- `"stick_slip"`: MuJoCo's native dry friction (`frictionloss`, a constraint that holds the
  joint at rest until the torque exceeds `F_c`). The other engines have no such model and
  refuse it.

Viscous friction is `F_v q̇` everywhere (MuJoCo: joint `damping`, integrated implicitly by
its implicit integrators).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from smc_pin.errors import ConfigurationError

__all__ = ["FRICTION_MODELS", "Friction"]

#: the Coulomb models: `sign` (every engine), `stick_slip` (MuJoCo's frictionloss only)
FRICTION_MODELS = ("sign", "stick_slip")


def _per_joint(value: npt.ArrayLike, nv: int, name: str) -> np.ndarray:
    arr = np.broadcast_to(np.asarray(value, dtype=float), (nv,)).copy()
    if not np.all(np.isfinite(arr)) or np.any(arr < 0):
        raise ConfigurationError(f"{name} must be finite and >= 0 (scalar or ({nv},)), got {arr}")
    return arr


@dataclass(frozen=True)
class Friction:
    """Viscous and Coulomb joint friction `F_v q̇ + F_c sgn(q̇)` (Sec. III-B).

    Attributes:
        viscous: F_v ≥ 0, scalar or per joint [N·m·s/rad].
        coulomb: F_c ≥ 0, scalar or per joint [N·m].
        model: the Coulomb model, one of `FRICTION_MODELS` (see the module's docstring).

    Raises:
        ConfigurationError: an unknown model.
    """

    viscous: float | npt.ArrayLike = 0.0
    coulomb: float | npt.ArrayLike = 0.0
    model: str = "sign"

    def __post_init__(self) -> None:
        if self.model not in FRICTION_MODELS:
            raise ConfigurationError(
                f"friction model must be one of {FRICTION_MODELS}, got {self.model!r}"
            )

    def check_engine(self, engine: str) -> None:
        """Refuse a Coulomb model the engine does not have (`stick_slip` off MuJoCo).

        Raises:
            ConfigurationError: `stick_slip` with a nonzero Coulomb term on another engine.
        """
        if self.model == "stick_slip" and engine != "mujoco" and np.any(self.coulomb):
            raise ConfigurationError(
                f"the {engine} plant has no stick-slip Coulomb friction (MuJoCo's frictionloss "
                "only); use friction model 'sign', which every engine applies alike"
            )

    def coefficients(self, nv: int) -> tuple[np.ndarray, np.ndarray]:
        """`(F_v, F_c)`, each `(nv,)`, checked finite and >= 0.

        Raises:
            ConfigurationError: on a negative, non-finite or wrongly shaped coefficient.
        """
        return (
            _per_joint(self.viscous, nv, "viscous friction"),
            _per_joint(self.coulomb, nv, "Coulomb friction"),
        )

    def torque(self, v: np.ndarray) -> np.ndarray:
        """Friction torque `(nv,)` [N·m] at joint velocity `v` `(nv,)` [rad/s] (`sign` model)."""
        viscous, coulomb = self.coefficients(v.shape[0])
        return np.asarray(viscous * v + coulomb * np.sign(v))
